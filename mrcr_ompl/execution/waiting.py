"""The ``vg`` executor: robots keep apart by waiting at the depot.

The task planner decides who takes which object in which order; this executor
replays those decisions in order and makes the motion real:

* each trip is re-planned in the world as it actually is at its decision time
  (objects lifted by committed trips are gone; with lookahead, objects in flight
  count as gone from their actual lift time);
* robots stay apart by *waiting*: a trip leaves its parking spot only when its
  whole timed motion keeps clear of every other robot's committed motion. Parked
  robots need no check, because every robot's roadmap treats the others' parking
  spots as obstacles. A trip delayed this way is still collision-free against the
  objects, since objects only ever disappear.

The makespan of the result is the *executed* one; the planner's belief stays
in the task plan.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mrcr_ompl.execution.result import ExecutionResult, ExecutionStatus
from mrcr_ompl.oracle import CostOracle, Retrieval, trip_samples
from mrcr_ompl.plan_format import MAX_SAMPLE_INTERVAL, Event, RobotTrajectory
from mrcr_ompl.task.result import TaskPlanResult
from mrcr_ompl.task.schedule import plan_retrieval

logger = logging.getLogger(__name__)

#: Step (s) by which a trip's departure is pushed back while it conflicts.
WAIT_STEP = 0.1

#: Clearance (m) kept between robots beyond the sum of their radii, at samples.
ROBOT_CLEARANCE = 0.005


@dataclass
class CommittedTrip:
    """A trip fixed in time: absolute sample times (s) and positions (m)."""

    retrieval: Retrieval
    times: np.ndarray
    xy: np.ndarray

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])


def _shift(retrieval: Retrieval, delay: float) -> Retrieval:
    """The same trip ``delay`` seconds later (every time field moves together)."""
    return dataclasses.replace(retrieval, departure=retrieval.departure + delay, lift=retrieval.lift + delay,
                               end=retrieval.end + delay,
                               passages=tuple((start + delay, end + delay) for start, end in retrieval.passages))


class WaitingExecutor:
    """Replays task decisions with the ``vg`` motion model and waiting.

    Parameters
    ----------
    oracle
        The oracle whose roadmaps and timing the trips use.
    lookahead
        Execute with the same accessibility rule the task planner assumed.
    """

    def __init__(self, oracle: CostOracle, lookahead: bool) -> None:
        self.oracle = oracle
        self.scene = oracle.scene
        self.lookahead = lookahead
        robots = self.scene.robots
        self.homes = np.array([robot.start[:2] for robot in robots], float)
        self.committed: list[list[CommittedTrip]] = [[] for _ in robots]
        self.ready = [0.0] * len(robots)
        self.lift_times: dict[int, float] = {}
        self.last_decision = 0.0

    def _others_positions(self, robot_index: int, times: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """For each other robot moving during ``times``: its positions then and
        which of the times fall inside its trips."""
        result = []
        for other, trips in enumerate(self.committed):
            if other == robot_index:
                continue
            positions = np.repeat(self.homes[other][None, :], len(times), axis=0)
            active = np.zeros(len(times), bool)
            for trip in trips:
                if trip.end < times[0] or trip.start > times[-1]:
                    continue
                inside = (times >= trip.start) & (times <= trip.end)
                positions[inside, 0] = np.interp(times[inside], trip.times, trip.xy[:, 0])
                positions[inside, 1] = np.interp(times[inside], trip.times, trip.xy[:, 1])
                active |= inside
            if active.any():
                result.append((other, positions, active))
        return result

    def _clear(self, robot_index: int, times: np.ndarray, xy: np.ndarray) -> bool:
        robots = self.scene.robots
        for other, positions, active in self._others_positions(robot_index, times):
            # Between samples each robot moves at most max_speed * dt / 2 from the
            # nearer sample, so the sampled distance must exceed this much more.
            between = (robots[robot_index].max_speed + robots[other].max_speed) * MAX_SAMPLE_INTERVAL / 2
            needed = robots[robot_index].radius + robots[other].radius + between + ROBOT_CLEARANCE
            gaps = np.linalg.norm(xy[active] - positions[active], axis=1)
            if gaps.size and gaps.min() < needed:
                return False
        return True

    def _latest_commitment(self) -> float:
        return max((trips[-1].end for trips in self.committed if trips), default=0.0)

    def commit(self, robot_index: int, object_index: int) -> Retrieval | None:
        """Execute the next decision; returns the retrieval as fixed in time, or
        None if the object cannot be retrieved in the executed world."""
        oracle = self.oracle
        decision_time = max(self.ready[robot_index], self.last_decision)
        in_flight = tuple((index, lift) for index, lift in self.lift_times.items() if lift > decision_time)
        unassigned = oracle.all_objects
        for index in self.lift_times:
            unassigned &= ~(1 << index)
        retrieval = plan_retrieval(oracle, unassigned, in_flight, robot_index, object_index, decision_time,
                                   self.lookahead)
        if retrieval is None:
            return None
        times, xy = trip_samples(retrieval, oracle.pick_time, oracle.drop_time)
        delay = 0.0
        # Past the last committed motion nobody else moves, so this loop ends.
        horizon = max(0.0, self._latest_commitment() - retrieval.departure) + WAIT_STEP
        while delay <= horizon and not self._clear(robot_index, times + delay, xy):
            delay += WAIT_STEP
        retrieval = _shift(retrieval, delay)
        self.committed[robot_index].append(CommittedTrip(retrieval, times + delay, xy))
        self.ready[robot_index] = retrieval.end
        self.lift_times[object_index] = retrieval.lift
        self.last_decision = decision_time
        return retrieval

    def trajectories(self, makespan: float) -> dict[str, RobotTrajectory]:
        """Every robot's samples from t = 0 to ``makespan``: parked at its start
        pose between trips, yaw held at the start yaw (the base is omnidirectional)."""
        result = {}
        for robot_index, robot in enumerate(self.scene.robots):
            pieces_t, pieces_xy = [np.array([0.0])], [self.homes[robot_index][None, :]]
            cursor = 0.0
            for trip in self.committed[robot_index]:
                parked_t = _parked_times(cursor, trip.start)
                pieces_t.append(parked_t)
                pieces_xy.append(np.repeat(self.homes[robot_index][None, :], len(parked_t), axis=0))
                # The parked samples end where the trip starts: skip its first sample.
                keep = trip.times > max(cursor, trip.start) + 1e-12
                pieces_t.append(trip.times[keep])
                pieces_xy.append(trip.xy[keep])
                cursor = trip.end
            parked_t = _parked_times(cursor, makespan)
            pieces_t.append(parked_t)
            pieces_xy.append(np.repeat(self.homes[robot_index][None, :], len(parked_t), axis=0))
            t = np.concatenate(pieces_t)
            xy = np.concatenate(pieces_xy)
            result[robot.name] = RobotTrajectory(t, xy[:, 0], xy[:, 1], np.full(len(t), robot.start[2]))
        return result


def _parked_times(start: float, end: float) -> np.ndarray:
    """Sample times in (start, end] at most MAX_SAMPLE_INTERVAL apart; the last is
    ``end``. Empty when end <= start."""
    if end <= start + 1e-12:
        return np.empty(0)
    steps = int(np.ceil((end - start) / MAX_SAMPLE_INTERVAL - 1e-9))
    return start + (end - start) * np.arange(1, steps + 1) / steps


def execute_with_waiting(oracle: CostOracle, task_plan: TaskPlanResult, *, motion_planner: str = "vg",
                         lookahead: bool, seed: int = 0, time_limit: float | None = None,
                         progress: Callable[[int, int], None] | None = None) -> ExecutionResult:
    """Execute a solved task plan, each trip delayed until it is clear of the others.

    Parameters
    ----------
    oracle
        The oracle whose roadmaps and timing the trips use.
    task_plan
        A solved task plan, replayed in decision order.
    motion_planner
        Always ``vg``.
    lookahead
        Execute with the accessibility rule the task planner assumed.
    seed, time_limit
        Unused: the execution is deterministic and takes milliseconds per trip.
    progress
        Receives (trips done, trips in all).

    Returns
    -------
    ExecutionResult
        SOLVED, or INFEASIBLE naming the object a robot cannot retrieve in the
        executed world.
    """
    scene = oracle.scene
    executor = WaitingExecutor(oracle, lookahead)
    events: list[Event] = []
    for done, trip in enumerate(task_plan.trips):
        robot, scene_object = scene.robots[trip.robot_index], scene.objects[trip.object_index]
        executed = executor.commit(trip.robot_index, trip.object_index)
        if executed is None:
            return ExecutionResult(ExecutionStatus.INFEASIBLE, message=f"{scene_object.name}: robot {robot.name} "
                                   "cannot retrieve it in the executed world")
        events.append(Event(robot.name, "pick", scene_object.name, executed.lift - oracle.pick_time, executed.lift))
        events.append(Event(robot.name, "drop", scene_object.name, executed.end - oracle.drop_time, executed.end))
        if progress is not None:
            progress(done + 1, len(task_plan.trips))
    makespan = max((event.end for event in events), default=0.0)
    return ExecutionResult(ExecutionStatus.SOLVED, events, executor.trajectories(makespan))
