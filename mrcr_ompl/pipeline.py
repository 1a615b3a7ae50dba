"""The whole job: a scene in, a validated plan out (what ``mrcr plan`` runs).

scene -> oracle -> feasibility -> task planner -> execution in the loop ->
validator. With ``refine`` (the default, for executors fast enough), the plan
returned is the one of the planner's candidates, the cost model's local optima
near them and their neighbours that executes fastest within the time limit (:mod:`mrcr_ompl.execution.refinement`);
without it, the planner's own plan, as the seed paper's planners give it. A plan
leaves this module only after :func:`mrcr_ompl.validate.validate_plan` accepted it;
an executed plan that fails validation is a bug, reported as such, never returned.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Any

from mrcr_ompl.errors import BadInput, InfeasibleScene, InvalidPlanError, MrcrError, NoPlanInTime
from mrcr_ompl.execution import ExecutionResult, ExecutionStatus, assemble_plan, check_scene, executor_entry
from mrcr_ompl.execution.head_start import HeadStart, head_start_applies
from mrcr_ompl.execution.refinement import default_workers, refine
from mrcr_ompl.feasibility import check_feasible
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.plan_format import Plan
from mrcr_ompl.scene import Scene
from mrcr_ompl.task import Budget, PlanStatus, TaskPlanResult, task_planner
from mrcr_ompl.task.bounds import ANY_PLAN_BOUNDS, best_lower_bound
from mrcr_ompl.task.registry import TaskPlanner, is_anytime, planner_cores
from mrcr_ompl.task.single import plan_single
from mrcr_ompl.validate import validate_plan

logger = logging.getLogger(__name__)

#: Objects up to which every plan reports the exact single-robot makespan, and
#: the share of a time limit its computation may take.
SINGLE_BASELINE_OBJECTS, SINGLE_BASELINE_SHARE = 15, 0.1


#: The former name of :class:`~mrcr_ompl.errors.NoPlanInTime`.
PlanningFailure = NoPlanInTime


#: Seconds of a time limit kept back from execution in the loop for making and
#: validating the plan, plus this share of the limit.
VALIDATION_RESERVE, VALIDATION_SHARE = 1.0, 0.03

#: With execution in the loop, or a slow executor (vg-rvo), and a time limit, the
#: share of the limit the task planner may use; the loop, or the one execution,
#: has the rest (an anytime planner would otherwise spend all of it
#: on the cost model, and a simulation of k = 5 robots and 25 objects takes
#: 10-20 s).
PLANNER_SHARE = 0.5

#: With execution in the loop, the relative gap to the optimum of the cost model
#: at which a planner that proves bounds (astar) leaves the rest of its share to
#: the loop (:attr:`~mrcr_ompl.task.result.Budget.enough_gap`): the model
#: predicts executed makespans only to within a few per cent (median absolute
#: errors of 1-9 % per planner at k = 2 without the loop, docs/benchmarks.md),
#: so a proof closer than that cannot tell which plan executes best; the loop
#: can.
LOOP_ENOUGH_GAP = 0.02

#: The same share for a planner that is not anytime (dp, greedy): it is meant
#: to finish (cut, greedy fails and dp falls back to greedy's plan), so it may
#: use most of the limit, leaving room for one execution.
EXACT_PLANNER_SHARE = 0.8


@dataclass(frozen=True)
class PlanRequest:
    """What to plan with: task and motion planner names, lookahead, seed, a
    wall-clock limit in seconds (None for none), and whether to choose the plan
    that executes best among the planner's candidates, the cost model's local
    optima near them and their neighbours (``refine``; only for executors fast enough, see
    :attr:`~mrcr_ompl.execution.registry.ExecutorEntry.refinable`).

    ``deterministic`` makes the same request give the same plan, byte for byte:
    the plan leaves out what the wall clock measured
    (:meth:`~mrcr_ompl.plan_format.Plan.without_wall_clock`) and, with a
    ``cache`` file, the cache hits, and execution in
    the loop, without a time limit, stops at its plan count rather than at its
    own default seconds. A stage cut by the time limit, or a planner that plans
    on a clock by design (``cpsat``, the coupled motion planners), still
    depends on how fast the machine was.

    ``cache`` names an SQLite file of the oracle's path and timing answers
    (:mod:`mrcr_ompl.oracle.cache`), read and extended, and shared safely by
    processes planning the same scene; opening it raises
    :class:`~mrcr_ompl.oracle.cache.OracleCacheError` when it cannot be used.

    ``workers`` is how many processes execution in the loop executes plans in
    (:mod:`mrcr_ompl.execution.refinement`; None: the environment variable
    ``MRCR_WORKERS``, else the cores this process may use, at most four).
    More judge more plans within a time limit; without one the plan is the
    same for any number.
    """

    task: str = "dp"
    motion: str = "vg"
    lookahead: bool = True
    seed: int = 0
    time_limit: float | None = None
    refine: bool = True
    deterministic: bool = False
    cache: str | os.PathLike[str] | None = None
    workers: int | None = None

    def __post_init__(self) -> None:
        if self.time_limit is not None and (isinstance(self.time_limit, bool) or not math.isfinite(self.time_limit)
                                            or self.time_limit <= 0):
            raise BadInput(f"time_limit: must be a finite number of seconds > 0 or None, got {self.time_limit!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise BadInput(f"seed: must be an integer >= 0, got {self.seed!r}")
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, int)
                                         or self.workers < 1):
            raise BadInput(f"workers: must be an integer >= 1 or None, got {self.workers!r}")


def plan_scene(scene: Scene, request: PlanRequest = PlanRequest(),
               progress: Callable[[int, int], None] | None = None) -> Plan:
    """Plan, execute and validate; returns a valid plan or raises.

    Parameters
    ----------
    scene
        The instance.
    request
        The planners and their settings (times in seconds).
    progress
        Receives (done, total) reports of the long stages.

    Returns
    -------
    Plan
        A plan :func:`mrcr_ompl.validate.validate_plan` accepts.

    Raises
    ------
    mrcr_ompl.errors.BadInput
        Unknown planner names, a planner that refuses the instance size, or an
        unusable ``request.cache`` (exit code 2; also a ValueError).
    mrcr_ompl.errors.InfeasibleScene
        The instance has no solution (exit code 3).
    mrcr_ompl.errors.NoPlanInTime
        No plan within the time limit, or the planner gave up (exit code 4).
    mrcr_ompl.errors.InvalidPlanError
        The executed plan failed validation (a bug; exit code 1).
    """
    try:
        return _plan_scene(scene, request, progress)
    except MrcrError:
        raise
    except ValueError as error:  # what the planners refuse, as the command line reports it
        raise BadInput(str(error)) from error


def _plan_scene(scene: Scene, request: PlanRequest, progress: Callable[[int, int], None] | None) -> Plan:
    """:func:`plan_scene` before its exceptions are named."""
    planner = task_planner(request.task)
    check_scene(request.motion, scene)
    started = time.perf_counter()
    # The single-robot baseline stays one robot's plan.
    refining = request.refine and executor_entry(request.motion).refinable and request.task != "single"
    planner_seconds = request.time_limit
    if request.time_limit is not None and (refining or executor_entry(request.motion).slow):
        # Executions (the loop's many, or one simulation) take seconds too. A
        # planner that is not anytime usually ends early and leaves the rest to
        # the loop; cut at half the limit it would fail outright.
        share = PLANNER_SHARE if is_anytime(request.task) else EXACT_PLANNER_SHARE
        planner_seconds = share * request.time_limit
    budget = Budget(planner_seconds, progress, enough_gap=LOOP_ENOUGH_GAP if refining else None)
    oracle = CostOracle(scene, model=executor_entry(request.motion).search_model, cache=request.cache)
    try:
        return _plan_with(oracle, scene, request, planner, refining, budget, started, progress)
    finally:
        oracle.close()


def _plan_with(oracle: CostOracle, scene: Scene, request: PlanRequest, planner: TaskPlanner, refining: bool,
               budget: Budget, started: float,
               progress: Callable[[int, int], None] | None) -> Plan:
    """:func:`plan_scene` once its oracle is open."""
    check_feasible(oracle)
    workers = default_workers() if request.workers is None else request.workers
    head_start = None
    if (refining and request.task != "greedy" and budget.seconds is not None
            and head_start_applies(workers, budget.seconds, request.deterministic, planner_cores(request.task))):
        # Greedy's loop on the second core while the planner searches on the first.
        head_start = HeadStart(oracle, request.motion, request.lookahead, request.seed, budget.seconds)
    try:
        task_plan = planner(oracle, lookahead=request.lookahead, budget=budget, seed=request.seed)
    finally:
        known = head_start.collect() if head_start is not None else None
    if task_plan.status is PlanStatus.INFEASIBLE:
        raise InfeasibleScene(task_plan.message)
    if not task_plan.solved:
        raise PlanningFailure(task_plan.status, task_plan.message)
    planning_time = time.perf_counter() - started
    # Bounds: mrcr_ompl.task.bounds (model tier unless named in ANY_PLAN_BOUNDS).
    lower_bound, breakdown = best_lower_bound(oracle, ("task_planner", task_plan.lower_bound))
    stats: dict[str, Any] = {"lower_bound": round(lower_bound, 6),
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
        # A statistic, so it may not eat the time the plan needs.
        single = plan_single(oracle, budget=Budget(None if request.time_limit is None
                                                   else SINGLE_BASELINE_SHARE * request.time_limit))
        if single.solved:
            stats["single_robot_makespan"] = round(single.predicted_makespan, 6)
    elapsed = time.perf_counter() - started
    remaining = None if request.time_limit is None else max(0.0, request.time_limit - elapsed)
    refinement = None
    if refining:
        loop_seconds = None
        if request.time_limit is not None:
            loop_seconds = max(0.0, request.time_limit - elapsed - VALIDATION_RESERVE
                               - VALIDATION_SHARE * request.time_limit)
        refinement = refine(oracle, task_plan, motion_planner=request.motion, lookahead=request.lookahead,
                            seed=request.seed, seconds=loop_seconds, progress=progress,
                            add_greedy=request.task != "greedy", clock=not request.deterministic,
                            workers=workers, known=known)
    if refinement is not None:
        stats["simulated_makespan"] = round(refinement.executed, 6)
        stats["refinement"] = refinement.stats()
        plan = checked_plan(oracle, refinement.task_plan, refinement.execution, request,
                            planning_time=planning_time, stats=stats)
    else:
        plan = execute_plan(oracle, task_plan, request, planning_time=planning_time, time_limit=remaining,
                            progress=progress, stats=stats)
    plan.planning_time = time.perf_counter() - started
    if not request.deterministic:
        return plan
    plan = plan.without_wall_clock()
    if request.cache is not None:
        # The hits depend on what the cache file already held.
        plan.stats.pop("cache_hits", None)
    return plan


def plan_decisions(scene: Scene, decisions: Iterable[tuple[str, str]], request: PlanRequest = PlanRequest(), *,
                   task_planner: str = "external",
                   progress: Callable[[int, int], None] | None = None) -> Plan:
    """Execute and validate a task plan made elsewhere, e.g. by a search over
    :meth:`~mrcr_ompl.oracle.CostOracle.apply`'s worlds: a valid plan or raises.

    Parameters
    ----------
    scene
        The instance.
    decisions
        (robot, object) names in the order they were decided, every object
        once: the ``apply`` calls that led from the initial world to a
        finished one. They are timed by the same scheduling model and then
        executed by ``request.motion``, as given (no execution in the loop).
    request
        The motion planner, lookahead, seed, time limit (s) and cache;
        ``request.task`` and ``request.refine`` are not used.
    task_planner
        The task planner's name the plan records.
    progress
        Receives the executor's (done, total) reports.

    Raises
    ------
    mrcr_ompl.errors.BadInput
        An unknown name, an object decided twice or never, or a decision the
        robot cannot carry out at that point (the message names it).
    mrcr_ompl.errors.InfeasibleScene, mrcr_ompl.errors.NoPlanInTime, mrcr_ompl.errors.InvalidPlanError
        As for :func:`plan_scene`.
    """
    from mrcr_ompl.task.schedule import ScheduleState, advance

    try:
        check_scene(request.motion, scene)
    except MrcrError:
        raise
    except ValueError as error:
        raise BadInput(str(error)) from error
    started = time.perf_counter()
    oracle = CostOracle(scene, model=executor_entry(request.motion).search_model, cache=request.cache)
    try:
        state = ScheduleState.initial(len(scene.robots))
        for number, (robot, scene_object) in enumerate(decisions):
            robot_index, object_index = scene.robot_index(robot), scene.object_index(scene_object)
            if state.assigned >> object_index & 1:
                raise BadInput(f"decisions[{number}]: object {scene_object!r} was decided before")
            following = advance(oracle, state, robot_index, object_index, request.lookahead)
            if following is None:
                raise BadInput(f"decisions[{number}]: robot {robot} cannot retrieve object {scene_object!r} "
                               f"after the decisions before it{'' if request.lookahead else ' (no lookahead)'}")
            state = following
        left = [o.name for index, o in enumerate(scene.objects) if not state.assigned >> index & 1]
        if left:
            raise BadInput(f"decisions: no robot takes {', '.join(left)}")
        task_plan = TaskPlanResult(PlanStatus.SOLVED, state.trips(), state.makespan)
        named = replace(request, task=task_planner, refine=False)
        remaining = None if request.time_limit is None else max(0.0, request.time_limit - (time.perf_counter()
                                                                                          - started))
        plan = execute_plan(oracle, task_plan, named, planning_time=time.perf_counter() - started,
                            time_limit=remaining, progress=progress)
    finally:
        oracle.close()
    return plan.without_wall_clock() if request.deterministic else plan


def execute_plan(oracle: CostOracle, task_plan: TaskPlanResult, request: PlanRequest, *,
                 planning_time: float = 0.0, time_limit: float | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 stats: Mapping[str, Any] | None = None) -> Plan:
    """Execute a solved task plan with the executor of ``request.motion``, make
    the plan and validate it: a valid plan or raises.

    Parameters
    ----------
    oracle
        The oracle the task plan was made with.
    task_plan
        A solved task plan.
    request
        The motion planner, and the task planner name, lookahead and seed the
        plan records (``request.time_limit`` is not used: see ``time_limit``).
    planning_time
        Seconds spent before execution, recorded in the plan.
    time_limit
        Wall-clock seconds the execution may take (None: no limit).
    progress
        Receives the executor's (done, total) reports.
    stats
        More entries for the plan's ``stats``.

    Raises
    ------
    InfeasibleScene
        A trip of the task plan cannot be made in the executed world.
    PlanningFailure
        The execution got stuck or ran out of time (status TIMEOUT).
    InvalidPlanError
        The executed plan failed validation (a bug).
    """
    executor = executor_entry(request.motion).load()
    execution = executor(oracle, task_plan, motion_planner=request.motion, lookahead=request.lookahead,
                         seed=request.seed, time_limit=time_limit, progress=progress)
    return checked_plan(oracle, task_plan, execution, request, planning_time=planning_time, stats=stats)


def checked_plan(oracle: CostOracle, task_plan: TaskPlanResult, execution: ExecutionResult, request: PlanRequest, *,
                 planning_time: float = 0.0, stats: Mapping[str, Any] | None = None) -> Plan:
    """The validated plan of an execution of ``task_plan``, or the exception its
    failure means (see :func:`execute_plan`)."""
    if execution.status is ExecutionStatus.INFEASIBLE:
        raise InfeasibleScene(execution.message)
    if not execution.solved:
        raise PlanningFailure(PlanStatus.TIMEOUT, f"{request.motion} execution {execution.status.value}: "
                                                  f"{execution.message}")
    plan = assemble_plan(oracle, task_plan, execution, task_planner=request.task, motion_planner=request.motion,
                         lookahead=request.lookahead, seed=request.seed, planning_time=planning_time, stats=stats)
    report = validate_plan(plan.to_json(), oracle.scene)
    if not report.valid:
        raise InvalidPlanError(f"the executed {request.task}/{request.motion} plan fails validation "
                               f"(a bug in the {request.motion} executor or the motion stack):\n"
                               f"{report.summary()}")
    return plan
