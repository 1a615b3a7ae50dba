"""Where executed time goes that the cost model did not predict, trip by trip.

The cost model predicts a timetable (the plan's object orders timed with the
prediction's terms, :mod:`mrcr_ompl.task.prediction`): each trip leaves at its
predicted departure, drives its path as the robot alone would (stretched by
the model's congestion factor), picks, drives back and drops. The concurrent executor does
something else wherever robots meet. This module compares the two for every
trip of a vg-rvo execution and splits the difference by cause:

- **departure**: how much longer the robot stood at its parking spot before the
  trip than the model said, counted from the end of its previous drop (or from
  t = 0): waiting for the waiting rule, for a lookahead lift, for an object to
  become accessible; negative where the model booked a later departure (for the
  exit) than the executor took;
- **exit**, **depot lane**, **room**: time spent driving in the exit zone (the
  robot's disc within 0.1 m of the exit gap), in the depot and in the room,
  beyond what the robot alone spends there on the same path (slowed by ORCA,
  queued at the exit, weaving in the lane);
- **yielding**: time spent yielding to another robot, driving back from a free
  spot or pushed aside by the stall rule;
- **lift wait**: time spent holding on the path for an object another robot is
  about to lift (lookahead);
- **model allowance**: what the model added to the trip beyond the robot
  alone: the congestion stretch of its drives and the cost of the room
  meetings it books, to set against the drive excess above.

Times are in seconds. The regions of the robot alone are measured on the same
timed drive the cost oracle predicts with, so the drive causes add up to the
executed drive time minus the drive time alone, and for every robot the sum over
its trips of departure + exit + depot lane + room + yielding + lift wait - model
allowance is how much later than predicted its last drop ends.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from mrcr_ompl.motion.vg_rvo.simulation import MODE_HOLDING, MODE_YIELDING, VgRvoSimulation
from mrcr_ompl.oracle import Retrieval
from mrcr_ompl.oracle.exit_reservation import ExitReservation
from mrcr_ompl.scene import Scene

#: Region codes of a position.
_ROOM, _EXIT, _DEPOT = 0, 1, 2

#: Beyond its radius, how close to the exit wall a robot's position counts as in
#: the exit region of the breakdown (m). Fixed here, apart from the booking zone
#: of the model (:data:`~mrcr_ompl.oracle.exit_reservation.ZONE_DEPTH`), so that
#: breakdowns stay comparable when the model changes.
EXIT_REGION_DEPTH = 0.1


@dataclass(frozen=True)
class TripTimes:
    """One trip's executed time beyond its prediction, by cause (seconds; see the
    module docstring). ``executed`` and ``predicted`` are the trip's durations
    from departure to the end of the drop."""

    robot: str
    object: str
    executed: float
    predicted: float
    departure: float
    exit: float
    depot_lane: float
    room: float
    yielding: float
    lift_wait: float
    model_allowance: float


#: The causes, in the order tables show them.
CAUSES = ("departure", "exit", "depot_lane", "room", "yielding", "lift_wait", "model_allowance")


def _regions(scene: Scene, exit_zone: ExitReservation, points: np.ndarray, radius: float) -> np.ndarray:
    """Region code of every point (n, 2): exit zone, depot, or room."""
    in_exit = exit_zone.contains(points, radius)
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    in_depot = ((points[:, 0] >= xmin) & (points[:, 0] <= xmax) & (points[:, 1] >= ymin) & (points[:, 1] <= ymax))
    return np.where(in_exit, _EXIT, np.where(in_depot, _DEPOT, _ROOM))


def _alone_by_region(scene: Scene, exit_zone: ExitReservation, trip: Retrieval, radius: float) -> np.ndarray:
    """Seconds the robot alone spends in each region on one way of the trip's drive."""
    drive = trip.drive
    seconds = np.zeros(3)
    if len(drive.t) < 2:
        return seconds
    regions = _regions(scene, exit_zone, drive.xy[:-1], radius)
    np.add.at(seconds, regions, np.diff(drive.t))
    return seconds


def attribute_trips(scene: Scene, trips: Sequence[Retrieval], simulation: VgRvoSimulation, pick_time: float,
                    drop_time: float) -> list[TripTimes]:
    """Every executed trip's time beyond its prediction, by cause.

    Parameters
    ----------
    scene
        The instance.
    trips
        The task plan's trips, as the cost model predicted them
        (:func:`~mrcr_ompl.task.prediction.predicted_trips`).
    simulation
        A solved simulation of those trips.
    pick_time, drop_time
        Seconds of one pick and one drop.
    """
    exit_zone = ExitReservation.from_scene(scene, EXIT_REGION_DEPTH)
    dt = simulation.dt
    positions = np.stack(simulation.history)
    modes = np.stack(simulation.modes) if simulation.modes else np.zeros((0, len(scene.robots)), np.int8)
    departed = {(robot, scene_object): time for robot, scene_object, time in simulation.departures_at}
    events = {(event.robot, event.kind, event.object): event for event in simulation.events}
    # When each robot was free before its next trip, executed and predicted.
    executed_ready = [0.0] * len(scene.robots)
    predicted_ready = [0.0] * len(scene.robots)
    result = []
    for trip in trips:
        robot = scene.robots[trip.robot_index]
        name = scene.objects[trip.object_index].name
        departure = departed[(trip.robot_index, trip.object_index)]
        pick, drop = events[(robot.name, "pick", name)], events[(robot.name, "drop", name)]
        spent = np.zeros(5)   # room, exit, depot, yielding, lift wait
        for start, end in ((departure, pick.start), (pick.end, drop.start)):
            first, last = int(round(start / dt)), int(round(end / dt))
            steps = np.arange(first, min(last, len(modes)))
            if not steps.size:
                continue
            mode = modes[steps, trip.robot_index]
            region = _regions(scene, exit_zone, positions[steps, trip.robot_index], robot.radius)
            category = np.where(mode == MODE_YIELDING, 3, np.where(mode == MODE_HOLDING, 4, region))
            np.add.at(spent, category, dt)
        alone = 2 * _alone_by_region(scene, exit_zone, trip, robot.radius)
        drive_alone = trip.drive.duration
        predicted = trip.end - trip.departure
        waited = (departure - executed_ready[trip.robot_index]) - (trip.departure - predicted_ready[trip.robot_index])
        executed_ready[trip.robot_index], predicted_ready[trip.robot_index] = drop.end, trip.end
        result.append(TripTimes(
            robot.name, name, executed=drop.end - departure, predicted=predicted,
            departure=waited, exit=spent[_EXIT] - alone[_EXIT],
            depot_lane=spent[_DEPOT] - alone[_DEPOT], room=spent[_ROOM] - alone[_ROOM], yielding=spent[3],
            lift_wait=spent[4], model_allowance=predicted - 2 * drive_alone - pick_time - drop_time))
    return result


def summarize_trips(times: Sequence[TripTimes]) -> dict[str, float]:
    """Mean seconds per trip of every cause, and the trip count, for a plan's ``stats``."""
    summary: dict[str, float] = {"trips": len(times)}
    for cause in CAUSES:
        summary[cause] = round(float(np.mean([asdict(trip)[cause] for trip in times])) if times else 0.0, 6)
    return summary
