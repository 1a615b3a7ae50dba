"""Coupled execution: a task plan executed in rounds of joint motions by a coupled
planner (dRRT*, dRRT, OMPL's planners) gives plans the independent validator
accepts, through the library and the command line, and small k only."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from mrcr_ompl.cli import main
from mrcr_ompl.coupled.query import MultiRobotQuery
from mrcr_ompl.execution import EXECUTORS, ExecutionStatus
from mrcr_ompl.execution.rounds import execute_in_rounds
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.scene import Scene
from mrcr_ompl.task import TASK_PLANNERS, Budget
from mrcr_ompl.validate import validate_plan
from tests.helpers import ROOT, make_scene

SPECIAL = ROOT / "scenes" / "special"

THREE_OBJECTS = [{"name": "o1", "x": 1.2, "y": 3.6}, {"name": "o2", "x": 3.8, "y": 3.0, "yaw": 1.0},
                 {"name": "o3", "x": 2.5, "y": 2.2, "yaw": 0.4}]


def _events_by_object(plan: dict) -> dict[str, dict[str, dict]]:
    events: dict[str, dict[str, dict]] = {}
    for event in plan["events"]:
        events.setdefault(event["object"], {})[event["kind"]] = event
    return events


def _assert_complete_and_valid(plan: dict, scene: Scene) -> None:
    report = validate_plan(plan, scene)
    assert report.valid, report.summary()
    events = _events_by_object(plan)
    assert set(events) == {o.name for o in scene.objects}
    for kinds in events.values():
        assert set(kinds) == {"pick", "drop"} and kinds["pick"]["robot"] == kinds["drop"]["robot"]


def test_every_coupled_planner_is_a_motion_planner_searched_on_vg():
    for name in ("drrt-star", "drrt", "ompl-rrtconnect", "ompl-rrtstar", "ompl-prmstar", "ompl-bitstar"):
        assert EXECUTORS[name].search_model == "vg" and EXECUTORS[name].function == "execute_in_rounds"


def test_greedy_with_drrt_star_gives_a_valid_plan_with_events_for_every_object():
    scene = Scene.load(SPECIAL / "exit-south-k2-n5.json")
    plan = plan_scene(scene, PlanRequest("greedy", "drrt-star", seed=0, time_limit=60.0)).to_json()
    _assert_complete_and_valid(plan, scene)
    assert plan["motion_planner"] == "drrt-star"
    stats = plan["stats"]
    assert stats["coupled_planner"] == "drrt-star" and stats["rounds"] >= 5
    assert stats["coupled_queries_solved"] == stats["rounds"]
    # Rounds synchronize the robots: never faster than the task plan believed.
    assert plan["makespan"] >= stats["predicted_makespan"] - 1e-6


def test_cli_plan_with_drrt_star_writes_a_plan_that_validate_accepts(tmp_path):
    scene_path, plan_path = tmp_path / "scene.json", tmp_path / "plan.json"
    make_scene(THREE_OBJECTS, name="coupled-cli").save(scene_path)
    runner = CliRunner()
    result = runner.invoke(main, ["plan", str(scene_path), "-o", str(plan_path), "--task", "greedy",
                                  "--motion", "drrt-star", "--time-limit", "60"])
    assert result.exit_code == 0, result.output
    assert json.loads(plan_path.read_text())["motion_planner"] == "drrt-star"
    checked = runner.invoke(main, ["validate", str(plan_path), "--scene", str(scene_path)])
    assert checked.exit_code == 0, checked.output


@pytest.mark.parametrize("planner", ["ompl-rrtconnect", "drrt"])
def test_three_robots_are_planned_jointly(planner):
    objects = THREE_OBJECTS + [{"name": "o4", "x": 0.9, "y": 1.6, "yaw": 2.0}]
    scene = make_scene(objects, robots=3, name="coupled-k3", exit_width=1.2)
    plan = plan_scene(scene, PlanRequest("greedy", planner, seed=1, time_limit=60.0)).to_json()
    _assert_complete_and_valid(plan, scene)
    assert plan["motion_planner"] == planner
    assert plan["stats"]["most_robots_per_round"] == 3


def test_five_robots_are_refused_naming_motion():
    scene = make_scene(THREE_OBJECTS, robots=5, name="coupled-k5")
    with pytest.raises(ValueError, match="^motion: .*at most 4 robots"):
        plan_scene(scene, PlanRequest("greedy", "drrt-star"))


def test_blocked_object_waits_a_round_until_its_blocker_is_lifted():
    scene = Scene.load(SPECIAL / "blocked-pair.json")
    plan = plan_scene(scene, PlanRequest("greedy", "drrt", seed=0, time_limit=60.0)).to_json()
    _assert_complete_and_valid(plan, scene)
    events = _events_by_object(plan)
    assert events["o1"]["pick"]["robot"] != events["o2"]["pick"]["robot"]
    # o2 is reachable only once o1 is gone: its pick comes after o1's pick, in a later round.
    assert events["o2"]["pick"]["start"] >= events["o1"]["pick"]["end"] - 1e-9
    assert plan["stats"]["rounds"] >= 3


def test_an_exhausted_time_limit_is_a_timeout_not_a_plan():
    scene = make_scene(THREE_OBJECTS, name="coupled-timeout")
    oracle = CostOracle(scene)
    task_plan = TASK_PLANNERS["greedy"](oracle, lookahead=True, budget=Budget(30.0), seed=0)
    result = execute_in_rounds(oracle, task_plan, motion_planner="drrt", lookahead=True, seed=0, time_limit=1e-9)
    assert result.status is ExecutionStatus.TIMEOUT and not result.events
    assert "time limit" in result.message


def test_query_static_discs_override_replaces_the_parked_robots():
    scene = make_scene(THREE_OBJECTS, name="coupled-query")
    standing = np.array([[2.5, 2.9, 0.35]])
    query = MultiRobotQuery(scene, (0,), np.array([scene.robots[0].start[:2]]), np.array([[2.5, 3.6]]),
                            (1 << len(scene.objects)) - 1, static_discs_override=standing)
    np.testing.assert_allclose(query.static_discs, standing)
    assert not query.checker().states_valid(np.array([[[2.5, 3.2]]]))[0]
    with pytest.raises(ValueError, match="static_discs_override"):
        query.to_dict()
