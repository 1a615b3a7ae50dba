"""Departures: when a parked robot leaves for its next object.

A parked robot asks its path source for the visibility-graph path to its next
object in the world as it is. With lookahead, a robot whose next trip relies on
it (or that has no path yet) may instead take the path that becomes free once
the objects other robots are on their way to lift are gone; it then *awaits*
those objects (it keeps the lookahead clearance from them until they are
lifted, see :mod:`~mrcr_ompl.motion.vg_rvo.guidance`), and leaves only once it
would reach the point where it has to wait no earlier than they are expected to
be lifted (less :data:`DEPARTURE_EARLY`).

**Waiting at the depot.** A robot leaves its parking spot only when no robot
carrying an object home is near the first metres of its path and no robot that
has just left is still beside it, so robots go out one after another instead of
all at once into the exit.

**Following the schedule.** Under the ``order`` rule a robot also waits until
every trip booked to leave before its own has left, so robots leave, and reach
the exit, in the order the task search scheduled; under ``timetable`` it
waits until the departure its task plan booked (its exit bookings included)
instead. Under ``early`` it waits for either, whichever comes first: it may
leave ahead of its booked time once every trip booked before it has left, and
a trip that runs late holds the trips booked after it no longer than to their
booked times (under ``order`` it would hold them all until it left). Either way
robots wait where they are off every other robot's way, at their
parking spots, and a robot whose previous trip ran late leaves when it is back.

**The exit rule.** The gap lets one robot through at a time (as many as fit
side by side), and two robots meeting head-on in it stop until the stall rule
sends one back. The booked departures keep passages apart only while every
trip runs on time; a trip that runs late comes back through the exit when the
next departure the search booked is already on its way in. So a robot also
waits at its parking spot while its passage into the room, estimated from rest
at full speed, would come within :data:`EXIT_PASSAGE_MARGIN` of the next
passage back of as many robots as the gap holds: those carrying an object home,
those picking, and those driving out that await no object (their pick and
return need nothing from the robot that waits, so waiting for them never
deadlocks). A robot carrying an object home thus always has the gap first.

**The pose rule.** Two robots whose grasp poses are closer than their radii
plus :data:`POSE_CLEARANCE` cannot stand at them at once, and the one that
arrives second cannot swerve round the other: its goal is there. Driving on,
the two (often three, round a cluster of objects) press against each other
until the stall rule sends them back, seconds each. So a parked robot also
waits while it would come within that distance of such a pose, driving from
rest at full speed, before the robot driving to it or picking there has picked
(estimated as the expected lifts) and driven clear. It waits only for robots
driving out or picking, never for a parked one, so it cannot deadlock.

Units: metres, seconds.
"""

from __future__ import annotations

import logging
from typing import Protocol

import numpy as np

from mrcr_ompl.geometry import (
    LOOKAHEAD_CLEARANCE,
    ExitGap,
    exit_capacity,
    planar_length,
    point_segment_distance,
    polyline_prefix,
)
from mrcr_ompl.motion.roadmap import RoadmapPath
from mrcr_ompl.motion.vg_rvo.guidance import hold_index, start_leg
from mrcr_ompl.motion.vg_rvo.settings import (
    DEPARTURE_CLEARANCE,
    DEPARTURE_EARLY,
    DEPARTURE_LOOKAHEAD,
    EXIT_PASSAGE_DEPTH,
    EXIT_PASSAGE_MARGIN,
    EXIT_PASSAGE_SPACING,
    OBJECT_BUFFER,
    POSE_CLEARANCE,
)
from mrcr_ompl.motion.vg_rvo.state import Phase, Robot, World
from mrcr_ompl.scene import Scene
from mrcr_ompl.timing import from_rest_time

logger = logging.getLogger(__name__)


class PathSource(Protocol):
    """Where the simulation gets a robot's visibility-graph path to its next
    object (:class:`mrcr_ompl.oracle.CostOracle` is one)."""

    def path(self, robot_index: int, object_index: int, present_objects: int) -> RoadmapPath | None:
        """Shortest path from the robot's parking spot to a free grasp pose of the
        object with ``present_objects`` (bit mask over object indices) in the
        world; None if there is none."""
        ...


def in_transit(world: World, robot: Robot) -> int:
    """Objects (mask) other robots are on their way to lift (not yet lifted)."""
    mask = 0
    for other in world.robots:
        if other is not robot and other.phase in (Phase.OUTBOUND, Phase.PICKING) and other.target is not None:
            mask |= 1 << other.target
    return mask & world.present


def expected_lift(world: World, objects: int, now: float, pick_time: float) -> float:
    """When the last of ``objects`` (bit mask) is expected to leave the world (s):
    the end of its pick, or for a robot still driving to it, now plus its
    remaining path at full speed plus the pick (``pick_time``, s)."""
    expected = now
    for other in world.robots:
        if other.target is None or not objects >> other.target & 1:
            continue
        if other.phase is Phase.PICKING:
            expected = max(expected, other.event_end)
        elif other.phase is Phase.OUTBOUND:
            expected = max(expected, now + other.remaining() / other.max_speed + pick_time)
    return expected


def late_enough(world: World, robot: Robot, waypoints: np.ndarray, awaited: int, now: float,
                pick_time: float) -> bool:
    """Whether a robot relying on lookahead should leave now: only once it would
    reach the point where it has to wait for the awaited objects no earlier than
    they are expected to be lifted. Waiting parked, instead of at that point
    (often in the exit or the depot lane), is what the task model assumes, and
    keeps the shared passages free."""
    hold = hold_index(world, robot.radius, waypoints, awaited)
    if hold is None:
        return True
    lengths = np.linalg.norm(np.diff(waypoints[:hold + 1], axis=0), axis=1)
    distance = float(lengths.sum())
    # Time to the hold point at full speed, after the ramp up from rest.
    travel = distance / robot.max_speed + robot.max_speed / (2 * robot.max_accel)
    return now + travel >= expected_lift(world, awaited, now, pick_time) - DEPARTURE_EARLY


def departure_clear(world: World, robot: Robot, waypoints: np.ndarray) -> bool:
    """The waiting rule at the depot: leave only when no robot carrying an object
    home is near the first :data:`DEPARTURE_LOOKAHEAD` metres of the path, and
    no robot that has just left is still beside this one (so that robots leave
    one after another rather than all at once into the exit)."""
    prefix = polyline_prefix(np.vstack([robot.position[None, :], waypoints[1:]]), DEPARTURE_LOOKAHEAD)
    for other in world.robots:
        if other is robot or not other.moving:
            continue
        needed = robot.radius + other.radius + DEPARTURE_CLEARANCE
        if other.phase is Phase.RETURNING:
            gap = float(point_segment_distance(other.position[None, :], prefix[:-1], prefix[1:]).min())
        else:
            gap = planar_length(other.position - robot.position)
        if gap < needed:
            return False
    return True


def pose_clear(world: World, robot: Robot, waypoints: np.ndarray, now: float, pick_time: float) -> bool:
    """The pose rule (module docstring): whether the parked ``robot`` may leave
    along ``waypoints`` (m), whose last point is its grasp pose, at ``now`` (s):
    it would reach no clashing grasp pose of a robot driving out or picking
    before that robot has picked (``pick_time``, s) and driven clear."""
    goal = waypoints[-1]
    samples: tuple[np.ndarray, np.ndarray] | None = None
    for other in world.robots:
        if other is robot or other.target is None or other.phase not in (Phase.OUTBOUND, Phase.PICKING):
            continue
        zone = robot.radius + other.radius + POSE_CLEARANCE
        if planar_length(other.goal - goal) >= zone:
            continue
        clear_at = expected_lift(world, 1 << other.target, now, pick_time) + \
            from_rest_time(zone, other.max_speed, other.max_accel)
        if samples is None:
            samples = _samples(np.vstack([robot.position[None, :], waypoints[1:]]))
        arcs, points = samples
        inside = np.flatnonzero(np.linalg.norm(points - other.goal, axis=1) < zone)
        entry = float(arcs[inside[0]]) if inside.size else float(arcs[-1])
        if now + from_rest_time(entry, robot.max_speed, robot.max_accel) < clear_at:
            return False
    return True


def _samples(polyline: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points every :data:`EXIT_PASSAGE_SPACING` metres along ``polyline`` (p, 2),
    and the last: (arc lengths (m), points (m))."""
    lengths = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(cumulative[-1])
    arc = np.append(np.arange(0.0, total, EXIT_PASSAGE_SPACING), total)
    points = np.column_stack([np.interp(arc, cumulative, polyline[:, 0]),
                              np.interp(arc, cumulative, polyline[:, 1])])
    return arc, points


class ExitPassages:
    """Where along a path a robot passes the exit, and when robots would meet
    there (the exit rule of the module docstring).

    A disc is in the exit while its centre is within its radius plus
    :data:`EXIT_PASSAGE_DEPTH` of the gap's line and within its radius of the
    gap's span along it. ``capacity`` robots fit through the gap side by side.
    """

    def __init__(self, scene: Scene) -> None:
        self.gap = ExitGap.from_scene(scene)
        self.capacity = exit_capacity(scene)

    def along_path(self, polyline: np.ndarray, radius: float) -> tuple[float, float] | None:
        """The stretch of ``polyline`` (p, 2) in the exit for a disc of ``radius``:
        (first, last) arc lengths (m) from its start, or None if it never is."""
        arc, points = _samples(polyline)
        inside = np.flatnonzero(self.gap.contains(points, radius, EXIT_PASSAGE_DEPTH))
        if inside.size == 0:
            return None
        return float(arc[inside[0]]), float(arc[inside[-1]])

    def next_passage_home(self, other: Robot, now: float, pick_time: float) -> tuple[float, float] | None:
        """When ``other`` is next in the exit on its way back to the depot, at the
        earliest: (first, last) seconds from ``now``; None when it is not on a
        trip, or drives out awaiting an object (see the module docstring)."""
        speed, accel = other.max_speed, other.max_accel
        if other.phase is Phase.RETURNING:
            remaining = np.vstack([other.position[None, :], other.waypoints[other.aim:]])
            stretch = self.along_path(remaining, other.radius)
            return None if stretch is None else (stretch[0] / speed, stretch[1] / speed)
        if other.phase is Phase.PICKING:
            start = max(0.0, other.event_end - now)
        elif other.phase is Phase.OUTBOUND and not other.awaited:
            start = other.remaining() / speed + pick_time
        else:
            return None
        back = other.waypoints[::-1].copy()
        if other.phase is Phase.PICKING:
            back[0] = other.position
        stretch = self.along_path(back, other.radius)
        if stretch is None:
            return None
        return (start + from_rest_time(stretch[0], speed, accel), start + from_rest_time(stretch[1], speed, accel))

    def clear(self, world: World, robot: Robot, waypoints: np.ndarray, now: float, pick_time: float) -> bool:
        """Whether the parked ``robot`` may leave along ``waypoints`` under the exit
        rule: its passage in comes within :data:`EXIT_PASSAGE_MARGIN` of the next
        passage home of fewer than ``capacity`` other robots."""
        polyline = np.vstack([robot.position[None, :], waypoints[1:]])
        stretch = self.along_path(polyline, robot.radius)
        if stretch is None:
            return True
        enter = from_rest_time(stretch[0], robot.max_speed, robot.max_accel)
        leave = from_rest_time(stretch[1], robot.max_speed, robot.max_accel)
        meeting = 0
        for other in world.robots:
            if other is robot:
                continue
            passage = self.next_passage_home(other, now, pick_time)
            if passage is not None and enter < passage[1] + EXIT_PASSAGE_MARGIN \
                    and passage[0] < leave + EXIT_PASSAGE_MARGIN:
                meeting += 1
        return meeting < self.capacity


class Departures:
    """Sends parked robots off to their next objects (see the module docstring).

    Parameters
    ----------
    world
        The world the robots drive in.
    paths
        Supplies the visibility-graph paths.
    pick_time
        Duration of one pick, in seconds (for the expected lifts).
    lookahead
        Whether a robot may leave for an object that becomes accessible once the
        objects other robots are on their way to lift are gone.
    schedule
        How departures follow the booked schedule (``free``, ``order``, ``early`` or
        ``timetable``; module docstring).
    exit_rule
        Whether the exit rule (module docstring) holds departures back.
    pose_rule
        Whether the pose rule (module docstring) holds departures back.
    """

    def __init__(self, world: World, paths: PathSource, pick_time: float, lookahead: bool,
                 schedule: str = "free", exit_rule: bool = False, pose_rule: bool = False) -> None:
        self.world = world
        self.pose_rule = pose_rule
        self.exit_passages = ExitPassages(world.scene) if exit_rule else None
        self.paths = paths
        self.pick_time = pick_time
        self.lookahead = lookahead
        self.schedule = schedule
        # The ranks of the trips that have not left yet (the order rule lets the least go).
        self._pending = sorted(queued.rank for robot in world.robots for queued in robot.queue)
        self._robot_of = {queued.rank: robot.index for robot in world.robots for queued in robot.queue}
        # Robot -> (world version, objects in transit) when its departure last found no path: the
        # path source is not asked again until one of them changes.
        self._blocked_at: dict[int, tuple[int, int]] = {}

    def _blocked(self, robot: Robot) -> bool:
        """Whether the parked robot's next trip found no path in the world as it is now."""
        key = (self.world.version, in_transit(self.world, robot) if self.lookahead else 0)
        return self._blocked_at.get(robot.index) == key

    def held(self, robot: Robot, now: float) -> bool:
        """Whether the schedule rule alone keeps the parked robot's next trip from
        leaving at ``now`` (s): its booked departure is still to come
        (``timetable``), a trip booked before it may still leave first
        (``order``; one whose robot waits at its parking spot for an object that
        is not accessible yet does not hold the others up), or both (``early``)."""
        queued = robot.queue[0]
        if self.schedule == "timetable":
            return now < queued.not_before - 1e-9
        if self.schedule == "order":
            return self._earlier_pending(queued.rank)
        if self.schedule == "early":
            return now < queued.not_before - 1e-9 and self._earlier_pending(queued.rank)
        return False

    def _earlier_pending(self, rank: int) -> bool:
        """Whether a trip booked before the one of ``rank`` may still leave first
        (one whose robot waits at its parking spot for an object that is not
        accessible yet does not count)."""
        for pending in self._pending:
            if pending >= rank:
                return False
            other = self.world.robots[self._robot_of[pending]]
            if not (other.phase is Phase.PARKED and other.queue and other.queue[0].rank == pending
                    and self._blocked(other)):
                return True
        return False

    def try_depart(self, robot: Robot, now: float) -> bool:
        """Start the parked robot on its way to the next object of its queue if
        it has a path and may leave now; whether it left."""
        world = self.world
        queued = robot.queue[0]
        if self.held(robot, now):
            return False
        object_index, prefers_lookahead = queued.object_index, queued.prefers_lookahead
        in_transit_mask = in_transit(world, robot) if self.lookahead else 0
        key = (world.version, in_transit_mask)
        if self._blocked_at.get(robot.index) == key:
            return False
        path = self.paths.path(robot.index, object_index, world.present)
        awaited = 0
        if self.lookahead and in_transit_mask and (path is None or prefers_lookahead):
            optimistic = self.paths.path(robot.index, object_index, world.present & ~in_transit_mask)
            if optimistic is not None and (path is None or optimistic.length < path.length - 1e-9):
                path, awaited = optimistic, optimistic.conflicts & in_transit_mask
        if path is None:
            self._blocked_at[robot.index] = key
            return False
        self._blocked_at.pop(robot.index, None)
        planned = np.asarray(path.waypoints, float)
        if awaited and not late_enough(world, robot, planned, awaited, now, self.pick_time):
            return False
        if not departure_clear(world, robot, planned):
            return False
        if self.exit_passages is not None and not self.exit_passages.clear(world, robot, planned, now,
                                                                            self.pick_time):
            return False
        if self.pose_rule and not pose_clear(world, robot, planned, now, self.pick_time):
            return False
        robot.queue.pop(0)
        if queued.rank in self._pending:
            self._pending.remove(queued.rank)
        robot.target = object_index
        robot.assigned.append(object_index)
        robot.awaited = awaited
        waypoints = planned.copy()
        waypoints[0] = robot.position
        if awaited:
            # A robot parked that close to an awaited object keeps only the plain clearance from it.
            distances = world.objects.distances(robot.position[None, :])[0]
            for bit in range(world.n_objects):
                if awaited >> bit & 1 and distances[bit] < robot.radius + LOOKAHEAD_CLEARANCE + OBJECT_BUFFER:
                    logger.warning("%s starts within the lookahead clearance of %s", robot.name,
                                   world.scene.objects[bit].name)
                    robot.awaited &= ~(1 << bit)
        start_leg(world, robot, waypoints, Phase.OUTBOUND, now)
        logger.debug("t=%.2f %s leaves for %s (awaits %s)", now, robot.name, world.scene.objects[object_index].name,
                     [world.scene.objects[b].name for b in range(world.n_objects) if robot.awaited >> b & 1])
        return True
