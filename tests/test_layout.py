"""The package's layers: what each import loads, and the old module paths that still work."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
import warnings

import pytest

MOVED = {
    "riimpii.route": ("riimpii.problems.route", "RouteProblem"),
    "riimpii.trajectory": ("riimpii.problems.trajectory", "TrajectoryProblem"),
    "riimpii.montecarlo": ("riimpii.mission.sweep", "run_sweep"),
    "riimpii.scenarios": ("riimpii.problems.scenarios", "paper_route_problem"),
    "riimpii.op_format": ("riimpii.problems.op_format", "read_benchmark"),
    "riimpii.mission_scenario": ("riimpii.mission.scenario", "MissionScenario"),
    "riimpii.mission_report": ("riimpii.mission.report", "MissionReport"),
    "riimpii.zermelo": ("riimpii.bench.zermelo", "uniform_minimum_time"),
    "riimpii.problem": ("riimpii.problems.base", "Problem"),
    "riimpii.flight_kernel": ("riimpii.problems.flight_kernel", "OUTPUT_COLUMNS"),
}


def loaded_after(statement: str) -> set[str]:
    """The riimpii modules a fresh interpreter holds after running ``statement``."""
    listing = "print(json.dumps(sorted(m for m in sys.modules if m.startswith('riimpii'))))"
    code = f"{statement}\nimport json, sys\n{listing}"
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(json.loads(output.splitlines()[-1]))


def test_the_world_models_load_without_the_api_or_any_problem():
    modules = loaded_after("import riimpii.models.currents, riimpii.models.land, riimpii.models.generators")
    assert "riimpii.models.currents" in modules
    assert not {m for m in modules if m.startswith(("riimpii.api", "riimpii.problems", "riimpii.solvers",
                                                    "riimpii.mission", "riimpii.registry"))}


def test_import_riimpii_loads_nothing_until_a_name_is_used():
    assert loaded_after("import riimpii") == {"riimpii"}
    modules = loaded_after("import riimpii\nriimpii.RouteProblem")
    assert "riimpii.problems.route" in modules and "riimpii.api" not in modules


def test_every_public_name_resolves_to_its_home():
    import riimpii

    for name in riimpii.__all__:
        value = getattr(riimpii, name)
        assert getattr(importlib.import_module(riimpii._EXPORTS[name]), name) is value
    with pytest.raises(AttributeError, match="no_such_name"):
        riimpii.no_such_name  # noqa: B018


@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_module_paths_warn_and_forward(old):
    new, name = MOVED[old]
    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        module = importlib.import_module(old)
    assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message) for w in caught)
    assert getattr(module, name) is getattr(importlib.import_module(new), name)


def test_the_mission_package_keeps_the_loop_names():
    from riimpii import mission
    from riimpii.mission import loop

    assert mission.run_mission is loop.run_mission and mission.MissionSettings is loop.MissionSettings
    assert mission.REPLAN_ITER == loop.REPLAN_ITER
    with pytest.raises(AttributeError, match="no_such_name"):
        mission.no_such_name  # noqa: B018
