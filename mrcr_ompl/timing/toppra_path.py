"""TOPP-RA as both timings use it: paths, limit constraints and the speed profile.

TOPP-RA (Pham and Pham, "A New Approach to Time-Optimal Path Parameterization
Based on Reachability Analysis", IEEE T-RO 2018), as implemented in the
``toppra`` package, times a geometric path ``p(s)`` rest to rest. The single
robot's filleted polyline (:mod:`mrcr_ompl.timing.planar`) and the blended
composite path of k robots (:mod:`mrcr_ompl.timing.synchronized`) are both
piecewise paths in a scalar parameter ``s`` (metres) with a joint between every
two pieces; :class:`ToppraPath` is the interface toppra expects of them.

Limits as toppra constraints
----------------------------
A robot's velocity on the path is ``p'(s) sdot`` and its acceleration
``p'(s) sddot + p''(s) sdot^2``. Both are linear in ``(u, x) = (sddot, sdot^2)``,
which is what TOPP-RA needs:

- the speed limit ``|p'| sqrt(x) <= v_max`` is the exact bound
  ``x <= v_max^2 / |p'|^2`` (what toppra's ``JointVelocityConstraintVarying``
  with per-axis bounds proportional to the direction cosines amounts to, given
  directly as a bound on ``x``; per-axis bounds would let the diagonal speed
  reach 0.96 m/s under a 0.8 m/s limit);
- the acceleration limit ``|w| <= a_max`` is replaced by a regular polygon
  inscribed in the disc, with :data:`ACCEL_POLYGON_SIDES` sides and vertices on
  both axes so that pure braking and pure cornering reach the full limit
  (mixed directions lose at most 1 - cos(pi/16) = 2 %).

The constraints are given in toppra's canonical form ``a_i u + b_i x + c_i = w``,
``F w <= g``, with the "interpolation" discretization: row ``i`` holds the
constraint at both ends of grid interval ``i`` with the interval's constant
``u``, ``w = a[:n] u + b[:n] x_i`` and ``w' = a[n:] u + b[n:] x_{i+1}`` where
``x_{i+1} = x_i + 2 delta_i u``. Unlike toppra's own conversion
(``canlinear_colloc_to_interpolate``), both ends use the interval's own piece:
the path's curvature may jump where a line meets an arc or a blend, and a value
shared at the joint would force the line's last interval to coast at the
curve's speed. The callers compute those parameters for their grid;
:func:`precomputed_constraint` hands them to toppra.

From squared speeds to times
----------------------------
TOPP-RA returns ``x = sdot^2`` at the grid points. Between two grid points the
path acceleration is constant, ``u_i = (x_{i+1} - x_i) / (2 delta_i)``, so
``sdot`` changes linearly in time and interval ``i`` takes
``delta_i / ((sdot_i + sdot_{i+1}) / 2)`` seconds; at ``tau`` seconds into it the
parameter is ``s_i + sdot_i tau + u_i tau^2 / 2`` (:class:`ToppraProfile`).

toppra is imported on first use (:func:`toppra_module`): it takes about a
second to import and pulls in ``matplotlib.pyplot``.
"""

from __future__ import annotations

import abc
import functools
import logging
import math
from typing import Any

import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["ACCEL_POLYGON_SIDES", "ConstraintParams", "ToppraFailure", "ToppraPath", "ToppraProfile",
           "acceleration_polygon", "path_acceleration", "precomputed_constraint", "toppra_module",
           "toppra_squared_speed"]

#: Number of half-planes of the polygon inscribed in an acceleration disc.
#: A multiple of four puts vertices on the tangent and normal axes.
ACCEL_POLYGON_SIDES = 16

#: toppra's canonical constraint parameters ``(a, b, c, F, g, ubound, xbound)``.
ConstraintParams = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, None, np.ndarray]


class ToppraFailure(RuntimeError):
    """TOPP-RA returned no usable parameterization."""


class ToppraPath(abc.ABC):
    """A path made of pieces in a scalar parameter, with the interface toppra
    expects of a geometric path (``__call__(s, order)``, ``dof``,
    ``path_interval``, ``duration``).

    Parameters
    ----------
    joints
        Shape (p + 1,). Parameter at the start of every piece and at the end of
        the path, in metres, increasing from 0.
    dof
        Number of coordinates of a point of the path.

    Attributes
    ----------
    joints
        As given.
    length
        Parameter range (the last joint), in metres.
    """

    def __init__(self, joints: np.ndarray, dof: int) -> None:
        self.joints = joints
        self.length = float(joints[-1])
        self._dof = dof

    @property
    def dof(self) -> int:
        """Number of coordinates of a point of the path."""
        return self._dof

    @property
    def path_interval(self) -> np.ndarray:
        """First and last parameter, in metres."""
        return np.array([0.0, self.length])

    @property
    def duration(self) -> float:
        """Parameter range in metres (toppra's name for it)."""
        return self.length

    def get_duration(self) -> float:
        """Parameter range in metres (older toppra versions call this)."""
        return self.length

    def piece_index(self, s: np.ndarray) -> np.ndarray:
        """Index of the piece each parameter falls on (joints go to the next piece)."""
        return np.clip(np.searchsorted(self.joints, s, side="right") - 1, 0, len(self.joints) - 2)

    @abc.abstractmethod
    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """The path (order 0) or its first or second derivative (1, 2) at ``s``.

        Parameters
        ----------
        s
            Parameter(s) in metres, clamped to ``[0, length]``.
        order
            Derivative order with respect to ``s``.

        Returns
        -------
        np.ndarray
            Shape (n, dof) for an array ``s``, (dof,) for a scalar.
        """


@functools.cache
def toppra_module() -> Any:
    """The ``toppra`` package, imported on first use, with its info/warning
    chatter quietened.

    toppra logs at INFO and WARNING during normal operation (solver choice,
    recovered numerical hiccups). Its logger is raised to ERROR unless the
    application has already set a level for it.
    """
    import toppra
    import toppra.algorithm  # noqa: F401  (registers the submodule)

    toppra_logger = logging.getLogger("toppra")
    if toppra_logger.level == logging.NOTSET:
        toppra_logger.setLevel(logging.ERROR)
    return toppra


@functools.cache
def _precomputed_constraint_class() -> type:
    """Build the toppra constraint class once, on first use (its base class
    lives in toppra, which is imported lazily)."""
    toppra_module()
    from toppra.constraint import DiscretizationType, LinearConstraint

    class PrecomputedLinearConstraint(LinearConstraint):
        """A linear constraint whose canonical parameters were computed for the
        grid beforehand, in toppra's "interpolation" discretization (see the
        module docstring)."""

        def __init__(self, params: ConstraintParams, dof: int, description: str) -> None:
            super().__init__()
            self.dof = dof
            self.identical = True
            self.set_discretization_type(DiscretizationType.Interpolation)
            self._params = params
            self._format_string = f"    {description}\n"

        def compute_constraint_params(self, path: Any, gridpoints: np.ndarray, *args: Any,
                                      **kwargs: Any) -> ConstraintParams:
            return self._params

    return PrecomputedLinearConstraint


def precomputed_constraint(params: ConstraintParams, dof: int, description: str) -> Any:
    """A toppra ``LinearConstraint`` that hands TOPP-RA the given parameters.

    Parameters
    ----------
    params
        ``(a, b, c, F, g, None, xbound)`` in toppra's canonical form, one row per
        grid point of the grid TOPP-RA will be run on, interpolation scheme.
    dof
        The constraint's dimension as toppra records it.
    description
        One line for toppra's description of the constraint.
    """
    return _precomputed_constraint_class()(params, dof, description)


def acceleration_polygon(max_accel: float | np.ndarray) -> tuple[np.ndarray, float | np.ndarray]:
    """The regular polygon inscribed in an acceleration disc, as half-planes.

    Parameters
    ----------
    max_accel
        Disc radius (or radii), in m/s^2.

    Returns
    -------
    normals
        Shape (ACCEL_POLYGON_SIDES, 2). Outward unit normals of the sides, at
        odd multiples of ``pi / sides`` so that vertices lie on both axes.
    inradius
        ``max_accel cos(pi / sides)`` (same shape as ``max_accel``): the polygon
        is ``normals @ w <= inradius``.
    """
    sides = ACCEL_POLYGON_SIDES
    normal_angles = (2 * np.arange(sides) + 1) * np.pi / sides
    normals = np.column_stack([np.cos(normal_angles), np.sin(normal_angles)])
    return normals, max_accel * math.cos(math.pi / sides)


def toppra_squared_speed(constraint: Any, path: ToppraPath, grid: np.ndarray) -> np.ndarray:
    """TOPP-RA's squared path speed ``x = sdot^2`` (m^2/s^2) at the grid points,
    rest to rest.

    Parameters
    ----------
    constraint
        The limits, e.g. from :func:`precomputed_constraint`.
    path
        The path to time.
    grid
        Shape (N,). Grid points in metres, from 0 to ``path.length`` exactly.

    Raises
    ------
    ToppraFailure
        If TOPP-RA returns no finite profile; the message is its return code.
    """
    toppra = toppra_module()
    instance = toppra.algorithm.TOPPRA([constraint], path, gridpoints=grid, solver_wrapper="seidel")
    _, speed, _ = instance.compute_parameterization(0.0, 0.0)
    if speed is None or not np.isfinite(speed).all():
        raise ToppraFailure(str(instance.problem_data.return_code))
    squared = np.asarray(speed, dtype=float) ** 2
    squared[0] = squared[-1] = 0.0
    return squared


def path_acceleration(grid: np.ndarray, squared_speed: np.ndarray) -> np.ndarray:
    """The constant path acceleration ``u_i = (x_{i+1} - x_i) / (2 delta_i)``
    (m/s^2) on every grid interval, shape (N - 1,)."""
    return (squared_speed[1:] - squared_speed[:-1]) / (2.0 * np.diff(grid))


class ToppraProfile:
    """A rest-to-rest motion along a path parameter: squared speed at grid
    points, constant path acceleration between them (see the module docstring).

    Parameters
    ----------
    grid
        Shape (N,). Grid points in metres.
    squared_speed
        Shape (N,). ``sdot^2`` at the grid points, m^2/s^2, 0 at both ends.
    path_accel
        Shape (N - 1,). Path acceleration on every interval, m/s^2
        (:func:`path_acceleration`).
    excess
        Largest ratio of a speed squared or an acceleration to its limit over
        the profile, at least 1. Above 1 (numerical slop in the solver's forward
        pass), the profile is scaled down by it to meet the limits.

    Raises
    ------
    ToppraFailure
        If the profile stops inside the path.
    """

    def __init__(self, grid: np.ndarray, squared_speed: np.ndarray, path_accel: np.ndarray, excess: float) -> None:
        if excess > 1.0:
            if excess > 1.0 + 1e-6:
                logger.debug("TOPP-RA profile exceeded the limits by a factor %.9g; scaling it down", excess)
            squared_speed = squared_speed / excess
            path_accel = path_accel / excess
        speed = np.sqrt(np.maximum(squared_speed, 0.0))
        mean_speed = 0.5 * (speed[:-1] + speed[1:])
        if (mean_speed <= 0).any():
            raise ToppraFailure("the velocity profile stops inside the path")
        self._grid = grid
        self._speed = speed
        self._path_accel = path_accel
        self._times = np.concatenate([[0.0], np.cumsum(np.diff(grid) / mean_speed)])
        self.duration = float(self._times[-1])

    def parameters(self, times: np.ndarray) -> np.ndarray:
        """Path parameter (m) at each time (s) in ``[0, duration]``, within the
        grid interval the time falls in."""
        interval = np.clip(np.searchsorted(self._times, times, side="right") - 1, 0, len(self._grid) - 2)
        elapsed = times - self._times[interval]
        s = self._grid[interval] + self._speed[interval] * elapsed + 0.5 * self._path_accel[interval] * elapsed**2
        return np.clip(s, self._grid[interval], self._grid[interval + 1])
