"""A* task planner: its optimum is brute force's, its plans replay, its timeouts are safe."""

from __future__ import annotations

import math
import time

import pytest

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.astar import completion_lower_bound, plan_astar
from mrcr_ompl.task.bounds import trip_floors
from mrcr_ompl.task.exhaustive import plan_exhaustive
from mrcr_ompl.task.result import Budget, PlanStatus
from mrcr_ompl.task.schedule import ScheduleState, advance
from tests.helpers import make_scene, random_objects

# (objects, robots, seed); k = 3 stops at 6 objects because brute force takes
# 10-20 s there at 7.
RANDOM_CASES = [(n, 2, seed) for n in (4, 5, 6, 7) for seed in (0, 1)] + [(n, 3, 0) for n in (4, 5, 6)]


def _replay(oracle: CostOracle, trips, lookahead: bool) -> ScheduleState:
    state = ScheduleState.initial(len(oracle.scene.robots))
    for trip in trips:
        state = advance(oracle, state, trip.robot_index, trip.object_index, lookahead)
        assert state is not None
    return state


def _assert_optimal_and_replays(scene: Scene, lookahead: bool, model: str = "vg") -> None:
    expected = plan_exhaustive(CostOracle(scene, model=model), lookahead)
    oracle = CostOracle(scene, model=model)
    result = plan_astar(oracle, lookahead)
    assert result.status is expected.status
    if not expected.solved:
        return
    assert "beat their floor" not in result.message
    assert result.predicted_makespan == pytest.approx(expected.predicted_makespan, abs=1e-6)
    replayed = _replay(oracle, result.trips, lookahead)
    assert replayed.assigned == oracle.all_objects
    assert replayed.makespan == pytest.approx(result.predicted_makespan, abs=1e-9)


@pytest.mark.parametrize("lookahead", [True, False])
@pytest.mark.parametrize("count,robots,seed", RANDOM_CASES)
def test_astar_makespan_equals_exhaustive_on_random_scenes(count: int, robots: int, seed: int,
                                                           lookahead: bool) -> None:
    # Denser than the default spacing so that some objects block others.
    scene = make_scene(random_objects(count, seed, spacing=0.42), robots=robots)
    _assert_optimal_and_replays(scene, lookahead)


@pytest.mark.slow
@pytest.mark.parametrize("lookahead", [True, False])
@pytest.mark.parametrize("seed", [0, 1])
def test_astar_makespan_equals_exhaustive_for_three_robots_and_seven_objects(seed: int, lookahead: bool) -> None:
    # Brute force takes 10-20 s a case here, so this is outside CI (pytest -m slow).
    scene = make_scene(random_objects(7, seed, spacing=0.42), robots=3)
    _assert_optimal_and_replays(scene, lookahead)


@pytest.mark.parametrize("lookahead", [True, False])
@pytest.mark.parametrize("count,seed", [(5, 1), (5, 2), (6, 0)])
def test_astar_makespan_equals_exhaustive_under_the_congestion_model(count: int, seed: int, lookahead: bool) -> None:
    # vg-exit: the heuristic counts the congestion stretch every trip but the last one gets.
    scene = make_scene(random_objects(count, seed, spacing=0.42), robots=2)
    _assert_optimal_and_replays(scene, lookahead, model="vg-exit")


@pytest.mark.parametrize("lookahead", [True, False])
@pytest.mark.parametrize("name", ["blocked-pair", "boxed-in"])
def test_astar_makespan_equals_exhaustive_on_special_scenes(name: str, lookahead: bool) -> None:
    _assert_optimal_and_replays(Scene.load(f"scenes/special/{name}.json"), lookahead)


def test_trip_floors_bound_every_timed_trip_in_the_full_world() -> None:
    scene = make_scene(random_objects(6, 2, spacing=0.42), robots=2)
    oracle = CostOracle(scene)
    floors = trip_floors(oracle)
    for robot_index in range(2):
        for object_index in range(oracle.n_objects):
            trip = oracle.retrieval(robot_index, object_index, oracle.all_objects, 0.0)
            if trip is not None:
                assert trip.duration >= floors[robot_index][object_index] - 1e-9


def test_completion_lower_bound_water_fills_the_idle_robot_first() -> None:
    # One robot free at 0, one at 10; 6 s of work: the first robot alone takes it.
    floors = [[3.0, 3.0], [3.0, 3.0]]
    assert completion_lower_bound([0.0, 10.0], [0, 1], floors) == pytest.approx(6.0)
    # Both free at 0: 3 s each.
    assert completion_lower_bound([0.0, 0.0], [0, 1], floors) == pytest.approx(3.0)
    assert completion_lower_bound([0.0, 0.0], [0], [[math.inf], [math.inf]]) == math.inf


def test_astar_with_no_time_returns_an_unproven_plan_without_crashing() -> None:
    scene = make_scene(random_objects(7, 0, spacing=0.42), robots=2)
    result = plan_astar(CostOracle(scene), True, Budget(0.0))
    assert result.status in (PlanStatus.TIMEOUT, PlanStatus.TIMEOUT_WITH_SOLUTION, PlanStatus.SOLVED)
    if result.status is PlanStatus.TIMEOUT_WITH_SOLUTION:
        assert "not proven" in result.message and result.trips and math.isfinite(result.predicted_makespan)
    if result.status is PlanStatus.TIMEOUT:
        assert "before finding a plan" in result.message and not result.trips


class _ExpiresAfter(Budget):
    """A budget that runs out after a fixed number of checks (deterministic)."""

    def __init__(self, checks: int) -> None:
        super().__init__()
        self.checks = checks

    def expired(self) -> bool:
        self.checks -= 1
        return self.checks < 0


def test_astar_timeout_after_greedy_returns_greedys_plan_with_a_lower_bound() -> None:
    scene = make_scene(random_objects(7, 1, spacing=0.42), robots=2)
    oracle = CostOracle(scene)
    # Greedy checks once per decision (7), then A* gets a few pops.
    result = plan_astar(oracle, True, _ExpiresAfter(7 + 5))
    assert result.status is PlanStatus.TIMEOUT_WITH_SOLUTION and result.solved
    assert "optimality not proven" in result.message and "lower bound" in result.message
    replayed = _replay(oracle, result.trips, True)
    assert replayed.assigned == oracle.all_objects
    assert replayed.makespan == pytest.approx(result.predicted_makespan, abs=1e-9)
    assert result.predicted_makespan >= plan_exhaustive(CostOracle(scene), True).predicted_makespan - 1e-6


def test_astar_stops_in_time_to_free_its_search_within_the_limit() -> None:
    # Scattered n = 11 is far from proven in 3 s; the search must stop early enough
    # that freeing its open list still fits in the limit.
    oracle = CostOracle(Scene.load("scenes/exp1/scattered-k2-n11-s0.json"))
    started = time.monotonic()
    result = plan_astar(oracle, True, Budget(3.0))
    assert time.monotonic() - started <= 3.0 + 1.0
    assert result.status is PlanStatus.TIMEOUT_WITH_SOLUTION
    assert "optimum >=" in result.message


def test_astar_names_the_objects_no_robot_can_reach_even_in_an_empty_room() -> None:
    # The exit is narrower than a robot: every trip floor is infinite.
    scene = make_scene([{"name": "o1", "x": 2.5, "y": 3.0}], exit_width=0.72)
    floors = trip_floors(CostOracle(scene))
    assert all(math.isinf(floor) for row in floors for floor in row)
    result = plan_astar(CostOracle(scene), True)
    assert result.status is PlanStatus.INFEASIBLE
    assert "o1" in result.message


def _proven_lower_bound(message: str) -> float:
    return float(message.split("optimum >= ")[1].split(" s")[0])


def test_astar_with_an_enough_gap_stops_once_its_plan_is_proven_within_it() -> None:
    # Scattered n = 11 takes a minute to prove; a 50 % gap is proven at once.
    oracle = CostOracle(Scene.load("scenes/exp1/scattered-k2-n11-s0.json"))
    result = plan_astar(oracle, True, Budget(None, enough_gap=0.5))
    assert result.status is PlanStatus.TIMEOUT_WITH_SOLUTION and "proven within" in result.message
    lower = _proven_lower_bound(result.message)
    assert lower <= result.predicted_makespan <= 1.5 * lower + 1e-6
    replayed = _replay(oracle, result.trips, True)
    assert replayed.makespan == pytest.approx(result.predicted_makespan, abs=1e-9)


def test_astar_with_an_enough_gap_gives_up_a_proof_it_cannot_reach_in_time() -> None:
    # Three robots: the water-filling bound leaves a gap that closes far too
    # slowly to reach 0 % in 20 s, which the search sees within a tenth of it.
    scene = make_scene(random_objects(12, 3, spacing=0.42), robots=3)
    started = time.monotonic()
    result = plan_astar(CostOracle(scene), True, Budget(20.0, enough_gap=0.0))
    assert time.monotonic() - started < 20.0
    assert result.status is PlanStatus.TIMEOUT_WITH_SOLUTION and "too slowly" in result.message
    assert result.predicted_makespan >= _proven_lower_bound(result.message)


def test_an_enough_gap_of_zero_without_a_time_limit_still_proves_the_optimum() -> None:
    scene = make_scene(random_objects(6, 2, spacing=0.42), robots=2)
    result = plan_astar(CostOracle(scene), True, Budget(None, enough_gap=0.0))
    assert result.status is PlanStatus.SOLVED
    assert result.predicted_makespan == pytest.approx(plan_exhaustive(CostOracle(scene), True).predicted_makespan,
                                                      abs=1e-6)


@pytest.mark.parametrize("gap", [-0.1, float("nan")])
def test_a_bad_enough_gap_is_refused_by_name(gap: float) -> None:
    with pytest.raises(ValueError, match="enough_gap"):
        Budget(1.0, enough_gap=gap)
