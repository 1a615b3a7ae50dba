"""Motion queries made from a scene and from a moment of a real plan, in Python
and through ``mrcr query make`` / ``mrcr query validate``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from mrcr_ompl.cli import main
from mrcr_ompl.coupled.query import MultiRobotQuery, QueryError
from mrcr_ompl.coupled.query_make import PARKING, clearance_warnings, plan_legs, query_from_plan, query_from_scene
from mrcr_ompl.geometry import ObjectArrays
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT

BLOCKED_PAIR = ROOT / "scenes" / "special" / "blocked-pair.json"


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene.load(BLOCKED_PAIR)


@pytest.fixture(scope="module")
def plan(scene, tmp_path_factory) -> dict:
    """A real greedy/vg-rvo plan of blocked-pair: r1 takes o1 out, then r2 takes o2."""
    result = plan_scene(scene, PlanRequest("greedy", "vg-rvo", deterministic=True))
    document = result.to_json()
    (tmp_path_factory.mktemp("plan") / "plan.json").write_text(json.dumps(document))
    return document


def _within_reach(scene: Scene, robot: int, point: np.ndarray, object_index: int) -> bool:
    distance = ObjectArrays.from_scene(scene).distances(point[None])[0][object_index]
    return bool(distance <= scene.robots[robot].radius + scene.robots[robot].reach + 1e-9)


def test_a_goal_named_by_an_object_is_a_free_grasp_pose_within_reach_of_it(scene):
    query = query_from_scene(scene, goals={"r1": "o1"}, name="to-o1")
    assert query.robot_indices == (0,)
    assert np.allclose(query.starts[0], scene.robots[0].start[:2])
    assert _within_reach(scene, 0, query.goals[0], 0)
    assert query.present == 0b11
    # r2 was not named: it stays parked, a static disc at its start.
    assert np.allclose(query.static_discs, [[*scene.robots[1].start[:2], scene.robots[1].radius]])


def test_a_robot_starting_beside_an_object_carries_it_so_the_object_is_gone(scene):
    query = query_from_scene(scene, starts={"r1": "o1"}, name="carry-o1")
    assert np.allclose(query.goals[0], scene.robots[0].start[:2]), "the default goal is its parking spot"
    assert query.present == 0b10
    kept = query_from_scene(scene, starts={"r1": "o1"}, present=["o1", "o2"], name="carry-o1")
    assert kept.present == 0b11


def test_an_object_that_no_grasp_pose_reaches_is_refused_naming_it(scene):
    with pytest.raises(QueryError, match=r"goals: r1=o2: no grasp pose of 'o2' that r1 can reach"):
        query_from_scene(scene, goals={"r1": "o2"})
    # Once o1 is gone, o2 can be reached.
    query = query_from_scene(scene, goals={"r1": "o2"}, removed=["o1"])
    assert _within_reach(scene, 0, query.goals[0], 1)


@pytest.mark.parametrize("arguments,message", [
    ({"goals": {"r9": "o1"}}, r"goals: no robot 'r9' in the scene \(robots: r1, r2\)"),
    ({"goals": {"r1": "o9"}}, r"goals: r1=o9: not x,y, an object of the scene or 'parking'"),
    ({"robots": ["r1"]}, r"goals: robot 'r1' starts at its parking spot, its default goal"),
    ({}, r"robots: no robot moves"),
    ({"goals": {"r1": (1.0, 4.6)}, "robots": ["r2"]}, r"goals: robot 'r1' is not among the moving robots"),
    ({"goals": {"r1": (0.0, 2.0)}}, r"robots\[0\]\.goal: the disc at \(0\.000, 2\.000\) leaves the free space"),
    ({"goals": {"r1": PARKING}, "starts": {"r1": (1.0, 4.0)}, "removed": ["o7"]}, r"removed: no object 'o7'"),
])
def test_bad_query_requests_are_refused_naming_the_field(scene, arguments, message):
    with pytest.raises(QueryError, match=message):
        query_from_scene(scene, **arguments)


def test_plan_legs_are_the_drives_between_each_robots_events(scene, plan):
    legs = plan_legs(plan, scene)
    events = {robot: [e for e in plan["events"] if e["robot"] == robot] for robot in ("r1", "r2")}
    for robot, mine in events.items():
        assert len(legs[robot]) == len(mine) + 1
        assert legs[robot][0].start_time == 0.0 and legs[robot][0].end_time == mine[0]["start"]
        assert [leg.start_time for leg in legs[robot][1:]] == [e["end"] for e in mine]
    assert legs["r1"][1].moves, "r1 drives out with o1 after picking it"


def _position(plan: dict, robot: str, time: float) -> np.ndarray:
    samples = plan["trajectories"][robot]
    return np.array([np.interp(time, samples["t"], samples["x"]), np.interp(time, samples["t"], samples["y"])])


def test_a_query_at_a_moment_of_a_plan_has_the_driving_robots_and_the_world_then(scene, plan):
    r1_pick = next(e for e in plan["events"] if e["robot"] == "r1" and e["kind"] == "pick")
    r2_pick = next(e for e in plan["events"] if e["robot"] == "r2" and e["kind"] == "pick")
    # Just after r1 lifted o1 and before r2 goes for o2: is r2 on its way?
    moment = r1_pick["end"] + 0.5
    query = query_from_plan(plan, scene, at=moment, name="after-lift")
    moving = [scene.robots[i].name for i in query.robot_indices]
    assert "r1" in moving
    assert np.allclose(query.starts[moving.index("r1")], _position(plan, "r1", moment), atol=1e-6)
    r1_drop = next(e for e in plan["events"] if e["robot"] == "r1" and e["kind"] == "drop")
    assert np.allclose(query.goals[moving.index("r1")], _position(plan, "r1", r1_drop["start"]), atol=1e-6)
    assert query.present == 0b10, "o1 left the world at the end of its pick"
    # During r1's pick, r1 stands beside o1 (not at its parking spot), o1 is still
    # there, and r2 is on its way to o2.
    during = 0.5 * (r1_pick["start"] + r1_pick["end"])
    assert r2_pick["start"] > r1_pick["end"]
    picking = query_from_plan(plan, scene, at=during, name="r1-picks")
    assert picking.robot_indices == (1,)
    assert picking.present == 0b11
    assert [index for index, _, _ in picking.standing] == [0]
    assert np.allclose(picking.static_discs[0, :2], _position(plan, "r1", during), atol=1e-6)
    assert np.allclose(picking.goals[0], _position(plan, "r2", r2_pick["start"]), atol=1e-6)


def test_a_query_at_the_start_of_a_leg_makes_that_robot_move(scene, plan):
    leg = plan_legs(plan, scene)["r2"][1]
    query = query_from_plan(plan, scene, leg=("r2", 2), name="r2-leg2")
    moving = [scene.robots[i].name for i in query.robot_indices]
    assert "r2" in moving
    assert np.allclose(query.starts[moving.index("r2")], leg.start, atol=1e-6)
    assert np.allclose(query.goals[moving.index("r2")], leg.end, atol=1e-6)


def test_a_standing_robot_round_trips_through_the_file_and_is_checked(scene, plan, tmp_path):
    r1_pick = next(e for e in plan["events"] if e["robot"] == "r1" and e["kind"] == "pick")
    # r2 drives in while r1 stands beside o1, picking it.
    r1_at = _position(plan, "r1", r1_pick["start"] + 0.1)
    document = query_from_scene(scene, goals={"r2": (3.2, 4.2)}, name="r2-in").to_dict()
    document["standing"] = [{"name": "r1", "at": [float(v) for v in r1_at]}]
    query = MultiRobotQuery.from_dict(document)
    assert query.standing == ((0, float(r1_at[0]), float(r1_at[1])),)
    assert np.allclose(query.static_discs, [[*r1_at, 0.35]])
    path = tmp_path / "q.json"
    query.save(path)
    assert MultiRobotQuery.load(path).to_dict() == query.to_dict()
    for standing, message in ([{"name": "r2", "at": [1.0, 1.0]}], r"standing\[0\]\.name: robot 'r2' is in robots"), \
                             ([{"name": "r1", "at": [9.0, 1.0]}], r"standing\[0\]\.at: .* leaves the free space"), \
                             ([{"name": "r1", "at": [1.0, 1.0], "yaw": 0}], r"standing\.0\.yaw|standing\[0\]\.yaw"):
        with pytest.raises(QueryError, match=message):
            MultiRobotQuery.from_dict({**document, "standing": standing})


def test_moments_outside_the_plan_or_with_nobody_driving_are_refused(scene, plan):
    with pytest.raises(QueryError, match=r"at: 1000 s is outside the plan's time range"):
        query_from_plan(plan, scene, at=1000.0)
    with pytest.raises(QueryError, match=r"at: no robot is driving at"):
        query_from_plan(plan, scene, at=plan["makespan"])
    with pytest.raises(QueryError, match=r"leg: r2 has legs 1 to 3, not 7"):
        query_from_plan(plan, scene, leg=("r2", 7))
    other = Scene.load(ROOT / "scenes" / "special" / "blocked-pair.json").model_copy(update={"name": "other"})
    with pytest.raises(QueryError, match=r"scene: the plan was not made for scene 'other'"):
        query_from_plan(plan, other, at=1.0)


def test_a_goal_closer_than_the_planning_clearance_is_warned_about(scene):
    near = query_from_scene(scene, goals={"r1": (1.0, 4.64)}, name="near-wall")  # 0.01 m from the north wall
    assert clearance_warnings(near) and "robots[0].goal: r1 stands closer than 0.02 m" in clearance_warnings(near)[0]
    assert clearance_warnings(query_from_scene(scene, goals={"r1": (1.0, 4.0)}, name="clear")) == []


# -- the command line -------------------------------------------------------------------


def test_query_make_from_a_scene_writes_a_query_that_query_validate_accepts(tmp_path):
    output = tmp_path / "my-query.json"
    result = CliRunner().invoke(main, ["query", "make", str(BLOCKED_PAIR), "--goal", "r1=o1", "--goal",
                                       "r2=2.5,3.0", "--seed", "5", "-o", str(output)])
    assert result.exit_code == 0, result.output
    query = MultiRobotQuery.load(output)
    assert (query.name, query.seed, [r["name"] for r in query.to_dict()["robots"]]) == ("my-query", 5, ["r1", "r2"])
    assert np.allclose(query.goals[1], [2.5, 3.0])
    checked = CliRunner().invoke(main, ["query", "validate", str(output)])
    assert checked.exit_code == 0, checked.output
    assert f"{output}: valid query 'my-query' on scene 'blocked-pair': r1 " in checked.output


def test_query_make_from_a_plan_at_a_moment_and_at_a_leg(tmp_path, plan):
    plan_path = tmp_path / "plan.json"
    plan_path.write_text(json.dumps(plan))
    for option in (["--at", "9.0"], ["--leg", "r2:2"]):
        output = tmp_path / "from-plan.json"
        result = CliRunner().invoke(main, ["query", "make", "--from-plan", str(plan_path), "--scene",
                                           str(BLOCKED_PAIR), *option, "--name", "moment", "-o", str(output)])
        assert result.exit_code == 0, result.output
        assert MultiRobotQuery.load(output).name == "moment"


@pytest.mark.parametrize("arguments,message", [
    (["--goal", "r1"], "--goal r1: give ROBOT=x,y, ROBOT=OBJECT or ROBOT=parking"),
    (["--goal", "r1=o2"], "--goal: r1=o2: no grasp pose of 'o2' that r1 can reach"),
    (["--goal", "r1=o1", "--at", "3"], "--at applies to a query from a plan"),
    (["--goal", "r1=inf,2"], "--goal r1=inf,2: 'inf,2': x,y must be finite numbers of metres"),
])
def test_query_make_refuses_bad_options_with_exit_2_and_writes_nothing(tmp_path, arguments, message):
    output = tmp_path / "q.json"
    result = CliRunner().invoke(main, ["query", "make", str(BLOCKED_PAIR), *arguments, "-o", str(output)])
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert not output.exists()


def test_query_validate_refuses_an_invalid_query_naming_the_field(tmp_path):
    document = query_from_scene(Scene.load(BLOCKED_PAIR), goals={"r1": "o1"}, name="q").to_dict()
    document["robots"][0]["goal"] = [1.0, 9.0]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(document))
    result = CliRunner().invoke(main, ["query", "validate", str(path)])
    assert result.exit_code == 2
    assert f"{path}: robots[0].goal: the disc at (1.000, 9.000) leaves the free space" in result.output
