"""The terms with which model ``vg-exit`` predicts a plan's executed makespan.

Model ``vg-exit`` times a plan twice over. The search ranks plans by a
*cautious* timetable: every other robot on a trip slows a drive down
(:data:`~mrcr_ompl.oracle.exit_reservation.CONGESTION_PER_ROBOT`, growing
with the crowd) and every meeting in the room costs
:data:`~mrcr_ompl.oracle.meetings.MEETING_PENALTY` seconds. Those values were
chosen because the plans they lead to execute fastest (docs/benchmarks.md),
not because they predict well: under them the model predicted 4 % high at
k = 2 and 4-12 % high at k = 3..5 (medians per robot count and room size over
128 generated scenes), so every plan was reported slower than it then ran.

The *prediction* times the same per-robot object orders again
(:func:`mrcr_ompl.task.prediction.predicted_makespan`) with terms fitted to
what the vg-rvo executor does instead (:class:`PredictionTerms`):

* the first other robot on a trip costs nothing (``free``): with two robots,
  the exit and depot rules and the meetings the model books already keep them
  apart, and the drives ran as fast as alone (median error -0.1 % with no
  slow-down at all, against -4 % with the search's);
* the slow-down of the others grows with the crowd as in the search's model
  (``per_robot``, ``growth``), and scales with the room's floor: the
  ``reference_area`` over the workspace's area (of the exponents 0, 0.5 and 1
  on that ratio, 1 fitted best; the search's terms predicted 8-12 % high in
  the 7 m rooms of n = 25 at k = 3..5);
* a meeting costs ``meeting_cost`` seconds.

Fitted with ``tools/calibrate_prediction.py`` (a grid of 1080 points) on
greedy's plans of 128 generated scenes (k = 2..5, n = 12, 15, 25; seeds
9500-9503 and 9600-9611), disjoint from the held-out scenes the benchmarks
judge on, and checked on 64 more (seeds 9800-9807): the median signed error
went from -4.5 to +0.5 %, the median absolute error from 7.5 to 4.2 %. The
spread between plans (IQR about 8 %) stays: these terms centre the
prediction, they do not rank plans better (docs/benchmarks.md, "The
prediction apart from the search").

Units: seconds, square metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mrcr_ompl.scene import Scene


@dataclass(frozen=True)
class PredictionTerms:
    """Model ``vg-exit``'s terms for predicting a plan's executed makespan.

    Attributes
    ----------
    per_robot, growth
        The congestion slow-down per robot beyond the free ones and its growth
        with more (:func:`~mrcr_ompl.oracle.exit_reservation.stretch_of`).
    free
        Other robots on a trip at the same time that slow a drive down not at all.
    reference_area
        Floor area (m^2) at which the slow-down is ``per_robot`` per robot; in a
        workspace of area ``A`` it is ``reference_area / A`` times that.
    meeting_cost
        Seconds a meeting in the room adds to a trip's end.
    """

    per_robot: float = 0.05
    growth: float = 1.0
    free: float = 1.0
    reference_area: float = 25.0
    meeting_cost: float = 1.0

    def __post_init__(self) -> None:
        for name in ("per_robot", "growth", "free", "meeting_cost"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
        if not (math.isfinite(self.reference_area) and self.reference_area > 0.0):
            raise ValueError(f"reference_area: must be a finite number > 0, got {self.reference_area!r}")

    def scale(self, scene: Scene) -> float:
        """The factor on the slow-down in ``scene``'s workspace."""
        return self.reference_area / (scene.workspace.width * scene.workspace.height)


#: The terms every prediction uses unless given others.
PREDICTION = PredictionTerms()
