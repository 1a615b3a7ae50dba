"""Grasp poses never rely on reaching through a wall, and the planners' plans on
objects hugging the exit wall pass the validator.

The planners' wall test (:func:`mrcr_ompl.grasp.reach_clears_walls`) and the
validator's share no code; here each pose the planners accept is checked with the
validator's rule, also from wherever near the pose an executor may stop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Point

from mrcr_ompl import validate
from mrcr_ompl.grasp import REACH_WALL_CLEARANCE, base_poses, reach_clears_walls
from mrcr_ompl.motion.roadmap import Roadmap
from mrcr_ompl.motion.vg_rvo.settings import ARRIVAL_TOLERANCE
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.scene import Scene, SceneObject
from tests import test_validate
from tests.helpers import make_scene

#: Objects lying against the south wall on both sides of the exit gap (x in
#: [1.975, 3.025]), standing on their 0.12 m faces: a base pose in front of that
#: face lies in the depot, right behind the wall. Plus a tilted one beside the gap
#: end and one in the open room.
WALL_HUGGERS = [
    {"name": "w1", "x": 1.75, "y": 0.152, "yaw": math.pi / 2},
    {"name": "w2", "x": 1.40, "y": 0.152, "yaw": math.pi / 2},
    {"name": "w3", "x": 1.90, "y": 0.60, "yaw": 0.4},
    {"name": "e1", "x": 3.25, "y": 0.152, "yaw": math.pi / 2},
    {"name": "e2", "x": 3.60, "y": 0.152, "yaw": math.pi / 2},
    {"name": "far", "x": 2.5, "y": 3.0},
]


@pytest.fixture(scope="module")
def hugging_scene() -> Scene:
    return make_scene(WALL_HUGGERS, robots=2, name="wall-huggers")


def _crosses_for_the_validator(scene: Scene, centres: np.ndarray, scene_object: SceneObject) -> bool:
    targets = validate._nearest_rectangle_points(centres, scene_object)
    return validate._first_reach_wall_crossing(centres, targets, scene) is not None


def test_a_base_pose_behind_the_wall_is_not_a_grasp_pose(hugging_scene: Scene) -> None:
    roadmap = Roadmap(hugging_scene, hugging_scene.robots[0].radius)
    space = roadmap.configuration_space
    for object_index in (0, 3):  # w1 and e1
        scene_object = hugging_scene.objects[object_index]
        candidates = base_poses(scene_object, object_index, roadmap.standoff, roadmap.radius)
        # The candidate in front of the face on the wall is free, in the depot, and within reach...
        behind = [pose for pose in candidates if pose.xy[1] < 0.0 and space.covers(Point(pose.xy))]
        assert behind
        for pose in behind:
            assert not reach_clears_walls(hugging_scene, pose.xy, scene_object)
            assert _crosses_for_the_validator(hugging_scene, np.array([pose.xy]), scene_object)
        # ... but it is not among the roadmap's grasp poses.
        sinks = roadmap.sinks_of_object[object_index]
        assert sinks
        assert all(roadmap.node_xy[sink, 1] > 0.0 for sink in sinks)


def _frame(side: str, along: float, inward: float) -> tuple[float, float]:
    """World point (m) ``along`` the exit wall and ``inward`` from it, in the 5 m room."""
    return {"south": (along, inward), "north": (along, 5.0 - inward), "west": (inward, along),
            "east": (5.0 - inward, along)}[side]


def _frame_inward(side: str, point: tuple[float, float]) -> float:
    x, y = point
    return {"south": y, "north": 5.0 - y, "west": x, "east": 5.0 - x}[side]


@pytest.mark.parametrize("side", ["south", "north", "west", "east"])
def test_every_reach_the_planners_accept_passes_the_validator_from_near_the_pose(side: str) -> None:
    # The validator tests' room: gap from 2 to 3 m along the exit wall.
    scene = test_validate.make_scene(starts=[test_validate.DEPOT_CENTRE_AND_INWARD[side][0]], objects=[], side=side)
    rng = np.random.default_rng(7)
    directions = np.array([[math.cos(a), math.sin(a)] for a in np.linspace(0.0, 2 * math.pi, 12, endpoint=False)])
    stops = np.vstack([np.zeros((1, 2)), ARRIVAL_TOLERANCE * directions])
    accepted_from_outside = refused = 0
    for _ in range(3000):
        along, inward = rng.uniform(1.0, 4.0), rng.uniform(0.0, 0.7)
        x, y = _frame(side, along, inward)
        scene_object = SceneObject(name="o", x=x, y=y, yaw=float(rng.uniform(0.0, math.pi)), length=0.3,
                                   width=0.12, height=0.1)
        corners = scene_object.corners()
        if corners.min() < 0.0 or corners.max() > 5.0:
            continue
        centre = _frame(side, along + rng.uniform(-0.8, 0.8), rng.uniform(-0.7, 0.5))
        if reach_clears_walls(scene, centre, scene_object):
            assert not _crosses_for_the_validator(scene, np.asarray(centre) + stops, scene_object), (centre, x, y)
            accepted_from_outside += _frame_inward(side, centre) < 0.0
        else:
            refused += 1
            if _frame_inward(side, centre) >= REACH_WALL_CLEARANCE + 0.01:
                pytest.fail(f"a centre well inside the room was refused: {centre}")
    assert accepted_from_outside > 100 and refused > 100


@pytest.mark.parametrize(("task", "motion"), [("greedy", "vg"), ("greedy", "vg-rvo"), ("greedy", "drrt"), ("dp", "vg")])
def test_plans_on_objects_hugging_the_exit_wall_validate(hugging_scene: Scene, task: str, motion: str) -> None:
    plan = plan_scene(hugging_scene, PlanRequest(task, motion=motion))
    report = validate.validate_plan(plan.to_json(), hugging_scene)
    assert report.valid, report.summary()
    assert plan.stats["lower_bound"] <= plan.makespan + 1e-6
    # Nothing against the wall is picked from the depot.
    for event in plan.events:
        if event.kind == "pick":
            trajectory = plan.trajectories[event.robot]
            index = int(np.searchsorted(trajectory.t, event.start))
            assert trajectory.y[index] > 0.0, (event.object, trajectory.x[index], trajectory.y[index])
