"""The ``riimpii`` command line.

Every error a user can cause prints one line ``riimpii: error: <field>: <reason>`` on
standard error and exits with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from riimpii import io
from riimpii.api import solve
from riimpii.errors import DataError, OptionError, ProblemError, RiimpiiError
from riimpii.mission.scenario import MAX_WAYPOINTS, TOPOLOGIES
from riimpii.models.generators import TASK_LAYOUTS
from riimpii.options import option_docs
from riimpii.problems import files
from riimpii.problems.geo import add_lonlat
from riimpii.registry import backends, get_backend, is_installed
from riimpii.result import json_safe
from riimpii.validation import unique

EXIT_USAGE = 2


def _count(minimum: int):
    """An argparse type: an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


def _waypoint_count(text: str) -> int | tuple[int, int]:
    """An argparse type: ``N`` or ``LOW-HIGH`` waypoints, each in 2..MAX_WAYPOINTS."""
    low, sep, high = text.partition("-")
    try:
        counts = [int(low)] + ([int(high)] if sep else [])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or LOW-HIGH (integers), got {text!r}") from None
    if any(not 2 <= count <= MAX_WAYPOINTS for count in counts):
        raise argparse.ArgumentTypeError(f"each count must lie in 2..{MAX_WAYPOINTS}, got {text!r}")
    if len(counts) == 1:
        return counts[0]
    if counts[0] > counts[1]:
        raise argparse.ArgumentTypeError(f"LOW must not exceed HIGH, got {text!r}")
    return counts[0], counts[1]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, as argparse does
        self.exit(EXIT_USAGE, f"riimpii: error: {message}\n")


PROBLEM_HELP = "problem file: riimpii JSON, OPLib .oplib, or Tsiligirides/Chao .txt"
REGION_HELP = ("draw the world in this lon/lat window (degrees, 1-200 km a side) on GSHHG's coast "
               "instead of the Whitsunday window")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="riimpii", description="AUV mission and path planning (R^II MP^II).")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    listing = commands.add_parser("backends", help="list the backends, or one backend's options")
    listing.add_argument("name", nargs="?", help="show this backend's capabilities and options")
    listing.set_defaults(run=_backends)

    generate = commands.add_parser("generate", help="write a paper-style problem file")
    generate.add_argument("kind", choices=("route", "trajectory", "mission"))
    generate.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    generate.add_argument("--nodes", type=_count(2), default=40, help="route, mission: number of waypoints")
    generate.add_argument("--tasks", type=_count(0), default=30,
                          help="route, mission: number of tasks on edges")
    generate.add_argument("--budget", type=float, default=None,
                          help="route: time budget T_tau in s (default: the paper's 34,200)")
    generate.add_argument("--objective", choices=("prize", "paper"), default="prize")
    generate.add_argument("--task-edges", choices=TASK_LAYOUTS, default="nearest",
                          help="route, mission: tasks between near neighbours (nearest, the default) "
                               "or on any edge of the waypoint graph (any)")
    generate.add_argument("--vortices", type=_count(0), default=None,
                          help="trajectory: number of Lamb vortices (default: 5-10 at random)")
    generate.add_argument("--obstacles", type=_count(0), default=None,
                          help="trajectory: number of obstacles (default: 3-6 at random)")
    generate.add_argument("--max-current", type=float, default=None, metavar="M/S",
                          help="trajectory, mission: cap on the vortex field's speed in the window "
                               "(default 0.8; inf: the raw superposition)")
    generate.add_argument("--region", default=None, metavar="LON0,LAT0,LON1,LAT1",
                          help=REGION_HELP)
    generate.add_argument("-o", "--output", required=True, type=Path, help="problem file to write")
    generate.set_defaults(run=_generate)

    solver = commands.add_parser("solve", help="solve a problem file with a backend")
    solver.add_argument("problem", type=Path, help=PROBLEM_HELP)
    solver.add_argument("--backend", default=None, help="backend name (default: the kind's default)")
    solver.add_argument("--seed", type=int, default=None)
    solver.add_argument("--time-limit", type=float, default=None, help="seconds")
    solver.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                        help="a backend option (repeatable); see 'riimpii backends NAME'")
    solver.add_argument("--json", action="store_true", help="print the result as JSON")
    solver.add_argument("-o", "--output", type=Path, help="write the result JSON here")
    solver.set_defaults(run=_solve)

    evaluate = commands.add_parser("evaluate", help="evaluate a solution (or a result file)")
    evaluate.add_argument("problem", type=Path, help=PROBLEM_HELP)
    evaluate.add_argument("solution", type=Path, help="solution, result, or OPLib solution (.sol) file")
    evaluate.add_argument("--json", action="store_true",
                          help="print the result object as JSON (status, solution, evaluation, objective)")
    evaluate.add_argument("--evaluation-only", action="store_true",
                          help="print only the evaluation object as JSON")
    evaluate.set_defaults(run=_evaluate)

    plot = commands.add_parser("plot", help="draw a problem and a result")
    plot.add_argument("problem", type=Path, help=PROBLEM_HELP)
    plot.add_argument("result", type=Path, nargs="?", help="result, solution or OPLib .sol file")
    plot.add_argument("--land", default=None,
                      help="route plots: draw this land under the graph (e.g. 'whitsunday')")
    plot.add_argument("--state", action="store_true",
                      help="trajectory plots: draw the vehicle's surge, sway, yaw rate and depth over "
                           "the flight time against their limits (the paper's Fig. 9) instead of the map")
    plot.add_argument("-o", "--output", required=True, type=Path, help="figure file (.png, .pdf, .svg)")
    plot.set_defaults(run=_plot)

    export = commands.add_parser("export", help="write a mission report or a result as GeoJSON (RFC 7946)")
    export.add_argument("source", type=Path, metavar="REPORT_OR_RESULT",
                        help="report.json (or the folder 'riimpii mission --out' wrote), or a result "
                             "of a problem given in lon/lat")
    export.add_argument("--geojson", type=Path, required=True, metavar="FILE", help="GeoJSON file to write")
    export.set_defaults(run=_export)

    mission = commands.add_parser(
        "mission", help="fly the closed-loop R^II MP^II mission (default: the embedded scenario)")
    world = mission.add_mutually_exclusive_group()
    world.add_argument("--scenario", type=Path, default=None,
                       help="scenario file ('riimpii generate mission'); default: the embedded one")
    world.add_argument("--world", type=int, default=None, metavar="SEED",
                       help="draw a fresh paper-style world from this seed instead")
    mission.add_argument("--region", default=None, metavar="LON0,LAT0,LON1,LAT1",
                         help=REGION_HELP + " (the world's seed: --world, default 1)")
    mission.add_argument("--seed", type=int, default=1, help="planners' seed (default 1)")
    mission.add_argument("--tamp", default=None, help="route backend (default: ga, else greedy)")
    mission.add_argument("--opp", default=None, help="trajectory backend (default: de, else straight)")
    mission.add_argument("--tamp-option", action="append", default=[], metavar="KEY=VALUE")
    mission.add_argument("--opp-option", action="append", default=[], metavar="KEY=VALUE")
    mission.add_argument("--budget", type=float, default=None, help="mission time T_total, s (10,800)")
    mission.add_argument("--no-compute-time", action="store_true",
                         help="do not add planning time to the clock (exactly reproducible runs)")
    mission.add_argument("--out", type=Path, default=Path("riimpii-mission"), help="output folder")
    mission.add_argument("--json", action="store_true", help="print report.json to standard output")
    mission.add_argument("--quiet", action="store_true", help="no progress lines")
    mission.set_defaults(run=_mission)

    sweep = commands.add_parser("montecarlo", help="Monte Carlo sweep of missions over TAMP x OPP pairings")
    sweep.add_argument("--runs", type=_count(1), default=150, help="worlds per pairing (default 150)")
    sweep.add_argument("--tamp", default="ga,pso,aco,bbo", help="comma-separated route backends")
    sweep.add_argument("--opp", default="pso,bbo,de,fa", help="comma-separated trajectory backends")
    sweep.add_argument("--seed", type=int, default=0, help="root seed of the sweep (default 0)")
    sweep.add_argument("--waypoints", type=_waypoint_count, default=40, metavar="N|LOW-HIGH",
                       help="waypoints per world, or a range drawn per run (the paper: 30-50)")
    sweep.add_argument("--topology", choices=TOPOLOGIES, default="complete",
                       help="the waypoint graph: complete, a random connected subgraph (sparse), "
                            "or either drawn per run (varied, the paper's)")
    sweep.add_argument("--tasks", type=_count(0), default=30)
    sweep.add_argument("--budget", type=float, default=10_800.0)
    sweep.add_argument("--no-compute-time", action="store_true",
                       help="do not add planning time to the mission clock (reproducible rows)")
    sweep.add_argument("--concurrent-planning", action="store_true",
                       help="OPP plans each leg while the vehicle flies the one before")
    sweep.add_argument("--preset", choices=("paper",), default=None,
                       help="planner variants: paper (the literal ones); default: the tuned defaults")
    sweep.add_argument("--tamp-option", action="append", default=[], metavar="KEY=VALUE",
                       help="an option of every TAMP backend (repeatable; over the preset's)")
    sweep.add_argument("--opp-option", action="append", default=[], metavar="KEY=VALUE",
                       help="an option of every OPP backend (repeatable; over the preset's)")
    where = sweep.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_count(1), default=None, help="local worker processes")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="address of a trusted Dask distributed scheduler, e.g. tcp://host:8786 "
                            "(Dask sends pickles: whoever runs it can run code here)")
    where.add_argument("--dask", type=_count(1), default=None, metavar="N",
                       help="start a local Dask cluster of N worker processes")
    sweep.add_argument("--out", type=Path, required=True, help="folder of the store (resumable)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(run=_montecarlo)

    warm = commands.add_parser(
        "warmup", help="compile the planners' kernels into numba's cache (once, after installing)")
    warm.add_argument("--tamp", default="ga,pso,aco,bbo", help="comma-separated route backends")
    warm.add_argument("--opp", default="de,pso,bbo,fa", help="comma-separated trajectory backends")
    warm.set_defaults(run=_warmup)

    repro = commands.add_parser(
        "reproduce", help="rerun the paper's Section 4 and write its figures beside the paper's values")
    repro.add_argument("--out", type=Path, required=True, help="output folder (resumed when run again)")
    repro.add_argument("--quick", action="store_true",
                       help="a small version: few runs, small budgets, two by two pairings (minutes)")
    repro.add_argument("--seed", type=_count(0), default=0, help="root seed (default 0)")
    repro.add_argument("--workers", type=_count(0), default=0,
                       help="worker processes (default 0: this process)")
    repro.add_argument("--quiet", action="store_true", help="no progress lines")
    repro.set_defaults(run=_reproduce)

    _add_bench(commands)

    demo = commands.add_parser("demo", help="solve the embedded default scenario and draw it")
    demo.add_argument("--out", type=Path, default=Path("riimpii-demo"), help="output folder")
    demo.add_argument("--seed", type=int, default=1)
    demo.set_defaults(run=_demo)
    return parser


BENCH_DEFAULTS = {
    "route": ("tsiligirides", "ga,pso,aco,bbo,cpsat,routing"),
    "path": ("zermelo", "pso,bbo,de,fa,casadi,ompl-rrtstar,lattice"),
}


def _add_bench(commands: Any) -> None:
    """The ``bench`` command: ``route``, ``path``, ``engine``, ``mission``, ``sweep`` and ``report``."""
    bench = commands.add_parser("bench", help="benchmark backends side by side on standard suites")
    kinds = bench.add_subparsers(dest="bench", required=True, parser_class=_Parser)
    for command, (suite, chosen) in BENCH_DEFAULTS.items():
        what = "route (orienteering)" if command == "route" else "path (trajectory)"
        sub = kinds.add_parser(command, help=f"{what} backends on a suite or on problem files")
        sub.add_argument("--suite", nargs="+", default=[suite], metavar="NAME|FILE",
                         help=f"a suite name or problem files (default {suite})")
        sub.add_argument("--backends", default=chosen, help=f"comma-separated backends (default {chosen})")
        sub.add_argument("--runs", type=_count(1), default=5,
                         help="runs of each stochastic backend (default 5; deterministic ones run once)")
        sub.add_argument("--time-limit", type=float, default=60.0,
                         help="seconds per run, for backends that take a time limit (default 60)")
        sub.add_argument("--seed", type=_count(0), default=0, help="root seed of the run seeds (default 0)")
        sub.add_argument("--instances", default=None, metavar="GLOB[,GLOB]",
                         help="only the instances whose name matches one of these patterns")
        sub.add_argument("--out", type=Path, required=True, help="output folder (reused when run again)")
        sub.add_argument("--quiet", action="store_true", help="no progress bar")
        sub.set_defaults(run=_bench_suite, bench_command=command)

    engine = kinds.add_parser(
        "engine", help="the metaheuristic engine against a plain numpy loop, and mealpy, pymoo, pygmo")
    engine.add_argument("--repeats", type=_count(1), default=15,
                        help="timed repeats against the plain loop (default 15)")
    engine.add_argument("--population", type=_count(4), default=50)
    engine.add_argument("--dimension", type=_count(1), default=24, help="of the plain loop's sphere cost")
    engine.add_argument("--generations", type=_count(1), default=100)
    engine.add_argument("--seeds", type=_count(1), default=5,
                        help="seeds of every algorithm against the peers (default 5)")
    engine.add_argument("--peers-python", type=Path, default=None, metavar="PATH",
                        help="an interpreter that has the peers this one lacks (mealpy needs numpy <= 1.26)")
    engine.add_argument("--out", type=Path, default=None,
                        help="also write the figures to this JSON file (for 'riimpii bench report')")
    engine.set_defaults(run=_bench_engine)

    _add_bench_throughput(kinds)

    report = kinds.add_parser("report", help="a Markdown page from stored bench folders")
    report.add_argument("folders", type=Path, nargs="+",
                        help="folders written by 'riimpii bench route|path|mission|sweep'")
    report.add_argument("-o", "--output", type=Path, required=True, help="Markdown file to write")
    report.set_defaults(run=_bench_report)


def _add_bench_throughput(kinds: Any) -> None:
    """``bench mission`` and ``bench sweep``: where the time of a mission and of a sweep goes."""
    mission = kinds.add_parser(
        "mission", help="the time per part of the default mission and generated worlds, against a reference")
    mission.add_argument("--worlds", default="default,1,2", metavar="default|SEED[,...]",
                         help="'default' (the embedded mission) and world seeds (default default,1,2)")
    mission.add_argument("--repeats", type=_count(0), default=3,
                         help="runs of each world timed after its first (default 3)")
    mission.add_argument("--seed", type=int, default=1, help="planners' seed, every run (default 1)")
    sweep = kinds.add_parser(
        "sweep", help="a small Monte Carlo sweep on 1 and 2 workers, projected to the 150 x 16 study")
    sweep.add_argument("--runs", type=_count(1), default=2, help="worlds per pairing (default 2)")
    sweep.add_argument("--workers", default="1,2", metavar="N[,N]",
                       help="worker counts, one sweep each (0: in this process; default 1,2)")
    sweep.add_argument("--seed", type=int, default=0, help="root seed of the sweep (default 0)")
    for sub, tamp, opp in ((mission, None, None), (sweep, "ga,pso", "de,pso")):
        many = "comma-separated " if tamp else ""
        sub.add_argument("--tamp", default=tamp,
                         help=f"{many}route backends (default {tamp or 'ga, else greedy'})")
        sub.add_argument("--opp", default=opp,
                         help=f"{many}trajectory backends (default {opp or 'de, else straight'})")
        sub.add_argument("--tamp-option", action="append", default=[], metavar="KEY=VALUE")
        sub.add_argument("--opp-option", action="append", default=[], metavar="KEY=VALUE")
        sub.add_argument("--waypoints", type=_count(2), default=40, help="waypoints of a generated world")
        sub.add_argument("--tasks", type=_count(0), default=30, help="tasks of a generated world")
        sub.add_argument("--no-startup", action="store_true",
                         help="leave out the start-up measured in a fresh interpreter")
        sub.add_argument("--out", type=Path, required=True, help="output folder (reused when run again)")
        sub.add_argument("--quiet", action="store_true", help="no progress bar")
    mission.set_defaults(run=_bench_mission)
    sweep.set_defaults(run=_bench_sweep)


def _bench_mission(args: argparse.Namespace) -> int:
    import contextlib

    from riimpii.bench import throughput
    from riimpii.mission.loop import OPP_PREFERENCE, TAMP_PREFERENCE, default_backend

    tamp = args.tamp or default_backend(TAMP_PREFERENCE)
    opp = args.opp or default_backend(OPP_PREFERENCE)
    bench = throughput.MissionBench(
        worlds=throughput.parse_worlds(args.worlds, args.waypoints, args.tasks), repeats=args.repeats,
        tamp=tamp, opp=opp, seed=args.seed, startup=not args.no_startup,
        tamp_options=_typed_options(tamp, "route", _parse_options(args.tamp_option, "--tamp-option")),
        opp_options=_typed_options(opp, "trajectory", _parse_options(args.opp_option, "--opp-option")))
    with contextlib.ExitStack() as stack:
        bar = None if args.quiet else stack.enter_context(_progress_bar("run"))
        document = throughput.mission_benchmark(bench, args.out, progress=bar, command_line=args.command_line)
    print(throughput.text(document))
    print(f"wrote {args.out}/runs.jsonl, results.json")
    return 0


def _bench_sweep(args: argparse.Namespace) -> int:
    import contextlib

    from riimpii.bench import throughput
    from riimpii.mission import sweep

    workers = []
    for word in args.workers.split(","):
        try:
            workers.append(_count(0)(word.strip()))
        except argparse.ArgumentTypeError as error:
            raise DataError(f"--workers: {error}") from None
    unique(workers, "--workers", DataError)
    tamp, opp = tuple(_names(args.tamp, "--tamp")), tuple(_names(args.opp, "--opp"))
    spec = sweep.SweepSpec(
        runs=args.runs, tamp=tamp, opp=opp, seed=args.seed, n_waypoints=args.waypoints, n_tasks=args.tasks,
        tamp_options=_sweep_options(tamp, "route", args.tamp_option, "--tamp-option"),
        opp_options=_sweep_options(opp, "trajectory", args.opp_option, "--opp-option"))
    with contextlib.ExitStack() as stack:
        bar = None if args.quiet else stack.enter_context(_progress_bar("sweep"))
        document = throughput.sweep_benchmark(spec, workers, args.out, startup_world=not args.no_startup,
                                              progress=bar, command_line=args.command_line)
    print(throughput.text(document))
    print(f"wrote {args.out}/runs.jsonl, results.json")
    return 0


def _one_line_warning(message: Warning | str, category: type[Warning], *_: object, **__: object) -> None:
    """Warnings on the command line are one line each, like its errors."""
    print(f"riimpii: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as stop:  # --help, or a usage error already printed on one line
        return int(stop.code or 0)
    args.command_line = shlex.join(["riimpii", *map(str, sys.argv[1:] if argv is None else argv)])
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning
            return args.run(args) or 0
    except RiimpiiError as error:
        print(f"riimpii: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as error:
        print(f"riimpii: error: {error.filename or ''}: {error.strerror or error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("riimpii: interrupted", file=sys.stderr)
        return 130


def _backends(args: argparse.Namespace) -> int:
    if args.name is None:
        registry = backends()
        width = max(map(len, registry))
        for name, backend in registry.items():
            kinds = ",".join(sorted(backend.capabilities.problem_kinds))
            state = "" if is_installed(backend) else f"  [needs riimpii[{backend.capabilities.extra}]]"
            print(f"{name:<{width}}  {kinds:<16}  {backend.summary}{state}")
        return 0
    registry = backends()
    backend = registry.get(args.name)
    if backend is None:
        get_backend(args.name, "route")  # raises the standard unknown-backend error
    capabilities = backend.capabilities
    print(f"{backend.name}: {backend.summary}")
    print(f"  problem kinds: {', '.join(sorted(capabilities.problem_kinds))}")
    for flag in ("is_exact", "is_stochastic", "supports_time_limit", "supports_warm_start",
                 "can_prove_infeasible"):
        print(f"  {flag}: {getattr(capabilities, flag)}")
    docs = option_docs(backend.Options)
    print("  options:" if docs else "  options: none")
    for name, kind, default, doc in docs:
        print(f"    {name} ({kind}, default {default!r}): {doc}")
    return 0


def _region_window(text: str | None):
    """The ``--region`` window, or ``None`` without one."""
    if text is None:
        return None
    from riimpii.models.region import RegionWindow, parse_region

    return RegionWindow(parse_region(text, "--region"))


def _generate(args: argparse.Namespace) -> int:
    from riimpii.problems import scenarios

    window = _region_window(args.region)
    if args.kind == "mission":
        from riimpii.mission.scenario import MISSION_BUDGET, generate_mission_scenario

        scenario = generate_mission_scenario(
            seed=args.seed, n_waypoints=args.nodes, n_tasks=args.tasks,
            budget=MISSION_BUDGET if args.budget is None else args.budget,
            n_vortices=args.vortices, n_obstacles=args.obstacles, max_current=args.max_current,
            task_edges=args.task_edges, window=window)
        io.write_json(args.output, scenario.to_dict())
        print(f"wrote {args.output}")
        return 0
    if args.kind == "route":
        problem = scenarios.paper_route_problem(
            seed=args.seed, n_nodes=args.nodes, n_tasks=args.tasks, budget=args.budget,
            objective=args.objective, task_edges=args.task_edges, window=window)
    else:
        problem = scenarios.paper_trajectory_problem(
            seed=args.seed, n_vortices=args.vortices, n_obstacles=args.obstacles,
            max_current=args.max_current, window=window)
    files.save_problem(problem, args.output)
    print(f"wrote {args.output}")
    return 0


def _check_output_folder(path: Path, flag: str = "--out") -> None:
    """Refuse, before any work, an output folder that is a file or cannot be made.

    The folder itself is made only when the first output is written, so a command
    that fails leaves none behind.
    """
    import os

    if path.exists() and not path.is_dir():
        raise DataError(f"{flag}: '{path}' is a file, not a folder")
    existing = next(folder for folder in (path, *path.parents) if folder.exists())
    if not existing.is_dir():
        raise DataError(f"{flag}: cannot make '{path}': '{existing}' is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise DataError(f"{flag}: cannot make '{path}': no permission to write in '{existing}'")


def _parse_options(pairs: Sequence[str], flag: str = "--option") -> dict[str, str]:
    options = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise DataError(f"{flag}: expected KEY=VALUE, got {pair!r}")
        options[key] = value
    return options


def _refuse_overwriting_inputs(output: Path | None, *inputs: Path | None) -> None:
    """Refuse ``-o`` naming one of the command's input files (a link or another name included)."""
    for source in inputs:
        if output is not None and source is not None and _same_file(output, source):
            raise DataError(f"-o: {output} is the input file {source}; choose another output")


def _same_file(first: Path, second: Path) -> bool:
    try:
        return first.samefile(second)
    except OSError:  # either is missing or unreadable: not the same existing file
        return False


def _solve(args: argparse.Namespace) -> int:
    _refuse_overwriting_inputs(args.output, args.problem)
    problem = files.load_problem(args.problem)
    result = solve(problem, args.backend, seed=args.seed, time_limit=args.time_limit,
                   options_from_strings=True, **_parse_options(args.option))
    if args.output is not None:
        io.write_json(args.output, result.to_dict())
    if args.json:
        print(io.dumps(result.to_dict()))
    else:
        print(result.summary())
        if args.output is not None:
            print(f"wrote {args.output}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    problem = files.load_problem(args.problem)
    solution = files.load_solution(args.solution)
    evaluation = add_lonlat(problem, problem.evaluate(solution))
    if args.evaluation_only:
        print(io.dumps(evaluation))
    elif args.json:
        print(io.dumps(_evaluated_result(problem, solution, evaluation)))
    else:
        shown = {k: v for k, v in evaluation.items()
                 if k not in ("samples", "route", "samples_lonlat", "waypoints_lonlat")}
        for key, value in json_safe(shown).items():
            print(f"{key:<11} {value}")
    return 0


def _evaluated_result(problem: Any, solution: Any, evaluation: dict[str, Any]) -> dict[str, Any]:
    """What ``riimpii evaluate --json`` prints: the result object without the search fields.

    FORMATS.md's result less ``stop_reason``, ``seed``, ``wall_time``, ``n_evals``,
    ``bound`` and ``gap`` (no search ran, nothing was proven). ``status`` is
    ``"feasible"`` for a feasible solution and ``"unknown"`` otherwise (one solution
    proves nothing about the problem); ``backend`` is ``null`` (no backend ran).
    """
    return {
        "status": "feasible" if evaluation["feasible"] else "unknown",
        "backend": None,
        "problem_kind": problem.kind,
        "solution": solution,
        "evaluation": evaluation,
        "objective": evaluation["objective"],
    }


def _plot(args: argparse.Namespace) -> int:
    from riimpii import plotting
    from riimpii.models.land import LandMask

    _refuse_overwriting_inputs(args.output, args.problem, args.result)
    problem = files.load_problem(args.problem)
    solution = None if args.result is None else files.load_solution(args.result)
    land = None if args.land is None else LandMask.from_dict(args.land)
    if args.state:
        if problem.kind != "trajectory":
            raise DataError(f"--state: draws a trajectory's vehicle state, not a {problem.kind} problem's")
        if solution is None:
            raise DataError("--state: needs a RESULT (or solution) to draw")
        figure = plotting.plot_vehicle_state(problem, solution)
    else:
        figure = plotting.plot_problem(problem, solution, land=land)
    plotting.save_figure(figure, args.output)
    print(f"wrote {args.output}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from riimpii.export import export_geojson

    _refuse_overwriting_inputs(args.geojson, args.source, args.source / "report.json")
    export_geojson(args.source, args.geojson)
    print(f"wrote {args.geojson}")
    return 0


def _mission(args: argparse.Namespace) -> int:
    import dataclasses

    from riimpii import plotting
    from riimpii.mission.loop import MissionSettings, run_mission
    from riimpii.mission.scenario import (
        MissionScenario,
        default_mission_scenario,
        generate_mission_scenario,
    )

    _check_output_folder(args.out)
    if args.region is not None and args.scenario is not None:
        raise ProblemError("--region: a scenario file names its own map; give one or the other")
    if args.scenario is not None:
        scenario = MissionScenario.from_dict(io.read_json(args.scenario), base_dir=args.scenario.parent)
    elif args.region is not None:
        scenario = generate_mission_scenario(seed=1 if args.world is None else args.world,
                                             window=_region_window(args.region))
    elif args.world is not None:
        scenario = generate_mission_scenario(seed=args.world)
    else:
        scenario = default_mission_scenario()
    if args.budget is not None:
        scenario = dataclasses.replace(scenario, budget=args.budget)
    settings = MissionSettings(tamp=args.tamp, opp=args.opp,
                               count_compute=not args.no_compute_time).resolved()
    settings = dataclasses.replace(
        settings,
        tamp_options=_typed_options(settings.tamp, "route",
                                    _parse_options(args.tamp_option, "--tamp-option")),
        opp_options=_typed_options(settings.opp, "trajectory",
                                   _parse_options(args.opp_option, "--opp-option")),
    )
    progress = None if args.quiet or args.json else (lambda line: print(line, file=sys.stderr))
    report = run_mission(scenario, settings, seed=args.seed, progress=progress)
    out: Path = args.out
    io.write_json(out / "report.json", report.to_dict())
    if report.legs:
        plotting.save_figure(plotting.plot_mission_map(report), out / "map.png")
        plotting.save_figure(plotting.plot_mission_timing(report), out / "timing.png")
        plotting.save_figure(plotting.plot_mission_costs(report), out / "costs.png")
    if args.json:
        print(io.dumps(report.to_dict()))
    else:
        print(report.summary())
        print(f"wrote {out}/report.json" + (", map.png, timing.png, costs.png" if report.legs else ""))
    return 0


def _montecarlo(args: argparse.Namespace) -> int:
    import contextlib

    from riimpii import plotting
    from riimpii.mission import sweep as montecarlo

    _check_output_folder(args.out)
    tamp, opp = tuple(_names(args.tamp, "--tamp")), tuple(_names(args.opp, "--opp"))
    spec = montecarlo.SweepSpec(
        runs=args.runs, tamp=tamp, opp=opp, seed=args.seed, n_waypoints=args.waypoints,
        n_tasks=args.tasks, budget=args.budget, count_compute=not args.no_compute_time,
        topology=args.topology, preset=args.preset, concurrent_planning=args.concurrent_planning,
        tamp_options=_sweep_options(tamp, "route", args.tamp_option, "--tamp-option"),
        opp_options=_sweep_options(opp, "trajectory", args.opp_option, "--opp-option"))
    with contextlib.ExitStack() as stack:
        executor = None
        if args.scheduler is not None or args.dask is not None:
            executor = stack.enter_context(_dask_executor(args.scheduler, args.dask))
        bar = None if args.quiet else stack.enter_context(_progress_bar())
        rows = montecarlo.run_sweep(spec, args.out, workers=args.workers or 1, executor=executor,
                                    progress=bar)
    table = montecarlo.summarise(rows, spec.pairings)
    text = montecarlo.summary_text(table)
    io.write_text(args.out / "summary.txt", text + "\n")
    io.write_json(args.out / "summary.json", table)
    plotting.save_figure(plotting.plot_sweep(rows, spec.pairings), args.out / "boxplots.png")
    print(text)
    print(f"wrote {args.out}/runs.jsonl, summary.txt, summary.json, boxplots.png")
    return 0


def _warmup(args: argparse.Namespace) -> int:
    """Rehearse each backend once on the default mission world, so that its kernels are in
    the cache: the list that is longer sets the number of pairings, the other cycles."""
    from riimpii import _numba_cache
    from riimpii.mission.warmup import warm_cache

    tamp, opp = _names(args.tamp, "--tamp"), _names(args.opp, "--opp")
    count = max(len(tamp), len(opp))
    pairings = [(tamp[i % len(tamp)], opp[i % len(opp)]) for i in range(count)]
    for route, path, seconds in warm_cache(pairings):
        print(f"{route} + {path}: {seconds:.1f} s")
    print(f"numba cache: {_numba_cache.CACHE_DIR or 'numba default'}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    import dataclasses

    from riimpii.bench import reproduce

    _check_output_folder(args.out)
    config = dataclasses.replace(reproduce.QUICK if args.quick else reproduce.FULL, seed=args.seed)
    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr))
    done = reproduce.reproduce(config, args.out, workers=args.workers, progress=progress)
    print(reproduce.summary_text(done.tables))
    print(f"ran {done.ran} tasks in {done.wall_time:.0f} s; wrote {args.out}/report.md, report.html, "
          f"report.json and {reproduce.FIGURE_FOLDER}/")
    return 0


def _sweep_options(names: Sequence[str], kind: str, pairs: Sequence[str], flag: str) -> dict[str, object]:
    """``flag``'s options, converted and checked against every one of the ``kind`` backends
    ``names`` (each run gets them): an option one of them lacks is an error naming ``flag``."""
    given = _parse_options(pairs, flag)
    typed: dict[str, object] = {}
    for name in names if given else ():
        try:
            typed = _typed_options(name, kind, given) | typed
        except OptionError as error:
            raise OptionError(f"{flag}: {error}") from None
    return typed


def _names(text: str, flag: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise DataError(f"{flag}: give at least one backend name")
    unique(names, flag, DataError)
    return names


def _dask_executor(address: str | None, workers: int | None):
    """A context manager giving a Dask executor: a scheduler's, or a local cluster's."""
    import contextlib

    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise DataError("--scheduler/--dask: needs dask distributed; pip install 'riimpii[dask]'") from None
    if address is not None:
        _check_scheduler_address(address)

    @contextlib.contextmanager
    def executor():
        with contextlib.ExitStack() as stack:
            if address is not None:
                try:
                    client = stack.enter_context(Client(address, timeout="5s"))
                except OSError as error:
                    raise DataError(f"--scheduler: cannot reach {address}: {error}") from None
                except (ValueError, TypeError) as error:
                    _bad_scheduler_address(address, error)
            else:
                from riimpii.runstore import THREAD_VARIABLES

                cluster = stack.enter_context(LocalCluster(  # one thread per worker, as in process_pool
                    n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                    env={name: "1" for name in THREAD_VARIABLES}))
                client = stack.enter_context(Client(cluster))
            yield client.get_executor()

    return executor()


def _check_scheduler_address(address: str) -> None:
    """Parse a scheduler address the way Dask will, before any client is made.

    A failed ``Client(...)`` has already made itself dask's default scheduler, which
    breaks later dask work in the same process, so a malformed address is refused here.
    ``inproc://`` names a scheduler inside one process, which another process cannot join.
    """
    from distributed.comm.addressing import parse_address
    from distributed.comm.registry import get_backend

    try:
        scheme, location = parse_address(address)
        if scheme == "inproc":
            raise ValueError("inproc:// names a scheduler inside another process; give its tcp:// address")
        get_backend(scheme).get_address_host_port(location)
    except (ValueError, TypeError, NotImplementedError, ImportError) as error:
        _bad_scheduler_address(address, error)


def _bad_scheduler_address(address: str, error: Exception) -> NoReturn:
    reason = str(error).splitlines()[0] if str(error) else type(error).__name__
    raise DataError(f"--scheduler: not a scheduler address {address!r}: {reason} "
                    "(expected e.g. tcp://host:8786)") from None


def _progress_bar(unit: str = "mission"):
    """A context manager giving a ``progress(done, total)`` callable drawing a tqdm bar."""
    import contextlib

    from tqdm import tqdm

    @contextlib.contextmanager
    def bar():
        state: dict[str, Any] = {}

        def update(done: int, total: int) -> None:
            if "bar" not in state:
                state["bar"] = tqdm(total=total, initial=done, unit=unit, file=sys.stderr)
            else:
                state["bar"].update(done - state["bar"].n)

        try:
            yield update
        finally:
            if "bar" in state:
                state["bar"].close()

    return bar()


def _typed_options(backend: str, kind: str, given: dict[str, str]) -> dict[str, object]:
    """Command-line option strings converted and checked against the backend's options."""
    from riimpii.options import resolve_options

    solver = get_backend(backend, kind)
    resolved = resolve_options(solver.Options, given, solver.name, from_strings=True)
    return {name: getattr(resolved, name) for name in given}


def _bench_suite(args: argparse.Namespace) -> int:
    import contextlib

    from riimpii import bench
    from riimpii.bench.runner import BenchSpec

    if not args.time_limit > 0:
        raise DataError(f"--time-limit: must be > 0 seconds, got {args.time_limit:g}")
    spec_backends = tuple(_names(args.backends, "--backends"))
    suite, instances = bench.load_suite(args.bench_command, args.suite)
    spec = BenchSpec(command=args.bench_command, suite=suite, backends=spec_backends, runs=args.runs,
                     time_limit=args.time_limit, seed=args.seed)
    instances = bench.select(instances, args.instances, suite)
    with contextlib.ExitStack() as stack:
        bar = None if args.quiet else stack.enter_context(_progress_bar("run"))
        document = bench.run_suite(spec, instances, args.out, progress=bar,
                                   command_line=args.command_line)
    print(bench.suite_text(document))
    print(f"wrote {args.out}/runs.jsonl, results.csv, results.json, " + ", ".join(bench.FIGURES))
    return 0


def _bench_engine(args: argparse.Namespace) -> int:
    import datetime
    import os

    from riimpii.bench import engine, peers
    from riimpii.bench.runner import machine_info

    if args.peers_python is not None:
        peers.check_interpreter(args.peers_python)
    load_start = round(os.getloadavg()[0], 2)
    rows = engine.engine_benchmark(population=args.population, dimension=args.dimension,
                                   generations=args.generations, repeats=args.repeats)
    print(engine.engine_text(rows, args.population, args.dimension, args.generations))
    against = peers.peer_benchmark(population=args.population, generations=args.generations, seeds=args.seeds,
                                   peers_python=args.peers_python)
    print("\n" + peers.peer_text(against))
    if args.out is not None:
        meta = {"command": "engine", "command_line": args.command_line,
                "finished": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                "load_start": load_start, "machine": machine_info()}
        io.write_json(args.out, {"meta": meta, "population": args.population, "dimension": args.dimension,
                                 "generations": args.generations, "repeats": args.repeats, "rows": rows,
                                 "peers": against})
        print(f"wrote {args.out}")
    return 0


def _bench_report(args: argparse.Namespace) -> int:

    from riimpii.bench import report

    text = report.report(args.folders, command_line=args.command_line)
    io.write_text(args.output, text)
    print(f"wrote {args.output}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from riimpii import plotting
    from riimpii.models.land import LandMask
    from riimpii.problems import scenarios

    out: Path = args.out
    _check_output_folder(out)
    route, trajectory = scenarios.default_route_problem(), scenarios.default_trajectory_problem()
    figures = []
    for name, problem in (("route", route), ("trajectory", trajectory)):
        result = solve(problem, seed=args.seed)
        files.save_problem(problem, out / f"{name}_problem.json")
        io.write_json(out / f"{name}_result.json", result.to_dict())
        print(f"== {name} ==\n{result.summary()}\n")
        figures.append((problem, result))
    land = LandMask.from_dict("whitsunday")
    figure = plotting.plot_pair(figures, land=land)
    plotting.save_figure(figure, out / "scenario.png")
    print(f"wrote {out}/route_problem.json, route_result.json, trajectory_problem.json, "
          f"trajectory_result.json and scenario.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
