"""A visibility graph whose edges know which objects block them.

The clutter changes as objects are removed, and the task planners ask for paths
in thousands of different worlds (the exact single-robot DP asks for every subset
of objects). Rebuilding a visibility graph per world is far too slow, so this
module builds *one* graph over every obstacle that can ever exist: each object's
inflated footprint and the parking spots of the other robots.
Every node carries a bit mask of the obstacles that cover it and every edge a mask
of the obstacles whose interior it crosses. The graph of a world with present
obstacles ``P`` is the subgraph whose masks do not meet ``P``; a Dijkstra on it
answers every trip from a robot's parking spot to the grasp poses of an object.

Only tangent edges are kept (the reduced visibility graph): a shortest path bends
only at obstacle vertices it wraps around, so an edge leaving a polygon vertex in
a direction that separates the vertex's two neighbours can never be on one. This
removes about 98 % of vertex pairs.

Obstacles are inflated by the robot's *planning radius* (its radius plus a
clearance margin) into polygons that circumscribe the Minkowski sum
(:func:`mrcr_ompl.geometry.inflate`). The walls, the exit gap and the depot come
from the configuration space of that radius.

The motion queries of :mod:`mrcr_ompl.coupled` ask for paths between arbitrary
points instead (:meth:`Roadmap.transit_path`): the two points join the same
graph as extra nodes for one Dijkstra. Such a roadmap may hold extra disc
obstacles (``extra_discs``, e.g. where the other robots of a query will stand),
with bits after the parking spots.

References: Lozano-Pérez and Wesley, "An algorithm for planning collision-free paths among polyhedral
obstacles", CACM 1979 (visibility graphs); the tangent graph is the reduced
visibility graph of Latombe, *Robot Motion Planning*, 1991, ch. 4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import Point, Polygon

from mrcr_ompl.geometry import (
    FreeSpace,
    circumscribed_radius,
    cross2,
    halfplanes,
    inflate,
    object_polygon,
    points_inside_convex,
    segments_enter_convex,
)
from mrcr_ompl.grasp import BasePose, GripperModel, TopGrasp, grasp_base_poses, top_grasps
from mrcr_ompl.scene import Scene

#: The widest obstacle set the bit masks hold (objects plus parked robots and extra discs).
MAX_OBSTACLES = 63

#: Wall clearance (m) beyond the true radius required on a robot's first leg.
START_CLEARANCE = 1e-3

# The default gripper, made once as a default argument would be (GripperModel is frozen).
_DEFAULT_GRIPPER = GripperModel()

_CORNER, _START, _SINK = 0, 1, 2


@dataclass(frozen=True)
class RoadmapSettings:
    """How conservatively the roadmap is built (metres).

    Attributes
    ----------
    clearance_margin
        Added to the robot radius for planning, so that filleted corners and
        timing may cut up to ``corner_tolerance`` into it and still clear.
    corner_tolerance
        How far a timed path may cut a polyline corner (see :mod:`mrcr_ompl.timing.planar`).
    standoff_extra
        Gap between a base pose's planning disc and the object's inflated polygon.
    """

    clearance_margin: float = 0.03
    corner_tolerance: float = 0.015
    standoff_extra: float = 0.01


@dataclass(frozen=True)
class RoadmapPath:
    """A shortest path from a robot's parking spot to a grasp pose.

    ``waypoints`` is the polyline (m, 2) in metres, ``length`` its length;
    ``conflicts`` the mask of obstacles that would invalidate it if present (the
    union of the masks of its nodes, edges and grasp); ``grasp`` names the base
    pose and the closing axis used.
    """

    robot_index: int
    object_index: int
    nodes: tuple[int, ...]
    waypoints: np.ndarray
    length: float
    conflicts: int
    base_pose: BasePose
    grasp: TopGrasp


@dataclass(frozen=True)
class TransitPath:
    """A shortest path between two arbitrary points (:meth:`Roadmap.transit_path`):
    the polyline ``waypoints`` (m, 2) in metres from the start to the goal, and its
    ``length`` in metres."""

    waypoints: np.ndarray
    length: float


class Roadmap:
    """The masked visibility graph for robots of one radius.

    Parameters
    ----------
    scene
        The scene; every object and every robot's parking spot is an obstacle bit:
        bit ``i`` for object ``i``, bit ``n + j`` for robot ``j``'s parking spot.
    radius
        Robot radius in metres (the graph is shared by robots of equal radius).
    settings
        Margins, see :class:`RoadmapSettings`.
    gripper
        Gripper geometry for the top grasps.
    extra_discs
        Shape (e, 3): further disc obstacles (x, y, radius in metres), bits
        ``n + m + e`` after the ``m`` parking spots; for motion queries, where
        other robots will stand (see :meth:`transit_path`). None: no more.
    """

    def __init__(self, scene: Scene, radius: float, settings: RoadmapSettings = RoadmapSettings(),
                 gripper: GripperModel = _DEFAULT_GRIPPER, extra_discs: np.ndarray | None = None) -> None:
        n_objects, n_robots = len(scene.objects), len(scene.robots)
        discs = np.zeros((0, 3)) if extra_discs is None else np.asarray(extra_discs, float).reshape(-1, 3)
        if n_objects + n_robots + len(discs) > MAX_OBSTACLES:
            raise ValueError(f"objects: {n_objects} objects, {n_robots} robots and {len(discs)} extra discs exceed "
                             f"the roadmap's {MAX_OBSTACLES} obstacle bits")
        self.scene = scene
        self.radius = radius
        self.settings = settings
        self.planning_radius = radius + settings.clearance_margin
        self.n_objects = n_objects
        self.free_space = FreeSpace(scene)
        self.configuration_space = self.free_space.configuration_space(self.planning_radius)
        self.grasps = top_grasps(scene, gripper)

        self.obstacles: list[Polygon] = [inflate(object_polygon(scene, i), self.planning_radius)
                                         for i in range(n_objects)]
        self.obstacles += [inflate(Point(robot.start[:2]), self.planning_radius + robot.radius)
                           for robot in scene.robots]
        #: Bit of the first extra disc.
        self.first_extra_bit = n_objects + n_robots
        self.obstacles += [inflate(Point(x, y), self.planning_radius + disc_radius) for x, y, disc_radius in discs]
        self._halfplanes = [halfplanes(polygon) for polygon in self.obstacles]
        self._build_nodes()
        self._build_edges()

    # -- construction ------------------------------------------------------------

    def _build_nodes(self) -> None:
        xy: list[np.ndarray] = []
        kind: list[int] = []
        owner: list[int] = []           # obstacle bit of a corner, object of a sink, robot of a start
        neighbours: list[np.ndarray] = []   # (2, 2): ring neighbours of a corner, for tangency

        def add_ring(ring: np.ndarray, owner_bit: int) -> None:
            for index in range(len(ring)):
                xy.append(ring[index])
                kind.append(_CORNER)
                owner.append(owner_bit)
                neighbours.append(np.stack([ring[index - 1], ring[(index + 1) % len(ring)]]))

        for bit, polygon in enumerate(self.obstacles):
            add_ring(np.asarray(polygon.exterior.coords)[:-1], bit)
        # Reflex vertices of the configuration space: the inflated ends of the walls
        # beside the exit gap, where paths into and out of the room bend.
        ring = np.asarray(shapely.orient_polygons(self.configuration_space).exterior.coords)[:-1]
        before, after = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
        turn = cross2(ring - before, after - ring)
        for index in np.flatnonzero(turn < -1e-12):
            xy.append(ring[index])
            kind.append(_CORNER)
            owner.append(-1)
            neighbours.append(np.stack([before[index], after[index]]))

        self.start_nodes: list[int] = []
        for robot_index, robot in enumerate(self.scene.robots):
            self.start_nodes.append(len(xy))
            xy.append(np.array(robot.start[:2], float))
            kind.append(_START)
            owner.append(robot_index)
            neighbours.append(np.full((2, 2), np.nan))

        self.sink_pose: list[BasePose] = []
        self.sink_grasp: list[TopGrasp] = []
        self.sinks_of_object: list[list[int]] = [[] for _ in range(self.n_objects)]
        # Base poses sit just outside the target's inflated polygon, and never
        # where the reach to the target would cross a wall.
        standoff = circumscribed_radius(self.planning_radius) - self.radius + self.settings.standoff_extra
        self.standoff = standoff
        sink_info: list[tuple[BasePose, TopGrasp]] = []
        for object_index in range(self.n_objects):
            for pose in grasp_base_poses(self.scene, object_index, standoff, self.radius):
                for grasp in self.grasps[object_index]:
                    if grasp.possible:
                        sink_info.append((pose, grasp))
        for pose, grasp in sink_info:
            self.sinks_of_object[pose.object_index].append(len(xy))
            self.sink_pose.append(pose)
            self.sink_grasp.append(grasp)
            xy.append(np.array(pose.xy, float))
            kind.append(_SINK)
            owner.append(pose.object_index)
            neighbours.append(np.full((2, 2), np.nan))

        self.node_xy = np.array(xy, float)
        self.node_kind = np.array(kind)
        self.node_owner = np.array(owner)
        self._neighbours = np.array(neighbours, float)
        self._first_sink = len(xy) - len(sink_info)

        cover = np.zeros(len(xy), dtype=np.uint64)
        for bit, (normals, offsets) in enumerate(self._halfplanes):
            inside = points_inside_convex(self.node_xy, normals, offsets)
            cover[inside] |= np.uint64(1 << bit)
        for sink_offset, (_, grasp) in enumerate(sink_info):
            cover[self._first_sink + sink_offset] |= np.uint64(grasp.conflicts)
        self.node_cover = cover
        space = self.configuration_space.buffer(1e-7)
        shapely.prepare(space)
        self.node_alive = shapely.contains_xy(space, self.node_xy[:, 0], self.node_xy[:, 1])
        self._space = space
        # A robot may be parked closer to a depot wall than the clearance margin.
        # Its first leg is a straight line followed exactly (timing only rounds
        # corners at interior waypoints), so it needs only the true radius.
        start_space = self.free_space.configuration_space(self.radius + START_CLEARANCE).buffer(1e-7)
        shapely.prepare(start_space)
        starts = self.node_kind == _START
        self.node_alive[starts] = shapely.contains_xy(start_space, self.node_xy[starts, 0], self.node_xy[starts, 1])
        self._start_space = start_space

    def _tangent(self, nodes: np.ndarray, towards: np.ndarray) -> np.ndarray:
        """Whether the line from corner ``nodes`` to points ``towards`` supports the
        corner's polygon (both ring neighbours on one side)."""
        origin = self.node_xy[nodes]
        direction = towards - origin
        side_previous = cross2(direction, self._neighbours[nodes, 0] - origin)
        side_next = cross2(direction, self._neighbours[nodes, 1] - origin)
        scale = np.linalg.norm(direction, axis=1) * 1e-9
        return side_previous * side_next >= -scale * scale

    def _build_edges(self) -> None:
        alive = self.node_alive
        corners = np.flatnonzero((self.node_kind == _CORNER) & alive)
        starts = np.flatnonzero((self.node_kind == _START) & alive)
        sinks = np.flatnonzero((self.node_kind == _SINK) & alive)

        first, second = np.triu_indices(len(corners), k=1)
        u, v = corners[first], corners[second]
        keep = self._tangent(u, self.node_xy[v]) & self._tangent(v, self.node_xy[u])
        pairs = [np.stack([u[keep], v[keep]], axis=1)]

        grid_start, grid_corner = np.meshgrid(np.concatenate([starts]), corners, indexing="ij")
        u, v = grid_start.ravel(), grid_corner.ravel()
        keep = self._tangent(v, self.node_xy[u])
        pairs.append(np.stack([u[keep], v[keep]], axis=1))

        grid_corner, grid_sink = np.meshgrid(corners, sinks, indexing="ij")
        u, v = grid_corner.ravel(), grid_sink.ravel()
        keep = self._tangent(u, self.node_xy[v])
        pairs.append(np.stack([u[keep], v[keep]], axis=1))

        grid_start, grid_sink = np.meshgrid(starts, sinks, indexing="ij")
        pairs.append(np.stack([grid_start.ravel(), grid_sink.ravel()], axis=1))

        pairs_array = np.concatenate(pairs).astype(np.int64)
        a, b = self.node_xy[pairs_array[:, 0]], self.node_xy[pairs_array[:, 1]]
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        from_start = self.node_kind[pairs_array[:, 0]] == _START
        inside = np.where(from_start, shapely.covers(self._start_space, lines), shapely.covers(self._space, lines))
        pairs_array, a, b = pairs_array[inside], a[inside], b[inside]

        blocked = self.node_cover[pairs_array[:, 0]] | self.node_cover[pairs_array[:, 1]] | self._crossed(a, b)

        lengths = np.linalg.norm(b - a, axis=1)
        is_corner_pair = (self.node_kind[pairs_array[:, 0]] == _CORNER) & (self.node_kind[pairs_array[:, 1]] == _CORNER)
        # Corner-corner edges are travelled both ways; the rest leave a start or end at a sink.
        source = np.concatenate([pairs_array[:, 0], pairs_array[is_corner_pair, 1]])
        target = np.concatenate([pairs_array[:, 1], pairs_array[is_corner_pair, 0]])
        masks = np.concatenate([blocked, blocked[is_corner_pair]])
        weights = np.concatenate([lengths, lengths[is_corner_pair]])
        into_sink = self.node_kind[target] == _SINK
        self._base_edges = (source[~into_sink], target[~into_sink], weights[~into_sink], masks[~into_sink])
        sink_edges = np.flatnonzero(into_sink)
        owner_of_target = self.node_owner[target[sink_edges]]
        self._sink_edges: list[tuple[np.ndarray, ...]] = []
        for object_index in range(self.n_objects):
            chosen = sink_edges[owner_of_target == object_index]
            self._sink_edges.append((source[chosen], target[chosen], weights[chosen], masks[chosen]))
        self._edge_mask = {(int(s), int(t)): int(m) for s, t, m in zip(source, target, masks)}
        self._query_edges: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        corner_edges = (self.node_kind[source] == _CORNER) & (self.node_kind[target] == _CORNER)
        self._corner_edges = (source[corner_edges], target[corner_edges], weights[corner_edges], masks[corner_edges])
        self.edge_count = int(len(source))

    def _crossed(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Mask (m,) of the obstacles whose interior each segment ``a`` -> ``b`` (m, 2) crosses."""
        blocked = np.zeros(len(a), dtype=np.uint64)
        lower, upper = np.minimum(a, b), np.maximum(a, b)
        for bit, polygon in enumerate(self.obstacles):
            xmin, ymin, xmax, ymax = polygon.bounds
            near = np.flatnonzero((lower[:, 0] < xmax) & (upper[:, 0] > xmin)
                                  & (lower[:, 1] < ymax) & (upper[:, 1] > ymin))
            if near.size == 0:
                continue
            normals, offsets = self._halfplanes[bit]
            crosses = segments_enter_convex(a[near], b[near], normals, offsets)
            blocked[near[crosses]] |= np.uint64(1 << bit)
        return blocked

    # -- queries ----------------------------------------------------------------

    def _edges_towards(self, object_index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The edges a query for ``object_index`` uses (all but other objects' grasp
        poses) as (source, target, length, mask), sorted by source; cached."""
        cached = self._query_edges.get(object_index)
        if cached is None:
            pieces = [self._base_edges, self._sink_edges[object_index]]
            source = np.concatenate([piece[0] for piece in pieces])
            order = np.argsort(source, kind="stable")
            cached = (source[order], np.concatenate([piece[1] for piece in pieces])[order].astype(np.int32),
                      np.concatenate([piece[2] for piece in pieces])[order],
                      np.concatenate([piece[3] for piece in pieces])[order])
            self._query_edges[object_index] = cached
        return cached

    def obstacle_bits_for(self, robot_index: int) -> int:
        """Mask of the parking spots a robot must avoid: every other robot's."""
        mask = 0
        for other in range(len(self.scene.robots)):
            if other != robot_index:
                mask |= 1 << (self.n_objects + other)
        return mask

    def start_alive(self, robot_index: int) -> bool:
        """Whether the robot's parking spot lies in the configuration space."""
        return bool(self.node_alive[self.start_nodes[robot_index]])

    def shortest_path(self, robot_index: int, object_index: int, present: int) -> RoadmapPath | None:
        """The shortest path from the robot's parking spot to a free grasp pose of
        ``object_index`` with the obstacles in mask ``present`` in the world.

        ``present`` should include the target object itself and the other robots'
        parking spots (:meth:`obstacle_bits_for`). Returns None when no grasp pose
        is reachable.
        """
        present_word = np.uint64(present)
        sinks = [sink for sink in self.sinks_of_object[object_index]
                 if self.node_alive[sink] and not int(self.node_cover[sink]) & present]
        if not sinks:
            return None
        source, target, weight, mask = self._edges_towards(object_index)
        usable = (mask & present_word) == 0
        size = len(self.node_xy)
        # The edges are sorted by source, so the CSR row pointers are a cumulative count.
        row_pointers = np.zeros(size + 1, dtype=np.int32)
        np.cumsum(np.bincount(source[usable], minlength=size), out=row_pointers[1:])
        graph = csr_matrix((weight[usable], target[usable], row_pointers), shape=(size, size))
        start = self.start_nodes[robot_index]
        distances, predecessors = dijkstra(graph, directed=True, indices=start, return_predecessors=True)
        sink_distances = distances[sinks]
        best = int(np.argmin(sink_distances))
        if not np.isfinite(sink_distances[best]):
            return None
        node = sinks[best]
        nodes = [node]
        while node != start:
            node = int(predecessors[node])
            nodes.append(node)
        nodes.reverse()
        conflicts = int(self.node_cover[nodes[-1]])
        for first, second in zip(nodes[:-1], nodes[1:]):
            conflicts |= self._edge_mask[(first, second)]
        sink_offset = nodes[-1] - self._first_sink
        return RoadmapPath(robot_index, object_index, tuple(nodes), self.node_xy[nodes].copy(),
                           float(sink_distances[best]), conflicts,
                           self.sink_pose[sink_offset], self.sink_grasp[sink_offset])

    def transit_path(self, start: np.ndarray, goal: np.ndarray, present: int) -> TransitPath | None:
        """The shortest path between two arbitrary points with the obstacles in mask
        ``present`` in the world (bit ``i``: object ``i``, bit ``n + j``: robot
        ``j`` parked at its start), for the motion queries of
        :mod:`mrcr_ompl.coupled`.

        ``start`` and ``goal`` (m) join the reduced visibility graph as extra nodes.
        Their legs keep the planning radius from the walls, except that a point
        closer to a wall than that (a parking spot beside a depot wall) is treated
        like a parking spot: its legs need only :data:`START_CLEARANCE` beyond the
        true radius. Neither point may lie in the inflated polygon of a present
        obstacle. Returns None when a point is excluded so or no path joins them.
        """
        ends = np.array([start, goal], float).reshape(2, 2)
        if not shapely.contains_xy(self._start_space, ends[:, 0], ends[:, 1]).all():
            return None
        tight = ~shapely.contains_xy(self._space, ends[:, 0], ends[:, 1])
        cover = np.zeros(2, dtype=np.uint64)
        for bit, (normals, offsets) in enumerate(self._halfplanes):
            cover[points_inside_convex(ends, normals, offsets)] |= np.uint64(1 << bit)
        if int(cover[0] | cover[1]) & present:
            return None
        if np.linalg.norm(ends[1] - ends[0]) <= 1e-12:
            return TransitPath(ends, 0.0)
        size = len(self.node_xy)
        start_node, goal_node = size, size + 1
        corners = np.flatnonzero((self.node_kind == _CORNER) & self.node_alive)
        # Legs leave a corner only along a tangent (see the module docstring).
        from_start = corners[self._tangent(corners, np.repeat(ends[:1], len(corners), axis=0))]
        to_goal = corners[self._tangent(corners, np.repeat(ends[1:], len(corners), axis=0))]
        source = np.concatenate([np.full(len(from_start), start_node), to_goal, [start_node]])
        target = np.concatenate([from_start, np.full(len(to_goal), goal_node), [goal_node]])
        end_cover = np.concatenate([np.full(len(from_start), cover[0]), np.full(len(to_goal), cover[1]),
                                    [cover[0] | cover[1]]])
        xy = np.vstack([self.node_xy, ends])
        a, b = xy[source], xy[target]
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        loose = np.concatenate([np.full(len(from_start), tight[0]), np.full(len(to_goal), tight[1]), [tight.any()]])
        inside = np.where(loose, shapely.covers(self._start_space, lines), shapely.covers(self._space, lines))
        masks = end_cover | self._crossed(a, b)
        masks[:-1] |= self.node_cover[np.concatenate([from_start, to_goal])]   # the last leg is start -> goal
        present_word = np.uint64(present)
        legs = inside & ((masks & present_word) == 0)
        base_source, base_target, base_weight, base_mask = self._corner_edges
        usable = (base_mask & present_word) == 0
        graph = csr_matrix((np.concatenate([base_weight[usable], np.linalg.norm(b - a, axis=1)[legs]]),
                            (np.concatenate([base_source[usable], source[legs]]),
                             np.concatenate([base_target[usable], target[legs]]))), shape=(size + 2, size + 2))
        distances, predecessors = dijkstra(graph, directed=True, indices=start_node, return_predecessors=True)
        if not np.isfinite(distances[goal_node]):
            return None
        nodes = [goal_node]
        while nodes[-1] != start_node:
            nodes.append(int(predecessors[nodes[-1]]))
        nodes.reverse()
        return TransitPath(xy[nodes].copy(), float(distances[goal_node]))
