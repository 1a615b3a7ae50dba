"""Animations of a plan: a GIF (Pillow), or an MP4 when ffmpeg is installed.

Frames are rendered by blitting: the scene (walls, depot, objects still in the
world, their names) is drawn once into a background image, and each frame
restores it and draws only what moves (robots, trails, carried objects, the
clock). The background is drawn again only when an object leaves the world.
"""

from __future__ import annotations

import logging
import math
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle

from mrcr_ompl.plot.labels import display_box, place_labels
from mrcr_ompl.plot.output import SAVE_RC, atomic_output
from mrcr_ompl.plot.plan_data import (
    PlanLike,
    plan_document,
    plan_events,
    plan_makespan,
    plan_trajectories,
    plural,
    robot_colours,
)
from mrcr_ompl.plot.scenery import (
    ABSENT_EDGE,
    Z_MARKER,
    Z_TRAJECTORY,
    draw_objects,
    draw_robot,
    draw_room,
    height_colormap,
    height_norm,
    label_depot,
    object_label_requests,
    scene_bounds,
    set_view,
)
from mrcr_ompl.plot.style import STYLES, FigureStyle, drawing_style, get_style
from mrcr_ompl.scene import Scene

if TYPE_CHECKING:  # annotations only
    from matplotlib.animation import FuncAnimation
    from matplotlib.artist import Artist
    from matplotlib.text import Text

_LOGGER = logging.getLogger(__name__)

#: Animation formats by file suffix.
ANIMATION_FORMATS: dict[str, str] = {".gif": "pillow", ".mp4": "ffmpeg"}

#: Resolution of animation frames by default, in dots per inch: with the
#: 12.8 x 7.2 in frame, 1280 x 720 pixels.
ANIMATION_DPI = 100

#: Most frames an animation has by default.
DEFAULT_MAX_FRAMES = 300

#: The frame's size in inches; pixels are this times the dpi.
FRAME_INCHES = (12.8, 7.2)

# How much of each robot's past path trails behind it, in plan seconds.
_TRAIL_SECONDS = 6.0


@dataclass(frozen=True)
class AnimationSummary:
    """What :func:`animate_plan` drew.

    Attributes
    ----------
    frames : int
        Number of frames.
    fps : float
        Frames per second of playback.
    speedup : float
        Plan seconds per second of playback.
    size : (int, int)
        Frame width and height in pixels (0, 0 when no file was written).
    figure : matplotlib.figure.Figure or None
        The figure drawn into.
    animation : matplotlib.animation.FuncAnimation or None
        For a caller's Axes and no file: the animation, to show or save; keep a
        reference to it while it plays.
    """

    frames: int
    fps: float
    speedup: float
    size: tuple[int, int] = (0, 0)
    figure: Figure | None = field(default=None, compare=False, repr=False)
    animation: FuncAnimation | None = field(default=None, compare=False, repr=False)

    @property
    def duration(self) -> float:
        """Playback time in seconds."""
        return self.frames / self.fps


def _ffmpeg() -> str | None:
    """The ffmpeg program matplotlib would use, if it is installed."""
    return shutil.which(str(mpl.rcParams["animation.ffmpeg_path"]))


def _animation_writer_name(output: Path) -> str:
    """The writer for ``output``'s suffix; ValueError for another suffix, or for
    ``.mp4`` when ffmpeg is not installed."""
    suffix = output.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        shown = repr(output.suffix) if output.suffix else "no suffix"
        raise ValueError(f"{output}: cannot write an animation with {shown}; use one of "
                         f"{', '.join(ANIMATION_FORMATS)}")
    writer = ANIMATION_FORMATS[suffix]
    if writer == "ffmpeg" and _ffmpeg() is None:
        raise ValueError(f"{output}: writing {suffix} needs ffmpeg, which is missing (not on PATH "
                         f"or animation.ffmpeg_path); install ffmpeg or write a .gif")
    return writer


def _frame_times(makespan: float, fps: float, speedup: float | None, max_frames: int) -> tuple[np.ndarray, float]:
    """Frame times (s of plan time) from 0 to the makespan inclusive, and the speedup.

    By default the speedup is the smallest multiple of 0.1 (at least 1, real
    time) that fits the plan into ``max_frames``: frames are ``speedup / fps``
    plan seconds apart and the last one shows the makespan.
    """
    if not (math.isfinite(fps) and 0 < fps <= 100):
        raise ValueError(f"fps: {fps} is not a frame rate between 0 and 100 frames per second")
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


class _PlanMovie:
    """The artists of an animated plan in one Axes, and how they change with time.

    Static artists (room, objects, their names) are drawn normally; the moving
    ones are returned by :meth:`update` so a blitting loop can draw just them.
    """

    def __init__(self, ax: Axes, scene: Scene, document: Any, style: FigureStyle, info_ax: Axes | None,
                 font_scale: float) -> None:
        self.ax, self.scene, self.info_ax = ax, scene, info_ax
        trajectories = plan_trajectories(document)
        self.trajectories = trajectories
        self.makespan = plan_makespan(document, trajectories)
        events = plan_events(document)
        colours = robot_colours(scene, trajectories)
        self.objects = {scene_object.name: scene_object for scene_object in scene.objects}
        self.robots = [robot for robot in scene.robots if robot.name in trajectories]
        self.removed_at = {name: math.inf for name in self.objects}  # pick end: the object leaves the world
        self.carried: dict[str, list[tuple[float, float, str]]] = {robot.name: [] for robot in self.robots}
        for event in events:
            if event.kind == "pick" and event.object in self.objects:
                self.removed_at[event.object] = min(self.removed_at[event.object], event.end)
        for event in events:
            if event.kind == "pick" and event.robot in self.carried and event.object in self.objects:
                drops = [other.end for other in events if other.kind == "drop" and other.robot == event.robot
                         and other.object == event.object and other.end >= event.end]
                self.carried[event.robot].append((event.end, min(drops, default=self.makespan), event.object))

        label_size = style.annotation_size * font_scale
        draw_room(ax, scene)
        draw_objects(ax, scene, present=set())  # outlines, left when an object is gone
        self.object_patches = draw_objects(ax, scene, present=None)
        set_view(ax, scene_bounds(scene), style)
        ax.tick_params(labelsize=style.tick_size * font_scale)
        ax.xaxis.label.set_fontsize(style.label_size * font_scale)
        ax.yaxis.label.set_fontsize(style.label_size * font_scale)
        fig = ax.get_figure(root=True)
        assert fig is not None
        fig.draw_without_rendering()
        obstacles = [display_box(patch) for patch in self.object_patches.values()]
        # Robots start (and often end) in the depot: keep its label off their places.
        starts = [ax.transData.transform([(robot.start[0] - robot.radius, robot.start[1] - robot.radius),
                                          (robot.start[0] + robot.radius, robot.start[1] + robot.radius)]).ravel()
                  for robot in self.robots]
        # and drive through it: the label goes where the paths pass least.
        paths = np.concatenate([ax.transData.transform(np.column_stack([x, y])[::4])
                                for _t, x, y, _ in trajectories.values()] or [np.empty((0, 2))])
        depot = label_depot(ax, scene, label_size, obstacles=[*obstacles, *starts], points=paths)
        labels = place_labels(ax, object_label_requests(scene, {name: name for name in self.objects}, {},
                                                        label_size), obstacles=obstacles,
                              avoid=[display_box(depot)])
        self.object_labels = {scene_object.name: label for scene_object, label in zip(scene.objects, labels)}

        self.colormap, self.norm = height_colormap(), height_norm(scene)
        self.moving: list[Artist] = []
        self.robot_artists: list[tuple[Any, ...]] = []
        for robot in self.robots:
            colour = colours[robot.name]
            trail = ax.add_line(Line2D([], [], color=colour, linewidth=1.4, alpha=0.6, zorder=Z_TRAJECTORY))
            t, x, y, yaw = trajectories[robot.name]
            disc, tick, name = draw_robot(ax, x[0], y[0], yaw[0], robot.radius, colour, alpha=0.45,
                                          name=robot.name, fontsize=label_size * 1.1)
            assert name is not None  # drawn: the robot was given a name
            load = Polygon(np.zeros((4, 2)), closed=True, edgecolor="black", linewidth=0.6, zorder=Z_MARKER,
                           visible=False)
            ax.add_patch(load)
            self.robot_artists.append((robot, trail, disc, tick, name, load))
            self.moving += [trail, disc, tick, load, name]
        title = (f"{scene.name}\ntask {document.get('task_planner', '?')}, motion "
                 f"{document.get('motion_planner', '?')}\nmakespan {self.makespan:.2f} s")
        self.status: dict[str, Text] = {}
        self.picked: Text | None = None
        if info_ax is not None:
            info_ax.set_axis_off()
            info_ax.text(0.0, 1.0, title, transform=info_ax.transAxes, ha="left", va="top",
                         fontsize=style.title_size * font_scale, linespacing=1.4)
            self.clock = info_ax.text(0.0, 0.74, " ", transform=info_ax.transAxes, ha="left", va="top",
                                      fontsize=style.title_size * font_scale * 1.15, family="monospace")
            self.picked = info_ax.text(0.0, 0.67, " ", transform=info_ax.transAxes, ha="left", va="top",
                                       fontsize=style.title_size * font_scale * 1.15)
            for row, robot in enumerate(self.robots):
                self.status[robot.name] = info_ax.text(
                    0.0, 0.58 - row * 0.055, robot.name, transform=info_ax.transAxes, ha="left", va="top",
                    fontsize=style.legend_size * font_scale * 1.1, color=colours[robot.name], fontweight="bold")
            grey = "#555555"
            handles = [
                Line2D([], [], linestyle="none", marker="o", markersize=11, color=grey,
                       markerfacecolor=mpl.colors.to_rgba(grey, 0.45), label="robot (tick: heading)"),
                Line2D([], [], color=grey, linewidth=1.4, alpha=0.6, label=f"its last {_TRAIL_SECONDS:g} s"),
                Rectangle((0, 0), 1, 1, facecolor="#8a8a8a", edgecolor="black", linewidth=0.6,
                          label="object (darker: higher)"),
                Rectangle((0, 0), 1, 1, fill=False, edgecolor=ABSENT_EDGE, linestyle=":",
                          label="object removed"),
            ]
            info_ax.legend(handles=handles, loc="lower left", frameon=False,
                           fontsize=style.legend_size * font_scale, borderaxespad=0.0)
            self.moving.append(self.clock)
        else:
            ax.set_title(title.replace("\n", ", ", 1).replace("\n", ", "), fontsize=style.title_size * font_scale)
            self.clock = ax.text(0.01, 0.99, " ", transform=ax.transAxes, ha="left", va="top", family="monospace",
                                 fontsize=style.legend_size * font_scale, zorder=8,
                                 bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
            self.moving.append(self.clock)
        self.present = set(self.objects)

    def set_state(self, now: float) -> bool:
        """Hide objects gone by ``now`` (s) and write what each robot is doing;
        True if any of it changed (then the background must be drawn again)."""
        present = {name for name, removed in self.removed_at.items() if now < removed}
        changed = present != self.present
        for name in self.objects:
            self.object_patches[name].set_visible(name in present)
            self.object_labels[name].set_visible(name in present)
        self.present = present
        for robot in self.robots:
            if robot.name not in self.status:
                continue
            held = [object_name for start, end, object_name in self.carried[robot.name] if start <= now < end]
            done = sum(1 for _, end, _ in self.carried[robot.name] if end <= now)
            text = f"{robot.name}: {'carrying ' + held[0] if held else 'free'}, {plural(done, 'object')} dropped"
            if self.status[robot.name].get_text() != text:
                self.status[robot.name].set_text(text)
                changed = True
        if self.picked is not None:
            text = f"{len(self.objects) - len(present)}/{len(self.objects)} objects picked"
            if self.picked.get_text() != text:
                self.picked.set_text(text)
                changed = True
        return changed

    def update(self, now: float) -> list[Artist]:
        """Move every moving artist to plan time ``now`` (s); returns them."""
        for robot, trail, disc, tick, name, load in self.robot_artists:
            t, x_samples, y_samples, yaw_samples = self.trajectories[robot.name]
            x, y = float(np.interp(now, t, x_samples)), float(np.interp(now, t, y_samples))
            yaw, radius = float(np.interp(now, t, yaw_samples)), robot.radius
            first, last = np.searchsorted(t, [now - _TRAIL_SECONDS, now])
            trail.set_data(np.append(x_samples[first:last], x), np.append(y_samples[first:last], y))
            disc.set_center((x, y))
            tick.set_data([x, x + radius * math.cos(yaw)], [y, y + radius * math.sin(yaw)])
            name.set_position((x - 0.45 * radius * math.cos(yaw), y - 0.45 * radius * math.sin(yaw)))
            held = [object_name for start, end, object_name in self.carried[robot.name] if start <= now < end]
            load.set_visible(bool(held))
            if held:
                scene_object = self.objects[held[0]]
                load.set_xy(_carried_rectangle(x, y, yaw, radius, scene_object.length, scene_object.width))
                load.set_facecolor(self.colormap(self.norm(scene_object.height)))
        if self.picked is None:
            gone = len(self.objects) - len(self.present)
            self.clock.set_text(f"t = {now:5.1f} s of {self.makespan:.1f} s, {gone}/{len(self.objects)} picked")
        else:
            self.clock.set_text(f"t = {now:5.1f} s of {self.makespan:.1f} s")
        return self.moving


def _movie_figure(style: FigureStyle, dpi: float) -> tuple[Figure, Axes, Axes]:
    """A 16:9 frame: the scene on the left, the clock, robot states and the key
    on the right. Axes placed by hand: a layout engine would redo the layout for
    every frame."""
    width, height = FRAME_INCHES
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.05, 0.08, 0.58, 0.9))
    info_ax = fig.add_axes((0.66, 0.06, 0.32, 0.9))
    return fig, ax, info_ax


class _GifWriter:
    """Frames to a GIF with one palette for all (no flicker between frames),
    taken from the first frame; Pillow stores each later frame as the part that
    changed."""

    def __init__(self, path: Path, fps: float) -> None:
        from PIL import Image

        self._image = Image
        self.path, self.fps = path, fps
        self.frames: list[Any] = []
        self.palette: Any = None

    def add(self, rgba: np.ndarray) -> None:
        height, width = rgba.shape[:2]
        image = self._image.frombuffer("RGBA", (width, height), rgba, "raw", "RGBA", 0, 1).convert("RGB")
        if self.palette is None:
            self.palette = image.quantize(colors=255, method=self._image.Quantize.MEDIANCUT)
        self.frames.append(image.quantize(palette=self.palette, dither=self._image.Dither.NONE))

    def close(self) -> None:
        first, *rest = self.frames
        # Pillow takes the frame time in whole milliseconds.
        first.save(self.path, format="GIF", save_all=True, append_images=rest, duration=round(1000.0 / self.fps),
                   loop=0, comment=b"mrcr-ompl (matplotlib, Pillow)")


class _Mp4Writer:
    """Raw RGB frames piped to ffmpeg, encoded as H.264 (yuv420p plays everywhere)."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int]) -> None:
        program = _ffmpeg()
        assert program is not None  # checked before drawing
        width, height = size
        self.process = subprocess.Popen(
            [program, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}",
             "-r", f"{fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-vcodec", "libx264",
             "-pix_fmt", "yuv420p", "-metadata", "comment=mrcr-ompl (matplotlib)", str(path)],
            stdin=subprocess.PIPE, stderr=subprocess.PIPE)

    def add(self, rgba: np.ndarray) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write(np.ascontiguousarray(rgba[:, :, :3]).tobytes())

    def close(self) -> None:
        _, errors = self.process.communicate()
        if self.process.returncode != 0:
            raise RuntimeError(f"ffmpeg failed ({self.process.returncode}): {errors.decode(errors='replace')}")


def animate_plan(scene: Scene, plan: PlanLike, output: str | Path | None = None, *, ax: Axes | None = None,
                 fps: float = 10, speedup: float | None = None, max_frames: int = DEFAULT_MAX_FRAMES,
                 dpi: float = ANIMATION_DPI, style: str | FigureStyle = "screen",
                 progress: bool | None = None) -> AnimationSummary:
    """Animate a plan: write a GIF or an MP4 (needs ffmpeg), or animate the
    caller's Axes.

    Each frame shows the scene at one time: objects still in the world (until
    the end of their pick event) filled and named, removed ones as faint
    dotted outlines; the robots as discs with a heading tick, their names and a
    short trail of where they just were; a robot carrying an object (from the
    end of its pick to the end of its drop) shows it as a small rectangle on its
    disc. Beside the scene: the plan's title, the clock (plan time, objects
    picked), what each robot is doing, and a key. The frame is 12.8 x 7.2 in,
    so 1280 x 720 pixels at the default 100 dpi.

    Parameters
    ----------
    scene : Scene
        The scene the plan solves.
    plan : Plan or dict
        The plan, in memory or as parsed ``mrcr-plan/1`` JSON; drawn, not
        checked. Robots the scene does not know are left out (their size is
        unknown).
    output : str or Path, optional
        The file to write: ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg). Needed
        unless ``ax`` is given.
    ax : matplotlib.axes.Axes, optional
        Animate the caller's Axes (the clock goes into its corner). With
        ``output``, the caller's whole figure is written frame by frame;
        without, the summary holds a ``FuncAnimation`` to show or save.
    fps : float, optional
        Frames per second of playback (default 10, at most 100).
    speedup : float, optional
        Plan seconds shown per second of playback. The default is the smallest
        multiple of 0.1, at least 1, that fits the whole plan into ``max_frames``.
    max_frames : int, optional
        Most frames to write (default 300).
    dpi : float, optional
        Resolution of a frame written to a file, in dots per inch (default 100:
        1280 x 720 pixels).
    style : str or FigureStyle, optional
        ``"screen"`` (default) or ``"paper"`` (serif fonts).
    progress : bool, optional
        Show a progress bar (tqdm); by default only on a terminal.

    Returns
    -------
    AnimationSummary
        Frames, fps, speedup and frame size used; the figure; the animation
        for a caller's Axes without a file.

    Raises
    ------
    ValueError
        If the suffix is neither ``.gif`` nor ``.mp4``, ``.mp4`` is asked for
        without ffmpeg, an argument is out of range, ``speedup`` needs more
        than ``max_frames`` frames, or neither ``output`` nor ``ax`` is given.
        All are checked before drawing.
    """
    from tqdm import tqdm

    # Print sizes are for paper: a movie keeps the screen's, in the style's fonts.
    screen = STYLES["screen"]
    figure_style = replace(get_style(style), title_size=screen.title_size, label_size=screen.label_size,
                           tick_size=screen.tick_size, legend_size=screen.legend_size,
                           annotation_size=screen.annotation_size)
    path = Path(output) if output is not None else None
    writer_name = _animation_writer_name(path) if path is not None else None
    if path is None and ax is None:
        raise ValueError("output: give a .gif or .mp4 file, or an Axes (ax=) to animate")
    if not (math.isfinite(float(dpi)) and 10.0 <= float(dpi) <= 600.0):
        raise ValueError(f"dpi: {dpi} is not a resolution between 10 and 600 dots per inch")
    document = plan_document(plan)
    makespan = plan_makespan(document, plan_trajectories(document))
    times, speedup = _frame_times(makespan, fps, speedup, max_frames)

    with drawing_style(figure_style):
        if ax is None:
            fig, scene_ax, info_ax = _movie_figure(figure_style, float(dpi))
            # Sizes for a 1280 px frame: text twice the screen style's, which is
            # made for a 5 in figure read at 170 dpi.
            movie = _PlanMovie(scene_ax, scene, document, figure_style, info_ax, font_scale=1.5)
        else:
            fig = ax.get_figure(root=True)  # type: ignore[assignment]  # an Axes in a figure
            movie = _PlanMovie(ax, scene, document, figure_style, None, font_scale=1.0)
        if path is None:
            from matplotlib import animation

            def draw_frame(frame: int) -> list[Artist]:
                movie.set_state(float(times[frame]))
                return movie.update(float(times[frame]))

            player = animation.FuncAnimation(fig, draw_frame, frames=len(times), interval=1000.0 / fps,
                                             repeat=False, cache_frame_data=False)
            return AnimationSummary(len(times), float(fps), speedup, figure=fig, animation=player)

        if not isinstance(fig.canvas, FigureCanvasAgg):
            FigureCanvasAgg(fig)
        canvas = fig.canvas
        assert isinstance(canvas, FigureCanvasAgg)
        original_dpi = fig.dpi
        fig.set_dpi(float(dpi))
        for artist in movie.moving:
            artist.set_animated(True)
        try:
            with atomic_output(path) as temporary, mpl.rc_context(SAVE_RC):
                movie.set_state(0.0)
                canvas.draw()
                size = (int(canvas.buffer_rgba().shape[1]), int(canvas.buffer_rgba().shape[0]))
                writer: _GifWriter | _Mp4Writer = (_GifWriter(temporary, float(fps)) if writer_name == "pillow"
                                                   else _Mp4Writer(temporary, float(fps), size))
                background = canvas.copy_from_bbox(fig.bbox)
                bar: Callable[..., Any] = tqdm
                for now in bar(times, total=len(times), unit="frame", desc=path.name, leave=False,
                               disable=None if progress is None else not progress):
                    if movie.set_state(float(now)):
                        canvas.draw()
                        background = canvas.copy_from_bbox(fig.bbox)
                    canvas.restore_region(background)
                    for artist in movie.update(float(now)):
                        fig.draw_artist(artist)
                    writer.add(np.asarray(canvas.buffer_rgba()))
                writer.close()
        finally:
            for artist in movie.moving:
                artist.set_animated(False)
            fig.set_dpi(original_dpi)
    _LOGGER.debug("%s: %d frames of %d x %d px", path, len(times), *size)
    return AnimationSummary(len(times), float(fps), speedup, size=size, figure=fig)
