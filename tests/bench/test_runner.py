"""The run machinery both benchmarks share: toy tasks in real spawned processes,
stopped by the real watchdog, kept in a real journal."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import pytest

from mrcr_ompl.bench import runner
from tests.helpers import ROOT


@dataclass(frozen=True)
class SleepTask:
    """Sleep ``seconds`` in the worker, under a guard of ``guard_seconds`` (s)."""

    name: str
    seconds: float = 0.0
    guard_seconds: float = 30.0
    time_limit: float = 0.1
    #: A file every attempt of the task appends a line to.
    attempts: str = ""

    @property
    def key(self) -> str:
        return self.name


@dataclass
class SleepRecord:
    name: str
    outcome: str

    @property
    def key(self) -> str:
        return self.name

    def to_json(self) -> str:
        return json.dumps(asdict(self))


def sleep_under_guard(task: SleepTask) -> dict:
    """The worker: speak on stdout before and inside the guard, then sleep."""
    os.write(1, f"{task.name} before the guard\n".encode())
    with runner.worker_guard(task.guard_seconds):
        os.write(1, f"{task.name} inside the guard\n".encode())
        time.sleep(task.seconds)
    return asdict(SleepRecord(task.name, "finished"))


def die_at_once(task: SleepTask) -> dict:
    """The worker: note the attempt, then end the process without a result."""
    with open(task.attempts, "a") as attempts:
        attempts.write("attempt\n")
    os._exit(3)


def failed(task: SleepTask, message: str, started_at: float, elapsed: float) -> SleepRecord:
    return SleepRecord(task.name, message)


def run(tasks: Sequence[SleepTask], execute: Callable[[SleepTask], dict], jobs: int = 2) -> dict[str, str]:
    records: list[SleepRecord] = []
    runner.run_in_fresh_processes(tasks, jobs, execute, lambda result: SleepRecord(**result), failed, records.append)
    assert len(records) == len(tasks)
    return {record.name: record.outcome for record in records}


def run_in_parent(todo: Sequence[SleepTask], jobs: int, on_record: Callable[[SleepRecord], None]) -> None:
    for task in todo:
        on_record(SleepRecord(task.name, "finished"))


def refuse_to_run(todo: Sequence[SleepTask], jobs: int, on_record: Callable[[SleepRecord], None]) -> None:
    raise AssertionError(f"nothing should run, asked for {[task.name for task in todo]}")


def read(path: Path) -> dict:
    return runner.read_journal(path, lambda document: SleepRecord(**document))


def test_guard_allows_a_quarter_more_than_the_limit_plus_ten_seconds() -> None:
    assert runner.guard_seconds(2.0) == pytest.approx(12.5)
    assert runner.guard_seconds(60.0) == pytest.approx(85.0)


def test_a_run_that_outlives_its_guard_is_stopped_and_recorded_as_a_failure() -> None:
    started = time.monotonic()
    outcomes = run([SleepTask("slow", seconds=60.0, guard_seconds=0.5), SleepTask("quick")], sleep_under_guard)
    assert outcomes["slow"].startswith("stopped by the wall-clock guard after ")
    assert "(time limit 0.1 s)" in outcomes["slow"]
    # The other run in flight is finished, or run again after the pool broke.
    assert outcomes["quick"] == "finished"
    assert time.monotonic() - started < 30.0


def test_worker_output_inside_the_guard_does_not_reach_the_parent_stdout(capfd: pytest.CaptureFixture) -> None:
    assert run([SleepTask("chatty")], sleep_under_guard, jobs=1) == {"chatty": "finished"}
    output = capfd.readouterr().out
    # The worker shares the parent's stdout until the guard points it elsewhere.
    assert "chatty before the guard" in output
    assert "inside the guard" not in output


def test_a_worker_that_dies_is_run_once_more_then_recorded_as_died(tmp_path: Path) -> None:
    attempts = tmp_path / "attempts.txt"
    outcomes = run([SleepTask("doomed", attempts=str(attempts))], die_at_once, jobs=1)
    assert outcomes == {"doomed": "the worker process died (killed or crashed hard)"}
    assert attempts.read_text().splitlines() == ["attempt", "attempt"]


def test_a_rerun_takes_every_run_from_the_journal(tmp_path: Path) -> None:
    journal = runner.journal_path(tmp_path / "out.db")
    assert journal.name == "out.db.runs.jsonl"
    tasks = [SleepTask("a"), SleepTask("b")]
    assert runner.pending_count(tasks, journal, read) == 2
    first = runner.run_journaled(tasks, 1, journal, read, run_in_parent)
    assert [record.name for record in first] == ["a", "b"]
    assert runner.pending_count(tasks, journal, read) == 0
    again = runner.run_journaled(tasks, 1, journal, read, refuse_to_run)
    assert again == first
    assert len(journal.read_text().splitlines()) == 2


def test_a_journal_line_cut_short_is_skipped_and_the_next_record_starts_a_new_line(tmp_path: Path) -> None:
    journal = tmp_path / "out.db.runs.jsonl"
    journal.write_text(SleepRecord("a", "finished").to_json() + "\n" + '{"name": "b", "outc')
    assert list(read(journal)) == ["a"]
    seen: list[str] = []
    records = runner.run_journaled([SleepTask("a"), SleepTask("b")], 1, journal, read, run_in_parent,
                                   progress=lambda record: seen.append(record.name))
    assert seen == ["b"] and [record.name for record in records] == ["a", "b"]
    assert list(read(journal)) == ["a", "b"]


def test_a_second_writer_of_a_database_is_refused_naming_the_first(tmp_path: Path) -> None:
    database = tmp_path / "out.db"
    with runner.sweep_lock(database, "mrcr bench --db out.db") as lock:
        assert json.loads(runner.lock_path(database).read_text())["pid"] == os.getpid()
        with pytest.raises(runner.SweepLocked) as refused:
            with runner.sweep_lock(database, "mrcr compare --db out.db"):
                raise AssertionError("two writers of one database")
        assert refused.value.holder == lock.holder
        assert f"is being written by pid {os.getpid()} on " in str(refused.value)
        assert "(mrcr bench --db out.db) since " in str(refused.value)
    # Released and removed; the next writer finds no one's lock to take over.
    assert not runner.lock_path(database).exists()
    with runner.sweep_lock(database, "again") as lock:
        assert lock.previous is None


HOLD_THE_LOCK = """
import sys, time
from pathlib import Path
from mrcr_ompl.bench.runner import sweep_lock
with sweep_lock(Path(sys.argv[1]), "the sweep that is killed"):
    print("held", flush=True)
    time.sleep(120)
"""


def test_the_lock_of_a_killed_sweep_is_taken_over_and_its_temporary_files_removed(tmp_path: Path) -> None:
    database = tmp_path / "out.db"
    log = tmp_path / "out.db.logs" / "query.log"
    log.parent.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", HOLD_THE_LOCK, str(database)], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        with pytest.raises(runner.SweepLocked) as refused:
            with runner.sweep_lock(database, "while it runs"):
                pass
        assert refused.value.holder is not None and refused.value.holder.pid == holder.pid
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    # What the killed sweep left: half-written database and log, beside files that are not its temporaries.
    left = [tmp_path / ".out.db.k3v_9x2a.tmp", log.parent / ".query.log.0abc_def.tmp"]
    kept = [tmp_path / ".other.db.k3v_9x2a.tmp", tmp_path / "out.db.runs.jsonl", tmp_path / ".out.db.notmine.tmp"]
    for path in left + kept:
        path.write_text("")
    with runner.sweep_lock(database, "the next sweep", [log]) as lock:
        assert lock.previous is not None and lock.previous.pid == holder.pid
        assert lock.previous.command == "the sweep that is killed"
        assert sorted(lock.removed) == sorted(left)
    assert not any(path.exists() for path in left) and all(path.exists() for path in kept)


def write_pid_and_sleep(task: SleepTask) -> dict:
    """The worker: write this process's id to ``task.attempts``, then sleep."""
    Path(task.attempts).write_text(str(os.getpid()))
    time.sleep(task.seconds)
    return asdict(SleepRecord(task.name, "finished"))


def _has_ended(pid: int) -> bool:
    """Whether process ``pid`` is gone or a zombie (ended, not yet reaped by its new parent)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return True
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        return False
    return any(line.split()[1:2] == ["Z"] for line in status.splitlines() if line.startswith("State:"))


def _kill_if_running(pid: int | None) -> None:
    """Leave no process of a failed test behind."""
    if pid is not None and not _has_ended(pid):
        os.kill(pid, signal.SIGKILL)


def _wait_until_ended(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if _has_ended(pid):
            return True
        time.sleep(0.05)
    return _has_ended(pid)


SWEEP_OF_ONE_LONG_RUN = """
import sys
from tests.bench.test_runner import SleepTask, run, write_pid_and_sleep
run([SleepTask("long", seconds=120.0, guard_seconds=300.0, attempts=sys.argv[1])], write_pid_and_sleep, jobs=1)
"""


def _start(script: str, *arguments: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script, *arguments], env={**os.environ, "PYTHONPATH": str(ROOT)})


def _pid_written_to(path: Path, process: subprocess.Popen, seconds: float = 60.0) -> int:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and process.poll() is None:
        if path.exists() and path.read_text().strip():
            return int(path.read_text())
        time.sleep(0.05)
    raise AssertionError(f"no process id in {path}")


def _assert_ends_with_its_killed_parent(parent: subprocess.Popen[bytes], pid_file: Path,
                                       settle: float = 0.0) -> None:
    """The process whose id ``parent``'s child writes to ``pid_file`` is alive,
    and gone within 5 s of ``parent`` being SIGKILLed."""
    child = None
    try:
        child = _pid_written_to(pid_file, parent)
        time.sleep(settle)
        assert not _has_ended(child)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        assert _wait_until_ended(child, 5.0), f"process {child} outlived its killed parent"
    finally:
        parent.kill()
        parent.wait()
        _kill_if_running(child)


def test_a_worker_ends_when_its_sweep_is_killed(tmp_path: Path) -> None:
    pid_file = tmp_path / "worker.pid"
    _assert_ends_with_its_killed_parent(_start(SWEEP_OF_ONE_LONG_RUN, str(pid_file)), pid_file)


CHILD_THAT_WATCHES_ITS_PARENT = """
import os, sys, time
from mrcr_ompl.bench import runner
runner.watch_parent(os.getppid(), 0.1)
open(sys.argv[1], "w").write(str(os.getpid()))
time.sleep(120)
"""
PARENT_OF_A_WATCHING_CHILD = """
import os, subprocess, sys, time
subprocess.Popen([sys.executable, "-c", sys.argv[1], sys.argv[2]])
time.sleep(120)
"""


def test_without_the_kernels_help_a_worker_notices_its_parent_is_gone(tmp_path: Path) -> None:
    # watch_parent alone (the fallback where prctl is not available).
    pid_file = tmp_path / "child.pid"
    parent = _start(PARENT_OF_A_WATCHING_CHILD, CHILD_THAT_WATCHES_ITS_PARENT, str(pid_file))
    _assert_ends_with_its_killed_parent(parent, pid_file, settle=0.3)
