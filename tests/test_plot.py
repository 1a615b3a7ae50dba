"""Figures: formats from suffixes, embedded TrueType fonts, every exit side, no pyplot."""

from __future__ import annotations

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
from matplotlib.figure import Figure

from mrcr_ompl.plot import draw_scene, plot_plan, plot_scene
from mrcr_ompl.scene import Scene

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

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


@pytest.mark.parametrize("kind", ["scene", "plan"])
def test_pdf_embeds_truetype_fonts_not_type3(tmp_path: Path, kind: str) -> None:
    scene = make_scene()
    output = tmp_path / f"{kind}.pdf"
    if kind == "scene":
        plot_scene(scene, output)
    else:
        plot_plan(scene, make_plan(scene), output)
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
    with pytest.raises(ValueError, match=suffix):
        plot_plan(scene, make_plan(scene), tmp_path / name)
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
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_plot import make_plan, make_scene
        scene = make_scene()
        mrcr_ompl.plot.plot_scene(scene, {str(tmp_path / "a.png")!r})
        mrcr_ompl.plot.plot_plan(scene, make_plan(scene), {str(tmp_path / "b.pdf")!r})
        assert "matplotlib.pyplot" not in sys.modules, "imported while plotting"
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
