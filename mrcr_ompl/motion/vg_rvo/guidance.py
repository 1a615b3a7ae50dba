"""Guidance: the velocity each robot would like, from its visibility-graph path.

Every robot follows the visibility-graph polyline of its current leg, aiming
each step at the furthest waypoint of the polyline it can still see (the exact
swept-disc test of :meth:`~mrcr_ompl.motion.vg_rvo.state.World.visible`), with a
preferred speed that lets it stop at the end of its path and slow enough at the
next corner to swing through it by at most :data:`CORNER_SWING`.

A robot that ORCA has pushed off its leg so far that it no longer sees the next
waypoint heads for the furthest visible point of its path *ahead* (sampled every
``CARROT_SPACING``), never back to a waypoint behind it: turning back made a
robot whose leg ends just past a corner oscillate for a minute in crowds.

A robot that stalls seeing no point of its path at all (ORCA swept it around
a robot standing on its leg into a pocket between objects and walls, where it
would press against an object for ever) is *lost*: it drives back along its
own *trail*, the positions it passed on this leg, which were free when it
passed them (objects are only ever removed), to the oldest trail point in
sight, until a waypoint comes into view again.

A robot that relies on lookahead *holds*: it drives no further than the last
waypoint before its path comes closer than the lookahead clearance to an object
it awaits (another robot is on its way to lift it), until that object is lifted.

A robot told to yield by the stall rule (:mod:`~mrcr_ompl.motion.vg_rvo.stalls`)
drives to its free spot, or with none backs off along its own path, at a
fraction of its speed; when the yield is over it rejoins its path: from the
waypoint it backed off to, or from the free spot at the furthest waypoint in
sight, driving back to where it left the path if it sees none of it.

Units: metres, seconds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mrcr_ompl.geometry import LOOKAHEAD_CLEARANCE, planar_length, segment_rectangle_distances
from mrcr_ompl.motion.vg_rvo.settings import (
    CARROT_SPACING,
    CORNER_SWING,
    OBJECT_BUFFER,
    STALL_PROGRESS,
    TRAIL_POINTS,
    TRAIL_SPACING,
    WALL_BUFFER,
    YIELD_DISTANCE,
    YIELD_SPEED_FRACTION,
)
from mrcr_ompl.motion.vg_rvo.state import Phase, Robot, World, Yield


def stopping_speed(distance: float, max_accel: float, dt: float) -> float:
    """Largest speed (m/s) for the next step from which a robot still stops within
    ``distance`` (m), braking by ``max_accel * dt`` per step; never more than
    distance / dt, so the last step lands on the goal."""
    if distance <= 0.0:
        return 0.0
    discrete = max_accel * (-dt / 2 + math.sqrt(dt * dt / 4 + 2 * distance / max_accel))
    return min(discrete, distance / dt)


# -- legs and holds -------------------------------------------------------------------


def start_leg(world: World, robot: Robot, waypoints: np.ndarray, phase: Phase, now: float) -> None:
    """Give the robot a new path (m, 2) to follow in ``phase`` from time ``now``
    (s): repeated waypoints dropped, aiming at the second, no yield, push or
    stall resolution left over, its hold before awaited objects set."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(waypoints, axis=0), axis=1) > 1e-9])
    waypoints = waypoints[keep]
    if len(waypoints) == 1:
        waypoints = np.vstack([waypoints, waypoints])
    robot.waypoints = waypoints
    robot.cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    robot.phase = phase
    robot.aim = 1
    robot.best_remaining = robot.remaining()
    robot.progress_time = now
    robot.yielding = robot.detour = robot.push = None
    robot.resolutions = 0
    robot.trail = [robot.position.copy()]
    robot.lost = False
    update_hold(world, robot)


def hold_index(world: World, radius: float, waypoints: np.ndarray, awaited: int) -> int | None:
    """Index of the first leg of ``waypoints`` that comes closer to an awaited
    object than the lookahead clearance (the robot holds at its start); None if
    none does."""
    indices = np.array([bit for bit in range(world.n_objects) if awaited >> bit & 1])
    clearance = radius + LOOKAHEAD_CLEARANCE + OBJECT_BUFFER + 0.01
    a, b = waypoints[:-1], waypoints[1:]
    blocked = (segment_rectangle_distances(a, b, world.objects, indices) < clearance).any(axis=1)
    first = np.flatnonzero(blocked)
    return int(first[0]) if first.size else None


def update_hold(world: World, robot: Robot) -> None:
    """The last waypoint the robot may drive to while objects it awaits are
    still present: the polyline up to it keeps the lookahead clearance."""
    if not robot.awaited or not robot.moving:
        robot.hold = None
        return
    robot.hold = hold_index(world, robot.radius, robot.waypoints, robot.awaited)


def holding(robot: Robot) -> bool:
    """Whether the robot waits at its hold waypoint for an awaited object."""
    return robot.hold is not None and robot.aim >= robot.hold


# -- the preferred velocity -----------------------------------------------------------


def preferred_velocity(world: World, robot: Robot, now: float, dt: float) -> np.ndarray:
    """Velocity (m/s) the robot would like: towards the furthest visible waypoint
    (at most the hold waypoint), at a speed that lets it stop at the end of its
    path, slow enough at the next corner, or backing off when yielding. Moves the
    robot's aim along its path, and ends a yield that is over."""
    accel = robot.max_accel
    waypoints = robot.waypoints
    last = len(waypoints) - 1
    _record_trail(robot)
    if robot.yielding is not None:
        if now < robot.yielding.until:
            return _yield_velocity(robot, robot.yielding, dt)
        _end_yield(robot, robot.yielding)
    if robot.hold == 0:
        return np.zeros(2)      # even the first leg nears an awaited object: wait where it is
    ceiling = last if robot.hold is None else min(last, robot.hold)
    if robot.detour is not None:
        rejoining = _rejoin_velocity(world, robot, robot.detour, ceiling, dt)
        if rejoining is not None:
            return rejoining
    low = max(1, robot.aim - 1)
    carrot = None
    if ceiling >= low:
        candidates = np.arange(ceiling, low - 1, -1)
        visible = world.visible(robot, waypoints[candidates])
        if not visible.any() and low > 0:
            # Pushed off its path: any waypoint it can still see will do, even
            # one behind it.
            candidates = np.arange(ceiling, -1, -1)
            visible = world.visible(robot, waypoints[candidates])
            if visible.any() and int(candidates[int(np.argmax(visible))]) < low:
                # Rather than drive back to a waypoint behind it, head for the
                # furthest point of the path ahead it can see (rejoining the path).
                carrot = path_carrot(world, robot, ceiling)
        if carrot is not None:
            robot.aim = carrot[0]
        elif visible.any():
            robot.aim = int(candidates[int(np.argmax(visible))])
        if carrot is not None or visible.any():
            robot.lost = False
        elif robot.lost:
            back = _trail_velocity(world, robot, dt)
            if back is not None:
                return back
            robot.lost = False
    robot.aim = min(robot.aim, ceiling)
    # Standing on the aimed waypoint: aim at the next one.
    while robot.aim < ceiling and planar_length(waypoints[robot.aim] - robot.position) < 1e-9:
        robot.aim += 1
    aim = robot.aim
    offset = waypoints[aim] - robot.position
    distance = planar_length(offset)
    if distance < 1e-9:
        return np.zeros(2)
    direction = offset / distance
    if carrot is not None and carrot[0] == aim:
        towards = carrot[1] - robot.position
        norm = planar_length(towards)
        if norm > 1e-9:
            direction = towards / norm
    stop_at = robot.remaining() if (robot.hold is None or aim < robot.hold) else distance
    speed = min(robot.max_speed, stopping_speed(stop_at, accel, dt))
    if aim < last and not (robot.hold is not None and aim >= robot.hold):
        following = waypoints[aim + 1] - waypoints[aim]
        cosine = float(np.dot(direction, following) / max(planar_length(following), 1e-12))
        turn = 1.0 - min(max(cosine, -1.0), 1.0)
        corner_speed = math.sqrt(2 * accel * CORNER_SWING / turn) if turn > 1e-9 else robot.max_speed
        corner_speed = min(max(corner_speed, 0.1 * robot.max_speed), robot.max_speed)
        speed = min(speed, math.sqrt(corner_speed ** 2 + 2 * accel * distance))
    velocity = direction * speed
    if robot.push is not None and now < robot.push.until:
        velocity = velocity + robot.push.velocity
        norm = planar_length(velocity)
        if norm > robot.max_speed:
            velocity *= robot.max_speed / norm
    return velocity


def sees_its_path(world: World, robot: Robot) -> bool:
    """Whether the robot sees any waypoint of its leg (the usual margins)."""
    return bool(len(robot.waypoints)) and bool(world.visible(robot, robot.waypoints).any())


def _record_trail(robot: Robot) -> None:
    """Keep the robot's position every :data:`TRAIL_SPACING` metres of its leg."""
    if not robot.trail or planar_length(robot.position - robot.trail[-1]) >= TRAIL_SPACING:
        robot.trail.append(robot.position.copy())
        if len(robot.trail) > TRAIL_POINTS:
            del robot.trail[0]


def _trail_velocity(world: World, robot: Robot, dt: float) -> np.ndarray | None:
    """Seeing none of its path: towards the oldest point of its trail in sight
    (the trail from there on is dropped once it is reached); None when no trail
    point is in sight."""
    while True:
        if not robot.trail:
            return None
        points = np.array(robot.trail)
        visible = world.visible(robot, points, OBJECT_BUFFER, WALL_BUFFER, escape=True)
        if not visible.any():
            return None
        oldest = int(np.argmax(visible))
        offset = points[oldest] - robot.position
        distance = planar_length(offset)
        if distance >= STALL_PROGRESS:
            break
        del robot.trail[oldest:]
    speed = min(robot.max_speed, stopping_speed(distance, robot.max_accel, dt))
    return offset / distance * speed


def _yield_velocity(robot: Robot, yielding: Yield, dt: float) -> np.ndarray:
    """While yielding: towards the free spot, or backing off along the path at
    most :data:`YIELD_DISTANCE` from where the yield began."""
    accel = robot.max_accel
    if yielding.spot is not None:
        offset = yielding.spot - robot.position
        distance = planar_length(offset)
        if distance < 1e-9:
            return np.zeros(2)
        speed = min(YIELD_SPEED_FRACTION * robot.max_speed, stopping_speed(distance, accel, dt))
        return offset / distance * speed
    if planar_length(robot.position - yielding.origin) > YIELD_DISTANCE:
        return np.zeros(2)
    target = robot.waypoints[yielding.retreat]
    if planar_length(target - robot.position) < STALL_PROGRESS and yielding.retreat > 0:
        robot.yielding = yielding = dataclasses.replace(yielding, retreat=yielding.retreat - 1)
        target = robot.waypoints[yielding.retreat]
    offset = target - robot.position
    distance = planar_length(offset)
    if distance < 1e-9:
        return np.zeros(2)
    speed = min(YIELD_SPEED_FRACTION * robot.max_speed, stopping_speed(distance, accel, dt))
    return offset / distance * speed


def _end_yield(robot: Robot, yielding: Yield) -> None:
    """The yield is over: resume from the waypoint it backed off to, or drive
    back to where it left its path for the free spot."""
    if yielding.spot is None:
        robot.aim = max(1, yielding.retreat + 1)
    else:
        robot.detour = yielding.origin.copy()
    robot.yielding = None


def _rejoin_velocity(world: World, robot: Robot, detour: np.ndarray, ceiling: int, dt: float) -> np.ndarray | None:
    """Back from a free spot: rejoin the path at the furthest waypoint in sight
    (None: follow the path from there), else drive back to ``detour``, where it
    left the path."""
    candidates = np.arange(ceiling, 0, -1)
    visible = world.visible(robot, robot.waypoints[candidates])
    if visible.any():
        robot.aim = int(candidates[int(np.argmax(visible))])
        robot.detour = None
        return None
    offset = detour - robot.position
    distance = planar_length(offset)
    if distance < STALL_PROGRESS:
        robot.detour = None
        return None
    speed = min(YIELD_SPEED_FRACTION * robot.max_speed, stopping_speed(distance, robot.max_accel, dt))
    return offset / distance * speed


def path_carrot(world: World, robot: Robot, ceiling: int) -> tuple[int, np.ndarray] | None:
    """The furthest point of the path ahead (from the robot's projection onto
    the leg it is on, up to waypoint ``ceiling``) that the robot can see, as
    (index of the waypoint ending its leg, point); None if none is in sight."""
    waypoints = robot.waypoints
    first = max(robot.aim - 1, 0)
    if ceiling <= first:
        return None
    a, b = waypoints[first], waypoints[first + 1]
    ab = b - a
    length_sq = float(np.dot(ab, ab))
    s = float(np.clip(np.dot(robot.position - a, ab) / length_sq, 0.0, 1.0)) if length_sq > 0.0 else 1.0
    points, legs, start = [], [], a + s * ab
    for leg in range(first, ceiling):
        end = waypoints[leg + 1]
        length = planar_length(end - start)
        count = max(1, int(math.ceil(length / CARROT_SPACING)))
        fractions = np.arange(1, count + 1) / count
        points.append(start[None, :] + fractions[:, None] * (end - start)[None, :])
        legs.append(np.full(count, leg + 1))
        start = end
    points_array, legs_array = np.concatenate(points), np.concatenate(legs)
    far = np.linalg.norm(points_array - robot.position, axis=1) > STALL_PROGRESS
    points_array, legs_array = points_array[far], legs_array[far]
    if not len(points_array):
        return None
    visible = np.flatnonzero(world.visible(robot, points_array))
    if not visible.size:
        return None
    best = int(visible[-1])
    return int(legs_array[best]), points_array[best].copy()
