"""A solved run's timed path, kept so that it can be drawn and checked later.

``mrcr compare`` keeps one file per solved run (``mrcr-solution/1``, documented
in docs/formats.md) beside its database: the query exactly as the run had it
(embedded, with the run's seed and time limit), the planner, and the
synchronized timed trajectory the planner returned (the one the run's cost and
makespan are measured on)::

    {"format": "mrcr-solution/1",
     "query": {...an mrcr-query/1 document...},
     "planner": "ompl-rrtconnect", "builtin": "ompl-rrtconnect", "run": 0, "seed": 7,
     "planning_time": 0.41, "path_length": 9.82, "makespan": 14.3,
     "trajectory": {"t": [0.0, 0.05, ...],
                    "robots": {"r1": {"x": [...], "y": [...]}, "r2": {...}}}}

:meth:`QuerySolution.check` checks it again with the exact composite checker
(:func:`~mrcr_ompl.coupled.trajectory_check.check_synchronized`, no clearance):
the trajectory starts at the query's starts and ends at its goals (within the
planner's goal tolerance), its sample times and every robot's speed and
acceleration are within limits, and the straight motion between samples never
leaves the free space or touches a present object, a standing robot or another
moving robot.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mrcr_ompl.coupled.query import MultiRobotQuery, QueryError
from mrcr_ompl.documents import describe_validation_error, read_json_document, write_text_atomically
from mrcr_ompl.timing import SynchronizedTrajectory

__all__ = ["SOLUTION_FORMAT", "QuerySolution", "SolutionError", "solution_file"]

SOLUTION_FORMAT = "mrcr-solution/1"

#: How far (m) the first sample may be from the query's starts.
START_TOLERANCE = 1e-9


class SolutionError(QueryError):
    """A solution file that cannot be accepted; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


Number = Annotated[float, Field(strict=True)]


class _RobotSamples(_Strict):
    x: list[Number]
    y: list[Number]


class _Trajectory(_Strict):
    t: list[Number] = Field(min_length=1)
    robots: dict[str, _RobotSamples]


class SolutionDocument(_Strict):
    """The JSON document of a solution file (``mrcr-solution/1``)."""

    format: Literal["mrcr-solution/1"]
    query: dict[str, Any]
    planner: str = Field(min_length=1, max_length=200)
    builtin: str = Field(min_length=1, max_length=200)
    run: int = Field(ge=0, strict=True)
    seed: int = Field(ge=0, strict=True)
    planning_time: Number = Field(ge=0.0)
    path_length: Number = Field(ge=0.0)
    makespan: Number = Field(ge=0.0)
    trajectory: _Trajectory


@dataclass(frozen=True)
class QuerySolution:
    """One solved run of a comparison.

    Attributes
    ----------
    query
        The query as the run had it (its seed is the run's seed).
    planner, builtin
        The planner's display name and the built-in planner it runs.
    run, seed
        The run index and its seed.
    planning_time, path_length, makespan
        Seconds until the result; sum over robots of path lengths in metres;
        the trajectory's duration in seconds.
    trajectory
        ``t`` (N,) seconds from 0, ``xy`` (N, k, 2) metres, robots in query order.
    """

    query: MultiRobotQuery
    planner: str
    builtin: str
    run: int
    seed: int
    planning_time: float
    path_length: float
    makespan: float
    trajectory: SynchronizedTrajectory

    @property
    def robot_names(self) -> list[str]:
        return [self.query.scene.robots[i].name for i in self.query.robot_indices]

    def to_dict(self) -> dict[str, Any]:
        t = np.asarray(self.trajectory.t, float)
        xy = np.asarray(self.trajectory.xy, float)
        # Full precision: a rounded sample could touch what the exact check keeps clear.
        robots = {name: {"x": xy[:, position, 0].tolist(), "y": xy[:, position, 1].tolist()}
                  for position, name in enumerate(self.robot_names)}
        return {"format": SOLUTION_FORMAT, "query": self.query.to_dict(), "planner": self.planner,
                "builtin": self.builtin, "run": self.run, "seed": self.seed,
                "planning_time": float(self.planning_time), "path_length": float(self.path_length),
                "makespan": float(self.makespan), "trajectory": {"t": t.tolist(), "robots": robots}}

    def save(self, path: str | Path) -> None:
        """Write the solution as JSON, atomically."""
        write_text_atomically(Path(path), json.dumps(self.to_dict(), allow_nan=False) + "\n")

    @classmethod
    def from_dict(cls, data: Any) -> QuerySolution:
        """Check a solution document; raises :class:`SolutionError` naming the field."""
        try:
            document = SolutionDocument.model_validate(data)
        except ValidationError as error:
            raise SolutionError(describe_validation_error(error, {"format": SOLUTION_FORMAT})) from None
        try:
            query = MultiRobotQuery.from_dict(document.query)
        except QueryError as error:  # its fields are named under query.
            raise SolutionError(f"query.{error.reason}") from None
        names = [query.scene.robots[i].name for i in query.robot_indices]
        given = list(document.trajectory.robots)
        if given != names:
            raise SolutionError(f"trajectory.robots: must be the query's robots in its order ({', '.join(names)}), "
                                f"got {', '.join(given) or 'none'}")
        count = len(document.trajectory.t)
        for name, samples in document.trajectory.robots.items():
            for axis in ("x", "y"):
                if len(getattr(samples, axis)) != count:
                    raise SolutionError(f"trajectory.robots.{name}.{axis}: {len(getattr(samples, axis))} values "
                                        f"for {count} times")
        xy = np.stack([np.stack([np.asarray(s.x, float), np.asarray(s.y, float)], axis=1)
                       for s in document.trajectory.robots.values()], axis=1)
        trajectory = SynchronizedTrajectory(np.asarray(document.trajectory.t, float), xy)
        return cls(query, document.planner, document.builtin, document.run, document.seed,
                   document.planning_time, document.path_length, document.makespan, trajectory)

    @classmethod
    def load(cls, path: str | Path) -> QuerySolution:
        """Read and check a solution file; raises :class:`SolutionError` naming the file and field."""
        document = read_json_document(path, "solution", SolutionError)
        try:
            return cls.from_dict(document)
        except SolutionError as error:
            raise SolutionError(error.reason, path) from None

    def check(self, query: MultiRobotQuery | None = None) -> list[str]:
        """Problems of the timed path in its query's world; empty when it is valid.

        Parameters
        ----------
        query
            The query to check against; default the embedded one. A different
            query (other robots, world, starts or goals) is a problem in itself.

        Returns
        -------
        list of str
            One line per problem, naming the robot(s) and the time.
        """
        from mrcr_ompl.coupled.trajectory_check import check_synchronized

        if query is not None:
            mine = {k: v for k, v in self.query.to_dict().items() if k not in ("name", "seed", "time_limit")}
            theirs = {k: v for k, v in query.to_dict().items() if k not in ("name", "seed", "time_limit")}
            if mine != theirs:
                return [f"the solution was made for another query than {query.name!r} (its robots, world, starts "
                        f"or goals differ)"]
        query = query or self.query
        problems = self._end_problems(query)
        problems += check_synchronized(query, self.trajectory, 0.0)
        duration = self.trajectory.duration
        if not math.isclose(duration, self.makespan, rel_tol=0.0, abs_tol=1e-6):
            problems.append(f"makespan: {self.makespan:g} s, but the trajectory lasts {duration:g} s")
        return problems

    def _end_problems(self, query: MultiRobotQuery) -> list[str]:
        from mrcr_ompl.coupled.planners import coupled_planner_names, planner_entry

        tolerance = planner_entry(self.builtin).goal_tolerance if self.builtin in coupled_planner_names() else 0.0
        xy = np.asarray(self.trajectory.xy, float)
        problems = []
        for which, row, targets, slack in (("start", xy[0], query.starts, START_TOLERANCE),
                                           ("goal", xy[-1], query.goals, tolerance)):
            miss = np.linalg.norm(row - targets, axis=1)
            for position in np.flatnonzero(miss > slack):
                problems.append(f"{self.robot_names[position]} is {miss[position]:.3g} m from its {which} at the "
                                f"trajectory's {'first' if which == 'start' else 'last'} sample (at most {slack:g} m)")
        return problems


def solution_file(folder: Path, query: str, planner: str, run: int) -> Path:
    """Where a comparison keeps the solution of (query, planner, run) under
    ``folder``: ``QUERY/PLANNER-runN.json``, names made safe for files."""
    return folder / _safe(query) / f"{_safe(planner)}-run{run}.json"


def _safe(name: str) -> str:
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).lstrip(".")
    return safe or "_"
