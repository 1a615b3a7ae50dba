"""The oracle's next world: CostOracle.apply and the TAMP adapters built on it."""

from __future__ import annotations

import copy
import math

import pytest

from mrcr_ompl import BadInput, CostOracle, Scene, UnknownName
from mrcr_ompl.oracle import WorldState
from mrcr_ompl.tamp import (
    OracleCostFunction,
    accessible_objects,
    makespan_lower_bound,
    optimistic_retrieval_cost,
    successors,
)
from mrcr_ompl.task import task_planner


@pytest.fixture(scope="module")
def blocked_pair() -> CostOracle:
    # o2 is boxed in behind o1: only o1 is accessible at first.
    return CostOracle(Scene.bundled("blocked-pair"), model="vg")


def test_apply_returns_the_next_world_and_leaves_the_old_one_unchanged(blocked_pair):
    world = blocked_pair.initial_world()
    before = copy.deepcopy(world)
    expected_end = blocked_pair.retrieval_time("r1", "o1", world)
    following = blocked_pair.apply(world, "r1", "o1")
    assert world == before and world.present == {"o1", "o2"}
    assert following.present == {"o2"}
    commitment = following.robots["r1"]
    assert commitment.lifting == "o1" and commitment.ready_time == pytest.approx(expected_end)
    assert 0.0 < commitment.lift_time < commitment.ready_time
    assert following.robots["r2"] == world.robots["r2"]
    assert following.in_flight == {"o1"} and not following.finished


def test_lifting_blocker_makes_object_accessible_with_lookahead(blocked_pair):
    world = blocked_pair.apply(blocked_pair.initial_world(), "r1", "o1")
    assert not blocked_pair.accessible("r2", "o2", world)
    assert blocked_pair.accessible("r2", "o2", world, lookahead=True)
    lift = world.robots["r1"].lift_time
    early = blocked_pair.apply(world, "r2", "o2", lookahead=True).robots["r2"]
    late = blocked_pair.apply(world, "r2", "o2", lookahead=False).robots["r2"]
    # With lookahead r2 leaves before o1 is lifted and arrives after; without it
    # it waits for the lift before it leaves.
    assert early.departure < lift <= late.departure
    assert early.lift_time >= lift and early.ready_time < late.ready_time


def test_finished_world_has_the_makespan_of_its_last_drop(blocked_pair):
    world = blocked_pair.apply(blocked_pair.initial_world(), "r1", "o1")
    done = blocked_pair.apply(world, "r2", "o2", lookahead=True)
    assert done.finished and done.present == frozenset()
    assert done.makespan == pytest.approx(max(c.ready_time for c in done.robots.values()))


def test_worlds_are_values_usable_as_keys(blocked_pair):
    first = blocked_pair.apply(blocked_pair.initial_world(), "r1", "o1")
    again = blocked_pair.apply(blocked_pair.initial_world(), "r1", "o1")
    assert first == again and hash(first) == hash(again) and len({first, again}) == 1
    assert first != blocked_pair.apply(blocked_pair.initial_world(), "r2", "o1")


@pytest.mark.parametrize("call", [
    lambda oracle, world: oracle.retrieval_time("r9", "o1", world),
    lambda oracle, world: oracle.apply(world, "r9", "o1"),
    lambda oracle, world: oracle.accessible("r9", "o1", world),
])
def test_unknown_robot_lists_the_robots(blocked_pair, call):
    with pytest.raises(UnknownName, match=r"no robot named 'r9' \(the scene's robots: r1, r2\)"):
        call(blocked_pair, blocked_pair.initial_world())


def test_unknown_object_lists_the_objects_and_is_a_key_and_value_error(blocked_pair):
    with pytest.raises(UnknownName, match=r"no object named 'o9' \(the scene's objects: o1, o2\)") as caught:
        blocked_pair.retrieval_time("r1", "o9", blocked_pair.initial_world())
    assert isinstance(caught.value, KeyError) and isinstance(caught.value, ValueError)
    assert caught.value.exit_code == 2


def test_object_taken_by_another_robot_is_refused_naming_it(blocked_pair):
    world = blocked_pair.apply(blocked_pair.initial_world(), "r1", "o1")
    with pytest.raises(BadInput, match=r"'o1' is not present .*robot r1 has taken it; present: o2"):
        blocked_pair.apply(world, "r2", "o1")


def test_blocked_object_is_refused_naming_what_the_robot_can_take(blocked_pair):
    with pytest.raises(BadInput, match=r"r1 cannot retrieve object 'o2' .* it can retrieve: o1"):
        blocked_pair.apply(blocked_pair.initial_world(), "r1", "o2")


def test_cost_function_is_inf_where_infeasible_and_the_bound_stays_below(blocked_pair):
    cost = OracleCostFunction(blocked_pair, lookahead=False)
    world = blocked_pair.initial_world()
    assert cost(world, "r1", "o2") == math.inf and not cost.feasible(world, "r1", "o2")
    assert list(cost.accessible(world, "r1")) == ["o1"]
    following = cost.apply(world, "r1", "o1")
    assert math.isfinite(cost.heuristic("r2", "o2"))
    assert cost.heuristic("r2", "o2") <= blocked_pair.retrieval_time("r2", "o2", following, lookahead=True)


def test_accessible_objects_is_a_lazy_stream(blocked_pair):
    stream = accessible_objects(blocked_pair, blocked_pair.initial_world(), "r1")
    assert iter(stream) is stream and next(stream) == "o1"
    assert list(stream) == []


def test_successors_include_waiting_for_a_lift_without_lookahead(blocked_pair):
    world = blocked_pair.apply(blocked_pair.initial_world(), "r1", "o1")
    decisions = {(robot, scene_object) for robot, scene_object, _ in successors(blocked_pair, world)}
    assert decisions == {("r1", "o2"), ("r2", "o2")}
    assert list(accessible_objects(blocked_pair, world, "r2")) == []


@pytest.mark.parametrize("lookahead", [True, False])
def test_makespan_bound_is_below_the_exhaustive_optimum(lookahead):
    oracle = CostOracle(Scene.bundled("clutter-k2-n5-s0"))
    optimum = task_planner("exhaustive")(oracle, lookahead=lookahead).predicted_makespan
    world = oracle.initial_world()
    assert 0.0 < makespan_lower_bound(oracle, world) <= optimum + 1e-9
    best_trip = min(optimistic_retrieval_cost(oracle, "r1", o.name) for o in oracle.scene.objects)
    assert makespan_lower_bound(oracle, world) >= best_trip
    # Along any branch the bound never passes the branch's own makespan at its end.
    while not world.finished:
        robot, _, world = next(successors(oracle, world, lookahead))
        assert makespan_lower_bound(oracle, world) <= _finish_greedily(oracle, world, lookahead) + 1e-9


def _finish_greedily(oracle: CostOracle, world: WorldState, lookahead: bool) -> float:
    while not world.finished:
        world = min((child for _, _, child in successors(oracle, world, lookahead)), key=lambda w: w.makespan)
    return world.makespan


def test_motion_keyword_still_works_with_a_deprecation_warning():
    scene = Scene.bundled("blocked-pair")
    with pytest.warns(DeprecationWarning, match="model="):
        oracle = CostOracle(scene, motion="vg-exit")
    assert oracle.model == "vg-exit"


def test_apply_books_the_exit_with_the_vg_exit_model():
    oracle = CostOracle(Scene.bundled("exit-south-k2-n5"), model="vg-exit")
    world = oracle.apply(oracle.initial_world(), "r1", oracle.scene.objects[0].name)
    assert world.robots["r1"].passages and world.robots["r1"].departure == 0.0
