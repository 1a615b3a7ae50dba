"""The cost oracle: what a retrieval costs, for task planners and for TAMP code.

:class:`CostOracle` answers, for a world (objects present, robots' commitments)
and a candidate (robot, object): is the object accessible, with and without
lookahead, when does the retrieval end, and what is its timed trajectory. Its
cost models are ``vg`` (each trip timed alone on the visibility graph) and
``vg-exit`` (the exit booked as a resource, drives stretched by congestion,
:mod:`mrcr_ompl.oracle.exit_reservation`, departures kept clear of meetings in
the room, :mod:`mrcr_ompl.oracle.meetings`). Answers are cached in memory and, on
request, on disk (:mod:`mrcr_ompl.oracle.cache`).
"""

from mrcr_ompl.oracle.cost_oracle import ORACLE_MODELS, ORACLE_VERSION, CostOracle, OracleStats
from mrcr_ompl.oracle.meetings import TripUnderWay
from mrcr_ompl.oracle.retrieval import Retrieval, trip_samples
from mrcr_ompl.oracle.world import RobotCommitment, WorldState

__all__ = ["ORACLE_MODELS", "ORACLE_VERSION", "CostOracle", "OracleStats", "Retrieval",
           "RobotCommitment", "TripUnderWay", "WorldState", "trip_samples"]
