"""``mrcr bench``: task planners on real scenes, each run in a fresh process, kept in
a SQLite database and a CSV, resumable from the journal."""

from __future__ import annotations

import csv
import dataclasses
import sqlite3
from pathlib import Path

import pytest
from click.testing import CliRunner

from mrcr_ompl.bench import task_planners as bench
from mrcr_ompl.cli import main
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT

# The module's sweep fixture is costly: one worker builds it for all its tests.
pytestmark = pytest.mark.xdist_group("bench-sweep")

SCENES = (ROOT / "scenes" / "special" / "blocked-pair.json", ROOT / "scenes" / "exp1" / "clutter-k2-n5-s0.json")
TASKS = ("greedy", "dp")


def bench_args(folder: Path, tasks: str = ",".join(TASKS), scenes: tuple[Path, ...] = SCENES) -> list[str]:
    return ["bench", "--scenes", *map(str, scenes), "--tasks", tasks, "--motion", "vg", "--runs", "1",
            "--time-limit", "20", "--jobs", "2", "--db", str(folder / "out.db"), "--csv", str(folder / "out.csv")]


def rows(db: Path, sql: str) -> list[tuple]:
    with sqlite3.connect(db) as connection:
        return connection.execute(sql).fetchall()


@pytest.fixture(scope="module")
def benchmarked(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    folder = tmp_path_factory.mktemp("bench")
    result = CliRunner().invoke(main, bench_args(folder))
    assert result.exit_code == 0, result.output
    return folder, result.output


def test_runs_table_holds_every_scene_task_and_lookahead_once(benchmarked: tuple[Path, str]) -> None:
    folder, _ = benchmarked
    db = folder / "out.db"
    columns = [row[1] for row in rows(db, "PRAGMA table_info(runs)")]
    assert set(bench.RUN_COLUMNS) <= set(columns)
    runs = rows(db, "SELECT scene, task, motion, lookahead, seed FROM runs")
    expected = {(Scene.load(path).name, task, "vg", lookahead, 0)
                for path in SCENES for task in TASKS for lookahead in (1, 0)}
    assert sorted(runs) == sorted(expected)


def test_runs_record_solved_valid_makespans_against_baseline_and_bound(benchmarked: tuple[Path, str]) -> None:
    folder, _ = benchmarked
    for status, executed, predicted, bound, single, planning, wall in rows(
            folder / "out.db", "SELECT status, executed_makespan, predicted_makespan, lower_bound, "
                               "single_robot_makespan, planning_time, wall_time FROM runs"):
        assert status == "solved"
        assert executed > 0 and predicted > 0 and single > 0
        # A lower bound holds for the executed plan (which may only wait longer than predicted).
        assert bound <= executed + 1e-6
        assert 0 < planning <= wall


def test_scenes_table_names_each_scene_by_content(benchmarked: tuple[Path, str]) -> None:
    folder, _ = benchmarked
    scenes = rows(folder / "out.db", "SELECT name, sha256, n_objects, k_robots FROM scenes")
    loaded = [Scene.load(path) for path in SCENES]
    assert sorted(scenes) == sorted((s.name, s.sha256(), len(s.objects), len(s.robots)) for s in loaded)
    orphans = rows(folder / "out.db", "SELECT COUNT(*) FROM runs WHERE scene_sha256 NOT IN (SELECT sha256 FROM scenes)")
    assert orphans == [(0,)]


def test_csv_has_a_row_per_run_matching_the_database(benchmarked: tuple[Path, str]) -> None:
    folder, _ = benchmarked
    with open(folder / "out.csv", newline="") as stream:
        table = list(csv.DictReader(stream))
    assert list(table[0]) == list(bench.RUN_COLUMNS)
    assert len(table) == len(rows(folder / "out.db", "SELECT id FROM runs")) == len(SCENES) * len(TASKS) * 2
    assert {row["status"] for row in table} == {"solved"}


def test_summary_reports_each_task_with_and_without_lookahead(benchmarked: tuple[Path, str]) -> None:
    _, output = benchmarked
    summary = [line.split() for line in output.splitlines()]
    for task in TASKS:
        for lookahead in ("on", "off"):
            # Execution in the loop is on by default.
            assert any(line[:5] == [task, lookahead, "on", "2", "100%"] for line in summary), output


def test_second_invocation_resumes_from_the_journal_and_runs_nothing(benchmarked: tuple[Path, str]) -> None:
    folder, _ = benchmarked
    journal = bench.bench_journal_path(folder / "out.db")
    lines_before = journal.read_text().splitlines()
    result = CliRunner().invoke(main, bench_args(folder))
    assert result.exit_code == 0, result.output
    assert "8 runs, 0 new" in result.output
    assert journal.read_text().splitlines() == lines_before
    assert len(rows(folder / "out.db", "SELECT id FROM runs")) == 8


def test_unknown_task_planner_exits_2_naming_it_and_writes_nothing(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, bench_args(tmp_path, tasks="greedy,no-such-planner"))
    assert result.exit_code == 2
    assert "no-such-planner" in result.output
    assert list(tmp_path.iterdir()) == []


def test_unreadable_scene_exits_2_naming_the_file_and_writes_nothing(tmp_path: Path) -> None:
    missing = tmp_path / "missing.json"
    result = CliRunner().invoke(main, ["bench", "--scenes", str(missing), "--tasks", "greedy",
                                       "--db", str(tmp_path / "out.db")])
    assert result.exit_code == 2
    assert "missing.json" in result.output
    assert list(tmp_path.iterdir()) == []


@dataclasses.dataclass(frozen=True)
class QuickGuardBenchTask(bench.BenchTask):
    """A bench task whose wall-clock guard fires after 0.5 s, long before its plan is ready."""

    @property
    def guard_seconds(self) -> float:
        return 0.5


def test_a_run_that_outlives_its_guard_is_stopped_and_recorded_as_an_error() -> None:
    [task] = bench.make_bench_tasks([Scene.load(SCENES[0])], ["greedy"], "vg", [True], 1, 20.0)
    records: list[bench.BenchRecord] = []
    bench.run_bench_tasks([QuickGuardBenchTask(**dataclasses.asdict(task))], 1, records.append)
    [record] = records
    assert record.status == "error" and "wall-clock guard" in record.message
    assert record.executed_makespan is None


@pytest.mark.parametrize("make_bad,option,reason", [
    (lambda folder: (folder / "out.db").mkdir(), "--db", "is a folder"),
    (lambda folder: (folder / "out.csv").mkdir(), "--csv", "is a folder"),
    (lambda folder: (folder / "out.db.runs.jsonl").mkdir(), "--db", "journal"),
], ids=["db-folder", "csv-folder", "journal-folder"])
def test_an_output_that_cannot_be_written_exits_2_before_any_run(tmp_path: Path, make_bad, option: str,
                                                                 reason: str) -> None:
    make_bad(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    result = CliRunner().invoke(main, bench_args(tmp_path, tasks="greedy"))
    assert result.exit_code == 2, result.output
    assert option in result.output and reason in result.output
    assert sorted(tmp_path.rglob("*")) == before


def test_a_sweep_with_a_crashed_run_writes_its_outputs_and_exits_1_saying_so(tmp_path: Path) -> None:
    # A journal that already holds every run, one of them crashed: nothing runs,
    # the outputs are written, and the exit code does not hide the crash.
    scene = Scene.load(SCENES[0])
    tasks = bench.make_bench_tasks([scene], ["greedy"], "vg", [True, False], 1, 20.0)
    journal = bench.bench_journal_path(tmp_path / "out.db")
    lines = [bench.BenchRecord(scene.name, scene.sha256(), len(scene.objects), len(scene.robots), task.task,
                               task.motion, task.lookahead, task.seed, task.time_limit,
                               "error" if task.lookahead else "solved", executed_makespan=10.0, refine=task.refine,
                               message="RuntimeError: boom" if task.lookahead else "").to_json() for task in tasks]
    journal.write_text("\n".join(lines) + "\n")
    result = CliRunner().invoke(main, ["bench", "--scenes", str(SCENES[0]), "--tasks", "greedy", "--time-limit", "20",
                                       "--db", str(tmp_path / "out.db"), "--csv", str(tmp_path / "out.csv")])
    assert result.exit_code == 1, result.output
    assert "1 of 2 runs crashed" in result.output and "seed 0: RuntimeError: boom" in result.output
    assert (tmp_path / "out.csv").exists()
    assert sorted(status for (status,) in rows(tmp_path / "out.db", "SELECT status FROM runs")) == ["error", "solved"]


def test_two_benches_into_one_database_at_once_run_every_run_once(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys
    import time

    from mrcr_ompl.bench.runner import LockHolder, lock_path

    # Two runs of one planner keep the first sweep busy while the second starts.
    command = [sys.executable, "-m", "mrcr_ompl.cli", *bench_args(tmp_path, "greedy", SCENES[:1])[:-2], "--jobs", "1"]
    environment = {**os.environ, "PYTHONPATH": str(ROOT)}

    def start() -> subprocess.Popen[str]:
        return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment)

    # The second starts once the first holds the lock and has named itself in it
    # (before that, the refusal cannot name it; on a busy machine that takes a while).
    sweeps = [start()]
    lock, waited = lock_path(tmp_path / "out.db"), time.monotonic()
    while sweeps[0].poll() is None and time.monotonic() - waited < 120:
        if lock.exists() and LockHolder.parse(lock.read_text()) is not None:
            break
        time.sleep(0.05)
    sweeps.append(start())
    outcomes = sorted((sweep.returncode, stderr) for sweep in sweeps for _, stderr in [sweep.communicate(timeout=600)])
    # The one that came second was refused at once, naming the first.
    [(first_code, _), (second_code, refusal)] = outcomes
    assert (first_code, second_code) == (0, 2), outcomes
    assert "is being written by pid " in refusal and " bench --scenes " in refusal and " since " in refusal
    journal = bench.read_bench_journal(bench.bench_journal_path(tmp_path / "out.db"))
    lines = bench.bench_journal_path(tmp_path / "out.db").read_text().splitlines()
    assert len(lines) == len(journal) == 2
    assert not list(tmp_path.glob("*.lock"))


def test_a_sweep_into_a_database_another_holds_exits_2_and_runs_nothing(tmp_path: Path) -> None:
    from mrcr_ompl.bench import runner

    with runner.sweep_lock(tmp_path / "out.db", "mrcr compare --db out.db"):
        result = CliRunner().invoke(main, bench_args(tmp_path, tasks="greedy"))
    assert result.exit_code == 2, result.output
    assert f"--db {tmp_path / 'out.db'}: {tmp_path / 'out.db'} is being written by pid " in result.output
    assert "(mrcr compare --db out.db) since " in result.output
    assert list(tmp_path.iterdir()) == []


def test_runs_share_the_cores_and_record_the_loop_workers(benchmarked: tuple[Path, str]) -> None:
    folder, _ = benchmarked
    # --jobs 2 on any machine: each run's loop gets the cores over the jobs, at least one.
    expected = bench.loop_workers(2)
    assert {row[0] for row in rows(folder / "out.db", "SELECT workers FROM runs")} == {expected}
    assert [bench.loop_workers(jobs, cores=4) for jobs in (1, 2, 3, 4, 8)] == [4, 2, 1, 1, 1]
