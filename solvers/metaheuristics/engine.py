"""The one population loop every metaheuristic shares.

An :class:`Algorithm` holds only its update rule: it is given the evaluated initial
population (:meth:`Algorithm.start`), proposes the next candidates
(:meth:`Algorithm.propose`) and takes them back evaluated (:meth:`Algorithm.accept`).
:func:`run` does everything else once, for all of them: the initial population (with
part of it seeded from ``warm_start``), termination (``max_iter``, ``max_evals``,
``time_limit``, ``stall_generations``, on paths ``tolerance``), on paths the shrinking
population of ``final_population``, evaluation of a whole population in one
vectorised call, the optional memetic ``local_search`` on routes, what the
algorithm compares (``constraints``: feasibility first, or the Eq. 10 penalised cost
alone), best-so-far tracking (always feasibility first, then cost), ``history`` and the callback through
:meth:`SolveContext.record`, and a tqdm progress bar on request. Every random draw
comes from the call's one ``numpy.random.Generator``, so iteration and evaluation
budgets reproduce exactly; a wall-clock ``time_limit`` does not.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Literal

import numba
import numpy as np

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))
from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.errors import OptionError
from riimpii.options import option
from riimpii.problems.base import Problem
from riimpii.solvers.metaheuristics import local_search
from riimpii.solvers.metaheuristics.encodings import (
    Evaluated,
    RouteSearch,
    SearchSpace,
    TrajectorySearch,
)

MAX_POPULATION = 10_000
"""Largest ``population``: 200 times the default. On the largest route problem
(``MAX_NODES`` = 10,000 priorities per individual) one copy of the population takes
10,000 × 10,001 × 8 B = 0.8 GB, and the few copies an algorithm holds (population,
candidates, random draws, decoded routes) stay within a 24 GiB machine."""


ROUTE_STALL_GENERATIONS = 25
"""Generations without a better best after which a memetic route search stops when
``stall_generations`` is None. With the local search the best route is polished every
generation, and on the 40–50-node proven suites the final best comes within a few
generations of the start in most runs; the rest of 100 generations costs time and finds
little (``docs/backends/metaheuristics.md``: gap and time against the stall limit)."""


@dataclasses.dataclass(frozen=True)
class EngineOptions:
    """Options every metaheuristic backend shares (each backend adds its own rates)."""

    population: int = option(50, "individuals per generation (ants, particles, habitats, fireflies)",
                             low=2, high=MAX_POPULATION)
    max_iter: int = option(100, "generations after the initial population", low=1)
    max_evals: int | None = option(None, "stop before the evaluations would exceed this (None: no cap)",
                                   low=1)
    stall_generations: int | None = option(
        None, "stop after this many generations without a better best (None: never, except routes "
        "with local_search: ROUTE_STALL_GENERATIONS)", low=1)
    tolerance: float = option(
        0.0, "trajectories: stop when the individuals the rule keeps are all feasible and the "
        "standard deviation of their costs is at most this times their mean, both as the rule "
        "compares them (scipy's differential_evolution tol; 0: never)", low=0.0)
    final_population: int | None = option(
        None, "trajectories: the population shrinks linearly to this many individuals, its best, "
        "over max_iter generations (L-SHADE's linear population size reduction; 0: constant; "
        "None: the algorithm's path_final_population, bbo 30, de, pso and fa 20)", low=0, high=MAX_POPULATION)
    constraints: Literal["feasibility", "penalty"] = option(
        "feasibility", "how the algorithm compares individuals: feasibility first (Deb's rules) "
        "or by the penalised cost of Eq. 10 alone (the paper); the returned best is always "
        "feasibility first")
    warm_fraction: float = option(0.2, "share of the population seeded from warm_start "
                                  "(the warm start itself and perturbed copies)", low=0.0, high=1.0)
    local_search: bool | None = option(
        None, "routes: polish each generation's best by task-aware insert / drop / swap / 2-opt / "
        "or-opt moves within the budget (memetic variant); None: on for routes (measured better "
        "on both task layouts and on node prizes), False: the paper's plain algorithm")
    kicks: int = option(5, "routes, with local_search: shake-and-descend steps per generation on "
                        "the polished best (iterated local search; 0: descent only)", low=0)
    heuristic: float = option(1.0, "routes: exponent h of the decoding bias priority · η^h by the "
                              "prize per second of a move (0: the paper's pure priority decoding)",
                              low=0.0)
    init_spread: float = option(0.75, "trajectories: the corridor's half-width, and the largest "
                                "initial detour, times the start–goal distance (box frame: the initial "
                                "points lie in the box around start and goal widened by this times "
                                "their distance)", low=0.0)
    frame: Literal["corridor", "box"] = option(
        "corridor", "trajectories: control points coded as offsets from the straight line within "
        "± init_spread times the leg's length (corridor), or as x, y, z in the problem's box "
        "(the paper)")
    detour_share: float = option(0.5, "trajectories: share of the initial population drawn as smooth "
                                 "lateral detours of up to init_spread times the start–goal distance "
                                 "(0: the paper's uniform initialisation)", low=0.0, high=1.0)
    progress: bool = option(False, "show a tqdm progress bar over the generations")


PAPER = {"frame": "box", "init_spread": 0.5, "detour_share": 0.0, "constraints": "penalty",
         "local_search": False, "tolerance": 0.0, "final_population": 0}
"""Options of the paper's literal variant: control points as x, y, z in the problem's box,
the initial population uniform around start and goal, individuals compared by the Eq. 10
cost, routes without the memetic local search, every generation run with the whole population;
``riimpii.solve(problem, "de", **PAPER)``.
(Routes: add ``heuristic=0`` for the paper's pure priority decoding.)"""


class Algorithm(ABC):
    """One metaheuristic's update rule over a population of vectors in a box.

    ``search`` is the encoding (a :class:`~.encodings.SearchSpace`: the box ``low``,
    ``high``, ``dimension``, the decoder). ``batch_size`` is how many candidates one
    :meth:`propose` returns.
    """

    path_final_population: ClassVar[int] = 0
    """``final_population`` on paths when the option is None (0: a constant population;
    a rule that ``shrinks`` sets its own, chosen by measurement)."""
    shrinks: ClassVar[bool] = False
    """Whether the rule can drop its worst individuals (:meth:`shrink`)."""

    def __init__(self, options: Any, search: SearchSpace, rng: np.random.Generator) -> None:
        self.options = options
        self.search = search
        self.rng = rng
        self.batch_size = options.population

    @abstractmethod
    def start(self, population: np.ndarray, evaluated: Evaluated) -> None:
        """Take the evaluated initial population."""

    @abstractmethod
    def propose(self) -> np.ndarray:
        """The next candidates to evaluate."""

    @abstractmethod
    def accept(self, candidates: np.ndarray, evaluated: Evaluated) -> None:
        """Take the proposed candidates back with their evaluation."""

    def shrink(self, size: int) -> None:
        """Keep only the best ``size`` individuals (feasibility first, then cost); the next
        generations propose as many candidates. A rule with ``shrinks`` implements it."""
        raise NotImplementedError(f"{type(self).__name__} keeps no population it can shrink")

    def keep_first_best(self, size: int) -> bool:
        """Keep the best ``size`` of ``population`` / ``cost`` / ``violation`` (feasibility
        first, then cost), best first, and propose ``size`` candidates from now on; False
        when there were no more than that."""
        if size >= len(self.cost):
            return False
        order = Evaluated(self.cost, self.violation).order()[:size]
        self.population, self.cost = self.population[order], self.cost[order]
        self.violation = self.violation[order]
        self.batch_size = size
        return True

    def kept(self) -> Evaluated | None:
        """The evaluation of the individuals the rule keeps between generations (``None``: none).

        The population ``self.cost`` and ``self.violation`` where the rule holds one (DE,
        BBO, FA, GA); a rule that keeps something else (PSO: personal bests) says so.
        """
        cost, violation = getattr(self, "cost", None), getattr(self, "violation", None)
        return None if cost is None or violation is None else Evaluated(cost, violation)

    def cutoffs(self) -> np.ndarray | None:
        """Per candidate of the last :meth:`propose`, a cost above which :meth:`accept` surely
        discards it, whatever its violation (+inf: none); ``None`` when the rule has none.

        :func:`run` lets the evaluation skip checking such candidates (they come back with
        cost and violation +inf), so the result is the same, sooner.
        """
        return None

    def clip(self, points: np.ndarray) -> np.ndarray:
        """``points`` clipped to the search box (``np.clip``'s result; its wrapper costs more)."""
        return np.minimum(np.maximum(points, self.search.low), self.search.high)

    def keep_best(self, kept: int, candidates: np.ndarray, evaluated: Evaluated, size: int) -> None:
        """Survivors: the best ``size`` of the first ``kept`` members and the candidates.

        With ``kept`` smaller than the population, the members kept are its first ones,
        best first as this leaves them (feasibility first, then cost).
        """
        merged = Evaluated(np.concatenate([self.cost[:kept], evaluated.cost]),
                           np.concatenate([self.violation[:kept], evaluated.violation]))
        order = merged.order()[:size]
        self.population = np.concatenate([self.population[:kept], candidates])[order]
        self.cost, self.violation = merged.cost[order], merged.violation[order]


@numba.njit(cache=True)
def replace_no_worse(members: np.ndarray, cost: np.ndarray, violation: np.ndarray, candidates: np.ndarray,
                     candidate_cost: np.ndarray, candidate_violation: np.ndarray) -> None:
    """Member i becomes candidate i, with its cost and violation, where the candidate is
    no worse than it, feasibility first, then cost (Eq. 22's selection, PSO's personal
    bests): in place, in one compiled pass instead of a mask and three masked copies."""
    for i in range(len(cost)):
        if candidate_violation[i] < violation[i] or (candidate_violation[i] == violation[i]
                                                     and candidate_cost[i] <= cost[i]):
            members[i] = candidates[i]
            cost[i] = candidate_cost[i]
            violation[i] = candidate_violation[i]


class _Incumbent:
    """The best individual seen, its solution built only when it improves."""

    def __init__(self) -> None:
        self.violation = np.inf
        self.cost = np.inf
        self.solution: dict[str, Any] | None = None

    def offer(self, search: SearchSpace, candidates: np.ndarray, evaluated: Evaluated) -> bool:
        index = evaluated.best()
        violation, cost = float(evaluated.violation[index]), float(evaluated.cost[index])
        if (violation, cost) < (self.violation, self.cost):
            self.violation, self.cost = violation, cost
            self.solution = search.solution(candidates, evaluated, index)
            return True
        return False


def skippable(algorithm: Algorithm, search: SearchSpace, incumbent: _Incumbent) -> np.ndarray | None:
    """Cutoffs (s) above which a candidate need not be checked, or ``None``.

    A candidate is skipped only when the algorithm discards it (:meth:`Algorithm.cutoffs`)
    and it cannot become the best-so-far either: its cost is above that of the feasible
    incumbent (none yet: nothing is skipped). Then neither the search nor the returned
    best changes.
    """
    if not getattr(search, "takes_cutoff", False) or incumbent.violation != 0.0:
        return None
    cutoff = algorithm.cutoffs()
    if cutoff is None:
        return None
    return np.maximum(cutoff, incumbent.cost)


def converged(kept: Evaluated | None, tolerance: float) -> bool:
    """Whether a population has converged: all feasible, std(cost) ≤ ``tolerance`` · mean(cost).

    Relative to the mean, so that the test reads the same on a 1 km leg and a 20 km one
    (costs are travel times, s). Once the kept individuals agree this closely, their
    differences, from which DE's mutants and the other rules' moves are made, are as
    small: further generations refine the best by less than about that fraction.
    """
    if tolerance <= 0.0 or kept is None or not len(kept.cost) or kept.violation.any():
        return False  # (NaN counts as a violation)
    mean = kept.cost.mean()
    spread = kept.cost - mean
    return bool(spread @ spread <= len(spread) * (tolerance * mean) ** 2)  # n·var ≤ n·(tol · mean)²


def shrunk_size(population: int, final: int, iteration: int, max_iter: int) -> int:
    """The population after generation ``iteration`` of ``max_iter`` under linear reduction
    from ``population`` to ``final`` individuals (Tanabe & Fukunaga 2014, L-SHADE):
    round(N₀ + (N_final − N₀) · g / G), never below ``final``."""
    return max(final, round(population + (final - population) * iteration / max_iter))


def comparable(evaluated: Evaluated, constraints: str) -> Evaluated:
    """``evaluated`` as the algorithm compares it: under ``"penalty"`` by the cost alone."""
    if constraints == "feasibility":
        return evaluated
    return dataclasses.replace(evaluated, violation=np.zeros_like(evaluated.violation))


def make_search(problem: Problem, options: Any, route_search: type = RouteSearch) -> SearchSpace:
    if problem.kind == "route":
        return route_search(problem, options.heuristic)
    if options.local_search is True:
        raise OptionError("local_search: only for route problems (its moves insert, drop and reorder visits)")
    return TrajectorySearch(problem, options.init_spread, options.detour_share, options.frame)


def initial_population(search: SearchSpace, options: Any, context: SolveContext) -> np.ndarray:
    """Random individuals, the first ``warm_fraction`` of them the warm start and its copies."""
    rng = context.rng
    n = options.population
    warm = None if context.warm_start is None else search.warm(context.warm_start, rng)
    population = search.random(rng, n)
    if warm is not None:
        n_warm = max(1, round(options.warm_fraction * n))
        population[:n_warm] = search.copies(warm, rng, n_warm)
    return population


def run(search: SearchSpace, algorithm: Algorithm, options: Any, context: SolveContext) -> Outcome:
    """The population loop (see the module docstring); returns the best-so-far."""
    incumbent = _Incumbent()
    bar = None
    if options.progress:
        from tqdm import tqdm

        bar = tqdm(total=options.max_iter, desc=type(algorithm).__name__, leave=False)

    polishing = search.kind == "route" and options.local_search is not False
    stall_limit = options.stall_generations
    if stall_limit is None and polishing:
        stall_limit = ROUTE_STALL_GENERATIONS
    settles = search.kind == "trajectory" and options.tolerance > 0.0
    final = algorithm.path_final_population if options.final_population is None else options.final_population
    shrinking = search.kind == "trajectory" and 0 < final < options.population

    def evaluate(candidates: np.ndarray, cutoff: np.ndarray | None = None) -> tuple[Evaluated, int]:
        """The candidates evaluated, and the evaluations spent (the local search's included)."""
        evaluated = search.evaluate(candidates) if cutoff is None else search.evaluate(candidates, cutoff)
        spent = len(candidates)
        if polishing and not context.time_up():
            spent += local_search.polish(search, candidates, evaluated, evaluated.best(),
                                         context.time_up, context.rng, options.kicks)
        return evaluated, spent

    def note(candidates: np.ndarray, evaluated: Evaluated, spent: int, iteration: int) -> bool:
        improved = incumbent.offer(search, candidates, evaluated)
        context.record(incumbent.solution, incumbent.cost, incumbent.violation, iteration,
                       evaluations=spent)
        return improved

    try:
        population = initial_population(search, options, context)
        evaluated, spent = evaluate(population)
        algorithm.start(population, comparable(evaluated, options.constraints))
        note(population, evaluated, spent, 0)
        stop_reason, stalled = "max_iter", 0
        for iteration in range(1, options.max_iter + 1):
            if context.time_up():
                stop_reason = "time_limit"
                break
            if (options.max_evals is not None
                    and context.n_evals + algorithm.batch_size + polishing > options.max_evals):
                stop_reason = "max_evals"
                break
            candidates = algorithm.propose()
            evaluated, spent = evaluate(candidates, skippable(algorithm, search, incumbent))
            algorithm.accept(candidates, comparable(evaluated, options.constraints))
            if shrinking:
                algorithm.shrink(shrunk_size(options.population, final, iteration, options.max_iter))
            stalled = 0 if note(candidates, evaluated, spent, iteration) else stalled + 1
            if bar is not None:
                bar.update()
            if stall_limit is not None and stalled >= stall_limit:
                stop_reason = "stall"
                break
            if settles and converged(algorithm.kept(), options.tolerance):
                stop_reason = "converged"
                break
    finally:
        if bar is not None:
            bar.close()
    return Outcome(status="feasible", stop_reason=stop_reason, solution=incumbent.solution,
                   raw={"generations": len(context.history) - 1})


class MetaheuristicBackend(Backend):
    """A backend made of one :class:`Algorithm` run by :func:`run`.

    Subclasses set ``name``, ``summary``, ``Options``, ``algorithm`` and
    ``problem_kinds``; ``route_search`` is the route encoding their algorithm works on.
    """

    algorithm: ClassVar[type[Algorithm]]
    problem_kinds: ClassVar[frozenset[str]] = frozenset({"route", "trajectory"})
    route_search: ClassVar[type] = RouteSearch
    iteration_option = "max_iter"
    warm_start_alone_options: ClassVar[dict[str, Any]] = {"warm_fraction": 0.0}
    """One individual is the warm start (``initial_population`` seeds at least one)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.capabilities = Capabilities(
            problem_kinds=cls.problem_kinds, is_stochastic=True, supports_time_limit=True,
            supports_warm_start=True, can_prove_infeasible="route" in cls.problem_kinds,
        )

    def solve(self, problem: Problem, options: Any, context: SolveContext) -> Outcome:
        if options.final_population not in (None, 0):
            if not self.algorithm.shrinks:
                raise OptionError(f"final_population: {self.name} keeps no population it can shrink "
                                  "(0: constant)")
            if options.final_population < 2:
                raise OptionError(f"final_population: at least 2 individuals, got {options.final_population}")
        search = make_search(problem, options, self.route_search)
        if problem.kind == "route" and search.graph.proven_infeasible():
            return Outcome(status="infeasible", stop_reason="converged", solution=None,
                           raw={"reason": "the fastest path from start to end exceeds the budget"})
        return run(search, self.algorithm(options, search, context.rng), options, context)
