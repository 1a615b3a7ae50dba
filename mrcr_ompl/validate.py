"""An independent checker of ``mrcr-plan/1`` plans against their scene (docs/formats.md).

The validator shares no code with the planners: it imports only the scene data
model, the safe JSON reader, numpy and the standard library, parses the raw plan
JSON itself and does its own geometry. A bug in the planners' geometry therefore
cannot hide the same bug here.

Motion between two trajectory samples is the straight line between them, so every
collision rule is checked *continuously*: robot-robot clearance is the exact
minimum distance of the relative linear motion on each interval of the merged
sample times, and clearance from walls and objects is the segment-to-segment
distance of each swept centre segment.

Rule ids (stable; tools may match on them)
------------------------------------------
``format``                 the plan is not well-formed mrcr-plan/1 (names the field)
``scene-mismatch``         the plan names another scene (name or sha256)
``unknown-robot``          a robot name that the scene does not have
``unknown-object``         an object name that the scene does not have
``missing-trajectory``     a robot of the scene has no trajectory
``time-order``             t[0] is not 0 or the sample times do not strictly increase
``sample-interval``        two samples more than 0.05 s apart
``start-pose``             the first sample is not the robot's start pose
``makespan``               makespan differs from the last sample time or the end of
                           the last event, or an event ends after it
``event-time``             an event starts before 0 or ends before it starts
``event-duration``         a pick or drop shorter than the scene's pick/drop time
``pick-count``             an object is not picked exactly once
``drop-count``             an object is not dropped exactly once
``drop-without-pick``      an object is dropped but never picked
``drop-robot``             an object is dropped by another robot than picked it
``drop-before-pick``       a drop starts before the pick of that object has ended
``carry-one``              a robot picks while still carrying an object
``event-overlap``          two events of one robot overlap in time
``assignment-mismatch``    ``assignments`` does not list a robot's picks in order
``moves-during-event``     a robot moves during one of its picks or drops
``reach``                  a pick from too far away, reaching across a wall, or of an
                           object already removed
``drop-outside-depot``     a drop with the robot centre outside the depot
``object-collision``       a robot disc overlaps an object still in the world
``free-space``             a robot disc leaves the workspace, exit gap and depot
``robot-robot-collision``  two robot discs overlap
``speed-limit``            a sample interval faster than max_speed
``accel-limit``            a second difference above max_accel
``yaw-rate``               a sample interval turning faster than max_yaw_rate
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mrcr_ompl.documents import read_json_document
from mrcr_ompl.scene import Robot, Scene, SceneObject

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

PLAN_FORMAT = "mrcr-plan/1"

#: The largest time between consecutive trajectory samples, in seconds (the plan format's rule).
MAX_SAMPLE_INTERVAL = 0.05
#: Slack on :data:`MAX_SAMPLE_INTERVAL`, in seconds, for times rounded when written.
SAMPLE_INTERVAL_SLACK = 1e-9

#: Relative speed slack: a robot may reach ``max_speed * (1 + SPEED_SLACK_FRACTION)``.
SPEED_SLACK_FRACTION = 0.01
#: Absolute speed slack added on top, in m/s.
SPEED_SLACK_ABSOLUTE = 1e-3

#: Relative acceleration slack: second differences sample the acceleration coarsely.
ACCEL_SLACK_FRACTION = 0.05
#: Absolute acceleration slack added on top, in m/s^2.
ACCEL_SLACK_ABSOLUTE = 1e-2

#: Relative yaw-rate slack: a robot may turn at ``max_yaw_rate * (1 + YAW_RATE_SLACK_FRACTION)``.
YAW_RATE_SLACK_FRACTION = 0.01

#: Distances (in metres) may fall short of a clearance or overshoot a bound by this much.
GEOMETRIC_TOLERANCE = 1e-6
#: How far (in metres) a robot may drift during a pick or drop and still count as still.
STATIONARY_TOLERANCE = 1e-6
#: Tolerance (in seconds) when comparing makespan, event times and the first sample time.
TIME_TOLERANCE = 1e-6
#: Tolerance (in radians) on the start yaw.
ANGLE_TOLERANCE = 1e-6

#: At most this many violations of one rule are listed; the rest are counted.
MAX_VIOLATIONS_PER_RULE = 50
#: At most this many lines in :meth:`ValidationReport.summary`.
MAX_SUMMARY_LINES = 20


@dataclass(frozen=True)
class Violation:
    """One broken rule.

    Attributes
    ----------
    rule
        Short stable id, one of those listed in the module docstring.
    message
        Human-readable description naming the robot, object and time.
    robot
        The robot concerned, if any.
    time
        When it happens, in seconds from the plan start, if it has a time.
    """

    rule: str
    message: str
    robot: str | None = None
    time: float | None = None


@dataclass(frozen=True)
class ValidationReport:
    """Everything wrong with a plan; an empty tuple of violations means valid."""

    violations: tuple[Violation, ...]

    @property
    def valid(self) -> bool:
        """True when the plan breaks no rule."""
        return not self.violations

    @property
    def rules(self) -> frozenset[str]:
        """The ids of the rules the plan breaks."""
        return frozenset(violation.rule for violation in self.violations)

    def summary(self) -> str:
        """``"valid"``, or one ``rule: message`` line per violation (at most
        :data:`MAX_SUMMARY_LINES`, then how many more there are)."""
        if self.valid:
            return "valid"
        lines = [f"{violation.rule}: {violation.message}" for violation in self.violations[:MAX_SUMMARY_LINES]]
        hidden = len(self.violations) - MAX_SUMMARY_LINES
        if hidden > 0:
            lines.append(f"... and {hidden} more violations")
        return "\n".join(lines)


def validate_plan_file(plan_path: str | Path, scene_path: str | Path) -> ValidationReport:
    """Validate a plan file against a scene file.

    Parameters
    ----------
    plan_path
        An ``mrcr-plan/1`` JSON file.
    scene_path
        The ``mrcr-scene/1`` JSON file it was planned for.

    Raises
    ------
    ValueError
        When either file cannot be read, or is not a JSON object of its kind
        (:func:`mrcr_ompl.documents.read_json_document` says what it refuses: not
        UTF-8, too large or too deep, numbers that are not finite, a scene or
        query given as the plan); the message names the file and the reason. A
        bad scene raises :class:`mrcr_ompl.scene.SceneError`, a ValueError too. A
        plan object with malformed fields is not an error: it gives a report with
        ``format`` violations.
    """
    scene = Scene.load(scene_path)
    plan = read_json_document(plan_path, "plan")
    return validate_plan(plan, scene)


#: The largest magnitude (s or m) a plan's times and coordinates may hold; far
#: beyond any real plan, and small enough that no check overflows a double.
PLAN_NUMBER_LIMIT = 1e9


def validate_plan(plan: Any, scene: Scene) -> ValidationReport:
    """Check every rule of the plan format (the rule ids of the module docstring).

    Parameters
    ----------
    plan
        A :class:`~mrcr_ompl.plan_format.Plan`, or the parsed plan JSON (normally a
        dict). Anything malformed is reported as a ``format`` violation naming the
        field; this function does not raise on it.
    scene
        The scene the plan claims to solve.

    Returns
    -------
    ValidationReport
        All violations found, at most :data:`MAX_VIOLATIONS_PER_RULE` per rule.
    """
    found = _Violations()
    if not isinstance(plan, Mapping) and callable(getattr(plan, "to_json", None)):
        # A Plan object: the validator checks the file format, not the class.
        plan = plan.to_json()
    if not isinstance(plan, Mapping):
        found.add("format", f"a plan must be a JSON object, got {type(plan).__name__}")
        return found.report()

    _check_header(plan, scene, found)
    makespan = _read_number(plan, "makespan", "makespan", found)
    events = _read_events(plan, scene, found)
    trajectories = _read_trajectories(plan, scene, found)

    _check_event_times(scene, events, makespan, found)
    _check_event_logic(scene, events, found)
    _check_assignments(plan, scene, events, found)

    removal_times = _removal_times(scene, events)
    walls = _wall_segments(scene)
    timed: dict[str, _Trajectory] = {}
    for robot in scene.robots:
        trajectory = trajectories.get(robot.name)
        if trajectory is None:
            continue
        _check_start_pose(robot, trajectory, found)
        _check_free_space(robot, trajectory, scene, walls, found)
        if not _check_sample_times(robot, trajectory, makespan, found):
            # Checks below interpolate in time, which needs increasing times.
            continue
        timed[robot.name] = trajectory
        _check_kinematics(robot, trajectory, found)
        _check_object_collisions(robot, trajectory, scene, removal_times, found)
        _check_event_poses(robot, trajectory, scene, [e for e in events if e.robot == robot.name], found)
    _check_robot_pairs(scene, timed, found)
    return found.report()


# -- collecting -----------------------------------------------------------------


class _Violations:
    """Collects violations, keeping at most MAX_VIOLATIONS_PER_RULE per rule."""

    def __init__(self) -> None:
        self._kept: list[Violation] = []
        self._counts: dict[str, int] = {}

    def add(self, rule: str, message: str, robot: str | None = None, time: float | None = None) -> None:
        count = self._counts.get(rule, 0)
        self._counts[rule] = count + 1
        if count < MAX_VIOLATIONS_PER_RULE:
            self._kept.append(Violation(rule, message, robot, None if time is None else float(time)))

    def report(self) -> ValidationReport:
        unlisted = [
            Violation(rule, f"{count - MAX_VIOLATIONS_PER_RULE} more {rule} violations not listed")
            for rule, count in self._counts.items()
            if count > MAX_VIOLATIONS_PER_RULE
        ]
        return ValidationReport(tuple(self._kept + unlisted))


# -- parsing ----------------------------------------------------------------------

_MISSING = object()


@dataclass(frozen=True)
class _Event:
    index: int
    robot: str
    kind: str
    object: str
    start: float
    end: float

    def describe(self) -> str:
        return f"{self.robot}'s {self.kind} of {self.object} [{self.start:.3f}, {self.end:.3f}] s"


@dataclass(frozen=True)
class _Trajectory:
    t: FloatArray  # (n,) seconds
    xy: FloatArray  # (n, 2) metres
    yaw: FloatArray  # (n,) radians


def _is_number(value: Any) -> bool:
    # JSON true/false parse to bool, which Python counts as int. numpy scalars are
    # accepted for plans built in memory and validated without a JSON round trip.
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _all_numbers(values: list[Any]) -> bool:
    # The common case (plain JSON numbers) is decided by the set of types, in C.
    return set(map(type, values)) <= {int, float} or all(_is_number(item) for item in values)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _field(container: Mapping[str, Any], key: str, path: str, found: _Violations) -> Any:
    if key not in container:
        found.add("format", f"missing field {path}")
        return _MISSING
    return container[key]


def _read_number(container: Mapping[str, Any], key: str, path: str, found: _Violations) -> float | None:
    value = _field(container, key, path, found)
    if value is _MISSING:
        return None
    if not _is_number(value) or not math.isfinite(value):
        found.add("format", f"{path} must be a finite number, got {_short(value)}")
        return None
    if abs(value) > PLAN_NUMBER_LIMIT:
        found.add("format", _beyond_limit(path, float(value)))
        return None
    return float(value)


def _read_string(container: Mapping[str, Any], key: str, path: str, found: _Violations) -> str | None:
    value = _field(container, key, path, found)
    if value is _MISSING:
        return None
    if not isinstance(value, str):
        found.add("format", f"{path} must be a string, got {_short(value)}")
        return None
    return value


def _beyond_limit(path: str, value: float) -> str:
    return f"{path} is {value:g}, beyond the +-{PLAN_NUMBER_LIMIT:g} a plan's times and coordinates may hold"


def _read_samples(container: Mapping[str, Any], key: str, path: str, found: _Violations) -> FloatArray | None:
    value = _field(container, key, path, found)
    if value is _MISSING:
        return None
    if not isinstance(value, list) or not _all_numbers(value):
        found.add("format", f"{path} must be a list of numbers")
        return None
    samples = np.asarray(value, dtype=float)
    not_finite = np.flatnonzero(~np.isfinite(samples))
    if not_finite.size:
        found.add("format", f"{path}[{not_finite[0]}] is {samples[not_finite[0]]}, not a finite number")
        return None
    too_large = np.flatnonzero(np.abs(samples) > PLAN_NUMBER_LIMIT)
    if too_large.size:
        found.add("format", _beyond_limit(f"{path}[{too_large[0]}]", float(samples[too_large[0]])))
        return None
    return samples


def _check_header(plan: Mapping[str, Any], scene: Scene, found: _Violations) -> None:
    plan_format = _field(plan, "format", "format", found)
    if plan_format is not _MISSING and plan_format != PLAN_FORMAT:
        found.add("format", f"format is {_short(plan_format)}, expected {PLAN_FORMAT!r}")
    reference = _field(plan, "scene", "scene", found)
    if reference is _MISSING:
        return
    if not isinstance(reference, Mapping):
        found.add("format", f"scene must be an object with name and sha256, got {_short(reference)}")
        return
    name = _read_string(reference, "name", "scene.name", found)
    digest = _read_string(reference, "sha256", "scene.sha256", found)
    if name is not None and name != scene.name:
        found.add("scene-mismatch", f"the plan is for scene {name!r}, not {scene.name!r}")
    if digest is not None and digest != scene.sha256():
        found.add("scene-mismatch", f"scene.sha256 {digest[:12]}... does not match the scene's "
                                    f"{scene.sha256()[:12]}... (planned for another version of the scene)")


def _read_events(plan: Mapping[str, Any], scene: Scene, found: _Violations) -> list[_Event]:
    """The well-formed events that name a known robot and object."""
    value = _field(plan, "events", "events", found)
    if value is _MISSING:
        return []
    if not isinstance(value, list):
        found.add("format", "events must be a list")
        return []
    robot_names = {robot.name for robot in scene.robots}
    object_names = {scene_object.name for scene_object in scene.objects}
    events: list[_Event] = []
    for index, item in enumerate(value):
        path = f"events[{index}]"
        if not isinstance(item, Mapping):
            found.add("format", f"{path} must be an object")
            continue
        robot = _read_string(item, "robot", f"{path}.robot", found)
        kind = _read_string(item, "kind", f"{path}.kind", found)
        object_name = _read_string(item, "object", f"{path}.object", found)
        start = _read_number(item, "start", f"{path}.start", found)
        end = _read_number(item, "end", f"{path}.end", found)
        if kind is not None and kind not in ("pick", "drop"):
            found.add("format", f"{path}.kind must be 'pick' or 'drop', got {kind!r}")
            kind = None
        if robot is None or kind is None or object_name is None or start is None or end is None:
            continue
        if robot not in robot_names:
            found.add("unknown-robot", f"{path}: the scene has no robot {robot!r}", time=start)
            continue
        if object_name not in object_names:
            found.add("unknown-object", f"{path}: the scene has no object {object_name!r}", robot=robot, time=start)
            continue
        events.append(_Event(index, robot, kind, object_name, start, end))
    return events


def _read_trajectories(plan: Mapping[str, Any], scene: Scene, found: _Violations) -> dict[str, _Trajectory]:
    """The well-formed trajectories of the scene's robots, by robot name."""
    value = _field(plan, "trajectories", "trajectories", found)
    if value is _MISSING:
        return {}
    if not isinstance(value, Mapping):
        found.add("format", "trajectories must be an object mapping robot names to samples")
        return {}
    robot_names = {robot.name for robot in scene.robots}
    for name in value:
        if name not in robot_names:
            found.add("unknown-robot", f"trajectories.{name}: the scene has no robot {name!r}")
    trajectories: dict[str, _Trajectory] = {}
    for robot in scene.robots:
        path = f"trajectories.{robot.name}"
        if robot.name not in value:
            found.add("missing-trajectory", f"robot {robot.name} has no trajectory ({path} is missing)",
                      robot=robot.name)
            continue
        samples = value[robot.name]
        if not isinstance(samples, Mapping):
            found.add("format", f"{path} must be an object with t, x, y and yaw")
            continue
        t, x, y, yaw = (_read_samples(samples, key, f"{path}.{key}", found) for key in ("t", "x", "y", "yaw"))
        if t is None or x is None or y is None or yaw is None:
            continue
        if not len(t) == len(x) == len(y) == len(yaw):
            found.add("format", f"{path}: t, x, y and yaw differ in length "
                                f"(t {len(t)}, x {len(x)}, y {len(y)}, yaw {len(yaw)})", robot=robot.name)
            continue
        if len(t) == 0:
            found.add("format", f"{path} has no samples", robot=robot.name)
            continue
        trajectories[robot.name] = _Trajectory(t, np.column_stack([x, y]), yaw)
    return trajectories


# -- events -------------------------------------------------------------------------


def _check_event_times(scene: Scene, events: list[_Event], makespan: float | None, found: _Violations) -> None:
    """Event intervals, their durations, and makespan = end of the last event."""
    for event in events:
        if event.start < -TIME_TOLERANCE:
            found.add("event-time", f"{event.describe()} starts before t=0", event.robot, event.start)
        if event.end < event.start:
            found.add("event-time", f"{event.describe()} ends before it starts", event.robot, event.start)
        needed = scene.pick_duration if event.kind == "pick" else scene.drop_duration
        if event.end - event.start < needed - TIME_TOLERANCE:
            found.add("event-duration", f"{event.describe()} lasts {event.end - event.start:.6g} s, "
                                        f"the scene's {event.kind} takes {needed:.6g} s", event.robot, event.start)
        if makespan is not None and event.end > makespan + TIME_TOLERANCE:
            found.add("makespan", f"{event.describe()} ends after the makespan {makespan:.6g} s",
                      event.robot, event.end)
    # With no events at all (a scene without objects) there is no last event to match.
    if makespan is not None and events:
        last_end = max(event.end for event in events)
        if abs(makespan - last_end) > TIME_TOLERANCE:
            found.add("makespan", f"makespan {makespan:.6g} s is not the end of the last event ({last_end:.6g} s)",
                      time=last_end)


def _first_picks(events: list[_Event]) -> dict[str, _Event]:
    """Per object, the pick that removes it from the world (the one ending first)."""
    first: dict[str, _Event] = {}
    for event in events:
        if event.kind != "pick":
            continue
        current = first.get(event.object)
        if current is None or (event.end, event.index) < (current.end, current.index):
            first[event.object] = event
    return first


def _removal_times(scene: Scene, events: list[_Event]) -> dict[str, float]:
    """Per object, the time (s) it stops being an obstacle: the end of its pick,
    or infinity when it is never picked."""
    first = _first_picks(events)
    return {o.name: first[o.name].end if o.name in first else math.inf for o in scene.objects}


def _check_event_logic(scene: Scene, events: list[_Event], found: _Violations) -> None:
    """Pick/drop counts and order per object, one object at a time per robot."""
    first_picks = _first_picks(events)
    for scene_object in scene.objects:
        name = scene_object.name
        picks = [e for e in events if e.object == name and e.kind == "pick"]
        drops = [e for e in events if e.object == name and e.kind == "drop"]
        if len(picks) != 1:
            found.add("pick-count", f"{name} is picked {len(picks)} times, not once"
                      + (f" (by {', '.join(e.robot for e in picks)})" if picks else ""),
                      time=picks[1].start if len(picks) > 1 else None)
        if len(drops) != 1:
            found.add("drop-count", f"{name} is dropped {len(drops)} times, not once"
                      + (f" (by {', '.join(e.robot for e in drops)})" if drops else ""),
                      time=drops[1].start if len(drops) > 1 else None)
        if not picks:
            for drop in drops:
                found.add("drop-without-pick", f"{drop.describe()}: {name} is never picked", drop.robot, drop.start)
        removal = first_picks.get(name)
        for pick in picks:
            if removal is not None and pick is not removal and pick.start >= removal.end - TIME_TOLERANCE:
                found.add("reach", f"{pick.describe()}: {name} was already removed by "
                                   f"{removal.robot} at t={removal.end:.3f} s", pick.robot, pick.start)
        if removal is not None:
            for drop in drops:
                if drop.robot != removal.robot:
                    found.add("drop-robot", f"{drop.describe()}: {name} was picked by {removal.robot}",
                              drop.robot, drop.start)
                elif drop.start < removal.end - TIME_TOLERANCE:
                    found.add("drop-before-pick", f"{drop.describe()} starts before the pick ends "
                                                  f"(t={removal.end:.3f} s)", drop.robot, drop.start)

    for robot in scene.robots:
        own = sorted((e for e in events if e.robot == robot.name), key=lambda e: (e.start, e.end, e.index))
        latest: _Event | None = None  # the event that ends last so far
        carrying: str | None = None
        for event in own:
            if latest is not None and event.start < latest.end - TIME_TOLERANCE:
                found.add("event-overlap", f"{event.describe()} overlaps {latest.describe()}",
                          robot.name, event.start)
            if latest is None or event.end > latest.end:
                latest = event
            if event.kind == "pick":
                if carrying is not None:
                    found.add("carry-one", f"{robot.name} picks {event.object} at t={event.start:.3f} s "
                                           f"while still carrying {carrying}", robot.name, event.start)
                carrying = event.object
            elif event.object == carrying:
                carrying = None


def _check_assignments(plan: Mapping[str, Any], scene: Scene, events: list[_Event], found: _Violations) -> None:
    """``assignments`` lists, per robot, exactly the objects it picks, in pick order."""
    value = _field(plan, "assignments", "assignments", found)
    if value is _MISSING:
        return
    if not isinstance(value, Mapping):
        found.add("format", "assignments must be an object mapping robot names to object lists")
        return
    robot_names = {robot.name for robot in scene.robots}
    object_names = {scene_object.name for scene_object in scene.objects}
    listed: dict[str, list[str]] = {}
    malformed: set[str] = set()
    for robot_name, objects in value.items():
        if robot_name not in robot_names:
            found.add("unknown-robot", f"assignments.{robot_name}: the scene has no robot {robot_name!r}")
            continue
        if not isinstance(objects, list) or not all(isinstance(item, str) for item in objects):
            found.add("format", f"assignments.{robot_name} must be a list of object names")
            malformed.add(robot_name)
            continue
        for item in objects:
            if item not in object_names:
                found.add("unknown-object", f"assignments.{robot_name}: the scene has no object {item!r}",
                          robot=robot_name)
        listed[robot_name] = list(objects)
    for robot in scene.robots:
        if robot.name in malformed:
            continue
        picks = sorted((e for e in events if e.robot == robot.name and e.kind == "pick"),
                       key=lambda e: (e.start, e.index))
        picked = [e.object for e in picks]
        assigned = listed.get(robot.name, [])
        if picked != assigned:
            found.add("assignment-mismatch", f"assignments.{robot.name} is {assigned} but {robot.name} "
                                             f"picks {picked} in that order", robot.name)


# -- trajectories: timing and kinematics ----------------------------------------------


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """Maximal runs of True in ``mask`` as (first, past_last) index pairs; one report
    per run keeps a long violation from flooding the report."""
    padded = np.concatenate([[0], mask.astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(padded))
    return [(int(first), int(past_last)) for first, past_last in zip(edges[0::2], edges[1::2])]


def _wrap_angle(angle: FloatArray) -> FloatArray:
    """Angles wrapped to [-pi, pi), in radians."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _check_start_pose(robot: Robot, trajectory: _Trajectory, found: _Violations) -> None:
    x, y, yaw = robot.start
    dx, dy = trajectory.xy[0] - (x, y)
    dyaw = float(_wrap_angle(np.array(trajectory.yaw[0] - yaw)))
    if math.hypot(dx, dy) > GEOMETRIC_TOLERANCE or abs(dyaw) > ANGLE_TOLERANCE:
        found.add("start-pose", f"{robot.name} starts at ({trajectory.xy[0, 0]:.6g}, {trajectory.xy[0, 1]:.6g}, "
                                f"{trajectory.yaw[0]:.6g}), not at its start pose ({x:.6g}, {y:.6g}, {yaw:.6g})",
                  robot.name, float(trajectory.t[0]))


def _check_sample_times(robot: Robot, trajectory: _Trajectory, makespan: float | None, found: _Violations) -> bool:
    """Report time-order, sample-interval and makespan problems; return whether the
    sample times strictly increase (the later checks need that)."""
    t = trajectory.t
    if abs(t[0]) > TIME_TOLERANCE:
        found.add("time-order", f"{robot.name}'s trajectory starts at t={t[0]:.6g} s, not 0", robot.name, float(t[0]))
    dt = np.diff(t)
    for first, past_last in _runs(dt <= 0.0):
        found.add("time-order", f"{robot.name}'s sample times do not increase from t={t[first]:.6g} s "
                                f"(samples {first} to {past_last})", robot.name, float(t[first]))
    for first, past_last in _runs(dt > MAX_SAMPLE_INTERVAL + SAMPLE_INTERVAL_SLACK):
        worst = first + int(np.argmax(dt[first:past_last]))
        found.add("sample-interval", f"{robot.name}'s samples at t={t[worst]:.6g} and {t[worst + 1]:.6g} s are "
                                     f"{dt[worst]:.6g} s apart (at most {MAX_SAMPLE_INTERVAL} s)",
                  robot.name, float(t[worst]))
    if makespan is not None and abs(t[-1] - makespan) > TIME_TOLERANCE:
        found.add("makespan", f"{robot.name}'s trajectory ends at t={t[-1]:.6g} s, not at the makespan "
                              f"{makespan:.6g} s", robot.name, float(t[-1]))
    return bool(np.all(dt > 0.0))


def _check_kinematics(robot: Robot, trajectory: _Trajectory, found: _Violations) -> None:
    """Speed per sample interval, acceleration from second differences, yaw rate."""
    t, xy = trajectory.t, trajectory.xy
    if len(t) < 2:
        return
    dt = np.diff(t)
    velocity = np.diff(xy, axis=0) / dt[:, None]
    speed = np.linalg.norm(velocity, axis=1)
    speed_bound = robot.max_speed * (1 + SPEED_SLACK_FRACTION) + SPEED_SLACK_ABSOLUTE
    for first, past_last in _runs(speed > speed_bound):
        worst = first + int(np.argmax(speed[first:past_last]))
        found.add("speed-limit", f"{robot.name} moves at {speed[worst]:.4g} m/s at t={t[worst]:.3f} s "
                                 f"(max_speed {robot.max_speed:g}; too fast from t={t[first]:.3f} "
                                 f"to {t[past_last]:.3f} s)", robot.name, float(t[worst]))

    if len(t) >= 3:
        # Velocities belong to interval midpoints, which are (dt_k + dt_k+1) / 2 apart.
        accel = np.linalg.norm(np.diff(velocity, axis=0), axis=1) / (0.5 * (dt[:-1] + dt[1:]))
        accel_bound = robot.max_accel * (1 + ACCEL_SLACK_FRACTION) + ACCEL_SLACK_ABSOLUTE
        for first, past_last in _runs(accel > accel_bound):
            worst = first + int(np.argmax(accel[first:past_last]))
            found.add("accel-limit", f"{robot.name} accelerates at {accel[worst]:.4g} m/s^2 at "
                                     f"t={t[worst + 1]:.3f} s (max_accel {robot.max_accel:g})",
                      robot.name, float(t[worst + 1]))

    yaw_rate = np.abs(_wrap_angle(np.diff(trajectory.yaw))) / dt
    yaw_rate_bound = robot.max_yaw_rate * (1 + YAW_RATE_SLACK_FRACTION)
    for first, past_last in _runs(yaw_rate > yaw_rate_bound):
        worst = first + int(np.argmax(yaw_rate[first:past_last]))
        found.add("yaw-rate", f"{robot.name} turns at {yaw_rate[worst]:.4g} rad/s at t={t[worst]:.3f} s "
                              f"(max_yaw_rate {robot.max_yaw_rate:g}; too fast from t={t[first]:.3f} "
                              f"to {t[past_last]:.3f} s)", robot.name, float(t[worst]))


# -- geometry ---------------------------------------------------------------------------


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance (m) from points p to segments ab; arrays broadcast over leading axes."""
    ab = b - a
    length_sq = np.sum(ab * ab, axis=-1)
    # A zero-length segment is a point: its numerator is 0 as well, so s = 0.
    s = np.sum((p - a) * ab, axis=-1) / np.where(length_sq > 0.0, length_sq, 1.0)
    s = np.clip(s, 0.0, 1.0)
    offset = p - (a + s[..., None] * ab)
    return np.asarray(np.sqrt(np.sum(offset * offset, axis=-1)), dtype=np.float64)


def _segment_segment_distance(a0: FloatArray, a1: FloatArray, b0: FloatArray, b1: FloatArray) -> FloatArray:
    """Distance (m) between segments a0a1 and b0b1, broadcast over leading axes.

    Two segments either cross properly (distance 0) or their distance is attained at
    an end point of one of them, so four point-segment distances suffice.
    """
    endpoint_distance = np.minimum(
        np.minimum(_point_segment_distance(a0, b0, b1), _point_segment_distance(a1, b0, b1)),
        np.minimum(_point_segment_distance(b0, a0, a1), _point_segment_distance(b1, a0, a1)),
    )
    u, v = a1 - a0, b1 - b0
    crosses = (_cross(u, b0 - a0) * _cross(u, b1 - a0) < 0.0) & (_cross(v, a0 - b0) * _cross(v, a1 - b0) < 0.0)
    return np.where(crosses, 0.0, endpoint_distance)


def _object_frame(points: FloatArray, scene_object: SceneObject) -> FloatArray:
    """Points (m) in the object's frame: x along its length, y across."""
    c, s = math.cos(scene_object.yaw), math.sin(scene_object.yaw)
    offset = points - (scene_object.x, scene_object.y)
    return np.stack([offset[..., 0] * c + offset[..., 1] * s, -offset[..., 0] * s + offset[..., 1] * c], axis=-1)


def _point_rectangle_distance(points: FloatArray, scene_object: SceneObject) -> FloatArray:
    """Distance (m) from points to the object's footprint (0 inside)."""
    local = np.abs(_object_frame(points, scene_object))
    outside = np.maximum(local - (scene_object.length / 2, scene_object.width / 2), 0.0)
    return np.asarray(np.sqrt(np.sum(outside * outside, axis=-1)), dtype=np.float64)


def _segment_rectangle_distance(a: FloatArray, b: FloatArray, scene_object: SceneObject) -> FloatArray:
    """Distance (m) from segments ab, shape (n, 2), to the object's footprint.

    A segment touching the rectangle either has an end point inside it or crosses
    one of its edges; otherwise the distance is the smallest to the four edges.
    """
    corners = scene_object.corners()
    edge_starts, edge_ends = corners[None, :, :], np.roll(corners, -1, axis=0)[None, :, :]
    to_edges = _segment_segment_distance(a[:, None, :], b[:, None, :], edge_starts, edge_ends).min(axis=1)
    inside = (_point_rectangle_distance(a, scene_object) == 0.0) | (_point_rectangle_distance(b, scene_object) == 0.0)
    return np.where(inside, 0.0, to_edges)


def _along_exit_wall(scene: Scene, along: float, outward: float) -> tuple[float, float]:
    """World point (m) at ``along`` metres along the exit wall and ``outward``
    metres out of the workspace, towards the depot."""
    width, height = scene.workspace.width, scene.workspace.height
    side = scene.exit.side
    if side == "south":
        return along, -outward
    if side == "north":
        return along, height + outward
    if side == "west":
        return -outward, along
    return width + outward, along


def _wall_segments(scene: Scene) -> list[tuple[str, FloatArray]]:
    """The zero-thickness walls bounding the free space, as (label, (2, 2) array).

    The free space is the workspace plus the depot, joined only through the exit
    gap: the four workspace walls without the gap, the depot's three outer walls,
    and the parts of the depot's inner side beside the gap (they lie on the exit
    wall, and reach past the workspace corners when the depot is wider than it).
    """
    width, height = scene.workspace.width, scene.workspace.height
    side = scene.exit.side
    corners = {"south": ((0.0, 0.0), (width, 0.0)), "east": ((width, 0.0), (width, height)),
               "north": ((width, height), (0.0, height)), "west": ((0.0, height), (0.0, 0.0))}
    walls = [(f"{name} wall", np.array(ends, float)) for name, ends in corners.items() if name != side]

    wall_length = width if side in ("south", "north") else height
    gap_low = scene.exit.center - scene.exit.width / 2
    gap_high = scene.exit.center + scene.exit.width / 2
    depot_low = scene.exit.center - scene.depot.width / 2
    depot_high = scene.exit.center + scene.depot.width / 2
    depth = scene.depot.depth
    pieces = [(0.0, gap_low), (gap_high, wall_length), (depot_low, gap_low), (gap_high, depot_high)]
    for low, high in pieces:
        if high > low:
            walls.append((f"{side} wall beside the exit gap",
                          np.array([_along_exit_wall(scene, low, 0.0), _along_exit_wall(scene, high, 0.0)])))
    for label, ((along_a, out_a), (along_b, out_b)) in (
        ("depot side wall", ((depot_low, 0.0), (depot_low, depth))),
        ("depot back wall", ((depot_low, depth), (depot_high, depth))),
        ("depot side wall", ((depot_high, depth), (depot_high, 0.0))),
    ):
        walls.append((label, np.array([_along_exit_wall(scene, along_a, out_a),
                                       _along_exit_wall(scene, along_b, out_b)])))
    return walls


def _inside_free_region(points: FloatArray, scene: Scene) -> BoolArray:
    """Whether points (m) lie in the union of the workspace and depot rectangles."""
    tol = GEOMETRIC_TOLERANCE
    x, y = points[:, 0], points[:, 1]
    in_workspace = (x >= -tol) & (x <= scene.workspace.width + tol) & (y >= -tol) & (y <= scene.workspace.height + tol)
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    in_depot = (x >= xmin - tol) & (x <= xmax + tol) & (y >= ymin - tol) & (y <= ymax + tol)
    return in_workspace | in_depot


def _segments(trajectory: _Trajectory) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per sample interval: start point, end point, start time, end time. A single
    sample counts as one zero-length segment so it is still checked."""
    t, xy = trajectory.t, trajectory.xy
    if len(t) == 1:
        return xy, xy, t, t
    return xy[:-1], xy[1:], t[:-1], t[1:]


def _check_free_space(robot: Robot, trajectory: _Trajectory, scene: Scene,
                      walls: list[tuple[str, FloatArray]], found: _Violations) -> None:
    """The disc stays in the workspace, gap and depot at every instant.

    The union of the two rectangles is bounded entirely by the walls, so a centre
    path that starts inside it and keeps ``radius`` from every wall cannot leave it:
    checking every sample for containment and every swept segment against every
    wall covers the continuous motion.
    """
    t, xy = trajectory.t, trajectory.xy
    for first, past_last in _runs(~_inside_free_region(xy, scene)):
        found.add("free-space", f"{robot.name}'s centre is outside the workspace and depot at "
                                f"({xy[first, 0]:.6g}, {xy[first, 1]:.6g}), t={t[first]:.3f} s "
                                f"(until t={t[past_last - 1]:.3f} s)", robot.name, float(t[first]))
    a, b, t_a, t_b = _segments(trajectory)
    wall_ends = np.stack([ends for _, ends in walls])
    distance = _segment_segment_distance(a[:, None, :], b[:, None, :], wall_ends[None, :, 0], wall_ends[None, :, 1])
    nearest_wall = np.argmin(distance, axis=1)
    clearance = distance[np.arange(len(a)), nearest_wall]
    for first, past_last in _runs(clearance < robot.radius - GEOMETRIC_TOLERANCE):
        worst = first + int(np.argmin(clearance[first:past_last]))
        found.add("free-space", f"{robot.name} comes within {clearance[worst]:.6g} m of the "
                                f"{walls[nearest_wall[worst]][0]} between t={t_a[worst]:.3f} and "
                                f"{t_b[worst]:.3f} s (radius {robot.radius:g})", robot.name, float(t_a[worst]))


def _check_object_collisions(robot: Robot, trajectory: _Trajectory, scene: Scene,
                             removal_times: dict[str, float], found: _Violations) -> None:
    """The disc keeps clear of every object until the end of that object's pick."""
    starts, ends, start_times, end_times = _segments(trajectory)
    segment_low, segment_high = np.minimum(starts, ends), np.maximum(starts, ends)
    inflation = robot.radius + GEOMETRIC_TOLERANCE
    for scene_object in scene.objects:
        removal = removal_times[scene_object.name]
        # Only segments that begin while the object is present, and whose bounding
        # box inflated by the radius meets the object's, can touch it.
        corners = scene_object.corners()
        low, high = corners.min(axis=0), corners.max(axis=0)
        candidates = np.flatnonzero((start_times <= removal)
                                    & np.all((segment_low <= high + inflation) & (segment_high >= low - inflation),
                                             axis=1))
        if not candidates.size:
            continue
        a, b = starts[candidates], ends[candidates].copy()
        t_a, t_b = start_times[candidates], end_times[candidates].copy()
        # A segment that straddles the removal is checked only up to it.
        straddles = t_b > removal
        if np.any(straddles):
            fraction = (removal - t_a[straddles]) / (t_b[straddles] - t_a[straddles])
            b[straddles] = a[straddles] + fraction[:, None] * (b[straddles] - a[straddles])
            t_b[straddles] = removal
        clearance = np.full(len(starts), np.inf)
        clearance[candidates] = _segment_rectangle_distance(a, b, scene_object)
        checked_until = end_times.copy()
        checked_until[candidates] = t_b
        for first, past_last in _runs(clearance < robot.radius - GEOMETRIC_TOLERANCE):
            worst = first + int(np.argmin(clearance[first:past_last]))
            found.add("object-collision", f"{robot.name} comes within {clearance[worst]:.6g} m of "
                                          f"{scene_object.name} between t={start_times[worst]:.3f} and "
                                          f"{checked_until[worst]:.3f} s (radius {robot.radius:g}; "
                                          f"{scene_object.name} is in the world until t={removal:.3f} s)",
                      robot.name, float(start_times[worst]))


def _pose_at(trajectory: _Trajectory, time: float) -> FloatArray:
    """Centre (m) at ``time``, interpolating linearly between samples."""
    return np.array([np.interp(time, trajectory.t, trajectory.xy[:, 0]),
                     np.interp(time, trajectory.t, trajectory.xy[:, 1])])


def _check_event_poses(robot: Robot, trajectory: _Trajectory, scene: Scene, events: list[_Event],
                       found: _Violations) -> None:
    """During each event the robot stands still; picks are within reach, drops in the depot."""
    scene_objects = {scene_object.name: scene_object for scene_object in scene.objects}
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    for event in events:
        during = (trajectory.t >= event.start) & (trajectory.t <= event.end)
        points = np.vstack([_pose_at(trajectory, event.start), trajectory.xy[during], _pose_at(trajectory, event.end)])
        drift = np.linalg.norm(points - points[0], axis=1)
        if drift.max() > STATIONARY_TOLERANCE:
            found.add("moves-during-event", f"{robot.name} moves {drift.max():.6g} m during its {event.kind} of "
                                            f"{event.object} [{event.start:.3f}, {event.end:.3f}] s",
                      robot.name, event.start)
        if event.kind == "pick":
            # Distance to a convex set is convex along a segment, so the samples
            # (and the interpolated ends) bound it over the whole event.
            distance = _point_rectangle_distance(points, scene_objects[event.object]).max()
            allowed = robot.radius + robot.reach
            if distance > allowed + GEOMETRIC_TOLERANCE:
                found.add("reach", f"{robot.name} picks {event.object} at t={event.start:.3f} s from "
                                   f"{distance:.6g} m away (radius + reach = {allowed:g})", robot.name, event.start)
            _check_reach_through_walls(event, points, scene_objects[event.object], scene, found)
        else:
            tol = GEOMETRIC_TOLERANCE
            inside = ((points[:, 0] >= xmin - tol) & (points[:, 0] <= xmax + tol)
                      & (points[:, 1] >= ymin - tol) & (points[:, 1] <= ymax + tol))
            if not np.all(inside):
                x, y = points[int(np.argmin(inside))]
                found.add("drop-outside-depot", f"{robot.name} drops {event.object} at t={event.start:.3f} s with "
                                                f"its centre at ({x:.6g}, {y:.6g}), outside the depot "
                                                f"[{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}]",
                          robot.name, event.start)


def _nearest_rectangle_points(points: FloatArray, scene_object: SceneObject) -> FloatArray:
    """The points (m) of the object's footprint nearest to ``points`` (themselves when inside)."""
    local = _object_frame(points, scene_object)
    half = np.array([scene_object.length / 2, scene_object.width / 2])
    clamped = np.clip(local, -half, half)
    c, s = math.cos(scene_object.yaw), math.sin(scene_object.yaw)
    return np.column_stack([scene_object.x + clamped[:, 0] * c - clamped[:, 1] * s,
                            scene_object.y + clamped[:, 0] * s + clamped[:, 1] * c])


def _first_reach_wall_crossing(centres: FloatArray, targets: FloatArray, scene: Scene) -> tuple[int, str] | None:
    """The first reach segment centre -> target (m, shape (n, 2)) that crosses a
    wall, as (its index, the wall and where it is crossed); None when none does.

    The room [0, width] x [0, height] is walled on its four sides except the exit
    gap. The room and the gap are open, the walls closed: a gap end point belongs
    to its wall, and so does every point within GEOMETRIC_TOLERANCE of it, so that
    rounding cannot turn a reach over the wall end into a pass. The targets lie in
    the room (objects do) and may touch a wall from inside it.

    * A centre more than GEOMETRIC_TOLERANCE inside the room reaches without
      leaving it: no wall.
    * Any other centre (outside the room, or on its boundary within that
      tolerance, e.g. in the gap line) reaches in from outside: the first point
      where its segment meets the closed room must lie in the gap, and the
      segment must keep more than GEOMETRIC_TOLERANCE from both gap ends. A
      segment running along the exit wall line from the gap past a gap end
      therefore crosses the wall there, and a target touching the wall from
      inside cannot be reached from outside it.
    """
    width, height = scene.workspace.width, scene.workspace.height
    gap_ends = np.array(scene.exit_segment(), dtype=float)
    targets = np.clip(targets, (0.0, 0.0), (width, height))  # objects may poke out by the scene's tolerance
    tol = GEOMETRIC_TOLERANCE
    inside = np.all((centres > tol) & (centres < (width - tol, height - tol)), axis=1)
    # Liang-Barsky: the fraction of each segment at which it enters the closed room.
    direction = targets - centres
    with np.errstate(divide="ignore", invalid="ignore"):
        enter = np.where(direction > 0.0, -centres / direction,
                         np.where(direction < 0.0, ((width, height) - centres) / direction, -np.inf))
    entry = centres + np.clip(np.max(enter, axis=1), 0.0, 1.0)[:, None] * direction
    enters_gap = _point_segment_distance(entry, gap_ends[0], gap_ends[1]) <= tol
    end_distance = np.minimum(_point_segment_distance(gap_ends[0], centres, targets),
                              _point_segment_distance(gap_ends[1], centres, targets))
    crossing = np.flatnonzero(~inside & ~(enters_gap & (end_distance > tol)))
    if not crossing.size:
        return None
    index = int(crossing[0])
    if not enters_gap[index]:
        x, y = entry[index]
        side = min((abs(y), "south"), (abs(y - height), "north"), (abs(x), "west"), (abs(x - width), "east"))[1]
        wall = f"{side} wall beside the exit gap" if side == scene.exit.side else f"{side} wall"
        return index, f"the {wall} at ({x:.6g}, {y:.6g})"
    x, y = min(gap_ends, key=lambda end: float(_point_segment_distance(end, centres[index], targets[index])))
    return index, f"the {scene.exit.side} wall at the end of the exit gap ({x:.6g}, {y:.6g})"


def _check_reach_through_walls(event: _Event, points: FloatArray, scene_object: SceneObject, scene: Scene,
                               found: _Violations) -> None:
    """The reach segment from the robot centre to the object's nearest point
    crosses no wall, at every centre of the pick (one report per pick)."""
    targets = _nearest_rectangle_points(points, scene_object)
    crossing = _first_reach_wall_crossing(points, targets, scene)
    if crossing is not None:
        index, where = crossing
        (x, y), (target_x, target_y) = points[index], targets[index]
        found.add("reach", f"{event.describe()}: the reach segment from the robot centre ({x:.6g}, {y:.6g}) to "
                           f"the nearest point of {event.object} ({target_x:.6g}, {target_y:.6g}) crosses {where}",
                  event.robot, event.start)


def _check_robot_pairs(scene: Scene, trajectories: dict[str, _Trajectory], found: _Violations) -> None:
    """No two discs overlap at any instant.

    On each interval of the merged sample times both robots move linearly, so their
    difference d(s) = d0 + s (d1 - d0), s in [0, 1], is linear too and its smallest
    norm is at s* = clip(-d0 . e / |e|^2, 0, 1) with e = d1 - d0. A robot whose
    trajectory ended earlier holds its last pose (np.interp clamps).
    """
    robots = [robot for robot in scene.robots if robot.name in trajectories]
    for i, first_robot in enumerate(robots):
        for second_robot in robots[i + 1:]:
            first, second = trajectories[first_robot.name], trajectories[second_robot.name]
            times = np.union1d(first.t, second.t)
            offset = np.column_stack([
                np.interp(times, first.t, first.xy[:, 0]) - np.interp(times, second.t, second.xy[:, 0]),
                np.interp(times, first.t, first.xy[:, 1]) - np.interp(times, second.t, second.xy[:, 1]),
            ])
            if len(times) == 1:
                start, change, span = offset, np.zeros_like(offset), np.zeros(1)
                interval_start = times
            else:
                start, change, span = offset[:-1], np.diff(offset, axis=0), np.diff(times)
                interval_start = times[:-1]
            change_sq = np.sum(change * change, axis=1)
            s = np.clip(-np.sum(start * change, axis=1) / np.where(change_sq > 0.0, change_sq, 1.0), 0.0, 1.0)
            distance = np.linalg.norm(start + s[:, None] * change, axis=1)
            needed = first_robot.radius + second_robot.radius
            for begin, past_last in _runs(distance < needed - GEOMETRIC_TOLERANCE):
                worst = begin + int(np.argmin(distance[begin:past_last]))
                when = float(interval_start[worst] + s[worst] * span[worst])
                until = float(interval_start[past_last - 1] + span[past_last - 1])
                found.add("robot-robot-collision",
                          f"{first_robot.name} and {second_robot.name} are {distance[worst]:.6g} m apart at "
                          f"t={when:.3f} s (need {needed:.6g}); they overlap between t={interval_start[begin]:.3f} "
                          f"and {until:.3f} s", first_robot.name, when)
