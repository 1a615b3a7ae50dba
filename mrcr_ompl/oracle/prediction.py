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
what the vg-rvo executor does with the plans the pipeline returns
(:class:`PredictionTerms`):

* the first other robot on a trip costs nothing (``free``): with two robots,
  the exit and depot rules and the meetings the model books already keep them
  apart, and the drives ran as fast as alone (median error -0.1 % with no
  slow-down at all, against -4 % with the search's);
* each further robot on a trip slows a drive by ``per_robot``, growing with
  the crowd (``growth``), the same in every room (``area_exponent`` 0);
* a meeting costs ``meeting_cost`` seconds.

**Which executions.** By default a plan is the one the execution loop
(:mod:`mrcr_ompl.execution.refinement`) found fastest among tens of
executions, and at k >= 3 those are the executions that met (almost) no
stalls: a stall costs seconds for every robot that yields, and plans a move
apart meet different stalls and execute up to a third apart. So the terms are
fitted to the loop's plans, and they predict an execution without stalls: the
slow-down of robots passing each other and sharing the exit, not the stalls a
plan may run into. Fitted with ``tools/calibrate_prediction.py --loop 56
--grid --keep free,meeting_cost`` (``free`` and ``meeting_cost`` stay as
fitted on k = 2, where they alone decide) on greedy's loop over 72 generated
scenes (k = 3..5, n = 12, 15, 25; seeds 9600-9605 and 9800-9805), disjoint
from the held-out scenes the benchmarks judge on: median signed error -0.7 %,
median absolute 1.4 %, every group of robot count and room size within
+-1.1 %, and an IQR of 2.8 % (the terms fitted before on plans without the
loop: -4.5 %, 4.9 % and 6.9 %; errors as (executed - predicted) /
predicted). A plan executed without the loop (``--no-refine``) that stalls
runs slower than predicted by its stalls (greedy's own plans at k = 3..5:
+6 % median, IQR 13 %); the per-trip breakdown reports them as
``yielding`` (docs/benchmarks.md, "The prediction fitted to the loop's
plans").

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
    reference_area, area_exponent
        Floor area (m^2) at which the slow-down is ``per_robot`` per robot; in a
        workspace of area ``A`` it is ``(reference_area / A) ** area_exponent``
        times that (exponent 0: the same in every room).
    meeting_cost
        Seconds a meeting in the room adds to a trip's end.
    """

    per_robot: float = 0.02
    growth: float = 0.6
    free: float = 1.0
    reference_area: float = 25.0
    meeting_cost: float = 1.0
    area_exponent: float = 0.0

    def __post_init__(self) -> None:
        for name in ("per_robot", "growth", "free", "meeting_cost", "area_exponent"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
        if not (math.isfinite(self.reference_area) and self.reference_area > 0.0):
            raise ValueError(f"reference_area: must be a finite number > 0, got {self.reference_area!r}")

    def scale(self, scene: Scene) -> float:
        """The factor on the slow-down in ``scene``'s workspace."""
        return float((self.reference_area / (scene.workspace.width * scene.workspace.height)) ** self.area_exponent)


#: The terms every prediction uses unless given others.
PREDICTION = PredictionTerms()
