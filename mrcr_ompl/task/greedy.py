"""Greedy task planner: each free robot takes the nearest accessible object.

After the seed paper's greedy baseline (Tang, Han, Yu, IROS 2020): the robot that
becomes free first (ties: lower index) takes, among the objects nobody has taken,
the one whose retrieval ends soonest (ties: lower object index). "Nearest" is
measured in time, which is travel distance over speed with the corners and the
pick and drop included. A robot with nothing accessible waits for the next lift.
"""

from __future__ import annotations

from mrcr_ompl.oracle import CostOracle, Retrieval
from mrcr_ompl.task.result import Budget, PlanStatus, TaskPlanResult
from mrcr_ompl.task.schedule import ScheduleState, advance, retrieval_end_floor


def plan_greedy(oracle: CostOracle, lookahead: bool = True, budget: Budget | None = None, *,
                seed: int = 0) -> TaskPlanResult:
    """Plan greedily. Fails (INFEASIBLE) when at some point no robot can retrieve
    any remaining object even after every lift in flight.

    Deterministic: ``seed`` is accepted, as by every task planner, and unused.
    """
    return complete_greedily(oracle, ScheduleState.initial(len(oracle.scene.robots)), lookahead, budget, "greedy")


def complete_greedily(oracle: CostOracle, state: ScheduleState, lookahead: bool = True,
                      budget: Budget | None = None, name: str = "greedy") -> TaskPlanResult:
    """Assign the objects ``state`` leaves unassigned by the greedy rule, from ``state`` on.

    The plan of :func:`plan_greedy` from the initial state; from a partial state
    of another search (dp's best, when its time runs out) it completes that
    search's decisions. ``name`` names the planner in a failure's message.
    """
    budget = budget or Budget()
    robots = len(oracle.scene.robots)
    expanded = 0
    while state.assigned != oracle.all_objects:
        if budget.expired():
            return TaskPlanResult(PlanStatus.TIMEOUT, message=f"{name} ran out of time", expanded=expanded)
        order = sorted(range(robots), key=lambda index: (max(state.ready[index], state.decision_time), index))
        best = None
        for robot_index in order:
            best = nearest_retrieval(oracle, state, robot_index, lookahead)
            expanded += oracle.n_objects
            if best is not None:
                break
        if best is None:
            remaining = [oracle.scene.objects[i].name for i in range(oracle.n_objects) if not state.assigned >> i & 1]
            return TaskPlanResult(PlanStatus.INFEASIBLE, message=f"objects {', '.join(remaining)}: none can be "
                                  "retrieved by any robot", expanded=expanded)
        state = best
        budget.report(bin(state.assigned).count("1"), oracle.n_objects)
    return TaskPlanResult(PlanStatus.SOLVED, state.trips(), state.makespan, expanded=expanded)


def nearest_retrieval(oracle: CostOracle, state: ScheduleState, robot_index: int,
                      lookahead: bool) -> ScheduleState | None:
    """The state after the robot takes the object whose retrieval ends first.

    Timing a path is the expensive part, so candidates are timed in the order of
    a proven lower bound on their end
    (:func:`~mrcr_ompl.task.schedule.retrieval_end_floor`) and the search stops
    once that bound passes the best end found: the result is the same as timing
    them all.
    """
    decision_time = max(state.ready[robot_index], state.decision_time)
    unassigned = oracle.all_objects & ~state.assigned
    in_flight = state.in_flight(decision_time, robot_index)
    bounds = []
    for object_index in range(oracle.n_objects):
        if unassigned >> object_index & 1:
            bound = retrieval_end_floor(oracle, unassigned, in_flight, robot_index, object_index, decision_time,
                                        lookahead)
            if bound < float("inf"):
                bounds.append((bound, object_index))
    bounds.sort()
    best: ScheduleState | None = None
    best_trip: Retrieval | None = None  # best's decided trip
    for bound, object_index in bounds:
        if best_trip is not None and bound > best_trip.end + 1e-9:
            break
        candidate = advance(oracle, state, robot_index, object_index, lookahead)
        if candidate is None:
            continue
        trip = candidate.decided_trip()
        if best_trip is None or trip.end < best_trip.end - 1e-9 or (
                abs(trip.end - best_trip.end) <= 1e-9 and object_index < best_trip.object_index):
            best, best_trip = candidate, trip
    return best
