"""Brute force over every schedule: the test oracle for small instances.

Enumerates every sequence of (robot, object) decisions of the scheduling model in
:mod:`mrcr_ompl.task.schedule`, depth first, with one sound pruning rule: a
partial schedule whose makespan already reaches the best complete one cannot
improve on it (makespans never decrease as trips are added). The result is the
optimum of that model, against which the other planners are tested.
"""

from __future__ import annotations

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.result import Budget, PlanStatus, TaskPlanResult
from mrcr_ompl.task.schedule import ScheduleState, advance

#: More objects than this make brute force pointless (n! k^n schedules).
MAX_EXHAUSTIVE_OBJECTS = 9


def plan_exhaustive(oracle: CostOracle, lookahead: bool = True, budget: Budget | None = None, *,
                    seed: int = 0) -> TaskPlanResult:
    """The optimal schedule of the model, by exhaustive search.

    Deterministic: ``seed`` is accepted, as by every task planner, and unused.
    """
    budget = budget or Budget()
    n = oracle.n_objects
    if n > MAX_EXHAUSTIVE_OBJECTS:
        raise ValueError(f"task: exhaustive search takes at most {MAX_EXHAUSTIVE_OBJECTS} objects, got {n}")
    robots = len(oracle.scene.robots)
    best: ScheduleState | None = None
    expanded = 0
    stack = [ScheduleState.initial(robots)]
    while stack:
        if budget.expired():
            return TaskPlanResult(PlanStatus.TIMEOUT, message="exhaustive ran out of time", expanded=expanded)
        state = stack.pop()
        if best is not None and state.makespan >= best.makespan - 1e-9:
            continue
        if state.assigned == oracle.all_objects:
            best = state
            continue
        for object_index in reversed(range(n)):
            if state.assigned >> object_index & 1:
                continue
            for robot_index in reversed(range(robots)):
                expanded += 1
                child = advance(oracle, state, robot_index, object_index, lookahead)
                if child is not None:
                    stack.append(child)
    if best is None:
        return TaskPlanResult(PlanStatus.INFEASIBLE, message="no schedule removes every object", expanded=expanded)
    return TaskPlanResult(PlanStatus.SOLVED, best.trips(), best.makespan, expanded=expanded)
