"""Jerk-limited, time-optimal rest-to-rest motion of one scalar, by ruckig.

A straight segment of one robot, and a straight run of k robots sharing one
path parameter, are both one-degree-of-freedom point-to-point motions from rest
to rest under constant scalar limits. Ruckig (Berscheid and Kroeger,
"Jerk-limited Real-time Trajectory Generation with Arbitrary Target States",
RSS 2021) solves them exactly and time-optimally. Ruckig's intermediate
waypoints go through a remote service and are never used.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RestToRest", "from_rest_time"]


class RestToRest:
    """Jerk-limited time-optimal rest-to-rest motion of one scalar from 0 to
    ``length`` (ruckig, exact limits): the distance along a straight segment.

    Parameters
    ----------
    length
        Distance to cover (> 0), in metres.
    max_velocity, max_acceleration, max_jerk
        Limits on the scalar, in m/s, m/s^2 and m/s^3.
    what
        Names the motion in the error raised if ruckig fails.

    Attributes
    ----------
    length
        As given, in metres.
    duration
        Time from rest to rest, in seconds.

    Raises
    ------
    RuntimeError
        If ruckig finds no trajectory.
    """

    def __init__(self, length: float, max_velocity: float, max_acceleration: float, max_jerk: float,
                 what: str = "segment") -> None:
        import ruckig

        self.length = float(length)
        problem = ruckig.InputParameter(1)
        problem.current_position = [0.0]
        problem.current_velocity = [0.0]
        problem.current_acceleration = [0.0]
        problem.target_position = [self.length]
        problem.target_velocity = [0.0]
        problem.target_acceleration = [0.0]
        problem.max_velocity = [float(max_velocity)]
        problem.max_acceleration = [float(max_acceleration)]
        problem.max_jerk = [float(max_jerk)]
        self._trajectory = ruckig.Trajectory(1)
        result = ruckig.Ruckig(1).calculate(problem, self._trajectory)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise RuntimeError(f"ruckig failed on a {self.length:.6g} m {what}: {result}")
        self.duration = float(self._trajectory.duration)

    def along(self, times: np.ndarray) -> np.ndarray:
        """Distance covered (m) at each time (s) in [0, duration], clipped to [0, length]."""
        at_time = self._trajectory.at_time
        return np.clip(np.array([at_time(float(t))[0][0] for t in times]), 0.0, self.length)


def from_rest_time(distance: float, max_speed: float, max_accel: float) -> float:
    """Least time (s) to cover ``distance`` (m) starting at rest, ending at any speed."""
    if distance <= 0.0:
        return 0.0
    if distance >= max_speed * max_speed / (2 * max_accel):
        return distance / max_speed + max_speed / (2 * max_accel)
    return float(np.sqrt(2 * distance / max_accel))
