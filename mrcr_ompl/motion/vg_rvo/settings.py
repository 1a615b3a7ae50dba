"""The tuning of the VG-RVO simulation: its constants, its settings and its outcomes.

The constants below are fixed by measurement and shared by the concerns of the
package (guidance, departures, ORCA, the safety layer, stalls);
:class:`VgRvoSettings` holds what a caller may tune. A run ends with a
:class:`VgRvoStatus`; inside the loop a failed run is raised as
:class:`RunFailure`.

Units: metres, seconds, radians.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from mrcr_ompl.plan_format import MAX_SAMPLE_INTERVAL

#: Clearance (m) kept between two robot discs beyond the sum of their radii.
ROBOT_BUFFER = 1e-3
#: Clearance (m) kept between a robot disc and an object still present.
OBJECT_BUFFER = 1e-3
#: Clearance (m) kept from the walls; small because robots park close to depot walls.
WALL_BUFFER = 1e-4
#: A robot counts as arrived within this distance (m) of its goal, if slow enough
#: (at most ``max_accel * dt``) to stop in one step.
ARRIVAL_TOLERANCE = 0.01
#: Extra radius (m) of the swept disc in the visibility test against objects and robots.
VISIBILITY_MARGIN = 0.02
#: Extra radius (m) of the swept disc in the visibility test against walls.
WALL_VISIBILITY_MARGIN = 0.005
#: Decrease (m) of the remaining path length that counts as progress.
STALL_PROGRESS = 0.05
#: Stall resolutions of one robot without reaching a goal before the run is STUCK.
MAX_RESOLUTIONS = 12
#: Robots closer than r_i + r_j + this (m) take part in one stall resolution.
NEIGHBOURHOOD = 1.0
#: How far (m) a corner may be cut or overshot when the speed there is chosen.
CORNER_SWING = 0.03
#: Speed (fraction of max_speed) of a robot backing off to yield.
YIELD_SPEED_FRACTION = 0.5
#: Magnitude (fraction of max_speed) of the sideways push of a lone stalled robot.
PERTURBATION_FRACTION = 0.5
#: Distance (m) to the goal on the last leg below which ORCA's obstacle horizon is short.
FINAL_APPROACH = 0.6
#: ORCA obstacle time horizon (s) on the final approach.
FINAL_OBSTACLE_HORIZON = 0.1
#: Distances (m) from a yielding robot at which free spots are sought, and directions per ring.
SPOT_RINGS = (0.25, 0.4, 0.6, 0.8, 1.0, 1.3, 1.7, 2.2)
SPOT_DIRECTIONS = 24
#: How much of the keeper's path (m) a yielding robot must clear.
KEEPER_PATH_LOOKAHEAD = 3.0
#: Clearance (m) a free spot keeps from the keeper's path beyond the two radii.
SPOT_CLEARANCE = 0.1
#: A yielding robot backs off at most this far (m) from where it started yielding.
YIELD_DISTANCE = 1.2
#: A robot leaves its parking spot only when no moving robot is within its radius,
#: the other's and DEPARTURE_CLEARANCE (m) of the first DEPARTURE_LOOKAHEAD (m) of its path.
DEPARTURE_LOOKAHEAD = 2.0
DEPARTURE_CLEARANCE = 0.3
#: Seconds before the expected lift of an awaited object at which a lookahead robot
#: may leave (its estimate of the lift is optimistic, its travel time too).
DEPARTURE_EARLY = 0.5
#: The exit rule of departures: a robot's disc is in the exit while within
#: EXIT_PASSAGE_DEPTH (m) of the gap's line, beside the gap: there a robot
#: going the other way cannot sidestep it. Two passages in opposite directions
#: conflict when they come closer in time than EXIT_PASSAGE_MARGIN (s), which
#: covers the ramp from rest and the slowing near the walls that the estimates
#: at full speed leave out.
EXIT_PASSAGE_DEPTH = 0.1
EXIT_PASSAGE_MARGIN = 0.5
#: Spacing (m) of the points along a path at which the exit rule looks for its
#: passage.
EXIT_PASSAGE_SPACING = 0.02
#: The pose rule (departures): two grasp poses clash when they are closer than
#: the two radii plus this (m), the same clearance the cost model's meetings use.
POSE_CLEARANCE = 0.1
#: Spacing (m) of the points along the path a robot pushed off it may head for.
CARROT_SPACING = 0.1
#: Spacing (m) of the positions a robot keeps of its own drive on a leg, and how
#: many it keeps (the trail it drives back along when it sees none of its path).
TRAIL_SPACING = 0.1
TRAIL_POINTS = 400
#: Path length (m) still to drive below which a stalled robot that sees none of
#: its path is about to arrive (pressed against an object beside its goal) and
#: is not sent back along its trail.
LOST_MIN_REMAINING = 1.0
#: Simulated seconds without any pick, drop, departure or arrival before STUCK.
QUIET_SECONDS = 180.0


#: The ways departures may follow the booked schedule (:attr:`VgRvoSettings.schedule`).
SCHEDULE_RULES = ("free", "order", "early", "timetable")


@dataclass(frozen=True)
class VgRvoSettings:
    """Parameters of the VG-RVO simulation.

    Attributes
    ----------
    time_step
        Simulation step in seconds; also the plan's sample interval, so at most
        :data:`mrcr_ompl.plan_format.MAX_SAMPLE_INTERVAL` (0.05 s).
    time_horizon
        ORCA time horizon against other robots, in seconds (>= 2 s avoids most
        doorway deadlocks).
    obstacle_time_horizon
        ORCA time horizon against obstacles, in seconds.
    neighbor_distance
        ORCA neighbour search distance, in metres.
    max_neighbors
        How many neighbours ORCA considers per robot.
    radius_margin
        Metres added to each robot's radius inside ORCA (RVO2 lets discs overlap
        by a few millimetres). Shrunk per step where walls or parked robots are
        closer than that, so that ORCA never starts inside an obstacle.
    stall_seconds
        A robot that does not shorten its remaining path for this many seconds
        is stalled; also how long a yielding robot backs off.
    max_seconds
        Simulated-time limit in seconds; a run that has not finished by then
        ends as ``TIMEOUT``.
    retry_obstacle_horizons
        Obstacle time horizons (s) to run again with, in turn, when a run ends
        STUCK or TIMEOUT. A jam the stall rule cannot break usually comes from
        ORCA's obstacle constraints at one horizon, and dissolves at another
        (measured: all 4 stuck runs of the benchmark and the exp2 suite).
    schedule
        How departures follow the task plan's booked schedule
        (:mod:`~mrcr_ompl.motion.vg_rvo.departures`): ``"free"``, a robot leaves as
        soon as its object is accessible and the waiting rule lets it;
        ``"order"``, also only once every trip booked to leave before its own
        has left, so robots leave, and reach the exit, in the order the search
        scheduled; ``"timetable"``, instead no earlier than its booked
        departure, so execution keeps the times the search booked;
        ``"early"`` (the default), at its booked departure or before it once
        every trip booked before its own has left. The early rule executes the
        search's plans faster than the timetable: the booked times carry the
        model's caution (its exit zone and meeting margins), which the waiting
        and exit rules, judging where robots really are, need not. Unlike the
        order rule, a trip that runs late does not hold every later trip until
        it leaves (measured in docs/benchmarks.md).
    exit_rule
        Whether a parked robot also waits while it would meet, in the exit, a
        robot coming back through it (the exit rule of
        :mod:`~mrcr_ompl.motion.vg_rvo.departures`): a trip that ran late then
        holds the next departure back at its parking spot instead of meeting it
        head-on in the gap.
    pose_rule
        Whether a parked robot also waits while it would reach its grasp pose
        before a robot whose grasp pose is too close to it for both to stand
        there at once has picked and driven clear (the pose rule of
        :mod:`~mrcr_ompl.motion.vg_rvo.departures`).
    """

    time_step: float = 0.05
    time_horizon: float = 2.0
    obstacle_time_horizon: float = 1.0
    neighbor_distance: float = 3.0
    max_neighbors: int = 8
    radius_margin: float = 0.03
    stall_seconds: float = 4.0
    max_seconds: float = 3600.0
    retry_obstacle_horizons: tuple[float, ...] = (2.0, 0.5)
    schedule: str = "early"
    exit_rule: bool = True
    pose_rule: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.time_step <= MAX_SAMPLE_INTERVAL + 1e-12:
            raise ValueError(f"time_step: {self.time_step} s must be in (0, {MAX_SAMPLE_INTERVAL}] "
                             "(it is the plan's sample interval)")
        for name in ("time_horizon", "obstacle_time_horizon", "neighbor_distance", "stall_seconds", "max_seconds"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be a positive finite number, got {value!r}")
        for horizon in self.retry_obstacle_horizons:
            if not (math.isfinite(horizon) and horizon > 0.0):
                raise ValueError(f"retry_obstacle_horizons: must hold positive finite numbers, got {horizon!r}")
        if self.max_neighbors < 1:
            raise ValueError(f"max_neighbors: must be at least 1, got {self.max_neighbors}")
        if self.schedule not in SCHEDULE_RULES:
            raise ValueError(f"schedule: must be one of {', '.join(SCHEDULE_RULES)}, got {self.schedule!r}")
        if not (math.isfinite(self.radius_margin) and self.radius_margin >= 0.0):
            raise ValueError(f"radius_margin: must be >= 0, got {self.radius_margin!r}")


class VgRvoStatus(enum.Enum):
    """Outcome of a VG-RVO simulation."""

    SOLVED = "solved"
    STUCK = "stuck"
    TIMEOUT = "timeout"


class RunFailure(Exception):
    """Ends a run from anywhere inside the loop: the run's ``status`` (STUCK or
    TIMEOUT) and a ``message`` naming the robots involved."""

    def __init__(self, status: VgRvoStatus, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
