"""Paper-style scenarios and the embedded default."""

from __future__ import annotations

import math

import numpy as np
import pytest

from riimpii.models.land import LandMask
from riimpii.problems import scenarios


def test_embedded_default_is_the_seed_1_draw():
    assert scenarios.default_route_problem().to_dict() == scenarios.paper_route_problem(seed=1).to_dict()
    assert (scenarios.default_trajectory_problem().to_dict()
            == scenarios.paper_trajectory_problem(seed=1, max_current=math.inf, depth=(5.0, 60.0)).to_dict())


def test_the_current_cap_weakens_the_same_vortices():
    raw = scenarios.paper_trajectory_problem(seed=1, max_current=math.inf)
    capped = scenarios.paper_trajectory_problem(seed=1)
    raw_vortices, capped_vortices = raw.current.vortices, capped.current.vortices
    ratios = [c.strength / r.strength for r, c in zip(raw_vortices, capped_vortices, strict=True)]
    assert 0 < min(ratios) < 1 and max(ratios) == pytest.approx(min(ratios), rel=1e-15)
    assert [(v.center, v.radius) for v in raw_vortices] == [(v.center, v.radius) for v in capped_vortices]
    assert (raw.to_dict() | {"current": None}) == (capped.to_dict() | {"current": None})


def test_paper_route_problem_matches_section_4_1():
    problem = scenarios.paper_route_problem(seed=4, n_nodes=45, n_tasks=30)
    assert problem.n_nodes == 45 and problem.budget == 34_200.0 and problem.speed == 2.0
    assert problem.task_matrix.sum() == 2 * 30 and problem.edge_prize_default == 1.0
    assert np.all(problem.edge_prize[:, 2] > 1.0)
    land = LandMask.whitsunday()
    assert not land.is_land(problem.nodes[:, :2]).any()


def test_paper_trajectory_problem_is_a_valid_leg():
    problem = scenarios.paper_trajectory_problem(seed=5)
    distance = np.linalg.norm(problem.goal[:2] - problem.start[:2])
    assert 3000 <= distance <= 7000
    assert 5 <= len(problem.current.vortices) <= 10 and 3 <= len(problem.obstacles) <= 6
    assert problem.land.signed_distance(np.array([problem.start[:2], problem.goal[:2]])).min() >= 200
    assert problem.to_dict()["land"] == "whitsunday"
