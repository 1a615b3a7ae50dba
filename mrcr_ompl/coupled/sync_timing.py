"""Timing of a geometric composite path for all its robots on one clock.

A coupled planner returns a composite path (m, k, 2): rows are composite states,
and between two rows every robot moves along its straight segment, all starting
and arriving together (a robot may stand still). Its clearances were checked for
exactly that motion (:class:`~mrcr_ompl.coupled.collision.CompositeChecker`), so
the timing must keep every robot on its segment *at the same fraction of it* as
the others: then each instant's composite configuration is one the checker
accepted.

How, and why it is exact
------------------------
The composite path is a polyline in R^2k. All robots share one path parameter
``s`` (metres along the run, see below), so robot i's velocity is
``p_i'(s) sdot``. At a vertex where the 2k-D direction changes -- any moving
robot turns, starts, stops or changes its speed relative to the others --
``p_i'`` jumps for some robot, and a continuous velocity needs ``sdot = 0``
there: every robot stops. Where the 2k-D direction does not change (consecutive
segments that are collinear in R^2k, e.g. a straight leg a planner subdivided)
nothing jumps, so such segments are first merged into *runs* and the robots do
not stop between them.

On a run every robot moves on a fixed line, ``p_i(s) = a_i + (s / L) d_i`` with
``L = max_i |d_i|``. Robot i's speed is ``|d_i| / L sdot`` and its acceleration
``|d_i| / L sddot``, both along ``d_i``, so the Euclidean limits of all robots
become the exact scalar limits

    sdot <= min_i v_i L / |d_i|,   |sddot| <= min_i a_i L / |d_i|,
    |sdddot| <= min_i j_i L / |d_i|

over the robots that move on the run. The time-optimal rest-to-rest motion under
such constant scalar limits is a one-degree-of-freedom point-to-point problem;
ruckig (Berscheid and Kroeger, RSS 2021) solves it exactly, jerk-limited, as
:mod:`mrcr_ompl.timing` does on a single robot's straight legs. TOPP-RA on the
stacked 2k-D path would solve the same problem (without the jerk limit) only on
a grid, with the limits holding at grid points; corner smoothing in 2k-D
(fillets) would leave the checked straight lines, which the planners' clearance
would then have to absorb. Neither is needed: on straight runs the exact answer
is analytic.

What the validator sees (SPEC section 4): samples are uniform in time within each
run and every stop is a sample, so the straight line between two samples lies on
one run, that is on the checked geometric path. A chord speed is the mean of the
continuous speed over its interval; within a run the second difference of chord
velocities over equal intervals is a (triangle-weighted) mean of the continuous
acceleration, and across a stop each chord's speed is at most ``a_i dt / 2``
(motion from or to rest), so the second difference is at most ``a_i``. The
finite-difference speeds and accelerations therefore never exceed the limits,
with no slack needed.

The price of exactness is a stop at every 2k-D corner; :func:`check_synchronized`
re-checks a trajectory (limits and exact collisions between samples) for callers
that want to verify one, whatever produced it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from mrcr_ompl.coupled.collision import CompositeChecker
from mrcr_ompl.coupled.query import MultiRobotQuery, SynchronizedTrajectory
from mrcr_ompl.geometry import point_segment_distance
from mrcr_ompl.timing import RestToRest

logger = logging.getLogger(__name__)

__all__ = ["time_synchronized", "check_synchronized", "straight_runs"]

#: Consecutive composite states whose robots all moved less than this (metres)
#: are one state.
DUPLICATE_DISTANCE = 1e-9

#: A vertex within this distance (metres, per robot) of the straight 2k-D line
#: through its run, and between its ends, does not stop the robots.
COLLINEAR_DISTANCE = 1e-9

#: Samples are spaced at most ``sample_interval * (1 - SAMPLE_SPACING_MARGIN)``
#: apart, so that rounding times when a plan is written never exceeds the interval.
SAMPLE_SPACING_MARGIN = 1e-6

#: The plan validator's slack over the limits (SPEC section 4), which
#: :func:`check_synchronized` applies too: ``limit * (1 + fraction) + absolute``.
SPEED_SLACK_FRACTION = 0.01
SPEED_SLACK_ABSOLUTE = 1e-3
ACCEL_SLACK_FRACTION = 0.05
ACCEL_SLACK_ABSOLUTE = 1e-2

#: Slack (seconds) on the sample interval and the start time.
TIME_TOLERANCE = 1e-9


@dataclass(frozen=True)
class _RobotLimits:
    """Per-robot limits, each of shape (k,): m/s, m/s^2, m/s^3."""

    max_speed: np.ndarray
    max_accel: np.ndarray
    max_jerk: np.ndarray

    @classmethod
    def of(cls, query: MultiRobotQuery) -> "_RobotLimits":
        robots = [query.scene.robots[i] for i in query.robot_indices]
        return cls(np.array([r.max_speed for r in robots], float), np.array([r.max_accel for r in robots], float),
                   np.array([r.max_jerk for r in robots], float))


def time_synchronized(query: MultiRobotQuery, path: np.ndarray, sample_interval: float = 0.05
                      ) -> SynchronizedTrajectory:
    """Time a composite path for all of the query's robots together, rest to rest.

    Parameters
    ----------
    query
        Gives the robots (``query.scene.robots[query.robot_indices[i]]``) and so
        their ``max_speed`` (m/s), ``max_accel`` (m/s^2) and ``max_jerk``
        (m/s^3), each a Euclidean bound on the robot's own planar motion.
    path
        Shape (m, k, 2), m >= 1. Composite states in metres, synchronized
        straight-line motion between rows.
    sample_interval
        Largest time between samples, in seconds.

    Returns
    -------
    SynchronizedTrajectory
        ``t`` from 0, strictly increasing, gaps at most ``sample_interval``;
        ``xy[0]`` and ``xy[-1]`` exactly the path's first and last rows. Every
        sample lies on the geometric path at a parameter common to all robots,
        and so does the straight line between consecutive samples. A path that
        never moves gives ``t = [0]``.

    Raises
    ------
    ValueError
        If ``path`` is not an (m, k, 2) array of finite numbers for the query's k
        robots, or ``sample_interval`` is not positive and finite.
    """
    points = _checked_path(query, path)
    if not (math.isfinite(sample_interval) and sample_interval > 0):
        raise ValueError(f"sample_interval must be a positive finite number, got {sample_interval!r}")
    limits = _RobotLimits.of(query)
    runs = straight_runs(points)
    if not runs:
        return SynchronizedTrajectory(np.zeros(1), points[:1].copy())

    spacing = sample_interval * (1.0 - SAMPLE_SPACING_MARGIN)
    times = [np.zeros(1)]
    positions = [points[:1].copy()]
    clock = 0.0
    for first, last in runs:
        motion = _RunMotion(points[first], points[last], limits)
        count = max(1, math.ceil(motion.duration / spacing))
        local = np.linspace(0.0, motion.duration, count + 1)[1:]
        samples = motion.positions(local)
        samples[-1] = points[last]  # the stop is exactly the vertex
        times.append(clock + local)
        positions.append(samples)
        clock += motion.duration
    t = np.concatenate(times)
    xy = np.concatenate(positions)
    xy[-1] = points[-1]
    logger.debug("timed %d composite vertices as %d straight runs: %.3f s, %d samples",
                 len(points), len(runs), clock, len(t))
    return SynchronizedTrajectory(t, xy)


def straight_runs(path: np.ndarray) -> list[tuple[int, int]]:
    """Vertex index pairs (first, last) of the maximal straight 2k-D runs of a path.

    Robots stop at the end of every run and nowhere else. Zero-length segments
    (all robots move less than :data:`DUPLICATE_DISTANCE`) are skipped; a vertex
    joins the current run when it lies within :data:`COLLINEAR_DISTANCE` of the
    straight line from the run's first vertex to the candidate last one, strictly
    between the previous vertex and the candidate (no turning back).

    Parameters
    ----------
    path
        Shape (m, k, 2). Composite states in metres.

    Returns
    -------
    list of (int, int)
        Consecutive runs (the last of one is the first of the next); empty when
        the path never moves. Indices refer to ``path``; the last run ends at
        ``m - 1``.
    """
    points = np.asarray(path, float)
    moves = [0]
    for index in range(1, len(points)):
        if _largest_move(points[index] - points[moves[-1]]) >= DUPLICATE_DISTANCE:
            moves.append(index)
    if len(moves) == 1:
        return []
    # The path ends exactly at its last row, even if a near-duplicate came first.
    moves[-1] = len(points) - 1

    runs: list[tuple[int, int]] = []
    first = moves[0]
    interior: list[int] = []
    for position in range(1, len(moves)):
        candidate = moves[position]
        if interior and not _on_straight_run(points, first, interior, candidate):
            last = interior[-1]
            runs.append((first, last))
            first, interior = last, []
        interior.append(candidate)
    runs.append((first, interior[-1]))
    return runs


def check_synchronized(query: MultiRobotQuery, trajectory: SynchronizedTrajectory, clearance: float = 0.0,
                       sample_interval: float = 0.05) -> list[str]:
    """Human-readable problems of a synchronized trajectory; empty when it is fine.

    Checks the sample times (from 0, strictly increasing, at most
    ``sample_interval`` apart), every robot's finite-difference speed (chord
    speed per sample interval) and acceleration (second differences of chord
    velocities over the mean of the two intervals) against its limits with the
    plan validator's slack, and the exact collision-freeness of the straight
    motion between consecutive samples (composite checker at the query's radii
    plus ``clearance`` metres).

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
    t = np.asarray(trajectory.t, float)
    xy = np.asarray(trajectory.xy, float)
    names = [query.scene.robots[i].name for i in query.robot_indices]
    if t.ndim != 1 or len(t) == 0 or xy.shape != (len(t), query.robots, 2):
        return [f"trajectory: t must be (N,) and xy (N, {query.robots}, 2) with N >= 1, "
                f"got {t.shape} and {xy.shape}"]
    if not (np.isfinite(t).all() and np.isfinite(xy).all()):
        return ["trajectory: contains NaN or infinity"]
    problems: list[str] = []
    if abs(t[0]) > TIME_TOLERANCE:
        problems.append(f"the trajectory starts at t={t[0]:.6g} s, not 0")
    dt = np.diff(t)
    for begin, _ in _runs(dt <= 0.0):
        problems.append(f"sample times do not increase at t={t[begin]:.6g} s")
    for begin, end in _runs(dt > sample_interval + TIME_TOLERANCE):
        worst = begin + int(np.argmax(dt[begin:end]))
        problems.append(f"samples at t={t[worst]:.6g} and {t[worst + 1]:.6g} s are {dt[worst]:.6g} s apart "
                        f"(at most {sample_interval:g} s)")
    if (dt > 0).all():
        problems.extend(_limit_problems(t, xy, _RobotLimits.of(query), names))
    problems.extend(_collision_problems(query, t, xy, clearance, names))
    return problems


# ----------------------------------------------------------------------- internals


def _checked_path(query: MultiRobotQuery, path: np.ndarray) -> np.ndarray:
    try:
        points = np.array(path, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"path must be an (m, k, 2) array of numbers: {error}") from None
    if points.ndim != 3 or points.shape[0] == 0 or points.shape[1:] != (query.robots, 2):
        raise ValueError(f"path must have shape (m, {query.robots}, 2) with m >= 1, got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("path must be finite (found NaN or infinity)")
    return points


def _largest_move(offset: np.ndarray) -> float:
    """Largest robot displacement (m) in a composite offset (k, 2)."""
    return float(np.hypot(offset[:, 0], offset[:, 1]).max())


def _on_straight_run(points: np.ndarray, first: int, interior: list[int], candidate: int) -> bool:
    """Whether the vertices ``interior`` lie on the 2k-D segment first -> candidate,
    in order, so that the robots need not stop at any of them."""
    start = points[first].reshape(-1)
    direction = points[candidate].reshape(-1) - start
    length_sq = float(direction @ direction)
    previous = 0.0
    for index in interior:
        offset = points[index].reshape(-1) - start
        fraction = float(offset @ direction) / length_sq
        if not previous < fraction < 1.0:
            return False
        residual = (offset - fraction * direction).reshape(-1, 2)
        if np.hypot(residual[:, 0], residual[:, 1]).max() > COLLINEAR_DISTANCE:
            return False
        previous = fraction
    return True


class _RunMotion:
    """Jerk-limited time-optimal rest-to-rest motion of all robots along one
    straight 2k-D run, by ruckig on the scalar parameter ``s`` in [0, L] metres,
    ``L`` the longest robot displacement (see the module docstring)."""

    def __init__(self, start: np.ndarray, stop: np.ndarray, limits: _RobotLimits) -> None:
        self._start = np.asarray(start, float)
        self._offset = np.asarray(stop, float) - self._start
        moves = np.hypot(self._offset[:, 0], self._offset[:, 1])
        self._length = float(moves.max())
        share = moves / self._length  # robot i covers share[i] metres per metre of s
        moving = share > 0
        self._profile = RestToRest(self._length, np.min(limits.max_speed[moving] / share[moving]),
                                   np.min(limits.max_accel[moving] / share[moving]),
                                   np.min(limits.max_jerk[moving] / share[moving]), "composite run")
        self.duration = self._profile.duration

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Shape (n, k, 2) composite states (m) at times in [0, duration] seconds."""
        # Rest-to-rest profiles never turn back; the running maximum and the
        # clipping only remove rounding.
        fraction = np.clip(np.maximum.accumulate(self._profile.along(times)) / self._length, 0.0, 1.0)
        return self._start[None] + fraction[:, None, None] * self._offset[None]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, past_last) index ranges of the True stretches of a boolean array."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _limit_problems(t: np.ndarray, xy: np.ndarray, limits: _RobotLimits, names: list[str]) -> list[str]:
    problems: list[str] = []
    if len(t) < 2:
        return problems
    dt = np.diff(t)
    velocity = np.diff(xy, axis=0) / dt[:, None, None]  # (N-1, k, 2)
    speed = np.linalg.norm(velocity, axis=2)
    accel = (np.linalg.norm(np.diff(velocity, axis=0), axis=2) / (0.5 * (dt[:-1] + dt[1:]))[:, None]
             if len(t) >= 3 else np.zeros((0, len(names))))
    for robot, name in enumerate(names):
        speed_bound = limits.max_speed[robot] * (1 + SPEED_SLACK_FRACTION) + SPEED_SLACK_ABSOLUTE
        for begin, end in _runs(speed[:, robot] > speed_bound):
            worst = begin + int(np.argmax(speed[begin:end, robot]))
            problems.append(f"{name} moves at {speed[worst, robot]:.4g} m/s at t={t[worst]:.3f} s "
                            f"(max_speed {limits.max_speed[robot]:g}; too fast until t={t[end]:.3f} s)")
        accel_bound = limits.max_accel[robot] * (1 + ACCEL_SLACK_FRACTION) + ACCEL_SLACK_ABSOLUTE
        for begin, end in _runs(accel[:, robot] > accel_bound):
            worst = begin + int(np.argmax(accel[begin:end, robot]))
            problems.append(f"{name} accelerates at {accel[worst, robot]:.4g} m/s^2 at t={t[worst + 1]:.3f} s "
                            f"(max_accel {limits.max_accel[robot]:g})")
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
        for begin, end in _runs(bad):
            problems.append(f"{name} leaves the free space or hits an object or a parked robot between "
                            f"t={t[begin]:.3f} and {t[min(end, len(t) - 1)]:.3f} s")
    for first in range(len(names)):
        for second in range(first + 1, len(names)):
            relative_start = starts[:, first] - starts[:, second]
            relative_end = ends[:, first] - ends[:, second]
            gap = point_segment_distance(np.zeros_like(relative_start), relative_start, relative_end)
            needed = radii[first] + radii[second] + 2 * clearance
            for begin, end in _runs(gap < needed):
                worst = begin + int(np.argmin(gap[begin:end]))
                problems.append(f"{names[first]} and {names[second]} come {gap[worst]:.6g} m apart near "
                                f"t={t[worst]:.3f} s (need {needed:.6g}); too close between t={t[begin]:.3f} "
                                f"and {t[min(end, len(t) - 1)]:.3f} s")
    return problems
