"""Execution of a task plan with a coupled multi-robot planner, in rounds.

The task plan fixes, per robot, the objects it removes and their order; this
executor makes the motion with one of :func:`mrcr_ompl.coupled.planners.solve`'s
coupled planners (dRRT*, dRRT, OMPL's planners on the composite space). It is a
small but real version of coupled execution, built to be simple and valid:

* Every robot has a sequence of *legs*: out from its parking spot to a grasp pose
  of its next object (the cost oracle's grasp pose in the world as it is), then
  back to its parking spot carrying the object, and so on.
* Execution goes in *rounds*. At a round's start every robot whose next leg is
  feasible now moves; all of them are planned jointly by one coupled query from
  their current positions to their leg goals, in the world of the objects present
  at the round's start, with the robots that do not move as static discs where
  they stand (at their parking spot or at a grasp pose, holding an object).
* When the motion ends, robots that arrived at a grasp pose pick (``pick_time``;
  the object leaves the world at the pick's end) and robots that arrived home
  drop (``drop_time``). The next round starts when every event of this round has
  ended, so rounds never overlap and each one is checked on its own.
* A leg is not feasible now when its object is not accessible in the present world
  (it waits for the objects the task plan lifts first; no lookahead), when its
  goal overlaps a robot that stays put, or when the coupled planner finds no joint
  motion. In the last case the round is planned again without the latest leg in
  task-plan order (that robot waits a round as a static disc); a leg that fails
  alone waits too. If no robot can move, execution fails naming robots and objects.

Rounds synchronize all robots, so the makespan is usually longer than that of the
``vg`` and ``vg-rvo`` executors, which let robots start and stop independently.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mrcr_ompl.coupled.planners import PLANNING_CLEARANCE, solve
from mrcr_ompl.coupled.query import MultiRobotQuery, MultiRobotResult
from mrcr_ompl.execution.registry import check_scene
from mrcr_ompl.execution.result import ExecutionResult, ExecutionStatus
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.plan_format import MAX_SAMPLE_INTERVAL, Event, RobotTrajectory
from mrcr_ompl.task.result import TaskPlanResult

logger = logging.getLogger(__name__)

#: Seconds one coupled query may take at most (less when the overall limit is near).
QUERY_TIME_LIMIT = 10.0

#: Standing samples are spaced a little under the plan format's interval, so that
#: rounding times to 1e-9 s when a plan is written never exceeds it.
_STANDING_SPACING = MAX_SAMPLE_INTERVAL * (1.0 - 1e-6)


@dataclass(frozen=True)
class _Leg:
    """A robot's next leg: to ``goal`` (m), out to pick ``object_index`` or home to
    drop it; ``rank`` is the leg's trip position in the task plan (lower first)."""

    robot_index: int
    object_index: int
    outbound: bool
    goal: np.ndarray
    rank: int


def _standing_times(start: float, end: float) -> np.ndarray:
    """Sample times in (start, end], at most the plan interval apart, the last
    exactly ``end``; empty when ``end <= start``."""
    if end <= start + 1e-12:
        return np.empty(0)
    steps = math.ceil((end - start) / _STANDING_SPACING)
    return start + (end - start) * np.arange(1, steps + 1) / steps


def _arrival_index(xy: np.ndarray) -> int:
    """Index of the first sample of (N, 2) samples from which the robot stays put."""
    moves = np.flatnonzero(np.any(xy[1:] != xy[:-1], axis=1))
    return int(moves[-1]) + 1 if moves.size else 0


class _RoundExecutor:
    """The state of a coupled execution between rounds (see the module docstring)."""

    def __init__(self, oracle: CostOracle, task_plan: TaskPlanResult, planner: str, seed: int,
                 deadline: float | None, query_time_limit: float) -> None:
        self.oracle = oracle
        self.scene = oracle.scene
        self.planner = planner
        self.seed = seed
        self.deadline = deadline
        self.query_time_limit = query_time_limit
        robots = self.scene.robots
        self.homes = np.array([robot.start[:2] for robot in robots], float)
        self.radii = np.array([robot.radius for robot in robots], float)
        self.positions = self.homes.copy()
        self.present = oracle.all_objects
        # Each robot's objects in task-plan order, with the trip's rank.
        self.queues: list[list[tuple[int, int]]] = [[] for _ in robots]
        for rank, trip in enumerate(task_plan.trips):
            self.queues[trip.robot_index].append((trip.object_index, rank))
        self.carrying: list[tuple[int, int] | None] = [None] * len(robots)
        self.clock = 0.0
        self.times: list[np.ndarray] = [np.zeros(1)]
        self.samples: list[np.ndarray] = [self.positions[None].copy()]
        self.events: list[Event] = []
        self.rounds = 0
        self.queries_solved = 0
        self.queries_failed = 0
        self.most_robots_together = 0
        self.legs_done = 0

    # -- legs ------------------------------------------------------------------------

    @property
    def finished(self) -> bool:
        return not any(self.queues) and all(load is None for load in self.carrying)

    def next_legs(self) -> tuple[list[_Leg], dict[int, str]]:
        """Legs that may start now (by rank), and why each other robot with work waits."""
        legs: list[_Leg] = []
        waiting: dict[int, str] = {}
        names = [o.name for o in self.scene.objects]
        for robot_index in range(len(self.scene.robots)):
            load = self.carrying[robot_index]
            if load is not None:
                legs.append(_Leg(robot_index, load[0], False, self.homes[robot_index], load[1]))
            elif self.queues[robot_index]:
                object_index, rank = self.queues[robot_index][0]
                path = self.oracle.path(robot_index, object_index, self.present)
                if path is None:
                    present = [names[i] for i in range(len(names)) if self.present >> i & 1 and i != object_index]
                    waiting[robot_index] = (f"{names[object_index]} is not accessible yet (present: "
                                            f"{', '.join(present) or 'nothing else'})")
                else:
                    legs.append(_Leg(robot_index, object_index, True, np.asarray(path.waypoints[-1], float), rank))
        legs.sort(key=lambda leg: leg.rank)
        return legs, waiting

    def without_goal_conflicts(self, legs: list[_Leg]) -> list[_Leg]:
        """The legs whose goals keep the planning clearance from each other and from
        the robots that stay put; of two conflicting goals the later leg goes."""
        kept = list(legs)
        while True:
            moving = {leg.robot_index for leg in kept}
            standing = [i for i in range(len(self.scene.robots)) if i not in moving]
            blamed = None
            for position, leg in enumerate(kept):
                needed = self.radii[leg.robot_index] + PLANNING_CLEARANCE
                hits_standing = any(np.linalg.norm(leg.goal - self.positions[i]) < needed + self.radii[i]
                                    + PLANNING_CLEARANCE for i in standing)
                hits_earlier = any(np.linalg.norm(leg.goal - other.goal) < needed + self.radii[other.robot_index]
                                   + PLANNING_CLEARANCE for other in kept[:position])
                if hits_standing or hits_earlier:
                    blamed = position
                    break
            if blamed is None:
                return kept
            del kept[blamed]

    # -- one round -------------------------------------------------------------------

    def remaining_time(self) -> float:
        return math.inf if self.deadline is None else self.deadline - time.perf_counter()

    def query_for(self, legs: list[_Leg]) -> MultiRobotQuery:
        moving = [leg.robot_index for leg in legs]
        standing = [i for i in range(len(self.scene.robots)) if i not in moving]
        static = np.array([[*self.positions[i], self.radii[i]] for i in standing], float).reshape(-1, 3)
        limit = min(self.query_time_limit, self.remaining_time())
        return MultiRobotQuery(self.scene, tuple(moving), self.positions[moving].copy(),
                               np.array([leg.goal for leg in legs], float), self.present, limit,
                               self.seed + self.rounds, f"round-{self.rounds + 1}", static_discs_override=static)

    def plan_round(self, legs: list[_Leg]) -> tuple[list[_Leg], MultiRobotResult | None, dict[int, str]]:
        """The legs that move this round and their joint motion; without a motion,
        why each leg could not move. Drops the latest leg after each failed joint
        query; a leg that fails alone waits this round."""
        retired: dict[int, str] = {}
        while True:
            pool = [leg for leg in legs if leg.robot_index not in retired]
            if not pool:
                return [], None, retired
            trial = self.without_goal_conflicts(pool)
            failed_alone = False
            while trial:
                if self.remaining_time() <= 0:
                    return [], None, retired
                result = solve(self.query_for(trial), self.planner)
                if result.solved:
                    self.queries_solved += 1
                    return trial, result, retired
                self.queries_failed += 1
                logger.debug("round %d: %s found no joint motion for %s: %s", self.rounds + 1, self.planner,
                             ", ".join(self.scene.robots[leg.robot_index].name for leg in trial), result.message)
                if len(trial) == 1:
                    retired[trial[0].robot_index] = f"{self.planner}: {result.message or result.status.value}"
                    failed_alone = True
                    break
                trial = self.without_goal_conflicts(trial[:-1])
            if not failed_alone:
                # Every remaining goal overlaps a robot that stays put: the latest leg waits.
                retired[pool[-1].robot_index] = "its goal overlaps a robot that stays put"

    def execute_round(self, legs: list[_Leg], result: MultiRobotResult) -> None:
        """Append the round's samples and events and advance the world and clock."""
        trajectory = result.trajectory
        if trajectory is None:
            raise RuntimeError(f"{result.planner}: a solved query came back without a trajectory")
        start = self.clock
        moving = [leg.robot_index for leg in legs]
        positions = np.repeat(self.positions[None], len(trajectory.t), axis=0)
        positions[:, moving] = trajectory.xy
        round_end = start + trajectory.duration
        for position, leg in enumerate(legs):
            robot = self.scene.robots[leg.robot_index]
            scene_object = self.scene.objects[leg.object_index]
            arrival = start + float(trajectory.t[_arrival_index(trajectory.xy[:, position])])
            duration = self.oracle.pick_time if leg.outbound else self.oracle.drop_time
            self.events.append(Event(robot.name, "pick" if leg.outbound else "drop", scene_object.name,
                                     arrival, arrival + duration))
            round_end = max(round_end, arrival + duration)
        self.times.append(start + trajectory.t[1:])
        self.samples.append(positions[1:])
        for position, leg in enumerate(legs):
            self.positions[leg.robot_index] = trajectory.xy[-1, position]
        standing = _standing_times(start + trajectory.duration, round_end)
        self.times.append(standing)
        self.samples.append(np.repeat(self.positions[None], len(standing), axis=0))
        for leg in legs:
            if leg.outbound:
                self.queues[leg.robot_index].pop(0)
                self.carrying[leg.robot_index] = (leg.object_index, leg.rank)
                self.present &= ~(1 << leg.object_index)
            else:
                self.carrying[leg.robot_index] = None
            self.legs_done += 1
        self.clock = round_end
        self.rounds += 1
        self.most_robots_together = max(self.most_robots_together, len(legs))

    def stats(self, started: float) -> dict[str, object]:
        """The execution's counters for the plan's ``stats``; ``started`` is its
        ``time.perf_counter`` start."""
        return {"coupled_planner": self.planner, "rounds": self.rounds,
                "coupled_queries_solved": self.queries_solved, "coupled_queries_failed": self.queries_failed,
                "most_robots_per_round": self.most_robots_together,
                "execution_time": round(time.perf_counter() - started, 6)}

    def trajectories(self) -> dict[str, RobotTrajectory]:
        t = np.concatenate(self.times)
        xy = np.concatenate(self.samples)
        return {robot.name: RobotTrajectory(t, xy[:, index, 0].copy(), xy[:, index, 1].copy(),
                                            np.full(len(t), robot.start[2]))
                for index, robot in enumerate(self.scene.robots)}


def execute_in_rounds(oracle: CostOracle, task_plan: TaskPlanResult, *, motion_planner: str, lookahead: bool,
                      seed: int, time_limit: float | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      query_time_limit: float = QUERY_TIME_LIMIT) -> ExecutionResult:
    """Execute a task plan in rounds of joint motions by a coupled planner.

    Parameters
    ----------
    oracle
        The cost oracle the task plan was made with (it gives the grasp poses).
    task_plan
        A solved task plan; each robot removes its objects in the order they
        appear in ``task_plan.trips``.
    motion_planner
        A coupled planner name of :func:`mrcr_ompl.coupled.planners.solve`
        (``drrt-star``, ``drrt``, ``ompl-rrtconnect``, ...).
    lookahead
        Recorded only: execution starts a leg only when its object is
        accessible in the present world.
    seed
        Seeds the coupled queries (round r uses ``seed + r``).
    time_limit
        Wall-clock seconds the whole execution may take (None: no limit).
    progress
        Receives (legs done, legs in all) after each round.
    query_time_limit
        Seconds one coupled query may take (anytime planners use all of it
        unless they prove their answer optimal on their roadmaps first).

    Returns
    -------
    ExecutionResult
        SOLVED, or STUCK / TIMEOUT with a message naming robots and objects.
        ``stats`` holds the planner, the rounds, the coupled queries solved and
        failed, the most robots in one round and the execution's wall time (s).

    Raises
    ------
    ValueError
        For a task plan that is not solved, an unknown planner or more robots
        than a coupled planner takes (naming the field ``motion``).
    """
    planner = motion_planner
    if not task_plan.solved:
        raise ValueError(f"task_plan: status {task_plan.status.value}, only a solved task plan can be executed")
    scene = oracle.scene
    check_scene(planner, scene)
    started = time.perf_counter()
    deadline = None if time_limit is None else started + time_limit
    executor = _RoundExecutor(oracle, task_plan, planner, seed, deadline, query_time_limit)
    total_legs = 2 * len(task_plan.trips)

    def failure(status: ExecutionStatus, message: str) -> ExecutionResult:
        logger.info("coupled execution with %s: %s", planner, message)
        return ExecutionResult(status, stats=executor.stats(started), message=message)

    while not executor.finished:
        if executor.remaining_time() <= 0:
            return failure(ExecutionStatus.TIMEOUT, f"the time limit of {time_limit:g} s ran out after "
                                                    f"{executor.rounds} rounds ({executor.legs_done} of "
                                                    f"{total_legs} legs done)")
        legs, waiting = executor.next_legs()
        moving, result, retired = executor.plan_round(legs)
        if result is None:
            if executor.remaining_time() <= 0:
                return failure(ExecutionStatus.TIMEOUT, f"the time limit of {time_limit:g} s ran out in round "
                                                        f"{executor.rounds + 1} ({executor.legs_done} of "
                                                        f"{total_legs} legs done)")
            reasons = {**waiting, **retired}
            names = [robot.name for robot in scene.robots]
            objects = [o.name for o in scene.objects]
            legs_by_robot = {leg.robot_index: leg for leg in legs}
            lines = []
            for robot_index in sorted(reasons):
                leg = legs_by_robot.get(robot_index)
                what = (f"to {'pick' if leg.outbound else 'drop'} {objects[leg.object_index]}" if leg
                        else f"to pick {objects[executor.queues[robot_index][0][0]]}")
                lines.append(f"{names[robot_index]} ({what}): {reasons[robot_index]}")
            return failure(ExecutionStatus.STUCK, f"no robot can move in round {executor.rounds + 1}: "
                                                  + "; ".join(lines))
        for robot_index, reason in {**waiting, **retired}.items():
            logger.debug("round %d: %s waits (%s)", executor.rounds + 1, scene.robots[robot_index].name, reason)
        executor.execute_round(moving, result)
        if progress is not None:
            progress(executor.legs_done, total_legs)
    return ExecutionResult(ExecutionStatus.SOLVED, list(executor.events), executor.trajectories(),
                           executor.stats(started))
