"""Sweeps on Dask: a real LocalCluster of worker processes, each run still in a
fresh process of its own, giving the records the local executor gives."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from mrcr_ompl.bench import compare, executors, fresh_process
from mrcr_ompl.bench.runner import journal_path
from mrcr_ompl.cli import main
from tests.bench.test_compare import compare_args, write_query
from tests.bench.test_runner import SleepRecord, SleepTask, die_at_once, failed, sleep_under_guard

pytest.importorskip("distributed", reason="the dask extra is not installed (pip install 'mrcr-ompl[dask]')")


def run_on_dask(tasks: list[SleepTask], execute, jobs: int = 2) -> dict[str, str]:
    records: list[SleepRecord] = []
    executors.run_fresh(tasks, jobs, execute, lambda result: SleepRecord(**result), failed, records.append,
                        executors.Executor("dask"))
    assert len(records) == len(tasks)
    return {record.name: record.outcome for record in records}


def kill_my_dask_worker_once(task: SleepTask) -> dict:
    """The run: on its first attempt, kill the Dask worker that started this
    process (as an operator or the OOM killer would); on the next, finish."""
    marker = Path(task.attempts)
    if not marker.exists():
        marker.write_text(f"{os.getppid()}\n")
        os.kill(os.getppid(), signal.SIGKILL)
        time.sleep(60.0)  # ended with its worker
    return {"name": task.name, "outcome": "finished"}


def test_the_fresh_process_gives_the_record_and_keeps_stdout_for_it() -> None:
    outcome = fresh_process.run_in_subprocess(sleep_under_guard, SleepTask("chatty"))
    assert outcome.record == {"name": "chatty", "outcome": "finished"}
    assert outcome.failure is None


def test_a_fresh_process_that_dies_is_run_once_more_then_recorded_as_the_local_executor_does(tmp_path: Path) -> None:
    attempts = tmp_path / "attempts.txt"
    outcome = fresh_process.run_in_subprocess(die_at_once, SleepTask("doomed", attempts=str(attempts)))
    assert outcome.failure == "the worker process died (killed or crashed hard)"
    assert attempts.read_text().splitlines() == ["attempt", "attempt"]


def test_dask_runs_are_stopped_by_the_same_guard_with_the_same_message() -> None:
    outcomes = run_on_dask([SleepTask("slow", seconds=60.0, guard_seconds=0.5), SleepTask("quick")],
                           sleep_under_guard)
    assert outcomes["slow"].startswith("stopped by the wall-clock guard after ")
    assert "(time limit 0.1 s)" in outcomes["slow"]
    assert outcomes["quick"] == "finished"


def test_a_killed_dask_worker_has_its_run_done_again_on_another(tmp_path: Path) -> None:
    marker = tmp_path / "killed-worker.txt"
    outcomes = run_on_dask([SleepTask("victim", attempts=str(marker))], kill_my_dask_worker_once, jobs=1)
    assert outcomes == {"victim": "finished"}
    assert marker.exists()


def test_a_tiny_compare_on_a_local_dask_cluster_equals_the_local_executor_run_for_run(tmp_path: Path) -> None:
    query = write_query(tmp_path, 2)
    local_db, dask_db = tmp_path / "local.db", tmp_path / "dask.db"
    local = CliRunner().invoke(main, compare_args([query], local_db, runs=1))
    assert local.exit_code == 0, local.output
    on_dask = CliRunner().invoke(main, compare_args([query], dask_db, runs=1, extra=("--executor", "dask")))
    assert on_dask.exit_code == 0, on_dask.output

    def runs(db: Path) -> dict:
        return {(r.query, r.planner, r.run, r.seed, r.digest): r
                for r in compare.read_comparison_journal(journal_path(db)).values()}

    local_runs, dask_runs = runs(local_db), runs(dask_db)
    assert set(local_runs) == set(dask_runs) and len(local_runs) == 2
    for name, run in local_runs.items():
        other = dask_runs[name]
        assert (other.status, other.message) == (run.status, run.message), name
        if run.solved:
            # Same seed, same planner: the same path, up to what the clock cuts short.
            assert other.path_length == pytest.approx(run.path_length, rel=0.05), name


def test_scheduler_without_the_dask_executor_is_refused_before_any_work(tmp_path: Path) -> None:
    query = write_query(tmp_path, 2)
    result = CliRunner().invoke(main, compare_args([query], tmp_path / "out.db", extra=("--scheduler", "tcp://x:1")))
    assert result.exit_code == 2
    assert "--scheduler tcp://x:1: only with --executor dask" in result.output
    assert not (tmp_path / "out.db.runs.jsonl").exists()


def test_a_scheduler_that_does_not_answer_is_exit_2_naming_it(tmp_path: Path, unused_tcp_port: int) -> None:
    query = write_query(tmp_path, 2)
    address = f"tcp://127.0.0.1:{unused_tcp_port}"
    result = CliRunner().invoke(main, compare_args([query], tmp_path / "out.db",
                                                   extra=("--executor", "dask", "--scheduler", address)))
    assert result.exit_code == 2, result.output
    assert f"cannot reach scheduler {address}" in result.output
    assert not (tmp_path / "out.db").exists()


@pytest.fixture
def unused_tcp_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_tiny_bench_on_a_local_dask_cluster_equals_the_local_executor(tmp_path: Path) -> None:
    from mrcr_ompl.bench import task_planners
    from tests.helpers import ROOT

    scene = ROOT / "scenes" / "special" / "blocked-pair.json"
    outcomes = {}
    for executor in ("local", "dask"):
        db = tmp_path / f"{executor}.db"
        result = CliRunner().invoke(main, ["bench", "--scenes", str(scene), "--tasks", "greedy,dp", "--motion", "vg",
                                           "--no-lookahead", "--time-limit", "20", "--jobs", "2", "--db", str(db),
                                           "--executor", executor])
        assert result.exit_code == 0, result.output
        records = task_planners.read_bench_journal(task_planners.bench_journal_path(db)).values()
        outcomes[executor] = {record.key: (record.status, record.executed_makespan) for record in records}
    assert outcomes["dask"] == outcomes["local"] and len(outcomes["local"]) == 2


def test_a_dask_sweep_killed_with_sigkill_resumes_from_its_journal(tmp_path: Path) -> None:
    import subprocess
    import sys

    from tests.helpers import ROOT

    queries = [write_query(tmp_path, 2), write_query(tmp_path, 3)]
    db = tmp_path / "out.db"
    journal = journal_path(db)
    arguments = compare_args(queries, db, planners="ompl-rrtconnect", extra=("--executor", "dask"))
    client = subprocess.Popen([sys.executable, "-m", "mrcr_ompl.cli", *arguments], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and client.poll() is None:
            if journal.exists() and journal.read_text().count("\n") >= 1:
                break
            time.sleep(0.1)
        client.kill()
    finally:
        client.wait()
    kept = len(compare.read_comparison_journal(journal))
    assert 1 <= kept < 4
    result = CliRunner().invoke(main, arguments)
    assert result.exit_code == 0, result.output
    assert f"(4 runs of 2 queries, {4 - kept} new" in result.output
    assert len(compare.read_comparison_journal(journal)) == 4
