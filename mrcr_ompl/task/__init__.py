"""Task planners: who removes which object in which order.

Every planner takes a :class:`~mrcr_ompl.oracle.CostOracle` and returns a
:class:`~mrcr_ompl.task.result.TaskPlanResult`; :data:`TASK_PLANNERS` maps the
planner names to them (:mod:`mrcr_ompl.task.registry`), importing a planner only
when it is looked up.
"""

from mrcr_ompl.task.registry import TASK_PLANNERS, TaskPlanner, task_planner, task_planner_names
from mrcr_ompl.task.result import Budget, PlanStatus, TaskPlanResult

__all__ = ["TASK_PLANNERS", "Budget", "PlanStatus", "TaskPlanResult", "TaskPlanner", "task_planner",
           "task_planner_names"]
