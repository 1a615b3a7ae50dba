"""Scenes in the ``mrcr-scene/1`` format: pydantic models, loading and saving.

A scene is a walled rectangular room with one exit gap, a depot outside that gap,
disc robots parked in the depot and cuboid objects in the room (docs/formats.md).
All lengths are in metres, times in seconds, angles in radians; x points east and
y north, yaw is counter-clockwise from +x.

Loading never half-loads: :meth:`Scene.load` either returns a fully checked scene
or raises :class:`SceneError` whose message names the offending field and why,
e.g. ``objects[3]: overlaps objects[5]``.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator

from mrcr_ompl.documents import (
    DocumentError,
    describe_validation_error,
    join_problems,
    read_json_document,
    write_text_atomically,
)
from mrcr_ompl.errors import UnknownName

SCENE_FORMAT = "mrcr-scene/1"

#: Tolerance (in metres) below which two shapes are said to touch rather than overlap.
GEOMETRY_TOLERANCE = 1e-9

#: The most objects and robots a scene may have; larger files are refused before anything else is checked.
MAX_OBJECTS = 500
MAX_ROBOTS = 32

#: The longest robot, object or scene name, in characters.
MAX_NAME_LENGTH = 64

WallSide = Literal["south", "north", "west", "east"]


class SceneError(DocumentError):
    """A scene file that cannot be accepted; the message names the field and the reason."""


def _within(low: float, high: float, unit: str) -> Any:
    """A validator that keeps a number in [low, high] (the physical bounds of the format)."""
    def check(value: float) -> float:
        if not low <= value <= high:
            raise ValueError(f"must be between {low:g} and {high:g} {unit}, got {value:g}")
        return value
    return AfterValidator(check)


def _bounds(low: float, high: float) -> Any:
    # Strict: a JSON string or boolean is refused, never read as a number (an int is fine).
    return Field(strict=True, json_schema_extra={"minimum": low, "maximum": high})


def _printable(name: str) -> str:
    if not name.isprintable():
        raise ValueError(f"{name!r} has a control or unprintable character "
                         f"(names are 1 to {MAX_NAME_LENGTH} printable characters)")
    return name


#: The physical bounds (inclusive) of the format's quantities, with their units.
LENGTH_RANGE = (0.001, 1000.0)          # m: sides, sizes, radii
REACH_RANGE = (0.0, 1000.0)             # m
SPEED_RANGE = (0.001, 100.0)            # m/s
ACCEL_RANGE = (0.001, 1000.0)           # m/s^2
JERK_RANGE = (0.001, 100000.0)          # m/s^3
YAW_RATE_RANGE = (0.001, 100.0)         # rad/s
DWELL_RANGE = (0.0, 3600.0)             # s: pick and drop times

#: A finite number (coordinates, yaw): any int or float, not a string or boolean.
Finite = Annotated[float, Field(strict=True)]
#: A length in metres: sides, sizes, radii.
Length = Annotated[float, _bounds(*LENGTH_RANGE), _within(*LENGTH_RANGE, "m")]
#: How far beyond its disc a robot grasps, in metres (0: only what touches it).
Reach = Annotated[float, _bounds(*REACH_RANGE), _within(*REACH_RANGE, "m")]
Speed = Annotated[float, _bounds(*SPEED_RANGE), _within(*SPEED_RANGE, "m/s")]
Acceleration = Annotated[float, _bounds(*ACCEL_RANGE), _within(*ACCEL_RANGE, "m/s^2")]
Jerk = Annotated[float, _bounds(*JERK_RANGE), _within(*JERK_RANGE, "m/s^3")]
YawRate = Annotated[float, _bounds(*YAW_RATE_RANGE), _within(*YAW_RATE_RANGE, "rad/s")]
#: How long a pick or a drop takes, in seconds.
Dwell = Annotated[float, _bounds(*DWELL_RANGE), _within(*DWELL_RANGE, "s")]
#: A robot, object or scene name: 1 to 64 printable characters.
Name = Annotated[str, Field(strict=True, min_length=1, max_length=MAX_NAME_LENGTH), AfterValidator(_printable)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Workspace(_Strict):
    """The room: the axis-aligned rectangle [0, width] x [0, height], in metres."""

    width: Length
    height: Length


class Exit(_Strict):
    """The gap in one wall. ``center`` is the coordinate along that wall (x for
    south/north walls, y for west/east walls), ``width`` its opening, in metres."""

    side: WallSide
    center: Finite
    width: Length


class Depot(_Strict):
    """The drop area outside the exit: ``width`` along the wall, ``depth`` away from
    it, centred on the exit (metres)."""

    width: Length
    depth: Length


class Robot(_Strict):
    """A disc robot with an omnidirectional base (youBot-like).

    ``start`` is [x, y, yaw] in metres and radians; speeds in m/s, accelerations in
    m/s^2, jerk in m/s^3, yaw rate in rad/s. ``reach`` is how far beyond its disc the
    robot can grasp (metres).
    """

    name: Name
    radius: Length
    start: tuple[Finite, Finite, Finite]
    max_speed: Speed
    max_accel: Acceleration
    max_jerk: Jerk = 5.0
    max_yaw_rate: YawRate = 1.5
    reach: Reach = 0.25


class SceneObject(_Strict):
    """A rigid cuboid: centre (x, y), yaw, ``length`` along yaw, ``width`` across,
    ``height`` up, all in metres and radians."""

    name: Name
    x: Finite
    y: Finite
    yaw: Finite = 0.0
    length: Length
    width: Length
    height: Length

    def corners(self) -> np.ndarray:
        """The four footprint corners, counter-clockwise, as a (4, 2) array in metres."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) * [self.length / 2, self.width / 2]
        rotation = np.array([[c, -s], [s, c]])
        return half @ rotation.T + [self.x, self.y]


class Scene(_Strict):
    """A complete MRCR instance."""

    format: Literal["mrcr-scene/1"]
    name: Name
    workspace: Workspace
    exit: Exit
    depot: Depot
    robots: list[Robot] = Field(min_length=1, max_length=MAX_ROBOTS)
    objects: list[SceneObject] = Field(max_length=MAX_OBJECTS)
    pick_time: Dwell | None = None
    drop_time: Dwell | None = None

    @model_validator(mode="before")
    @classmethod
    def _counts(cls, data: Any) -> Any:
        # Before the items are checked, so that a huge file is refused at once.
        if isinstance(data, dict):
            for field, limit in (("robots", MAX_ROBOTS), ("objects", MAX_OBJECTS)):
                items = data.get(field)
                if isinstance(items, list) and len(items) > limit:
                    raise ValueError(f"{field}: {len(items)} {field}, at most {limit} are allowed")
        return data

    @model_validator(mode="after")
    def _geometry(self) -> Scene:
        problems = _geometry_problems(self)
        if problems:
            raise ValueError(join_problems(problems))
        return self

    # -- derived quantities -------------------------------------------------

    @property
    def pick_duration(self) -> float:
        """Seconds a pick takes: ``pick_time`` or the seed paper's default, the time
        to travel half the longer workspace side at the slowest robot's max speed."""
        return self.pick_time if self.pick_time is not None else self._default_dwell()

    @property
    def drop_duration(self) -> float:
        """Seconds a drop takes; defaults like :attr:`pick_duration`."""
        return self.drop_time if self.drop_time is not None else self._default_dwell()

    def _default_dwell(self) -> float:
        slowest = min(robot.max_speed for robot in self.robots)
        return 0.5 * max(self.workspace.width, self.workspace.height) / slowest

    def depot_bounds(self) -> tuple[float, float, float, float]:
        """The depot rectangle as (xmin, ymin, xmax, ymax) in metres."""
        return depot_rectangle(self.workspace, self.exit, self.depot)

    def exit_segment(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The two end points of the exit gap on the wall, in metres."""
        return exit_endpoints(self.workspace, self.exit)

    def robot_index(self, name: str) -> int:
        """Index of the robot called ``name``.

        Raises
        ------
        mrcr_ompl.errors.UnknownName
            Listing the scene's robots (a KeyError and a ValueError).
        """
        for index, robot in enumerate(self.robots):
            if robot.name == name:
                return index
        raise UnknownName("robot", name, (robot.name for robot in self.robots))

    def object_index(self, name: str) -> int:
        """Index of the object called ``name``.

        Raises
        ------
        mrcr_ompl.errors.UnknownName
            Listing the scene's objects (a KeyError and a ValueError).
        """
        for index, scene_object in enumerate(self.objects):
            if scene_object.name == name:
                return index
        raise UnknownName("object", name, (scene_object.name for scene_object in self.objects))

    # -- files ----------------------------------------------------------------

    def canonical_json(self) -> str:
        """The scene as canonical JSON (sorted keys, no spaces): what ``sha256`` hashes."""
        return json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))

    def sha256(self) -> str:
        """Hex SHA-256 of :meth:`canonical_json`; plans name their scene by it."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()

    @classmethod
    def from_dict(cls, data: Any) -> Scene:
        """Validate a parsed JSON document; raises :class:`SceneError` naming the field."""
        try:
            return cls.model_validate(data)
        except ValidationError as error:
            raise SceneError(describe_validation_error(error, {"format": SCENE_FORMAT})) from None

    @classmethod
    def load(cls, path: str | Path) -> Scene:
        """Read and validate a scene file; raises :class:`SceneError` on any problem,
        its message starting with the file (see
        :func:`mrcr_ompl.documents.read_json_document` for what the reader refuses)."""
        document = read_json_document(path, "scene", SceneError)
        try:
            return cls.from_dict(document)
        except SceneError as error:
            raise SceneError(error.reason, path) from None

    @classmethod
    def bundled(cls, name: str) -> Scene:
        """A scene that ships with the package, by name (``mrcr scene list``
        lists them), from any working directory.

        Raises
        ------
        mrcr_ompl.errors.UnknownName
            Listing the bundled scenes.
        """
        from mrcr_ompl.bundled import scene_path

        return cls.load(scene_path(name))

    def save(self, path: str | Path) -> None:
        """Write the scene as indented JSON, atomically (no half-written file)."""
        write_text_atomically(Path(path), json.dumps(self.model_dump(mode="json", exclude_none=True), indent=2) + "\n")


def wall_length(workspace: Workspace, side: str) -> float:
    """Length of the wall on ``side`` in metres."""
    return workspace.width if side in ("south", "north") else workspace.height


def exit_endpoints(workspace: Workspace, exit: Exit) -> tuple[tuple[float, float], tuple[float, float]]:
    """End points of the exit gap, ordered along the wall."""
    low, high = exit.center - exit.width / 2, exit.center + exit.width / 2
    if exit.side == "south":
        return (low, 0.0), (high, 0.0)
    if exit.side == "north":
        return (low, workspace.height), (high, workspace.height)
    if exit.side == "west":
        return (0.0, low), (0.0, high)
    return (workspace.width, low), (workspace.width, high)


def depot_rectangle(workspace: Workspace, exit: Exit, depot: Depot) -> tuple[float, float, float, float]:
    """The depot as (xmin, ymin, xmax, ymax): outside the exit wall, centred on the exit."""
    low, high = exit.center - depot.width / 2, exit.center + depot.width / 2
    if exit.side == "south":
        return low, -depot.depth, high, 0.0
    if exit.side == "north":
        return low, workspace.height, high, workspace.height + depot.depth
    if exit.side == "west":
        return -depot.depth, low, 0.0, high
    return workspace.width, low, workspace.width + depot.depth, high


def _overlapping_boxes(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Index pairs (i, j), i < j, sorted, of axis-aligned boxes that overlap or touch.

    ``lower`` and ``upper`` are (n, 2) corners. A sweep along x: sorted by their
    lower x, each box meets only the boxes that start before it ends; those that
    also meet it in y are kept. O(n log n) plus the pairs found.
    """
    count = len(lower)
    if count < 2:
        return np.empty((0, 2), dtype=np.intp)
    order = np.argsort(lower[:, 0], kind="stable")
    starts = lower[order, 0]
    # Sorted positions after a, up to the first box starting beyond a's end.
    ends = np.searchsorted(starts, upper[order, 0], side="right")
    counts = np.maximum(ends - np.arange(1, count + 1), 0)
    first = np.repeat(np.arange(count), counts)
    second = first + 1 + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    i, j = order[first], order[second]
    meet = (lower[j, 1] <= upper[i, 1]) & (lower[i, 1] <= upper[j, 1])
    pairs = np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)[meet]
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _object_corners(objects: list[SceneObject]) -> tuple[np.ndarray, np.ndarray]:
    """Every object's footprint corners (n, 4, 2) like :meth:`SceneObject.corners`, and
    its two unit axes (n, 2, 2): along yaw and across."""
    x, y, yaw, length, width = (np.array([getattr(o, field) for o in objects], float).reshape(-1)
                                for field in ("x", "y", "yaw", "length", "width"))
    along = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    across = np.stack([-along[:, 1], along[:, 0]], axis=1)
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    corners = (np.stack([x, y], axis=1)[:, None, :]
               + (signs[None, :, 0, None] * (length / 2)[:, None, None]) * along[:, None, :]
               + (signs[None, :, 1, None] * (width / 2)[:, None, None]) * across[:, None, :])
    return corners, np.stack([along, across], axis=1)


def _rectangles_overlap(corners: np.ndarray, axes: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """For each pair (i, j), whether rectangles i and j overlap: the separating-axis
    test on the four axes of the two (an axis separates them when their projections
    on it are apart, or touch within :data:`GEOMETRY_TOLERANCE`)."""
    first, second = corners[pairs[:, 0]], corners[pairs[:, 1]]                          # (p, 4, 2)
    normals = np.concatenate([axes[pairs[:, 0]], axes[pairs[:, 1]]], axis=1)             # (p, 4, 2)
    a = np.einsum("pkd,pcd->pkc", normals, first)                                        # (p, 4 axes, 4 corners)
    b = np.einsum("pkd,pcd->pkc", normals, second)
    separated = (a.max(axis=2) <= b.min(axis=2) + GEOMETRY_TOLERANCE) | \
                (b.max(axis=2) <= a.min(axis=2) + GEOMETRY_TOLERANCE)
    return ~separated.any(axis=1)


def _geometry_problems(scene: Scene) -> list[str]:
    """Every reason beyond the fields' own to refuse the scene, as 'field: reason'
    strings: names shared, an exit or depot that does not fit, robots outside the
    depot or on each other, objects outside the room or on each other.

    O(n log n) in the objects and robots (a sweep finds the candidate pairs)."""
    problems: list[str] = []
    workspace, exit, depot = scene.workspace, scene.exit, scene.depot

    # One namespace: plans and queries name robots and objects alike.
    first_use: dict[str, str] = {}
    items: list[tuple[str, Robot | SceneObject]] = [(f"robots[{i}]", r) for i, r in enumerate(scene.robots)]
    items += [(f"objects[{i}]", o) for i, o in enumerate(scene.objects)]
    for where, item in items:
        if item.name in first_use:
            problems.append(f"{where}.name: {item.name!r} is also the name of {first_use[item.name]}")
        else:
            first_use[item.name] = where

    along = wall_length(workspace, exit.side)
    if exit.center - exit.width / 2 < -GEOMETRY_TOLERANCE or exit.center + exit.width / 2 > along + GEOMETRY_TOLERANCE:
        problems.append(f"exit: gap [{exit.center - exit.width / 2:g}, {exit.center + exit.width / 2:g}] "
                        f"does not fit in the {exit.side} wall of length {along:g}")
    if depot.width < exit.width - GEOMETRY_TOLERANCE:
        problems.append(f"depot.width {depot.width:g} is narrower than exit.width {exit.width:g}")
    for robot in scene.robots:
        diameter = 2 * robot.radius
        if exit.width < diameter:
            problems.append(f"exit.width {exit.width:g} is narrower than robot {robot.name} (diameter {diameter:g})")
        if depot.width < diameter or depot.depth < diameter:
            problems.append(f"depot: {depot.width:g} x {depot.depth:g} cannot hold robot {robot.name} "
                            f"(diameter {diameter:g})")

    # Coordinates are finite but may be huge: far-away shapes may overflow to inf,
    # which compares as apart.
    with np.errstate(over="ignore", invalid="ignore"):
        problems += _robot_problems(scene)
        problems += _object_problems(scene)
    return problems


def _robot_problems(scene: Scene) -> list[str]:
    problems: list[str] = []
    xmin, ymin, xmax, ymax = depot_rectangle(scene.workspace, scene.exit, scene.depot)
    for index, robot in enumerate(scene.robots):
        x, y, _ = robot.start
        r = robot.radius
        if x - r < xmin - GEOMETRY_TOLERANCE or x + r > xmax + GEOMETRY_TOLERANCE \
                or y - r < ymin - GEOMETRY_TOLERANCE or y + r > ymax + GEOMETRY_TOLERANCE:
            problems.append(f"robots[{index}].start: robot {robot.name} at ({x:g}, {y:g}) with radius {r:g} "
                            f"is not inside the depot [{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}]")
    centres = np.array([robot.start[:2] for robot in scene.robots], float)
    radii = np.array([robot.radius for robot in scene.robots], float)
    pairs = _overlapping_boxes(centres - radii[:, None], centres + radii[:, None])
    gaps = np.hypot(*(centres[pairs[:, 1]] - centres[pairs[:, 0]]).T) - radii[pairs[:, 0]] - radii[pairs[:, 1]]
    # Listed by the later robot, as "robots[j] overlaps robots[i]" with i < j.
    overlapping = sorted((int(j), int(i), float(gap)) for (i, j), gap in zip(pairs, gaps)
                         if gap < -GEOMETRY_TOLERANCE)
    for index, other_index, gap in overlapping:
        problems.append(f"robots[{index}].start: robot {scene.robots[index].name} overlaps robots[{other_index}] "
                        f"({scene.robots[other_index].name}) by {-gap:.3g} m")
    return problems


def _object_problems(scene: Scene) -> list[str]:
    problems: list[str] = []
    if not scene.objects:
        return problems
    width, height = scene.workspace.width, scene.workspace.height
    corners, axes = _object_corners(scene.objects)
    lower, upper = corners.min(axis=1), corners.max(axis=1)
    outside = ((lower[:, 0] < -GEOMETRY_TOLERANCE) | (upper[:, 0] > width + GEOMETRY_TOLERANCE)
               | (lower[:, 1] < -GEOMETRY_TOLERANCE) | (upper[:, 1] > height + GEOMETRY_TOLERANCE))
    for index in np.flatnonzero(outside):
        problems.append(f"objects[{index}]: {scene.objects[index].name} leaves the workspace "
                        f"[0, {width:g}] x [0, {height:g}]")
    pairs = _overlapping_boxes(lower, upper)
    for index, other_index in pairs[_rectangles_overlap(corners, axes, pairs)]:
        problems.append(f"objects[{index}]: overlaps objects[{other_index}] "
                        f"({scene.objects[index].name} and {scene.objects[other_index].name})")
    return problems


def scene_json_schema() -> dict[str, Any]:
    """The JSON Schema of mrcr-scene/1 generated from the models (committed as
    ``mrcr_ompl/schemas/mrcr-scene-1.schema.json``)."""
    schema = Scene.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = SCENE_FORMAT
    return schema
