"""Execution in the loop: the plan returned executes no slower than the
planner's own, it validates, and the loop keeps to its time."""

from __future__ import annotations

import math
import sqlite3
import time

import pytest

from mrcr_ompl.errors import BadInput
from mrcr_ompl.execution.concurrent import execute_concurrently
from mrcr_ompl.execution.refinement import _Executions, can_fork_workers, default_workers, refine
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.dp import plan_dp
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.result import assignment_key
from mrcr_ompl.task.schedule import replay_sequences
from mrcr_ompl.validate import validate_plan
from tests.helpers import ROOT, make_scene, random_objects


@pytest.fixture(scope="module")
def scene() -> Scene:
    return make_scene(random_objects(6, seed=21, spacing=0.8), name="refine-test")


@pytest.mark.parametrize("model", ["vg", "vg-exit"])
def test_replaying_greedys_orders_gives_greedys_schedule(scene, model):
    oracle = CostOracle(scene, model=model)
    greedy = plan_greedy(oracle, True)
    state = replay_sequences(oracle, assignment_key(greedy.trips, len(scene.robots)), True)
    assert state is not None
    assert state.makespan == pytest.approx(greedy.predicted_makespan, abs=1e-9)
    assert assignment_key(state.trips(), len(scene.robots)) == assignment_key(greedy.trips, len(scene.robots))


def test_an_order_that_needs_a_blocker_lifted_first_waits_for_it():
    blocked = Scene.load(ROOT / "scenes" / "special" / "blocked-pair.json")
    oracle = CostOracle(blocked)
    # o2 (index 1) is reachable only once o1 (index 0) is gone: r1 going for it first must let r2 lift o1.
    state = replay_sequences(oracle, ((1,), (0,)), lookahead=False)
    assert state is not None
    trips = state.trips()
    assert [trip.object_index for trip in trips] == [0, 1]
    assert trips[1].departure >= trips[0].lift - 1e-9
    assert replay_sequences(oracle, ((1, 0), ()), lookahead=False) is None


@pytest.mark.parametrize("motion", ["vg", "vg-rvo"])
def test_the_chosen_plan_executes_no_slower_than_the_planners_own_and_validates(scene, motion):
    model = "vg-exit" if motion == "vg-rvo" else "vg"
    oracle = CostOracle(scene, model=model)
    task_plan = plan_dp(oracle, True)
    assert task_plan.candidates, "dp keeps its last layer's best plans"
    refinement = refine(oracle, task_plan, motion_planner=motion, lookahead=True, seed=0, seconds=8.0)
    assert refinement is not None
    assert refinement.executed <= refinement.initial_executed + 1e-9
    assert refinement.execution.solved and refinement.pool_size >= 2
    stats = refinement.stats()
    assert stats["simulated_makespan"] == pytest.approx(refinement.executed)
    assert stats["improvement"] == pytest.approx(refinement.initial_executed - refinement.executed)


@pytest.mark.parametrize("task", ["greedy", "dp"])
def test_refining_never_executes_slower_than_the_planners_own_plan(scene, task):
    own = plan_scene(scene, PlanRequest(task, "vg-rvo", refine=False))
    refined = plan_scene(scene, PlanRequest(task, "vg-rvo", time_limit=8.0))
    assert validate_plan(refined.to_json(), scene).valid
    assert "refinement" not in own.stats
    assert refined.makespan <= own.makespan + 1e-9
    assert refined.stats["refinement"]["initial_simulated_makespan"] == pytest.approx(own.makespan)
    assert refined.stats["simulated_makespan"] == pytest.approx(refined.makespan)
    # What the plan reports as predicted is the cost model's value for the plan returned.
    assert refined.stats["predicted_makespan"] > 0 and refined.stats["predicted_makespan"] != refined.makespan


@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.skipif(
    not can_fork_workers(), reason="worker processes are forked"))])
def test_the_loop_keeps_to_the_time_limit(workers):
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n9-s0.json")
    started = time.perf_counter()
    plan = plan_scene(scene, PlanRequest("greedy", "vg-rvo", time_limit=8.0, workers=workers))
    assert time.perf_counter() - started <= 8.0 + 1.0
    assert plan.stats["refinement"]["plans_simulated"] >= 1
    assert plan.stats["refinement"]["workers"] == workers


@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.skipif(
    not can_fork_workers(), reason="worker processes are forked"))])
def test_an_execution_still_running_at_the_deadline_is_cut_and_not_counted(scene, workers):
    oracle = CostOracle(scene, model="vg-exit")
    task_plan = plan_greedy(oracle, True)
    other = plan_dp(oracle, True)
    with _Executions(oracle, "vg-rvo", True, 0, workers, deadline=time.perf_counter() + 0.05) as executions:
        started = time.perf_counter()
        assert executions.execute(task_plan, [other]) is None
        assert time.perf_counter() - started < 1.0
        assert executions.cut and not executions.executed and not executions.ahead
        # The planner's own plan is executed whole, past the deadline.
        assert executions.execute(task_plan, bounded=False) is not None
        assert list(executions.executed) == [executions.key(task_plan)]


@pytest.mark.skipif(not can_fork_workers(), reason="worker processes are forked")
def test_plans_run_while_the_model_is_searched_are_handed_out_not_run_again(scene):
    oracle = CostOracle(scene, model="vg-exit")
    greedy, dp = plan_greedy(oracle, True), plan_dp(oracle, True)
    keys = {assignment_key(plan.trips, len(scene.robots)) for plan in (greedy, dp)}
    assert len(keys) == 2, "the scene gives two distinct plans"
    alone = execute_concurrently(oracle, greedy, lookahead=True, seed=0)
    with _Executions(oracle, "vg-rvo", True, 0, workers=2, deadline=math.inf) as executions:
        # The work outlasts both executions, one after the other on the one free worker.
        assert executions.run_meanwhile([greedy, dp, greedy], lambda: time.sleep(3.0) or "searched") == "searched"
        for key in keys:
            executions.settle(key)
        assert set(executions.ahead) == keys and not executions.executed
        assert executions.simulations == 2
        assert executions.execute(greedy) == alone.makespan
        assert executions.simulations == 2 and list(executions.executed) == [executions.key(greedy)]
        # Nothing is run once every plan is known, and the work's value still comes back.
        assert executions.run_meanwhile([greedy, dp], lambda: 7) == 7
        assert executions.simulations == 2


@pytest.mark.skipif(not can_fork_workers(), reason="worker processes are forked")
def test_plans_run_while_the_model_is_searched_end_by_the_deadline(scene):
    oracle = CostOracle(scene, model="vg-exit")
    greedy, dp = plan_greedy(oracle, True), plan_dp(oracle, True)
    with _Executions(oracle, "vg-rvo", True, 0, workers=2, deadline=time.perf_counter() + 0.05) as executions:
        started = time.perf_counter()
        assert executions.run_meanwhile([greedy, dp], lambda: 1) == 1
        for plan in (greedy, dp):
            executions.settle(executions.key(plan))
        assert time.perf_counter() - started < 1.0
        # Cut at the deadline: neither kept, so neither is taken for the plan's execution.
        assert not executions.ahead and not executions.executed


def test_the_single_robot_baseline_is_not_refined_into_a_plan_of_several_robots(scene):
    plan = plan_scene(scene, PlanRequest("single", "vg-rvo"))
    assert "refinement" not in plan.stats
    assert plan.assignments["r2"] == [] and len(plan.assignments["r1"]) == len(scene.objects)


def test_budget_left_after_a_search_goes_to_restarts():
    small = make_scene(random_objects(4, seed=5, spacing=0.8), name="refine-restarts")
    oracle = CostOracle(small, model="vg-exit")
    task_plan = plan_greedy(oracle, True)
    once = refine(oracle, task_plan, motion_planner="vg-rvo", lookahead=True, seed=0, seconds=None,
                  add_greedy=False, clock=False)
    assert once is not None
    # A budget that only the plan count ends: the first search is the same, so
    # the plans beyond it are restarts, which can only find faster plans.
    budgeted = refine(oracle, task_plan, motion_planner="vg-rvo", lookahead=True, seed=0, seconds=3600.0,
                      add_greedy=False, plans=once.executions + 2)
    assert budgeted is not None
    assert budgeted.executions == once.executions + 2
    assert budgeted.executed <= once.executed + 1e-9


@pytest.mark.parametrize("plans", [0, 1.5, True])
def test_a_bad_plan_count_is_refused_by_name(scene, plans):
    oracle = CostOracle(scene, model="vg-exit")
    with pytest.raises(ValueError, match="plans"):
        refine(oracle, plan_greedy(oracle, True), motion_planner="vg-rvo", lookahead=True, seed=0, seconds=None,
               plans=plans)


@pytest.mark.skipif(not can_fork_workers(), reason="worker processes are forked")
def test_workers_reach_the_plan_one_worker_reaches():
    small = make_scene(random_objects(4, seed=5, spacing=0.8), name="refine-workers")
    oracle = CostOracle(small, model="vg-exit")
    task_plan = plan_greedy(oracle, True)
    runs = [refine(oracle, task_plan, motion_planner="vg-rvo", lookahead=True, seed=0, seconds=None, clock=False,
                   add_greedy=False, workers=workers) for workers in (1, 2)]
    alone, shared = runs
    assert alone is not None and shared is not None
    assert (alone.workers, shared.workers) == (1, 2)
    # The same plans judged, in the same order: the same choice and count; the
    # workers ran some plans ahead that the loop then never asked for.
    assert assignment_key(shared.task_plan.trips, 2) == assignment_key(alone.task_plan.trips, 2)
    assert shared.executed == alone.executed and shared.executions == alone.executions
    assert shared.improvements == alone.improvements
    assert alone.simulations == alone.executions and shared.simulations >= shared.executions
    assert shared.execution.events == alone.execution.events
    assert shared.stats()["workers"] == 2


def test_a_bad_worker_count_in_the_environment_is_refused_by_name(monkeypatch):
    monkeypatch.setenv("MRCR_WORKERS", "3")
    assert default_workers() == 3
    for bad in ("0", "two", ""):
        monkeypatch.setenv("MRCR_WORKERS", bad)
        with pytest.raises(ValueError, match="MRCR_WORKERS"):
            default_workers()
    monkeypatch.delenv("MRCR_WORKERS")
    assert 1 <= default_workers() <= 4


def test_a_bad_worker_count_is_refused_by_name(scene):
    oracle = CostOracle(scene, model="vg-exit")
    task_plan = plan_greedy(oracle, True)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="workers"):
            refine(oracle, task_plan, motion_planner="vg-rvo", lookahead=True, seed=0, seconds=1.0, workers=bad)
        with pytest.raises(BadInput, match="workers"):
            PlanRequest("greedy", "vg-rvo", workers=bad)


def test_workers_leave_the_oracle_cache_to_the_planning_process(scene, tmp_path):
    cache = tmp_path / "oracle.sqlite"
    first = plan_scene(scene, PlanRequest("greedy", "vg-rvo", time_limit=6.0, cache=cache, workers=2))
    assert first.stats["refinement"]["workers"] == 2
    with sqlite3.connect(cache) as connection:
        drives = connection.execute("SELECT COUNT(*) FROM drives").fetchone()[0]
        assert connection.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    # The planning process wrote what it computed; the workers wrote nothing over it.
    assert drives > 0
    again = plan_scene(scene, PlanRequest("greedy", "vg-rvo", time_limit=6.0, cache=cache, workers=2))
    assert validate_plan(first.to_json(), scene).valid and validate_plan(again.to_json(), scene).valid


def test_without_the_loop_an_anytime_planner_leaves_time_for_the_simulation():
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n15-s0.json")
    started = time.perf_counter()
    # Half of 20 s leaves the simulation (about 4 s alone) room on a busy machine.
    plan = plan_scene(scene, PlanRequest("astar", "vg-rvo", time_limit=20.0, refine=False))
    assert time.perf_counter() - started <= 20.0 + 1.0
    assert validate_plan(plan.to_json(), scene).valid
