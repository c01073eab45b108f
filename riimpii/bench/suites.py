"""The benchmark suites of ``riimpii bench``: named instance sets and problem files.

A suite is a list of :class:`Instance` — a problem with, where one is known, the value
every backend is measured against and where that value comes from:

Route suites (``riimpii bench route``)
    ``tsiligirides``
        Tsiligirides (1984) sets 1–3, 49 s–t orienteering instances (21–33 points).
    ``chao``
        Chao, Golden & Wasil (1996) sets 64 and 66, 40 instances (64 and 66 points).
    ``paper``
        Fifteen generated paper scenarios (§2.2, Eq. 3–6) for seeds 1–5 with 30, 35, 40,
        45 and 50 nodes: ``paper_route_problem(seed)`` with 30 tasks between near
        neighbours and with 30 tasks on any edges (``task_edges="any"``), T_τ = 34,200 s,
        and ``paper_node_prize_problem(seed)`` with prizes on the waypoints. No value is
        listed: the reference is the optimum an exact backend proves in the run, else
        the best prize any backend finds in it.

    ``oplib``
        Twelve OPLib (Kobeaga, Merino & Lozano 2018) closed tours through a depot, 48–400
        nodes, generations 1–3, measured against EA4OP's published route re-evaluated
        by riimpii (the published score kept beside), each with a time limit of 0.025 s
        per node.

    ``proven``
        Sixty generated paper scenarios, 40–50 nodes (40 + seed mod 11), seeds 0–19 in
        three families: 30 tasks between near neighbours, 30 tasks on any edges, node
        prizes. Each is measured against its optimum proven by ``cpsat`` or ``scip-bc``
        (``riimpii/data/benchmarks/route_optima.csv``, written by
        ``benchmarks/route_optima.py``; an instance no prover closed is left out).
    ``held-out``
        The same for seeds 100–109: never used to choose a default.

    The Tsiligirides, Chao and OPLib files ship in ``riimpii/data/benchmarks/op`` with
    their best-known table and EA4OP solutions (source, licence and corrections in the
    README there).

Path suites (``riimpii bench path``)
    ``zermelo``
        Four legs with a closed-form minimum time (:mod:`riimpii.bench.zermelo`): two uniform
        currents (the straight line is optimal) and two linear shears u = k·y (the
        optimum by shooting on the heading law).
    ``vortex``
        Five open-water legs of 8–10 km through 5–10 Lamb vortices (Eq. 8), seeded: the
        current dominates, nothing else constrains.
    ``whitsunday``
        Five paper OPP scenarios (§2.3): ``paper_trajectory_problem(seed)`` for seeds 1–5
        (vortices, moving obstacles, the real coast).

    Generated legs have no closed form: the reference is the shortest violation-free
    travel time any backend finds in the run.

Files
    Problem files (``.json``, see FORMATS.md) and OP benchmark files (``.txt``
    Tsiligirides/Chao, ``.oplib``); an instance whose file name is in the shipped
    best-known table gets that value.
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Callable, Sequence
from importlib.resources import files
from pathlib import Path

import numpy as np

from riimpii.bench.zermelo import shear_minimum_time, uniform_minimum_time
from riimpii.errors import DataError, ProblemError
from riimpii.io import MAX_TEXT_BYTES, check_input_file, read_text
from riimpii.models import generators
from riimpii.models.currents import LinearCurrent
from riimpii.models.vehicle import Vehicle
from riimpii.problems.base import Problem
from riimpii.problems.files import load_problem
from riimpii.problems.op_format import read_benchmark, read_oplib, read_oplib_solution
from riimpii.problems.scenarios import paper_node_prize_problem, paper_route_problem, paper_trajectory_problem
from riimpii.problems.trajectory import TrajectoryProblem

KINDS = {"route": "route", "path": "trajectory"}
"""Bench command → the problem kind its suites hold."""

BEST_KNOWN_FILE = "best_known.csv"


@dataclasses.dataclass(frozen=True)
class Instance:
    """One benchmark problem and the value it is measured against.

    ``best_known`` is in the problem's objective (prize for OP instances, travel time
    in seconds for paths); ``reference`` says where it comes from. Both are ``None``
    when nothing is known before the run (the runner then takes the run's best).
    """

    name: str
    problem: Problem
    best_known: float | None = None
    reference: str | None = None
    published: float | None = None
    """The value the instance's source publishes, where ``best_known`` is recomputed
    from the source's solution rather than copied from it (OPLib's EA4OP scores)."""
    time_limit: float | None = None
    """Seconds the suite allows a run on this instance; a run gets the smaller of this
    and the bench's ``time_limit`` (``None``: the bench's alone)."""


def data_folder() -> Path:
    """The shipped OP benchmark folder (``riimpii/data/benchmarks/op``)."""
    return Path(str(files("riimpii") / "data" / "benchmarks" / "op"))


def best_known_table(path: str | Path | None = None) -> dict[str, tuple[float, str]]:
    """Instance name → (best-known value, reference) from a ``best_known.csv``.

    The reference reads ``best_known.csv (proven optimum)`` or ``best_known.csv (lower
    bound)`` after the table's ``proven_optimal`` column. Default: the shipped table.
    """
    path = data_folder() / BEST_KNOWN_FILE if path is None else Path(path)
    table = {}
    for row in csv.DictReader(read_text(path).splitlines()):
        proven = row["proven_optimal"].strip() == "yes"
        table[row["instance"]] = (float(row["best_known"]),
                                  f"{BEST_KNOWN_FILE} ({'proven optimum' if proven else 'lower bound'})")
    return table


def _op_folders(*folders: str) -> list[Instance]:
    table = best_known_table()
    paths = [path for folder in folders for path in sorted((data_folder() / folder).glob("*.txt"))]
    return [_with_best_known(Instance(path.stem, read_benchmark(path)), table) for path in paths]


def _with_best_known(instance: Instance, table: dict[str, tuple[float, str]]) -> Instance:
    if instance.name not in table:
        return instance
    value, reference = table[instance.name]
    return dataclasses.replace(instance, best_known=value, reference=reference)


def tsiligirides() -> list[Instance]:
    """Tsiligirides sets 1–3 (49 instances) with their best-known prizes."""
    return _op_folders("tsiligirides/set1", "tsiligirides/set2", "tsiligirides/set3")


def chao() -> list[Instance]:
    """Chao sets 64 and 66 (40 instances) with their best-known prizes."""
    return _op_folders("chao/set64", "chao/set66")


OPLIB_FOLDER = "oplib"
OPLIB_INSTANCES = ("att48-gen1-50", "berlin52-gen2-50", "eil101-gen1-50", "gr137-gen2-50",
                   "kroA150-gen3-50", "rat195-gen3-50", "kroA200-gen1-50", "tsp225-gen3-50",
                   "pr264-gen2-50", "a280-gen3-50", "lin318-gen1-50", "rd400-gen2-50")
"""The shipped OPLib subset (48–400 nodes, generations 1–3, four each), smallest first."""
OPLIB_SECONDS_PER_NODE = 0.025
"""An OPLib instance's time limit is this many seconds per node (1.2 s at 48 nodes,
10 s at 400), rounded up to a tenth of a second."""
OPLIB_REFERENCE = "EA4OP route re-evaluated by RouteProblem.evaluate"


def oplib_time_limit(n_nodes: int) -> float:
    """The time limit of an OPLib instance of ``n_nodes`` nodes, seconds."""
    return float(np.ceil(10 * OPLIB_SECONDS_PER_NODE * n_nodes) / 10)


def oplib() -> list[Instance]:
    """Twelve OPLib instances, each measured against its EA4OP route re-evaluated.

    The value is the prize :meth:`~riimpii.problems.route.RouteProblem.evaluate` gives
    EA4OP's published route (``.sol`` beside the instance), which must be feasible;
    ``published`` keeps the file's ROUTE_SCORE, which three gen3 files misstate (see
    the data README).
    """
    folder = data_folder() / OPLIB_FOLDER
    instances = []
    for name in OPLIB_INSTANCES:
        problem = read_oplib(folder / f"{name}.oplib")
        solution = read_oplib_solution(folder / f"{name}.sol")
        evaluation = problem.evaluate({"route": solution["route"]})
        if not evaluation["feasible"]:
            raise DataError(f"{folder / name}.sol: the EA4OP route is not feasible "
                            f"({evaluation['violations']})")
        instances.append(Instance(name, problem, evaluation["prize"], OPLIB_REFERENCE,
                                  published=solution["score"],
                                  time_limit=oplib_time_limit(problem.n_nodes)))
    return instances


PAPER_ROUTE_SIZES = (30, 35, 40, 45, 50)


def paper_routes() -> list[Instance]:
    """Paper TAMP scenarios, seeds 1–5 with 30–50 nodes, in three forms (no listed value).

    ``paper-route-seed{s}-n{n}``: 30 tasks between near neighbours; ``paper-route-any-…``:
    30 tasks on any edges (Eq. 5); ``paper-nodes-…``: prizes on the waypoints instead
    (:func:`~riimpii.problems.scenarios.paper_node_prize_problem`).
    """
    sizes = list(enumerate(PAPER_ROUTE_SIZES, start=1))
    return ([Instance(f"paper-route-seed{seed}-n{n}", paper_route_problem(seed, n_nodes=n, n_tasks=30))
             for seed, n in sizes]
            + [Instance(f"paper-route-any-seed{seed}-n{n}",
                        paper_route_problem(seed, n_nodes=n, n_tasks=30, task_edges="any"))
               for seed, n in sizes]
            + [Instance(f"paper-nodes-seed{seed}-n{n}", paper_node_prize_problem(seed, n_nodes=n))
               for seed, n in sizes])


ROUTE_OPTIMA_FILE = "route_optima.csv"
"""The proven optima of the ``proven`` and ``held-out`` suites, in ``riimpii/data/benchmarks``
(written by ``benchmarks/route_optima.py``)."""
PROVEN_SUITES = {"proven": range(20), "held-out": range(100, 110)}
"""Suite → generator seeds: ``proven`` is where defaults are chosen, ``held-out`` is never
used to choose anything."""
PROVEN_FAMILIES = ("nearest", "any", "nodes")


@dataclasses.dataclass(frozen=True)
class ProvenSpec:
    """One instance of a proven suite: a generated paper scenario of ``n_nodes`` waypoints.

    ``family`` is ``nearest`` (30 tasks between near neighbours), ``any`` (30 tasks on
    any edges) or ``nodes`` (prizes on the waypoints).
    """

    family: str
    seed: int

    @property
    def n_nodes(self) -> int:
        """40 + seed mod 11: the sizes 40–50 in turn."""
        return 40 + self.seed % 11

    @property
    def name(self) -> str:
        prefix = {"nearest": "paper-route", "any": "paper-route-any", "nodes": "paper-nodes"}[self.family]
        return f"{prefix}-seed{self.seed}-n{self.n_nodes}"

    def problem(self) -> Problem:
        if self.family == "nodes":
            return paper_node_prize_problem(self.seed, n_nodes=self.n_nodes)
        return paper_route_problem(self.seed, n_nodes=self.n_nodes, n_tasks=30, task_edges=self.family)


def proven_specs(suite: str) -> list[ProvenSpec]:
    """The instances of a proven suite, family by family, seeds in order."""
    return [ProvenSpec(family, seed) for family in PROVEN_FAMILIES for seed in PROVEN_SUITES[suite]]


def route_optima(path: str | Path | None = None) -> dict[str, tuple[float, str, list[int]]]:
    """Instance name → (optimum, prover, optimal route) from ``route_optima.csv``."""
    path = data_folder().parent / ROUTE_OPTIMA_FILE if path is None else Path(path)
    return {row["instance"]: (float(row["optimum"]), row["prover"], [int(v) for v in row["route"].split()])
            for row in csv.DictReader(read_text(path).splitlines())}


def proven(suite: str = "proven") -> list[Instance]:
    """A proven suite: 20 (``proven``) or 10 (``held-out``) scenarios of each family.

    Each is measured against its optimum proven by ``cpsat`` or ``scip-bc``; the optimal
    route shipped beside is re-evaluated when the suite loads and must be feasible and
    collect that prize (to a part in 10⁹), so a changed generator cannot keep a stale
    value. An instance no prover closed is left out (the table has no row for it).
    """
    table = route_optima()
    instances = []
    for spec in proven_specs(suite):
        if spec.name not in table:
            continue
        value, prover, route = table[spec.name]
        problem = spec.problem()
        evaluation = problem.evaluate({"route": route})
        if not evaluation["feasible"] or abs(evaluation["prize"] - value) > 1e-9 * max(1.0, abs(value)):
            raise DataError(f"{ROUTE_OPTIMA_FILE}: {spec.name}: the optimal route no longer collects "
                            f"{value:g} feasibly (re-run benchmarks/route_optima.py)")
        instances.append(Instance(spec.name, problem, value,
                                  f"{ROUTE_OPTIMA_FILE} (proven optimum, {prover})"))
    return instances


ZERMELO_BOX = {"low": [-1000.0, -3000.0, 0.0], "high": [7000.0, 3500.0, 100.0]}
ZERMELO_DEPTH = 10.0
ZERMELO_SPEED = 2.0
ZERMELO_MAX_SWAY = 1.5
"""The closed forms let the heading turn freely against the track; a sway limit of
1.5 m/s (above every cross-track water speed of these cases) keeps that optimum
inside the vehicle's limits, so the closed form is the constrained optimum too."""

ZERMELO_UNIFORM = (("zermelo-uniform-cross", (5000.0, 1180.0), (0.3, -0.2)),
                   ("zermelo-uniform-head", (4000.0, 3000.0), (-0.4, -0.3)))
"""(name, goal (m), current (u, v) m/s), the start at the origin."""
ZERMELO_SHEAR = (("zermelo-shear-north", (5000.0, 1180.0), 5e-4),
                 ("zermelo-shear-south", (4000.0, -2000.0), -3e-4))
"""(name, goal (m), shear rate k (1/s) of u = k·y), the start at the origin."""


def zermelo() -> list[Instance]:
    """Legs from the origin whose minimum travel time is known in closed form."""
    vehicle = Vehicle(speed=ZERMELO_SPEED, max_sway=ZERMELO_MAX_SWAY)

    def leg(name: str, goal: tuple[float, float], current: LinearCurrent) -> TrajectoryProblem:
        return TrajectoryProblem(start=[0.0, 0.0, ZERMELO_DEPTH], goal=[*goal, ZERMELO_DEPTH],
                                 bounds=ZERMELO_BOX, vehicle=vehicle, current=current, name=name)

    cases = [Instance(name, leg(name, goal, LinearCurrent(flow)),
                      uniform_minimum_time((0.0, 0.0), goal, flow, vehicle.speed),
                      "closed form (uniform current: the straight line)")
             for name, goal, flow in ZERMELO_UNIFORM]
    cases += [Instance(name, leg(name, goal, LinearCurrent((0.0, 0.0), ((0.0, k), (0.0, 0.0)))),
                       shear_minimum_time((0.0, 0.0), goal, vehicle.speed, k).time,
                       "closed form (linear shear: Zermelo's heading law, shooting)")
              for name, goal, k in ZERMELO_SHEAR]
    return cases


VORTEX_BOX = (0.0, 0.0, 10_000.0, 10_000.0)
"""Open-water window of the vortex legs (x_min, y_min, x_max, y_max), m."""
VORTEX_SEEDS = (1, 2, 3, 4, 5)


def vortex_problem(seed: int) -> TrajectoryProblem:
    """An open-water leg of 8–10 km, west to east, through 5–10 Lamb vortices (Eq. 8)."""
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = VORTEX_BOX
    vehicle = Vehicle()
    start = [xmin + 1000.0, rng.uniform(ymin + 2000.0, ymax - 2000.0), rng.uniform(5.0, 60.0)]
    goal = [xmax - 1000.0, rng.uniform(ymin + 2000.0, ymax - 2000.0), rng.uniform(5.0, 60.0)]
    current = generators.lamb_vortices(rng, VORTEX_BOX, int(rng.integers(5, 11)))
    return TrajectoryProblem(
        start=start, goal=goal, vehicle=vehicle, current=current,
        bounds={"low": [xmin, ymin, vehicle.min_depth], "high": [xmax, ymax, vehicle.max_depth]},
        n_control=8, name=f"vortex-seed{seed}")


def vortex() -> list[Instance]:
    """Open-water vortex legs for seeds 1–5 (no listed value)."""
    return [Instance(f"vortex-seed{seed}", vortex_problem(seed)) for seed in VORTEX_SEEDS]


def whitsunday() -> list[Instance]:
    """Paper OPP scenarios on the Whitsunday window for seeds 1–5 (no listed value)."""
    return [Instance(f"whitsunday-seed{seed}", paper_trajectory_problem(seed)) for seed in VORTEX_SEEDS]


SUITES: dict[str, dict[str, Callable[[], list[Instance]]]] = {
    "route": {"tsiligirides": tsiligirides, "chao": chao, "oplib": oplib, "paper": paper_routes,
              "proven": proven, "held-out": lambda: proven("held-out")},
    "path": {"zermelo": zermelo, "vortex": vortex, "whitsunday": whitsunday},
}
"""Bench command → suite name → the function building its instances."""

FILES_SUITE = "files"
"""The suite name recorded for instances read from files."""


def load_suite(command: str, names: Sequence[str]) -> tuple[str, list[Instance]]:
    """The suite name and instances for ``riimpii bench COMMAND --suite NAMES...``.

    ``names`` is one suite name of ``command`` (``route`` or ``path``) or problem files.
    Raises :class:`~riimpii.errors.DataError` with one line for an unknown suite, a
    missing file, a file that is not a problem, or a problem of the other kind.
    """
    suites = SUITES[command]
    if len(names) == 1 and names[0] in suites:
        return names[0], suites[names[0]]()
    other = next(c for c in SUITES if c != command)
    instances: list[Instance] = []
    table = best_known_table()
    for name in names:
        path = Path(name)
        if name in SUITES[other]:
            raise DataError(f"suite: '{name}' is a {other} suite; run 'riimpii bench {other} --suite {name}'")
        if name in suites:
            raise DataError(f"suite: give one suite name or problem files, not both ('{name}')")
        if not path.exists():
            raise DataError(f"suite: unknown suite and no such file '{name}' "
                            f"(suites: {', '.join(suites)}; or give problem files)")
        check_input_file(path, f"suite: '{name}'", MAX_TEXT_BYTES)
        instance = _with_best_known(Instance(path.stem, _read_problem(path)), table)
        if instance.problem.kind != KINDS[command]:
            raise DataError(f"{path}: a {instance.problem.kind} problem; "
                            f"'riimpii bench {command}' takes {KINDS[command]} problems")
        if any(known.name == instance.name for known in instances):
            raise DataError(f"{path}: a second file named '{instance.name}' (instance names must differ)")
        instances.append(instance)
    return FILES_SUITE, instances


def _read_problem(path: Path) -> Problem:
    """A problem file (``.json``) or an OP benchmark file (``.txt``, ``.oplib``)."""
    if path.suffix.lower() in (".txt", ".oplib"):
        return read_benchmark(path)
    if path.suffix.lower() == ".json":
        try:
            return load_problem(path)
        except ProblemError as error:
            raise DataError(f"{path}: not a problem file: {error}") from None
    raise DataError(f"{path}: not a problem file (expected .json, or .txt / .oplib OP benchmarks)")
