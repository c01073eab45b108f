"""The paper's Monte Carlo design: waypoint counts and graphs drawn per run, planner
options and presets, the rows' figures, and the stores of earlier sweeps."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from scipy import stats
from scipy.sparse.csgraph import connected_components

from riimpii.errors import DataError, OptionError, ProblemError
from riimpii.mission import sweep
from riimpii.mission.scenario import (
    MAX_WAYPOINTS,
    WAYPOINT_DEPTH,
    MissionScenario,
    generate_mission_scenario,
)
from riimpii.mission.sweep import LEGACY_DEPTH, MANIFEST, SweepSpec, preset_options, run_sweep, run_task
from riimpii.problems.scenarios import paper_trajectory_problem
from riimpii.problems.trajectory import VIOLATIONS

SMALL = {"n_tasks": 5, "count_compute": False}
CHEAP = {"runs": 1, "tamp": ("greedy",), "opp": ("straight",)}
TIMING = ("wall_time", "compute_time", "cost", "paper_cost", "tamp_compute", "opp_compute", "kept_up")


def comparable(row):
    return {k: v for k, v in row.items() if k not in TIMING}


# -- the waypoint count -------------------------------------------------------------------


def test_a_range_draws_each_runs_count_and_keeps_the_seeds():
    ranged = SweepSpec(runs=40, tamp=("greedy",), opp=("straight",), seed=3, n_waypoints=(30, 50))
    fixed = SweepSpec(runs=40, tamp=("greedy",), opp=("straight",), seed=3, n_waypoints=40)
    counts = [task["n_waypoints"] for task in ranged.tasks()]
    assert all(30 <= n <= 50 for n in counts) and len(set(counts)) > 10
    assert {task["n_waypoints"] for task in fixed.tasks()} == {40}
    strip = [{k: v for k, v in t.items() if k != "n_waypoints"} for t in ranged.tasks()]
    assert strip == [{k: v for k, v in t.items() if k != "n_waypoints"} for t in fixed.tasks()]
    assert ranged.to_dict()["n_waypoints"] == [30, 50] and fixed.to_dict()["n_waypoints"] == 40


@pytest.mark.parametrize("count", [(50, 30), 0, 1, 10_000, (2, 10_000), (1, 5), (3,), 4.5])
def test_bad_waypoint_counts_are_refused_by_the_spec(count):
    with pytest.raises(OptionError, match=r"^n_waypoints: "):
        SweepSpec(**CHEAP, n_waypoints=count)


@pytest.mark.parametrize(("depth", "message"), [
    ((60.0, 5.0), r"^depth: expected 0 <= low <= high metres, got \(60, 5\)$"),
    ((-1.0, 5.0), r"^depth: expected 0 <= low <= high metres, got \(-1, 5\)$"),
    ((0.0, float("nan")), r"^depth: must be finite"),
    (50.0, r"^depth: expected a \(low, high\) range in metres, got 50.0$"),
])
def test_bad_depth_ranges_are_refused(depth, message):
    with pytest.raises(OptionError, match=message):
        SweepSpec(**CHEAP, depth=depth)
    with pytest.raises(ProblemError, match=message):
        generate_mission_scenario(n_waypoints=4, n_tasks=1, depth=depth)


def test_the_generator_refuses_a_count_out_of_range():
    with pytest.raises(ProblemError, match=rf"^n_waypoints: must lie in 2..{MAX_WAYPOINTS}, got 1$"):
        generate_mission_scenario(n_waypoints=1)


# -- the graph ----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_sparse_graph_is_connected_holds_the_tasks_and_leaves_the_world_alone(seed):
    sparse = generate_mission_scenario(seed=seed, n_waypoints=30, n_tasks=20, topology="sparse")
    complete = generate_mission_scenario(seed=seed, n_waypoints=30, n_tasks=20)
    k = len(sparse.waypoints)
    assert complete.edges is None and complete.adjacency.sum() == k * (k - 1)
    edges = {tuple(e) for e in sparse.edges.tolist()}
    assert all(i < j for i, j in edges) and len(edges) < k * (k - 1) / 2
    assert connected_components(sparse.adjacency, directed=False)[0] == 1
    assert all((min(i, j), max(i, j)) in edges for i, j, _ in sparse.tasks.astype(int))
    adjacency = sparse.adjacency
    assert (adjacency == adjacency.T).all() and not adjacency.diagonal().any()
    assert adjacency.sum() == 2 * len(edges)
    # the graph is drawn from its own stream: everything else is the complete world's
    np.testing.assert_array_equal(sparse.waypoints, complete.waypoints)
    np.testing.assert_array_equal(sparse.tasks, complete.tasks)
    assert sparse.to_dict() | {"edges": None} == complete.to_dict() | {"edges": None}


def test_a_sparse_graph_keeps_mostly_short_edges():
    """exp(−d²/2σ²) keeps near edges: the kept edges are far shorter than the complete graph's."""
    scenario = generate_mission_scenario(seed=4, n_waypoints=40, topology="sparse")
    points = scenario.waypoints[:, :2]
    lengths = np.linalg.norm(points[scenario.edges[:, 0]] - points[scenario.edges[:, 1]], axis=-1)
    everything = np.linalg.norm(points[:, None] - points[None], axis=-1)[np.triu_indices(len(points), 1)]
    assert np.median(lengths) < 0.6 * np.median(everything)


def test_varied_draws_both_graphs_and_repeats_by_seed():
    kinds = [generate_mission_scenario(seed=s, n_waypoints=8, n_tasks=3, topology="varied").edges is None
             for s in range(12)]
    assert any(kinds) and not all(kinds)
    again = generate_mission_scenario(seed=5, n_waypoints=8, n_tasks=3, topology="varied")
    first = generate_mission_scenario(seed=5, n_waypoints=8, n_tasks=3, topology="varied")
    assert again.to_dict() == first.to_dict()


def test_edges_round_trip_and_the_complete_graph_writes_none():
    sparse = generate_mission_scenario(seed=2, n_waypoints=12, n_tasks=4, topology="sparse")
    data = json.loads(json.dumps(sparse.to_dict()))
    back = MissionScenario.from_dict(data)
    np.testing.assert_array_equal(back.edges, sparse.edges)
    assert back.to_dict() == data
    assert "edges" not in generate_mission_scenario(seed=2, n_waypoints=12, n_tasks=4).to_dict()


@pytest.mark.parametrize(("edges", "message"), [
    ([[0, 1], [1, 0]], r"^edges\[1\]: edge \[1, 0\] is edges\[0\] already$"),
    ([[0, 0]], r"^edges\[0\]: edge from waypoint 0 to itself$"),
    ([[0, 12]], r"^edges\[0\]: waypoint 12 out of range 0..11$"),
    ([[0, 1.5]], r"^edges\[0\]: waypoint indices must be integers, got 1.5$"),
    ([[0, 1, 2]], r"^edges: expected rows \[i, j\], got shape \(1, 3\)$"),
    ([], r"^edges: the edge list is empty \(use null for the complete graph\)$"),
    ([[0, 1]], r"^tasks\[0\]: edge \[\d+, \d+\] is not in edges$"),
])
def test_bad_edges_name_the_entry(edges, message):
    data = generate_mission_scenario(seed=2, n_waypoints=12, n_tasks=4).to_dict()
    if not message.startswith("^tasks"):
        data["tasks"] = []
    with pytest.raises(ProblemError, match=message):
        MissionScenario.from_dict({**data, "edges": edges})


def test_the_mission_plans_and_flies_only_the_graphs_edges():
    from riimpii.mission.loop import MissionSettings, run_mission

    scenario = generate_mission_scenario(seed=1, n_waypoints=14, n_tasks=6, topology="sparse")
    edges = {tuple(e) for e in scenario.edges.tolist()}
    assert (min(scenario.start, scenario.end), max(scenario.start, scenario.end)) not in edges
    settings = MissionSettings(tamp="greedy", opp="straight", count_compute=False)
    report = run_mission(scenario, settings, seed=2)
    assert report.status == "completed" and report.legs
    for plan in report.plans:
        assert all((min(a, b), max(a, b)) in edges for a, b in itertools.pairwise(plan.route))
    assert all((min(leg.start, leg.goal), max(leg.start, leg.goal)) in edges for leg in report.legs)


# -- waypoint depth (Eq. 4) ---------------------------------------------------------------


def test_waypoint_depths_follow_eq_4():
    depths = np.concatenate([generate_mission_scenario(seed=s, n_waypoints=40, n_tasks=5).waypoints[:, 2]
                             for s in range(5)])
    assert WAYPOINT_DEPTH == (0.0, 100.0)
    assert stats.kstest(depths, stats.uniform(0.0, 100.0).cdf).pvalue > 0.01
    assert stats.kstest(depths, stats.uniform(5.0, 55.0).cdf).pvalue < 1e-6  # not U(5, 60)


def test_trajectory_endpoint_depths_follow_eq_4():
    problems = [paper_trajectory_problem(seed=s, n_obstacles=0) for s in range(40)]
    depths = np.concatenate([[p.start[2], p.goal[2]] for p in problems])
    assert all(p.vehicle.min_depth <= d <= p.vehicle.max_depth
               for p in problems for d in (p.start[2], p.goal[2]))
    assert stats.kstest(depths, stats.uniform(0.0, 100.0).cdf).pvalue > 0.01
    assert depths.min() < 5.0 or depths.max() > 60.0


# -- planner options and presets ----------------------------------------------------------


def test_the_paper_preset_is_the_literal_variant_where_a_backend_has_one():
    from riimpii.solvers.metaheuristics.engine import PAPER

    assert preset_options("paper", "ga", "route") == {**PAPER, "heuristic": 0.0}
    assert preset_options("paper", "de", "trajectory") == PAPER
    assert preset_options("paper", "greedy", "route") == {}
    assert preset_options(None, "ga", "route") == {}
    with pytest.raises(OptionError, match=r"^preset: unknown preset 'fast' \(presets: paper\)$"):
        SweepSpec(**CHEAP, preset="fast")


def test_options_reach_every_run(monkeypatch):
    import riimpii.mission.loop as loop

    seen = []

    def fake_run(scenario, settings, seed=None):
        seen.append(settings)
        raise RuntimeError("stop here")

    monkeypatch.setattr(loop, "run_mission", fake_run)
    spec = SweepSpec(runs=2, tamp=("ga", "pso"), opp=("de",), preset="paper", n_waypoints=8, **SMALL,
                     tamp_options={"population": 12, "heuristic": 2.0}, opp_options={"max_iter": 3})
    rows = [run_task(task, spec.to_dict()) for task in spec.tasks()]
    assert all(row["error"] == "RuntimeError: stop here" for row in rows)
    assert len(seen) == 4
    for settings in seen:
        assert settings.tamp_options["population"] == 12
        assert settings.tamp_options["heuristic"] == 2.0  # a given option wins over the preset
        assert settings.tamp_options["local_search"] is False and settings.tamp_options["frame"] == "box"
        assert settings.opp_options == {**preset_options("paper", "de", "trajectory"), "max_iter": 3}


@pytest.mark.parametrize(("options", "message"), [
    ({"tamp_options": {"population": 5}}, r"^tamp_options\.population: unknown option for backend 'greedy'"),
    ({"opp_options": {"frame": "box"}}, r"^opp_options\.frame: unknown option for backend 'straight'"),
    ({"tamp_options": {"seed": 1}}, r"^tamp_options\.seed: the mission sets it itself$"),
])
def test_an_option_a_backend_lacks_is_refused_by_the_spec(options, message):
    with pytest.raises(OptionError, match=message):
        SweepSpec(**CHEAP, **options)


# -- rows and stores ----------------------------------------------------------------------


def test_rows_hold_the_new_figures(tmp_path):
    spec = SweepSpec(runs=2, tamp=("greedy",), opp=("straight",), seed=1, n_waypoints=(8, 12),
                     topology="sparse", **SMALL)
    rows = run_sweep(spec, tmp_path, workers=0)
    counts = {task["key"]: task["n_waypoints"] for task in spec.tasks()}
    for row in rows:
        assert row["error"] is None, row["error"]
        assert set(row["violations"]) == set(VIOLATIONS)
        assert all(value >= 0 for value in row["violations"].values())
        assert row["tamp_compute"] + row["opp_compute"] == pytest.approx(row["compute_time"])
        assert row["waypoints"] == counts[row["key"]]
        scenario = generate_mission_scenario(seed=next(t["world_seed"] for t in spec.tasks()
                                                       if t["key"] == row["key"]),
                                             n_waypoints=row["waypoints"], n_tasks=5, topology="sparse")
        assert row["edges"] == len(scenario.edges) < row["waypoints"] * (row["waypoints"] - 1) // 2
        assert 0 <= row["kept_up"] <= row["legs"] and row["replans"] >= 0
        assert row["residual"] == pytest.approx(spec.budget - row["elapsed"])
    table = sweep.summarise(rows, spec.pairings)
    assert table[0]["waypoints"] == float(np.median([row["waypoints"] for row in rows]))


def test_a_store_of_an_earlier_sweep_resumes_with_its_own_worlds(tmp_path):
    """A manifest without the fields added since (depth, topology, options, preset) is the
    default sweep at the earlier waypoint depths: it resumes, and its new rows are those
    that sweep computes."""
    old = {"kind": "montecarlo", "runs": 1, "tamp": ["greedy"], "opp": ["straight"], "seed": 0,
           "n_waypoints": 8, "n_tasks": 5, "budget": 10800.0, "count_compute": False}
    (tmp_path / MANIFEST).write_text(json.dumps(old), encoding="utf-8")
    spec = SweepSpec(runs=1, tamp=("greedy",), opp=("straight",), n_waypoints=8, **SMALL)
    rows = run_sweep(spec, tmp_path, workers=0)
    assert "depth" not in json.loads((tmp_path / MANIFEST).read_text(encoding="utf-8"))
    legacy = {k: v for k, v in old.items() if k != "kind"}
    assert comparable(rows[0]) == comparable(run_task(spec.tasks()[0], legacy))
    at_legacy_depth = {**legacy, "depth": list(LEGACY_DEPTH)}
    assert comparable(rows[0]) == comparable(run_task(spec.tasks()[0], at_legacy_depth))
    assert comparable(rows[0]) != comparable(run_task(spec.tasks()[0], spec.to_dict()))  # Eq. 4 depths


@pytest.mark.parametrize("other", [{"topology": "sparse"}, {"preset": "paper"}, {"n_waypoints": (8, 9)},
                                   {"concurrent_planning": True}, {"depth": (5.0, 60.0)}])
def test_a_resumed_sweep_with_other_settings_is_refused(tmp_path, other):
    base = {"runs": 1, "tamp": ("greedy",), "opp": ("straight",), "n_waypoints": 8, **SMALL}
    run_sweep(SweepSpec(**base), tmp_path, workers=0)
    with pytest.raises(DataError, match="holds a sweep with other arguments"):
        run_sweep(SweepSpec(**{**base, **other}), tmp_path, workers=0)
