"""``mrcr compare``: real planners in fresh processes, real OMPL benchmark logs, and
the Planner Arena database made from them by the real ``ompl_benchmark_statistics``."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mrcr_ompl.bench import compare
from mrcr_ompl.cli import main
from mrcr_ompl.coupled import presets
from mrcr_ompl.coupled.query import MultiRobotQuery
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT

# The module's sweep fixture is costly: one worker builds it for all its tests.
pytestmark = pytest.mark.xdist_group("compare-sweep")

SCENE = ROOT / "scenes" / "exp2" / "scattered-wide-k3-n10-s0.json"
PLANNERS = ("ompl-rrtconnect", "drrt-star")
#: Goals inside the 5 m room, well apart (m).
GOALS = {2: [(1.0, 3.8), (4.0, 3.8)], 3: [(1.0, 3.8), (4.0, 3.8), (2.5, 2.5)]}
QUERY_SEED = 7
RUN_COLUMNS = {"time", "solved", "approximate_solution", "status", "solution_length", "best_cost", "makespan",
               "collision_checks", "time_to_first_solution", "seed", "experimentid", "plannerid"}


def write_query(folder: Path, robots: int) -> Path:
    """A k-robot query in the empty room (no objects present): robots from their
    parking spots to goals in the room."""
    scene = Scene.load(SCENE)
    indices = tuple(range(robots))
    starts = np.array([scene.robots[i].start[:2] for i in indices], float)
    query = MultiRobotQuery(scene, indices, starts, np.array(GOALS[robots], float), 0, 10.0, QUERY_SEED,
                            f"park-to-room-k{robots}")
    path = folder / f"query-k{robots}.json"
    query.save(path)
    return path


def compare_args(queries: list[Path], db: Path, planners: str = ",".join(PLANNERS), runs: int = 2,
                 extra: tuple[str, ...] = ()) -> list[str]:
    return ["compare", "--scenes", *map(str, queries), "--planners", planners, "--runs", str(runs),
            "--time-limit", "2", "--jobs", "2", "--db", str(db), *extra]


def table(db: Path, sql: str) -> list[tuple]:
    with sqlite3.connect(db) as connection:
        return connection.execute(sql).fetchall()


def dump(db: Path) -> list[str]:
    with sqlite3.connect(db) as connection:
        return list(connection.iterdump())


@pytest.fixture(scope="module")
def comparison(tmp_path_factory) -> dict:
    """One 2-query (k = 2 and 3), 2-planner, 2-run comparison through the CLI."""
    folder = tmp_path_factory.mktemp("compare")
    queries = [write_query(folder, 2), write_query(folder, 3)]
    db, table_csv = folder / "out.db", folder / "out.csv"
    result = CliRunner().invoke(main, compare_args(queries, db, extra=("--csv", str(table_csv))))
    assert result.exit_code == 0, result.output
    return {"folder": folder, "queries": queries, "db": db, "csv": table_csv, "output": result.stdout,
            "progress": result.stderr, "dump": dump(db)}


def test_database_has_the_planner_arena_schema_and_every_run(comparison):
    db = comparison["db"]
    objects = {name for (name,) in table(db, "SELECT name FROM sqlite_master WHERE type IN ('table', 'view')")}
    assert {"experiments", "plannerConfigs", "runs", "progress", "enums",
            "bestPlannerConfigs", "bestPlannerConfigsPerExperiment"} <= objects
    columns = {row[1] for row in table(db, "PRAGMA table_info(runs)")}
    assert RUN_COLUMNS <= columns
    assert {"runid", "time", "best_cost"} <= {row[1] for row in table(db, "PRAGMA table_info(progress)")}

    experiments = table(db, "SELECT name, timelimit, runcount, robots, seed FROM experiments ORDER BY name")
    assert experiments == [("park-to-room-k2", 2.0, 2, 2, str(QUERY_SEED)),
                           ("park-to-room-k3", 2.0, 2, 3, str(QUERY_SEED))]
    assert sorted(name for (name,) in table(db, "SELECT name FROM plannerConfigs")) == \
        sorted(f"geometric_{p}" for p in PLANNERS)
    runs = table(db, "SELECT e.name, p.name, r.seed, r.solved, r.status, r.solution_length, r.best_cost "
                     "FROM runs r JOIN experiments e ON r.experimentid = e.id "
                     "JOIN plannerConfigs p ON r.plannerid = p.id")
    assert len(runs) == 2 * 2 * 2
    for experiment in ("park-to-room-k2", "park-to-room-k3"):
        for planner in PLANNERS:
            assert sorted(r[2] for r in runs if r[0] == experiment and r[1] == f"geometric_{planner}") == \
                [QUERY_SEED, QUERY_SEED + 1]
    statuses = dict(table(db, "SELECT value, description FROM enums WHERE name = 'status'"))
    for _, _, _, solved, status, length, best in runs:
        assert statuses[status] in ("Exact solution", "Timeout", "Abort", "Crash")
        assert solved == (statuses[status] == "Exact solution")
        if solved:
            assert length > 0 and best == length
    # Progress rows belong to runs, and the last best cost of a solved run is its solution length.
    orphans = table(db, "SELECT COUNT(*) FROM progress WHERE runid NOT IN (SELECT id FROM runs)")
    assert orphans == [(0,)]
    for run_id, length in table(db, "SELECT id, solution_length FROM runs WHERE solved = 1"):
        costs = table(db, f"SELECT best_cost FROM progress WHERE runid = {run_id} ORDER BY time")
        assert costs and math.isclose(costs[-1][0], length, rel_tol=1e-9)
        assert all(a[0] >= b[0] - 1e-9 for a, b in zip(costs, costs[1:])), "best cost never rises"


def test_logs_are_ompl_benchmark_logs_one_per_query(comparison):
    logs = sorted((comparison["db"].parent / "out.db.logs").glob("*.log"))
    assert [log.name for log in logs] == ["park-to-room-k2.log", "park-to-room-k3.log"]
    text = logs[0].read_text()
    assert text.startswith("OMPL version ") and "\nExperiment park-to-room-k2\n" in text
    assert "\n2.0 seconds per run\n" in text
    assert "\n2 runs per planner\n" in text and "\ngeometric_drrt-star\n" in text
    run_lines = [line for line in text.splitlines() if line.count("; ") >= 5]
    assert len(run_lines) == 4 and all(line.endswith("; ") for line in run_lines)


def test_csv_has_one_row_per_run(comparison):
    rows = list(csv.DictReader(comparison["csv"].open()))
    assert len(rows) == 8
    assert set(rows[0]) >= {"query", "k", "planner", "run", "seed", "status", "time", "time_to_first",
                            "path_length", "makespan", "collision_checks"}
    assert {(r["query"], r["k"]) for r in rows} == {("park-to-room-k2", "2"), ("park-to-room-k3", "3")}
    for row in rows:
        assert int(row["seed"]) == QUERY_SEED + int(row["run"])
        assert row["status"] in ("solved", "timeout", "failed", "crash")
        if row["status"] == "solved":
            assert float(row["path_length"]) > 0 and float(row["makespan"]) > 0
            assert 0 <= float(row["time_to_first"]) <= float(row["time"]) + 1e-6
    # The CSV and the database come from the same runs.
    db_lengths = sorted(length for (length,) in table(comparison["db"], "SELECT solution_length FROM runs")
                        if length is not None)
    csv_lengths = sorted(float(r["path_length"]) for r in rows if r["path_length"])
    assert np.allclose(db_lengths, csv_lengths)


def test_summary_has_a_row_per_query_and_planner_naming_the_moving_robots(comparison):
    lines = comparison["output"].splitlines()
    assert lines[0].split()[:5] == ["query", "moving", "robots", "planner", "runs"]
    rows = lines[2:6]
    for planner in PLANNERS:
        assert sum(line.startswith("park-to-room-k2  r1, r2      ") and f" {planner} " in line for line in rows) == 1
        assert sum(line.startswith("park-to-room-k3  r1, r2, r3  ") and f" {planner} " in line for line in rows) == 1


def test_summary_has_a_row_per_planner_and_per_number_of_moving_robots(comparison):
    text = comparison["output"]
    per_planner = text[text.index("\nplanner ") + 1:].splitlines()
    assert per_planner[0].split()[:3] == ["planner", "queries", "runs"]
    assert sorted(line.split()[:3] for line in per_planner[2:4]) == sorted([p, "2", "4"] for p in PLANNERS)
    per_k = text[text.index("\nmoving robots ") + 1:].splitlines()
    assert sorted((r.split()[0], r.split()[1]) for r in per_k[2:6]) == sorted((k, p) for k in "23" for p in PLANNERS)


def test_piped_output_has_one_plain_line_per_finished_run(comparison):
    lines = comparison["progress"].splitlines()
    runs = [line for line in lines if line.startswith("compare: ")]
    assert len(runs) == 8
    assert [line.split()[1] for line in runs] == [f"{i}/8" for i in range(1, 9)]
    assert all(" (seed " in line and ("solved in " in line or "timeout in " in line) for line in runs)


def test_rerunning_the_same_command_runs_nothing_and_gives_the_same_database(comparison):
    journal = comparison["db"].with_name("out.db.runs.jsonl")
    lines_before = journal.read_text().splitlines()
    result = CliRunner().invoke(main, compare_args(comparison["queries"], comparison["db"],
                                                   extra=("--csv", str(comparison["csv"]))))
    assert result.exit_code == 0, result.output
    assert "8 runs of 2 queries, 0 new" in result.output
    assert journal.read_text().splitlines() == lines_before
    assert dump(comparison["db"]) == comparison["dump"]


def test_more_runs_reuse_the_journal_and_run_only_the_missing_ones(comparison, tmp_path):
    db = tmp_path / "more.db"
    shutil.copy(comparison["db"].with_name("out.db.runs.jsonl"), db.with_name("more.db.runs.jsonl"))
    result = CliRunner().invoke(main, compare_args(comparison["queries"], db, planners="ompl-rrtconnect", runs=3))
    assert result.exit_code == 0, result.output
    # The database holds every run of the journal: drrt-star's too, though not asked for this time.
    assert "10 runs of 2 queries, 2 new" in result.output
    seeds = table(db, "SELECT p.name, r.seed FROM runs r JOIN plannerConfigs p ON r.plannerid = p.id")
    assert sorted(seed for name, seed in seeds if name == "geometric_ompl-rrtconnect") == [7, 7, 8, 8, 9, 9]
    assert sorted(seed for name, seed in seeds if name == "geometric_drrt-star") == [7, 7, 8, 8]


@pytest.mark.parametrize("planners,named", [("ompl-rrtconnect,nope", "'nope'"),
                                            ("missing-preset.json", "missing-preset.json")])
def test_unknown_planner_exits_2_naming_it_and_writes_nothing(tmp_path, planners, named):
    query = write_query(tmp_path, 2)
    db = tmp_path / "out.db"
    result = CliRunner().invoke(main, compare_args([query], db, planners=planners,
                                                   extra=("--csv", str(tmp_path / "out.csv"))))
    assert result.exit_code == 2, result.output
    assert named in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [query.name]


def test_invalid_query_file_exits_2_naming_the_file_and_field(tmp_path):
    good = write_query(tmp_path, 2)
    document = json.loads(good.read_text())
    document["robots"][0]["goal"] = [-3.0, 2.0]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(document))
    result = CliRunner().invoke(main, compare_args([good, bad], tmp_path / "out.db"))
    assert result.exit_code == 2, result.output
    assert "bad.json" in result.output and "robots[0].goal" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", good.name]


def test_preset_names_the_planner_and_refuses_parameters_the_planner_does_not_take(tmp_path):
    preset = tmp_path / "fast.json"
    preset.write_text(json.dumps({"planner": "ompl-rrtconnect", "name": "rrtconnect-fast"}))
    choice = presets.resolve_planner(str(preset))
    assert (choice.label, choice.planner, choice.ompl_name) == ("rrtconnect-fast", "ompl-rrtconnect",
                                                                "geometric_rrtconnect-fast")
    preset.write_text(json.dumps({"planner": "ompl-rrtconnect", "params": {"range": 1}}))
    assert presets.resolve_planner(str(preset)).params == {"range": 1.0}
    preset.write_text(json.dumps({"planner": "ompl-rrtconnect", "params": {"rewire_factor": 2.0}}))
    with pytest.raises(presets.PresetError, match=r"fast.json: params.rewire_factor: unknown .*accepted: range"):
        presets.resolve_planner(str(preset))
    preset.write_text(json.dumps({"planner": "ompl-rrtconnect", "colour": "red"}))
    with pytest.raises(presets.PresetError, match="colour: unknown field"):
        presets.resolve_planner(str(preset))


def test_a_run_that_outlives_its_guard_is_stopped_and_recorded_as_a_crash(tmp_path):
    query = MultiRobotQuery.load(write_query(tmp_path, 3))
    [task] = compare.make_tasks([query], presets.resolve_planners(["drrt-star"]), 1, 5.0)
    records: list[compare.RunRecord] = []
    compare.run_tasks([dataclasses.replace(task, guard_seconds=0.3)], 1, records.append)
    [record] = records
    assert record.status == "crash" and "wall-clock guard" in record.message


def test_a_crashing_run_is_recorded_with_its_message_and_the_command_exits_1_saying_so(tmp_path):
    # 1 MB of address space is not enough to load the planners: every run fails.
    query = write_query(tmp_path, 2)
    db = tmp_path / "crash.db"
    result = CliRunner().invoke(main, compare_args([query], db, planners="ompl-rrtconnect", runs=1,
                                                   extra=("--memory-limit", "1")))
    # The outputs are written all the same; the exit code does not hide the crash.
    assert result.exit_code == 1, result.output
    assert "1 of 1 runs crashed (status 'crash'" in result.output
    assert "park-to-room-k2 ompl-rrtconnect run 0 (seed 7): " in result.output
    [(status, solved)] = table(db, "SELECT status, solved FROM runs")
    assert table(db, f"SELECT description FROM enums WHERE name = 'status' AND value = {status}") == [("Crash",)]
    assert solved == 0
    [(setup,)] = table(db, "SELECT setup FROM experiments")
    assert "geometric_ompl-rrtconnect run 0 (seed 7): crash: " in setup


def test_an_edited_query_under_the_same_name_is_not_taken_from_the_journal(tmp_path):
    query = MultiRobotQuery.load(write_query(tmp_path, 2))
    moved = dataclasses.replace(query, goals=query.goals + [[0.0, -0.5], [0.0, 0.0]])
    choices = presets.resolve_planners(["ompl-rrtconnect"])
    [before], [after] = compare.make_tasks([query], choices, 1, 2.0), compare.make_tasks([moved], choices, 1, 2.0)
    assert before.key[:5] == after.key[:5] and before.key != after.key
    # The time limit is part of the key; the query's own limit is not.
    [longer] = compare.make_tasks([dataclasses.replace(query, time_limit=99.0)], choices, 1, 2.0)
    assert longer.key == before.key


@pytest.mark.parametrize("make_bad,option,reason", [
    (lambda folder: (folder / "out.db").mkdir(), "--db", "is a folder"),
    (lambda folder: (folder / "out.csv").mkdir(), "--csv", "is a folder"),
    (lambda folder: (folder / "out.db.runs.jsonl").mkdir(), "--db", "journal"),
    (lambda folder: (folder / "logs").write_text(""), "--logs", "is not a folder"),
    (lambda folder: (folder / "out.db.logs" / "park-to-room-k2.log").mkdir(parents=True), "--db", "is a folder"),
], ids=["db-folder", "csv-folder", "journal-folder", "logs-in-a-file", "log-file-folder"])
def test_an_output_that_cannot_be_written_exits_2_before_any_run(tmp_path, make_bad, option, reason):
    query = write_query(tmp_path, 2)
    make_bad(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    logs = ("--logs", str(tmp_path / "logs" / "inside")) if option == "--logs" else ()
    result = CliRunner().invoke(main, compare_args([query], tmp_path / "out.db", planners="ompl-rrtconnect", runs=1,
                                                   extra=("--csv", str(tmp_path / "out.csv"), *logs)))
    assert result.exit_code == 2, result.output
    assert option in result.output and reason in result.output
    assert sorted(tmp_path.rglob("*")) == before


def test_runs_whose_seeds_would_pass_the_largest_seed_are_refused_before_any_run(tmp_path):
    path = write_query(tmp_path, 2)
    document = json.loads(path.read_text())
    document["seed"] = 2**63 - 2
    path.write_text(json.dumps(document))
    result = CliRunner().invoke(main, compare_args([path], tmp_path / "out.db", planners="ompl-rrtconnect", runs=3))
    assert result.exit_code == 2, result.output
    # The query reader may refuse such a seed itself; if not, --runs is named.
    assert "--runs 3: the last run of" in result.output or "seed:" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_a_query_seed_above_the_largest_seed_is_refused_naming_the_field(tmp_path):
    path = write_query(tmp_path, 2)
    document = json.loads(path.read_text())
    document["seed"] = 2**70
    path.write_text(json.dumps(document))
    result = CliRunner().invoke(main, compare_args([path], tmp_path / "out.db", planners="ompl-rrtconnect", runs=1))
    assert result.exit_code == 2, result.output
    assert f"{path}: seed: " in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]
