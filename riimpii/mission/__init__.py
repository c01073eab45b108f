"""The closed-loop R^II MP^II mission (paper §3): the loop, its world, its report, sweeps.

:mod:`.loop` flies a mission (``run_mission`` with ``MissionSettings``),
:mod:`.scenario` is the world it flies in, :mod:`.report` what it records, and
:mod:`.sweep` the Monte Carlo sweeps over planner pairings.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "MissionSettings": "loop", "run_mission": "loop", "expected_times": "loop", "REPLAN_ITER": "loop",
    "MissionScenario": "scenario", "default_mission_scenario": "scenario",
    "generate_mission_scenario": "scenario",
    "MissionReport": "report", "LegRecord": "report", "PlanRecord": "report",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    # Names outside the table are the loop's: riimpii.mission was the loop's module.
    module = importlib.import_module(f"riimpii.mission.{_EXPORTS.get(name, 'loop')}")
    try:
        return getattr(module, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
