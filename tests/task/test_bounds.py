"""The lower bounds of mrcr_ompl.task.bounds against the brute-force optimum."""

from __future__ import annotations

import numpy as np
import pytest

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.bounds import (
    ANY_PLAN_BOUNDS,
    best_lower_bound,
    blocking_chain_bound,
    exit_occupancy_bound,
    free_space_bounds,
)
from mrcr_ompl.task.exhaustive import plan_exhaustive
from mrcr_ompl.validate import validate_plan
from tests.helpers import ROOT, make_scene, random_objects

SPECIAL = ROOT / "scenes" / "special"
TOLERANCE = 1e-6


def assert_bounds_below_optimum(oracle: CostOracle, lookahead: bool) -> dict[str, float]:
    optimum = plan_exhaustive(oracle, lookahead)
    assert optimum.solved, optimum.message
    best, breakdown = best_lower_bound(oracle)
    for name, value in breakdown.items():
        assert value <= optimum.predicted_makespan + TOLERANCE, (name, value, optimum.predicted_makespan)
    assert best == max(breakdown.values())
    return breakdown


@pytest.mark.parametrize("lookahead", [True, False])
@pytest.mark.parametrize("objects, robots, seed", [(4, 2, 0), (5, 2, 1), (6, 2, 2), (7, 2, 3),
                                                   (4, 3, 4), (5, 3, 5), (6, 3, 6)])
def test_every_bound_is_below_the_exhaustive_optimum(objects: int, robots: int, seed: int, lookahead: bool) -> None:
    scene = make_scene(random_objects(objects, seed=seed, spacing=0.45), robots=robots)
    assert_bounds_below_optimum(CostOracle(scene), lookahead)


@pytest.mark.parametrize("lookahead", [True, False])
@pytest.mark.parametrize("name", ["blocked-pair", "boxed-in"])
def test_bounds_hold_on_the_blocking_scenes(name: str, lookahead: bool) -> None:
    assert_bounds_below_optimum(CostOracle(Scene.load(SPECIAL / f"{name}.json")), lookahead)


def test_blocking_chain_beats_the_trip_bounds_on_the_blocked_pair() -> None:
    oracle = CostOracle(Scene.load(SPECIAL / "blocked-pair.json"))
    chain_bound, chain = blocking_chain_bound(oracle)
    assert len(chain) == 2
    bounds = free_space_bounds(oracle.scene)
    assert chain_bound > max(bounds.values()) > 0


def test_any_plan_bounds_are_no_stronger_than_model_bounds() -> None:
    bounds = free_space_bounds(make_scene(random_objects(6, seed=9), robots=2))
    twins = [name for name in ANY_PLAN_BOUNDS if name.removesuffix("_any_plan") in bounds]
    assert len(twins) == len(ANY_PLAN_BOUNDS) - 1  # the exit bound has no model twin
    for name in twins:
        assert 0 < bounds[name] <= bounds[name.removesuffix("_any_plan")] + TOLERANCE


def test_kth_plus_next_trip_is_zero_when_each_robot_can_take_one_object() -> None:
    bounds = free_space_bounds(make_scene(random_objects(3, seed=2), robots=3))
    assert bounds["kth_plus_next_trip"] == bounds["kth_plus_next_trip_any_plan"] == 0.0
    bounds = free_space_bounds(make_scene(random_objects(4, seed=2), robots=3))
    assert bounds["kth_plus_next_trip"] > bounds["longest_trip"]


def test_plan_stats_carry_the_bounds_and_the_single_robot_makespan() -> None:
    scene = make_scene(random_objects(5, seed=11, spacing=0.6), robots=2)
    plan = plan_scene(scene, PlanRequest(task="greedy", motion="vg", lookahead=True, seed=0, time_limit=None))
    stats = plan.stats
    assert stats["lower_bound"] == pytest.approx(max(stats["lower_bounds"].values()))
    assert stats["lower_bound_any_plan"] <= stats["lower_bound"]
    assert stats["lower_bound"] <= plan.makespan + TOLERANCE
    assert stats["single_robot_makespan"] >= stats["lower_bound"]


def test_two_robot_partition_bound_is_at_least_the_trip_and_work_bounds_and_below_astar() -> None:
    from mrcr_ompl.task.astar import plan_astar

    oracle = CostOracle(Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n7-s0.json"))
    _, breakdown = best_lower_bound(oracle)
    assert breakdown["partition"] >= max(breakdown["longest_trip"], breakdown["work_over_k"]) - TOLERANCE
    optimum = plan_astar(oracle, True)
    assert optimum.status.value == "solved"
    assert breakdown["partition"] <= optimum.predicted_makespan + TOLERANCE


def test_partition_bound_is_only_for_two_robots() -> None:
    _, breakdown = best_lower_bound(CostOracle(make_scene(random_objects(4, seed=3), robots=3)))
    assert "partition" not in breakdown


def test_pigeonhole_bound_never_exceeds_the_best_split_onto_identical_robots() -> None:
    import itertools

    from mrcr_ompl.task.bounds import pigeonhole_bound

    rng = np.random.default_rng(4)
    tight = 0
    for _ in range(60):
        robots = int(rng.integers(2, 5))
        weights = rng.uniform(5.0, 30.0, int(rng.integers(1, 9)))
        best = min(max(sum(w for w, r in zip(weights, split) if r == robot) for robot in range(robots))
                   for split in itertools.product(range(robots), repeat=len(weights)))
        bound = pigeonhole_bound(weights, robots)
        assert bound <= best + 1e-9
        tight += bound >= best - 1e-9
    assert tight > 0  # the bound is attained on some instances


def test_pigeonhole_bound_sums_the_smallest_of_the_largest() -> None:
    from mrcr_ompl.task.bounds import pigeonhole_bound

    # k = 3: m = 1 takes the 3rd and 4th largest (7 + 6), m = 2 the 3 smallest of the 7 largest (5 + 4 + 3).
    assert pigeonhole_bound(np.array([9, 8, 7, 6, 5, 4, 3, 2]), 3) == 13.0
    assert pigeonhole_bound(np.array([9, 8, 7]), 3) == 0.0


def exit_bound_scene(robots: int, exit_width: float = 1.05):
    """Twenty objects just inside a narrow exit, 0.2 s picks and drops: many robots
    with little to do each, so the exit is what limits them."""
    objects = [{"name": f"o{i + 1}", "x": 1.6 + 0.2 * (i % 10), "y": 1.15 + 0.4 * (i // 10), "yaw": np.pi / 2}
               for i in range(20)]
    return make_scene(objects, robots=robots, pick_time=0.2, exit_width=exit_width)


def test_exit_occupancy_bound_binds_when_many_robots_share_a_narrow_exit() -> None:
    bounds = free_space_bounds(exit_bound_scene(robots=6))
    others = max(bounds[name] for name in ANY_PLAN_BOUNDS if name != "exit_occupancy_any_plan")
    assert bounds["exit_occupancy_any_plan"] > others + 1.0


def test_exit_occupancy_bound_weakens_as_the_exit_holds_more_robots_side_by_side() -> None:
    narrow = exit_occupancy_bound(exit_bound_scene(robots=6, exit_width=1.05))
    wide = exit_occupancy_bound(exit_bound_scene(robots=6, exit_width=2.2))
    # 1.05 m holds one youBot in the band, 2.2 m three: the crossing time is shared.
    assert wide < 0.6 * narrow


def test_exit_occupancy_bound_is_zero_when_every_object_is_reached_through_the_gap() -> None:
    scene = make_scene([{"name": "o1", "x": 2.5, "y": 0.5}], robots=2)
    assert exit_occupancy_bound(scene) == 0.0


def test_exit_occupancy_bound_is_below_a_validated_plan_where_it_binds() -> None:
    scene = exit_bound_scene(robots=6)
    plan = plan_scene(scene, PlanRequest(task="greedy", motion="vg"))
    assert validate_plan(plan.to_json(), scene).valid
    assert plan.makespan >= exit_occupancy_bound(scene) - TOLERANCE
