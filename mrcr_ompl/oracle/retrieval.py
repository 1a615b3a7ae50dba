"""A retrieval: one robot's trip for one object, fixed in time, and its samples.

A trip starts at the robot's parking spot in the depot: drive to a grasp pose
beside the object, pick (``pick_time``), drive back along the same path, drop at
the parking spot (``drop_time``). Times are in seconds, positions in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrcr_ompl.motion.roadmap import RoadmapPath
from mrcr_ompl.oracle.exit_reservation import Window
from mrcr_ompl.timing import TimedPath


@dataclass(frozen=True)
class Retrieval:
    """One planned trip of a robot for an object (times in seconds).

    ``departure`` is when the robot leaves its parking spot, ``lift`` the end of the
    pick (when the object leaves the world), ``end`` the end of the drop.
    ``waited_for`` lists the objects the trip relies on being lifted by others;
    ``passages`` the absolute intervals (s) it books in the exit and ``stretch``
    the congestion factor on its drive times (model ``vg-exit`` only; the
    ``drive`` itself is the robot's motion alone).
    """

    robot_index: int
    object_index: int
    departure: float
    lift: float
    end: float
    path: RoadmapPath
    drive: TimedPath
    waited_for: tuple[int, ...] = ()
    passages: tuple[Window, ...] = ()
    stretch: float = 1.0

    @property
    def duration(self) -> float:
        """Seconds from departure to the end of the drop."""
        return self.end - self.departure


def trip_samples(retrieval: Retrieval, pick_time: float, drop_time: float,
                 sample_interval: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Samples (t, xy) of a whole trip: drive out, stand for the pick, drive back,
    stand for the drop; absolute times in seconds, at most ``sample_interval`` apart.

    Only for trips timed alone (``stretch`` 1): a congested ``vg-exit`` trip is a
    prediction, and its motion is what ``vg-rvo`` executes."""
    if retrieval.stretch != 1.0:
        raise ValueError(f"retrieval.stretch: {retrieval.stretch:.3f} is a congestion prediction, not a motion; "
                         "only trips timed alone have trip samples")
    drive = retrieval.drive
    back = drive.reversed()

    def dwell(start: float, duration: float, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        steps = max(1, int(np.ceil(duration / sample_interval - 1e-9)))
        times = start + np.linspace(0.0, duration, steps + 1)[1:]
        return times, np.repeat(point[None, :], len(times), axis=0)

    pieces_t = [retrieval.departure + drive.t]
    pieces_xy = [drive.xy]
    t_pick_start = retrieval.departure + drive.duration
    if pick_time > 0:
        times, points = dwell(t_pick_start, pick_time, drive.xy[-1])
        pieces_t.append(times)
        pieces_xy.append(points)
    t_back = t_pick_start + pick_time
    pieces_t.append(t_back + back.t[1:])
    pieces_xy.append(back.xy[1:])
    if drop_time > 0:
        times, points = dwell(t_back + back.duration, drop_time, back.xy[-1])
        pieces_t.append(times)
        pieces_xy.append(points)
    return np.concatenate(pieces_t), np.concatenate(pieces_xy)
