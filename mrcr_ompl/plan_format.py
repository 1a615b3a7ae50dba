"""Plans in the ``mrcr-plan/1`` format (docs/formats.md): the data a planner writes.

A plan names its scene by name and content hash, lists which robot removes which
objects in which order, the pick and drop events, and a timed trajectory per robot
sampled at most 0.05 s apart. Times are in seconds, positions in metres, yaw in
radians. Checking a plan is :mod:`mrcr_ompl.validate`'s job, which shares no code
with this module beyond JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mrcr_ompl.documents import read_json_document, write_text_atomically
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
