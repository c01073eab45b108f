"""The closed-loop R^II MP^II mission (paper §3): the loop, its world, its report, sweeps.

:mod:`.loop` flies a mission (``run_mission`` with ``MissionSettings``),
:mod:`.rules` decides when it re-routes, :mod:`.scenario` is the world it flies in,
:mod:`.report` what it records, :mod:`.sensing` what the vehicle senses on its way,
:mod:`.online` the OPP re-planning inside a leg, and :mod:`.sweep` the Monte Carlo
sweeps over planner pairings.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "MissionSettings": "loop", "run_mission": "loop", "expected_times": "loop", "REPLAN_ITER": "loop",
    "MissionScenario": "scenario", "default_mission_scenario": "scenario",
    "generate_mission_scenario": "scenario",
    "MissionReport": "report", "LegRecord": "report", "PlanRecord": "report",
    "ReplanRule": "rules", "MissionState": "rules", "DEFAULT_RULES": "rules",
    "SensingModel": "sensing",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    # Any other name is looked up in the loop module: riimpii.mission.<name> reaches all of the loop's.
    module = importlib.import_module(f"riimpii.mission.{_EXPORTS.get(name, 'loop')}")
    try:
        return getattr(module, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
