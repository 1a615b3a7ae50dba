"""Query mode: the same machinery answers a multi-robot motion query of :mod:`mrcr_ompl.coupled`.

Each query robot drives one leg (phase ``TRANSIT``) from its start to its goal
along a given visibility-graph polyline; one that starts at its parking spot
leaves under the waiting rule at the depot
(:func:`~mrcr_ompl.motion.vg_rvo.departures.departure_clear`), the others at
once. The robots not in the query stand at their parking spots; no object is
picked. A robot has arrived within
:data:`~mrcr_ompl.motion.vg_rvo.settings.ARRIVAL_TOLERANCE` of its goal and at
rest, and the run is solved when every query robot has arrived. A wall-clock
deadline ends a run as ``TIMEOUT`` too.

Units: metres, seconds.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np

from mrcr_ompl.geometry import planar_length
from mrcr_ompl.motion.roadmap import RoadmapPath
from mrcr_ompl.motion.vg_rvo.departures import departure_clear
from mrcr_ompl.motion.vg_rvo.guidance import start_leg
from mrcr_ompl.motion.vg_rvo.settings import VgRvoSettings
from mrcr_ompl.motion.vg_rvo.simulation import VgRvoSimulation
from mrcr_ompl.motion.vg_rvo.state import Phase
from mrcr_ompl.scene import Scene

logger = logging.getLogger(__name__)

class _NoPaths:
    """The path source of the query mode: its robots are given their legs, so it
    is never asked."""

    def path(self, robot_index: int, object_index: int, present_objects: int) -> RoadmapPath | None:
        raise AssertionError("the query mode asks for no paths")


class TransitSimulation(VgRvoSimulation):
    """Query mode (see the module docstring): the robots of ``legs`` each drive one
    leg; every other robot of the scene stands at its parking spot. Only the
    phase transitions and the makespan differ from :class:`VgRvoSimulation`.

    Parameters
    ----------
    scene
        The instance.
    legs
        Scene robot index -> waypoints (m, 2) in metres, from the robot's start to
        its goal (e.g. :meth:`mrcr_ompl.motion.roadmap.Roadmap.transit_path`).
    present
        Bit mask of the objects in the world (they stay).
    settings
        Simulation parameters.
    rng
        The only source of randomness (sideways pushes of lone stalled robots).
    deadline
        Wall-clock time (``time.perf_counter``) after which the run is TIMEOUT.
    """

    def __init__(self, scene: Scene, legs: Mapping[int, np.ndarray], present: int, settings: VgRvoSettings,
                 rng: np.random.Generator, deadline: float | None = None) -> None:
        # Without objects to take every robot is DONE: a disc standing at its parking spot.
        super().__init__(scene, _NoPaths(), [() for _ in scene.robots], pick_time=scene.pick_duration,
                         drop_time=scene.drop_duration, lookahead=False, settings=settings, rng=rng,
                         deadline=deadline)
        world = self.world
        world.present = present
        world.present_array = np.array([present >> bit & 1 for bit in range(world.n_objects)], bool)
        self.legs = tuple(legs)
        self._waits: set[int] = set()      # robots starting at their parking spot, who obey the waiting rule
        for index, waypoints in legs.items():
            robot = world.robots[index]
            robot.leg = np.asarray(waypoints, float)
            if planar_length(robot.leg[0] - robot.position) < 1e-6:
                self._waits.add(index)
            robot.position = robot.leg[0].copy()
            robot.phase = Phase.PARKED
            # Stall resolution keeps parking spots free for their robots; here, the goals.
            world.homes[index] = robot.leg[-1]
        self.history = [np.array([robot.position.copy() for robot in world.robots])]

    def transitions(self, now: float) -> None:
        """Arrivals at the goals, then departures (under the waiting rule from a
        parking spot)."""
        robots = self.world.robots
        for robot in robots:
            if robot.phase is Phase.TRANSIT and self.arrived(robot):
                robot.phase = Phase.DONE
                robot.velocity = np.zeros(2)
                robot.arrived_at = now
                self.last_activity = now
                logger.debug("t=%.2f %s has arrived", now, robot.name)
        for robot in robots:
            if robot.phase is not Phase.PARKED or robot.leg is None:
                continue
            if robot.index not in self._waits or departure_clear(self.world, robot, robot.leg):
                start_leg(self.world, robot, robot.leg, Phase.TRANSIT, now)
                robot.leg = None
                self.last_activity = now

    def makespan(self) -> float:
        """When the last robot arrived (s); inf while one has not."""
        return max((self.world.robots[index].arrived_at for index in self.legs), default=0.0)

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The legs' robots' motion until the makespan: times ``t`` (N,) in seconds,
        one per step from 0, and positions ``xy`` (N, len(legs), 2) in metres."""
        count = int(round(self.makespan() / self.dt)) + 1
        positions = np.stack(self.history[:count])[:, list(self.legs)]
        return np.arange(len(positions)) * self.dt, positions
