"""The exact optimal single-robot plan by dynamic programming over subsets.

One robot removes the objects one trip at a time, so its makespan is the sum of
its trip durations, and a trip's duration depends only on which objects are still
present. With ``f(S)`` the least time to remove exactly the set ``S``,

    f(S) = min over o in S of  f(S - {o}) + trip(o, world = everything but S - {o}),

an O(n 2^n) recursion (Held and Karp, J. SIAM 1962, for the same subset structure).
Its value for all objects is the baseline T of the seed paper's optimality ratio
(Tang, Han, Yu, IROS 2020), and T/k bounds any k-robot plan from below.

Both halves run on numpy arrays indexed by bit masks. The trip table
``trip[o][Q]`` over all present sets Q is filled from the oracle's *witnesses*: one
shortest-path answer covers every world that contains its witness set and none of
the obstacles its path touches, so a handful of Dijkstra runs per object fill 2^n
entries. The recursion then runs layer by layer over subsets of equal size.
"""

from __future__ import annotations

import numpy as np

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.result import Budget, PlanStatus, TaskPlanResult
from mrcr_ompl.task.schedule import ScheduleState, advance

#: Objects beyond which the 2^n tables no longer fit comfortably in memory.
MAX_SINGLE_OBJECTS = 24


def trip_table(oracle: CostOracle, robot_index: int, object_index: int, budget: Budget) -> np.ndarray | None:
    """Trip durations (s) of one object for every present set (index = bit mask of
    present objects); ``inf`` where it is inaccessible, NaN where the object is absent.
    None when the time budget ran out."""
    n = oracle.n_objects
    masks = np.arange(1 << n, dtype=np.int64)
    table = np.full(1 << n, np.nan)
    pending = masks[(masks >> object_index) & 1 == 1]
    while pending.size:
        if budget.expired():
            return None
        world = int(pending[0])
        witness, answer = oracle.witness(robot_index, object_index, oracle.obstacle_mask(robot_index, world))
        required = witness & oracle.all_objects
        covered = (pending & required) == required
        if answer is None:
            table[pending[covered]] = np.inf
        else:
            covered &= (pending & (answer.conflicts & oracle.all_objects)) == 0
            table[pending[covered]] = oracle.trip_duration(robot_index, answer)
        pending = pending[~covered]
    return table


def plan_single(oracle: CostOracle, lookahead: bool = True, budget: Budget | None = None, *, seed: int = 0,
                robot_index: int = 0) -> TaskPlanResult:
    """The optimal plan for robot ``robot_index`` alone (the others stay parked).

    ``lookahead`` and ``seed`` are accepted, as by every task planner, and
    unused: one robot has nobody to look ahead to, and the DP is exact.
    """
    budget = budget or Budget()
    n = oracle.n_objects
    if n > MAX_SINGLE_OBJECTS:
        raise ValueError(f"objects: the exact single-robot DP handles at most {MAX_SINGLE_OBJECTS} objects, got {n}")
    tables = []
    for object_index in range(n):
        budget.report(object_index, 2 * n)
        table = trip_table(oracle, robot_index, object_index, budget)
        if table is None:
            return TaskPlanResult(PlanStatus.TIMEOUT, message="single: time limit while tabulating trips")
        tables.append(table)
    full = (1 << n) - 1
    masks = np.arange(1 << n, dtype=np.int64)
    popcount = np.zeros(1 << n, dtype=np.int64)
    for bit in range(n):
        popcount += (masks >> bit) & 1
    best = np.full(1 << n, np.inf)
    best[0] = 0.0
    choice = np.full(1 << n, -1, dtype=np.int64)
    for size in range(1, n + 1):
        budget.report(n + size - 1, 2 * n)
        if budget.expired():
            return TaskPlanResult(PlanStatus.TIMEOUT, message="single: time limit in the subset recursion")
        removed = masks[popcount == size]
        for object_index in range(n):
            with_object = removed[(removed >> object_index) & 1 == 1]
            before = with_object ^ (1 << object_index)
            # Present when the object is taken: everything not removed before it.
            candidate = best[before] + tables[object_index][full & ~before]
            better = candidate < best[with_object]
            best[with_object[better]] = candidate[better]
            choice[with_object[better]] = object_index
    if not np.isfinite(best[full]):
        reachable = masks[np.isfinite(best)]
        most = int(reachable[np.argmax(popcount[reachable])])
        stuck = [oracle.scene.objects[i].name for i in range(n) if not most >> i & 1]
        return TaskPlanResult(PlanStatus.INFEASIBLE, message=f"objects {', '.join(stuck)}: robot "
                              f"{oracle.scene.robots[robot_index].name} can never retrieve them")
    budget.report(2 * n, 2 * n)
    order = []
    subset = full
    while subset:
        object_index = int(choice[subset])
        order.append(object_index)
        subset ^= 1 << object_index
    order.reverse()
    state = ScheduleState.initial(len(oracle.scene.robots))
    for object_index in order:
        following = advance(oracle, state, robot_index, object_index, lookahead=False)
        if following is None:  # the trip tables and the oracle's own query disagree
            raise RuntimeError(f"single: robot {oracle.scene.robots[robot_index].name} cannot retrieve object "
                               f"{oracle.scene.objects[object_index].name}, which the subset DP scheduled")
        state = following
    return TaskPlanResult(PlanStatus.SOLVED, state.trips(), float(best[full]), expanded=n << n)
