"""Time parameterization of robot paths, rest to rest, within every robot's limits.

- :mod:`~mrcr_ompl.timing.planar`: one robot's polyline
  (:func:`time_parameterize`, :class:`MotionLimits`, :class:`TimedPath`);
- :mod:`~mrcr_ompl.timing.synchronized`: a composite path of k robots on one
  clock (:func:`time_synchronized`, :class:`RobotLimits`,
  :class:`SynchronizedTrajectory`, :func:`check_timing`);
- :mod:`~mrcr_ompl.timing.rest_to_rest`, :mod:`~mrcr_ompl.timing.toppra_path`
  and :mod:`~mrcr_ompl.timing.sampling`: what both share (ruckig on straight
  stretches, TOPP-RA on curved ones, uniform sampling), and the least time
  from rest over a distance (:func:`from_rest_time`, for bounds and estimates).

The public names are re-exported here::

    from mrcr_ompl.timing import MotionLimits, TimedPath, time_parameterize, read_only_array

Nothing here knows the world robots move in: a caller that checks collisions
hands its check in (:data:`~mrcr_ompl.timing.synchronized.TrajectoryCheck`).
"""

from mrcr_ompl.timing.planar import FilletPath, MotionLimits, TimedPath, read_only_array, time_parameterize
from mrcr_ompl.timing.rest_to_rest import from_rest_time
from mrcr_ompl.timing.synchronized import (
                                           RobotLimits,
                                           SynchronizedTrajectory,
                                           TrajectoryCheck,
                                           check_timing,
                                           straight_runs,
                                           time_synchronized,
)

__all__ = ["FilletPath", "MotionLimits", "RobotLimits", "SynchronizedTrajectory", "TimedPath", "TrajectoryCheck",
           "check_timing", "from_rest_time", "read_only_array", "straight_runs", "time_parameterize",
           "time_synchronized"]
