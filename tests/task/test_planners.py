"""Task planners: optimal ones match brute force, lookahead pays, plans validate."""

from __future__ import annotations

import time

import numpy as np
import pytest

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.scene import Scene
from mrcr_ompl.task import Budget, PlanStatus
from mrcr_ompl.task.dp import plan_dp
from mrcr_ompl.task.exhaustive import plan_exhaustive
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.single import plan_single
from mrcr_ompl.validate import validate_plan
from tests.helpers import ROOT, make_scene, random_objects

SCENES = ROOT / "scenes"


def _pocket_scene(robots: int = 2):
    """o2 sits in a dead-end pocket whose mouth o1 closes (gaps < a robot)."""
    walls = [{"name": f"w{i}", "x": x, "y": 3.2, "yaw": np.pi / 2, "length": 1.6, "width": 0.1, "height": 0.2}
             for i, x in ((1, 1.95), (2, 3.05))]
    pocket_top = {"name": "w3", "x": 2.5, "y": 4.1, "length": 1.2, "width": 0.1, "height": 0.2}
    return make_scene([{"name": "o1", "x": 2.5, "y": 2.4}, {"name": "o2", "x": 2.5, "y": 3.55}] + walls
                      + [pocket_top], robots=robots, name="pocket")


@pytest.mark.parametrize("count,seed,spacing", [(4, 11, 0.5), (5, 12, 0.45), (6, 13, 0.5), (7, 14, 0.55)])
def test_single_and_one_robot_dp_equal_exhaustive(count, seed, spacing):
    scene = make_scene(random_objects(count, seed, spacing), robots=1, name=f"k1-n{count}")
    oracle = CostOracle(scene)
    brute = plan_exhaustive(oracle)
    single = plan_single(oracle)
    dp = plan_dp(oracle, lookahead=False)
    assert brute.solved and single.solved and dp.solved
    assert single.predicted_makespan == pytest.approx(brute.predicted_makespan, abs=1e-6)
    assert dp.predicted_makespan == pytest.approx(brute.predicted_makespan, abs=1e-6)


def test_single_equals_exhaustive_when_blocking_forces_the_order():
    scene = _pocket_scene(robots=1)
    oracle = CostOracle(scene)
    brute, single = plan_exhaustive(oracle), plan_single(oracle)
    assert single.predicted_makespan == pytest.approx(brute.predicted_makespan, abs=1e-6)
    order = [scene.objects[trip.object_index].name for trip in single.trips]
    assert order.index("o1") < order.index("o2")


@pytest.mark.parametrize("seed", [21, 22])
def test_two_robot_dp_is_never_better_than_exhaustive(seed):
    scene = make_scene(random_objects(5, seed, 0.5), robots=2)
    oracle = CostOracle(scene)
    brute = plan_exhaustive(oracle)
    dp, greedy = plan_dp(oracle), plan_greedy(oracle)
    assert brute.predicted_makespan <= dp.predicted_makespan + 1e-6
    assert brute.predicted_makespan <= greedy.predicted_makespan + 1e-6
    assert dp.predicted_makespan <= 1.25 * brute.predicted_makespan


@pytest.mark.parametrize("task", ["greedy", "dp", "exhaustive"])
def test_lookahead_gives_a_strictly_shorter_plan_on_the_blocked_pair(task):
    scene = Scene.load(SCENES / "special" / "blocked-pair.json")
    with_lookahead = plan_scene(scene, PlanRequest(task, lookahead=True))
    without = plan_scene(scene, PlanRequest(task, lookahead=False))
    assert with_lookahead.makespan < without.makespan - 1.0
    assert with_lookahead.stats["predicted_makespan"] < without.stats["predicted_makespan"] - 1.0


def test_committed_boxed_in_centre_waits_for_a_neighbour():
    scene = Scene.load(SCENES / "special" / "boxed-in.json")
    for task in ("greedy", "dp"):
        plan = plan_scene(scene, PlanRequest(task))
        picks = {e.object: e for e in plan.events if e.kind == "pick"}
        assert picks["o1"].end > min(picks[name].end for name in ("o2", "o3", "o4", "o5"))


def test_boxed_in_object_is_removed_only_after_a_neighbour():
    # Gaps of 4 cm: the fingers fit (they need 3.5 cm), a robot does not.
    centre = {"name": "c", "x": 2.5, "y": 3.0, "length": 0.3, "width": 0.12}
    neighbours = [{"name": "n", "x": 2.5, "y": 3.18, "length": 0.8, "width": 0.16},
                  {"name": "s", "x": 2.5, "y": 2.82, "length": 0.8, "width": 0.16},
                  {"name": "e", "x": 2.77, "y": 3.0, "length": 0.16, "width": 0.16},
                  {"name": "w", "x": 2.23, "y": 3.0, "length": 0.16, "width": 0.16}]
    for item in neighbours:
        item.setdefault("yaw", 0.0)
    scene = make_scene([centre] + neighbours, robots=2, name="boxed")
    oracle = CostOracle(scene)
    assert oracle.path(0, 0, oracle.all_objects) is None
    for task in ("greedy", "dp"):
        plan = plan_scene(scene, PlanRequest(task))
        picks = {e.object: e for e in plan.events if e.kind == "pick"}
        first_neighbour_lift = min(picks[name].end for name in "nsew")
        assert picks["c"].end > first_neighbour_lift


@pytest.mark.parametrize("task", ["greedy", "dp", "single"])
@pytest.mark.parametrize("lookahead", [True, False])
def test_every_plan_validates(task, lookahead, dense_scene):
    plan = plan_scene(dense_scene, PlanRequest(task, lookahead=lookahead))
    report = validate_plan(plan.to_json(), dense_scene)
    assert report.valid, report.summary()
    assert plan.stats["lower_bound"] <= plan.makespan + 1e-6
    assert plan.stats["predicted_makespan"] <= plan.makespan + 1e-6


def test_dp_with_two_robots_beats_one_robot(dense_scene):
    one = plan_single(CostOracle(dense_scene))
    two = plan_scene(dense_scene, PlanRequest("dp"))
    assert two.makespan < 0.75 * one.predicted_makespan


def test_time_limit_is_reported_as_timeout(dense_scene):
    result = plan_dp(CostOracle(dense_scene), budget=Budget(1e-9))
    assert result.status is PlanStatus.TIMEOUT and not result.trips


@pytest.mark.parametrize("seconds", [0.5, 1.5])
def test_dp_cut_after_greedys_plan_returns_a_complete_plan_no_worse_than_greedys(seconds):
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n13-s0.json")
    greedy = plan_greedy(CostOracle(scene, model="vg-exit"))
    # A budget greedy's plan fits in and dp's search (about 7 s here) does not.
    budget = Budget(greedy_seconds(scene) + seconds)
    result = plan_dp(CostOracle(scene, model="vg-exit"), budget=budget)
    assert result.status is PlanStatus.TIMEOUT_WITH_SOLUTION, result.message
    assert "dp ran out of time after assigning" in result.message
    assert sorted(trip.object_index for trip in result.trips) == list(range(len(scene.objects)))
    assert result.predicted_makespan <= greedy.predicted_makespan + 1e-9
    assert result.trips in result.candidates


def greedy_seconds(scene: Scene) -> float:
    """Seconds greedy takes from a cold oracle on this machine, now."""
    started = time.perf_counter()
    plan_greedy(CostOracle(scene, model="vg-exit"))
    return time.perf_counter() - started


def test_dp_cut_by_the_pipelines_limit_writes_a_valid_plan():
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n13-s0.json")
    plan = plan_scene(scene, PlanRequest("dp", time_limit=greedy_seconds(scene) + 1.5))
    assert plan.stats["task_status"] == "timeout-with-solution"
    assert "dp ran out of time" in plan.stats["task_message"]
    assert validate_plan(plan.to_json(), scene).valid


def _reference_greedy(oracle, lookahead):
    """Greedy that times every candidate: what the pruned greedy must reproduce."""
    from mrcr_ompl.task.schedule import ScheduleState, advance

    robots = len(oracle.scene.robots)
    state = ScheduleState.initial(robots)
    while state.assigned != oracle.all_objects:
        order = sorted(range(robots), key=lambda i: (max(state.ready[i], state.decision_time), i))
        best = None
        for robot_index in order:
            for object_index in range(oracle.n_objects):
                if state.assigned >> object_index & 1:
                    continue
                child = advance(oracle, state, robot_index, object_index, lookahead)
                if child is not None and (best is None or child.trip.end < best.trip.end - 1e-9):
                    best = child
            if best is not None:
                break
        state = best
    return [(t.robot_index, t.object_index) for t in state.trips()], state.makespan


@pytest.mark.parametrize("lookahead", [True, False])
def test_pruned_greedy_equals_greedy_that_times_every_candidate(dense_scene, lookahead):
    decisions, makespan = _reference_greedy(CostOracle(dense_scene), lookahead)
    pruned = plan_greedy(CostOracle(dense_scene), lookahead)
    assert [(t.robot_index, t.object_index) for t in pruned.trips] == decisions
    assert pruned.predicted_makespan == pytest.approx(makespan)


def test_drive_lower_bound_never_exceeds_the_timed_drive(dense_scene):
    oracle = CostOracle(dense_scene)
    rng = np.random.default_rng(4)
    n = len(dense_scene.objects)
    checked = 0
    for _ in range(60):
        present, target = int(rng.integers(1 << n)), int(rng.integers(n))
        path = oracle.path(0, target, present)
        if path is not None:
            checked += 1
            assert oracle.drive_lower_bound(0, path) <= oracle.drive(0, path).duration + 1e-9
    assert checked > 20


@pytest.mark.parametrize("seed", [31, 32, 33])
def test_lower_bound_never_exceeds_the_optimum(seed):
    from mrcr_ompl.task.bounds import makespan_lower_bound

    for robots in (1, 2):
        scene = make_scene(random_objects(5, seed, 0.5), robots=robots)
        optimum = plan_exhaustive(CostOracle(scene)).predicted_makespan
        bound = makespan_lower_bound(scene)
        assert 0.5 * optimum < bound <= optimum + 1e-9


def test_pruned_greedy_equals_the_reference_on_the_congested_exit_model():
    scene = Scene.load(ROOT / "scenes" / "exp2" / "scattered-wide-k3-n10-s0.json")
    decisions, makespan = _reference_greedy(CostOracle(scene, model="vg-exit"), True)
    pruned = plan_greedy(CostOracle(scene, model="vg-exit"), True)
    assert [(t.robot_index, t.object_index) for t in pruned.trips] == decisions
    assert pruned.predicted_makespan == pytest.approx(makespan)


@pytest.mark.parametrize("lookahead", [True, False])
def test_retrieval_end_floor_never_exceeds_the_trip_end(lookahead):
    """dp settles extensions by this floor untimed: it must hold for every trip
    of a schedule under the congested exit model, waits and meetings included."""
    from mrcr_ompl.task.schedule import ScheduleState, plan_retrieval, retrieval_end_floor, successor

    scene = Scene.load(ROOT / "scenes" / "exp2" / "scattered-wide-k3-n10-s0.json")
    oracle = CostOracle(scene, model="vg-exit")
    rng = np.random.default_rng(7)
    checked = tight = 0
    for _ in range(4):
        state = ScheduleState.initial(len(scene.robots))
        while state.assigned != oracle.all_objects:
            unassigned = oracle.all_objects & ~state.assigned
            options = []
            for robot_index in range(len(scene.robots)):
                decision_time = max(state.ready[robot_index], state.decision_time)
                in_flight = state.in_flight(decision_time, robot_index)
                for object_index in range(oracle.n_objects):
                    if not unassigned >> object_index & 1:
                        continue
                    floor = retrieval_end_floor(oracle, unassigned, in_flight, robot_index, object_index,
                                                decision_time, lookahead)
                    trip = plan_retrieval(oracle, unassigned, in_flight, robot_index, object_index, decision_time,
                                          lookahead, state.booked(decision_time, robot_index),
                                          state.busy(decision_time, robot_index),
                                          state.under_way(decision_time, robot_index))
                    assert (trip is None) == (floor == float("inf"))
                    if trip is not None:
                        checked += 1
                        assert floor <= trip.end + 1e-9
                        tight += floor > decision_time + 0.9 * (trip.end - decision_time)
                        options.append((trip, decision_time))
            trip, decision_time = options[int(rng.integers(len(options)))]
            state = successor(state, trip, decision_time)
    assert checked > 300
    # A floor of zero would pass the above and prune nothing.
    assert tight > checked / 2


@pytest.mark.parametrize("name", ["greedy", "dp", "mcts", "astar"])
def test_the_registrys_anytime_flag_says_what_a_planner_does_when_cut(name):
    from mrcr_ompl.task.registry import is_anytime, task_planner

    oracle = CostOracle(Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n13-s0.json"), model="vg-exit")
    if is_anytime(name):
        # Cut once it has found a plan, it returns it (the pipeline gives it a share of a limit).
        result = task_planner(name)(oracle, lookahead=True, budget=Budget(3.0), seed=0)
        assert result.solved
    else:
        # Cut before it has a plan, it fails (the pipeline gives it most of a limit).
        result = task_planner(name)(oracle, lookahead=True, budget=Budget(1e-3), seed=0)
        assert result.solved or result.status is PlanStatus.TIMEOUT
