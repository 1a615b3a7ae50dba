"""Plain-text tables for the benchmark scripts in tools/ (right-aligned columns)."""

from __future__ import annotations

import sys


def print_table(title: str, header: list[str], rows: list[list[str]]) -> None:
    """Print ``title``, the header, a rule and the rows, each column as wide as its widest cell."""
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows)]
    print(f"\n{title}")
    print("  ".join(str(cell).rjust(width) for cell, width in zip(header, widths)))
    print("  ".join("-" * width for width in widths))
    for row in rows:
        print("  ".join(str(cell).rjust(width) for cell, width in zip(row, widths)))
    sys.stdout.flush()
