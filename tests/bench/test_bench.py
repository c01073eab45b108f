"""``riimpii bench`` as a user runs it: tables, files, reuse of finished runs, notes, bad input.

The instances are tiny (a 7-node route whose optimum is brute-forced here, the Zermelo
legs with their closed forms) and the backends fast (greedy, straight, cpsat, ga), so
the whole file stays quick. Commands run in-process through ``riimpii.cli.main``.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import itertools
import json
import shutil
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import riimpii
from riimpii import save_problem
from riimpii.bench import peer_worker, peers, summary
from riimpii.bench.engine import engine_benchmark, plain_de
from riimpii.bench.runner import run_seed
from riimpii.bench.suites import Instance, best_known_table, chao, data_folder, tsiligirides, zermelo
from riimpii.errors import DataError
from riimpii.problems.route import RouteProblem

from ..cli_helpers import assert_one_line_error, run
from ..special_files import REASONS, SPECIAL, special

REQUIRED_COLUMNS = ("suite", "instance", "backend", "run", "seed", "status", "objective", "best_known",
                    "gap", "time", "feasible", "wall_time", "cpu_time")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SHIPPED_TSILIGIRIDES = "tsiligirides_problem_2_budget_15"


def tiny_route() -> RouteProblem:
    """Seven points, start 0, end 1, budget 12: not every prize fits."""
    nodes = [[0, 0], [6, 0], [1, 2], [3, 3], [5, 2], [2, -2], [4, -3]]
    return RouteProblem(nodes=nodes, start=0, end=1, budget=12.0, speed=1.0,
                        node_prize=[0, 0, 4, 7, 3, 5, 6], name="tiny")


def brute_force_prize(problem: RouteProblem) -> float:
    """The best prize over every elementary start–end path within the budget."""
    middle = [i for i in range(problem.n_nodes) if i not in (problem.start, problem.end)]
    best = 0.0
    for k in range(len(middle) + 1):
        for order in itertools.permutations(middle, k):
            evaluation = problem.evaluate([problem.start, *order, problem.end])
            if evaluation["feasible"]:
                best = max(best, evaluation["prize"])
    return best


@pytest.fixture
def files(tmp_path) -> list[Path]:
    """The tiny route as a problem file, and one shipped Tsiligirides file (listed value 120)."""
    tiny = save_problem(tiny_route(), tmp_path / "tiny.json")
    shipped = tmp_path / f"{SHIPPED_TSILIGIRIDES}.txt"
    shutil.copy(data_folder() / "tsiligirides" / "set2" / shipped.name, shipped)
    return [tiny, shipped]


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as stream:
        return list(csv.DictReader(stream))


def test_route_file_table_csv_json_and_the_reference_proven_in_the_run(capsys, tmp_path, files):
    out = tmp_path / "out"
    status, text, err = run(capsys, "bench", "route", "--suite", files[0],
                            "--backends", "greedy,cpsat,straight", "--runs", "3", "--out", out, "--quiet")
    assert status == 0, err
    assert "note: straight: skipped, it cannot solve route problems" in text
    for column in ("instance", "backend", "prize med", "best known", "gap med %", "wall ratio", "cpu med s"):
        assert column in text
    rows = read_csv(out / "results.csv")
    assert set(REQUIRED_COLUMNS) <= set(rows[0])
    # deterministic backends run once whatever --runs says; straight has no rows
    assert sorted(r["backend"] for r in rows) == ["cpsat", "greedy"]
    by = {r["backend"]: r for r in rows}
    optimum = brute_force_prize(tiny_route())
    # no listed value for this file: the optimum cpsat proves in the run is the reference
    assert by["cpsat"]["status"] == "optimal" and float(by["cpsat"]["objective"]) == optimum
    assert float(by["greedy"]["best_known"]) == optimum
    assert by["greedy"]["reference"] == summary.REFERENCE_PROVEN_IN_RUN
    greedy = float(by["greedy"]["objective"])
    assert greedy < optimum  # greedy misses the optimum here, so the gap is not trivially 0
    assert float(by["greedy"]["gap"]) == pytest.approx((optimum - greedy) / optimum)
    for row in rows:
        assert row["suite"] == "files" and row["instance"] == "tiny" and row["feasible"] == "True"
        assert float(row["time"]) <= float(row["budget"]) and float(row["wall_time"]) > 0
    document = json.loads((out / "results.json").read_text())
    assert [note.split(":")[0] for note in document["notes"]] == ["straight"]
    entries = {e["backend"]: e for e in document["by_instance"]}
    fastest = min(e["wall_median"] for e in entries.values())
    for entry in entries.values():
        assert entry["wall_ratio"] == pytest.approx(entry["wall_median"] / fastest)
    assert entries["cpsat"]["gap_median"] == 0.0
    for name in ("gap_vs_wall.png", "convergence.png", "boxplots.png"):
        assert (out / name).read_bytes().startswith(PNG_MAGIC)


def test_a_file_named_like_a_shipped_instance_gets_its_listed_value(capsys, tmp_path, files):
    out = tmp_path / "out"
    assert run(capsys, "bench", "route", "--suite", files[1], "--backends", "greedy", "--out", out,
               "--quiet")[0] == 0
    (row,) = read_csv(out / "results.csv")
    assert row["instance"] == SHIPPED_TSILIGIRIDES and row["reference"] == "best_known.csv (proven optimum)"
    assert float(row["best_known"]) == 120.0
    assert float(row["gap"]) == pytest.approx((120.0 - float(row["objective"])) / 120.0)


def test_same_arguments_run_nothing_and_more_runs_run_only_the_new(capsys, tmp_path, files):
    out = tmp_path / "out"
    argv = ["bench", "route", "--suite", files[0], "--backends", "greedy,ga", "--out", out, "--quiet"]
    assert run(capsys, *argv, "--runs", "1")[0] == 0
    stored = (out / "runs.jsonl").read_text()
    first = read_csv(out / "results.csv")
    status, text, _ = run(capsys, *argv, "--runs", "1")
    assert status == 0 and "(0 run now, 2 reused)" in text
    assert (out / "runs.jsonl").read_text() == stored
    assert read_csv(out / "results.csv") == first
    status, text, _ = run(capsys, *argv, "--runs", "2")
    assert status == 0 and "(1 run now, 2 reused)" in text
    rows = read_csv(out / "results.csv")
    assert sorted((r["backend"], r["run"]) for r in rows) == [("ga", "0"), ("ga", "1"), ("greedy", "0")]


def test_a_stored_seed_replays_its_run_and_seeds_follow_the_task(capsys, tmp_path, files):
    out = tmp_path / "out"
    assert run(capsys, "bench", "route", "--suite", files[0], "--backends", "ga", "--runs", "2",
               "--seed", "7", "--out", out, "--quiet")[0] == 0
    rows = read_csv(out / "results.csv")
    assert len({r["seed"] for r in rows}) == 2
    for row in rows:
        assert int(row["seed"]) == run_seed(7, "tiny", "ga", int(row["run"]))
        replay = riimpii.solve(tiny_route(), "ga", seed=int(row["seed"]))
        assert replay.objective == float(row["objective"])
    assert run_seed(7, "tiny", "ga", 0) != run_seed(8, "tiny", "ga", 0)
    assert run_seed(7, "tiny", "ga", 0) != run_seed(7, "tiny", "pso", 0)


def test_backends_of_the_other_kind_or_not_installed_are_skipped_with_a_note(monkeypatch, tmp_path):
    from riimpii.bench import runner

    monkeypatch.setattr(runner, "is_installed", lambda backend: backend.name != "cpsat")
    spec = runner.BenchSpec(command="route", suite="files", backends=("straight", "cpsat", "greedy"), runs=2)
    instance = Instance("tiny", tiny_route())
    tasks, notes = runner.plan(spec, [instance])
    assert [(t.backend, t.run) for t in tasks] == [("greedy", 0)]
    assert notes == ["straight: skipped, it cannot solve route problems (it solves trajectory)",
                     "cpsat: skipped, not installed (pip install 'riimpii[ortools]')"]


def test_zermelo_straight_line_meets_the_uniform_closed_form_and_not_the_shear(capsys, tmp_path):
    out = tmp_path / "out"
    status, text, err = run(capsys, "bench", "path", "--suite", "zermelo", "--backends", "straight,greedy",
                            "--out", out, "--quiet")
    assert status == 0, err
    assert "note: greedy: skipped, it cannot solve trajectory problems" in text
    assert "violation-free" in text and "ratio med" in text
    rows = {r["instance"]: r for r in read_csv(out / "results.csv")}
    assert set(rows) == {case.name for case in zermelo()}
    for name, row in rows.items():
        assert row["reference"].startswith("closed form")
        ratio = float(row["objective"]) / float(row["best_known"])
        assert float(row["gap"]) == pytest.approx(ratio - 1)
        if "uniform" in name:  # the straight line is optimal: evaluator and closed form agree
            assert ratio == pytest.approx(1.0, abs=1e-9)
        else:  # in a shear the optimum curves: the straight line is slower
            assert ratio > 1.001


def test_report_page_is_made_of_the_stored_numbers(capsys, tmp_path, files):
    out = tmp_path / "out"
    assert run(capsys, "bench", "route", "--suite", files[0], "--backends", "greedy,cpsat",
               "--out", out, "--quiet")[0] == 0
    engine_file = tmp_path / "engine.json"
    assert run(capsys, "bench", "engine", "--repeats", "1", "--population", "8", "--dimension", "3",
               "--generations", "5", "--out", engine_file)[0] == 0
    page = tmp_path / "benchmarks.md"
    assert run(capsys, "bench", "report", out, engine_file, "-o", page)[0] == 0
    text = page.read_text()
    document = json.loads((out / "results.json").read_text())
    machine = document["meta"]["machine"]
    assert machine["processor"] in text and f"{machine['cpus']} CPUs" in text
    assert "load average" in text and "cpu med s" in text
    cpsat = next(e for e in document["by_instance"] if e["backend"] == "cpsat")
    assert f"| tiny | cpsat | 1 | 1/1 | {cpsat['objective_median']:.6g} |" in text
    assert "## engine" in text and "plain numpy DE" in text


@pytest.mark.parametrize("argv, names", [
    (["route", "--suite", "nosuch"], ["suite", "nosuch", "tsiligirides"]),
    (["route", "--suite", "zermelo"], ["suite", "path suite"]),
    (["path", "--suite", "chao"], ["suite", "route suite"]),
    (["route", "--suite", "chao", "--backends", "nosuch"], ["backend", "nosuch"]),
    (["route", "--suite", "chao", "--instances", "nothing*"], ["instances", "nothing*"]),
    (["route", "--suite", "chao", "--runs", "0"], ["--runs"]),
    (["route", "--suite", "chao", "--time-limit", "0"], ["--time-limit"]),
    (["route", "--suite", "chao", "--backends", ","], ["--backends"]),
])
def test_bad_arguments_are_one_line_errors(capsys, tmp_path, argv, names):
    status, _, err = run(capsys, "bench", *argv, "--out", tmp_path / "out", "--quiet")
    assert_one_line_error(status, err, *names)
    assert not (tmp_path / "out" / "runs.jsonl").exists()


def test_files_that_are_not_problems_are_one_line_errors(capsys, tmp_path, files):
    not_json = tmp_path / "table.csv"
    not_json.write_text("a,b\n1,2\n")
    not_problem = tmp_path / "result.json"
    not_problem.write_text('{"status": "feasible"}')
    broken = tmp_path / "broken.txt"
    broken.write_text("5 1\n0 0\n")
    trajectory = save_problem(zermelo()[0].problem, tmp_path / "leg.json")
    for path, names in ((not_json, ["table.csv", "not a problem file"]),
                        (not_problem, ["result.json", "kind"]),
                        (broken, ["broken.txt", "line 2"]),
                        (tmp_path / "missing.json", ["missing.json", "no such file"]),
                        (trajectory, ["leg.json", "trajectory problem"])):
        status, _, err = run(capsys, "bench", "route", "--suite", files[0], path, "--backends", "greedy",
                             "--out", tmp_path / "out", "--quiet")
        assert_one_line_error(status, err, *names)
    status, _, err = run(capsys, "bench", "report", tmp_path / "empty", "-o", tmp_path / "page.md")
    assert_one_line_error(status, err, "results.json")


@pytest.mark.parametrize("kind", SPECIAL)
def test_a_suite_path_that_is_no_regular_file_says_so(kind, capsys, fifo, tmp_path):
    path = special(kind, tmp_path / "suite.json", fifo)
    status, _, err = run(capsys, "bench", "route", "--suite", path, "--backends", "greedy",
                         "--out", tmp_path / "out", "--quiet")
    line = assert_one_line_error(status, err, str(path))
    assert line.startswith(f"riimpii: error: suite: '{path}': ") and line.endswith(REASONS[kind]), line
    assert not (tmp_path / "out").exists()


def test_gap_and_reference_rules():
    assert summary.gap(90.0, 100.0, "max") == pytest.approx(0.1)
    assert summary.gap(110.0, 100.0, "min") == pytest.approx(0.1)
    assert summary.gap(105.0, 100.0, "max") == pytest.approx(-0.05)  # beats the reference
    assert summary.gap(5.0, None, "max") is None
    instance = tsiligirides()[0]
    rows = [{"instance": instance.name, "feasible": True, "status": "optimal", "objective": 1e9}]
    # a listed value wins over anything the run finds
    assert summary.references([instance], rows)[instance.name]["best_known"] == instance.best_known


def test_shipped_suites_and_table_match_the_shared_data(shared_benchmarks):
    shipped, listed = tsiligirides() + chao(), best_known_table()
    assert len(shipped) == 89 and all(i.best_known is not None for i in shipped)
    shared = best_known_table(shared_benchmarks / "best_known.csv")
    assert {name for name, (value, _) in listed.items() if shared[name][0] != value} == {"chao_set_64_1_30"}
    assert listed["chao_set_64_1_30"][0] == 474.0 and shared["chao_set_64_1_30"][0] == 468.0
    # scip-bc proved the shared table's lower bounds: every shipped value is a proven optimum
    assert {reference for _, reference in listed.values()} == {"best_known.csv (proven optimum)"}
    for path in data_folder().rglob("*.txt"):
        copy = shared_benchmarks / path.relative_to(data_folder())
        assert path.read_bytes() == copy.read_bytes(), path


def test_engine_rows_and_the_plain_loop_minimises():
    rows = engine_benchmark(population=8, dimension=3, generations=5, repeats=1)
    assert [r["loop"] for r in rows] == ["riimpii engine + DE", "plain numpy DE"]
    assert rows[1]["ratio"] == 1.0 and rows[1]["cpu_ratio"] == 1.0 and all(r["evals_per_s"] > 0 for r in rows)
    rng = np.random.default_rng(0)
    start = rng.uniform(-1, 1, size=(20, 4))
    assert plain_de(np.random.default_rng(0), 20, 4, 60) < np.einsum("nd,nd->n", start, start).min()


# -- the comparison with the peer frameworks --------------------------------------------------

TINY = {"population": 6, "generations": 3, "seeds": 1}
"""A budget of 6 · 4 = 24 evaluations: the peers part of a test stays well under a second."""


def random_search(name: str, population: int, generations: int) -> peer_worker.Run:
    """A stand-in peer: uniform random batches on the cost; its ``bbo`` raises."""

    def run(seed: int, cost: peer_worker.TimedCost) -> tuple[float, int]:
        if name == "bbo":
            raise RuntimeError("this peer's bbo is broken")
        rng = np.random.default_rng(seed)
        shape = (population, len(peer_worker.LOW))
        batches = [cost(rng.uniform(peer_worker.LOW, peer_worker.HIGH, shape))
                   for _ in range(generations + 1)]
        return float(min(batch.min() for batch in batches)), generations

    return run


@pytest.fixture
def fake_peers(monkeypatch):
    """Peers ``fakepeer`` (importable: DE, and a BBO that raises) and ``absentpeer`` (not importable)."""
    monkeypatch.setitem(sys.modules, "fakepeer", types.ModuleType("fakepeer"))
    monkeypatch.setattr(peer_worker, "LIBRARIES", ("fakepeer", "absentpeer"))
    monkeypatch.setattr(peer_worker, "ALGORITHMS", {"fakepeer": (random_search, ("de", "bbo")),
                                                    "absentpeer": (random_search, ("de",))})
    monkeypatch.setitem(peers.INSTALL_HINTS, "fakepeer", "pip install fakepeer")
    monkeypatch.setitem(peers.INSTALL_HINTS, "absentpeer", "pip install absentpeer")


def test_riimpii_rows_spend_exactly_the_budget_on_the_shared_cost():
    document = peers.peer_benchmark(**TINY)
    budget = TINY["population"] * (TINY["generations"] + 1)
    assert document["budget"] == budget
    ours = [r for r in document["rows"] if r["library"] == "riimpii"]
    assert [r["algorithm"] for r in ours] == list(peers.RIIMPII_ALGORITHMS)
    for row in ours:
        assert row["evaluations"] == budget and row["generations"] == TINY["generations"]
        assert row["ratio"] == 1.0 and row["overhead_ms"] > 0 and row["evals_per_s"] > 0
        # the best of 24 points in the box is no better than the cost's lower bound, |GOAL - START|
        assert row["best"] >= np.linalg.norm(peer_worker.GOAL - peer_worker.START)


def test_a_missing_peer_is_skipped_with_a_note_and_a_failing_algorithm_noted(fake_peers):
    document = peers.peer_benchmark(**TINY)
    assert document["notes"] == [
        "fakepeer bbo: failed: RuntimeError: this peer's bbo is broken",
        "absentpeer: skipped, not importable here (ModuleNotFoundError: No module named 'absentpeer'); "
        "pip install absentpeer",
    ]
    rows = {(r["algorithm"], r["library"].split()[0]): r for r in document["rows"]}
    assert ("de", "absentpeer") not in rows and ("bbo", "fakepeer") not in rows and ("bbo", "riimpii") in rows
    theirs, ours = rows["de", "fakepeer"], rows["de", "riimpii"]
    assert theirs["where"] == "here" and theirs["evaluations"] == document["budget"]
    assert theirs["ratio"] == pytest.approx(ours["overhead_ms"] / theirs["overhead_ms"])
    assert theirs["cpu_ratio"] == pytest.approx(ours["cpu_overhead_ms"] / theirs["cpu_overhead_ms"])
    header, cells = peers.peer_rows(document)
    assert len(cells) == len(document["rows"]) and all(len(c) == len(header) for c in cells)


def test_the_worker_protocol_round_trip_through_another_interpreter():
    # the worker is a fresh process (``-I``): it knows the three peers and no other library
    request = peers.worker_request(["mealpy", "pymoo", "pygmo", "fakepeer"], **TINY)
    reply = peers.ask_worker(Path(sys.executable), request)
    assert reply["protocol"] == peer_worker.PROTOCOL and reply["numpy"] == np.__version__
    assert reply["python"] == sys.version.split()[0]
    assert reply["libraries"]["fakepeer"] == {"missing": "not a library this worker knows"}
    budget = TINY["population"] * (TINY["generations"] + 1)
    for library in ("mealpy", "pymoo", "pygmo"):
        entry = reply["libraries"][library]
        if importlib.util.find_spec(library) is None:
            assert entry == {"missing": f"ModuleNotFoundError: No module named '{library}'"}
        else:
            assert all(m["evaluations"] >= budget for m in entry["algorithms"].values() if "error" not in m)
    # the reply is the last line: whatever a library printed before it is ignored
    noisy = "a library's banner\n" + json.dumps(reply) + "\n\n"
    assert peers.decode_reply(noisy, "test") == reply
    with pytest.raises(DataError, match="test: the peer worker's reply is not JSON"):
        peers.decode_reply(json.dumps(reply) + "\ndone\n", "test")
    with pytest.raises(DataError, match="not a reply of peer worker protocol 1"):
        peers.decode_reply(json.dumps({"protocol": 0}), "test")
    with pytest.raises(DataError, match="wrote no reply"):
        peers.decode_reply("\n", "test")


def test_bench_engine_asks_the_other_interpreter_for_the_peers_it_lacks(capsys, tmp_path):
    out = tmp_path / "engine.json"
    status, text, err = run(capsys, "bench", "engine", "--repeats", "1", "--population", "6", "--dimension",
                            "3", "--generations", "3", "--seeds", "1", "--peers-python", sys.executable,
                            "--out", out)
    assert status == 0, err
    lacking = [lib for lib in peer_worker.LIBRARIES if importlib.util.find_spec(lib) is None]
    for library in lacking:  # the other interpreter is this one: it lacks them too
        missing = f"ModuleNotFoundError: No module named '{library}'"
        assert (f"note: {library}: skipped, not importable here ({missing}) nor by {sys.executable} "
                f"({missing}); {peers.INSTALL_HINTS[library]}") in text
    stored = json.loads(out.read_text())
    document = stored["peers"]
    assert document["interpreters"]["peers_python"] == {"python": sys.version.split()[0],
                                                        "numpy": np.__version__, "path": sys.executable}
    libraries = {r["library"].split()[0] for r in document["rows"]}
    assert libraries == {"riimpii"} | (set(peer_worker.LIBRARIES) - set(lacking))
    page = tmp_path / "page.md"
    assert run(capsys, "bench", "report", out, "-o", page)[0] == 0
    section = page.read_text()
    assert "### Against mealpy, pymoo and pygmo" in section and "run cpu s" in section
    cost = f"a B-spline through {peer_worker.N_CONTROL} control points, sampled at {peer_worker.N_SAMPLES}"
    assert cost in section
    de = next(r for r in document["rows"] if r["algorithm"] == "de")
    assert f"| de | riimpii | {np.__version__} | {de['overhead_ms']:.3f} |" in section
    assert f"1-minute load average {stored['meta']['load_start']:.2f} at the start" in section


def test_a_bad_peers_python_is_a_one_line_error_before_anything_runs(capsys, tmp_path):
    not_executable = tmp_path / "python"
    not_executable.write_text("#!/bin/sh\n")
    failing = tmp_path / "failing"
    failing.write_text("#!/bin/sh\necho starting >&2\necho 'no numpy here' >&2\nexit 3\n")
    failing.chmod(0o755)
    silent = tmp_path / "silent"
    silent.write_text("#!/bin/sh\nexit 0\n")
    silent.chmod(0o755)
    for path, reason in ((tmp_path / "nosuch", "no such file"), (tmp_path, "not an executable file"),
                         (not_executable, "not an executable file")):
        status, text, err = run(capsys, "bench", "engine", "--peers-python", path)
        assert_one_line_error(status, err, "--peers-python", str(path), reason)
        assert text == ""  # refused before the benchmark started
    for path, reason in ((failing, "the peer worker failed (exit 3): no numpy here"),
                         (silent, "the peer worker wrote no reply")):
        with pytest.raises(DataError) as error:
            peers.ask_worker(path, peers.worker_request(["pygmo"], **TINY))
        assert str(error.value) == f"--peers-python: {path}: {reason}"


# -- the oplib and paper suites ---------------------------------------------------------------


def test_oplib_suite_reference_is_the_re_evaluated_ea4op_route(shared_benchmarks):
    """Each shipped file is the shared one; the value is EA4OP's route re-evaluated, the score beside."""
    from riimpii.bench.suites import OPLIB_INSTANCES, oplib
    from riimpii.problems.files import load_problem, load_solution

    instances = oplib()
    assert [i.name for i in instances] == list(OPLIB_INSTANCES) and len(instances) == 12
    sizes = [i.problem.n_nodes for i in instances]
    assert min(sizes) == 48 and max(sizes) == 400 and sizes == sorted(sizes)
    assert {name.split("-")[1] for name in OPLIB_INSTANCES} == {"gen1", "gen2", "gen3"}
    differs = {}
    for instance in instances:
        problem = instance.problem
        assert problem.is_tour and problem.objective == "prize"
        path = data_folder() / "oplib" / f"{instance.name}.oplib"
        generation = instance.name.split("-")[1]
        for suffix, folder in ((".oplib", "instances"), (".sol", "solutions_ea4op")):
            shared = shared_benchmarks / "oplib" / folder / generation / f"{instance.name}{suffix}"
            assert path.with_suffix(suffix).read_bytes() == shared.read_bytes()
        evaluation = load_problem(path).evaluate(load_solution(path.with_suffix(".sol")))
        assert evaluation["feasible"] and evaluation["prize"] == instance.best_known
        assert instance.time_limit == pytest.approx(np.ceil(0.25 * problem.n_nodes) / 10)
        if instance.published != instance.best_known:
            differs[instance.name] = (instance.published, instance.best_known)
    assert differs == {"rat195-gen3-50": (6139.0, 6141.0), "tsp225-gen3-50": (7488.0, 7584.0),
                       "a280-gen3-50": (8684.0, 7720.0)}


def test_an_instance_time_limit_caps_the_bench_limit_and_keys_the_run(tmp_path):
    from riimpii.bench import run_suite
    from riimpii.bench.runner import BenchSpec, plan, time_limit

    pytest.importorskip("ortools")

    own = Instance("tiny", tiny_route(), time_limit=0.5)
    plain = Instance("plain", tiny_route())
    spec = BenchSpec(command="route", suite="files", backends=("routing",), runs=1, time_limit=60.0)
    assert time_limit(spec, own) == 0.5 and time_limit(spec, plain) == 60.0
    assert time_limit(dataclasses.replace(spec, time_limit=0.2), own) == 0.2
    assert time_limit(dataclasses.replace(spec, time_limit=None), own) == 0.5
    tasks, _ = plan(spec, [own, plain])
    assert tasks[0].key.endswith("/time_limit=0.5") and tasks[1].key.endswith("/time_limit=60.0")
    document = run_suite(spec, [own], tmp_path / "out", figures=False)
    assert document["runs"][0]["time_limit"] == 0.5 and document["runs"][0]["wall_time"] < 1.0
    assert document["instances"][0]["time_limit"] == 0.5


def test_paper_suite_keeps_its_names_and_adds_both_layouts_and_node_prizes():
    from riimpii.bench.suites import paper_routes
    from riimpii.problems.scenarios import paper_route_problem

    instances = {i.name: i.problem for i in paper_routes()}
    sizes = {1: 30, 2: 35, 3: 40, 4: 45, 5: 50}
    for seed, n in sizes.items():
        near = instances[f"paper-route-seed{seed}-n{n}"]
        assert near.to_dict() == paper_route_problem(seed, n_nodes=n, n_tasks=30).to_dict()
        spread = instances[f"paper-route-any-seed{seed}-n{n}"]
        assert np.array_equal(spread.nodes, near.nodes) and spread.task_matrix.sum() == 2 * 30
        assert not np.array_equal(spread.task_matrix, near.task_matrix)
        nodes = instances[f"paper-nodes-seed{seed}-n{n}"]
        assert nodes.n_nodes == n and nodes.edge_prize_matrix.max() == 0
        assert np.all(nodes.node_prizes[2:] > 1) and nodes.node_prizes[:2].tolist() == [0, 0]
    assert len(instances) == 15
