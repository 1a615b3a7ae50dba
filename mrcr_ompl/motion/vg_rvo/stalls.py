"""Stalls: robots that make no progress are detected and told who goes first.

**Stalls.** A robot that has not shortened its remaining path by
:data:`STALL_PROGRESS` for ``stall_seconds`` is stalled. The moving robots near
it are ranked (a robot that others wait for with lookahead, then a robot
carrying an object, then the lower index); the first keeps going, the others
yield: each drives to the nearest free spot off the keeper's next metres of
path (or, with none, backs off along its own path), waits there and then
rejoins its path (driving back to where it left it if it sees none of it). When
the same stall comes back the roles rotate. A stalled robot that sees none of
its path drives back along its trail until it does (guidance). A robot stalled with nobody to
yield gets a random sideways push from the seeded generator. Repeated
resolutions without progress end the run as ``STUCK`` naming the robots; so does
a long time without any pick, drop, departure or arrival; the simulated time is
bounded by ``max_seconds`` (``TIMEOUT``, in the loop of
:mod:`~mrcr_ompl.motion.vg_rvo.simulation`).

How a yielding robot drives is guidance (:mod:`~mrcr_ompl.motion.vg_rvo.guidance`);
this module decides who yields, to where, and who is pushed.

Units: metres, seconds.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from mrcr_ompl.geometry import LOOKAHEAD_CLEARANCE, planar_length, point_segment_distance, polyline_prefix
from mrcr_ompl.motion.vg_rvo.guidance import holding, sees_its_path
from mrcr_ompl.motion.vg_rvo.settings import (
    KEEPER_PATH_LOOKAHEAD,
    LOST_MIN_REMAINING,
    MAX_RESOLUTIONS,
    NEIGHBOURHOOD,
    PERTURBATION_FRACTION,
    QUIET_SECONDS,
    SPOT_CLEARANCE,
    SPOT_DIRECTIONS,
    SPOT_RINGS,
    STALL_PROGRESS,
    RunFailure,
    VgRvoStatus,
)
from mrcr_ompl.motion.vg_rvo.state import Phase, Push, Robot, World, Yield

logger = logging.getLogger(__name__)


def priority(world: World, robot: Robot) -> tuple[int, int, int]:
    """The robot's rank, higher first: awaited by another robot with lookahead,
    then carrying an object, then the lower index. Also the order in which the
    safety layer commits the robots' motions."""
    awaited_by_others = any(other.awaited >> robot.target & 1 for other in world.robots
                            if other is not robot and robot.target is not None)
    return (int(awaited_by_others), int(robot.phase is Phase.RETURNING), -robot.index)


def check_activity(world: World, now: float, last_activity: float,
                   held: Callable[[Robot, float], bool] | None = None) -> None:
    """Raise STUCK when nothing happened (no pick, drop, departure or arrival) for
    :data:`QUIET_SECONDS` since ``last_activity`` (s), or when every robot is
    parked and none of their next objects is accessible. A robot that ``held``
    says waits for its booked departure (the schedule rule of
    :mod:`~mrcr_ompl.motion.vg_rvo.departures`) will still leave: no STUCK then."""
    if now - last_activity > QUIET_SECONDS:
        busy = ", ".join(f"{r.name} ({r.phase.value})" for r in world.robots if r.phase is not Phase.DONE)
        raise RunFailure(VgRvoStatus.STUCK, f"nothing happened for {QUIET_SECONDS:g} s of simulated time "
                         f"(t={now:.1f} s); robots: {busy}")
    if not any(robot.moving or robot.phase in (Phase.PICKING, Phase.DROPPING) for robot in world.robots):
        waiting = [robot for robot in world.robots if robot.phase is Phase.PARKED and robot.queue]
        if waiting and not (held is not None and any(held(robot, now) for robot in waiting)):
            names = ", ".join(f"{r.name} (next {world.scene.objects[r.queue[0].object_index].name})" for r in waiting)
            raise RunFailure(VgRvoStatus.STUCK, f"t={now:.1f} s: every robot is parked and no next object is "
                             f"accessible: {names}")


def stalled_robots(world: World, now: float, stall_seconds: float) -> list[Robot]:
    """The moving robots that have not shortened their remaining path by
    :data:`STALL_PROGRESS` for ``stall_seconds``; marks the progress of the
    others (waiting on purpose, holding or yielding, counts as progress)."""
    stalled = []
    for robot in world.robots:
        if not robot.moving:
            continue
        remaining = robot.remaining()
        if holding(robot) or robot.is_yielding(now):
            # Waiting on purpose is not a stall.
            robot.best_remaining, robot.progress_time = remaining, now
        elif remaining < robot.best_remaining - STALL_PROGRESS:
            robot.best_remaining, robot.progress_time = remaining, now
        elif now - robot.progress_time > stall_seconds:
            stalled.append(robot)
    return stalled


def resolve_stall(world: World, robot: Robot, now: float, stall_seconds: float, rng: np.random.Generator) -> None:
    """Priority rule: the highest-ranked nearby moving robot keeps going, the
    others back off along their paths; alone (or already the keeper), a push.
    Raises STUCK after :data:`MAX_RESOLUTIONS` resolutions of the robot without
    reaching a goal."""
    group = [robot] + [other for other in world.robots if other is not robot and other.moving
                       and planar_length(other.position - robot.position)
                       < robot.radius + other.radius + NEIGHBOURHOOD]
    robot.resolutions += 1
    # Seeing none of its path, and not about to arrive, it drives back along its
    # trail (guidance).
    robot.lost = robot.remaining() > LOST_MIN_REMAINING and not sees_its_path(world, robot)
    if robot.resolutions > MAX_RESOLUTIONS:
        names = ", ".join(sorted(member.name for member in group))
        raise RunFailure(VgRvoStatus.STUCK, f"t={now:.1f} s: {robot.name} stays stalled after "
                         f"{MAX_RESOLUTIONS} resolutions (robots involved: {names}) near "
                         f"({robot.position[0]:.2f}, {robot.position[1]:.2f})")
    ranked = sorted(group, key=lambda member: priority(world, member), reverse=True)
    # The first keeper for whom every other member finds a spot off its path;
    # when a stall keeps coming back, the roles rotate so a different robot gets
    # to go first.
    rotation = (robot.resolutions - 1) // 2 % len(ranked)
    ranked = ranked[rotation:] + ranked[:rotation]
    keeper, spots = ranked[0], {}
    for candidate in ranked:
        found = {member.index: free_spot(world, member, candidate) for member in group if member is not candidate}
        if all(spot is not None for spot in found.values()):
            keeper, spots = candidate, found
            break
    else:
        spots = {member.index: free_spot(world, member, keeper) for member in group if member is not keeper}
    recently_kept = now - robot.kept_at < 2.5 * stall_seconds
    if len(group) == 1 or (keeper is robot and recently_kept and rotation == 0):
        direction = robot.waypoints[robot.aim] - robot.position
        norm = planar_length(direction)
        direction = direction / norm if norm > 1e-9 else np.array([1.0, 0.0])
        sideways = np.array([-direction[1], direction[0]]) * (1.0 if rng.random() < 0.5 else -1.0)
        robot.push = Push(now + stall_seconds / 2, sideways * PERTURBATION_FRACTION * robot.max_speed)
        logger.debug("t=%.2f %s stalled alone: sideways push", now, robot.name)
    else:
        keeper.kept_at = now
        for member in group:
            if member is keeper:
                continue
            member.yielding = Yield(until=now + stall_seconds, origin=member.position.copy(),
                                    retreat=max(member.aim - 1, 0), spot=spots.get(member.index))
        logger.debug("t=%.2f stall of %s: %s keeps going, %s yield", now, robot.name, keeper.name,
                     [m.name for m in group if m is not keeper])
    for member in group:
        member.progress_time = now
        member.best_remaining = member.remaining()


def free_spot(world: World, robot: Robot, keeper: Robot) -> np.ndarray | None:
    """The nearest spot (m) the robot can drive to in a straight line that is
    clear of walls, objects and other robots and keeps it off the next
    :data:`KEEPER_PATH_LOOKAHEAD` metres of the keeper's path; None if none."""
    keeper_path = polyline_prefix(np.vstack([keeper.position[None, :], keeper.waypoints[keeper.aim:]]),
                                  KEEPER_PATH_LOOKAHEAD)
    angles = 2 * math.pi * np.arange(SPOT_DIRECTIONS) / SPOT_DIRECTIONS
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    candidates = np.concatenate([robot.position + radius * ring for radius in SPOT_RINGS])
    off_path = point_segment_distance(candidates[:, None, :], keeper_path[None, :-1],
                                      keeper_path[None, 1:]).min(axis=1)
    keep = off_path >= robot.radius + keeper.radius + SPOT_CLEARANCE
    walls = point_segment_distance(candidates[:, None, :], world.walls[None, :, 0],
                                   world.walls[None, :, 1]).min(axis=1)
    keep &= walls >= robot.radius + 0.05
    from_region = world.inside_region(candidates)
    keep &= from_region
    if world.present_array.any():
        objects = world.objects.distances(candidates)[:, world.present_array].min(axis=1)
        keep &= objects >= robot.radius + LOOKAHEAD_CLEARANCE + 0.03
    for other in world.robots:
        if other is robot:
            continue
        needed = robot.radius + other.radius + 0.05
        keep &= np.linalg.norm(candidates - other.position, axis=1) >= needed
        # Parking spots stay free for their robots.
        keep &= np.linalg.norm(candidates - world.homes[other.index], axis=1) >= needed
        # The straight drive to the spot must not run into anybody.
        keep &= point_segment_distance(other.position[None, :], robot.position[None, :],
                                       candidates) >= robot.radius + other.radius + 0.02
    indices = np.flatnonzero(keep)
    if not indices.size:
        return None
    visible = world.visible(robot, candidates[indices])
    indices = indices[visible]
    return candidates[indices[0]].copy() if indices.size else None
