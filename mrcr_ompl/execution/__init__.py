"""Execution: a task plan becomes timed, collision-free motion for every robot.

One interface for every motion planner: :data:`~mrcr_ompl.execution.registry.
EXECUTORS` maps a motion planner name to its executor, each executor returns an
:class:`~mrcr_ompl.execution.result.ExecutionResult` with one status enum, and
:func:`~mrcr_ompl.execution.result.assemble_plan` makes the plan from it. The
pipeline (:func:`mrcr_ompl.pipeline.plan_scene`) validates the plan, once.
"""

from mrcr_ompl.execution.registry import (
    EXECUTORS,
    MAX_COUPLED_ROBOTS,
    Executor,
    ExecutorEntry,
    check_scene,
    executor_entry,
    motion_planner_names,
)
from mrcr_ompl.execution.result import ExecutionResult, ExecutionStatus, assemble_plan

__all__ = ["EXECUTORS", "MAX_COUPLED_ROBOTS", "ExecutionResult", "ExecutionStatus", "Executor", "ExecutorEntry",
           "assemble_plan", "check_scene", "executor_entry", "motion_planner_names"]
