"""Figures of scenes and plans, drawn with matplotlib's Figure API (no pyplot).

:func:`draw_scene` draws a scene into any matplotlib ``Axes``;
:func:`plot_scene` and :func:`plot_plan` write a finished figure to a file whose
suffix picks the format: ``.png`` (raster, 170 dpi), ``.pdf`` (vector, fonts
embedded as TrueType so papers accept them) or ``.svg``. Lengths on the axes are
in metres, times in the labels in seconds.

Three more views of a plan: :func:`plot_spacetime` (each robot's distance from the
exit against time, and when robots share the exit), :func:`plot_profiles` (speed
and acceleration against time, computed as the validator does, with the limits),
and :func:`animate_plan` (a GIF, or an MP4 when ffmpeg is installed).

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
from typing import TYPE_CHECKING, Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Colormap, ListedColormap, Normalize, to_hex, to_rgb, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle

from mrcr_ompl.scene import Scene

if TYPE_CHECKING:  # annotations only
    from matplotlib.artist import Artist
    from matplotlib.text import Text
    from matplotlib.typing import RcKeyType

#: Output formats by file suffix.
FIGURE_FORMATS: dict[str, str] = {".png": "png", ".pdf": "pdf", ".svg": "svg"}

#: Resolution of raster (PNG) figures, in dots per inch.
PNG_DPI = 170

# Settings that hold only while a figure is written: TrueType (Type 42) fonts in
# PDF/PS, because Type 3 bitmaps-as-programs are refused by many paper systems.
_SAVE_RC: dict[RcKeyType, Any] = {"pdf.fonttype": 42, "ps.fonttype": 42, "svg.hashsalt": "mrcr-ompl"}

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
                alpha: float = 0.45, name: str | None = None) -> tuple[Circle, Line2D, Text | None]:
    """A disc robot at (x, y) (m) with a tick from its centre to the rim along ``yaw``.
    Returns the disc, the tick and the name's label (None without a name)."""
    disc = Circle((x, y), radius, facecolor=to_rgba(colour, alpha), edgecolor=colour, linewidth=1.2,
                  zorder=_Z_ROBOT)
    ax.add_patch(disc)
    tick = Line2D([x, x + radius * math.cos(yaw)], [y, y + radius * math.sin(yaw)], color=colour,
                  linewidth=1.6, solid_capstyle="round", zorder=_Z_ROBOT)
    ax.add_line(tick)
    label = None
    if name is not None:
        # Behind the heading tick, so the two do not overlap.
        label = ax.text(x - 0.45 * radius * math.cos(yaw), y - 0.45 * radius * math.sin(yaw), name, ha="center",
                        va="center", fontsize=7, fontweight="bold", color="black", zorder=_Z_TEXT)
    return disc, tick, label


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
        The scene.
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
        A parsed ``mrcr-plan/1`` document. It is drawn, not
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
    for _t, x_samples, y_samples, _ in trajectories.values():
        # A plan that leaves the free space is still shown whole.
        bounds = (min(bounds[0], float(x_samples.min())), min(bounds[1], float(y_samples.min())),
                  max(bounds[2], float(x_samples.max())), max(bounds[3], float(y_samples.max())))
    fig, ax = _new_figure(bounds, extra_width=2.2)

    _draw_room(ax, scene)
    _draw_objects(ax, scene, present=None, label_objects=True)
    _set_view(ax, bounds)

    for name, (_t, x_samples, y_samples, _) in trajectories.items():
        ax.plot(x_samples, y_samples, color=colours[name], linewidth=1.1, alpha=0.85, zorder=_Z_TRAJECTORY)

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
    lookahead_labels: dict[bool | None, str] = {True: ", lookahead", False: ", no lookahead"}
    lookahead = lookahead_labels.get(plan.get("lookahead"), "")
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
        # Unchecked JSON values: a robot without a trajectory is skipped below, an object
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
        x, y, _ = _pose_at(arrays, middle)
        stand_x.setdefault(event_robot, []).append(x)
        stand_y.setdefault(event_robot, []).append(y)
        if scene_object is not None:
            ax.plot([x, scene_object.x], [y, scene_object.y], color=colours.get(event_robot, "black"),
                    linewidth=0.7, linestyle=":", zorder=_Z_MARKER)
    for robot_name, xs in stand_x.items():
        ax.plot(xs, stand_y[robot_name], linestyle="none", marker="X", markersize=6,
                color=colours.get(robot_name, "black"), markeredgecolor="white", markeredgewidth=0.6,
                zorder=_Z_MARKER)


# -- plan events ------------------------------------------------------------------

@dataclass(frozen=True)
class _Event:
    """A pick or drop event of a plan: who, what, and from when to when (s)."""

    robot: str
    kind: str
    object: str
    start: float
    end: float

    @property
    def middle(self) -> float:
        return 0.5 * (self.start + self.end)


def _plan_events(plan: Mapping[str, Any]) -> list[_Event]:
    """The plan's well-formed pick and drop events, ordered by start time; any
    other entry is left out."""
    events = []
    for entry in plan.get("events") or []:
        if not isinstance(entry, Mapping) or entry.get("kind") not in ("pick", "drop"):
            continue
        try:
            start, end = float(entry["start"]), float(entry["end"])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(start) and math.isfinite(end):
            events.append(_Event(str(entry.get("robot")), entry["kind"], str(entry.get("object")), start, end))
    return sorted(events, key=lambda event: event.start)


def _plan_title(scene: Scene, plan: Mapping[str, Any], makespan: float) -> str:
    """"scene: task dp, motion vg, makespan 97.90 s", for figure titles."""
    return (f"{scene.name}: task {plan.get('task_planner', '?')}, motion {plan.get('motion_planner', '?')}, "
            f"makespan {makespan:.2f} s")


def _sample_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in ``mask`` as (first, last) sample indices, inclusive."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(first), int(past_last) - 1) for first, past_last in zip(edges[0::2], edges[1::2])]


# -- space-time figure ----------------------------------------------------------------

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
    """

    intervals: dict[str, list[tuple[float, float]]]
    shared: list[tuple[float, float]]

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
    for first, last in _sample_runs(inside):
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


def plot_spacetime(scene: Scene, plan: dict, output: str | Path) -> ExitOccupancy:
    """Write a space-time figure of a plan to ``output``: who uses the exit when.

    The upper panel plots, against time in seconds, each robot's signed distance
    in metres from the exit gap's centre along the exit wall's inward normal:
    positive inside the room, negative in the depot, so every pass through the
    exit is a crossing of the zero line (the wall). The band of half the gap
    width either side of the wall is shaded. Pick events are filled markers and
    drop events open markers, each at the middle of the event and labelled with
    the object's name. The lower panel is a timeline of when each robot is
    inside the *exit band*, the square of side ``exit.width`` centred on the
    gap (within half the gap width of its centre both along the wall and
    across it); a last row and grey spans mark the times two or more robots
    are inside it at once.

    Parameters
    ----------
    scene : Scene
        The scene the plan solves.
    plan : dict
        A parsed ``mrcr-plan/1`` document; drawn, not checked.
        Broken trajectories and events are left out.
    output : str or Path
        The file to write; its suffix picks the format (``.png``, ``.pdf``, ``.svg``).

    Returns
    -------
    ExitOccupancy
        The exit band intervals the figure shows.

    Raises
    ------
    ValueError
        If the suffix of ``output`` is not supported (checked before drawing).
    """
    output = Path(output)
    figure_format = _figure_format(output)
    trajectories = _plan_trajectories(plan)
    colours = _robot_colours(scene, trajectories)
    events = _plan_events(plan)
    makespan = _plan_makespan(plan, trajectories)
    centre, along, inward = exit_frame(scene)
    half_width = 0.5 * scene.exit.width

    distances: dict[str, np.ndarray] = {}
    intervals: dict[str, list[tuple[float, float]]] = {}
    for name, (t, x, y, _) in trajectories.items():
        offset = np.column_stack([x, y]) - centre
        distances[name] = offset @ inward
        intervals[name] = _exit_band_intervals(t, distances[name], offset @ along, half_width)
    occupancy = ExitOccupancy(intervals, _shared_intervals(intervals.values()))

    names = list(trajectories)
    fig = Figure(figsize=(10.0, 5.8), layout="constrained")
    path_ax, band_ax = fig.subplots(2, 1, sharex=True,
                                    gridspec_kw={"height_ratios": [4.0, max(1.0, 0.3 * (len(names) + 1))]})

    # Room above the wall, depot below it, as in the scene figure.
    path_ax.axhspan(-half_width, half_width, facecolor="#fbe3c4", edgecolor="none", zorder=0)
    path_ax.axhline(0.0, color=_WALL_COLOUR, linewidth=1.6, zorder=1)
    for start, end in occupancy.shared:
        for ax in (path_ax, band_ax):
            ax.axvspan(start, end, facecolor="#000000", alpha=0.12, edgecolor="none", zorder=0)

    for name, (t, *_rest) in trajectories.items():
        path_ax.plot(t, distances[name], color=colours[name], linewidth=1.3, zorder=_Z_TRAJECTORY)
    placed: list[tuple[str, float, float, int]] = []  # (kind, time, distance, stack level) of labels
    for event in events:
        arrays = trajectories.get(event.robot)
        if arrays is None:
            continue
        t, *_rest = arrays
        distance = float(np.interp(event.middle, t, distances[event.robot]))
        colour = colours.get(event.robot, "black")
        path_ax.plot([event.middle], [distance], linestyle="none", marker="o", markersize=6,
                     markerfacecolor=colour if event.kind == "pick" else "white", markeredgecolor=colour,
                     markeredgewidth=1.4, zorder=_Z_MARKER)
        # Picks are labelled above their marker, drops below, so the two of one
        # object never sit on top of each other; labels that would collide with
        # an earlier one (robots dropping side by side) move one line further out.
        level = 1 + max([other_level for kind, time, other_distance, other_level in placed
                         if kind == event.kind and abs(time - event.middle) < 0.03 * makespan
                         and abs(other_distance - distance) < 0.3], default=-1)
        placed.append((event.kind, event.middle, distance, level))
        offset = 6 + 9 * level
        path_ax.annotate(event.object, (event.middle, distance),
                         xytext=(0, offset if event.kind == "pick" else -offset), textcoords="offset points",
                         ha="center", va="bottom" if event.kind == "pick" else "top", fontsize=6.5, color=colour,
                         bbox=_LABEL_BOX, zorder=_Z_TEXT)

    all_distances = np.concatenate([*distances.values(), [-half_width, half_width]])
    low, high = float(all_distances.min()), float(all_distances.max())
    # Room for the labels: picks above the highest marker, drops (maybe stacked) below the lowest.
    span = high - low
    path_ax.set_ylim(low - (0.10 + 0.045 * max((level for *_, level in placed), default=0)) * span,
                     high + 0.09 * span)
    path_ax.set_xlim(0.0, max(makespan, 1e-6))
    path_ax.set_ylabel("distance from exit, into room [m]")
    path_ax.set_title(_plan_title(scene, plan, makespan), fontsize=10)
    for text, y_fraction, vertical in (("room", 1.0, "top"), ("depot", 0.0, "bottom")):
        path_ax.text(0.995, y_fraction, text, transform=path_ax.transAxes, ha="right", va=vertical, fontsize=7,
                     fontstyle="italic", color=_DEPOT_EDGE, bbox=_LABEL_BOX)

    rows = [*names, "2+ robots"]
    for row, name in enumerate(rows):
        spans = occupancy.shared if row == len(names) else intervals[name]
        colour = _WALL_COLOUR if row == len(names) else colours[name]
        band_ax.broken_barh([(start, max(end - start, 1e-9)) for start, end in spans], (row - 0.35, 0.7),
                            facecolors=colour, edgecolors=colour, linewidth=0.5)
    band_ax.set_yticks(range(len(rows)), rows, fontsize=7)
    band_ax.set_ylim(len(rows) - 0.5, -0.5)
    band_ax.set_ylabel("in exit band", fontsize=8)
    band_ax.set_xlabel("time [s]")
    for ax in (path_ax, band_ax):
        ax.tick_params(labelsize=8)
        ax.grid(axis="x", color="#dddddd", linewidth=0.6)
        ax.set_axisbelow(True)

    handles: list[Artist] = [Line2D([], [], color=colours[name], linewidth=2.0, label=name) for name in names]
    handles += [
        Line2D([], [], linestyle="none", marker="o", color="black", label="pick (filled)"),
        Line2D([], [], linestyle="none", marker="o", markerfacecolor="white", color="black", label="drop (open)"),
        Rectangle((0, 0), 1, 1, facecolor="#fbe3c4", label=f"exit band (±{half_width:.2f} m)"),
        Line2D([], [], color=_WALL_COLOUR, linewidth=1.6, label="exit wall"),
        Rectangle((0, 0), 1, 1, facecolor="#000000", alpha=0.12,
                  label=f"exit shared ({occupancy.shared_time:.1f} s)"),
    ]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False)
    _save(fig, output, figure_format)
    return occupancy


# -- speed and acceleration profiles --------------------------------------------------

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


def _peak(values: np.ndarray) -> float:
    """The largest finite value, 0 if there is none."""
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else 0.0


def _limit_line_styles(limits: Mapping[str, float]) -> dict[str, tuple[float, tuple[float, float]]]:
    """Dash patterns for limit lines: robots that share a limit value get
    interleaved dashes, so each colour shows on the one line they share."""
    dash = 5.0
    by_value: dict[float, list[str]] = {}
    for name, value in limits.items():
        by_value.setdefault(round(value, 9), []).append(name)
    styles = {}
    for names in by_value.values():
        for position, name in enumerate(names):
            styles[name] = (position * dash, (dash, (len(names) - 1) * dash + 0.001))
    return styles


def plot_profiles(scene: Scene, plan: dict, output: str | Path) -> dict[str, ProfilePeaks]:
    """Write a figure of each robot's speed and acceleration against time.

    Two panels share the time axis (s): speed |v| in m/s over each sample
    interval and acceleration |a| in m/s^2 at each interior sample, both
    computed from the samples as the validator does (see
    :func:`kinematic_profiles`). Each robot's ``max_speed`` and ``max_accel``
    are dashed horizontal lines in its colour, and the legend gives the peak as
    a fraction of the limit ("r1: peak 0.994 of limit").

    Parameters
    ----------
    scene : Scene
        The scene the plan solves (for the limits).
    plan : dict
        A parsed ``mrcr-plan/1`` document; drawn, not checked.
    output : str or Path
        The file to write; its suffix picks the format (``.png``, ``.pdf``, ``.svg``).

    Returns
    -------
    dict of str to ProfilePeaks
        Each plotted robot's peaks and limits.

    Raises
    ------
    ValueError
        If the suffix of ``output`` is not supported (checked before drawing).
    """
    output = Path(output)
    figure_format = _figure_format(output)
    trajectories = _plan_trajectories(plan)
    colours = _robot_colours(scene, trajectories)
    robots = {robot.name: robot for robot in scene.robots}
    makespan = _plan_makespan(plan, trajectories)

    fig = Figure(figsize=(10.0, 5.8), layout="constrained")
    speed_ax, accel_ax = fig.subplots(2, 1, sharex=True)
    peaks: dict[str, ProfilePeaks] = {}
    speed_limits: dict[str, float] = {}
    accel_limits: dict[str, float] = {}
    for name, (t, x, y, _) in trajectories.items():
        speed_times, speed, accel_times, accel = kinematic_profiles(t, x, y)
        robot = robots.get(name)
        peaks[name] = ProfilePeaks(_peak(speed), _peak(accel), robot.max_speed if robot else None,
                                   robot.max_accel if robot else None)
        if robot is not None:
            speed_limits[name], accel_limits[name] = robot.max_speed, robot.max_accel
        speed_ax.plot(speed_times, speed, color=colours[name], linewidth=0.9,
                      label=_peak_label(name, peaks[name].peak_speed, peaks[name].speed_ratio, "m/s"))
        accel_ax.plot(accel_times, accel, color=colours[name], linewidth=0.7,
                      label=_peak_label(name, peaks[name].peak_accel, peaks[name].accel_ratio, "m/s²"))

    for ax, limits in ((speed_ax, speed_limits), (accel_ax, accel_limits)):
        for name, style in _limit_line_styles(limits).items():
            # Over the data: plans often run at their limits, and the line must still show.
            ax.axhline(limits[name], color=colours[name], linewidth=1.1, linestyle=style, zorder=3)
        if limits:
            ax.plot([], [], color="#606060", linewidth=1.2, linestyle=(0, (5.0, 5.0)), label="limit (dashed)")
        # Room above the highest limit or peak, so the dashed lines are not on the frame.
        top = max([*limits.values(), *(ax.get_ylim()[1:])], default=1.0)
        ax.set_ylim(0.0, 1.08 * top)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8, frameon=False)
        ax.tick_params(labelsize=8)
        ax.grid(color="#e4e4e4", linewidth=0.6)
        ax.set_axisbelow(True)
    speed_ax.set_ylabel("speed |v| [m/s]")
    accel_ax.set_ylabel("acceleration |a| [m/s²]")
    accel_ax.set_xlabel("time [s]")
    accel_ax.set_xlim(0.0, max(makespan, 1e-6))
    speed_ax.set_title(_plan_title(scene, plan, makespan), fontsize=10)
    _save(fig, output, figure_format)
    return peaks


def _peak_label(name: str, peak: float, ratio: float | None, unit: str) -> str:
    """Legend text: "r1: peak 0.994 of limit", or the value for a robot without one.
    Three decimals, so a peak just within the validator's slack shows as above 1."""
    return f"{name}: peak {ratio:.3f} of limit" if ratio is not None else f"{name}: peak {peak:.3g} {unit}"


# -- animation ----------------------------------------------------------------------

#: Animation formats by file suffix.
ANIMATION_FORMATS: dict[str, str] = {".gif": "pillow", ".mp4": "ffmpeg"}

#: Resolution of animation frames, in dots per inch.
ANIMATION_DPI = 100

# How much of each robot's past path trails behind it, in plan seconds.
_TRAIL_SECONDS = 6.0


class _MovieCanvas(FigureCanvasAgg):
    """The Agg canvas, for writing animations. FuncAnimation asks for an idle
    redraw after each frame, for screens; the movie writer renders every frame
    itself when it grabs it, so that redraw would only double the work."""

    def draw_idle(self, *args: Any, **kwargs: Any) -> None:
        pass


@dataclass(frozen=True)
class AnimationSummary:
    """What :func:`animate_plan` wrote.

    Attributes
    ----------
    frames : int
        Number of frames.
    fps : float
        Frames per second of playback.
    speedup : float
        Plan seconds per second of playback.
    """

    frames: int
    fps: float
    speedup: float

    @property
    def duration(self) -> float:
        """Playback time in seconds."""
        return self.frames / self.fps


def _animation_writer_name(output: Path) -> str:
    """The matplotlib writer for ``output``'s suffix; ValueError for another
    suffix, or for ``.mp4`` when ffmpeg is not installed."""
    from matplotlib import animation

    suffix = output.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        shown = repr(output.suffix) if output.suffix else "no suffix"
        raise ValueError(f"{output}: cannot write an animation with {shown}; use one of "
                         f"{', '.join(ANIMATION_FORMATS)}")
    writer = ANIMATION_FORMATS[suffix]
    if not animation.writers.is_available(writer):
        raise ValueError(f"{output}: writing {suffix} needs ffmpeg, which is missing (not on PATH "
                         f"or animation.ffmpeg_path); install ffmpeg or write a .gif")
    return writer


def _frame_times(makespan: float, fps: float, speedup: float | None, max_frames: int) -> tuple[np.ndarray, float]:
    """Frame times (s of plan time) from 0 to the makespan inclusive, and the speedup.

    By default the speedup is the smallest multiple of 0.1 (at least 1, real
    time) that fits the plan into ``max_frames``: frames are ``speedup / fps``
    plan seconds apart and the last one shows the makespan.
    """
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: {fps} is not a positive number of frames per second")
    if max_frames < 2:
        raise ValueError(f"max_frames: {max_frames} is fewer than 2")
    if speedup is None:
        needed = makespan * fps / (max_frames - 1)
        speedup = max(1.0, math.ceil(needed * 10.0 - 1e-9) / 10.0)
    elif not (math.isfinite(speedup) and speedup > 0):
        raise ValueError(f"speedup: {speedup} is not a positive factor")
    step = speedup / fps
    count = math.ceil(makespan / step - 1e-9) + 1
    if count > max_frames:
        raise ValueError(f"speedup: {speedup:g} needs {count} frames at {fps:g} fps for the "
                         f"{makespan:.1f} s plan, more than max_frames {max_frames}")
    return np.minimum(np.arange(count) * step, makespan), float(speedup)


def _movie_figure(bounds: tuple[float, float, float, float]) -> tuple[Figure, Axes]:
    """A figure for animation frames with the axes placed by hand, sized to the
    scene's aspect. No layout engine: it would redo the layout for every frame
    (and nudge the axes whenever the clock's text changes width)."""
    xmin, ymin, xmax, ymax = bounds
    aspect = (xmax - xmin) / max(ymax - ymin, 1e-9)
    left, right, bottom, top = 0.55, 0.15, 0.45, 0.75  # margins, in inches
    plot_height = 4.6
    plot_width = min(max(plot_height * aspect, 3.4), 9.0)
    width, height = left + plot_width + right, bottom + plot_height + top
    fig = Figure(figsize=(width, height))
    _MovieCanvas(fig)
    ax = fig.add_axes((left / width, bottom / height, plot_width / width, plot_height / height))
    return fig, ax


def _carried_rectangle(x: float, y: float, yaw: float, radius: float, length: float,
                       width: float) -> np.ndarray:
    """Corners (m) of a carried object drawn on the disc: scaled to fit in front of
    the centre, its long side across the heading."""
    scale = min(1.0, 0.9 * radius / max(length, width, 1e-9))
    across, depth = scale * max(length, width), scale * min(length, width)
    forward = np.array([math.cos(yaw), math.sin(yaw)])
    sideways = np.array([-forward[1], forward[0]])
    middle = np.array([x, y]) + (0.12 * radius + 0.5 * depth) * forward
    return np.array([middle + sign_f * 0.5 * depth * forward + sign_s * 0.5 * across * sideways
                     for sign_f, sign_s in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def animate_plan(scene: Scene, plan: dict, output: str | Path, *, fps: float = 10, speedup: float | None = None,
                 max_frames: int = 300) -> AnimationSummary:
    """Write an animation of a plan (GIF, or MP4 when ffmpeg is installed).

    Each frame shows the scene at one time: objects still in the world (until
    the end of their pick event) filled, removed ones as faint dotted outlines;
    the robots as discs with a heading tick, their names and a short trail of
    where they just were; a robot carrying an object (from the end of its pick
    to the end of its drop) shows it as a small rectangle on its disc. The
    title is the clock: plan time, makespan, speedup and objects removed.

    Parameters
    ----------
    scene : Scene
        The scene the plan solves.
    plan : dict
        A parsed ``mrcr-plan/1`` document; drawn, not checked.
        Robots the scene does not know are left out (their size is unknown).
    output : str or Path
        The file to write: ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg).
    fps : float, optional
        Frames per second of playback (default 10).
    speedup : float, optional
        Plan seconds shown per second of playback. The default is the smallest
        multiple of 0.1, at least 1, that fits the whole plan into ``max_frames``.
    max_frames : int, optional
        Most frames to write (default 300).

    Returns
    -------
    AnimationSummary
        The number of frames, the fps and the speedup used.

    Raises
    ------
    ValueError
        If the suffix is neither ``.gif`` nor ``.mp4``, ``.mp4`` is asked for
        without ffmpeg, an argument is out of range, or ``speedup`` needs more
        than ``max_frames`` frames. All are checked before drawing.
    """
    from matplotlib import animation

    output = Path(output)
    writer_name = _animation_writer_name(output)
    trajectories = _plan_trajectories(plan)
    makespan = _plan_makespan(plan, trajectories)
    times, speedup = _frame_times(makespan, fps, speedup, max_frames)
    events = _plan_events(plan)
    colours = _robot_colours(scene, trajectories)
    objects = {scene_object.name: scene_object for scene_object in scene.objects}
    robots = [robot for robot in scene.robots if robot.name in trajectories]

    removed_at = {name: math.inf for name in objects}  # pick end: the object leaves the world
    carried: dict[str, list[tuple[float, float, str]]] = {robot.name: [] for robot in robots}
    for event in events:
        if event.kind == "pick" and event.object in objects:
            removed_at[event.object] = min(removed_at[event.object], event.end)
    for event in events:
        if event.kind == "pick" and event.robot in carried and event.object in objects:
            drops = [other.end for other in events if other.kind == "drop" and other.robot == event.robot
                     and other.object == event.object and other.end >= event.end]
            carried[event.robot].append((event.end, min(drops, default=makespan), event.object))

    bounds = _scene_bounds(scene)
    fig, ax = _movie_figure(bounds)
    _draw_room(ax, scene)
    _draw_objects(ax, scene, present=set(), label_objects=False)
    first_patch, first_text = len(ax.patches), len(ax.texts)
    _draw_objects(ax, scene, present=None, label_objects=True)
    object_artists: dict[str, list[Artist]] = {scene_object.name: [ax.patches[first_patch + index]]
                                               for index, scene_object in enumerate(scene.objects)}
    for index, scene_object in enumerate(scene.objects):
        object_artists[scene_object.name].append(ax.texts[first_text + index])
    _set_view(ax, bounds)

    colormap, norm = _height_colormap(), _height_norm(scene)
    robot_artists = []
    for robot in robots:
        t, x, y, yaw = trajectories[robot.name]
        colour = colours[robot.name]
        trail = ax.add_line(Line2D([], [], color=colour, linewidth=1.0, alpha=0.6, zorder=_Z_TRAJECTORY))
        disc, tick, label = _draw_robot(ax, x[0], y[0], yaw[0], robot.radius, colour, alpha=0.45, name=robot.name)
        assert label is not None  # drawn: the robot was given a name
        load = Polygon(np.zeros((4, 2)), closed=True, edgecolor="black", linewidth=0.6, zorder=_Z_MARKER,
                       visible=False)
        ax.add_patch(load)
        poses = (np.interp(times, t, x), np.interp(times, t, y), np.interp(times, t, yaw))
        robot_artists.append((robot, poses, trail, disc, tick, label, load))
    ax.set_title(" ", fontsize=8, loc="left", family="monospace")
    fig.suptitle(f"{scene.name}\ntask {plan.get('task_planner', '?')}, motion {plan.get('motion_planner', '?')}, "
                 f"makespan {makespan:.2f} s", fontsize=9, y=1.0 - 0.06 / fig.get_figheight(), va="top")

    def draw_frame(frame: int) -> None:
        now = float(times[frame])
        for name, (patch, text) in object_artists.items():
            present = now < removed_at[name]
            patch.set_visible(present)
            text.set_visible(present)
        for robot, (xs, ys, yaws), trail, disc, tick, label, load in robot_artists:
            x, y, yaw, radius = float(xs[frame]), float(ys[frame]), float(yaws[frame]), robot.radius
            t, x_samples, y_samples, _ = trajectories[robot.name]
            first, last = np.searchsorted(t, [now - _TRAIL_SECONDS, now])
            trail.set_data(np.append(x_samples[first:last], x), np.append(y_samples[first:last], y))
            disc.set_center((x, y))
            tick.set_data([x, x + radius * math.cos(yaw)], [y, y + radius * math.sin(yaw)])
            label.set_position((x - 0.45 * radius * math.cos(yaw), y - 0.45 * radius * math.sin(yaw)))
            held = [name for start, end, name in carried[robot.name] if start <= now < end]
            load.set_visible(bool(held))
            if held:
                scene_object = objects[held[0]]
                load.set_xy(_carried_rectangle(x, y, yaw, radius, scene_object.length, scene_object.width))
                load.set_facecolor(colormap(norm(scene_object.height)))
        gone = sum(now >= removed for removed in removed_at.values())
        ax.set_title(f"t = {now:5.1f} s of {makespan:.1f} s, {speedup:g}x, {gone}/{len(objects)} picked",
                     fontsize=8, loc="left", family="monospace")

    movie = animation.FuncAnimation(fig, draw_frame, frames=len(times), init_func=lambda: None, repeat=False,
                                    cache_frame_data=False)
    # matplotlib's stubs type fps as int; its writers take any positive number (Pillow 1000 / fps ms
    # a frame, ffmpeg -framerate str(fps)) and matplotlib itself hands them floats.
    writer = (animation.PillowWriter(fps=fps)  # type: ignore[arg-type]  # stub says int, a float fps works
              if writer_name == "pillow"
              else animation.FFMpegWriter(fps=fps,  # type: ignore[arg-type]  # stub says int, a float fps works
                                          metadata={"comment": "mrcr-ompl (matplotlib)"}))
    with _atomic_output(output) as temporary, mpl.rc_context(_SAVE_RC):
        movie.save(temporary, writer=writer, dpi=ANIMATION_DPI)
    return AnimationSummary(frames=len(times), fps=float(fps), speedup=speedup)
