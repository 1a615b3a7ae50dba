"""Labels that do not overlap: each is put at the nearest free place around its
anchor, with a thin leader line back to the anchor when it had to move away.

The placement works in display coordinates on the figure as laid out when it is
called: every label's text box is measured with the renderer, candidate places
are tried on rings of growing radius around the anchor, and a place is taken
only if the box stays inside the axes and overlaps no label placed before it.
Among those, boxes that cover drawn marks (objects, robots, markers, passed in
as obstacles) cost more, so labels go to empty space first. This is the greedy
scheme of cartographic label placement (e.g. Christensen, Marks and Shieber,
ACM TOG 1995, as the baseline they improve on); it is enough for the few dozen
labels of a plan figure, and it needs no extra dependency.

Offsets are stored in points relative to the anchor, so a label keeps its
place when the figure is written at another dpi. Laying the figure out again
at another size (for instance a caller resizing their own figure afterwards)
moves anchors but not offsets; call again, or fix the layout first.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.text import Annotation, Text

_LOGGER = logging.getLogger(__name__)

# Behind small labels, so lines crossing them do not hide the digits.
LABEL_BOX = {"boxstyle": "round,pad=0.12", "facecolor": "white", "alpha": 0.75, "edgecolor": "none"}

# Twelve directions, counter-clockwise from "right"; the caller's preferred ones are tried first.
_DIRECTIONS = [(math.cos(angle), math.sin(angle)) for angle in np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)]


@dataclass
class LabelRequest:
    """One label to place.

    Attributes
    ----------
    anchor : (float, float)
        The point labelled, in data coordinates.
    text : str
        The label.
    colour : str
        Text (and leader line) colour.
    fontsize : float
        In points.
    fontweight : str
        matplotlib font weight.
    fontstyle : str
        ``"normal"`` or ``"italic"``.
    clearance : float
        Distance in points from the anchor to the nearest edge of the box on the
        first ring (for instance a robot's radius on screen).
    prefer : list of (float, float)
        Unit directions (display axes: x right, y up) to try first, in order.
    only_preferred : bool
        Try no other direction than ``prefer`` (e.g. a drop's label below it).
    gid : str or None
        matplotlib gid of the annotation, so tests and callers can find it.
    """

    anchor: tuple[float, float]
    text: str
    colour: str = "black"
    fontsize: float = 7.0
    fontweight: str = "normal"
    fontstyle: str = "normal"
    clearance: float = 2.0
    prefer: list[tuple[float, float]] = field(default_factory=list)
    only_preferred: bool = False
    gid: str | None = None


def _overlap_area(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Overlap areas (px^2) of ``box`` (x0, y0, x1, y1) with each row of ``boxes``."""
    if boxes.size == 0:
        return np.zeros(0)
    width = np.minimum(box[2], boxes[:, 2]) - np.maximum(box[0], boxes[:, 0])
    height = np.minimum(box[3], boxes[:, 3]) - np.maximum(box[1], boxes[:, 1])
    return np.clip(width, 0.0, None) * np.clip(height, 0.0, None)


def display_box(artist: Any) -> np.ndarray:
    """An artist's extent on the current layout, as (x0, y0, x1, y1) in pixels."""
    extent = artist.get_window_extent()
    return np.array([extent.x0, extent.y0, extent.x1, extent.y1])


def freeze_layout(fig: Figure) -> None:
    """Lay ``fig`` out with its layout engine until it settles, then switch the
    engine off, so that labels placed next keep their places when it is written.
    (Constrained layout moves the axes a little on each of its first passes.)"""
    for _ in range(3):
        fig.draw_without_rendering()
    fig.set_layout_engine("none")


def wall_boxes(ax: Axes, gid: str = "walls", thickness: float = 4.0) -> list[np.ndarray]:
    """Display boxes (pixels) along each segment of the line with ``gid`` (the
    walls), ``thickness`` pixels across, as obstacles for labels."""
    boxes = []
    for line in ax.lines:
        if line.get_gid() != gid:
            continue
        points = ax.transData.transform(np.column_stack(line.get_data()))
        for first, second in zip(points[:-1], points[1:]):
            low, high = np.minimum(first, second) - thickness, np.maximum(first, second) + thickness
            boxes.append(np.concatenate([low, high]))
    return boxes


def text_box(text: Text) -> np.ndarray:
    """The drawn extent of a text's characters (not of an annotation's leader line),
    as (x0, y0, x1, y1) in pixels."""
    if isinstance(text, Annotation):
        text.get_window_extent()  # places the text at its offset from the anchor
    extent = Text.get_window_extent(text)
    return np.array([extent.x0, extent.y0, extent.x1, extent.y1])


def place_labels(ax: Axes, requests: Sequence[LabelRequest], *, obstacles: Sequence[np.ndarray] = (),
                 avoid: Sequence[np.ndarray] = (), rings: int = 14, zorder: float = 7.0) -> list[Annotation]:
    """Add ``requests`` to ``ax`` as annotations whose text boxes do not overlap.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw; its figure is laid out first (``draw_without_rendering``).
    requests : sequence of LabelRequest
        The labels, placed in this order (put the most important first).
    obstacles : sequence of numpy.ndarray
        Display boxes (x0, y0, x1, y1, in pixels) of marks that labels should
        rather not cover; covering them is allowed when nothing else is free.
    avoid : sequence of numpy.ndarray
        Display boxes that no label may overlap (other text, e.g. placed before).
    rings : int
        How many rings of candidate places to try, each one box size further out.
    zorder : float
        Of the annotations.

    Returns
    -------
    list of matplotlib.text.Annotation
        One per request, in order.
    """
    fig = ax.get_figure(root=True)
    assert fig is not None  # an Axes always belongs to a figure
    fig.draw_without_rendering()
    frame = display_box(ax.patch)
    points_per_pixel = 72.0 / fig.dpi
    pixels_per_point = 1.0 / points_per_pixel
    taken: list[np.ndarray] = [np.asarray(box, dtype=float) for box in avoid]
    obstacle_boxes = np.array([np.asarray(box, dtype=float) for box in obstacles]).reshape(-1, 4)
    annotations = []
    for request in requests:
        anchor = ax.transData.transform(request.anchor)
        font: dict[str, Any] = {"fontsize": request.fontsize, "fontweight": request.fontweight,
                                "fontstyle": request.fontstyle}
        # Measure the text centred on the anchor, plus its rounded background's padding.
        probe = ax.text(*request.anchor, request.text, ha="center", va="center", **font)
        box = display_box(probe)
        probe.remove()
        pad = 0.12 * request.fontsize * pixels_per_point + 1.0
        centre_offset = np.array([(box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0]) - anchor
        half = np.array([(box[2] - box[0]) / 2.0, (box[3] - box[1]) / 2.0]) + pad
        directions = list(request.prefer) + ([] if request.only_preferred else _DIRECTIONS)
        clearance = request.clearance * pixels_per_point
        step = max(2.0 * float(half[1]), 4.0)
        best: tuple[float, np.ndarray] | None = None
        fallback: tuple[float, np.ndarray] | None = None
        taken_boxes = np.array(taken).reshape(-1, 4)
        for ring in range(rings):
            radius = clearance + ring * step
            for order, (dx, dy) in enumerate(directions):
                # The box's near side is ``radius`` from the anchor along (dx, dy).
                longest = max(abs(dx), abs(dy), 1e-9)
                centre = anchor + np.array([dx * radius + half[0] * dx / longest,
                                            dy * radius + half[1] * dy / longest])
                candidate = np.concatenate([centre - half, centre + half])
                inside = (candidate[0] >= frame[0] and candidate[1] >= frame[1] and candidate[2] <= frame[2]
                          and candidate[3] <= frame[3])
                collision = float(_overlap_area(candidate, taken_boxes).sum())
                covered = float(_overlap_area(candidate, obstacle_boxes).sum()) / float(4.0 * half[0] * half[1])
                cost = ring + 0.05 * order + 6.0 * covered
                if inside and collision == 0.0:
                    if best is None or cost < best[0]:
                        best = (cost, centre)
                elif inside and (fallback is None or collision < fallback[0]):
                    fallback = (collision, centre)
            if best is not None and best[0] <= ring + 1:
                break  # nothing further out can be cheaper than this
        if best is None:
            _LOGGER.debug("label %r: no free place within %d rings; least overlap taken", request.text, rings)
        chosen = best[1] if best is not None else (fallback[1] if fallback is not None else anchor)
        offset = (chosen - centre_offset - anchor) * points_per_pixel
        leader = None
        if math.hypot(*offset) > request.clearance + 0.8 * request.fontsize:
            leader = {"arrowstyle": "-", "color": request.colour, "linewidth": 0.5, "shrinkA": 0.0,
                      "shrinkB": 0.0, "alpha": 0.8}
        annotation = ax.annotate(request.text, request.anchor, xytext=(float(offset[0]), float(offset[1])),
                                 textcoords="offset points", ha="center", va="center", color=request.colour,
                                 bbox=LABEL_BOX, zorder=zorder, annotation_clip=False, gid=request.gid,
                                 arrowprops=leader, **font)
        taken.append(np.concatenate([chosen - half, chosen + half]))
        annotations.append(annotation)
    return annotations


def overlapping_text(ax: Axes) -> list[tuple[str, str]]:
    """Pairs of visible texts in ``ax`` whose drawn boxes overlap, on the current
    layout: what a reader would see as text over text. Empty when none does."""
    fig = ax.get_figure(root=True)
    assert fig is not None
    fig.draw_without_rendering()
    texts = [text for text in ax.texts if text.get_visible() and text.get_text().strip()]
    # The text itself: an annotation's own extent would include its leader line.
    boxes = [text_box(text) for text in texts]
    clashes = []
    for first in range(len(texts)):
        for second in range(first + 1, len(texts)):
            if float(_overlap_area(boxes[first], boxes[second][None, :])[0]) > 0.5:
                clashes.append((texts[first].get_text(), texts[second].get_text()))
    return clashes
