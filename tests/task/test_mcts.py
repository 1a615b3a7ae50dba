"""MCTS task planner: complete, replayable, seeded, never worse than greedy,
optimal on tiny instances (checked against brute force), and anytime."""

from __future__ import annotations

import pytest

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.exhaustive import plan_exhaustive
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.mcts import plan_mcts
from mrcr_ompl.task.result import Budget, PlanStatus
from mrcr_ompl.task.schedule import ScheduleState, advance
from tests.helpers import ROOT, make_scene, random_objects

SCENES = ROOT / "scenes"


def _oracle(count: int, seed: int, spacing: float = 0.45) -> CostOracle:
    return CostOracle(make_scene(random_objects(count, seed, spacing), robots=2, name=f"k2-n{count}-s{seed}"))


def _replayed_makespan(oracle: CostOracle, trips, lookahead: bool = True) -> float:
    """Replays the decisions through the scheduling model, checking each trip."""
    state = ScheduleState.initial(len(oracle.scene.robots))
    for trip in trips:
        state = advance(oracle, state, trip.robot_index, trip.object_index, lookahead)
        assert state is not None, f"object {trip.object_index} cannot be retrieved on replay"
        assert state.trip.end == pytest.approx(trip.end, abs=1e-9)
    assert state.assigned == oracle.all_objects
    return state.makespan


def _decisions(result) -> list[tuple[int, int, float]]:
    return [(trip.robot_index, trip.object_index, round(trip.end, 9)) for trip in result.trips]


@pytest.mark.parametrize("lookahead", [True, False])
def test_plan_is_complete_and_replays_to_the_same_makespan(lookahead):
    oracle = _oracle(7, seed=1)
    result = plan_mcts(oracle, lookahead, iterations=40)
    assert result.status is PlanStatus.SOLVED
    assert sorted(trip.object_index for trip in result.trips) == list(range(oracle.n_objects))
    assert _replayed_makespan(oracle, result.trips, lookahead) == pytest.approx(result.predicted_makespan)


@pytest.mark.parametrize("count, seed", [(6, 0), (7, 2), (8, 3)])
def test_never_worse_than_greedy(count, seed):
    oracle = _oracle(count, seed)
    greedy = plan_greedy(oracle)
    result = plan_mcts(oracle, iterations=30)
    assert result.predicted_makespan <= greedy.predicted_makespan + 1e-9


def test_blocked_pair_with_lookahead_is_never_worse_than_greedy():
    oracle = CostOracle(Scene.load(SCENES / "special" / "blocked-pair.json"))
    result = plan_mcts(oracle, True, iterations=30)
    assert result.predicted_makespan <= plan_greedy(oracle, True).predicted_makespan + 1e-9
    _replayed_makespan(oracle, result.trips)


def test_same_seed_gives_the_same_plan_and_seeds_may_differ():
    oracle = _oracle(8, seed=4)
    first = plan_mcts(oracle, seed=7, iterations=15, commit_depth=None)
    again = plan_mcts(oracle, seed=7, iterations=15, commit_depth=None)
    assert _decisions(first) == _decisions(again)
    plans = {tuple(_decisions(plan_mcts(oracle, seed=seed, iterations=15, commit_depth=None)))
             for seed in range(6)}
    assert len(plans) > 1


@pytest.mark.parametrize("count, seed", [(4, 0), (4, 3), (4, 5), (5, 2)])
def test_equals_the_brute_force_optimum_on_tiny_instances(count, seed):
    oracle = _oracle(count, seed, spacing=0.35)
    optimum = plan_exhaustive(oracle)
    # Enough iterations that the tree below each root is explored to the end.
    result = plan_mcts(oracle, iterations=5000, commit_depth=None)
    assert result.predicted_makespan == pytest.approx(optimum.predicted_makespan, abs=1e-9)


def test_expired_budget_still_returns_a_complete_plan():
    oracle = _oracle(7, seed=1)
    result = plan_mcts(oracle, budget=Budget(1e-9))
    assert result.status is PlanStatus.TIMEOUT_WITH_SOLUTION and result.solved
    assert "budget" in result.message
    assert _replayed_makespan(oracle, result.trips) == pytest.approx(result.predicted_makespan)
    assert result.predicted_makespan <= plan_greedy(oracle).predicted_makespan + 1e-9


def test_object_out_of_every_robots_reach_is_infeasible_and_named():
    # Tucked into the north-west corner: no robot centre gets within reach of it.
    scene = make_scene([{"name": "free", "x": 2.5, "y": 3.0}, {"name": "corner", "x": 0.16, "y": 4.94}])
    result = plan_mcts(CostOracle(scene), iterations=5)
    assert result.status is PlanStatus.INFEASIBLE
    assert "corner" in result.message
    assert result.trips == []


def test_rejects_a_non_positive_iteration_budget():
    with pytest.raises(ValueError, match="iterations"):
        plan_mcts(_oracle(3, seed=0), iterations=0)
