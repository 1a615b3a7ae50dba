"""The CP-SAT baseline: its replayed plans hold up, and its bound is below them."""

from __future__ import annotations

import re

import pytest

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.pipeline import PlanRequest, execute_plan
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.cpsat import blocker_set, plan_cpsat, replay, solve_bound
from mrcr_ompl.task.dp import plan_dp
from mrcr_ompl.task.result import Budget, PlanStatus
from mrcr_ompl.task.schedule import ScheduleState, advance
from mrcr_ompl.validate import validate_plan
from tests.helpers import make_scene, random_objects

SMALL = [(4, 1), (5, 2), (6, 3)]


def proven_bound(message: str) -> float:
    return float(re.search(r"proven lower bound ([0-9.]+) s", message).group(1))


def schedule_objective(message: str) -> float:
    return float(re.search(r"schedule model objective ([0-9.]+) s", message).group(1))


@pytest.fixture(scope="module")
def blocked_pair() -> Scene:
    return Scene.load("scenes/special/blocked-pair.json")


def replay_independently(oracle: CostOracle, trips, lookahead: bool) -> float:
    """Re-run the trips' decisions one by one through the schedule model."""
    state = ScheduleState.initial(len(oracle.scene.robots))
    for trip in trips:
        state = advance(oracle, state, trip.robot_index, trip.object_index, lookahead)
        assert state is not None, f"object {trip.object_index} inaccessible on replay"
        replayed = state.trip
        assert (replayed.robot_index, replayed.object_index, replayed.path.nodes) == \
            (trip.robot_index, trip.object_index, trip.path.nodes)
        assert (replayed.departure, replayed.lift, replayed.end) == pytest.approx((trip.departure, trip.lift, trip.end))
    return state.makespan


@pytest.mark.parametrize("lookahead", [True, False])
@pytest.mark.parametrize("count, seed", SMALL)
def test_small_plans_replay_to_their_predicted_makespan(count, seed, lookahead):
    oracle = CostOracle(make_scene(random_objects(count, seed=seed)))
    result = plan_cpsat(oracle, lookahead=lookahead, budget=Budget(5.0))
    assert result.status is PlanStatus.SOLVED, result.message
    assert sorted(trip.object_index for trip in result.trips) == list(range(count))
    assert replay_independently(CostOracle(oracle.scene), result.trips, lookahead) == \
        pytest.approx(result.predicted_makespan)


@pytest.mark.parametrize("count, seed", SMALL)
def test_proven_bound_is_below_schedule_optimum_and_every_plan(count, seed):
    oracle = CostOracle(make_scene(random_objects(count, seed=seed)))
    result = plan_cpsat(oracle, budget=Budget(5.0))
    bound = proven_bound(result.message)
    assert bound <= schedule_objective(result.message) + 1e-3
    assert bound <= result.predicted_makespan + 1e-3
    assert bound <= plan_dp(CostOracle(oracle.scene)).predicted_makespan + 1e-3


def test_bound_model_closes_on_small_instances():
    oracle = CostOracle(make_scene(random_objects(5, seed=2)))
    answer = solve_bound(oracle, 5.0)
    assert answer.optimal
    assert 0.0 < answer.lower_bound < float("inf")


def test_blocker_is_found_and_lifted_before_the_blocked_pick(blocked_pair):
    oracle = CostOracle(blocked_pair)
    blocked = [(r, o) for r in range(2) for o in range(oracle.n_objects)
               if oracle.path(r, o, oracle.all_objects) is None]
    assert blocked, "the blocked-pair scene has a blocked object"
    for lookahead in (True, False):
        result = plan_cpsat(CostOracle(blocked_pair), lookahead=lookahead, budget=Budget(5.0))
        assert result.status is PlanStatus.SOLVED, result.message
        lifts = {trip.object_index: trip.lift for trip in result.trips}
        for trip in result.trips:
            found = blocker_set(oracle, trip.robot_index, trip.object_index)
            assert found is not None
            for blocker in range(oracle.n_objects):
                if found[0] >> blocker & 1:
                    pick_start = trip.lift - oracle.pick_time
                    assert pick_start >= lifts[blocker] - 1e-6
                    if not lookahead:
                        assert trip.departure >= lifts[blocker] - 1e-6


def test_replay_defers_a_decision_the_world_does_not_allow_yet(blocked_pair):
    oracle = CostOracle(blocked_pair)
    robot, blocked = next((r, o) for r in range(2) for o in range(oracle.n_objects)
                          if oracle.path(r, o, oracle.all_objects) is None)
    blocker = next(o for o in range(oracle.n_objects) if blocker_set(oracle, robot, blocked)[0] >> o & 1)
    state = replay(oracle, [(robot, blocked), (1 - robot, blocker)], lookahead=False)
    assert not isinstance(state, str), state
    assert [trip.object_index for trip in state.trips()] == [blocker, blocked]


@pytest.mark.parametrize("lookahead", [True, False])
def test_executed_cpsat_plan_validates(lookahead, blocked_pair):
    scene = make_scene(random_objects(6, seed=3))
    for instance in (scene, blocked_pair):
        result = plan_cpsat(CostOracle(instance), lookahead=lookahead, budget=Budget(5.0))
        assert result.solved, result.message
        # execute_plan validates the plan, raising if the validator refuses it.
        plan = execute_plan(CostOracle(instance), result, PlanRequest("cpsat", "vg", lookahead))
        assert validate_plan(plan.to_json(), instance).valid
        assert plan.makespan >= proven_bound(result.message) - 1e-3


def test_exit_resource_keeps_passages_within_capacity():
    oracle = CostOracle(make_scene(random_objects(5, seed=2)), model="vg-exit")
    result = plan_cpsat(oracle, budget=Budget(5.0))
    assert result.solved, result.message
    passages = sorted(window for trip in result.trips for window in trip.passages)
    capacity = oracle.exit_model.capacity
    for start, _ in passages:
        assert sum(s <= start < e for s, e in passages) <= capacity
