"""Timing of a geometric composite path for all its robots on one clock.

A coupled planner returns a composite path (m, k, 2): rows are composite states,
and between two rows every robot moves along its straight segment, all starting
and arriving together (a robot may stand still). Its clearances were checked for
exactly that motion, so a timing that keeps every robot on its segment *at the
same fraction of it* as the others is collision-free: each instant's composite
configuration is one the planner's checker accepted. The ``"stop"`` timing does
exactly that; the ``"blend"`` timing (the default) rounds the corners and stays
within a tolerance of it.

This module knows the robots' limits and radii and the path's geometry, never
the world: a caller that can check collisions hands its check in
(:data:`TrajectoryCheck`), and a blend that fails it is not used.

Stop at corners: how, and why it is exact
-----------------------------------------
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
ruckig (Berscheid and Kroeger, RSS 2021) solves it exactly, jerk-limited
(:mod:`mrcr_ompl.timing.rest_to_rest`), as :mod:`mrcr_ompl.timing.planar` does
on a single robot's straight legs. This is the ``"stop"`` timing; it is also
what every straight stretch between two stops of the blended timing uses.

What the plan validator sees of the ``"stop"`` timing: samples are
uniform in time within each run and every stop is a sample, so the straight
line between two samples lies on one run, that is on the checked geometric
path. A chord speed is the mean of the
continuous speed over its interval; within a run the second difference of chord
velocities over equal intervals is a (triangle-weighted) mean of the continuous
acceleration, and across a stop each chord's speed is at most ``a_i dt / 2``
(motion from or to rest), so the second difference is at most ``a_i``. The
finite-difference speeds and accelerations therefore never exceed the limits,
with no slack needed.

The price of exactness is a stop at every 2k-D corner; on dRRT*-style paths,
where nearly every vertex is one, that is slow.

Blended timing (the default)
----------------------------
At every corner ``V`` of the merged path the two runs are joined by a quadratic
Bezier curve in R^2k with control point ``V``, from ``A = V + d b`` to
``B = V + d f`` (``b``, ``f``: the unit directions, largest robot component 1,
back to the previous and on to the next corner; ``d`` in metres of the largest
robot displacement). Robot i then follows the planar Bezier ``A_i, V_i, B_i``,
inside the triangle of its two segments, and all robots keep one parameter.
TOPP-RA (Pham and Pham, IEEE T-RO 2018; :mod:`mrcr_ompl.timing.toppra_path`)
times each stretch between stops on that stacked 2k-D path with every robot's
own limits (below); straight stretches keep ruckig. The result is checked with
the check the caller hands in (by default only :func:`check_timing`, the
sample times and limits) and replaced by the ``"stop"`` timing if the check or
TOPP-RA fails.

*Deviation bound.* With ``t`` in [0, 1], the Bezier
``q(t) = (1-t)^2 A + 2t(1-t) V + t^2 B`` and the polyline
``l(t) = A + 2t (V - A)`` (t <= 1/2), ``V + (2t - 1)(B - V)`` (t >= 1/2), a
point of the path, traversed together, differ by ``q - l = 2 min(t, 1-t)^2
(M - V)``, ``M = (A + B) / 2``: at most ``|M - V| / 2 = d |b + f| / 4`` per
robot, reached at ``t = 1/2``. So each robot stays within ``d |b_i + f_i| / 4``
of its own polyline (a robot that starts, stops or keeps its line stays on it:
that bound is tightened by sampling the planar distance, which scales with
``d``), and each pair's relative position within ``d |s_i - s_j| / 4``
(``s = b + f``) of one the planner checked. ``d`` is the largest value within
half of either run that keeps each robot within ``tolerance`` of its polyline
(the world's clearance shrinks by at most that) and each pair within the sum of
their tolerances of the checked relative position, or within what the pair's
gap on the path near the corner leaves above ``2 (path_clearance - tolerance)``.
A part ``max_accel dt^2 / 4`` of every tolerance is kept for the chords between
samples, which are within ``max_accel dt^2 / 8`` of the motion. Corners that
would get less than :data:`MIN_BLEND_DISTANCE`, and near-reversals of the 2k-D
direction (the blend's tangent would nearly vanish), stop the robots.

*Limits.* In the joint parameter every piece is ``p(s) = P + D s + C s^2 / 2``
(``C = 0`` on straight pieces, ``(f + b) / (2d)`` on blends). Robot i's
velocity is ``p_i' sdot`` and its acceleration ``p_i' sddot + p_i'' sdot^2``:
the speed limit is the bound ``x = sdot^2 <= min_i v_i^2 / |p_i'|^2`` (the
exact Euclidean form of the per-axis bounds proportional to the direction
cosines) and the acceleration limit a regular 16-gon inscribed in each robot's
disc, linear in ``(sddot, x)``, at both ends of every grid interval. On
straight pieces that holds between grid points too; on blends the profile is
re-evaluated inside every interval and scaled down where it exceeds a limit.
The profile is not jerk limited.

:func:`check_timing` re-checks the sample times and every robot's
finite-difference speed and acceleration of a trajectory, whatever produced
it; checking its collisions is the caller's part.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from mrcr_ompl.geometry import point_segment_distance
from mrcr_ompl.timing.rest_to_rest import RestToRest
from mrcr_ompl.timing.sampling import sample_motions
from mrcr_ompl.timing.toppra_path import (
    ConstraintParams,
    ToppraFailure,
    ToppraPath,
    ToppraProfile,
    acceleration_polygon,
    path_acceleration,
    precomputed_constraint,
    toppra_squared_speed,
)

if TYPE_CHECKING:
    from mrcr_ompl.scene import Robot

logger = logging.getLogger(__name__)

TimingChoice = Literal["blend", "stop"]

__all__ = ["BLEND_TOLERANCE", "PATH_CLEARANCE", "RobotLimits", "SynchronizedTrajectory", "TimingChoice",
           "TrajectoryCheck", "array_problems", "check_timing", "straight_runs", "time_synchronized",
           "true_stretches"]

#: Consecutive composite states whose robots all moved less than this (metres)
#: are one state.
DUPLICATE_DISTANCE = 1e-9

#: A vertex within this distance (metres, per robot) of the straight 2k-D line
#: through its run, and between its ends, does not stop the robots.
COLLINEAR_DISTANCE = 1e-9

#: The plan validator's slack over the limits, which :func:`check_timing`
#: applies too: ``limit * (1 + fraction) + absolute``.
SPEED_SLACK_FRACTION = 0.01
SPEED_SLACK_ABSOLUTE = 1e-3
ACCEL_SLACK_FRACTION = 0.05
ACCEL_SLACK_ABSOLUTE = 1e-2

#: Slack (seconds) on the sample interval and the start time.
TIME_TOLERANCE = 1e-9

#: Default ``tolerance`` of :func:`time_synchronized` (metres): how far a blended
#: motion may be from the geometric path. Planners plan with 20 mm of clearance
#: and :func:`mrcr_ompl.coupled.planners.solve` checks 10 mm, so the blends must
#: stay below 10 mm; 8 mm leaves 2 mm for rounding.
BLEND_TOLERANCE = 0.008

#: Default ``path_clearance`` of :func:`time_synchronized` (metres): the clearance
#: the coupled planners plan with (``mrcr_ompl.coupled.planners.PLANNING_CLEARANCE``).
PATH_CLEARANCE = 0.02

#: Corners whose blend would reach less than this (metres of the largest robot
#: displacement) from the vertex are not worth rounding: the robots stop there.
MIN_BLEND_DISTANCE = 1e-3

#: Corners where the blend's tangent would shrink below this fraction of the
#: straight legs' (the fastest robot's speed per unit of path parameter), near
#: reversals of the 2k-D direction, are not rounded: the robots stop there.
MIN_BLEND_TANGENT = 0.1

#: Samples of a blend at which each robot's distance from its polyline is
#: evaluated (with a bound between them, see _unit_blend_deviation).
DEVIATION_SAMPLES = 513

#: TOPP-RA grid: straight pieces split at about this spacing (metres of the
#: largest robot displacement; the limits hold exactly between grid points
#: there), every blend into this many equal intervals.
LINE_GRID_SPACING = 0.05
BLEND_GRID_INTERVALS = 16

#: Interior points per blend grid interval at which the TOPP-RA profile is
#: re-evaluated (and scaled down if it exceeds a limit there).
BLEND_CHECK_POINTS = 3


@dataclass
class SynchronizedTrajectory:
    """Timed motions of k robots on one clock: ``t`` (N,) seconds from 0, ``xy``
    (N, k, 2) metres; straight lines between samples. ``method`` says how the
    timing was made: ``"blend"`` or ``"stop"`` (:func:`time_synchronized`),
    ``"unspecified"`` for a trajectory made elsewhere (e.g. simulated by
    vg-rvo)."""

    t: np.ndarray
    xy: np.ndarray
    method: str = "unspecified"

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, in seconds (0 without samples)."""
        return float(self.t[-1]) if len(self.t) else 0.0


#: A caller's check of a candidate trajectory: one line per problem, empty when
#: the trajectory is acceptable (e.g. exact collision checks at some clearance,
#: together with :func:`check_timing`).
TrajectoryCheck = Callable[[SynchronizedTrajectory], list[str]]


@dataclass(frozen=True)
class RobotLimits:
    """Kinematic limits of k robots, each a Euclidean bound on the robot's own
    planar motion.

    Attributes
    ----------
    max_speed
        Shape (k,). Largest speeds, in metres per second.
    max_accel
        Shape (k,). Largest accelerations, in metres per second squared.
    max_jerk
        Shape (k,). Largest jerks, in metres per second cubed; only the ruckig
        profiles of straight runs limit jerk.

    Raises
    ------
    ValueError
        If the limits are not of one shape (k,) with k >= 1, or a limit is not
        positive and finite.
    """

    max_speed: np.ndarray
    max_accel: np.ndarray
    max_jerk: np.ndarray

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel", "max_jerk"):
            # A float array is kept as it is (no copy); a list becomes one.
            values = np.asarray(getattr(self, name), dtype=float)
            object.__setattr__(self, name, values)
            if values.ndim != 1 or len(values) == 0:
                raise ValueError(f"{name} must be a non-empty 1-D array, got shape {values.shape}")
            if values.shape != self.max_speed.shape:
                raise ValueError(f"{name} has shape {values.shape}, max_speed {self.max_speed.shape}")
            if not (np.isfinite(values).all() and (values > 0).all()):
                raise ValueError(f"{name} must be positive and finite, got {values}")

    @classmethod
    def from_robots(cls, robots: Sequence[Robot]) -> RobotLimits:
        """The limits of the given robots (e.g. a query's, in query order)."""
        return cls(np.array([r.max_speed for r in robots], float), np.array([r.max_accel for r in robots], float),
                   np.array([r.max_jerk for r in robots], float))


def time_synchronized(path: np.ndarray, limits: RobotLimits, radii: np.ndarray, sample_interval: float = 0.05,
                      method: TimingChoice = "blend", tolerance: float = BLEND_TOLERANCE,
                      path_clearance: float = PATH_CLEARANCE, check: TrajectoryCheck | None = None
                      ) -> SynchronizedTrajectory:
    """Time a composite path for k robots together, rest to rest.

    Parameters
    ----------
    path
        Shape (m, k, 2), m >= 1. Composite states in metres, synchronized
        straight-line motion between rows.
    limits
        The k robots' limits, in path order.
    radii
        Shape (k,). The robots' radii in metres (for ``"blend"``: how close
        pairs of robots come on the path near a corner).
    sample_interval
        Largest time between samples, in seconds.
    method
        ``"blend"`` (the default): round the 2k-D corners and time the path with
        TOPP-RA, checked, falling back to ``"stop"`` if TOPP-RA or the check
        fails or no corner can be rounded. ``"stop"``: stop all robots at every
        2k-D corner, exact and jerk-limited. See the module docstring.
    tolerance
        For ``"blend"``: how far, in metres, any robot's sampled motion (the
        straight lines between samples included) may be from the composite
        state of the geometric path it stands for, in that robot's coordinates.
        The default 8 mm keeps 12 mm of a path planned with 20 mm of clearance,
        more than the 10 mm :func:`mrcr_ompl.coupled.planners.solve` checks.
        0 gives ``"stop"``.
    path_clearance
        For ``"blend"``: the clearance (m) the path was planned with. A pair of
        robots whose gap on the path near a corner exceeds
        ``2 (path_clearance - tolerance)`` over their radii may use the excess
        for the blend (e.g. a robot starting while another, far away, turns).
    check
        For ``"blend"``: the check the blended trajectory must pass to be
        returned; a failing blend falls back to ``"stop"``. A caller that
        checks the result (collisions at some clearance, say) should hand that
        check in, so that a failing blend does not fail the caller's check.
        None (the default) checks only the sample times and limits
        (:func:`check_timing`); ``"stop"`` needs no check, as it stays on the
        geometric path.

    Returns
    -------
    SynchronizedTrajectory
        ``t`` from 0, strictly increasing, gaps at most ``sample_interval``;
        ``xy[0]`` and ``xy[-1]`` exactly the path's first and last rows;
        ``method`` the timing that was used. With ``"stop"`` every sample lies
        on the geometric path at a parameter common to all robots, and so does
        the straight line between consecutive samples; with ``"blend"`` within
        ``tolerance`` of such a point, in the path's order, and the trajectory
        passed ``check``. A path that never moves gives ``t = [0]``.

    Raises
    ------
    ValueError
        If ``path`` is not an (m, k, 2) array of finite numbers for the k robots
        of ``limits``, ``radii`` is not of shape (k,), ``sample_interval`` is
        not positive and finite, ``method`` is unknown, or ``tolerance`` or
        ``path_clearance`` negative or not finite.
    """
    robots = len(limits.max_speed)
    points = _checked_path(path, robots)
    radii = np.asarray(radii, dtype=float)
    if radii.shape != (robots,):
        raise ValueError(f"radii must have shape ({robots},), got {radii.shape}")
    if not (math.isfinite(sample_interval) and sample_interval > 0):
        raise ValueError(f"sample_interval must be a positive finite number, got {sample_interval!r}")
    if method not in ("blend", "stop"):
        raise ValueError(f"method must be 'blend' or 'stop', got {method!r}")
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance must be a non-negative finite number, got {tolerance!r}")
    if not (math.isfinite(path_clearance) and path_clearance >= 0):
        raise ValueError(f"path_clearance must be a non-negative finite number, got {path_clearance!r}")
    runs = straight_runs(points)
    if not runs:
        return SynchronizedTrajectory(np.zeros(1), points[:1].copy(), method)
    if method == "blend":
        corners = np.array([points[runs[0][0]]] + [points[last] for _, last in runs])
        distances = _blend_distances(corners, radii, limits.max_accel, tolerance, path_clearance,
                                     sample_interval)
        if (distances > 0).any():
            try:
                trajectory = _blended_trajectory(corners, distances, limits, sample_interval)
            except ToppraFailure as failure:
                logger.warning("TOPP-RA failed on the blended path (%s); stopping at every corner instead", failure)
            else:
                problems = (check(trajectory) if check is not None
                            else check_timing(trajectory, limits, sample_interval))
                if not problems:
                    logger.debug("blended %d of %d corners: %.3f s, %d samples", int((distances > 0).sum()),
                                 len(corners) - 2, trajectory.duration, len(trajectory.t))
                    return trajectory
                logger.info("the blended timing fails its check (%s; %d problems); stopping at every corner "
                            "instead", problems[0], len(problems))
    return _stop_at_corners(points, runs, limits, sample_interval)


def _stop_at_corners(points: np.ndarray, runs: list[tuple[int, int]], limits: RobotLimits,
                     sample_interval: float) -> SynchronizedTrajectory:
    """The exact timing: every run rest to rest by ruckig, one after the other."""
    motions = [_RunMotion(points[first], points[last], limits) for first, last in runs]
    ends = np.array([points[last] for _, last in runs])
    t, xy = sample_motions(points[runs[0][0]][None].copy(), motions, sample_interval, ends)
    xy[-1] = points[-1]
    logger.debug("timed %d composite vertices as %d straight runs: %.3f s, %d samples",
                 len(points), len(runs), t[-1], len(t))
    return SynchronizedTrajectory(t, xy, "stop")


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


def array_problems(trajectory: SynchronizedTrajectory, robots: int) -> list[str]:
    """What is wrong with a trajectory's arrays themselves; empty when ``t`` is
    (N,) and ``xy`` (N, robots, 2) with N >= 1, all finite. Nothing else about a
    trajectory can be checked until this passes."""
    t = np.asarray(trajectory.t, float)
    xy = np.asarray(trajectory.xy, float)
    if t.ndim != 1 or len(t) == 0 or xy.shape != (len(t), robots, 2):
        return [f"trajectory: t must be (N,) and xy (N, {robots}, 2) with N >= 1, "
                f"got {t.shape} and {xy.shape}"]
    if not (np.isfinite(t).all() and np.isfinite(xy).all()):
        return ["trajectory: contains NaN or infinity"]
    return []


def check_timing(trajectory: SynchronizedTrajectory, limits: RobotLimits, sample_interval: float = 0.05,
                 names: Sequence[str] | None = None) -> list[str]:
    """Human-readable problems of a synchronized trajectory's timing; empty when
    it is fine.

    Checks the arrays (:func:`array_problems`, reported alone if they fail),
    the sample times (from 0, strictly increasing, at most ``sample_interval``
    apart) and every robot's finite-difference speed (chord speed per sample
    interval) and acceleration (second differences of chord velocities over the
    mean of the two intervals) against its limits with the plan validator's
    slack. Collisions are not checked.

    Parameters
    ----------
    trajectory
        ``t`` (N,) seconds, ``xy`` (N, k, 2) metres.
    limits
        The k robots' limits.
    sample_interval
        Largest allowed time between samples, in seconds.
    names
        The k robots' names for the messages; by default ``robot 0`` to
        ``robot k-1``.

    Returns
    -------
    list of str
        One line per problem, naming the robot and the time.
    """
    robots = len(limits.max_speed)
    problems = array_problems(trajectory, robots)
    if problems:
        return problems
    t = np.asarray(trajectory.t, float)
    xy = np.asarray(trajectory.xy, float)
    names = [f"robot {index}" for index in range(robots)] if names is None else list(names)
    if abs(t[0]) > TIME_TOLERANCE:
        problems.append(f"the trajectory starts at t={t[0]:.6g} s, not 0")
    dt = np.diff(t)
    for begin, _ in true_stretches(dt <= 0.0):
        problems.append(f"sample times do not increase at t={t[begin]:.6g} s")
    for begin, end in true_stretches(dt > sample_interval + TIME_TOLERANCE):
        worst = begin + int(np.argmax(dt[begin:end]))
        problems.append(f"samples at t={t[worst]:.6g} and {t[worst + 1]:.6g} s are {dt[worst]:.6g} s apart "
                        f"(at most {sample_interval:g} s)")
    if (dt > 0).all():
        problems.extend(_limit_problems(t, xy, limits, names))
    return problems


def true_stretches(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, past_last) index ranges of the True stretches of a boolean array."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


# ----------------------------------------------------------------------- internals


def _checked_path(path: np.ndarray, robots: int) -> np.ndarray:
    try:
        points = np.array(path, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"path must be an (m, k, 2) array of numbers: {error}") from None
    if points.ndim != 3 or points.shape[0] == 0 or points.shape[1:] != (robots, 2):
        raise ValueError(f"path must have shape (m, {robots}, 2) with m >= 1, got {points.shape}")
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

    def __init__(self, start: np.ndarray, stop: np.ndarray, limits: RobotLimits) -> None:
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


def _limit_problems(t: np.ndarray, xy: np.ndarray, limits: RobotLimits, names: list[str]) -> list[str]:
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
        for begin, end in true_stretches(speed[:, robot] > speed_bound):
            worst = begin + int(np.argmax(speed[begin:end, robot]))
            problems.append(f"{name} moves at {speed[worst, robot]:.4g} m/s at t={t[worst]:.3f} s "
                            f"(max_speed {limits.max_speed[robot]:g}; too fast until t={t[end]:.3f} s)")
        accel_bound = limits.max_accel[robot] * (1 + ACCEL_SLACK_FRACTION) + ACCEL_SLACK_ABSOLUTE
        for begin, end in true_stretches(accel[:, robot] > accel_bound):
            worst = begin + int(np.argmax(accel[begin:end, robot]))
            problems.append(f"{name} accelerates at {accel[worst, robot]:.4g} m/s^2 at t={t[worst + 1]:.3f} s "
                            f"(max_accel {limits.max_accel[robot]:g})")
    return problems


# ------------------------------------------------------------------ blended timing


def _max_norm(offsets: np.ndarray) -> np.ndarray:
    """Largest robot displacement (m) of composite offsets (..., k, 2)."""
    return np.hypot(offsets[..., 0], offsets[..., 1]).max(axis=-1)


def _blend_distances(corners: np.ndarray, radii: np.ndarray, max_accel: np.ndarray, tolerance: float,
                     path_clearance: float, sample_interval: float) -> np.ndarray:
    """Blend distance ``d`` (m of the largest robot displacement) at every corner
    of a path of straight runs; 0 at the ends and where the robots stop.

    ``corners`` (n, k, 2) are the runs' end states. At corner ``V`` the blend
    starts at ``A = V + d b`` and ends at ``B = V + d f``, ``b`` and ``f`` the
    unit directions (largest robot component 1) back to the previous and on to
    the next corner. ``d`` is the largest that keeps (module docstring, "Blended
    timing"): half of either run; every robot within its budget
    ``tolerance - max_accel_i sample_interval^2 / 4`` of its own polyline (the
    rest is for the chords between samples); every pair's relative deviation
    within the sum of their budgets, or within what the path's own gap near
    the corner leaves above ``2 (path_clearance - tolerance)``.
    """
    distances = np.zeros(len(corners))
    chord_reserve = max_accel * sample_interval**2 / 4.0
    budget = tolerance - chord_reserve
    if (budget < chord_reserve).any():
        return distances  # too little left to round anything usefully
    robots = corners.shape[1]
    first, second = np.triu_indices(robots, 1)
    segments = np.diff(corners, axis=0)
    lengths = _max_norm(segments)
    fractions = np.linspace(0.0, 1.0, DEVIATION_SAMPLES)[:, None, None]
    for corner in range(1, len(corners) - 1):
        back = -segments[corner - 1] / lengths[corner - 1]
        ahead = segments[corner] / lengths[corner]
        # The blend's tangent (per unit of s) runs linearly from -back to ahead.
        tangents = (1.0 - fractions) * -back[None] + fractions * ahead[None]
        if _max_norm(tangents).min() < MIN_BLEND_TANGENT:
            continue
        limit = 0.5 * min(lengths[corner - 1], lengths[corner])
        # Robots: deviation from the own polyline, per metre of d.
        deviation = _unit_blend_deviation(back, ahead)
        with np.errstate(divide="ignore"):
            limit = min(limit, float(np.min(np.where(deviation > 0, budget / deviation, np.inf))))
        if robots > 1:
            # Pairs: the relative position deviates from the matched one on the
            # path by at most d |s_i - s_j| / 4, s = back + ahead.
            spread = back + ahead
            relative = np.hypot(*(spread[first] - spread[second]).T) / 4.0
            gap = _pair_gaps_near(corners[corner] + limit * back, corners[corner], corners[corner] + limit * ahead,
                                  first, second)
            room = np.maximum(budget[first] + budget[second],
                              gap - radii[first] - radii[second] - 2.0 * (path_clearance - tolerance)
                              - chord_reserve[first] - chord_reserve[second])
            with np.errstate(divide="ignore"):
                limit = min(limit, float(np.min(np.where(relative > 0, room / relative, np.inf))))
        if limit >= MIN_BLEND_DISTANCE:
            distances[corner] = limit
    return distances


def _unit_blend_deviation(back: np.ndarray, ahead: np.ndarray) -> np.ndarray:
    """Upper bound (k,) on each robot's distance from its own polyline along the
    blend with d = 1 m (distances scale with d).

    Robot i's blend is the quadratic Bezier ``V + (1-t)^2 b_i + t^2 f_i``. Its
    distance from the polyline is at most ``|b_i + f_i| / 4`` (the module
    docstring) and is sampled at DEVIATION_SAMPLES values of t: the distance
    is 1-Lipschitz and the curve moves at most ``2 max(|b_i|, |f_i|)`` per unit
    of t, so between samples it exceeds the larger neighbour by at most
    ``max(|b_i|, |f_i|) / (DEVIATION_SAMPLES - 1)``. This is what lets a robot
    that starts, stops or keeps its line at the corner blend widely.
    """
    t = np.linspace(0.0, 1.0, DEVIATION_SAMPLES)[:, None, None]
    curve = (1.0 - t) ** 2 * back[None] + t**2 * ahead[None]           # relative to V: (S, k, 2)
    zero = np.zeros_like(curve)
    from_back = point_segment_distance(curve, zero, np.broadcast_to(back, curve.shape))
    from_ahead = point_segment_distance(curve, zero, np.broadcast_to(ahead, curve.shape))
    sampled = np.minimum(from_back, from_ahead).max(axis=0)
    reach = np.maximum(np.hypot(*back.T), np.hypot(*ahead.T))
    analytic = np.hypot(*(back + ahead).T) / 4.0
    return np.minimum(sampled + reach / (DEVIATION_SAMPLES - 1), analytic)


def _pair_gaps_near(before: np.ndarray, corner: np.ndarray, after: np.ndarray, first: np.ndarray,
                    second: np.ndarray) -> np.ndarray:
    """Smallest centre distance (m) of every robot pair on the two composite
    segments before -> corner -> after (each (k, 2))."""
    gaps = []
    for start, stop in ((before, corner), (corner, after)):
        relative_start, relative_stop = start[first] - start[second], stop[first] - stop[second]
        gaps.append(point_segment_distance(np.zeros_like(relative_start), relative_start, relative_stop))
    return np.minimum(*gaps)


class _BlendedPath(ToppraPath):
    """A composite path of straight runs with quadratic blends at its corners,
    in a joint parameter ``s`` (metres of the largest robot displacement on the
    straight pieces).

    Every piece is a quadratic ``p(s) = P + D (s - s0) + C (s - s0)^2 / 2`` in
    R^2k: a straight piece has ``C = 0`` and ``D`` the run's unit direction
    (largest robot component 1); the blend at corner ``V`` with distance ``d``
    is the quadratic Bezier curve ``A, V, B`` parameterized over ``[0, 2d]``:
    ``P = A``, ``D = -b`` (the incoming direction), ``C = (f + b) / (2d)``, so
    that ``p'`` runs linearly from ``-b`` to ``f``: the path is C1 in ``s``.
    It has the interface toppra expects of a geometric path
    (:class:`~mrcr_ompl.timing.toppra_path.ToppraPath`; ``dof`` is 2k).

    Parameters
    ----------
    corners
        Shape (n, k, 2), n >= 3. States where the straight runs meet, metres.
    distances
        Shape (n - 2,). Blend distance at every interior corner, positive, at
        most half of either adjacent run.
    """

    def __init__(self, corners: np.ndarray, distances: np.ndarray) -> None:
        self._shape = corners.shape[1:]
        flat = corners.reshape(len(corners), -1)
        segments = np.diff(corners, axis=0)
        lengths = _max_norm(segments)
        units = (segments / lengths[:, None, None]).reshape(len(segments), -1)
        starts: list[np.ndarray] = []
        tangents: list[np.ndarray] = []
        curvatures: list[np.ndarray] = []
        piece_lengths: list[float] = []
        blends: list[bool] = []

        def add_piece(start: np.ndarray, tangent: np.ndarray, curvature: np.ndarray, length: float,
                      blend: bool) -> None:
            if length > 1e-12:  # two blends may meet at the middle of a run
                starts.append(start)
                tangents.append(tangent)
                curvatures.append(curvature)
                piece_lengths.append(length)
                blends.append(blend)

        cursor = flat[0]
        previous = 0.0
        for corner in range(1, len(corners) - 1):
            distance = float(distances[corner - 1])
            incoming, outgoing = units[corner - 1], units[corner]
            add_piece(cursor, incoming, np.zeros_like(incoming), lengths[corner - 1] - previous - distance, False)
            add_piece(flat[corner] - distance * incoming, incoming, (outgoing - incoming) / (2.0 * distance),
                      2.0 * distance, True)
            cursor = flat[corner] + distance * outgoing
            previous = distance
        add_piece(cursor, units[-1], np.zeros_like(units[-1]), lengths[-1] - previous, False)

        super().__init__(np.concatenate([[0.0], np.cumsum(piece_lengths)]), dof=int(np.prod(self._shape)))
        self._starts = np.array(starts)
        self.tangents = np.array(tangents)
        self.curvatures = np.array(curvatures)
        self.blends = np.array(blends)

    def tangent(self, s: np.ndarray, piece: np.ndarray) -> np.ndarray:
        """``p'(s)`` (n, 2k) evaluated on the given pieces (for an interval's far end)."""
        return self.tangents[piece] + self.curvatures[piece] * (s - self.joints[piece])[:, None]

    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """Stacked state (order 0), ``p'`` (1) or ``p''`` (2) at parameters ``s``: (n, 2k) or (2k,)."""
        if order not in (0, 1, 2):
            raise ValueError(f"order must be 0, 1 or 2, got {order}")
        query = np.asarray(s, dtype=float)
        flat = np.clip(np.atleast_1d(query), 0.0, self.length)
        piece = self.piece_index(flat)
        along = (flat - self.joints[piece])[:, None]
        if order == 0:
            out = self._starts[piece] + self.tangents[piece] * along + 0.5 * self.curvatures[piece] * along**2
        elif order == 1:
            out = self.tangents[piece] + self.curvatures[piece] * along
        else:
            out = self.curvatures[piece]
        return out[0] if query.ndim == 0 else out

    def states(self, s: np.ndarray) -> np.ndarray:
        """Composite states (n, k, 2), metres, at parameters ``s`` (n,)."""
        return self(np.asarray(s, float), 0).reshape(len(s), *self._shape)

    def grid(self) -> np.ndarray:
        """TOPP-RA grid: every joint, blends split into BLEND_GRID_INTERVALS, straight
        pieces at about LINE_GRID_SPACING."""
        pieces = []
        for start, stop, blend in zip(self.joints[:-1], self.joints[1:], self.blends):
            count = BLEND_GRID_INTERVALS if blend else max(2, math.ceil((stop - start) / LINE_GRID_SPACING))
            pieces.append(np.linspace(start, stop, count, endpoint=False))
        grid = np.concatenate(pieces + [[self.length]])
        grid[-1] = self.length
        return grid


def _stacked_constraint_params(path: _BlendedPath, grid: np.ndarray, limits: RobotLimits) -> ConstraintParams:
    """toppra's canonical ``a u + b x + c = w``, ``F w <= g`` and x bounds for
    every robot's Euclidean speed and acceleration limits on a stacked path.

    Robot i's acceleration is ``w_i = p_i' u + p_i'' x`` (``u = sddot``,
    ``x = sdot^2``), kept inside a regular polygon inscribed in its disc of
    radius ``max_accel_i``; its speed ``|p_i'| sqrt(x)`` is bounded through
    ``x <= max_speed_i^2 / |p_i'|^2``. Row i holds interval i at both ends:
    ``w = p'(s_i) u + p'' x_i`` and
    ``w' = p'(s_{i+1}) u + p'' x_{i+1} = (p'(s_{i+1}) + 2 delta_i p'') u + p'' x_i``,
    ``p''`` the interval's own (it jumps where a blend meets a straight piece).
    """
    robots = len(limits.max_speed)
    dof = 2 * robots
    count = len(grid)
    piece = path.piece_index(0.5 * (grid[:-1] + grid[1:]))
    piece = np.append(piece, piece[-1])
    step = np.append(np.diff(grid), 0.0)
    near = path.tangent(grid, piece)
    far = path.tangent(np.append(grid[1:], grid[-1]), piece)
    curvature = path.curvatures[piece]
    a = np.concatenate([near, far + 2.0 * step[:, None] * curvature], axis=1)
    b = np.concatenate([curvature, curvature], axis=1)
    c = np.zeros((count, 2 * dof))
    normals, inradius = acceleration_polygon(limits.max_accel)
    sides = len(normals)
    F = np.zeros((2 * robots * sides, 2 * dof))
    for block in range(2 * robots):  # (end, robot) blocks: each robot's polygon at both ends
        F[block * sides:(block + 1) * sides, 2 * block:2 * block + 2] = normals
    g = np.tile(np.repeat(inradius, sides), 2)
    tangent_sq = (near.reshape(count, robots, 2) ** 2).sum(axis=2)
    with np.errstate(divide="ignore"):
        speed_bound = np.where(tangent_sq > 0, limits.max_speed[None] ** 2 / tangent_sq, np.inf).min(axis=1)
    xbound = np.column_stack([np.zeros(count), speed_bound])
    return a, b, c, F, g, None, xbound


class _BlendMotion:
    """Time-optimal motion of all robots along a :class:`_BlendedPath`, by
    TOPP-RA with every robot's own limits; rest to rest."""

    def __init__(self, path: _BlendedPath, limits: RobotLimits) -> None:
        self._path = path
        grid = path.grid()
        params = _stacked_constraint_params(path, grid, limits)
        constraint = precomputed_constraint(params, path.dof, f"stacked planar limits of {path.dof // 2} robots")
        squared = toppra_squared_speed(constraint, path, grid)
        path_accel = path_acceleration(grid, squared)
        excess = self._excess(grid, squared, path_accel, limits)
        self._profile = ToppraProfile(grid, squared, path_accel, excess)
        self.duration = self._profile.duration

    def _excess(self, grid: np.ndarray, squared: np.ndarray, path_accel: np.ndarray,
                limits: RobotLimits) -> float:
        """Largest ratio of a robot's speed squared or acceleration to its limit,
        at the grid points and BLEND_CHECK_POINTS points inside every interval
        (the polygon and the grid leave small excesses inside blends; on straight
        pieces the ends are the extremes)."""
        robots = len(limits.max_speed)
        piece = self._path.piece_index(0.5 * (grid[:-1] + grid[1:]))
        fractions = np.linspace(0.0, 1.0, BLEND_CHECK_POINTS + 2)
        s = grid[:-1, None] + fractions[None] * np.diff(grid)[:, None]       # (N-1, F)
        x = squared[:-1, None] + fractions[None] * np.diff(squared)[:, None]
        pieces = np.repeat(piece[:, None], len(fractions), axis=1)
        tangent = self._path.tangent(s.ravel(), pieces.ravel()).reshape(*s.shape, robots, 2)
        curvature = self._path.curvatures[pieces].reshape(*s.shape, robots, 2)
        accel = tangent * path_accel[:, None, None, None] + curvature * x[..., None, None]
        speed_sq = (tangent**2).sum(axis=3) * x[..., None]
        return max(float((speed_sq / limits.max_speed**2).max()),
                   float((np.hypot(accel[..., 0], accel[..., 1]) / limits.max_accel).max()), 1.0)

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Shape (n, k, 2) composite states (m) at times in [0, duration] seconds."""
        return self._path.states(np.maximum.accumulate(self._profile.parameters(times)))


def _blended_trajectory(corners: np.ndarray, distances: np.ndarray, limits: RobotLimits,
                        sample_interval: float) -> SynchronizedTrajectory:
    """Blend the corners with a positive distance, stop at the others: straight
    stretches by ruckig (as with "stop"), blended ones by TOPP-RA."""
    stops = [0] + [index for index in range(1, len(corners) - 1) if distances[index] == 0.0] + [len(corners) - 1]
    motions: list[_RunMotion | _BlendMotion] = []
    for first, last in zip(stops[:-1], stops[1:]):
        if last == first + 1:
            motions.append(_RunMotion(corners[first], corners[last], limits))
        else:
            motions.append(_BlendMotion(_BlendedPath(corners[first:last + 1], distances[first + 1:last]), limits))
    t, xy = sample_motions(corners[0][None].copy(), motions, sample_interval, corners[stops[1:]])
    return SynchronizedTrajectory(t, xy, "blend")
