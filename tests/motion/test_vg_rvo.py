"""VG-RVO: concurrent execution with ORCA, checked by the independent validator."""

from __future__ import annotations

import numpy as np
import pytest

from mrcr_ompl.execution import ExecutionResult, ExecutionStatus, assemble_plan
from mrcr_ompl.execution.concurrent import execute_concurrently, robot_queues
from mrcr_ompl.execution.waiting import execute_with_waiting
from mrcr_ompl.geometry import LOOKAHEAD_CLEARANCE, ObjectArrays, polyline_prefix, segment_box_distance
from mrcr_ompl.motion.vg_rvo import VgRvoSettings, VgRvoSimulation, VgRvoStatus
from mrcr_ompl.motion.vg_rvo.guidance import preferred_velocity, start_leg
from mrcr_ompl.motion.vg_rvo.safety import braking_points
from mrcr_ompl.motion.vg_rvo.state import Phase
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.plan_format import Plan
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.result import PlanStatus, TaskPlanResult
from mrcr_ompl.validate import validate_plan
from tests.helpers import ROOT, make_scene

SCENES = ROOT / "scenes"


def _execute(scene: Scene, task_plan: TaskPlanResult, oracle: CostOracle, lookahead: bool,
             seed: int = 0) -> tuple[ExecutionResult, Plan | None]:
    """The vg-rvo execution and, when it is solved, its plan (not validated)."""
    result = execute_concurrently(oracle, task_plan, lookahead=lookahead, seed=seed)
    if not result.solved:
        return result, None
    return result, assemble_plan(oracle, task_plan, result, task_planner="test", motion_planner="vg-rvo",
                                 lookahead=lookahead, seed=seed)


def _waiting_makespan(scene: Scene, task_plan: TaskPlanResult, lookahead: bool) -> float:
    baseline = execute_with_waiting(CostOracle(scene), task_plan, lookahead=lookahead)
    assert baseline.solved, baseline.message
    return baseline.makespan


def _assert_valid(result: ExecutionResult, scene: Scene, plan: Plan) -> None:
    assert result.status is ExecutionStatus.SOLVED, result.message
    report = validate_plan(plan.to_json(), scene)
    assert report.valid, report.summary()
    assert plan.motion_planner == "vg-rvo"
    assert plan.stats["steps"] == result.stats["steps"] > 0
    assert plan.stats["stalls_resolved"] == result.stats["stalls_resolved"]


def _blocked_pair_swap(lookahead: bool) -> tuple[Scene, CostOracle, TaskPlanResult]:
    """r1 lifts the long bar o1 that blocks o2; r2 goes for o2 through the single-file
    exit while r1 carries o1 out through it."""
    scene = Scene.load(SCENES / "special" / "blocked-pair.json")
    oracle = CostOracle(scene)
    first = oracle.retrieval(0, 0, oracle.all_objects, 0.0)
    if lookahead:
        second = oracle.retrieval(1, 1, oracle.all_objects, 0.0, ((0, first.lift),), lookahead=True)
    else:
        second = oracle.retrieval(1, 1, oracle.all_objects & ~1, first.lift)
    return scene, oracle, TaskPlanResult(PlanStatus.SOLVED, [first, second], max(first.end, second.end))


@pytest.mark.parametrize("lookahead", [False, True])
def test_doorway_swap_one_robot_enters_while_the_other_leaves(lookahead):
    scene, oracle, task_plan = _blocked_pair_swap(lookahead)
    result, plan = _execute(scene, task_plan, oracle, lookahead)
    _assert_valid(result, scene, plan)
    r1, r2 = plan.trajectories["r1"], plan.trajectories["r2"]
    moved = np.hypot(r2.x - r2.x[0], r2.y - r2.y[0]) > 1e-3
    departure = r2.t[np.argmax(moved)]
    r1_drop_end = next(event.end for event in plan.events if event.robot == "r1" and event.kind == "drop")
    if lookahead:
        # Some instant has r1 carrying o1 out (south) while r2 drives in (north), both
        # within 2 m of the single-file exit: they share the doorway.
        vy1, vy2 = np.diff(r1.y) / np.diff(r1.t), np.diff(r2.y) / np.diff(r2.t)
        near1 = np.hypot(r1.x[:-1] - scene.exit.center, r1.y[:-1]) < 2.0
        near2 = np.hypot(r2.x[:-1] - scene.exit.center, r2.y[:-1]) < 2.0
        assert np.any((vy1 < -0.05) & (vy2 > 0.05) & near1 & near2)
    else:
        # Without lookahead r2 may leave only after the lift, and the depot's waiting
        # rule holds it while r1 comes out along its first metres; it still leaves
        # before r1's trip has ended.
        lift = next(event.end for event in plan.events if event.kind == "pick" and event.object == "o1")
        assert lift <= departure < r1_drop_end
    lift = next(event.end for event in plan.events if event.kind == "pick" and event.object == "o1")
    # r2 never comes within radius + LOOKAHEAD_CLEARANCE of o1 before o1's pick ends.
    before = r2.t < lift
    distances = ObjectArrays.from_scene(scene).distances(np.column_stack([r2.x[before], r2.y[before]]))[:, 0]
    assert distances.min() >= scene.robots[1].radius + LOOKAHEAD_CLEARANCE - 1e-6
    if lookahead:
        # r2 left before o1 was lifted: that is what lookahead is for.
        assert np.linalg.norm([r2.x[before][-1] - r2.x[0], r2.y[before][-1] - r2.y[0]]) > 0.5


def _head_on_in_the_exit(distance: float) -> VgRvoSimulation:
    """Two robots on the axis of a 1.05 m exit, ``distance`` m either side of it:
    r1 carrying o2 home (south), r2 driving in for o1 (north), each on its own
    visibility-graph path cut where it crosses the robot's line. Symmetric."""
    scene = make_scene([{"name": "o1", "x": 2.5, "y": 3.5}, {"name": "o2", "x": 2.5, "y": 4.3}], robots=2,
                       exit_width=1.05)
    oracle = CostOracle(scene)
    simulation = VgRvoSimulation(scene, oracle, [[], []], pick_time=oracle.pick_time, drop_time=oracle.drop_time,
                                 lookahead=False, settings=VgRvoSettings(), rng=np.random.default_rng(0))
    r1, r2 = simulation.world.robots
    simulation.world.remove_object(1)
    inward = oracle.path(0, 0, oracle.all_objects).waypoints
    back = inward[::-1]
    r1.position, r1.target = np.array([2.5, distance]), 1
    start_leg(simulation.world, r1, np.vstack([r1.position, back[back[:, 1] < distance - 1e-9]]),
              Phase.RETURNING, 0.0)
    out = oracle.path(1, 0, oracle.all_objects).waypoints
    # r2's leg starts at its parking spot, so that it drives back there after the pick.
    r2.position, r2.target = np.array([2.5, -distance]), 0
    start_leg(simulation.world, r2, np.vstack([out[:1], r2.position, out[out[:, 1] > -distance + 1e-9]]),
              Phase.OUTBOUND, 0.0)
    return simulation


@pytest.mark.parametrize("distance", [0.8, 1.0, 1.2])
def test_symmetric_head_on_jam_in_the_exit_is_resolved(distance):
    simulation = _head_on_in_the_exit(distance)
    status, message = simulation.run()
    assert status is VgRvoStatus.SOLVED, message
    history = np.stack(simulation.history)
    assert np.linalg.norm(history[:, 0] - history[:, 1], axis=1).min() >= 0.7
    kinds = [(event.robot, event.kind) for event in simulation.events]
    assert ("r1", "drop") in kinds and ("r2", "pick") in kinds and ("r2", "drop") in kinds


def test_a_robot_blocked_for_good_is_reported_stuck_not_looped():
    simulation = _head_on_in_the_exit(1.0)
    r1 = simulation.world.robots[0]
    # r1 has finished and stands in the middle of the exit: r2 can never pass.
    r1.position, r1.phase = np.array([2.5, 0.0]), Phase.DONE
    status, message = simulation.run()
    assert status is VgRvoStatus.STUCK
    assert "r2" in message
    assert simulation.steps * simulation.dt < 300.0


@pytest.mark.parametrize("name", ["scattered-wide-k3-n10-s0", "scattered-wide-k4-n10-s0",
                                  "scattered-wide-k5-n10-s0"])
def test_scattered_scenes_with_three_to_five_robots_execute_validly(name):
    scene = Scene.load(SCENES / "exp2" / f"{name}.json")
    oracle = CostOracle(scene)
    task_plan = plan_greedy(oracle, True)
    result, plan = _execute(scene, task_plan, oracle, True)
    _assert_valid(result, scene, plan)
    assert plan.stats["predicted_makespan"] == pytest.approx(task_plan.predicted_makespan, abs=1e-6)
    # In these 5 m rooms every trip crosses the exit, and the greedy plan sends all
    # robots out at once; ORCA crowding there costs more than the waiting executor's
    # serialisation (see the report). Pin the current gap so regressions show.
    assert plan.makespan < 1.5 * _waiting_makespan(scene, task_plan, True)


def test_concurrent_execution_beats_the_waiting_executor_in_a_larger_room():
    scene = Scene.load(SCENES / "exp2" / "scattered-wide-k4-n20-s0.json")
    oracle = CostOracle(scene)
    task_plan = plan_greedy(oracle, True)
    result, plan = _execute(scene, task_plan, oracle, True)
    _assert_valid(result, scene, plan)
    assert plan.makespan < _waiting_makespan(scene, task_plan, True)


@pytest.mark.parametrize("name", ["blocked-pair", "boxed-in"])
@pytest.mark.parametrize("lookahead", [False, True])
def test_special_scenes_execute_validly(name, lookahead):
    scene = Scene.load(SCENES / "special" / f"{name}.json")
    oracle = CostOracle(scene)
    task_plan = plan_greedy(oracle, lookahead)
    result, plan = _execute(scene, task_plan, oracle, lookahead)
    _assert_valid(result, scene, plan)
    assert plan.lookahead is lookahead


def test_a_robot_whose_object_never_becomes_accessible_is_reported_stuck():
    scene = Scene.load(SCENES / "special" / "blocked-pair.json")
    oracle = CostOracle(scene)
    # Only r2's trip for o2, which o1 blocks, and nobody ever lifts o1.
    trip = oracle.retrieval(1, 1, oracle.all_objects & ~1, 0.0)
    result, plan = _execute(scene, TaskPlanResult(PlanStatus.SOLVED, [trip], trip.end), oracle, False)
    assert result.status is ExecutionStatus.STUCK
    assert plan is None and not result.events
    assert "r2" in result.message and "o2" in result.message


def test_same_seed_gives_the_same_plan():
    scene, oracle, task_plan = _blocked_pair_swap(True)
    first = _execute(scene, task_plan, oracle, True, seed=3)[1].to_json()
    second = _execute(scene, task_plan, CostOracle(scene), True, seed=3)[1].to_json()
    first["stats"].pop("oracle_queries"), first["stats"].pop("cache_hits")
    second["stats"].pop("oracle_queries"), second["stats"].pop("cache_hits")
    assert first == second


@pytest.mark.parametrize("field, value", [("time_step", 0.06), ("time_step", 0.0), ("stall_seconds", -1.0),
                                          ("max_neighbors", 0), ("radius_margin", float("nan"))])
def test_settings_reject_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        VgRvoSettings(**{field: value})


def test_braking_points_stop_within_the_acceleration_limit():
    points = braking_points(np.zeros(2), np.array([0.8, 0.0]), 1.0, 0.05)
    speeds = np.linalg.norm(np.diff(points, axis=0), axis=1) / 0.05
    assert speeds[0] == pytest.approx(0.8)
    assert speeds[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.abs(np.diff(speeds)) <= 1.0 * 0.05 + 1e-12)


def test_segment_box_distance_matches_dense_sampling():
    rng = np.random.default_rng(1)
    half = np.array([0.3, 0.1])
    a, b = rng.uniform(-1, 1, (200, 2)), rng.uniform(-1, 1, (200, 2))
    exact = segment_box_distance(a, b, half)
    s = np.linspace(0, 1, 2001)[:, None, None]
    points = a[None] + s * (b - a)[None]
    sampled = np.linalg.norm(np.maximum(np.abs(points) - half, 0.0), axis=2).min(axis=0)
    assert np.all(exact <= sampled + 1e-12)
    assert np.allclose(exact, sampled, atol=2e-3)


def test_a_robot_given_no_objects_does_not_hold_up_the_run():
    from mrcr_ompl.task.single import plan_single

    scene = Scene.load(ROOT / "scenes" / "special" / "exit-west-k2-n5.json")
    oracle = CostOracle(scene)
    task_plan = plan_single(oracle)
    result, plan = _execute(scene, task_plan, oracle, False)
    assert result.status is ExecutionStatus.SOLVED, result.message
    assert plan.assignments["r2"] == []
    assert validate_plan(plan.to_json(), scene).valid


def test_a_robot_pushed_off_its_leg_heads_on_along_the_path_not_back():
    """clutter-k5-n12-s107: r3 carries o7 home on a single straight leg that just
    clears the exit corner. Pushed sideways, it loses sight of home; it must head
    for the path ahead (rejoining the leg), not back to the pick pose behind it
    (that shuttle once cost 70 s)."""
    from mrcr_ompl.feasibility import removable
    from mrcr_ompl.generate import generate_scene

    scene = generate_scene("clutter", 5, 12, 107, feasibility=removable)
    oracle = CostOracle(scene, model="vg-exit")
    queues = robot_queues(plan_greedy(oracle, True), len(scene.robots))
    simulation = VgRvoSimulation(scene, oracle, queues, pick_time=oracle.pick_time, drop_time=oracle.drop_time,
                                 lookahead=True, settings=VgRvoSettings(), rng=np.random.default_rng(0))
    robot = simulation.world.robots[2]
    start, home = np.array([3.78, 2.71]), np.array(scene.robots[2].start[:2])
    start_leg(simulation.world, robot, np.array([start, home]), Phase.RETURNING, 0.0)
    robot.position = np.array([3.72, 2.09])
    assert not simulation.world.visible(robot, home[None, :])[0]
    velocity = preferred_velocity(simulation.world, robot, 0.0, simulation.dt)
    assert robot.aim == 1
    assert float(np.dot(velocity, home - start)) > 0.0


def test_a_polyline_prefix_ends_exactly_its_length_along_the_path():
    corner = np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 3.0]])
    prefix = polyline_prefix(corner, 2.0)
    np.testing.assert_allclose(prefix, [[0.0, 0.0], [1.5, 0.0], [1.5, 0.5]])
    # A polyline shorter than the length comes back whole; a single point as a segment of length 0.
    np.testing.assert_allclose(polyline_prefix(corner, 10.0), corner)
    np.testing.assert_allclose(polyline_prefix(corner[:1], 2.0), [[0.0, 0.0], [0.0, 0.0]])
