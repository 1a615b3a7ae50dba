"""Time parameterization of robot paths, rest to rest.

:mod:`~mrcr_ompl.timing.planar` times one robot's polyline;
the public names are re-exported here::

    from mrcr_ompl.timing import MotionLimits, TimedPath, time_parameterize, read_only_array
"""

from mrcr_ompl.timing.planar import FilletPath, MotionLimits, TimedPath, read_only_array, time_parameterize

__all__ = ["FilletPath", "MotionLimits", "TimedPath", "read_only_array", "time_parameterize"]
