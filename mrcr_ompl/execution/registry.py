"""The executors by motion planner name: what ``mrcr plan --motion`` accepts.

Every motion planner executes a task plan through one executor function with
one call (:class:`Executor`), and names the cost model the task search runs on
(:attr:`ExecutorEntry.search_model`): executing a plan is too slow to do per
search edge, so the search believes a cheaper model of what the executor does.

- ``vg``: each trip alone on the visibility graph; a robot waits in the depot
  until its whole timed trip is clear of every other robot's
  (:mod:`mrcr_ompl.execution.waiting`). Search model ``vg``.
- ``vg-rvo``: all robots drive at once on visibility-graph guidance, ORCA and
  a braking safety layer keep them apart (:mod:`mrcr_ompl.execution.concurrent`).
  Search model ``vg-exit``, which books the exit.
- every coupled planner of :mod:`mrcr_ompl.coupled` but vg-rvo (dRRT*, dRRT,
  OMPL's planners): robots move in rounds of joint motions, at most
  :data:`MAX_COUPLED_ROBOTS` of them (:mod:`mrcr_ompl.execution.rounds`).
  Search model ``vg``.

Executors are found through "module:function" strings and imported on first use.
A new motion planner for task plans is an executor function and one entry here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from mrcr_ompl.coupled.planners import coupled_planner_names

if TYPE_CHECKING:
    from mrcr_ompl.execution.result import ExecutionResult
    from mrcr_ompl.oracle import CostOracle
    from mrcr_ompl.scene import Scene
    from mrcr_ompl.task.result import TaskPlanResult

#: The most robots a coupled execution plans together: the composite space has
#: 2k dimensions, and coupled planners slow down sharply with k.
MAX_COUPLED_ROBOTS = 4


class Executor(Protocol):
    """The call every executor takes.

    Parameters
    ----------
    oracle
        The oracle the task plan was made with (paths, grasp poses, timing).
    task_plan
        A solved task plan; each robot removes its objects in the order they
        appear in ``task_plan.trips``.
    motion_planner
        The name the executor was chosen by (a coupled executor runs that planner).
    lookahead
        Whether robots may count objects others are about to lift as gone.
    seed
        Seeds the executor's randomness.
    time_limit
        Wall-clock seconds the execution may take (None: no limit); executors
        bounded by simulated time instead document so.
    progress
        Receives (units done, units in all) as the execution goes.
    """

    def __call__(self, oracle: CostOracle, task_plan: TaskPlanResult, *, motion_planner: str, lookahead: bool,
                 seed: int, time_limit: float | None,
                 progress: Callable[[int, int], None] | None) -> ExecutionResult: ...


@dataclass(frozen=True)
class ExecutorEntry:
    """Where a motion planner's executor lives and what it needs.

    Attributes
    ----------
    module, function
        The executor function (:class:`Executor`).
    search_model
        The :class:`~mrcr_ompl.oracle.CostOracle` model the task search runs on.
    summary
        One line for ``--help``.
    max_robots
        The most robots it takes (None: any number).
    refinable
        Whether it is fast enough (well under a second or two per plan) to judge
        many candidate plans by executing them
        (:mod:`mrcr_ompl.execution.refinement`).
    slow
        Whether one execution takes seconds (a simulation), so that a time limit
        must leave room for it after the task search.
    """

    module: str
    function: str
    search_model: str
    summary: str
    max_robots: int | None = None
    refinable: bool = False
    slow: bool = False

    def load(self) -> Executor:
        """The executor function (imports its module)."""
        executor: Executor = getattr(importlib.import_module(self.module), self.function)
        return executor


def _coupled_entry(name: str) -> ExecutorEntry:
    return ExecutorEntry("mrcr_ompl.execution.rounds", "execute_in_rounds", "vg",
                         "robots move in rounds of joint motions", MAX_COUPLED_ROBOTS)


EXECUTORS: dict[str, ExecutorEntry] = {
    "vg": ExecutorEntry("mrcr_ompl.execution.waiting", "execute_with_waiting", "vg",
                        "robots wait at the depot until their trip is clear", refinable=True),
    "vg-rvo": ExecutorEntry("mrcr_ompl.execution.concurrent", "execute_concurrently", "vg-exit",
                            "robots move at once, ORCA resolves conflicts", refinable=True, slow=True),
    **{name: _coupled_entry(name) for name in coupled_planner_names() if name != "vg-rvo"},
}


def motion_planner_names() -> list[str]:
    """The motion planners a task plan can be executed with, in registry order."""
    return list(EXECUTORS)


def executor_entry(name: str) -> ExecutorEntry:
    """The entry of motion planner ``name``; ValueError naming the field ``motion``."""
    entry = EXECUTORS.get(name)
    if entry is None:
        raise ValueError(f"motion: unknown motion planner {name!r} (available: {', '.join(EXECUTORS)})")
    return entry


def check_scene(name: str, scene: Scene) -> None:
    """Refuse a scene motion planner ``name`` cannot execute in; ValueError naming ``motion``."""
    entry = executor_entry(name)
    if entry.max_robots is not None and len(scene.robots) > entry.max_robots:
        raise ValueError(f"motion: coupled planner {name!r} plans all robots in one composite space and takes "
                         f"at most {entry.max_robots} robots; the scene has {len(scene.robots)} "
                         "(use vg or vg-rvo)")


def motion_planner_help() -> str:
    """Every motion planner with its summary, for command-line help (coupled
    planners, which share one summary, in one group)."""
    single = [f"{name} ({entry.summary})" for name, entry in EXECUTORS.items() if entry.max_robots is None]
    coupled = [name for name, entry in EXECUTORS.items() if entry.max_robots is not None]
    text = "; ".join(single)
    if coupled:
        text += (f"; or a coupled planner for k <= {MAX_COUPLED_ROBOTS} ({', '.join(coupled)}: "
                 f"{_coupled_entry(coupled[0]).summary})")
    return text
