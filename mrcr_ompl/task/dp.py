"""Dynamic programming over subsets for k robots (the seed's Algorithm 1).

Tang, Han and Yu (IROS 2020) extend the single-robot subset DP to k robots by
keeping, for each subset of removed objects, when each robot becomes available.
The subset alone is not a sufficient state (which robot is free when, and
where, matters too), so this is an
approximation: for each subset only the best state is kept, ranked by makespan
and then by total robot availability time. Every (object, robot) extension of a
kept state is tried, with the transition of :mod:`mrcr_ompl.task.schedule`. With
one robot the state *is* sufficient and the DP is exact.

Most extensions lose to one already made for the same subset. Both parts of
the rank grow with the new trip's end, so an extension whose proven floor on
that end (:func:`~mrcr_ompl.task.schedule.retrieval_end_floor`: the timed
drive, the least congestion stretch, no waits) already ranks no better than
the kept one is settled without timing the trip; the result is the same as
timing them all, with about 60 % of the trips untimed at n = 15.

The last layer's extensions are all complete plans: the best few distinct ones
are kept as the result's candidates, for execution in the loop to choose among.

Under a time limit dp first makes greedy's plan. Cut short, it returns the
better of that plan and its best state of the deepest layer reached, completed
by the greedy rule, as ``timeout-with-solution``: at n = 15 dp needs tens of
seconds, and a loaded machine can take it past its share of a time limit,
while greedy's plan is a second's work.
"""

from __future__ import annotations

import time

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.greedy import complete_greedily
from mrcr_ompl.task.result import Budget, CandidatePool, PlanStatus, TaskPlanResult
from mrcr_ompl.task.schedule import ScheduleState, plan_retrieval, retrieval_end_floor, successor

#: Seconds taken off a trip's floor before it settles an extension untimed, so
#: that rounding never settles one that ties the kept rank (ties are common: a
#: robot's trips in either order end at the same time when nothing waits).
FLOOR_SLACK = 1e-9


def plan_dp(oracle: CostOracle, lookahead: bool = True, budget: Budget | None = None, *,
            seed: int = 0) -> TaskPlanResult:
    """Plan by DP over subsets, layer by layer (subsets of equal size).

    Deterministic: ``seed`` is accepted, as by every task planner, and unused.
    """
    budget = budget or Budget()
    robots = len(oracle.scene.robots)
    layer: dict[int, ScheduleState] = {0: ScheduleState.initial(robots)}
    pool = CandidatePool(robots)
    expanded = 0
    fallback = None
    if budget.seconds is not None:
        # What a cut returns, made while there is time (a second at n = 15).
        started = time.monotonic()
        fallback = complete_greedily(oracle, layer[0], lookahead, Budget(budget.remaining()), name="dp")
        fallback_seconds = time.monotonic() - started
        expanded += fallback.expanded
    for size in range(oracle.n_objects):
        budget.report(size, oracle.n_objects)
        following: dict[int, ScheduleState] = {}
        ranks: dict[int, tuple[float, float]] = {}
        for assigned in sorted(layer):
            if budget.expired():
                if fallback is None or not fallback.solved:
                    return TaskPlanResult(PlanStatus.TIMEOUT, message="dp ran out of time", expanded=expanded)
                return _cut_short(oracle, lookahead, fallback, fallback_seconds, layer | following, expanded, pool)
            state = layer[assigned]
            unassigned = oracle.all_objects & ~assigned
            busy = sum(state.ready)
            for robot_index in range(robots):
                decision_time = max(state.ready[robot_index], state.decision_time)
                in_flight = state.in_flight(decision_time, robot_index)
                booked = state.booked(decision_time, robot_index)
                others = state.busy(decision_time, robot_index)
                under_way = state.under_way(decision_time, robot_index)
                for object_index in range(oracle.n_objects):
                    if not unassigned >> object_index & 1:
                        continue
                    expanded += 1
                    key = assigned | (1 << object_index)
                    kept = ranks.get(key)
                    if kept is not None:
                        # The rank grows with the trip's end: a floor that cannot
                        # beat the kept rank (nor enter the pool) settles it untimed.
                        floor = retrieval_end_floor(oracle, unassigned, in_flight, robot_index, object_index,
                                                    decision_time, lookahead) - FLOOR_SLACK
                        least = (max(state.makespan, floor), busy - state.ready[robot_index] + floor)
                        if least >= kept and not (key == oracle.all_objects and pool.admits(least[0])):
                            continue
                    retrieval = plan_retrieval(oracle, unassigned, in_flight, robot_index, object_index,
                                               decision_time, lookahead, booked, others, under_way)
                    if retrieval is None:
                        continue
                    # Rank before building the state: most extensions lose.
                    rank = (max(state.makespan, retrieval.end), busy - state.ready[robot_index] + retrieval.end)
                    if key == oracle.all_objects and pool.admits(rank[0]):
                        pool.offer(rank[0], state.trips() + [retrieval])
                    if key not in ranks or rank < ranks[key]:
                        ranks[key] = rank
                        following[key] = successor(state, retrieval, decision_time)
        if not following:
            largest = max(layer)
            stuck = [oracle.scene.objects[i].name for i in range(oracle.n_objects) if not largest >> i & 1]
            return TaskPlanResult(PlanStatus.INFEASIBLE, message=f"objects {', '.join(stuck)}: none can be "
                                  "retrieved by any robot", expanded=expanded)
        layer = following
    budget.report(oracle.n_objects, oracle.n_objects)
    final = layer[oracle.all_objects]
    return TaskPlanResult(PlanStatus.SOLVED, final.trips(), final.makespan, expanded=expanded,
                          candidates=pool.best_first())


def _cut_short(oracle: CostOracle, lookahead: bool, fallback: TaskPlanResult, fallback_seconds: float,
               kept: dict[int, ScheduleState], expanded: int, pool: CandidatePool) -> TaskPlanResult:
    """dp's result when its budget ran out: the better (predicted) of greedy's
    plan (``fallback``, made first) and dp's deepest best kept state completed
    greedily; the other becomes a candidate.

    A partial state is ranked by its makespan so far, so its completion may
    predict worse than greedy's plan. The completion assigns fewer objects than
    greedy's plan did, so it gets as long as that took (``fallback_seconds``) and
    is dropped if it does not finish: a cut overruns its budget by at most that.
    """
    depth = max(bin(key).count("1") for key in kept)
    deepest = [state for key, state in kept.items() if bin(key).count("1") == depth]
    best = min(deepest, key=lambda state: (state.makespan, sum(state.ready)))
    message = f"dp ran out of time after assigning {depth} of {oracle.n_objects} objects; returned "
    pool.offer(fallback.predicted_makespan, fallback.trips)
    chosen, how = fallback, "greedy's plan"
    if depth > 0:
        completion = complete_greedily(oracle, best, lookahead, Budget(fallback_seconds), name="dp")
        expanded += completion.expanded
        if completion.solved:
            pool.offer(completion.predicted_makespan, completion.trips)
            if completion.predicted_makespan < fallback.predicted_makespan:
                chosen, how = completion, "its best state there, completed greedily"
    return TaskPlanResult(PlanStatus.TIMEOUT_WITH_SOLUTION, chosen.trips, chosen.predicted_makespan,
                          message=message + how, expanded=expanded, candidates=pool.best_first())
