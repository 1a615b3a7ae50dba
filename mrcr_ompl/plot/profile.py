"""Speed and acceleration profiles of a plan, one row per robot, each read
against the robot's limits."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from mrcr_ompl.plot.labels import freeze_layout
from mrcr_ompl.plot.output import check_dpi, figure_format, save_figure
from mrcr_ompl.plot.plan_data import (
    PlanLike,
    plan_document,
    plan_makespan,
    plan_title,
    plan_trajectories,
    robot_colours,
    time_window,
)
from mrcr_ompl.plot.style import Column, FigureStyle, check_column, drawing_style, get_style
from mrcr_ompl.scene import Scene

#: Width of the windows over which the acceleration's maximum is drawn, in seconds.
ACCEL_WINDOW = 0.5

# Two colours that no robot has (robots take tab10's first colours): the curves
# are the same quantity in every row, and the row says which robot.
_SPEED_COLOUR = "#1b1b1b"
_ACCEL_COLOUR = "#b5177d"


@dataclass(frozen=True)
class ProfilePeaks:
    """A robot's peak speed and acceleration, as :func:`plot_profiles` computes them.

    Attributes
    ----------
    peak_speed : float
        Largest chord speed over a sample interval, in m/s (0 without motion).
    peak_accel : float
        Largest second-difference acceleration, in m/s^2 (0 with fewer than
        three samples).
    max_speed, max_accel : float or None
        The robot's limits from the scene (m/s, m/s^2); None for a robot the
        scene does not know.
    """

    peak_speed: float
    peak_accel: float
    max_speed: float | None
    max_accel: float | None

    @property
    def speed_ratio(self) -> float | None:
        """``peak_speed / max_speed``, or None without a limit."""
        return self.peak_speed / self.max_speed if self.max_speed else None

    @property
    def accel_ratio(self) -> float | None:
        """``peak_accel / max_accel``, or None without a limit."""
        return self.peak_accel / self.max_accel if self.max_accel else None


class ProfileFigure(dict[str, ProfilePeaks]):
    """Each plotted robot's :class:`ProfilePeaks` by name, and the ``figure`` drawn into."""

    def __init__(self, peaks: dict[str, ProfilePeaks], figure: Figure | None) -> None:
        super().__init__(peaks)
        self.figure = figure


def kinematic_profiles(t: np.ndarray, x: np.ndarray,
                       y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Speed and acceleration of a sampled trajectory, as the validator sees them.

    The motion between samples is the straight line between them (the plan
    format's rule), so the speed over interval k is the chord length over its duration,
    |p[k+1] - p[k]| / (t[k+1] - t[k]), belonging to the interval's midpoint.
    The acceleration at interior sample k+1 is the change of velocity vector
    between intervals k and k+1 divided by the time between their midpoints,
    (dt[k] + dt[k+1]) / 2; this is what :mod:`mrcr_ompl.validate` checks.

    Parameters
    ----------
    t, x, y : numpy.ndarray
        Sample times in seconds and positions in metres, all of length n.

    Returns
    -------
    speed_times, speed, accel_times, accel : numpy.ndarray
        Interval midpoints (s, n - 1 of them) and speeds there (m/s); interior
        sample times (s, n - 2) and accelerations there (m/s^2). Intervals that
        do not move forward in time give NaN.
    """
    dt = np.diff(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        velocity = np.column_stack([np.diff(x), np.diff(y)]) / dt[:, None]
        velocity[~(dt > 0.0)] = np.nan
        speed = np.hypot(velocity[:, 0], velocity[:, 1])
        change = np.diff(velocity, axis=0)
        accel = np.hypot(change[:, 0], change[:, 1]) / (0.5 * (dt[:-1] + dt[1:]))
    return 0.5 * (t[:-1] + t[1:]), speed, t[1:-1], accel


def window_maximum(times: np.ndarray, values: np.ndarray, start: float, end: float,
                   width: float = ACCEL_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """The maximum of ``values`` in consecutive windows of ``width`` seconds from
    ``start`` to ``end``: (edges, maxima), edges one longer than maxima; a window
    without a finite value has maximum 0. Drawn as steps, this shows every peak
    at its height where the raw samples (every 0.05 s, switching between 0 and
    the limit) would fill a solid block."""
    count = max(1, math.ceil((end - start) / width - 1e-9))
    edges = start + width * np.arange(count + 1)
    edges[-1] = max(edges[-1], end)
    maxima = np.zeros(count)
    keep = np.isfinite(values) & (times >= start) & (times <= end)
    index = np.clip(((times[keep] - start) / width).astype(int), 0, count - 1)
    np.maximum.at(maxima, index, values[keep])
    return edges, maxima


def _peak(values: np.ndarray) -> float:
    """The largest finite value, 0 if there is none."""
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else 0.0


def plot_profiles(scene: Scene, plan: PlanLike, output: str | Path | None = None, *,
                  ax: Axes | Sequence[Axes] | None = None, robots: Sequence[str] | None = None,
                  start: float | None = None, end: float | None = None, style: str | FigureStyle = "screen",
                  column: Column | None = None, dpi: float | None = None) -> ProfileFigure:
    """Draw each robot's speed and acceleration against time, one row per robot,
    into ``ax`` or a new figure, and write it to ``output`` if given.

    Both are drawn as fractions of the robot's limits (``max_speed``,
    ``max_accel``), so the dashed line at 1 is the limit in every row: speed
    |v| / v_max over each sample interval, and the maximum of |a| / a_max over
    each :data:`ACCEL_WINDOW` s window as shaded steps (sampled every 0.05 s a
    planner's bang-bang acceleration would be a solid block). Both come from the
    samples as the validator computes them (see :func:`kinematic_profiles`).
    Each row gives the robot's peaks in the window; one legend for the figure.
    A robot the scene does not know has no limits: its row is in m/s and m/s^2.

    Parameters
    ----------
    scene : Scene
        The scene the plan solves (for the limits).
    plan : Plan or dict
        The plan, in memory or as parsed ``mrcr-plan/1`` JSON; drawn, not checked.
    output : str or Path, optional
        The file to write; its suffix picks the format (``.png``, ``.pdf``,
        ``.svg``). None writes nothing.
    ax : Axes or sequence of Axes, optional
        Draw into the caller's Axes, one per robot drawn (a single Axes takes a
        single robot: pass ``robots=["r1"]``).
    robots : sequence of str, optional
        The robots to draw, in order (default every robot with a trajectory).
    start, end : float, optional
        The time window in seconds (default the whole plan); peaks are over it.
    style : str or FigureStyle, optional
        ``"screen"`` (default) or ``"paper"`` (serif, print sizes, column widths).
    column : {"single", "double"}, optional
        Figure width in the paper style (default double, 7.16 in).
    dpi : float, optional
        PNG resolution in dots per inch (default by style).

    Returns
    -------
    ProfileFigure
        Each drawn robot's peaks and limits by name, and the figure.

    Raises
    ------
    ValueError
        If the suffix of ``output`` is not supported, an option is not valid, a
        robot is not in the plan, or ``ax`` does not give one Axes per robot
        (all checked before drawing).
    """
    figure_style, column, dpi = get_style(style), check_column(column), check_dpi(dpi)
    path = Path(output) if output is not None else None
    format_name = figure_format(path) if path is not None else None
    document = plan_document(plan)
    trajectories = plan_trajectories(document)
    makespan = plan_makespan(document, trajectories)
    low_time, high_time = time_window(start, end, makespan)
    names = list(trajectories) if robots is None else [str(name) for name in robots]
    unknown = [name for name in names if name not in trajectories]
    if unknown:
        raise ValueError(f"robots: {', '.join(unknown)} not in the plan; it has {', '.join(trajectories) or 'none'}")
    axes_given: list[Axes] | None = None
    if ax is not None:
        axes_given = [ax] if isinstance(ax, Axes) else list(ax)
        if len(axes_given) != len(names):
            raise ValueError(f"ax: {len(axes_given)} Axes for {len(names)} robots ({', '.join(names)}); give one "
                             f"Axes per robot, or choose robots=")
    colours = robot_colours(scene, trajectories)
    limits = {robot.name: (robot.max_speed, robot.max_accel) for robot in scene.robots}

    peaks: dict[str, ProfilePeaks] = {}
    with drawing_style(figure_style):
        paper = figure_style.name == "paper"
        if axes_given is None:
            width = figure_style.width(column, "double") or 10.0
            row_height = 0.85 if paper else 1.5
            fig = Figure(figsize=(width, 0.75 + row_height * max(len(names), 1) + (0.0 if paper else 0.3)),
                         layout="constrained")
            rows = list(np.atleast_1d(fig.subplots(max(len(names), 1), 1, sharex=True, squeeze=False)[:, 0]))
        else:
            rows = axes_given
            fig = rows[0].get_figure(root=True)  # type: ignore[assignment]  # an Axes in a figure
        for row, name in zip(rows, names):
            t, x, y, _ = trajectories[name]
            speed_times, speed, accel_times, accel = kinematic_profiles(t, x, y)
            speed_in = (speed_times >= low_time) & (speed_times <= high_time)
            accel_in = (accel_times >= low_time) & (accel_times <= high_time)
            max_speed, max_accel = limits.get(name, (None, None))
            peak = ProfilePeaks(_peak(speed[speed_in]), _peak(accel[accel_in]), max_speed, max_accel)
            peaks[name] = peak
            speed_scale, accel_scale = (1.0 / max_speed, 1.0 / max_accel) if max_speed and max_accel else (1.0, 1.0)
            edges, maxima = window_maximum(accel_times, accel * accel_scale, low_time, high_time)
            row.stairs(maxima, edges, fill=True, color=_ACCEL_COLOUR, alpha=0.2, linewidth=0.0, zorder=1)
            row.stairs(maxima, edges, color=_ACCEL_COLOUR, linewidth=0.6 * figure_style.line_width + 0.2, zorder=2)
            row.plot(speed_times[speed_in], speed[speed_in] * speed_scale, color=_SPEED_COLOUR,
                     linewidth=figure_style.line_width, zorder=3)
            if max_speed and max_accel:
                row.axhline(1.0, color="#444444", linewidth=0.9, linestyle=(0, (4.0, 3.0)), zorder=4)
                row.set_ylabel(f"{name}\nof limit", color=colours[name], fontweight="bold")
                summary = (f"peak speed {peak.speed_ratio:.3f} of {max_speed:g} m/s, "
                           f"acceleration {peak.accel_ratio:.3f} of {max_accel:g} m/s²")
                top = max(1.32, 1.12 * max(peak.speed_ratio or 0.0, peak.accel_ratio or 0.0))
            else:
                row.set_ylabel(f"{name}\nm/s, m/s²", color=colours[name], fontweight="bold")
                summary = f"peak |v| {peak.peak_speed:.3g} m/s, |a| {peak.peak_accel:.3g} m/s² (no limits known)"
                top = 1.25 * max(peak.peak_speed, peak.peak_accel, 1e-3)
            row.set_ylim(0.0, top)
            row.text(0.995, 0.96, summary, transform=row.transAxes, ha="right", va="top",
                     fontsize=figure_style.annotation_size, color="#333333", zorder=5, gid=f"peaks:{name}",
                     bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none", "alpha": 0.85})
            row.set_xlim(low_time, high_time)
            row.grid(color="#e4e4e4", linewidth=0.6)
            row.set_axisbelow(True)
        rows[-1].set_xlabel("time [s]")
        handles = [
            Line2D([], [], color=_SPEED_COLOUR, linewidth=figure_style.line_width + 0.4,
                   label="speed / max_speed"),
            Patch(facecolor=(*_rgb(_ACCEL_COLOUR), 0.2), edgecolor=_ACCEL_COLOUR,
                  label=f"acceleration / max_accel, maximum over each {ACCEL_WINDOW:g} s"),
            Line2D([], [], color="#444444", linewidth=0.9, linestyle=(0, (4.0, 3.0)), label="limit"),
        ]
        if axes_given is None:
            if figure_style.titles:
                window = "" if (low_time, high_time) == (0.0, makespan) else f", {low_time:g} to {high_time:g} s"
                fig.suptitle(plan_title(scene, document, makespan) + window, fontsize=figure_style.title_size)
            fig.legend(handles=handles, loc="outside lower center", ncols=3, frameon=False)
            freeze_layout(fig)
        else:
            # Above the caller's first Axes, off the data.
            rows[0].legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.02), borderaxespad=0.0,
                           ncols=3, frameon=False, fontsize=figure_style.legend_size)
        if path is not None and format_name is not None:
            save_figure(fig, path, format_name, dpi or figure_style.raster_dpi)
    return ProfileFigure(peaks, fig)


def _rgb(colour: str) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    return to_rgb(colour)
