"""Where a sweep's runs go: a process pool on this machine, or a Dask cluster.

Both executors run every task in a fresh process under the same guard and hand
every record to the caller, in this process, as it comes; the caller (the
journal) is the only writer. They differ only in where the fresh processes
start:

* ``local`` (the default): :func:`mrcr_ompl.bench.runner.run_in_fresh_processes`,
  at most ``jobs`` spawned processes at a time on this machine;
* ``dask``: every task is a Dask task that starts the run's fresh process on a
  worker (:func:`mrcr_ompl.bench.fresh_process.run_in_subprocess`). With no
  scheduler address a :class:`distributed.LocalCluster` of ``jobs`` single-thread
  worker processes is started for the sweep and closed after it; with one, the
  cluster's workers run as many runs at a time as they have threads. The task
  carries the run's documents (query or scene), so workers need the package
  installed but none of the sweep's files.

A worker killed in the middle of a run makes the scheduler run the task again on
another worker (up to Dask's ``distributed.scheduler.allowed-failures``; after
that the run is recorded as dead). A lost scheduler ends the sweep with
:class:`ExecutorError`; the journal keeps every finished run, so the same
command run again resumes.
"""

from __future__ import annotations

import logging
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from mrcr_ompl.bench.runner import GuardedTask, RecordT, TaskT, run_in_fresh_processes

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

ExecutorKind = Literal["local", "dask"]
EXECUTOR_KINDS: tuple[ExecutorKind, ...] = ("local", "dask")

#: Seconds to wait for a scheduler to answer before giving up.
CONNECT_TIMEOUT = 10.0


class ExecutorError(RuntimeError):
    """The executor cannot run the sweep: Dask missing, a scheduler that does not
    answer or was lost. The message says which and what to do."""


@dataclass(frozen=True)
class Executor:
    """Where a sweep's runs go.

    Attributes
    ----------
    kind
        ``"local"`` (a process pool on this machine) or ``"dask"``.
    scheduler
        The Dask scheduler's address (``tcp://host:8786``); None starts a local
        cluster for the sweep. Only with ``kind="dask"``.
    """

    kind: ExecutorKind = "local"
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in EXECUTOR_KINDS:
            raise ValueError(f"executor {self.kind!r}: not one of {', '.join(EXECUTOR_KINDS)}")
        if self.scheduler is not None and self.kind != "dask":
            raise ValueError("scheduler: only for the dask executor")

    def describe(self) -> str:
        """``local``, ``dask (local cluster)`` or ``dask (tcp://...)``."""
        if self.kind == "local":
            return "local"
        return f"dask ({self.scheduler or 'local cluster'})"


LOCAL = Executor()


def check_available(executor: Executor) -> None:
    """Raise :class:`ExecutorError` if ``executor`` needs a package that is not installed."""
    if executor.kind == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError as error:
            raise ExecutorError("the dask executor needs Dask's distributed scheduler: "
                                "pip install 'mrcr-ompl[dask]'") from error


def run_fresh(tasks: Sequence[TaskT], jobs: int, execute: Callable[[TaskT], dict], parse: Callable[[dict], RecordT],
              failure: Callable[[TaskT, str, float, float], RecordT], on_record: Callable[[RecordT], None],
              executor: Executor = LOCAL) -> None:
    """Run every task in a fresh process through ``executor`` and hand each record
    to ``on_record`` in this process.

    The parameters are those of :func:`~mrcr_ompl.bench.runner.run_in_fresh_processes`;
    ``jobs`` is the number of workers of a local cluster (unused with a scheduler
    address: the cluster's threads decide).
    """
    if executor.kind == "local":
        run_in_fresh_processes(tasks, jobs, execute, parse, failure, on_record)
    else:
        run_on_dask(tasks, jobs, execute, parse, failure, on_record, executor.scheduler)


def _dask_task(execute: Callable[[Any], dict], task: GuardedTask) -> tuple[dict | None, str | None, float, float]:
    """What a Dask worker runs for one task: the run in a fresh process."""
    from mrcr_ompl.bench.fresh_process import run_in_subprocess

    outcome = run_in_subprocess(execute, task)
    return outcome.record, outcome.failure, outcome.started_at, outcome.elapsed


def run_on_dask(tasks: Sequence[TaskT], jobs: int, execute: Callable[[TaskT], dict], parse: Callable[[dict], RecordT],
                failure: Callable[[TaskT, str, float, float], RecordT], on_record: Callable[[RecordT], None],
                scheduler: str | None = None) -> None:
    """Run every task as a Dask task (see the module docstring) and hand each
    record to ``on_record`` as it comes, in this process.

    Tasks are submitted in order, so the scheduler starts them in that order.
    Raises :class:`ExecutorError` if Dask is missing, the scheduler does not
    answer within :data:`CONNECT_TIMEOUT`, or the scheduler loses the runs.
    """
    check_available(Executor("dask", scheduler))
    from distributed import Client, LocalCluster, as_completed
    from distributed.scheduler import KilledWorker

    cluster = None
    try:
        if scheduler is None:
            # One thread per worker process: one run at a time each, like --jobs locally.
            # Memory is bounded per run by the run's own limit, not by the worker's.
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, memory_limit=0,
                                   dashboard_address=None, silence_logs=logging.WARNING)
            client = Client(cluster, timeout=CONNECT_TIMEOUT)
        else:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as error:
        if cluster is not None:
            cluster.close()
        where = f"scheduler {scheduler}" if scheduler else "a local Dask cluster"
        raise ExecutorError(f"cannot reach {where}: {error}") from error
    sweep = uuid.uuid4().hex[:8]
    submitted: dict[Any, tuple[TaskT, float]] = {}
    try:
        for index, task in enumerate(tasks):
            future = client.submit(_dask_task, execute, task, key=f"mrcr-run-{sweep}-{index}", pure=False)
            submitted[future] = (task, time.time())
        for future in as_completed(list(submitted)):
            task, submitted_at = submitted.pop(future)
            try:
                record_dict, message, started_at, elapsed = future.result()
            except KilledWorker as error:
                elapsed = time.time() - submitted_at
                record = failure(task, f"the worker process died (killed or crashed hard): Dask: {error}",
                                 submitted_at, elapsed)
            except Exception as error:  # noqa: BLE001 - a task that raised is a failed run, unless it was lost
                if future.cancelled() or future.status == "cancelled":
                    raise ExecutorError(f"the Dask scheduler lost the runs ({error}); the journal keeps the "
                                        f"finished ones: run the same command again to resume") from error
                record = failure(task, f"{type(error).__name__}: {error}", submitted_at, time.time() - submitted_at)
            else:
                if record_dict is not None:
                    try:
                        record = parse(record_dict)
                    except Exception as error:  # noqa: BLE001 - a record that does not parse is a failed run
                        record = failure(task, f"{type(error).__name__}: {error}", started_at, elapsed)
                else:
                    record = failure(task, message or "no record", started_at, elapsed)
            on_record(record)
    finally:
        if submitted:
            client.cancel(list(submitted))
        client.close()
        if cluster is not None:
            cluster.close()
