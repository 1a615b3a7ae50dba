"""Uniform sampling of consecutive rest-to-rest motions, end to end.

A timed path is a sequence of motions that each start and end at rest (the
robots stop between them). Each motion of duration ``T`` gets
``n = ceil(T / spacing)`` equal intervals, so that

- the stops between motions are samples, and the straight line between two
  samples never cuts across a stop;
- no sliver interval amplifies rounding in the finite differences a validator
  takes of the samples (``T / n <= sample_interval``).

The spacing is ``sample_interval * (1 - SAMPLE_SPACING_MARGIN)``, so that
rounding the times when a plan is written (plan files keep 9 decimals) never
pushes a gap over the interval.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

__all__ = ["SAMPLE_SPACING_MARGIN", "RestToRestMotion", "sample_motions"]

#: Relative margin below the sample interval (see the module docstring).
SAMPLE_SPACING_MARGIN = 1e-6


class RestToRestMotion(Protocol):
    """A motion from rest to rest that can report its positions at any time."""

    duration: float

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Positions (metres), one row per time, at times in ``[0, duration]`` seconds."""
        ...


def sample_motions(first: np.ndarray, motions: Sequence[RestToRestMotion], sample_interval: float,
                   ends: np.ndarray | Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sample consecutive rest-to-rest motions, each uniformly, end to end.

    Parameters
    ----------
    first
        Shape (1, ...). The first sample (the start of the first motion), metres.
    motions
        The motions, at least one, each starting where the previous one ends.
    sample_interval
        Largest time between samples, in seconds.
    ends
        If given, the exact end position of every motion (shape of one row of
        ``first``), written over its last sample.

    Returns
    -------
    t
        Shape (m,). Sample times in seconds from 0; the last is the sum of the
        durations.
    positions
        Shape (m, ...). Positions in metres.
    """
    spacing = sample_interval * (1.0 - SAMPLE_SPACING_MARGIN)
    times = [np.zeros(1)]
    positions = [first]
    clock = 0.0
    for index, motion in enumerate(motions):
        count = max(1, math.ceil(motion.duration / spacing))
        local = np.linspace(0.0, motion.duration, count + 1)[1:]
        samples = motion.positions(local)
        if ends is not None:
            samples[-1] = ends[index]
        times.append(clock + local)
        positions.append(samples)
        clock += motion.duration
    t = np.concatenate(times)
    t[-1] = clock
    return t, np.concatenate(positions)
