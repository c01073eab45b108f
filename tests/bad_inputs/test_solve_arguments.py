"""Bad arguments to ``solve()`` and to the commands: limits, seeds, options, warm starts.

The API cases assert the one-line error naming the argument; the command-line cases
also exit status 2 and leave no output file or folder. Already covered elsewhere: a
time limit or warm start for a backend that takes none, a non-callable callback, a
problem that is not a problem, bad seeds, an unknown backend or one of the wrong kind
and the option vocabulary (``tests/test_api.py``); an unknown option and ``--option``
without ``=`` (``tests/test_cli.py``); bad ``generate`` counts (``tests/test_cli.py``);
bad sweep specs and an unreachable scheduler (``tests/test_montecarlo.py``).
"""

from __future__ import annotations

import pytest

from riimpii import RouteProblem, TrajectoryProblem, solve
from riimpii.errors import BackendError, OptionError, RiimpiiError, SolutionError

ROUTE = RouteProblem(nodes=[[0, 0], [30, 0], [30, 40], [0, 40]], start=0, end=2, budget=40.0, speed=2.0,
                     node_prize=[1, 2, 3, 4])
LEG = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], n_control=2,
                        bounds={"low": [-1000, -3000, 0], "high": [7000, 3000, 100]})

API_CASES = {
    "time_limit_nan": (ROUTE, "ga", {"time_limit": float("nan")}, OptionError,
                       "time_limit: must be a number of seconds > 0, got nan"),
    "time_limit_infinite": (ROUTE, "ga", {"time_limit": float("inf")}, OptionError,
                            "time_limit: must be a number of seconds > 0, got inf"),
    "time_limit_zero": (ROUTE, "ga", {"time_limit": 0}, OptionError,
                        "time_limit: must be a number of seconds > 0, got 0"),
    "time_limit_negative": (ROUTE, "ga", {"time_limit": -1.0}, OptionError,
                            "time_limit: must be a number of seconds > 0, got -1.0"),
    "time_limit_boolean": (ROUTE, "ga", {"time_limit": True}, OptionError,
                           "time_limit: must be a number of seconds > 0, got True"),
    "time_limit_string": (ROUTE, "ga", {"time_limit": "1"}, OptionError,
                          "time_limit: must be a number of seconds > 0, got '1'"),
    "backend_number": (ROUTE, 3, {}, BackendError, "backend: expected a name or a Backend, got int"),
    "option_out_of_range": (ROUTE, "ga", {"population": 0}, OptionError, "population: must be >= 2, got 0"),
    "option_wrong_type": (ROUTE, "ga", {"max_iter": "many"}, OptionError, "max_iter: expected an integer"),
    "option_unknown_choice": (ROUTE, "ga", {"constraints": "magic"}, OptionError,
                              "constraints: must be one of "),
    "warm_start_node_out_of_range": (ROUTE, "ga", {"warm_start": {"route": [0, 9, 2]}}, SolutionError,
                                     "route[1]: node 9 out of range 0..3"),
    "warm_start_of_the_other_kind": (LEG, "de", {"warm_start": {"route": [0, 1]}}, SolutionError,
                                     "solution.route: unknown field"),
    "warm_start_outside_bounds": (LEG, "de", {"warm_start": {"control_points": [[3000, 0, 20],
                                                                               [9000, 0, 20]]}},
                                  SolutionError, "control_points[1]: point lies outside bounds"),
    "warm_start_not_finite": (LEG, "de", {"warm_start": {"control_points": [[3000, 0, float("nan")]]}},
                              SolutionError, "control_points: must be finite"),
}


@pytest.mark.parametrize(("problem", "backend", "arguments", "error", "message"),
                         [pytest.param(*case, id=name) for name, case in API_CASES.items()])
def test_bad_solve_argument(problem, backend, arguments, error, message):
    with pytest.raises(error) as raised:
        solve(problem, backend, **arguments)
    assert str(raised.value).startswith(message), str(raised.value)
    assert "\n" not in str(raised.value)


def test_catalogue_arguments_are_fine_once_corrected():
    """The problems and backends above solve: each case fails for its argument only."""
    assert solve(ROUTE, "ga", seed=0, time_limit=5.0, max_iter=2).status == "feasible"
    assert solve(LEG, "de", seed=0, max_iter=2, warm_start={"control_points": [[2000, 0, 20],
                                                                               [4000, 0, 20]]})


CLI_CASES = {
    "time_limit_nan": (("solve", "{route}", "--backend", "ga", "--time-limit", "nan", "-o", "{out}/r.json"),
                       "time_limit: must be a number of seconds > 0, got nan"),
    "time_limit_negative": (("solve", "{route}", "--backend", "ga", "--time-limit", "-1",
                             "-o", "{out}/r.json"),
                            "time_limit: must be a number of seconds > 0, got -1.0"),
    "time_limit_not_a_number": (("solve", "{route}", "--backend", "ga", "--time-limit", "soon"),
                                "argument --time-limit: invalid float value: 'soon'"),
    "seed_negative": (("solve", "{route}", "--seed", "-1", "-o", "{out}/r.json"),
                      "seed: expected a non-negative int"),
    "seed_fractional": (("solve", "{route}", "--seed", "1.5"), "argument --seed: invalid int value: '1.5'"),
    "option_out_of_range": (("solve", "{route}", "--backend", "ga", "--option", "population=0",
                             "-o", "{out}/r.json"), "population: must be >= 2, got 0"),
    "option_not_an_integer": (("solve", "{route}", "--backend", "ga", "--option", "population=1e9"),
                              "population: expected an integer, got '1e9'"),
    "option_without_a_name": (("solve", "{route}", "--option", "=5"),
                              "--option: expected KEY=VALUE, got '=5'"),
    "backend_empty": (("solve", "{route}", "--backend", "", "-o", "{out}/r.json"),
                      "backend: unknown backend ''"),
    "backend_of_the_other_kind": (("solve", "{route}", "--backend", "straight", "-o", "{out}/r.json"),
                                  "backend 'straight': cannot solve route problems"),
    "problem_is_a_folder": (("solve", "{out}", "-o", "{out}/r.json"), "{out}: cannot read"),
    "generate_budget_nan": (("generate", "route", "--budget", "nan", "-o", "{out}/g.json"),
                            "budget: must be finite"),
    "generate_budget_negative": (("generate", "route", "--budget", "-5", "-o", "{out}/g.json"),
                                 "budget: must be > 0, got -5"),
    "mission_budget_nan": (("mission", "--budget", "nan", "--out", "{out}/mission"),
                           "budget: must be finite"),
    "mission_tamp_option_out_of_range": (("mission", "--tamp", "ga", "--tamp-option", "population=0",
                                          "--out", "{out}/mission"), "population: must be >= 2, got 0"),
    "mission_opp_of_the_other_kind": (("mission", "--opp", "greedy", "--out", "{out}/mission"),
                                      "backend 'greedy': cannot solve trajectory problems"),
    # found by this suite: a sweep with a bad budget ran every mission only to record its error
    "montecarlo_budget_negative": (("montecarlo", "--runs", "1", "--tamp", "greedy", "--opp", "straight",
                                    "--budget", "-5", "--out", "{out}/sweep"), "budget: must be > 0, got -5"),
    "montecarlo_budget_nan": (("montecarlo", "--runs", "1", "--tamp", "greedy", "--opp", "straight",
                               "--budget", "nan", "--out", "{out}/sweep"), "budget: must be finite"),
}


@pytest.mark.parametrize(("argv", "message"),
                         [pytest.param(*case, id=name) for name, case in CLI_CASES.items()])
def test_bad_command_argument(argv, message, cli, tmp_path):
    route = cli.problem("route", {})
    names = {"route": route, "out": tmp_path}
    cli.fails_cleanly(message.format(**names), *(a.format(**names) for a in argv))


def test_sweep_spec_refuses_a_bad_budget_before_writing(tmp_path):
    from riimpii.mission.sweep import SweepSpec

    for budget in (0.0, -5.0, float("inf")):
        with pytest.raises(RiimpiiError, match=r"^budget: must be"):
            SweepSpec(runs=1, tamp=("greedy",), opp=("straight",), budget=budget)
