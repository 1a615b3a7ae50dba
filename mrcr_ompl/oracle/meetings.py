"""Meetings in the room: trips that must not overlap in time where they would.

The exit is not the only place where robots get in each other's way. Two
trips whose paths run against each other in a passage too narrow for two
robots side by side, or one that drives past the pick pose of another while
that robot stands there picking, meet: under vg-rvo one of the robots stops,
the stall rule sends it back and both lose seconds, often ten or more (measured
on held-out k = 2 scenes: the plans the near-optimal planners preferred
executed 5-11 % slower than predicted, nearly all of it in such meetings, none
of which the congestion stretch foresees). The ``vg-exit`` model therefore
books a trip's departure not only clear of the exit passages of the others but
also clear of meetings with the other robots' trips under way, as the executor
following the booked timetable will then carry it out.

A trip is timed as the model times it (:meth:`CostOracle.drive`, stretched by
its congestion factor): the drive out, the pick standing at the grasp pose, the
drive back along the same path. Of two trips, a pair of samples *meets* when

* both robots move, their centres come within their radii plus
  :data:`MEETING_CLEARANCE`, their directions are more opposed than
  :data:`MEETING_HEAD_ON` (head-on, not one following the other), and one of
  the two points is *narrow*: no two robots fit there side by side across the
  path, the clearance between them (clear of walls and objects, inside the room
  or the depot), so that one cannot pass the other; or
* one robot stands (picking) and the other drives towards it with its centre
  within their radii at a narrow point (it cannot swerve round);

and the two are there at times closer than :data:`MEETING_MARGIN`. Narrow is
judged in the world with every object present (a later, emptier world has
wider passages: the rule is cautious there, and that is measured to pay:
judging narrowness in the world each trip leaves into held fewer departures,
and the plans executed no faster while the model's errors grew, e.g. greedy's
median signed error at k = 4 from -1.7 to +9.8 %; docs/benchmarks.md). Each
meeting pair forbids an open interval of departure offsets between the two
trips; a new trip leaves at the earliest time at or after its decision that no
booked trip forbids.

That is how the executor carried the model out while it kept the booked
departures. Since robots leave as early as the executor's own rules allow,
a meeting the timetable would have waited for happens, and ORCA and the stall
rule resolve it at a cost of a few seconds. With a *meeting penalty*
(``CostOracle(meeting_penalty=...)``) the model books that instead: the
departure is not held for room meetings, and each trip under way the new one
meets at its departure adds the penalty to the new trip's end. The search
still steers away from trips that meet, and the model no longer predicts a
wait that does not happen.

The same machinery books the executor's *waiting rule at the depot*: a robot
leaves its parking spot only when no robot coming home is near the first
:data:`DEPARTURE_LOOKAHEAD` metres of its path and no robot that has just left
is still beside the spot. A departure the timetable puts inside such a moment
is held by the executor until the other robot is parked or gone, and the trips
after it slip. Such pairs of samples (one trip's departure, the other's drive
home or out near it) forbid departure offsets like meetings do, wherever they
are.

So does the executor's *pose rule*: two grasp poses closer than the two radii
and :data:`POSE_CLEARANCE` cannot be held at once, and the robot that comes
second cannot swerve round the first (its goal is there), so the executor
holds its departure until it would arrive after the other has picked and
driven clear. Each trip's drive out within that distance of the other's grasp
pose, and its standing at its own, may not overlap the other's standing there.
Without the rule, two or three robots picking round a cluster of objects
pressed against each other until the stall rule parted them: on the held-out
scene ``clutter-k4-n15-s511``, greedy's plan of the model before this rule
executed in 132.0 s, and in 100.0 s under the executor's rule
(docs/benchmarks.md).

It is a model: the executor's ORCA resolves every encounter it can; this only
keeps the timetable from sending robots into the ones it resolves worst.

Units: metres, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrcr_ompl.geometry import (
    ObjectArrays,
    inside_room_or_depot,
    point_segment_distance,
    polyline_prefix,
    wall_segments,
)
from mrcr_ompl.scene import Scene
from mrcr_ompl.timing import TimedPath

#: Clearance (m) beyond two radii below which two robots moving head-on meet.
MEETING_CLEARANCE = 0.1
#: Directions whose dot product is below minus this count as head-on.
MEETING_HEAD_ON = 0.5
#: Two robots at a meeting point less than this many seconds apart meet.
MEETING_MARGIN = 0.5
#: Spacing (m) of the samples taken along a drive.
MEETING_SPACING = 0.1
#: Side-by-side placements tried per point by the narrowness test.
PASSING_SHIFTS = 5
#: Seconds a room meeting costs a trip in the model, in place of holding its
#: departure (:class:`~mrcr_ompl.oracle.CostOracle` ``meeting_penalty``, module
#: docstring). Fitted with tools/calibrate_congestion.py (``--meeting-penalty``)
#: for the vg-rvo executor leaving early, on generated scenes disjoint from those
#: the benchmarks judge on (docs/benchmarks.md): of 2 and 4 s, 4 s executed the
#: plans fastest on both seed sets.
MEETING_PENALTY = 4.0
#: The executor's waiting rule at the depot, as the model books it: a robot
#: leaves its parking spot only when no robot coming home is within the two
#: radii and DEPARTURE_CLEARANCE (m) of the first DEPARTURE_LOOKAHEAD (m) of its
#: path, and no robot driving out is that close to the spot. The same values as
#: the vg-rvo executor's (:mod:`mrcr_ompl.motion.vg_rvo.settings`).
DEPARTURE_LOOKAHEAD = 2.0
DEPARTURE_CLEARANCE = 0.3
#: The executor's pose rule, as the model books it: two grasp poses closer than
#: the two radii and this (m) are not held at once (the vg-rvo executor's value).
POSE_CLEARANCE = 0.1

Interval = tuple[float, float]


@dataclass(frozen=True)
class TripUnderWay:
    """Another robot's trip that a new one must not meet: the robot, the roadmap
    nodes of its path, its departure (s) and its drives' congestion stretch."""

    robot_index: int
    nodes: tuple[int, ...]
    departure: float
    stretch: float = 1.0


@dataclass(frozen=True)
class DriveShape:
    """The drive out of a trip as samples :data:`MEETING_SPACING` apart: points
    (s, 2), seconds after departure (s,) before any stretch, unit directions
    (s, 2), whether each point is narrow (s,), and the drive's duration (s)."""

    points: np.ndarray
    times: np.ndarray
    directions: np.ndarray
    narrow: np.ndarray
    duration: float


class Meetings:
    """Which departure offsets between two trips make them meet (module docstring),
    cached per pair of drives.

    Parameters
    ----------
    scene
        The instance: its walls and objects decide where passages are narrow.
    pick_time
        Seconds a pick takes (the robot stands at its grasp pose meanwhile).
    room
        Whether meetings in the room forbid offsets.
    departures
        Whether the executor's rules at departure forbid offsets: the waiting
        rule at the depot and the pose rule (module docstring).
    """

    def __init__(self, scene: Scene, pick_time: float, room: bool = True, departures: bool = True) -> None:
        self.pick_time = pick_time
        self.room = room
        self.departures = departures
        self._radii = [robot.radius for robot in scene.robots]
        self._widest = max(self._radii, default=0.0)
        self._walls = np.array(wall_segments(scene), float).reshape(-1, 2, 2)
        self._objects = ObjectArrays.from_scene(scene)
        self._scene = scene
        self._shapes: dict[tuple[int, tuple[int, ...]], DriveShape] = {}
        self._pairs: dict[tuple[int, tuple[int, ...], int, tuple[int, ...]], np.ndarray] = {}
        self._departure_rows: dict[tuple[int, tuple[int, ...], int, tuple[int, ...]], np.ndarray] = {}
        self._forbidden: dict[tuple[int, tuple[int, ...], float, int, tuple[int, ...], float, bool, bool],
                              list[Interval]] = {}

    def shape(self, robot_index: int, nodes: tuple[int, ...], drive: TimedPath) -> DriveShape:
        """The samples of a drive (cached by robot and roadmap nodes)."""
        key = (robot_index, nodes)
        found = self._shapes.get(key)
        if found is not None:
            return found
        xy, t = np.asarray(drive.xy, float), np.asarray(drive.t, float)
        steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(steps)])
        keep = [0]
        for index in range(1, len(arc)):
            if arc[index] - arc[keep[-1]] >= MEETING_SPACING or index == len(arc) - 1:
                keep.append(index)
        points, times = xy[keep], t[keep]
        if len(points) > 1:
            legs = np.diff(points, axis=0)
            norms = np.maximum(np.linalg.norm(legs, axis=1, keepdims=True), 1e-12)
            directions = np.vstack([legs / norms, legs[-1:] / norms[-1:]])
        else:
            directions = np.zeros((len(points), 2))
        found = DriveShape(points, times, directions, self._narrow(points, directions), float(drive.duration))
        self._shapes[key] = found
        return found

    def _narrow(self, points: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Whether two robots cannot pass each other at each point: no two discs of
        the widest radius, side by side across the direction with
        :data:`MEETING_CLEARANCE` between them and one of them at most its
        spacing off the point, fit in the free space (module docstring)."""
        across = np.column_stack([-directions[:, 1], directions[:, 0]])
        spacing = 2 * self._widest + MEETING_CLEARANCE
        passable = np.zeros(len(points), bool)
        for shift in np.linspace(-spacing, 0.0, PASSING_SHIFTS):
            first = points + shift * across
            passable |= self._fits(first) & self._fits(first + spacing * across)
        return ~passable

    def _fits(self, centres: np.ndarray) -> np.ndarray:
        """Whether a disc of the widest radius at each centre (c, 2) lies in the
        room or the depot and clear of every wall and object."""
        clear = inside_room_or_depot(self._scene, centres)
        if len(self._walls):
            clear &= point_segment_distance(centres[:, None, :], self._walls[None, :, 0],
                                            self._walls[None, :, 1]).min(axis=1) >= self._widest
        if len(self._objects.centres):
            clear &= self._objects.distances(centres).min(axis=1) >= self._widest
        return clear

    def _meeting_pairs(self, first: tuple[int, tuple[int, ...], DriveShape],
                       second: tuple[int, tuple[int, ...], DriveShape]) -> np.ndarray:
        """The sample pairs of two trips that meet if simultaneous, as rows
        (i, leg_i, j, leg_j) with legs 0 out, 1 standing at the grasp pose, 2
        back (i, j index the drive samples; the grasp pose is the last)."""
        key = (first[0], first[1], second[0], second[1])
        found = self._pairs.get(key)
        if found is not None:
            return found
        a, b = first[2], second[2]
        radii = self._radii[first[0]] + self._radii[second[0]]
        offset = a.points[:, None, :] - b.points[None, :, :]
        distance = np.sqrt(offset[..., 0] ** 2 + offset[..., 1] ** 2)
        narrow = a.narrow[:, None] | b.narrow[None, :]
        alignment = a.directions @ b.directions.T
        close = (distance < radii + MEETING_CLEARANCE) & narrow
        rows = []
        # Moving both: out-out and back-back are head-on when the directions
        # oppose; out-back and back-out when they agree (a leg back reverses).
        for leg_a, leg_b, sign in ((0, 0, 1.0), (2, 2, 1.0), (0, 2, -1.0), (2, 0, -1.0)):
            i, j = np.nonzero(close & (sign * alignment < -MEETING_HEAD_ON))
            rows.append(np.column_stack([i, np.full(len(i), leg_a), j, np.full(len(j), leg_b)]))
        # One standing at its grasp pose, the other driving towards it, out or back.
        last_a, last_b = len(a.points) - 1, len(b.points) - 1
        towards_a = ((a.points[last_a] - b.points) * b.directions).sum(axis=1)
        near_a = (distance[last_a] < radii) & b.narrow
        towards_b = ((b.points[last_b] - a.points) * a.directions).sum(axis=1)
        near_b = (distance[:, last_b] < radii) & a.narrow
        for leg, sign in ((0, 1.0), (2, -1.0)):
            passing = np.flatnonzero(near_a & (sign * towards_a > 0))
            rows.append(np.column_stack([np.full(len(passing), last_a), np.ones(len(passing), int), passing,
                                         np.full(len(passing), leg)]))
            passing = np.flatnonzero(near_b & (sign * towards_b > 0))
            rows.append(np.column_stack([passing, np.full(len(passing), leg), np.full(len(passing), last_b),
                                         np.ones(len(passing), int)]))
        found = np.vstack(rows).astype(int) if rows else np.zeros((0, 4), int)
        self._pairs[key] = found
        return found

    def _departure_pairs(self, first: tuple[int, tuple[int, ...], DriveShape],
                         second: tuple[int, tuple[int, ...], DriveShape]) -> np.ndarray:
        """The sample pairs of two trips that the executor's waiting rule at the
        depot keeps apart in time, as rows (i, leg_i, j, leg_j) like
        :meth:`_meeting_pairs`: one trip's departure (its first sample, leg 0)
        with the other coming home (leg 2) near the first
        :data:`DEPARTURE_LOOKAHEAD` metres of its path, or driving out (leg 0)
        near its parking spot, within the two radii and
        :data:`DEPARTURE_CLEARANCE`; both ways round. Then the pose rule's
        pairs (:meth:`_pose_pairs`)."""
        key = (first[0], first[1], second[0], second[1])
        found = self._departure_rows.get(key)
        if found is not None:
            return found
        needed = self._radii[first[0]] + self._radii[second[0]] + DEPARTURE_CLEARANCE
        rows = []
        for leaving, other, swap in ((first[2], second[2], False), (second[2], first[2], True)):
            prefix = polyline_prefix(leaving.points, DEPARTURE_LOOKAHEAD)
            home = point_segment_distance(other.points[:, None, :], prefix[None, :-1], prefix[None, 1:]).min(axis=1)
            out = np.linalg.norm(other.points - leaving.points[0], axis=1)
            for near, leg in ((home < needed, 2), (out < needed, 0)):
                j = np.flatnonzero(near)
                zeros = np.zeros(len(j), int)
                block = np.column_stack([zeros, zeros, j, np.full(len(j), leg)])
                rows.append(block[:, [2, 3, 0, 1]] if swap else block)
        rows.append(self._pose_pairs(first, second))
        found = np.vstack(rows).astype(int) if rows else np.zeros((0, 4), int)
        self._departure_rows[key] = found
        return found

    def _pose_pairs(self, first: tuple[int, tuple[int, ...], DriveShape],
                    second: tuple[int, tuple[int, ...], DriveShape]) -> np.ndarray:
        """The sample pairs of two trips that the executor's pose rule keeps apart
        in time, as rows like :meth:`_meeting_pairs`: when the two grasp poses
        are closer than the two radii and :data:`POSE_CLEARANCE`, each trip's
        drive out within that distance of the other's grasp pose, and its
        standing there, against the other standing at its pose."""
        a, b = first[2], second[2]
        zone = self._radii[first[0]] + self._radii[second[0]] + POSE_CLEARANCE
        last_a, last_b = len(a.points) - 1, len(b.points) - 1
        if np.linalg.norm(a.points[last_a] - b.points[last_b]) >= zone:
            return np.zeros((0, 4), int)
        near_b = np.flatnonzero(np.linalg.norm(a.points - b.points[last_b], axis=1) < zone)
        near_a = np.flatnonzero(np.linalg.norm(b.points - a.points[last_a], axis=1) < zone)
        zeros_a, zeros_b = np.zeros(len(near_b), int), np.zeros(len(near_a), int)
        return np.vstack([np.column_stack([near_b, zeros_a, np.full(len(near_b), last_b), zeros_a + 1]),
                          np.column_stack([np.full(len(near_a), last_a), zeros_b + 1, near_a, zeros_b]),
                          [[last_a, 1, last_b, 1]]])

    def _intervals(self, shape: DriveShape, samples: np.ndarray, legs: np.ndarray,
                   stretch: float) -> tuple[np.ndarray, np.ndarray]:
        """(start, end) seconds after departure at which the trip is at the given
        samples on the given legs, its drives stretched by ``stretch``."""
        out = shape.times[samples] * stretch
        there = shape.duration * stretch
        back = there + self.pick_time + (shape.duration - shape.times[samples]) * stretch
        start = np.where(legs == 0, out, np.where(legs == 1, there, back))
        end = np.where(legs == 1, there + self.pick_time, start)
        return start, end

    def forbidden(self, first: tuple[int, tuple[int, ...], DriveShape, float],
                  second: tuple[int, tuple[int, ...], DriveShape, float], room: bool | None = None,
                  departures: bool | None = None) -> list[Interval]:
        """Open intervals of ``departure(first) - departure(second)`` (s) at which the
        two trips meet; each trip given as (robot, roadmap nodes, shape, stretch).
        ``room`` and ``departures`` choose the kinds of meeting (None: as the
        instance's switches). Cached: within a schedule the stretches take few
        values."""
        room = self.room if room is None else room and self.room
        departures = self.departures if departures is None else departures and self.departures
        key = (first[0], first[1], first[3], second[0], second[1], second[3], room, departures)
        found = self._forbidden.get(key)
        if found is not None:
            return found
        empty = np.zeros((0, 4), int)
        pairs = np.vstack([self._meeting_pairs(first[:3], second[:3]) if room else empty,
                           self._departure_pairs(first[:3], second[:3]) if departures else empty])
        found = []
        if len(pairs):
            a_start, a_end = self._intervals(first[2], pairs[:, 0], pairs[:, 1], first[3])
            b_start, b_end = self._intervals(second[2], pairs[:, 2], pairs[:, 3], second[3])
            # Together when d_a + a_start - m < d_b + b_end and d_b + b_start - m < d_a + a_end.
            low = b_start - a_end - MEETING_MARGIN
            high = b_end - a_start + MEETING_MARGIN
            order = np.argsort(low, kind="stable")
            low, high = low[order], high[order]
            reach = np.maximum.accumulate(high)
            opens = np.flatnonzero(np.concatenate([[True], low[1:] > reach[:-1]]))
            closes = np.append(opens[1:] - 1, len(low) - 1)
            found = [(float(lo), float(hi)) for lo, hi in zip(low[opens], reach[closes])]
        self._forbidden[key] = found
        return found


def earliest_clear(departure: float, forbidden: list[tuple[float, list[Interval]]]) -> float:
    """The earliest time at or after ``departure`` (s) that lies in no forbidden
    interval: each entry is (the other trip's departure, offsets it forbids)."""
    moved = True
    while moved:
        moved = False
        for other_departure, intervals in forbidden:
            offset = departure - other_departure
            for low, high in intervals:
                if low < offset < high:
                    departure = other_departure + high + 1e-6
                    offset = departure - other_departure
                    moved = True
    return departure
