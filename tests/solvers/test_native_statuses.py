"""Every native solver status maps to a riimpii claim; an unmapped one, or a failure, is ``error``."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import riimpii
from riimpii import RouteProblem, TrajectoryProblem
from riimpii.models.currents import LinearCurrent
from riimpii.registry import is_installed
from riimpii.result import STATUSES, STOP_REASONS
from riimpii.solvers._status import UNMAPPED, native_claim
from riimpii.solvers.route import routing

ROUTE = RouteProblem(nodes=[[0, 0], [10, 0], [5, 3], [5, -3], [2, 6]], start=0, end=1, budget=30.0,
                     node_prize=[0, 0, 4, 3, 5])
"""A path with a known, easily proven optimum (every native route solver finishes it at once)."""

LEG = TrajectoryProblem(start=[0, 0, 10], goal=[1500, 200, 10], current=LinearCurrent((0.2, 0.1)),
                        bounds={"low": [-500, -800, 0], "high": [2000, 1000, 50]})

IPOPT_STATUSES = (
    "Solve_Succeeded", "Solved_To_Acceptable_Level", "Infeasible_Problem_Detected",
    "Search_Direction_Becomes_Too_Small", "Diverging_Iterates", "User_Requested_Stop",
    "Feasible_Point_Found", "Maximum_Iterations_Exceeded", "Restoration_Failed",
    "Error_In_Step_Computation", "Maximum_CpuTime_Exceeded", "Maximum_WallTime_Exceeded",
    "Not_Enough_Degrees_Of_Freedom", "Invalid_Problem_Definition", "Invalid_Option",
    "Invalid_Number_Detected", "Unrecoverable_Exception", "NonIpopt_Exception_Thrown",
    "Insufficient_Memory", "Internal_Error",
)
"""IPOPT's ``ApplicationReturnStatus`` (IpReturnCodes_inc.h) as CasADi names them (the
strings in CasADi's ipopt plugin); IPOPT offers no Python list of them."""


def cpsat_statuses() -> list[str]:
    pytest.importorskip("ortools")
    from ortools.sat import cp_model_pb2

    return list(cp_model_pb2.CpSolverStatus.keys())


def routing_statuses() -> list[str]:
    pytest.importorskip("ortools")
    from ortools.constraint_solver import routing_enums_pb2

    return list(routing_enums_pb2.RoutingSearchStatus.Value.keys())


def scip_statuses() -> list[str]:
    pyscipopt = pytest.importorskip("pyscipopt")
    return [name.lower() for name in dir(pyscipopt.SCIP_STATUS) if name.isupper()]


def cvxpy_statuses() -> list[str]:
    settings = pytest.importorskip("cvxpy.settings")
    return sorted(set(settings.SOLUTION_PRESENT + settings.INF_OR_UNB + settings.INACCURATE
                      + settings.ERROR))


def ipopt_statuses() -> list[str]:
    pytest.importorskip("casadi")
    return list(IPOPT_STATUSES)


def ompl_statuses() -> list[str]:
    base = pytest.importorskip("ompl.base")
    return [name for name in base.PlannerStatus.PlannerStatusType.__members__
            if name != "TYPE_COUNT"]  # the number of statuses, never one returned


TABLES = {
    "cpsat": ("riimpii.solvers.route.cpsat", cpsat_statuses),
    "routing": ("riimpii.solvers.route.routing", routing_statuses),
    "scip-bc": ("riimpii.solvers.route.scip_bc", scip_statuses),
    "milp": ("riimpii.solvers.route.milp", cvxpy_statuses),
    "casadi": ("riimpii.solvers.trajectory.casadi_control", ipopt_statuses),
    "ompl": ("riimpii.solvers.trajectory.ompl_planners", ompl_statuses),
}


def status_map(backend: str) -> dict[str, tuple[str, str]]:
    import importlib

    return importlib.import_module(TABLES[backend][0]).STATUS_MAP


@pytest.mark.parametrize("backend", sorted(TABLES))
def test_every_native_status_is_mapped_to_a_status_and_a_stop_reason(backend):
    table = status_map(backend)
    native = TABLES[backend][1]()
    assert native, "the solver lists no statuses"
    assert sorted(set(native) - set(table)) == []
    budget = {"budget"} if backend == "ompl" else set()  # OMPL: the worker's own budget reason
    for code, (status, stop_reason) in table.items():
        assert status in STATUSES, code
        assert stop_reason in set(STOP_REASONS) | budget, code


def test_an_unmapped_status_is_an_error_never_a_limit():
    table = {"DONE": ("optimal", "converged"), "LIMIT": ("feasible", "time_limit")}
    assert native_claim(table, "NEW_IN_A_LATER_RELEASE", has_solution=True, time_limited=True) == UNMAPPED
    assert UNMAPPED == ("unknown", "error")
    assert native_claim(table, "DONE", has_solution=True, time_limited=False) == ("optimal", "converged")
    assert native_claim(table, "LIMIT", has_solution=False, time_limited=True) == ("unknown", "time_limit")
    # a limit the backend never set is no time limit
    assert native_claim(table, "LIMIT", has_solution=True, time_limited=False) == ("feasible", "error")


def test_the_ompl_worker_continues_only_after_statuses_its_parent_reads_as_its_budget():
    from riimpii.solvers.trajectory import _ompl_worker, ompl_planners

    assert {code for code, (_, reason) in ompl_planners.STATUS_MAP.items()
            if reason == ompl_planners.BUDGET} == set(_ompl_worker.BUDGET_ENDED)


# -- the native status on real solves ----------------------------------------------------------

NATIVE_RUNS = {
    "cpsat": (ROUTE, {}),
    "routing": (ROUTE, {"search_time": 0.2}),
    "milp": (ROUTE, {}),
    "scip-bc": (ROUTE, {}),
    "casadi": (LEG, {"initial_guess": "straight", "intervals": 16}),
    "ompl-rrtstar": (LEG, {"iterations": 300, "rounds": 2}),
}


@pytest.mark.parametrize("backend", sorted(NATIVE_RUNS))
def test_result_keeps_the_native_status(backend):
    if not is_installed(riimpii.backends()[backend]):
        pytest.skip(f"{backend} is not installed")
    problem, options = NATIVE_RUNS[backend]
    result = riimpii.solve(problem, backend, seed=0, **options)
    table = status_map("ompl" if backend.startswith("ompl") else backend)
    assert isinstance(result.raw["native_status"], str)
    assert result.raw["native_status"] in table
    assert result.stop_reason != "error", result.raw
    assert result.status in ("optimal", "feasible")


def test_cpsat_status_it_cannot_name_is_an_error(monkeypatch):
    pytest.importorskip("ortools")
    from ortools.sat.python import cp_model

    monkeypatch.setattr(cp_model.CpSolver, "status_name", lambda self, status=None: "NEW_STATUS")
    result = riimpii.solve(ROUTE, "cpsat", seed=0)
    assert (result.status, result.stop_reason) == ("unknown", "error")
    assert result.raw["native_status"] == "NEW_STATUS"


def test_cpsat_unknown_without_a_time_limit_is_an_error_with_one_a_time_limit(monkeypatch):
    pytest.importorskip("ortools")
    from ortools.sat.python import cp_model

    monkeypatch.setattr(cp_model.CpSolver, "status_name", lambda self, status=None: "UNKNOWN")
    assert riimpii.solve(ROUTE, "cpsat", seed=0).stop_reason == "error"
    assert riimpii.solve(ROUTE, "cpsat", seed=0, time_limit=5.0).stop_reason == "time_limit"


def test_an_unmapped_status_with_a_feasible_route_is_feasible_and_an_error(monkeypatch):
    """The claim is ``unknown``; the problem's evaluation of the route makes it ``feasible``."""
    pytest.importorskip("pyscipopt")
    from riimpii.solvers.route import scip_bc

    monkeypatch.delitem(scip_bc.STATUS_MAP, "optimal")
    result = riimpii.solve(ROUTE, "scip-bc", seed=0)
    assert (result.status, result.stop_reason) == ("feasible", "error")
    assert result.raw["native_status"] == "optimal" and result.raw["claimed_status"] == "unknown"
    assert result.evaluation["feasible"]


def test_routing_fail_is_unknown_and_an_error_not_a_time_limit(monkeypatch):
    pytest.importorskip("ortools")
    from ortools.constraint_solver import pywrapcp

    monkeypatch.setattr(pywrapcp.RoutingModel, "status", lambda self: 3)  # ROUTING_FAIL
    monkeypatch.setattr(pywrapcp.RoutingModel, "SolveWithParameters", lambda self, parameters: None)
    monkeypatch.setattr(routing, "fallback_route", lambda problem: None)  # no route to restart from
    result = riimpii.solve(ROUTE, "routing", seed=0, search_time=0.1)
    assert (result.status, result.stop_reason) == ("unknown", "error")
    assert result.raw["native_status"] == "ROUTING_FAIL"


def test_routing_status_is_honoured_on_a_budget_no_route_meets():
    pytest.importorskip("ortools")
    problem = RouteProblem(nodes=[[0, 0], [100, 0], [5, 0]], start=0, end=1, budget=50.0,
                           node_prize=[0, 0, 3])
    result = riimpii.solve(problem, "routing", seed=0, search_time=0.1)
    assert result.raw["native_status"] in ("ROUTING_INFEASIBLE", "ROUTING_FAIL")
    assert result.status == "unknown"  # routing proves nothing riimpii certifies
    assert result.stop_reason in ("converged", "error")


def test_routing_code_without_a_name_is_an_error(monkeypatch):
    pytest.importorskip("ortools")
    from ortools.constraint_solver import pywrapcp

    monkeypatch.setattr(pywrapcp.RoutingModel, "status", lambda self: 99)
    result = riimpii.solve(ROUTE, "routing", seed=0, search_time=0.1)
    assert result.raw["native_status"] == "99"
    assert result.stop_reason == "error"
    assert result.status == "feasible"  # the route it returned is feasible, as evaluated


def test_milp_solver_failure_is_an_error_outcome_not_an_exception(monkeypatch):
    cp = pytest.importorskip("cvxpy")

    def fail(self, *args, **kwargs):
        raise cp.error.SolverError("HiGHS crashed")

    monkeypatch.setattr(cp.Problem, "solve", fail)
    result = riimpii.solve(ROUTE, "milp", seed=0)
    assert (result.status, result.stop_reason) == ("unknown", "error")
    assert result.raw["native_status"] == "solver_error"
    assert "HiGHS crashed" in result.raw["error"]


def test_milp_status_it_does_not_map_is_an_error(monkeypatch):
    pytest.importorskip("cvxpy")
    from riimpii.solvers.route import milp

    monkeypatch.delitem(milp.STATUS_MAP, "optimal")
    result = riimpii.solve(ROUTE, "milp", seed=0)
    assert (result.status, result.stop_reason) == ("unknown", "error")
    assert result.raw["native_status"] == "optimal"


def test_casadi_status_it_does_not_map_keeps_the_start_with_an_error(monkeypatch):
    pytest.importorskip("casadi")
    from riimpii.solvers.trajectory import casadi_control

    monkeypatch.setattr(casadi_control._Model, "solve", lambda self, watch, options: ("New_Status", {}))
    result = riimpii.solve(LEG, "casadi", initial_guess="straight", intervals=16)
    assert result.stop_reason == "error"
    assert result.raw["native_status"] == "New_Status" and result.raw["returned"] == "initial_guess"
    assert result.status == "feasible"  # the straight start is a feasible path here


def test_casadi_raising_is_an_error_outcome(monkeypatch):
    pytest.importorskip("casadi")
    from riimpii.solvers.trajectory import casadi_control

    def fail(self, watch, options):
        raise RuntimeError("Error in Function::call for 'ocp'")

    monkeypatch.setattr(casadi_control._Model, "solve", fail)
    result = riimpii.solve(LEG, "casadi", initial_guess="straight", intervals=16)
    assert result.stop_reason == "error"
    assert result.raw["native_status"] == casadi_control.CASADI_ERROR
    assert "Function::call" in result.raw["error"]


def test_ompl_planner_process_that_dies_is_an_error(monkeypatch, tmp_path):
    pytest.importorskip("ompl")
    from riimpii.solvers.trajectory import ompl_planners

    worker = tmp_path / "dying_worker.py"
    worker.write_text("import sys\nsys.stdin.read()\nsys.exit(3)\n")
    monkeypatch.setattr(ompl_planners, "WORKER", worker)
    result = riimpii.solve(LEG, "ompl-rrtstar", seed=0, iterations=100)
    assert (result.status, result.stop_reason) == ("unknown", "error")
    assert "code 3" in result.raw["error"]


def test_ompl_status_it_does_not_map_is_an_error(monkeypatch):
    pytest.importorskip("ompl")
    from riimpii.solvers.trajectory import ompl_planners

    monkeypatch.delitem(ompl_planners.STATUS_MAP, "EXACT_SOLUTION")
    result = riimpii.solve(LEG, "ompl-rrtstar", seed=0, iterations=300, rounds=2)
    assert result.raw["native_status"] == "EXACT_SOLUTION"
    assert result.stop_reason == "error"


# -- the layers ----------------------------------------------------------------------------------

def test_no_backend_module_uses_the_api():
    """Backends stay below the façade: none imports (or names) ``riimpii.api``."""
    import riimpii.solvers

    files = sorted(p for root in riimpii.solvers.__path__ for p in Path(root).rglob("*.py"))
    assert len(files) > 10
    assert [str(p) for p in files if "riimpii.api" in p.read_text(encoding="utf-8")] == []


def test_solvers_import_without_the_api():
    import subprocess

    code = ("import sys, riimpii.solvers.route.scip_bc, riimpii.solvers.route.cpsat, "
            "riimpii.solvers.trajectory.casadi_control, riimpii.solvers.trajectory.ompl_planners\n"
            "print('riimpii.api' in sys.modules)")
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert output.stdout.strip() == "False"
