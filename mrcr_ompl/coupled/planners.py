"""Every multi-robot motion planner behind one call: :func:`solve`.

Most planners return the geometric composite path; :func:`solve` times it for
all robots on one clock (:mod:`mrcr_ompl.timing.synchronized`, through
:mod:`mrcr_ompl.coupled.trajectory_check`), checks the timed motion with the
exact composite checker, and fills the statistics, so that every
planner is compared on the same footing. A planner that simulates its robots
(``vg-rvo``) returns its trajectory already timed; :func:`solve` does not retime
it but checks it as it is: the same checker and limits, plus its start at the
starts and its end at the goals. A planner whose answer fails its check is
reported as FAILED, never as solved.

Planner parameters. ``solve(..., params={...})`` tunes a planner: each planner
accepts a few named parameters (:attr:`PlannerEntry.params`), which become the
fields of its frozen settings dataclass (:class:`~mrcr_ompl.coupled.drrt.
DrrtSettings`, :class:`~mrcr_ompl.coupled.ompl_planners.OmplSettings`,
:class:`~mrcr_ompl.motion.vg_rvo.VgRvoSettings`), type-checked from the field's
annotation and range-checked by the dataclass. A bad name or value raises
ValueError ``params.<name>: <reason>``. Preset files (``planners/*.json``,
docs/planner-presets.md) carry such parameters for ``mrcr compare``.
"""

from __future__ import annotations

import importlib
import math
import time
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrcr_ompl.coupled.query import MultiRobotQuery, MultiRobotResult, QueryStatus, path_length
from mrcr_ompl.timing import SynchronizedTrajectory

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
    settings
        ``"module:Class"`` of the planner's frozen settings dataclass, passed as
        the function's third argument when parameters are given.
    params
        The settings fields a preset may set for this planner.
    """

    module: str
    function: str
    check_share: float = 0.5
    goal_tolerance: float = 0.0
    settings: str = ""
    params: tuple[str, ...] = ()


_DRRT_SETTINGS = "mrcr_ompl.coupled.drrt:DrrtSettings"
_OMPL_SETTINGS = "mrcr_ompl.coupled.ompl_planners:OmplSettings"
_DRRT_STAR_PARAMS = ("milestones", "roadmap_share", "goal_bias", "wait_probability", "max_iterations")
# dRRT has no greedy step towards the goal, so no goal bias.
_DRRT_PARAMS = tuple(name for name in _DRRT_STAR_PARAMS if name != "goal_bias")


def _ompl(function: str, *params: str) -> PlannerEntry:
    return PlannerEntry("mrcr_ompl.coupled.ompl_planners", function, settings=_OMPL_SETTINGS, params=params)


_PLANNERS: dict[str, PlannerEntry] = {
    "drrt-star": PlannerEntry("mrcr_ompl.coupled.drrt", "solve_drrt_star", settings=_DRRT_SETTINGS,
                              params=_DRRT_STAR_PARAMS),
    "drrt": PlannerEntry("mrcr_ompl.coupled.drrt", "solve_drrt", settings=_DRRT_SETTINGS, params=_DRRT_PARAMS),
    "ompl-rrtconnect": _ompl("solve_rrtconnect", "range", "simplify"),
    "ompl-rrtstar": _ompl("solve_rrtstar", "range", "goal_bias", "rewire_factor"),
    "ompl-prmstar": _ompl("solve_prmstar"),
    "ompl-kpiece": _ompl("solve_kpiece", "range", "goal_bias", "border_fraction", "simplify"),
    "ompl-bitstar": _ompl("solve_bitstar", "samples_per_batch", "rewire_factor"),
    "ompl-aorrtc": _ompl("solve_aorrtc", "range"),
    # Only what shapes one query's simulation: not the time step (the sample
    # interval) nor the simulated-time cap.
    "vg-rvo": PlannerEntry("mrcr_ompl.coupled.vg_rvo_query", "solve_vg_rvo", check_share=0.0, goal_tolerance=0.01,
                           settings="mrcr_ompl.motion.vg_rvo:VgRvoSettings",
                           params=("time_horizon", "obstacle_time_horizon", "radius_margin", "neighbor_distance",
                                   "max_neighbors", "stall_seconds")),
}


def coupled_planner_names() -> list[str]:
    """Names :func:`solve` accepts."""
    return list(_PLANNERS)


def planner_entry(name: str) -> PlannerEntry:
    """The registry entry of ``name``; raises ValueError for an unknown name."""
    if name not in _PLANNERS:
        raise ValueError(f"planner: unknown coupled planner {name!r} (available: {', '.join(_PLANNERS)})")
    return _PLANNERS[name]


def _planner(name: str) -> Callable[..., MultiRobotResult]:
    entry = planner_entry(name)
    return getattr(importlib.import_module(entry.module), entry.function)


def accepted_params(name: str) -> tuple[str, ...]:
    """The parameter names planner ``name`` accepts (see docs/planner-presets.md)."""
    return planner_entry(name).params


def planner_settings(name: str, params: Mapping[str, Any] | None) -> Any | None:
    """The settings object of planner ``name`` made from ``params``, or None for no
    (or empty) params.

    Raises ValueError ``params.<name>: <reason>`` for an unknown name (listing the
    accepted ones), a value of the wrong type (a JSON number for a number, an
    integer for a count, true or false for a switch; null only where the default
    is null) or a value out of range.
    """
    entry = planner_entry(name)
    if not params:
        return None
    if not isinstance(params, Mapping):
        raise ValueError(f"params: must be an object of parameter names and values, got {params!r}")
    for key in params:
        if key not in entry.params:
            accepted = ", ".join(entry.params) if entry.params else "none"
            raise ValueError(f"params.{key}: unknown parameter of {name} (accepted: {accepted})")
    module, class_name = entry.settings.split(":")
    settings_class = getattr(importlib.import_module(module), class_name)
    hints = typing.get_type_hints(settings_class)
    values = {key: _typed(key, value, hints[key]) for key, value in params.items()}
    try:
        return settings_class(**values)
    except ValueError as error:
        field_name = str(error).split(":", 1)[0]
        raise ValueError(f"params.{error}" if field_name in values else f"params: {error}") from None


def validate_params(name: str, params: Mapping[str, Any] | None) -> dict[str, Any]:
    """``params`` checked for planner ``name`` (see :func:`planner_settings`) and
    normalised (an integer given for a real number becomes a float), so that equal
    settings compare and hash equal."""
    settings = planner_settings(name, params)
    return {} if settings is None else {key: getattr(settings, key) for key in params or {}}


def _typed(key: str, value: Any, hint: Any) -> Any:
    """``value`` as the annotation ``hint`` of settings field ``key`` wants it
    (bool, int or float, optionally ``| None``); ValueError naming the field."""
    is_union = isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union
    options = typing.get_args(hint) if is_union else (hint,)
    if value is None:
        if type(None) in options:
            return None
        raise ValueError(f"params.{key}: must not be null")
    wanted = next(option for option in options if option is not type(None))
    if wanted is bool:
        if isinstance(value, bool):
            return value
        raise ValueError(f"params.{key}: must be true or false, got {value!r}")
    if wanted is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ValueError(f"params.{key}: must be an integer, got {value!r}")
    if wanted is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
            return float(value)
        raise ValueError(f"params.{key}: must be a finite number, got {value!r}")
    raise TypeError(f"params.{key}: settings field of unsupported type {hint!r}")   # a registry bug


def solve(query: MultiRobotQuery, name: str, clearance: float = PLANNING_CLEARANCE,
          params: Mapping[str, Any] | None = None) -> MultiRobotResult:
    """Answer ``query`` with the planner ``name``: a checked, timed result.

    Parameters
    ----------
    query
        The motion query (robots, world, time limit in s, seed).
    name
        A name of :func:`coupled_planner_names`.
    clearance
        Metres beyond the robots' radii the planner keeps.
    params
        Planner parameters (:func:`accepted_params`); None or empty for the
        planner's defaults. Checked before planning: ValueError
        ``params.<name>: <reason>``.
    """
    from mrcr_ompl.coupled.trajectory_check import check_synchronized, time_query_path

    settings = planner_settings(name, params)
    started = time.perf_counter()
    entry = planner_entry(name)
    check_clearance = clearance * entry.check_share
    planner = _planner(name)
    result = planner(query, clearance) if settings is None else planner(query, clearance, settings)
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
        # A blend that would not pass this check falls back to the exact timing.
        trajectory = time_query_path(query, result.path, path_clearance=clearance, check_clearance=check_clearance)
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
