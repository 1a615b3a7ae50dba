"""Runs: a simulation, and another one when it gets stuck.

**Another run.** A run that ends STUCK or TIMEOUT is simulated again from the
start with the next obstacle time horizon of
``VgRvoSettings.retry_obstacle_horizons``; only when every run fails does the
executor report failure. The plan's ``stats.runs`` says how many it took. Every
run starts from a generator seeded with the same seed, and none starts after the
simulation's wall-clock deadline.

Units: seconds.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from mrcr_ompl.motion.vg_rvo.departures import PathSource
from mrcr_ompl.motion.vg_rvo.settings import VgRvoSettings, VgRvoStatus
from mrcr_ompl.motion.vg_rvo.simulation import VgRvoSimulation
from mrcr_ompl.motion.vg_rvo.state import QueuedTrip
from mrcr_ompl.motion.vg_rvo.transit import TransitSimulation
from mrcr_ompl.scene import Scene

logger = logging.getLogger(__name__)

#: The kind of simulation a run made: the task-plan one or the query mode.
SimulationT = TypeVar("SimulationT", bound=VgRvoSimulation)


@dataclass
class SimulationRun(Generic[SimulationT]):
    """The runs :func:`simulate` made: the last ``simulation`` (solved if any run
    was), its ``status``, the obstacle ``horizon`` (s) it used, and over all runs
    the ``steps``, the stalls resolved, one line per failed run and the safety
    layer's checks (:attr:`VgRvoSimulation.safety_checks`)."""

    status: VgRvoStatus
    simulation: SimulationT
    horizon: float
    steps: int
    stalls: int
    failures: list[str]
    safety_checks: int = 0


def _simulate_with_retries(make: Callable[[VgRvoSettings], SimulationT],
                           settings: VgRvoSettings) -> SimulationRun[SimulationT]:
    """Run ``make(settings)`` with the retry rule of the module docstring; no
    retry once the simulation's wall-clock deadline has passed."""
    steps = stalls = checks = 0
    failures: list[str] = []
    horizons = (settings.obstacle_time_horizon,) + tuple(
        h for h in settings.retry_obstacle_horizons if h != settings.obstacle_time_horizon)
    for horizon in horizons:
        simulation = make(dataclasses.replace(settings, obstacle_time_horizon=horizon))
        status, message = simulation.run()
        steps += simulation.steps
        stalls += simulation.stalls_resolved
        checks += simulation.safety_checks
        if status is VgRvoStatus.SOLVED:
            break
        failures.append(f"obstacle horizon {horizon:g} s: {status.value}: {message}")
        logger.info("vg-rvo: %s after %d steps with obstacle horizon %g s: %s", status.value, simulation.steps,
                    horizon, message)
        if simulation.deadline is not None and time.perf_counter() > simulation.deadline:
            break
    return SimulationRun(status, simulation, horizon, steps, stalls, failures, checks)


def simulate(scene: Scene, paths: PathSource, queues: Sequence[Sequence[QueuedTrip]], *, pick_time: float,
             drop_time: float, lookahead: bool, seed: int, settings: VgRvoSettings = VgRvoSettings(),
             deadline: float | None = None) -> SimulationRun[VgRvoSimulation]:
    """Simulate the robots working through their ``queues`` (see
    :class:`VgRvoSimulation`; a task plan, possibly covering only some objects)
    with the retry rule of the module docstring; the events and trajectories are
    in ``run.simulation``. No plan is made or validated: the executor
    (:func:`mrcr_ompl.execution.concurrent.execute_concurrently`) does that, and the
    simulated cost model (:mod:`mrcr_ompl.execution.vg_rvo_model`) reads the events.
    A run still going at the wall-clock ``deadline`` (``time.perf_counter``) ends
    as TIMEOUT."""
    return _simulate_with_retries(
        lambda attempt: VgRvoSimulation(scene, paths, queues, pick_time=pick_time, drop_time=drop_time,
                                        lookahead=lookahead, settings=attempt, rng=np.random.default_rng(seed),
                                        deadline=deadline),
        settings)


def simulate_transit(scene: Scene, legs: Mapping[int, np.ndarray], present: int, *, seed: int,
                     settings: VgRvoSettings = VgRvoSettings(),
                     deadline: float | None = None) -> SimulationRun[TransitSimulation]:
    """Simulate the legs of a motion query (:class:`TransitSimulation`) with the
    retry rule of the module docstring; every run starts from a generator seeded
    with ``seed``, and none starts after the wall-clock ``deadline``
    (``time.perf_counter``)."""
    return _simulate_with_retries(
        lambda attempt: TransitSimulation(scene, legs, present, attempt, np.random.default_rng(seed), deadline),
        settings)
