"""The two-robot partition bound equals brute force over splits and is never weaker than water filling."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from mrcr_ompl.task.astar import completion_lower_bound
from mrcr_ompl.task.partition_bound import PartitionBound


def _brute_force(floors: list[list[float]], unassigned: list[int], earliest: tuple[float, float]) -> float:
    best = math.inf
    for shares in itertools.product((0, 1), repeat=len(unassigned)):
        ends = list(earliest)
        for robot, object_index in zip(shares, unassigned):
            ends[robot] += floors[robot][object_index]
        best = min(best, max(ends))
    return best


@pytest.mark.parametrize("seed", range(20))
def test_partition_bound_equals_the_best_split_by_brute_force(seed: int) -> None:
    generator = np.random.default_rng(seed)
    n = int(generator.integers(1, 9))
    floors = generator.uniform(5.0, 25.0, size=(2, n)).tolist()
    if seed % 4 == 0:
        floors[int(generator.integers(2))][int(generator.integers(n))] = math.inf  # one robot cannot reach it
    bound = PartitionBound(floors)
    for _ in range(5):
        mask = int(generator.integers(1, 1 << n))
        earliest = (float(generator.uniform(0, 30)), float(generator.uniform(0, 30)))
        unassigned = [o for o in range(n) if mask >> o & 1]
        assert bound(mask, earliest) == pytest.approx(_brute_force(floors, unassigned, earliest), abs=1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_partition_bound_is_at_least_the_water_filling_bound(seed: int) -> None:
    generator = np.random.default_rng(100 + seed)
    n = 8
    floors = generator.uniform(5.0, 25.0, size=(2, n)).tolist()
    earliest = [float(generator.uniform(0, 10)), float(generator.uniform(0, 10))]
    mask = int(generator.integers(1, 1 << n))
    unassigned = [o for o in range(n) if mask >> o & 1]
    water_filling = completion_lower_bound(earliest, unassigned, floors)
    assert PartitionBound(floors)(mask, earliest) >= water_filling - 1e-9


def test_partition_bound_is_infinite_when_an_object_is_out_of_every_robots_reach() -> None:
    bound = PartitionBound([[10.0, math.inf], [12.0, math.inf]])
    assert bound(0b11, (0.0, 0.0)) == math.inf
    assert bound(0b01, (0.0, 5.0)) == pytest.approx(10.0)


def test_partition_bound_refuses_other_robot_counts() -> None:
    with pytest.raises(ValueError, match="floors"):
        PartitionBound([[1.0], [2.0], [3.0]])
