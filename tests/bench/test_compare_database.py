"""``mrcr compare`` into an existing database: runs add up, ``--overwrite``
replaces, incomparable runs are refused, solved paths are kept and check out,
and a second writer running at the same time is refused, with real processes."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from mrcr_ompl.bench.ompl_log import benchmark_statistics_command
from mrcr_ompl.cli import main
from mrcr_ompl.coupled.query import MultiRobotQuery
from mrcr_ompl.coupled.solution import QuerySolution
from tests.bench.test_compare import write_query

# The module's sweep fixture is costly: one worker builds it for all its tests.
pytestmark = pytest.mark.xdist_group("compare-database")


def _compare(queries: list[Path], db: Path, planners: str, runs: int, *extra: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, ["compare", "--queries", *map(str, queries), "--planners", planners,
                                       "--runs", str(runs), "--time-limit", "1", "--jobs", "2", "--db", str(db),
                                       *extra])
    return result.exit_code, result.stdout, result.stderr


def _runs(db: Path) -> list[tuple]:
    with sqlite3.connect(db) as connection:
        return sorted(connection.execute(
            "SELECT e.name, p.name, r.seed, r.status, r.solution_length FROM runs r JOIN experiments e "
            "ON r.experimentid = e.id JOIN plannerConfigs p ON r.plannerid = p.id").fetchall())


@pytest.fixture(scope="module")
def appended(tmp_path_factory) -> dict:
    """Two sweeps into one database: then another query, another planner and more runs."""
    folder = tmp_path_factory.mktemp("append")
    k2, k3 = write_query(folder, 2), write_query(folder, 3)
    db = folder / "out.db"
    first = _compare([k2], db, "ompl-rrtconnect,drrt-star", 1)
    assert first[0] == 0, first
    after_first = _runs(db)
    second = _compare([k2, k3], db, "ompl-rrtconnect,vg-rvo", 2)
    assert second[0] == 0, second
    return {"folder": folder, "db": db, "queries": [k2, k3], "first": first, "after_first": after_first,
            "second": second}


def test_a_second_sweep_adds_its_runs_to_those_in_the_database(appended):
    assert len(appended["after_first"]) == 2
    counts = {}
    for experiment, planner, *_ in _runs(appended["db"]):
        key = (experiment, planner.removeprefix("geometric_"))
        counts[key] = counts.get(key, 0) + 1
    assert counts == {("park-to-room-k2", "ompl-rrtconnect"): 2, ("park-to-room-k2", "drrt-star"): 1,
                      ("park-to-room-k2", "vg-rvo"): 2, ("park-to-room-k3", "ompl-rrtconnect"): 2,
                      ("park-to-room-k3", "vg-rvo"): 2}
    # The first sweep's runs are still there, unchanged.
    assert set(appended["after_first"]) <= set(_runs(appended["db"]))
    assert "9 runs of 2 queries, 7 new" in appended["second"][1]


def test_the_database_is_what_ompl_benchmark_statistics_makes_of_the_logs(appended, tmp_path):
    logs = sorted((appended["folder"] / "out.db.logs").glob("*.log"))
    assert [log.name for log in logs] == ["park-to-room-k2.log", "park-to-room-k3.log"]
    rebuilt = tmp_path / "rebuilt.db"
    subprocess.run([*benchmark_statistics_command(), *map(str, logs), "-d", str(rebuilt)], check=True,
                   capture_output=True)
    assert _runs(rebuilt) == _runs(appended["db"])


def test_every_solved_run_keeps_a_timed_path_that_passes_the_exact_check(appended):
    solved = [(e, p.removeprefix("geometric_"), seed) for e, p, seed, _, length in _runs(appended["db"])
              if length is not None]
    kept = sorted((appended["folder"] / "out.db.paths").glob("*/*.json"))
    assert len(kept) == len(solved) > 0
    for path in kept:
        solution = QuerySolution.load(path)
        assert (solution.query.name, solution.planner, solution.seed) in solved
        assert path.name == f"{solution.planner}-run{solution.run}.json"
        assert solution.check() == [], path
    queries = sorted(p.name for p in (appended["folder"] / "out.db.queries").iterdir())
    assert queries == ["park-to-room-k2.json", "park-to-room-k3.json"]
    assert MultiRobotQuery.load(appended["folder"] / "out.db.queries" / queries[0]).to_dict() == \
        MultiRobotQuery.load(appended["queries"][0]).to_dict()


def test_runs_that_would_not_be_comparable_are_refused_before_any_run(appended, tmp_path):
    db, journal = appended["db"], appended["db"].with_name("out.db.runs.jsonl")
    before = journal.read_text()
    edited = MultiRobotQuery.load(appended["queries"][0])
    moved = tmp_path / "moved.json"
    MultiRobotQuery.from_dict({**edited.to_dict(), "seed": 99}).save(moved)
    code, _, errors = _compare([moved], db, "ompl-rrtconnect", 1)
    assert code == 2
    assert "cannot add these runs: query 'park-to-room-k2' is in the database as another query" in errors
    result = CliRunner().invoke(main, ["compare", "--queries", str(appended["queries"][0]), "--planners",
                                       "ompl-rrtconnect", "--runs", "1", "--time-limit", "3", "--db", str(db)])
    assert result.exit_code == 2
    assert "query 'park-to-room-k2' has runs of 1 s in the database, not 3 s" in result.stderr
    assert journal.read_text() == before


def test_overwrite_replaces_the_database_and_everything_beside_it(tmp_path):
    k2 = write_query(tmp_path, 2)
    db = tmp_path / "out.db"
    assert _compare([k2], db, "ompl-rrtconnect", 1)[0] == 0
    code, output, _ = _compare([k2], db, "vg-rvo", 1, "--overwrite")
    assert code == 0, output
    assert [(e, p) for e, p, *_ in _runs(db)] == [("park-to-room-k2", "geometric_vg-rvo")]
    kept = tmp_path / "out.db.paths" / "park-to-room-k2"
    assert sorted(p.name for p in kept.iterdir()) == ["vg-rvo-run0.json"], "the first sweep's paths are gone"
    assert len(db.with_name("out.db.runs.jsonl").read_text().splitlines()) == 1


def test_a_second_compare_into_the_same_database_while_one_runs_is_refused_naming_it(tmp_path):
    query = write_query(tmp_path, 2)
    db = tmp_path / "out.db"
    command = [sys.executable, "-m", "mrcr_ompl.cli", "compare", "--queries", str(query), "--planners",
               "ompl-rrtstar", "--runs", "1", "--time-limit", "6", "--db", str(db)]
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ)
    try:
        lock = tmp_path / "out.db.lock"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if json.loads(lock.read_text())["pid"] == first.pid:
                    break
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.1)
        else:
            pytest.fail("the first sweep never took its lock")
        second = subprocess.run(command[:-2] + ["--db", str(db)], capture_output=True, text=True, timeout=60)
        assert first.poll() is None, "the first sweep was still running"
        assert second.returncode == 2, second.stderr
        assert f"--db {db}: {db} is being written by pid {first.pid} on " in second.stderr
        assert "compare --queries" in second.stderr, "the message names the holder's command"
        out, errors = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, errors
    assert "1 run of 1 query, 1 new" in out
    assert len(_runs(db)) == 1


def test_a_planner_name_that_ran_with_other_parameters_is_a_conflict(tmp_path):
    from mrcr_ompl.bench import compare
    from mrcr_ompl.coupled.presets import PlannerChoice

    query = MultiRobotQuery.load(write_query(tmp_path, 2))
    fast = PlannerChoice("rrtconnect-fast", "ompl-rrtconnect", {"range": 1.0})
    slow = PlannerChoice("rrtconnect-fast", "ompl-rrtconnect", {"range": 0.2})
    [done] = compare.make_tasks([query], [fast], 1, 1.0)
    record = compare.RunRecord(done.query_name, 2, fast.label, fast.planner, 0, done.seed, 1.0, "solved",
                               digest=done.digest, params=dict(fast.params))
    stored = {query.name: query}
    more = compare.make_tasks([query], [fast], 3, 1.0)
    assert compare.append_conflicts(more, stored, [query], {record.key: record}) == []
    other = compare.make_tasks([query], [slow], 1, 1.0)
    assert compare.append_conflicts(other, stored, [query], {record.key: record}) == [
        "planner 'rrtconnect-fast' ran with other parameters in the database (ompl-rrtconnect {\"range\": 1.0})"]
