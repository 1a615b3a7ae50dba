"""The roadmap and the oracle: paths are collision-free and the caches are exact."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Polygon

from mrcr_ompl.geometry import FreeSpace
from mrcr_ompl.motion.roadmap import Roadmap
from mrcr_ompl.oracle import CostOracle, RobotCommitment, WorldState
from tests.helpers import make_scene


def _clearance(scene, path_xy: np.ndarray, present: list[int]) -> float:
    line = LineString(path_xy) if len(path_xy) > 1 else shapely.Point(path_xy[0])
    return min((line.distance(Polygon(scene.objects[i].corners())) for i in present), default=np.inf)


def test_paths_keep_the_planning_radius_from_present_objects_and_walls(dense_scene):
    roadmap = Roadmap(dense_scene, 0.35)
    free = FreeSpace(dense_scene)
    n = len(dense_scene.objects)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(40):
        present = int(rng.integers(0, 1 << n))
        for target in range(n):
            mask = present | (1 << target) | roadmap.obstacle_bits_for(0)
            path = roadmap.shortest_path(0, target, mask)
            if path is None:
                continue
            checked += 1
            members = [i for i in range(n) if (present | 1 << target) >> i & 1]
            assert _clearance(dense_scene, path.waypoints, members) >= roadmap.planning_radius - 1e-6
            dense = np.concatenate([np.linspace(a, b, 30) for a, b in zip(path.waypoints[:-1], path.waypoints[1:])])
            assert free.contains_discs(dense, roadmap.planning_radius - 1e-6).all()
            other_home = np.array(dense_scene.robots[1].start[:2])
            assert np.linalg.norm(dense - other_home, axis=1).min() >= 2 * 0.35
    assert checked > 100


def test_witness_cache_answers_equal_a_fresh_dijkstra(dense_scene):
    oracle = CostOracle(dense_scene)
    roadmap = oracle.roadmap(0)
    n = len(dense_scene.objects)
    rng = np.random.default_rng(1)
    for _ in range(300):
        present = int(rng.integers(0, 1 << n))
        target = int(rng.integers(n))
        cached = oracle.path(0, target, present)
        fresh = roadmap.shortest_path(0, target, oracle.obstacle_mask(0, present | 1 << target))
        assert (cached is None) == (fresh is None)
        if cached is not None:
            assert cached.length == pytest.approx(fresh.length, abs=1e-9)
    assert oracle.stats.witness_hits > 0


def test_removing_objects_never_lengthens_a_path(dense_scene):
    oracle = CostOracle(dense_scene)
    n = len(dense_scene.objects)
    everything = (1 << n) - 1
    for target in range(n):
        crowded = oracle.path(0, target, everything)
        alone = oracle.path(0, target, 1 << target)
        assert alone is not None
        if crowded is not None:
            assert alone.length <= crowded.length + 1e-9


def test_public_api_answers_by_name(scattered_scene):
    oracle = CostOracle(scattered_scene)
    world = oracle.initial_world()
    names = oracle.accessible_objects("r1", world)
    assert names, "a scattered scene has accessible objects"
    duration = oracle.retrieval_time("r1", names[0], world)
    pick, drop = scattered_scene.pick_duration, scattered_scene.drop_duration
    assert duration > pick + drop
    times, xy = oracle.trajectory("r1", names[0], world)
    assert times[0] == pytest.approx(0.0) and times[-1] == pytest.approx(duration)
    assert np.allclose(xy[0], scattered_scene.robots[0].start[:2]) and np.allclose(xy[-1], xy[0])
    later = WorldState(world.present, {"r1": RobotCommitment(ready_time=10.0)}, time=0.0)
    assert oracle.retrieval_time("r1", names[0], later) == pytest.approx(duration + 10.0)


def test_unknown_cost_model_is_refused_naming_the_keyword(scattered_scene):
    with pytest.raises(ValueError, match="^model: unknown cost model 'teleport'"):
        CostOracle(scattered_scene, model="teleport")


def test_the_former_motion_keyword_still_names_the_model_with_a_warning(scattered_scene):
    with pytest.warns(DeprecationWarning, match="model="):
        oracle = CostOracle(scattered_scene, motion="vg-exit")
    assert oracle.model == "vg-exit" and oracle.exit_model is not None


def test_lifting_blocker_makes_object_accessible_with_lookahead():
    # o2 sits in a pocket whose mouth o1 closes: walls of long objects left and right.
    walls = [{"name": f"w{i}", "x": x, "y": 3.2, "yaw": np.pi / 2, "length": 1.6, "width": 0.1, "height": 0.2}
             for i, x in ((1, 1.95), (2, 3.05))]
    pocket_top = {"name": "w3", "x": 2.5, "y": 4.1, "length": 1.2, "width": 0.1, "height": 0.2}
    scene = make_scene([{"name": "o1", "x": 2.5, "y": 2.4}, {"name": "o2", "x": 2.5, "y": 3.55}]
                       + walls + [pocket_top])
    oracle = CostOracle(scene)
    everything = oracle.all_objects
    o1, o2 = 0, 1
    assert oracle.path(1, o2, everything) is None
    first = oracle.retrieval(0, o1, everything, 0.0)
    assert first is not None
    in_flight = ((o1, first.lift),)
    without = oracle.retrieval(1, o2, everything, 0.0, in_flight, lookahead=False)
    with_lookahead = oracle.retrieval(1, o2, everything, 0.0, in_flight, lookahead=True)
    assert without is None
    assert with_lookahead is not None and with_lookahead.waited_for == (o1,)
    assert with_lookahead.departure < first.lift
