"""Figure files: the format a suffix names, and writing a figure whole or not at all."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib as mpl
from matplotlib.figure import Figure

if TYPE_CHECKING:  # annotations only
    from matplotlib.typing import RcKeyType

#: Output formats by file suffix.
FIGURE_FORMATS: dict[str, str] = {".png": "png", ".pdf": "pdf", ".svg": "svg"}

#: Resolution of raster (PNG) figures in the screen style, in dots per inch.
PNG_DPI = 170

# Settings that hold only while a figure is written: TrueType (Type 42) fonts in
# PDF/PS, because Type 3 bitmaps-as-programs are refused by many paper systems.
SAVE_RC: dict[RcKeyType, Any] = {"pdf.fonttype": 42, "ps.fonttype": 42, "svg.hashsalt": "mrcr-ompl"}

# Dates left out of the file metadata so the same input gives the same bytes.
_SAVE_METADATA: dict[str, dict[str, Any]] = {
    "png": {"Software": "mrcr-ompl (matplotlib)"},
    "pdf": {"Creator": "mrcr-ompl (matplotlib)", "CreationDate": None},
    "svg": {"Creator": "mrcr-ompl (matplotlib)", "Date": None},
}


def figure_format(output: Path) -> str:
    """The format that ``output``'s suffix names; ValueError for any other suffix."""
    suffix = output.suffix.lower()
    if suffix not in FIGURE_FORMATS:
        shown = repr(output.suffix) if output.suffix else "no suffix"
        raise ValueError(f"{output}: cannot write a figure with {shown}; use one of "
                         f"{', '.join(FIGURE_FORMATS)}")
    return FIGURE_FORMATS[suffix]


def check_dpi(dpi: float | None) -> float | None:
    """``dpi`` if it is None or a resolution between 10 and 1200 dots per inch."""
    if dpi is not None and not (10.0 <= float(dpi) <= 1200.0):
        raise ValueError(f"dpi: {dpi} is not a resolution between 10 and 1200 dots per inch")
    return dpi


@contextmanager
def atomic_output(output: Path) -> Iterator[Path]:
    """A temporary path beside ``output`` that becomes ``output`` (by rename) only if
    the block finishes, so a file is written whole or not at all. The temporary
    name keeps the suffix, because some writers (Pillow, ffmpeg) pick the format
    from it."""
    temporary = output.with_name(f".{output.stem}.tmp{output.suffix}")
    try:
        yield temporary
        temporary.replace(output)
    finally:
        temporary.unlink(missing_ok=True)


def save_figure(fig: Figure, output: Path, format_name: str, dpi: float) -> None:
    """Write ``fig`` to ``output`` whole or not at all (temporary file + rename);
    ``dpi`` is the resolution of a PNG, in dots per inch."""
    with atomic_output(output) as temporary, mpl.rc_context(SAVE_RC):
        fig.savefig(temporary, format=format_name, dpi=dpi, metadata=_SAVE_METADATA[format_name])
