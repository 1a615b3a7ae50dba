"""``mrcr report``: figures of a real Planner Arena database (made from real OMPL
benchmark logs by the real ``ompl_benchmark_statistics``), as HTML and PDF."""

from __future__ import annotations

import base64
import re
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mrcr_ompl.bench import compare, report
from mrcr_ompl.bench.ompl_log import build_database, format_benchmark_log
from mrcr_ompl.cli import main
from mrcr_ompl.coupled.presets import resolve_planners
from mrcr_ompl.coupled.query import MultiRobotQuery
from tests.bench.test_compare import write_query

PLANNERS = ("drrt-star", "ompl-rrtconnect")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def record(query: MultiRobotQuery, planner: str, run: int, first: float | None,
           costs: list[float]) -> compare.RunRecord:
    """A run that found ``costs`` one second apart from ``first`` (s), or nothing."""
    progress = [(first + i, cost) for i, cost in enumerate(costs)] if first is not None else []
    return compare.RunRecord(query.name, query.robots, planner, planner, run, query.seed + run, 5.0,
                             "solved" if first is not None else "timeout", planning_time=5.0,
                             time_to_first=first, path_length=costs[-1] if costs else None,
                             makespan=10.0 if costs else None, cost_progress=progress, started_at=1.8e9,
                             host="test")


@pytest.fixture(scope="module")
def database(tmp_path_factory) -> Path:
    """Two queries (k = 2 and 3) of one set, two planners, two runs each:
    drrt-star solves everything at 0.5 s and improves; rrtconnect solves the k = 2
    query only, at 2 s, at a higher cost."""
    folder = tmp_path_factory.mktemp("report")
    queries = [MultiRobotQuery.load(write_query(folder, robots)) for robots in (2, 3)]
    choices = resolve_planners(PLANNERS)
    logs = []
    for query in queries:
        records = []
        for run in range(2):
            records.append(record(query, "drrt-star", run, 0.5, [12.0, 11.0, 10.0]))
            records.append(record(query, "ompl-rrtconnect", run, 2.0 if query.robots == 2 else None,
                                  [15.0] if query.robots == 2 else []))
        log = folder / f"{query.name}.log"
        log.write_text(format_benchmark_log(compare.experiment_log(query, choices, records, 2, 5.0, 4096.0)))
        logs.append(log)
    db = folder / "arena.db"
    build_database(logs, db)
    return db


def test_runs_are_read_with_their_query_set_k_and_progress(database: Path) -> None:
    data = report.read_arena_database(database)
    assert len(data.runs) == 8
    assert data.planners == list(PLANNERS)
    assert data.query_sets() == ["park-to-room"]
    assert data.ks("park-to-room") == [2, 3]
    drrt = data.group("park-to-room", 2, "drrt-star")[0]
    assert drrt.solved and drrt.time_to_first == pytest.approx(0.5) and drrt.best_cost == pytest.approx(10.0)
    assert [cost for _, cost in drrt.progress] == [12.0, 11.0, 10.0]
    unsolved = data.group("park-to-room", 3, "ompl-rrtconnect")[0]
    assert not unsolved.solved and unsolved.status == "Timeout" and unsolved.best_cost is None


def test_query_sets_are_names_without_k_and_seed() -> None:
    assert report.query_set_of("exit-swap-k3-s1") == "exit-swap"
    assert report.query_set_of("cross-k12") == "cross"
    assert report.query_set_of("my-query") == "my-query"


def test_success_curve_counts_runs_solved_by_each_time() -> None:
    runs = [report.ArenaRun("q", "q", 2, "p", first is not None, "", 5.0, first, 1.0 if first else None, 5.0)
            for first in (1.0, 3.0, None, None)]
    assert report.success_curve(runs, np.array([0.5, 1.0, 2.0, 4.0])).tolist() == [0.0, 0.25, 0.25, 0.5]


def test_median_cost_over_time_starts_once_half_the_runs_have_a_solution() -> None:
    def run(first: float | None, costs: list[float]) -> report.ArenaRun:
        progress = tuple((first + i, c) for i, c in enumerate(costs)) if first is not None else ()
        return report.ArenaRun("q", "q", 2, "p", first is not None, "", 5.0, first, costs[-1] if costs else None,
                               5.0, progress)

    runs = [run(0.0, [4.0, 2.0]), run(2.0, [3.0]), run(None, [])]
    median = report.median_cost_ratio_over_time(runs, {"q": 2.0}, np.array([0.5, 1.5, 2.5]))
    # Until 2 s only one run of three has a solution: no median; then (1, 1.5, inf) -> 1.5.
    assert np.isnan(median[0]) and np.isnan(median[1])
    assert median[2] == pytest.approx(1.5)


def test_summary_has_a_row_per_set_k_and_planner_with_cost_over_the_query_best(database: Path) -> None:
    rows = {(row.robots, row.planner): row for row in report.summarize(report.read_arena_database(database))}
    assert set(rows) == {(2, "drrt-star"), (2, "ompl-rrtconnect"), (3, "drrt-star"), (3, "ompl-rrtconnect")}
    assert rows[(2, "ompl-rrtconnect")].solved == 2 and rows[(2, "ompl-rrtconnect")].cost_ratio == pytest.approx(1.5)
    assert rows[(3, "ompl-rrtconnect")].solved == 0 and rows[(3, "ompl-rrtconnect")].cost_ratio is None
    assert rows[(2, "drrt-star")].time_to_first == pytest.approx(0.5)


def test_html_report_embeds_the_four_figures_of_each_query_set_as_png(database: Path, tmp_path: Path) -> None:
    output = tmp_path / "report.html"
    result = CliRunner().invoke(main, ["report", str(database), "-o", str(output)])
    assert result.exit_code == 0, result.output
    assert "8 runs of 2 planners on 2 queries" in result.output
    page = output.read_text()
    images = re.findall(r"<img alt='([^']*)' src='data:image/png;base64,([^']*)'>", page)
    assert [alt for alt, _ in images] == [f"park-to-room: {title.lower()}" for _, title in report.FIGURE_KINDS]
    for _, encoded in images:
        assert base64.b64decode(encoded).startswith(PNG_SIGNATURE)
    for planner in PLANNERS:
        assert f"<td>{planner}</td>" in page


def test_pdf_report_has_a_summary_page_and_a_page_per_figure(database: Path, tmp_path: Path) -> None:
    output = tmp_path / "report.pdf"
    result = CliRunner().invoke(main, ["report", str(database), "-o", str(output)])
    assert result.exit_code == 0, result.output
    content = output.read_bytes()
    assert content.startswith(b"%PDF")
    assert len(re.findall(rb"/Type /Page\b", content)) == 1 + len(report.FIGURE_KINDS)


def test_every_figure_has_a_panel_per_k_with_a_line_or_box_per_planner(database: Path) -> None:
    data = report.read_arena_database(database)
    for kind, _ in report.FIGURE_KINDS:
        fig = report.figure(data, "park-to-room", kind)
        panels = [ax for ax in fig.axes if ax.get_title()]
        assert [ax.get_title().splitlines()[0] for ax in panels] == ["k = 2 robots moving", "k = 3 robots moving"]
        if kind in ("success", "progress"):
            drawn = {line.get_label() for ax in panels for line in ax.get_lines()
                     if not str(line.get_label()).startswith("_")}
            # rrtconnect never has half its k = 3 runs solved, but solves k = 2 from 2 s.
            assert drawn == set(PLANNERS)
        else:
            # A box per planner in its colour; under each, solved / runs.
            assert [tick.get_text() for tick in panels[1].get_xticklabels()] == ["2/2", "0/2"]
            assert len(panels[1].patches) == 1  # rrtconnect solved nothing at k = 3
        assert [text.get_text() for text in fig.legends[0].get_texts()] == list(PLANNERS)


@pytest.mark.parametrize("make_bad, reason", [
    (lambda path: path.write_text("not a database"), "not an SQLite database"),
    (lambda path: sqlite3.connect(path).execute("CREATE TABLE other (x)").connection.commit(),
     "not a Planner Arena database: no table 'experiments'"),
    (lambda path: None, "no such file"),
])
def test_a_database_that_is_not_planner_arenas_is_exit_2_and_nothing_written(tmp_path: Path, make_bad,
                                                                              reason: str) -> None:
    db, output = tmp_path / "bad.db", tmp_path / "report.html"
    make_bad(db)
    result = CliRunner().invoke(main, ["report", str(db), "-o", str(output)])
    assert result.exit_code == 2
    assert reason in result.output
    assert not output.exists() and list(tmp_path.glob(".report*")) == []


def test_report_refuses_an_unknown_suffix_before_reading(database: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["report", str(database), "-o", str(tmp_path / "report.png")])
    assert result.exit_code == 2
    assert "--output" in result.output and ".html or .htm or .pdf" in result.output
