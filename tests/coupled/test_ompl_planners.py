"""OMPL's coupled planners: exit swaps solved, paths valid under an independent
check, reproducible in a fresh process, TIMEOUT without a solution."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Polygon, box

from mrcr_ompl.coupled import ompl_planners
from mrcr_ompl.coupled.query import MultiRobotQuery, QueryStatus, path_length
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT, make_scene

SCENES = ROOT / "scenes"
CLEARANCE = 0.02
SOLVERS = {
    "rrtconnect": ompl_planners.solve_rrtconnect,
    "rrtstar": ompl_planners.solve_rrtstar,
    "prmstar": ompl_planners.solve_prmstar,
    "kpiece": ompl_planners.solve_kpiece,
    "bitstar": ompl_planners.solve_bitstar,
    "aorrtc": ompl_planners.solve_aorrtc,
}
ANYTIME = ("rrtstar", "prmstar", "bitstar", "aorrtc")


def wide_exit_swap(time_limit: float = 2.0, seed: int = 0, present: int = 0) -> MultiRobotQuery:
    """r1 drives from its parking spot into the room while r2 comes back from the
    room to its parking spot, through the 1.7 m exit; r3 stays parked."""
    scene = Scene.load(SCENES / "exp2" / "scattered-wide-k3-n10-s0.json")
    parking = np.array([robot.start[:2] for robot in scene.robots])
    starts = np.array([parking[0], [3.2, 3.4]])
    goals = np.array([[1.4, 3.6], parking[1]])
    return MultiRobotQuery(scene, (0, 1), starts, goals, present, time_limit, seed, "wide-swap-k2")


def narrow_exit_swap(robots: int = 2, time_limit: float = 3.0, seed: int = 0) -> MultiRobotQuery:
    """Like :func:`wide_exit_swap` through a 1.05 m exit that lets one robot pass at
    a time; with 3 robots r1 and r3 go in and r2 comes out."""
    scene = make_scene([], robots=robots, exit_width=1.05, name=f"narrow-k{robots}")
    parking = np.array([robot.start[:2] for robot in scene.robots])
    room = np.array([[1.3, 3.5], [3.0, 2.8], [3.7, 3.9]])
    starts, goals = parking.copy(), parking.copy()
    for robot in range(robots):
        if robot % 2 == 0:
            goals[robot] = room[robot]
        else:
            starts[robot] = room[robot]
    return MultiRobotQuery(scene, tuple(range(robots)), starts, goals, 0, time_limit, seed, f"narrow-swap-k{robots}")


def sealed_goal_query(time_limit: float = 1.0) -> MultiRobotQuery:
    """r2's goal lies inside a closed ring of walls: no path exists."""
    ring = [{"name": f"w{i}", "x": x, "y": y, "yaw": yaw, "length": 1.0, "width": 0.1, "height": 0.3}
            for i, (x, y, yaw) in enumerate([(3.5, 2.9, 0.0), (3.5, 4.1, 0.0), (2.9, 3.5, math.pi / 2),
                                             (4.1, 3.5, math.pi / 2)])]
    scene = make_scene(ring, robots=2, exit_width=1.05, name="sealed")
    parking = np.array([robot.start[:2] for robot in scene.robots])
    starts = np.array([parking[0], [1.5, 3.0]])
    goals = np.array([[1.2, 1.5], [3.5, 3.5]])
    return MultiRobotQuery(scene, (0, 1), starts, goals, (1 << len(scene.objects)) - 1, time_limit, 0, "sealed")


def independent_violations(query: MultiRobotQuery, path: np.ndarray, step: float = 0.02) -> list[str]:
    """Sample every segment of ``path`` every ``step`` metres (per robot, at most)
    and check discs against walls, objects, parked robots and each other with
    shapely and numpy only (no code shared with CompositeChecker)."""
    scene = query.scene
    width, height = scene.workspace.width, scene.workspace.height
    room = box(0.0, 0.0, width, height)
    depot = box(*scene.depot_bounds())
    (ax, ay), (bx, by) = scene.exit_segment()
    walls = shapely.union(room.boundary, depot.boundary).difference(LineString([(ax, ay), (bx, by)]))
    free = shapely.union(room, depot)
    objects = [Polygon(o.corners()) for i, o in enumerate(scene.objects) if query.present >> i & 1]
    parked = query.static_discs
    radii = query.radii
    samples = [path[:1]]
    for first, second in zip(path[:-1], path[1:]):
        count = max(1, int(np.ceil(np.linalg.norm(second - first, axis=1).max() / step)))
        fractions = np.linspace(0.0, 1.0, count + 1)[1:, None, None]
        samples.append(first + fractions * (second - first))
    states = np.concatenate(samples)
    problems = []
    tolerance = 1e-9
    for robot in range(query.robots):
        points = shapely.points(states[:, robot])
        if not shapely.contains(free, points).all():
            problems.append(f"robot {robot} leaves the free space")
        if (shapely.distance(walls, points) < radii[robot] - tolerance).any():
            problems.append(f"robot {robot} hits a wall")
        for polygon in objects:
            if (shapely.distance(polygon, points) < radii[robot] - tolerance).any():
                problems.append(f"robot {robot} hits an object")
        for x, y, radius in parked:
            if (np.hypot(states[:, robot, 0] - x, states[:, robot, 1] - y) < radii[robot] + radius - tolerance).any():
                problems.append(f"robot {robot} hits a parked robot")
        for other in range(robot + 1, query.robots):
            gaps = np.linalg.norm(states[:, robot] - states[:, other], axis=1)
            if (gaps < radii[robot] + radii[other] - tolerance).any():
                problems.append(f"robots {robot} and {other} collide")
    return problems


def assert_solved_swap(query: MultiRobotQuery, result) -> None:
    assert result.status is QueryStatus.SOLVED, result.message
    path = result.path
    assert path.ndim == 3 and path.shape[1:] == (query.robots, 2)
    np.testing.assert_array_equal(path[0], query.starts)
    np.testing.assert_array_equal(path[-1], query.goals)
    assert independent_violations(query, path) == []
    assert result.stats.collision_checks > 0
    assert 0.0 < result.stats.time_to_first <= query.time_limit + 0.5


def test_independent_check_flags_walls_objects_and_robot_crossings():
    query = wide_exit_swap(present=(1 << 10) - 1)
    through_wall = np.array([query.starts, [[0.6, 1.0], [3.2, 3.4]]])
    assert any("wall" in p for p in independent_violations(query, through_wall))
    head_on = np.array([[[1.0, 2.0], [4.0, 2.0]], [[4.0, 2.1], [1.0, 2.1]]])
    assert any("collide" in p for p in independent_violations(query, head_on))
    target = query.scene.objects[0]
    onto_object = np.array([[[1.0, 4.5], [4.0, 1.0]], [[target.x, target.y], [4.0, 1.0]]])
    assert any("object" in p for p in independent_violations(query, onto_object))


def test_wide_swap_ends_are_valid_with_the_planning_clearance():
    for query in (wide_exit_swap(), narrow_exit_swap(2), narrow_exit_swap(3), sealed_goal_query()):
        checker = query.checker(CLEARANCE)
        assert checker.states_valid(np.stack([query.starts, query.goals])).all(), query.name


@pytest.mark.parametrize("planner", list(SOLVERS))
def test_every_planner_solves_the_wide_two_robot_swap_with_a_valid_path(planner):
    query = wide_exit_swap(time_limit=1.5)
    result = SOLVERS[planner](query, CLEARANCE)
    assert_solved_swap(query, result)


@pytest.mark.parametrize("planner", ["rrtconnect", "prmstar", "bitstar"])
def test_narrow_exit_swap_lets_the_robots_pass_one_at_a_time(planner):
    query = narrow_exit_swap(2, time_limit=4.0, seed=1)
    result = SOLVERS[planner](query, CLEARANCE)
    assert_solved_swap(query, result)
    # Both robots cross the exit wall (y = 0), so they cannot pass at once.
    assert (result.path[:, :, 1].min(axis=0) < 0).all() and (result.path[:, :, 1].max(axis=0) > 0).all()


def test_swap_with_objects_present_stays_clear_of_them():
    query = wide_exit_swap(time_limit=2.0, present=(1 << 10) - 1)
    assert query.checker(CLEARANCE).states_valid(np.stack([query.starts, query.goals])).all()
    result = ompl_planners.solve_rrtconnect(query, CLEARANCE)
    assert_solved_swap(query, result)


@pytest.mark.parametrize("planner", ANYTIME)
def test_anytime_cost_progress_never_increases_and_ends_at_the_returned_path(planner):
    query = wide_exit_swap(time_limit=1.5, seed=2)
    result = SOLVERS[planner](query, CLEARANCE)
    assert result.solved, result.message
    times = [t for t, _ in result.stats.cost_progress]
    costs = [c for _, c in result.stats.cost_progress]
    assert costs and times == sorted(times)
    assert all(later <= earlier for earlier, later in zip(costs, costs[1:]))
    assert times[0] == pytest.approx(result.stats.time_to_first)
    assert costs[-1] == pytest.approx(path_length(result.path), abs=1e-6)


def test_simplification_does_not_lengthen_the_rrtconnect_path():
    query = wide_exit_swap(time_limit=2.0, seed=3)
    result = ompl_planners.solve_rrtconnect(query, CLEARANCE)
    assert result.solved
    first_length = result.stats.cost_progress[0][1]
    assert path_length(result.path) <= first_length + 1e-9


def test_three_robot_swap_with_a_millisecond_times_out_without_a_path():
    # A millisecond, not a hundredth of a second: RRT-Connect solved this swap
    # within 10 ms in 4 of 60 tries, and within 1 ms in none of 200.
    query = narrow_exit_swap(3, time_limit=0.001)
    result = ompl_planners.solve_rrtconnect(query, CLEARANCE)
    assert result.status is QueryStatus.TIMEOUT
    assert result.path is None and result.stats.time_to_first == math.inf


@pytest.mark.parametrize("planner", ["rrtconnect", "prmstar"])
def test_sealed_goal_times_out_instead_of_returning_an_approximate_path(planner):
    query = sealed_goal_query(time_limit=0.5)
    result = SOLVERS[planner](query, CLEARANCE)
    assert result.status is QueryStatus.TIMEOUT
    assert result.path is None


def test_start_invalid_at_the_clearance_is_reported_as_failed():
    query = wide_exit_swap()
    starts = query.starts.copy()
    starts[1] = [query.scene.workspace.width - query.radii[1] - 0.005, 3.0]   # 5 mm from the east wall
    query = MultiRobotQuery(query.scene, query.robot_indices, starts, query.goals, 0, 1.0, 0)
    result = ompl_planners.solve_rrtconnect(query, CLEARANCE)
    assert result.status is QueryStatus.FAILED and "start" in result.message


_FRESH_RUN = """
import json, sys
sys.path.insert(0, {root!r})
from tests.coupled.test_ompl_planners import wide_exit_swap
from mrcr_ompl.coupled.ompl_planners import solve_rrtconnect
result = solve_rrtconnect(wide_exit_swap(time_limit=5.0, seed=7), 0.02)
print(json.dumps(result.path.tolist()))
"""


def test_rrtconnect_gives_the_same_path_for_the_same_seed_in_fresh_processes():
    script = _FRESH_RUN.format(root=str(ROOT))
    runs = [subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
            for _ in range(2)]
    for run in runs:
        assert run.returncode == 0, run.stderr
        assert "leaked" not in run.stderr
    first, second = (json.loads(run.stdout.strip().splitlines()[-1]) for run in runs)
    assert first == second


def test_robot_bounds_hold_every_valid_centre_of_the_depot_and_room():
    query = wide_exit_swap()
    bounds = ompl_planners.robot_bounds(query)
    assert bounds.shape == (2, 2, 2)
    np.testing.assert_allclose(bounds[0], [[0.35, -1.75 + 0.35], [5.0 - 0.35, 5.0 - 0.35]])
    for states in (query.starts, query.goals):
        assert ((states >= bounds[:, 0]) & (states <= bounds[:, 1])).all()


def test_registry_solve_times_and_checks_the_ompl_path():
    pytest.importorskip("mrcr_ompl.coupled.trajectory_check")
    from mrcr_ompl.coupled.planners import solve

    query = wide_exit_swap(time_limit=3.0)
    result = solve(query, "ompl-rrtconnect")
    assert result.status is QueryStatus.SOLVED, result.message
    assert result.trajectory is not None and result.stats.makespan > 0.0
    assert result.stats.path_length == pytest.approx(path_length(result.path))
