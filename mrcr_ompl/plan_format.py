"""Plans in the ``mrcr-plan/1`` format (docs/formats.md): the data a planner writes.

A plan names its scene by name and content hash, lists which robot removes which
objects in which order, the pick and drop events, and a timed trajectory per robot
sampled at most 0.05 s apart. Times are in seconds, positions in metres, yaw in
radians. Checking a plan is :mod:`mrcr_ompl.validate`'s job, which shares no code
with this module beyond JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mrcr_ompl.documents import DocumentError, json_type_name, read_json_document, write_text_atomically
from mrcr_ompl.scene import Scene

PLAN_FORMAT = "mrcr-plan/1"

#: The largest time step between trajectory samples the format allows, in seconds.
MAX_SAMPLE_INTERVAL = 0.05

EventKind = Literal["pick", "drop"]

#: The ``stats`` entries that the wall clock measures (seconds): they differ
#: between two runs that made the same plan.
WALL_CLOCK_STATS = ("execution_time",)


@dataclass(frozen=True)
class Event:
    """A pick or drop: the robot stands still from ``start`` to ``end`` (seconds)."""

    robot: str
    kind: EventKind
    object: str
    start: float
    end: float


@dataclass
class RobotTrajectory:
    """Samples of one robot's pose: times (s), x and y (m), yaw (rad)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray

    def to_json(self) -> dict[str, list[float]]:
        return {name: [round(float(value), 9) for value in getattr(self, name)] for name in ("t", "x", "y", "yaw")}


@dataclass(kw_only=True)
class Plan:
    """A complete MRCR solution in memory; :meth:`to_json` gives mrcr-plan/1.

    Made by keyword only: of its twelve fields, several are strings or numbers
    that a positional call could swap unnoticed. Times in seconds.
    """

    scene_name: str
    scene_sha256: str
    task_planner: str
    motion_planner: str
    lookahead: bool
    seed: int
    makespan: float
    planning_time: float
    assignments: dict[str, list[str]]
    events: list[Event]
    trajectories: dict[str, RobotTrajectory]
    stats: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": PLAN_FORMAT,
            "scene": {"name": self.scene_name, "sha256": self.scene_sha256},
            "task_planner": self.task_planner,
            "motion_planner": self.motion_planner,
            "lookahead": self.lookahead,
            "seed": self.seed,
            "makespan": round(float(self.makespan), 9),
            "planning_time": round(float(self.planning_time), 6),
            "assignments": self.assignments,
            "events": [
                {"robot": e.robot, "kind": e.kind, "object": e.object,
                 "start": round(float(e.start), 9), "end": round(float(e.end), 9)}
                for e in self.events
            ],
            "trajectories": {name: trajectory.to_json() for name, trajectory in self.trajectories.items()},
            "stats": self.stats,
        }

    def without_wall_clock(self) -> Plan:
        """This plan without what the wall clock measured: ``planning_time`` 0 and
        the ``stats`` entries of :data:`WALL_CLOCK_STATS` left out, so that two
        runs that made the same plan write the same bytes."""
        return replace(self, planning_time=0.0,
                       stats={key: value for key, value in self.stats.items() if key not in WALL_CLOCK_STATS})

    def save(self, path: str | Path) -> None:
        """Write the plan atomically: either the whole file or nothing."""
        write_text_atomically(Path(path), json.dumps(self.to_json(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read an ``mrcr-plan/1`` file (through the safe reader).

        Only the structure is checked here (every field there, of its type,
        no unknown ones); whether the plan solves its scene is
        :func:`mrcr_ompl.validate.validate_plan`'s job.

        Raises
        ------
        mrcr_ompl.documents.DocumentError
            Naming the file, the field and the reason (a
            :class:`~mrcr_ompl.errors.BadInput`, exit code 2).
        """
        document = read_plan_document(path)
        try:
            return cls.from_json(document)
        except DocumentError as error:
            raise DocumentError(error.reason, path) from None

    @classmethod
    def from_json(cls, document: Mapping[str, Any]) -> Plan:
        """The plan of a parsed ``mrcr-plan/1`` object (see :meth:`load`).

        Raises
        ------
        mrcr_ompl.documents.DocumentError
            Naming the field and the reason.
        """
        unknown = sorted(set(document) - set(_PLAN_FIELDS) - {"stats"})
        if unknown:
            raise DocumentError(f"{unknown[0]}: unknown field (a plan has {', '.join(_PLAN_FIELDS)}, stats)")
        missing = [name for name in _PLAN_FIELDS if name not in document]
        if missing:
            raise DocumentError(f"{missing[0]}: missing")
        if document["format"] != PLAN_FORMAT:
            raise DocumentError(f"format: expected {PLAN_FORMAT!r}, got {document['format']!r}")
        scene = _expect(document["scene"], dict, "scene")
        if set(scene) != {"name", "sha256"}:
            raise DocumentError("scene: must be {name, sha256}")
        assignments = _expect(document["assignments"], dict, "assignments")
        events = []
        for index, event in enumerate(_expect(document["events"], list, "events")):
            where = f"events[{index}]"
            event = _expect(event, dict, where)
            if set(event) != {"robot", "kind", "object", "start", "end"}:
                raise DocumentError(f"{where}: must be {{robot, kind, object, start, end}}")
            if event["kind"] not in ("pick", "drop"):
                raise DocumentError(f"{where}.kind: must be 'pick' or 'drop', got {event['kind']!r}")
            events.append(Event(_expect(event["robot"], str, f"{where}.robot"), event["kind"],
                                _expect(event["object"], str, f"{where}.object"),
                                _number(event["start"], f"{where}.start"), _number(event["end"], f"{where}.end")))
        trajectories = {}
        for robot, samples in _expect(document["trajectories"], dict, "trajectories").items():
            where = f"trajectories.{robot}"
            samples = _expect(samples, dict, where)
            if set(samples) != {"t", "x", "y", "yaw"}:
                raise DocumentError(f"{where}: must be {{t, x, y, yaw}}")
            arrays = {}
            for name in ("t", "x", "y", "yaw"):
                values = _expect(samples[name], list, f"{where}.{name}")
                arrays[name] = np.array([_number(value, f"{where}.{name}") for value in values], dtype=float)
            if len({len(values) for values in arrays.values()}) != 1:
                raise DocumentError(f"{where}: t, x, y and yaw must have the same length")
            trajectories[robot] = RobotTrajectory(arrays["t"], arrays["x"], arrays["y"], arrays["yaw"])
        seed = document["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise DocumentError(f"seed: expected an integer, got {seed!r}")
        return cls(scene_name=_expect(scene["name"], str, "scene.name"),
                   scene_sha256=_expect(scene["sha256"], str, "scene.sha256"),
                   task_planner=_expect(document["task_planner"], str, "task_planner"),
                   motion_planner=_expect(document["motion_planner"], str, "motion_planner"),
                   lookahead=_expect(document["lookahead"], bool, "lookahead"), seed=seed,
                   makespan=_number(document["makespan"], "makespan"),
                   planning_time=_number(document["planning_time"], "planning_time"),
                   assignments={robot: [_expect(name, str, f"assignments.{robot}")
                                        for name in _expect(names, list, f"assignments.{robot}")]
                                for robot, names in assignments.items()},
                   events=events, trajectories=trajectories,
                   stats=dict(_expect(document.get("stats", {}), dict, "stats")))


#: The fields every plan has (``stats`` is optional).
_PLAN_FIELDS = ("format", "scene", "task_planner", "motion_planner", "lookahead", "seed", "makespan",
                "planning_time", "assignments", "events", "trajectories")


def _expect(value: Any, kind: type, where: str) -> Any:
    """``value`` if it is a ``kind``; else a DocumentError naming ``where``."""
    if not isinstance(value, kind):
        raise DocumentError(f"{where}: expected {json_type_name(kind())}, got {json_type_name(value)}")
    return value


def _number(value: Any, where: str) -> float:
    """A finite JSON number as a float; else a DocumentError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DocumentError(f"{where}: expected a finite number, got {json_type_name(value)}")
    return float(value)


def read_plan_document(path: str | Path) -> dict[str, Any]:
    """Read a plan file as its JSON object, through the safe reader.

    Checking the fields is :func:`mrcr_ompl.validate.validate_plan`'s job; this
    refuses only what is not a JSON object a plan could be (see
    :func:`mrcr_ompl.documents.read_json_document`).

    Raises
    ------
    mrcr_ompl.documents.DocumentError
        Naming the file and the reason, e.g. ``plan.json: this is a scene
        (mrcr-scene/1), not a plan; ...``.
    """
    return read_json_document(path, "plan")


def plan_header(scene: Scene) -> tuple[str, str]:
    """The (name, sha256) pair by which a plan refers to its scene."""
    return scene.name, scene.sha256()
