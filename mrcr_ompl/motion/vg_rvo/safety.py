"""The safety layer: what each robot drives in the next step, so that nobody ever collides.

ORCA knows no acceleration limit and its constraints are soft against
obstacles, so its output (or the preferred velocity, where ORCA is not needed)
is only a proposal:

1. **Limits.** The change of velocity per step is clamped to ``max_accel * dt``
   and the speed to ``max_speed`` (Euclidean). Positions integrate the clamped
   velocity exactly, so the finite differences of the sampled trajectory are the
   clamped values.
2. **Safety layer (braking invariant).** A step is committed only if, after it,
   the robot could still brake to a stop (at ``max_accel``, in a straight line)
   without touching a wall, an object still present, or the braking motion of any
   other robot; every check is exact for the straight-line motion between
   samples. Robots are committed one at a time in priority order; a robot whose
   proposals all fail brakes. Braking is always safe by induction (it is the
   tail of a motion checked the step before, and objects only disappear), so the
   simulation can slow down or stop but never collides. Making no progress is
   then a *stall*, which is detected and resolved
   (:mod:`~mrcr_ompl.motion.vg_rvo.stalls`), never a collision.

Each robot's candidates, in turn: the limited proposal, halfway between it and
braking, then braking.

Units: metres, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from mrcr_ompl.geometry import LOOKAHEAD_CLEARANCE, segment_rectangle_distances, segment_segment_distance
from mrcr_ompl.motion.vg_rvo.settings import OBJECT_BUFFER, ROBOT_BUFFER, WALL_BUFFER
from mrcr_ompl.motion.vg_rvo.state import Robot, World


class Motion(NamedTuple):
    """One robot's velocity (m/s) for the next step and the samples (k, 2) in
    metres of that step and the straight-line stop after it."""

    velocity: np.ndarray
    points: np.ndarray


def braking_points(position: np.ndarray, velocity: np.ndarray, max_accel: float, dt: float) -> np.ndarray:
    """Samples (m) of one step at ``velocity`` (m/s) from ``position``, then a
    straight-line stop at ``max_accel`` (m/s^2): speed falls by max_accel * dt per
    step, exactly as the limit clamp in the loop would brake."""
    speed = float(math.hypot(velocity[0], velocity[1]))
    after_step = position + velocity * dt
    if speed <= 0.0:
        return np.stack([position, after_step])
    steps = int(math.ceil(speed / (max_accel * dt) - 1e-9))
    speeds = np.maximum(speed - max_accel * dt * np.arange(1, steps + 1), 0.0)
    offsets = np.cumsum(speeds) * dt
    tail = after_step[None, :] + offsets[:, None] * (velocity / speed)[None, :]
    return np.vstack([position[None, :], after_step[None, :], tail])


def relative_min_distance(first: np.ndarray, second: np.ndarray) -> float:
    """Smallest distance (m) between two synchronized sampled motions (each holds
    its last sample when shorter): per interval the difference moves linearly."""
    length = max(len(first), len(second))
    if len(first) < length:
        first = np.vstack([first, np.repeat(first[-1:], length - len(first), axis=0)])
    if len(second) < length:
        second = np.vstack([second, np.repeat(second[-1:], length - len(second), axis=0)])
    offset = first - second
    if length == 1:
        return float(np.linalg.norm(offset[0]))
    start, change = offset[:-1], np.diff(offset, axis=0)
    change_sq = np.sum(change * change, axis=1)
    s = np.clip(-np.sum(start * change, axis=1) / np.where(change_sq > 0.0, change_sq, 1.0), 0.0, 1.0)
    return float(np.min(np.linalg.norm(start + s[:, None] * change, axis=1)))


def limit(robot: Robot, velocity: np.ndarray, dt: float) -> np.ndarray:
    """Clamp the velocity change to max_accel * dt, then the speed to max_speed
    (the radial projection onto the speed disc never increases the change)."""
    change = velocity - robot.velocity
    allowed = robot.max_accel * dt
    norm = float(np.linalg.norm(change))
    if norm > allowed:
        velocity = robot.velocity + change * (allowed / norm)
    speed = float(np.linalg.norm(velocity))
    if speed > robot.max_speed:
        velocity = velocity * (robot.max_speed / speed)
    return velocity


def brake(robot: Robot, dt: float) -> np.ndarray:
    """The robot's velocity (m/s) after one step of braking at ``max_accel``."""
    speed = float(np.linalg.norm(robot.velocity))
    allowed = robot.max_accel * dt
    if speed <= allowed:
        return np.zeros(2)
    return robot.velocity * ((speed - allowed) / speed)


def statically_safe(world: World, robot: Robot, points: np.ndarray) -> bool:
    """The sampled motion keeps clear of walls, present objects and, for
    objects the robot awaits, the lookahead clearance."""
    a, b = points[:-1], points[1:]
    near = world.walls_near(points, robot.radius + WALL_BUFFER)
    if len(near):
        walls = segment_segment_distance(a[:, None, :], b[:, None, :], near[None, :, 0], near[None, :, 1])
        if walls.min() < robot.radius + WALL_BUFFER:
            return False
    indices = world.nearby_objects(points, robot.radius + LOOKAHEAD_CLEARANCE + 0.01)
    if indices.size:
        distances = segment_rectangle_distances(a, b, world.objects, indices).min(axis=0)
        needed = np.full(len(indices), robot.radius + OBJECT_BUFFER)
        if robot.awaited:
            awaited = np.array([(robot.awaited >> int(bit)) & 1 for bit in indices], bool)
            needed += np.where(awaited, LOOKAHEAD_CLEARANCE, 0.0)
        if np.any(distances < needed):
            return False
    return True


def clear_of_robots(world: World, robot: Robot, points: np.ndarray, committed: Mapping[int, Motion],
                    fallback: Mapping[int, Motion]) -> bool:
    """The sampled motion keeps :data:`ROBOT_BUFFER` from every other robot's
    committed motion, or its braking motion where none is committed yet."""
    travel = float(np.linalg.norm(points[-1] - points[0]))
    for other in world.robots:
        if other is robot:
            continue
        other_points = committed.get(other.index, fallback[other.index]).points
        other_travel = float(np.linalg.norm(other_points[-1] - other_points[0]))
        needed = robot.radius + other.radius + ROBOT_BUFFER
        if np.linalg.norm(other.position - robot.position) > needed + 2 * (travel + other_travel) + 0.1:
            continue
        if relative_min_distance(points, other_points) < needed:
            return False
    return True


def fallback_motions(world: World, dt: float) -> dict[int, Motion]:
    """Every robot braking (standing robots stand), by robot index."""
    fallback = {}
    for robot in world.robots:
        velocity = brake(robot, dt) if robot.moving else np.zeros(2)
        fallback[robot.index] = Motion(velocity, braking_points(robot.position, velocity, robot.max_accel, dt))
    return fallback


def commit_in_order(world: World, order: Sequence[Robot], proposals: Mapping[int, np.ndarray],
                    dt: float) -> dict[int, Motion]:
    """The motions the moving robots drive in the next step, committed one at a
    time in ``order`` (highest priority first) from their proposed velocities
    (m/s, by robot index): the first candidate that is statically safe and
    clear of the robots committed before it and of the others' braking. Sets
    each robot's ``last_choice`` (0 the limited proposal, 1 the halfway one, 2
    braking)."""
    fallback = fallback_motions(world, dt)
    committed: dict[int, Motion] = {}
    for robot in order:
        limited = limit(robot, proposals[robot.index], dt)
        brake_velocity = fallback[robot.index].velocity
        choice, attempt = fallback[robot.index], 2
        for candidate, velocity in enumerate((limited, 0.5 * (limited + brake_velocity))):
            points = braking_points(robot.position, velocity, robot.max_accel, dt)
            if statically_safe(world, robot, points) and clear_of_robots(world, robot, points, committed, fallback):
                choice, attempt = Motion(velocity, points), candidate
                break
        robot.last_choice = attempt
        committed[robot.index] = choice
    return committed
