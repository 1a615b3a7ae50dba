"""vg-rvo as a coupled planner: the concurrent executor answers a motion query.

Each query robot gets the shortest path from its start to its goal on the
reduced visibility graph of the query's world (:meth:`mrcr_ompl.motion.roadmap.
Roadmap.transit_path`: objects in ``query.present``, the parked robots
``query.static_discs`` and the walls, inflated by the robot radius plus the
roadmap's clearance margin). When it can, the path also keeps off the places
where the other query robots stand: their parking spots (where robots wait
before they leave, as the MRCR executor's paths do) and their goals (where they
stand once arrived). A path through either left a robot stalled behind a
standing one for good (measured on exit-swap-k5-s0 and exit-swap-k6-s2); when
no such path exists, the parking spots and then the goals are ignored. Other
query robots are otherwise ignored. The robots then
drive their paths all at once in the vg-rvo simulation's query mode
(:func:`mrcr_ompl.motion.vg_rvo.simulate_transit`): ORCA resolves robot-robot
conflicts, the speed and acceleration limits are applied in the loop, a braking
safety layer commits only motions that can still stop without contact, stalls
are resolved, and a failed run is repeated with the other obstacle horizons.

Unlike the geometric planners, the answer is already timed: the trajectory is
the simulation's samples, one per time step (0.05 s), and the composite path is
the same samples. :func:`mrcr_ompl.coupled.planners.solve` therefore checks it as
it is, without retiming. A robot counts as arrived within
:data:`~mrcr_ompl.motion.vg_rvo.ARRIVAL_TOLERANCE` (1 cm) of its goal and at
rest, so the trajectory ends within that distance of the goals, not exactly on
them.

Statistics: ``collision_checks`` counts the safety layer's checks of candidate
motions (:attr:`~mrcr_ompl.motion.vg_rvo.VgRvoSimulation.safety_checks`, each a
robot's next step with its braking tail against the world and the other robots,
over all runs); ``path_length`` is the sum of the robots' travelled lengths (m);
``makespan`` the time (s) at which the last robot arrived; ``time_to_first`` the
planning time, since vg-rvo produces a single answer.

References: J. van den Berg, S. J. Guy, M. Lin, D. Manocha, "Reciprocal n-Body
Collision Avoidance", ISRR 2009 (Springer STAR 70, 2011), for ORCA; T.
Lozano-Pérez and M. A. Wesley, CACM 1979, for visibility graphs.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from mrcr_ompl.coupled.query import MultiRobotQuery, MultiRobotResult, QueryStats, QueryStatus, path_length
from mrcr_ompl.motion.roadmap import Roadmap, RoadmapSettings
from mrcr_ompl.motion.vg_rvo import VgRvoSettings, VgRvoStatus, simulate_transit
from mrcr_ompl.timing import SynchronizedTrajectory

logger = logging.getLogger(__name__)

PLANNER_NAME = "vg-rvo"


def query_obstacle_mask(query: MultiRobotQuery) -> int:
    """The roadmap obstacle mask of the query's world: the present objects (bits
    ``i``) and the parking spots of the robots not in the query (bits ``n + j``)."""
    n_objects = len(query.scene.objects)
    mask = query.present
    for robot_index in range(len(query.scene.robots)):
        if robot_index not in query.robot_indices:
            mask |= 1 << (n_objects + robot_index)
    return mask


def transit_legs(query: MultiRobotQuery, settings: RoadmapSettings) -> tuple[dict[int, np.ndarray], str]:
    """Each query robot's visibility-graph path (m, 2) in metres from its start
    to its goal, keyed by scene robot index in query order (see the module
    docstring); with an empty dict, the message naming a robot without a path."""
    goals = np.column_stack([query.goals, query.radii])
    roadmaps: dict[float, Roadmap] = {}
    n_objects = len(query.scene.objects)
    world = query_obstacle_mask(query)
    legs: dict[int, np.ndarray] = {}
    for position, robot_index in enumerate(query.robot_indices):
        robot = query.scene.robots[robot_index]
        if robot.radius not in roadmaps:
            roadmaps[robot.radius] = Roadmap(query.scene, robot.radius, settings, extra_discs=goals)
        roadmap = roadmaps[robot.radius]
        parking = sum(1 << (n_objects + other) for other in query.robot_indices if other != robot_index)
        standing = sum(1 << (roadmap.first_extra_bit + other) for other in range(query.robots) if other != position)
        for mask in (world | parking | standing, world | parking, world):
            path = roadmap.transit_path(query.starts[position], query.goals[position], mask)
            if path is not None:
                legs[robot_index] = path.waypoints
                break
        else:
            return {}, f"{robot.name}: no visibility-graph path from its start to its goal"
    return legs, ""


def solve_vg_rvo(query: MultiRobotQuery, clearance: float,
                 settings: VgRvoSettings = VgRvoSettings()) -> MultiRobotResult:
    """Answer ``query`` with vg-rvo (see the module docstring).

    Parameters
    ----------
    query
        The motion query; ``time_limit`` (s) bounds the wall-clock time, ``seed``
        seeds the only random choice (sideways pushes of lone stalled robots).
    clearance
        Metres beyond the radius the visibility graph keeps from obstacles, at
        least the roadmap's own clearance margin (0.03 m). The simulation itself
        keeps only its small buffers (about 1 mm).
    settings
        Simulation parameters.

    Returns
    -------
    MultiRobotResult
        SOLVED with ``trajectory`` (samples every ``settings.time_step`` seconds,
        from the starts to within 1 cm of the goals, all robots at rest at the
        end) and ``path`` the same samples; TIMEOUT when the time limit (or the
        simulated ``settings.max_seconds``) passed; FAILED when a robot has no
        visibility-graph path or the robots stay stuck.
    """
    started = time.perf_counter()
    deadline = started + query.time_limit
    stats = QueryStats()
    margin = max(RoadmapSettings().clearance_margin, clearance)
    legs, message = transit_legs(query, RoadmapSettings(clearance_margin=margin))
    if not legs:
        stats.planning_time = time.perf_counter() - started
        return MultiRobotResult(QueryStatus.FAILED, PLANNER_NAME, stats=stats, message=message)
    run = simulate_transit(query.scene, legs, query.present, seed=query.seed, settings=settings, deadline=deadline)
    stats.planning_time = time.perf_counter() - started
    stats.collision_checks = run.safety_checks
    if run.status is not VgRvoStatus.SOLVED:
        status = QueryStatus.TIMEOUT if run.status is VgRvoStatus.TIMEOUT else QueryStatus.FAILED
        return MultiRobotResult(status, PLANNER_NAME, stats=stats, message="; ".join(run.failures))
    t, xy = run.simulation.samples()
    stats.path_length = path_length(xy)
    stats.makespan = float(t[-1])
    stats.time_to_first = stats.planning_time
    logger.info("vg-rvo answered %s in %.2f s: makespan %.2f s, %d steps, %d stalls resolved, %d run(s)",
                query.name, stats.planning_time, stats.makespan, run.steps, run.stalls, len(run.failures) + 1)
    return MultiRobotResult(QueryStatus.SOLVED, PLANNER_NAME, xy, SynchronizedTrajectory(t, xy), stats)
