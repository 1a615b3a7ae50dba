"""dRRT* and dRRT on exit swaps: they solve, their paths survive an independent
dense check, they repeat for a seed, and dRRT* only ever improves on itself and
is no worse than dRRT (real OMPL PRM* roadmaps, no mocks)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from mrcr_ompl.coupled.drrt import DrrtSettings, plan_drrt, solve_drrt, solve_drrt_star
from mrcr_ompl.coupled.query import MultiRobotQuery, QueryStatus, path_length
from mrcr_ompl.coupled.roadmaps import build_roadmaps
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT

SCENE = ROOT / "scenes" / "exp2" / "scattered-wide-k3-n10-s0.json"
CLEARANCE = 0.02
ROOM_SPOTS = [(2.3, 2.8), (3.3, 2.2), (1.9, 1.7)]
#: Expansions per dRRT* run in these tests: enough to improve, few enough to repeat exactly.
SHORT = DrrtSettings(max_iterations=1500)


def exit_swap(robots: tuple[int, ...], present: int, time_limit: float = 10.0, seed: int = 0) -> MultiRobotQuery:
    """Even query robots drive from their parking spot into the room, odd ones
    from the room to their parking spot: they cross in the 1.7 m exit."""
    scene = Scene.load(SCENE)
    starts, goals = [], []
    for position, index in enumerate(robots):
        parking, room = scene.robots[index].start[:2], ROOM_SPOTS[position]
        starts.append(parking if position % 2 == 0 else room)
        goals.append(room if position % 2 == 0 else parking)
    return MultiRobotQuery(scene, robots, np.array(starts, float), np.array(goals, float), present, time_limit, seed,
                           f"exit-swap-k{len(robots)}")


def objects_mask(scene: Scene, names: list[str]) -> int:
    return sum(1 << scene.object_index(name) for name in names)


SWAPS = {
    "k2-empty": lambda **kw: exit_swap((0, 1), 0, **kw),
    "k3-three-objects": lambda **kw: exit_swap((0, 1, 2), objects_mask(Scene.load(SCENE), ["o2", "o5", "o9"]), **kw),
}


def densely_collision_free(query: MultiRobotQuery, path: np.ndarray, step: float = 0.02) -> bool:
    """Sample every composite segment every ``step`` metres (per robot) and check
    the discs against the room, exit, depot, object footprints (shapely), the
    parked robots and each other (numpy). Shares no code with CompositeChecker."""
    scene = query.scene
    radii = query.radii
    samples = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        count = max(1, math.ceil(np.linalg.norm(b - a, axis=1).max() / step))
        fractions = np.linspace(0.0, 1.0, count + 1)[1:, None, None]
        samples.append(a[None] + fractions * (b - a)[None])
    states = np.concatenate(samples)                                     # (s, k, 2)
    width, height = scene.workspace.width, scene.workspace.height
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    region = shapely.union(shapely.box(0, 0, width, height), shapely.box(xmin, ymin, xmax, ymax))
    (gap_low, _), (gap_high, _) = scene.exit_segment()
    inner_walls = shapely.MultiLineString([[(xmin, 0), (gap_low, 0)], [(gap_high, 0), (xmax, 0)]])
    footprints = [shapely.Polygon(o.corners()) for i, o in enumerate(scene.objects) if query.present >> i & 1]
    obstacles = shapely.union_all([region.boundary, inner_walls] + footprints)
    for robot in range(query.robots):
        points = shapely.points(states[:, robot])
        if not shapely.contains(region, points).all():
            return False
        if (shapely.distance(obstacles, points) < radii[robot] - 1e-9).any():
            return False
        for x, y, radius in query.static_discs:
            if (np.hypot(states[:, robot, 0] - x, states[:, robot, 1] - y) < radii[robot] + radius - 1e-9).any():
                return False
        for other in range(robot + 1, query.robots):
            gaps = np.linalg.norm(states[:, robot] - states[:, other], axis=1)
            if (gaps < radii[robot] + radii[other] - 1e-9).any():
                return False
    return True


def test_the_dense_check_rejects_head_on_robots_and_a_disc_through_an_object():
    query = SWAPS["k2-empty"]()
    passing = np.array([[[1.5, 1.0], [3.5, 3.0]], [[1.5, 3.0], [3.5, 1.0]]])
    head_on = np.array([[[2.5, 1.0], [2.5, 3.0]], [[2.5, 3.0], [2.5, 1.0]]])
    assert densely_collision_free(query, passing) and not densely_collision_free(query, head_on)
    obstacle = query.scene.objects[query.scene.object_index("o5")]
    crowded = exit_swap((0, 1), objects_mask(query.scene, ["o5"]))
    through = np.array([[[obstacle.x - 0.8, obstacle.y], [2.5, 4.0]], [[obstacle.x + 0.8, obstacle.y], [2.5, 4.0]]])
    assert densely_collision_free(query, through) and not densely_collision_free(crowded, through)


def test_roadmaps_hold_the_ends_and_repeat_for_a_seed():
    query = SWAPS["k2-empty"]()
    first, _ = build_roadmaps(query, CLEARANCE, 120, np.random.default_rng(3))
    second, _ = build_roadmaps(query, CLEARANCE, 120, np.random.default_rng(3))
    for position, (roadmap, again) in enumerate(zip(first, second)):
        np.testing.assert_array_equal(roadmap.points, again.points)
        assert all(np.array_equal(a, b) for a, b in zip(roadmap.neighbours, again.neighbours))
        np.testing.assert_array_equal(roadmap.points[roadmap.start], query.starts[position])
        np.testing.assert_array_equal(roadmap.points[roadmap.goal], query.goals[position])
        path = roadmap.shortest_path(roadmap.start)
        assert path[-1] == roadmap.goal
        lengths = np.linalg.norm(np.diff(roadmap.points[path], axis=0), axis=1).sum()
        assert lengths == pytest.approx(roadmap.cost_to_go[roadmap.start])


@pytest.mark.parametrize("swap", list(SWAPS))
@pytest.mark.parametrize("solver", [solve_drrt_star, solve_drrt], ids=["drrt-star", "drrt"])
def test_exit_swap_is_solved_with_a_densely_collision_free_path(swap, solver):
    query = SWAPS[swap]()
    settings = SHORT if solver is solve_drrt_star else None
    result = solver(query, CLEARANCE, settings)
    assert result.status is QueryStatus.SOLVED, result.message
    assert result.stats.time_to_first < 10.0
    path = result.path
    assert path.shape[1:] == (query.robots, 2)
    np.testing.assert_allclose(path[0], query.starts)
    np.testing.assert_allclose(path[-1], query.goals)
    assert densely_collision_free(query, path)
    # Every robot really goes through the exit: into the room or out to the depot.
    assert np.all(np.sign(path[0, :, 1]) != np.sign(path[-1, :, 1]))
    assert result.stats.path_length == pytest.approx(path_length(path))


@pytest.mark.parametrize("optimize", [True, False], ids=["drrt-star", "drrt"])
def test_the_same_seed_gives_the_same_path(optimize):
    query = SWAPS["k3-three-objects"](seed=4)
    first, _ = plan_drrt(query, CLEARANCE, SHORT, optimize)
    second, _ = plan_drrt(query, CLEARANCE, SHORT, optimize)
    assert first.solved and second.solved
    np.testing.assert_array_equal(first.path, second.path)


@pytest.mark.parametrize("swap", list(SWAPS))
@pytest.mark.parametrize("seed", [0, 1])
def test_drrt_star_improves_monotonically_and_is_no_worse_than_drrt(swap, seed):
    query = SWAPS[swap](seed=seed)
    star, report = plan_drrt(query, CLEARANCE, SHORT, optimize=True)
    plain, plain_report = plan_drrt(query, CLEARANCE, SHORT, optimize=False)
    assert star.solved and plain.solved
    assert report.milestones == plain_report.milestones and not report.roadmaps_truncated
    times = [t for t, _ in star.stats.cost_progress]
    costs = [c for _, c in star.stats.cost_progress]
    assert times == sorted(times) and times[0] == star.stats.time_to_first
    assert all(later < earlier for earlier, later in zip(costs, costs[1:]))
    assert costs[-1] == pytest.approx(path_length(star.path))
    assert report.lower_bound - 1e-9 <= costs[-1] <= path_length(plain.path) + 1e-9


def test_a_tiny_time_limit_times_out_without_a_path():
    query = SWAPS["k3-three-objects"](time_limit=1e-4)
    for solver in (solve_drrt_star, solve_drrt):
        result = solver(query, CLEARANCE)
        assert result.status is QueryStatus.TIMEOUT
        assert result.path is None and not math.isfinite(result.stats.time_to_first)
