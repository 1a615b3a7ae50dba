"""What every executor returns, and the one place a plan is put together.

An executor turns a solved task plan into motion: pick and drop events and a
timed trajectory per robot (:class:`ExecutionResult`). :func:`assemble_plan`
makes the ``mrcr-plan/1`` :class:`~mrcr_ompl.plan_format.Plan` from it; checking
the plan is the validator's job, done once by the pipeline.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from mrcr_ompl.plan_format import Event, Plan, RobotTrajectory
from mrcr_ompl.task.prediction import predicted_makespan

if TYPE_CHECKING:
    from mrcr_ompl.oracle import CostOracle
    from mrcr_ompl.task.result import TaskPlanResult


class ExecutionStatus(enum.Enum):
    """Outcome of an execution, whichever executor ran it."""

    SOLVED = "solved"
    #: A trip of the task plan cannot be made in the world as executed.
    INFEASIBLE = "infeasible"
    #: The robots made no progress (a deadlock the executor could not resolve).
    STUCK = "stuck"
    #: A time limit (wall-clock or simulated) ran out.
    TIMEOUT = "timeout"


@dataclass
class ExecutionResult:
    """An executed task plan, or why there is none.

    Attributes
    ----------
    status
        SOLVED when every trip was executed; then ``events`` and ``trajectories``
        hold the motion.
    events
        Picks and drops (seconds), in the order they happened.
    trajectories
        Robot name -> its samples from t = 0 to the end of the last event.
    stats
        The executor's own counters (simulation steps, rounds, ...), recorded
        in the plan's ``stats``.
    message
        Why the execution failed, naming robots and objects; empty when solved.
    """

    status: ExecutionStatus
    events: list[Event] = field(default_factory=list)
    trajectories: dict[str, RobotTrajectory] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)
    message: str = ""

    @property
    def solved(self) -> bool:
        return self.status is ExecutionStatus.SOLVED

    @property
    def makespan(self) -> float:
        """End of the last event (s); 0 without events."""
        return max((event.end for event in self.events), default=0.0)


def assemble_plan(oracle: CostOracle, task_plan: TaskPlanResult, execution: ExecutionResult, *, task_planner: str,
                  motion_planner: str, lookahead: bool, seed: int, planning_time: float = 0.0,
                  stats: Mapping[str, Any] | None = None) -> Plan:
    """The plan of a solved execution (not yet validated).

    Parameters
    ----------
    oracle
        The oracle the task plan was made with; its counters go into ``stats``.
    task_plan
        The executed task plan: it gives each robot's objects in order and the
        makespan the search ranked it by (``stats.search_makespan``; the
        prediction, ``stats.predicted_makespan``, times the same orders with
        the prediction's terms: :mod:`mrcr_ompl.task.prediction`).
    execution
        A SOLVED execution of ``task_plan``.
    task_planner, motion_planner, lookahead, seed
        Recorded in the plan.
    planning_time
        Seconds spent planning, recorded in the plan.
    stats
        More entries for the plan's ``stats``, after the executor's own.
    """
    if not execution.solved:
        raise ValueError(f"execution: status {execution.status.value}, only a solved execution makes a plan")
    scene = oracle.scene
    assignments: dict[str, list[str]] = {robot.name: [] for robot in scene.robots}
    for trip in task_plan.trips:
        assignments[scene.robots[trip.robot_index].name].append(scene.objects[trip.object_index].name)
    events = sorted(execution.events, key=lambda event: (event.start, event.robot))
    predicted = predicted_makespan(oracle, task_plan.trips, lookahead)
    plan_stats: dict[str, Any] = {"predicted_makespan": round(predicted, 6),
                                  "search_makespan": round(task_plan.predicted_makespan, 6), **execution.stats,
                                  "oracle_queries": oracle.stats.queries, "cache_hits": oracle.stats.cache_hits}
    plan_stats.update(stats or {})
    return Plan(scene_name=scene.name, scene_sha256=scene.sha256(), task_planner=task_planner,
                motion_planner=motion_planner, lookahead=lookahead, seed=seed, makespan=execution.makespan,
                planning_time=planning_time, assignments=assignments, events=events,
                trajectories=dict(execution.trajectories), stats=plan_stats)
