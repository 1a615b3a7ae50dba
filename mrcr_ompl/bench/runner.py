"""Benchmark runs, each in a fresh process under a wall-clock guard, kept in a
journal so that the same benchmark run again resumes.

Every task runs in a fresh spawned process, one task per process. A fresh
process is the only way to give every run its own seed where a library can be
seeded once per process (OMPL's random generator), and it keeps one planner's
memory and crashes away from the next run.

Inside the worker, :func:`worker_guard` arms a watchdog thread in C
(:func:`faulthandler.dump_traceback_later`) that ends the process at the task's
guard, :func:`guard_seconds` of its time limit, even while a planner holds the
GIL; it also sends the planners' C++ output away from the parent's stdout, and
can cap the address space the run may add (like ``ompl::tools::Benchmark``'s
memory limit). In the parent, :func:`run_in_fresh_processes` records a run whose
worker died through the front end's ``failure`` (as a crash, an error), and
kills a worker that outlives its guard by :data:`PARENT_GUARD_SLACK`. A worker
whose parent dies ends too (:func:`end_with_parent`), so a killed sweep leaves
no planner running on.

Finished runs are appended to a journal (JSON lines, one flushed and synced line
per run, next to the database: :func:`journal_path`); :func:`run_journaled` runs
only the tasks whose key the journal lacks. This module knows nothing of what a
task runs: a task has a ``key``, a ``time_limit`` and ``guard_seconds``
(:class:`GuardedTask`), a record a ``key`` and ``to_json()``
(:class:`JournalRecord`).

One sweep at a time writes a database and its journal: :func:`sweep_lock` holds
an exclusive lock on a file next to the database (:func:`lock_path`) that says
who holds it. Two sweeps into one database would otherwise both run every task
and write every record twice. The lock also makes the temporary files that a
killed sweep left beside its outputs safe to remove: while it is held, no live
writer can own them.
"""

from __future__ import annotations

import faulthandler
import io
import json
import logging
import multiprocessing
import os
import re
import socket
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Hashable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

#: Seconds a run may go on after its time limit before it is stopped: a fixed
#: part for timing and checking the path after planning, plus a quarter of the
#: limit (OMPL's Benchmark allows 25 % more).
GUARD_FIXED_GRACE = 10.0
GUARD_RELATIVE_GRACE = 0.25
#: Extra seconds the parent waits beyond the guard (process start, imports)
#: before it kills a worker that did not stop itself.
PARENT_GUARD_SLACK = 30.0
#: Seconds between a worker's checks that its parent is alive (see :func:`watch_parent`).
PARENT_CHECK_INTERVAL = 1.0


class GuardedTask(Protocol):
    """What the runner needs of a task: plain data that pickles, with these."""

    @property
    def key(self) -> Hashable:
        """The task's journal key; its record has the same one."""

    @property
    def time_limit(self) -> float:
        """The run's time limit in seconds."""

    @property
    def guard_seconds(self) -> float:
        """The run's hard wall-clock bound in seconds."""


class JournalRecord(Protocol):
    """What the journal needs of a run's record."""

    @property
    def key(self) -> Hashable:
        """The key of the task the record is the outcome of."""

    def to_json(self) -> str:
        """The record as one line of JSON."""


TaskT = TypeVar("TaskT", bound=GuardedTask)
RecordT = TypeVar("RecordT", bound=JournalRecord)


def guard_seconds(time_limit: float) -> float:
    """The hard wall-clock bound of a run.

    Parameters
    ----------
    time_limit
        The run's time limit in seconds.

    Returns
    -------
    float
        Seconds after which the run is stopped: the limit plus
        :data:`GUARD_RELATIVE_GRACE` of it plus :data:`GUARD_FIXED_GRACE`.
    """
    return time_limit * (1.0 + GUARD_RELATIVE_GRACE) + GUARD_FIXED_GRACE


# ----------------------------------------------------------------------------- in the worker


@contextmanager
def worker_guard(seconds: float, memory_limit: float = 0.0) -> Iterator[None]:
    """Guard the rest of a run in this (fresh) worker process.

    On entry, arms the watchdog that ends the process after ``seconds`` (the
    parent then records the run as a failure), points file descriptor 1
    at ``os.devnull`` and, if ``memory_limit`` is positive, lets the process
    grow by at most that much address space. On exit, disarms the watchdog.
    Import the planning stack inside the block, so that the guard covers it.

    Parameters
    ----------
    seconds
        Wall-clock seconds from now after which the process exits: the task's
        ``guard_seconds``.
    memory_limit
        Address space the run may add, in MB; 0 for no limit.
    """
    faulthandler.dump_traceback_later(seconds, exit=True)
    try:
        # Planners' C++ libraries print to stdout; the parent's stdout is for its results.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
        if memory_limit > 0:
            _limit_memory_growth(memory_limit)
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


def end_with_parent(parent_pid: int) -> None:
    """Make this worker process end when its parent ends: the initializer of the
    workers of :func:`run_in_fresh_processes`.

    A worker of a sweep killed with SIGKILL would otherwise run its planner on
    to its guard, with nobody to take the result. On Linux the kernel is asked
    to send SIGKILL to this process when its parent dies (``prctl`` with
    ``PR_SET_PDEATHSIG``), which works even while a planner holds the GIL;
    everywhere, :func:`watch_parent` checks too, as the fallback.

    Parameters
    ----------
    parent_pid
        The process id of the parent, as the parent saw it.
    """
    if sys.platform.startswith("linux"):
        _ask_kernel_to_end_with_parent()
    watch_parent(parent_pid, PARENT_CHECK_INTERVAL)


def _ask_kernel_to_end_with_parent() -> None:
    import ctypes
    import signal

    pr_set_pdeathsig = 1  # <linux/prctl.h>
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0) != 0:
            logger.debug("prctl(PR_SET_PDEATHSIG) failed: %s", os.strerror(ctypes.get_errno()))
    except (OSError, AttributeError) as error:
        logger.debug("no prctl: %s", error)


def watch_parent(parent_pid: int, interval: float) -> None:
    """End this process, now or later, once its parent is no longer ``parent_pid``.

    A process whose parent dies gets a new parent (init or a subreaper), so
    ``os.getppid()`` changes. Checked at once (the parent may have died before
    this process could ask anything), then every ``interval`` seconds from a
    daemon thread, which runs only when the GIL is free.
    """
    def parent_is_gone() -> bool:
        return os.getppid() != parent_pid

    if parent_is_gone():
        os._exit(1)

    def watch() -> None:
        while not parent_is_gone():
            time.sleep(interval)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def peak_memory_mb() -> float:
    """This process's peak resident memory so far, in MB."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def _address_space_mb() -> float | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def _limit_memory_growth(megabytes: float) -> None:
    """Let this process grow by at most ``megabytes`` of address space from now,
    like OMPL's Benchmark (memory at the start plus the limit). numpy is imported
    first: its BLAS reserves address space in proportion to the cores."""
    import resource

    import numpy  # noqa: F401

    current = _address_space_mb()
    if current is None:
        logger.debug("no /proc/self/status: the memory limit is not enforced")
        return
    limit = int((current + megabytes) * 1024 * 1024)
    hard = resource.getrlimit(resource.RLIMIT_AS)[1]
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


# ----------------------------------------------------------------------------- journal


def journal_path(database: Path) -> Path:
    """Where the runs of a benchmark writing ``database`` are kept (``OUT.db.runs.jsonl``)."""
    return database.with_name(database.name + ".runs.jsonl")


def read_journal(path: Path, parse: Callable[[dict], RecordT]) -> dict[Any, RecordT]:
    """The runs recorded in a journal, by key.

    Parameters
    ----------
    path
        The journal; a missing file holds no runs.
    parse
        Makes a record of one line's JSON object; a line it refuses (TypeError,
        ValueError) or one cut short by an interruption is skipped with a warning.

    Returns
    -------
    dict
        Record by key; of two records with one key, the later line wins.
    """
    records: dict[Any, RecordT] = {}
    if not path.exists():
        return records
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            record = parse(json.loads(line))
        except (json.JSONDecodeError, TypeError, ValueError):
            logger.warning("%s:%d: unreadable run record skipped", path, number)
            continue
        records[record.key] = record
    return records


class Journal:
    """Appends run records to a journal file, one flushed and synced line each."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._stream: io.TextIOWrapper | None = None

    def append(self, record: JournalRecord) -> None:
        """Write ``record`` as the journal's last line, on disk when this returns."""
        if self._stream is None:
            self._stream = open(self.path, "a", encoding="utf-8")
            # A line cut short by an earlier interruption must not swallow this one.
            if self._stream.tell() > 0:
                with open(self.path, "rb") as existing:
                    existing.seek(-1, os.SEEK_END)
                    if existing.read(1) != b"\n":
                        self._stream.write("\n")
        self._stream.write(record.to_json() + "\n")
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Close the file, if a record was appended."""
        if self._stream is not None:
            self._stream.close()
            self._stream = None


def pending_count(tasks: Sequence[GuardedTask], journal: Path,
                  read: Callable[[Path], dict[Any, Any]]) -> int:
    """How many of ``tasks`` the journal (read by ``read``) does not hold yet."""
    done = read(journal)
    return sum(task.key not in done for task in tasks)


# ----------------------------------------------------------------------------- one writer per database


def lock_path(database: Path) -> Path:
    """The lock file of a sweep writing ``database`` (``OUT.db.lock``)."""
    return database.with_name(database.name + ".lock")


@dataclass(frozen=True)
class LockHolder:
    """Who holds a sweep's lock: process id, host, command line and start (a Unix time)."""

    pid: int
    host: str
    command: str
    started_at: float

    def describe(self) -> str:
        """``pid 123 on host (mrcr bench ...) since 2025-01-31 12:00:00``."""
        since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(self.started_at))
        return f"pid {self.pid} on {self.host} ({self.command}) since {since}"

    @classmethod
    def parse(cls, text: str) -> LockHolder | None:
        """The holder a lock file names, or None if it names none (empty or cut short)."""
        try:
            data = json.loads(text)
            return cls(int(data["pid"]), str(data["host"]), str(data["command"]), float(data["started_at"]))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            return None


class SweepLocked(Exception):
    """Another live process holds the lock of the database; ``holder`` names it
    (None if it has not written its name yet)."""

    def __init__(self, database: Path, holder: LockHolder | None) -> None:
        who = holder.describe() if holder is not None else "another process (it has not said which yet)"
        super().__init__(f"{database} is being written by {who}")
        self.database = database
        self.holder = holder


@dataclass(frozen=True)
class SweepLock:
    """A held sweep lock: this process as ``holder``; ``previous``, the holder a
    lock file still named when it was taken over (a sweep that was killed); and
    the ``removed`` temporary files such sweeps had left."""

    path: Path
    holder: LockHolder
    previous: LockHolder | None
    removed: tuple[Path, ...]


def stale_temporaries(output: Path) -> list[Path]:
    """The temporary files of ``output`` beside it, named as the writers name them
    (``tempfile.mkstemp`` with prefix ``.NAME.`` and suffix ``.tmp``)."""
    pattern = re.compile(rf"\.{re.escape(output.name)}\.[a-z0-9_]{{8}}\.tmp")
    try:
        return sorted(path for path in output.parent.iterdir() if pattern.fullmatch(path.name))
    except OSError:
        return []


@contextmanager
def sweep_lock(database: Path, command: str, outputs: Iterable[Path] = ()) -> Iterator[SweepLock]:
    """Hold the exclusive lock of the sweep writing ``database`` for the block.

    The lock is an ``flock`` on :func:`lock_path`, which holds this process's
    :class:`LockHolder` as JSON while the block runs and is removed after it.
    The kernel releases the lock of a process that dies, however it dies, so the
    lock of a killed sweep is simply taken: its file still names it, and the
    returned :attr:`SweepLock.previous` says so. Once the lock is held, the
    temporary files of ``database`` and of ``outputs`` (:func:`stale_temporaries`)
    are removed: every writer of them held this lock, so they are a dead
    writer's. Spawned workers do not inherit the lock (the descriptor is not
    inheritable). POSIX only (``fcntl``).

    Parameters
    ----------
    database
        The sweep's database.
    command
        The command line, recorded for whoever finds the lock held.
    outputs
        More files that only this sweep writes (e.g. its benchmark logs).

    Raises
    ------
    SweepLocked
        Another live process holds the lock.
    """
    import fcntl

    path = lock_path(database)
    while True:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = LockHolder.parse(_read_descriptor(descriptor))
            os.close(descriptor)
            raise SweepLocked(database, holder) from None
        # A holder that was releasing may have removed the file between our open
        # and our lock: then the lock is on a file nobody else will open.
        try:
            same = os.path.samestat(os.fstat(descriptor), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(descriptor)
    try:
        previous = LockHolder.parse(_read_descriptor(descriptor))
        holder = LockHolder(os.getpid(), socket.gethostname(), command, time.time())
        os.ftruncate(descriptor, 0)
        os.pwrite(descriptor, (json.dumps(asdict(holder)) + "\n").encode(), 0)
        os.fsync(descriptor)
        removed = []
        for output in (database, *outputs):
            for temporary in stale_temporaries(output):
                temporary.unlink(missing_ok=True)
                removed.append(temporary)
        yield SweepLock(path, holder, previous, tuple(removed))
    finally:
        # Removed while still locked, so that no one takes a lock on a file about to go.
        path.unlink(missing_ok=True)
        os.close(descriptor)


def _read_descriptor(descriptor: int) -> str:
    try:
        return os.pread(descriptor, 4096, 0).decode("utf-8", errors="replace")
    except OSError:
        return ""


# ----------------------------------------------------------------------------- in the parent


def terminate_workers(pool: ProcessPoolExecutor) -> None:
    """Kill every worker process of ``pool``; the pool is broken afterwards."""
    # No public way to stop one worker before Python 3.14; the pool is rebuilt after.
    for process in list(getattr(pool, "_processes", {}).values()):
        try:
            process.kill()
        except (OSError, AttributeError):
            pass


def run_in_fresh_processes(tasks: Sequence[TaskT], jobs: int, execute: Callable[[TaskT], dict],
                           parse: Callable[[dict], RecordT], failure: Callable[[TaskT, str, float, float], RecordT],
                           on_record: Callable[[RecordT], None]) -> None:
    """Run every task in a fresh spawned process and hand each record to ``on_record``.

    At most ``jobs`` tasks are submitted at once, so each starts at once and the
    parent knows how long it has been running. When a worker dies (its guard
    fired, or it crashed hard), the pool breaks and every run in flight fails:
    a run that reached its guard is recorded through ``failure``; the others are
    run again once in a new pool, and recorded as failures if their worker dies
    again. A worker still running :data:`PARENT_GUARD_SLACK` seconds after its
    guard is killed. Workers end when this process ends, however it ends
    (:func:`end_with_parent`).

    Parameters
    ----------
    tasks
        The tasks, run in this order.
    jobs
        Worker processes at a time.
    execute
        Runs one task in the worker (a module-level function, so it pickles) and
        returns its record as a dict.
    parse
        Makes the record of ``execute``'s dict, in the parent.
    failure
        ``failure(task, message, started_at, elapsed)``: the record of a run
        whose worker died or whose result could not be read; ``started_at`` is a
        Unix time, ``elapsed`` in seconds.
    on_record
        Called in the parent with every record as it comes.
    """
    pending = list(tasks)
    pending.reverse()
    retries: Counter = Counter()
    context = multiprocessing.get_context("spawn")
    while pending:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context, max_tasks_per_child=1,
                                 initializer=end_with_parent, initargs=(os.getpid(),)) as pool:
            in_flight: dict[Future, tuple[TaskT, float, float]] = {}
            broken = False
            while (pending and not broken) or in_flight:
                while pending and not broken and len(in_flight) < jobs:
                    task = pending.pop()
                    try:
                        future = pool.submit(execute, task)
                    except BrokenProcessPool:
                        pending.append(task)
                        broken = True
                        break
                    in_flight[future] = (task, time.time(), time.monotonic())
                done, _ = wait(list(in_flight), timeout=0.5, return_when=FIRST_COMPLETED)
                for future in done:
                    task, started_at, started = in_flight.pop(future)
                    elapsed = time.monotonic() - started
                    try:
                        record = parse(future.result())
                    except BrokenProcessPool:
                        broken = True
                        if elapsed >= task.guard_seconds:
                            record = failure(task, f"stopped by the wall-clock guard after {elapsed:.1f} s "
                                                   f"(time limit {task.time_limit:g} s)", started_at, elapsed)
                        elif retries[task.key] < 1:
                            retries[task.key] += 1
                            pending.append(task)
                            continue
                        else:
                            record = failure(task, "the worker process died (killed or crashed hard)",
                                             started_at, elapsed)
                    except Exception as error:  # noqa: BLE001 - e.g. a result that does not unpickle
                        record = failure(task, f"{type(error).__name__}: {error}", started_at, elapsed)
                    on_record(record)
                now = time.monotonic()
                if any(now - started > task.guard_seconds + PARENT_GUARD_SLACK
                       for task, _, started in in_flight.values()):
                    logger.warning("a run did not stop at its guard; stopping the workers")
                    terminate_workers(pool)


def run_journaled(tasks: Sequence[TaskT], jobs: int, journal: Path,
                  read: Callable[[Path], dict[Any, RecordT]],
                  runner: Callable[[Sequence[TaskT], int, Callable[[RecordT], None]], None],
                  progress: Callable[[RecordT], None] | None = None) -> list[RecordT]:
    """Run the tasks the journal does not hold yet, appending each record to it as it comes.

    Parameters
    ----------
    tasks
        Every task of the benchmark.
    jobs
        Worker processes at a time, handed to ``runner``.
    journal
        The journal file; created on the first record.
    read
        Reads the journal's records by key (e.g. :func:`read_journal` with the
        front end's parser).
    runner
        ``runner(todo, jobs, on_record)`` runs the missing tasks (e.g. with
        :func:`run_in_fresh_processes`).
    progress
        Called with each new record after it is in the journal.

    Returns
    -------
    list
        The records of all ``tasks``, in task order.
    """
    done = read(journal)
    todo = [task for task in tasks if task.key not in done]
    writer = Journal(journal)

    def keep(record: RecordT) -> None:
        writer.append(record)
        done[record.key] = record
        if progress is not None:
            progress(record)

    try:
        if todo:
            runner(todo, jobs, keep)
    finally:
        writer.close()
    return [done[task.key] for task in tasks]
