"""The summary tables and CSV files of benchmarks: aligned text for a terminal,
CSV text for other tools, with a cell for a value a run does not have.

``mrcr compare`` and ``mrcr bench`` build their rows; this module lays them out.
"""

from __future__ import annotations

import csv
import io
import statistics
from collections.abc import Iterable, Sequence
from typing import Any

#: The summary-table cell of a value no run has.
MISSING = "-"


def median_or_none(values: Iterable[float | None]) -> float | None:
    """The median of the values that are not None, or None if there are none."""
    present = [value for value in values if value is not None]
    return statistics.median(present) if present else None


def number_cell(value: float | None, digits: int) -> str:
    """``value`` with ``digits`` decimals, or :data:`MISSING` for None."""
    return MISSING if value is None else f"{value:.{digits}f}"


def aligned_table(header: Sequence[str], rows: Iterable[Sequence[str]], name_column: int | Sequence[int]) -> str:
    """An aligned text table: the header, a rule of dashes, then one line per row.

    Parameters
    ----------
    header
        The column titles.
    rows
        The cells of each row, as text, one per column.
    name_column
        The index of the column aligned left (the names), or the indices of
        several; the others, numbers, are aligned right.

    Returns
    -------
    str
        The lines joined by newlines, without trailing spaces or a final newline.
    """
    lines = [tuple(header)] + [tuple(row) for row in rows]
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    left = {name_column} if isinstance(name_column, int) else set(name_column)
    text = ["  ".join(value.ljust(widths[i]) if i in left else value.rjust(widths[i])
                      for i, value in enumerate(line)).rstrip() for line in lines]
    text.insert(1, "-" * len(text[0]))
    return "\n".join(text)


def csv_text(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """CSV text with a header line and one line per row; an empty cell for None.

    Lines end in ``\\n``; other values are written as :mod:`csv` writes them
    (floats at full precision).
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if value is None else value for value in row])
    return buffer.getvalue()
