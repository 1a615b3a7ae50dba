"""The vg-rvo oracle model: retrieval times by simulating the committed trips."""

from __future__ import annotations

import numpy as np
import pytest

from mrcr_ompl.execution.vg_rvo_model import VgRvoModel
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.pipeline import PlanRequest, execute_plan
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.greedy import plan_greedy
from tests.helpers import ROOT, make_scene, random_objects

SCENES = ROOT / "scenes"


@pytest.fixture(scope="module")
def scene() -> Scene:
    return make_scene(random_objects(5, seed=11, spacing=0.9), robots=2, exit_width=1.6, name="model-test")


def _names(scene: Scene, trips) -> list[tuple[str, str]]:
    return [(scene.robots[t.robot_index].name, scene.objects[t.object_index].name) for t in trips]


def test_a_lone_trip_takes_about_the_time_of_the_robot_alone(scene):
    oracle = CostOracle(scene, model="vg-exit")
    model = VgRvoModel(oracle)
    world = oracle.initial_world()
    for scene_object in scene.objects:
        alone = oracle.retrieval_time("r1", scene_object.name, world)
        simulated = model.retrieval_time([], "r1", scene_object.name)
        # ORCA steering against the time-optimal profile of the same path.
        assert simulated == pytest.approx(alone, rel=0.1), scene_object.name


def test_simulating_a_whole_plan_gives_the_executed_drop_times(scene):
    oracle = CostOracle(scene, model="vg-exit")
    task_plan = plan_greedy(oracle, True)
    executed = execute_plan(oracle, task_plan, PlanRequest("greedy", "vg-rvo", lookahead=True, seed=0))
    decisions = _names(scene, task_plan.trips)
    model = VgRvoModel(oracle)
    *committed, (robot, last) = decisions
    drops = {e.object: e.end for e in executed.events if e.kind == "drop"}
    assert model.retrieval_time(committed, robot, last) == pytest.approx(drops[last], abs=1e-9)
    schedule = model.simulate([(t.robot_index, t.object_index) for t in task_plan.trips])
    assert schedule.drop_end == pytest.approx(drops, abs=1e-9)
    assert schedule.makespan == pytest.approx(executed.makespan, abs=1e-9)
    assert model.cache_hits == 1


def test_a_robot_following_another_through_a_single_file_exit_is_later_than_alone():
    # The blocked-pair room has a single-file exit and a plank in front of o2.
    scene = Scene.load(SCENES / "special" / "blocked-pair.json")
    oracle = CostOracle(scene, model="vg-exit")
    model = VgRvoModel(oracle)
    alone = model.retrieval_time([], "r1", "o1")
    after_the_other = model.retrieval_time([("r2", "o1")], "r1", "o2")
    o2_alone = model.retrieval_time([("r1", "o1")], "r1", "o2")
    assert np.isfinite(alone) and np.isfinite(after_the_other)
    # o2 lies behind o1: whoever takes it waits for o1's lift.
    assert after_the_other > alone
    assert o2_alone > alone


def test_trajectory_runs_from_the_previous_drop_to_this_one(scene):
    oracle = CostOracle(scene, model="vg-exit")
    task_plan = plan_greedy(oracle, True)
    decisions = _names(scene, task_plan.trips)
    robot = decisions[0][0]
    own = [i for i, (r, _) in enumerate(decisions) if r == robot]
    assert len(own) >= 2, "the fixture gives r1 two trips"
    second = own[1]
    model = VgRvoModel(oracle)
    t, xy = model.trajectory(decisions[:second], robot, decisions[second][1])
    # Later decisions can delay earlier trips (robots meet), so the first drop's
    # end is read from the same simulation.
    schedule = model.simulate([(scene.robot_index(r), scene.object_index(o)) for r, o in decisions[:second + 1]])
    assert t[0] == pytest.approx(schedule.drop_end[decisions[own[0]][1]], abs=1e-9)
    assert t[-1] == pytest.approx(model.retrieval_time(decisions[:second], robot, decisions[second][1]), abs=1e-9)
    home = np.array(scene.robots[scene.robot_index(robot)].start[:2])
    assert np.linalg.norm(xy[0] - home) < 0.02 and np.linalg.norm(xy[-1] - home) < 0.02
    assert np.all(np.diff(t) > 0) and np.all(np.diff(t) <= 0.05 + 1e-9)


def test_an_impossible_order_is_inf_and_a_repeated_object_is_an_error():
    boxed = Scene.load(SCENES / "special" / "boxed-in.json")
    oracle = CostOracle(boxed, model="vg-exit")
    model = VgRvoModel(oracle, lookahead=False)
    world = oracle.initial_world()
    inner = [o.name for o in boxed.objects if not oracle.accessible("r1", o.name, world)]
    assert inner, "boxed-in has an object nobody reaches at first"
    assert model.retrieval_time([], "r1", inner[0]) == float("inf")
    first = next(o.name for o in boxed.objects if o.name not in inner)
    with pytest.raises(ValueError, match=f"decisions: object {first} is decided twice"):
        model.retrieval_time([("r1", first)], "r2", first)
