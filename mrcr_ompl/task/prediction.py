"""A plan's predicted makespan: its object orders timed with the prediction's terms.

The search ranks plans by the cost model's cautious timetable; what the model
*predicts* a plan's executed makespan to be is the same per-robot object orders
replayed (:func:`~mrcr_ompl.task.schedule.replay`) by the oracle with model
``vg-exit``'s prediction terms (:meth:`CostOracle.predicting`,
:mod:`mrcr_ompl.oracle.prediction`). Other models predict with the timetable
the search ranked by. Either way the value comes from the cost model alone,
never from an execution.
"""

from __future__ import annotations

from collections.abc import Sequence

from mrcr_ompl.oracle import CostOracle, Retrieval
from mrcr_ompl.oracle.prediction import PREDICTION, PredictionTerms
from mrcr_ompl.task.result import assignment_key
from mrcr_ompl.task.schedule import replay_sequences


def predicted_trips(oracle: CostOracle, trips: Sequence[Retrieval], lookahead: bool,
                    terms: PredictionTerms = PREDICTION) -> list[Retrieval]:
    """The plan of ``trips`` as the cost model predicts it will run: the same
    per-robot object orders timed with the prediction's terms, in decision order.

    Parameters
    ----------
    oracle
        The oracle the plan was made with.
    trips
        The plan's trips in decision order, as the search timed them.
    lookahead
        The plan's lookahead (objects in flight count as gone from their lift).
    terms
        The prediction's terms (model ``vg-exit`` only).

    Returns ``trips`` themselves for models other than ``vg-exit``, and for the
    rare plan whose orders the prediction's timing cannot replay (a robot would
    wait for an object another robot lifts later under the new times; never
    seen on the calibration scenes).
    """
    predicting = oracle.predicting(terms)
    if predicting is oracle:
        return list(trips)
    replayed = replay_sequences(predicting, assignment_key(list(trips), len(oracle.scene.robots)), lookahead)
    return list(trips) if replayed is None else replayed.trips()


def predicted_makespan(oracle: CostOracle, trips: Sequence[Retrieval], lookahead: bool,
                       terms: PredictionTerms = PREDICTION) -> float:
    """The makespan (s) the cost model predicts for the plan of ``trips``: the
    last drop of :func:`predicted_trips` (the search's own makespan, the last
    trip's end, for models other than ``vg-exit``)."""
    return max((trip.end for trip in predicted_trips(oracle, trips, lookahead, terms)), default=0.0)
