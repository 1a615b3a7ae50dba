"""Figures: formats from suffixes, embedded TrueType fonts, every exit side, no pyplot;
space-time, profile and animation views of plans, and the ``mrcr plot`` paths to them."""

from __future__ import annotations

import functools
import json
import math
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib import animation
from matplotlib.figure import Figure
from PIL import Image

import mrcr_ompl.plot
from mrcr_ompl.cli import main
from mrcr_ompl.plot import (
    ExitOccupancy,
    animate_plan,
    draw_scene,
    exit_frame,
    plot_plan,
    plot_profiles,
    plot_scene,
    plot_spacetime,
)
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
GIF_MAGIC = b"GIF89a"
SPECIAL_SCENE = ROOT / "scenes" / "special" / "exit-south-k2-n5.json"

# The still figures of a plan, by name: each takes (scene, plan, output).
PLAN_FIGURES = {"plan": plot_plan, "spacetime": plot_spacetime, "profile": plot_profiles}

# Robots parked in the depot, in coordinates relative to the exit: (along the
# wall from the exit centre, distance out from the wall), in metres.
_PARKING = [(-0.6, 0.9), (0.6, 0.9)]


def _outward(side: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(along-wall unit vector, outward unit normal, yaw facing the room) for a side."""
    return {
        "south": (np.array([1.0, 0.0]), np.array([0.0, -1.0]), math.pi / 2),
        "north": (np.array([1.0, 0.0]), np.array([0.0, 1.0]), -math.pi / 2),
        "west": (np.array([0.0, 1.0]), np.array([-1.0, 0.0]), 0.0),
        "east": (np.array([0.0, 1.0]), np.array([1.0, 0.0]), math.pi),
    }[side]


def make_scene(side: str = "south", objects: bool = True) -> Scene:
    """A 5 m x 5 m room, 1.05 m exit at the middle of ``side``, a 2.4 x 1.75 m depot,
    two 0.35 m robots parked in the depot and three objects."""
    along, outward, yaw = _outward(side)
    wall_point = {"south": (2.5, 0.0), "north": (2.5, 5.0), "west": (0.0, 2.5), "east": (5.0, 2.5)}[side]
    robots = []
    for index, (offset, depth) in enumerate(_PARKING, start=1):
        x, y = np.array(wall_point) + offset * along + depth * outward
        robots.append({"name": f"r{index}", "radius": 0.35, "start": [float(x), float(y), yaw],
                       "max_speed": 0.8, "max_accel": 1.0})
    return Scene.from_dict({
        "format": "mrcr-scene/1",
        "name": f"plot-test-{side}",
        "workspace": {"width": 5.0, "height": 5.0},
        "exit": {"side": side, "center": 2.5, "width": 1.05},
        "depot": {"width": 2.4, "depth": 1.75},
        "robots": robots,
        "objects": [
            {"name": "o1", "x": 1.2, "y": 3.4, "yaw": 0.3, "length": 0.3, "width": 0.15, "height": 0.10},
            {"name": "o2", "x": 3.6, "y": 2.2, "yaw": -0.8, "length": 0.4, "width": 0.2, "height": 0.25},
            {"name": "o3", "x": 2.5, "y": 4.1, "yaw": 1.2, "length": 0.3, "width": 0.3, "height": 0.05},
        ] if objects else [],
        "pick_time": 3.0,
        "drop_time": 3.0,
    })


def _drive(points: list[tuple[float, float]], speed: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions along a polyline at constant ``speed`` (m/s), one sample per ``dt`` (s)."""
    path = np.asarray(points, dtype=float)
    lengths = np.hypot(*np.diff(path, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    samples = np.arange(0.0, arc[-1] / speed + dt, dt) * speed
    samples[-1] = arc[-1]
    return np.interp(samples, arc, path[:, 0]), np.interp(samples, arc, path[:, 1])


def make_plan(scene: Scene, samples_per_robot: int | None = None) -> dict[str, Any]:
    """A plan-shaped dict: r1 fetches o1 then o3, r2 fetches o2. The trajectories
    are plausible but unchecked; plotting does not validate."""
    gap = np.mean(scene.exit_segment(), axis=0)
    routes = {"r1": ["o1", "o3"], "r2": ["o2"]}
    trajectories: dict[str, dict[str, list[float]]] = {}
    events: list[dict[str, Any]] = []
    makespan = 0.0
    for robot in scene.robots:
        start = tuple(robot.start[:2])
        clock, xs, ys = 0.0, [start[0]], [start[1]]
        for object_name in routes[robot.name]:
            target = scene.objects[scene.object_index(object_name)]
            stand = (target.x - 0.6, target.y - 0.1)
            x, y = _drive([(xs[-1], ys[-1]), tuple(gap), stand], speed=0.8, dt=0.05)
            xs += list(x[1:]) + [stand[0]] * 60
            ys += list(y[1:]) + [stand[1]] * 60
            pick_start = clock + 0.05 * (len(x) - 1)
            events.append({"robot": robot.name, "kind": "pick", "object": object_name,
                           "start": pick_start, "end": pick_start + 3.0})
            x, y = _drive([stand, tuple(gap), start], speed=0.8, dt=0.05)
            xs += list(x[1:]) + [start[0]] * 60
            ys += list(y[1:]) + [start[1]] * 60
            clock = 0.05 * (len(xs) - 1)
            events.append({"robot": robot.name, "kind": "drop", "object": object_name,
                           "start": clock - 3.0, "end": clock})
        if samples_per_robot is not None:
            # Resample densely: the same motion, many more points.
            fine = np.linspace(0.0, len(xs) - 1, samples_per_robot)
            xs = list(np.interp(fine, np.arange(len(xs)), xs))
            ys = list(np.interp(fine, np.arange(len(ys)), ys))
        t = list(np.linspace(0.0, clock, len(xs)))
        yaw = list(np.unwrap(np.arctan2(np.gradient(ys), np.gradient(xs) + 1e-12)))
        trajectories[robot.name] = {"t": t, "x": [float(v) for v in xs], "y": [float(v) for v in ys],
                                    "yaw": [float(v) for v in yaw]}
        makespan = max(makespan, clock)
    return {
        "format": "mrcr-plan/1",
        "scene": {"name": scene.name, "sha256": scene.sha256()},
        "task_planner": "greedy", "motion_planner": "vg", "lookahead": True, "seed": 0,
        "makespan": makespan, "planning_time": 0.1,
        "assignments": routes, "events": events, "trajectories": trajectories,
    }


def test_scene_png_is_a_real_png(tmp_path: Path) -> None:
    output = tmp_path / "scene.png"
    plot_scene(make_scene(), output)
    data = output.read_bytes()
    assert data.startswith(PNG_MAGIC)
    assert len(data) > 10_000


def test_plan_png_is_a_real_png(tmp_path: Path) -> None:
    scene = make_scene()
    output = tmp_path / "plan.png"
    plot_plan(scene, make_plan(scene), output)
    assert output.read_bytes().startswith(PNG_MAGIC)


@pytest.mark.parametrize("kind", ["scene", *PLAN_FIGURES])
def test_pdf_embeds_truetype_fonts_not_type3(tmp_path: Path, kind: str) -> None:
    scene = make_scene()
    output = tmp_path / f"{kind}.pdf"
    if kind == "scene":
        plot_scene(scene, output)
    else:
        PLAN_FIGURES[kind](scene, make_plan(scene), output)
    data = output.read_bytes()
    assert data.startswith(b"%PDF")
    assert b"/FontFile2" in data
    assert b"/Type3" not in data


def test_svg_is_written(tmp_path: Path) -> None:
    output = tmp_path / "scene.svg"
    plot_scene(make_scene(), output)
    assert b"<svg" in output.read_bytes()[:2000]


@pytest.mark.parametrize("name", ["figure.jpg", "figure.PDFX", "figure"])
def test_unsupported_suffix_is_refused_by_name(tmp_path: Path, name: str) -> None:
    scene = make_scene()
    suffix = Path(name).suffix or "no suffix"
    with pytest.raises(ValueError, match=suffix):
        plot_scene(scene, tmp_path / name)
    for draw in (*PLAN_FIGURES.values(), animate_plan):
        with pytest.raises(ValueError, match=suffix):
            draw(scene, make_plan(scene), tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_suffix_is_case_insensitive(tmp_path: Path) -> None:
    output = tmp_path / "scene.PNG"
    plot_scene(make_scene(), output)
    assert output.read_bytes().startswith(PNG_MAGIC)


@pytest.mark.parametrize("side", ["south", "north", "west", "east"])
def test_walls_leave_the_exit_gap_open_on_every_side(side: str) -> None:
    scene = make_scene(side)
    fig = Figure()
    ax = fig.add_subplot()
    draw_scene(ax, scene)
    (walls,) = [line for line in ax.lines if line.get_gid() == "walls"]
    points = np.column_stack(walls.get_data())
    # One open polyline round the room: it starts and ends at the gap's ends and
    # passes through all four corners.
    assert {tuple(np.round(points[0], 9)), tuple(np.round(points[-1], 9))} == \
        {tuple(np.round(end, 9)) for end in scene.exit_segment()}
    corners = {(0.0, 0.0), (5.0, 0.0), (5.0, 5.0), (0.0, 5.0)}
    assert corners <= {tuple(point) for point in np.round(points[1:-1], 9)}
    # The limits cover room and depot.
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    (left, right), (bottom, top) = ax.get_xlim(), ax.get_ylim()
    assert left < min(0.0, xmin) and right > max(5.0, xmax)
    assert bottom < min(0.0, ymin) and top > max(5.0, ymax)
    assert ax.get_aspect() == 1.0


def test_west_exit_scene_and_plan_draw(tmp_path: Path) -> None:
    scene = make_scene("west")
    plot_scene(scene, tmp_path / "scene.png")
    plot_plan(scene, make_plan(scene), tmp_path / "plan.png")
    assert (tmp_path / "scene.png").read_bytes().startswith(PNG_MAGIC)
    assert (tmp_path / "plan.png").read_bytes().startswith(PNG_MAGIC)


def test_absent_objects_are_outlines_only() -> None:
    scene = make_scene()
    fig = Figure()
    ax = fig.add_subplot()
    draw_scene(ax, scene, present={"o2"}, label_objects=False)
    fills = {patch.get_gid(): patch.get_fill() for patch in ax.patches if str(patch.get_gid()).startswith("object:")}
    assert fills == {"object:o1": False, "object:o2": True, "object:o3": False}
    assert not {text.get_text() for text in ax.texts} & {"o1", "o2", "o3"}


def test_empty_scene_and_sparse_plan_still_draw(tmp_path: Path) -> None:
    scene = make_scene(objects=False)
    plot_scene(scene, tmp_path / "empty.png")
    plan = {"format": "mrcr-plan/1", "makespan": 0.0, "assignments": {}, "events": [], "trajectories": {}}
    plot_plan(scene, plan, tmp_path / "empty-plan.png", times=[0.0])
    assert (tmp_path / "empty-plan.png").read_bytes().startswith(PNG_MAGIC)


def test_non_finite_snapshot_time_is_refused(tmp_path: Path) -> None:
    scene = make_scene()
    with pytest.raises(ValueError, match="times"):
        plot_plan(scene, make_plan(scene), tmp_path / "plan.png", times=[0.0, float("nan")])


def test_long_trajectories_plot_quickly(tmp_path: Path) -> None:
    scene = make_scene()
    plan = make_plan(scene, samples_per_robot=10_000)
    began = time.perf_counter()
    plot_plan(scene, plan, tmp_path / "long.png")
    elapsed = time.perf_counter() - began
    # About a second on a laptop; the bound only catches accidental quadratic work.
    assert elapsed < 8.0, f"plotting 2 x 10^4 samples took {elapsed:.1f} s"


def test_global_rc_params_are_left_alone(tmp_path: Path) -> None:
    before = (mpl.rcParams["pdf.fonttype"], mpl.rcParams["ps.fonttype"], mpl.rcParams["svg.hashsalt"])
    plot_scene(make_scene(), tmp_path / "scene.pdf")
    assert (mpl.rcParams["pdf.fonttype"], mpl.rcParams["ps.fonttype"], mpl.rcParams["svg.hashsalt"]) == before


def test_plotting_never_imports_pyplot(tmp_path: Path) -> None:
    script = textwrap.dedent(f"""
        import sys
        import mrcr_ompl.plot
        assert "matplotlib.pyplot" not in sys.modules, "imported at import time"
        sys.path.insert(0, {str(ROOT)!r})
        from tests.test_plot import make_plan, make_scene
        scene = make_scene()
        mrcr_ompl.plot.plot_scene(scene, {str(tmp_path / "a.png")!r})
        mrcr_ompl.plot.plot_plan(scene, make_plan(scene), {str(tmp_path / "b.pdf")!r})
        mrcr_ompl.plot.plot_spacetime(scene, make_plan(scene), {str(tmp_path / "c.png")!r})
        mrcr_ompl.plot.plot_profiles(scene, make_plan(scene), {str(tmp_path / "d.png")!r})
        mrcr_ompl.plot.animate_plan(scene, make_plan(scene), {str(tmp_path / "e.gif")!r}, max_frames=3)
        assert "matplotlib.pyplot" not in sys.modules, "imported while plotting"
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


# -- space-time, profile and animation figures ------------------------------------


@pytest.mark.parametrize("kind", ["spacetime", "profile"])
def test_plan_figure_png_is_a_real_png(tmp_path: Path, kind: str) -> None:
    scene = make_scene()
    output = tmp_path / f"{kind}.png"
    PLAN_FIGURES[kind](scene, make_plan(scene), output)
    data = output.read_bytes()
    assert data.startswith(PNG_MAGIC)
    assert len(data) > 10_000


def _passing_plan(scene: Scene) -> dict[str, Any]:
    """r1 stands on the exit gap's centre for 8 s; r2 drives straight through the
    gap along the inward normal, from 2 m outside to 2 m inside at 0.5 m/s."""
    centre, _, inward = exit_frame(scene)
    t = np.arange(0.0, 8.0 + 1e-9, 0.05)
    passing = centre + np.outer(-2.0 + 0.5 * t, inward)
    yaw = math.atan2(inward[1], inward[0])
    return {
        "format": "mrcr-plan/1", "makespan": 8.0, "assignments": {}, "events": [],
        "trajectories": {
            "r1": {"t": list(t), "x": [centre[0]] * len(t), "y": [centre[1]] * len(t), "yaw": [yaw] * len(t)},
            "r2": {"t": list(t), "x": list(passing[:, 0]), "y": list(passing[:, 1]), "yaw": [yaw] * len(t)},
        },
    }


@pytest.mark.parametrize("side", ["south", "north", "west", "east"])
def test_spacetime_shows_when_two_robots_share_the_exit(tmp_path: Path, side: str) -> None:
    scene = make_scene(side)
    occupancy = plot_spacetime(scene, _passing_plan(scene), tmp_path / "spacetime.png")
    assert isinstance(occupancy, ExitOccupancy)
    # The band is +-0.525 m (half the 1.05 m gap): r2 is inside while
    # |0.5 t - 2| <= 0.525, from t = 2.95 s to 5.05 s, to within one 0.05 s sample.
    (entered, left), = occupancy.intervals["r2"]
    assert entered == pytest.approx(2.95, abs=0.051) and left == pytest.approx(5.05, abs=0.051)
    assert occupancy.intervals["r1"] == [(0.0, 8.0)]
    assert occupancy.shared == [(entered, left)]
    assert occupancy.shared_time == pytest.approx(2.1, abs=0.11)


def test_spacetime_sees_no_sharing_in_a_plan_that_takes_turns(tmp_path: Path) -> None:
    scene = make_scene()
    plan = _passing_plan(scene)
    # r1 waits in the depot instead of on the gap.
    depot_x, depot_y = scene.robots[0].start[:2]
    length = len(plan["trajectories"]["r1"]["t"])
    plan["trajectories"]["r1"].update(x=[depot_x] * length, y=[depot_y] * length)
    occupancy = plot_spacetime(scene, plan, tmp_path / "spacetime.png")
    assert occupancy.intervals["r1"] == [] and len(occupancy.intervals["r2"]) == 1
    assert occupancy.shared == [] and occupancy.shared_time == 0.0


def _finite_difference_peaks(t: list[float], x: list[float], y: list[float]) -> tuple[float, float]:
    """Peak chord speed (m/s) and peak second-difference acceleration (m/s^2), one
    sample at a time, written out independently of the library."""
    velocities = [((x[k + 1] - x[k]) / (t[k + 1] - t[k]), (y[k + 1] - y[k]) / (t[k + 1] - t[k]))
                  for k in range(len(t) - 1)]
    speeds = [math.hypot(vx, vy) for vx, vy in velocities]
    accels = [math.hypot(velocities[k + 1][0] - velocities[k][0], velocities[k + 1][1] - velocities[k][1])
              / ((t[k + 2] - t[k]) / 2.0) for k in range(len(t) - 2)]
    return max(speeds), max(accels)


def _accelerating_plan(scene: Scene, seed: int = 7) -> dict[str, Any]:
    """Each robot accelerates from rest (r1 at 0.6, r2 at 0.9 m/s^2) along a
    diagonal for 1 s, then coasts, sampled at uneven times (0.01 to 0.05 s apart)."""
    rng = np.random.default_rng(seed)
    trajectories = {}
    for robot, accel in zip(scene.robots, (0.6, 0.9)):
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.05, 120))])
        travelled = np.where(t <= 1.0, 0.5 * accel * t ** 2, 0.5 * accel + accel * (t - 1.0))
        x0, y0, yaw = robot.start
        trajectories[robot.name] = {"t": list(t), "x": list(x0 + travelled * 0.6), "y": list(y0 + travelled * 0.8),
                                    "yaw": [yaw] * len(t)}
    return {"format": "mrcr-plan/1", "makespan": max(float(tr["t"][-1]) for tr in trajectories.values()),
            "assignments": {}, "events": [], "trajectories": trajectories}


@pytest.mark.parametrize("plan_kind", ["accelerating", "round-trips"])
def test_profile_peaks_equal_an_independent_finite_difference(tmp_path: Path, plan_kind: str) -> None:
    scene = make_scene()
    plan = _accelerating_plan(scene) if plan_kind == "accelerating" else make_plan(scene)
    peaks = plot_profiles(scene, plan, tmp_path / "profile.png")
    assert set(peaks) == {"r1", "r2"}
    for robot in scene.robots:
        trajectory = plan["trajectories"][robot.name]
        speed, accel = _finite_difference_peaks(trajectory["t"], trajectory["x"], trajectory["y"])
        assert peaks[robot.name].peak_speed == pytest.approx(speed, rel=1e-12)
        assert peaks[robot.name].peak_accel == pytest.approx(accel, rel=1e-12)
        assert peaks[robot.name].speed_ratio == pytest.approx(speed / robot.max_speed, rel=1e-12)
        assert peaks[robot.name].accel_ratio == pytest.approx(accel / robot.max_accel, rel=1e-12)
    if plan_kind == "accelerating":
        # Second differences of a parabola give its acceleration exactly, on any
        # sampling; the kink where the robot stops accelerating gives less.
        assert peaks["r1"].peak_accel == pytest.approx(0.6, rel=1e-6)
        assert peaks["r2"].peak_accel == pytest.approx(0.9, rel=1e-6)


def _five_robot_long_plan() -> tuple[Scene, dict[str, Any]]:
    """Five robots wandering for 500 s, 10^4 samples each (plotting does not check them)."""
    document = make_scene().model_dump(mode="json")
    document["depot"]["width"] = 4.6
    document["robots"] = [dict(document["robots"][0], name=f"r{index + 1}", start=[0.55 + 0.97 * index, -1.2, 0.0])
                          for index in range(5)]
    scene = Scene.from_dict(document)
    t = np.linspace(0.0, 500.0, 10_000)
    trajectories = {}
    for index, robot in enumerate(scene.robots):
        x = robot.start[0] + 0.3 * np.sin(t / (7.0 + index))
        y = robot.start[1] + 3.0 * (1.0 - np.cos(t / (11.0 + index)))
        trajectories[robot.name] = {"t": list(t), "x": list(x), "y": list(y), "yaw": [0.0] * len(t)}
    return scene, {"format": "mrcr-plan/1", "makespan": 500.0, "assignments": {}, "events": [],
                   "trajectories": trajectories}


def test_long_plans_plot_profiles_and_spacetime_quickly(tmp_path: Path) -> None:
    scene, plan = _five_robot_long_plan()
    for kind in ("profile", "spacetime"):
        began = time.perf_counter()
        PLAN_FIGURES[kind](scene, plan, tmp_path / f"{kind}.png")
        elapsed = time.perf_counter() - began
        # About half a second here; the bound only catches accidental quadratic work.
        assert elapsed < 5.0, f"{kind} of 5 x 10^4 samples took {elapsed:.1f} s"


def test_gif_has_between_two_and_max_frames(tmp_path: Path) -> None:
    scene = make_scene()
    output = tmp_path / "plan.gif"
    summary = animate_plan(scene, make_plan(scene), output, fps=4, max_frames=12)
    assert output.read_bytes().startswith(GIF_MAGIC)
    with Image.open(output) as gif:
        frames = gif.n_frames
        first = np.asarray(gif.convert("RGB"))
        gif.seek(frames // 2)
        middle = np.asarray(gif.convert("RGB"))
    assert 2 <= frames <= 12
    assert frames == summary.frames
    # The whole 37.2 s plan fits: 11 steps of speedup / fps plan seconds reach it.
    assert (summary.frames - 1) * summary.speedup / summary.fps >= 37.2
    assert not np.array_equal(first, middle), "the robots did not move"


def test_short_plan_animates_in_real_time(tmp_path: Path) -> None:
    scene = make_scene()
    summary = animate_plan(scene, _passing_plan(scene), tmp_path / "plan.gif", fps=2)
    # 8 s at 2 fps fits in 300 frames without speeding up: frames at 0, 0.5, ..., 8 s.
    assert summary.speedup == 1.0
    assert summary.frames == 17
    assert summary.duration == pytest.approx(8.5)


def test_speedup_that_needs_too_many_frames_is_refused(tmp_path: Path) -> None:
    scene = make_scene()
    with pytest.raises(ValueError, match="max_frames"):
        animate_plan(scene, make_plan(scene), tmp_path / "plan.gif", fps=10, speedup=1.0, max_frames=50)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(animation.writers.is_available("ffmpeg"), reason="ffmpeg is installed here")
def test_mp4_without_ffmpeg_is_refused_naming_ffmpeg(tmp_path: Path) -> None:
    scene = make_scene()
    with pytest.raises(ValueError, match="ffmpeg"):
        animate_plan(scene, make_plan(scene), tmp_path / "plan.mp4")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not animation.writers.is_available("ffmpeg"), reason="ffmpeg is not installed")
def test_mp4_with_ffmpeg_is_written(tmp_path: Path) -> None:
    scene = make_scene()
    output = tmp_path / "plan.mp4"
    animate_plan(scene, make_plan(scene), output, max_frames=10)
    assert output.read_bytes()[4:8] == b"ftyp"


@pytest.mark.parametrize("kind", [*PLAN_FIGURES, "animation"])
def test_empty_plan_still_draws_every_kind(tmp_path: Path, kind: str) -> None:
    scene = make_scene(objects=False)
    plan = {"format": "mrcr-plan/1", "makespan": 0.0, "assignments": {}, "events": [], "trajectories": {}}
    output = tmp_path / ("empty.gif" if kind == "animation" else "empty.png")
    (animate_plan if kind == "animation" else PLAN_FIGURES[kind])(scene, plan, output)
    assert output.read_bytes().startswith(GIF_MAGIC if kind == "animation" else PNG_MAGIC)


# -- the command line ----------------------------------------------------------------


@pytest.fixture(scope="module")
def special_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A greedy plan of scenes/special/exit-south-k2-n5.json, made by `mrcr plan`."""
    plan_path = tmp_path_factory.mktemp("plans") / "plan.json"
    result = CliRunner().invoke(main, ["plan", str(SPECIAL_SCENE), "-o", str(plan_path), "--task", "greedy"])
    assert result.exit_code == 0, result.output
    return plan_path


@pytest.mark.parametrize(("kind", "name", "magic"), [
    ("spacetime", "figure.png", PNG_MAGIC),
    ("profile", "figure.pdf", b"%PDF"),
    ("animation", "figure.gif", GIF_MAGIC),
])
def test_cli_plots_every_plan_kind(tmp_path: Path, special_plan: Path, monkeypatch: pytest.MonkeyPatch,
                                   kind: str, name: str, magic: bytes) -> None:
    # Few frames keep the test quick; the command still goes through animate_plan.
    monkeypatch.setattr(mrcr_ompl.plot, "animate_plan", functools.partial(animate_plan, max_frames=6))
    output = tmp_path / name
    result = CliRunner().invoke(main, ["plot", str(special_plan), "--scene", str(SPECIAL_SCENE),
                                       "--kind", kind, "-o", str(output)])
    assert result.exit_code == 0, result.output
    assert f"{kind} written" in result.output
    assert output.read_bytes().startswith(magic)


@pytest.mark.parametrize("kind", ["spacetime", "profile", "animation"])
def test_cli_refuses_plan_kinds_for_a_scene_alone(tmp_path: Path, kind: str) -> None:
    output = tmp_path / ("figure.gif" if kind == "animation" else "figure.png")
    result = CliRunner().invoke(main, ["plot", str(SPECIAL_SCENE), "--kind", kind, "-o", str(output)])
    assert result.exit_code == 2
    assert "--kind" in result.output
    assert not output.exists()


@pytest.mark.parametrize(("kind", "name"), [("animation", "figure.png"), ("spacetime", "figure.gif")])
def test_cli_refuses_a_suffix_that_does_not_fit_the_kind(tmp_path: Path, special_plan: Path, kind: str,
                                                         name: str) -> None:
    result = CliRunner().invoke(main, ["plot", str(special_plan), "--scene", str(SPECIAL_SCENE),
                                       "--kind", kind, "-o", str(tmp_path / name)])
    assert result.exit_code == 2
    assert "--output" in result.output


@pytest.mark.skipif(animation.writers.is_available("ffmpeg"), reason="ffmpeg is installed here")
def test_cli_mp4_without_ffmpeg_is_bad_input(tmp_path: Path, special_plan: Path) -> None:
    result = CliRunner().invoke(main, ["plot", str(special_plan), "--scene", str(SPECIAL_SCENE),
                                       "--kind", "animation", "-o", str(tmp_path / "figure.mp4")])
    assert result.exit_code == 2
    assert "ffmpeg" in result.output
    assert list(tmp_path.iterdir()) == []


def _edited_plan(folder: Path, plan: Path, edit: Any) -> Path:
    document = json.loads(plan.read_text())
    edit(document)
    edited = folder / "edited.json"
    edited.write_text(json.dumps(document))
    return edited


def test_cli_refuses_to_draw_a_plan_on_another_scene_naming_both(tmp_path: Path, special_plan: Path) -> None:
    other = ROOT / "scenes" / "special" / "blocked-pair.json"
    output = tmp_path / "figure.png"
    result = CliRunner().invoke(main, ["plot", str(special_plan), "--scene", str(other), "-o", str(output)])
    assert result.exit_code == 2, result.output
    assert f"{special_plan} was made for scene 'exit-south-k2-n5'" in result.output
    assert f"not for {other}: scene '{Scene.load(other).name}'" in result.output
    assert not output.exists()


def test_cli_refuses_to_draw_a_plan_on_another_version_of_its_scene(tmp_path: Path, special_plan: Path) -> None:
    moved = json.loads(SPECIAL_SCENE.read_text())
    moved["objects"][0]["x"] += 0.01
    scene = tmp_path / "moved.json"
    scene.write_text(json.dumps(moved))
    result = CliRunner().invoke(main, ["plot", str(special_plan), "--scene", str(scene), "-o",
                                       str(tmp_path / "figure.png")])
    assert result.exit_code == 2, result.output
    assert "(another version of it)" in result.output and "sha256" in result.output


@pytest.mark.parametrize(("edit", "message"), [
    (lambda plan: plan.update(trajectories={}), "trajectories: none with a sample, nothing to draw"),
    (lambda plan: plan.update(events=[]), "events: none, the plan removes none of the 5 objects"),
    (lambda plan: plan.pop("scene"), "scene: missing"),
], ids=["no-trajectories", "no-events", "no-scene"])
def test_cli_refuses_a_plan_with_nothing_to_draw(tmp_path: Path, special_plan: Path, edit: Any,
                                                 message: str) -> None:
    plan = _edited_plan(tmp_path, special_plan, edit)
    output = tmp_path / "figure.png"
    result = CliRunner().invoke(main, ["plot", str(plan), "--scene", str(SPECIAL_SCENE), "-o", str(output)])
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert not output.exists()


@pytest.mark.parametrize("times", ["-1", "1e9", "0,nan", "inf", ","])
def test_cli_refuses_snapshot_times_outside_the_plan_naming_at(tmp_path: Path, special_plan: Path,
                                                               times: str) -> None:
    output = tmp_path / "figure.png"
    result = CliRunner().invoke(main, ["plot", str(special_plan), "--scene", str(SPECIAL_SCENE), "--at", times,
                                       "-o", str(output)])
    assert result.exit_code == 2, result.output
    assert f"--at {times}" in result.output or f"--at {times!r}" in result.output
    assert not output.exists()


def test_cli_draws_snapshots_at_the_ends_of_the_plan(tmp_path: Path, special_plan: Path) -> None:
    makespan = json.loads(special_plan.read_text())["makespan"]
    output = tmp_path / "figure.png"
    result = CliRunner().invoke(main, ["plot", str(special_plan), "--scene", str(SPECIAL_SCENE),
                                       "--at", f"0,{makespan!r}", "-o", str(output)])
    assert result.exit_code == 0, result.output
    assert output.read_bytes().startswith(PNG_MAGIC)


def test_validate_says_a_plan_was_made_for_another_scene(tmp_path: Path, special_plan: Path) -> None:
    other = ROOT / "scenes" / "special" / "blocked-pair.json"
    result = CliRunner().invoke(main, ["validate", str(special_plan), "--scene", str(other)])
    assert result.exit_code == 2, result.output
    assert "scene-mismatch" in result.output
