"""Lower bounds on the makespan that hold for every valid plan.

For each object o, ``p(o)`` bounds from below the duration of *any* trip for it,
by any robot, in any world:

* the robot's centre starts at its parking spot h, must cross the exit wall
  through the gap shrunk by its radius (it keeps at least its radius from the gap
  ends), and must end within ``radius + reach`` of o's rectangle (the reach rule).
  So the drive out is at least ``L = min over crossing points g of |h - g| +
  max(0, dist(g, o) - radius - reach)``, and the drive back just as long;
* no rest-to-rest motion over a distance L with |v| <= v_max and |a| <= a_max is
  faster than the bang-bang profile: ``T(L) = L / v_max + v_max / a_max`` (or
  ``2 sqrt(L / a_max)`` when it never reaches v_max);
* so ``p(o) = min over robots of 2 T(L) + pick_time + drop_time``.

The function minimized over g is 2-Lipschitz, so sampling it with spacing s and
subtracting s keeps the bound valid. Then, for k robots:

* **longest trip**: whoever removes the object with the largest ``p`` finishes no
  earlier, so ``makespan >= max_o p(o)``;
* **total work / k**: the robots' trips do not overlap per robot and add up to at
  least ``sum_o p(o)``, so one robot works at least the average:
  ``makespan >= sum_o p(o) / k``.
"""

from __future__ import annotations

import numpy as np

from mrcr_ompl.geometry import ObjectArrays
from mrcr_ompl.scene import Scene

#: Crossing points sampled along the exit gap.
GAP_SAMPLES = 400


def bang_bang_time(distance: float, max_speed: float, max_accel: float) -> float:
    """Least time (s) to cover ``distance`` (m) from rest to rest."""
    if distance <= 0.0:
        return 0.0
    if distance >= max_speed * max_speed / max_accel:
        return distance / max_speed + max_speed / max_accel
    return 2.0 * float(np.sqrt(distance / max_accel))


def trip_time_lower_bounds(scene: Scene) -> list[float]:
    """``p(o)`` for every object, in seconds (see the module docstring)."""
    (x0, y0), (x1, y1) = scene.exit_segment()
    objects = ObjectArrays.from_scene(scene)
    fixed = scene.pick_duration + scene.drop_duration
    bounds = [np.inf] * len(scene.objects)
    gap_direction = np.array([x1 - x0, y1 - y0]) / scene.exit.width
    for robot in scene.robots:
        usable = scene.exit.width - 2 * robot.radius
        if usable < 0:
            continue
        along = np.linspace(robot.radius, robot.radius + usable, GAP_SAMPLES)
        crossings = np.array([x0, y0]) + along[:, None] * gap_direction
        spacing = usable / (GAP_SAMPLES - 1)
        to_gap = np.linalg.norm(crossings - np.array(robot.start[:2]), axis=1)
        beyond = np.maximum(0.0, objects.distances(crossings) - robot.radius - robot.reach)
        shortest = np.maximum(0.0, (to_gap[:, None] + beyond).min(axis=0) - spacing)
        for index, distance in enumerate(shortest):
            trip = 2 * bang_bang_time(float(distance), robot.max_speed, robot.max_accel) + fixed
            bounds[index] = min(bounds[index], trip)
    return bounds


def makespan_lower_bound(scene: Scene) -> float:
    """The larger of the longest-trip and total-work/k bounds (seconds)."""
    bounds = trip_time_lower_bounds(scene)
    if not bounds:
        return 0.0
    return max(max(bounds), sum(bounds) / len(scene.robots))
