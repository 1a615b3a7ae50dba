"""Cost model ``vg-rvo``: retrieval times by simulating the robots together.

The cheap models of :class:`~mrcr_ompl.oracle.CostOracle` time a trip alone
(``vg``) or with the exit booked and a congestion stretch (``vg-exit``). This
model answers the same question -- when does robot r's retrieval of object o
end, given what the robots are already committed to -- by running the
concurrent simulation of :mod:`mrcr_ompl.motion.vg_rvo` on the committed trips
followed by the candidate, and reading the end of the candidate's drop. It is
what execution will do, at the price of one simulation per question (about 0.1
to 2 s): use it to check or refine a handful of decisions, and the cheap model
inside search.

Commitments are the decisions so far, in decision order, as (robot, object)
pairs; a schedule of decisions is simulated from t = 0, each robot working
through its objects in order. Answers are cached by the decision sequence.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mrcr_ompl.execution.concurrent import robot_queues
from mrcr_ompl.motion.vg_rvo import VgRvoSettings, VgRvoStatus, simulate
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.plan_format import Event, RobotTrajectory
from mrcr_ompl.task.result import PlanStatus, TaskPlanResult
from mrcr_ompl.task.schedule import ScheduleState, advance

#: Simulated schedules kept in memory (least recently used are dropped first).
CACHE_SIZE = 256


@dataclass(frozen=True)
class SimulatedSchedule:
    """The outcome of simulating a sequence of decisions.

    ``status`` is SOLVED when every trip ended; then ``events`` are the picks and
    drops, ``trajectories`` the robots' motions (up to the last drop) and
    ``drop_end`` maps each object name to the end of its drop (s). Otherwise
    ``message`` says why (an object no robot can reach in that order, or the
    executor's failure). A schedule of some objects only is not a plan: the
    executor makes and validates plans."""

    status: VgRvoStatus
    events: tuple[Event, ...] = ()
    trajectories: dict[str, RobotTrajectory] = field(default_factory=dict)
    drop_end: dict[str, float] = field(default_factory=dict)
    message: str = ""

    @property
    def makespan(self) -> float:
        """End of the last drop (s); ``inf`` unless solved."""
        if self.status is not VgRvoStatus.SOLVED:
            return float("inf")
        return max(self.drop_end.values(), default=0.0)


class VgRvoModel:
    """Retrieval times under concurrent ``vg-rvo`` execution, by simulation.

    Parameters
    ----------
    oracle
        Supplies paths and the decision rule (its model, ``vg`` or ``vg-exit``,
        sets when each trip may leave and whether it relies on lookahead).
    lookahead
        Whether robots may leave for objects others are about to lift.
    seed
        Seeds the executor's only random choice.
    settings
        Simulation parameters.

    Examples
    --------
    >>> from mrcr_ompl import Scene
    >>> model = VgRvoModel(CostOracle(Scene.load("scenes/special/blocked-pair.json"), model="vg-exit"))
    >>> model.retrieval_time([], "r1", "o2") > 0
    True
    """

    def __init__(self, oracle: CostOracle, lookahead: bool = True, seed: int = 0,
                 settings: VgRvoSettings = VgRvoSettings()) -> None:
        self.oracle = oracle
        self.lookahead = lookahead
        self.seed = seed
        self.settings = settings
        self.simulations = 0
        self.cache_hits = 0
        self._cache: OrderedDict[tuple[tuple[int, int], ...], SimulatedSchedule] = OrderedDict()

    def simulate(self, decisions: Sequence[tuple[int, int]]) -> SimulatedSchedule:
        """Simulate the decisions ((robot index, object index) in decision order)."""
        key = tuple((int(robot), int(scene_object)) for robot, scene_object in decisions)
        if key in self._cache:
            self._cache.move_to_end(key)
            self.cache_hits += 1
            return self._cache[key]
        result = self._simulate(key)
        self._cache[key] = result
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return result

    def _simulate(self, decisions: tuple[tuple[int, int], ...]) -> SimulatedSchedule:
        scene = self.oracle.scene
        state = ScheduleState.initial(len(scene.robots))
        for robot_index, object_index in decisions:
            if state.assigned >> object_index & 1:
                raise ValueError(f"decisions: object {scene.objects[object_index].name} is decided twice")
            following = advance(self.oracle, state, robot_index, object_index, self.lookahead)
            if following is None:
                return SimulatedSchedule(VgRvoStatus.STUCK,
                                         message=f"{scene.robots[robot_index].name} cannot retrieve "
                                         f"{scene.objects[object_index].name} after the decisions before it")
            state = following
        if not decisions:
            return SimulatedSchedule(VgRvoStatus.SOLVED)
        task_plan = TaskPlanResult(PlanStatus.SOLVED, state.trips(), state.makespan)
        self.simulations += 1
        run = simulate(scene, self.oracle, robot_queues(task_plan, len(scene.robots)), pick_time=self.oracle.pick_time,
                       drop_time=self.oracle.drop_time, lookahead=self.lookahead, seed=self.seed,
                       settings=self.settings)
        if run.status is not VgRvoStatus.SOLVED:
            return SimulatedSchedule(run.status, message="; ".join(run.failures))
        events = tuple(sorted(run.simulation.events, key=lambda event: (event.start, event.robot)))
        drop_end = {event.object: event.end for event in events if event.kind == "drop"}
        makespan = run.simulation.makespan()
        return SimulatedSchedule(VgRvoStatus.SOLVED, events, run.simulation.trajectories(makespan), drop_end)

    def _decisions(self, committed: Sequence[tuple[str, str]], robot: str,
                   scene_object: str) -> list[tuple[int, int]]:
        scene = self.oracle.scene
        names = [robot_name for robot_name, _ in committed] + [robot]
        objects = [object_name for _, object_name in committed] + [scene_object]
        return [(scene.robot_index(r), scene.object_index(o)) for r, o in zip(names, objects)]

    def retrieval_time(self, committed: Sequence[tuple[str, str]], robot: str, scene_object: str) -> float:
        """When (s, from t = 0) the robot's drop of the object ends if it takes it
        after the ``committed`` (robot, object) decisions; ``inf`` when that is not
        possible (inaccessible in that order, or the simulation fails)."""
        schedule = self.simulate(self._decisions(committed, robot, scene_object))
        return schedule.drop_end.get(scene_object, float("inf"))

    def trajectory(self, committed: Sequence[tuple[str, str]], robot: str,
                   scene_object: str) -> tuple[np.ndarray, np.ndarray] | None:
        """The robot's simulated motion for this retrieval as (t, xy): absolute
        times (s) and positions (m) from the end of its previous drop (or t = 0)
        to the end of this drop; None when :meth:`retrieval_time` is ``inf``."""
        schedule = self.simulate(self._decisions(committed, robot, scene_object))
        if scene_object not in schedule.drop_end:
            return None
        own = [event for event in schedule.events if event.robot == robot and event.kind == "drop"]
        end = schedule.drop_end[scene_object]
        start = max((event.end for event in own if event.end < end - 1e-9), default=0.0)
        samples = schedule.trajectories[robot]
        t = np.asarray(samples.t, float)
        keep = (t >= start - 1e-9) & (t <= end + 1e-9)
        return t[keep], np.column_stack([np.asarray(samples.x, float)[keep], np.asarray(samples.y, float)[keep]])
