"""The plan validator: a hand-made valid plan passes, and each way of breaking a
rule of the plan format is caught under its rule id, including collisions that
happen only between samples."""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mrcr_ompl.scene import Scene
from mrcr_ompl.validate import MAX_VIOLATIONS_PER_RULE, validate_plan, validate_plan_file

DT = 0.05  # sample interval of the test plans, in seconds
SPEED = 0.6  # cruise speed of the test plans, in m/s (the robots allow 0.8)
ACCEL = 0.8  # acceleration of the test plans, in m/s^2 (the robots allow 1.0)
RADIUS = 0.35  # robot radius, in metres
NORTH = math.pi / 2
PICK_TIME = 2.0  # seconds
DROP_TIME = 2.0  # seconds

# The west end of the exit gap (south wall, centre 2.5, width 1.0).
GAP_WEST_END = np.array([2.0, 0.0])

Plan = dict[str, Any]


def make_scene(starts: list[tuple[float, float]] | None = None,
               objects: list[tuple[str, float, float]] | None = None, side: str = "south") -> Scene:
    """A 5 m x 5 m room with a 1 m exit centred on the south wall and a 2.4 m x 1.6 m
    depot (x in [1.3, 3.7], y in [-1.6, 0]); robots face north; objects are 0.4 x 0.2 m."""
    starts = [(1.7, -0.8), (3.3, -0.8)] if starts is None else starts
    objects = [("o1", 2.5, 3.0), ("o2", 3.5, 3.0)] if objects is None else objects
    return Scene.from_dict({
        "format": "mrcr-scene/1",
        "name": "validate-test",
        "workspace": {"width": 5.0, "height": 5.0},
        "exit": {"side": side, "center": 2.5, "width": 1.0},
        "depot": {"width": 2.4, "depth": 1.6},
        "robots": [{"name": f"r{i + 1}", "radius": RADIUS, "start": [x, y, NORTH], "max_speed": 0.8,
                    "max_accel": 1.0, "max_jerk": 5.0, "max_yaw_rate": 1.5, "reach": 0.25}
                   for i, (x, y) in enumerate(starts)],
        "objects": [{"name": name, "x": x, "y": y, "yaw": 0.0, "length": 0.4, "width": 0.2, "height": 0.1}
                    for name, x, y in objects],
        "pick_time": PICK_TIME,
        "drop_time": DROP_TIME,
    })


def trapezoid(length: float, speed: float = SPEED, accel: float = ACCEL) -> np.ndarray:
    """Arc length (m) at t = k * DT of a rest-to-rest move with constant ``accel``,
    its duration rounded up to whole samples (the cruise speed drops below ``speed``
    to fit), so that the discrete acceleration never exceeds ``accel``."""
    if length == 0.0:
        return np.zeros(1)
    if length >= speed**2 / accel:
        shortest = length / speed + speed / accel
    else:
        shortest = 2.0 * math.sqrt(length / accel)
    steps = math.ceil(shortest / DT - 1e-9)
    duration = steps * DT
    # Cruise speed v that covers the length in the duration: length = v * duration - v^2 / accel.
    cruise = 0.5 * (accel * duration - math.sqrt(max((accel * duration) ** 2 - 4.0 * accel * length, 0.0)))
    ramp = cruise / accel
    t = np.arange(steps + 1) * DT
    s = np.where(t < ramp, 0.5 * accel * t**2,
                 np.where(t <= duration - ramp, 0.5 * accel * ramp**2 + cruise * (t - ramp),
                          length - 0.5 * accel * (duration - t) ** 2))
    s[-1] = length
    return s


class PlanBuilder:
    """Writes a plan robot by robot: moves, waits, picks and drops on a 0.05 s grid."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.samples = {robot.name: [tuple(robot.start)] for robot in scene.robots}
        self.events: list[dict[str, Any]] = []

    def now(self, robot: str) -> int:
        """The step index of the robot's last sample."""
        return len(self.samples[robot]) - 1

    def move(self, robot: str, x: float, y: float, speed: float = SPEED, accel: float = ACCEL) -> None:
        x0, y0, yaw = self.samples[robot][-1]
        length = math.hypot(x - x0, y - y0)
        for s in trapezoid(length, speed, accel)[1:]:
            fraction = s / length
            self.samples[robot].append((x0 + fraction * (x - x0), y0 + fraction * (y - y0), yaw))

    def wait(self, robot: str, steps: int) -> None:
        self.samples[robot].extend([self.samples[robot][-1]] * steps)

    def wait_until(self, robot: str, step: int) -> None:
        self.wait(robot, step - self.now(robot))

    def _event(self, robot: str, kind: str, object_name: str, duration: float) -> None:
        start = self.now(robot)
        self.wait(robot, round(duration / DT))
        self.events.append({"robot": robot, "kind": kind, "object": object_name,
                            "start": round(start * DT, 9), "end": round(self.now(robot) * DT, 9)})

    def pick(self, robot: str, object_name: str) -> None:
        self._event(robot, "pick", object_name, PICK_TIME)

    def drop(self, robot: str, object_name: str) -> None:
        self._event(robot, "drop", object_name, DROP_TIME)

    def build(self) -> Plan:
        """The mrcr-plan/1 dict; every robot holds its last pose until the makespan."""
        if self.events:
            last_step = round(max(event["end"] for event in self.events) / DT)
        else:
            last_step = max(self.now(robot) for robot in self.samples)
        for robot in self.samples:
            self.wait_until(robot, last_step)
        events = sorted(self.events, key=lambda event: event["start"])
        trajectories = {}
        for robot, samples in self.samples.items():
            poses = np.array(samples)
            trajectories[robot] = {"t": [round(k * DT, 9) for k in range(len(samples))],
                                   "x": poses[:, 0].tolist(), "y": poses[:, 1].tolist(),
                                   "yaw": poses[:, 2].tolist()}
        return {
            "format": "mrcr-plan/1",
            "scene": {"name": self.scene.name, "sha256": self.scene.sha256()},
            "task_planner": "hand", "motion_planner": "hand", "lookahead": False, "seed": 0,
            "makespan": round(last_step * DT, 9),
            "planning_time": 0.0,
            "assignments": {robot.name: [e["object"] for e in events
                                         if e["robot"] == robot.name and e["kind"] == "pick"]
                            for robot in self.scene.robots},
            "events": events,
            "trajectories": trajectories,
        }


def build_plan(scene: Scene, *,
               r1_out: tuple[tuple[float, float], ...] = ((2.5, -0.8), (2.5, 2.45)),
               r1_back: tuple[tuple[float, float], ...] = ((2.5, -0.8), (1.7, -0.8)),
               r1_after_drop: tuple[tuple[float, float], ...] = (),
               r1_speed: float = SPEED, r1_accel: float = ACCEL, r2_waits: bool = True) -> Plan:
    """The reference plan: r1 drives north through the gap to 0.45 m below o1, picks
    it, drives back and drops it at its start; then r2 fetches o2 the same way.
    The last waypoint of ``r1_out`` is r1's pick pose, of ``r1_back`` its drop pose."""
    builder = PlanBuilder(scene)
    for x, y in r1_out:
        builder.move("r1", x, y, r1_speed, r1_accel)
    builder.pick("r1", "o1")
    for x, y in r1_back:
        builder.move("r1", x, y)
    builder.drop("r1", "o1")
    for x, y in r1_after_drop:
        builder.move("r1", x, y)
    if r2_waits:
        builder.wait_until("r2", builder.now("r1"))
    for x, y in ((2.5, -0.8), (2.5, 1.2), (3.5, 2.45)):
        builder.move("r2", x, y)
    builder.pick("r2", "o2")
    for x, y in ((2.5, 1.2), (2.5, -0.8), (3.3, -0.8)):
        builder.move("r2", x, y)
    builder.drop("r2", "o2")
    return builder.build()


def build_greedy_plan(scene: Scene) -> Plan:
    """r1 picks o1, then o2 while still holding o1, and drops both; r2 stays home."""
    builder = PlanBuilder(scene)
    for x, y in ((2.5, -0.8), (2.5, 2.45)):
        builder.move("r1", x, y)
    builder.pick("r1", "o1")
    builder.move("r1", 3.5, 2.45)
    builder.pick("r1", "o2")
    for x, y in ((2.5, 1.2), (2.5, -0.8), (1.7, -0.8)):
        builder.move("r1", x, y)
    builder.drop("r1", "o1")
    builder.drop("r1", "o2")
    return builder.build()


def event_of(plan: Plan, robot: str, kind: str, object_name: str) -> dict[str, Any]:
    return next(e for e in plan["events"] if e["robot"] == robot and e["kind"] == kind and e["object"] == object_name)


def rules_of(plan: Any, scene: Scene) -> set[str]:
    return set(validate_plan(plan, scene).rules)


@pytest.fixture(scope="module")
def scene() -> Scene:
    return make_scene()


@pytest.fixture(scope="module")
def valid_plan(scene: Scene) -> Plan:
    return build_plan(scene)


def test_hand_made_plan_is_valid(scene: Scene, valid_plan: Plan) -> None:
    report = validate_plan(valid_plan, scene)
    assert report.valid, report.summary()
    assert report.summary() == "valid"


def test_valid_plan_survives_a_json_round_trip(tmp_path: Path, scene: Scene, valid_plan: Plan) -> None:
    plan_path, scene_path = tmp_path / "plan.json", tmp_path / "scene.json"
    plan_path.write_text(json.dumps(valid_plan))
    scene.save(scene_path)
    report = validate_plan_file(plan_path, scene_path)
    assert report.valid, report.summary()


def test_picked_object_is_no_longer_an_obstacle(scene: Scene) -> None:
    # After picking o1, r1 drives right through where o1 was.
    plan = build_plan(scene, r1_back=((2.5, 3.0), (2.5, -0.8), (1.7, -0.8)))
    report = validate_plan(plan, scene)
    assert report.valid, report.summary()


@pytest.mark.parametrize("still_there", [True, False], ids=["overlap_before_pick_end", "overlap_after_pick_end"])
def test_object_is_an_obstacle_until_its_pick_ends(scene: Scene, still_there: bool) -> None:
    # After the pick r1 drives north into o1's footprint. The plan claims the pick
    # ends in the middle of the sample interval in which r1's disc first reaches
    # o1: the part of that interval before the claimed end must be checked (and
    # only that part). Picking from 0.46 m keeps the first contact off the samples.
    plan = build_plan(scene, r1_out=((2.5, -0.8), (2.5, 2.44)), r1_back=((2.5, 3.0), (2.5, -0.8), (1.7, -0.8)))
    pick = event_of(plan, "r1", "pick", "o1")
    trajectory = plan["trajectories"]["r1"]
    o1_bottom = 3.0 - 0.1
    gap = o1_bottom - np.array(trajectory["y"])  # clearance to o1 while below it
    step = round(pick["end"] / DT)
    k = step + int(np.argmax(gap[step:] < RADIUS)) - 1
    before, after = gap[k], gap[k + 1]
    assert before - RADIUS > 1e-4 and RADIUS - after > 1e-4
    target = 0.5 * (RADIUS + after) if still_there else 0.5 * (RADIUS + before)
    pick["end"] = trajectory["t"][k] + DT * (before - target) / (before - after)
    assert ("object-collision" in rules_of(plan, scene)) is still_there


# -- one broken rule per case -----------------------------------------------------------


def _mutated(change: Callable[[Plan, Scene], None]) -> Callable[[Scene], Plan]:
    def make(scene: Scene) -> Plan:
        plan = build_plan(scene)
        change(plan, scene)
        return plan
    return make


def _drop_every_other_sample(plan: Plan, scene: Scene) -> None:
    trajectory = plan["trajectories"]["r1"]
    for key in trajectory:
        del trajectory[key][100:140:2]


def _add_event(robot: str, kind: str, object_name: str, after: tuple[str, str, str]) -> Callable[[Plan, Scene], None]:
    def change(plan: Plan, scene: Scene) -> None:
        start = event_of(plan, *after)["end"]
        plan["events"].append({"robot": robot, "kind": kind, "object": object_name,
                               "start": start, "end": start + 2.0})
    return change


def _remove_event(robot: str, kind: str, object_name: str) -> Callable[[Plan, Scene], None]:
    def change(plan: Plan, scene: Scene) -> None:
        plan["events"].remove(event_of(plan, robot, kind, object_name))
    return change


def _nudge_during_pick(plan: Plan, scene: Scene) -> None:
    pick = event_of(plan, "r1", "pick", "o1")
    middle = round((pick["start"] + pick["end"]) / 2 / DT)
    plan["trajectories"]["r1"]["x"][middle] += 1e-3


def _swap_times(plan: Plan, scene: Scene) -> None:
    t = plan["trajectories"]["r1"]["t"]
    t[5], t[6] = t[6], t[5]


def _spin_r2(plan: Plan, scene: Scene) -> None:
    trajectory = plan["trajectories"]["r2"]
    trajectory["yaw"] = [NORTH + 3.0 * t for t in trajectory["t"]]


def _drop_o2_at_start(plan: Plan, scene: Scene) -> None:
    drop = event_of(plan, "r2", "drop", "o2")
    drop["start"], drop["end"] = 0.0, DROP_TIME


def _set(path: tuple[Any, ...], value: Any) -> Callable[[Plan, Scene], None]:
    def change(plan: Plan, scene: Scene) -> None:
        container = plan
        for key in path[:-1]:
            container = container[key]
        container[path[-1]] = value
    return change


def _overlapping_drops(scene: Scene) -> Plan:
    plan = build_greedy_plan(scene)
    second_drop = event_of(plan, "r1", "drop", "o2")
    second_drop["start"] -= 1.0
    return plan


BROKEN_PLANS: list[tuple[str, str, Callable[[Scene], Plan]]] = [
    ("robot_passing_through_object", "object-collision",
     lambda scene: build_plan(scene, r1_out=((2.5, -0.8), (2.5, 1.2), (3.5, 3.0), (2.5, 1.2), (2.5, 2.45)))),
    ("robot_standing_in_object_to_pick", "object-collision",
     lambda scene: build_plan(scene, r1_out=((2.5, -0.8), (2.5, 2.7)))),
    ("robot_driving_through_exit_wall", "free-space",
     lambda scene: build_plan(scene, r1_out=((2.5, 2.45),))),
    ("robot_touching_exit_wall_from_the_depot", "free-space",
     lambda scene: build_plan(scene, r1_out=((1.7, -0.2), (2.5, -0.8), (2.5, 2.45)))),
    ("robots_driving_into_each_other", "robot-robot-collision",
     lambda scene: build_plan(scene, r2_waits=False)),
    ("speed_too_high", "speed-limit",
     lambda scene: build_plan(scene, r1_speed=1.0)),
    ("acceleration_too_high", "accel-limit",
     lambda scene: build_plan(scene, r1_accel=1.5)),
    ("sample_gap_of_a_tenth_second", "sample-interval", _mutated(_drop_every_other_sample)),
    ("sample_times_out_of_order", "time-order", _mutated(_swap_times)),
    ("wrong_start_pose", "start-pose",
     _mutated(lambda plan, scene: plan["trajectories"]["r1"]["x"].__setitem__(0, 1.71))),
    ("pick_out_of_reach", "reach",
     lambda scene: build_plan(scene, r1_out=((2.5, -0.8), (2.5, 2.0)))),
    ("pick_of_already_removed_object", "reach",
     _mutated(_add_event("r1", "pick", "o1", after=("r1", "drop", "o1")))),
    ("drop_outside_depot", "drop-outside-depot",
     lambda scene: build_plan(scene, r1_back=((2.5, 1.0),), r1_after_drop=((2.5, -0.8), (1.7, -0.8)))),
    ("object_picked_twice", "pick-count",
     _mutated(_add_event("r1", "pick", "o1", after=("r1", "drop", "o1")))),
    ("object_dropped_twice", "drop-count",
     _mutated(_add_event("r1", "drop", "o1", after=("r1", "drop", "o1")))),
    ("drop_without_pick", "drop-without-pick", _mutated(_remove_event("r1", "pick", "o1"))),
    ("drop_by_another_robot", "drop-robot",
     _mutated(lambda plan, scene: event_of(plan, "r1", "drop", "o1").__setitem__("robot", "r2"))),
    ("drop_before_pick", "drop-before-pick", _mutated(_drop_o2_at_start)),
    ("second_pick_while_carrying", "carry-one", build_greedy_plan),
    ("overlapping_events", "event-overlap", _overlapping_drops),
    ("robot_moving_during_pick", "moves-during-event", _mutated(_nudge_during_pick)),
    ("pick_shorter_than_pick_time", "event-duration",
     _mutated(lambda plan, scene: event_of(plan, "r1", "pick", "o1").__setitem__(
         "end", event_of(plan, "r1", "pick", "o1")["end"] - 1.0))),
    ("event_ending_before_it_starts", "event-time",
     _mutated(lambda plan, scene: event_of(plan, "r1", "pick", "o1").__setitem__(
         "end", event_of(plan, "r1", "pick", "o1")["start"] - 1.0))),
    ("makespan_wrong", "makespan", _mutated(lambda plan, scene: plan.__setitem__("makespan", plan["makespan"] + 1.0))),
    ("scene_hash_wrong", "scene-mismatch", _mutated(_set(("scene", "sha256"), "0" * 64))),
    ("scene_name_wrong", "scene-mismatch", _mutated(_set(("scene", "name"), "another-scene"))),
    ("assignments_swapped", "assignment-mismatch",
     _mutated(_set(("assignments",), {"r1": ["o2"], "r2": ["o1"]}))),
    ("yaw_spinning_too_fast", "yaw-rate", _mutated(_spin_r2)),
    ("missing_trajectory", "missing-trajectory",
     _mutated(lambda plan, scene: plan["trajectories"].pop("r2"))),
    ("trajectory_for_unknown_robot", "unknown-robot",
     _mutated(lambda plan, scene: plan["trajectories"].__setitem__("r9", plan["trajectories"]["r1"]))),
    ("event_for_unknown_object", "unknown-object",
     _mutated(lambda plan, scene: event_of(plan, "r1", "drop", "o1").__setitem__("object", "o9"))),
    ("wrong_format", "format", _mutated(_set(("format",), "mrcr-plan/0"))),
]


@pytest.mark.parametrize(("make_broken", "rule"), [(make, rule) for _, rule, make in BROKEN_PLANS],
                         ids=[f"{name}_is_caught" for name, _, _ in BROKEN_PLANS])
def test_broken_plan_is_caught(scene: Scene, make_broken: Callable[[Scene], Plan], rule: str) -> None:
    report = validate_plan(make_broken(scene), scene)
    assert rule in report.rules, report.summary()
    assert all(violation.message for violation in report.violations)


def test_violations_name_robot_and_time(scene: Scene) -> None:
    report = validate_plan(build_plan(scene, r2_waits=False), scene)
    collision = next(v for v in report.violations if v.rule == "robot-robot-collision")
    assert collision.robot == "r1"
    assert collision.time is not None and 0.0 < collision.time < 5.0
    assert "r1 and r2" in collision.message


DEPOT_CENTRE_AND_INWARD = {"south": ((2.5, -0.8), (0.0, 1.0)), "north": ((2.5, 5.8), (0.0, -1.0)),
                           "west": ((-0.8, 2.5), (1.0, 0.0)), "east": ((5.8, 2.5), (-1.0, 0.0))}


@pytest.mark.parametrize("side", sorted(DEPOT_CENTRE_AND_INWARD))
@pytest.mark.parametrize(("inward", "leaves"), [(2.0, False), (-1.2, True)],
                         ids=["through_the_gap", "through_the_depot_back_wall"])
def test_exit_gap_is_the_only_way_out_on_every_side(side: str, inward: float, leaves: bool) -> None:
    (x, y), (dx, dy) = DEPOT_CENTRE_AND_INWARD[side]
    scene = make_scene(starts=[(x, y)], objects=[], side=side)
    builder = PlanBuilder(scene)
    builder.move("r1", x + inward * dx, y + inward * dy)
    report = validate_plan(builder.build(), scene)
    assert report.rules == ({"free-space"} if leaves else set()), report.summary()


# -- collisions that happen only between samples ----------------------------------------


def _pass_by_plan(scene: Scene, start: np.ndarray, direction: np.ndarray, length: float) -> Plan:
    builder = PlanBuilder(scene)
    end = start + length * direction
    builder.move("r1", float(end[0]), float(end[1]))
    return builder.build()


def _start_passing_point_between_samples(point: np.ndarray, clearance: float, direction: np.ndarray,
                                         length: float) -> np.ndarray:
    """Where a straight move of ``length`` along ``direction`` must start so that the
    centre passes ``point`` (on its left) at ``clearance`` in the middle of a sample
    interval, when it is cruising."""
    s = trapezoid(length)
    middle = len(s) // 2
    at_closest = 0.5 * (s[middle] + s[middle + 1])
    right = np.array([direction[1], -direction[0]])
    return np.asarray(point + clearance * right - at_closest * direction)


def _sampled_distances(plan: Plan, robot: str, point: np.ndarray) -> np.ndarray:
    trajectory = plan["trajectories"][robot]
    return np.asarray(np.hypot(np.array(trajectory["x"]) - point[0], np.array(trajectory["y"]) - point[1]))


UP_RIGHT = np.array([math.sin(math.radians(30)), math.cos(math.radians(30))])


@pytest.mark.parametrize(("clearance", "clips"), [(0.3499, True), (0.3502, False)])
def test_robot_clipping_exit_corner_between_samples_is_caught(clearance: float, clips: bool) -> None:
    start = _start_passing_point_between_samples(GAP_WEST_END, clearance, UP_RIGHT, 2.0)
    scene = make_scene(starts=[(float(start[0]), float(start[1]))], objects=[])
    plan = _pass_by_plan(scene, start, UP_RIGHT, 2.0)
    # No sample is too close: only the continuous check can see the clip.
    assert _sampled_distances(plan, "r1", GAP_WEST_END).min() > RADIUS
    report = validate_plan(plan, scene)
    if clips:
        assert report.rules == {"free-space"}, report.summary()
    else:
        assert report.valid, report.summary()


@pytest.mark.parametrize(("clearance", "clips"), [(0.3499, True), (0.3502, False)])
def test_robot_clipping_object_corner_between_samples_is_caught(clearance: float, clips: bool) -> None:
    # r1 drives from S = (2.5, 1.0) north-north-east past the south-east corner of
    # an object that lies to its left.
    corner_start = np.array([2.5, 1.0])
    s = trapezoid(2.0)
    middle = len(s) // 2
    right = np.array([UP_RIGHT[1], -UP_RIGHT[0]])
    corner = corner_start + 0.5 * (s[middle] + s[middle + 1]) * UP_RIGHT - clearance * right
    scene = make_scene(starts=[(2.5, -0.8)], objects=[("o1", float(corner[0]) - 0.2, float(corner[1]) + 0.1)])
    builder = PlanBuilder(scene)
    builder.move("r1", 2.5, 1.0)
    end = corner_start + 2.0 * UP_RIGHT
    builder.move("r1", float(end[0]), float(end[1]))
    plan = builder.build()
    assert _sampled_distances(plan, "r1", corner).min() > RADIUS
    rules = rules_of(plan, scene)
    assert ("object-collision" in rules) is clips
    assert rules <= {"object-collision", "pick-count", "drop-count", "assignment-mismatch"}


@pytest.mark.parametrize(("offset", "collides"), [(0.6996, True), (0.7004, False)])
def test_fast_robots_crossing_between_samples_are_caught(offset: float, collides: bool) -> None:
    # Head-on along parallel lines ``offset`` apart; closest approach in mid-interval.
    scene = make_scene(starts=[(1.7, -1.2), (3.3, -1.2 + offset)], objects=[])
    builder = PlanBuilder(scene)
    steps = len(trapezoid(1.6)) - 1
    # Both robots are level at (steps + delay) / 2 samples: make that a half sample.
    builder.wait("r2", 0 if steps % 2 else 1)
    builder.move("r1", 3.3, -1.2)
    builder.move("r2", 1.7, -1.2 + offset)
    plan = builder.build()
    first, second = plan["trajectories"]["r1"], plan["trajectories"]["r2"]
    assert first["t"] == second["t"]
    sampled = np.hypot(np.subtract(first["x"], second["x"]), np.subtract(first["y"], second["y"]))
    assert sampled.min() > 2 * RADIUS
    report = validate_plan(plan, scene)
    if collides:
        assert report.rules == {"robot-robot-collision"}, report.summary()
    else:
        assert report.valid, report.summary()


def test_robot_collision_is_found_with_unaligned_sample_times() -> None:
    # r2 is sampled half an interval later than r1; the robots meet at x = 2.5.
    scene = make_scene(starts=[(1.7, -0.8), (3.3, -0.8)], objects=[])
    builder = PlanBuilder(scene)
    builder.move("r1", 2.5, -0.8)
    builder.move("r2", 2.6, -0.8)
    plan = builder.build()
    trajectory = plan["trajectories"]["r2"]
    end = trajectory["t"][-1]
    trajectory["t"] = [0.0] + [t + DT / 2 for t in trajectory["t"][:-1]] + [end]
    for key in ("x", "y", "yaw"):
        trajectory[key].insert(0, trajectory[key][0])
    assert plan["trajectories"]["r1"]["t"][1] not in trajectory["t"]
    assert "robot-robot-collision" in rules_of(plan, scene)


# -- malformed plans are reported, never raised --------------------------------------------


def _without(*path: Any) -> Callable[[Plan], Any]:
    def change(plan: Plan) -> Any:
        container = plan
        for key in path[:-1]:
            container = container[key]
        del container[path[-1]]
        return plan
    return change


def _with(*path_and_value: Any) -> Callable[[Plan], Any]:
    *path, value = path_and_value
    def change(plan: Plan) -> Any:
        container = plan
        for key in path[:-1]:
            container = container[key]
        container[path[-1]] = value
        return plan
    return change


def _yaw_one_short(plan: Plan) -> Plan:
    plan["trajectories"]["r1"]["yaw"].pop()
    return plan


MALFORMED: list[tuple[str, Callable[[Plan], Any]]] = [
    ("not_an_object", lambda plan: [plan]),
    ("missing_format", _without("format")),
    ("missing_trajectories", _without("trajectories")),
    ("missing_events", _without("events")),
    ("missing_makespan", _without("makespan")),
    ("missing_scene", _without("scene")),
    ("missing_scene_hash", _without("scene", "sha256")),
    ("missing_assignments", _without("assignments")),
    ("missing_t", _without("trajectories", "r1", "t")),
    ("t_is_a_string", _with("trajectories", "r1", "t", "abc")),
    ("x_has_null", _with("trajectories", "r1", "x", 3, None)),
    ("y_has_nan", _with("trajectories", "r1", "y", 3, float("nan"))),
    ("yaw_one_short", _yaw_one_short),
    ("empty_trajectory", _with("trajectories", "r1", {"t": [], "x": [], "y": [], "yaw": []})),
    ("trajectory_is_a_list", _with("trajectories", "r1", [1, 2])),
    ("trajectories_is_a_list", _with("trajectories", [])),
    ("events_is_an_object", _with("events", {})),
    ("event_is_a_number", _with("events", 0, 5)),
    ("event_kind_unknown", _with("events", 0, "kind", "lift")),
    ("event_start_is_bool", _with("events", 0, "start", True)),
    ("event_without_end", _without("events", 0, "end")),
    ("assignments_is_a_number", _with("assignments", 3)),
    ("assignment_is_a_string", _with("assignments", "r1", "o1")),
    ("makespan_is_a_string", _with("makespan", "62")),
    ("makespan_is_infinite", _with("makespan", float("inf"))),
    ("scene_is_a_string", _with("scene", "validate-test")),
]


@pytest.mark.parametrize("break_structure", [m for _, m in MALFORMED], ids=[name for name, _ in MALFORMED])
def test_malformed_plan_gives_format_violation(scene: Scene, valid_plan: Plan,
                                               break_structure: Callable[[Plan], Any]) -> None:
    report = validate_plan(break_structure(copy.deepcopy(valid_plan)), scene)
    assert "format" in report.rules, report.summary()


def test_missing_field_is_named(scene: Scene, valid_plan: Plan) -> None:
    plan = copy.deepcopy(valid_plan)
    del plan["trajectories"]["r1"]["t"]
    messages = [v.message for v in validate_plan(plan, scene).violations if v.rule == "format"]
    assert "missing field trajectories.r1.t" in messages


# -- files, summaries and limits ---------------------------------------------------------


def test_non_json_plan_file_raises_value_error(tmp_path: Path, scene: Scene) -> None:
    plan_path, scene_path = tmp_path / "plan.json", tmp_path / "scene.json"
    plan_path.write_text("{not json")
    scene.save(scene_path)
    with pytest.raises(ValueError, match="plan.json: not valid JSON"):
        validate_plan_file(plan_path, scene_path)


def test_missing_plan_file_raises_value_error(tmp_path: Path, scene: Scene) -> None:
    scene_path = tmp_path / "scene.json"
    scene.save(scene_path)
    with pytest.raises(ValueError, match="nowhere.json: cannot be read"):
        validate_plan_file(tmp_path / "nowhere.json", scene_path)


def test_violations_per_rule_are_capped(scene: Scene, valid_plan: Plan) -> None:
    plan = copy.deepcopy(valid_plan)
    trajectory = plan["trajectories"]["r2"]
    # 60 separate 0.1 s gaps while r2 waits at home.
    for key in trajectory:
        del trajectory[key][10:190:3]
    report = validate_plan(plan, scene)
    gaps = [v for v in report.violations if v.rule == "sample-interval"]
    assert len(gaps) == MAX_VIOLATIONS_PER_RULE + 1
    assert gaps[-1].message.startswith("10 more sample-interval violations")


def test_summary_is_capped(scene: Scene, valid_plan: Plan) -> None:
    plan = copy.deepcopy(valid_plan)
    trajectory = plan["trajectories"]["r2"]
    for key in trajectory:
        del trajectory[key][10:190:3]
    lines = validate_plan(plan, scene).summary().splitlines()
    assert len(lines) == 21
    assert lines[-1].startswith("... and ")
    assert lines[0].startswith("sample-interval: r2's samples at t=")


def test_large_plan_validates_quickly() -> None:
    # Five robots with 10^4 samples each, swaying in the depot next to each other.
    scene = Scene.from_dict({
        "format": "mrcr-scene/1", "name": "validate-large",
        "workspace": {"width": 5.0, "height": 5.0},
        "exit": {"side": "south", "center": 2.5, "width": 1.0},
        "depot": {"width": 4.4, "depth": 1.6},
        "robots": [{"name": f"r{i}", "radius": RADIUS, "start": [0.7 + 0.9 * i, -0.8, NORTH],
                    "max_speed": 0.8, "max_accel": 1.0} for i in range(5)],
        "objects": [{"name": f"o{i}", "x": 0.5 + 0.45 * i, "y": 0.5 + 0.4 * i, "length": 0.3, "width": 0.15,
                     "height": 0.1} for i in range(10)],
    })
    t = np.arange(10_000) * DT
    trajectories = {f"r{i}": {"t": t.tolist(), "x": (0.7 + 0.9 * i + 0.02 * np.sin(0.5 * t)).tolist(),
                              "y": np.full_like(t, -0.8).tolist(), "yaw": np.full_like(t, NORTH).tolist()}
                    for i in range(5)}
    plan = {"format": "mrcr-plan/1", "scene": {"name": scene.name, "sha256": scene.sha256()},
            "makespan": float(t[-1]), "assignments": {}, "events": [], "trajectories": trajectories}
    began = time.perf_counter()
    report = validate_plan(plan, scene)
    elapsed = time.perf_counter() - began
    assert report.rules == {"pick-count", "drop-count"}, report.summary()
    assert elapsed < 3.0


@pytest.mark.parametrize("path", [("trajectories", "r1", "x", 3), ("events", 0, "start"), ("makespan",)])
def test_numbers_too_large_for_any_plan_are_refused_without_overflowing(scene: Scene, valid_plan: Plan,
                                                                         path: tuple[Any, ...]) -> None:
    import warnings

    plan = copy.deepcopy(valid_plan)
    container: Any = plan
    for key in path[:-1]:
        container = container[key]
    container[path[-1]] = 1e308
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow in the checks
        report = validate_plan(plan, scene)
    messages = [violation.message for violation in report.violations if violation.rule == "format"]
    assert messages and "beyond the +-1e+09" in messages[0]
