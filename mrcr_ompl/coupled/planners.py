"""Every multi-robot motion planner behind one call: :func:`solve`.

Planners return the geometric composite path; :func:`solve` times it for all
robots on one clock (:mod:`mrcr_ompl.coupled.sync_timing`), checks the timed
motion with the exact composite checker, and fills the statistics, so that every
planner is compared on the same footing. A planner that returns a path the
checker rejects is reported as FAILED, never as solved.
"""

from __future__ import annotations

import importlib
import time
from typing import Callable

from mrcr_ompl.coupled.query import MultiRobotQuery, MultiRobotResult, QueryStatus, path_length

#: Clearance (m) every coupled planner plans with, beyond the robots' radii.
PLANNING_CLEARANCE = 0.02

#: name -> (module, function); each function takes (query, clearance) and returns
#: a MultiRobotResult with the geometric path (the trajectory is filled here).
_PLANNERS: dict[str, tuple[str, str]] = {
    "drrt-star": ("mrcr_ompl.coupled.drrt", "solve_drrt_star"),
    "drrt": ("mrcr_ompl.coupled.drrt", "solve_drrt"),
    "ompl-rrtconnect": ("mrcr_ompl.coupled.ompl_planners", "solve_rrtconnect"),
    "ompl-rrtstar": ("mrcr_ompl.coupled.ompl_planners", "solve_rrtstar"),
    "ompl-prmstar": ("mrcr_ompl.coupled.ompl_planners", "solve_prmstar"),
    "ompl-kpiece": ("mrcr_ompl.coupled.ompl_planners", "solve_kpiece"),
    "ompl-bitstar": ("mrcr_ompl.coupled.ompl_planners", "solve_bitstar"),
    "ompl-aorrtc": ("mrcr_ompl.coupled.ompl_planners", "solve_aorrtc"),
}


def coupled_planner_names() -> list[str]:
    """Names :func:`solve` accepts."""
    return list(_PLANNERS)


def _planner(name: str) -> Callable[[MultiRobotQuery, float], MultiRobotResult]:
    if name not in _PLANNERS:
        raise ValueError(f"planner: unknown coupled planner {name!r} (available: {', '.join(_PLANNERS)})")
    module, function = _PLANNERS[name]
    return getattr(importlib.import_module(module), function)


def solve(query: MultiRobotQuery, name: str, clearance: float = PLANNING_CLEARANCE) -> MultiRobotResult:
    """Answer ``query`` with the planner ``name``: a checked, timed result."""
    from mrcr_ompl.coupled.sync_timing import check_synchronized, time_synchronized

    started = time.perf_counter()
    result = _planner(name)(query, clearance)
    result.planner = name
    if result.status is QueryStatus.SOLVED:
        checker = query.checker(clearance * 0.5)
        if result.path is None or not checker.path_valid(result.path):
            return MultiRobotResult(QueryStatus.FAILED, name, stats=result.stats,
                                    message=f"{name} returned a path that collides or leaves the free space")
        result.stats.path_length = path_length(result.path)
        trajectory = time_synchronized(query, result.path)
        problems = check_synchronized(query, trajectory, clearance * 0.5)
        if problems:
            return MultiRobotResult(QueryStatus.FAILED, name, stats=result.stats,
                                    message=f"the timed motion of {name}'s path fails its check: {problems[0]}")
        result.trajectory = trajectory
        result.stats.makespan = trajectory.duration
    result.stats.planning_time = time.perf_counter() - started
    return result
