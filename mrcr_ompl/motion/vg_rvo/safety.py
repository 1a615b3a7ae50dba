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

from mrcr_ompl.geometry import LOOKAHEAD_CLEARANCE, planar_length, segment_footprint_closer_than, segments_closer_than
from mrcr_ompl.motion.vg_rvo.settings import OBJECT_BUFFER, ROBOT_BUFFER, WALL_BUFFER
from mrcr_ompl.motion.vg_rvo.state import Robot, World, bounding_box


class Motion(NamedTuple):
    """One robot's velocity (m/s) for the next step and the samples (k, 2) in
    metres of that step and the straight-line stop after it."""

    velocity: np.ndarray
    points: np.ndarray


def braking_points(position: np.ndarray, velocity: np.ndarray, max_accel: float, dt: float) -> np.ndarray:
    """Samples (m) of one step at ``velocity`` (m/s) from ``position``, then a
    straight-line stop at ``max_accel`` (m/s^2): speed falls by max_accel * dt per
    step, exactly as the limit clamp in the loop would brake."""
    (x, y), (vx, vy) = position.tolist(), velocity.tolist()
    speed = float(math.hypot(vx, vy))
    after_x, after_y = x + vx * dt, y + vy * dt
    samples = [(x, y), (after_x, after_y)]
    if speed > 0.0:
        steps = int(math.ceil(speed / (max_accel * dt) - 1e-9))
        slowing = max_accel * dt
        unit_x, unit_y = vx / speed, vy / speed
        travelled = 0.0
        for step in range(1, steps + 1):
            travelled += max(speed - slowing * step, 0.0)
            offset = travelled * dt
            samples.append((after_x + offset * unit_x, after_y + offset * unit_y))
    return np.array(samples)


def relative_min_distance(first: np.ndarray, second: np.ndarray) -> float:
    """Smallest distance (m) between two synchronized sampled motions (each holds
    its last sample when shorter): per interval the difference moves linearly."""
    length = max(len(first), len(second))
    if length == 1:
        return float(np.linalg.norm(first[0] - second[0]))
    a, b = first.tolist(), second.tolist()
    last_a, last_b = len(a) - 1, len(b) - 1
    offsets = []
    for index in range(length):
        (ax, ay), (bx, by) = a[min(index, last_a)], b[min(index, last_b)]
        offsets.append((ax - bx, ay - by))
    closest = math.inf
    for (start_x, start_y), (end_x, end_y) in zip(offsets, offsets[1:]):
        change_x, change_y = end_x - start_x, end_y - start_y
        change_sq = change_x * change_x + change_y * change_y
        s = -(start_x * change_x + start_y * change_y) / (change_sq if change_sq > 0.0 else 1.0)
        s = min(max(s, 0.0), 1.0)
        gap_x, gap_y = start_x + s * change_x, start_y + s * change_y
        closest = min(closest, math.sqrt(gap_x * gap_x + gap_y * gap_y))
    return closest


def limit(robot: Robot, velocity: np.ndarray, dt: float) -> np.ndarray:
    """Clamp the velocity change to max_accel * dt, then the speed to max_speed
    (the radial projection onto the speed disc never increases the change)."""
    change = velocity - robot.velocity
    allowed = robot.max_accel * dt
    norm = planar_length(change)
    if norm > allowed:
        velocity = robot.velocity + change * (allowed / norm)
    speed = planar_length(velocity)
    if speed > robot.max_speed:
        velocity = velocity * (robot.max_speed / speed)
    return velocity


def brake(robot: Robot, dt: float) -> np.ndarray:
    """The robot's velocity (m/s) after one step of braking at ``max_accel``."""
    speed = planar_length(robot.velocity)
    allowed = robot.max_accel * dt
    if speed <= allowed:
        return np.zeros(2)
    return robot.velocity * ((speed - allowed) / speed)


def statically_safe(world: World, robot: Robot, points: np.ndarray) -> bool:
    """The sampled motion keeps clear of walls, present objects and, for
    objects the robot awaits, the lookahead clearance."""
    samples = points.tolist()
    segments = list(zip(samples, samples[1:]))
    box = bounding_box(samples)
    wall_needed = robot.radius + WALL_BUFFER
    for wall in world.wall_floats_near(box, wall_needed):
        if any(segments_closer_than(ax, ay, bx, by, *wall, wall_needed) for (ax, ay), (bx, by) in segments):
            return False
    base = robot.radius + OBJECT_BUFFER
    for index, footprint in world.footprints_near(box, robot.radius + LOOKAHEAD_CLEARANCE + 0.01):
        needed = base + LOOKAHEAD_CLEARANCE if (robot.awaited >> index) & 1 else base
        if any(segment_footprint_closer_than(ax, ay, bx, by, *footprint, needed) for (ax, ay), (bx, by) in segments):
            return False
    return True


def clear_of_robots(world: World, robot: Robot, points: np.ndarray, committed: Mapping[int, Motion],
                    fallback: Mapping[int, Motion]) -> bool:
    """The sampled motion keeps :data:`ROBOT_BUFFER` from every other robot's
    committed motion, or its braking motion where none is committed yet."""
    (x, y), (end_x, end_y) = points[0].tolist(), points[-1].tolist()
    travel = math.hypot(end_x - x, end_y - y)
    for other in world.robots:
        if other is robot:
            continue
        other_points = committed.get(other.index, fallback[other.index]).points
        (other_x, other_y), (other_end_x, other_end_y) = other_points[0].tolist(), other_points[-1].tolist()
        other_travel = math.hypot(other_end_x - other_x, other_end_y - other_y)
        needed = robot.radius + other.radius + ROBOT_BUFFER
        # Each motion is a straight line, so robots farther apart than both
        # travels and the gap needed (with room for rounding) cannot come closer.
        if math.hypot(other_x - x, other_y - y) > needed + 2 * (travel + other_travel) + 0.1:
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
