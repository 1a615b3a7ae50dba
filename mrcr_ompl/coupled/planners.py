"""Every multi-robot motion planner behind one call: :func:`solve`.

Most planners return the geometric composite path; :func:`solve` times it for
all robots on one clock (:mod:`mrcr_ompl.coupled.sync_timing`), checks the timed
motion with the exact composite checker, and fills the statistics, so that every
planner is compared on the same footing. A planner that simulates its robots
(``vg-rvo``) returns its trajectory already timed; :func:`solve` does not retime
it but checks it as it is: the same checker and limits, plus its start at the
starts and its end at the goals. A planner whose answer fails its check is
reported as FAILED, never as solved.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from mrcr_ompl.coupled.query import MultiRobotQuery, MultiRobotResult, QueryStatus, SynchronizedTrajectory, path_length

#: Clearance (m) every coupled planner plans with, beyond the robots' radii.
PLANNING_CLEARANCE = 0.02


@dataclass(frozen=True)
class PlannerEntry:
    """How :func:`solve` finds a planner and checks its answers.

    Attributes
    ----------
    module, function
        Where the planner is; the function takes (query, clearance in m) and
        returns a :class:`~mrcr_ompl.coupled.query.MultiRobotResult` with the
        geometric path, or with the path and its timed trajectory.
    check_share
        The answer must clear walls, objects, parked robots and the other robots
        by ``check_share`` times the planning clearance (m). Geometric planners
        plan with the whole clearance and are checked with half of it (the rest
        absorbs rounding). vg-rvo keeps only millimetre buffers: its braking
        safety layer guarantees that discs never overlap, not a margin, so it is
        checked at clearance 0.
    goal_tolerance
        For a timed answer: how far (m) each robot may end from its goal. vg-rvo
        counts a robot as arrived within its ``ARRIVAL_TOLERANCE`` (1 cm).
    """

    module: str
    function: str
    check_share: float = 0.5
    goal_tolerance: float = 0.0


_PLANNERS: dict[str, PlannerEntry] = {
    "drrt-star": PlannerEntry("mrcr_ompl.coupled.drrt", "solve_drrt_star"),
    "drrt": PlannerEntry("mrcr_ompl.coupled.drrt", "solve_drrt"),
    "ompl-rrtconnect": PlannerEntry("mrcr_ompl.coupled.ompl_planners", "solve_rrtconnect"),
    "ompl-rrtstar": PlannerEntry("mrcr_ompl.coupled.ompl_planners", "solve_rrtstar"),
    "ompl-prmstar": PlannerEntry("mrcr_ompl.coupled.ompl_planners", "solve_prmstar"),
    "ompl-kpiece": PlannerEntry("mrcr_ompl.coupled.ompl_planners", "solve_kpiece"),
    "ompl-bitstar": PlannerEntry("mrcr_ompl.coupled.ompl_planners", "solve_bitstar"),
    "ompl-aorrtc": PlannerEntry("mrcr_ompl.coupled.ompl_planners", "solve_aorrtc"),
    "vg-rvo": PlannerEntry("mrcr_ompl.coupled.vg_rvo_query", "solve_vg_rvo", check_share=0.0, goal_tolerance=0.01),
}


def coupled_planner_names() -> list[str]:
    """Names :func:`solve` accepts."""
    return list(_PLANNERS)


def planner_entry(name: str) -> PlannerEntry:
    """The registry entry of ``name``; raises ValueError for an unknown name."""
    if name not in _PLANNERS:
        raise ValueError(f"planner: unknown coupled planner {name!r} (available: {', '.join(_PLANNERS)})")
    return _PLANNERS[name]


def _planner(name: str) -> Callable[[MultiRobotQuery, float], MultiRobotResult]:
    entry = planner_entry(name)
    return getattr(importlib.import_module(entry.module), entry.function)


def solve(query: MultiRobotQuery, name: str, clearance: float = PLANNING_CLEARANCE) -> MultiRobotResult:
    """Answer ``query`` with the planner ``name``: a checked, timed result."""
    from mrcr_ompl.coupled.sync_timing import check_synchronized, time_synchronized

    started = time.perf_counter()
    entry = planner_entry(name)
    check_clearance = clearance * entry.check_share
    result = _planner(name)(query, clearance)
    result.planner = name
    if result.status is QueryStatus.SOLVED and result.trajectory is not None:
        trajectory = result.trajectory
        problems = _end_problems(query, trajectory, entry.goal_tolerance)
        problems += check_synchronized(query, trajectory, check_clearance)
        if problems:
            return MultiRobotResult(QueryStatus.FAILED, name, stats=result.stats,
                                    message=f"the trajectory of {name} fails its check: {problems[0]}")
        result.stats.path_length = path_length(result.path if result.path is not None else trajectory.xy)
        result.stats.makespan = trajectory.duration
    elif result.status is QueryStatus.SOLVED:
        checker = query.checker(check_clearance)
        if result.path is None or not checker.path_valid(result.path):
            return MultiRobotResult(QueryStatus.FAILED, name, stats=result.stats,
                                    message=f"{name} returned a path that collides or leaves the free space")
        result.stats.path_length = path_length(result.path)
        trajectory = time_synchronized(query, result.path)
        problems = check_synchronized(query, trajectory, check_clearance)
        if problems:
            return MultiRobotResult(QueryStatus.FAILED, name, stats=result.stats,
                                    message=f"the timed motion of {name}'s path fails its check: {problems[0]}")
        result.trajectory = trajectory
        result.stats.makespan = trajectory.duration
    result.stats.planning_time = time.perf_counter() - started
    return result


def _end_problems(query: MultiRobotQuery, trajectory: SynchronizedTrajectory, goal_tolerance: float) -> list[str]:
    """Where a timed answer does not start at the starts or end within
    ``goal_tolerance`` (m) of the goals."""
    xy = np.asarray(trajectory.xy, float)
    if xy.ndim != 3 or len(xy) == 0 or xy.shape[1:] != (query.robots, 2):
        return []   # check_synchronized names the shape
    names = [query.scene.robots[i].name for i in query.robot_indices]
    problems = []
    for which, row, targets, tolerance in (("start", xy[0], query.starts, 1e-9), ("goal", xy[-1], query.goals,
                                                                                   goal_tolerance)):
        miss = np.linalg.norm(row - targets, axis=1)
        for position in np.flatnonzero(miss > tolerance):
            problems.append(f"{names[position]} is {miss[position]:.3g} m from its {which} at the trajectory's "
                            f"{'first' if which == 'start' else 'last'} sample (at most {tolerance:g} m)")
    return problems
