"""The proven route suites (shipped optima re-checked on load), the PyVRP reference (node
prizes only, optional) and the scaling fit of ``benchmarks/route_scaling.py``."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from riimpii.bench import pyvrp_reference, runner, suites
from riimpii.bench.suites import Instance
from riimpii.errors import DataError
from riimpii.problems.scenarios import paper_route_problem

from .test_bench import brute_force_prize, tiny_route

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def test_proven_specs_are_40_to_50_nodes_of_three_families_with_unique_names():
    specs = suites.proven_specs("proven")
    assert len(specs) == 60 and len({s.name for s in specs}) == 60
    assert {s.family for s in specs} == set(suites.PROVEN_FAMILIES)
    assert all(40 <= s.n_nodes <= 50 for s in specs)
    assert not {s.seed for s in specs} & {s.seed for s in suites.proven_specs("held-out")}


def test_a_shipped_optimum_that_its_route_does_not_collect_is_refused(tmp_path, monkeypatch):
    table = suites.data_folder().parent / suites.ROUTE_OPTIMA_FILE
    lines = table.read_text().splitlines()
    header, first = lines[0], lines[1].split(",")
    first[4] = repr(float(first[4]) + 1.0)
    changed = tmp_path / "optima.csv"
    changed.write_text("\n".join([header, ",".join(first)]) + "\n")
    original = suites.route_optima
    monkeypatch.setattr(suites, "route_optima", lambda path=None: original(changed))
    with pytest.raises(DataError, match="no longer collects"):
        suites.proven("proven")


def test_every_shipped_optimum_is_collected_by_its_route():
    instances = suites.proven("proven")
    assert instances and all(i.reference.startswith(suites.ROUTE_OPTIMA_FILE) for i in instances)


@pytest.mark.parametrize("suite", list(suites.PROVEN_SUITES))
def test_every_instance_of_a_proven_suite_has_its_proven_optimum(suite):
    """Each family of a proven suite is measured on all of its seeds, not on the ones a
    prover happened to close."""
    names = {instance.name for instance in suites.proven(suite)}
    assert names == {spec.name for spec in suites.proven_specs(suite)}


def test_pyvrp_applies_to_node_prizes_only_and_the_plan_says_what_it_skips():
    assert pyvrp_reference.applies(tiny_route()) is None
    tasks_problem = paper_route_problem(1, n_nodes=8, n_tasks=3)
    assert "edge" in pyvrp_reference.applies(tasks_problem)
    spec = runner.BenchSpec(command="route", suite="files", backends=("greedy", "pyvrp"), runs=2)
    tasks, notes = runner.plan(spec, [Instance("tiny", tiny_route()), Instance("tasks", tasks_problem)])
    if pyvrp_reference.available():
        assert [(t.instance.name, t.backend, t.run) for t in tasks] == [
            ("tiny", "greedy", 0), ("tiny", "pyvrp", 0), ("tiny", "pyvrp", 1), ("tasks", "greedy", 0)]
        assert notes == ["pyvrp: 1 of 2 instances skipped (task (edge) prizes: PyVRP's prizes sit on "
                         "clients only; e.g. tasks)"]
    else:
        assert [t.backend for t in tasks] == ["greedy", "greedy"]
        assert notes == ["pyvrp: skipped, PyVRP is not importable (pip install pyvrp)"]


@pytest.mark.skipif(importlib.util.find_spec("pyvrp") is None, reason="PyVRP is not installed")
def test_pyvrp_finds_the_brute_force_optimum_of_a_small_path():
    problem = tiny_route()
    found = pyvrp_reference.solve_pyvrp(problem, 0.5, seed=1)
    assert found["feasible"]
    assert found["objective"] == pytest.approx(brute_force_prize(problem))


def test_the_scaling_fit_recovers_a_power_law():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import route_scaling
    finally:
        sys.path.remove(str(BENCHMARKS))
    sizes = [50, 100, 200, 400]
    k, at_100 = route_scaling.fit(sizes, [3e-3 * n**1.7 for n in sizes])
    assert k == pytest.approx(1.7) and at_100 == pytest.approx(3e-3 * 100**1.7)
