"""The whole job: a scene in, a validated plan out (what ``mrcr plan`` runs).

scene -> oracle -> feasibility -> task planner -> executor -> validator. A plan
leaves this module only after :func:`mrcr_ompl.validate.validate_plan` accepted it;
an executed plan that fails validation is a bug, reported as such, never returned.
"""

from __future__ import annotations

import inspect
import logging
import time
from dataclasses import dataclass
from typing import Callable

from mrcr_ompl.coupled.planners import coupled_planner_names
from mrcr_ompl.execute import execute_task_plan
from mrcr_ompl.feasibility import InfeasibleScene, check_feasible
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.plan_format import Plan
from mrcr_ompl.scene import Scene
from mrcr_ompl.task import TASK_PLANNERS, Budget, PlanStatus
from mrcr_ompl.task.bounds import ANY_PLAN_BOUNDS, best_lower_bound
from mrcr_ompl.task.single import plan_single
from mrcr_ompl.validate import validate_plan

logger = logging.getLogger(__name__)

#: The coupled planners (:func:`mrcr_ompl.coupled.planners.solve`) execute a task
#: plan in rounds of joint motions (:mod:`mrcr_ompl.coupled.execute_coupled`).
#: ``vg-rvo`` answers motion queries too, but executes a task plan on its own.
COUPLED_MOTION_PLANNERS = tuple(name for name in coupled_planner_names() if name != "vg-rvo")

#: Objects up to which every plan reports the exact single-robot makespan.
SINGLE_BASELINE_OBJECTS = 15

MOTION_PLANNERS = ("vg", "vg-rvo", *COUPLED_MOTION_PLANNERS)

#: The oracle model each motion planner's task search runs on: ``vg-rvo`` is too
#: slow to simulate per search edge, so its search books the exit instead; the
#: coupled planners are far too slow for that, so their search uses ``vg``.
SEARCH_MODELS = {"vg": "vg", "vg-rvo": "vg-exit", **{name: "vg" for name in COUPLED_MOTION_PLANNERS}}


class PlanningFailure(Exception):
    """A planner found no plan within its limits (status in ``status``)."""

    def __init__(self, status: PlanStatus, message: str) -> None:
        super().__init__(message)
        self.status = status


class InvalidPlanError(RuntimeError):
    """The software produced a plan its own validator refuses: a bug."""


@dataclass(frozen=True)
class PlanRequest:
    """What to plan with: task and motion planner names, lookahead, seed, and a
    wall-clock limit in seconds (None for none)."""

    task: str = "dp"
    motion: str = "vg"
    lookahead: bool = True
    seed: int = 0
    time_limit: float | None = None


def plan_scene(scene: Scene, request: PlanRequest = PlanRequest(),
               progress: Callable[[int, int], None] | None = None) -> Plan:
    """Plan, execute and validate; returns a valid plan or raises.

    Raises
    ------
    ValueError
        Unknown planner names or a planner that refuses the instance size.
    InfeasibleScene
        The instance has no solution (exit code 3).
    PlanningFailure
        No plan within the time limit (exit code 4) or the planner gave up.
    InvalidPlanError
        The executed plan failed validation (a bug; exit code 1).
    """
    if request.task not in TASK_PLANNERS:
        raise ValueError(f"task: unknown task planner {request.task!r} (available: {', '.join(TASK_PLANNERS)})")
    if request.motion not in MOTION_PLANNERS:
        raise ValueError(f"motion: unknown motion planner {request.motion!r} (available: {', '.join(MOTION_PLANNERS)})")
    if request.motion in COUPLED_MOTION_PLANNERS:
        from mrcr_ompl.coupled.execute_coupled import check_coupled_size

        check_coupled_size(scene, request.motion)
    started = time.perf_counter()
    budget = Budget(request.time_limit, progress)
    oracle = CostOracle(scene, model=SEARCH_MODELS[request.motion])
    check_feasible(oracle)
    planner = TASK_PLANNERS[request.task]
    seeded = "seed" in inspect.signature(planner).parameters
    task_plan = (planner(oracle, request.lookahead, budget, seed=request.seed) if seeded
                 else planner(oracle, request.lookahead, budget))
    if task_plan.status is PlanStatus.INFEASIBLE:
        raise InfeasibleScene(task_plan.message)
    if not task_plan.solved:
        raise PlanningFailure(task_plan.status, task_plan.message)
    planning_time = time.perf_counter() - started
    # Bounds: mrcr_ompl.task.bounds (model tier unless named in ANY_PLAN_BOUNDS).
    lower_bound, breakdown = best_lower_bound(oracle, ("task_planner", task_plan.lower_bound))
    stats: dict = {"lower_bound": round(lower_bound, 6),
                   "lower_bound_any_plan": round(max(breakdown[name] for name in ANY_PLAN_BOUNDS), 6),
                   "lower_bounds": {name: round(value, 6) for name, value in breakdown.items()},
                   "task_status": task_plan.status.value}
    if task_plan.status is PlanStatus.TIMEOUT_WITH_SOLUTION:
        stats["task_message"] = task_plan.message
    # The seed paper's baseline T (not a bound, see bounds.py). Exact DP costs about
    # 1.5 s at n = 15 and doubles per object: computed for n <= 15, and only when the
    # time limit leaves room (none, or at least 10 s).
    if request.task == "single":
        stats["single_robot_makespan"] = round(task_plan.predicted_makespan, 6)
    elif oracle.n_objects <= SINGLE_BASELINE_OBJECTS and (request.time_limit is None or request.time_limit >= 10.0):
        single = plan_single(oracle, 0, Budget(request.time_limit))
        if single.solved:
            stats["single_robot_makespan"] = round(single.predicted_makespan, 6)
    if request.motion == "vg":
        execution = execute_task_plan(oracle, task_plan, lookahead=request.lookahead, task_planner=request.task,
                                      motion_planner=request.motion, seed=request.seed,
                                      planning_time=planning_time, stats=stats)
        if execution.plan is None:
            raise InfeasibleScene(execution.message)
        plan = execution.plan
    elif request.motion in COUPLED_MOTION_PLANNERS:
        from mrcr_ompl.coupled.execute_coupled import CoupledStatus, execute_coupled

        remaining = None if request.time_limit is None else max(0.0, request.time_limit - planning_time)
        coupled = execute_coupled(oracle, task_plan, request.motion, lookahead=request.lookahead,
                                  task_planner=request.task, seed=request.seed, planning_time=planning_time,
                                  stats=stats, time_limit=remaining, progress=progress)
        if coupled.status is CoupledStatus.INVALID:
            raise InvalidPlanError(f"{request.motion} produced an invalid plan (a bug): {coupled.message}")
        if coupled.status is not CoupledStatus.SOLVED or coupled.plan is None:
            raise PlanningFailure(PlanStatus.TIMEOUT, f"{request.motion} execution {coupled.status.value}: "
                                                      f"{coupled.message}")
        plan = coupled.plan
    else:
        from mrcr_ompl.motion.vg_rvo import VgRvoStatus, execute_vg_rvo

        result = execute_vg_rvo(oracle, task_plan, lookahead=request.lookahead, task_planner=request.task,
                                seed=request.seed, planning_time=planning_time, stats=stats)
        if result.status is VgRvoStatus.INVALID:
            raise InvalidPlanError(f"vg-rvo produced an invalid plan (a bug): {result.message}")
        if result.status is not VgRvoStatus.SOLVED or result.plan is None:
            raise PlanningFailure(PlanStatus.TIMEOUT, f"vg-rvo run {result.status.value}: {result.message}")
        plan = result.plan
    plan.planning_time = time.perf_counter() - started
    report = validate_plan(plan.to_json(), scene)
    if not report.valid:
        raise InvalidPlanError(f"the executed {request.task}/{request.motion} plan fails validation "
                               f"(a bug in mrcr_ompl.execute or the motion stack):\n{report.summary()}")
    return plan
