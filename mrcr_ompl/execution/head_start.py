"""Execution in the loop beside the task planner: greedy's plan, judged while the planner searches.

With a time limit and execution in the loop
(:mod:`mrcr_ompl.execution.refinement`), a planner that searches for tens of
seconds (dp at n = 15, which takes 25-35 s there; astar on an instance it
cannot settle quickly) leaves the loop less time than greedy's, which plans in
a second. The planner uses one core (cpsat two:
:func:`~mrcr_ompl.task.registry.planner_cores`). On a machine with one more,
:class:`HeadStart` forks a process that makes greedy's plan and runs the loop
from it (greedy's plan executed, the model's optima near it, local search on
executed makespan) while the planner searches. When the planner returns,
:meth:`HeadStart.collect` stops it and hands its executions to the loop after
the planner (``refine(known=...)``): the best of them joins the pool, so that
loop starts where greedy's loop got to, and nothing is executed twice.

The child streams each execution through a pipe as it ends, and a thread of
the parent reads them as they come (a pipe holds less than one execution), so
stopping the child loses at most the execution it is running; it checks the
stop between executions and is terminated at collection. It executes with
the executor and seed of the loop after it, so its results are the loop's own.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import pickle
import threading
from multiprocessing.connection import Connection
from multiprocessing.synchronize import Event

from mrcr_ompl.execution.refinement import KnownExecutions, can_fork_workers, refine
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.greedy import plan_greedy

logger = logging.getLogger(__name__)

#: Seconds :meth:`HeadStart.collect` waits for the child to end by itself once
#: told to stop, before terminating it.
STOP_GRACE = 0.2


class HeadStart:
    """Greedy's loop in a forked process, for at most ``seconds``; collect its
    executions with :meth:`collect` (the constructor starts it).

    Parameters
    ----------
    oracle
        The planner's oracle (forked with the process: the child's queries do
        not fill the parent's memory cache).
    motion_planner, lookahead, seed
        As for :func:`~mrcr_ompl.execution.refinement.refine`.
    seconds
        The child's loop budget (s): the planner's share of the time limit.
    """

    def __init__(self, oracle: CostOracle, motion_planner: str, lookahead: bool, seed: int,
                 seconds: float) -> None:
        context = multiprocessing.get_context("fork")
        self._receiver, sender = context.Pipe(duplex=False)
        self._stop = context.Event()
        self._process = context.Process(target=_run, args=(sender, self._stop, oracle, motion_planner, lookahead,
                                                           seed, seconds), daemon=True)
        self._process.start()
        sender.close()  # the child's end: once the child is gone, reading ends at EOF
        self._known = KnownExecutions()
        self._reader = threading.Thread(target=self._read, name="head-start-reader", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        """Keep what the child sends until its end of the pipe closes."""
        try:
            while True:
                key, entry, seconds = self._receiver.recv()
                self._known.executed[key] = entry
                self._known.durations.append(seconds)
        except (EOFError, OSError, ValueError, pickle.UnpicklingError):  # closed, or cut by the termination
            pass

    def collect(self) -> KnownExecutions:
        """Stop the child and return the executions it finished (none if it
        made none)."""
        self._stop.set()
        self._process.join(STOP_GRACE)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self._reader.join()
        self._receiver.close()
        logger.debug("head start: %d plans executed beside the planner, best %.3f s", len(self._known.executed),
                     min((entry[0] for entry in self._known.executed.values()), default=math.inf))
        return self._known


def head_start_applies(workers: int, seconds: float | None, deterministic: bool, planner_cores: int = 1) -> bool:
    """Whether to run :class:`HeadStart` beside a planner: with a time limit
    (``seconds``, the planner's share), more ``workers`` (cores for the loop)
    than the planner searches on, and a machine that forks; not for a
    deterministic plan (what the child finishes before the planner depends on
    the clock)."""
    return seconds is not None and workers > planner_cores and not deterministic and can_fork_workers()


def _run(sender: Connection, stop: Event, oracle: CostOracle, motion_planner: str, lookahead: bool, seed: int,
         seconds: float) -> None:
    """The child: greedy's plan and the loop from it, each execution sent as it ends."""
    try:
        greedy = plan_greedy(oracle, lookahead)
        if greedy.solved and not stop.is_set():
            refine(oracle, greedy, motion_planner=motion_planner, lookahead=lookahead, seed=seed, seconds=seconds,
                   add_greedy=False, workers=1, stop=stop.is_set,
                   on_executed=lambda key, entry, seconds: sender.send((key, entry, seconds)))
    except Exception:  # the parent goes on without the head start
        logger.exception("head start failed")
    finally:
        sender.close()
