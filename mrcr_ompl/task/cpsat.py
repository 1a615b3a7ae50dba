"""A scheduling baseline from OR-Tools CP-SAT: an interaction-free schedule and a
proven lower bound on the makespan.

The MRCR instance is read as a scheduling problem with optional intervals
(Laborie et al., "IBM ILOG CP Optimizer for scheduling", Constraints 2018, is the
usual reference for the model; CP-SAT implements the same primitives). Every
(robot, object) pair gets an optional interval, each object exactly one of them,
each robot's intervals do not overlap, and objects that block others are lifted
before the trips that need them gone. Robots do not see each other (no motion
interactions); the exit may be modelled as a cumulative resource. Two models are
solved, because one set of durations cannot serve both purposes:

* the **schedule model** uses realistic durations. For robot r and object o the
  trip is timed along the oracle's path in the world where every object is present
  except a *blocker set* B(r, o), a small set whose removal makes o accessible
  (empty when o is accessible at the start). Its precedence says the trip leaves
  no earlier than each blocker's lift (with lookahead: no earlier than the lift
  minus the time the robot needs to come near the blocker). This is an
  approximation in both directions: a trip made once other objects are gone may be
  shorter, and o may become accessible through objects other than B(r, o). The
  solution is therefore only an *order*: it is replayed through
  :func:`mrcr_ompl.task.schedule.advance`, which re-times every trip in the world
  it really meets;
* the **bound model** uses durations that no real trip beats: a drive of at least
  ``d(r, o)``, the geometric bound of :mod:`mrcr_ompl.task.bounds` (bang-bang over
  the straight-line distance from the parking spot through the exit gap to reach
  of the object, valid in every world), so an interval of fixed length
  ``p = 2 d + pick + drop`` with its lift at ``start + d + pick``. Only
  *necessary* precedences are kept: o' must be gone before r picks o exactly when
  r cannot reach o in the world holding only o and o'; then the pick of o starts
  after the lift of o' (``start(o) + d(o) >= lift(o')``). Why it is a relaxation:
  take any executable plan (departure D, lift L, end E per trip, L >= D + d + pick,
  E >= L + d + drop) and place the model interval at ``s = L - d - pick``. Then
  ``[s, s + p]`` lies inside ``[D, E]`` (robot-wise no-overlap survives), the model
  lift equals the real lift, the model end is at most the real end, and a
  lookahead trip through o' reaches o' no later than its pick begins (the oracle
  bounds that time by the drive), so the precedence holds. Hence CP-SAT's
  ``BestObjectiveBound`` on this model is a lower bound on the makespan of every
  plan, with or without lookahead, for any motion model that keeps the robots'
  speed and acceleration limits. It relaxes robot-robot interactions, the exit,
  the real paths and every non-necessary blocking relation. The geometric
  longest-trip and work/k bounds are added as a floor on its makespan.

The schedule model's own ``BestObjectiveBound`` is *not* such a bound: its
durations are those of one particular world, and removing other objects first can
shorten a path. It only measures how far CP-SAT is from the model's optimum.

Times are integer milliseconds inside the models; the bound is rounded down.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

from ortools.sat.python import cp_model

from mrcr_ompl.motion.roadmap import RoadmapPath
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.exit_reservation import ExitReservation
from mrcr_ompl.task.bounds import makespan_lower_bound, trip_time_lower_bounds
from mrcr_ompl.task.result import Budget, PlanStatus, TaskPlanResult
from mrcr_ompl.task.schedule import ScheduleState, advance, mask_indices

logger = logging.getLogger(__name__)

#: Solver time (s) when neither the budget nor the caller gives one.
DEFAULT_SECONDS = 10.0

#: Share of the solver time given to the bound model (the rest to the schedule).
BOUND_SHARE = 0.3

#: CP-SAT settings: the two shared cores, and a fixed seed for repeatable runs.
WORKERS = 2
SEED = 0

_MS = 1000.0


@dataclass(frozen=True)
class TripOption:
    """Robot ``robot_index`` can take ``object_index``: along ``path`` once the
    objects of ``blockers`` (bit mask) are gone; times in integer milliseconds.
    The trip leaves at least ``reach_offsets[b]`` before the lift of blocker b
    and lifts its object ``lift_offset`` after leaving; ``passages`` are its
    exit windows relative to its departure. ``path`` is None in the bound model."""

    robot_index: int
    object_index: int
    path: RoadmapPath | None
    blockers: int
    duration: int
    lift_offset: int
    reach_offsets: dict[int, int]
    passages: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class CpsatBound:
    """The bound model's answer: ``lower_bound`` in seconds (a proven bound on the
    makespan of every executable plan) and whether CP-SAT closed the model."""

    lower_bound: float
    optimal: bool
    seconds: float


def _ms(seconds: float) -> int:
    return int(round(seconds * _MS))


def blocker_set(oracle: CostOracle, robot_index: int, object_index: int) -> tuple[int, RoadmapPath] | None:
    """A minimal set of objects (bit mask) whose removal makes the object accessible
    to the robot with every other object present, and the path it then takes; None
    when the object is out of reach even alone.

    Start from the objects the shortest path of the emptiest world runs into (their
    removal certainly clears that path), then drop every blocker that is not
    needed. Minimal, not minimum: another, smaller set may exist.
    """
    everything = oracle.all_objects
    own = 1 << object_index
    alone = oracle.path(robot_index, object_index, own)
    if alone is None:
        return None
    blockers = alone.conflicts & everything & ~own
    if oracle.path(robot_index, object_index, everything & ~blockers) is None:
        raise AssertionError("the emptiest world's path must be free once its conflicts are removed")
    for blocker in mask_indices(blockers):
        if oracle.path(robot_index, object_index, everything & ~(blockers & ~(1 << blocker))) is not None:
            blockers &= ~(1 << blocker)
    path = oracle.path(robot_index, object_index, everything & ~blockers)
    assert path is not None
    return blockers, path


def trip_options(oracle: CostOracle, lookahead: bool, budget: Budget,
                 exit_model: ExitReservation | None = None) -> list[TripOption] | None:
    """Every (robot, object) trip of the schedule model (None: out of time), with
    its exit passages relative to departure when ``exit_model`` is given."""
    options = []
    for object_index in range(oracle.n_objects):
        for robot_index in range(len(oracle.scene.robots)):
            if budget.expired():
                return None
            found = blocker_set(oracle, robot_index, object_index)
            if found is None:
                continue
            blockers, path = found
            drive = oracle.drive(robot_index, path).duration
            reach = {blocker: (_ms(oracle.time_to_reach(robot_index, path, blocker)) if lookahead else 0)
                     for blocker in mask_indices(blockers)}
            window = None if exit_model is None else exit_model.passage(
                oracle.drive(robot_index, path), oracle.scene.robots[robot_index].radius)
            # In on the drive out and back, or once through a pick inside the exit zone.
            passages = tuple((_ms(first), max(_ms(first) + 1, _ms(last))) for first, last in
                             ExitReservation.trip_windows(window, drive, oracle.pick_time))
            options.append(TripOption(robot_index, object_index, path, blockers,
                                      _ms(oracle.trip_duration(robot_index, path)),
                                      _ms(drive + oracle.pick_time), reach, passages))
    return options


def bound_options(oracle: CostOracle) -> list[TripOption]:
    """Every (robot, object) trip of the bound model (module docstring)."""
    scene = oracle.scene
    options = []
    pick, drop = oracle.pick_time, oracle.drop_time
    for robot_index, robot in enumerate(scene.robots):
        trips = trip_time_lower_bounds(scene.model_copy(update={"robots": [robot]}))
        for object_index, trip in enumerate(trips):
            own = 1 << object_index
            if not math.isfinite(trip) or oracle.path(robot_index, object_index, own) is None:
                continue
            # Milliseconds rounded down, so that rounding never overstates a bound.
            drive = max(0, math.floor((trip - pick - drop) / 2 * _MS))
            needed = sum(1 << other for other in range(oracle.n_objects) if other != object_index
                         and oracle.path(robot_index, object_index, own | 1 << other) is None)
            options.append(TripOption(robot_index, object_index, None, needed,
                                      2 * drive + math.floor((pick + drop) * _MS), drive + math.floor(pick * _MS),
                                      {blocker: drive for blocker in mask_indices(needed)}, ()))
    return options


@dataclass
class _Schedule:
    """A solved CP model: status, objective and bound (ms), the chosen (start ms,
    object, robot) triples, and the solver's wall time (s)."""

    status: cp_model.CpSolverStatus
    objective: float
    bound: float
    chosen: list[tuple[int, int, int]]
    seconds: float

    @property
    def found(self) -> bool:
        return self.status in (cp_model.OPTIMAL, cp_model.FEASIBLE)


def solve_schedule(n_objects: int, robots: int, options: list[TripOption], seconds: float,
                   exit_capacity: int | None = None, makespan_floor: int = 0) -> _Schedule:
    """Minimize the makespan over the options: exactly one per object, robot-wise
    no-overlap, ``start(o) + reach_offsets[b] >= lift(b)``, and at most
    ``exit_capacity`` passages at once (None: the exit is not modelled)."""
    horizon = sum(max(opt.duration for opt in options if opt.object_index == o) for o in range(n_objects)) + 1
    model = cp_model.CpModel()
    starts = [model.new_int_var(0, horizon, f"start_{o}") for o in range(n_objects)]
    lifts = [model.new_int_var(0, horizon, f"lift_{o}") for o in range(n_objects)]
    ends = [model.new_int_var(0, horizon, f"end_{o}") for o in range(n_objects)]
    presence = {}
    robot_intervals: list[list] = [[] for _ in range(robots)]
    exit_intervals = []
    for opt in options:
        o, r = opt.object_index, opt.robot_index
        present = model.new_bool_var(f"take_{r}_{o}")
        presence[r, o] = present
        robot_intervals[r].append(model.new_optional_fixed_size_interval_var(starts[o], opt.duration, present,
                                                                             f"trip_{r}_{o}"))
        model.add(ends[o] == starts[o] + opt.duration).only_enforce_if(present)
        model.add(lifts[o] == starts[o] + opt.lift_offset).only_enforce_if(present)
        for blocker, reach in opt.reach_offsets.items():
            model.add(starts[o] + reach >= lifts[blocker]).only_enforce_if(present)
        for number, (first, last) in enumerate(opt.passages if exit_capacity is not None else ()):
            exit_intervals.append(model.new_optional_fixed_size_interval_var(starts[o] + first, last - first,
                                                                             present, f"exit_{r}_{o}_{number}"))
    for o in range(n_objects):
        model.add_exactly_one(present for (_, other), present in presence.items() if other == o)
    for intervals in robot_intervals:
        model.add_no_overlap(intervals)
    if exit_capacity is not None and exit_intervals:
        model.add_cumulative(exit_intervals, [1] * len(exit_intervals), exit_capacity)
    makespan = model.new_int_var(min(makespan_floor, horizon), horizon, "makespan")
    model.add_max_equality(makespan, ends)
    model.minimize(makespan)
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = max(0.05, seconds)
    solver.parameters.num_workers = WORKERS
    solver.parameters.random_seed = SEED
    status = solver.solve(model)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return _Schedule(status, math.inf, 0.0, [], solver.wall_time)
    chosen = sorted((solver.value(starts[o]), o, r) for (r, o), present in presence.items() if solver.value(present))
    return _Schedule(status, solver.objective_value, solver.best_objective_bound, chosen, solver.wall_time)


def solve_bound(oracle: CostOracle, seconds: float) -> CpsatBound:
    """Solve the bound model (module docstring) for at most ``seconds``."""
    options = bound_options(oracle)
    if {opt.object_index for opt in options} != set(range(oracle.n_objects)):
        return CpsatBound(math.inf, True, 0.0)
    floor = math.floor(makespan_lower_bound(oracle.scene) * _MS)
    answer = solve_schedule(oracle.n_objects, len(oracle.scene.robots), options, seconds, makespan_floor=floor)
    if answer.status == cp_model.INFEASIBLE:
        return CpsatBound(math.inf, True, answer.seconds)
    bound = max(floor, math.floor(answer.bound)) if answer.found else floor
    return CpsatBound(bound / _MS, answer.status == cp_model.OPTIMAL, answer.seconds)


def plan_cpsat(oracle: CostOracle, lookahead: bool = True, budget: Budget | None = None, *, seed: int = 0,
               exit_resource: bool | None = None) -> TaskPlanResult:
    """Plan with CP-SAT: solve the schedule model, replay its order, bound the makespan.

    Parameters
    ----------
    oracle
        The cost oracle; its motion model decides how the replay times trips.
    lookahead
        Passed to the replay, and lets the schedule model leave before a blocker's
        lift (by the time the robot needs to come near it).
    budget
        What remains of ``budget`` (s) is shared between the
        preparation, the bound model (:data:`BOUND_SHARE`) and the schedule model;
        :data:`DEFAULT_SECONDS` without one.
    seed
        Unused: CP-SAT runs with its own fixed seed (accepted, as by every task
        planner).
    exit_resource
        Model the exit as a cumulative resource of
        :class:`~mrcr_ompl.oracle.exit_reservation.ExitReservation` capacity over
        each trip's two passages. Default: only when the oracle books the exit
        (model ``vg-exit``), since otherwise the replay ignores the exit.

    Returns
    -------
    TaskPlanResult
        ``trips`` in decision order, ``predicted_makespan`` from the replay. The
        ``message`` gives the proven lower bound (s) of the bound model, the
        schedule model's objective and its own (model-only) bound.
    """
    started = time.monotonic()
    budget = budget or Budget()
    # What is left of the limit: the caller may have spent some of it already.
    time_left = budget.remaining()  # None exactly when the budget has no limit
    seconds = DEFAULT_SECONDS if time_left is None else time_left
    if exit_resource is None:
        exit_resource = oracle.exit_model is not None
    exit_model = oracle.exit_model or ExitReservation.from_scene(oracle.scene)
    options = trip_options(oracle, lookahead, budget, exit_model if exit_resource else None)
    if options is None:
        return TaskPlanResult(PlanStatus.TIMEOUT, message="cpsat ran out of time preparing the trips")
    unreachable = [scene_object.name for index, scene_object in enumerate(oracle.scene.objects)
                   if not any(opt.object_index == index for opt in options)]
    if unreachable:
        return TaskPlanResult(PlanStatus.INFEASIBLE, message=f"objects {', '.join(unreachable)}: no robot can "
                              "reach them even with every other object removed")
    bound = solve_bound(oracle, BOUND_SHARE * (seconds - (time.monotonic() - started)))
    remaining = seconds - (time.monotonic() - started)
    summary = (f"proven lower bound {bound.lower_bound:.3f} s ({'closed' if bound.optimal else 'open'} bound "
               f"model, {bound.seconds:.2f} s)")
    answer = solve_schedule(oracle.n_objects, len(oracle.scene.robots), options, remaining,
                            exit_model.capacity if exit_resource else None)
    if answer.status == cp_model.INFEASIBLE:
        blocked = sorted({oracle.scene.objects[opt.object_index].name for opt in options if opt.blockers})
        return TaskPlanResult(PlanStatus.INFEASIBLE, message="cpsat: the blocker precedences form a cycle among "
                              f"objects {', '.join(blocked)}; {summary}")
    if not answer.found:
        return TaskPlanResult(PlanStatus.TIMEOUT, message=f"cpsat found no schedule in {remaining:.1f} s; {summary}")
    summary += (f"; schedule model objective {answer.objective / _MS:.3f} s, its model bound "
                f"{answer.bound / _MS:.3f} s ({'optimal' if answer.status == cp_model.OPTIMAL else 'feasible'}, "
                f"{answer.seconds:.2f} s)")
    state = replay(oracle, [(robot, o) for _, o, robot in answer.chosen], lookahead)
    if isinstance(state, str):
        return TaskPlanResult(PlanStatus.INFEASIBLE, message=f"cpsat: {state}; {summary}")
    logger.info("cpsat: replayed makespan %.3f s; %s", state.makespan, summary)
    return TaskPlanResult(PlanStatus.SOLVED, state.trips(), state.makespan, message=summary,
                          lower_bound=bound.lower_bound)


def replay(oracle: CostOracle, decisions: list[tuple[int, int]], lookahead: bool) -> ScheduleState | str:
    """Replay (robot, object) decisions through the schedule model, in order.

    A decision the world does not allow yet is deferred: the next one that is
    allowed is taken first, and the deferred ones are retried after it. Returns
    the final state, or a message naming the objects no remaining decision reaches.
    """
    state = ScheduleState.initial(len(oracle.scene.robots))
    pending = list(decisions)
    while pending:
        for position, (robot_index, object_index) in enumerate(pending):
            following = advance(oracle, state, robot_index, object_index, lookahead)
            if following is not None:
                state = following
                del pending[position]
                break
        else:
            names = ", ".join(f"{oracle.scene.objects[o].name} (robot {oracle.scene.robots[r].name})"
                              for r, o in pending)
            return f"objects {names}: inaccessible when their turn comes in the replay"
    return state
