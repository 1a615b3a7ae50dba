"""ORCA: the preferred velocities of robots near each other, made reciprocally collision-free.

Near other robots the preferred velocities go through ORCA (Optimal Reciprocal
Collision Avoidance; van den Berg, Guy, Lin, Manocha, "Reciprocal n-Body
Collision Avoidance", ISRR 2011) as bound by pyrvo (RVO2). The moving robots are
ORCA agents; walls, objects still in the world and standing robots are ORCA
obstacles, and the simulator is rebuilt whenever that set changes (RVO2 cannot
remove obstacles). Each step every agent's radius carries a margin, shrunk near
obstacles so that its disc never starts inside one, and its obstacle time
horizon is short on the final approach to its goal.

Where no other robot is near, a robot follows its preferred velocity directly
(ORCA would only make it creep along walls it already clears).

ORCA's velocities are proposals only: the safety layer
(:mod:`~mrcr_ompl.motion.vg_rvo.safety`) decides what is driven.

Units: metres, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pyrvo

from mrcr_ompl.geometry import planar_length, point_footprint_gap, point_segment_gap
from mrcr_ompl.motion.vg_rvo.settings import FINAL_APPROACH, FINAL_OBSTACLE_HORIZON, VgRvoSettings
from mrcr_ompl.motion.vg_rvo.state import Phase, Robot, World


def _ccw(polygon: np.ndarray) -> np.ndarray:
    """The polygon's vertices (k, 2) in counter-clockwise order."""
    x, y = polygon[:, 0], polygon[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return polygon if area > 0 else polygon[::-1].copy()


def _thin_rectangle(start: np.ndarray, end: np.ndarray, half_thickness: float) -> np.ndarray:
    """A wall segment as a thin counter-clockwise rectangle for RVO2."""
    direction = (end - start) / np.linalg.norm(end - start)
    normal = np.array([-direction[1], direction[0]]) * half_thickness
    return _ccw(np.array([start - normal, end - normal, end + normal, start + normal]))


def _disc_polygon(centre: np.ndarray, radius: float, sides: int = 16) -> np.ndarray:
    """A counter-clockwise polygon circumscribing a disc (for standing robots in RVO2)."""
    angles = 2 * math.pi * np.arange(sides) / sides
    outer = radius / math.cos(math.pi / sides)
    return centre[None, :] + outer * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def needs_orca(world: World, robot: Robot, time_horizon: float) -> bool:
    """Whether another robot (other than a parked one, which the roadmap
    avoids) is near enough for ORCA, looking ``time_horizon`` seconds ahead, to
    matter."""
    for other in world.robots:
        if other is robot or other.phase in (Phase.PARKED, Phase.DONE):
            continue
        reach = (robot.radius + other.radius + 0.5
                 + (robot.max_speed + (other.max_speed if other.moving else 0.0)) * time_horizon)
        if planar_length(other.position - robot.position) < reach:
            return True
    return False


def radius_margin(world: World, robot: Robot, margin: float) -> float:
    """The radius margin (m) inside ORCA: ``margin``, but at most half the
    clearance to the nearest wall or object and half the gap to any other
    robot, so that the ORCA disc never starts inside an obstacle and ORCA does
    not see a robot parked near a wall as touching it."""
    x, y = robot.position.tolist()
    box = (x, y, x, y)
    # Only a wall closer than radius + 2 margin lowers the margin.
    walls = world.wall_floats_near(box, robot.radius + 2 * margin)
    if walls:
        wall = min(point_segment_gap(x, y, *wall) for wall in walls)
        margin = min(margin, (wall - robot.radius) / 2)
    footprints = world.footprints_near(box, robot.radius + margin + 0.05)
    if footprints:
        gap = min(point_footprint_gap(x, y, *footprint[:6]) for _, footprint in footprints)
        margin = min(margin, (gap - robot.radius) / 2)
    for other in world.robots:
        # Standing robots are ORCA obstacles; moving ones ORCA pushes apart itself.
        if other is not robot and not other.moving:
            gap = planar_length(other.position - robot.position) - robot.radius - other.radius
            margin = min(margin, gap / 2)
    return max(margin, 0.0)


def obstacle_horizon(robot: Robot, horizon: float) -> float:
    """ORCA's obstacle time horizon (s) for this robot: ``horizon``, but short on
    the final approach, whose last leg the roadmap already keeps clear, so that
    ORCA does not make the robot creep towards a goal beside a wall or object."""
    if robot.aim == len(robot.waypoints) - 1 and planar_length(robot.goal - robot.position) < FINAL_APPROACH:
        return FINAL_OBSTACLE_HORIZON
    return horizon


class OrcaLayer:
    """The pyrvo simulator of one run, rebuilt when the objects present or the
    moving robots change.

    Parameters
    ----------
    world
        The world the robots drive in.
    settings
        The ORCA parameters and the time step.
    """

    def __init__(self, world: World, settings: VgRvoSettings) -> None:
        self.world = world
        self.settings = settings
        self._simulator: pyrvo.RVOSimulator | None = None
        self._agent_of: dict[int, int] = {}
        self._simulator_key: tuple[int, tuple[int, ...]] | None = None

    def velocities(self, preferred: Mapping[int, np.ndarray]) -> dict[int, np.ndarray]:
        """ORCA velocities (m/s) for the moving robots, from their preferred ones
        (robot index -> velocity, every moving robot)."""
        moving = tuple(index for index in preferred)
        key = (self.world.present, moving)
        if key != self._simulator_key:
            self._build_simulator(moving)
            self._simulator_key = key
        simulator = self._simulator
        assert simulator is not None
        for index, agent in self._agent_of.items():
            robot = self.world.robots[index]
            simulator.set_agent_position(agent, (float(robot.position[0]), float(robot.position[1])))
            simulator.set_agent_velocity(agent, (float(robot.velocity[0]), float(robot.velocity[1])))
            velocity = preferred[index]
            simulator.set_agent_pref_velocity(agent, (float(velocity[0]), float(velocity[1])))
            simulator.set_agent_radius(agent, robot.radius + radius_margin(self.world, robot,
                                                                           self.settings.radius_margin))
            simulator.set_agent_time_horizon_obst(agent, obstacle_horizon(robot, self.settings.obstacle_time_horizon))
        simulator.do_step()
        result = {}
        for index, agent in self._agent_of.items():
            velocity = simulator.get_agent_velocity(agent)
            result[index] = np.array([velocity.x, velocity.y], float)
        return result

    def _build_simulator(self, moving: tuple[int, ...]) -> None:
        settings, world = self.settings, self.world
        simulator = pyrvo.RVOSimulator()
        simulator.set_time_step(settings.time_step)
        polygons = [_thin_rectangle(wall[0], wall[1], 1e-3) for wall in world.walls]
        polygons += [_ccw(world.scene.objects[bit].corners()) for bit in range(world.n_objects)
                     if world.present >> bit & 1]
        polygons += [_disc_polygon(robot.position, robot.radius) for robot in world.robots
                     if robot.index not in moving]
        for polygon in polygons:
            answer = simulator.add_obstacle([(float(x), float(y)) for x, y in polygon])
            if answer >= 2 ** 31:
                raise RuntimeError(f"pyrvo refused an obstacle polygon with {len(polygon)} vertices")
        simulator.process_obstacles()
        self._agent_of = {}
        for index in moving:
            robot = world.robots[index]
            agent = simulator.add_agent((float(robot.position[0]), float(robot.position[1])),
                                        settings.neighbor_distance, settings.max_neighbors, settings.time_horizon,
                                        settings.obstacle_time_horizon, robot.radius + settings.radius_margin,
                                        robot.max_speed, (float(robot.velocity[0]), float(robot.velocity[1])))
            if agent >= 2 ** 31:
                raise RuntimeError(f"pyrvo refused agent {robot.name}")
            self._agent_of[index] = agent
        self._simulator = simulator
