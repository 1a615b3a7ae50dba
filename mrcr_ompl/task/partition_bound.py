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
binary search per query. The work grows with the objects left, m = |U|, not
with all objects:

* m <= :data:`WHOLE_FRONTIER_OBJECTS`: the frontier of U from its 2^m splits,
  built once per U and cached (what A* queries, state after state);
* m <= :data:`SPLIT_FRONTIER_OBJECTS`: meet in the middle. U is cut into two
  halves H, H'; a split of U is a split of H with one of H', and its loads are
  the sums. For a point (a, b) of H's frontier, the best partner on the
  frontier of H' is found by the same binary search with ``e_0 + a`` and
  ``e_1 + b`` as the starts, so the exact bound costs 2^(m/2) log 2^(m/2);
* beyond: the fractional relaxation (each object may be split between the
  robots), a lower bound on the integral one, and the per-object bound
  ``max over o of min over r of e_r + p(r, o)``, whichever is larger. The
  relaxation's optimum gives robot 0 the objects in increasing order of
  ``p(0, o) / p(1, o)`` up to the point where the two ends meet (the exchange
  argument of the two-machine LP: moving load from a larger to a smaller ratio
  never ends later), so it is a sort and a scan.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from mrcr_ompl.task.schedule import mask_indices

#: Objects left up to which the whole frontier of their splits is built and cached.
WHOLE_FRONTIER_OBJECTS = 16
#: Objects left up to which the bound is exact, by meeting in the middle.
SPLIT_FRONTIER_OBJECTS = 40

Frontier = tuple[list[float], list[float], list[float]]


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
        self._savings: list[float] = []
        self._largest_saving: dict[int, float] = {}
        if congested_floors is not None:
            savings = np.nan_to_num(np.asarray(congested_floors, dtype=float) - np.asarray(floors, dtype=float),
                                    nan=0.0, posinf=0.0).max(axis=0)
            self._savings = np.maximum(savings, 0.0).tolist()

    def __call__(self, unassigned: int, earliest: tuple[float, float] | list[float]) -> float:
        """The bound for the objects left (bit mask ``unassigned``) and the robots'
        earliest next decisions ``earliest`` (s); 0 when nothing is left."""
        if not unassigned:
            return 0.0
        bound = self._plain.least_makespan(unassigned, earliest)
        if self._congested is not None:
            congested = self._congested.least_makespan(unassigned, earliest)
            bound = max(bound, congested - self._saving(unassigned))
        return bound

    def _saving(self, unassigned: int) -> float:
        """``D(U)`` (module docstring): the largest saving over the objects left."""
        found = self._largest_saving.get(unassigned)
        if found is None:
            found = max((self._savings[index] for index in mask_indices(unassigned)), default=0.0)
            self._largest_saving[unassigned] = found
        return found


class _Frontiers:
    """Pareto frontiers of the two robots' loads per set of objects left, cached
    (module docstring for the three ways of computing the bound)."""

    def __init__(self, floors: list[list[float]]) -> None:
        self._floors = np.asarray(floors, dtype=float)
        self._frontiers: dict[int, Frontier] = {}
        self._halves: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}

    def least_makespan(self, unassigned: int, earliest: tuple[float, float] | list[float]) -> float:
        e0, e1 = float(earliest[0]), float(earliest[1])
        # The caches first: A* asks for the same sets again and again.
        left = unassigned.bit_count()
        if left <= WHOLE_FRONTIER_OBJECTS:
            return _least_on_frontier(self._frontier(unassigned), e0, e1)
        if left <= SPLIT_FRONTIER_OBJECTS:
            return self._least_by_halves(unassigned, e0, e1)
        return self._least_fractional(mask_indices(unassigned), e0, e1)

    def _frontier(self, unassigned: int) -> Frontier:
        cached = self._frontiers.get(unassigned)
        if cached is None:
            first, second = _pareto(*_split_loads(self._floors, mask_indices(unassigned)))
            cached = ((first - second).tolist(), first.tolist(), second.tolist())
            self._frontiers[unassigned] = cached
        return cached

    def _least_by_halves(self, unassigned: int, e0: float, e1: float) -> float:
        halves = self._halves.get(unassigned)
        if halves is None:
            members = mask_indices(unassigned)
            middle = len(members) // 2
            first_a, second_a = _pareto(*_split_loads(self._floors, members[:middle]))
            first_b, second_b = _pareto(*_split_loads(self._floors, members[middle:]))
            halves = (first_a, second_a, first_b, second_b, first_b - second_b)
            self._halves[unassigned] = halves
        first_a, second_a, first_b, second_b, differences = halves
        if not len(first_a) or not len(first_b):
            return math.inf
        # Each point of the first half's frontier shifts the starts; its best
        # partner on the second's sits where the difference crosses (as above).
        starts0, starts1 = e0 + first_a, e1 + second_a
        index = np.searchsorted(differences, starts1 - starts0)
        best = np.full(len(first_a), math.inf)
        for candidate in (index - 1, index):
            valid = (candidate >= 0) & (candidate < len(differences))
            chosen = np.clip(candidate, 0, len(differences) - 1)
            ends = np.maximum(starts0 + first_b[chosen], starts1 + second_b[chosen])
            best = np.minimum(best, np.where(valid, ends, math.inf))
        return float(best.min())

    def _least_fractional(self, members: list[int], e0: float, e1: float) -> float:
        """The fractional relaxation (module docstring), at most the exact bound."""
        first, second = self._floors[0, members], self._floors[1, members]
        if np.any(np.isinf(first) & np.isinf(second)):
            return math.inf
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isinf(first), math.inf, np.where(np.isinf(second), 0.0, first / second))
        order = np.argsort(ratio, kind="stable")
        first, second = first[order], second[order]
        # Robot 0 takes the first j objects whole: its end before and robot 1's after.
        load0 = e0 + np.concatenate([[0.0], np.cumsum(np.where(np.isinf(first), 0.0, first))])
        load1 = e1 + np.concatenate([np.cumsum(np.where(np.isinf(second), 0.0, second)[::-1])[::-1], [0.0]])
        reachable0 = np.concatenate([[True], np.cumsum(np.isinf(first)) == 0])
        reachable1 = np.concatenate([np.cumsum(np.isinf(second)[::-1])[::-1] == 0, [True]])
        ends = np.where(reachable0 & reachable1, np.maximum(load0, load1), math.inf)
        best = float(ends.min())
        # The ends cross inside one object: split it where they meet.
        for j in range(len(first)):
            if reachable0[j] and reachable1[j + 1] and np.isfinite(first[j]) and np.isfinite(second[j]):
                share = (load1[j + 1] + second[j] - load0[j]) / (first[j] + second[j])
                if 0.0 < share < 1.0:
                    best = min(best, float(load0[j] + share * first[j]))
        # Whole objects: the robot that takes one ends after it.
        per_object = float(np.minimum(e0 + first, e1 + second).max())
        return max(best, per_object)




def _split_loads(floors: np.ndarray, members: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Both robots' loads (s) for every split of the objects ``members`` (2^m each)."""
    first, second = np.zeros(1), np.zeros(1)
    for index in members:
        first, second = (np.concatenate([first, first + floors[0, index]]),
                         np.concatenate([second + floors[1, index], second]))
    return first, second


def _pareto(first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Pareto frontier of load pairs: increasing first, decreasing second, finite."""
    finite = np.isfinite(first) & np.isfinite(second)
    first, second = first[finite], second[finite]
    order = np.lexsort((second, first))
    first, second = first[order], second[order]
    # Keep a point only if its second share beats every point with a smaller first.
    previous_best = np.concatenate([[np.inf], np.minimum.accumulate(second)[:-1]])
    keep = second < previous_best
    return first[keep], second[keep]


def _least_on_frontier(frontier: Frontier, e0: float, e1: float) -> float:
    differences, first, second = frontier
    if not differences:
        return math.inf
    # The first frontier point whose robot-0 end reaches robot 1's.
    index = bisect.bisect_left(differences, e1 - e0)
    best = math.inf
    for candidate in (index - 1, index):
        if 0 <= candidate < len(differences):
            best = min(best, max(e0 + first[candidate], e1 + second[candidate]))
    return best
