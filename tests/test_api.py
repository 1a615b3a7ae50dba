"""The public API's contracts beyond docs/api.md's examples: Plan files, the
failures and their exit codes, plans of decisions made elsewhere."""

from __future__ import annotations

import json

import pytest

from mrcr_ompl import (
    BadInput,
    CostOracle,
    InfeasibleScene,
    MrcrError,
    NoPlanInTime,
    Plan,
    PlanRequest,
    Scene,
    UnknownName,
    plan_decisions,
    plan_scene,
    validate_plan,
)
from mrcr_ompl.cli import EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_TIMEOUT
from tests.helpers import make_scene, random_objects


@pytest.fixture(scope="module")
def blocked_pair_plan() -> tuple[Scene, Plan]:
    scene = Scene.bundled("blocked-pair")
    return scene, plan_scene(scene, PlanRequest(task="dp", motion="vg"))


def test_plan_round_trips_through_its_file(blocked_pair_plan, tmp_path):
    scene, plan = blocked_pair_plan
    plan.save(tmp_path / "plan.json")
    same = Plan.load(tmp_path / "plan.json")
    assert same.to_json() == plan.to_json() and validate_plan(same, scene).valid
    assert validate_plan(json.loads((tmp_path / "plan.json").read_text()), scene).valid


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d["events"][0].update(kind="lift"), r"events\[0\]\.kind: must be 'pick' or 'drop', got 'lift'"),
    (lambda d: d.update(speed=1.0), r"speed: unknown field"),
    (lambda d: d.pop("makespan"), r"makespan: missing"),
    (lambda d: d.update(seed=1.5), r"seed: expected an integer"),
    (lambda d: d["trajectories"]["r1"]["x"].append("far"), r"trajectories\.r1\.x: expected a finite number"),
    (lambda d: d["trajectories"]["r1"]["x"].append(0.0), r"trajectories\.r1: t, x, y and yaw must have the same"),
])
def test_plan_load_names_the_bad_field_and_the_file(blocked_pair_plan, tmp_path, change, message):
    _, plan = blocked_pair_plan
    document = plan.to_json()
    change(document)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(document))
    with pytest.raises(BadInput, match=f"^{path}: {message}") as caught:
        Plan.load(path)
    assert caught.value.exit_code == EXIT_BAD_INPUT


def test_a_validator_refusal_is_a_report_not_an_exception(blocked_pair_plan):
    scene, plan = blocked_pair_plan
    document = plan.to_json()
    document["makespan"] += 5.0
    report = validate_plan(document, scene)
    assert not report.valid and "makespan" in report.summary()


def test_infeasible_scene_raises_with_exit_code_3():
    scene = make_scene([{"name": "crate", "x": 2.5, "y": 3.0, "length": 0.5, "width": 0.4}], name="wide")
    with pytest.raises(InfeasibleScene, match="object crate") as caught:
        plan_scene(scene, PlanRequest())
    assert caught.value.exit_code == EXIT_INFEASIBLE and isinstance(caught.value, MrcrError)


def test_no_plan_in_time_raises_with_exit_code_4():
    scene = make_scene(random_objects(12, seed=5, spacing=0.45))
    with pytest.raises(NoPlanInTime) as caught:
        plan_scene(scene, PlanRequest(task="dp", time_limit=0.01))
    assert caught.value.exit_code == EXIT_TIMEOUT


@pytest.mark.parametrize(("request_arguments", "message"), [
    ({"task": "no-such"}, r"task: unknown task planner 'no-such'"),
    ({"motion": "warp"}, r"warp"),
])
def test_bad_request_raises_bad_input(request_arguments, message):
    with pytest.raises(BadInput, match=message):
        plan_scene(Scene.bundled("blocked-pair"), PlanRequest(**request_arguments))


@pytest.mark.parametrize("arguments", [{"time_limit": 0.0}, {"time_limit": float("nan")}, {"seed": -1},
                                       {"seed": True}])
def test_plan_request_refuses_bad_values_when_made(arguments):
    with pytest.raises(BadInput, match=next(iter(arguments))):
        PlanRequest(**arguments)


def test_plan_of_decisions_made_over_apply_is_executed_and_valid():
    scene = Scene.bundled("blocked-pair")
    oracle = CostOracle(scene)
    world = oracle.apply(oracle.apply(oracle.initial_world(), "r1", "o1"), "r2", "o2", lookahead=True)
    plan = plan_decisions(scene, [("r1", "o1"), ("r2", "o2")], PlanRequest(motion="vg", lookahead=True),
                          task_planner="mine")
    assert validate_plan(plan, scene).valid and plan.task_planner == "mine"
    assert plan.assignments == {"r1": ["o1"], "r2": ["o2"]}
    assert plan.stats["predicted_makespan"] == pytest.approx(world.makespan, abs=1e-6)


@pytest.mark.parametrize(("decisions", "error", "message"), [
    ([("r1", "o1"), ("r2", "o1")], BadInput, r"decisions\[1\]: object 'o1' was decided before"),
    ([("r1", "o1")], BadInput, r"decisions: no robot takes o2"),
    ([("r1", "o2")], BadInput, r"decisions\[0\]: robot r1 cannot retrieve object 'o2'"),
    ([("r3", "o1")], UnknownName, r"no robot named 'r3' \(the scene's robots: r1, r2\)"),
])
def test_plan_of_bad_decisions_names_the_decision(decisions, error, message):
    with pytest.raises(error, match=message):
        plan_decisions(Scene.bundled("blocked-pair"), decisions, PlanRequest(motion="vg", lookahead=False))
