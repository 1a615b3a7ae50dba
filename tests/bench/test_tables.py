"""The summary tables and CSV text both benchmarks write."""

from __future__ import annotations

import csv
import io

from mrcr_ompl.bench import tables


def test_table_aligns_names_left_and_numbers_right_under_a_rule() -> None:
    text = tables.aligned_table(("k", "planner", "cost (m)"), [("2", "drrt-star", "9.72"), ("10", "vg-rvo", "-")],
                                name_column=1)
    assert text.splitlines() == [
        " k  planner    cost (m)",
        "-----------------------",
        " 2  drrt-star      9.72",
        "10  vg-rvo            -",
    ]


def test_table_lines_carry_no_trailing_spaces_when_the_name_column_is_last() -> None:
    text = tables.aligned_table(("runs", "task"), [("1", "greedy"), ("12", "dp")], name_column=1)
    assert text.splitlines() == ["runs  task", "----------", "   1  greedy", "  12  dp"]


def test_number_cells_round_and_mark_a_missing_value() -> None:
    assert tables.number_cell(0.6604, 3) == "0.660"
    assert tables.number_cell(None, 2) == tables.MISSING == "-"


def test_median_ignores_runs_without_the_value() -> None:
    assert tables.median_or_none([3.0, None, 1.0, 2.0]) == 2.0
    assert tables.median_or_none(iter([None, None])) is None
    assert tables.median_or_none([]) is None


def test_csv_leaves_missing_values_empty_and_keeps_floats_exact() -> None:
    text = tables.csv_text(("name", "time", "cost", "solved"), [("a, b", 0.1 + 0.2, None, True), ("c", 2, 1.5, False)])
    assert text.endswith("\n") and "\r" not in text
    assert list(csv.reader(io.StringIO(text))) == [["name", "time", "cost", "solved"],
                                                   ["a, b", repr(0.1 + 0.2), "", "True"],
                                                   ["c", "2", "1.5", "False"]]
