"""A batch flown in runs on several threads is the serial batch to the bit, from any Python thread."""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from unittest import mock

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from riimpii.errors import OptionError
from riimpii.problems import flight_kernel
from tests.problems.test_flight_kernel import CURRENTS, random_problem

TWO_THREADS = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="numba has one thread here")


@pytest.fixture(autouse=True)
def default_threads():
    yield
    flight_kernel.set_threads(None)


def spline_batch(seed: int, kind: str, size: int = 40):
    """A problem's world and spline sampler and ``size`` polygons whose spreads (metres to
    the box) give them every number of samples from a straight leg's to the cap's."""
    problem = random_problem(seed, kind)
    rng = np.random.default_rng(seed)
    line = problem.straight_control_points()
    spread = np.geomspace(1.0, 5000.0, size)[:, None, None]
    points = np.clip(line + spread * rng.normal(0.0, 1.0, (size, *line.shape)), problem.bounds_low,
                     problem.bounds_high)
    return problem._flight_world(), problem._sampler(problem.n_control), problem._polygons(points)


def kernel_arguments(world, sampler, polygons, cutoff) -> tuple:
    """The arguments the sampler gives the batch kernel."""
    calls = []
    with mock.patch.object(flight_kernel, "_fly", lambda *arguments: calls.append(arguments)):
        sampler.fly(world, polygons, keep=True, cutoff=cutoff)
    (arguments,) = calls
    return arguments


def same_flight(mine: tuple, theirs: tuple) -> bool:
    """Whether two ``sampler.fly(..., keep=True)`` results have the same bytes: rows, sample
    counts, and each path's samples and times as far as it kept them."""
    (rows, counts, samples, times), (rows_b, counts_b, samples_b, times_b) = mine, theirs
    if rows.tobytes() != rows_b.tobytes() or counts.tobytes() != counts_b.tobytes():
        return False
    return all(samples[p, :n].tobytes() == samples_b[p, :n].tobytes()
               and times[p, :n].tobytes() == times_b[p, :n].tobytes() for p, n in enumerate(counts))


def run_kernel(arguments: tuple, runs: int, pool=None) -> list[bytes]:
    """Fly the batch in ``runs`` contiguous runs (on ``pool``'s threads at once, or one after
    another) on fresh zeroed outputs; their bytes (samples a path leaves unwritten are 0)."""
    outputs = [np.zeros_like(array) for array in arguments[-4:]]
    pop = len(outputs[0])
    bounds = [run * pop // runs for run in range(runs + 1)]
    calls = [(bounds[run], bounds[run + 1], *arguments[:-4], *outputs) for run in range(runs)]
    if pool is None:
        for call in calls:
            flight_kernel._fly_batch(*call)
    else:
        list(pool.map(lambda call: flight_kernel._fly_batch(*call), calls))
    return [array.tobytes() for array in outputs]


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(CURRENTS), st.integers(1, 9))
def test_any_split_of_a_batch_into_runs_gives_the_serial_bits(seed, kind, chunks):
    """Rows, sample counts, samples and times of a batch with paths of every speed, some
    over their cutoff, are the same bytes flown in one run or in ``chunks`` runs, one after
    another or on as many threads at once."""
    world, sampler, polygons = spline_batch(seed, kind)
    rows, _, _, _ = sampler.fly(world, polygons)
    cutoff = rows[:, 6] * np.random.default_rng(seed).choice([0.5, 1.0, 2.0], size=len(polygons))
    arguments = kernel_arguments(world, sampler, polygons, cutoff)
    serial = run_kernel(arguments, 1)
    assert run_kernel(arguments, chunks) == serial
    with concurrent.futures.ThreadPoolExecutor(chunks) as pool:
        assert run_kernel(arguments, chunks, pool) == serial


@TWO_THREADS
def test_threads_fly_batches_in_parallel_with_the_serial_results():
    """``set_threads(2)``: a big batch is flown in two halves, a small one whole, and both
    give the one-thread rows."""
    world, sampler, polygons = spline_batch(7, "lamb")
    small = polygons[: flight_kernel.PARALLEL_MIN_PATHS - 1]
    flight_kernel.set_threads(1)
    expected = [sampler.fly(world, batch, keep=True) for batch in (polygons, small)]
    flight_kernel.set_threads(2)
    runs = []
    original = flight_kernel._fly_batch
    with mock.patch.object(flight_kernel, "_fly_batch", lambda *a: (runs.append(a[:2]), original(*a))):
        got = [sampler.fly(world, batch, keep=True) for batch in (polygons, small)]
    half = len(polygons) // 2
    assert sorted(runs) == [(0, len(small)), (0, half), (half, len(polygons))]
    assert all(same_flight(mine, theirs) for mine, theirs in zip(got, expected, strict=True))


@TWO_THREADS
def test_concurrent_batches_from_python_threads_are_the_serial_ones():
    """Four Python threads flying their own batches at once, each in two halves, one on
    the shared helper thread, get the one-thread rows."""
    batches = [spline_batch(seed, kind) for seed, kind in enumerate(("lamb", "grid", "sum", "still"))]
    flight_kernel.set_threads(1)
    expected = [sampler.fly(world, polygons, keep=True) for world, sampler, polygons in batches]
    flight_kernel.set_threads(2)

    def fly(index: int) -> bool:
        world, sampler, polygons = batches[index]
        return all(same_flight(sampler.fly(world, polygons, keep=True), expected[index])
                   for _ in range(25))

    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        assert list(pool.map(fly, [0, 1, 2, 3, 0, 1, 2, 3])) == [True] * 8


def test_thread_count_comes_from_set_threads_then_the_environment_else_one(monkeypatch):
    pool = numba.config.NUMBA_NUM_THREADS
    monkeypatch.delenv(flight_kernel.THREADS_VARIABLE, raising=False)
    assert flight_kernel.threads() == 1
    monkeypatch.setenv(flight_kernel.THREADS_VARIABLE, "1")
    assert flight_kernel.threads() == 1
    monkeypatch.setenv(flight_kernel.THREADS_VARIABLE, str(pool + 5))
    assert flight_kernel.threads() == pool  # capped at numba's pool
    flight_kernel.set_threads(1)
    monkeypatch.setenv(flight_kernel.THREADS_VARIABLE, str(pool))
    assert flight_kernel.threads() == 1
    flight_kernel.set_threads(None)
    assert flight_kernel.threads() == pool  # the environment's again
    monkeypatch.delenv(flight_kernel.THREADS_VARIABLE)
    assert flight_kernel.threads() == 1


@pytest.mark.parametrize("bad", ["0", "-2", "two", "1.5"])
def test_a_bad_thread_count_in_the_environment_is_refused(monkeypatch, bad):
    monkeypatch.setenv(flight_kernel.THREADS_VARIABLE, bad)
    with pytest.raises(OptionError, match=f"RIIMPII_THREADS: must be a positive integer, got '{bad}'"):
        flight_kernel.threads()


@pytest.mark.parametrize("bad", [0, -1, 1.5, "x"])
def test_a_bad_thread_count_is_refused(bad):
    with pytest.raises(OptionError, match="threads: must be a positive integer"):
        flight_kernel.set_threads(bad)


def test_a_sweep_worker_flies_on_one_thread():
    """Process-pool workers run one task per core: their batches stay on the task's thread."""
    from riimpii.runstore import process_pool

    with process_pool(1) as pool:
        assert pool.submit(flight_kernel.threads).result(timeout=300) == 1


def test_a_local_dask_worker_flies_on_one_thread():
    """``--dask N``'s local cluster pins its workers' thread pools as the process pool does."""
    pytest.importorskip("distributed")
    from riimpii.cli import _dask_executor

    with _dask_executor(None, 1) as executor:
        assert executor.submit(flight_kernel.threads).result(timeout=300) == 1


def _fly_in_child(batch) -> bytes:
    world, sampler, polygons = batch
    return sampler.fly(world, polygons)[0].tobytes()


@TWO_THREADS
@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork here")
def test_a_forked_child_flies_on_helpers_of_its_own():
    """After the parent used its helper threads, a forked child (which has none of them)
    still flies in two runs, with the parent's rows."""
    batch = spline_batch(5, "linear")
    flight_kernel.set_threads(2)
    expected = _fly_in_child(batch)
    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.apply_async(_fly_in_child, (batch,)).get(timeout=120) == expected
