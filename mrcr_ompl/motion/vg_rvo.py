"""VG-RVO: robots drive concurrently on visibility-graph guidance, ORCA keeps them apart.

Every robot works through its own objects in the order of the task plan. It
follows the visibility-graph polyline of the cost oracle, aiming each step at the
furthest waypoint of the polyline it can still see (an exact swept-disc test
against the obstacles present), with a preferred speed that lets it stop at the
end of its path. Near other robots the preferred velocities go through ORCA
(Optimal Reciprocal Collision Avoidance; van den Berg, Guy, Lin, Manocha,
"Reciprocal n-Body Collision Avoidance", ISRR 2011) as bound by pyrvo (RVO2);
walls, objects still in the world and standing robots are ORCA obstacles, and the
simulator is rebuilt whenever that set changes (RVO2 cannot remove obstacles).

ORCA knows no acceleration limit and its constraints are soft against
obstacles, so its output is only a proposal:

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
   then a *stall*, which is detected and resolved, never a collision.
3. **Waiting at the depot.** A robot leaves its parking spot only when no robot
   carrying an object home is near the first metres of its path and no robot that
   has just left is still beside it, so robots go out one after another instead
   of all at once into the exit.
4. **Stalls.** A robot that has not shortened its remaining path by
   :data:`STALL_PROGRESS` for ``stall_seconds`` is stalled. The moving robots near
   it are ranked (a robot that others wait for with lookahead, then a robot
   carrying an object, then the lower index); the first keeps going, the others
   yield: each drives to the nearest free spot off the keeper's next metres of
   path (or, with none, backs off along its own path), waits there and then
   rejoins its path (driving back to where it left it if it sees none of it). When the same stall comes back the roles
   rotate. A robot stalled with nobody to yield gets a random sideways push from
   the seeded generator. Repeated resolutions without progress end the run as
   ``STUCK`` naming the robots; so does a long time without any pick, drop,
   departure or arrival; the simulated time is bounded by ``max_seconds``
   (``TIMEOUT``).
5. **Another run.** A run that ends STUCK or TIMEOUT is simulated again from the
   start with the next obstacle time horizon of
   ``VgRvoSettings.retry_obstacle_horizons``; only when every run fails does the
   executor report failure. The plan's ``stats.runs`` says how many it took.

A robot that ORCA has pushed off its leg so far that it no longer sees the next
waypoint heads for the furthest visible point of its path *ahead* (sampled every
``CARROT_SPACING``), never back to a waypoint behind it: turning back made a
robot whose leg ends just past a corner oscillate for a minute in crowds.

Where no other robot is near, a robot follows its preferred velocity directly
(ORCA would only make it creep along walls it already clears).

Picks and drops are events during which the robot stands still; an object leaves
the world at the end of its pick. The executor of :mod:`mrcr_ompl.execution.concurrent`
turns a solved simulation into a plan.

**Query mode** (:class:`TransitSimulation`, :func:`simulate_transit`): the same
machinery answers a multi-robot motion query of :mod:`mrcr_ompl.coupled`. Each
query robot drives one leg (phase ``TRANSIT``) from its start to its goal along a
given visibility-graph polyline; one that starts at its parking spot leaves
under the waiting rule of point 3, the others at once. The robots not in the
query stand at their parking spots; no object is picked. A robot has
arrived within :data:`ARRIVAL_TOLERANCE` of its goal and at rest, and the run is
solved when every query robot has arrived. A wall-clock deadline ends a run as
``TIMEOUT`` too.

Units: metres, seconds, radians (SPEC section 2).
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np
import pyrvo

from mrcr_ompl.geometry import (ObjectArrays, point_segment_distance, segment_rectangle_distances,
                                segment_segment_distance, wall_segments)
from mrcr_ompl.geometry import LOOKAHEAD_CLEARANCE
from mrcr_ompl.motion.roadmap import RoadmapPath
from mrcr_ompl.plan_format import MAX_SAMPLE_INTERVAL, Event, RobotTrajectory
from mrcr_ompl.scene import Scene

logger = logging.getLogger(__name__)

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
#: Spacing (m) of the points along the path a robot pushed off it may head for.
CARROT_SPACING = 0.1
#: Simulated seconds without any pick, drop, departure or arrival before STUCK.
QUIET_SECONDS = 180.0
_TIME_EPS = 1e-9


@dataclass(frozen=True)
class VgRvoSettings:
    """Parameters of the VG-RVO simulation.

    Attributes
    ----------
    time_step
        Simulation step in seconds; also the plan's sample interval, so at most
        0.05 s (SPEC section 4).
    time_horizon
        ORCA time horizon against other robots, in seconds (>= 2 s avoids most
        doorway deadlocks, DESIGN.md section 3).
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
        if not (math.isfinite(self.radius_margin) and self.radius_margin >= 0.0):
            raise ValueError(f"radius_margin: must be >= 0, got {self.radius_margin!r}")


class VgRvoStatus(enum.Enum):
    """Outcome of a VG-RVO simulation."""

    SOLVED = "solved"
    STUCK = "stuck"
    TIMEOUT = "timeout"


def _braking_points(position: np.ndarray, velocity: np.ndarray, max_accel: float, dt: float) -> np.ndarray:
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


def _relative_min_distance(first: np.ndarray, second: np.ndarray) -> float:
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


def _stopping_speed(distance: float, max_accel: float, dt: float) -> float:
    """Largest speed (m/s) for the next step from which a robot still stops within
    ``distance`` (m), braking by ``max_accel * dt`` per step; never more than
    distance / dt, so the last step lands on the goal."""
    if distance <= 0.0:
        return 0.0
    discrete = max_accel * (-dt / 2 + math.sqrt(dt * dt / 4 + 2 * distance / max_accel))
    return min(discrete, distance / dt)


def _polyline_prefix(points: np.ndarray, length: float) -> np.ndarray:
    """The first ``length`` metres of a polyline (k, 2), at least two points."""
    pieces, travelled = [points[0]], 0.0
    for point in points[1:]:
        step = float(np.linalg.norm(point - pieces[-1]))
        if travelled + step > length and step > 0.0:
            pieces.append(pieces[-1] + (point - pieces[-1]) * (length - travelled) / step)
            break
        pieces.append(point)
        travelled += step
    if len(pieces) == 1:
        pieces.append(pieces[0])
    return np.array(pieces)


def _ccw(polygon: np.ndarray) -> np.ndarray:
    """The polygon's vertices (k, 2) in counter-clockwise order."""
    x, y = polygon[:, 0], polygon[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return polygon if area > 0 else polygon[::-1].copy()


def _thin_rectangle(start: np.ndarray, end: np.ndarray, half_thickness: float) -> np.ndarray:
    """A wall segment as a thin counter-clockwise rectangle for RVO2."""
    direction = (end - start) / np.linalg.norm(end - start)
    normal = np.array([-direction[1], direction[0]]) * half_thickness
    return _ccw(np.array([start - normal, end - normal, end + normal, start + normal]))


def _disc_polygon(centre: np.ndarray, radius: float, sides: int = 16) -> np.ndarray:
    """A counter-clockwise polygon circumscribing a disc (for standing robots in RVO2)."""
    angles = 2 * math.pi * np.arange(sides) / sides
    outer = radius / math.cos(math.pi / sides)
    return centre[None, :] + outer * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def free_space_walls(scene: Scene) -> np.ndarray:
    """Every wall bounding the free space as an (m, 2, 2) array (metres): the room
    walls without the exit gap, the depot's outer walls, and the depot's inner side
    beside the gap (which reaches past the room when the depot is wider)."""
    segments = [np.array(segment, float) for segment in wall_segments(scene)]
    (gx0, gy0), (gx1, gy1) = scene.exit_segment()
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    side = scene.exit.side
    if side in ("south", "north"):
        wall_y = 0.0 if side == "south" else scene.workspace.height
        pieces = [((xmin, wall_y), (min(gx0, gx1), wall_y)), ((max(gx0, gx1), wall_y), (xmax, wall_y))]
    else:
        wall_x = 0.0 if side == "west" else scene.workspace.width
        pieces = [((wall_x, ymin), (wall_x, min(gy0, gy1))), ((wall_x, max(gy0, gy1)), (wall_x, ymax))]
    for start, end in pieces:
        if math.dist(start, end) > 1e-12:
            segments.append(np.array([start, end], float))
    return np.stack(segments)


# -- the simulation ------------------------------------------------------------------


class _Phase(enum.Enum):
    PARKED = "parked"          # at the parking spot, free (waiting for the next object to be accessible)
    OUTBOUND = "outbound"      # driving to the grasp pose
    PICKING = "picking"
    RETURNING = "returning"    # carrying the object back to the parking spot
    DROPPING = "dropping"
    TRANSIT = "transit"        # driving the one leg of a motion query (TransitSimulation)
    DONE = "done"


_MOVING = (_Phase.OUTBOUND, _Phase.RETURNING, _Phase.TRANSIT)


@dataclass
class _Robot:
    """Mutable per-robot state of the simulation (metres, seconds)."""

    index: int
    name: str
    radius: float
    max_speed: float
    max_accel: float
    reach: float
    position: np.ndarray
    velocity: np.ndarray
    queue: list[tuple[int, bool]]
    phase: _Phase = _Phase.PARKED
    target: int | None = None
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    cumulative: np.ndarray = field(default_factory=lambda: np.zeros(0))
    aim: int = 0
    hold: int = -1                       # last waypoint reachable before an awaited object; -1: none
    awaited: int = 0                     # objects (bit mask) to keep LOOKAHEAD_CLEARANCE from until lifted
    event_end: float = 0.0
    best_remaining: float = math.inf
    progress_time: float = 0.0
    yield_until: float = -math.inf
    retreat: int = 0                     # waypoint a yielding robot backs off to along its path
    yield_spot: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))   # or the spot it moves to
    yield_from: np.ndarray = field(default_factory=lambda: np.zeros(2))
    detour: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))   # point to rejoin the path at
    perturb_until: float = -math.inf
    perturbation: np.ndarray = field(default_factory=lambda: np.zeros(2))
    kept_at: float = -math.inf           # when this robot was last made the keeper of a stall
    resolutions: int = 0                 # stall resolutions since the last goal reached
    assigned: list[int] = field(default_factory=list)
    last_choice: int = 0
    leg: np.ndarray | None = None        # query mode: the leg's waypoints until the robot leaves
    arrived_at: float = math.inf         # query mode: when it reached its goal (s)

    @property
    def moving(self) -> bool:
        return self.phase in _MOVING

    @property
    def goal(self) -> np.ndarray:
        return self.waypoints[-1]

    def remaining(self) -> float:
        """Length (m) still to drive: to the aimed waypoint, then along the path."""
        aim = self.aim
        return float(np.linalg.norm(self.waypoints[aim] - self.position) + self.cumulative[-1]
                     - self.cumulative[aim])


class _Failure(Exception):
    def __init__(self, status: VgRvoStatus, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class PathSource(Protocol):
    """Where the simulation gets a robot's visibility-graph path to its next
    object (:class:`mrcr_ompl.oracle.CostOracle` is one)."""

    def path(self, robot_index: int, object_index: int, present_objects: int) -> RoadmapPath | None:
        """Shortest path from the robot's parking spot to a free grasp pose of the
        object with ``present_objects`` (bit mask over object indices) in the
        world; None if there is none."""
        ...


class VgRvoSimulation:
    """One concurrent execution of a task plan (see the module docstring).

    Parameters
    ----------
    scene
        The instance.
    paths
        Supplies the visibility-graph paths.
    queues
        For every robot of the scene, its objects in task-plan order as (object
        index, whether its trip relies on lookahead); a robot with none is done at
        once. Copied: the simulation pops its own.
    pick_time, drop_time
        Duration of one pick and one drop, in seconds.
    lookahead
        Whether a robot may leave for an object that becomes accessible once the
        objects other robots are on their way to lift are gone.
    settings
        Simulation parameters.
    rng
        The only source of randomness (sideways pushes of lone stalled robots).
    """

    def __init__(self, scene: Scene, paths: PathSource, queues: Sequence[Sequence[tuple[int, bool]]], *,
                 pick_time: float, drop_time: float, lookahead: bool, settings: VgRvoSettings,
                 rng: np.random.Generator) -> None:
        if len(queues) != len(scene.robots):
            raise ValueError(f"queues: one per robot of the scene ({len(scene.robots)}), got {len(queues)}")
        self.paths = paths
        self.scene = scene
        self.pick_time = pick_time
        self.drop_time = drop_time
        self.n_objects = len(scene.objects)
        self.lookahead = lookahead
        self.settings = settings
        self.rng = rng
        self.dt = settings.time_step
        self.objects = ObjectArrays.from_scene(self.scene)
        self.object_reach = np.sqrt(np.sum(self.objects.half_extents ** 2, axis=1))
        self.walls = free_space_walls(self.scene)
        self.present = (1 << self.n_objects) - 1
        self.present_array = np.ones(self.n_objects, bool)
        self.lift_times: dict[int, float] = {}
        self.robots: list[_Robot] = []
        for index, robot in enumerate(self.scene.robots):
            self.robots.append(_Robot(index, robot.name, robot.radius, robot.max_speed, robot.max_accel,
                                      robot.reach, np.array(robot.start[:2], float), np.zeros(2),
                                      list(queues[index])))
            if not queues[index]:
                # A robot the task plan gives nothing (e.g. the others under `single`) is done at once.
                self.robots[-1].phase = _Phase.DONE
        self.homes = np.array([robot.start[:2] for robot in self.scene.robots], float)
        self.events: list[Event] = []
        self.history: list[np.ndarray] = [np.array([robot.position.copy() for robot in self.robots])]
        self.steps = 0
        self.stalls_resolved = 0
        # Diagnostics: robot steps that took the limited proposal, the halfway one, the brake.
        self.choices = [0, 0, 0]
        self.last_activity = 0.0
        self._simulator: pyrvo.RVOSimulator | None = None
        self._agent_of: dict[int, int] = {}
        self._simulator_key: tuple[int, tuple[int, ...]] | None = None
        self._world_version = 0
        self._blocked_at: dict[int, tuple[int, int]] = {}   # robot -> world version when its departure last failed
        #: Wall-clock time (``time.perf_counter``) after which a run ends as TIMEOUT; None: no limit.
        self.deadline: float | None = None

    # -- the loop ---------------------------------------------------------------

    def run(self) -> tuple[VgRvoStatus, str]:
        """Simulate until every drop has ended; returns (status, message)."""
        try:
            while True:
                now = self.steps * self.dt
                self._transitions(now)
                if all(robot.phase is _Phase.DONE for robot in self.robots):
                    return VgRvoStatus.SOLVED, ""
                if now > self.settings.max_seconds:
                    busy = ", ".join(f"{r.name} ({r.phase.value})" for r in self.robots if r.phase is not _Phase.DONE)
                    raise _Failure(VgRvoStatus.TIMEOUT, f"simulated time passed max_seconds "
                                   f"{self.settings.max_seconds:g} s with robots still busy: {busy}")
                if self.deadline is not None and time.perf_counter() > self.deadline:
                    raise _Failure(VgRvoStatus.TIMEOUT, f"the wall-clock time limit passed at t={now:.1f} s "
                                   "of simulated time")
                self._check_progress(now)
                self._step(now)
        except _Failure as failure:
            return failure.status, failure.message

    def makespan(self) -> float:
        return max((event.end for event in self.events), default=0.0)

    @property
    def safety_checks(self) -> int:
        """Candidate motions (one robot's step and braking tail) the safety layer
        checked against the world and the other robots: one per robot step that
        took the limited proposal, two for the halfway one or the brake."""
        return self.choices[0] + 2 * (self.choices[1] + self.choices[2])

    # -- phases -----------------------------------------------------------------

    def _transitions(self, now: float) -> None:
        """Ends of picks and drops, arrivals and departures at step time ``now``."""
        for robot in self.robots:
            if robot.phase is _Phase.PICKING and now >= robot.event_end - _TIME_EPS:
                self._lift(robot, now)
            elif robot.phase is _Phase.DROPPING and now >= robot.event_end - _TIME_EPS:
                robot.phase = _Phase.PARKED if robot.queue else _Phase.DONE
                self.last_activity = now
        for robot in self.robots:
            if robot.moving and self._arrived(robot):
                self._arrive(robot, now)
        for robot in self.robots:
            if robot.phase is _Phase.PARKED and robot.queue:
                self._try_depart(robot, now)

    def _lift(self, robot: _Robot, now: float) -> None:
        assert robot.target is not None
        self.present &= ~(1 << robot.target)
        self.present_array[robot.target] = False
        self.lift_times[robot.target] = robot.event_end
        self._world_version += 1
        for other in self.robots:
            if other.awaited >> robot.target & 1:
                other.awaited &= ~(1 << robot.target)
                self._update_hold(other)
        back = robot.waypoints[::-1].copy()
        back[0] = robot.position
        self._start_leg(robot, back, _Phase.RETURNING, now)
        self.last_activity = now

    def _arrived(self, robot: _Robot) -> bool:
        if np.linalg.norm(robot.goal - robot.position) > ARRIVAL_TOLERANCE:
            return False
        if np.linalg.norm(robot.velocity) > robot.max_accel * self.dt * (1 + 1e-9):
            return False
        if robot.phase is _Phase.TRANSIT:
            return True
        if robot.phase is _Phase.OUTBOUND:
            assert robot.target is not None
            distance = float(self.objects.distances(robot.position[None, :])[0, robot.target])
            return distance <= robot.radius + robot.reach - 1e-3
        xmin, ymin, xmax, ymax = self.scene.depot_bounds()
        x, y = robot.position
        return xmin + 1e-6 <= x <= xmax - 1e-6 and ymin + 1e-6 <= y <= ymax - 1e-6

    def _arrive(self, robot: _Robot, now: float) -> None:
        assert robot.target is not None
        robot.velocity = np.zeros(2)
        robot.resolutions = 0
        robot.yield_until = robot.perturb_until = -math.inf
        name = self.scene.objects[robot.target].name
        if robot.phase is _Phase.OUTBOUND:
            robot.phase = _Phase.PICKING
            robot.event_end = now + self.pick_time
            self.events.append(Event(robot.name, "pick", name, now, robot.event_end))
        else:
            robot.phase = _Phase.DROPPING
            robot.event_end = now + self.drop_time
            self.events.append(Event(robot.name, "drop", name, now, robot.event_end))
        self.last_activity = now
        logger.debug("t=%.2f %s starts its %s of %s", now, robot.name, robot.phase.value, name)

    def _in_transit(self, robot: _Robot) -> int:
        """Objects (mask) other robots are on their way to lift (not yet lifted)."""
        mask = 0
        for other in self.robots:
            if other is not robot and other.phase in (_Phase.OUTBOUND, _Phase.PICKING) and other.target is not None:
                mask |= 1 << other.target
        return mask & self.present

    def _try_depart(self, robot: _Robot, now: float) -> None:
        object_index, prefers_lookahead = robot.queue[0]
        in_transit = self._in_transit(robot) if self.lookahead else 0
        key = (self._world_version, in_transit)
        if self._blocked_at.get(robot.index) == key:
            return
        path = self.paths.path(robot.index, object_index, self.present)
        awaited = 0
        if self.lookahead and in_transit and (path is None or prefers_lookahead):
            optimistic = self.paths.path(robot.index, object_index, self.present & ~in_transit)
            if optimistic is not None and (path is None or optimistic.length < path.length - 1e-9):
                path, awaited = optimistic, optimistic.conflicts & in_transit
        if path is None:
            self._blocked_at[robot.index] = key
            return
        self._blocked_at.pop(robot.index, None)
        if awaited and not self._late_enough(robot, np.asarray(path.waypoints, float), awaited, now):
            return
        if not self._departure_clear(robot, np.asarray(path.waypoints, float)):
            return
        robot.queue.pop(0)
        robot.target = object_index
        robot.assigned.append(object_index)
        robot.awaited = awaited
        waypoints = np.asarray(path.waypoints, float).copy()
        waypoints[0] = robot.position
        if awaited:
            # A robot parked that close to an awaited object keeps only the plain clearance from it.
            distances = self.objects.distances(robot.position[None, :])[0]
            for bit in range(self.n_objects):
                if awaited >> bit & 1 and distances[bit] < robot.radius + LOOKAHEAD_CLEARANCE + OBJECT_BUFFER:
                    logger.warning("%s starts within the lookahead clearance of %s", robot.name,
                                   self.scene.objects[bit].name)
                    robot.awaited &= ~(1 << bit)
        self._start_leg(robot, waypoints, _Phase.OUTBOUND, now)
        self.last_activity = now
        logger.debug("t=%.2f %s leaves for %s (awaits %s)", now, robot.name, self.scene.objects[object_index].name,
                     [self.scene.objects[b].name for b in range(self.n_objects) if robot.awaited >> b & 1])

    def _late_enough(self, robot: _Robot, waypoints: np.ndarray, awaited: int, now: float) -> bool:
        """Whether a robot relying on lookahead should leave now: only once it would
        reach the point where it has to wait for the awaited objects no earlier than
        they are expected to be lifted. Waiting parked, instead of at that point
        (often in the exit or the depot lane), is what the task model assumes, and
        keeps the shared passages free."""
        hold = self._hold_index(robot.radius, waypoints, awaited)
        if hold < 0:
            return True
        lengths = np.linalg.norm(np.diff(waypoints[:hold + 1], axis=0), axis=1)
        distance = float(lengths.sum())
        # Time to the hold point at full speed, after the ramp up from rest.
        travel = distance / robot.max_speed + robot.max_speed / (2 * robot.max_accel)
        return now + travel >= self._expected_lift(awaited, now) - DEPARTURE_EARLY

    def _expected_lift(self, objects: int, now: float) -> float:
        """When the last of ``objects`` (bit mask) is expected to leave the world (s):
        the end of its pick, or for a robot still driving to it, now plus its
        remaining path at full speed plus the pick."""
        expected = now
        for other in self.robots:
            if other.target is None or not objects >> other.target & 1:
                continue
            if other.phase is _Phase.PICKING:
                expected = max(expected, other.event_end)
            elif other.phase is _Phase.OUTBOUND:
                expected = max(expected, now + other.remaining() / other.max_speed + self.pick_time)
        return expected

    def _hold_index(self, radius: float, waypoints: np.ndarray, awaited: int) -> int:
        """Index of the first leg of ``waypoints`` that comes closer to an awaited
        object than the lookahead clearance (the robot holds at its start); -1: none."""
        indices = np.array([bit for bit in range(self.n_objects) if awaited >> bit & 1])
        clearance = radius + LOOKAHEAD_CLEARANCE + OBJECT_BUFFER + 0.01
        a, b = waypoints[:-1], waypoints[1:]
        blocked = (segment_rectangle_distances(a, b, self.objects, indices) < clearance).any(axis=1)
        first = np.flatnonzero(blocked)
        return int(first[0]) if first.size else -1

    def _departure_clear(self, robot: _Robot, waypoints: np.ndarray) -> bool:
        """The waiting rule at the depot: leave only when no robot carrying an object
        home is near the first :data:`DEPARTURE_LOOKAHEAD` metres of the path, and
        no robot that has just left is still beside this one (so that robots leave
        one after another rather than all at once into the exit)."""
        prefix = _polyline_prefix(np.vstack([robot.position[None, :], waypoints[1:]]), DEPARTURE_LOOKAHEAD)
        for other in self.robots:
            if other is robot or not other.moving:
                continue
            needed = robot.radius + other.radius + DEPARTURE_CLEARANCE
            if other.phase is _Phase.RETURNING:
                gap = float(point_segment_distance(other.position[None, :], prefix[:-1], prefix[1:]).min())
            else:
                gap = float(np.linalg.norm(other.position - robot.position))
            if gap < needed:
                return False
        return True

    def _start_leg(self, robot: _Robot, waypoints: np.ndarray, phase: _Phase, now: float) -> None:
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
        robot.yield_until = robot.perturb_until = -math.inf
        robot.yield_spot, robot.detour = np.full(2, np.nan), np.full(2, np.nan)
        robot.resolutions = 0
        self._update_hold(robot)

    def _update_hold(self, robot: _Robot) -> None:
        """The last waypoint the robot may drive to while objects it awaits are
        still present: the polyline up to it keeps the lookahead clearance."""
        if not robot.awaited or not robot.moving:
            robot.hold = -1
            return
        robot.hold = self._hold_index(robot.radius, robot.waypoints, robot.awaited)

    # -- progress and stalls ---------------------------------------------------------

    def _holding(self, robot: _Robot) -> bool:
        return robot.hold >= 0 and robot.aim >= robot.hold

    def _check_progress(self, now: float) -> None:
        if now - self.last_activity > QUIET_SECONDS:
            busy = ", ".join(f"{r.name} ({r.phase.value})" for r in self.robots if r.phase is not _Phase.DONE)
            raise _Failure(VgRvoStatus.STUCK, f"nothing happened for {QUIET_SECONDS:g} s of simulated time "
                           f"(t={now:.1f} s); robots: {busy}")
        if not any(robot.moving or robot.phase in (_Phase.PICKING, _Phase.DROPPING) for robot in self.robots):
            waiting = [robot for robot in self.robots if robot.phase is _Phase.PARKED and robot.queue]
            if waiting:
                names = ", ".join(f"{r.name} (next {self.scene.objects[r.queue[0][0]].name})" for r in waiting)
                raise _Failure(VgRvoStatus.STUCK, f"t={now:.1f} s: every robot is parked and no next object is "
                               f"accessible: {names}")
        stalled = []
        for robot in self.robots:
            if not robot.moving:
                continue
            remaining = robot.remaining()
            if self._holding(robot) or now < robot.yield_until:
                # Waiting on purpose is not a stall.
                robot.best_remaining, robot.progress_time = remaining, now
            elif remaining < robot.best_remaining - STALL_PROGRESS:
                robot.best_remaining, robot.progress_time = remaining, now
            elif now - robot.progress_time > self.settings.stall_seconds:
                stalled.append(robot)
        for robot in stalled:
            if now - robot.progress_time > self.settings.stall_seconds:
                self._resolve_stall(robot, now)

    def _priority(self, robot: _Robot) -> tuple[int, int, int]:
        awaited_by_others = any(other.awaited >> robot.target & 1 for other in self.robots
                                if other is not robot and robot.target is not None)
        return (int(awaited_by_others), int(robot.phase is _Phase.RETURNING), -robot.index)

    def _resolve_stall(self, robot: _Robot, now: float) -> None:
        """Priority rule: the highest-ranked nearby moving robot keeps going, the
        others back off along their paths; alone (or already the keeper), a push."""
        group = [robot] + [other for other in self.robots if other is not robot and other.moving
                           and np.linalg.norm(other.position - robot.position)
                           < robot.radius + other.radius + NEIGHBOURHOOD]
        robot.resolutions += 1
        self.stalls_resolved += 1
        if robot.resolutions > MAX_RESOLUTIONS:
            names = ", ".join(sorted(member.name for member in group))
            raise _Failure(VgRvoStatus.STUCK, f"t={now:.1f} s: {robot.name} stays stalled after "
                           f"{MAX_RESOLUTIONS} resolutions (robots involved: {names}) near "
                           f"({robot.position[0]:.2f}, {robot.position[1]:.2f})")
        ranked = sorted(group, key=self._priority, reverse=True)
        # The first keeper for whom every other member finds a spot off its path;
        # when a stall keeps coming back, the roles rotate so a different robot gets
        # to go first.
        rotation = (robot.resolutions - 1) // 2 % len(ranked)
        ranked = ranked[rotation:] + ranked[:rotation]
        keeper, spots = ranked[0], {}
        for candidate in ranked:
            found = {member.index: self._free_spot(member, candidate) for member in group if member is not candidate}
            if all(spot is not None for spot in found.values()):
                keeper, spots = candidate, found
                break
        else:
            spots = {member.index: self._free_spot(member, keeper) for member in group if member is not keeper}
        recently_kept = now - robot.kept_at < 2.5 * self.settings.stall_seconds
        if len(group) == 1 or (keeper is robot and recently_kept and rotation == 0):
            direction = robot.waypoints[robot.aim] - robot.position
            norm = float(np.linalg.norm(direction))
            direction = direction / norm if norm > 1e-9 else np.array([1.0, 0.0])
            sideways = np.array([-direction[1], direction[0]]) * (1.0 if self.rng.random() < 0.5 else -1.0)
            robot.perturbation = sideways * PERTURBATION_FRACTION * robot.max_speed
            robot.perturb_until = now + self.settings.stall_seconds / 2
            logger.debug("t=%.2f %s stalled alone: sideways push", now, robot.name)
        else:
            keeper.kept_at = now
            for member in group:
                if member is keeper:
                    continue
                member.yield_until = now + self.settings.stall_seconds
                member.yield_from = member.position.copy()
                member.retreat = max(member.aim - 1, 0)
                spot = spots.get(member.index)
                member.yield_spot = spot if spot is not None else np.full(2, np.nan)
            logger.debug("t=%.2f stall of %s: %s keeps going, %s yield", now, robot.name, keeper.name,
                         [m.name for m in group if m is not keeper])
        for member in group:
            member.progress_time = now
            member.best_remaining = member.remaining()

    def _free_spot(self, robot: _Robot, keeper: _Robot) -> np.ndarray | None:
        """The nearest spot (m) the robot can drive to in a straight line that is
        clear of walls, objects and other robots and keeps it off the next
        :data:`KEEPER_PATH_LOOKAHEAD` metres of the keeper's path; None if none."""
        keeper_path = _polyline_prefix(np.vstack([keeper.position[None, :], keeper.waypoints[keeper.aim:]]),
                                       KEEPER_PATH_LOOKAHEAD)
        angles = 2 * math.pi * np.arange(SPOT_DIRECTIONS) / SPOT_DIRECTIONS
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        candidates = np.concatenate([robot.position + radius * ring for radius in SPOT_RINGS])
        off_path = point_segment_distance(candidates[:, None, :], keeper_path[None, :-1],
                                           keeper_path[None, 1:]).min(axis=1)
        keep = off_path >= robot.radius + keeper.radius + SPOT_CLEARANCE
        walls = point_segment_distance(candidates[:, None, :], self.walls[None, :, 0],
                                        self.walls[None, :, 1]).min(axis=1)
        keep &= walls >= robot.radius + 0.05
        from_region = self._inside_region(candidates)
        keep &= from_region
        if self.present_array.any():
            objects = self.objects.distances(candidates)[:, self.present_array].min(axis=1)
            keep &= objects >= robot.radius + LOOKAHEAD_CLEARANCE + 0.03
        for other in self.robots:
            if other is robot:
                continue
            needed = robot.radius + other.radius + 0.05
            keep &= np.linalg.norm(candidates - other.position, axis=1) >= needed
            # Parking spots stay free for their robots.
            keep &= np.linalg.norm(candidates - self.homes[other.index], axis=1) >= needed
            # The straight drive to the spot must not run into anybody.
            keep &= point_segment_distance(other.position[None, :], robot.position[None, :],
                                            candidates) >= robot.radius + other.radius + 0.02
        indices = np.flatnonzero(keep)
        if not indices.size:
            return None
        visible = self._visible(robot, candidates[indices])
        indices = indices[visible]
        return candidates[indices[0]].copy() if indices.size else None

    def _inside_region(self, points: np.ndarray) -> np.ndarray:
        """Whether points lie in the workspace or depot rectangle."""
        x, y = points[:, 0], points[:, 1]
        width, height = self.scene.workspace.width, self.scene.workspace.height
        xmin, ymin, xmax, ymax = self.scene.depot_bounds()
        return (((x >= 0) & (x <= width) & (y >= 0) & (y <= height))
                | ((x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)))

    # -- guidance -----------------------------------------------------------------------

    def _standing(self, robot: _Robot) -> list[_Robot]:
        return [other for other in self.robots if other is not robot and not other.moving]

    def _visible(self, robot: _Robot, targets: np.ndarray) -> np.ndarray:
        """Whether the straight drive from the robot to each target (t, 2) clears the
        present objects and standing robots by VISIBILITY_MARGIN and the walls by
        WALL_VISIBILITY_MARGIN (swept-disc test, exact)."""
        starts = np.repeat(robot.position[None, :], len(targets), axis=0)
        clear = np.ones(len(targets), bool)
        walls = segment_segment_distance(starts[:, None, :], targets[:, None, :], self.walls[None, :, 0],
                                          self.walls[None, :, 1])
        clear &= walls.min(axis=1) >= robot.radius + WALL_VISIBILITY_MARGIN
        indices = self._nearby_objects(np.vstack([robot.position[None, :], targets]), robot.radius + 0.1)
        if indices.size:
            distances = segment_rectangle_distances(starts, targets, self.objects, indices)
            clear &= distances.min(axis=1) >= robot.radius + VISIBILITY_MARGIN
        for other in self._standing(robot):
            gap = point_segment_distance(other.position[None, :], starts, targets)
            clear &= gap >= robot.radius + other.radius + VISIBILITY_MARGIN
        return clear

    def _nearby_objects(self, points: np.ndarray, inflation: float) -> np.ndarray:
        """Indices of present objects whose bounding disc meets the points' bounding box
        inflated by ``inflation`` (m)."""
        present = self.present_array
        if not present.any():
            return np.zeros(0, int)
        low, high = points.min(axis=0) - inflation, points.max(axis=0) + inflation
        centres, reach = self.objects.centres, self.object_reach
        near = present & np.all(centres + reach[:, None] >= low, axis=1) & np.all(centres - reach[:, None] <= high,
                                                                                  axis=1)
        return np.flatnonzero(near)

    def _preferred_velocity(self, robot: _Robot, now: float) -> np.ndarray:
        """Velocity (m/s) the robot would like: towards the furthest visible waypoint
        (at most the hold waypoint), at a speed that lets it stop at the end of its
        path, slow enough at the next corner, or backing off when yielding."""
        dt, accel = self.dt, robot.max_accel
        waypoints = robot.waypoints
        last = len(waypoints) - 1
        if now < robot.yield_until:
            if not np.isnan(robot.yield_spot[0]):
                offset = robot.yield_spot - robot.position
                distance = float(np.linalg.norm(offset))
                if distance < 1e-9:
                    return np.zeros(2)
                speed = min(YIELD_SPEED_FRACTION * robot.max_speed, _stopping_speed(distance, accel, dt))
                return offset / distance * speed
            if np.linalg.norm(robot.position - robot.yield_from) > YIELD_DISTANCE:
                return np.zeros(2)
            target = waypoints[robot.retreat]
            if np.linalg.norm(target - robot.position) < STALL_PROGRESS and robot.retreat > 0:
                robot.retreat -= 1
                target = waypoints[robot.retreat]
            offset = target - robot.position
            distance = float(np.linalg.norm(offset))
            if distance < 1e-9:
                return np.zeros(2)
            speed = min(YIELD_SPEED_FRACTION * robot.max_speed, _stopping_speed(distance, accel, dt))
            return offset / distance * speed
        if robot.yield_until > -math.inf:
            # The yield is over: resume from the waypoint it backed off to, or drive
            # back to where it left its path for the free spot.
            if np.isnan(robot.yield_spot[0]):
                robot.aim = max(1, robot.retreat + 1)
            else:
                robot.detour = robot.yield_from.copy()
                robot.yield_spot = np.full(2, np.nan)
            robot.yield_until = -math.inf
        if robot.hold == 0:
            return np.zeros(2)      # even the first leg nears an awaited object: wait where it is
        ceiling = last if robot.hold < 0 else min(last, robot.hold)
        if not np.isnan(robot.detour[0]):
            # Back from a free spot: rejoin the path at the furthest waypoint in sight,
            # else drive back to where it left the path.
            candidates = np.arange(ceiling, 0, -1)
            visible = self._visible(robot, waypoints[candidates])
            if visible.any():
                robot.aim = int(candidates[int(np.argmax(visible))])
                robot.detour = np.full(2, np.nan)
            else:
                offset = robot.detour - robot.position
                distance = float(np.linalg.norm(offset))
                if distance < STALL_PROGRESS:
                    robot.detour = np.full(2, np.nan)
                else:
                    speed = min(YIELD_SPEED_FRACTION * robot.max_speed, _stopping_speed(distance, accel, dt))
                    return offset / distance * speed
        low = max(1, robot.aim - 1)
        carrot = None
        if ceiling >= low:
            candidates = np.arange(ceiling, low - 1, -1)
            visible = self._visible(robot, waypoints[candidates])
            if not visible.any() and low > 0:
                # Pushed off its path: any waypoint it can still see will do, even
                # one behind it.
                candidates = np.arange(ceiling, -1, -1)
                visible = self._visible(robot, waypoints[candidates])
                if visible.any() and int(candidates[int(np.argmax(visible))]) < low:
                    # Rather than drive back to a waypoint behind it, head for the
                    # furthest point of the path ahead it can see (rejoining the path).
                    carrot = self._path_carrot(robot, ceiling)
            if carrot is not None:
                robot.aim = carrot[0]
            elif visible.any():
                robot.aim = int(candidates[int(np.argmax(visible))])
        robot.aim = min(robot.aim, ceiling)
        # Standing on the aimed waypoint: aim at the next one.
        while robot.aim < ceiling and np.linalg.norm(waypoints[robot.aim] - robot.position) < 1e-9:
            robot.aim += 1
        aim = robot.aim
        offset = waypoints[aim] - robot.position
        distance = float(np.linalg.norm(offset))
        if distance < 1e-9:
            return np.zeros(2)
        direction = offset / distance
        if carrot is not None and carrot[0] == aim:
            towards = carrot[1] - robot.position
            norm = float(np.linalg.norm(towards))
            if norm > 1e-9:
                direction = towards / norm
        stop_at = robot.remaining() if (robot.hold < 0 or aim < robot.hold) else distance
        speed = min(robot.max_speed, _stopping_speed(stop_at, accel, dt))
        if aim < last and not (robot.hold >= 0 and aim >= robot.hold):
            following = waypoints[aim + 1] - waypoints[aim]
            cosine = float(np.dot(direction, following) / max(np.linalg.norm(following), 1e-12))
            turn = 1.0 - min(max(cosine, -1.0), 1.0)
            corner_speed = math.sqrt(2 * accel * CORNER_SWING / turn) if turn > 1e-9 else robot.max_speed
            corner_speed = min(max(corner_speed, 0.1 * robot.max_speed), robot.max_speed)
            speed = min(speed, math.sqrt(corner_speed ** 2 + 2 * accel * distance))
        velocity = direction * speed
        if now < robot.perturb_until:
            velocity = velocity + robot.perturbation
            norm = float(np.linalg.norm(velocity))
            if norm > robot.max_speed:
                velocity *= robot.max_speed / norm
        return velocity

    def _path_carrot(self, robot: _Robot, ceiling: int) -> tuple[int, np.ndarray] | None:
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
            length = float(np.linalg.norm(end - start))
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
        visible = np.flatnonzero(self._visible(robot, points_array))
        if not visible.size:
            return None
        best = int(visible[-1])
        return int(legs_array[best]), points_array[best].copy()

    # -- ORCA ---------------------------------------------------------------------------

    def _orca(self, preferred: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
        """ORCA velocities (m/s) for the moving robots, from their preferred ones."""
        moving = tuple(index for index in preferred)
        key = (self.present, moving)
        if key != self._simulator_key:
            self._build_simulator(moving)
            self._simulator_key = key
        simulator = self._simulator
        assert simulator is not None
        for index, agent in self._agent_of.items():
            robot = self.robots[index]
            simulator.set_agent_position(agent, (float(robot.position[0]), float(robot.position[1])))
            simulator.set_agent_velocity(agent, (float(robot.velocity[0]), float(robot.velocity[1])))
            velocity = preferred[index]
            simulator.set_agent_pref_velocity(agent, (float(velocity[0]), float(velocity[1])))
            simulator.set_agent_radius(agent, robot.radius + self._orca_margin(robot))
            simulator.set_agent_time_horizon_obst(agent, self._obstacle_horizon(robot))
        simulator.do_step()
        result = {}
        for index, agent in self._agent_of.items():
            velocity = simulator.get_agent_velocity(agent)
            result[index] = np.array([velocity.x, velocity.y], float)
        return result

    def _orca_margin(self, robot: _Robot) -> float:
        """The radius margin inside ORCA: ``radius_margin``, but at most half the
        clearance to the nearest wall or object and half the gap to any other
        robot, so that the ORCA disc never starts inside an obstacle and ORCA does
        not see a robot parked near a wall as touching it."""
        margin = self.settings.radius_margin
        point = robot.position[None, :]
        wall = float(point_segment_distance(point[:, None, :], self.walls[None, :, 0], self.walls[None, :, 1]).min())
        margin = min(margin, (wall - robot.radius) / 2)
        indices = self._nearby_objects(point, robot.radius + margin + 0.05)
        if indices.size:
            gap = float(self.objects.distances(point)[0, indices].min())
            margin = min(margin, (gap - robot.radius) / 2)
        for other in self.robots:
            # Standing robots are ORCA obstacles; moving ones ORCA pushes apart itself.
            if other is not robot and not other.moving:
                gap = float(np.linalg.norm(other.position - robot.position)) - robot.radius - other.radius
                margin = min(margin, gap / 2)
        return max(margin, 0.0)

    def _obstacle_horizon(self, robot: _Robot) -> float:
        """ORCA's obstacle time horizon (s) for this robot: short on the final
        approach, whose last leg the roadmap already keeps clear, so that ORCA
        does not make the robot creep towards a goal beside a wall or object."""
        if robot.aim == len(robot.waypoints) - 1 and np.linalg.norm(robot.goal - robot.position) < FINAL_APPROACH:
            return FINAL_OBSTACLE_HORIZON
        return self.settings.obstacle_time_horizon

    def _build_simulator(self, moving: tuple[int, ...]) -> None:
        settings = self.settings
        simulator = pyrvo.RVOSimulator()
        simulator.set_time_step(self.dt)
        polygons = [_thin_rectangle(wall[0], wall[1], 1e-3) for wall in self.walls]
        polygons += [_ccw(self.scene.objects[bit].corners()) for bit in range(self.n_objects)
                     if self.present >> bit & 1]
        polygons += [_disc_polygon(robot.position, robot.radius) for robot in self.robots
                     if robot.index not in moving]
        for polygon in polygons:
            answer = simulator.add_obstacle([(float(x), float(y)) for x, y in polygon])
            if answer >= 2 ** 31:
                raise RuntimeError(f"pyrvo refused an obstacle polygon with {len(polygon)} vertices")
        simulator.process_obstacles()
        self._agent_of = {}
        for index in moving:
            robot = self.robots[index]
            agent = simulator.add_agent((float(robot.position[0]), float(robot.position[1])),
                                        settings.neighbor_distance, settings.max_neighbors, settings.time_horizon,
                                        settings.obstacle_time_horizon, robot.radius + settings.radius_margin,
                                        robot.max_speed, (float(robot.velocity[0]), float(robot.velocity[1])))
            if agent >= 2 ** 31:
                raise RuntimeError(f"pyrvo refused agent {robot.name}")
            self._agent_of[index] = agent
        self._simulator = simulator

    def _needs_orca(self, robot: _Robot) -> bool:
        """Whether another robot (other than a parked one, which the roadmap
        avoids) is near enough for ORCA to matter."""
        horizon = self.settings.time_horizon
        for other in self.robots:
            if other is robot or other.phase in (_Phase.PARKED, _Phase.DONE):
                continue
            reach = (robot.radius + other.radius + 0.5
                     + (robot.max_speed + (other.max_speed if other.moving else 0.0)) * horizon)
            if np.linalg.norm(other.position - robot.position) < reach:
                return True
        return False

    # -- one step -------------------------------------------------------------------------

    def _limit(self, robot: _Robot, velocity: np.ndarray) -> np.ndarray:
        """Clamp the velocity change to max_accel * dt, then the speed to max_speed
        (the radial projection onto the speed disc never increases the change)."""
        change = velocity - robot.velocity
        allowed = robot.max_accel * self.dt
        norm = float(np.linalg.norm(change))
        if norm > allowed:
            velocity = robot.velocity + change * (allowed / norm)
        speed = float(np.linalg.norm(velocity))
        if speed > robot.max_speed:
            velocity = velocity * (robot.max_speed / speed)
        return velocity

    def _brake(self, robot: _Robot) -> np.ndarray:
        speed = float(np.linalg.norm(robot.velocity))
        allowed = robot.max_accel * self.dt
        if speed <= allowed:
            return np.zeros(2)
        return robot.velocity * ((speed - allowed) / speed)

    def _statically_safe(self, robot: _Robot, points: np.ndarray) -> bool:
        """The sampled motion keeps clear of walls, present objects and, for
        objects the robot awaits, the lookahead clearance."""
        a, b = points[:-1], points[1:]
        walls = segment_segment_distance(a[:, None, :], b[:, None, :], self.walls[None, :, 0],
                                          self.walls[None, :, 1])
        if walls.min() < robot.radius + WALL_BUFFER:
            return False
        indices = self._nearby_objects(points, robot.radius + LOOKAHEAD_CLEARANCE + 0.01)
        if indices.size:
            distances = segment_rectangle_distances(a, b, self.objects, indices).min(axis=0)
            needed = np.full(len(indices), robot.radius + OBJECT_BUFFER)
            if robot.awaited:
                awaited = np.array([(robot.awaited >> int(bit)) & 1 for bit in indices], bool)
                needed += np.where(awaited, LOOKAHEAD_CLEARANCE, 0.0)
            if np.any(distances < needed):
                return False
        return True

    def _step(self, now: float) -> None:
        """Advance every robot by one time step (see the module docstring)."""
        dt = self.dt
        moving = [robot for robot in self.robots if robot.moving]
        preferred = {robot.index: self._preferred_velocity(robot, now) for robot in moving}
        proposals = dict(preferred)
        interacting = [robot for robot in moving if self._needs_orca(robot)]
        if interacting:
            orca = self._orca(preferred)
            for robot in interacting:
                proposals[robot.index] = orca[robot.index]
        # Fallback motions: every robot braking (standing robots stand).
        fallback = {}
        for robot in self.robots:
            velocity = self._brake(robot) if robot.moving else np.zeros(2)
            fallback[robot.index] = (velocity, _braking_points(robot.position, velocity, robot.max_accel, dt))
        committed: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        order = sorted(moving, key=self._priority, reverse=True)
        for robot in order:
            limited = self._limit(robot, proposals[robot.index])
            brake_velocity = fallback[robot.index][0]
            choice = None
            for attempt, velocity in enumerate((limited, 0.5 * (limited + brake_velocity))):
                points = _braking_points(robot.position, velocity, robot.max_accel, dt)
                if self._statically_safe(robot, points) and self._clear_of_robots(robot, points, committed, fallback):
                    choice = (velocity, points)
                    break
            if choice is None:
                choice = fallback[robot.index]
                attempt = 2
            self.choices[attempt] += 1
            robot.last_choice = attempt
            committed[robot.index] = choice
        for robot in moving:
            velocity, _ = committed[robot.index]
            robot.velocity = velocity
            robot.position = robot.position + velocity * dt
        self.steps += 1
        self.history.append(np.array([robot.position.copy() for robot in self.robots]))

    def _clear_of_robots(self, robot: _Robot, points: np.ndarray, committed: dict[int, tuple[np.ndarray, np.ndarray]],
                         fallback: dict[int, tuple[np.ndarray, np.ndarray]]) -> bool:
        travel = float(np.linalg.norm(points[-1] - points[0]))
        for other in self.robots:
            if other is robot:
                continue
            other_points = committed.get(other.index, fallback[other.index])[1]
            other_travel = float(np.linalg.norm(other_points[-1] - other_points[0]))
            needed = robot.radius + other.radius + ROBOT_BUFFER
            if np.linalg.norm(other.position - robot.position) > needed + 2 * (travel + other_travel) + 0.1:
                continue
            if _relative_min_distance(points, other_points) < needed:
                return False
        return True

    # -- output -----------------------------------------------------------------------------

    def trajectories(self, makespan: float) -> dict[str, RobotTrajectory]:
        """Samples every time step from t = 0 to the makespan (the last interval may
        be shorter); yaw held at the start yaw."""
        positions = np.stack(self.history)
        times = np.arange(len(positions)) * self.dt
        keep = times < makespan - 1e-9
        times, positions = times[keep], positions[keep]
        if makespan > 0.0:
            times = np.append(times, makespan)
            positions = np.concatenate([positions, positions[-1:]])
        result = {}
        for index, robot in enumerate(self.scene.robots):
            result[robot.name] = RobotTrajectory(times.copy(), positions[:, index, 0].copy(),
                                                 positions[:, index, 1].copy(), np.full(len(times), robot.start[2]))
        return result


class _NoPaths:
    """The path source of the query mode: its robots are given their legs, so it
    is never asked."""

    def path(self, robot_index: int, object_index: int, present_objects: int) -> RoadmapPath | None:
        raise AssertionError("the query mode asks for no paths")


_NO_PATHS = _NoPaths()


class TransitSimulation(VgRvoSimulation):
    """Query mode (see the module docstring): the robots of ``legs`` each drive one
    leg; every other robot of the scene stands at its parking spot.

    Parameters
    ----------
    scene
        The instance.
    legs
        Scene robot index -> waypoints (m, 2) in metres, from the robot's start to
        its goal (e.g. :meth:`mrcr_ompl.motion.roadmap.Roadmap.transit_path`).
    present
        Bit mask of the objects in the world (they stay).
    settings
        Simulation parameters.
    rng
        The only source of randomness (sideways pushes of lone stalled robots).
    deadline
        Wall-clock time (``time.perf_counter``) after which the run is TIMEOUT.
    """

    def __init__(self, scene: Scene, legs: Mapping[int, np.ndarray], present: int, settings: VgRvoSettings,
                 rng: np.random.Generator, deadline: float | None = None) -> None:
        # Without objects to take every robot is DONE: a disc standing at its parking spot.
        super().__init__(scene, _NO_PATHS, [() for _ in scene.robots], pick_time=scene.pick_duration,
                         drop_time=scene.drop_duration, lookahead=False, settings=settings, rng=rng)
        self.present = present
        self.present_array = np.array([present >> bit & 1 for bit in range(self.n_objects)], bool)
        self.deadline = deadline
        self.legs = tuple(legs)
        self._waits: set[int] = set()      # robots starting at their parking spot, who obey the waiting rule
        for index, waypoints in legs.items():
            robot = self.robots[index]
            robot.leg = np.asarray(waypoints, float)
            if np.linalg.norm(robot.leg[0] - robot.position) < 1e-6:
                self._waits.add(index)
            robot.position = robot.leg[0].copy()
            robot.phase = _Phase.PARKED
            # Stall resolution keeps parking spots free for their robots; here, the goals.
            self.homes[index] = robot.leg[-1]
        self.history = [np.array([robot.position.copy() for robot in self.robots])]

    def _transitions(self, now: float) -> None:
        """Arrivals at the goals, then departures (under the waiting rule from a
        parking spot)."""
        for robot in self.robots:
            if robot.phase is _Phase.TRANSIT and self._arrived(robot):
                robot.phase = _Phase.DONE
                robot.velocity = np.zeros(2)
                robot.arrived_at = now
                self.last_activity = now
                logger.debug("t=%.2f %s has arrived", now, robot.name)
        for robot in self.robots:
            if robot.phase is not _Phase.PARKED or robot.leg is None:
                continue
            if robot.index not in self._waits or self._departure_clear(robot, robot.leg):
                self._start_leg(robot, robot.leg, _Phase.TRANSIT, now)
                robot.leg = None
                self.last_activity = now

    def makespan(self) -> float:
        """When the last robot arrived (s); inf while one has not."""
        return max((self.robots[index].arrived_at for index in self.legs), default=0.0)

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The legs' robots' motion until the makespan: times ``t`` (N,) in seconds,
        one per step from 0, and positions ``xy`` (N, len(legs), 2) in metres."""
        count = int(round(self.makespan() / self.dt)) + 1
        positions = np.stack(self.history[:count])[:, list(self.legs)]
        return np.arange(len(positions)) * self.dt, positions


@dataclass
class SimulationRun:
    """The runs :func:`simulate` made: the last ``simulation`` (solved if any run
    was), its ``status``, the obstacle ``horizon`` (s) it used, and over all runs
    the ``steps``, the stalls resolved, one line per failed run and the safety
    layer's checks (:attr:`VgRvoSimulation.safety_checks`)."""

    status: VgRvoStatus
    simulation: VgRvoSimulation
    horizon: float
    steps: int
    stalls: int
    failures: list[str]
    safety_checks: int = 0


def _simulate_with_retries(make: Callable[[VgRvoSettings], VgRvoSimulation],
                           settings: VgRvoSettings) -> SimulationRun:
    """Run ``make(settings)`` with the retry rule of the module docstring (point
    5); no retry once the simulation's wall-clock deadline has passed."""
    steps = stalls = checks = 0
    failures: list[str] = []
    horizons = (settings.obstacle_time_horizon,) + tuple(
        h for h in settings.retry_obstacle_horizons if h != settings.obstacle_time_horizon)
    for horizon in horizons:
        simulation = make(dataclasses.replace(settings, obstacle_time_horizon=horizon))
        status, message = simulation.run()
        steps += simulation.steps
        stalls += simulation.stalls_resolved
        checks += simulation.safety_checks
        if status is VgRvoStatus.SOLVED:
            break
        failures.append(f"obstacle horizon {horizon:g} s: {status.value}: {message}")
        logger.info("vg-rvo: %s after %d steps with obstacle horizon %g s: %s", status.value, simulation.steps,
                    horizon, message)
        if simulation.deadline is not None and time.perf_counter() > simulation.deadline:
            break
    return SimulationRun(status, simulation, horizon, steps, stalls, failures, checks)


def simulate(scene: Scene, paths: PathSource, queues: Sequence[Sequence[tuple[int, bool]]], *, pick_time: float,
             drop_time: float, lookahead: bool, seed: int, settings: VgRvoSettings = VgRvoSettings()) -> SimulationRun:
    """Simulate the robots working through their ``queues`` (see
    :class:`VgRvoSimulation`; a task plan, possibly covering only some objects)
    with the retry rule of the module docstring; the events and trajectories are
    in ``run.simulation``. No plan is made or validated: the executor
    (:func:`mrcr_ompl.execution.concurrent.execute_concurrently`) does that, and the
    simulated cost model (:mod:`mrcr_ompl.execution.vg_rvo_model`) reads the events."""
    return _simulate_with_retries(
        lambda attempt: VgRvoSimulation(scene, paths, queues, pick_time=pick_time, drop_time=drop_time,
                                        lookahead=lookahead, settings=attempt, rng=np.random.default_rng(seed)),
        settings)


def simulate_transit(scene: Scene, legs: Mapping[int, np.ndarray], present: int, *, seed: int,
                     settings: VgRvoSettings = VgRvoSettings(), deadline: float | None = None) -> SimulationRun:
    """Simulate the legs of a motion query (:class:`TransitSimulation`) with the
    retry rule of the module docstring; every run starts from a generator seeded
    with ``seed``, and none starts after the wall-clock ``deadline``
    (``time.perf_counter``)."""
    return _simulate_with_retries(
        lambda attempt: TransitSimulation(scene, legs, present, attempt, np.random.default_rng(seed), deadline),
        settings)
