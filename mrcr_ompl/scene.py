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
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from mrcr_ompl.documents import DocumentError, describe_validation_error, read_json_document, write_text_atomically

SCENE_FORMAT = "mrcr-scene/1"

#: Tolerance (in metres) below which two shapes are said to touch rather than overlap.
GEOMETRY_TOLERANCE = 1e-9

WallSide = Literal["south", "north", "west", "east"]


class SceneError(DocumentError):
    """A scene file that cannot be accepted; the message names the field and the reason."""


def _finite(value: float, what: str = "value") -> float:
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {value}")
    return value


def _positive(value: float) -> float:
    _finite(value)
    if value <= 0.0:
        raise ValueError(f"must be positive, got {value}")
    return value


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Workspace(_Strict):
    """The room: the axis-aligned rectangle [0, width] x [0, height], in metres."""

    width: float
    height: float

    _check = field_validator("width", "height")(_positive)


class Exit(_Strict):
    """The gap in one wall. ``center`` is the coordinate along that wall (x for
    south/north walls, y for west/east walls), ``width`` its opening, in metres."""

    side: WallSide
    center: float
    width: float

    _check_width = field_validator("width")(_positive)
    _check_center = field_validator("center")(_finite)


class Depot(_Strict):
    """The drop area outside the exit: ``width`` along the wall, ``depth`` away from
    it, centred on the exit (metres)."""

    width: float
    depth: float

    _check = field_validator("width", "depth")(_positive)


class Robot(_Strict):
    """A disc robot with an omnidirectional base (youBot-like).

    ``start`` is [x, y, yaw] in metres and radians; speeds in m/s, accelerations in
    m/s^2, jerk in m/s^3, yaw rate in rad/s. ``reach`` is how far beyond its disc the
    robot can grasp (metres).
    """

    name: str = Field(min_length=1)
    radius: float
    start: tuple[float, float, float]
    max_speed: float
    max_accel: float
    max_jerk: float = 5.0
    max_yaw_rate: float = 1.5
    reach: float = 0.25

    _check = field_validator("radius", "max_speed", "max_accel", "max_jerk", "max_yaw_rate", "reach")(_positive)

    @field_validator("start")
    @classmethod
    def _start_finite(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        for coordinate in value:
            _finite(coordinate, "start coordinates")
        return value


class SceneObject(_Strict):
    """A rigid cuboid: centre (x, y), yaw, ``length`` along yaw, ``width`` across,
    ``height`` up, all in metres and radians."""

    name: str = Field(min_length=1)
    x: float
    y: float
    yaw: float = 0.0
    length: float
    width: float
    height: float

    _check_size = field_validator("length", "width", "height")(_positive)
    _check_pose = field_validator("x", "y", "yaw")(_finite)

    def corners(self) -> np.ndarray:
        """The four footprint corners, counter-clockwise, as a (4, 2) array in metres."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) * [self.length / 2, self.width / 2]
        rotation = np.array([[c, -s], [s, c]])
        return half @ rotation.T + [self.x, self.y]


class Scene(_Strict):
    """A complete MRCR instance."""

    format: Literal["mrcr-scene/1"]
    name: str = Field(min_length=1)
    workspace: Workspace
    exit: Exit
    depot: Depot
    robots: list[Robot] = Field(min_length=1)
    objects: list[SceneObject]
    pick_time: float | None = None
    drop_time: float | None = None

    @field_validator("pick_time", "drop_time")
    @classmethod
    def _durations(cls, value: float | None) -> float | None:
        if value is None:
            return None
        _finite(value)
        if value < 0.0:
            raise ValueError(f"must not be negative, got {value}")
        return value

    @model_validator(mode="after")
    def _geometry(self) -> Scene:
        problems = _geometry_problems(self)
        if problems:
            raise ValueError("; ".join(problems))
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
        """Index of the robot called ``name``."""
        for index, robot in enumerate(self.robots):
            if robot.name == name:
                return index
        raise KeyError(f"no robot named {name!r}")

    def object_index(self, name: str) -> int:
        """Index of the object called ``name``."""
        for index, scene_object in enumerate(self.objects):
            if scene_object.name == name:
                return index
        raise KeyError(f"no object named {name!r}")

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


def _rectangles_overlap(first: np.ndarray, second: np.ndarray) -> bool:
    """Separating-axis test for two convex quadrilaterals given by corners;
    touching (within tolerance) does not count as overlapping."""
    for polygon in (first, second):
        edges = np.roll(polygon, -1, axis=0) - polygon
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        for normal in normals:
            normal = normal / np.linalg.norm(normal)
            a, b = first @ normal, second @ normal
            if a.max() <= b.min() + GEOMETRY_TOLERANCE or b.max() <= a.min() + GEOMETRY_TOLERANCE:
                return False
    return True


def _geometry_problems(scene: Scene) -> list[str]:
    """Every geometric reason to refuse the scene, as 'field: reason' strings."""
    problems: list[str] = []
    workspace, exit, depot = scene.workspace, scene.exit, scene.depot

    named: tuple[tuple[str, Sequence[Robot | SceneObject]], ...] = (("robots", scene.robots),
                                                                    ("objects", scene.objects))
    for kind, items in named:
        seen: dict[str, int] = {}
        for index, item in enumerate(items):
            if item.name in seen:
                problems.append(f"{kind}[{index}].name: {item.name!r} is also the name of {kind}[{seen[item.name]}]")
            seen[item.name] = index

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

    xmin, ymin, xmax, ymax = depot_rectangle(workspace, exit, depot)
    for index, robot in enumerate(scene.robots):
        x, y, _ = robot.start
        r = robot.radius
        if x - r < xmin - GEOMETRY_TOLERANCE or x + r > xmax + GEOMETRY_TOLERANCE \
                or y - r < ymin - GEOMETRY_TOLERANCE or y + r > ymax + GEOMETRY_TOLERANCE:
            problems.append(f"robots[{index}].start: robot {robot.name} at ({x:g}, {y:g}) with radius {r:g} "
                            f"is not inside the depot [{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}]")
        for other_index in range(index):
            other = scene.robots[other_index]
            gap = math.dist(robot.start[:2], other.start[:2]) - r - other.radius
            if gap < -GEOMETRY_TOLERANCE:
                problems.append(f"robots[{index}].start: robot {robot.name} overlaps robots[{other_index}] "
                                f"({other.name}) by {-gap:.3g} m")

    corners = [scene_object.corners() for scene_object in scene.objects]
    for index, polygon in enumerate(corners):
        if (polygon[:, 0].min() < -GEOMETRY_TOLERANCE or polygon[:, 0].max() > workspace.width + GEOMETRY_TOLERANCE
                or polygon[:, 1].min() < -GEOMETRY_TOLERANCE
                or polygon[:, 1].max() > workspace.height + GEOMETRY_TOLERANCE):
            problems.append(f"objects[{index}]: {scene.objects[index].name} leaves the workspace "
                            f"[0, {workspace.width:g}] x [0, {workspace.height:g}]")
    for index, polygon in enumerate(corners):
        for other_index in range(index + 1, len(corners)):
            if _rectangles_overlap(polygon, corners[other_index]):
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
