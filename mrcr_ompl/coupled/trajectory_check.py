"""A query's synchronized trajectories: checking them in its world, and timing its paths.

The synchronized timing (:mod:`mrcr_ompl.timing.synchronized`) knows the robots'
limits and radii and the path's geometry, never the world; a blend it makes is
kept only if it passes a check it is handed. This module supplies that check
for a :class:`~mrcr_ompl.coupled.query.MultiRobotQuery`:
:func:`check_synchronized` composes the timing's own checks (sample times and
every robot's finite-difference speed and acceleration,
:func:`~mrcr_ompl.timing.synchronized.check_timing`) with exact collision
checks of the straight motion between consecutive samples, naming the culprit
robots (against the world: walls, free space, objects, parked robots) and
pairs. :func:`time_query_path` times a query's path with that check handed in,
so that a blend that would fail it falls back to stopping at every corner.
"""

from __future__ import annotations

import math

import numpy as np

from mrcr_ompl.coupled.collision import CompositeChecker
from mrcr_ompl.coupled.query import MultiRobotQuery
from mrcr_ompl.geometry import point_segment_distance
from mrcr_ompl.timing.synchronized import (
    BLEND_TOLERANCE,
    PATH_CLEARANCE,
    SynchronizedTrajectory,
    TimingChoice,
    array_problems,
    check_timing,
    time_synchronized,
    true_stretches,
)

__all__ = ["check_synchronized", "time_query_path"]


def time_query_path(query: MultiRobotQuery, path: np.ndarray, sample_interval: float = 0.05,
                    method: TimingChoice = "blend", tolerance: float = BLEND_TOLERANCE,
                    path_clearance: float = PATH_CLEARANCE, check_clearance: float = 0.0) -> SynchronizedTrajectory:
    """Time a composite path for all of the query's robots together, rest to rest.

    :func:`~mrcr_ompl.timing.synchronized.time_synchronized` with the query's
    robot limits and radii, and :func:`check_synchronized` at
    ``check_clearance`` as the check a blend must pass.

    Parameters
    ----------
    query
        Gives the robots (``query.scene.robots[query.robot_indices[i]]``) and so
        their ``max_speed`` (m/s), ``max_accel`` (m/s^2), ``max_jerk`` (m/s^3)
        and radii (m), and the world the blend is checked in.
    path
        Shape (m, k, 2), m >= 1. Composite states in metres, synchronized
        straight-line motion between rows.
    sample_interval, method, tolerance, path_clearance
        As for :func:`~mrcr_ompl.timing.synchronized.time_synchronized`:
        seconds, ``"blend"`` or ``"stop"``, metres, metres.
    check_clearance
        For ``"blend"``: the clearance (m) :func:`check_synchronized` checks the
        blended trajectory with before it is returned; a caller that checks the
        result at some clearance should pass it here, so that a failing blend
        falls back to ``"stop"`` instead of failing that caller's check.

    Returns
    -------
    SynchronizedTrajectory
        As :func:`~mrcr_ompl.timing.synchronized.time_synchronized` returns it;
        a blended one passed :func:`check_synchronized` at ``check_clearance``.

    Raises
    ------
    ValueError
        If ``check_clearance`` is negative or not finite, or for the reasons
        :func:`~mrcr_ompl.timing.synchronized.time_synchronized` gives.
    """
    if not (math.isfinite(check_clearance) and check_clearance >= 0):
        raise ValueError(f"check_clearance must be a non-negative finite number, got {check_clearance!r}")

    def check(trajectory: SynchronizedTrajectory) -> list[str]:
        return check_synchronized(query, trajectory, check_clearance, sample_interval)

    return time_synchronized(path, query.robot_limits, query.radii, sample_interval=sample_interval, method=method,
                             tolerance=tolerance, path_clearance=path_clearance, check=check)


def check_synchronized(query: MultiRobotQuery, trajectory: SynchronizedTrajectory, clearance: float = 0.0,
                       sample_interval: float = 0.05) -> list[str]:
    """Human-readable problems of a synchronized trajectory; empty when it is fine.

    Checks the sample times (from 0, strictly increasing, at most
    ``sample_interval`` apart), every robot's finite-difference speed (chord
    speed per sample interval) and acceleration (second differences of chord
    velocities over the mean of the two intervals) against its limits with the
    plan validator's slack (:func:`~mrcr_ompl.timing.synchronized.check_timing`),
    and the exact collision-freeness of the straight motion between consecutive
    samples (composite checker at the query's radii plus ``clearance`` metres).

    Parameters
    ----------
    query
        The robots, their limits and the world.
    trajectory
        ``t`` (N,) seconds, ``xy`` (N, k, 2) metres.
    clearance
        Metres added to every radius in the collision check.
    sample_interval
        Largest allowed time between samples, in seconds.

    Returns
    -------
    list of str
        One line per problem, naming the robot(s) and the time.
    """
    malformed = array_problems(trajectory, query.robots)
    if malformed:
        return malformed
    names = [query.scene.robots[i].name for i in query.robot_indices]
    problems = check_timing(trajectory, query.robot_limits, sample_interval, names)
    t = np.asarray(trajectory.t, float)
    xy = np.asarray(trajectory.xy, float)
    problems.extend(_collision_problems(query, t, xy, clearance, names))
    return problems


def _collision_problems(query: MultiRobotQuery, t: np.ndarray, xy: np.ndarray, clearance: float,
                        names: list[str]) -> list[str]:
    """Exact checks of the straight motion between samples; culprits named per
    robot (world: walls, free space, objects, parked robots) and per pair."""
    starts, ends = (xy, xy) if len(t) == 1 else (xy[:-1], xy[1:])
    if query.checker(clearance).motions_valid(starts, ends).all():
        return []
    problems: list[str] = []
    radii = query.radii
    for robot, name in enumerate(names):
        alone = CompositeChecker(query.scene, radii[robot:robot + 1], query.present, query.static_discs, clearance)
        bad = ~alone.motions_valid(starts[:, robot:robot + 1], ends[:, robot:robot + 1])
        for begin, end in true_stretches(bad):
            problems.append(f"{name} leaves the free space or hits an object or a parked robot between "
                            f"t={t[begin]:.3f} and {t[min(end, len(t) - 1)]:.3f} s")
    for first in range(len(names)):
        for second in range(first + 1, len(names)):
            relative_start = starts[:, first] - starts[:, second]
            relative_end = ends[:, first] - ends[:, second]
            gap = point_segment_distance(np.zeros_like(relative_start), relative_start, relative_end)
            needed = radii[first] + radii[second] + 2 * clearance
            for begin, end in true_stretches(gap < needed):
                worst = begin + int(np.argmin(gap[begin:end]))
                problems.append(f"{names[first]} and {names[second]} come {gap[worst]:.6g} m apart near "
                                f"t={t[worst]:.3f} s (need {needed:.6g}); too close between t={t[begin]:.3f} "
                                f"and {t[min(end, len(t) - 1)]:.3f} s")
    return problems
