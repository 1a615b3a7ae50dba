"""Figures of motion queries and of the solutions ``mrcr compare`` keeps.

:func:`draw_query` draws a query into any matplotlib ``Axes``: the room, exit
and depot, the objects present (filled) and gone (dotted), the robots that do
not move (grey discs, parked or standing), and for each moving robot its start
(a filled disc), its goal (a dashed circle) and a dotted line between them.
:func:`draw_solution` draws a kept solution on its query: each robot's timed
path and faint discs at a few moments, labelled with the time. :func:`plot_query`
and :func:`plot_solution` write finished figures (``.png``, ``.pdf`` or
``.svg``, by suffix), whole or not at all. Lengths in metres, times in seconds.

matplotlib is imported only when a figure is drawn, and pyplot never.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrcr_ompl.coupled.query import MultiRobotQuery
from mrcr_ompl.coupled.solution import QuerySolution
from mrcr_ompl.documents import move_into_place

if TYPE_CHECKING:  # annotations only
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes

__all__ = ["draw_query", "draw_solution", "plot_query", "plot_solution"]

#: The colour of robots that do not move in the query.
STATIC_COLOUR = "#8c8c8c"
#: How many moments of a solution get a faint disc and a time label, besides its ends.
MOMENTS = 3
#: The least distance (m) between two time labels, or a label and a start or goal.
LABEL_SPACING = 0.4
_Z_PATH, _Z_ROBOT, _Z_TEXT = 4.5, 5.5, 7.5


def _moving_names(query: MultiRobotQuery) -> list[str]:
    return [query.scene.robots[i].name for i in query.robot_indices]


def _present_names(query: MultiRobotQuery) -> set[str]:
    return {o.name for i, o in enumerate(query.scene.objects) if query.present >> i & 1}


def draw_query(ax: Axes, query: MultiRobotQuery, *, arrows: bool = True) -> None:
    """Draw a query into ``ax``.

    Parameters
    ----------
    ax
        Where to draw; gets an equal aspect and labels in metres.
    query
        The query: its scene's room and objects, its robots' starts and goals
        (m), the robots standing still.
    arrows
        Draw a dotted line with an arrowhead from each start to its goal (a
        solution figure draws the path instead).
    """
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Circle, FancyArrowPatch

    from mrcr_ompl.plot import draw_scene, robot_colour

    scene = query.scene
    # The room and its objects; the robots are drawn below, where the query has them.
    draw_scene(ax, scene.model_copy(update={"robots": []}), present=_present_names(query))
    standing = {index for index, _, _ in query.standing}
    for index, robot in enumerate(scene.robots):
        if index in query.robot_indices:
            continue
        x, y = query.static_position(index)
        ax.add_patch(Circle((x, y), robot.radius, facecolor=to_rgba(STATIC_COLOUR, 0.35), edgecolor=STATIC_COLOUR,
                            linewidth=1.0, hatch="///" if index in standing else None, zorder=_Z_ROBOT))
        ax.text(x, y, robot.name, ha="center", va="center", fontsize=7, color="#404040", zorder=_Z_TEXT)
    for position, index in enumerate(query.robot_indices):
        robot, colour = scene.robots[index], robot_colour(index)
        (sx, sy), (gx, gy) = query.starts[position], query.goals[position]
        ax.add_patch(Circle((sx, sy), robot.radius, facecolor=to_rgba(colour, 0.45), edgecolor=colour,
                            linewidth=1.2, zorder=_Z_ROBOT))
        ax.add_patch(Circle((gx, gy), robot.radius, fill=False, edgecolor=colour, linewidth=1.4,
                            linestyle=(0, (3, 2)), zorder=_Z_ROBOT))
        ax.text(sx, sy, robot.name, ha="center", va="center", fontsize=7, fontweight="bold", zorder=_Z_TEXT)
        ax.text(gx, gy, robot.name, ha="center", va="center", fontsize=7, color=colour, fontweight="bold",
                zorder=_Z_TEXT)
        if arrows and math.hypot(gx - sx, gy - sy) > 2 * robot.radius:
            ax.add_patch(FancyArrowPatch((sx, sy), (gx, gy), arrowstyle="-|>", mutation_scale=10, color=colour,
                                         linewidth=1.0, linestyle=(0, (1, 2)), shrinkA=0, shrinkB=0,
                                         zorder=_Z_PATH))


def _legend(ax: Axes, query: MultiRobotQuery, moments: list[float] | None = None) -> None:
    from matplotlib.colors import to_rgba
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Artist] = [Line2D([], [], marker="o", linestyle="none", markersize=9, markerfacecolor="#bcbcbc",
                      markeredgecolor="#404040", label="start"),
               Line2D([], [], marker="o", linestyle="none", markersize=9, markerfacecolor="none",
                      markeredgecolor="#404040", label="goal (dashed)")]
    if moments is not None:
        handles.append(Line2D([], [], color="#404040", linewidth=1.4, label="timed path"))
        times = ", ".join(f"{moment:.1f}" for moment in moments)
        handles.append(Line2D([], [], marker="o", linestyle="none", markersize=9, markerfacecolor="#f4f4f4",
                              markeredgecolor="#a0a0a0", label=f"at t = {times} s"))
    if len(_present_names(query)) < len(query.scene.objects):
        handles.append(Patch(fill=False, edgecolor="#a0a0a0", linestyle=":", label="object removed"))
    standing = {index for index, _, _ in query.standing}
    parked = len(query.scene.robots) - query.robots - len(standing)
    for count, hatch, label in ((parked, None, "parked"), (len(standing), "///", "standing still")):
        if count:
            handles.append(Patch(facecolor=to_rgba(STATIC_COLOUR, 0.35), edgecolor=STATIC_COLOUR, hatch=hatch,
                                 label=label))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False,
              borderaxespad=0.0)


def draw_solution(ax: Axes, solution: QuerySolution) -> None:
    """Draw a kept solution into ``ax``: its query (:func:`draw_query`, without
    arrows), each robot's timed path, and faint discs at :data:`MOMENTS`
    moments labelled with the time (s)."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Circle

    from mrcr_ompl.plot import robot_colour

    query = solution.query
    draw_query(ax, query, arrows=False)
    t = np.asarray(solution.trajectory.t, float)
    xy = np.asarray(solution.trajectory.xy, float)
    moments = _moments(solution)
    # A label is left out where it would overlap another, or the robot's own start or goal.
    labelled: list[tuple[float, float]] = [tuple(p) for p in (*query.starts, *query.goals)]
    for position, index in enumerate(query.robot_indices):
        robot, colour = query.scene.robots[index], robot_colour(index)
        ax.plot(xy[:, position, 0], xy[:, position, 1], color=colour, linewidth=1.4, zorder=_Z_PATH,
                solid_capstyle="round")
        for moment in moments:
            x = float(np.interp(moment, t, xy[:, position, 0]))
            y = float(np.interp(moment, t, xy[:, position, 1]))
            ax.add_patch(Circle((x, y), robot.radius, facecolor=to_rgba(colour, 0.08), edgecolor=to_rgba(colour, 0.5),
                                linewidth=0.6, zorder=_Z_ROBOT - 1))
            if all(math.hypot(x - lx, y - ly) >= LABEL_SPACING for lx, ly in labelled):
                labelled.append((x, y))
                ax.text(x, y, f"{moment:.1f} s", ha="center", va="center", fontsize=6, color=colour,
                        zorder=_Z_TEXT, bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.75,
                                              "edgecolor": "none"})


def _moments(solution: QuerySolution) -> list[float]:
    """The :data:`MOMENTS` times (s) drawn between the ends of a solution."""
    duration = solution.trajectory.duration
    return [duration * (i + 1) / (MOMENTS + 1) for i in range(MOMENTS)] if duration > 0 else []


def _figure(query: MultiRobotQuery) -> tuple[Any, Axes]:
    from matplotlib.figure import Figure

    xmin, ymin, xmax, ymax = query.scene.depot_bounds()
    xmin, ymin = min(0.0, xmin), min(0.0, ymin)
    xmax, ymax = max(query.scene.workspace.width, xmax), max(query.scene.workspace.height, ymax)
    aspect = (xmax - xmin) / max(ymax - ymin, 1e-9)
    height = 5.0
    fig = Figure(figsize=(min(max(height * aspect, 3.0), 10.0) + 2.2, height), layout="constrained")
    return fig, fig.add_subplot()


def _save(fig: Any, output: Path) -> None:
    """Write ``fig`` to ``output`` (format by suffix) through a temporary file and a rename."""
    import matplotlib as mpl

    from mrcr_ompl.plot import FIGURE_FORMATS, PNG_DPI

    figure_format = FIGURE_FORMATS[output.suffix.lower()]
    descriptor, temporary = tempfile.mkstemp(prefix=f".{output.name}.", suffix=".tmp", dir=output.parent)
    os.close(descriptor)
    try:
        with mpl.rc_context({"pdf.fonttype": 42, "svg.hashsalt": "mrcr-ompl"}):
            fig.savefig(temporary, format=figure_format, dpi=PNG_DPI)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    move_into_place(Path(temporary), output)


def _check_suffix(output: Path) -> None:
    from mrcr_ompl.plot import FIGURE_FORMATS

    if output.suffix.lower() not in FIGURE_FORMATS:
        raise ValueError(f"{output}: cannot write a figure with {output.suffix or 'no suffix'!r}; use one of "
                         f"{', '.join(FIGURE_FORMATS)}")


def _world_text(query: MultiRobotQuery) -> str:
    present = len(_present_names(query))
    return f"{present} of {len(query.scene.objects)} objects present"


def plot_query(query: MultiRobotQuery, output: str | Path) -> None:
    """Write a figure of ``query`` (:func:`draw_query`) to ``output`` (``.png``,
    ``.pdf`` or ``.svg``); ValueError for another suffix, before drawing."""
    output = Path(output)
    _check_suffix(output)
    fig, ax = _figure(query)
    draw_query(ax, query)
    _legend(ax, query)
    ax.set_title(f"query {query.name} ({query.scene.name})\n{', '.join(_moving_names(query))} "
                 f"move{'s' * (query.robots == 1)}; {_world_text(query)}", fontsize=9)
    _save(fig, output)


def plot_solution(solution: QuerySolution, output: str | Path) -> None:
    """Write a figure of a kept solution (:func:`draw_solution`) to ``output``
    (``.png``, ``.pdf`` or ``.svg``); ValueError for another suffix, before drawing."""
    output = Path(output)
    _check_suffix(output)
    fig, ax = _figure(solution.query)
    draw_solution(ax, solution)
    _legend(ax, solution.query, _moments(solution))
    ax.set_title(f"{solution.planner} on query {solution.query.name}, run {solution.run} (seed {solution.seed})\n"
                 f"makespan {solution.makespan:.2f} s, path length {solution.path_length:.2f} m; "
                 f"{_world_text(solution.query)}", fontsize=9)
    _save(fig, output)
