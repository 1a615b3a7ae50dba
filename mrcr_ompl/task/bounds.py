"""Lower bounds on the makespan that hold for every plan.

Let ``p(o)`` be the shortest trip any robot can make for object o in the emptiest
world, the one where every other object is already gone (the obstacle set only
grows the path, so no trip for o in any plan is shorter). Then for k robots:

* **longest trip**: the robot removing the object with the largest ``p`` finishes
  no earlier than that trip lasts, so ``makespan >= max_o p(o)``;
* **total work / k**: the k robots together spend at least ``sum_o p(o)`` on
  trips, so one of them works at least the average, ``makespan >= sum_o p(o) / k``.

Both assume, as the model does, that trips of one robot do not overlap.
"""

from __future__ import annotations

from mrcr_ompl.oracle import CostOracle


def free_space_trip_times(oracle: CostOracle) -> list[float]:
    """For each object, the shortest trip (s) any robot makes with no other object
    present; ``inf`` when no robot can reach it even then."""
    times = []
    for object_index in range(oracle.n_objects):
        best = float("inf")
        for robot_index in range(len(oracle.scene.robots)):
            path = oracle.path(robot_index, object_index, 1 << object_index)
            if path is not None:
                best = min(best, oracle.trip_duration(robot_index, path))
        times.append(best)
    return times


def makespan_lower_bound(oracle: CostOracle) -> float:
    """The larger of the longest-trip and the total-work bounds (seconds)."""
    times = free_space_trip_times(oracle)
    if not times:
        return 0.0
    return max(max(times), sum(times) / len(oracle.scene.robots))
