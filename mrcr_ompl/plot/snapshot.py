"""The snapshot figure of a plan: the scene, every robot's path, the robots at a
few times, and who picks which object in which order."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from mrcr_ompl.plot.labels import LabelRequest, display_box, freeze_layout, place_labels, text_box, wall_boxes
from mrcr_ompl.plot.output import check_dpi, figure_format, save_figure
from mrcr_ompl.plot.plan_data import (
    PlanLike,
    Trajectory,
    group_snapshots,
    moving_snapshot_times,
    plan_document,
    plan_makespan,
    plan_trajectories,
    plural,
    pose_at,
    robot_colours,
)
from mrcr_ompl.plot.scenery import (
    DEPOT_EDGE,
    DEPOT_FACE,
    Z_MARKER,
    Z_TRAJECTORY,
    add_height_colorbar,
    check_heights,
    draw_objects,
    draw_robot,
    draw_room,
    label_depot,
    new_map_figure,
    object_label_requests,
    scene_bounds,
    set_view,
)
from mrcr_ompl.plot.style import Column, FigureStyle, check_column, drawing_style, get_style
from mrcr_ompl.scene import Scene

_SNAPSHOT_ALPHA = 0.22


def check_times(times: Sequence[float] | None) -> list[float] | None:
    """Sorted distinct snapshot times (s), or None for the default; ValueError
    naming ``times`` for a time that is not finite."""
    if times is None:
        return None
    for time in times:
        if not math.isfinite(float(time)):
            raise ValueError(f"times: {time} is not a finite time in seconds")
    return sorted({float(time) for time in times})


def plot_plan(scene: Scene, plan: PlanLike, output: str | Path | None = None, *,
              times: Sequence[float] | None = None, ax: Axes | None = None, style: str | FigureStyle = "screen",
              column: Column | None = None, heights: Sequence[float] | None = None,
              dpi: float | None = None, colorbar: bool | None = None) -> Figure:
    """Draw a snapshot of a plan, into ``ax`` or a new figure, and write it to
    ``output`` if given.

    The figure shows the scene; each robot's full path as a line in the robot's
    colour; the robots as faint discs at a few ``times``, each labelled with its
    time; beside each object its name and pick order (``o8 r2:4``: the fourth
    object robot r2 picks, by ``plan["assignments"]``) in the picking robot's
    colour; a cross where the robot stood during the pick, joined to the object
    by a dotted line. Labels never overlap: they move aside with a thin leader
    line when there is no room beside their mark. A legend explains every kind
    of mark and gives each robot's number of objects, a colour bar the object
    heights, and the title (screen style) the planners and the makespan in s.

    Parameters
    ----------
    scene : Scene
        The scene the plan solves.
    plan : Plan or dict
        The plan, in memory or as its parsed ``mrcr-plan/1`` JSON. It is drawn,
        not checked: missing trajectories, events or assignments are left out,
        robots or objects the scene does not know are skipped.
    output : str or Path, optional
        The file to write; its suffix picks the format (``.png``, ``.pdf``,
        ``.svg``). None writes nothing.
    times : sequence of float, optional
        Times in seconds at which to draw the robots. By default three times
        while the robots move (see
        :func:`mrcr_ompl.plot.plan_data.moving_snapshot_times`), one in each
        third of the plan. Times outside a trajectory show the robot at its
        first or last sample.
    ax : matplotlib.axes.Axes, optional
        Draw into the caller's Axes, with the legend beside it; no other Axes
        is added unless ``colorbar`` asks for the height key.
    style : str or FigureStyle, optional
        ``"screen"`` (default) or ``"paper"`` (serif, print sizes, column widths).
    column : {"single", "double"}, optional
        Figure width in the paper style (default single, 3.5 in).
    heights : (float, float), optional
        A fixed height scale (low, high) in metres for the object shading.
    dpi : float, optional
        PNG resolution in dots per inch (default by style).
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
        If the suffix of ``output`` is not supported or an option (a time, the
        style, column, heights, dpi) is not valid; all checked before drawing.
    """
    figure_style, column, scale, dpi = get_style(style), check_column(column), check_heights(heights), check_dpi(dpi)
    snapshot_times = check_times(times)
    path = Path(output) if output is not None else None
    format_name = figure_format(path) if path is not None else None
    document = plan_document(plan)
    trajectories = plan_trajectories(document)
    makespan = plan_makespan(document, trajectories)
    if snapshot_times is None:
        snapshot_times = moving_snapshot_times(trajectories, makespan)

    robots = {robot.name: robot for robot in scene.robots}
    colours = robot_colours(scene, trajectories)
    assignments: dict[str, list[str]] = {str(name): [str(item) for item in sequence] for name, sequence in
                                         (document.get("assignments") or {}).items()}
    bounds = scene_bounds(scene)
    for _t, x_samples, y_samples, _ in trajectories.values():
        # A plan that leaves the free space is still shown whole.
        bounds = (min(bounds[0], float(x_samples.min())), min(bounds[1], float(y_samples.min())),
                  max(bounds[2], float(x_samples.max())), max(bounds[3], float(y_samples.max())))

    with drawing_style(figure_style):
        paper = figure_style.name == "paper"
        own_figure = ax is None
        if ax is None:
            legend_rows = math.ceil((len(set(trajectories) | set(robots) | set(assignments)) + 5) / 2)
            fig, ax = new_map_figure(bounds, figure_style, column, extra_width=3.2,
                                     extra_height=0.15 + 0.13 * legend_rows, side_width=0.75 if scene.objects else 0.0)
        else:
            fig = ax.get_figure(root=True)  # type: ignore[assignment]  # an Axes in a figure
        line_width = figure_style.line_width
        draw_room(ax, scene, wall_width=2.0 if paper else 3.5)
        patches = draw_objects(ax, scene, present=None, heights=scale)
        set_view(ax, bounds, figure_style)
        for name, (_t, x_samples, y_samples, _) in trajectories.items():
            ax.plot(x_samples, y_samples, color=colours[name], linewidth=line_width, alpha=0.85,
                    zorder=Z_TRAJECTORY, gid=f"path:{name}")

        discs: list[tuple[Circle, str, list[float]]] = []
        for name, arrays in trajectories.items():
            radius = robots[name].radius if name in robots else 0.0
            if radius <= 0.0:
                continue
            for (x, y, yaw), pose_times in group_snapshots(arrays, snapshot_times):
                disc, _, _ = draw_robot(ax, x, y, yaw, radius, colours[name], alpha=_SNAPSHOT_ALPHA)
                discs.append((disc, name, pose_times))
        stands = _draw_pick_stands(ax, scene, document, trajectories, colours, line_width)

        handles = _legend_handles(scene, trajectories, assignments, colours, bool(discs), stands > 0, line_width)
        if own_figure if colorbar is None else colorbar:
            add_height_colorbar(fig, ax, scene, figure_style, scale, location="right")
        if not own_figure:
            ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                      frameon=False)
        elif paper:
            fig.legend(handles=handles, loc="outside lower center", ncols=2, frameon=False,
                       handlelength=1.6, columnspacing=1.0)
        else:
            fig.legend(handles=handles, loc="outside right upper", title="legend", frameon=False)
        if figure_style.titles:
            task, motion = document.get("task_planner", "?"), document.get("motion_planner", "?")
            lookahead_labels: dict[bool | None, str] = {True: ", lookahead", False: ", no lookahead"}
            lookahead = lookahead_labels.get(document.get("lookahead"), "")
            ax.set_title(f"{scene.name}, makespan {makespan:.2f} s\ntask {task}{lookahead}, motion {motion}")

        # Labels last, on the finished layout: depot, then times, then objects.
        if own_figure:
            freeze_layout(fig)
        else:
            fig.draw_without_rendering()
        obstacles = [display_box(artist) for artist in [*patches.values(), *(disc for disc, _, _ in discs)]]
        obstacles += [display_box(line) for line in ax.lines if str(line.get_gid()).startswith("stand:")]
        obstacles += wall_boxes(ax)
        points = np.concatenate([ax.transData.transform(np.column_stack([x, y])[::4])
                                 for _t, x, y, _ in trajectories.values()] or [np.empty((0, 2))])
        depot = label_depot(ax, scene, figure_style.annotation_size, obstacles=obstacles, points=points)
        size = figure_style.annotation_size
        requests = []
        for disc, name, pose_times in discs:
            radius_points = _points(ax, disc.radius)
            requests.append(LabelRequest(disc.center, ", ".join(f"{time:.1f}" for time in pose_times) + " s",
                                         colour=colours[name], fontsize=size, clearance=radius_points + 1.0,
                                         prefer=[(math.sqrt(0.5), math.sqrt(0.5))], gid=f"time:{name}"))
        texts = {}
        text_colours = {}
        for robot_name, sequence in assignments.items():
            for pick_index, object_name in enumerate(sequence, start=1):
                texts[object_name] = f"{object_name} {robot_name}:{pick_index}"
                text_colours[object_name] = colours.get(robot_name, "black")
        for scene_object in scene.objects:
            texts.setdefault(scene_object.name, scene_object.name)
        requests += object_label_requests(scene, texts, text_colours, size)
        for request in requests[len(discs):]:
            request.fontweight = "bold"
        place_labels(ax, requests, obstacles=obstacles, avoid=[text_box(depot)])
        if path is not None and format_name is not None:
            save_figure(fig, path, format_name, dpi or figure_style.raster_dpi)
    return fig


def _points(ax: Axes, length: float) -> float:
    """``length`` metres along x on screen, in points."""
    fig = ax.get_figure(root=True)
    assert fig is not None
    pixels = ax.transData.transform([(length, 0.0)])[0, 0] - ax.transData.transform([(0.0, 0.0)])[0, 0]
    return float(pixels) * 72.0 / fig.dpi


def _draw_pick_stands(ax: Axes, scene: Scene, plan: Mapping[str, Any], trajectories: Mapping[str, Trajectory],
                      colours: Mapping[str, str], line_width: float) -> int:
    """A cross where each robot stood during each pick, joined to the object by a
    dotted line; returns how many were drawn."""
    objects = {scene_object.name: scene_object for scene_object in scene.objects}
    stand_x: dict[str, list[float]] = {}
    stand_y: dict[str, list[float]] = {}
    for event in plan.get("events") or []:
        if not isinstance(event, Mapping) or event.get("kind") != "pick":
            continue
        # Unchecked JSON values: a robot without a trajectory is skipped, an object
        # the scene does not know gets no line.
        event_robot: Any = event.get("robot")
        arrays = trajectories.get(event_robot)
        event_object: Any = event.get("object")
        scene_object = objects.get(event_object)
        try:
            middle = 0.5 * (float(event["start"]) + float(event["end"]))
        except (KeyError, TypeError, ValueError):
            continue
        if arrays is None or not math.isfinite(middle):
            continue
        x, y, _ = pose_at(arrays, middle)
        stand_x.setdefault(event_robot, []).append(x)
        stand_y.setdefault(event_robot, []).append(y)
        if scene_object is not None:
            ax.plot([x, scene_object.x], [y, scene_object.y], color=colours.get(event_robot, "black"),
                    linewidth=0.7 * line_width, linestyle=":", zorder=Z_MARKER)
    for robot_name, xs in stand_x.items():
        ax.plot(xs, stand_y[robot_name], linestyle="none", marker="X", markersize=5.5 * math.sqrt(line_width),
                color=colours.get(robot_name, "black"), markeredgecolor="white", markeredgewidth=0.5,
                zorder=Z_MARKER, gid=f"stand:{robot_name}")
    return sum(len(xs) for xs in stand_x.values())


def _legend_handles(scene: Scene, trajectories: Mapping[str, Trajectory], assignments: Mapping[str, list[str]],
                    colours: Mapping[str, str], snapshots: bool, stands: bool, line_width: float) -> list[Artist]:
    """One legend entry per robot (its path and objects removed), then one per kind
    of mark, drawn in neutral grey where the mark takes each robot's colour."""
    grey = "#555555"
    handles: list[Artist] = []
    for name in dict.fromkeys([*(robot.name for robot in scene.robots), *trajectories, *assignments]):
        removed = len(assignments.get(name, []))
        handles.append(Line2D([], [], color=colours.get(name, "black"), linewidth=2.0,
                              label=f"{name} path: {plural(removed, 'object')}"))
    if snapshots:
        handles.append(Line2D([], [], linestyle="none", marker="o", markersize=9, color=grey,
                              markerfacecolor=to_rgba(grey, _SNAPSHOT_ALPHA + 0.1),
                              label="robot at the time beside it"))
    if stands:
        handles.append(Line2D([], [], linestyle="none", marker="X", markersize=7, color=grey,
                              markeredgecolor="white", label="where it stood to pick"))
        handles.append(Line2D([], [], color=grey, linewidth=0.8 * line_width, linestyle=":",
                              label="to the object picked"))
    example = next(((name, sequence[0]) for name, sequence in assignments.items() if sequence), None)
    if example is not None:
        robot_name, object_name = example
        handles.append(Line2D([], [], linestyle="none",
                              label=f"{object_name} {robot_name}:1 = {object_name} is {robot_name}'s 1st pick"))
    handles.append(Rectangle((0, 0), 1, 1, facecolor=DEPOT_FACE, edgecolor=DEPOT_EDGE, linestyle="--",
                             label="depot"))
    return handles
