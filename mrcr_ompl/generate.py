"""Scene generators: paper-style clutter and scattered scenes and hand-made structures.

The random generators follow the experiments of Tang, Han and Yu, "Computing
High-Quality Clutter Removal Solutions for Multiple Robots" (IROS 2020): *clutter*
scenes sample the objects close together in one or two clusters, so inner objects
are blocked until outer ones are gone; *scattered* scenes disperse them with gaps a
robot can drive through. The paper gives no dimensions; ours are youBot-like
(the youBot base is 580 x 380 mm, about 0.35 m circumscribed): disc robots of
radius 0.35 m, a 5 m x 5 m room for up to 15 objects, an exit of 1.5 robot
diameters for k <= 2 that is widened so two robots pass side by side for k >= 3.

Layouts are drawn in an *exit frame*: ``u`` runs along the exit wall and ``v``
points from that wall into the room. The frame is mapped onto the world by a
rotation through a multiple of 90 degrees, so one seed yields the same layout,
rotated, whichever wall holds the exit (for a square room). All checks are made on
the world coordinates after rounding, so what is written is what was checked.

All lengths are in metres, times in seconds, angles in radians.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from mrcr_ompl.scene import SCENE_FORMAT, Scene, WallSide

logger = logging.getLogger(__name__)

SceneKind = Literal["clutter", "scattered"]

#: The four walls an exit can be on, in the order :func:`exits_on_each_wall` uses.
EXIT_SIDES: tuple[WallSide, ...] = ("south", "north", "west", "east")

#: Object footprint and height ranges in metres. The width stays below the 0.20 m
#: opening of a two-finger gripper so that it can always close across it.
OBJECT_LENGTH_RANGE = (0.20, 0.40)
OBJECT_WIDTH_RANGE = (0.08, 0.18)
OBJECT_HEIGHT_RANGE = (0.05, 0.30)

#: Smallest distance from an object's footprint to a room wall, in metres.
WALL_MARGIN = 0.05
#: Smallest gap between two object footprints in clutter scenes, in metres.
CLUTTER_MIN_GAP = 0.02
#: In clutter scenes every new object lies within this fraction of a robot diameter
#: of its nearest cluster neighbour (0.65 * 0.7 m = 0.455 m for the youBot), so
#: gaps inside a cluster are too narrow for a robot.
CLUTTER_NEIGHBOUR_GAP_FRACTION = 0.65
#: In scattered scenes footprints keep a robot diameter plus this much apart (m).
SCATTERED_GAP_MARGIN = 0.10
#: Clutter clusters stay in the far part of the room: footprints keep this fraction
#: of the room depth (measured from the exit wall) free.
CLUTTER_NEAR_FRACTION = 0.35

#: Gap between neighbouring parked robots and between a robot and the depot walls (m).
ROBOT_SPACING = 0.10
DEPOT_WALL_CLEARANCE = 0.02

#: Rounding of written coordinates: 0.1 mm and 0.1 mrad.
_DECIMALS = 4
#: Candidate poses drawn and checked at once; draws stay deterministic per seed.
_BATCH = 64
_BATCHES_PER_OBJECT = 40
_MAX_LAYOUT_ATTEMPTS = 30


@dataclass(frozen=True)
class RobotModel:
    """Parameters shared by all generated robots (youBot-like by default).

    Attributes
    ----------
    radius : float
        Disc radius in metres (the youBot base, 580 x 380 mm, has a circumscribed
        radius of about 0.35 m).
    max_speed : float
        Speed limit in m/s.
    max_accel : float
        Acceleration limit in m/s^2.
    max_jerk : float
        Jerk limit in m/s^3.
    max_yaw_rate : float
        Yaw rate limit in rad/s.
    reach : float
        How far beyond its disc the robot can grasp, in metres.
    """

    radius: float = 0.35
    max_speed: float = 0.8
    max_accel: float = 1.0
    max_jerk: float = 5.0
    max_yaw_rate: float = 1.5
    reach: float = 0.25

    @property
    def diameter(self) -> float:
        """Disc diameter in metres."""
        return 2.0 * self.radius


YOUBOT = RobotModel()


# -- sizes that follow from the robots and the object count -------------------------


def default_room_side(objects: int) -> float:
    """Side of the square room in metres for ``objects`` objects.

    5 m up to 15 objects (the paper's experiment scale), 6 m up to 20 and 7 m up to 25, so that
    scattered scenes, whose objects keep a robot diameter apart, still fit; beyond
    that the side grows with the square root of the count.
    """
    if objects <= 15:
        return 5.0
    if objects <= 20:
        return 6.0
    if objects <= 25:
        return 7.0
    return float(math.ceil(1.4 * math.sqrt(objects)))


def default_exit_width(robots: int, robot: RobotModel = YOUBOT) -> float:
    """Exit width in metres: 1.5 robot diameters for one or two robots (1.05 m for
    the youBot), else wide enough for two robots side by side with 0.3 m to spare
    (1.7 m)."""
    if robots <= 2:
        return round(1.5 * robot.diameter, _DECIMALS)
    return round(max(4.0 * robot.radius + 0.3, 1.5 * robot.diameter), _DECIMALS)


def depot_layout(robots: int, exit_width: float, wall_length: float,
                 robot: RobotModel = YOUBOT) -> tuple[float, float, int]:
    """Depot size and the number of parking rows.

    Robots park along the depot's back wall (the side away from the exit) with
    :data:`ROBOT_SPACING` between neighbouring discs and at least
    :data:`DEPOT_WALL_CLEARANCE` to the walls. In front of the parked row the depot
    keeps a lane of ``2 * radius + 0.33`` m so that a robot can drive sideways past
    the parked ones with clearance: one row gives a depth of ``4 * radius + 0.35``
    (1.75 m for the youBot). The width is at least ``exit_width + 0.6`` and never
    more than the wall; robots that do not fit in one row go into further rows.

    Parameters
    ----------
    robots : int
        Number of robots k.
    exit_width : float
        Exit gap in metres.
    wall_length : float
        Length of the exit wall in metres.
    robot : RobotModel
        Robot dimensions.

    Returns
    -------
    tuple of (float, float, int)
        Depot width along the wall (m), depth away from it (m), number of rows.
    """
    pitch = robot.diameter + ROBOT_SPACING
    per_row_max = max(1, int((wall_length - ROBOT_SPACING + 1e-9) // pitch))
    rows = math.ceil(robots / per_row_max)
    per_row = math.ceil(robots / rows)
    width = max(exit_width + 0.6, per_row * pitch + ROBOT_SPACING)
    width = min(width, wall_length)
    lane = robot.diameter + 0.33
    depth = DEPOT_WALL_CLEARANCE + rows * robot.diameter + (rows - 1) * ROBOT_SPACING + lane
    return round(width, _DECIMALS), round(depth, _DECIMALS), rows


# -- the exit frame -----------------------------------------------------------------


_YAW_OFFSET: dict[str, float] = {"south": 0.0, "north": math.pi, "west": -math.pi / 2, "east": math.pi / 2}


@dataclass(frozen=True)
class _ExitFrame:
    """Maps exit-frame coordinates (u along the exit wall, v into the room) to the
    world by a rotation through a multiple of 90 degrees."""

    side: WallSide
    width: float
    height: float

    @property
    def along(self) -> float:
        return self.width if self.side in ("south", "north") else self.height

    @property
    def depth(self) -> float:
        return self.height if self.side in ("south", "north") else self.width

    def to_world(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.side == "south":
            return u, v
        if self.side == "north":
            return self.width - u, self.height - v
        if self.side == "west":
            return v, self.height - u
        return self.width - v, u

    def world_yaw(self, yaw: np.ndarray) -> np.ndarray:
        return _wrap_angle(yaw + _YAW_OFFSET[self.side])

    def rectangle_to_world(self, u_low: float, v_low: float, u_high: float, v_high: float) -> np.ndarray:
        """An exit-frame axis-aligned rectangle as world corners, shape (4, 2)."""
        x, y = self.to_world(np.array([u_low, u_high, u_high, u_low]), np.array([v_low, v_low, v_high, v_high]))
        return np.stack([x, y], axis=1)


def _wrap_angle(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


# -- footprint geometry -------------------------------------------------------------


def footprint_corners(x: float | np.ndarray, y: float | np.ndarray, yaw: float | np.ndarray,
                      length: float | np.ndarray, width: float | np.ndarray) -> np.ndarray:
    """Corners of oriented rectangles, counter-clockwise, shape (m, 4, 2), metres.
    Each argument is a number or an array (m,); they are broadcast together.

    Same corner order as :meth:`mrcr_ompl.scene.SceneObject.corners`.
    """
    x, y, yaw, length, width = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, float))
                                                     for a in (x, y, yaw, length, width)))
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    local = signs[None] * np.stack([length / 2, width / 2], axis=1)[:, None, :]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    corner_x = local[..., 0] * c - local[..., 1] * s + x[:, None]
    corner_y = local[..., 0] * s + local[..., 1] * c + y[:, None]
    return np.stack([corner_x, corner_y], axis=2)


def footprint_gaps(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Euclidean distances between convex quadrilaterals, 0 where they intersect.

    Parameters
    ----------
    first : numpy.ndarray
        Corners, shape (a, 4, 2), in metres.
    second : numpy.ndarray
        Corners, shape (b, 4, 2), in metres.

    Returns
    -------
    numpy.ndarray
        Shape (a, b): the gap between ``first[i]`` and ``second[j]`` in metres.
    """
    rows, columns = np.meshgrid(np.arange(len(first)), np.arange(len(second)), indexing="ij")
    return _paired_gaps(first[rows.ravel()], second[columns.ravel()]).reshape(len(first), len(second))


def _paired_gaps(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Gap between first[i] and second[i] for every i, shape (p,), metres.

    Overlap is decided by the separating-axis theorem on the edge normals of both
    polygons; the distance between two disjoint convex polygons is attained between
    a vertex of one and an edge of the other, so the minimum over all vertex-edge
    pairs in both directions is exact.
    """
    if len(first) == 0:
        return np.zeros(0)
    axes = np.concatenate([_edge_normals(first), _edge_normals(second)], axis=1)  # (p, 8, 2)
    projected_first = np.einsum("pid,pkd->pki", first, axes)
    projected_second = np.einsum("pid,pkd->pki", second, axes)
    separated = ((projected_first.max(-1) < projected_second.min(-1))
                 | (projected_second.max(-1) < projected_first.min(-1))).any(-1)
    distance = np.minimum(_vertex_edge_distance(first, second), _vertex_edge_distance(second, first))
    return np.where(separated, distance, 0.0)


def _edge_normals(polygons: np.ndarray) -> np.ndarray:
    edges = np.roll(polygons, -1, axis=1) - polygons
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    return normals / np.linalg.norm(normals, axis=-1, keepdims=True)


def _vertex_edge_distance(points: np.ndarray, polygons: np.ndarray) -> np.ndarray:
    """Smallest distance from any vertex of points[i] to any edge of polygons[i]."""
    edges = np.roll(polygons, -1, axis=1) - polygons  # (p, 4, 2)
    relative = points[:, :, None, :] - polygons[:, None, :, :]  # (p, vertex, edge, 2)
    along = np.einsum("pved,ped->pve", relative, edges) / np.einsum("ped,ped->pe", edges, edges)[:, None, :]
    along = np.clip(along, 0.0, 1.0)
    offset = relative - along[..., None] * edges[:, None]
    return np.sqrt(np.einsum("pved,pved->pve", offset, offset)).min(axis=(1, 2))


def _gaps_up_to(corners: np.ndarray, placed: np.ndarray, limit: float) -> np.ndarray:
    """Footprint gaps (c, m) between candidates and placed objects, exact where the
    gap is below ``limit``; elsewhere a lower bound that is at least ``limit``.

    The bound is the centre distance minus both circumradii; only pairs it cannot
    decide get the exact test, which keeps sampling fast in large rooms.
    """
    centres_c, centres_p = corners.mean(axis=1), placed.mean(axis=1)
    radii_c = np.linalg.norm(corners[:, 0] - centres_c, axis=1)
    radii_p = np.linalg.norm(placed[:, 0] - centres_p, axis=1)
    bound = (np.linalg.norm(centres_c[:, None] - centres_p[None], axis=2)
             - radii_c[:, None] - radii_p[None])
    gaps = np.maximum(bound, 0.0)
    close = np.nonzero(bound < limit)
    gaps[close] = _paired_gaps(corners[close[0]], placed[close[1]])
    return gaps


def _inside_room(corners: np.ndarray, width: float, height: float, margin: float) -> np.ndarray:
    low, high = corners.min(axis=1), corners.max(axis=1)
    return ((low[:, 0] >= margin) & (low[:, 1] >= margin)
            & (high[:, 0] <= width - margin) & (high[:, 1] <= height - margin))


# -- building scenes ----------------------------------------------------------------


def build_scene(name: str, workspace: tuple[float, float], robots: int, objects: Sequence[dict[str, Any]], *,
                exit_side: WallSide = "south", exit_width: float | None = None,
                exit_center: float | None = None, robot: RobotModel = YOUBOT) -> Scene:
    """Assemble and validate a scene with the standard exit, depot and parked robots.

    Parameters
    ----------
    name : str
        Scene name.
    workspace : tuple of float
        Room width (x) and height (y) in metres.
    robots : int
        Number of robots; named r1..rk.
    objects : sequence of dict
        Object entries as in the scene file (name, x, y, yaw, length, width, height).
    exit_side : {"south", "north", "west", "east"}
        Wall that holds the exit.
    exit_width : float, optional
        Exit gap in metres; :func:`default_exit_width` when omitted.
    exit_center : float, optional
        Exit centre along its wall in metres; the middle of the wall when omitted.
    robot : RobotModel
        Dimensions and limits of every robot.

    Returns
    -------
    Scene
        The validated scene; :class:`mrcr_ompl.scene.SceneError` if it is invalid.

    Notes
    -----
    Robots park in one row (more if they do not fit) along the depot's back wall,
    evenly spaced over the depot width, each facing the exit centre.
    """
    if robots < 1:
        raise ValueError(f"robots must be at least 1, got {robots}")
    width, height = workspace
    frame = _ExitFrame(exit_side, width, height)
    if exit_width is None:
        exit_width = default_exit_width(robots, robot)
    if exit_center is None:
        exit_center = frame.along / 2
    depot_width, depot_depth, rows = depot_layout(robots, exit_width, frame.along, robot)
    # The scene file gives the exit centre along the wall in world terms; the exit
    # frame measures u the other way round on the north and west walls.
    center_u = exit_center if exit_side in ("south", "east") else frame.along - exit_center

    per_row = math.ceil(robots / rows)
    pitch = depot_width / per_row
    exit_x, exit_y = frame.to_world(np.array(center_u), np.array(0.0))
    robot_entries = []
    for index in range(robots):
        row, slot = divmod(index, per_row)
        in_row = min(per_row, robots - row * per_row)
        # A short last row is centred like the full ones.
        u = center_u - in_row * pitch / 2 + pitch * (slot + 0.5)
        v = -depot_depth + DEPOT_WALL_CLEARANCE + robot.radius + row * (robot.diameter + ROBOT_SPACING)
        x, y = frame.to_world(np.array(u), np.array(v))
        yaw = math.atan2(float(exit_y) - float(y), float(exit_x) - float(x))
        robot_entries.append({
            "name": f"r{index + 1}", "radius": robot.radius,
            "start": [round(float(x), _DECIMALS), round(float(y), _DECIMALS), round(yaw, _DECIMALS)],
            "max_speed": robot.max_speed, "max_accel": robot.max_accel, "max_jerk": robot.max_jerk,
            "max_yaw_rate": robot.max_yaw_rate, "reach": robot.reach,
        })
    document = {
        "format": SCENE_FORMAT,
        "name": name,
        "workspace": {"width": width, "height": height},
        "exit": {"side": exit_side, "center": round(exit_center, _DECIMALS), "width": exit_width},
        "depot": {"width": depot_width, "depth": depot_depth},
        "robots": robot_entries,
        "objects": [dict(entry) for entry in objects],
    }
    return Scene.from_dict(document)


class _PlacementFailed(Exception):
    """One layout attempt could not place every object."""

    def __init__(self, placed: int) -> None:
        super().__init__(placed)
        self.placed = placed


@dataclass
class _Layout:
    """Objects placed so far, in world coordinates (rounded)."""

    entries: list[dict[str, Any]]
    corners: np.ndarray  # (m, 4, 2)

    @classmethod
    def empty(cls) -> _Layout:
        return cls([], np.zeros((0, 4, 2)))

    def add(self, entry: dict[str, Any], corners: np.ndarray) -> None:
        self.entries.append(entry)
        self.corners = np.concatenate([self.corners, corners[None]], axis=0)


def _sample_dimensions(rng: np.random.Generator) -> tuple[float, float, float]:
    length = round(float(rng.uniform(*OBJECT_LENGTH_RANGE)), _DECIMALS)
    width = round(float(rng.uniform(*OBJECT_WIDTH_RANGE)), _DECIMALS)
    height = round(float(rng.uniform(*OBJECT_HEIGHT_RANGE)), _DECIMALS)
    return length, width, height


def _candidates(frame: _ExitFrame, u: np.ndarray, v: np.ndarray, yaw: np.ndarray,
                length: float, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exit-frame candidate poses -> rounded world poses and their corners."""
    x, y = frame.to_world(u, v)
    x, y = np.round(x, _DECIMALS), np.round(y, _DECIMALS)
    world_yaw = np.round(frame.world_yaw(yaw), _DECIMALS)
    return x, y, world_yaw, footprint_corners(x, y, world_yaw, length, width)


def _object_entry(index: int, x: float, y: float, yaw: float, length: float, width: float,
                  height: float) -> dict[str, Any]:
    return {"name": f"o{index + 1}", "x": float(x), "y": float(y), "yaw": float(yaw),
            "length": length, "width": width, "height": height}


def _clutter_layout(rng: np.random.Generator, frame: _ExitFrame, objects: int, robot: RobotModel) -> _Layout:
    """Objects in one or two tight clusters in the far part of the room.

    Each cluster grows from its centre: candidates are drawn from a normal
    distribution around the centre whose spread grows with the square root of the
    cluster size, and a candidate is kept when it keeps :data:`CLUTTER_MIN_GAP` from
    every footprint and lies within ``CLUTTER_NEIGHBOUR_GAP_FRACTION`` robot
    diameters of a footprint of its own cluster.
    """
    along, depth = frame.along, frame.depth
    two_clusters = objects >= 8 and bool(rng.random() < 0.5)
    if two_clusters:
        centres = [(rng.uniform(0.2, 0.35) * along, rng.uniform(0.55, 0.8) * depth),
                   (rng.uniform(0.65, 0.8) * along, rng.uniform(0.55, 0.8) * depth)]
        membership = rng.permutation(np.arange(objects) % 2)
    else:
        centres = [(rng.uniform(0.35, 0.65) * along, rng.uniform(0.6, 0.75) * depth)]
        membership = np.zeros(objects, dtype=int)
    near_limit = CLUTTER_NEAR_FRACTION * depth
    neighbour_gap = CLUTTER_NEIGHBOUR_GAP_FRACTION * robot.diameter

    layout = _Layout.empty()
    cluster_members: list[list[int]] = [[] for _ in centres]
    for index in range(objects):
        length, width, height = _sample_dimensions(rng)
        cluster = int(membership[index])
        own = cluster_members[cluster]
        centre_u, centre_v = centres[cluster]
        spread = 0.25 + 0.2 * math.sqrt(len(own))
        for _ in range(_BATCHES_PER_OBJECT):
            u = centre_u + rng.normal(0.0, spread, _BATCH)
            v = centre_v + rng.normal(0.0, spread, _BATCH)
            yaw = rng.uniform(-math.pi, math.pi, _BATCH)
            x, y, world_yaw, corners = _candidates(frame, u, v, yaw, length, width)
            chosen = np.flatnonzero(_inside_room(corners, frame.width, frame.height, WALL_MARGIN)
                                    & (_depth_from_exit_wall(frame, corners).min(axis=1) >= near_limit))
            if len(chosen) and len(layout.entries):
                gaps = _gaps_up_to(corners[chosen], layout.corners, neighbour_gap + 1e-6)
                ok = gaps.min(axis=1) >= CLUTTER_MIN_GAP
                if own:
                    ok &= gaps[:, own].min(axis=1) <= neighbour_gap
                chosen = chosen[ok]
            if len(chosen):
                best = int(chosen[0])
                own.append(len(layout.entries))
                layout.add(_object_entry(index, x[best], y[best], world_yaw[best], length, width, height),
                           corners[best])
                break
        else:
            raise _PlacementFailed(len(layout.entries))
    return layout


def _scattered_layout(rng: np.random.Generator, frame: _ExitFrame, objects: int, robot: RobotModel,
                      exit_center_u: float, exit_width: float) -> _Layout:
    """Objects dispersed over the room by rejection sampling.

    Footprints keep a robot diameter plus :data:`SCATTERED_GAP_MARGIN` apart, so a
    robot can drive between any two of them, :data:`WALL_MARGIN` from the walls, and
    out of a band in front of the exit one robot diameter deep and a robot radius
    wider than the exit on each side, where robots enter and turn.
    """
    min_gap = robot.diameter + SCATTERED_GAP_MARGIN
    band = frame.rectangle_to_world(exit_center_u - exit_width / 2 - robot.radius, 0.0,
                                    exit_center_u + exit_width / 2 + robot.radius, robot.diameter)[None]
    layout = _Layout.empty()
    for index in range(objects):
        length, width, height = _sample_dimensions(rng)
        for _ in range(_BATCHES_PER_OBJECT):
            u = rng.uniform(0.0, frame.along, _BATCH)
            v = rng.uniform(0.0, frame.depth, _BATCH)
            yaw = rng.uniform(-math.pi, math.pi, _BATCH)
            x, y, world_yaw, corners = _candidates(frame, u, v, yaw, length, width)
            chosen = np.flatnonzero(_inside_room(corners, frame.width, frame.height, WALL_MARGIN))
            if len(chosen):
                chosen = chosen[_gaps_up_to(corners[chosen], band, WALL_MARGIN)[:, 0] >= WALL_MARGIN]
            if len(chosen) and len(layout.entries):
                chosen = chosen[_gaps_up_to(corners[chosen], layout.corners, min_gap).min(axis=1) >= min_gap]
            if len(chosen):
                best = int(chosen[0])
                layout.add(_object_entry(index, x[best], y[best], world_yaw[best], length, width, height),
                           corners[best])
                break
        else:
            raise _PlacementFailed(len(layout.entries))
    return layout


def _depth_from_exit_wall(frame: _ExitFrame, corners: np.ndarray) -> np.ndarray:
    """Distance of each corner from the exit wall, shape (m, 4)."""
    x, y = corners[..., 0], corners[..., 1]
    if frame.side == "south":
        return y
    if frame.side == "north":
        return frame.height - y
    if frame.side == "west":
        return x
    return frame.width - x


def generate_scene(kind: SceneKind, robots: int, objects: int, seed: int, *,
                   exit_side: WallSide = "south", exit_width: float | None = None,
                   workspace_size: float | tuple[float, float] | None = None, name: str | None = None,
                   feasibility: Callable[[Scene], bool] | None = None, max_feasibility_attempts: int = 50,
                   robot: RobotModel = YOUBOT) -> Scene:
    """A random clutter or scattered scene, the same for the same arguments.

    Parameters
    ----------
    kind : {"clutter", "scattered"}
        ``"clutter"``: objects close together in one or two clusters in the part of
        the room away from the exit; the gap from each object to its nearest cluster
        neighbour is at most 0.65 robot diameters (0.455 m) and at least 0.02 m, so
        inner objects are blocked until outer ones are gone. ``"scattered"``:
        objects spread over the room with footprint gaps of at least a robot
        diameter + 0.1 m (0.8 m), so robots pass between any two of them.
    robots : int
        Number of robots k (named r1..rk), parked in the depot facing the exit.
    objects : int
        Number of objects n (named o1..on).
    seed : int
        Seed of the ``numpy.random.default_rng`` that draws everything.
    exit_side : {"south", "north", "west", "east"}
        Wall that holds the exit, centred on it.
    exit_width : float, optional
        Exit gap in metres; by default 1.05 m for k <= 2 and 1.7 m for k >= 3.
    workspace_size : float or tuple of float, optional
        Room side in metres, or (width, height); by default a square of
        :func:`default_room_side`.
    name : str, optional
        Scene name; by default ``f"{kind}-k{robots}-n{objects}-s{seed}"`` with
        ``-{exit_side}`` appended when the exit is not on the south wall.
    feasibility : callable, optional
        A check such as an accessibility test. Layouts that fail it are redrawn
        from the same random generator, so the result stays deterministic.
    max_feasibility_attempts : int
        How many layouts ``feasibility`` may reject before giving up.
    robot : RobotModel
        Dimensions and limits of every robot (youBot-like by default).

    Returns
    -------
    Scene
        A validated scene; pick and drop times are left to the scene format's default
        (the time to travel half the longer room side at the slowest robot's speed).

    Raises
    ------
    ValueError
        If the objects cannot be placed under the spacing rules (after
        a bounded number of layouts), or no layout passes ``feasibility``.
    """
    if kind not in ("clutter", "scattered"):
        raise ValueError(f"kind must be 'clutter' or 'scattered', got {kind!r}")
    if exit_side not in EXIT_SIDES:
        raise ValueError(f"exit_side must be one of {', '.join(EXIT_SIDES)}, got {exit_side!r}")
    if robots < 1:
        raise ValueError(f"robots must be at least 1, got {robots}")
    if objects < 0:
        raise ValueError(f"objects must not be negative, got {objects}")
    if workspace_size is None:
        workspace_size = default_room_side(objects)
    if isinstance(workspace_size, (int, float)):
        workspace = (float(workspace_size), float(workspace_size))
    else:
        workspace = (float(workspace_size[0]), float(workspace_size[1]))
    if exit_width is None:
        exit_width = default_exit_width(robots, robot)
    if name is None:
        name = f"{kind}-k{robots}-n{objects}-s{seed}" + ("" if exit_side == "south" else f"-{exit_side}")

    rng = np.random.default_rng(seed)
    frame = _ExitFrame(exit_side, *workspace)
    for attempt in range(max_feasibility_attempts):
        layout = _draw_layout(rng, kind, frame, objects, robot, exit_width)
        scene = build_scene(name, workspace, robots, layout.entries, exit_side=exit_side,
                            exit_width=exit_width, robot=robot)
        if feasibility is None or feasibility(scene):
            return scene
        logger.debug("%s: layout %d rejected by the feasibility check", name, attempt + 1)
    raise ValueError(f"{name}: no layout passed the feasibility check in {max_feasibility_attempts} attempts")


def _draw_layout(rng: np.random.Generator, kind: SceneKind, frame: _ExitFrame, objects: int,
                 robot: RobotModel, exit_width: float) -> _Layout:
    most_placed = 0
    for attempt in range(_MAX_LAYOUT_ATTEMPTS):
        try:
            if kind == "clutter":
                return _clutter_layout(rng, frame, objects, robot)
            return _scattered_layout(rng, frame, objects, robot, frame.along / 2, exit_width)
        except _PlacementFailed as failure:
            most_placed = max(most_placed, failure.placed)
            logger.debug("%s layout attempt %d placed only %d of %d objects", kind, attempt + 1,
                         failure.placed, objects)
    raise ValueError(f"could not place all {objects} objects of a {kind} scene in a {frame.width:g} m x "
                     f"{frame.height:g} m room: the best of {_MAX_LAYOUT_ATTEMPTS} layouts placed {most_placed}; "
                     f"use a larger workspace_size or fewer objects")


# -- hand-made structures -----------------------------------------------------------


def blocked_pair() -> Scene:
    """The seed paper's two-robot dependency: o2 becomes reachable only once o1 is lifted.

    A 4.0 m (x) by 5.0 m (y) room, the 1.05 m exit on the south wall centred at
    x = 1.35 (x in [0.825, 1.875]), two robots in the depot.

    - o1, a 2.6 m x 0.12 m plank across the room at (2.0, 1.6), yaw 0, spans
      x in [0.7, 3.3]. It leaves 0.7 m to each side wall: less than the planning
      diameter (2 x (0.35 + 0.03) = 0.76 m), so no robot passes it. Its south face
      is free: robot A grasps it from about (1.22, 1.14), straight north of the exit.
    - o2, a 0.3 m x 0.12 m box at (3.4, 2.7) along y, stands behind the plank's east
      end. Its only free base pose is south of it (the east wall is 0.54 m away), and
      that pose is reachable only through o1's place.

    The room's side walls are walls, not objects, so nothing else opens a way. With
    lookahead, robot B is given o2 at once and drives in while A picks o1, passing
    about 1 m east of A, and crosses the plank's line just as it is lifted; A then
    drives back west of B. Without lookahead B leaves only after the lift and meets A
    coming back through the exit, so it must also wait for A: the plan is several
    seconds longer even though both make the same assignment.
    """
    objects = [
        {"name": "o1", "x": 2.0, "y": 1.6, "yaw": 0.0, "length": 2.6, "width": 0.12, "height": 0.1},
        {"name": "o2", "x": 3.4, "y": 2.7, "yaw": round(math.pi / 2, _DECIMALS), "length": 0.3, "width": 0.12,
         "height": 0.15},
    ]
    return build_scene("blocked-pair", (4.0, 5.0), 2, objects, exit_center=1.35)


def boxed_in() -> Scene:
    """One object boxed in on all four sides by four others that are free themselves.

    In a 5 m x 5 m room with the exit centred on the south wall and two robots:

    - o1, 0.30 m x 0.12 m along x at (2.5, 3.0), spans [2.35, 2.65] x [2.94, 3.06].
    - o2 (south, at (2.5, 2.63)) and o4 (north, at (2.5, 3.37)): 0.5 m x 0.12 m along
      x, 0.25 m from o1's long faces.
    - o3 (east, at (3.01, 3.0)) and o5 (west, at (1.99, 3.0)): 0.5 m x 0.12 m along
      y, 0.30 m from o1's short faces.

    Every gap between o1 and a neighbour (0.25 m, 0.30 m) and between two
    neighbours at the corners (about 0.21 m) is well below a robot diameter
    (0.70 m), so no disc is free anywhere within reach (radius + reach = 0.6 m) of
    o1, whichever face it would grasp. Each neighbour's outer face looks into the
    open room, so all four are accessible at the start. Lifting any one of them
    makes o1 accessible: without o2 (the neighbour facing the exit) or o4 a robot
    drives into the 0.90 m opening between o3 and o5 and stands about 0.4 m from
    o1's long face; without o3 or o5 it stands 0.4 m from o1's short face, 0.43 m
    from the corners of o2 and o4.
    """
    long_side = 0.5
    objects = [
        {"name": "o1", "x": 2.5, "y": 3.0, "yaw": 0.0, "length": 0.30, "width": 0.12, "height": 0.10},
        {"name": "o2", "x": 2.5, "y": 2.63, "yaw": 0.0, "length": long_side, "width": 0.12, "height": 0.20},
        {"name": "o3", "x": 3.01, "y": 3.0, "yaw": round(math.pi / 2, _DECIMALS), "length": long_side,
         "width": 0.12, "height": 0.20},
        {"name": "o4", "x": 2.5, "y": 3.37, "yaw": 0.0, "length": long_side, "width": 0.12, "height": 0.20},
        {"name": "o5", "x": 1.99, "y": 3.0, "yaw": round(math.pi / 2, _DECIMALS), "length": long_side,
         "width": 0.12, "height": 0.20},
    ]
    return build_scene("boxed-in", (5.0, 5.0), 2, objects)


#: Seed of the scattered layout that :func:`exits_on_each_wall` rotates onto each wall.
EXIT_SCENES_SEED = 7


def exits_on_each_wall() -> list[Scene]:
    """Four small scattered scenes (k = 2, n = 5), one with the exit on each wall.

    All four come from the same seed (:data:`EXIT_SCENES_SEED`), and the generator
    draws in the exit's frame, so they are one layout rotated onto the south, north,
    west and east wall: a planner should find the same makespan for each, up to
    numerical noise. Names are ``exit-<side>-k2-n5``.
    """
    return [generate_scene("scattered", 2, 5, EXIT_SCENES_SEED, exit_side=side, name=f"exit-{side}-k2-n5")
            for side in EXIT_SIDES]


def special_scenes() -> list[Scene]:
    """Every hand-made structure: blocked pair, boxed in, and the four exit walls."""
    return [blocked_pair(), boxed_in(), *exits_on_each_wall()]
