"""Greedy's loop beside the planner: what it hands on is what the loop would
measure, the loop after the planner never executes it again, and stopping it
never hangs."""

from __future__ import annotations

import time

import pytest

from mrcr_ompl.execution.concurrent import execute_concurrently
from mrcr_ompl.execution.head_start import HeadStart, head_start_applies
from mrcr_ompl.execution.refinement import KnownExecutions, can_fork_workers, refine
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.dp import plan_dp
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.result import assignment_key
from mrcr_ompl.validate import validate_plan
from tests.helpers import ROOT, make_scene, random_objects

pytestmark = pytest.mark.skipif(not can_fork_workers(), reason="the head start forks a process")


@pytest.fixture(scope="module")
def scene() -> Scene:
    return make_scene(random_objects(6, seed=21, spacing=0.8), name="head-start-test")


@pytest.fixture(scope="module")
def collected(scene: Scene) -> KnownExecutions:
    """What a head start executed in 6 s (the tests read it, never change it)."""
    oracle = CostOracle(scene, model="vg-exit")
    head_start = HeadStart(oracle, "vg-rvo", True, 0, 6.0)
    time.sleep(6.0)
    return head_start.collect()


def test_the_head_start_hands_on_greedys_plan_executed_as_the_executor_does(scene, collected):
    known = collected.executed
    oracle = CostOracle(scene, model="vg-exit")
    greedy = plan_greedy(oracle, True)
    key = assignment_key(greedy.trips, len(scene.robots))
    assert key in known, "greedy's plan is the first it executes"
    value, plan, result = known[key]
    again = execute_concurrently(oracle, greedy, lookahead=True, seed=0)
    assert value == pytest.approx(again.makespan, abs=1e-9) and result.makespan == pytest.approx(value, abs=1e-9)
    assert len(known) > 1, "then it searches greedy's neighbours"


def test_the_loop_after_the_planner_does_not_execute_what_the_head_start_did(scene, collected):
    known = collected
    executed = known.executed
    assert len(known.durations) == len(executed)
    oracle = CostOracle(scene, model="vg-exit")
    task_plan = plan_dp(oracle, True)
    refinement = refine(oracle, task_plan, motion_planner="vg-rvo", lookahead=True, seed=0, seconds=60.0,
                        known=known, plans=len(executed) + 3)
    assert refinement is not None
    assert refinement.beside_planner == len(executed)
    # Three plans are left to the loop: it ran three executions, none of the known ones again.
    assert refinement.simulations - len(executed) == 3
    assert refinement.executed <= min(entry[0] for entry in executed.values()) + 1e-9


def test_collecting_at_once_neither_hangs_nor_invents_executions(scene):
    oracle = CostOracle(scene, model="vg-exit")
    started = time.perf_counter()
    known = HeadStart(oracle, "vg-rvo", True, 0, 30.0).collect()
    assert time.perf_counter() - started < 5.0
    assert all(entry[2].solved or entry[0] == float("inf") for entry in known.executed.values())


def test_a_timed_plan_runs_the_head_start_and_validates():
    # dp searches about 7 s here, four times what greedy's plan and its first
    # execution take, on a busy machine as on a quiet one.
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n13-s0.json")
    plan = plan_scene(scene, PlanRequest("dp", motion="vg-rvo", time_limit=20.0, workers=2))
    assert plan.stats["refinement"]["beside_planner"] >= 1
    assert validate_plan(plan.to_json(), scene).valid


@pytest.mark.parametrize(("workers", "seconds", "deterministic"), [(1, 10.0, False), (2, None, False),
                                                                   (2, 10.0, True)])
def test_no_head_start_without_a_second_worker_a_limit_or_with_a_deterministic_plan(workers, seconds,
                                                                                    deterministic):
    assert not head_start_applies(workers, seconds, deterministic)
    assert head_start_applies(2, 10.0, False)


def test_no_head_start_beside_a_planner_that_takes_every_core():
    from mrcr_ompl.task.cpsat import WORKERS
    from mrcr_ompl.task.registry import planner_cores

    assert planner_cores("cpsat") == WORKERS and planner_cores("dp") == 1
    assert not head_start_applies(2, 10.0, False, planner_cores("cpsat"))
    assert head_start_applies(3, 10.0, False, planner_cores("cpsat"))
