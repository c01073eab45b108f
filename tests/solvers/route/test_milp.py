"""milp: agreement with cpsat (independent formulation and arithmetic) and with brute force."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

import riimpii
from riimpii.problems.op_format import read_op_instance
from riimpii.problems.route import RouteProblem
from riimpii.problems.scenarios import paper_route_problem
from riimpii.testing import brute_force_route, tiny_route_problems

pytest.importorskip("cvxpy")
pytest.importorskip("highspy")
pytest.importorskip("ortools")


def variants() -> list[RouteProblem]:
    """The conformance instances, each also with asymmetric times and as a closed tour."""
    found = []
    for problem in tiny_route_problems()[:4]:
        data = problem.to_dict()
        rng = np.random.default_rng(len(found))
        distance = np.linalg.norm(problem.nodes[:, None] - problem.nodes[None], axis=-1)
        data["travel_time"] = (distance * rng.uniform(0.6, 1.4, size=distance.shape)).tolist()
        found.append(RouteProblem.from_dict(data))
        data["end"] = data["start"]
        found.append(RouteProblem.from_dict(data))
    return found


@pytest.mark.parametrize("problem", variants(), ids=lambda p: p.name)
def test_milp_and_cpsat_agree_with_brute_force(problem):
    best, _ = brute_force_route(problem)
    milp, cpsat = riimpii.solve(problem, "milp"), riimpii.solve(problem, "cpsat", seed=0)
    if best is None:
        assert milp.status == cpsat.status == "infeasible"
        return
    assert milp.status == cpsat.status == "optimal"
    assert milp.objective == pytest.approx(best, abs=1e-6)
    assert cpsat.objective == pytest.approx(best, abs=1e-6)
    assert milp.bound == pytest.approx(best, abs=1e-6)


def test_zero_time_cycles_are_still_cut():
    """Three nodes at one point: arrival-time MTZ alone would let them form a free subtour."""
    nodes = [[0, 0], [50, 0], [20, 30], [20, 30], [20, 30], [60, 40]]
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=90.0, node_prize=[0, 0, 4, 4, 4, 9])
    best, _ = brute_force_route(problem)
    result = riimpii.solve(problem, "milp")
    assert result.status == "optimal" and result.objective == pytest.approx(best)
    assert result.evaluation["feasible"]


def test_agrees_with_a_published_tsiligirides_optimum(shared_benchmarks):
    path = shared_benchmarks / "tsiligirides" / "set2" / "tsiligirides_problem_2_budget_20.txt"
    problem = read_op_instance(path)
    result = riimpii.solve(problem, "milp")
    assert result.status == "optimal" and result.objective == 200 and result.gap == pytest.approx(0, abs=1e-9)


def test_paper_objective_matches_cpsat_lexicographically():
    problem = paper_route_problem(5, n_nodes=8, n_tasks=5, budget=8000.0, objective="paper")
    milp, cpsat = riimpii.solve(problem, "milp"), riimpii.solve(problem, "cpsat", seed=0)
    assert milp.raw["lexicographic"] == cpsat.raw["lexicographic"] == "optimal"
    assert milp.evaluation["prize"] == pytest.approx(cpsat.evaluation["prize"], abs=1e-6)
    assert milp.evaluation["time"] == pytest.approx(cpsat.evaluation["time"], rel=1e-6)
    assert milp.bound == pytest.approx(cpsat.bound, rel=1e-6)


def test_short_time_limit_returns_within_it_with_a_flagged_status():
    problem = paper_route_problem(2, n_nodes=40, n_tasks=30)
    started = time.perf_counter()
    result = riimpii.solve(problem, "milp", time_limit=1.0)
    assert time.perf_counter() - started <= 1.1 + 1.5  # cvxpy's compilation on a loaded machine
    if result.status == "optimal":  # a quiet machine can prove it within the limit
        assert result.stop_reason == "converged" and result.gap == pytest.approx(0, abs=1e-6)
    else:
        assert result.status in ("feasible", "unknown") and result.stop_reason == "time_limit"
    if result.status == "feasible":
        assert result.bound >= result.objective - 1e-6


QUIET_SOLVE = """
import riimpii
from riimpii.testing import tiny_route_problems
result = riimpii.solve(tiny_route_problems()[0], "milp", verbose={verbose})
print("status", result.status)
"""


@pytest.mark.parametrize("verbose", [False, True])
def test_prints_the_solvers_banner_and_log_only_when_asked(verbose):
    """HiGHS prints its banner from C once a process: only a fresh process can show it."""
    run = subprocess.run([sys.executable, "-c", QUIET_SOLVE.format(verbose=verbose)],
                         capture_output=True, text=True, timeout=120, check=True)
    assert run.stdout.splitlines()[-1] == "status optimal"
    assert ("Running HiGHS" in run.stdout) == verbose
    if not verbose:
        assert run.stdout == "status optimal\n"
