"""Tests of mrcr_ompl.timing.planar: limits, geometry, ends, reversal, input checks.

The checks recompute everything from the samples the way the plan validator
does: chord speeds, second differences of chord velocities and
distances to the polyline, sharing no code with the module under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrcr_ompl.timing import FilletPath, MotionLimits, TimedPath, planar, time_parameterize
from mrcr_ompl.timing.toppra_path import ToppraFailure

YOUBOT = MotionLimits(max_speed=0.8, max_accel=1.0, max_jerk=5.0)
TOLERANCE = 0.015

# The validator's slack over the limits.
SPEED_SLACK = (1.01, 1e-3)
ACCEL_SLACK = (1.05, 1e-2)


def _polygon(sides: int, radius: float, count: int) -> np.ndarray:
    angles = np.arange(count) * 2 * np.pi / sides
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


PATHS: dict[str, np.ndarray] = {
    "straight": np.array([[0.0, 0.0], [4.0, 0.0]]),
    "l_shape": np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]),
    "zigzag_sharp": np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.3], [1.0, 0.6], [0.0, 0.9]]),
    "hugging_16gon": _polygon(16, 0.5, 13),
    "diagonal": np.array([[0.0, 0.0], [3.0, 3.0]]),
    "one_centimetre": np.array([[1.0, 1.0], [1.01, 1.0]]),
    "one_centimetre_corner": np.array([[0.0, 0.0], [0.005, 0.0], [0.005, 0.005]]),
    "long_straight_10m": np.array([[-5.0, 0.0], [5.0, 0.0]]),
    "long_with_corners_10m": np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [1.0, 3.0]]),
    "visibility_graph_like": np.array([[0.3, -0.7], [1.2, 0.3], [2.0, 1.5], [2.1, 3.0], [3.5, 3.2], [4.0, 4.5]]),
    "u_turn": np.array([[0.0, 0.0], [1.0, 0.0], [0.2, 0.0]]),
}


def _finite_differences(path: TimedPath) -> tuple[np.ndarray, np.ndarray]:
    """Chord speeds and second-difference accelerations, as the validator computes them."""
    gaps = np.diff(path.t)
    velocities = np.diff(path.xy, axis=0) / gaps[:, None]
    accelerations = np.diff(velocities, axis=0) / (0.5 * (gaps[:-1] + gaps[1:]))[:, None]
    return np.linalg.norm(velocities, axis=1), np.linalg.norm(accelerations, axis=1)


def _distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    starts, stops = polyline[:-1], polyline[1:]
    segment = stops - starts
    squared = np.maximum(np.einsum("ij,ij->i", segment, segment), 1e-300)
    offset = points[:, None, :] - starts[None, :, :]
    along = np.clip(np.einsum("kij,ij->ki", offset, segment) / squared, 0.0, 1.0)
    nearest = starts[None] + along[..., None] * segment[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


def _chord_points(path: TimedPath, per_interval: int = 10) -> np.ndarray:
    """Points along the straight lines between samples (the motion the validator checks)."""
    fractions = np.linspace(0.0, 1.0, per_interval, endpoint=False)
    return (path.xy[:-1, None, :] + fractions[None, :, None] * np.diff(path.xy, axis=0)[:, None, :]).reshape(-1, 2)


def _polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _bang_bang_time(length: float, limits: MotionLimits) -> float:
    """Rest-to-rest time along a straight line with speed and acceleration limits only."""
    v, a = limits.max_speed, limits.max_accel
    if length >= v * v / a:
        return length / v + v / a
    return 2.0 * math.sqrt(length / a)


@pytest.fixture(scope="module")
def timed_paths() -> dict[str, TimedPath]:
    return {name: time_parameterize(points, YOUBOT, corner_tolerance=TOLERANCE) for name, points in PATHS.items()}


@pytest.mark.parametrize("name", PATHS)
def test_finite_difference_speed_and_acceleration_pass_the_validator(timed_paths: dict[str, TimedPath],
                                                                      name: str) -> None:
    speeds, accelerations = _finite_differences(timed_paths[name])
    assert speeds.max() <= YOUBOT.max_speed * SPEED_SLACK[0] + SPEED_SLACK[1]
    if accelerations.size:
        assert accelerations.max() <= YOUBOT.max_accel * ACCEL_SLACK[0] + ACCEL_SLACK[1]


@pytest.mark.parametrize("sample_interval", [0.05, 0.01])
@pytest.mark.parametrize("name", PATHS)
def test_limits_hold_without_slack_at_any_sampling(name: str, sample_interval: float) -> None:
    # The profile respects the limits in continuous time, so finite differences
    # (weighted averages of velocity and acceleration) never exceed them.
    path = time_parameterize(PATHS[name], YOUBOT, TOLERANCE, sample_interval)
    speeds, accelerations = _finite_differences(path)
    assert speeds.max() <= YOUBOT.max_speed * (1 + 1e-6)
    if accelerations.size:
        assert accelerations.max() <= YOUBOT.max_accel * (1 + 1e-6)


@pytest.mark.parametrize("name", PATHS)
def test_samples_are_strictly_increasing_and_at_most_the_interval_apart(timed_paths: dict[str, TimedPath],
                                                                         name: str) -> None:
    path = timed_paths[name]
    gaps = np.diff(path.t)
    assert path.t[0] == 0.0
    assert path.t[-1] == path.duration
    assert (gaps > 0).all()
    assert gaps.max() <= 0.05
    assert path.xy.shape == (path.t.size, 2)


@pytest.mark.parametrize("name", PATHS)
def test_path_starts_and_ends_exactly_at_the_waypoints_at_rest(timed_paths: dict[str, TimedPath], name: str) -> None:
    path = timed_paths[name]
    assert np.array_equal(path.xy[0], PATHS[name][0])
    assert np.array_equal(path.xy[-1], PATHS[name][-1])
    speeds, _ = _finite_differences(path)
    # Starting from rest, the first chord can be no faster than a_max * dt / 2.
    first_gap, last_gap = path.t[1] - path.t[0], path.t[-1] - path.t[-2]
    assert speeds[0] <= 0.5 * YOUBOT.max_accel * first_gap + 1e-9
    assert speeds[-1] <= 0.5 * YOUBOT.max_accel * last_gap + 1e-9


@pytest.mark.parametrize("name", PATHS)
def test_motion_between_samples_stays_within_corner_tolerance_of_the_polyline(timed_paths: dict[str, TimedPath],
                                                                               name: str) -> None:
    path = timed_paths[name]
    assert _distance_to_polyline(path.xy, PATHS[name]).max() <= TOLERANCE + 1e-9
    assert _distance_to_polyline(_chord_points(path), PATHS[name]).max() <= TOLERANCE + 1e-6


@pytest.mark.parametrize("name", PATHS)
def test_duration_is_between_the_speed_bound_and_stopping_at_every_corner(timed_paths: dict[str, TimedPath],
                                                                           name: str) -> None:
    points = PATHS[name]
    path = timed_paths[name]
    corners = len(points) - 2
    # Fillets shorten the path by at most twice their cut into each corner.
    shortest = _polyline_length(points) - 2 * TOLERANCE * corners
    assert path.duration >= shortest / YOUBOT.max_speed
    # A second solver (ruckig, segment by segment) stopping at every corner is
    # never faster than cornering through fillets.
    stop_and_go = time_parameterize(points, YOUBOT, corner_tolerance=0.0)
    assert stop_and_go.method == "ruckig"
    assert path.duration <= stop_and_go.duration + 1e-9


def test_straight_segment_is_within_ten_percent_of_bang_bang_optimum(timed_paths: dict[str, TimedPath]) -> None:
    path = timed_paths["straight"]
    optimum = 4.0 / YOUBOT.max_speed + YOUBOT.max_speed / YOUBOT.max_accel
    assert path.method == "ruckig"
    assert optimum <= path.duration <= 1.1 * optimum
    # Jerk-limited: exactly a_max / j_max longer than bang-bang.
    assert path.duration == pytest.approx(optimum + YOUBOT.max_accel / YOUBOT.max_jerk, rel=1e-9)


def test_diagonal_speed_stays_within_the_euclidean_limit(timed_paths: dict[str, TimedPath]) -> None:
    speeds, _ = _finite_differences(timed_paths["diagonal"])
    assert speeds.max() <= YOUBOT.max_speed * 1.01
    assert speeds.max() >= YOUBOT.max_speed * 0.99  # and it does reach cruise speed


def test_l_shape_cornering_is_close_to_time_optimal(timed_paths: dict[str, TimedPath]) -> None:
    # Two 2 m legs at 0.8 m/s with a 4 cm radius fillet: about L/v + v/a plus
    # the slowdown to sqrt(a r) = 0.2 m/s in the corner, far below stopping.
    path = timed_paths["l_shape"]
    assert path.method == "toppra"
    assert path.duration < 4.0 / YOUBOT.max_speed + YOUBOT.max_speed / YOUBOT.max_accel + 1.0
    assert path.duration < time_parameterize(PATHS["l_shape"], YOUBOT, 0.0).duration - 0.5


def test_coarse_toppra_grid_is_within_half_a_percent_of_a_fine_grid(monkeypatch: pytest.MonkeyPatch) -> None:
    points = PATHS["visibility_graph_like"]
    coarse = time_parameterize(points, YOUBOT, TOLERANCE).duration
    monkeypatch.setattr(planar, "GRID_SPACING", 0.005)
    monkeypatch.setattr(planar, "MAX_GRID_POINTS", 10_000)
    fine = time_parameterize(points, YOUBOT, TOLERANCE).duration
    assert fine <= coarse <= 1.005 * fine


@pytest.mark.parametrize("name", PATHS)
def test_reversed_path_has_same_duration_and_mirrored_samples(timed_paths: dict[str, TimedPath], name: str) -> None:
    path = timed_paths[name]
    back = path.reversed()
    assert back.duration == path.duration
    assert back.method == path.method
    assert back.t[0] == 0.0 and back.t[-1] == path.duration
    assert np.array_equal(back.xy, path.xy[::-1])
    assert np.allclose(back.t, path.duration - path.t[::-1], atol=1e-12)
    assert np.array_equal(back.xy[0], PATHS[name][-1])
    forward_speeds, forward_accels = _finite_differences(path)
    back_speeds, back_accels = _finite_differences(back)
    assert np.allclose(back_speeds, forward_speeds[::-1], rtol=1e-9, atol=1e-9)
    assert np.allclose(back_accels, forward_accels[::-1], rtol=1e-6, atol=1e-6)
    assert np.allclose(back.sample(path.duration - path.t), path.xy, atol=1e-9)


def test_sample_interpolates_linearly_and_clamps_at_the_ends(timed_paths: dict[str, TimedPath]) -> None:
    path = timed_paths["l_shape"]
    middle = 0.5 * (path.t[10] + path.t[11])
    assert np.allclose(path.sample(np.array([middle])), 0.5 * (path.xy[10] + path.xy[11]))
    assert np.array_equal(path.sample(np.array([-1.0, path.duration + 5.0])), path.xy[[0, -1]])
    assert path.sample(0.0).shape == (2,)


@pytest.mark.parametrize("points", [[[2.0, 3.0]], [[2.0, 3.0], [2.0, 3.0]], [[2.0, 3.0], [2.0, 3.0 + 1e-12]]])
def test_a_single_distinct_point_gives_a_stationary_path(points: list[list[float]]) -> None:
    path = time_parameterize(np.array(points), YOUBOT)
    assert path.method == "stationary"
    assert path.duration == 0.0
    assert np.array_equal(path.t, [0.0])
    assert np.array_equal(path.xy, [points[0]])
    assert np.array_equal(path.sample(np.array([0.0, 1.0])), [points[0], points[0]])
    assert path.reversed().duration == 0.0


def test_duplicate_and_collinear_waypoints_are_dropped() -> None:
    straight = time_parameterize(np.array([[0.0, 0.0], [4.0, 0.0]]), YOUBOT)
    cluttered = time_parameterize(
        np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.5, 0.0], [2.5, 1e-12], [4.0, 0.0]]), YOUBOT)
    assert cluttered.method == "ruckig"
    assert cluttered.duration == pytest.approx(straight.duration, rel=1e-12)
    assert np.allclose(cluttered.xy, straight.xy, atol=1e-9)


def test_path_ends_exactly_on_the_last_waypoint_even_after_a_near_duplicate() -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2e-10], [1.0, 5e-10]])
    path = time_parameterize(points, YOUBOT)
    assert path.method == "ruckig"
    assert np.array_equal(path.xy[-1], points[-1])


def test_zero_tolerance_follows_the_polyline_exactly_and_stops_at_corners() -> None:
    points = PATHS["l_shape"]
    path = time_parameterize(points, YOUBOT, corner_tolerance=0.0)
    assert path.method == "ruckig"
    assert _distance_to_polyline(_chord_points(path), points).max() <= 1e-9
    one_leg = time_parameterize(points[:2], YOUBOT).duration
    assert path.duration == pytest.approx(2 * one_leg, abs=1e-9)


def test_u_turn_stops_at_the_turning_point(timed_paths: dict[str, TimedPath]) -> None:
    path = timed_paths["u_turn"]
    assert path.method == "ruckig"
    assert path.xy[:, 0].max() == pytest.approx(1.0, abs=1e-3)
    assert _distance_to_polyline(path.xy, PATHS["u_turn"]).max() <= 1e-9


def test_fillet_path_is_tangent_continuous_and_cuts_corners_within_tolerance() -> None:
    points = PATHS["visibility_graph_like"]
    radii = planar._fillet_radii(points, TOLERANCE)[1:-1]
    fillet = FilletPath(points, radii)
    joints = fillet.joints[1:-1]
    before, after = joints - 1e-9, joints + 1e-9
    assert np.allclose(fillet(before), fillet(after), atol=1e-8)
    assert np.allclose(fillet(before, 1), fillet(after, 1), atol=1e-6)
    assert np.allclose(np.linalg.norm(fillet(np.linspace(0, fillet.length, 50), 1), axis=1), 1.0)
    # Each arc comes closest to its corner at its midpoint.
    arcs = np.flatnonzero(fillet.curvature > 0)
    assert arcs.size == len(points) - 2
    midpoints = fillet(0.5 * (fillet.joints[arcs] + fillet.joints[arcs + 1]))
    corner_cut = np.linalg.norm(midpoints - points[1:-1], axis=1)
    assert corner_cut.max() <= TOLERANCE * (1 + 1e-9)
    assert corner_cut.max() >= TOLERANCE * (1 - 1e-9)  # the long legs leave the tolerance as the binding limit
    assert np.array_equal(fillet(0.0), points[0])
    assert np.allclose(fillet(fillet.length), points[-1], atol=1e-12)


def test_tolerance_too_small_for_the_chords_stops_at_every_corner() -> None:
    # 1 mm is less than twice the chord reserve a_max dt^2 / 4 = 0.625 mm.
    points = PATHS["l_shape"]
    path = time_parameterize(points, YOUBOT, corner_tolerance=0.001)
    assert path.method == "ruckig"
    assert _distance_to_polyline(_chord_points(path), points).max() <= 1e-9


def test_toppra_failure_falls_back_to_stopping_at_corners(monkeypatch: pytest.MonkeyPatch,
                                                          caplog: pytest.LogCaptureFixture) -> None:
    def fail(*args: object) -> np.ndarray:
        raise ToppraFailure("forced")

    monkeypatch.setattr(planar, "_toppra_squared_speed", fail)
    points = PATHS["zigzag_sharp"]
    with caplog.at_level("WARNING", logger="mrcr_ompl.timing.planar"):
        path = time_parameterize(points, YOUBOT, TOLERANCE)
    assert "TOPP-RA failed" in caplog.text
    assert path.method == "ruckig"
    assert path.duration == pytest.approx(time_parameterize(points, YOUBOT, 0.0).duration)


@pytest.mark.parametrize("seed", range(4))
def test_random_polylines_and_limits_pass_every_check(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(10):
        count = int(rng.integers(2, 10))
        scale = float(rng.choice([0.05, 1.0, 4.0]))
        points = rng.uniform(0.0, scale, (count, 2))
        limits = MotionLimits(float(rng.uniform(0.2, 2.0)), float(rng.uniform(0.2, 3.0)), float(rng.uniform(1.0, 20.0)))
        tolerance = float(rng.choice([0.002, 0.015, 0.1]))
        interval = float(rng.choice([0.02, 0.05]))
        path = time_parameterize(points, limits, tolerance, interval)
        speeds, accelerations = _finite_differences(path)
        assert np.diff(path.t).max() <= interval
        assert speeds.max() <= limits.max_speed * (1 + 1e-6)
        assert accelerations.max() <= limits.max_accel * (1 + 1e-6)
        assert _distance_to_polyline(_chord_points(path), points).max() <= tolerance + 1e-9
        assert np.array_equal(path.xy[[0, -1]], points[[0, -1]])


def test_timing_is_deterministic() -> None:
    points = PATHS["visibility_graph_like"]
    first, second = (time_parameterize(points, YOUBOT, TOLERANCE) for _ in range(2))
    assert np.array_equal(first.t, second.t)
    assert np.array_equal(first.xy, second.xy)


def test_timed_path_arrays_are_read_only(timed_paths: dict[str, TimedPath]) -> None:
    with pytest.raises(ValueError):
        timed_paths["l_shape"].xy[0, 0] = 1.0


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda: time_parameterize(np.array([[0.0, 0.0], [np.nan, 1.0]]), YOUBOT), "waypoints"),
        (lambda: time_parameterize(np.array([[0.0, 0.0], [np.inf, 1.0]]), YOUBOT), "waypoints"),
        (lambda: time_parameterize(np.zeros((3, 3)), YOUBOT), "waypoints"),
        (lambda: time_parameterize(np.zeros((0, 2)), YOUBOT), "waypoints"),
        (lambda: MotionLimits(0.0, 1.0, 5.0), "max_speed"),
        (lambda: MotionLimits(0.8, -1.0, 5.0), "max_accel"),
        (lambda: MotionLimits(0.8, 1.0, math.nan), "max_jerk"),
        (lambda: time_parameterize(PATHS["l_shape"], YOUBOT, corner_tolerance=-0.01), "corner_tolerance"),
        (lambda: time_parameterize(PATHS["l_shape"], YOUBOT, sample_interval=0.0), "sample_interval"),
    ],
)
def test_invalid_input_raises_value_error_naming_the_argument(call, argument: str) -> None:
    with pytest.raises(ValueError, match=argument):
        call()
