"""Figures of scenes and plans, drawn with matplotlib's Figure API (no pyplot).

:func:`draw_scene` draws a scene (SPEC section 3) into any matplotlib ``Axes``;
:func:`plot_scene` and :func:`plot_plan` write a finished figure to a file whose
suffix picks the format: ``.png`` (raster, 170 dpi), ``.pdf`` (vector, fonts
embedded as TrueType so papers accept them) or ``.svg``. Lengths on the axes are
in metres, times in the labels in seconds.

pyplot is never imported, so drawing needs no GUI backend, keeps no global figure
registry and never touches the user's interactive session. Global ``rcParams`` are
left as they were: format settings apply only while a file is written.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Colormap, ListedColormap, Normalize, to_hex, to_rgb, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle

from mrcr_ompl.scene import Scene

#: Output formats by file suffix.
FIGURE_FORMATS: dict[str, str] = {".png": "png", ".pdf": "pdf", ".svg": "svg"}

#: Resolution of raster (PNG) figures, in dots per inch.
PNG_DPI = 170

# Settings that hold only while a figure is written: TrueType (Type 42) fonts in
# PDF/PS, because Type 3 bitmaps-as-programs are refused by many paper systems.
_SAVE_RC: dict[str, Any] = {"pdf.fonttype": 42, "ps.fonttype": 42, "svg.hashsalt": "mrcr-ompl"}

# Dates left out of the file metadata so the same input gives the same bytes.
_SAVE_METADATA: dict[str, dict[str, Any]] = {
    "png": {"Software": "mrcr-ompl (matplotlib)"},
    "pdf": {"Creator": "mrcr-ompl (matplotlib)", "CreationDate": None},
    "svg": {"Creator": "mrcr-ompl (matplotlib)", "Date": None},
}

_WALL_COLOUR = "#303030"
_WALL_WIDTH_POINTS = 3.5
_DEPOT_FACE = "#e3edf7"
_DEPOT_EDGE = "#7b97b3"
_ABSENT_EDGE = "#a0a0a0"

# Behind small labels, so lines crossing them do not hide the digits.
_LABEL_BOX = {"boxstyle": "round,pad=0.1", "facecolor": "white", "alpha": 0.6, "edgecolor": "none"}

# Z-order, bottom to top.
_Z_DEPOT, _Z_TRAJECTORY, _Z_OBJECT, _Z_WALL, _Z_ROBOT, _Z_MARKER, _Z_TEXT = 1, 2, 3, 4, 5, 6, 7


# -- colours ------------------------------------------------------------------

def _height_colormap() -> Colormap:
    """Greys from light to dark for low to high objects. Grey keeps the robots'
    qualitative colours (tab10) the only saturated hues in the figure."""
    return ListedColormap(mpl.colormaps["Greys"](np.linspace(0.25, 0.8, 256)), name="mrcr_heights")


def _height_norm(scene: Scene) -> Normalize:
    """Colour scale over the scene's object heights (metres); never degenerate."""
    heights = [scene_object.height for scene_object in scene.objects] or [0.1]
    low, high = min(heights), max(heights)
    if high - low < 1e-9:
        # All objects equally high: put them mid-scale instead of at one end.
        pad = 0.1 * max(abs(low), 0.01)
        low, high = low - pad, high + pad
    return Normalize(vmin=low, vmax=high)


def robot_colour(index: int) -> str:
    """The colour of the robot at ``index`` in ``scene.robots``, as a hex string.

    Parameters
    ----------
    index : int
        Position of the robot in the scene's robot list.

    Returns
    -------
    str
        A colour from matplotlib's ``tab10`` cycle, repeated after ten robots.
    """
    return to_hex(mpl.colormaps["tab10"](index % 10))


def _text_colour_on(face: Any) -> str:
    """Black or white, whichever reads better on the fill colour ``face``."""
    red, green, blue = to_rgb(face)
    luminance = 0.299 * red + 0.587 * green + 0.114 * blue
    return "black" if luminance > 0.5 else "white"


# -- drawing primitives -----------------------------------------------------------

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


def _draw_room(ax: Axes, scene: Scene) -> None:
    """Depot rectangle (shaded, labelled) and the walls with the exit gap open."""
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, facecolor=_DEPOT_FACE, edgecolor=_DEPOT_EDGE,
                           linewidth=1.0, linestyle="--", zorder=_Z_DEPOT, gid="depot"))
    # Label the depot in its outer corner, away from the exit where robots queue.
    outer = {"south": (xmin, ymin, "left", "bottom"), "north": (xmin, ymax, "left", "top"),
             "west": (xmin, ymin, "left", "bottom"), "east": (xmax, ymin, "right", "bottom")}
    x, y, horizontal, vertical = outer[scene.exit.side]
    ax.annotate("depot", (x, y), xytext=(3 if horizontal == "left" else -3, 3 if vertical == "bottom" else -3),
                textcoords="offset points", ha=horizontal, va=vertical, fontsize=7, fontstyle="italic",
                color=_DEPOT_EDGE, zorder=_Z_TEXT)
    walls = _wall_polyline(scene)
    ax.add_line(Line2D(walls[:, 0], walls[:, 1], color=_WALL_COLOUR, linewidth=_WALL_WIDTH_POINTS,
                       solid_joinstyle="miter", solid_capstyle="butt", zorder=_Z_WALL, gid="walls"))


def _draw_objects(ax: Axes, scene: Scene, present: set[str] | None, label_objects: bool) -> None:
    """Objects as filled rotated rectangles coloured by height; absent ones as
    dashed outlines so a snapshot still shows where they were."""
    colormap, norm = _height_colormap(), _height_norm(scene)
    for scene_object in scene.objects:
        corners = scene_object.corners()
        if present is None or scene_object.name in present:
            face = colormap(norm(scene_object.height))
            ax.add_patch(Polygon(corners, closed=True, facecolor=face, edgecolor="black", linewidth=0.6,
                                 zorder=_Z_OBJECT, gid=f"object:{scene_object.name}"))
            text_colour = _text_colour_on(face)
        else:
            ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor=_ABSENT_EDGE, linewidth=0.6,
                                 linestyle=":", zorder=_Z_OBJECT, gid=f"object:{scene_object.name}"))
            text_colour = _ABSENT_EDGE
        if label_objects:
            ax.text(scene_object.x, scene_object.y, scene_object.name, ha="center", va="center", fontsize=6,
                    color=text_colour, zorder=_Z_TEXT, clip_on=True)


def _draw_robot(ax: Axes, x: float, y: float, yaw: float, radius: float, colour: str, *,
                alpha: float = 0.45, name: str | None = None) -> None:
    """A disc robot at (x, y) (m) with a tick from its centre to the rim along ``yaw``."""
    ax.add_patch(Circle((x, y), radius, facecolor=to_rgba(colour, alpha), edgecolor=colour,
                        linewidth=1.2, zorder=_Z_ROBOT))
    ax.add_line(Line2D([x, x + radius * math.cos(yaw)], [y, y + radius * math.sin(yaw)], color=colour,
                       linewidth=1.6, solid_capstyle="round", zorder=_Z_ROBOT))
    if name is not None:
        # Behind the heading tick, so the two do not overlap.
        ax.text(x - 0.45 * radius * math.cos(yaw), y - 0.45 * radius * math.sin(yaw), name, ha="center",
                va="center", fontsize=7, fontweight="bold", color="black", zorder=_Z_TEXT)


def _scene_bounds(scene: Scene) -> tuple[float, float, float, float]:
    """Room and depot together as (xmin, ymin, xmax, ymax), in metres."""
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    return min(0.0, xmin), min(0.0, ymin), max(scene.workspace.width, xmax), max(scene.workspace.height, ymax)


def _set_view(ax: Axes, bounds: tuple[float, float, float, float]) -> None:
    """Equal aspect, metre labels and limits covering ``bounds`` plus a 4 % margin."""
    xmin, ymin, xmax, ymax = bounds
    margin = 0.04 * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - margin, xmax + margin)
    ax.set_ylim(ymin - margin, ymax + margin)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.tick_params(labelsize=8)


def draw_scene(ax: Axes, scene: Scene, *, present: set[str] | None = None, label_objects: bool = True) -> None:
    """Draw a scene into ``ax``: walls, exit gap, depot, objects and robots.

    The walls are thick lines with the exit gap left open, the depot a shaded
    rectangle, the objects filled rotated rectangles shaded by height (darker is
    higher) and the robots discs at their start poses with a heading tick and
    their names. The axes get an equal aspect, labels in metres and limits that
    cover room and depot with a small margin.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    scene : Scene
        The scene (SPEC section 3).
    present : set of str, optional
        Names of the objects still in the world. Objects not in it are drawn as
        dotted outlines. ``None`` (the default) means all objects are present.
    label_objects : bool, optional
        Write each object's name on it (default True).
    """
    _draw_room(ax, scene)
    _draw_objects(ax, scene, present, label_objects)
    for index, robot in enumerate(scene.robots):
        x, y, yaw = robot.start
        _draw_robot(ax, x, y, yaw, robot.radius, robot_colour(index), name=robot.name)
    _set_view(ax, _scene_bounds(scene))


def _add_height_colorbar(fig: Figure, ax: Axes, scene: Scene) -> None:
    """The key to the object shading, if there are objects."""
    if not scene.objects:
        return
    mappable = ScalarMappable(norm=_height_norm(scene), cmap=_height_colormap())
    colorbar = fig.colorbar(mappable, ax=ax, shrink=0.45, aspect=15, pad=0.02)
    colorbar.set_label("object height [m]", fontsize=8)
    colorbar.ax.tick_params(labelsize=7)


# -- files ------------------------------------------------------------------------

def _figure_format(output: Path) -> str:
    """The format that ``output``'s suffix names; ValueError for any other suffix."""
    suffix = output.suffix.lower()
    if suffix not in FIGURE_FORMATS:
        shown = repr(output.suffix) if output.suffix else "no suffix"
        raise ValueError(f"{output}: cannot write a figure with {shown}; use one of "
                         f"{', '.join(FIGURE_FORMATS)}")
    return FIGURE_FORMATS[suffix]


def _new_figure(bounds: tuple[float, float, float, float], extra_width: float) -> tuple[Figure, Axes]:
    """A figure sized to the scene's aspect, plus ``extra_width`` inches for keys."""
    xmin, ymin, xmax, ymax = bounds
    aspect = (xmax - xmin) / max(ymax - ymin, 1e-9)
    height = 5.0
    width = min(max(height * aspect, 3.0), 10.0) + extra_width
    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.add_subplot()


@contextmanager
def _atomic_output(output: Path) -> Iterator[Path]:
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


def _save(fig: Figure, output: Path, figure_format: str) -> None:
    """Write ``fig`` to ``output`` whole or not at all (temporary file + rename)."""
    with _atomic_output(output) as temporary, mpl.rc_context(_SAVE_RC):
        fig.savefig(temporary, format=figure_format, dpi=PNG_DPI, metadata=_SAVE_METADATA[figure_format])


def plot_scene(scene: Scene, output: str | Path) -> None:
    """Write a figure of ``scene`` (see :func:`draw_scene`) to ``output``.

    Parameters
    ----------
    scene : Scene
        The scene to draw.
    output : str or Path
        The file to write; its suffix picks the format: ``.png``, ``.pdf``
        (TrueType fonts embedded) or ``.svg``.

    Raises
    ------
    ValueError
        If the suffix of ``output`` is not one of these (checked before drawing).
    """
    output = Path(output)
    figure_format = _figure_format(output)
    fig, ax = _new_figure(_scene_bounds(scene), extra_width=1.0)
    draw_scene(ax, scene)
    _add_height_colorbar(fig, ax, scene)
    ax.set_title(f"{scene.name}: {len(scene.robots)} robot{'s' * (len(scene.robots) != 1)}, "
                 f"{len(scene.objects)} object{'s' * (len(scene.objects) != 1)}", fontsize=10)
    _save(fig, output, figure_format)


# -- plans ------------------------------------------------------------------------

def _trajectory_arrays(trajectory: Mapping[str, Sequence[float]]) -> tuple[np.ndarray, ...] | None:
    """(t, x, y, yaw) as float arrays cut to a common length, or None if empty.
    Yaw is unwrapped so interpolating it never spins the long way round."""
    try:
        arrays = [np.asarray(trajectory[key], dtype=float).ravel() for key in ("t", "x", "y")]
    except (KeyError, TypeError, ValueError):
        return None
    yaw = np.asarray(trajectory.get("yaw", np.zeros_like(arrays[0])), dtype=float).ravel()
    length = min(len(array) for array in (*arrays, yaw))
    if length == 0:
        return None
    t, x, y = (array[:length] for array in arrays)
    return t, x, y, np.unwrap(yaw[:length])


def _plan_trajectories(plan: Mapping[str, Any]) -> dict[str, tuple[np.ndarray, ...]]:
    """The plan's usable trajectories as (t, x, y, yaw) arrays by robot name; broken
    or empty ones are left out (figures draw plans, they do not check them)."""
    trajectories: dict[str, tuple[np.ndarray, ...]] = {}
    for robot_name, trajectory in (plan.get("trajectories") or {}).items():
        arrays = _trajectory_arrays(trajectory) if isinstance(trajectory, Mapping) else None
        if arrays is not None:
            trajectories[robot_name] = arrays
    return trajectories


def _robot_colours(scene: Scene, names: Iterable[str] = ()) -> dict[str, str]:
    """Each scene robot's colour by name; robots in ``names`` that the scene does
    not know still get a colour of their own."""
    colours = {robot.name: robot_colour(index) for index, robot in enumerate(scene.robots)}
    for name in names:
        colours.setdefault(name, robot_colour(len(colours)))
    return colours


def _pose_at(arrays: tuple[np.ndarray, ...], time: float) -> tuple[float, float, float]:
    """The pose (x, y, yaw) at ``time`` (s) by linear interpolation between samples,
    held at the first or last sample outside the sampled interval."""
    t, x, y, yaw = arrays
    return (float(np.interp(time, t, x)), float(np.interp(time, t, y)), float(np.interp(time, t, yaw)))


def _group_snapshots(arrays: tuple[np.ndarray, ...], times: Sequence[float],
                     tolerance: float = 0.01) -> list[tuple[tuple[float, float, float], list[float]]]:
    """Poses at ``times``, with the times at which the robot stood in the same place
    (within ``tolerance`` metres) merged, so a parked robot gets one disc and one
    label such as "0.0, 12.4 s" instead of a stack of overlapping ones."""
    groups: list[tuple[tuple[float, float, float], list[float]]] = []
    for time in times:
        pose = _pose_at(arrays, time)
        for known_pose, known_times in groups:
            if math.hypot(pose[0] - known_pose[0], pose[1] - known_pose[1]) <= tolerance:
                known_times.append(time)
                break
        else:
            groups.append((pose, [time]))
    return groups


def _plan_makespan(plan: Mapping[str, Any], trajectories: Mapping[str, tuple[np.ndarray, ...]]) -> float:
    """The plan's makespan (s), or the end of its longest trajectory if it has none."""
    makespan = plan.get("makespan")
    if isinstance(makespan, (int, float)) and math.isfinite(makespan):
        return float(makespan)
    return max((float(arrays[0][-1]) for arrays in trajectories.values()), default=0.0)


def _plural(count: int, word: str) -> str:
    return f"{count} {word}{'s' * (count != 1)}"


def plot_plan(scene: Scene, plan: dict, output: str | Path, *, times: Sequence[float] | None = None) -> None:
    """Write a snapshot figure of a plan to ``output``.

    The figure shows the scene; each robot's full trajectory as a line in the
    robot's colour; the robots as semi-transparent discs at a few ``times``, each
    labelled with its time; the pick order, as ``robot:k`` beside each object
    (the k-th object, counting from 1, that the robot picks according to
    ``plan["assignments"]``) and a marker where the robot stood during the pick,
    joined to the object by a dotted line; a legend of the robots with the number
    of objects each removed; and a title with the scene name, the task and motion
    planners and the makespan in seconds.

    Parameters
    ----------
    scene : Scene
        The scene the plan solves.
    plan : dict
        A parsed ``mrcr-plan/1`` document (SPEC section 4). It is drawn, not
        checked: missing trajectories, events or assignments are left out, robots
        or objects the scene does not know are skipped.
    output : str or Path
        The file to write; its suffix picks the format (``.png``, ``.pdf``, ``.svg``).
    times : sequence of float, optional
        Times in seconds at which to draw the robots. The default is the start,
        one third and two thirds of the makespan. Times outside a trajectory
        show the robot at its first or last sample.

    Raises
    ------
    ValueError
        If the suffix of ``output`` is not supported or a time is not finite.
    """
    output = Path(output)
    figure_format = _figure_format(output)

    trajectories = _plan_trajectories(plan)
    makespan = _plan_makespan(plan, trajectories)
    if times is None:
        times = [0.0, makespan / 3.0, 2.0 * makespan / 3.0]
    for time in times:
        if not math.isfinite(float(time)):
            raise ValueError(f"times: {time} is not a finite time in seconds")
    snapshot_times = sorted({float(time) for time in times})

    robots = {robot.name: (index, robot) for index, robot in enumerate(scene.robots)}
    colours = _robot_colours(scene, trajectories)
    assignments: dict[str, list[str]] = {name: list(sequence) for name, sequence in
                                         (plan.get("assignments") or {}).items()}

    bounds = _scene_bounds(scene)
    for t, x, y, _ in trajectories.values():
        # A plan that leaves the free space is still shown whole.
        bounds = (min(bounds[0], float(x.min())), min(bounds[1], float(y.min())),
                  max(bounds[2], float(x.max())), max(bounds[3], float(y.max())))
    fig, ax = _new_figure(bounds, extra_width=2.2)

    _draw_room(ax, scene)
    _draw_objects(ax, scene, present=None, label_objects=True)
    _set_view(ax, bounds)

    for name, (t, x, y, _) in trajectories.items():
        ax.plot(x, y, color=colours[name], linewidth=1.1, alpha=0.85, zorder=_Z_TRAJECTORY)

    for name, arrays in trajectories.items():
        radius = robots[name][1].radius if name in robots else 0.0
        if radius <= 0.0:
            continue
        for (x, y, yaw), pose_times in _group_snapshots(arrays, snapshot_times):
            _draw_robot(ax, x, y, yaw, radius, colours[name], alpha=0.22)
            label = ", ".join(f"{time:.1f}" for time in pose_times) + " s"
            ax.annotate(label, (x + radius * math.sqrt(0.5), y + radius * math.sqrt(0.5)),
                        xytext=(1, 1), textcoords="offset points", fontsize=6.5, color=colours[name],
                        bbox=_LABEL_BOX, zorder=_Z_TEXT)

    _draw_pick_order(ax, scene, plan, assignments, trajectories, colours)

    handles = []
    for name in dict.fromkeys([*robots, *trajectories, *assignments]):
        removed = len(assignments.get(name, []))
        handles.append(Line2D([], [], color=colours.get(name, "black"), linewidth=2.0, marker="o",
                              markersize=6, markerfacecolor=to_rgba(colours.get(name, "black"), 0.35),
                              label=f"{name}: {_plural(removed, 'object')}"))
    _add_height_colorbar(fig, ax, scene)
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, title="robots", title_fontsize=8,
               frameon=False)

    task = plan.get("task_planner", "?")
    motion = plan.get("motion_planner", "?")
    lookahead = {True: ", lookahead", False: ", no lookahead"}.get(plan.get("lookahead"), "")
    ax.set_title(f"{scene.name}\ntask {task}{lookahead}, motion {motion}, makespan {makespan:.2f} s", fontsize=10)
    _save(fig, output, figure_format)


def _draw_pick_order(ax: Axes, scene: Scene, plan: Mapping[str, Any], assignments: Mapping[str, list[str]],
                     trajectories: Mapping[str, tuple[np.ndarray, ...]], colours: Mapping[str, str]) -> None:
    """``robot:k`` beside each assigned object and a marker at each pick pose."""
    objects = {scene_object.name: scene_object for scene_object in scene.objects}
    for robot_name, sequence in assignments.items():
        for pick_index, object_name in enumerate(sequence, start=1):
            scene_object = objects.get(object_name)
            if scene_object is None:
                continue
            # Just above the object's footprint, so its name inside stays readable.
            top = float(scene_object.corners()[:, 1].max())
            ax.annotate(f"{robot_name}:{pick_index}", (scene_object.x, top), xytext=(0, 1.5),
                        textcoords="offset points", ha="center", va="bottom", fontsize=6.5, fontweight="bold",
                        color=colours.get(robot_name, "black"), bbox=_LABEL_BOX, zorder=_Z_TEXT,
                        clip_on=True)

    events = plan.get("events") or []
    stand_x: dict[str, list[float]] = {}
    stand_y: dict[str, list[float]] = {}
    for event in events:
        if not isinstance(event, Mapping) or event.get("kind") != "pick":
            continue
        robot_name = event.get("robot")
        arrays = trajectories.get(robot_name)
        scene_object = objects.get(event.get("object"))
        try:
            middle = 0.5 * (float(event["start"]) + float(event["end"]))
        except (KeyError, TypeError, ValueError):
            continue
        if arrays is None or not math.isfinite(middle):
            continue
        x, y, _ = _pose_at(arrays, middle)
        stand_x.setdefault(robot_name, []).append(x)
        stand_y.setdefault(robot_name, []).append(y)
        if scene_object is not None:
            ax.plot([x, scene_object.x], [y, scene_object.y], color=colours.get(robot_name, "black"),
                    linewidth=0.7, linestyle=":", zorder=_Z_MARKER)
    for robot_name, xs in stand_x.items():
        ax.plot(xs, stand_y[robot_name], linestyle="none", marker="X", markersize=6,
                color=colours.get(robot_name, "black"), markeredgecolor="white", markeredgewidth=0.6,
                zorder=_Z_MARKER)
