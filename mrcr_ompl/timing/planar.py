"""Time parameterization of one robot's planar path, rest to rest.

A disc robot with an omnidirectional base follows the polyline a visibility
graph gives it. This module turns the polyline into a timed path: positions
(metres) sampled at most ``sample_interval`` seconds apart, starting and
ending at rest, whose Euclidean speed and acceleration stay within
:class:`MotionLimits`.

Two engines do the work:

- A straight segment is a one-degree-of-freedom point-to-point motion along the
  segment, solved jerk-limited and time-optimal by ruckig
  (:mod:`mrcr_ompl.timing.rest_to_rest`).
- A polyline with corners is first made C1: every interior corner is replaced
  by a circular fillet, the largest that cuts at most ``corner_tolerance``
  (less a small reserve for the chords between samples, see below) into the
  corner and leaves at least half of each adjacent segment to its neighbours.
  The filleted path, parameterized by arc length, is then timed by
  TOPP-RA (:mod:`mrcr_ompl.timing.toppra_path`). It is not jerk limited.

Why the TOPP-RA formulation holds the limits between grid points, not only at
them, with no safety factor below the limits (toppra's usual setup falls short
on both counts: with a spline fitted through the waypoints, limits hold only at
grid points, and per-axis bounds let the diagonal speed reach 0.96 m/s under a
0.8 m/s limit):

- The path is evaluated exactly (lines and arcs), not through a spline fit, so
  ``|p'(s)| = 1`` and ``p''(s) = kappa(s) n(s)`` with a piecewise constant
  curvature ``kappa`` and unit normal ``n``. Grid points are placed on every
  line/arc joint, so every grid interval lies on one piece.
- In path coordinates the velocity is ``sdot t`` and the acceleration
  ``sddot t + kappa sdot^2 n``. The speed limit is then the exact bound
  ``x = sdot^2 <= v_max^2`` (what toppra's JointVelocityConstraintVarying with
  per-axis bounds ``v_max |p_i'| / |p'|`` amounts to, given directly as a
  bound on ``x``); the acceleration limit is a regular 16-gon
  inscribed in the disc ``|(sddot, kappa x)| <= a_max`` in the (tangent, normal)
  frame, with vertices on both axes so that pure braking and pure cornering
  reach the full limit (mixed directions lose at most 1 - cos(pi/16) = 2 %).
  Both are linear in ``(u, x) = (sddot, sdot^2)``, which is what TOPP-RA needs:
  in toppra's canonical form ``a_i u + b_i x + c_i = w``, ``F w <= g``, ``w`` is
  the acceleration in the (tangent, normal) frame, ``a_i = (1, 0)``,
  ``b_i = (0, kappa_i)``, ``c_i = 0``.
- TOPP-RA's "interpolation" discretization holds the constraint at both ends
  of every interval with the interval's constant ``u`` (and, here, the
  interval's own curvature at both ends). Inside an interval
  ``x`` is linear in ``s`` and ``kappa`` constant, so ``|a|^2 = u^2 +
  kappa^2 x^2`` is convex along it and is largest at an end: the limits hold in
  continuous time. A final check rescales the profile if numerical slop in the
  solver's forward pass left any excess.

The plan validator differentiates the samples: chord speeds and second
differences of chord velocities are weighted averages of the continuous
velocity and acceleration (the motion is C1), so they never exceed the
continuous peaks. Samples are spaced uniformly between stops (``duration / n <=
sample_interval``, :mod:`mrcr_ompl.timing.sampling`) so that no sliver interval
amplifies rounding in those differences.

The motion the validator checks is the straight line between samples, which
cuts slightly inside a fillet: by at most ``kappa l^2 / 8`` for a chord of arc
length ``l`` on curvature ``kappa``, that is ``a_max dt^2 / 8`` at the cornering
speed ``sqrt(a_max / kappa)``, and somewhat more where a chord spans a small
fillet and the lines beside it. The fillets are therefore sized for
``corner_tolerance - a_max dt^2 / 4`` (random tests used at most 0.12 a_max dt^2
of that reserve).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mrcr_ompl.timing.rest_to_rest import RestToRest
from mrcr_ompl.timing.sampling import RestToRestMotion, sample_motions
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

logger = logging.getLogger(__name__)

__all__ = ["FilletPath", "MotionLimits", "TimedPath", "read_only_array", "time_parameterize"]

TimingMethod = Literal["ruckig", "toppra", "stationary"]

#: Consecutive waypoints closer than this (metres) are one waypoint.
DUPLICATE_DISTANCE = 1e-9

#: An interior waypoint whose turning angle's sine is below this is dropped as
#: collinear (when the path continues forwards) or kept as a reversal.
COLLINEAR_SINE = 1e-9

#: Fillets smaller than this radius (metres) are not worth cornering through
#: (the speed on them would be below sqrt(a_max * r), about 3 cm/s); the robot
#: stops at such a corner instead and the path keeps the exact polyline there.
MIN_FILLET_RADIUS = 1e-3

#: Target spacing of TOPP-RA grid points along the path, in metres. TOPP-RA's
#: cost is linear in the number of grid points (about 15 us each here); the
#: limits hold for any grid (see the module docstring), the spacing only trades
#: duration optimality for time: 5 cm came within 0.05 % of a 5 mm grid on
#: corner-heavy paths, at a tenth of the cost.
GRID_SPACING = 0.05

#: Fewest grid intervals on any line or arc piece.
MIN_INTERVALS_PER_PIECE = 2

#: Most grid points on one path; the spacing widens on long paths to stay below.
MAX_GRID_POINTS = 300


@dataclass(frozen=True)
class MotionLimits:
    """Kinematic limits of a robot base, as Euclidean norms in the plane.

    Attributes
    ----------
    max_speed
        Largest speed, in metres per second.
    max_accel
        Largest acceleration, in metres per second squared.
    max_jerk
        Largest jerk, in metres per second cubed. Only ruckig (straight
        segments) limits jerk; TOPP-RA's profiles change acceleration abruptly.
    """

    max_speed: float
    max_accel: float
    max_jerk: float

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel", "max_jerk"):
            _require_positive(getattr(self, name), f"limits.{name}")


@dataclass(frozen=True, eq=False)
class TimedPath:
    """Samples of a planar motion that starts and ends at rest.

    Attributes
    ----------
    t
        Shape (m,). Sample times in seconds: ``t[0] = 0``, strictly increasing,
        ``t[-1] = duration``, consecutive gaps at most the sample interval the
        path was made with.
    xy
        Shape (m, 2). Positions in metres; the first and last rows are exactly
        the first and last waypoints. The motion between samples is taken as
        the straight line between them.
    duration
        Time from start to stop, in seconds.
    method
        The engine that timed the path: ``"ruckig"``, ``"toppra"`` or
        ``"stationary"`` (a single point, duration 0).
    """

    t: np.ndarray
    xy: np.ndarray
    duration: float
    method: TimingMethod

    def __post_init__(self) -> None:
        if self.t.ndim != 1 or self.xy.shape != (self.t.shape[0], 2) or self.t.shape[0] == 0:
            raise ValueError(f"t must be (m,) and xy (m, 2) with m >= 1, got {self.t.shape} and {self.xy.shape}")

    def reversed(self) -> TimedPath:
        """Return the same motion played backwards, for the return trip.

        Speeds and accelerations are unchanged in magnitude; the reversed path
        starts where this one ends.
        """
        t = self.duration - self.t[::-1]
        t[0] = 0.0
        t[-1] = self.duration
        return TimedPath(read_only_array(t), read_only_array(self.xy[::-1]), self.duration, self.method)

    def sample(self, times: np.ndarray) -> np.ndarray:
        """Positions at the given times, in metres.

        Linear interpolation between samples, the motion model the validator
        uses; times before 0 or after ``duration`` give the end positions.
        Resampling at the same or a coarser spacing keeps finite-difference
        accelerations within the limits; resampling finer does not (the chord
        velocities jump at the samples).

        Parameters
        ----------
        times
            Shape (k,) or scalar. Times in seconds.

        Returns
        -------
        np.ndarray
            Shape (k, 2), or (2,) for a scalar time.
        """
        query = np.asarray(times, dtype=float)
        flat = np.atleast_1d(query)
        out = np.column_stack([np.interp(flat, self.t, self.xy[:, axis]) for axis in range(2)])
        return out[0] if query.ndim == 0 else out


def time_parameterize(
    waypoints: np.ndarray,
    limits: MotionLimits,
    corner_tolerance: float = 0.015,
    sample_interval: float = 0.05,
) -> TimedPath:
    """Time a planar polyline rest to rest within speed and acceleration limits.

    Parameters
    ----------
    waypoints
        Shape (n, 2), n >= 1. The polyline's vertices in metres. Consecutive
        duplicates (closer than 1 nm) and collinear interior points are dropped.
    limits
        Speed, acceleration and jerk limits (Euclidean norms).
    corner_tolerance
        How far, in metres, the motion (the straight lines between samples
        included) may cut a corner of the polyline, measured from the corner
        vertex. Corners are rounded with circular fillets that cut at most
        ``corner_tolerance - max_accel * sample_interval**2 / 4`` (14.4 mm of
        the default 15 mm for 1 m/s^2 and 0.05 s); the rest is kept for the
        chords between samples, which cut slightly inside the arcs. When less
        than half the tolerance would be left, and always for 0, the robot
        stops at every corner and follows the polyline exactly.
    sample_interval
        Largest time between samples, in seconds.

    Returns
    -------
    TimedPath
        Samples at uniform spacing ``duration / n <= sample_interval`` (per
        stretch between stops, when the robot stops at a corner), with the exact
        duration as the last time. A single distinct waypoint gives a
        stationary path with ``t = [0]``.

    Raises
    ------
    ValueError
        If ``waypoints`` is not an (n, 2) array of finite numbers, a limit is not
        positive and finite, ``corner_tolerance`` is negative or not finite, or
        ``sample_interval`` is not positive and finite.

    Notes
    -----
    A straight path (two distinct waypoints after cleaning) is timed by ruckig,
    jerk-limited; a path with corners by TOPP-RA over the filleted path. If
    TOPP-RA fails, which should not happen, the path is timed by ruckig segment
    by segment with a stop at every corner, and a warning is logged.
    """
    points = _clean_waypoints(waypoints)
    _check_limits(limits)
    _require_nonnegative(corner_tolerance, "corner_tolerance")
    _require_positive(sample_interval, "sample_interval")

    if len(points) == 1:
        return TimedPath(read_only_array(np.zeros(1)), read_only_array(points.copy()), 0.0, "stationary")

    # The straight lines between samples cut slightly inside the fillets (and,
    # around a small fillet, across it); keep part of the tolerance for that.
    # If too little is left, the robot stops at every corner instead: such
    # fillets would be so tight that cornering through them is hardly faster.
    chord_reserve = limits.max_accel * sample_interval**2 / 4.0
    fillet_tolerance = corner_tolerance - chord_reserve
    if fillet_tolerance < chord_reserve:
        fillet_tolerance = 0.0
    radii = _fillet_radii(points, fillet_tolerance)
    motions: list[RestToRestMotion] = []
    for start, stop in _stop_free_stretches(radii):
        stretch = points[start : stop + 1]
        if len(stretch) == 2:
            motions.append(_StraightMotion(stretch[0], stretch[1], limits))
            continue
        try:
            motions.append(_FilletMotion(FilletPath(stretch, radii[start + 1 : stop]), limits))
        except ToppraFailure as failure:
            logger.warning("TOPP-RA failed (%s); stopping at each of %d corners instead", failure, len(stretch) - 2)
            motions.extend(_StraightMotion(a, b, limits) for a, b in zip(stretch[:-1], stretch[1:]))

    method: TimingMethod = "toppra" if any(isinstance(m, _FilletMotion) for m in motions) else "ruckig"
    t, xy = sample_motions(motions[0].positions(np.zeros(1)), motions, sample_interval)
    xy[0] = points[0]
    xy[-1] = points[-1]
    return TimedPath(read_only_array(t), read_only_array(xy), float(t[-1]), method)


# --------------------------------------------------------------------------- input


def _require_positive(value: float, name: str) -> None:
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def _require_nonnegative(value: float, name: str) -> None:
    if not (_is_number(value) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _check_limits(limits: MotionLimits) -> None:
    # MotionLimits checks itself; this also catches look-alike objects.
    for name in ("max_speed", "max_accel", "max_jerk"):
        _require_positive(getattr(limits, name, None), f"limits.{name}")  # type: ignore[arg-type]


def _clean_waypoints(waypoints: np.ndarray) -> np.ndarray:
    """Validate the polyline and drop duplicate and collinear interior points."""
    try:
        points = np.array(waypoints, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"waypoints must be an (n, 2) array of numbers: {error}") from None
    if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] == 0:
        raise ValueError(f"waypoints must be an (n, 2) array with n >= 1, got shape {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("waypoints must be finite (found NaN or infinity)")

    kept = [points[0]]
    for point in points[1:]:
        if np.hypot(*(point - kept[-1])) >= DUPLICATE_DISTANCE:
            kept.append(point)
    # The path must end exactly on the last waypoint, even if a near-duplicate
    # of it came first.
    while len(kept) > 1 and np.hypot(*(points[-1] - kept[-1])) < DUPLICATE_DISTANCE:
        kept.pop()
    if len(kept) > 1 or np.hypot(*(points[-1] - kept[0])) >= DUPLICATE_DISTANCE:
        kept.append(points[-1])
    # Drop interior points where the path goes straight on. A point where it
    # turns back (antiparallel segments) is a real corner: the robot stops there.
    cleaned = [kept[0]]
    for index in range(1, len(kept) - 1):
        incoming = kept[index] - cleaned[-1]
        outgoing = kept[index + 1] - kept[index]
        norms = np.hypot(*incoming) * np.hypot(*outgoing)
        sine = abs(incoming[0] * outgoing[1] - incoming[1] * outgoing[0]) / norms
        if sine < COLLINEAR_SINE and float(incoming @ outgoing) > 0:
            continue
        cleaned.append(kept[index])
    if len(kept) > 1:
        cleaned.append(kept[-1])
    return np.array(cleaned)


# ------------------------------------------------------------------------ geometry


def _fillet_radii(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Largest fillet radius at every vertex, in metres (0 at the ends and at stops).

    At a corner with turning angle phi, a fillet of radius rho touches the two
    segments at ``rho tan(phi/2)`` from the vertex and passes
    ``rho (1/cos(phi/2) - 1)`` from it. The radius is the largest that keeps
    that distance within ``tolerance`` and both tangent lengths within half of
    their segments, so neighbouring fillets never overlap.
    """
    radii = np.zeros(len(points))
    segments = np.diff(points, axis=0)
    lengths = np.hypot(segments[:, 0], segments[:, 1])
    directions = segments / lengths[:, None]
    for corner in range(1, len(points) - 1):
        incoming, outgoing = directions[corner - 1], directions[corner]
        cross = incoming[0] * outgoing[1] - incoming[1] * outgoing[0]
        turn = math.atan2(abs(cross), float(incoming @ outgoing))
        half = 0.5 * turn
        # 1/cos(h) - 1 = 2 sin^2(h/2) / cos(h), without cancellation at small h.
        bulge = 2.0 * math.sin(0.5 * half) ** 2 / math.cos(half) if math.cos(half) > 0 else math.inf
        by_tolerance = tolerance / bulge if bulge > 0 else math.inf
        by_segments = 0.5 * min(lengths[corner - 1], lengths[corner]) / math.tan(half) if half > 0 else math.inf
        radius = min(by_tolerance, by_segments)
        radii[corner] = radius if radius >= MIN_FILLET_RADIUS else 0.0
    return radii


def _stop_free_stretches(radii: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges (start, stop) of waypoints between consecutive stops."""
    stops = [0] + [i for i in range(1, len(radii) - 1) if radii[i] == 0.0] + [len(radii) - 1]
    return list(zip(stops[:-1], stops[1:]))


class FilletPath(ToppraPath):
    """A polyline with circular fillets at its corners, parameterized by arc length.

    The path is C1 (continuous tangent) and made of straight pieces and arcs,
    so its curvature is piecewise constant. It has the interface toppra expects
    of a geometric path (:class:`~mrcr_ompl.timing.toppra_path.ToppraPath`;
    ``dof`` is 2, x and y).

    Parameters
    ----------
    points
        Shape (n, 2), n >= 2. The polyline's vertices in metres, without
        duplicates.
    radii
        Shape (n - 2,). Fillet radius at every interior vertex, in metres, each
        positive and small enough that the tangent points of neighbouring
        fillets do not cross (see :func:`_fillet_radii`).

    Attributes
    ----------
    joints
        Shape (p + 1,). Arc length at the start of every piece and at the end
        of the path, in metres.
    length
        Arc length of the whole path, in metres.
    curvature
        Shape (p,). Unsigned curvature of every piece, in 1/metres (0 on
        straight pieces).
    """

    def __init__(self, points: np.ndarray, radii: np.ndarray) -> None:
        points = np.asarray(points, dtype=float)
        radii = np.asarray(radii, dtype=float)
        if len(points) < 2 or radii.shape != (len(points) - 2,) or (radii <= 0).any():
            raise ValueError("FilletPath needs n >= 2 points and n - 2 positive radii")
        segments = np.diff(points, axis=0)
        lengths = np.hypot(segments[:, 0], segments[:, 1])
        directions = segments / lengths[:, None]

        # Every piece starts at a point with a unit heading and has a signed
        # curvature (0 for lines, +1/r turning left, -1/r turning right).
        starts: list[np.ndarray] = []
        headings: list[np.ndarray] = []
        curvatures: list[float] = []
        piece_lengths: list[float] = []

        def add_piece(start: np.ndarray, heading: np.ndarray, curvature: float, length: float) -> None:
            if length > 1e-9:  # two fillets may meet at the middle of a segment
                starts.append(start)
                headings.append(heading)
                curvatures.append(curvature)
                piece_lengths.append(length)

        cursor = points[0]
        for corner in range(1, len(points) - 1):
            incoming, outgoing = directions[corner - 1], directions[corner]
            cross = incoming[0] * outgoing[1] - incoming[1] * outgoing[0]
            turn = math.atan2(abs(cross), float(incoming @ outgoing))
            radius = float(radii[corner - 1])
            tangent_length = radius * math.tan(0.5 * turn)
            entry = points[corner] - tangent_length * incoming
            add_piece(cursor, incoming, 0.0, float(np.hypot(*(entry - cursor))))
            add_piece(entry, incoming, math.copysign(1.0 / radius, cross), radius * turn)
            cursor = points[corner] + tangent_length * outgoing
        add_piece(cursor, directions[-1], 0.0, float(np.hypot(*(points[-1] - cursor))))

        super().__init__(np.concatenate([[0.0], np.cumsum(piece_lengths)]), dof=2)
        self._starts = np.array(starts)
        self._headings = np.array(headings)
        self._signed_curvature = np.array(curvatures)
        self.curvature = np.abs(self._signed_curvature)

    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """Position (order 0), unit tangent (1) or curvature vector (2) at arc lengths ``s``.

        An arc of signed curvature ``k`` entered at ``p0`` with heading ``t0``
        (left normal ``n0``) is, after arc length ``l`` and with ``theta = k l``,
        ``p0 + l (sinc(theta) t0 + (theta / 2) sinc^2(theta / 2) n0)``: the
        entry-frame form stays exact for the huge radii of nearly straight
        corners, where centre-based formulas would cancel.

        Parameters
        ----------
        s
            Arc length(s) in metres, clamped to ``[0, length]``.
        order
            Derivative order with respect to arc length.

        Returns
        -------
        np.ndarray
            Shape (k, 2) for an array ``s``, (2,) for a scalar.
        """
        if order not in (0, 1, 2):
            raise ValueError(f"order must be 0, 1 or 2, got {order}")
        query = np.asarray(s, dtype=float)
        flat = np.clip(np.atleast_1d(query), 0.0, self.length)
        piece = self.piece_index(flat)
        along = flat - self.joints[piece]
        kappa = self._signed_curvature[piece]
        tangent = self._headings[piece]
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        theta = kappa * along
        if order == 0:
            # sin(theta)/k = l sinc(theta); (1 - cos(theta))/k = l (theta/2) sinc^2(theta/2).
            forward = along * np.sinc(theta / np.pi)
            sideways = along * 0.5 * theta * np.sinc(theta / (2 * np.pi)) ** 2
            out = self._starts[piece] + forward[:, None] * tangent + sideways[:, None] * normal
        elif order == 1:
            out = np.cos(theta)[:, None] * tangent + np.sin(theta)[:, None] * normal
        else:
            out = kappa[:, None] * (np.cos(theta)[:, None] * normal - np.sin(theta)[:, None] * tangent)
        return out[0] if query.ndim == 0 else out


# ------------------------------------------------------------------------- motions


class _StraightMotion:
    """Jerk-limited time-optimal motion along one segment, by ruckig.

    One degree of freedom, the distance along the segment, goes from 0 to the
    segment length with zero velocity and acceleration at both ends, so the
    Euclidean limits are exactly ruckig's scalar limits.
    """

    def __init__(self, start: np.ndarray, stop: np.ndarray, limits: MotionLimits) -> None:
        self._start = np.asarray(start, dtype=float)
        offset = np.asarray(stop, dtype=float) - self._start
        length = float(np.hypot(*offset))
        self._direction = offset / length
        self._profile = RestToRest(length, limits.max_speed, limits.max_accel, limits.max_jerk)
        self.duration = self._profile.duration

    def positions(self, times: np.ndarray) -> np.ndarray:
        return self._start + self._profile.along(times)[:, None] * self._direction


class _FilletMotion:
    """Time-optimal motion along a :class:`FilletPath`, by TOPP-RA.

    The result is a velocity profile ``sdot`` at grid points along the path
    with constant path acceleration between them; positions come from the
    exact path geometry.
    """

    def __init__(self, path: FilletPath, limits: MotionLimits) -> None:
        self._path = path
        grid = _grid_points(path)
        # Every grid interval lies on one piece (joints are grid points).
        interval_curvature = path.curvature[path.piece_index(0.5 * (grid[:-1] + grid[1:]))]
        squared_speed = _toppra_squared_speed(path, grid, interval_curvature, limits)

        # Re-derive the exact profile the samples will follow; it is scaled
        # down if the solver's forward pass left any excess over the limits.
        path_accel = path_acceleration(grid, squared_speed)
        accel_norm = np.maximum(
            np.hypot(path_accel, interval_curvature * squared_speed[:-1]),
            np.hypot(path_accel, interval_curvature * squared_speed[1:]),
        )
        excess = max(float(np.max(accel_norm)) / limits.max_accel,
                     float(np.max(squared_speed)) / limits.max_speed**2, 1.0)
        self._profile = ToppraProfile(grid, squared_speed, path_accel, excess)
        self.duration = self._profile.duration

    def positions(self, times: np.ndarray) -> np.ndarray:
        return self._path(self._profile.parameters(times))


def _grid_points(path: FilletPath) -> np.ndarray:
    """TOPP-RA grid: every joint, and pieces split evenly at about GRID_SPACING."""
    piece_lengths = np.diff(path.joints)
    spacing = max(GRID_SPACING, path.length / MAX_GRID_POINTS)
    counts = np.maximum(np.ceil(piece_lengths / spacing).astype(int), MIN_INTERVALS_PER_PIECE)
    pieces = [np.linspace(start, stop, count, endpoint=False)
              for start, stop, count in zip(path.joints[:-1], path.joints[1:], counts)]
    grid = np.concatenate(pieces + [[path.length]])
    # toppra requires the grid to end exactly at path_interval[1].
    grid[-1] = path.length
    return grid


def _planar_constraint_params(grid: np.ndarray, curvature: np.ndarray, max_speed: float,
                              max_accel: float) -> ConstraintParams:
    """toppra's canonical parameters of the Euclidean speed and acceleration
    limits on an arc-length path (see the module docstring).

    ``w`` is the acceleration in the path's (tangent, normal) frame: ``a_i = (1,
    0)``, ``b_i = (0, kappa_i)``, ``c_i = 0``, and ``F, g`` the polygon inscribed
    in the disc of radius ``max_accel``. The speed limit is the bound ``x <=
    max_speed^2`` (the path has unit speed in ``s``). ``curvature`` (1/m) has
    one value per grid interval.
    """
    # toppra's "interpolation" scheme: row i constrains interval i's
    # control u_i at both of its ends, w = a[:2] u + b[:2] x_i and
    # w' = a[2:] u + b[2:] (x_i + 2 delta_i u) = a[2:] u + b[2:] x_{i+1}.
    # Unlike toppra's own conversion (canlinear_colloc_to_interpolate),
    # both ends use the curvature of interval i itself: the acceleration
    # may jump where a line meets an arc, and a shared value at the joint
    # would force the line's last interval to coast at the arc's speed.
    normals, inradius = acceleration_polygon(max_accel)
    sides = len(normals)
    offsets = np.full(sides, inradius)
    count = len(grid)
    steps = np.diff(grid)
    kappa = np.append(curvature, curvature[-1])
    step = np.append(steps, 0.0)
    a = np.zeros((count, 4))
    a[:, 0] = 1.0
    a[:, 2] = 1.0
    a[:, 3] = 2.0 * step * kappa
    b = np.zeros((count, 4))
    b[:, 1] = kappa
    b[:, 3] = kappa
    c = np.zeros((count, 4))
    F = np.zeros((2 * sides, 4))
    F[:sides, :2] = normals
    F[sides:, 2:] = normals
    g = np.concatenate([offsets, offsets])
    xbound = np.column_stack([np.zeros(count), np.full(count, max_speed**2)])
    return a, b, c, F, g, None, xbound


def _toppra_squared_speed(path: FilletPath, grid: np.ndarray, curvature: np.ndarray,
                          limits: MotionLimits) -> np.ndarray:
    """TOPP-RA's squared path speed (m^2/s^2) at the grid points, rest to rest.

    ``curvature`` has one value (1/m) per grid interval.
    """
    max_speed, max_accel = float(limits.max_speed), float(limits.max_accel)
    params = _planar_constraint_params(grid, curvature, max_speed, max_accel)
    constraint = precomputed_constraint(params, 2, f"planar limits: speed {max_speed} m/s, accel {max_accel} m/s^2")
    return toppra_squared_speed(constraint, path, grid)


def read_only_array(array: np.ndarray) -> np.ndarray:
    """A float copy of ``array`` that cannot be written to (timed paths are shared
    between caches and callers)."""
    frozen = np.array(array, dtype=float)
    frozen.flags.writeable = False
    return frozen
