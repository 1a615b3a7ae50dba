"""A cheap interaction model for task search: the exit as a resource robots book.

Simulating every candidate trip with the other robots is far too slow inside a
subset DP, yet the exit is where robots meet: every trip passes it twice, and a
1 m gap lets one robot through at a time. This model gives each trip two
*passages* -- the intervals during which the robot's disc is in the exit zone
(:data:`ZONE_DEPTH`) on the way in and on the way out, or one through its pick
when it picks inside the zone -- and lets a trip leave only when no passage
overlaps more passages already booked by other robots than the exit can take
side by side (its capacity). The search then believes in delays that do
happen, instead of assuming robots pass through each other.

That is the ``"reservation"`` rule. The vg-rvo executor, which lets a robot
leave ahead of its booked time, holds less: a robot waits at its parking spot
only while its passage in would come within :data:`HEAD_ON_MARGIN` of the
passages home of as many robots as the gap holds, and robots going the same
way follow each other through the gap. The ``"head-on"`` rule books just
that (:meth:`ExitReservation.earliest_head_on`), with the executor's shallow
zone (:data:`HEAD_ON_DEPTH`); a trip then books only its passage home, which
the passages in of the trips after it keep clear of.

Robots also slow each other down away from the exit: in the depot lane in front
of the parking spots and in the room, ORCA makes them swerve, yield and wait
(measured with ``vg-rvo``: with five robots, drives took 50-76 % longer than
alone). The second part of the model is a *congestion stretch*: a trip's drives
take ``1 + c m (1 + g (m - 1))`` times their time alone (:func:`stretch_of`),
where ``m`` is how many other robots are on a trip during it: those already on
one, by the share of its window they overlap, plus one per object nobody has
taken yet (a list schedule sends robots for those while this trip runs), at most
k - 1. The constants are empirical and belong with the executor the model
predicts: ``tools/calibrate_congestion.py`` measures them on generated scenes
disjoint from those of the benchmarks. For the vg-rvo executor following the
booked timetable (robots leave at their booked departures, so the exit bookings
keep them apart there) the slow-down left is small at k = 2 (c = 0.06) and grows
faster than linearly with more robots (g = 0.3); the executor left free to leave
early needed c = 0.15. The executor now lets a robot leave ahead of its
booked time once every trip booked before its own has left
(``VgRvoSettings(schedule="early")``). Under the strict order rule c = 0.06 with
the 0.5 m zone was still the least biased of c = 0, 0.03 and 0.06 and zones of
0.1 and 0.5 m. With the depot rule booked (``CostOracle(waiting_rules=True)``)
the model predicts 3-6 % high (docs/benchmarks.md); a refit with it (c = 0
and 0.03, g = 0 and 0.3) found none with a smaller error or spread, and the
executed sums moved by under 1 %. With the head-on rule and a meeting
penalty (the defaults now), c = 0.03, 0.045 and 0.06 on 48 scenes (seeds
4400-4411) had median errors of -2.3, +0.7 and +4.3 % and executed sums of
5087, 5076 and 5016 s, so c = 0.06 stays.

It is a model, not a motion planner: the executor checks the real motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrcr_ompl.geometry import ExitGap, exit_capacity
from mrcr_ompl.scene import Scene
from mrcr_ompl.timing import TimedPath

#: Beyond its radius, how close to the exit wall a robot counts as in the exit
#: (m): the gap and the approach on either side, where a robot going the other
#: way cannot sidestep it and ORCA (2 s horizon) makes one of the two stop or
#: back off; a robot that picks there blocks the exit through its pick
#: (:meth:`ExitReservation.trip_windows`). Measured with
#: tools/calibrate_congestion.py (``--zone-depth``) against 0.1 m (the disc in
#: the gap only) on generated scenes disjoint from those the benchmarks judge
#: on: on 96 scenes (k = 2..5, n = 12, 15, 25, seeds 3000-3011) the executed
#: makespans summed 1.4 % more and the median error at k = 5 went from -10.4 %
#: to -3.8 %; on 48 more (n = 15, seeds 3011-3016) they summed 1.1 % less and
#: the median error at k = 3..5 went from +13..+16 % to +7..+9 %.
ZONE_DEPTH = 0.5

#: Relative slow-down of a trip's drives per other robot on a trip at the same time,
#: and how much each further robot adds to the slow-down of each one before it
#: (robots in one room get in each other's way more than in proportion to their
#: number). Fitted with tools/calibrate_congestion.py for the vg-rvo executor
#: following the booked timetable, on 32 scenes (k = 2..5, n = 12..25, seeds from
#: 1000) disjoint from those the benchmarks judge on; see the module docstring.
CONGESTION_PER_ROBOT = 0.06
CONGESTION_GROWTH = 0.3

#: The rules by which a trip's departure is kept clear of the exit passages of
#: the others (:class:`ExitReservation`): ``"reservation"`` books every passage
#: against every other within the zone's capacity; ``"head-on"`` books the
#: vg-rvo executor's own exit rule, an inbound passage clear of the passages
#: home (:meth:`ExitReservation.earliest_head_on`).
EXIT_RULES = ("reservation", "head-on")

#: The executor's exit rule as the ``"head-on"`` rule books it: a disc is in the
#: exit within HEAD_ON_DEPTH (m) beyond its radius of the gap's line, and a
#: passage in meets a passage home closer than HEAD_ON_MARGIN (s). The same
#: values as the vg-rvo executor's (:mod:`mrcr_ompl.motion.vg_rvo.settings`).
HEAD_ON_DEPTH = 0.1
HEAD_ON_MARGIN = 0.5

Window = tuple[float, float]


def stretch_of(concurrent: float, per_robot: float = CONGESTION_PER_ROBOT,
               growth: float = CONGESTION_GROWTH, free: float = 0.0, scale: float = 1.0) -> float:
    """The drive-time factor with ``concurrent`` other robots on a trip at the same
    time: ``1 + scale * per_robot * m * (1 + growth * (m - 1))`` for ``m >= 1``,
    growing with ``m``, and ``1 + scale * per_robot * m`` below one, where ``m``
    is ``concurrent`` less the ``free`` robots that cost nothing (at least 0).
    The search's model counts every other robot (``free`` 0, ``scale`` 1); the
    prediction's (:mod:`mrcr_ompl.oracle.prediction`) lets the first go free and
    scales the slow-down by the room's area."""
    crowd = max(0.0, concurrent - free)
    extra = growth * max(0.0, crowd - 1.0)
    return 1.0 + scale * per_robot * crowd * (1.0 + extra)


def congestion_stretch(window: Window, busy: tuple[Window, ...], pending: int, others: int,
                       per_robot: float = CONGESTION_PER_ROBOT, growth: float = CONGESTION_GROWTH,
                       free: float = 0.0, scale: float = 1.0) -> float:
    """Factor (>= 1) on a trip's drive times: :func:`stretch_of` of ``m``.

    ``m`` estimates how many of the ``others`` robots are on a trip during the
    nominal trip ``window`` (absolute (start, end), s): the other robots' trips
    already decided (``busy``, absolute intervals), each weighted by the share of
    the window it overlaps, plus the ``pending`` objects nobody has taken yet,
    whose trips a list schedule starts during this one; at most ``others``.
    """
    start, end = window
    if end <= start or others <= 0:
        return 1.0
    overlap = sum(max(0.0, min(end, other_end) - max(start, other_start)) for other_start, other_end in busy)
    concurrent = min(float(others), overlap / (end - start) + pending)
    return stretch_of(concurrent, per_robot, growth, free, scale)


@dataclass(frozen=True)
class ExitReservation:
    """The exit of a scene as a resource with ``capacity`` robots at a time; a
    robot is in it while its disc is within ``zone_depth`` (m) of the exit gap
    (``gap``, :class:`~mrcr_ompl.geometry.ExitGap`)."""

    gap: ExitGap
    capacity: int
    zone_depth: float = ZONE_DEPTH

    @classmethod
    def from_scene(cls, scene: Scene, zone_depth: float = ZONE_DEPTH) -> ExitReservation:
        return cls(ExitGap.from_scene(scene), exit_capacity(scene), float(zone_depth))

    def contains(self, points: np.ndarray, radius: float) -> np.ndarray:
        """Whether a disc of ``radius`` (m) centred at each of ``points`` (n, 2) is
        in the exit zone: within ``zone_depth`` of the gap's line, beside it."""
        return self.gap.contains(points, radius, self.zone_depth)

    def passage(self, drive: TimedPath, radius: float) -> Window | None:
        """When the drive (from the depot into the room) is in the exit zone:
        (first, last) seconds after its start, or None if it never is."""
        inside = np.flatnonzero(self.contains(drive.xy, radius))
        if inside.size == 0:
            return None
        return float(drive.t[inside[0]]), float(drive.t[inside[-1]])

    @staticmethod
    def trip_windows(window: Window | None, drive_duration: float, pick_time: float,
                     stretch: float = 1.0) -> list[Window]:
        """A trip's exit passages relative to its departure (s), from the
        :meth:`passage` ``window`` of its drive out (``drive_duration`` s, depot
        to grasp pose): in on the drive out and the mirror image on the drive
        back, after the pick (``pick_time``, s), with the drive times multiplied
        by ``stretch``. A grasp pose inside the exit zone (the window lasts to
        the end of the drive) makes one passage of the two: the robot stands in
        the exit while it picks, and a robot passing there meets it head-on."""
        if window is None:
            return []
        inbound, home = ExitReservation.inbound_and_home(window, drive_duration, pick_time, stretch)
        if window[1] >= drive_duration - 1e-9:
            return [(inbound[0], home[1])]
        return [inbound, home]

    @staticmethod
    def inbound_and_home(window: Window, drive_duration: float, pick_time: float,
                         stretch: float = 1.0) -> tuple[Window, Window]:
        """A trip's passage in and its passage home relative to its departure (s),
        from the :meth:`passage` ``window`` of its drive out (``drive_duration``
        s), the pick (``pick_time``, s) and the drives' ``stretch``. Unlike
        :meth:`trip_windows` a grasp pose in the zone still gives two passages:
        the head-on rule asks only when the robot drives in and when it drives
        home."""
        duration = drive_duration * stretch
        first, last = window[0] * stretch, window[1] * stretch
        back = duration + pick_time
        return (first, last), (back + duration - last, back + duration - first)

    def earliest_head_on(self, departure: float, inbound: Window, homebound: tuple[Window, ...],
                         margin: float = HEAD_ON_MARGIN) -> float:
        """The earliest departure at or after ``departure`` (s) at which the passage
        in (``inbound``, relative to departure) comes within ``margin`` (s) of
        fewer than ``capacity`` of the ``homebound`` passages (absolute, s) of
        the other robots: the executor's exit rule, under which a robot waits at
        its parking spot rather than meet robots coming home head-on in the gap,
        and robots going the same way follow each other through it."""
        if not homebound:
            return departure
        candidates = {0.0}
        for _start, end in homebound:
            shift = end + margin - (departure + inbound[0])
            if shift > 0:
                candidates.add(shift + 1e-6)
        for shift in sorted(candidates):
            enter, leave = departure + shift + inbound[0], departure + shift + inbound[1]
            meeting = sum(enter < end + margin and start < leave + margin for start, end in homebound)
            if meeting < self.capacity:
                return departure + shift
        raise AssertionError("a departure after every passage home always fits")

    def earliest_departure(self, departure: float, windows: list[Window], booked: tuple[Window, ...]) -> float:
        """The earliest departure at or after ``departure`` (s) at which every one of
        ``windows`` (relative to departure) overlaps fewer than ``capacity`` booked
        passages at any instant."""
        if not booked or not windows:
            return departure
        candidates = {0.0}
        for _start, end in booked:
            for window_start, _ in windows:
                shift = end - (departure + window_start)
                if shift > 0:
                    candidates.add(shift + 1e-6)
        for shift in sorted(candidates):
            if all(self._fits(departure + shift + start, departure + shift + end, booked) for start, end in windows):
                return departure + shift
        raise AssertionError("a departure after every booked passage always fits")

    def _fits(self, start: float, end: float, booked: tuple[Window, ...]) -> bool:
        overlapping = [(s, e) for s, e in booked if s < end and e > start]
        if len(overlapping) < self.capacity:
            return True
        # Most passages in use at once inside [start, end]: check at every start.
        instants = [start] + [s for s, _ in overlapping if s > start]
        return all(sum(s <= instant < e for s, e in overlapping) < self.capacity for instant in instants)
