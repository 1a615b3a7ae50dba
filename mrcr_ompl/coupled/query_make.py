"""Motion queries made from a scene or from a moment of a plan.

A motion query (:class:`~mrcr_ompl.coupled.query.MultiRobotQuery`, the
``mrcr-query/1`` file) is the problem every coupled motion planner answers. This
module makes one the way a robotics user describes it, instead of writing the
file by hand:

* :func:`query_from_scene`: some robots of a scene drive from their parking
  spots (or given positions) to goals, each an explicit point, the grasp pose
  beside an object (where the robot stands to pick it), or its parking spot;
* :func:`query_from_plan`: the moment ``at`` of a plan (or the start of one leg
  of one robot, the drive between two of its events): the robots that are
  driving then start where they are and go to where their current leg ends;
  the others stand where they are; the objects still in the world are those
  not yet lifted.

Both check the query they make as a query file is checked
(:meth:`~mrcr_ompl.coupled.query.MultiRobotQuery.from_dict`) and raise
:class:`~mrcr_ompl.coupled.query.QueryError` naming the robot, object or
option otherwise.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrcr_ompl.coupled.query import QUERY_FORMAT, MultiRobotQuery, QueryError
from mrcr_ompl.scene import Scene

__all__ = ["PARKING", "PlanLeg", "Target", "clearance_warnings", "parse_target", "plan_legs", "query_from_plan",
           "query_from_scene"]

#: The target that names a robot's parking spot, its start pose in the scene.
PARKING = "parking"

#: Where a robot starts or ends: a point (x, y) in metres, an object's name (the
#: grasp pose beside it) or :data:`PARKING`.
Target = tuple[float, float] | str

#: Positions closer than this (m) are the same position (a robot that has not moved).
SAME_POSITION = 1e-6


def parse_target(text: str) -> Target:
    """A target as the command line gives it: ``x,y`` in metres, an object's
    name, or ``parking``. Raises ValueError for ``x,y`` that is not two finite
    numbers."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) == 2:
        try:
            x, y = float(parts[0]), float(parts[1])
        except ValueError:
            return text.strip()
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"{text!r}: x,y must be finite numbers of metres")
        return (x, y)
    return text.strip()


def query_from_scene(scene: Scene, *, robots: Iterable[str] | None = None,
                     goals: Mapping[str, Target] | None = None, starts: Mapping[str, Target] | None = None,
                     present: Iterable[str] | None = None, removed: Iterable[str] = (), name: str = "query",
                     time_limit: float = 10.0, seed: int = 0) -> MultiRobotQuery:
    """A motion query on ``scene``: robots from starts to goals in a world of objects.

    Parameters
    ----------
    scene
        The instance; embedded in the query.
    robots
        Names of the robots that move, in the order of the composite state.
        Default: the robots named in ``starts`` or ``goals``, in scene order.
        The others stand at their parking spots (their scene starts).
    goals, starts
        By robot name: a point (x, y) in metres, an object's name for the grasp
        pose beside it (the end of the cost oracle's shortest path from the
        robot's parking spot to a free pose that can pick it, in this world), or
        :data:`PARKING`. A robot's start defaults to its parking spot, its goal
        to its parking spot when it starts elsewhere; a robot that would start
        and end at its parking spot must be given a goal.
    present
        The objects in the world. Default: every object, except those a robot
        starts beside (it has just lifted them and carries them) and those in
        ``removed``.
    removed
        Objects taken out of the default ``present``.
    name, time_limit, seed
        The query's name (1 to 64 printable characters), its time limit in
        seconds and its seed (see the ``mrcr-query/1`` format).

    Returns
    -------
    MultiRobotQuery
        Checked as a query file is.

    Raises
    ------
    QueryError
        Naming the robot, object or field: an unknown name, a robot without a
        goal, an object no grasp pose can reach, or an invalid start or goal.
    """
    goals, starts = dict(goals or {}), dict(starts or {})
    robot_names = [robot.name for robot in scene.robots]
    object_names = [scene_object.name for scene_object in scene.objects]
    for option, given in (("starts", starts), ("goals", goals)):
        for robot in given:
            if robot not in robot_names:
                raise QueryError(f"{option}: no robot {robot!r} in the scene (robots: {', '.join(robot_names)})")
    moving = list(robots) if robots is not None else [r for r in robot_names if r in starts or r in goals]
    if not moving:
        raise QueryError("robots: no robot moves; name the robots and give their goals")
    for robot in moving:
        if robot not in robot_names:
            raise QueryError(f"robots: no robot {robot!r} in the scene (robots: {', '.join(robot_names)})")
    for option, given in (("starts", starts), ("goals", goals)):
        for robot in given:
            if robot not in moving:
                raise QueryError(f"{option}: robot {robot!r} is not among the moving robots ({', '.join(moving)})")
    for robot in moving:
        for option, given in (("starts", starts), ("goals", goals)):
            target = given.get(robot)
            if isinstance(target, str) and target != PARKING and target not in object_names:
                raise QueryError(f"{option}: {robot}={target}: not x,y, an object of the scene or {PARKING!r} "
                                 f"(objects: {', '.join(object_names) or 'none'})")
            if isinstance(target, str) and target == PARKING and target in object_names:
                raise QueryError(f"{option}: {robot}={target}: an object is called {PARKING!r} too; give x,y")
    if present is None:
        carried = {target for target in starts.values() if isinstance(target, str) and target != PARKING}
        gone = carried | set(removed)
        for unknown in sorted(gone - set(object_names)):
            raise QueryError(f"removed: no object {unknown!r} in the scene")
        present_names = [o for o in object_names if o not in gone]
    else:
        present_names = list(present)
        if list(removed):
            raise QueryError("removed: give either the present objects or the removed ones, not both")
    unknown_present = [o for o in present_names if o not in object_names]
    if unknown_present:
        raise QueryError(f"present: no object {unknown_present[0]!r} in the scene")
    mask = sum(1 << object_names.index(o) for o in set(present_names))
    oracle = None
    entries = []
    for robot in moving:
        index = robot_names.index(robot)
        parking = (float(scene.robots[index].start[0]), float(scene.robots[index].start[1]))
        start_target, goal_target = starts.get(robot, PARKING), goals.get(robot)
        if goal_target is None:
            if start_target == PARKING:
                raise QueryError(f"goals: robot {robot!r} starts at its parking spot, its default goal; "
                                 f"give it a goal (x,y, an object or {PARKING})")
            goal_target = PARKING
        ends = []
        for option, target in (("starts", start_target), ("goals", goal_target)):
            if isinstance(target, tuple):
                ends.append([float(target[0]), float(target[1])])
            elif target == PARKING:
                ends.append(list(parking))
            else:
                if oracle is None:
                    from mrcr_ompl.oracle import CostOracle

                    oracle = CostOracle(scene)
                path = oracle.path(index, object_names.index(target), mask)
                if path is None:
                    raise QueryError(f"{option}: {robot}={target}: no grasp pose of {target!r} that {robot} can "
                                     f"reach from its parking spot in this world")
                ends.append([round(float(v), 9) for v in path.waypoints[-1]])
        entries.append({"name": robot, "start": ends[0], "goal": ends[1]})
    document: dict[str, Any] = {"format": QUERY_FORMAT, "name": name,
                                "scene": scene.model_dump(mode="json", exclude_none=True),
                                "present": [o for o in object_names if o in set(present_names)],
                                "robots": entries, "time_limit": time_limit, "seed": seed}
    return MultiRobotQuery.from_dict(document)


@dataclass(frozen=True)
class PlanLeg:
    """One robot's drive between two of its events in a plan (or from its start
    to its first event, or from its last event to the end): ``number`` counts
    from 1, times in seconds, positions in metres."""

    robot: str
    number: int
    start_time: float
    end_time: float
    start: tuple[float, float]
    end: tuple[float, float]

    @property
    def moves(self) -> bool:
        return math.dist(self.start, self.end) > SAME_POSITION


@dataclass(frozen=True)
class _Samples:
    t: np.ndarray
    xy: np.ndarray

    def at(self, time: float) -> np.ndarray:
        return np.array([np.interp(time, self.t, self.xy[:, 0]), np.interp(time, self.t, self.xy[:, 1])])


def _plan_document(plan: Any) -> Mapping[str, Any]:
    return plan.to_json() if hasattr(plan, "to_json") else plan


def _samples(plan: Mapping[str, Any], scene: Scene) -> dict[str, _Samples]:
    trajectories = plan.get("trajectories")
    if not isinstance(trajectories, Mapping):
        raise QueryError("trajectories: missing, the plan has no motion to take a query from")
    samples = {}
    for robot in scene.robots:
        trajectory: Any = trajectories.get(robot.name)
        try:
            t = np.asarray(trajectory["t"], dtype=float)
            xy = np.stack([np.asarray(trajectory["x"], dtype=float), np.asarray(trajectory["y"], dtype=float)],
                          axis=1)
        except (KeyError, TypeError, ValueError):
            raise QueryError(f"trajectories.{robot.name}: missing or not {{t, x, y}} lists of numbers") from None
        if len(t) == 0 or len(t) != len(xy) or np.any(np.diff(t) <= 0) or not np.isfinite(xy).all():
            raise QueryError(f"trajectories.{robot.name}: needs samples at strictly increasing times")
        samples[robot.name] = _Samples(t, xy)
    return samples


def _events(plan: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    events = plan.get("events")
    if not isinstance(events, list) or not all(isinstance(e, Mapping) for e in events):
        raise QueryError("events: missing or not a list of events")
    return sorted(events, key=lambda e: float(e["start"]))


def plan_legs(plan: Any, scene: Scene) -> dict[str, list[PlanLeg]]:
    """Every robot's legs in a plan (an ``mrcr-plan/1`` document or a Plan), by
    robot name: the drives between its events, numbered from 1 in time order."""
    document = _plan_document(plan)
    samples, events = _samples(document, scene), _events(document)
    legs: dict[str, list[PlanLeg]] = {}
    for robot in scene.robots:
        track = samples[robot.name]
        mine = [e for e in events if e.get("robot") == robot.name]
        bounds = [0.0, *[t for e in mine for t in (float(e["start"]), float(e["end"]))], float(track.t[-1])]
        legs[robot.name] = [PlanLeg(robot.name, number + 1, bounds[2 * number], bounds[2 * number + 1],
                                    tuple(track.at(bounds[2 * number])), tuple(track.at(bounds[2 * number + 1])))
                            for number in range(len(bounds) // 2)]
    return legs


def query_from_plan(plan: Any, scene: Scene, *, at: float | None = None, leg: tuple[str, int] | None = None,
                    name: str = "query", time_limit: float = 10.0, seed: int = 0) -> MultiRobotQuery:
    """The motion query of a moment of a plan: who drives, from where to where,
    in the world as it is then.

    At time ``at``, a robot that is not in a pick or drop event (an event spans
    [start, end)) and whose current leg still takes it somewhere moves: its
    start is where it is at ``at`` and its goal where the leg ends (the pose of
    its next event, or its final pose). Every other robot stands where it is
    (the query's ``standing``, when that is not its parking spot). The objects
    present are those not yet lifted: an object leaves the world at the end of
    its pick.

    Parameters
    ----------
    plan
        An ``mrcr-plan/1`` document (dict) or a :class:`~mrcr_ompl.plan_format.Plan`,
        made for ``scene`` (its name and SHA-256 are checked).
    scene
        The plan's scene.
    at
        The moment, in seconds from the plan's start, in [0, makespan].
    leg
        (robot name, leg number from 1) instead of ``at``: the moment that leg
        starts (see :func:`plan_legs`); the robot moves in the query.
    name, time_limit, seed
        As for :func:`query_from_scene`.

    Raises
    ------
    QueryError
        The plan is not of this scene, the time is outside the plan, the leg
        does not exist or goes nowhere, no robot moves at that time, or the
        query it gives is invalid (naming the field).
    """
    document = _plan_document(plan)
    reference = document.get("scene")
    if not (isinstance(reference, Mapping) and reference.get("name") == scene.name
            and reference.get("sha256") == scene.sha256()):
        raise QueryError(f"scene: the plan was not made for scene {scene.name!r} (sha256 {scene.sha256()[:12]}...)")
    if (at is None) == (leg is None):
        raise QueryError("give the moment as either a time or a leg, not both or neither")
    samples, events = _samples(document, scene), _events(document)
    makespan = max(float(track.t[-1]) for track in samples.values())
    if leg is not None:
        leg_robot, number = leg
        legs = plan_legs(document, scene)
        if leg_robot not in legs:
            raise QueryError(f"leg: no robot {leg_robot!r} in the scene (robots: {', '.join(legs)})")
        if not 1 <= number <= len(legs[leg_robot]):
            raise QueryError(f"leg: {leg_robot} has legs 1 to {len(legs[leg_robot])}, not {number}")
        chosen = legs[leg_robot][number - 1]
        if not chosen.moves:
            raise QueryError(f"leg: leg {number} of {leg_robot} goes nowhere (it stays at "
                             f"({chosen.start[0]:.3f}, {chosen.start[1]:.3f}))")
        at = chosen.start_time
    assert at is not None
    if not (math.isfinite(at) and 0.0 <= at <= makespan):
        raise QueryError(f"at: {at:g} s is outside the plan's time range [0, {makespan:g}] s")
    lifted = {str(e["object"]) for e in events if e.get("kind") == "pick" and float(e["end"]) <= at}
    entries, standing = [], []
    for robot in scene.robots:
        track = samples[robot.name]
        here = track.at(at)
        mine = [e for e in events if e.get("robot") == robot.name]
        busy = any(float(e["start"]) <= at < float(e["end"]) for e in mine)
        starts = [float(e["start"]) for e in mine]
        upcoming = bisect.bisect_left(starts, at)
        leg_end = starts[upcoming] if upcoming < len(starts) else float(track.t[-1])
        there = track.at(leg_end)
        if not busy and math.dist(here, there) > SAME_POSITION:
            entries.append({"name": robot.name, "start": [round(float(v), 9) for v in here],
                            "goal": [round(float(v), 9) for v in there]})
        elif math.dist(here, robot.start[:2]) > SAME_POSITION:
            standing.append({"name": robot.name, "at": [round(float(v), 9) for v in here]})
    if not entries:
        raise QueryError(f"at: no robot is driving at {at:g} s (each is in a pick or drop, or done)")
    query_document: dict[str, Any] = {
        "format": QUERY_FORMAT, "name": name, "scene": scene.model_dump(mode="json", exclude_none=True),
        "present": [o.name for o in scene.objects if o.name not in lifted], "robots": entries,
        "time_limit": time_limit, "seed": seed}
    if standing:
        query_document["standing"] = standing
    return MultiRobotQuery.from_dict(query_document)


def clearance_warnings(query: MultiRobotQuery, clearance: float | None = None) -> list[str]:
    """Starts and goals that are valid but closer than ``clearance`` (m; default
    the coupled planners' planning clearance) to an obstacle or to each other.

    Such a query is a fair query, but the sampling planners, which keep that
    clearance, refuse its start or goal as invalid (a plan's pick poses often
    stand that close to their objects); vg-rvo does not.
    """
    if clearance is None:
        from mrcr_ompl.coupled.planners import PLANNING_CLEARANCE

        clearance = PLANNING_CLEARANCE
    from mrcr_ompl.coupled.collision import CompositeChecker

    warnings = []
    radii = query.radii
    for which, states in (("start", query.starts), ("goal", query.goals)):
        if query.checker(clearance).states_valid(states[None])[0]:
            continue
        alone_ok = True
        for position, index in enumerate(query.robot_indices):
            alone = CompositeChecker(query.scene, radii[position:position + 1], query.present, query.static_discs,
                                     clearance)
            if not alone.states_valid(states[position:position + 1][None])[0]:
                alone_ok = False
                warnings.append(f"robots[{position}].{which}: {query.scene.robots[index].name} stands closer than "
                                f"{clearance:g} m to a wall, an object or a standing robot")
        if alone_ok:
            warnings.append(f"robots: two {which}s are closer than {2 * clearance:g} m to each other")
    return warnings
