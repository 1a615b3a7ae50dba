"""The space-time figure of a plan: each robot's distance from the exit against
time, and when robots share the exit."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from mrcr_ompl.plot.labels import LabelRequest, display_box, freeze_layout, place_labels
from mrcr_ompl.plot.output import check_dpi, figure_format, save_figure
from mrcr_ompl.plot.plan_data import (
    PlanLike,
    plan_document,
    plan_events,
    plan_makespan,
    plan_title,
    plan_trajectories,
    robot_colours,
    sample_runs,
    time_window,
)
from mrcr_ompl.plot.scenery import DEPOT_EDGE, WALL_COLOUR, Z_MARKER, Z_TEXT, Z_TRAJECTORY
from mrcr_ompl.plot.style import Column, FigureStyle, check_column, drawing_style, get_style
from mrcr_ompl.scene import Scene

# The exit band and shared-exit spans are drawn in neutral greys, never in a
# robot's colour: they belong to no robot.
_BAND_FACE = "#e4e4e4"
_SHARED_EDGE = "#a3a3a3"


def exit_frame(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exit gap's frame: its centre, the unit vector along the wall, and the
    wall's inward unit normal (pointing into the room).

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    centre, along, inward : numpy.ndarray
        Each of shape (2,); the centre in metres, the other two unit vectors.
    """
    centre = np.mean(np.asarray(scene.exit_segment(), dtype=float), axis=0)
    along = {"south": (1.0, 0.0), "north": (1.0, 0.0), "west": (0.0, 1.0), "east": (0.0, 1.0)}[scene.exit.side]
    inward = {"south": (0.0, 1.0), "north": (0.0, -1.0), "west": (1.0, 0.0), "east": (-1.0, 0.0)}[scene.exit.side]
    return centre, np.array(along), np.array(inward)


@dataclass(frozen=True)
class ExitOccupancy:
    """When robots are in the exit band (see :func:`plot_spacetime`).

    Attributes
    ----------
    intervals : dict of str to list of (float, float)
        Per robot, the time intervals (start, end) in seconds during which its
        centre is inside the exit band, in time order.
    shared : list of (float, float)
        The time intervals (s) during which two or more robots are inside it.
    figure : matplotlib.figure.Figure or None
        The figure drawn into (not part of comparisons).
    """

    intervals: dict[str, list[tuple[float, float]]]
    shared: list[tuple[float, float]]
    figure: Figure | None = field(default=None, compare=False, repr=False)

    @property
    def shared_time(self) -> float:
        """Total time (s) with two or more robots in the exit band."""
        return sum(end - start for start, end in self.shared)


def _exit_band_intervals(t: np.ndarray, distance: np.ndarray, lateral: np.ndarray,
                         half_width: float) -> list[tuple[float, float]]:
    """Time intervals (s) with the sample inside the square |distance|, |lateral|
    <= half_width (m). A run of inside samples covers from its first to its last
    sample time; a lone sample gets the half intervals to its neighbours."""
    inside = (np.abs(distance) <= half_width) & (np.abs(lateral) <= half_width)
    intervals = []
    for first, last in sample_runs(inside):
        start = 0.5 * (t[first - 1] + t[first]) if first > 0 and first == last else float(t[first])
        end = 0.5 * (t[last] + t[last + 1]) if last + 1 < len(t) and first == last else float(t[last])
        intervals.append((float(start), float(end)))
    return intervals


def _shared_intervals(intervals: Iterable[list[tuple[float, float]]]) -> list[tuple[float, float]]:
    """Where at least two of the interval lists overlap: a sweep over the interval
    ends, counting how many robots are inside between consecutive ends."""
    intervals = list(intervals)
    changes = sorted([(start, 1) for robot in intervals for start, _ in robot] +
                     [(end, -1) for robot in intervals for _, end in robot], key=lambda change: (change[0], -change[1]))
    shared, inside, began = [], 0, 0.0
    for time, step in changes:
        if inside < 2 <= inside + step:
            began = time
        elif inside >= 2 > inside + step and time > began:
            shared.append((began, time))
        inside += step
    return shared


def plot_spacetime(scene: Scene, plan: PlanLike, output: str | Path | None = None, *,
                   ax: Axes | Sequence[Axes] | None = None, start: float | None = None, end: float | None = None,
                   style: str | FigureStyle = "screen", column: Column | None = None,
                   dpi: float | None = None) -> ExitOccupancy:
    """Draw a space-time figure of a plan, who uses the exit when, into ``ax`` or
    a new figure, and write it to ``output`` if given.

    The upper panel plots, against time in seconds, each robot's signed distance
    in metres from the exit gap's centre along the exit wall's inward normal:
    positive inside the room, negative in the depot, so every pass through the
    exit is a crossing of the zero line (the wall). The band of half the gap
    width either side of the wall is shaded grey. Pick events are filled markers
    and drop events open markers, each at the middle of the event and labelled
    with the object's name (picks above, drops below, never overlapping). The
    lower panel is a timeline of when each robot is inside the *exit band*, the
    square of side ``exit.width`` centred on the gap (within half the gap width
    of its centre both along the wall and across it); a last row and hatched
    spans mark the times two or more robots are inside it at once.

    Parameters
    ----------
    scene : Scene
        The scene the plan solves.
    plan : Plan or dict
        The plan, in memory or as parsed ``mrcr-plan/1`` JSON; drawn, not
        checked. Broken trajectories and events are left out.
    output : str or Path, optional
        The file to write; its suffix picks the format (``.png``, ``.pdf``,
        ``.svg``). None writes nothing.
    ax : Axes or (Axes, Axes), optional
        Draw into the caller's Axes: one Axes gets the upper panel only, a pair
        gets both panels.
    start, end : float, optional
        The time window shown, in seconds (default the whole plan).
    style : str or FigureStyle, optional
        ``"screen"`` (default) or ``"paper"`` (serif, print sizes, column widths).
    column : {"single", "double"}, optional
        Figure width in the paper style (default double, 7.16 in).
    dpi : float, optional
        PNG resolution in dots per inch (default by style).

    Returns
    -------
    ExitOccupancy
        The exit band intervals over the whole plan, and the figure.

    Raises
    ------
    ValueError
        If the suffix of ``output`` is not supported or an option is not valid
        (checked before drawing).
    """
    figure_style, column, dpi = get_style(style), check_column(column), check_dpi(dpi)
    path = Path(output) if output is not None else None
    format_name = figure_format(path) if path is not None else None
    document = plan_document(plan)
    trajectories = plan_trajectories(document)
    makespan = plan_makespan(document, trajectories)
    low_time, high_time = time_window(start, end, makespan)
    colours = robot_colours(scene, trajectories)
    events = [event for event in plan_events(document) if low_time <= event.middle <= high_time]
    centre, along, inward = exit_frame(scene)
    half_width = 0.5 * scene.exit.width

    distances: dict[str, np.ndarray] = {}
    intervals: dict[str, list[tuple[float, float]]] = {}
    for name, (t, x, y, _) in trajectories.items():
        offset = np.column_stack([x, y]) - centre
        distances[name] = offset @ inward
        intervals[name] = _exit_band_intervals(t, distances[name], offset @ along, half_width)
    shared = _shared_intervals(intervals.values())
    names = list(trajectories)

    with drawing_style(figure_style), mpl.rc_context({"hatch.linewidth": 0.6}):
        own_figure = ax is None
        band_ax: Axes | None
        if ax is None:
            width = figure_style.width(column, "double") or 10.0
            height = 5.8 if figure_style.name == "screen" else 2.3 + 0.12 * len(names)
            fig = Figure(figsize=(width, height), layout="constrained")
            path_ax, band_ax = fig.subplots(2, 1, sharex=True, gridspec_kw={
                "height_ratios": [4.0, max(1.0, 0.3 * (len(names) + 1))]})
        elif isinstance(ax, Axes):
            path_ax, band_ax = ax, None
            fig = ax.get_figure(root=True)  # type: ignore[assignment]  # an Axes in a figure
        else:
            if len(ax) != 2:
                raise ValueError(f"ax: {len(ax)} Axes given; give one (distance panel) or two (and the timeline)")
            path_ax, band_ax = ax[0], ax[1]
            fig = path_ax.get_figure(root=True)  # type: ignore[assignment]  # an Axes in a figure
        panels = [path_ax] + ([band_ax] if band_ax is not None else [])

        # Room above the wall, depot below it, as in the scene figure.
        path_ax.axhspan(-half_width, half_width, facecolor=_BAND_FACE, edgecolor="none", zorder=0)
        path_ax.axhline(0.0, color=WALL_COLOUR, linewidth=1.2 * figure_style.line_width + 0.3, zorder=1)
        for span_start, span_end in shared:
            for panel in panels:
                panel.axvspan(span_start, span_end, facecolor="none", edgecolor=_SHARED_EDGE, hatch="////",
                              linewidth=0.0, zorder=0.5)
        for name, (t, *_rest) in trajectories.items():
            path_ax.plot(t, distances[name], color=colours[name], linewidth=figure_style.line_width + 0.2,
                         zorder=Z_TRAJECTORY)
        markers = []
        for event in events:
            arrays = trajectories.get(event.robot)
            if arrays is None:
                continue
            distance = float(np.interp(event.middle, arrays[0], distances[event.robot]))
            colour = colours.get(event.robot, "black")
            (marker,) = path_ax.plot([event.middle], [distance], linestyle="none", marker="o",
                                     markersize=5.0 if figure_style.name == "screen" else 3.5,
                                     markerfacecolor=colour if event.kind == "pick" else "white",
                                     markeredgecolor=colour, markeredgewidth=1.1, zorder=Z_MARKER)
            markers.append((marker, event, distance, colour))

        all_distances = np.concatenate([*distances.values(), [-half_width, half_width]])
        low, high = float(all_distances.min()), float(all_distances.max())
        span = max(high - low, 1e-6)
        # Room for the labels: picks above the highest marker, drops below the lowest.
        path_ax.set_ylim(low - 0.16 * span, high + 0.16 * span)
        path_ax.set_xlim(low_time, high_time)
        path_ax.set_ylabel("distance from exit,\ninto room [m]" if figure_style.name == "paper"
                           else "distance from exit, into room [m]")
        if figure_style.titles:
            path_ax.set_title(plan_title(scene, document, makespan))
        for text, y_fraction, vertical in (("room", 1.0, "top"), ("depot", 0.0, "bottom")):
            path_ax.text(0.005, y_fraction, text, transform=path_ax.transAxes, ha="left", va=vertical,
                         fontsize=figure_style.annotation_size, fontstyle="italic", color=DEPOT_EDGE,
                         zorder=Z_TEXT, gid=f"side:{text}")

        if band_ax is not None:
            rows = [*names, "2+ robots"]
            for row, name in enumerate(rows):
                spans = shared if row == len(names) else intervals[name]
                colour = WALL_COLOUR if row == len(names) else colours[name]
                band_ax.broken_barh([(span_start, max(span_end - span_start, 1e-9)) for span_start, span_end in spans],
                                    (row - 0.35, 0.7), facecolors=colour, edgecolors=colour, linewidth=0.5)
            band_ax.set_yticks(range(len(rows)), rows)
            band_ax.set_ylim(len(rows) - 0.5, -0.5)
            band_ax.set_ylabel("in exit band")
            band_ax.set_xlabel("time [s]")
        else:
            path_ax.set_xlabel("time [s]")
        for panel in panels:
            panel.grid(axis="x", color="#dddddd", linewidth=0.6)
            panel.set_axisbelow(True)

        shared_time = sum(span_end - span_start for span_start, span_end in shared)
        handles: list[Artist] = [Line2D([], [], color=colours[name], linewidth=2.0, label=name) for name in names]
        handles += [
            Line2D([], [], linestyle="none", marker="o", color="#444444", label="pick (filled)"),
            Line2D([], [], linestyle="none", marker="o", markerfacecolor="white", color="#444444",
                   label="drop (open)"),
            Rectangle((0, 0), 1, 1, facecolor=_BAND_FACE, label=f"exit band (±{half_width:.2f} m)"),
            Line2D([], [], color=WALL_COLOUR, linewidth=1.6, label="exit wall"),
            Rectangle((0, 0), 1, 1, facecolor="none", edgecolor=_SHARED_EDGE, hatch="////", linewidth=0.0,
                      label=f"exit shared ({shared_time:.1f} s)"),
        ]
        if own_figure:
            if figure_style.name == "paper":
                fig.legend(handles=handles, loc="outside upper center", ncols=min(len(handles), 5 + len(names)),
                           frameon=False, handlelength=1.5, columnspacing=1.0)
            else:
                fig.legend(handles=handles, loc="outside right upper", frameon=False)
            freeze_layout(fig)
        else:
            # Beside the caller's Axes, off the data.
            path_ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                           frameon=False, fontsize=figure_style.legend_size)
            fig.draw_without_rendering()

        size = figure_style.annotation_size
        up, down = (0.0, 1.0), (0.0, -1.0)
        slants = {"pick": [up, (0.5, 0.87), (-0.5, 0.87)], "drop": [down, (0.5, -0.87), (-0.5, -0.87)]}
        requests = [LabelRequest((event.middle, distance), event.object, colour=colour, fontsize=size,
                                 clearance=3.0, prefer=slants[event.kind],
                                 gid=f"event:{event.kind}:{event.object}")
                    for _, event, distance, colour in markers]
        side_labels = [display_box(text) for text in path_ax.texts if str(text.get_gid()).startswith("side:")]
        place_labels(path_ax, requests, obstacles=[display_box(marker) for marker, *_ in markers],
                     avoid=side_labels, rings=10)
        if path is not None and format_name is not None:
            save_figure(fig, path, format_name, dpi or figure_style.raster_dpi)
    return ExitOccupancy(intervals, shared, figure=fig)
