"""OMPL's geometric planners on the composite configuration space of a query.

A k-robot :class:`~mrcr_ompl.coupled.query.MultiRobotQuery` is planned as one
robot in R^(2k) (coupled, or centralized, planning): a composite state places
every query robot's disc centre (metres), and a motion between two composite
states is synchronized straight-line motion. Six OMPL 2.0.1 planners answer it:

* RRT-Connect (Kuffner and LaValle, "RRT-Connect: An efficient approach to
  single-query path planning", ICRA 2000),
* RRT* and PRM* (Karaman and Frazzoli, "Sampling-based algorithms for optimal
  motion planning", IJRR 2011),
* KPIECE1 (Sucan and Kavraki, "Kinodynamic motion planning by interior-exterior
  cell exploration", WAFR 2008 / Springer 2009),
* BIT* (Gammell, Srinivasa and Barfoot, "Batch Informed Trees", ICRA 2015;
  Gammell, Barfoot and Srinivasa, "Batch Informed Trees (BIT*): Informed
  asymptotically optimal anytime search", IJRR 2020),
* AORRTC (Wilson, Gammell et al., "AORRTC: Almost-surely asymptotically optimal
  planning with RRT-Connect", 2025; OMPL's ``AORRTC`` runs RRT-Connect inside the
  AOX meta-algorithm with informed sampling).

Spaces. RRT-Connect, RRT*, PRM* and KPIECE1 plan on a ``CompoundStateSpace`` of k
``RealVectorStateSpace(2)`` subspaces with weight 1: its distance is the sum of
the robots' Euclidean distances, so OMPL's path length is exactly the sum of the
robots' path lengths (m). BIT* and AORRTC refuse a compound space (their informed
sampler needs one Euclidean space) and plan on a flat ``RealVectorStateSpace(2k)``
(robot i at coordinates 2i, 2i+1). There OMPL minimises the Euclidean length in
R^(2k), which is not the sum of the robots' lengths; this module records and
returns, among the solutions seen, the one with the smallest *sum* of lengths.
Every robot's box is the workspace plus the depot's bounding box shrunk by its
radius (no valid disc centre lies outside it).

Validity. A Python ``StateValidityChecker`` calls
:meth:`CompositeChecker.states_valid` and a Python ``MotionValidator`` calls
:meth:`CompositeChecker.motions_valid`, which is exact for synchronized
straight-line motion, so no state-validity resolution is involved. The binding's
``MotionValidator`` forwards the three-argument ``checkMotion`` (last valid state)
to the two-argument one without filling the last valid state, so KPIECE1 keeps
no partial motions.

Anytime planners. The binding cannot take a Python intermediate-solution
callback (``ProblemDefinition.setIntermediateSolutionCallback`` lacks a
``std::function`` caster), and a cost threshold used to stop at the first solution
leaves RRT* and BIT* unable to improve in later ``solve`` calls. So:

* RRT* and AORRTC get one ``solve`` call (AORRTC crashes on a later one) and are
  watched from inside the motion validator, which runs in their thread: RRT*'s
  ``bestCost()`` (on the compound space, the sum of the robots' lengths) and the
  solutions AORRTC adds to the problem as it finds them;
* PRM* and BIT* keep their roadmap or tree between ``solve`` calls and are solved
  in slices of C++ timed termination (0.02 s doubling to :func:`slice_length`);
  the best path is read after each slice, so their ``time_to_first`` and
  ``cost_progress`` times are known to one slice.

``cost_progress`` holds (seconds since the call began, best sum of path lengths in
m) at each improvement. RRT-Connect and KPIECE1 stop at their first solution,
which ``og.PathSimplifier`` then shortens in the remaining time.

Parameters. :class:`OmplSettings` sets a few of each planner's OMPL parameters
through the planner's setters before ``setup`` (the binding cannot return a
``ParamSet``, so ``params().setParam`` is out of reach) and reads every accepted
one back after ``setup``; a value OMPL did not keep is an error. What each
planner accepts is ``_PlannerSpec.parameters``; the values in effect are logged
at DEBUG level. Unset fields keep OMPL's defaults (``range``: a fifth of the
space's maximum extent, chosen by OMPL at ``setup``).

Threads. ``solve`` holds the GIL and PRM* checks for solutions from a second
thread, so only C++ termination conditions (plain seconds) are used and nothing in
Python runs on that thread.

Reproducibility. OMPL seeds every sampler and planner from one process-wide seed
generator, which ``ompl.util.RNG.setSeed`` can set only before the first sampler
exists; later calls are ignored. This module therefore calls it once per process,
with the seed of the first query planned (plus one: OMPL refuses 0): the first run of a fresh process is
reproducible from ``query.seed``, and a given sequence of runs in a fresh process
is reproducible as a whole, but a later run in the same process neither uses its
own seed nor repeats an earlier run. Planners whose result depends on the wall
clock (every anytime planner, and any planner stopped by its time limit) are
reproducible only up to timing. For one run per seed, plan in a fresh process.

All OMPL objects live inside the solve functions; only numpy leaves them.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from mrcr_ompl.coupled.collision import CompositeChecker
from mrcr_ompl.coupled.query import MultiRobotQuery, MultiRobotResult, QueryStats, QueryStatus, path_length

logger = logging.getLogger(__name__)

#: The seed given to OMPL in this process (OMPL accepts only one), or None.
_process_seed: list[int] = []

#: Start and goal rows of a returned path must match the query to this (m).
_END_TOLERANCE = 1e-9

StateReader = Callable[[ob.State], np.ndarray]


@dataclass(frozen=True)
class _PlannerSpec:
    """How one OMPL planner is run.

    Attributes
    ----------
    name
        Registry name, e.g. ``"ompl-rrtconnect"``.
    ompl_class
        Attribute of ``ompl.geometric``.
    flat
        Plan on RealVectorStateSpace(2k) instead of the compound space.
    anytime
        Asymptotically optimal: improve until the time limit, in slices.
    parameters
        The :class:`OmplSettings` fields this planner accepts.
    """

    name: str
    ompl_class: str
    flat: bool
    anytime: bool
    parameters: tuple[str, ...] = ()


_SPECS = {
    "rrtconnect": _PlannerSpec("ompl-rrtconnect", "RRTConnect", flat=False, anytime=False,
                               parameters=("range", "simplify")),
    "rrtstar": _PlannerSpec("ompl-rrtstar", "RRTstar", flat=False, anytime=True,
                            parameters=("range", "goal_bias", "rewire_factor")),
    # PRM* picks its neighbours itself: OMPL refuses setMaxNearestNeighbors for it.
    "prmstar": _PlannerSpec("ompl-prmstar", "PRMstar", flat=False, anytime=True),
    "kpiece": _PlannerSpec("ompl-kpiece", "KPIECE1", flat=False, anytime=False,
                           parameters=("range", "goal_bias", "border_fraction", "simplify")),
    "bitstar": _PlannerSpec("ompl-bitstar", "BITstar", flat=True, anytime=True,
                            parameters=("samples_per_batch", "rewire_factor")),
    "aorrtc": _PlannerSpec("ompl-aorrtc", "AORRTC", flat=True, anytime=True, parameters=("range",)),
}


@dataclass(frozen=True)
class OmplSettings:
    """OMPL planner parameters; None keeps OMPL's default. Each planner accepts a
    few of them (``_PlannerSpec.parameters``, listed in docs/planner-presets.md).

    Attributes
    ----------
    range
        Longest motion the tree adds in one step (OMPL ``range``), in metres of
        the planning space's distance: the sum of the robots' displacements on the
        compound space (RRT-Connect, RRT*, KPIECE1), the Euclidean norm in
        R^(2k) for AORRTC. Default: a fifth of the space's maximum extent.
    goal_bias
        Probability of sampling the goal instead of a random state (RRT*, KPIECE1;
        OMPL default 0.05).
    rewire_factor
        Multiplier of the rewiring radius or neighbour count (RRT*, BIT*; OMPL
        default 1.1; above 1 keeps asymptotic optimality).
    border_fraction
        KPIECE1: fraction of expansions from border cells, in (0, 1] (OMPL
        default 0.9).
    samples_per_batch
        BIT*: states sampled per batch (OMPL default 100).
    simplify
        RRT-Connect and KPIECE1: shorten the first solution with
        ``og.PathSimplifier`` in the remaining time (ours; default True).

    Every check raises ValueError as ``"<field>: <reason>"``.
    """

    range: float | None = None
    goal_bias: float | None = None
    rewire_factor: float | None = None
    border_fraction: float | None = None
    samples_per_batch: int | None = None
    simplify: bool = True

    def __post_init__(self) -> None:
        for name in ("range", "rewire_factor"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be a positive number, got {value:g}")
        if self.goal_bias is not None and not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError(f"goal_bias: must lie in [0, 1], got {self.goal_bias:g}")
        if self.border_fraction is not None and not 0.0 < self.border_fraction <= 1.0:
            raise ValueError(f"border_fraction: must lie in (0, 1], got {self.border_fraction:g}")
        if self.samples_per_batch is not None and self.samples_per_batch < 1:
            raise ValueError(f"samples_per_batch: must be at least 1, got {self.samples_per_batch}")


#: OmplSettings field -> (setter, getter) of the OMPL planner; ``simplify`` is ours.
_OMPL_ACCESSORS = {
    "range": ("setRange", "getRange"),
    "goal_bias": ("setGoalBias", "getGoalBias"),
    "rewire_factor": ("setRewireFactor", "getRewireFactor"),
    "border_fraction": ("setBorderFraction", "getBorderFraction"),
    "samples_per_batch": ("setSamplesPerBatch", "getSamplesPerBatch"),
}


def accepted_parameters(name: str) -> tuple[str, ...]:
    """The :class:`OmplSettings` fields planner ``name`` (e.g. ``"ompl-rrtstar"``) accepts."""
    for spec in _SPECS.values():
        if spec.name == name:
            return spec.parameters
    raise ValueError(f"planner: {name!r} is not an OMPL planner")


def solve_rrtconnect(query: MultiRobotQuery, clearance: float,
                     settings: OmplSettings | None = None) -> MultiRobotResult:
    """Coupled RRT-Connect (Kuffner and LaValle, ICRA 2000), then path simplification.

    Parameters
    ----------
    query
        The k-robot query; ``query.time_limit`` (s) bounds planning plus simplification.
    clearance
        Metres added to every radius in every check.
    settings
        OMPL parameters (``range``, ``simplify``); OMPL's defaults when None.
    """
    return _solve(query, clearance, _SPECS["rrtconnect"], settings)


def solve_rrtstar(query: MultiRobotQuery, clearance: float,
                  settings: OmplSettings | None = None) -> MultiRobotResult:
    """Coupled RRT* (Karaman and Frazzoli, IJRR 2011), improving until the time limit (s)."""
    return _solve(query, clearance, _SPECS["rrtstar"], settings)


def solve_prmstar(query: MultiRobotQuery, clearance: float,
                  settings: OmplSettings | None = None) -> MultiRobotResult:
    """Coupled PRM* (Karaman and Frazzoli, IJRR 2011), improving until the time limit (s)."""
    return _solve(query, clearance, _SPECS["prmstar"], settings)


def solve_kpiece(query: MultiRobotQuery, clearance: float,
                 settings: OmplSettings | None = None) -> MultiRobotResult:
    """Coupled KPIECE1 (Sucan and Kavraki, 2009), then path simplification.

    The projection for KPIECE1's grid is every robot's coordinate across the exit
    wall (m), the direction in which robots make progress through the exit."""
    return _solve(query, clearance, _SPECS["kpiece"], settings)


def solve_bitstar(query: MultiRobotQuery, clearance: float,
                  settings: OmplSettings | None = None) -> MultiRobotResult:
    """Coupled BIT* (Gammell et al., ICRA 2015 / IJRR 2020) on R^(2k), improving
    until the time limit (s)."""
    return _solve(query, clearance, _SPECS["bitstar"], settings)


def solve_aorrtc(query: MultiRobotQuery, clearance: float,
                 settings: OmplSettings | None = None) -> MultiRobotResult:
    """Coupled AORRTC (Wilson, Gammell et al., 2025) on R^(2k), improving until the
    time limit (s)."""
    return _solve(query, clearance, _SPECS["aorrtc"], settings)


def robot_bounds(query: MultiRobotQuery) -> np.ndarray:
    """Shape (k, 2, 2): per robot, [[xmin, ymin], [xmax, ymax]] (m) of the box its
    centre can occupy: the workspace plus the depot's bounding box, shrunk by the
    robot's radius."""
    workspace = query.scene.workspace
    depot = query.scene.depot_bounds()
    low = np.array([min(0.0, depot[0]), min(0.0, depot[1])])
    high = np.array([max(workspace.width, depot[2]), max(workspace.height, depot[3])])
    radii = query.radii[:, None]
    return np.stack([low + radii, high - radii], axis=1)


def slice_length(time_limit: float) -> float:
    """Seconds per ``solve`` call of an anytime planner: the resolution of
    ``cost_progress`` (0.05 s to 0.25 s, about a fiftieth of the limit)."""
    return min(0.25, max(0.05, time_limit / 50.0))


class _StateChecker(ob.StateValidityChecker):
    """A composite state is valid when :meth:`CompositeChecker.states_valid` says so."""

    def __init__(self, si: ob.SpaceInformation, checker: CompositeChecker, read: StateReader) -> None:
        super().__init__(si)
        self._checker = checker
        self._read = read

    def isValid(self, state: ob.State) -> bool:
        return bool(self._checker.states_valid(self._read(state)[None])[0])


class _MotionChecker(ob.MotionValidator):
    """Exact check of synchronized straight-line motion between two composite states
    (:meth:`CompositeChecker.motions_valid`); both end states are checked too."""

    def __init__(self, si: ob.SpaceInformation, checker: CompositeChecker, read: StateReader) -> None:
        super().__init__(si)
        self._checker = checker
        self._read = read
        #: Called before every check while set: watches an anytime planner from
        #: inside its own solve() call (same thread, no termination condition).
        self.observer: Callable[[], None] | None = None

    def checkMotion(self, first: ob.State, second: ob.State) -> bool:
        if self.observer is not None:
            self.observer()
        return bool(self._checker.motions_valid(self._read(first)[None], self._read(second)[None])[0])


class _ExitProjection(ob.ProjectionEvaluator):
    """KPIECE1's projection: each robot's coordinate across the exit wall (m)."""

    def __init__(self, space: ob.StateSpace, robots: int, axis: int) -> None:
        super().__init__(space)
        self._robots = robots
        self._axis = axis

    def getDimension(self) -> int:
        return self._robots

    def project(self, state: ob.State, projection: np.ndarray) -> None:
        for robot in range(self._robots):
            projection[robot] = state[robot][self._axis]


def _seed_once(seed: int) -> None:
    """Seed OMPL's process-wide generator if this process has not yet (see module doc)."""
    if not _process_seed:
        # OMPL refuses seed 0 (it uses 1 instead): shift so that every seed is distinct.
        ou.RNG.setSeed(int(seed) % (2**32 - 1) + 1)
        _process_seed.append(int(seed))
    elif _process_seed[0] != seed:
        logger.warning("OMPL was seeded with %d earlier in this process; seed %d is ignored "
                       "(plan in a fresh process to use it)", _process_seed[0], seed)


def _solve(query: MultiRobotQuery, clearance: float, spec: _PlannerSpec,
           settings: OmplSettings | None = None) -> MultiRobotResult:
    settings = settings or OmplSettings()
    refused = [f.name for f in fields(settings)
               if f.name not in spec.parameters and getattr(settings, f.name) != f.default]
    if refused:
        raise ValueError(f"{refused[0]}: {spec.name} does not take it (accepted: "
                         f"{', '.join(spec.parameters) or 'none'})")
    started = time.perf_counter()
    deadline = started + query.time_limit
    checker = query.checker(clearance)
    stats = QueryStats()
    ends_valid = checker.states_valid(np.stack([query.starts, query.goals]))
    if not ends_valid.all():
        which = "start" if not ends_valid[0] else "goal"
        stats.collision_checks = checker.checks
        return MultiRobotResult(QueryStatus.FAILED, spec.name, stats=stats,
                                message=f"the {which} state is invalid with a clearance of {clearance:g} m")
    _seed_once(query.seed)
    log_level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_WARN)
    try:
        path = _plan(query, checker, spec, settings, started, deadline, stats)
    finally:
        ou.setLogLevel(log_level)
    stats.collision_checks = checker.checks
    if path is None:
        return MultiRobotResult(QueryStatus.TIMEOUT, spec.name, stats=stats,
                                message=f"no exact solution within {query.time_limit:g} s")
    if not (np.allclose(path[0], query.starts, atol=_END_TOLERANCE, rtol=0.0)
            and np.allclose(path[-1], query.goals, atol=_END_TOLERANCE, rtol=0.0)):
        return MultiRobotResult(QueryStatus.FAILED, spec.name, stats=stats,
                                message="the planner's path does not join the starts to the goals")
    path[0], path[-1] = query.starts, query.goals
    if not query.checker(clearance).path_valid(path):
        return MultiRobotResult(QueryStatus.FAILED, spec.name, stats=stats,
                                message="the planner's path collides (rejected by the exact checker)")
    return MultiRobotResult(QueryStatus.SOLVED, spec.name, path=path, stats=stats)


def _plan(query: MultiRobotQuery, checker: CompositeChecker, spec: _PlannerSpec, settings: OmplSettings,
          started: float, deadline: float, stats: QueryStats) -> np.ndarray | None:
    """Build the OMPL problem, run the planner, fill ``stats`` (times, cost
    progress); returns the best path (m, k, 2) or None. OMPL objects die here."""
    robots = query.robots
    bounds = robot_bounds(query)
    if spec.flat:
        space = ob.RealVectorStateSpace(2 * robots)
        box = ob.RealVectorBounds(2 * robots)
        for coordinate in range(2 * robots):
            box.setLow(coordinate, float(bounds[coordinate // 2, 0, coordinate % 2]))
            box.setHigh(coordinate, float(bounds[coordinate // 2, 1, coordinate % 2]))
        space.setBounds(box)

        def read(state: ob.State) -> np.ndarray:
            return np.array(state[0:2 * robots], float).reshape(robots, 2)

        def write(state: ob.State, values: np.ndarray) -> None:
            state[0:2 * robots] = [float(v) for v in values.ravel()]
    else:
        space = ob.CompoundStateSpace()
        for robot in range(robots):
            subspace = ob.RealVectorStateSpace(2)
            box = ob.RealVectorBounds(2)
            for axis in range(2):
                box.setLow(axis, float(bounds[robot, 0, axis]))
                box.setHigh(axis, float(bounds[robot, 1, axis]))
            subspace.setBounds(box)
            space.addSubspace(subspace, 1.0)

        def read(state: ob.State) -> np.ndarray:
            return np.array([state[robot][0:2] for robot in range(robots)], float)

        def write(state: ob.State, values: np.ndarray) -> None:
            for robot in range(robots):
                state[robot][0:2] = [float(values[robot, 0]), float(values[robot, 1])]

    if spec.ompl_class == "KPIECE1":
        axis = 1 if query.scene.exit.side in ("south", "north") else 0
        space.registerDefaultProjection(_ExitProjection(space, robots, axis))
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(_StateChecker(si, checker, read))
    motion_checker = _MotionChecker(si, checker, read)
    si.setMotionValidator(motion_checker)
    si.setup()
    start, goal = si.allocState(), si.allocState()
    write(start, query.starts)
    write(goal, query.goals)
    problem = ob.ProblemDefinition(si)
    problem.setStartAndGoalStates(start, goal)
    objective = ob.PathLengthOptimizationObjective(si)
    problem.setOptimizationObjective(objective)
    planner = getattr(og, spec.ompl_class)(si)
    planner.setProblemDefinition(problem)
    _configure(planner, spec, settings)

    def solution() -> np.ndarray:
        return np.array([read(state) for state in problem.getSolutionPath().getStates()], float)

    progress = _Progress(started)
    if not spec.anytime:
        planner.solve(max(deadline - time.perf_counter(), 0.0))
        if problem.hasExactSolution():
            progress.offer(solution())
            remaining = deadline - time.perf_counter()
            if settings.simplify and remaining > 0.0:
                og.PathSimplifier(si).simplify(problem.getSolutionPath(), remaining)
                progress.offer(solution())
    elif spec.ompl_class in ("RRTstar", "AORRTC"):
        # One solve call (AORRTC crashes on a second one), watched from inside the
        # motion checks: RRT*'s best cost on the compound space is the sum of the
        # robots' lengths; AORRTC adds each solution to the problem as it goes.
        if spec.ompl_class == "RRTstar":
            def observe() -> None:
                progress.offer_cost(planner.bestCost().value())
        else:
            solutions = [0]

            def observe() -> None:
                if problem.getSolutionCount() != solutions[0]:
                    solutions[0] = problem.getSolutionCount()
                    progress.offer(solution())
        motion_checker.observer = observe
        planner.solve(max(deadline - time.perf_counter(), 0.0))
        motion_checker.observer = None
        if problem.hasExactSolution():
            progress.offer(solution(), final=True)
    else:
        # PRM* and BIT* continue their roadmap or tree over solve calls: solve in
        # slices (short at first, for time_to_first) and read the best path after each.
        slice_seconds = 0.02
        while (remaining := deadline - time.perf_counter()) > 0.0:
            planner.solve(min(slice_seconds, remaining))
            slice_seconds = min(2.0 * slice_seconds, slice_length(query.time_limit))
            if problem.hasExactSolution():
                progress.offer(solution())
    stats.time_to_first = progress.time_to_first
    stats.cost_progress = progress.entries
    return progress.best_path


def _configure(planner: ob.Planner, spec: _PlannerSpec, settings: OmplSettings) -> dict[str, Any]:
    """Set the planner's parameters from ``settings``, run its ``setup``, and read
    every accepted parameter back; returns the values in effect. Raises
    RuntimeError when OMPL did not keep a value it was given."""
    wanted = {name: getattr(settings, name) for name in spec.parameters if name in _OMPL_ACCESSORS}
    for name, value in wanted.items():
        if value is not None:
            getattr(planner, _OMPL_ACCESSORS[name][0])(value)
    planner.setup()
    in_effect: dict[str, Any] = {name: getattr(planner, _OMPL_ACCESSORS[name][1])() for name in wanted}
    for name, value in wanted.items():
        if value is not None and not math.isclose(in_effect[name], value, rel_tol=1e-12, abs_tol=0.0):
            raise RuntimeError(f"{spec.name}: OMPL set {name} to {in_effect[name]!r} instead of {value!r}")
    if "simplify" in spec.parameters:
        in_effect["simplify"] = settings.simplify
    logger.debug("%s: OMPL parameters in effect: %s", spec.name,
                 ", ".join(f"{name}={value!r}" for name, value in in_effect.items()) or "none")
    return in_effect


class _Progress:
    """The best path so far by the sum of the robots' lengths, and its history.

    Attributes
    ----------
    time_to_first
        Seconds from ``started`` to the first solution (``inf`` without).
    entries
        (seconds, sum of path lengths in m) at each improvement.
    best_path
        Shape (m, k, 2), or None.
    """

    def __init__(self, started: float) -> None:
        self.started = started
        self.time_to_first = math.inf
        self.entries: list[tuple[float, float]] = []
        self.best_path: np.ndarray | None = None
        self.best_length = math.inf

    def offer_cost(self, length: float) -> None:
        """A new best cost (sum of lengths, m) without its path; ``inf`` is none yet."""
        if math.isfinite(length) and length < self.best_length - 1e-9:
            now = time.perf_counter() - self.started
            self.time_to_first = min(self.time_to_first, now)
            self.best_length = length
            self.entries.append((now, length))

    def offer(self, path: np.ndarray, final: bool = False) -> None:
        """A solution path (m, k, 2); kept if its sum of lengths is the best. With
        ``final`` the path of the best cost recorded by :meth:`offer_cost` is taken."""
        length = path_length(path)
        if final and self.best_path is None and length <= self.best_length + 1e-6:
            self.best_path = path
            if not self.entries:
                self.offer_cost(length)
            return
        if length < self.best_length - 1e-9:
            self.offer_cost(length)
            self.best_path = path
        elif self.best_path is None:
            self.best_path = path
