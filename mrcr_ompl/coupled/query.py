"""The multi-robot motion query every motion planner answers, and its file format.

A query asks for collision-free motions of k robots of a scene from start to goal
positions (metres) in a world: the objects still present (the others are gone),
the walls, the exit gap and the depot; robots of the scene that are not in the
query stand as static discs at their parking spots, or where ``standing`` puts
them (a query made from a moment of a plan; an executor may give other static
discs instead, :attr:`MultiRobotQuery.static_discs_override`). It carries a time limit (s)
and a seed. Every planner -- OMPL's composite planners, our dRRT* and dRRT, and
vg-rvo -- returns a :class:`MultiRobotResult`: a status, the geometric composite
path, synchronized timed trajectories and statistics.

Query files (``mrcr-query/1``, documented in docs/formats.md) embed their
scene so that a file stands alone::

    {"format": "mrcr-query/1", "name": "exit-swap-k2-s0",
     "scene": {...an mrcr-scene/1 document...},
     "present": ["o1", "o3"],
     "robots": [{"name": "r1", "start": [2.1, -1.4], "goal": [1.2, 3.0]}, ...],
     "standing": [{"name": "r3", "at": [3.1, 2.2]}],
     "time_limit": 10.0, "seed": 0}

``present`` is optional (default: every object), and so is ``standing`` (default:
every robot not in the query at its scene start). Unknown fields are refused,
like in scene files; errors name the field.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from mrcr_ompl.coupled.collision import CompositeChecker
from mrcr_ompl.documents import describe_validation_error, read_json_document, write_text_atomically
from mrcr_ompl.geometry import FreeSpace, ObjectArrays
from mrcr_ompl.scene import MAX_OBJECTS, MAX_ROBOTS, SCENE_FORMAT, Name, Scene, SceneError
from mrcr_ompl.timing import RobotLimits, SynchronizedTrajectory

QUERY_FORMAT = "mrcr-query/1"

#: The largest seed: a 32-bit unsigned integer, which numpy's and OMPL's generators
#: take as it is (a benchmark adds the run index to it).
MAX_SEED = 2**32 - 1


class QueryError(SceneError):
    """A query that cannot be accepted; the message names the field and the reason."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


#: A coordinate in metres: a JSON number (not a string or a boolean).
Coordinate = Annotated[float, Field(strict=True)]


class QueryRobot(_Strict):
    """One robot of a query: its scene name and start and goal centres (m)."""

    name: str
    start: tuple[Coordinate, Coordinate]
    goal: tuple[Coordinate, Coordinate]


class StandingRobot(_Strict):
    """A robot of the scene that is not in the query and stands at ``at`` (m),
    not at its scene start."""

    name: str
    at: tuple[Coordinate, Coordinate]


class QueryDocument(_Strict):
    """The JSON document of a query file (``mrcr-query/1``)."""

    format: Literal["mrcr-query/1"]
    name: Name
    scene: Scene
    present: list[str] | None = Field(default=None, max_length=MAX_OBJECTS)
    robots: list[QueryRobot] = Field(min_length=1, max_length=MAX_ROBOTS)
    standing: list[StandingRobot] | None = Field(default=None, max_length=MAX_ROBOTS)
    # Strict: a JSON boolean or string is refused, not read as 1 or parsed.
    time_limit: float = Field(default=10.0, gt=0.0, strict=True)
    seed: int = Field(default=0, ge=0, le=MAX_SEED, strict=True)

    @field_validator("time_limit")
    @classmethod
    def _finite_limit(cls, value: float) -> float:
        if not math.isfinite(value):
            raise ValueError("must be finite")
        return value


class QueryStatus(enum.Enum):
    """Outcome of a motion query."""

    SOLVED = "solved"
    TIMEOUT = "timeout"        # no solution within the time limit
    FAILED = "failed"          # the planner gave up (e.g. a roadmap without a connection)


@dataclass(frozen=True)
class MultiRobotQuery:
    """A k-robot motion query (see the module docstring).

    Attributes
    ----------
    scene
        The instance.
    robot_indices
        Indices into ``scene.robots`` of the query's robots, in query order.
    starts, goals
        Shape (k, 2). Disc centres in metres.
    present
        Bit mask of the objects still in the world.
    time_limit
        Seconds a planner may spend.
    seed
        Seeds every random choice of a planner.
    name
        For logs and benchmark databases.
    standing
        (robot index, x, y in m) of robots not in the query that stand
        elsewhere than their scene start; the file's ``standing`` field.
    static_discs_override
        Shape (s, 3), or None (the default). Explicit static discs (x, y, radius
        in m) that replace the default ones, the scene's other robots at their
        parking spots: an executor uses it for robots standing elsewhere (e.g.
        at a grasp pose). Not part of the query file format: a query with it
        cannot be saved.
    """

    scene: Scene
    robot_indices: tuple[int, ...]
    starts: np.ndarray
    goals: np.ndarray
    present: int
    time_limit: float = 10.0
    seed: int = 0
    name: str = "query"
    static_discs_override: np.ndarray | None = None
    standing: tuple[tuple[int, float, float], ...] = ()

    @property
    def robots(self) -> int:
        return len(self.robot_indices)

    @property
    def radii(self) -> np.ndarray:
        return np.array([self.scene.robots[i].radius for i in self.robot_indices], float)

    @property
    def robot_limits(self) -> RobotLimits:
        """The query's robots' speed, acceleration and jerk limits, in query order."""
        return RobotLimits.from_robots([self.scene.robots[i] for i in self.robot_indices])

    @property
    def static_discs(self) -> np.ndarray:
        """Shape (s, 3): the discs that do not move (x, y, radius in m): by default
        the scene's other robots, at their starts or where ``standing`` puts them."""
        if self.static_discs_override is not None:
            return np.asarray(self.static_discs_override, float).reshape(-1, 3)
        return np.array([[*self.static_position(i), r.radius] for i, r in enumerate(self.scene.robots)
                         if i not in self.robot_indices], float).reshape(-1, 3)

    def static_position(self, robot_index: int) -> tuple[float, float]:
        """Where a robot that is not in the query stands (m): its ``standing``
        position, else its scene start."""
        for index, x, y in self.standing:
            if index == robot_index:
                return (x, y)
        start = self.scene.robots[robot_index].start
        return (float(start[0]), float(start[1]))

    def checker(self, clearance: float = 0.0) -> CompositeChecker:
        """An exact composite collision checker for this query's world."""
        return CompositeChecker(self.scene, self.radii, self.present, self.static_discs, clearance)

    @classmethod
    def from_document(cls, document: QueryDocument) -> MultiRobotQuery:
        """Check a parsed document against its scene; raises :class:`QueryError`."""
        scene = document.scene
        names = [robot.name for robot in scene.robots]
        seen: set[str] = set()
        indices = []
        for position, robot in enumerate(document.robots):
            if robot.name not in names:
                raise QueryError(f"robots[{position}].name: no robot {robot.name!r} in the scene "
                                 f"(robots: {', '.join(names)})")
            if robot.name in seen:
                raise QueryError(f"robots[{position}].name: robot {robot.name!r} appears twice")
            seen.add(robot.name)
            indices.append(names.index(robot.name))
        present = (1 << len(scene.objects)) - 1
        if document.present is not None:
            objects = [o.name for o in scene.objects]
            present = 0
            for position, name in enumerate(document.present):
                if name not in objects:
                    raise QueryError(f"present[{position}]: no object {name!r} in the scene")
                if present >> objects.index(name) & 1:
                    raise QueryError(f"present[{position}]: object {name!r} is listed twice")
                present |= 1 << objects.index(name)
        standing = cls._standing_of(document, names, seen)
        query = cls(scene, tuple(indices), np.array([r.start for r in document.robots], float),
                    np.array([r.goal for r in document.robots], float), present, document.time_limit,
                    document.seed, document.name, standing=standing)
        query._check_standing()
        query._check_ends()
        return query

    @staticmethod
    def _standing_of(document: QueryDocument, names: list[str],
                     moving: set[str]) -> tuple[tuple[int, float, float], ...]:
        standing: list[tuple[int, float, float]] = []
        for position, robot in enumerate(document.standing or []):
            where = f"standing[{position}].name"
            if robot.name not in names:
                raise QueryError(f"{where}: no robot {robot.name!r} in the scene (robots: {', '.join(names)})")
            if robot.name in moving:
                raise QueryError(f"{where}: robot {robot.name!r} is in robots (it moves), so it cannot stand")
            if any(names[index] == robot.name for index, _, _ in standing):
                raise QueryError(f"{where}: robot {robot.name!r} appears twice")
            standing.append((names.index(robot.name), float(robot.at[0]), float(robot.at[1])))
        return tuple(standing)

    def _check_standing(self) -> None:
        """Every standing robot's disc lies in the free space, clear of the present
        objects and of the other static discs."""
        free_space = FreeSpace(self.scene)
        distances = ObjectArrays.from_scene(self.scene)
        static = [(index, *self.static_position(index)) for index in range(len(self.scene.robots))
                  if index not in self.robot_indices]
        for position, (index, x, y) in enumerate(self.standing):
            radius = self.scene.robots[index].radius
            where = f"standing[{position}].at: the disc of {self.scene.robots[index].name!r} at ({x:.3f}, {y:.3f})"
            centre = np.array([[x, y]], float)
            if not free_space.contains_discs(centre, radius, tolerance=0.0)[0]:
                raise QueryError(f"{where} leaves the free space (room, exit gap and depot, walls included)")
            gaps = distances.distances(centre)[0]
            for object_index, scene_object in enumerate(self.scene.objects):
                if self.present >> object_index & 1 and gaps[object_index] < radius:
                    raise QueryError(f"{where} overlaps object {scene_object.name!r} (objects[{object_index}])")
            for other, ox, oy in static:
                other_radius = self.scene.robots[other].radius
                if other != index and float(np.hypot(x - ox, y - oy)) < radius + other_radius:
                    raise QueryError(f"{where} overlaps robot {self.scene.robots[other].name!r} standing at "
                                     f"({ox:.3f}, {oy:.3f})")

    def _check_ends(self) -> None:
        radii = self.radii
        alone = [CompositeChecker(self.scene, radii[position:position + 1], self.present, self.static_discs, 0.0)
                 for position in range(self.robots)]
        for which, states in (("start", self.starts), ("goal", self.goals)):
            for position in range(self.robots):
                if not alone[position].states_valid(states[position:position + 1][None])[0]:
                    why = self._why_invalid(states[position], radii[position])
                    raise QueryError(f"robots[{position}].{which}: the disc at ({states[position, 0]:.3f}, "
                                     f"{states[position, 1]:.3f}) {why}")
            for position in range(self.robots):
                for other in range(position):
                    gap = float(np.linalg.norm(states[position] - states[other])) - radii[position] - radii[other]
                    if gap < 0.0:
                        raise QueryError(f"robots[{position}].{which}: overlaps robots[{other}].{which} "
                                         f"({self._robot_name(position)} and {self._robot_name(other)}) "
                                         f"by {-gap:.3g} m")

    def _robot_name(self, position: int) -> str:
        return self.scene.robots[self.robot_indices[position]].name

    def _why_invalid(self, centre: np.ndarray, radius: float) -> str:
        """Why a single disc is refused, naming the object or parked robot it hits."""
        if not FreeSpace(self.scene).contains_discs(centre[None], radius, tolerance=0.0)[0]:
            return "leaves the free space (room, exit gap and depot, walls included)"
        distances = ObjectArrays.from_scene(self.scene).distances(centre[None])[0]
        for index, scene_object in enumerate(self.scene.objects):
            if self.present >> index & 1 and distances[index] < radius:
                return f"overlaps object {scene_object.name!r} (objects[{index}])"
        if self.static_discs_override is not None:
            for x, y, static_radius in self.static_discs:
                if float(np.hypot(centre[0] - x, centre[1] - y)) < radius + static_radius:
                    return f"overlaps the static disc at ({x:.3f}, {y:.3f})"
            return "is not a valid position"
        for index, robot in enumerate(self.scene.robots):
            if index in self.robot_indices:
                continue
            x, y = self.static_position(index)
            if float(np.hypot(centre[0] - x, centre[1] - y)) < radius + robot.radius:
                if any(standing == index for standing, _, _ in self.standing):
                    return f"overlaps robot {robot.name!r} (not in the query, it stands at ({x:.3f}, {y:.3f}))"
                return f"overlaps parked robot {robot.name!r} (not in the query, it stays at its start)"
        return "is not a valid position"

    @classmethod
    def from_dict(cls, data: Any) -> MultiRobotQuery:
        try:
            document = QueryDocument.model_validate(data)
        except ValidationError as error:
            formats = {"format": QUERY_FORMAT, "scene.format": SCENE_FORMAT}
            raise QueryError(describe_validation_error(error, formats)) from None
        return cls.from_document(document)

    @classmethod
    def load(cls, path: str | Path) -> MultiRobotQuery:
        """Read and check a query file; raises :class:`QueryError` naming the file
        and the field (see :func:`mrcr_ompl.documents.read_json_document` for what
        the reader refuses)."""
        document = read_json_document(path, "query", QueryError)
        try:
            return cls.from_dict(document)
        except QueryError as error:
            raise QueryError(error.reason, path) from None

    def to_dict(self) -> dict:
        if self.static_discs_override is not None:
            raise ValueError("static_discs_override: the mrcr-query/1 format cannot carry explicit static discs")
        document: dict[str, Any] = {
            "format": QUERY_FORMAT, "name": self.name,
            "scene": self.scene.model_dump(mode="json", exclude_none=True),
        }
        if self.present != (1 << len(self.scene.objects)) - 1:
            document["present"] = [o.name for i, o in enumerate(self.scene.objects) if self.present >> i & 1]
        document["robots"] = [{"name": self.scene.robots[index].name,
                               "start": [round(float(v), 9) for v in self.starts[position]],
                               "goal": [round(float(v), 9) for v in self.goals[position]]}
                              for position, index in enumerate(self.robot_indices)]
        if self.standing:
            document["standing"] = [{"name": self.scene.robots[index].name, "at": [round(x, 9), round(y, 9)]}
                                    for index, x, y in self.standing]
        document["time_limit"] = self.time_limit
        document["seed"] = self.seed
        return document

    def save(self, path: str | Path) -> None:
        """Write the query as indented JSON, atomically."""
        write_text_atomically(Path(path), json.dumps(self.to_dict(), indent=2) + "\n")


@dataclass
class QueryStats:
    """What a planner reports about one query run.

    Attributes
    ----------
    planning_time
        Wall-clock seconds until the result.
    collision_checks
        Composite state and motion checks made.
    path_length
        Sum over robots of their path lengths (m); ``inf`` without a path.
    makespan
        Duration (s) of the synchronized timed trajectories; ``inf`` without.
    time_to_first
        Seconds until the first solution; ``inf`` without.
    cost_progress
        (seconds since the start, best sum of path lengths in m) each time an
        anytime planner improved its solution.
    """

    planning_time: float = 0.0
    collision_checks: int = 0
    path_length: float = float("inf")
    makespan: float = float("inf")
    time_to_first: float = float("inf")
    cost_progress: list[tuple[float, float]] = field(default_factory=list)


@dataclass
class MultiRobotResult:
    """A planner's answer to a :class:`MultiRobotQuery`.

    ``path`` (m, k, 2) is the geometric composite path from the starts to the goals
    (synchronized straight-line motion between rows), ``trajectory`` its timing
    (:class:`~mrcr_ompl.timing.synchronized.SynchronizedTrajectory`);
    both are None unless ``status`` is SOLVED. ``message`` says why otherwise."""

    status: QueryStatus
    planner: str
    path: np.ndarray | None = None
    trajectory: SynchronizedTrajectory | None = None
    stats: QueryStats = field(default_factory=QueryStats)
    message: str = ""

    @property
    def solved(self) -> bool:
        return self.status is QueryStatus.SOLVED


def path_length(path: np.ndarray) -> float:
    """Sum over robots of the lengths (m) of a composite path (m, k, 2)."""
    path = np.asarray(path, float)
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=2).sum())
