"""World geometry: the free space of a scene and fast disc-versus-shape checks.

The free space is the workspace rectangle, the exit gap and the depot rectangle;
the walls are zero-thickness segments. A disc robot of radius r is
collision-free when its centre lies in the *configuration space* of that radius:
the free space eroded by r. Everything here is in metres.

Polygon inflation follows one rule: shapely's round buffers put their vertices *on*
the arc, so their chords cut inside the true Minkowski sum. Every inflated shape
here is buffered by ``r / cos(pi / (4 q))`` (q segments per quarter circle), which
makes the polygon circumscribe the disc sum: it over-approximates, never cuts in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
from shapely.geometry import LineString, MultiLineString, Polygon, box

from mrcr_ompl.scene import Scene

#: Extra distance (m) by which a robot relying on lookahead keeps off an object
#: another robot is about to lift, until it is lifted: the cost model times the
#: trips by it and the concurrent executor holds robots to it.
LOOKAHEAD_CLEARANCE = 0.02

#: Segments per quarter circle in inflated polygons: 16-gon corners, at most
#: 1 - cos(pi/12) = 3.4 % of the radius of over-approximation.
QUARTER_SEGMENTS = 3


#: Gap (m) two robots keep when they pass through the exit side by side.
SIDE_BY_SIDE_CLEARANCE = 0.1


def exit_capacity(scene: Scene) -> int:
    """How many robots (at least 1) pass through the exit gap side by side: discs
    of the widest radius, :data:`SIDE_BY_SIDE_CLEARANCE` apart. The ``vg-exit``
    model books the exit for this many, and vg-rvo's exit rule lets this many
    pass a robot that leaves."""
    widest = max((robot.radius for robot in scene.robots), default=0.0)
    return max(1, math.floor((scene.exit.width + SIDE_BY_SIDE_CLEARANCE) / (2 * widest + SIDE_BY_SIDE_CLEARANCE)))


@dataclass(frozen=True)
class ExitGap:
    """The exit gap of a scene as a frame: its midpoint ``origin`` (m), the unit
    vectors ``along`` the gap and ``inward`` (across it, into the room), and its
    ``half_width`` (m)."""

    origin: np.ndarray
    along: np.ndarray
    inward: np.ndarray
    half_width: float

    @classmethod
    def from_scene(cls, scene: Scene) -> ExitGap:
        (x0, y0), (x1, y1) = scene.exit_segment()
        along = np.array([x1 - x0, y1 - y0]) / scene.exit.width
        inward = {"south": (0.0, 1.0), "north": (0.0, -1.0), "west": (1.0, 0.0), "east": (-1.0, 0.0)}[scene.exit.side]
        return cls(np.array([(x0 + x1) / 2, (y0 + y1) / 2]), along, np.array(inward), scene.exit.width / 2)

    def contains(self, points: np.ndarray, radius: float, depth: float) -> np.ndarray:
        """Whether a disc of ``radius`` (m) centred at each of ``points`` (n, 2) is
        in the exit: its centre within ``radius + depth`` of the gap's line, and
        within ``radius`` of the gap's span along it."""
        relative = points - self.origin
        return ((np.abs(relative @ self.inward) <= radius + depth)
                & (np.abs(relative @ self.along) <= self.half_width + radius))


def inside_room_or_depot(scene: Scene, points: np.ndarray) -> np.ndarray:
    """Whether points (n, 2) lie in the workspace or the depot rectangle (m)."""
    x, y = points[:, 0], points[:, 1]
    width, height = scene.workspace.width, scene.workspace.height
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    return (((x >= 0) & (x <= width) & (y >= 0) & (y <= height))
            | ((x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)))


def circumscribed_radius(radius: float, quarter_segments: int = QUARTER_SEGMENTS) -> float:
    """Buffer distance whose polygonal arcs enclose a true arc of ``radius`` (metres)."""
    return radius / math.cos(math.pi / (4 * quarter_segments))


def inflate(geometry: shapely.Geometry, radius: float) -> Polygon:
    """Minkowski sum of ``geometry`` with a disc of ``radius``, over-approximated by a
    polygon that circumscribes it (see the module docstring)."""
    return geometry.buffer(circumscribed_radius(radius), quad_segs=QUARTER_SEGMENTS)


def object_polygon(scene: Scene, index: int) -> Polygon:
    """Footprint of object ``index`` as a shapely polygon (counter-clockwise)."""
    return Polygon(scene.objects[index].corners())


def wall_segments(scene: Scene) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The walls as zero-thickness segments: the four room walls without the exit gap
    and the depot's three outer walls (metres)."""
    width, height = scene.workspace.width, scene.workspace.height
    (gx0, gy0), (gx1, gy1) = scene.exit_segment()
    side = scene.exit.side
    room = {
        "south": ((0.0, 0.0), (width, 0.0)),
        "north": ((0.0, height), (width, height)),
        "west": ((0.0, 0.0), (0.0, height)),
        "east": ((width, 0.0), (width, height)),
    }
    segments = []
    for wall_side, (start, end) in room.items():
        if wall_side == side:
            segments.append((start, (gx0, gy0)))
            segments.append(((gx1, gy1), end))
        else:
            segments.append((start, end))
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    depot_corners = {
        "south": [(xmin, 0.0), (xmin, ymin), (xmax, ymin), (xmax, 0.0)],
        "north": [(xmin, height), (xmin, ymax), (xmax, ymax), (xmax, height)],
        "west": [(0.0, ymin), (xmin, ymin), (xmin, ymax), (0.0, ymax)],
        "east": [(width, ymin), (xmax, ymin), (xmax, ymax), (width, ymax)],
    }[side]
    segments += list(zip(depot_corners[:-1], depot_corners[1:]))
    return [segment for segment in segments if math.dist(*segment) > 0.0]


@dataclass(frozen=True)
class FreeSpace:
    """The region robots may occupy, and its configuration spaces per radius.

    Parameters
    ----------
    scene
        The scene whose room, exit gap and depot make the free space.
    """

    scene: Scene

    @cached_property
    def region(self) -> Polygon:
        """Workspace and depot rectangles joined (walls not yet cut in)."""
        width, height = self.scene.workspace.width, self.scene.workspace.height
        return shapely.union(box(0.0, 0.0, width, height), box(*self.scene.depot_bounds())).buffer(0)

    @cached_property
    def walls(self) -> MultiLineString:
        """All walls as one multi-line (zero thickness)."""
        return MultiLineString([LineString(segment) for segment in wall_segments(self.scene)])

    @cached_property
    def wall_array(self) -> np.ndarray:
        """The walls as an (m, 2, 2) array of segment end points."""
        return np.array(wall_segments(self.scene), dtype=float)

    def configuration_space(self, radius: float) -> Polygon:
        """Where the centre of a disc of ``radius`` (metres) may be: the region less
        an inflated band around every wall. The largest connected piece that touches
        the depot is returned (the part robots can actually use)."""
        space = self.region.difference(inflate(self.walls, radius))
        if space.geom_type == "Polygon":
            return space
        depot = box(*self.scene.depot_bounds())
        pieces = sorted(space.geoms, key=lambda piece: -piece.intersection(depot).area)
        return pieces[0]

    def contains_discs(self, centres: np.ndarray, radius: float, tolerance: float = 1e-9) -> np.ndarray:
        """Boolean mask of disc centres (m, 2) whose disc of ``radius`` lies in free space."""
        centres = np.atleast_2d(np.asarray(centres, float))
        inside = shapely.contains_xy(self.region.buffer(tolerance), centres[:, 0], centres[:, 1])
        clearance = point_segment_distances(centres, self.wall_array).min(axis=1)
        return inside & (clearance >= radius - tolerance)


def point_segment_distances(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distances (m, s) from each of m points to each of s segments (s, 2, 2)."""
    start, end = segments[:, 0, :], segments[:, 1, :]
    direction = end - start
    length_sq = np.maximum((direction ** 2).sum(axis=1), 1e-300)
    relative = points[:, None, :] - start[None, :, :]
    fraction = np.clip((relative * direction[None]).sum(axis=2) / length_sq, 0.0, 1.0)
    closest = start[None] + fraction[..., None] * direction[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=2)


def point_rectangle_distances(points: np.ndarray, centres: np.ndarray, yaws: np.ndarray,
                              half_extents: np.ndarray) -> np.ndarray:
    """Distances (m, n) from m points to n oriented rectangles; 0 inside.

    The point is expressed in each rectangle's frame, where the distance to an
    axis-aligned box of half extents (a, b) is ``|max(|p| - (a, b), 0)|``.
    """
    points = np.atleast_2d(points)
    cos, sin = np.cos(yaws), np.sin(yaws)
    dx = points[:, None, 0] - centres[None, :, 0]
    dy = points[:, None, 1] - centres[None, :, 1]
    local_x = np.abs(cos * dx + sin * dy) - half_extents[:, 0]
    local_y = np.abs(-sin * dx + cos * dy) - half_extents[:, 1]
    return np.hypot(np.maximum(local_x, 0.0), np.maximum(local_y, 0.0))


@dataclass(frozen=True)
class ObjectArrays:
    """The scene's objects as arrays, for vectorized checks (metres, radians)."""

    centres: np.ndarray
    yaws: np.ndarray
    half_extents: np.ndarray
    heights: np.ndarray

    @classmethod
    def from_scene(cls, scene: Scene) -> ObjectArrays:
        objects = scene.objects
        return cls(
            centres=np.array([[o.x, o.y] for o in objects], float).reshape(-1, 2),
            yaws=np.array([o.yaw for o in objects], float),
            half_extents=np.array([[o.length / 2, o.width / 2] for o in objects], float).reshape(-1, 2),
            heights=np.array([o.height for o in objects], float),
        )

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Distances (m, n) from points to every object footprint (0 inside)."""
        return point_rectangle_distances(points, self.centres, self.yaws, self.half_extents)


def cross2(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """z-component of the cross product of planar vectors (..., 2)."""
    return first[..., 0] * second[..., 1] - first[..., 1] * second[..., 0]


def halfplanes(polygon: Polygon, shrink: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """A convex polygon as outward unit normals (e, 2) and offsets (e,), shrunk by
    ``shrink`` metres so that touching its boundary does not count as entering."""
    ring = np.asarray(shapely.orient_polygons(polygon).exterior.coords)[:-1]
    edges = np.roll(ring, -1, axis=0) - ring
    keep = np.linalg.norm(edges, axis=1) > 1e-12
    ring, edges = ring[keep], edges[keep]
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = (normals * ring).sum(axis=1) - shrink
    return normals, offsets


def segments_enter_convex(starts: np.ndarray, ends: np.ndarray, normals: np.ndarray,
                          offsets: np.ndarray) -> np.ndarray:
    """Which segments (m) pass through the interior of one convex polygon.

    Liang-Barsky clipping of p(t) = a + t (b - a), t in [0, 1], against the
    half-planes n . p <= c: the segment meets the interior when the entering
    parameter stays below the leaving one.
    """
    direction = ends - starts
    numerator = offsets[None, :] - starts @ normals.T          # c - n.a
    denominator = direction @ normals.T                       # n.d
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = numerator / denominator
    entering = np.where(denominator < 0, ratio, -np.inf).max(axis=1)
    leaving = np.where(denominator > 0, ratio, np.inf).min(axis=1)
    parallel_outside = ((denominator == 0) & (numerator <= 0)).any(axis=1)
    return (np.maximum(entering, 0.0) < np.minimum(leaving, 1.0)) & ~parallel_outside


def points_inside_convex(points: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Which points lie strictly inside a convex polygon given as half-planes."""
    return (points @ normals.T < offsets[None, :]).all(axis=1)


def polyline_prefix(points: np.ndarray, length: float) -> np.ndarray:
    """The first ``length`` metres (m) of a polyline (k, 2), cut inside the segment
    that passes ``length``; at least two points (one repeated for a single point)."""
    pieces, travelled = [points[0]], 0.0
    for point in points[1:]:
        step = planar_length(point - pieces[-1])
        if travelled + step > length and step > 0.0:
            pieces.append(pieces[-1] + (point - pieces[-1]) * (length - travelled) / step)
            break
        pieces.append(point)
        travelled += step
    if len(pieces) == 1:
        pieces.append(pieces[0])
    return np.array(pieces)


# -- exact distances of straight-line motions (broadcast over leading axes) ------

def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) from points p to segments ab, broadcast over leading axes.

    Written per coordinate: the hot loops (the vg-rvo safety layer, the coupled
    planners' motion checks) call it on small arrays, where numpy's reductions
    cost more than the arithmetic; the results are the same to the last bit."""
    ax, ay = a[..., 0], a[..., 1]
    abx, aby = b[..., 0] - ax, b[..., 1] - ay
    px, py = p[..., 0], p[..., 1]
    length_sq = abx * abx + aby * aby
    s = ((px - ax) * abx + (py - ay) * aby) / np.where(length_sq > 0.0, length_sq, 1.0)
    s = np.minimum(np.maximum(s, 0.0), 1.0)
    ox, oy = px - (ax + s * abx), py - (ay + s * aby)
    return np.sqrt(ox * ox + oy * oy)


def segment_segment_distance(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Distance (m) between segments a0a1 and b0b1, broadcast over leading axes.

    Disjoint segments attain their distance at an end point of one of them, so
    four point-segment distances suffice unless they cross properly.
    """
    distance = np.minimum(
        np.minimum(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
        np.minimum(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)),
    )
    u, v = a1 - a0, b1 - b0
    crosses = (cross2(u, b0 - a0) * cross2(u, b1 - a0) < 0.0) & (cross2(v, a0 - b0) * cross2(v, a1 - b0) < 0.0)
    return np.where(crosses, 0.0, distance)


def segment_box_distance(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance (m) from segments ab, given in a box's frame, to the axis-aligned
    box [-hx, hx] x [-hy, hy] (0 when they meet); broadcast over leading axes.

    Outside the box the distance is attained at an end point of the segment or at
    a corner of the box; a crossing is found by Liang-Barsky slab clipping.
    """
    outside_a = np.maximum(np.abs(a) - half, 0.0)
    outside_b = np.maximum(np.abs(b) - half, 0.0)
    distance = np.minimum(np.sqrt(outside_a[..., 0] ** 2 + outside_a[..., 1] ** 2),
                          np.sqrt(outside_b[..., 0] ** 2 + outside_b[..., 1] ** 2))
    signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    for sign in signs:
        distance = np.minimum(distance, point_segment_distance(sign * half, a, b))
    direction = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        t_low = (-half - a) / direction
        t_high = (half - a) / direction
    t_enter = np.where(direction == 0.0, np.where(np.abs(a) <= half, -np.inf, np.inf), np.minimum(t_low, t_high))
    t_leave = np.where(direction == 0.0, np.where(np.abs(a) <= half, np.inf, -np.inf), np.maximum(t_low, t_high))
    enter = np.maximum(np.max(t_enter, axis=-1), 0.0)
    leave = np.minimum(np.min(t_leave, axis=-1), 1.0)
    return np.where(enter <= leave, 0.0, distance)


def segment_rectangle_distances(a: np.ndarray, b: np.ndarray, objects: ObjectArrays,
                              indices: np.ndarray) -> np.ndarray:
    """Distances (m, len(indices)) from segments ab (m, 2) to object footprints."""
    centres = objects.centres[indices]
    cos, sin = np.cos(objects.yaws[indices]), np.sin(objects.yaws[indices])

    def local(points: np.ndarray) -> np.ndarray:
        dx = points[:, None, 0] - centres[None, :, 0]
        dy = points[:, None, 1] - centres[None, :, 1]
        return np.stack([cos * dx + sin * dy, -sin * dx + cos * dy], axis=-1)

    return segment_box_distance(local(a), local(b), objects.half_extents[indices][None, :, :])


# -- the same distances for one pair, in Python floats ---------------------------
#
# The vg-rvo executor asks these questions thousands of times per simulated
# second about a handful of segments at a time, where numpy's cost per call is
# most of the time. Each function below does the operations of its vectorized
# twin above, in the same order, on floats: IEEE arithmetic rounds them alike, so
# the answers are the same to the last bit (tests/test_geometry.py checks it).


def planar_length(vector: np.ndarray) -> float:
    """Length (m) of a planar vector (2,): the value of ``np.linalg.norm`` on it
    (the square root of x * x + y * y), without its cost per call."""
    x, y = vector.tolist()
    return math.sqrt(x * x + y * y)


def point_segment_gap(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Distance (m) from point p to segment ab: :func:`point_segment_distance` for one pair."""
    abx, aby = bx - ax, by - ay
    length_sq = abx * abx + aby * aby
    s = ((px - ax) * abx + (py - ay) * aby) / (length_sq if length_sq > 0.0 else 1.0)
    s = min(max(s, 0.0), 1.0)
    ox, oy = px - (ax + s * abx), py - (ay + s * aby)
    return math.sqrt(ox * ox + oy * oy)


def point_footprint_gap(px: float, py: float, cx: float, cy: float, cos: float, sin: float, hx: float,
                        hy: float) -> float:
    """Distance (m) from point p to an object footprint (centre c, the cosine and
    sine of its yaw, half extents h; 0 inside): :func:`point_rectangle_distances`
    for one pair."""
    dx, dy = px - cx, py - cy
    local_x = abs(cos * dx + sin * dy) - hx
    local_y = abs(-sin * dx + cos * dy) - hy
    return float(np.hypot(max(local_x, 0.0), max(local_y, 0.0)))


def segment_segment_gap(a0x: float, a0y: float, a1x: float, a1y: float,
                        b0x: float, b0y: float, b1x: float, b1y: float) -> float:
    """Distance (m) between segments a0a1 and b0b1: :func:`segment_segment_distance` for one pair."""
    from_a = min(point_segment_gap(a0x, a0y, b0x, b0y, b1x, b1y), point_segment_gap(a1x, a1y, b0x, b0y, b1x, b1y))
    from_b = min(point_segment_gap(b0x, b0y, a0x, a0y, a1x, a1y), point_segment_gap(b1x, b1y, a0x, a0y, a1x, a1y))
    distance = min(from_a, from_b)
    ux, uy, vx, vy = a1x - a0x, a1y - a0y, b1x - b0x, b1y - b0y
    crosses = ((ux * (b0y - a0y) - uy * (b0x - a0x)) * (ux * (b1y - a0y) - uy * (b1x - a0x)) < 0.0
               and (vx * (a0y - b0y) - vy * (a0x - b0x)) * (vx * (a1y - b0y) - vy * (a1x - b0x)) < 0.0)
    return 0.0 if crosses else distance


def _slab(start: float, end: float, half: float) -> tuple[float, float]:
    """Entry and exit parameters of segment start..end (one coordinate, box frame)
    through the slab [-half, half], as :func:`segment_box_distance` clips them."""
    direction = end - start
    if direction == 0.0:
        inside = abs(start) <= half
        return (-math.inf, math.inf) if inside else (math.inf, -math.inf)
    low, high = (-half - start) / direction, (half - start) / direction
    return min(low, high), max(low, high)


def segment_box_gap(ax: float, ay: float, bx: float, by: float, hx: float, hy: float) -> float:
    """Distance (m) from segment ab, in a box's frame, to the box [-hx, hx] x [-hy, hy]:
    :func:`segment_box_distance` for one pair."""
    oax, oay = max(abs(ax) - hx, 0.0), max(abs(ay) - hy, 0.0)
    obx, oby = max(abs(bx) - hx, 0.0), max(abs(by) - hy, 0.0)
    distance = min(math.sqrt(oax * oax + oay * oay), math.sqrt(obx * obx + oby * oby))
    for cx, cy in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)):
        distance = min(distance, point_segment_gap(cx, cy, ax, ay, bx, by))
    enter_x, leave_x = _slab(ax, bx, hx)
    enter_y, leave_y = _slab(ay, by, hy)
    enter, leave = max(max(enter_x, enter_y), 0.0), min(min(leave_x, leave_y), 1.0)
    return 0.0 if enter <= leave else distance


def segment_footprint_gap(px: float, py: float, tx: float, ty: float, cx: float, cy: float, cos: float, sin: float,
                          hx: float, hy: float) -> float:
    """Distance (m) from segment p..t to an object footprint (centre c, the cosine
    and sine of its yaw, half extents h):
    :func:`segment_rectangle_distances` for one pair."""
    pdx, pdy, tdx, tdy = px - cx, py - cy, tx - cx, ty - cy
    return segment_box_gap(cos * pdx + sin * pdy, -sin * pdx + cos * pdy, cos * tdx + sin * tdy,
                           -sin * tdx + cos * tdy, hx, hy)


#: Slack (m) of the bounding-box tests below: a pair whose boxes are farther apart
#: than the distance asked plus this is decided without computing its distance,
#: with room for the rounding of the distance that would have been computed.
BOX_TEST_SLACK = 1e-9


def segments_closer_than(a0x: float, a0y: float, a1x: float, a1y: float,
                         b0x: float, b0y: float, b1x: float, b1y: float, distance: float) -> bool:
    """Whether :func:`segment_segment_gap` of the two segments is below
    ``distance`` (m); pairs whose bounding boxes are apart by more are answered
    without it."""
    reach = distance + BOX_TEST_SLACK
    if (min(a0x, a1x) - max(b0x, b1x) > reach or min(b0x, b1x) - max(a0x, a1x) > reach
            or min(a0y, a1y) - max(b0y, b1y) > reach or min(b0y, b1y) - max(a0y, a1y) > reach):
        return False
    return segment_segment_gap(a0x, a0y, a1x, a1y, b0x, b0y, b1x, b1y) < distance


def segment_footprint_closer_than(px: float, py: float, tx: float, ty: float, cx: float, cy: float, cos: float,
                                  sin: float, hx: float, hy: float, radius: float, distance: float) -> bool:
    """Whether :func:`segment_footprint_gap` of segment p..t and the footprint is
    below ``distance`` (m); ``radius`` (m) is that of a disc about the centre
    that holds the footprint, whose bounding box answers pairs far apart."""
    reach = distance + radius + BOX_TEST_SLACK
    if (min(px, tx) - cx > reach or cx - max(px, tx) > reach or min(py, ty) - cy > reach
            or cy - max(py, ty) > reach):
        return False
    return segment_footprint_gap(px, py, tx, ty, cx, cy, cos, sin, hx, hy) < distance
