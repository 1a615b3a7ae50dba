"""What the concerns of the simulation share: the robots' state and the world they drive in.

A :class:`Robot` holds one robot's mutable state (its phase, its path, where it
aims, its bookkeeping of progress and stalls). The :class:`World` holds what
every concern reads: the walls bounding the free space, the objects and which
of them are still present, the robots and their parking spots, and the
visibility test (an exact swept-disc test against the walls, the objects present
and the standing robots) with which a robot decides which point of its path it
can drive to in a straight line.

Units: metres, seconds.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from mrcr_ompl.geometry import (
    ObjectArrays,
    inside_room_or_depot,
    planar_length,
    point_segment_distance,
    point_segment_gap,
    segment_footprint_closer_than,
    segment_rectangle_distances,
    segment_segment_distance,
    segments_closer_than,
    wall_segments,
)
from mrcr_ompl.motion.vg_rvo.settings import VISIBILITY_MARGIN, WALL_VISIBILITY_MARGIN
from mrcr_ompl.scene import Scene


class Phase(enum.Enum):
    """What a robot is doing."""

    PARKED = "parked"          # at the parking spot, free (waiting for the next object to be accessible)
    OUTBOUND = "outbound"      # driving to the grasp pose
    PICKING = "picking"
    RETURNING = "returning"    # carrying the object back to the parking spot
    DROPPING = "dropping"
    TRANSIT = "transit"        # driving the one leg of a motion query (TransitSimulation)
    DONE = "done"


#: The phases in which a robot drives (the others stand still).
MOVING = (Phase.OUTBOUND, Phase.RETURNING, Phase.TRANSIT)


@dataclass(frozen=True)
class QueuedTrip:
    """One object in a robot's queue.

    Attributes
    ----------
    object_index
        The object to remove.
    prefers_lookahead
        Whether the task plan's trip relies on lookahead (waits for objects other
        robots lift), so the robot takes the path through them when it is shorter.
    not_before
        The departure the task plan booked (s): under the ``timetable`` schedule
        rule (:attr:`~mrcr_ompl.motion.vg_rvo.settings.VgRvoSettings.schedule`) the
        robot does not leave earlier.
    rank
        The trip's place in the order of all booked departures (0 first): under
        the ``order`` rule trips leave in that order.
    """

    object_index: int
    prefers_lookahead: bool = False
    not_before: float = 0.0
    rank: int = 0


@dataclass(frozen=True, eq=False)
class Yield:
    """A yield the stall rule ordered (:mod:`~mrcr_ompl.motion.vg_rvo.stalls`).

    Attributes
    ----------
    until
        When (s) the yield is over and the robot rejoins its path.
    origin
        Where (m) the robot was when it began to yield.
    retreat
        The waypoint of its path it backs off to (moved back as it reaches it).
    spot
        The free spot (m) it drives to instead; None: it backs off along its path.
    """

    until: float
    origin: np.ndarray
    retreat: int
    spot: np.ndarray | None


@dataclass(frozen=True, eq=False)
class Push:
    """The sideways push of a lone stalled robot: ``velocity`` (m/s) added to its
    preferred velocity until ``until`` (s)."""

    until: float
    velocity: np.ndarray


@dataclass
class Robot:
    """Mutable per-robot state of the simulation (metres, seconds). A field that
    is None means the robot has none of it (no target, no hold, no yield, no
    detour, no push)."""

    index: int
    name: str
    radius: float
    max_speed: float
    max_accel: float
    reach: float
    position: np.ndarray
    velocity: np.ndarray
    queue: list[QueuedTrip]
    phase: Phase = Phase.PARKED
    target: int | None = None
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    cumulative: np.ndarray = field(default_factory=lambda: np.zeros(0))
    aim: int = 0
    hold: int | None = None              # last waypoint it may reach while an awaited object is present
    awaited: int = 0                     # objects (bit mask) to keep LOOKAHEAD_CLEARANCE from until lifted
    event_end: float = 0.0
    best_remaining: float = math.inf
    progress_time: float = 0.0
    yielding: Yield | None = None        # the yield it was told to make; cleared when it rejoins its path
    detour: np.ndarray | None = None     # back from a free spot: where it left its path, to drive back to
    push: Push | None = None             # its last sideways push, if any
    kept_at: float = -math.inf           # when this robot was last made the keeper of a stall (-inf: never)
    resolutions: int = 0                 # stall resolutions since the last goal reached
    assigned: list[int] = field(default_factory=list)
    last_choice: int = 0                 # which motion the safety layer committed last step (0, 1, 2)
    trail: list[np.ndarray] = field(default_factory=list)  # its own drive on this leg, every TRAIL_SPACING
    lost: bool = False                   # sees none of its path: driving back along its trail
    leg: np.ndarray | None = None        # query mode: the leg's waypoints until the robot leaves
    arrived_at: float = math.inf         # query mode: when it reached its goal (s)

    @property
    def moving(self) -> bool:
        """Whether the robot is driving (outbound, returning or in transit)."""
        return self.phase in MOVING

    @property
    def goal(self) -> np.ndarray:
        """The end of its path (m)."""
        return self.waypoints[-1]

    def is_yielding(self, now: float) -> bool:
        """Whether the robot is yielding at time ``now`` (s)."""
        return self.yielding is not None and now < self.yielding.until

    def remaining(self) -> float:
        """Length (m) still to drive: to the aimed waypoint, then along the path."""
        aim = self.aim
        return float(planar_length(self.waypoints[aim] - self.position) + self.cumulative[-1]
                     - self.cumulative[aim])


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


#: A bounding box as floats: low x, low y, high x, high y (m).
Box = tuple[float, float, float, float]

#: A wall as floats: x0, y0, x1, y1 (m).
WallFloats = tuple[float, float, float, float]

#: An object footprint as floats (:meth:`World.footprints_near`).
FootprintFloats = tuple[float, float, float, float, float, float, float]


def bounding_box(points: list[tuple[float, float]] | list[list[float]]) -> Box:
    """The bounding box of points given as floats (what ``points.min(axis=0)`` and
    ``points.max(axis=0)`` give for their array)."""
    xs = [point[0] for point in points]
    ys = [point[1] for point in points]
    return min(xs), min(ys), max(xs), max(ys)


class World:
    """The scene as the simulation sees it: walls, objects (all present at the
    start), the robots and their parking spots.

    Parameters
    ----------
    scene
        The instance.
    robots
        Every robot of the scene, in scene order.

    Attributes
    ----------
    walls
        Every wall bounding the free space, (m, 2, 2) in metres (:func:`free_space_walls`).
    objects, object_reach
        The objects' footprints, and the radius (m) of the disc around each centre
        that holds its footprint.
    present, present_array
        The objects still in the world, as a bit mask and as booleans.
    version
        Counts the objects lifted, so that a decision made for one world can be
        recognised when nothing has changed since.
    homes
        (k, 2) in metres: the parking spots, which free spots must leave free
        (the query mode puts the goals there instead).
    """

    def __init__(self, scene: Scene, robots: list[Robot]) -> None:
        self.scene = scene
        self.n_objects = len(scene.objects)
        self.objects = ObjectArrays.from_scene(scene)
        self.object_reach = np.sqrt(np.sum(self.objects.half_extents ** 2, axis=1))
        self.walls = free_space_walls(scene)
        # Bounding boxes, by coordinate: of the walls, and of the discs that hold
        # the objects' footprints.
        self._wall_low = tuple(self.walls.min(axis=1).T.copy())
        self._wall_high = tuple(self.walls.max(axis=1).T.copy())
        self._reach_low = tuple((self.objects.centres - self.object_reach[:, None]).T.copy())
        self._reach_high = tuple((self.objects.centres + self.object_reach[:, None]).T.copy())
        # The same boxes as Python floats, each with its wall (x0, y0, x1, y1) or
        # footprint (FootprintFloats) as floats, for the checks of one segment at
        # a time (geometry's *_gap functions).
        wall_floats: list[WallFloats] = [(float(x0), float(y0), float(x1), float(y1))
                                         for (x0, y0), (x1, y1) in self.walls]
        cos, sin = np.cos(self.objects.yaws), np.sin(self.objects.yaws)
        object_floats: list[FootprintFloats] = [
            (float(x), float(y), float(c), float(s), float(half_x), float(half_y), float(reach))
            for (x, y), c, s, (half_x, half_y), reach in zip(self.objects.centres, cos, sin, self.objects.half_extents,
                                                             self.object_reach)]
        self._wall_boxes = [(float(low_x), float(low_y), float(high_x), float(high_y), floats)
                            for low_x, low_y, high_x, high_y, floats in zip(*self._wall_low, *self._wall_high,
                                                                            wall_floats)]
        self._footprint_boxes = [(index, float(low_x), float(low_y), float(high_x), float(high_y), floats)
                                 for index, (low_x, low_y, high_x, high_y, floats) in enumerate(zip(
                                     *self._reach_low, *self._reach_high, object_floats))]
        self.present = (1 << self.n_objects) - 1
        self.present_array = np.ones(self.n_objects, bool)
        self.version = 0
        self.robots = robots
        self.homes = np.array([robot.start[:2] for robot in scene.robots], float)

    def remove_object(self, object_index: int) -> None:
        """The object leaves the world (at the end of its pick)."""
        self.present &= ~(1 << object_index)
        self.present_array[object_index] = False
        self.version += 1

    def walls_near(self, points: np.ndarray, inflation: float) -> np.ndarray:
        """The walls (m, 2, 2) whose bounding box, grown by ``inflation`` (m), meets
        the bounding box of ``points`` (n, 2). Every other wall is farther than
        ``inflation`` from every segment between the points: a test against the
        walls near gives the same answer, sooner."""
        (low_x, low_y), (high_x, high_y) = points.min(axis=0).tolist(), points.max(axis=0).tolist()
        (wall_low_x, wall_low_y), (wall_high_x, wall_high_y) = self._wall_low, self._wall_high
        near = ((wall_low_x - inflation <= high_x) & (wall_low_y - inflation <= high_y)
                & (wall_high_x + inflation >= low_x) & (wall_high_y + inflation >= low_y))
        return self.walls[near]

    def wall_floats_near(self, box: Box, inflation: float) -> list[WallFloats]:
        """:meth:`walls_near` for the points of bounding ``box`` (:func:`bounding_box`),
        each wall as the floats (x0, y0, x1, y1)."""
        low_x, low_y, high_x, high_y = box
        return [floats for wall_low_x, wall_low_y, wall_high_x, wall_high_y, floats in self._wall_boxes
                if wall_low_x - inflation <= high_x and wall_low_y - inflation <= high_y
                and wall_high_x + inflation >= low_x and wall_high_y + inflation >= low_y]

    def footprints_near(self, box: Box, inflation: float) -> list[tuple[int, FootprintFloats]]:
        """:meth:`nearby_objects` for the points of bounding ``box``, each object as
        its index and its footprint in floats: centre x and y (m), cosine and sine
        of the yaw, half length and half width (m), and the radius (m) of the
        disc about the centre that holds the footprint (the arguments of
        :func:`~mrcr_ompl.geometry.segment_footprint_closer_than` but the segment
        and the distance)."""
        present = self.present
        if not present:
            return []
        low_x, low_y, high_x, high_y = box
        low_x, low_y, high_x, high_y = low_x - inflation, low_y - inflation, high_x + inflation, high_y + inflation
        return [(index, floats) for index, reach_low_x, reach_low_y, reach_high_x, reach_high_y, floats
                in self._footprint_boxes
                if present >> index & 1 and reach_high_x >= low_x and reach_high_y >= low_y
                and reach_low_x <= high_x and reach_low_y <= high_y]

    def standing(self, robot: Robot) -> list[Robot]:
        """The other robots that stand still (parked, picking, dropping or done)."""
        return [other for other in self.robots if other is not robot and not other.moving]

    def visible(self, robot: Robot, targets: np.ndarray, margin: float = VISIBILITY_MARGIN,
                wall_margin: float = WALL_VISIBILITY_MARGIN, escape: bool = False) -> np.ndarray:
        """Whether the straight drive from the robot to each target (t, 2) clears the
        present objects and standing robots by ``margin`` and the walls by
        ``wall_margin`` (m; swept-disc test, exact). With ``escape``, a robot
        already closer than that to something may still drive anywhere that does
        not bring it closer than it is."""
        if not escape:
            return self._visible_from(robot, targets, margin, wall_margin)
        position = robot.position[None, :]
        starts = np.repeat(position, len(targets), axis=0)
        clear = np.ones(len(targets), bool)
        needed = robot.radius + wall_margin
        near = self.walls_near(np.vstack([position, targets]), needed)
        if len(near):
            walls = segment_segment_distance(starts[:, None, :], targets[:, None, :], near[None, :, 0],
                                             near[None, :, 1])
            if escape:
                here = segment_segment_distance(position[:, None, :], position[:, None, :], near[None, :, 0],
                                                near[None, :, 1])[0]
                clear &= (walls >= np.minimum(needed, here - 1e-9)[None, :]).all(axis=1)
            else:
                clear &= walls.min(axis=1) >= needed
        indices = self.nearby_objects(np.vstack([position, targets]), robot.radius + 0.1)
        if indices.size:
            distances = segment_rectangle_distances(starts, targets, self.objects, indices)
            if escape:
                here = segment_rectangle_distances(position, position, self.objects, indices)[0]
                clear &= (distances >= np.minimum(robot.radius + margin, here - 1e-9)[None, :]).all(axis=1)
            else:
                clear &= distances.min(axis=1) >= robot.radius + margin
        for other in self.standing(robot):
            gap = point_segment_distance(other.position[None, :], starts, targets)
            needed_gap = robot.radius + other.radius + margin
            if escape:
                needed_gap = min(needed_gap, planar_length(other.position - robot.position) - 1e-9)
            clear &= gap >= needed_gap
        return clear

    def _visible_from(self, robot: Robot, targets: np.ndarray, margin: float, wall_margin: float) -> np.ndarray:
        """:meth:`visible` without ``escape``, one target at a time in floats
        (the same distances to the last bit, sooner for the few targets, walls
        and objects of a step)."""
        px, py = robot.position.tolist()
        ends = targets.tolist()
        needed = robot.radius + wall_margin
        box = bounding_box([(px, py), *ends])
        walls = self.wall_floats_near(box, needed)
        objects = [footprint for _, footprint in self.footprints_near(box, robot.radius + 0.1)]
        object_needed = robot.radius + margin
        standing = [(float(other.position[0]), float(other.position[1]), robot.radius + other.radius + margin)
                    for other in self.standing(robot)]
        clear = np.ones(len(targets), bool)
        for index, (tx, ty) in enumerate(ends):
            if (any(segments_closer_than(px, py, tx, ty, *wall, needed) for wall in walls)
                    or any(segment_footprint_closer_than(px, py, tx, ty, *footprint, object_needed)
                           for footprint in objects)
                    or any(point_segment_gap(ox, oy, px, py, tx, ty) < gap for ox, oy, gap in standing)):
                clear[index] = False
        return clear

    def nearby_objects(self, points: np.ndarray, inflation: float) -> np.ndarray:
        """Indices of present objects whose bounding disc meets the points' bounding box
        inflated by ``inflation`` (m)."""
        if not self.present:
            return np.zeros(0, int)
        low, high = points.min(axis=0) - inflation, points.max(axis=0) + inflation
        (low_x, low_y), (high_x, high_y) = low.tolist(), high.tolist()
        (reach_low_x, reach_low_y), (reach_high_x, reach_high_y) = self._reach_low, self._reach_high
        near = (self.present_array & (reach_high_x >= low_x) & (reach_high_y >= low_y) & (reach_low_x <= high_x)
                & (reach_low_y <= high_y))
        return np.flatnonzero(near)

    def inside_region(self, points: np.ndarray) -> np.ndarray:
        """Whether points lie in the workspace or depot rectangle."""
        return inside_room_or_depot(self.scene, points)
