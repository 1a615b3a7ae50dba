"""The loop: robots work through their objects, one time step after another.

Every robot works through its own objects in the order of the task plan: it
leaves its parking spot (:mod:`~mrcr_ompl.motion.vg_rvo.departures`), drives to
a grasp pose of the object, picks it, carries it home and drops it. Each step
the loop ends picks and drops and notes arrivals and departures (the phase
transitions), checks for stalls (:mod:`~mrcr_ompl.motion.vg_rvo.stalls`), and
moves every robot: its preferred velocity
(:mod:`~mrcr_ompl.motion.vg_rvo.guidance`), through ORCA where other robots are
near (:mod:`~mrcr_ompl.motion.vg_rvo.orca`), as the safety layer commits it
(:mod:`~mrcr_ompl.motion.vg_rvo.safety`).

Picks and drops are events during which the robot stands still; an object leaves
the world at the end of its pick. The executor of :mod:`mrcr_ompl.execution.concurrent`
turns a solved simulation into a plan.

Units: metres, seconds.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence

import numpy as np

from mrcr_ompl.geometry import planar_length
from mrcr_ompl.motion.vg_rvo.departures import Departures, PathSource
from mrcr_ompl.motion.vg_rvo.guidance import holding, preferred_velocity, start_leg, update_hold
from mrcr_ompl.motion.vg_rvo.orca import OrcaLayer, needs_orca
from mrcr_ompl.motion.vg_rvo.safety import commit_in_order
from mrcr_ompl.motion.vg_rvo.settings import ARRIVAL_TOLERANCE, RunFailure, VgRvoSettings, VgRvoStatus
from mrcr_ompl.motion.vg_rvo.stalls import check_activity, priority, resolve_stall, stalled_robots
from mrcr_ompl.motion.vg_rvo.state import Phase, QueuedTrip, Robot, World
from mrcr_ompl.plan_format import Event, RobotTrajectory
from mrcr_ompl.scene import Scene

logger = logging.getLogger(__name__)

#: Slack (s) with which an event counts as over at a step time.
_TIME_EPS = 1e-9

#: What a robot does during a step (:attr:`VgRvoSimulation.modes`).
MODE_STANDING, MODE_DRIVING, MODE_HOLDING, MODE_YIELDING = 0, 1, 2, 3


class VgRvoSimulation:
    """One concurrent execution of a task plan (see the module docstring).

    Parameters
    ----------
    scene
        The instance.
    paths
        Supplies the visibility-graph paths.
    queues
        For every robot of the scene, its objects in task-plan order
        (:class:`~mrcr_ompl.motion.vg_rvo.state.QueuedTrip`); a robot with none is
        done at once. Copied: the simulation pops its own.
    pick_time, drop_time
        Duration of one pick and one drop, in seconds.
    lookahead
        Whether a robot may leave for an object that becomes accessible once the
        objects other robots are on their way to lift are gone.
    settings
        Simulation parameters.
    rng
        The only source of randomness (sideways pushes of lone stalled robots).

    Attributes
    ----------
    world
        The robots and the world they drive in.
    events
        The picks and drops so far.
    history
        The robots' positions (k, 2) in metres at every step time so far.
    modes
        For every step so far, what each robot did during it (k,): one of
        :data:`MODE_STANDING`, :data:`MODE_DRIVING`, :data:`MODE_HOLDING` (waiting
        on its path for an awaited object) and :data:`MODE_YIELDING` (yielding,
        driving back from a free spot, or pushed aside by the stall rule).
    departures_at
        (robot index, object index, time in s) of every departure so far.
    steps
        Time steps simulated.
    stalls_resolved
        Stall resolutions, including one that ended the run STUCK.
    choices
        Robot steps that took the limited proposal, the halfway one, the brake.
    last_activity
        Time (s) of the last pick, drop, departure or arrival.
    deadline
        Wall-clock time (``time.perf_counter``) after which a run ends as TIMEOUT; None: no limit.
    """

    def __init__(self, scene: Scene, paths: PathSource, queues: Sequence[Sequence[QueuedTrip]], *,
                 pick_time: float, drop_time: float, lookahead: bool, settings: VgRvoSettings,
                 rng: np.random.Generator, deadline: float | None = None) -> None:
        if len(queues) != len(scene.robots):
            raise ValueError(f"queues: one per robot of the scene ({len(scene.robots)}), got {len(queues)}")
        self.pick_time = pick_time
        self.drop_time = drop_time
        self.settings = settings
        self.rng = rng
        self.dt = settings.time_step
        robots: list[Robot] = []
        for index, robot in enumerate(scene.robots):
            robots.append(Robot(index, robot.name, robot.radius, robot.max_speed, robot.max_accel,
                                robot.reach, np.array(robot.start[:2], float), np.zeros(2), list(queues[index])))
            if not queues[index]:
                # A robot the task plan gives nothing (e.g. the others under `single`) is done at once.
                robots[-1].phase = Phase.DONE
        self.world = World(scene, robots)
        self.departures = Departures(self.world, paths, pick_time, lookahead, settings.schedule,
                                     settings.exit_rule, settings.pose_rule)
        self.orca = OrcaLayer(self.world, settings)
        self.lift_times: dict[int, float] = {}
        self.events: list[Event] = []
        self.history: list[np.ndarray] = [np.array([robot.position.copy() for robot in robots])]
        self.modes: list[np.ndarray] = []
        self.departures_at: list[tuple[int, int, float]] = []
        self.steps = 0
        self.stalls_resolved = 0
        self.choices = [0, 0, 0]
        self.last_activity = 0.0
        self.deadline = deadline

    # -- the loop ---------------------------------------------------------------

    def run(self) -> tuple[VgRvoStatus, str]:
        """Simulate until every drop has ended; returns (status, message)."""
        robots = self.world.robots
        try:
            while True:
                now = self.steps * self.dt
                self.transitions(now)
                if all(robot.phase is Phase.DONE for robot in robots):
                    return VgRvoStatus.SOLVED, ""
                if now > self.settings.max_seconds:
                    busy = ", ".join(f"{r.name} ({r.phase.value})" for r in robots if r.phase is not Phase.DONE)
                    raise RunFailure(VgRvoStatus.TIMEOUT, f"simulated time passed max_seconds "
                                     f"{self.settings.max_seconds:g} s with robots still busy: {busy}")
                if self.deadline is not None and time.perf_counter() > self.deadline:
                    raise RunFailure(VgRvoStatus.TIMEOUT, f"the wall-clock time limit passed at t={now:.1f} s "
                                     "of simulated time")
                self._check_progress(now)
                self.step(now)
        except RunFailure as failure:
            return failure.status, failure.message

    def makespan(self) -> float:
        """End (s) of the last event so far."""
        return max((event.end for event in self.events), default=0.0)

    @property
    def safety_checks(self) -> int:
        """Candidate motions (one robot's step and braking tail) the safety layer
        checked against the world and the other robots: one per robot step that
        took the limited proposal, two for the halfway one or the brake."""
        return self.choices[0] + 2 * (self.choices[1] + self.choices[2])

    # -- phases -----------------------------------------------------------------

    def transitions(self, now: float) -> None:
        """Ends of picks and drops, arrivals and departures at step time ``now``."""
        robots = self.world.robots
        for robot in robots:
            if robot.phase is Phase.PICKING and now >= robot.event_end - _TIME_EPS:
                self._lift(robot, now)
            elif robot.phase is Phase.DROPPING and now >= robot.event_end - _TIME_EPS:
                robot.phase = Phase.PARKED if robot.queue else Phase.DONE
                self.last_activity = now
        for robot in robots:
            if robot.moving and self.arrived(robot):
                self._arrive(robot, now)
        for robot in robots:
            if robot.phase is Phase.PARKED and robot.queue and self.departures.try_depart(robot, now):
                assert robot.target is not None  # try_depart set it
                self.departures_at.append((robot.index, robot.target, now))
                self.last_activity = now

    def _lift(self, robot: Robot, now: float) -> None:
        assert robot.target is not None
        self.world.remove_object(robot.target)
        self.lift_times[robot.target] = robot.event_end
        for other in self.world.robots:
            if other.awaited >> robot.target & 1:
                other.awaited &= ~(1 << robot.target)
                update_hold(self.world, other)
        back = robot.waypoints[::-1].copy()
        back[0] = robot.position
        start_leg(self.world, robot, back, Phase.RETURNING, now)
        self.last_activity = now

    def arrived(self, robot: Robot) -> bool:
        """Whether the moving robot has reached the end of its leg, at rest: within
        :data:`ARRIVAL_TOLERANCE` of it, and in reach of its object (outbound) or
        inside the depot (returning)."""
        if planar_length(robot.goal - robot.position) > ARRIVAL_TOLERANCE:
            return False
        if planar_length(robot.velocity) > robot.max_accel * self.dt * (1 + 1e-9):
            return False
        if robot.phase is Phase.TRANSIT:
            return True
        if robot.phase is Phase.OUTBOUND:
            assert robot.target is not None
            distance = float(self.world.objects.distances(robot.position[None, :])[0, robot.target])
            return distance <= robot.radius + robot.reach - 1e-3
        xmin, ymin, xmax, ymax = self.world.scene.depot_bounds()
        x, y = robot.position
        return xmin + 1e-6 <= x <= xmax - 1e-6 and ymin + 1e-6 <= y <= ymax - 1e-6

    def _arrive(self, robot: Robot, now: float) -> None:
        assert robot.target is not None
        robot.velocity = np.zeros(2)
        robot.resolutions = 0
        robot.yielding = None
        robot.push = None
        name = self.world.scene.objects[robot.target].name
        if robot.phase is Phase.OUTBOUND:
            robot.phase = Phase.PICKING
            robot.event_end = now + self.pick_time
            self.events.append(Event(robot.name, "pick", name, now, robot.event_end))
        else:
            robot.phase = Phase.DROPPING
            robot.event_end = now + self.drop_time
            self.events.append(Event(robot.name, "drop", name, now, robot.event_end))
        self.last_activity = now
        logger.debug("t=%.2f %s starts its %s of %s", now, robot.name, robot.phase.value, name)

    # -- progress and stalls ---------------------------------------------------------

    def _check_progress(self, now: float) -> None:
        stall_seconds = self.settings.stall_seconds
        check_activity(self.world, now, self.last_activity, self.departures.held)
        for robot in stalled_robots(self.world, now, stall_seconds):
            # An earlier resolution in this step may have reset the robot's progress.
            if now - robot.progress_time > stall_seconds:
                # Counted even when the resolution ends the run STUCK.
                self.stalls_resolved += 1
                resolve_stall(self.world, robot, now, stall_seconds, self.rng)

    # -- one step -------------------------------------------------------------------------

    def step(self, now: float) -> None:
        """Advance every robot by one time step from step time ``now`` (s): the
        preferred velocities, through ORCA for robots near others, committed by
        the safety layer in priority order."""
        dt = self.dt
        world = self.world
        moving = [robot for robot in world.robots if robot.moving]
        preferred = {robot.index: preferred_velocity(world, robot, now, dt) for robot in moving}
        proposals = dict(preferred)
        interacting = [robot for robot in moving if needs_orca(world, robot, self.settings.time_horizon)]
        if interacting:
            orca = self.orca.velocities(preferred)
            for robot in interacting:
                proposals[robot.index] = orca[robot.index]
        order = sorted(moving, key=lambda robot: priority(world, robot), reverse=True)
        self.modes.append(self._modes(now))
        committed = commit_in_order(world, order, proposals, dt)
        for robot in order:
            self.choices[robot.last_choice] += 1
        for robot in moving:
            velocity, _ = committed[robot.index]
            robot.velocity = velocity
            robot.position = robot.position + velocity * dt
        self.steps += 1
        self.history.append(np.array([robot.position.copy() for robot in world.robots]))

    def _modes(self, now: float) -> np.ndarray:
        """What every robot does during the step from ``now`` (see :attr:`modes`)."""
        modes = np.full(len(self.world.robots), MODE_STANDING, np.int8)
        for robot in self.world.robots:
            if not robot.moving:
                continue
            if robot.yielding is not None or robot.detour is not None or (robot.push is not None
                                                                          and now < robot.push.until):
                modes[robot.index] = MODE_YIELDING
            elif holding(robot):
                modes[robot.index] = MODE_HOLDING
            else:
                modes[robot.index] = MODE_DRIVING
        return modes

    # -- output -----------------------------------------------------------------------------

    def trajectories(self, makespan: float) -> dict[str, RobotTrajectory]:
        """Samples every time step from t = 0 to the makespan (the last interval may
        be shorter); yaw held at the start yaw."""
        positions = np.stack(self.history)
        times = np.arange(len(positions)) * self.dt
        keep = times < makespan - 1e-9
        times, positions = times[keep], positions[keep]
        if makespan > 0.0:
            times = np.append(times, makespan)
            positions = np.concatenate([positions, positions[-1:]])
        result = {}
        for index, robot in enumerate(self.world.scene.robots):
            result[robot.name] = RobotTrajectory(times.copy(), positions[:, index, 0].copy(),
                                                 positions[:, index, 1].copy(), np.full(len(times), robot.start[2]))
        return result
