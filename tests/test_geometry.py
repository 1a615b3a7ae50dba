"""The distances of one pair in floats equal their vectorized twins to the last bit."""

from __future__ import annotations

import numpy as np
import pytest

from mrcr_ompl.geometry import (
    ObjectArrays,
    planar_length,
    point_footprint_gap,
    point_rectangle_distances,
    point_segment_distance,
    point_segment_gap,
    segment_box_distance,
    segment_box_gap,
    segment_footprint_closer_than,
    segment_footprint_gap,
    segment_rectangle_distances,
    segment_segment_distance,
    segment_segment_gap,
    segments_closer_than,
)
from mrcr_ompl.motion.vg_rvo.safety import braking_points, relative_min_distance


def _points(rng: np.random.Generator, count: int) -> np.ndarray:
    """Random points (count, 2), with repeats and shared coordinates mixed in, so
    that zero-length segments and axis-parallel motions (zero direction
    components, the slab clipping's special case) occur."""
    points = rng.uniform(-2.0, 2.0, (count, 2))
    points[1::7] = points[::7][: len(points[1::7])]
    points[::5, 0] = points[::5, 1]
    points[3::11, 1] = 0.5
    return points


@pytest.mark.parametrize("seed", range(3))
def test_point_and_segment_gaps_equal_the_vectorized_distances(seed):
    rng = np.random.default_rng(seed)
    p, a, b, c = (_points(rng, 400) for _ in range(4))
    a[::9] = b[::9]     # segments of length 0
    vectorized = point_segment_distance(p, a, b)
    for index in range(len(p)):
        assert point_segment_gap(*p[index], *a[index], *b[index]) == vectorized[index]
    c[::13] = a[::13]   # segments that touch
    vectorized = segment_segment_distance(p, a, b, c)
    for index in range(len(p)):
        assert segment_segment_gap(*p[index], *a[index], *b[index], *c[index]) == vectorized[index]


@pytest.mark.parametrize("seed", range(3))
def test_box_and_footprint_gaps_equal_the_vectorized_distances(seed):
    rng = np.random.default_rng(seed)
    a, b = _points(rng, 400), _points(rng, 400)
    half = rng.uniform(0.05, 0.8, (400, 2))
    vectorized = segment_box_distance(a, b, half)
    assert (vectorized == 0.0).any() and (vectorized > 0.0).any()
    for index in range(len(a)):
        assert segment_box_gap(*a[index], *b[index], *half[index]) == vectorized[index]
    objects = ObjectArrays(centres=rng.uniform(-1.0, 1.0, (6, 2)), yaws=rng.uniform(-np.pi, np.pi, 6),
                           half_extents=rng.uniform(0.05, 0.4, (6, 2)), heights=np.full(6, 0.1))
    indices = np.arange(6)
    vectorized = segment_rectangle_distances(a, b, objects, indices)
    cos, sin = np.cos(objects.yaws), np.sin(objects.yaws)
    for index in range(len(a)):
        for obj in indices:
            footprint = (*objects.centres[obj], cos[obj], sin[obj], *objects.half_extents[obj])
            assert segment_footprint_gap(*a[index], *b[index], *footprint) == vectorized[index, obj]


def test_point_footprint_gap_and_planar_length_equal_numpy():
    rng = np.random.default_rng(5)
    points = _points(rng, 300)
    centres, yaws = rng.uniform(-1.0, 1.0, (5, 2)), rng.uniform(-np.pi, np.pi, 5)
    halves = rng.uniform(0.05, 0.6, (5, 2))
    vectorized = point_rectangle_distances(points, centres, yaws, halves)
    assert (vectorized == 0.0).any()
    cos, sin = np.cos(yaws), np.sin(yaws)
    for index, point in enumerate(points):
        assert planar_length(point) == np.linalg.norm(point)
        for obj in range(5):
            footprint = (*centres[obj], cos[obj], sin[obj], *halves[obj])
            assert point_footprint_gap(*point, *footprint) == vectorized[index, obj]



@pytest.mark.parametrize("seed", range(3))
def test_the_box_tests_answer_as_the_distances_they_skip(seed):
    # segments_closer_than and segment_footprint_closer_than decide far pairs by
    # their bounding boxes alone; near and far, they must answer as the gap does.
    rng = np.random.default_rng(seed)
    a, b, c, d = (_points(rng, 300) for _ in range(4))
    distances = rng.uniform(0.0, 1.5, 300)
    answers = []
    for index in range(len(a)):
        gap = segment_segment_gap(*a[index], *b[index], *c[index], *d[index])
        closer = segments_closer_than(*a[index], *b[index], *c[index], *d[index], distances[index])
        assert closer == (gap < distances[index])
        answers.append(closer)
    assert any(answers) and not all(answers)
    centres, yaws = rng.uniform(-1.0, 1.0, (5, 2)), rng.uniform(-np.pi, np.pi, 5)
    halves = rng.uniform(0.05, 0.6, (5, 2))
    answers = []
    for obj in range(5):
        footprint = (*centres[obj], np.cos(yaws[obj]), np.sin(yaws[obj]), *halves[obj])
        radius = float(np.hypot(*halves[obj]))
        for index in range(len(a)):
            gap = segment_footprint_gap(*a[index], *b[index], *footprint)
            closer = segment_footprint_closer_than(*a[index], *b[index], *footprint, radius, distances[index])
            assert closer == (gap < distances[index])
            answers.append(closer)
    assert any(answers) and not all(answers)

def test_braking_points_equal_the_closed_form_stop():
    """The samples equal the stop written with numpy's cumulative sum."""
    position, dt, accel = np.array([0.3, -1.2]), 0.05, 1.0
    for velocity in (np.array([0.8, 0.0]), np.array([-0.31, 0.47]), np.array([1e-4, 0.0])):
        speed = float(np.hypot(*velocity))
        steps = int(np.ceil(speed / (accel * dt) - 1e-9))
        speeds = np.maximum(speed - accel * dt * np.arange(1, steps + 1), 0.0)
        after = position + velocity * dt
        tail = after[None, :] + (np.cumsum(speeds) * dt)[:, None] * (velocity / speed)[None, :]
        np.testing.assert_array_equal(braking_points(position, velocity, accel, dt),
                                      np.vstack([position, after, tail]))
    np.testing.assert_array_equal(braking_points(position, np.zeros(2), accel, dt), [position, position])


def test_relative_min_distance_is_the_closest_approach_of_held_samples():
    first = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    second = np.array([[2.0, 1.0], [1.0, 1.0]])          # holds (1, 1) while first goes on
    assert relative_min_distance(first, second) == pytest.approx(1.0)
    # Dense sampling of the same linear motions never gets closer than the exact value.
    times = np.linspace(0.0, 1.0, 201)
    rng = np.random.default_rng(4)
    for _ in range(20):
        a, b = rng.uniform(-1, 1, (4, 2)), rng.uniform(-1, 1, (3, 2))
        b_held = np.vstack([b, b[-1:]])
        offsets = a - b_held
        dense = min(float(np.linalg.norm(offsets[i] + t * (offsets[i + 1] - offsets[i])))
                    for i in range(3) for t in times)
        exact = relative_min_distance(a, b)
        assert exact <= dense + 1e-12
        assert exact >= dense - 0.02
