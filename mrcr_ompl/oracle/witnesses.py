"""The witnesses found for one robot and object, searched in one vectorized test.

A witness (W, answer) of :meth:`~mrcr_ompl.oracle.CostOracle.witness` holds in
every world Q (an obstacle bit mask) with ``W & ~Q == 0`` and, when there is a
path, ``answer.conflicts & Q == 0``. The oracle asks which is the first that
holds, in the order the witnesses were found, for every world its planners
visit; the lists grow to a thousand witnesses per object at n = 15, where a
Python scan over them took a third of dp's time. The masks fit in 64 bits
(:data:`~mrcr_ompl.motion.roadmap.MAX_OBSTACLES`), so they are kept in
``uint64`` arrays beside the list and the first match is one ``argmax``.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from mrcr_ompl.motion.roadmap import RoadmapPath

#: Lists up to this long are scanned in Python, which is faster for a few entries.
SCAN_LENGTH = 12

Witness = tuple[int, RoadmapPath | None]


def holds(witness: int, answer: RoadmapPath | None, present: int) -> bool:
    """Whether the witness (W, answer) holds in the world ``present`` (full
    obstacle mask): W is in it, and none of the path's conflicts."""
    return witness & ~present == 0 and (answer is None or answer.conflicts & present == 0)


class WitnessList:
    """Witnesses in the order found (iterable as (W, answer) pairs), with
    :meth:`first_holding` to find the first that holds in a world."""

    def __init__(self) -> None:
        self._entries: list[Witness] = []
        self._subsets = np.zeros(16, dtype=np.uint64)
        self._conflicts = np.zeros(16, dtype=np.uint64)

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self) -> Iterator[Witness]:
        return iter(self._entries)

    def append(self, witness: int, answer: RoadmapPath | None) -> None:
        """Add a witness found after every one already listed."""
        count = len(self._entries)
        if count == len(self._subsets):
            self._subsets = np.concatenate([self._subsets, np.zeros(count, dtype=np.uint64)])
            self._conflicts = np.concatenate([self._conflicts, np.zeros(count, dtype=np.uint64)])
        self._subsets[count] = np.uint64(witness)
        self._conflicts[count] = np.uint64(0 if answer is None else answer.conflicts)
        self._entries.append((witness, answer))

    def first_holding(self, present: int) -> Witness | None:
        """The first witness that holds in the world ``present`` (full obstacle
        mask), or None."""
        count = len(self._entries)
        if count <= SCAN_LENGTH:
            return next((entry for entry in self._entries if holds(*entry, present)), None)
        world = np.uint64(present)
        holding = ((self._subsets[:count] & ~world) == 0) & ((self._conflicts[:count] & world) == 0)
        first = int(holding.argmax())
        return self._entries[first] if holding[first] else None
