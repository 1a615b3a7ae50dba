"""What the figures read from a plan: trajectories, events, makespan, time windows.

Figures draw plans, they do not check them: a :class:`~mrcr_ompl.plan_format.Plan`
or a parsed ``mrcr-plan/1`` dict is read leniently, and broken entries are left
out (:mod:`mrcr_ompl.validate` is the place that says what is wrong).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.colors import to_hex

from mrcr_ompl.plan_format import Plan
from mrcr_ompl.scene import Scene

#: A plan as the figures take it: the in-memory model or its JSON object.
PlanLike = Plan | Mapping[str, Any]

Trajectory = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def plan_document(plan: PlanLike) -> Mapping[str, Any]:
    """``plan`` as a mapping with the ``mrcr-plan/1`` keys. A :class:`Plan` keeps its
    trajectories as arrays (no rounding to JSON, no copy of the samples)."""
    if isinstance(plan, Plan):
        return {
            "scene": {"name": plan.scene_name, "sha256": plan.scene_sha256},
            "task_planner": plan.task_planner, "motion_planner": plan.motion_planner,
            "lookahead": plan.lookahead, "seed": plan.seed, "makespan": plan.makespan,
            "assignments": plan.assignments,
            "events": [{"robot": event.robot, "kind": event.kind, "object": event.object,
                        "start": event.start, "end": event.end} for event in plan.events],
            "trajectories": {name: {"t": trajectory.t, "x": trajectory.x, "y": trajectory.y,
                                    "yaw": trajectory.yaw} for name, trajectory in plan.trajectories.items()},
        }
    if isinstance(plan, Mapping):
        return plan
    raise TypeError(f"plan: expected a Plan or a plan's JSON dict, got {type(plan).__name__}")


def robot_colour(index: int) -> str:
    """The colour of the robot at ``index`` in ``scene.robots``, as a hex string.

    Parameters
    ----------
    index : int
        Position of the robot in the scene's robot list.

    Returns
    -------
    str
        A colour from matplotlib's ``tab10`` cycle, repeated after ten robots.
    """
    return to_hex(mpl.colormaps["tab10"](index % 10))


def robot_colours(scene: Scene, names: Iterable[str] = ()) -> dict[str, str]:
    """Each scene robot's colour by name; robots in ``names`` that the scene does
    not know still get a colour of their own."""
    colours = {robot.name: robot_colour(index) for index, robot in enumerate(scene.robots)}
    for name in names:
        colours.setdefault(name, robot_colour(len(colours)))
    return colours


def _trajectory_arrays(trajectory: Mapping[str, Any]) -> Trajectory | None:
    """(t, x, y, yaw) as float arrays cut to a common length, or None if empty.
    Yaw is unwrapped so interpolating it never spins the long way round."""
    try:
        arrays = [np.asarray(trajectory[key], dtype=float).ravel() for key in ("t", "x", "y")]
        yaw = np.asarray(trajectory.get("yaw", np.zeros_like(arrays[0])), dtype=float).ravel()
    except (KeyError, TypeError, ValueError):
        return None
    length = min(len(array) for array in (*arrays, yaw))
    if length == 0:
        return None
    t, x, y = (array[:length] for array in arrays)
    return t, x, y, np.unwrap(yaw[:length])


def plan_trajectories(plan: Mapping[str, Any]) -> dict[str, Trajectory]:
    """The plan's usable trajectories as (t, x, y, yaw) arrays by robot name; broken
    or empty ones are left out."""
    trajectories: dict[str, Trajectory] = {}
    for robot_name, trajectory in (plan.get("trajectories") or {}).items():
        arrays = _trajectory_arrays(trajectory) if isinstance(trajectory, Mapping) else None
        if arrays is not None:
            trajectories[str(robot_name)] = arrays
    return trajectories


def plan_makespan(plan: Mapping[str, Any], trajectories: Mapping[str, Trajectory]) -> float:
    """The plan's makespan (s), or the end of its longest trajectory if it has none."""
    makespan = plan.get("makespan")
    if isinstance(makespan, (int, float)) and math.isfinite(makespan):
        return float(makespan)
    return max((float(arrays[0][-1]) for arrays in trajectories.values()), default=0.0)


def pose_at(arrays: Trajectory, time: float) -> tuple[float, float, float]:
    """The pose (x, y, yaw) at ``time`` (s) by linear interpolation between samples,
    held at the first or last sample outside the sampled interval."""
    t, x, y, yaw = arrays
    return (float(np.interp(time, t, x)), float(np.interp(time, t, y)), float(np.interp(time, t, yaw)))


def plural(count: int, word: str) -> str:
    return f"{count} {word}{'s' * (count != 1)}"


@dataclass(frozen=True)
class PlanEvent:
    """A pick or drop event of a plan: who, what, and from when to when (s)."""

    robot: str
    kind: str
    object: str
    start: float
    end: float

    @property
    def middle(self) -> float:
        return 0.5 * (self.start + self.end)


def plan_events(plan: Mapping[str, Any]) -> list[PlanEvent]:
    """The plan's well-formed pick and drop events, ordered by start time; any
    other entry is left out."""
    events = []
    for entry in plan.get("events") or []:
        if not isinstance(entry, Mapping) or entry.get("kind") not in ("pick", "drop"):
            continue
        try:
            start, end = float(entry["start"]), float(entry["end"])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(start) and math.isfinite(end):
            events.append(PlanEvent(str(entry.get("robot")), entry["kind"], str(entry.get("object")), start, end))
    return sorted(events, key=lambda event: event.start)


def plan_title(scene: Scene, plan: Mapping[str, Any], makespan: float) -> str:
    """"scene: task dp, motion vg, makespan 97.90 s", for figure titles."""
    return (f"{scene.name}: task {plan.get('task_planner', '?')}, motion {plan.get('motion_planner', '?')}, "
            f"makespan {makespan:.2f} s")


def time_window(start: float | None, end: float | None, makespan: float) -> tuple[float, float]:
    """The window (s) a figure shows: ``start`` to ``end``, by default 0 to the makespan.

    Raises
    ------
    ValueError
        Naming ``start`` or ``end`` when one is not finite, lies outside
        [0, makespan] or the window is empty.
    """
    low = 0.0 if start is None else float(start)
    high = makespan if end is None else float(end)
    for name, value in (("start", low), ("end", high)):
        if not math.isfinite(value) or value < 0.0 or value > makespan + 1e-9:
            raise ValueError(f"{name}: {value:g} s is outside the plan, which runs from 0 to {makespan:.2f} s")
    if high <= low and makespan > 0.0:
        raise ValueError(f"end: {high:g} s is not after start {low:g} s")
    return low, max(high, low + 1e-6)


def moving_snapshot_times(trajectories: Mapping[str, Trajectory], makespan: float, count: int = 3,
                          moving_speed: float = 0.05) -> list[float]:
    """``count`` times (s) at which to show the robots, chosen while they move.

    The plan is cut into ``count`` equal windows; in each the time is the one on a
    0.1 s grid with the most robots moving faster than ``moving_speed`` (m/s), and
    among those the one where they are furthest apart (least overlap in the
    figure), ties going to the window's middle. A plan without motion gives the
    windows' middles.
    """
    if makespan <= 0.0 or not trajectories:
        return [0.0]
    grid = np.linspace(0.0, makespan, max(int(makespan / 0.1), 2 * count) + 1)
    moving = np.zeros(len(grid))
    positions = []
    for t, x, y, _ in trajectories.values():
        px, py = np.interp(grid, t, x), np.interp(grid, t, y)
        positions.append(np.column_stack([px, py]))
        speed = np.hypot(np.gradient(px, grid), np.gradient(py, grid))
        moving += speed > moving_speed
    stacked = np.stack(positions)  # robot, time, xy
    if len(positions) > 1:
        gaps = np.linalg.norm(stacked[:, None] - stacked[None, :], axis=-1)
        gaps[np.arange(len(positions)), np.arange(len(positions))] = np.inf
        spread = gaps.min(axis=(0, 1))
    else:
        spread = np.zeros(len(grid))
    times = []
    edges = np.linspace(0.0, makespan, count + 1)
    for low, high in zip(edges[:-1], edges[1:]):
        inside = np.flatnonzero((grid >= low) & (grid <= high))
        middle = 0.5 * (low + high)
        # Most robots moving first, then robots apart (capped at 1 m: further
        # apart is no better), then nearest the window's middle.
        best = min(inside, key=lambda k: (-moving[k], -min(float(spread[k]), 1.0), abs(grid[k] - middle)))
        times.append(round(float(grid[best]), 1))
    return times


def sample_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in ``mask`` as (first, last) sample indices, inclusive."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(first), int(past_last) - 1) for first, past_last in zip(edges[0::2], edges[1::2])]


def group_snapshots(arrays: Trajectory, times: Sequence[float],
                    tolerance: float = 0.01) -> list[tuple[tuple[float, float, float], list[float]]]:
    """Poses at ``times``, with the times at which the robot stood in the same place
    (within ``tolerance`` metres) merged, so a parked robot gets one disc and one
    label such as "0.0, 12.4 s" instead of a stack of overlapping ones."""
    groups: list[tuple[tuple[float, float, float], list[float]]] = []
    for time in times:
        pose = pose_at(arrays, time)
        for known_pose, known_times in groups:
            if math.hypot(pose[0] - known_pose[0], pose[1] - known_pose[1]) <= tolerance:
                known_times.append(time)
                break
        else:
            groups.append((pose, [time]))
    return groups
