"""Task planners: who removes which object in which order.

Every planner takes a :class:`~mrcr_ompl.oracle.CostOracle` and returns a
:class:`~mrcr_ompl.task.result.TaskPlanResult`; :data:`TASK_PLANNERS` maps the
names of SPEC section 5 to them.
"""

from __future__ import annotations

from typing import Callable

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.astar import plan_astar
from mrcr_ompl.task.cpsat import plan_cpsat
from mrcr_ompl.task.dp import plan_dp
from mrcr_ompl.task.exhaustive import plan_exhaustive
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.mcts import plan_mcts
from mrcr_ompl.task.result import Budget, PlanStatus, TaskPlanResult
from mrcr_ompl.task.single import plan_single

#: (oracle, lookahead, budget) -> plan; randomized planners also take a keyword ``seed``.
TaskPlanner = Callable[..., TaskPlanResult]


def _single(oracle: CostOracle, lookahead: bool, budget: Budget) -> TaskPlanResult:
    # One robot has nobody to look ahead to.
    return plan_single(oracle, 0, budget)


TASK_PLANNERS: dict[str, TaskPlanner] = {
    "greedy": plan_greedy,
    "dp": plan_dp,
    "single": _single,
    "exhaustive": plan_exhaustive,
    "cpsat": plan_cpsat,
    "mcts": plan_mcts,
    "astar": plan_astar,
}

__all__ = ["TASK_PLANNERS", "Budget", "PlanStatus", "TaskPlanResult", "TaskPlanner"]
