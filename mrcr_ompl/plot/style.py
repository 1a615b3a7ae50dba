"""Figure styles: text sizes, line widths, fonts and widths for screen and for print.

``screen`` is the default: sans-serif text sized for reading a PNG on a monitor.
``paper`` sets serif fonts (a Times-like face when one is installed; matplotlib's
bundled STIX otherwise), print sizes (8 pt text, 7 pt ticks) and the widths of a
two-column paper: 3.5 in for one column, 7.16 in across both (IEEE's
templates). Styles apply through a ``matplotlib.rc_context`` while a figure is
drawn and written, so global ``rcParams`` stay as they were.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import matplotlib as mpl

if TYPE_CHECKING:  # annotations only
    from matplotlib.typing import RcKeyType

#: Figure widths of a two-column paper, in inches.
COLUMN_WIDTHS: dict[str, float] = {"single": 3.5, "double": 7.16}

Column = Literal["single", "double"]


@dataclass(frozen=True)
class FigureStyle:
    """Sizes and fonts of one figure style.

    Attributes
    ----------
    name : str
        ``"screen"`` or ``"paper"``.
    font_family : str
        matplotlib font family: ``"sans-serif"`` or ``"serif"``.
    title_size, label_size, tick_size, legend_size, annotation_size : float
        Text sizes in points: titles, axis labels, tick labels, legends, and
        labels drawn on the data (object names, times, event names).
    line_width : float
        Width of plotted paths and curves, in points.
    titles : bool
        Whether figures carry a title (papers put it in the caption).
    raster_dpi : float
        Resolution of PNG output, in dots per inch.
    column_widths : dict of str to float, optional
        Figure width by column in inches; empty for a style that sizes figures
        to the scene instead.
    """

    name: str
    font_family: str
    title_size: float
    label_size: float
    tick_size: float
    legend_size: float
    annotation_size: float
    line_width: float
    titles: bool
    raster_dpi: float
    column_widths: dict[str, float]

    def width(self, column: Column | None, default: Column) -> float | None:
        """The figure width in inches for ``column`` (or ``default``), or None for
        a style without fixed widths."""
        if not self.column_widths:
            return None
        return self.column_widths[column or default]

    def rc(self) -> dict[RcKeyType, Any]:
        """The rcParams this style sets while a figure is drawn."""
        settings: dict[RcKeyType, Any] = {
            "font.family": self.font_family,
            "font.size": self.label_size,
            "axes.labelsize": self.label_size,
            "axes.titlesize": self.title_size,
            "xtick.labelsize": self.tick_size,
            "ytick.labelsize": self.tick_size,
            "legend.fontsize": self.legend_size,
            "legend.title_fontsize": self.legend_size,
        }
        if self.font_family == "serif":
            # The face itself, not the family "serif": texts keep their font when the
            # figure is drawn later, outside this style (e.g. in the caller's notebook).
            settings["font.family"] = [_serif_face()]
            settings["mathtext.fontset"] = "stix"
            settings["axes.linewidth"] = 0.6
            settings["xtick.major.width"] = 0.6
            settings["ytick.major.width"] = 0.6
            settings["xtick.major.size"] = 2.5
            settings["ytick.major.size"] = 2.5
        return settings


@functools.cache
def _serif_face() -> str:
    """The first installed of the Times-like faces; STIX ships with matplotlib,
    so there always is one."""
    from matplotlib import font_manager

    installed = {entry.name for entry in font_manager.fontManager.ttflist}
    for face in ("Times New Roman", "Times", "Nimbus Roman", "Nimbus Roman No9 L", "STIXGeneral"):
        if face in installed:
            return face
    return "DejaVu Serif"


STYLES: dict[str, FigureStyle] = {
    "screen": FigureStyle(name="screen", font_family="sans-serif", title_size=10.0, label_size=9.0,
                          tick_size=8.0, legend_size=8.0, annotation_size=7.0, line_width=1.1, titles=True,
                          raster_dpi=170.0, column_widths={}),
    "paper": FigureStyle(name="paper", font_family="serif", title_size=8.0, label_size=8.0, tick_size=7.0,
                         legend_size=7.0, annotation_size=6.0, line_width=0.8, titles=False,
                         raster_dpi=300.0, column_widths=dict(COLUMN_WIDTHS)),
}


def get_style(style: str | FigureStyle) -> FigureStyle:
    """The style named ``style`` (``"screen"`` or ``"paper"``), or ``style`` itself.

    Raises
    ------
    ValueError
        Naming ``style`` and the known styles, for an unknown name.
    """
    if isinstance(style, FigureStyle):
        return style
    if style not in STYLES:
        raise ValueError(f"style: {style!r} is not a figure style; use one of {', '.join(STYLES)}")
    return STYLES[style]


def check_column(column: str | None) -> Column | None:
    """``column`` if it is ``"single"``, ``"double"`` or None; ValueError naming it otherwise."""
    if column is None or column in COLUMN_WIDTHS:
        return column  # type: ignore[return-value]  # checked against the two names just above
    raise ValueError(f"column: {column!r} is not a column width; use single ({COLUMN_WIDTHS['single']} in) "
                     f"or double ({COLUMN_WIDTHS['double']} in)")


@contextmanager
def drawing_style(style: FigureStyle) -> Iterator[None]:
    """Apply ``style``'s rcParams while the block draws, and restore them after."""
    with mpl.rc_context(style.rc()):
        yield
