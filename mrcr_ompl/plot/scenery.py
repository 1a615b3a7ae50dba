"""The scene in a figure: walls with the exit gap, depot, objects shaded by height,
robots as discs; :func:`draw_scene` into any Axes and :func:`plot_scene` to a file.
Lengths are in metres."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Colormap, ListedColormap, Normalize, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle
from matplotlib.text import Text

from mrcr_ompl.plot.labels import (
    LABEL_BOX,
    LabelRequest,
    display_box,
    freeze_layout,
    place_labels,
    text_box,
    wall_boxes,
)
from mrcr_ompl.plot.output import check_dpi, figure_format, save_figure
from mrcr_ompl.plot.plan_data import robot_colour
from mrcr_ompl.plot.style import Column, FigureStyle, check_column, drawing_style, get_style
from mrcr_ompl.scene import Scene

WALL_COLOUR = "#303030"
_WALL_WIDTH_POINTS = 3.5
DEPOT_FACE = "#e3edf7"
DEPOT_EDGE = "#5f7d9b"
ABSENT_EDGE = "#a0a0a0"

# Z-order, bottom to top.
Z_DEPOT, Z_TRAJECTORY, Z_OBJECT, Z_WALL, Z_ROBOT, Z_MARKER, Z_TEXT = 1, 2, 3, 4, 5, 6, 7


# -- object heights ---------------------------------------------------------------

def height_colormap() -> Colormap:
    """Greys from light to dark for low to high objects. Grey keeps the robots'
    qualitative colours (tab10) the only saturated hues in the figure."""
    return ListedColormap(mpl.colormaps["Greys"](np.linspace(0.25, 0.8, 256)), name="mrcr_heights")


def check_heights(heights: Sequence[float] | None) -> tuple[float, float] | None:
    """A fixed height scale (low, high) in metres, checked; None keeps the scene's own."""
    if heights is None:
        return None
    values = [float(value) for value in heights]
    if len(values) != 2 or not all(math.isfinite(value) and value >= 0.0 for value in values) \
            or values[1] <= values[0]:
        raise ValueError(f"heights: {heights} is not a height scale LOW,HIGH in metres with 0 <= LOW < HIGH")
    return values[0], values[1]


def height_norm(scene: Scene, heights: tuple[float, float] | None = None) -> Normalize:
    """Colour scale over object heights (metres): ``heights`` if given (fixed
    across figures), else the scene's own range; never degenerate."""
    if heights is not None:
        return Normalize(vmin=heights[0], vmax=heights[1], clip=True)
    values = [scene_object.height for scene_object in scene.objects] or [0.1]
    low, high = min(values), max(values)
    if high - low < 1e-9:
        # All objects equally high: put them mid-scale instead of at one end.
        pad = 0.1 * max(abs(low), 0.01)
        low, high = low - pad, high + pad
    return Normalize(vmin=low, vmax=high)


def add_height_colorbar(fig: Figure, ax: Axes, scene: Scene, style: FigureStyle,
                        heights: tuple[float, float] | None = None, location: str = "right") -> None:
    """The key to the object shading, if there are objects; arrows show objects
    outside a fixed scale."""
    if not scene.objects:
        return
    norm = height_norm(scene, heights)
    values = [scene_object.height for scene_object in scene.objects]
    low, high = float(norm.vmin or 0.0), float(norm.vmax or 0.0)  # both set just above
    below, above = min(values) < low - 1e-12, max(values) > high + 1e-12
    extend = {(False, False): "neither", (True, False): "min", (False, True): "max", (True, True): "both"}
    mappable = ScalarMappable(norm=norm, cmap=height_colormap())
    colorbar = fig.colorbar(mappable, ax=ax, shrink=0.45 if location == "right" else 0.7,
                            aspect=15 if location == "right" else 25, pad=0.02,
                            extend=extend[(below, above)], location=location)
    colorbar.set_label("object height [m]", fontsize=style.label_size)
    colorbar.ax.tick_params(labelsize=style.tick_size)


# -- drawing primitives ---------------------------------------------------------------

def _wall_polyline(scene: Scene) -> np.ndarray:
    """The room's walls as one open polyline (m) that leaves out the exit gap.

    It runs counter-clockwise from the end of the gap around the room back to the
    gap's start, so the wall corners are mitred and the gap ends are square.
    """
    width, height = scene.workspace.width, scene.workspace.height
    corners = [(0.0, 0.0), (width, 0.0), (width, height), (0.0, height)]
    # The exit wall runs from corners[i] to corners[i + 1] counter-clockwise.
    wall_index = {"south": 0, "east": 1, "north": 2, "west": 3}[scene.exit.side]
    first_end, second_end = scene.exit_segment()
    wall_start = np.array(corners[wall_index])
    # Of the two gap ends, the one nearer the wall's counter-clockwise start is
    # where the polyline finishes; the other is where it begins.
    if np.hypot(*(np.array(first_end) - wall_start)) <= np.hypot(*(np.array(second_end) - wall_start)):
        near_start, near_end = first_end, second_end
    else:
        near_start, near_end = second_end, first_end
    points = [near_end] + [corners[(wall_index + step) % 4] for step in (1, 2, 3, 4)] + [near_start]
    return np.asarray(points, dtype=float)


def draw_room(ax: Axes, scene: Scene, wall_width: float = _WALL_WIDTH_POINTS) -> None:
    """The depot rectangle (shaded) and the walls with the exit gap open; the
    depot's label is :func:`label_depot`'s job, once everything else is drawn."""
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, facecolor=DEPOT_FACE, edgecolor=DEPOT_EDGE,
                           linewidth=1.0, linestyle="--", zorder=Z_DEPOT, gid="depot"))
    walls = _wall_polyline(scene)
    ax.add_line(Line2D(walls[:, 0], walls[:, 1], color=WALL_COLOUR, linewidth=wall_width,
                       solid_joinstyle="miter", solid_capstyle="butt", zorder=Z_WALL, gid="walls"))


Horizontal = Literal["left", "center", "right"]
Vertical = Literal["bottom", "center", "top"]


def label_depot(ax: Axes, scene: Scene, fontsize: float, *, obstacles: Sequence[np.ndarray] = (),
                points: np.ndarray | None = None) -> Text:
    """Write "depot" inside the depot where it covers the least: of its four
    corners and the middles of its sides, the place whose text box overlaps no
    obstacle box (pixels) and the fewest ``points`` (pixels, e.g. path samples),
    preferring corners away from the exit."""
    fig = ax.get_figure(root=True)
    assert fig is not None
    fig.draw_without_rendering()
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    text = ax.text(xmin, ymin, "depot", fontsize=fontsize, fontstyle="italic", color=DEPOT_EDGE, zorder=Z_TEXT,
                   bbox=LABEL_BOX, gid="depot-label")
    pad = 4.0 * 72.0 / fig.dpi  # points from the depot's edge
    boxes = np.array([np.asarray(box, dtype=float) for box in obstacles]).reshape(-1, 4)
    cloud = np.empty((0, 2)) if points is None else np.asarray(points, dtype=float).reshape(-1, 2)
    exit_centre = np.mean(np.asarray(scene.exit_segment(), dtype=float), axis=0)
    best: tuple[float, tuple[float, float], tuple[Horizontal, Vertical], tuple[float, float]] | None = None
    horizontals: tuple[tuple[float, Horizontal], ...] = ((0.0, "left"), (0.5, "center"), (1.0, "right"))
    verticals: tuple[tuple[float, Vertical], ...] = ((0.0, "bottom"), (0.5, "center"), (1.0, "top"))
    for u, horizontal in horizontals:
        for v, vertical in verticals:
            if u == 0.5 and v == 0.5:
                continue
            anchor = (xmin + u * (xmax - xmin), ymin + v * (ymax - ymin))
            nudge = ({"left": pad, "center": 0.0, "right": -pad}[horizontal],
                     {"bottom": pad, "center": 0.0, "top": -pad}[vertical])
            text.set_position(anchor)
            text.set_horizontalalignment(horizontal)
            text.set_verticalalignment(vertical)
            text.set_transform(ax.transData + mpl.transforms.ScaledTranslation(nudge[0] / 72.0, nudge[1] / 72.0,
                                                                                 fig.dpi_scale_trans))
            box = display_box(text)
            width = np.clip(np.minimum(box[2], boxes[:, 2]) - np.maximum(box[0], boxes[:, 0]), 0.0, None)
            height = np.clip(np.minimum(box[3], boxes[:, 3]) - np.maximum(box[1], boxes[:, 1]), 0.0, None)
            covered = float((width * height).sum())
            inside = int(np.count_nonzero((cloud[:, 0] >= box[0]) & (cloud[:, 0] <= box[2])
                                          & (cloud[:, 1] >= box[1]) & (cloud[:, 1] <= box[3])))
            distance = math.hypot(anchor[0] - exit_centre[0], anchor[1] - exit_centre[1])
            cost = 1e3 * covered + inside - 0.01 * distance
            if best is None or cost < best[0]:
                best = (cost, anchor, (horizontal, vertical), nudge)
    assert best is not None
    _, anchor, (horizontal, vertical), nudge = best
    text.set_position(anchor)
    text.set_horizontalalignment(horizontal)
    text.set_verticalalignment(vertical)
    text.set_transform(ax.transData + mpl.transforms.ScaledTranslation(nudge[0] / 72.0, nudge[1] / 72.0,
                                                                         fig.dpi_scale_trans))
    return text


def draw_objects(ax: Axes, scene: Scene, present: set[str] | None,
                 heights: tuple[float, float] | None = None) -> dict[str, Polygon]:
    """Objects as filled rotated rectangles coloured by height; absent ones as
    dotted outlines so a figure still shows where they were. Returns the patches
    by object name."""
    colormap, norm = height_colormap(), height_norm(scene, heights)
    patches = {}
    for scene_object in scene.objects:
        corners = scene_object.corners()
        if present is None or scene_object.name in present:
            patch = Polygon(corners, closed=True, facecolor=colormap(norm(scene_object.height)), edgecolor="black",
                            linewidth=0.6, zorder=Z_OBJECT, gid=f"object:{scene_object.name}")
        else:
            patch = Polygon(corners, closed=True, fill=False, edgecolor=ABSENT_EDGE, linewidth=0.6,
                            linestyle=":", zorder=Z_OBJECT, gid=f"object:{scene_object.name}")
        ax.add_patch(patch)
        patches[scene_object.name] = patch
    return patches


def object_label_requests(scene: Scene, texts: dict[str, str], colours: dict[str, str],
                          fontsize: float) -> list[LabelRequest]:
    """A label request per object in ``texts`` (name to label), anchored at the
    object's centre, in the scene's object order."""
    return [LabelRequest((scene_object.x, scene_object.y), texts[scene_object.name],
                         colour=colours.get(scene_object.name, "black"), fontsize=fontsize, clearance=4.0,
                         prefer=[(0.0, 1.0), (0.0, -1.0)], gid=f"label:{scene_object.name}")
            for scene_object in scene.objects if scene_object.name in texts]


def draw_robot(ax: Axes, x: float, y: float, yaw: float, radius: float, colour: str, *,
               alpha: float = 0.45, name: str | None = None,
               fontsize: float = 7.0) -> tuple[Circle, Line2D, Text | None]:
    """A disc robot at (x, y) (m) with a tick from its centre to the rim along ``yaw``.
    Returns the disc, the tick and the name's label (None without a name)."""
    disc = Circle((x, y), radius, facecolor=to_rgba(colour, alpha), edgecolor=colour, linewidth=1.2,
                  zorder=Z_ROBOT)
    ax.add_patch(disc)
    tick = Line2D([x, x + radius * math.cos(yaw)], [y, y + radius * math.sin(yaw)], color=colour,
                  linewidth=1.6, solid_capstyle="round", zorder=Z_ROBOT)
    ax.add_line(tick)
    label = None
    if name is not None:
        # Behind the heading tick, so the two do not overlap.
        label = ax.text(x - 0.45 * radius * math.cos(yaw), y - 0.45 * radius * math.sin(yaw), name, ha="center",
                        va="center", fontsize=fontsize, fontweight="bold", color="black", zorder=Z_TEXT)
    return disc, tick, label


def scene_bounds(scene: Scene) -> tuple[float, float, float, float]:
    """Room and depot together as (xmin, ymin, xmax, ymax), in metres."""
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    return min(0.0, xmin), min(0.0, ymin), max(scene.workspace.width, xmax), max(scene.workspace.height, ymax)


def set_view(ax: Axes, bounds: tuple[float, float, float, float], style: FigureStyle | None = None) -> None:
    """Equal aspect, metre labels and limits covering ``bounds`` plus a 4 % margin."""
    xmin, ymin, xmax, ymax = bounds
    margin = 0.04 * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - margin, xmax + margin)
    ax.set_ylim(ymin - margin, ymax + margin)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if style is not None:
        ax.tick_params(labelsize=style.tick_size)


def new_map_figure(bounds: tuple[float, float, float, float], style: FigureStyle, column: Column | None,
                   extra_width: float, extra_height: float = 0.0, side_width: float = 0.0) -> tuple[Figure, Axes]:
    """A figure for a map of the scene: on screen 5 in high and as wide as the
    scene's aspect asks, plus ``extra_width`` inches for keys; in print the
    column's width (one column by default) less ``side_width`` inches for a key
    beside the map, and the height the aspect asks, plus ``extra_height`` inches
    for keys set below."""
    xmin, ymin, xmax, ymax = bounds
    aspect = (xmax - xmin) / max(ymax - ymin, 1e-9)
    width = style.width(column, "single")
    if width is None:
        height = 5.0
        width = min(max(height * aspect, 3.0), 10.0) + extra_width
    else:
        height = min((width - 0.45 - side_width) / aspect + 0.4 + extra_height, 9.0)
    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.add_subplot()


def draw_scene(ax: Axes, scene: Scene, *, present: set[str] | None = None, label_objects: bool = True,
               heights: Sequence[float] | None = None, style: str | FigureStyle = "screen") -> None:
    """Draw a scene into ``ax``: walls, exit gap, depot, objects and robots.

    The walls are thick lines with the exit gap left open, the depot a shaded
    rectangle, the objects filled rotated rectangles shaded by height (darker is
    higher) and the robots discs at their start poses with a heading tick and
    their names. Object names are placed beside the objects without overlapping
    (see :mod:`mrcr_ompl.plot.labels`). The axes get an equal aspect, labels in
    metres and limits that cover room and depot with a small margin.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    scene : Scene
        The scene.
    present : set of str, optional
        Names of the objects still in the world. Objects not in it are drawn as
        dotted outlines without names. ``None`` (the default) means all objects
        are present.
    label_objects : bool, optional
        Write each present object's name beside it (default True).
    heights : (float, float), optional
        A fixed height scale (low, high) in metres for the shading, so that
        figures of several scenes compare; by default the scene's own range.
    style : str or FigureStyle, optional
        ``"screen"`` (default) or ``"paper"``: text sizes and fonts.
    """
    figure_style = get_style(style)
    scale = check_heights(heights)
    with drawing_style(figure_style):
        obstacles = _draw_scene_marks(ax, scene, present, scale, figure_style)
        _label_scene(ax, scene, present, label_objects, obstacles, figure_style)


def _draw_scene_marks(ax: Axes, scene: Scene, present: set[str] | None, scale: tuple[float, float] | None,
                      style: FigureStyle) -> list[Polygon | Circle]:
    """Everything of :func:`draw_scene` but the labels; returns the objects and
    robots drawn, which labels should not cover."""
    draw_room(ax, scene, wall_width=_WALL_WIDTH_POINTS * (0.6 if style.name == "paper" else 1.0))
    patches = draw_objects(ax, scene, present, scale)
    discs = []
    for index, robot in enumerate(scene.robots):
        x, y, yaw = robot.start
        disc, _, _ = draw_robot(ax, x, y, yaw, robot.radius, robot_colour(index), name=robot.name,
                                fontsize=style.annotation_size)
        discs.append(disc)
    set_view(ax, scene_bounds(scene), style)
    return [*patches.values(), *discs]


def _label_scene(ax: Axes, scene: Scene, present: set[str] | None, label_objects: bool,
                 marks: list[Polygon | Circle], style: FigureStyle) -> None:
    """The depot's label and, if asked, the names of the objects present."""
    fig = ax.get_figure(root=True)
    assert fig is not None
    fig.draw_without_rendering()
    obstacles = [display_box(artist) for artist in marks] + wall_boxes(ax)
    depot = label_depot(ax, scene, style.annotation_size, obstacles=obstacles)
    if label_objects:
        shown = {scene_object.name: scene_object.name for scene_object in scene.objects
                 if present is None or scene_object.name in present}
        place_labels(ax, object_label_requests(scene, shown, {}, style.annotation_size), obstacles=obstacles,
                     avoid=[text_box(depot)])


def plot_scene(scene: Scene, output: str | Path | None = None, *, ax: Axes | None = None,
               style: str | FigureStyle = "screen", column: Column | None = None,
               heights: Sequence[float] | None = None, dpi: float | None = None,
               colorbar: bool | None = None) -> Figure:
    """Draw ``scene`` (see :func:`draw_scene`) with a key to the object heights,
    into ``ax`` or a new figure, and write it to ``output`` if given.

    Parameters
    ----------
    scene : Scene
        The scene to draw.
    output : str or Path, optional
        The file to write; its suffix picks the format: ``.png``, ``.pdf``
        (TrueType fonts embedded) or ``.svg``. None writes nothing.
    ax : matplotlib.axes.Axes, optional
        Draw into the caller's Axes; no other Axes is added unless
        ``colorbar`` asks for the height key.
    style : str or FigureStyle, optional
        ``"screen"`` (default) or ``"paper"`` (serif, print sizes, column widths).
    column : {"single", "double"}, optional
        Figure width in the paper style (default single, 3.5 in).
    heights : (float, float), optional
        A fixed height scale (low, high) in metres.
    dpi : float, optional
        PNG resolution in dots per inch (default by style: 170 screen, 300 paper).
    colorbar : bool, optional
        Add the object-height key (a colour bar, taking room from ``ax``); by
        default only in a figure of its own.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn into.

    Raises
    ------
    ValueError
        If the suffix of ``output``, the style, column, heights or dpi are not
        valid (checked before drawing).
    """
    figure_style, column, scale, dpi = get_style(style), check_column(column), check_heights(heights), check_dpi(dpi)
    path = Path(output) if output is not None else None
    format_name = figure_format(path) if path is not None else None
    with drawing_style(figure_style):
        own_figure = ax is None
        if ax is None:
            fig, ax = new_map_figure(scene_bounds(scene), figure_style, column, extra_width=1.0,
                                     side_width=0.75 if scene.objects else 0.0)
        else:
            fig = ax.get_figure(root=True)  # type: ignore[assignment]  # an Axes in a figure
        marks = _draw_scene_marks(ax, scene, None, scale, figure_style)
        if own_figure if colorbar is None else colorbar:
            add_height_colorbar(fig, ax, scene, figure_style, scale)
        if figure_style.titles:
            ax.set_title(f"{scene.name}: {len(scene.robots)} robot{'s' * (len(scene.robots) != 1)}, "
                         f"{len(scene.objects)} object{'s' * (len(scene.objects) != 1)}")
        if own_figure:
            freeze_layout(fig)
        _label_scene(ax, scene, None, True, marks, figure_style)
        if path is not None and format_name is not None:
            save_figure(fig, path, format_name, dpi or figure_style.raster_dpi)
    return fig
