"""The two-robot partition bound equals brute force over splits and is never weaker than water filling."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from mrcr_ompl.task import partition_bound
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


def _random_instance(seed: int, n: int) -> tuple[list[list[float]], int, tuple[float, float]]:
    generator = np.random.default_rng(seed)
    floors = generator.uniform(5.0, 25.0, size=(2, n)).tolist()
    if seed % 3 == 0:
        floors[int(generator.integers(2))][int(generator.integers(n))] = math.inf
    mask = int(generator.integers(1, 1 << n))
    return floors, mask, (float(generator.uniform(0, 30)), float(generator.uniform(0, 30)))


@pytest.mark.parametrize("seed", range(12))
def test_meeting_in_the_middle_gives_the_best_split_too(seed: int, monkeypatch) -> None:
    # With the whole frontier kept for tiny sets only, every larger set is split in two halves.
    monkeypatch.setattr(partition_bound, "WHOLE_FRONTIER_OBJECTS", 1)
    floors, mask, earliest = _random_instance(200 + seed, 9)
    unassigned = [o for o in range(9) if mask >> o & 1]
    assert PartitionBound(floors)(mask, earliest) == pytest.approx(_brute_force(floors, unassigned, earliest),
                                                                   abs=1e-9)


@pytest.mark.parametrize("seed", range(12))
def test_the_fractional_split_for_many_objects_is_a_bound_at_least_water_filling(seed: int, monkeypatch) -> None:
    monkeypatch.setattr(partition_bound, "WHOLE_FRONTIER_OBJECTS", 0)
    monkeypatch.setattr(partition_bound, "SPLIT_FRONTIER_OBJECTS", 0)
    floors, mask, earliest = _random_instance(300 + seed, 9)
    unassigned = [o for o in range(9) if mask >> o & 1]
    fractional = PartitionBound(floors)(mask, earliest)
    assert fractional <= _brute_force(floors, unassigned, earliest) + 1e-9
    per_object = max(min(earliest[r] + floors[r][o] for r in range(2)) for o in unassigned)
    assert fractional >= per_object - 1e-9
    # Water filling: the cheapest work of every object poured over both robots' starts.
    work = sum(min(floors[0][o], floors[1][o]) for o in unassigned)
    low, high = 0.0, max(earliest) + work
    for _ in range(100):
        level = (low + high) / 2
        low, high = (level, high) if sum(max(0.0, level - e) for e in earliest) < work else (low, level)
    assert fractional >= low - 1e-6


def test_twenty_five_objects_need_no_table_of_every_subset() -> None:
    # 2^25 subsets per robot would take gigabytes; the halves take 2^13 each.
    generator = np.random.default_rng(7)
    floors = generator.uniform(5.0, 25.0, size=(2, 25)).tolist()
    bound = PartitionBound(floors, congested_floors=(np.asarray(floors) * 1.06).tolist())
    everything = (1 << 25) - 1
    exact = bound(everything, (0.0, 0.0))
    assert sum(min(f0, f1) for f0, f1 in zip(*floors)) / 2 <= exact <= sum(max(f0, f1) for f0, f1 in zip(*floors))


def test_partition_bound_is_infinite_when_an_object_is_out_of_every_robots_reach() -> None:
    bound = PartitionBound([[10.0, math.inf], [12.0, math.inf]])
    assert bound(0b11, (0.0, 0.0)) == math.inf
    assert bound(0b01, (0.0, 5.0)) == pytest.approx(10.0)


def test_partition_bound_refuses_other_robot_counts() -> None:
    with pytest.raises(ValueError, match="floors"):
        PartitionBound([[1.0], [2.0], [3.0]])
