"""The two-robot partition bound: the least makespan of splitting the work left.

A lower bound for :mod:`mrcr_ompl.task.astar` with k = 2 that is exact where the
water-filling load bound is only fractional. Every completion of a schedule state
gives each object o left to one robot r, whose trips then follow one another
after its earliest next decision ``e_r`` (s) and last at least ``p(r, o)`` (s)
each (:func:`mrcr_ompl.task.bounds.trip_floors`). So if robot 0 takes the set A
and robot 1 the rest ``U \\ A`` of the objects left U, the makespan is at least

    max(e_0 + S_0(A), e_1 + S_1(U \\ A)),   S_r(A) = sum of p(r, o) over o in A,

and the least of this over the subsets A of U is a lower bound on every
completion (the R2 || Cmax relaxation: no interaction, no idling, no blocking).
An empty share is harmless: ``e_r`` never exceeds the makespan so far, which A*
takes the maximum with anyway. The bound implies the per-object bound (the robot
that takes o finishes after ``e_r + p(r, o)``) and the water-filling bound (its
fractional relaxation).

Congestion (model ``vg-exit``): the model stretches a trip's drives by
``1 + c * min(k - 1, overlap + pending)`` (:func:`mrcr_ompl.oracle.exit_reservation.
congestion_stretch`), with ``pending`` the objects nobody has taken besides the
trip's own. For two robots every trip decided while another object is still
unassigned is thus stretched by exactly ``1 + c``; of the trips of a completion
only the one decided last can escape it. With ``p'(r, o)`` the floors of
stretched trips, the robot that makes that last trip finishes at most
``D(U) = max over o in U and r of p'(r, o) - p(r, o)`` earlier than its
stretched sum says, and the other robot not earlier at all, so the partition
bound of ``p'`` minus ``D(U)`` is a lower bound too; the larger of the two is
used.

Computing it: for a fixed U only the Pareto frontier of the pairs
``(S_0(A), S_1(U \\ A))`` matters: sorted by the first (increasing) the second
decreases, so ``max(e_0 + a_i, e_1 + b_i)`` first falls, then rises, and the
least value sits where ``a_i - b_i`` (increasing) crosses ``e_1 - e_0``: one
binary search per query. Frontiers are built once per U, from subset sums over
all 2^n masks, and cached.
"""

from __future__ import annotations

import bisect
import math

import numpy as np


class PartitionBound:
    """Least makespan (s) of splitting the objects left between two robots.

    Parameters
    ----------
    floors
        ``floors[r][o]``: a lower bound (s) on any trip of robot r for object o
        (``inf`` when r can never reach o); exactly two rows.
    congested_floors
        The same for trips decided while another object is still unassigned,
        under the ``vg-exit`` model's congestion (module docstring); None when
        the model has no congestion.
    """

    def __init__(self, floors: list[list[float]], congested_floors: list[list[float]] | None = None) -> None:
        if len(floors) != 2:
            raise ValueError(f"floors: the partition bound is for two robots, got {len(floors)}")
        self._plain = _Frontiers(floors)
        self._congested = None if congested_floors is None else _Frontiers(congested_floors)
        if congested_floors is not None:
            savings = np.nan_to_num(np.asarray(congested_floors, dtype=float) - np.asarray(floors, dtype=float),
                                    nan=0.0, posinf=0.0).max(axis=0)
            self._largest_saving = _subset_maxima(np.maximum(savings, 0.0))

    def __call__(self, unassigned: int, earliest: tuple[float, float] | list[float]) -> float:
        """The bound for the objects left (bit mask ``unassigned``) and the robots'
        earliest next decisions ``earliest`` (s); 0 when nothing is left."""
        if not unassigned:
            return 0.0
        bound = self._plain.least_makespan(unassigned, earliest)
        if self._congested is not None:
            congested = self._congested.least_makespan(unassigned, earliest)
            bound = max(bound, congested - float(self._largest_saving[unassigned]))
        return bound


class _Frontiers:
    """Pareto frontiers of the two robots' loads per set of objects left, cached."""

    def __init__(self, floors: list[list[float]]) -> None:
        self._n = len(floors[0])
        self._subset_sums = [_subset_sums(np.asarray(row, dtype=float)) for row in floors]
        self._frontiers: dict[int, tuple[list[float], list[float], list[float]]] = {}

    def least_makespan(self, unassigned: int, earliest: tuple[float, float] | list[float]) -> float:
        differences, first, second = self._frontier(unassigned)
        if not differences:
            return math.inf
        e0, e1 = earliest
        # The first frontier point whose robot-0 end reaches robot 1's.
        index = bisect.bisect_left(differences, e1 - e0)
        best = math.inf
        for candidate in (index - 1, index):
            if 0 <= candidate < len(differences):
                best = min(best, max(e0 + first[candidate], e1 + second[candidate]))
        return best

    def _frontier(self, unassigned: int) -> tuple[list[float], list[float], list[float]]:
        cached = self._frontiers.get(unassigned)
        if cached is not None:
            return cached
        subsets = np.zeros(1, dtype=np.int64)
        for index in range(self._n):
            if unassigned >> index & 1:
                subsets = np.concatenate([subsets, subsets + (1 << index)])
        first = self._subset_sums[0][subsets]
        second = self._subset_sums[1][unassigned ^ subsets]
        finite = np.isfinite(first) & np.isfinite(second)
        first, second = first[finite], second[finite]
        order = np.lexsort((second, first))
        first, second = first[order], second[order]
        # Keep a point only if its second share beats every point with a smaller first.
        previous_best = np.concatenate([[np.inf], np.minimum.accumulate(second)[:-1]])
        keep = second < previous_best
        first, second = first[keep], second[keep]
        frontier = ((first - second).tolist(), first.tolist(), second.tolist())
        self._frontiers[unassigned] = frontier
        return frontier


def _subset_sums(values: np.ndarray) -> np.ndarray:
    """``sums[mask]`` = the sum of ``values[i]`` over the bits i of ``mask``."""
    sums = np.zeros(1 << len(values))
    for index, value in enumerate(values):
        size = 1 << index
        sums[size:2 * size] = sums[:size] + value
    return sums


def _subset_maxima(values: np.ndarray) -> np.ndarray:
    """``maxima[mask]`` = the largest ``values[i]`` over the bits i of ``mask`` (0 for none)."""
    maxima = np.zeros(1 << len(values))
    for index, value in enumerate(values):
        size = 1 << index
        maxima[size:2 * size] = np.maximum(maxima[:size], value)
    return maxima
