"""The task planners by name: what ``mrcr plan --task`` and ``mrcr bench --tasks`` accept.

Every planner is a function with one call::

    plan(oracle, lookahead=..., budget=..., seed=...) -> TaskPlanResult

(:class:`TaskPlanner`), so the pipeline calls any of them the same way.
Planners are found through "module:function" strings and imported on first use:
listing the names (for ``--help``) imports no planner and no solver.

A new task planner is a module in this package with such a function, and one
entry in :data:`TASK_PLANNER_ENTRIES`.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from mrcr_ompl.oracle import CostOracle
    from mrcr_ompl.task.result import Budget, TaskPlanResult


class TaskPlanner(Protocol):
    """The call every task planner takes.

    Parameters
    ----------
    oracle
        Trip feasibility and timing under the oracle's cost model.
    lookahead
        Whether robots may count the objects others are about to lift as gone
        from their lift time.
    budget
        Wall-clock limit and progress sink (None: no limit, no progress).
    seed
        Seeds the planner's randomness; deterministic planners accept and ignore it.
    """

    def __call__(self, oracle: CostOracle, *, lookahead: bool, budget: Budget | None,
                 seed: int) -> TaskPlanResult: ...


@dataclass(frozen=True)
class TaskPlannerEntry:
    """Where a task planner lives and what it is, in one line for ``--help``.

    ``anytime`` planners, cut by the time budget once they have found a plan,
    return their best one, so a caller can give them a share of a time limit
    and keep the rest for other work. The others are meant to finish: cut, they
    fail, or fall back to a plan no worse than greedy's (dp), so a caller gives
    them most of a limit.
    """

    module: str
    function: str
    summary: str
    anytime: bool = False
    #: Cores the planner searches on (CP-SAT's threads); a caller runs other
    #: work beside it only on the cores left.
    cores: int = 1

    def load(self) -> TaskPlanner:
        """The planner function (imports its module)."""
        planner: TaskPlanner = getattr(importlib.import_module(self.module), self.function)
        return planner


TASK_PLANNER_ENTRIES: dict[str, TaskPlannerEntry] = {
    "greedy": TaskPlannerEntry("mrcr_ompl.task.greedy", "plan_greedy",
                               "the free robot takes the object whose retrieval ends soonest"),
    "dp": TaskPlannerEntry("mrcr_ompl.task.dp", "plan_dp",
                           "dynamic programming over subsets of removed objects"),
    "single": TaskPlannerEntry("mrcr_ompl.task.single", "plan_single",
                               "the optimal plan of the first robot alone, the baseline"),
    "exhaustive": TaskPlannerEntry("mrcr_ompl.task.exhaustive", "plan_exhaustive",
                                   "brute force, optimal for the model, n <= 9"),
    "cpsat": TaskPlannerEntry("mrcr_ompl.task.cpsat", "plan_cpsat",
                              "an OR-Tools CP-SAT schedule with a proven lower bound", anytime=True,
                              cores=2),  # cpsat.WORKERS
    "mcts": TaskPlannerEntry("mrcr_ompl.task.mcts", "plan_mcts",
                             "Monte Carlo tree search with greedy rollouts, seeded", anytime=True),
    "astar": TaskPlannerEntry("mrcr_ompl.task.astar", "plan_astar",
                              "A*, optimal for the model, or its best plan and a proven bound at the time limit",
                              anytime=True),
}


def task_planner_names() -> list[str]:
    """The registered names, in registry order."""
    return list(TASK_PLANNER_ENTRIES)


def task_planner(name: str) -> TaskPlanner:
    """The planner registered as ``name``; ValueError naming the field ``task``."""
    entry = TASK_PLANNER_ENTRIES.get(name)
    if entry is None:
        raise ValueError(f"task: unknown task planner {name!r} (available: {', '.join(TASK_PLANNER_ENTRIES)})")
    return entry.load()


def is_anytime(name: str) -> bool:
    """Whether the planner registered as ``name`` returns its best plan when cut
    by its budget (False for an unknown name)."""
    entry = TASK_PLANNER_ENTRIES.get(name)
    return entry is not None and entry.anytime


def planner_cores(name: str) -> int:
    """Cores the planner registered as ``name`` searches on (1 for an unknown name)."""
    entry = TASK_PLANNER_ENTRIES.get(name)
    return 1 if entry is None else entry.cores


def task_planner_help() -> str:
    """Every planner as ``name (summary)``, for command-line help."""
    return "; ".join(f"{name} ({entry.summary})" for name, entry in TASK_PLANNER_ENTRIES.items())


class _LazyTaskPlanners(Mapping[str, TaskPlanner]):
    """Name -> planner, importing a planner's module only when it is looked up."""

    def __getitem__(self, name: str) -> TaskPlanner:
        if name not in TASK_PLANNER_ENTRIES:
            raise KeyError(name)
        return TASK_PLANNER_ENTRIES[name].load()

    def __iter__(self) -> Iterator[str]:
        return iter(TASK_PLANNER_ENTRIES)

    def __len__(self) -> int:
        return len(TASK_PLANNER_ENTRIES)


#: Name -> planner function, for ``TASK_PLANNERS[name](oracle, lookahead=..., ...)``.
TASK_PLANNERS: Mapping[str, TaskPlanner] = _LazyTaskPlanners()
