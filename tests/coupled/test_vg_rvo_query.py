"""vg-rvo answers motion queries: it solves the committed exit swaps and a cross,
its trajectories survive an independent dense check and the robots' limits,
they run from the starts to the goals, repeat for a seed, and go through
``solve`` and ``mrcr compare`` like every other coupled planner."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
import shapely
from click.testing import CliRunner

from mrcr_ompl.cli import main
from mrcr_ompl.coupled.planners import planner_entry, solve
from mrcr_ompl.coupled.query import MultiRobotQuery, QueryStatus
from mrcr_ompl.coupled.vg_rvo_query import query_obstacle_mask, solve_vg_rvo, transit_legs
from mrcr_ompl.motion.roadmap import START_CLEARANCE, RoadmapSettings
from mrcr_ompl.motion.vg_rvo import ARRIVAL_TOLERANCE
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.timing import SynchronizedTrajectory
from tests.helpers import ROOT

QUERIES = ROOT / "scenes" / "queries"
SOLVED = ["exit-swap/exit-swap-k2-s0.json", "exit-swap/exit-swap-k3-s0.json", "cross/cross-k3-s0.json",
          "enter-leave/enter-leave-k4-s0.json"]   # the last with parked robots
CLEARANCE = 0.02


def load(name: str) -> MultiRobotQuery:
    return MultiRobotQuery.load(QUERIES / name)


@pytest.fixture(scope="module")
def answers() -> dict:
    return {name: solve_vg_rvo(load(name), CLEARANCE) for name in SOLVED}


def dense_states(xy: np.ndarray, per_interval: int = 20) -> np.ndarray:
    """The straight motion between samples (N, k, 2), ``per_interval`` points each."""
    fractions = np.arange(per_interval)[:, None, None, None] / per_interval
    between = xy[None, :-1] + fractions * (xy[None, 1:] - xy[None, :-1])      # (f, N-1, k, 2)
    return np.concatenate([between.transpose(1, 0, 2, 3).reshape(-1, *xy.shape[1:]), xy[-1:]])


def smallest_gaps(query: MultiRobotQuery, xy: np.ndarray) -> dict[str, float]:
    """Smallest clearance (m, negative: overlap) of the densely sampled discs from
    the walls and the region (room, exit gap, depot), the object footprints
    (shapely), the parked robots and each other (numpy). Shares no code with the
    planners' checkers."""
    scene = query.scene
    assert scene.exit.side == "south", "the region below assumes the depot south of the room"
    states = dense_states(xy)
    width, height = scene.workspace.width, scene.workspace.height
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    region = shapely.union(shapely.box(0, 0, width, height), shapely.box(xmin, ymin, xmax, ymax))
    (gap_low, _), (gap_high, _) = scene.exit_segment()
    walls = shapely.union_all([region.boundary, shapely.MultiLineString([[(xmin, 0), (gap_low, 0)],
                                                                         [(gap_high, 0), (xmax, 0)]])])
    footprints = [shapely.Polygon(o.corners()) for i, o in enumerate(scene.objects) if query.present >> i & 1]
    radii = query.radii
    gaps = {"walls": math.inf, "objects": math.inf, "parked": math.inf, "robots": math.inf}
    for robot in range(query.robots):
        points = shapely.points(states[:, robot])
        assert shapely.contains(region, points).all(), f"robot {robot} leaves the room, exit and depot"
        gaps["walls"] = min(gaps["walls"], float(shapely.distance(walls, points).min()) - radii[robot])
        if footprints:
            distance = shapely.distance(shapely.union_all(footprints), points)
            gaps["objects"] = min(gaps["objects"], float(distance.min()) - radii[robot])
        for x, y, radius in query.static_discs:
            distance = np.hypot(states[:, robot, 0] - x, states[:, robot, 1] - y)
            gaps["parked"] = min(gaps["parked"], float(distance.min()) - radii[robot] - radius)
        for other in range(robot + 1, query.robots):
            distance = np.linalg.norm(states[:, robot] - states[:, other], axis=1)
            gaps["robots"] = min(gaps["robots"], float(distance.min()) - radii[robot] - radii[other])
    return gaps


@pytest.mark.parametrize("name", SOLVED)
def test_query_is_solved_with_a_densely_collision_free_trajectory(answers, name):
    query, result = load(name), answers[name]
    assert result.status is QueryStatus.SOLVED, result.message
    xy = result.trajectory.xy
    assert xy.shape == (len(result.trajectory.t), query.robots, 2)
    gaps = smallest_gaps(query, xy)
    assert min(gaps.values()) >= -1e-9, gaps


@pytest.mark.parametrize("name", SOLVED)
def test_trajectory_keeps_every_robots_speed_and_acceleration_limits(answers, name):
    query, trajectory = load(name), answers[name].trajectory
    dt = np.diff(trajectory.t)
    assert dt.max() <= 0.05 + 1e-9 and dt.min() > 0.0 and trajectory.t[0] == 0.0
    velocity = np.diff(trajectory.xy, axis=0) / dt[:, None, None]
    accel = np.diff(velocity, axis=0) / dt[1:, None, None]
    for position, index in enumerate(query.robot_indices):
        robot = query.scene.robots[index]
        assert np.linalg.norm(velocity[:, position], axis=1).max() <= robot.max_speed * (1 + 1e-9)
        assert np.linalg.norm(accel[:, position], axis=1).max() <= robot.max_accel * (1 + 1e-6)


@pytest.mark.parametrize("name", SOLVED)
def test_trajectory_runs_from_the_starts_to_the_goals_and_ends_at_rest(answers, name):
    query, result = load(name), answers[name]
    xy, t = result.trajectory.xy, result.trajectory.t
    np.testing.assert_array_equal(xy[0], query.starts)
    assert np.linalg.norm(xy[-1] - query.goals, axis=1).max() <= ARRIVAL_TOLERANCE
    last_speed = np.linalg.norm(xy[-1] - xy[-2], axis=1) / (t[-1] - t[-2])
    accels = np.array([query.scene.robots[i].max_accel for i in query.robot_indices])
    assert (last_speed <= accels * 0.05 * (1 + 1e-9)).all()
    np.testing.assert_array_equal(result.path, xy)
    assert result.stats.makespan == pytest.approx(t[-1])
    travelled = np.linalg.norm(np.diff(xy, axis=0), axis=2).sum()
    assert result.stats.path_length == pytest.approx(travelled)


def test_same_seed_gives_the_same_trajectory(answers):
    name = SOLVED[0]
    again = solve_vg_rvo(load(name), CLEARANCE)
    np.testing.assert_array_equal(again.trajectory.t, answers[name].trajectory.t)
    np.testing.assert_array_equal(again.trajectory.xy, answers[name].trajectory.xy)
    assert again.stats.collision_checks == answers[name].stats.collision_checks


def test_solve_checks_vg_rvo_at_clearance_zero_without_retiming(answers):
    query = load(SOLVED[1])
    assert planner_entry("vg-rvo").check_share == 0.0
    assert planner_entry("vg-rvo").goal_tolerance == ARRIVAL_TOLERANCE
    result = solve(query, "vg-rvo")
    assert result.solved and result.planner == "vg-rvo", result.message
    direct = answers[SOLVED[1]]
    np.testing.assert_array_equal(result.trajectory.xy, direct.trajectory.xy)   # not retimed
    assert result.stats.makespan == pytest.approx(direct.stats.makespan)
    assert result.stats.collision_checks > 0 and 0.0 < result.stats.time_to_first <= result.stats.planning_time


def test_solve_refuses_a_timed_answer_that_stops_short_of_a_goal(monkeypatch):
    query = load(SOLVED[0])
    good = solve_vg_rvo(query, CLEARANCE)
    short = good.trajectory.xy[: len(good.trajectory.t) // 2]
    good.trajectory = SynchronizedTrajectory(good.trajectory.t[: len(short)], short)
    good.path = short
    monkeypatch.setattr("mrcr_ompl.coupled.vg_rvo_query.solve_vg_rvo", lambda query, clearance: good)
    result = solve(query, "vg-rvo")
    assert result.status is QueryStatus.FAILED and "from its goal" in result.message


def test_query_wall_clock_limit_ends_the_run_as_timeout():
    query = load("exit-swap/exit-swap-k6-s0.json")
    result = solve_vg_rvo(MultiRobotQuery(query.scene, query.robot_indices, query.starts, query.goals,
                                          query.present, 0.05, query.seed, query.name), CLEARANCE)
    assert result.status is QueryStatus.TIMEOUT and "wall-clock" in result.message
    assert result.stats.planning_time < 1.0


@pytest.mark.parametrize("name", ["exit-swap/exit-swap-k3-s0.json", "enter-leave/enter-leave-k3-s0.json"])
def test_transit_paths_join_start_and_goal_and_keep_the_planning_radius_from_objects(name):
    query = load(name)
    settings = RoadmapSettings()
    legs, message = transit_legs(query, settings)
    assert len(legs) == query.robots, message
    for position, index in enumerate(query.robot_indices):
        waypoints = legs[index]
        np.testing.assert_array_equal(waypoints[0], query.starts[position])
        np.testing.assert_array_equal(waypoints[-1], query.goals[position])
        alone = MultiRobotQuery(query.scene, (index,), query.starts[position:position + 1],
                                query.goals[position:position + 1], query.present)
        gaps = smallest_gaps(alone, waypoints[:, None, :])
        assert gaps["walls"] >= START_CLEARANCE - 1e-6
        assert gaps["objects"] >= settings.clearance_margin - 1e-6
        assert gaps["parked"] >= settings.clearance_margin - 1e-6


def test_transit_path_from_a_parking_spot_matches_the_oracles_trip():
    query = load("exit-swap/exit-swap-k2-s0.json")
    oracle = CostOracle(query.scene)
    roadmap = oracle.roadmap(0)
    compared = 0
    for position, index in enumerate(query.robot_indices):
        if not np.allclose(query.starts[position], query.scene.robots[index].start[:2]):
            continue
        for target in range(len(query.scene.objects)):
            if not query.present >> target & 1:
                continue
            trip = oracle.path(index, target, query.present)
            # The query files round grasp poses to 0.1 mm.
            if trip is None or not np.allclose(trip.waypoints[-1], query.goals[position], atol=1e-4):
                continue
            mask = oracle.obstacle_mask(index, query.present)
            transit = roadmap.transit_path(query.starts[position], trip.waypoints[-1], mask)
            assert transit is not None and transit.length == pytest.approx(trip.length, abs=1e-9)
            np.testing.assert_allclose(transit.waypoints, trip.waypoints, atol=1e-9)
            compared += 1
    assert compared >= 1


def test_obstacle_mask_holds_present_objects_and_parked_robots_only():
    query = load("enter-leave/enter-leave-k3-s0.json")
    n_objects = len(query.scene.objects)
    mask = query_obstacle_mask(query)
    assert mask & ((1 << n_objects) - 1) == query.present
    parked = {index for index in range(len(query.scene.robots)) if mask >> (n_objects + index) & 1}
    assert parked == set(range(len(query.scene.robots))) - set(query.robot_indices)


def test_compare_runs_vg_rvo_beside_drrt_star_on_a_query_file(tmp_path):
    query_file = QUERIES / SOLVED[0]
    db, table = tmp_path / "out.db", tmp_path / "out.csv"
    result = CliRunner().invoke(main, ["compare", "--scenes", str(query_file), "--planners", "vg-rvo,drrt-star",
                                       "--runs", "1", "--time-limit", "5", "--jobs", "2", "--db", str(db),
                                       "--csv", str(table)])
    assert result.exit_code == 0, result.output
    with table.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert sorted(row["planner"] for row in rows) == ["drrt-star", "vg-rvo"]
    assert all(row["status"] in ("solved", "timeout", "failed") for row in rows), rows   # no crash
    vg_rvo = next(row for row in rows if row["planner"] == "vg-rvo")
    assert vg_rvo["status"] == "solved"
    assert float(vg_rvo["makespan"]) > 0.0 and float(vg_rvo["path_length"]) > 0.0
