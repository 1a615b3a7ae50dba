"""Tests of mrcr_ompl.timing.synchronized: synchronized timing of composite paths,
most through mrcr_ompl.coupled.trajectory_check, which hands it a query's limits,
radii and collision check.

Everything is recomputed from the samples with numpy, sharing no code with the
module: chord speeds and second differences of chord velocities the way the plan
validator computes them, where each sample lies on the geometric path (a
segment and a fraction of it common to all robots; "stop" timing), how far each
robot is from its own polyline and how far along it ("blend" timing), and the
gaps between robots on the chords between samples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrcr_ompl.coupled.query import MultiRobotQuery
from mrcr_ompl.coupled.trajectory_check import check_synchronized, time_query_path
from mrcr_ompl.scene import Scene
from mrcr_ompl.timing import (
    MotionLimits,
    RobotLimits,
    SynchronizedTrajectory,
    check_timing,
    straight_runs,
    time_parameterize,
    time_synchronized,
)
from mrcr_ompl.timing.toppra_path import ToppraFailure
from tests.helpers import make_scene

# The validator's slack over the limits: limit * factor + absolute.
SPEED_SLACK = (1.01, 1e-3)
ACCEL_SLACK = (1.05, 1e-2)
ON_PATH_TOLERANCE = 1e-8  # metres


def _scene_with_limits(robots: int, limits: list[tuple[float, float]], exit_width: float = 1.05) -> Scene:
    """The test room with robots of different (max_speed, max_accel)."""
    document = make_scene([], robots=robots, exit_width=exit_width).model_dump(mode="json", exclude_none=True)
    for robot, (speed, accel) in zip(document["robots"], limits):
        robot["max_speed"], robot["max_accel"] = speed, accel
    return Scene.from_dict(document)


def _query(scene: Scene, path: np.ndarray) -> MultiRobotQuery:
    path = np.asarray(path, float)
    return MultiRobotQuery(scene, tuple(range(path.shape[1])), path[0], path[-1], present=0)


def _limits(query: MultiRobotQuery) -> tuple[np.ndarray, np.ndarray]:
    robots = [query.scene.robots[i] for i in query.robot_indices]
    return np.array([r.max_speed for r in robots]), np.array([r.max_accel for r in robots])


# -------------------------------------------------------------------- paths


def _two_robots_corners_and_wait() -> np.ndarray:
    """r2 waits while r1 turns two corners, then both move; a collinear split."""
    return np.array([
        [[1.0, 1.0], [4.0, 1.0]],
        [[2.0, 1.0], [4.0, 1.0]],   # r2 waits
        [[2.0, 2.5], [4.0, 1.0]],   # r1 turns, r2 still waits
        [[2.0, 3.0], [4.0, 2.0]],   # both move (r1 collinear with the last leg, but r2 starts: a stop)
        [[3.0, 3.5], [4.0, 3.0]],
        [[4.0, 4.0], [4.0, 2.5]],   # r1 straight on, r2 turns back: a stop
    ])


def _three_robots() -> np.ndarray:
    return np.array([
        [[0.8, 0.8], [2.5, 0.8], [4.2, 0.8]],
        [[0.8, 2.0], [2.5, 1.4], [4.2, 1.6]],
        [[1.4, 3.0], [2.5, 2.0], [3.6, 2.4]],   # all three turn, at different speeds
        [[2.0, 4.0], [2.5, 2.6], [3.0, 3.2]],   # the same 2k-D direction as the last leg: no stop
        [[2.0, 4.2], [3.5, 2.6], [3.0, 4.2]],
    ])


def _zero_length_and_duplicates() -> np.ndarray:
    return np.array([
        [[1.0, 1.0], [4.0, 4.0]],
        [[1.0, 1.0], [4.0, 4.0]],            # duplicate vertex
        [[2.0, 1.0], [3.0, 4.0]],
        [[2.0, 1.0], [3.0, 4.0 + 1e-12]],    # zero-length segment (below a nanometre)
        [[2.0, 1.0], [3.0, 4.0]],
        [[2.0, 2.0], [3.0, 4.0]],
        [[2.0, 2.0], [3.0, 4.0]],            # duplicate last vertex
    ])


def _exit_tandem() -> np.ndarray:
    """Two robots leave the depot through the 1.05 m exit in tandem, their
    centres 0.71 m apart (1 cm above the sum of radii) for the whole passage."""
    return np.array([
        [[2.075, -1.4], [2.925, -1.4]],
        [[2.5, -0.5], [2.925, -1.4]],        # r2 waits
        [[2.5, 0.5], [2.5, -0.21]],          # r2 closes up to 0.71 m behind
        [[2.5, 1.5], [2.5, 0.79]],           # tandem through the exit, split collinearly
        [[2.5, 2.5], [2.5, 1.79]],
        [[3.5, 3.5], [2.5, 2.5]],
    ])


CASES = {
    "two_robots_corners_wait": (_two_robots_corners_and_wait, [(0.8, 1.0), (0.5, 0.6)]),
    "three_robots": (_three_robots, [(0.8, 1.0), (0.6, 1.5), (1.0, 0.5)]),
    "zero_length_and_duplicates": (_zero_length_and_duplicates, [(0.8, 1.0), (0.8, 1.0)]),
    "exit_tandem": (_exit_tandem, [(0.8, 1.0), (0.8, 1.0)]),
}


def _case(name: str) -> tuple[MultiRobotQuery, np.ndarray]:
    make_path, limits = CASES[name]
    path = make_path()
    return _query(_scene_with_limits(path.shape[1], limits), path), path


# ------------------------------------------------------- independent checks


def _locate_on_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Progress ``j + fraction`` of composite states (n, k, 2) on the path (m, k, 2),
    the smallest non-decreasing one; NaN where a state is on no segment."""
    starts, offsets = path[:-1].reshape(len(path) - 1, -1), np.diff(path, axis=0).reshape(len(path) - 1, -1)
    flat = points.reshape(len(points), -1)
    length_sq = (offsets ** 2).sum(axis=1)
    fraction = np.einsum("nsd,sd->ns", flat[:, None] - starts[None], offsets) / np.where(length_sq > 0, length_sq, 1)
    fraction = np.clip(fraction, 0.0, 1.0)
    residual = flat[:, None] - (starts[None] + fraction[..., None] * offsets[None])
    error = np.linalg.norm(residual.reshape(len(points), len(starts), -1, 2), axis=3).max(axis=2)
    progress = np.arange(len(starts))[None] + fraction
    found = np.full(len(points), np.nan)
    previous = 0.0
    for index in range(len(points)):
        candidates = progress[index][(error[index] <= ON_PATH_TOLERANCE) & (progress[index] >= previous - 1e-9)]
        if candidates.size:
            found[index] = previous = float(candidates.min())
    return found


def _finite_differences(trajectory: SynchronizedTrajectory) -> tuple[np.ndarray, np.ndarray]:
    dt = np.diff(trajectory.t)
    velocity = np.diff(trajectory.xy, axis=0) / dt[:, None, None]
    speed = np.linalg.norm(velocity, axis=2)
    accel = np.linalg.norm(np.diff(velocity, axis=0), axis=2) / (0.5 * (dt[:-1] + dt[1:]))[:, None]
    return speed, accel


def _rest_to_rest_time(length: float, speed: float, accel: float) -> float:
    """Time-optimal rest-to-rest time (s) over ``length`` m, no jerk limit."""
    if length <= speed ** 2 / accel:
        return 2.0 * math.sqrt(length / accel)
    return length / speed + speed / accel


def _single_robot_lower_bound(points: np.ndarray, speed: float, accel: float) -> float:
    """Robot alone on its own polyline, stopping only where it turns."""
    kept = [points[0]]
    for point in points[1:]:
        if np.linalg.norm(point - kept[-1]) > 1e-9:
            kept.append(point)
    legs: list[float] = []
    direction = None
    for a, b in zip(kept[:-1], kept[1:]):
        step = b - a
        unit = step / np.linalg.norm(step)
        if direction is not None and float(unit @ direction) > 1 - 1e-12:
            legs[-1] += float(np.linalg.norm(step))
        else:
            legs.append(float(np.linalg.norm(step)))
        direction = unit
    return sum(_rest_to_rest_time(leg, speed, accel) for leg in legs)


def _lower_bound(query: MultiRobotQuery, path: np.ndarray) -> float:
    speeds, accels = _limits(query)
    return max(_single_robot_lower_bound(path[:, i], speeds[i], accels[i]) for i in range(path.shape[1]))


def _stop_at_every_vertex(query: MultiRobotQuery, path: np.ndarray) -> float:
    """Duration (s) of the naive timing: every segment rest to rest on its own."""
    return sum(time_query_path(query, path[j:j + 2], method="stop").duration for j in range(len(path) - 1))


# -------------------------------------------------------------------- tests


@pytest.mark.parametrize("method", ["blend", "stop"])
@pytest.mark.parametrize("name", list(CASES))
def test_trajectory_starts_and_ends_at_the_path_ends(name: str, method: str) -> None:
    query, path = _case(name)
    trajectory = time_query_path(query, path, method=method)
    np.testing.assert_array_equal(trajectory.xy[0], path[0])
    np.testing.assert_array_equal(trajectory.xy[-1], path[-1])
    assert trajectory.t[0] == 0.0


@pytest.mark.parametrize("method", ["blend", "stop"])
@pytest.mark.parametrize("name", list(CASES))
def test_samples_are_at_most_the_interval_apart_and_increase(name: str, method: str) -> None:
    query, path = _case(name)
    for interval in (0.05, 0.02):
        t = time_query_path(query, path, sample_interval=interval, method=method).t
        assert (np.diff(t) > 0).all()
        assert np.diff(t).max() <= interval


@pytest.mark.parametrize("name", list(CASES))
def test_stop_timing_keeps_every_sample_and_chord_on_the_path_at_a_common_parameter(name: str) -> None:
    query, path = _case(name)
    trajectory = time_query_path(query, path, method="stop")
    progress = _locate_on_path(trajectory.xy, path)
    assert not np.isnan(progress).any(), f"samples off the path at t={trajectory.t[np.isnan(progress)]}"
    assert progress[0] == 0.0
    # The last sample is where the path stops moving (duplicates may follow).
    assert np.abs(path[math.ceil(progress[-1] - 1e-9):] - path[-1]).max() <= ON_PATH_TOLERANCE
    # The straight line between samples stays on the path too (its midpoint does,
    # between the two; the path is straight on either side).
    midpoints = 0.5 * (trajectory.xy[:-1] + trajectory.xy[1:])
    for index, midpoint in enumerate(midpoints):
        located = _locate_on_path(np.concatenate([trajectory.xy[index:index + 1], midpoint[None]]), path)
        assert not np.isnan(located).any(), f"chord after t={trajectory.t[index]:.3f} s leaves the path"


@pytest.mark.parametrize("name", list(CASES))
def test_stop_timing_keeps_finite_difference_speed_and_accel_within_each_robots_limits(name: str) -> None:
    query, path = _case(name)
    speeds, accels = _limits(query)
    for interval in (0.05, 0.013):
        speed, accel = _finite_differences(time_query_path(query, path, sample_interval=interval, method="stop"))
        assert (speed <= speeds * SPEED_SLACK[0] + SPEED_SLACK[1]).all()
        assert (accel <= accels * ACCEL_SLACK[0] + ACCEL_SLACK[1]).all()
        # Exact, in fact: no slack is used (rounding aside).
        assert (speed <= speeds * (1 + 1e-6)).all()
        assert (accel <= accels * (1 + 1e-6)).all()
        # The binding robot reaches its limits somewhere.
        assert (speed / speeds).max() > 0.9


@pytest.mark.parametrize("name", list(CASES))
def test_duration_lies_between_the_single_robot_bound_and_three_times_it(name: str) -> None:
    query, path = _case(name)
    duration = time_query_path(query, path, method="stop").duration
    bound = _lower_bound(query, path)
    assert bound <= duration <= 3.0 * bound


@pytest.mark.parametrize("name", list(CASES))
def test_merging_collinear_segments_is_never_slower_than_stopping_at_every_vertex(name: str) -> None:
    query, path = _case(name)
    assert time_query_path(query, path, method="stop").duration <= _stop_at_every_vertex(query, path) + 1e-9


def test_robots_stop_only_where_the_composite_direction_changes() -> None:
    assert straight_runs(_three_robots()) == [(0, 1), (1, 3), (3, 4)]
    assert straight_runs(_two_robots_corners_and_wait()) == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]
    # Exit tandem: the collinear split at vertex 3 does not stop the robots.
    assert straight_runs(_exit_tandem()) == [(0, 1), (1, 2), (2, 4), (4, 5)]
    # Duplicates and a sub-nanometre segment are skipped; the last row ends the path.
    assert straight_runs(_zero_length_and_duplicates()) == [(0, 2), (2, 6)]
    assert straight_runs(np.zeros((3, 2, 2))) == []


def test_close_tandem_through_the_exit_stays_collision_free() -> None:
    query, path = _case("exit_tandem")
    assert query.checker().path_valid(path)
    trajectory = time_query_path(query, path, method="stop")
    assert check_synchronized(query, trajectory) == []
    # The pass is tight: 6 mm more clearance and the checker names the pair.
    problems = check_synchronized(query, trajectory, clearance=0.006)
    assert problems and all("r1 and r2" in line for line in problems)


def test_independent_timing_of_the_same_paths_collides_and_is_reported() -> None:
    query, path = _case("exit_tandem")
    alone = [time_parameterize(path[:, i], MotionLimits(0.8, 1.0, 5.0), corner_tolerance=0.0) for i in range(2)]
    end = max(timed.duration for timed in alone)
    t = np.linspace(0.0, end, math.ceil(end / 0.05) + 1)
    xy = np.stack([timed.sample(t) for timed in alone], axis=1)
    problems = check_synchronized(query, SynchronizedTrajectory(t, xy))
    assert any("r1 and r2" in line for line in problems)


def test_check_synchronized_names_the_robot_that_exceeds_its_limits() -> None:
    query, path = _case("two_robots_corners_wait")
    trajectory = time_query_path(query, path, method="stop")
    hurried = SynchronizedTrajectory(trajectory.t * 0.7, trajectory.xy)
    problems = check_synchronized(query, hurried)
    assert any(line.startswith("r1 moves at") for line in problems)
    assert any(line.startswith("r2 accelerates at") for line in problems)
    assert check_synchronized(query, trajectory) == []


def test_a_path_that_never_moves_is_a_single_sample() -> None:
    query, _ = _case("two_robots_corners_wait")
    still = np.array([[[1.0, 1.0], [4.0, 1.0]]] * 3)
    for method in ("blend", "stop"):
        trajectory = time_query_path(query, still, method=method)
        assert trajectory.t.tolist() == [0.0] and trajectory.duration == 0.0
        np.testing.assert_array_equal(trajectory.xy[0], still[0])


@pytest.mark.parametrize("bad", [np.zeros((3, 3, 2)), np.zeros((0, 2, 2)), np.full((2, 2, 2), np.nan)])
def test_malformed_paths_are_refused(bad: np.ndarray) -> None:
    query, _ = _case("two_robots_corners_wait")
    with pytest.raises(ValueError, match="path"):
        time_query_path(query, bad)


@pytest.mark.parametrize("seed", range(4))
def test_random_subdivided_paths_keep_the_limits_and_beat_the_naive_timing(seed: int) -> None:
    """A planner-like path: straight 2k-D legs subdivided by interpolation, and waits."""
    rng = np.random.default_rng(seed)
    scene = _scene_with_limits(3, [(0.8, 1.0), (0.6, 0.8), (1.0, 1.2)])
    corners = rng.uniform(0.5, 4.5, (6, 3, 2))
    corners[2, 1] = corners[1, 1]  # r2 waits on a leg
    rows = [corners[0]]
    for a, b in zip(corners[:-1], corners[1:]):
        pieces = int(rng.integers(1, 5))
        rows.extend(a + (b - a) * f for f in np.linspace(0, 1, pieces + 1)[1:])
    path = np.array(rows)
    query = _query(scene, path)
    trajectory = time_query_path(query, path, method="stop")
    speeds, accels = _limits(query)
    speed, accel = _finite_differences(trajectory)
    assert (speed <= speeds * (1 + 1e-6)).all() and (accel <= accels * (1 + 1e-6)).all()
    assert not np.isnan(_locate_on_path(trajectory.xy, path)).any()
    assert _lower_bound(query, path) <= trajectory.duration
    assert trajectory.duration < _stop_at_every_vertex(query, path)


# ------------------------------------------------------------ blended timing

TOLERANCE = 0.008  # metres: the default blend tolerance


def _reversal() -> np.ndarray:
    """Both robots go out and come straight back (a 180-degree turn in 2k-D),
    then turn a corner."""
    return np.array([
        [[1.0, 1.0], [4.0, 1.0]],
        [[1.0, 2.5], [4.0, 2.0]],
        [[1.0, 1.5], [4.0, 1.5]],   # straight back along the same lines
        [[2.0, 1.5], [3.5, 2.5]],
    ])


def _drrt_style(seed: int, robots: int = 3) -> np.ndarray:
    """Each robot walks its own random polyline in its own lane (lanes 0.8 m
    apart, more than the 0.74 m two robots need with 2 cm of clearance); at every
    composite step a random subset of the robots advances one vertex and the
    others wait, so that nearly every composite vertex is a 2k-D corner."""
    rng = np.random.default_rng(seed)
    own = []
    for robot in range(robots):
        y_low = 0.4 + 1.3 * robot
        own.append(np.column_stack([np.linspace(0.5, 4.5, 7) + rng.uniform(-0.2, 0.2, 7),
                                    rng.uniform(y_low, y_low + 0.5, 7)]))
    index = np.zeros(robots, int)
    rows = [np.array([own[r][0] for r in range(robots)])]
    while (index < 6).any():
        movable = np.flatnonzero(index < 6)
        chosen = movable[rng.random(len(movable)) < 0.6]
        if chosen.size == 0:
            chosen = movable[:1]
        index[chosen] += 1
        rows.append(np.array([own[r][index[r]] for r in range(robots)]))
    return np.array(rows)


BLEND_CASES = {
    **CASES,
    "reversal": (_reversal, [(0.8, 1.0), (0.8, 1.0)]),
    "drrt_style_0": (lambda: _drrt_style(0), [(0.8, 1.0), (0.6, 0.8), (1.0, 1.2)]),
    "drrt_style_1": (lambda: _drrt_style(1), [(0.8, 1.0)] * 3),
}


def _blend_case(name: str) -> tuple[MultiRobotQuery, np.ndarray]:
    make_path, limits = BLEND_CASES[name]
    path = make_path()
    return _query(_scene_with_limits(path.shape[1], limits), path), path


def _distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) from points (n, 2) to a polyline (m, 2), m >= 1."""
    if len(polyline) == 1:
        return np.linalg.norm(points - polyline[0], axis=1)
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    length_sq = np.maximum((ab ** 2).sum(axis=1), 1e-300)
    fraction = np.clip(np.einsum("nsd,sd->ns", points[:, None] - a[None], ab) / length_sq, 0.0, 1.0)
    return np.linalg.norm(points[:, None] - (a[None] + fraction[..., None] * ab[None]), axis=2).min(axis=1)


def _progress_along_polyline(points: np.ndarray, polyline: np.ndarray, tolerance: float) -> np.ndarray:
    """Arc length (m) along the polyline of each point: the smallest one, not
    behind the previous point's, whose polyline point is within ``tolerance``;
    NaN where there is none."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    lengths = np.linalg.norm(ab, axis=1)
    before = np.concatenate([[0.0], np.cumsum(lengths)])[:-1]
    found = np.full(len(points), np.nan)
    previous = 0.0
    for index, point in enumerate(points):
        # On each segment, the arc lengths within tolerance form an interval.
        offset = point - a
        along = (offset * ab).sum(axis=1) / np.maximum(lengths, 1e-300)
        across_sq = np.maximum((offset ** 2).sum(axis=1) - along ** 2, 0.0)
        half = np.sqrt(np.maximum(tolerance ** 2 - across_sq, 0.0))
        low = before + np.clip(along - half, 0.0, lengths)
        high = before + np.clip(along + half, 0.0, lengths)
        near = ((across_sq <= tolerance ** 2) & (along - half <= lengths) & (along + half >= 0.0)
                & (high >= previous - 1e-12) & (lengths > 0))
        if near.any():
            found[index] = previous = float(max(previous, low[near].min()))
    return found


def _pair_gaps_on_chords(xy: np.ndarray) -> np.ndarray:
    """Smallest centre distance (m) of every robot pair on every chord (N-1, pairs)."""
    first, second = np.triu_indices(xy.shape[1], 1)
    start = xy[:-1, first] - xy[:-1, second]
    end = xy[1:, first] - xy[1:, second]
    step = end - start
    fraction = np.clip(-(start * step).sum(axis=2) / np.maximum((step ** 2).sum(axis=2), 1e-300), 0.0, 1.0)
    return np.linalg.norm(start + fraction[..., None] * step, axis=2)


@pytest.mark.parametrize("name", list(BLEND_CASES))
def test_blended_timing_keeps_limits_tolerance_order_and_gaps(name: str) -> None:
    query, path = _blend_case(name)
    trajectory = time_query_path(query, path)
    speeds, accels = _limits(query)
    assert trajectory.t[0] == 0.0 and (np.diff(trajectory.t) > 0).all() and np.diff(trajectory.t).max() <= 0.05
    np.testing.assert_array_equal(trajectory.xy[0], path[0])
    np.testing.assert_array_equal(trajectory.xy[-1], path[-1])
    speed, accel = _finite_differences(trajectory)
    assert (speed <= speeds * SPEED_SLACK[0] + SPEED_SLACK[1]).all()
    assert (accel <= accels * ACCEL_SLACK[0] + ACCEL_SLACK[1]).all()
    midpoints = 0.5 * (trajectory.xy[:-1] + trajectory.xy[1:])
    for robot in range(path.shape[1]):
        polyline = path[:, robot]
        for points in (trajectory.xy[:, robot], midpoints[:, robot]):
            assert _distance_to_polyline(points, polyline).max() <= TOLERANCE
        progress = _progress_along_polyline(trajectory.xy[:, robot], polyline, TOLERANCE)
        assert not np.isnan(progress).any(), f"robot {robot} goes back along its path"
        # (the smallest arc length within tolerance of the last sample, the path's end)
        assert progress[-1] >= np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum() - TOLERANCE - 1e-9
    # Robot pairs never come closer than their radii on the chords between samples.
    radii = query.radii
    first, second = np.triu_indices(path.shape[1], 1)
    assert (_pair_gaps_on_chords(trajectory.xy) >= radii[first] + radii[second]).all()
    assert check_synchronized(query, trajectory) == []


@pytest.mark.parametrize("name", ["two_robots_corners_wait", "three_robots", "zero_length_and_duplicates",
                                  "reversal", "drrt_style_0", "drrt_style_1"])
def test_blending_the_corners_is_faster_than_stopping_at_them(name: str) -> None:
    query, path = _blend_case(name)
    blended = time_query_path(query, path)
    stopped = time_query_path(query, path, method="stop")
    assert blended.method == "blend" and stopped.method == "stop"
    assert blended.duration < stopped.duration
    if name.startswith("drrt_style"):
        # Nearly every vertex a corner: measured 0.67 and 0.57 of the stop-at-corners duration.
        assert blended.duration < 0.85 * stopped.duration


def test_robots_stop_exactly_at_a_reversal_of_the_composite_direction() -> None:
    query, path = _blend_case("reversal")
    trajectory = time_query_path(query, path)
    assert trajectory.method == "blend"
    at_turn = np.flatnonzero(np.abs(trajectory.xy - path[1]).max(axis=(1, 2)) == 0.0)
    assert at_turn.size == 1
    speed, _ = _finite_differences(trajectory)
    # From and to rest at the turn: the chords beside it are slower than a_max dt / 2.
    assert speed[at_turn[0] - 1].max() <= 0.5 * 1.0 * 0.05 + 1e-9
    assert speed[at_turn[0]].max() <= 0.5 * 1.0 * 0.05 + 1e-9


def test_a_waiting_robot_stays_on_its_own_line_while_the_other_turns() -> None:
    query, path = _blend_case("two_robots_corners_wait")
    trajectory = time_query_path(query, path)
    assert trajectory.method == "blend"
    # r2 waits at (4, 1) over the first two segments, then moves straight up and back down.
    waiting = trajectory.xy[:, 1]
    assert np.abs(waiting[:, 0] - 4.0).max() <= 1e-12


def test_blends_keep_the_planners_check_on_a_path_planned_with_clearance() -> None:
    """solve() checks a timing at half the 2 cm planning clearance."""
    query, path = _blend_case("drrt_style_0")
    assert query.checker(0.02).path_valid(path)
    for check_clearance in (0.0, 0.01):
        trajectory = time_query_path(query, path, check_clearance=check_clearance)
        assert trajectory.method == "blend"
        assert check_synchronized(query, trajectory, clearance=0.01) == []


def test_zero_tolerance_stops_at_every_corner() -> None:
    query, path = _blend_case("drrt_style_0")
    blended = time_query_path(query, path, tolerance=0.0)
    stopped = time_query_path(query, path, method="stop")
    assert blended.method == "stop"
    np.testing.assert_array_equal(blended.t, stopped.t)
    np.testing.assert_array_equal(blended.xy, stopped.xy)


def test_a_toppra_failure_falls_back_to_stopping_at_every_corner(monkeypatch: pytest.MonkeyPatch,
                                                                caplog: pytest.LogCaptureFixture) -> None:
    from mrcr_ompl.timing import synchronized

    class FailingMotion:
        def __init__(self, *args: object) -> None:
            raise ToppraFailure("no parameterization")

    monkeypatch.setattr(synchronized, "_BlendMotion", FailingMotion)
    query, path = _blend_case("three_robots")
    with caplog.at_level("WARNING", logger="mrcr_ompl.timing.synchronized"):
        trajectory = time_query_path(query, path)
    assert trajectory.method == "stop"
    np.testing.assert_array_equal(trajectory.xy, time_query_path(query, path, method="stop").xy)
    assert "TOPP-RA failed" in caplog.text


def test_a_blend_that_fails_its_check_falls_back_to_stopping_at_every_corner(
        caplog: pytest.LogCaptureFixture) -> None:
    """r1 turns 10 degrees on two lines that pass 1 mm from r2, standing still:
    the corner is 1 mm + 2.7 mm out, so rounding it by 7.4 mm (the budget)
    overlaps r2; the check says so and the robots stop at the corner instead."""
    other = np.array([2.5, 2.5])
    gap = 0.7 + 0.001
    half_turn = math.radians(5.0)
    corner = other + [0.0, gap / math.cos(half_turn)]
    incoming, outgoing = np.array([math.cos(half_turn), math.sin(half_turn)]), np.array([math.cos(half_turn),
                                                                                        -math.sin(half_turn)])
    path = np.array([[corner - incoming, other], [corner, other], [corner + outgoing, other]])
    query = _query(_scene_with_limits(2, [(0.8, 1.0), (0.8, 1.0)]), path)
    assert query.checker().path_valid(path)
    with caplog.at_level("INFO", logger="mrcr_ompl.timing.synchronized"):
        blended = time_query_path(query, path, method="blend")
    assert blended.method == "stop"
    assert "r1 and r2 come" in caplog.text  # the check's finding, logged
    assert check_synchronized(query, blended) == []


@pytest.mark.parametrize("keyword, value", [("method", "smooth"), ("tolerance", -0.001),
                                            ("tolerance", math.nan), ("path_clearance", math.inf),
                                            ("check_clearance", -0.01)])
def test_bad_timing_options_are_refused(keyword: str, value: object) -> None:
    query, path = _case("two_robots_corners_wait")
    with pytest.raises(ValueError, match=keyword):
        time_query_path(query, path, **{keyword: value})


# ------------------------------------------- the timing on its own, plain data


def test_robot_limits_from_robots_keeps_each_robots_limits_in_order() -> None:
    scene = _scene_with_limits(3, [(0.8, 1.0), (0.6, 1.5), (1.0, 0.5)])
    limits = RobotLimits.from_robots(scene.robots)
    np.testing.assert_array_equal(limits.max_speed, [0.8, 0.6, 1.0])
    np.testing.assert_array_equal(limits.max_accel, [1.0, 1.5, 0.5])
    np.testing.assert_array_equal(limits.max_jerk, [5.0, 5.0, 5.0])
    reordered = RobotLimits.from_robots([scene.robots[2], scene.robots[0]])
    np.testing.assert_array_equal(reordered.max_speed, [1.0, 0.8])
    query, _ = _case("three_robots")
    np.testing.assert_array_equal(query.robot_limits.max_accel, [1.0, 1.5, 0.5])


@pytest.mark.parametrize("speed, accel, jerk, field", [
    ([0.8, 0.0], [1.0, 1.0], [5.0, 5.0], "max_speed"),
    ([0.8, 0.8], [1.0, math.inf], [5.0, 5.0], "max_accel"),
    ([0.8, 0.8], [1.0, 1.0], [5.0], "max_jerk"),
    ([], [], [], "max_speed"),
])
def test_robot_limits_refuse_non_positive_infinite_or_mismatched_limits(speed: list[float], accel: list[float],
                                                                        jerk: list[float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        RobotLimits(np.array(speed), np.array(accel), np.array(jerk))


def _plain_data(query: MultiRobotQuery) -> tuple[RobotLimits, np.ndarray]:
    return RobotLimits.from_robots([query.scene.robots[i] for i in query.robot_indices]), query.radii


@pytest.mark.parametrize("method", ["blend", "stop"])
def test_timing_from_plain_data_equals_timing_the_query(method: str) -> None:
    query, path = _blend_case("drrt_style_0")
    limits, radii = _plain_data(query)
    handed_in = time_synchronized(path, limits, radii, method=method,
                                  check=lambda trajectory: check_synchronized(query, trajectory))
    through_query = time_query_path(query, path, method=method)
    assert handed_in.method == through_query.method == method
    np.testing.assert_array_equal(handed_in.t, through_query.t)
    np.testing.assert_array_equal(handed_in.xy, through_query.xy)


def test_the_handed_in_check_sees_the_blend_and_its_problems_make_the_robots_stop() -> None:
    query, path = _blend_case("two_robots_corners_wait")
    limits, radii = _plain_data(query)
    seen: list[SynchronizedTrajectory] = []

    def refuse(trajectory: SynchronizedTrajectory) -> list[str]:
        seen.append(trajectory)
        return ["refused by the test"]

    refused = time_synchronized(path, limits, radii, check=refuse)
    assert len(seen) == 1 and seen[0].method == "blend"
    assert refused.method == "stop"
    stopped = time_synchronized(path, limits, radii, method="stop")
    np.testing.assert_array_equal(refused.xy, stopped.xy)
    accepted = time_synchronized(path, limits, radii, check=lambda trajectory: [])
    np.testing.assert_array_equal(accepted.xy, seen[0].xy)
    # The stop timing stays on the checked path: it is never handed to the check.
    time_synchronized(path, limits, radii, method="stop", check=refuse)
    assert len(seen) == 1


def test_without_a_check_a_blend_that_crosses_a_robot_is_kept_but_the_world_check_refuses_it() -> None:
    """The blend of the test above that fails its check overlaps r2; the timing
    alone knows limits, not collisions."""
    other = np.array([2.5, 2.5])
    half_turn = math.radians(5.0)
    corner = other + [0.0, (0.7 + 0.001) / math.cos(half_turn)]
    incoming = np.array([math.cos(half_turn), math.sin(half_turn)])
    outgoing = np.array([math.cos(half_turn), -math.sin(half_turn)])
    path = np.array([[corner - incoming, other], [corner, other], [corner + outgoing, other]])
    query = _query(_scene_with_limits(2, [(0.8, 1.0), (0.8, 1.0)]), path)
    limits, radii = _plain_data(query)
    blended = time_synchronized(path, limits, radii)
    assert blended.method == "blend"
    assert check_timing(blended, limits) == []
    assert any("r1 and r2 come" in line for line in check_synchronized(query, blended))


def test_check_timing_names_robots_by_index_unless_given_names() -> None:
    query, path = _case("two_robots_corners_wait")
    limits, radii = _plain_data(query)
    trajectory = time_synchronized(path, limits, radii, method="stop")
    hurried = SynchronizedTrajectory(trajectory.t * 0.7, trajectory.xy)
    assert any(line.startswith("robot 0 moves at") for line in check_timing(hurried, limits))
    assert any(line.startswith("r1 moves at") for line in check_timing(hurried, limits, names=["r1", "r2"]))
    assert check_timing(trajectory, limits) == []
    assert check_timing(SynchronizedTrajectory(trajectory.t, trajectory.xy[:, :1]), limits)[0].startswith(
        "trajectory: t must be")


def test_radii_of_the_wrong_shape_are_refused() -> None:
    query, path = _case("two_robots_corners_wait")
    limits, _ = _plain_data(query)
    with pytest.raises(ValueError, match="radii"):
        time_synchronized(path, limits, np.array([0.35]))
