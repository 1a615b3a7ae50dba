"""The ``vg-rvo`` executor: every robot drives at once, ORCA keeps them apart.

Each robot works through its objects in the order of the task plan, on the
visibility-graph paths of the cost oracle, in the VG-RVO simulation of
:mod:`mrcr_ompl.motion.vg_rvo`: ORCA (van den Berg, Guy, Lin, Manocha,
"Reciprocal n-Body Collision Avoidance", ISRR 2009, Springer STAR 70, 2011)
resolves robot-robot conflicts, the speed and acceleration limits hold in the
loop, a braking safety layer commits only motions that can still stop without
contact, stalls are resolved, and a run that ends stuck is simulated again with
other obstacle time horizons. The samples of the simulation, one per time step,
are the plan's trajectories.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from mrcr_ompl.execution.attribution import attribute_trips, summarize_trips
from mrcr_ompl.execution.result import ExecutionResult, ExecutionStatus
from mrcr_ompl.motion.vg_rvo import QueuedTrip, VgRvoSettings, VgRvoStatus, simulate
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.prediction import predicted_trips
from mrcr_ompl.task.result import TaskPlanResult

#: The executor's outcome for each outcome of the simulation.
_STATUS = {VgRvoStatus.SOLVED: ExecutionStatus.SOLVED, VgRvoStatus.STUCK: ExecutionStatus.STUCK,
           VgRvoStatus.TIMEOUT: ExecutionStatus.TIMEOUT}


def robot_queues(task_plan: TaskPlanResult, robots: int) -> list[list[QueuedTrip]]:
    """What the simulation takes from a task plan: for each of the ``robots``, its
    objects in the order of ``task_plan.trips``, each with whether the trip relies
    on lookahead (waits for objects other robots lift) and its booked departure."""
    queues: list[list[QueuedTrip]] = [[] for _ in range(robots)]
    order = sorted(range(len(task_plan.trips)), key=lambda index: (task_plan.trips[index].departure, index))
    rank = {trip_index: place for place, trip_index in enumerate(order)}
    for index, trip in enumerate(task_plan.trips):
        queues[trip.robot_index].append(QueuedTrip(trip.object_index, bool(trip.waited_for), trip.departure,
                                                   rank[index]))
    return queues


def execute_concurrently(oracle: CostOracle, task_plan: TaskPlanResult, *, motion_planner: str = "vg-rvo",
                         lookahead: bool, seed: int, time_limit: float | None = None,
                         progress: Callable[[int, int], None] | None = None,
                         settings: VgRvoSettings = VgRvoSettings()) -> ExecutionResult:
    """Execute a solved task plan with all robots moving at once under VG-RVO.

    Parameters
    ----------
    oracle
        The cost oracle the task plan was made with (its roadmaps give the paths).
    task_plan
        A solved task plan; each robot removes its objects in the order they
        appear in ``task_plan.trips``.
    motion_planner
        Always ``vg-rvo``.
    lookahead
        Whether robots may leave for objects that become accessible once the
        objects other robots are on their way to lift are gone.
    seed
        Seeds the only random choice (sideways pushes of stalled robots).
    time_limit
        Wall-clock seconds the simulation may take (None: no limit); past it
        the result is TIMEOUT. Simulated time is bounded by
        ``settings.max_seconds`` either way.
    progress
        Unused: the simulation reports no progress.
    settings
        Simulation parameters.

    Returns
    -------
    ExecutionResult
        SOLVED, or STUCK / TIMEOUT with a message naming the robots, one line per
        failed run. ``stats`` holds the simulation steps, the stalls resolved,
        the runs it took, the obstacle time horizon of the last one and, when
        solved, ``time_breakdown``: the mean seconds per trip that execution took
        beyond the cost model's prediction (:mod:`mrcr_ompl.task.prediction`), by cause
        (:mod:`mrcr_ompl.execution.attribution`).
    """
    if not task_plan.solved:
        raise ValueError(f"task_plan: status {task_plan.status.value}, only a solved task plan can be executed")
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    run = simulate(oracle.scene, oracle, robot_queues(task_plan, len(oracle.scene.robots)), pick_time=oracle.pick_time,
                   drop_time=oracle.drop_time, lookahead=lookahead, seed=seed, settings=settings, deadline=deadline)
    stats: dict[str, Any] = {"steps": run.steps, "stalls_resolved": run.stalls, "runs": len(run.failures) + 1,
                             "obstacle_time_horizon": run.horizon}
    if run.status is not VgRvoStatus.SOLVED:
        return ExecutionResult(_STATUS[run.status], stats=stats, message="; ".join(run.failures))
    simulation = run.simulation
    # Against the prediction (the same orders timed with the prediction's
    # terms), which is what the plan reports as predicted.
    predicted = predicted_trips(oracle, task_plan.trips, lookahead)
    stats["time_breakdown"] = summarize_trips(attribute_trips(oracle.scene, predicted, simulation,
                                                              oracle.pick_time, oracle.drop_time))
    return ExecutionResult(ExecutionStatus.SOLVED, list(simulation.events),
                           simulation.trajectories(simulation.makespan()), stats)
