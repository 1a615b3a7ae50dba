"""One benchmark run in a fresh Python process started with :mod:`subprocess`:
what a task of a remote executor (a Dask worker) runs.

The local executor (:func:`mrcr_ompl.bench.runner.run_in_fresh_processes`)
starts its fresh processes with :mod:`multiprocessing`. A Dask worker is a
daemonic process, and daemonic processes may not start :mod:`multiprocessing`
children, so a worker starts the same fresh interpreter through
:mod:`subprocess` instead (``python -m mrcr_ompl.bench.fresh_process``): the task's
``execute`` function and the task go in pickled on its stdin, the record comes
back pickled on its stdout. The run inside is the same call as in the local
executor, under the same :func:`~mrcr_ompl.bench.runner.worker_guard` (wall-clock
watchdog, memory limit, C++ output sent away from stdout), and the child ends
when the process that started it ends (:func:`~mrcr_ompl.bench.runner.end_with_parent`),
so killing a Dask worker leaves no planner running on.

A child that dies is judged as the local executor judges a dead worker: one
that reached its guard is a run stopped by the guard; one that died earlier is
run once more, then recorded as dead. The messages are the local executor's, so
the two executors write the same records for the same runs.
"""

from __future__ import annotations

import logging
import os
import pickle
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mrcr_ompl.bench.runner import PARENT_GUARD_SLACK, GuardedTask, end_with_parent

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())


@dataclass(frozen=True)
class FreshOutcome:
    """What became of one run in a fresh process.

    Exactly one of ``record`` (the dict ``execute`` returned) and ``failure`` (a
    message: the run crashed, died or was stopped) is set. ``started_at`` is the
    Unix time the last attempt started, ``elapsed`` its wall-clock seconds.
    """

    record: dict | None
    failure: str | None
    started_at: float
    elapsed: float


def run_in_subprocess(execute: Callable[[Any], dict], task: GuardedTask) -> FreshOutcome:
    """Run ``execute(task)`` in a fresh Python process and wait for it.

    Parameters
    ----------
    execute
        A module-level function (it is pickled by name) that runs one task and
        returns its record as a dict, e.g. :func:`mrcr_ompl.bench.compare.execute_run`.
    task
        The task; the child is killed if it is still running
        :data:`~mrcr_ompl.bench.runner.PARENT_GUARD_SLACK` seconds after
        ``task.guard_seconds``.

    Returns
    -------
    FreshOutcome
        The record, or the failure message of the local executor for the same fate.
    """
    # The import path first, as multiprocessing's spawn hands it on: ``execute`` is
    # unpickled by module name, and its module must be found as it is here.
    payload = (pickle.dumps(sys.path, protocol=pickle.HIGHEST_PROTOCOL)
               + pickle.dumps((execute, task, os.getpid()), protocol=pickle.HIGHEST_PROTOCOL))
    for attempt in range(2):
        started_at, started = time.time(), time.monotonic()
        child = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE)
        try:
            output, errors = child.communicate(payload, timeout=task.guard_seconds + PARENT_GUARD_SLACK)
        except subprocess.TimeoutExpired:
            logger.warning("a run did not stop at its guard; killing its process")
            child.kill()
            output, errors = child.communicate()
        except BaseException:
            child.kill()
            child.wait()
            raise
        elapsed = time.monotonic() - started
        if child.returncode == 0:
            try:
                kind, value = pickle.loads(output)
            except Exception as error:  # noqa: BLE001 - a result that does not unpickle is a failed run
                return FreshOutcome(None, f"{type(error).__name__}: {error}", started_at, elapsed)
            if kind == "record":
                return FreshOutcome(value, None, started_at, elapsed)
            return FreshOutcome(None, str(value), started_at, elapsed)
        logger.debug("run process exited %s: %s", child.returncode, errors.decode(errors="replace")[-2000:])
        if elapsed >= task.guard_seconds:
            return FreshOutcome(None, f"stopped by the wall-clock guard after {elapsed:.1f} s "
                                      f"(time limit {task.time_limit:g} s)", started_at, elapsed)
        if attempt == 0:
            continue
        return FreshOutcome(None, "the worker process died (killed or crashed hard)", started_at, elapsed)
    raise AssertionError("unreachable")


def _child_main() -> None:
    """The fresh process: read the import path and (execute, task, parent pid)
    from stdin, run it, write ``("record", dict)`` or ``("error", message)`` to stdout."""
    # Only the result goes to stdout: anything printed on descriptor 1 (planners'
    # C++ output) goes to stderr until the run's guard sends it away.
    result_stream = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.path[:] = pickle.load(sys.stdin.buffer)
    execute, task, parent_pid = pickle.load(sys.stdin.buffer)
    end_with_parent(parent_pid)
    try:
        outcome: tuple[str, Any] = ("record", execute(task))
    except Exception as error:  # noqa: BLE001 - reported as the local executor reports a raising worker
        outcome = ("error", f"{type(error).__name__}: {error}")
    pickle.dump(outcome, result_stream, protocol=pickle.HIGHEST_PROTOCOL)
    result_stream.close()


if __name__ == "__main__":
    _child_main()
