"""The seeded scene lists the benchmark scripts in tools/ generate."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

Kind = Literal["clutter", "scattered"]

#: A generated scene: kind, robots, objects, seed.
Scenario = tuple[Kind, int, int, int]


def spread_scenes(count: int, robot_counts: Sequence[int], object_counts: Sequence[int],
                  first_seed: int) -> list[Scenario]:
    """``count`` scenes spread over kind x robot count: round ``i`` takes every
    kind and robot count in turn, ``object_counts[i % len(object_counts)]``
    objects and seed ``first_seed + i``, until ``count`` are listed."""
    kinds: tuple[Kind, ...] = ("clutter", "scattered")
    scenes: list[Scenario] = []
    index = 0
    while len(scenes) < count:
        for kind in kinds:
            for robots in robot_counts:
                if len(scenes) < count:
                    scenes.append((kind, robots, object_counts[index % len(object_counts)], first_seed + index))
        index += 1
    return scenes
