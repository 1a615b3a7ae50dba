"""A* over the scheduling model: the optimal schedule, with a proof or a bound.

After the seed paper's A* task planner (Tang, Han, Yu, IROS 2020), searching the
state space of :mod:`mrcr_ompl.task.schedule`: a state is the set of objects
already given to a robot, each robot's ready time and its last trip (the objects
in flight with their lift times). The successors of a state are ``advance`` for
every (robot, unassigned object) pair, exactly the decisions
:func:`~mrcr_ompl.task.exhaustive.plan_exhaustive` enumerates, so the optimum is
that of brute force.

Cost and heuristic
------------------
The makespan is not a sum of edge costs, so A* ranks a state by
``f = max(makespan so far, h)`` with ``h`` a lower bound on the makespan of every
completion of the state. For robot r let ``e_r = max(ready_r, decision time)``,
the earliest time it can take its next decision (decision times never go back),
and let ``p(r, o)`` be a lower bound (s) on the duration of any trip of r for o in
any world (below). Then for every completion:

* **per object**: the trip for an unassigned object o is made by some robot r,
  leaves no earlier than ``e_r`` and lasts at least ``p(r, o)``, so the makespan
  is at least ``max_o min_r (e_r + p(r, o))``;
* **load (water filling)**: let ``W = sum_o min_r p(r, o)`` over unassigned
  objects. A robot that makes future trips works at least its share of W after
  ``e_r``, so if the makespan is T its share is at most ``max(0, T - e_r)``:
  ``sum_r max(0, T - e_r) >= W``. The least such T is a lower bound. It is at
  least the seed's total-work-over-k bound ``(sum_r e_r + W) / k`` whenever it
  exceeds the makespan so far, and unlike the seed's heuristic it counts
  ``pick_time + drop_time`` per object, which keeps it admissible and makes it much
  tighter.
* **pigeonhole** (k >= 3): among the m k + 1 unassigned objects of largest
  ``min_r p(r, o)`` some robot takes at least m + 1, one after another, after
  ``min_r e_r``; so the makespan is at least ``min_r e_r`` plus the m + 1 smallest
  of them, for every m (:func:`~mrcr_ompl.task.bounds.pigeonhole_bound`). The
  water filling spreads work fractionally and misses this integrality.

* **partition** (k = 2, :mod:`mrcr_ompl.task.partition_bound`): the least over
  every split of the objects left between the two robots of
  ``max_r (e_r + sum of p(r, o) over r's share)``. It implies both bounds above
  (the water filling is its fractional relaxation) and is what A* uses for two
  robots: on the experiment-1 scenes with n = 9 it cut the states expanded from
  186,514 to 488 (clutter) and 7,623 (scattered), and A* now proves every n = 13
  scene of experiment 1 on model ``vg`` (clutter 1.4-7.2 s, scattered 65-129 s;
  before, n = 11 ran out at 120 s). On model ``vg-exit`` it also counts the
  congestion stretch that every trip but the last one decided is certain to get.

All these bounds only ever use quantities that are facts about every completion, so
``h`` (and hence ``f``) never overestimates: A* is admissible. The first complete
state popped is optimal; an incumbent (greedy's plan, dp's once the search has
used 30 % of its time limit, then any complete state generated) prunes every state
with ``f`` at or above it; and on a timeout the smallest ``f`` on the open list is a
proven lower bound on the optimum.

The trip floor ``p(r, o)``
--------------------------
:func:`mrcr_ompl.task.bounds.trip_floors`: ``p(r, o) = 2 * drive + pick_time +
drop_time`` with ``drive`` the larger of

* the free-space bound of :mod:`mrcr_ompl.task.bounds` (drive through the exit
  gap to within reach of o, bang-bang timing), which holds in every world; and
* :meth:`CostOracle.drive_lower_bound` of the shortest roadmap path to o in the
  emptiest world (o alone, plus the other robots' parking spots, which are in
  every world). Removing objects only shortens paths, so every path a robot can
  take later is at least as long. The drive bound also subtracts what filleting
  the corners may save (at most ``2 * corner_tolerance`` per corner); a longer
  path with many more corners could in principle save more, so the search checks
  every trip it times against ``p(r, o)`` and counts violations in the result's
  message (none occurred on any instance tested).

Duplicates
----------
Two states with the same assigned set, the same ``e_r`` per robot, the same
makespan so far and the same objects in flight (object, lift time, with lift
after the decision time; with model ``vg-exit`` also the other robots' exit
bookings and busy intervals, with the paths and stretches of those trips, from
which the room meetings of :mod:`mrcr_ompl.oracle.meetings` keep new trips
apart) have the same completions with the same makespans,
so only the first one reached is kept (times rounded to 1e-7 s). No dominance
pruning: an earlier ready time is not always better in this model (a robot
without lookahead that decides earlier may take a longer path instead of
waiting for a lift).

Expansion is lazy: a (state, robot, object) edge goes on the open list with a
bound on its child's ``f`` that needs no timing (the child decides at ``e_r``, so
every robot's next decision is no earlier, and r is then busy for at least
``p(r, o)``; the completion bound grows with every ``e``) and is timed
(``advance``) only when it is popped, so the many edges the incumbent prunes are
never timed.

On a time limit the search stops early enough that freeing its open list and
closed set (:data:`TEARDOWN_SECONDS_PER_ENTRY`) still fits in the limit.
"""

from __future__ import annotations

import collections
import gc
import heapq
import itertools
import logging
import math
import time

import numpy as np

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.bounds import congested_trip_floors, pigeonhole_bound, trip_floors
from mrcr_ompl.task.dp import plan_dp
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.partition_bound import PartitionBound
from mrcr_ompl.task.result import Budget, CandidatePool, PlanStatus, TaskPlanResult
from mrcr_ompl.task.schedule import ScheduleState, advance

logger = logging.getLogger(__name__)

#: Times (s) are rounded to this many decimals in the duplicate key.
KEY_DECIMALS = 7

#: Tolerance (s) of comparisons with the incumbent.
EPSILON = 1e-9


#: Expansions between two progress reports and budget checks.
REPORT_EVERY = 256

#: With a time limit, a search still running after this share of it runs dp
#: once, for at most :data:`DP_SHARE` of the limit, to get a better incumbent.
DP_AFTER_SHARE = 0.3
DP_SHARE = 0.4

#: Seconds it takes to free one open-list entry or closed key when the search
#: returns (measured: 855k entries took 3.0 s on a busy 2-core machine); the
#: search stops early enough for that to fit in the time limit.
TEARDOWN_SECONDS_PER_ENTRY = 4e-6


#: With :attr:`~mrcr_ompl.task.result.Budget.enough_gap` set, the search
#: measures how fast its proven gap closed over the last window of this share of
#: its time limit, and stops when at that rate it would not reach the enough gap
#: before the limit.
CLOSING_WINDOW_SHARE = 0.1


class _GapWatch:
    """Whether a search with :attr:`~mrcr_ompl.task.result.Budget.enough_gap`
    should stop: its plan is proven within that gap, or the gap has closed too
    slowly over the last :data:`CLOSING_WINDOW_SHARE` of the limit to get there
    in the time left (a better incumbent, its own or dp's, shows as a fast
    close and keeps it going)."""

    def __init__(self, budget: Budget) -> None:
        self.budget = budget
        self.history: collections.deque[tuple[float, float]] = collections.deque()

    def measured(self, incumbent: float) -> bool:
        """Whether the closing rate has been measured over a whole window (always
        without an enough gap, or without an incumbent to measure it by): until
        then dp waits, since the search may be about to stop."""
        if self.budget.enough_gap is None or self.budget.seconds is None or math.isinf(incumbent):
            return True
        return bool(self.history) and (time.monotonic() - self.history[0][0]
                                       >= CLOSING_WINDOW_SHARE * self.budget.seconds)

    def reason(self, incumbent: float, lower: float) -> str | None:
        enough = self.budget.enough_gap
        if enough is None or math.isinf(incumbent) or lower <= 0.0:
            return None
        gap = incumbent / lower - 1.0
        if gap <= enough + EPSILON:
            return f"proven within {100 * gap:.2f} % of the optimum (enough: {100 * enough:g} %)"
        remaining, seconds = self.budget.remaining(), self.budget.seconds
        if remaining is None or seconds is None:
            return None
        now = time.monotonic()
        window = CLOSING_WINDOW_SHARE * seconds
        self.history.append((now, gap))
        while len(self.history) > 1 and now - self.history[1][0] >= window:
            self.history.popleft()
        began, gap_then = self.history[0]
        if now - began < window:
            return None
        rate = (gap_then - gap) / (now - began)
        if rate <= 0.0 or (gap - enough) / rate > remaining:
            return (f"the proven gap ({100 * gap:.1f} %) closed at {100 * rate:.2f} % per second, too slowly "
                    f"to reach {100 * enough:g} % in the {remaining:.1f} s left")
        return None


def _dp_due(budget: Budget, started: float) -> bool:
    """Whether the search has used :data:`DP_AFTER_SHARE` of its time limit."""
    return budget.seconds is not None and time.monotonic() - started >= DP_AFTER_SHARE * budget.seconds


def _teardown_due(budget: Budget, entries: int) -> bool:
    """Whether freeing ``entries`` search entries would overrun the time limit."""
    remaining = budget.remaining()
    return remaining is not None and remaining < TEARDOWN_SECONDS_PER_ENTRY * entries


def completion_lower_bound(earliest: list[float], unassigned: list[int], floors: list[list[float]]) -> float:
    """A lower bound (s) on the makespan of any completion, from each robot's
    earliest next decision ``earliest`` (s) and the objects left: the largest of
    the per-object, the water-filling load and the pigeonhole bounds (module
    docstring; the pigeonhole bound is :func:`~mrcr_ompl.task.bounds.pigeonhole_bound`
    of the cheapest floors, after the earliest robot's next decision)."""
    if not unassigned:
        return 0.0
    robots = range(len(earliest))
    per_object = max(min(earliest[r] + floors[r][o] for r in robots) for o in unassigned)
    cheapest = [min(floors[r][o] for r in robots) for o in unassigned]
    work = sum(cheapest)
    if math.isinf(work):
        return math.inf
    pigeonhole = min(earliest) + pigeonhole_bound(np.array(cheapest), len(earliest))
    return max(per_object, _water_level(sorted(earliest), work), pigeonhole)


def _water_level(levels: list[float], work: float) -> float:
    """The least T with ``sum_r max(0, T - e_r) >= work`` for sorted ``e``: with
    c robots under water T would be (sum of the c smallest e + work) / c; every
    such value is at least T (those c robots alone absorb the work by then) and
    the right c gives T itself, so T is their minimum."""
    total = 0.0
    best = math.inf
    for count, level in enumerate(levels, start=1):
        total += level
        best = min(best, (total + work) / count)
    return best


def _edge_bounds(earliest: np.ndarray, unassigned: np.ndarray, floors: np.ndarray) -> np.ndarray:
    """Lower bounds (s) on f of every child, shape (robots, unassigned objects),
    without timing a trip: the child giving object j to robot r decides at
    ``e_r``, so every robot's next decision is no earlier, and r is busy for at
    least ``p(r, j)``; then :func:`completion_lower_bound` of the objects left
    (it only grows with the ``e``)."""
    robots, count = floors.shape[0], len(unassigned)
    left = floors[:, unassigned]                                    # (k, m)
    ends = earliest[:, None] + left                                 # (k, m): e_r + p(r, j)
    child = np.broadcast_to(np.maximum(earliest[None, :], earliest[:, None])[:, None, :],
                            (robots, count, robots)).copy()         # (r, j, r')
    child[np.arange(robots), :, np.arange(robots)] = ends
    # Per object o != j: min over r' of child e_r' + p(r', o).
    reach = (child[:, :, :, None] + left[None, None, :, :]).min(axis=2)    # (r, j, o)
    reach[:, np.arange(count), np.arange(count)] = -np.inf
    per_object = reach.max(axis=2) if count > 1 else np.zeros((robots, count))
    cheapest = left.min(axis=0)
    work = cheapest.sum() - cheapest                                 # (m,)
    levels = np.sort(child, axis=2).cumsum(axis=2)
    counts = np.arange(1, robots + 1)
    load = ((levels + work[None, :, None]) / counts).min(axis=2)
    load = np.where(work[None, :] > 0, load, 0.0)
    return np.maximum(ends, np.maximum(per_object, load))


def _edge_bounds_two_robots(partition: PartitionBound, earliest: list[float], unassigned: int,
                            floors: list[list[float]], congested: list[list[float]] | None
                            ) -> list[tuple[float, int, int]]:
    """(f bound, robot, object) of every child, for two robots: as
    :func:`_edge_bounds` with the exact partition bound of the objects left. With
    ``congested`` floors (model ``vg-exit``) the child's own trip, decided while
    another object is unassigned, is stretched fully."""
    bounds = []
    for object_index in range(len(floors[0])):
        if not unassigned >> object_index & 1:
            continue
        rest = unassigned & ~(1 << object_index)
        trip_floor = congested if congested is not None and rest else floors
        for robot_index in (0, 1):
            end = earliest[robot_index] + trip_floor[robot_index][object_index]
            if math.isinf(end):
                continue
            other = earliest[1 - robot_index]
            child = (end, max(other, earliest[0])) if robot_index == 0 else (max(other, earliest[1]), end)
            bounds.append((max(end, partition(rest, child)), robot_index, object_index))
    return bounds


def _earliest(state: ScheduleState) -> list[float]:
    return [max(ready, state.decision_time) for ready in state.ready]


def _duplicate_key(state: ScheduleState) -> tuple:
    """Everything the completions of ``state`` depend on (module docstring)."""
    now = state.decision_time
    flying = sorted((trip.object_index, round(trip.lift, KEY_DECIMALS)) for trip in state.last_trip
                    if trip is not None and trip.lift > now)
    bookings = sorted((round(start, KEY_DECIMALS), round(end, KEY_DECIMALS)) for trip in state.last_trip
                      if trip is not None for start, end in trip.passages if end > now)
    busy = sorted((round(trip.departure, KEY_DECIMALS), round(trip.end, KEY_DECIMALS), trip.robot_index,
                   trip.path.nodes, round(trip.stretch, KEY_DECIMALS)) for trip in state.last_trip
                  if trip is not None and trip.end > now and trip.passages)
    return (state.assigned, tuple(round(time, KEY_DECIMALS) for time in _earliest(state)),
            round(state.makespan, KEY_DECIMALS), tuple(flying), tuple(bookings), tuple(busy))


def plan_astar(oracle: CostOracle, lookahead: bool = True, budget: Budget | None = None, *,
               seed: int = 0) -> TaskPlanResult:
    """The optimal schedule of the model by A*, or on a timeout the best one found.

    Parameters
    ----------
    oracle
        Trip costs; any motion model (``vg`` and ``vg-exit`` are tested against brute force).
    lookahead
        Whether robots may count objects in flight as gone from their lift time.
    budget
        Wall-clock limit and progress sink.
    seed
        Unused: the search is deterministic (accepted, as by every task planner).

    Returns
    -------
    TaskPlanResult
        SOLVED with a proven optimal plan; TIMEOUT_WITH_SOLUTION with the
        incumbent's trips (at least as good as greedy's and, past 30 % of the
        limit, dp's; TIMEOUT when no plan was found) and, in
        ``message``, the proven lower bound on the optimum (``min f`` on the open
        list); INFEASIBLE when no schedule removes every object. With
        ``budget.enough_gap`` set, the search may also stop early with
        TIMEOUT_WITH_SOLUTION, saying why in ``message``: its plan is proven
        within that gap, or the gap closes too slowly to get there in the time
        left (:data:`CLOSING_WINDOW_SHARE`).
    """
    # The search allocates millions of small acyclic objects, which reference
    # counting frees; the cyclic collector's passes over them cost a quarter of
    # the time (scattered n = 13: 74 s with it, 56 s without).
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _search(oracle, lookahead, budget)
    finally:
        if collecting:
            gc.enable()


def _search(oracle: CostOracle, lookahead: bool, budget: Budget | None) -> TaskPlanResult:
    budget = budget or Budget()
    started = time.monotonic()
    n = oracle.n_objects
    robots = len(oracle.scene.robots)
    floors = trip_floors(oracle)
    floor_array = np.array(floors)
    unreachable = [oracle.scene.objects[o].name for o in range(n) if min(row[o] for row in floors) == math.inf]
    if unreachable:
        return TaskPlanResult(PlanStatus.INFEASIBLE, message=f"objects {', '.join(unreachable)}: no robot can "
                              "reach them even in an otherwise empty room")

    incumbent, incumbent_trips = math.inf, []
    pool = CandidatePool(robots)
    # Greedy's plan lies in the searched space. dp's is often better, but with the
    # partition heuristic it pruned nothing up front (the same states were expanded
    # at clutter n = 15 and scattered n = 11) and cost 10-15 s at n = 15, so dp only
    # runs once the search proves hard (DP_AFTER_SHARE).
    seed = plan_greedy(oracle, lookahead, budget)
    if seed.solved:
        incumbent, incumbent_trips = seed.predicted_makespan, seed.trips
        pool.offer(incumbent, incumbent_trips)

    congested = congested_trip_floors(oracle, floors) if robots == 2 else None
    partition = PartitionBound(floors, congested) if robots == 2 else None

    def completion(state: ScheduleState) -> float:
        unassigned = oracle.all_objects & ~state.assigned
        if partition is not None:
            return partition(unassigned, _earliest(state))
        return completion_lower_bound(_earliest(state), [o for o in range(n) if unassigned >> o & 1], floors)

    start = ScheduleState.initial(robots)
    start_f = completion(start)
    order = itertools.count()
    # Entries: (f, -depth, tie, state, edge); edge (robot, object) is a deferred
    # successor of ``state`` not timed yet, None means ``state`` itself.
    open_list: list[tuple[float, int, int, ScheduleState, tuple[int, int] | None]] = [
        (start_f, 0, next(order), start, None)]
    closed: set[tuple] = set()
    expanded = 0
    timed = 0
    violations = 0
    dp_tried = False
    watch = _GapWatch(budget)

    while open_list:
        f, negative_depth, _, state, edge = open_list[0]
        if f >= incumbent - EPSILON:
            break  # nothing left can beat the incumbent
        if budget.expired() or (expanded % REPORT_EVERY == 0 and _teardown_due(budget, len(open_list) + len(closed))):
            lower = min(f, incumbent)
            return _timeout(incumbent, incumbent_trips, lower, expanded, timed, violations, pool)
        heapq.heappop(open_list)

        if edge is not None:
            robot_index, object_index = edge
            timed += 1
            child = advance(oracle, state, robot_index, object_index, lookahead)
            if child is None:
                continue
            trip = child.decided_trip()
            if trip.end - trip.departure < floors[robot_index][object_index] - 1e-6:
                violations += 1
                logger.warning("astar: trip of robot %d for object %d (%.4f s) beats its floor %.4f s",
                               robot_index, object_index, trip.end - trip.departure,
                               floors[robot_index][object_index])
            if child.assigned == oracle.all_objects:
                if pool.admits(child.makespan):
                    pool.offer(child.makespan, child.trips())
                if child.makespan < incumbent - EPSILON:
                    incumbent, incumbent_trips = child.makespan, child.trips()
                continue
            key = _duplicate_key(child)
            if key in closed:
                continue
            # Pathmax: the child's completions are the parent's too.
            child_f = max(f, child.makespan, completion(child))
            if child_f < incumbent - EPSILON:
                heapq.heappush(open_list, (child_f, negative_depth - 1, next(order), child, None))
            continue

        key = _duplicate_key(state)
        if state.trip is not None:
            if key in closed:
                continue
        closed.add(key)
        expanded += 1
        if expanded % REPORT_EVERY == 0:
            budget.report(expanded, expanded + len(open_list))
            lower = min(f, incumbent)
            stop = watch.reason(incumbent, lower)
            if stop is not None:
                return _timeout(incumbent, incumbent_trips, lower, expanded, timed, violations, pool, stopped=stop)
            if not dp_tried and _dp_due(budget, started) and watch.measured(incumbent):
                # A hard instance: dp's plan (often better than greedy's) is what a
                # timeout would return, and a lower incumbent stops the search sooner.
                assert budget.seconds is not None  # _dp_due holds only under a time limit
                dp_tried = True
                fallback = plan_dp(oracle, lookahead, Budget(DP_SHARE * budget.seconds))
                if fallback.solved:
                    pool.offer(fallback.predicted_makespan, fallback.trips)
                if fallback.solved and fallback.predicted_makespan < incumbent - EPSILON:
                    incumbent, incumbent_trips = fallback.predicted_makespan, fallback.trips
        if partition is not None:
            for bound, robot_index, object_index in _edge_bounds_two_robots(
                    partition, _earliest(state), oracle.all_objects & ~state.assigned, floors, congested):
                if max(bound, f) < incumbent - EPSILON:
                    heapq.heappush(open_list, (max(bound, f), negative_depth - 1, next(order), state,
                                               (robot_index, object_index)))
            continue
        unassigned = np.array([o for o in range(n) if not state.assigned >> o & 1])
        edge_f = np.maximum(_edge_bounds(np.array(_earliest(state)), unassigned, floor_array), f)
        for robot_index, column in zip(*np.nonzero(edge_f < incumbent - EPSILON)):
            heapq.heappush(open_list, (float(edge_f[robot_index, column]), negative_depth - 1, next(order), state,
                                       (int(robot_index), int(unassigned[column]))))

    budget.report(expanded, expanded)
    if math.isinf(incumbent):
        return TaskPlanResult(PlanStatus.INFEASIBLE, message="no schedule removes every object",
                              expanded=expanded)
    message = f"optimal (proven); {timed} trips timed"
    if violations:
        message += f"; {violations} trips beat their floor, so optimality rests on a violated bound"
    return TaskPlanResult(PlanStatus.SOLVED, incumbent_trips, incumbent, message=message, expanded=expanded,
                          candidates=pool.best_first())


def _timeout(incumbent: float, trips: list, lower: float, expanded: int, timed: int, violations: int,
             pool: CandidatePool, stopped: str | None = None) -> TaskPlanResult:
    """The result of a search cut by its time limit, or ``stopped`` early for
    the reason given (:class:`_GapWatch`)."""
    if math.isinf(incumbent):
        message = f"astar ran out of time before finding a plan; optimum >= {lower:.3f} s (proven lower bound)"
    else:
        cause = "ran out of time" if stopped is None else f"stopped early, {stopped}"
        message = (f"astar {cause}: best plan {incumbent:.3f} s, optimality not proven; "
                   f"optimum >= {lower:.3f} s (proven lower bound, gap {incumbent - lower:.3f} s)")
    message += f"; {timed} trips timed"
    if violations:
        message += f"; {violations} trips beat their floor"
    status = PlanStatus.TIMEOUT if math.isinf(incumbent) else PlanStatus.TIMEOUT_WITH_SOLUTION
    return TaskPlanResult(status, trips, incumbent, message=message, expanded=expanded,
                          candidates=pool.best_first())
