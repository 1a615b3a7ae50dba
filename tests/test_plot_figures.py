"""Figures for papers: every kind takes a Plan, draws into the caller's Axes and
into files in both styles; labels never overlap; the options of ``mrcr plot``
are checked by name."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.text import Text
from PIL import Image

from mrcr_ompl.cli import main
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.plan_format import Plan
from mrcr_ompl.plot import (
    COLUMN_WIDTHS,
    animate_plan,
    moving_snapshot_times,
    plot_plan,
    plot_profiles,
    plot_scene,
    plot_spacetime,
    robot_colour,
)
from mrcr_ompl.plot.labels import LabelRequest, place_labels
from mrcr_ompl.plot.plan_data import plan_trajectories
from mrcr_ompl.plot.profile import kinematic_profiles, window_maximum
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT
from tests.test_plot import make_plan, make_scene

SCENE_PATH = ROOT / "scenes" / "special" / "exit-south-k2-n5.json"
STILL_KINDS = ("snapshot", "spacetime", "profile")


@pytest.fixture(scope="module")
def planned() -> tuple[Scene, Plan]:
    """A real Plan object, as plan_scene returns it (about a second)."""
    scene = Scene.load(SCENE_PATH)
    return scene, plan_scene(scene, PlanRequest(task="greedy", motion="vg", refine=False))


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory: pytest.TempPathFactory, planned: tuple[Scene, Plan]) -> Path:
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    planned[1].save(path)
    return path


def _draw(kind: str, scene: Scene, plan: Any, output: Path | None = None, **options: Any) -> Figure:
    """Draw a still figure kind and return its figure."""
    if kind == "snapshot":
        return plot_plan(scene, plan, output, **options)
    if kind == "spacetime":
        figure = plot_spacetime(scene, plan, output, **options).figure
    else:
        figure = plot_profiles(scene, plan, output, **options).figure
    assert figure is not None
    return figure


def _text_extents(fig: Figure) -> list[tuple[Text, Any]]:
    """Every visible, non-empty text of every Axes with its box as the Agg renderer
    draws it (the characters only: an annotation's leader line is not text)."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    texts = []
    for ax in fig.axes:
        for text in ax.texts:
            if text.get_visible() and text.get_text().strip():
                texts.append((text, Text.get_window_extent(text, renderer)))
    return texts


def _overlaps(extents: list[tuple[Text, Any]]) -> list[tuple[str, str]]:
    clashes = []
    for first in range(len(extents)):
        for second in range(first + 1, len(extents)):
            a, b = extents[first][1], extents[second][1]
            width = min(a.x1, b.x1) - max(a.x0, b.x0)
            height = min(a.y1, b.y1) - max(a.y0, b.y0)
            if width > 0.5 and height > 0.5 and extents[first][0].axes is extents[second][0].axes:
                clashes.append((extents[first][0].get_text(), extents[second][0].get_text()))
    return clashes


# -- a Plan and the caller's Axes ------------------------------------------------------


def test_plot_plan_takes_the_plan_that_plan_scene_returns(tmp_path: Path, planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    fig = plot_plan(scene, plan, tmp_path / "plan.png")
    assert isinstance(fig, Figure)
    assert (tmp_path / "plan.png").read_bytes().startswith(b"\x89PNG")
    # The same figure from the Plan and from its JSON: same paths drawn.
    paths = {line.get_gid(): line.get_xydata() for line in fig.axes[0].lines if str(line.get_gid()).startswith("path")}
    from_json = plot_plan(scene, plan.to_json())
    for line in from_json.axes[0].lines:
        if str(line.get_gid()).startswith("path"):
            np.testing.assert_allclose(line.get_xydata(), paths[line.get_gid()], atol=1e-8)


@pytest.mark.parametrize("kind", STILL_KINDS)
def test_every_still_kind_draws_into_the_callers_axes(kind: str, planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    fig = Figure(figsize=(6.0, 4.0))
    if kind == "profile":
        axes = list(fig.subplots(2, 1))
        returned = _draw(kind, scene, plan, ax=axes)
    else:
        axes = [fig.add_subplot()]
        returned = _draw(kind, scene, plan, ax=axes[0])
    assert returned is fig
    assert fig.axes == axes, "nothing but the caller's Axes"
    for ax in axes:
        assert ax.lines, f"{kind}: nothing drawn"
    assert not _overlaps(_text_extents(fig))


def test_scene_and_spacetime_pair_draw_into_the_callers_axes(planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    fig = Figure()
    ax = fig.add_subplot()
    assert plot_scene(scene, ax=ax) is fig
    assert any(str(patch.get_gid()).startswith("object:") for patch in ax.patches)
    fig2 = Figure()
    upper, lower = fig2.subplots(2, 1)
    occupancy = plot_spacetime(scene, plan, ax=(upper, lower))
    assert occupancy.figure is fig2 and lower.get_yticklabels()[-1].get_text() == "2+ robots"


def test_profile_refuses_one_axes_for_two_robots_naming_ax(planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    ax = Figure().add_subplot()
    with pytest.raises(ValueError, match="ax: 1 Axes for 2 robots"):
        plot_profiles(scene, plan, ax=ax)
    assert set(plot_profiles(scene, plan, ax=ax, robots=["r2"])) == {"r2"}
    with pytest.raises(ValueError, match="robots: r9 not in the plan; it has r1, r2"):
        plot_profiles(scene, plan, robots=["r9"])


def test_animation_into_the_callers_axes_returns_a_player(planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    fig = Figure()
    ax = fig.add_subplot()
    summary = animate_plan(scene, plan, ax=ax, fps=5, max_frames=20)
    assert summary.animation is not None and summary.figure is fig
    discs = [patch for patch in ax.patches if isinstance(patch, Circle)]
    centre_before = discs[0].center
    summary.animation._func(summary.frames // 2)  # one frame, as the player would draw it
    assert discs[0].center != centre_before, "the robot did not move"
    with pytest.raises(ValueError, match="output"):
        animate_plan(scene, plan)


# -- both styles, into files ---------------------------------------------------------


@pytest.mark.parametrize("style", ["screen", "paper"])
@pytest.mark.parametrize("kind", STILL_KINDS)
def test_every_still_kind_writes_files_in_both_styles(tmp_path: Path, planned: tuple[Scene, Plan], kind: str,
                                                     style: str) -> None:
    scene, plan = planned
    png, pdf = tmp_path / f"{kind}.png", tmp_path / f"{kind}.pdf"
    fig = _draw(kind, scene, plan, png, style=style)
    _draw(kind, scene, plan, pdf, style=style)
    with Image.open(png) as image:
        width, _ = image.size
    data = pdf.read_bytes()
    assert b"/FontFile2" in data and b"/Type3" not in data
    if style == "paper":
        column = "single" if kind == "snapshot" else "double"
        # 300 dpi at the column's width, to the pixel.
        assert width == round(COLUMN_WIDTHS[column] * 300)
        assert fig.get_figwidth() == pytest.approx(COLUMN_WIDTHS[column])
        assert b"STIX" in data or b"Times" in data or b"Nimbus" in data, "not a serif face"
        assert b"DejaVuSans" not in data
    else:
        assert b"DejaVuSans" in data
    assert not _overlaps(_text_extents(fig))


def test_paper_column_can_be_chosen(planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    assert plot_plan(scene, plan, style="paper", column="double").get_figwidth() == pytest.approx(7.16)
    assert plot_profiles(scene, plan, style="paper", column="single").figure.get_figwidth() == pytest.approx(3.5)
    with pytest.raises(ValueError, match="column: 'triple'"):
        plot_plan(scene, plan, style="paper", column="triple")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="style: 'poster'"):
        plot_spacetime(scene, plan, style="poster")


# -- labels ---------------------------------------------------------------------------


def test_labels_at_one_point_are_spread_without_overlap() -> None:
    fig = Figure(figsize=(4.0, 4.0))
    ax = fig.add_subplot()
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    requests = [LabelRequest((5.0, 5.0), f"label {index}", fontsize=8) for index in range(25)]
    annotations = place_labels(ax, requests)
    assert len(annotations) == 25
    extents = _text_extents(fig)
    assert len(extents) == 25
    assert _overlaps(extents) == []
    frame = ax.get_window_extent()
    for _, box in extents:
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1
    # Far ones are tied to their anchor by a leader line.
    assert any(annotation.arrow_patch is not None for annotation in annotations)


def _crowded_scene() -> tuple[Scene, dict[str, Any]]:
    """Twelve thin objects packed into one corner, the plan of make_plan for three of them."""
    document = make_scene().model_dump(mode="json")
    document["objects"] = [
        {"name": f"o{index + 1}", "x": 1.0 + 0.32 * (index % 4), "y": 3.4 + 0.3 * (index // 4), "yaw": 0.4 * index,
         "length": 0.28, "width": 0.06, "height": 0.05 + 0.02 * index} for index in range(12)]
    scene = Scene.from_dict(document)
    return scene, make_plan(scene)


@pytest.mark.parametrize("style", ["screen", "paper"])
def test_snapshot_labels_of_a_crowded_scene_do_not_overlap(style: str) -> None:
    scene, plan = _crowded_scene()
    fig = plot_plan(scene, plan, style=style)
    extents = _text_extents(fig)
    texts = {text.get_text() for text, _ in extents}
    assert {"o1 r1:1", "o3 r1:2", "o2 r2:1", "o12", "depot"} <= texts
    assert _overlaps(extents) == []


def test_scene_labels_do_not_overlap_and_name_every_object() -> None:
    scene, _ = _crowded_scene()
    extents = _text_extents(plot_scene(scene, style="paper"))
    assert {f"o{index}" for index in range(1, 13)} <= {text.get_text() for text, _ in extents}
    assert _overlaps(extents) == []


def test_depot_label_is_not_covered_by_a_robot(planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    for fig in (plot_plan(scene, plan), plot_plan(scene, plan, times=[0.0]), plot_scene(scene)):
        extents = dict((text.get_gid(), box) for text, box in _text_extents(fig))
        depot = extents["depot-label"]
        xmin, ymin, xmax, ymax = scene.depot_bounds()
        ax = fig.axes[0]
        (left, bottom), (right, top) = ax.transData.transform([(xmin, ymin), (xmax, ymax)])
        assert left <= depot.x0 and depot.x1 <= right and bottom <= depot.y0 and depot.y1 <= top, "not in the depot"
        for disc in (patch for patch in ax.patches if isinstance(patch, Circle)):
            box = disc.get_window_extent()
            assert min(box.x1, depot.x1) <= max(box.x0, depot.x0) or min(box.y1, depot.y1) <= max(box.y0, depot.y0)


# -- snapshot ---------------------------------------------------------------------------


def test_default_snapshot_times_catch_robots_moving() -> None:
    scene = make_scene()
    plan = make_plan(scene)
    trajectories = plan_trajectories(plan)
    times = moving_snapshot_times(trajectories, plan["makespan"])
    assert len(times) == 3 and times == sorted(times)
    for time in times:
        moving = 0
        for t, x, y, _ in trajectories.values():
            k = min(int(np.searchsorted(t, time)), len(t) - 1)
            moving += math.hypot(x[k] - x[k - 1], y[k] - y[k - 1]) / (t[k] - t[k - 1]) > 0.05
        assert moving >= 1, f"both robots are parked at {time} s"
    # At t = 0 both robots are parked in the depot: the old default showed that.
    assert 0.0 not in times


def test_default_snapshot_times_prefer_times_when_all_robots_move() -> None:
    # Over 30 s r1 drives all the time; r2 only from 4 to 6 s.
    t = np.arange(0.0, 30.0 + 1e-9, 0.05)
    r2_x = np.interp(t, [0.0, 4.0, 6.0, 30.0], [0.0, 0.0, 1.6, 1.6])
    trajectories = {"r1": (t, 0.5 * t, np.zeros_like(t), np.zeros_like(t)),
                    "r2": (t, r2_x, np.ones_like(t), np.zeros_like(t))}
    first, second, third = moving_snapshot_times(trajectories, 30.0)
    assert 4.0 < first < 6.0, "in the first third, the time both move"
    assert 10.0 <= second <= 20.0 and 20.0 <= third <= 30.0


def test_snapshot_legend_names_every_kind_of_mark(planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    fig = plot_plan(scene, plan)
    (legend,) = fig.legends
    labels = [text.get_text() for text in legend.get_texts()]
    assert labels[0].startswith("r1 path:") and labels[1].startswith("r2 path:")
    for mark in ("robot at the time beside it", "where it stood to pick", "to the object picked", "depot"):
        assert mark in labels
    assert any("1st pick" in label for label in labels)
    # Legend colours tell the truth: each robot's entry has the robot's colour.
    for index, handle in enumerate(legend.legend_handles[:2]):
        assert to_rgb(handle.get_color()) == to_rgb(robot_colour(index))  # type: ignore[union-attr]


def test_fixed_height_scale_shades_equal_heights_alike_across_scenes() -> None:
    low_scene = make_scene()
    document = low_scene.model_dump(mode="json")
    document["objects"].append({"name": "o4", "x": 4.0, "y": 4.0, "yaw": 0.0, "length": 0.3, "width": 0.2,
                                "height": 0.6})
    tall_scene = Scene.from_dict(document)

    def shade(scene: Scene, **options: Any) -> tuple[float, ...]:
        fig = plot_scene(scene, **options)
        (patch,) = [patch for patch in fig.axes[0].patches if patch.get_gid() == "object:o1"]
        return tuple(patch.get_facecolor())

    assert shade(low_scene) != shade(tall_scene), "per-scene scales differ"
    assert shade(low_scene, heights=(0.0, 0.8)) == shade(tall_scene, heights=(0.0, 0.8))
    with pytest.raises(ValueError, match="heights"):
        plot_scene(low_scene, heights=(0.3, 0.1))


# -- profile and space-time -------------------------------------------------------------


def test_profile_has_one_row_per_robot_and_honours_the_window(planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    result = plot_profiles(scene, plan, start=10.0, end=30.0)
    assert result.figure is not None
    rows = [ax for ax in result.figure.axes if ax.get_ylabel()]
    assert [ax.get_ylabel().split("\n")[0] for ax in rows] == ["r1", "r2"]
    for ax in rows:
        assert ax.get_xlim() == pytest.approx((10.0, 30.0))
    assert len(result.figure.legends) == 1, "one legend for the figure"
    # Peaks are over the window only.
    t, x, y, _ = plan_trajectories(plan.to_json())["r1"]
    speed_times, speed, _, _ = kinematic_profiles(t, x, y)
    inside = (speed_times >= 10.0) & (speed_times <= 30.0)
    assert result["r1"].peak_speed == pytest.approx(float(np.nanmax(speed[inside])))
    with pytest.raises(ValueError, match="end: 999 s is outside the plan"):
        plot_profiles(scene, plan, end=999.0)


def test_window_maximum_equals_a_brute_force() -> None:
    rng = np.random.default_rng(3)
    times = np.sort(rng.uniform(0.0, 10.0, 400))
    values = rng.uniform(0.0, 1.0, 400)
    values[17] = np.nan
    edges, maxima = window_maximum(times, values, 0.0, 10.0, width=0.5)
    assert len(edges) == 21 and edges[-1] == pytest.approx(10.0)
    for k in range(20):
        inside = (times >= edges[k]) & (times < edges[k + 1]) & np.isfinite(values)
        expected = float(values[inside].max()) if inside.any() else 0.0
        assert maxima[k] == pytest.approx(expected)


def test_spacetime_exit_band_is_neutral_grey(planned: tuple[Scene, Plan]) -> None:
    scene, plan = planned
    fig = plot_spacetime(scene, plan).figure
    assert fig is not None
    band = [patch for patch in fig.axes[0].patches if patch.get_facecolor()[3] > 0 and patch.get_fill()]
    robot_colours = {to_rgb(robot_colour(index)) for index in range(len(scene.robots))}
    for patch in band:
        red, green, blue = to_rgb(patch.get_facecolor())
        assert red == green == blue, "the exit band takes no hue"
        assert (red, green, blue) not in robot_colours


# -- animation --------------------------------------------------------------------------


def test_animation_fps_speed_and_dpi_set_frames_and_size(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = make_scene()
    plan = make_plan(scene)
    output = tmp_path / "plan.gif"
    summary = animate_plan(scene, plan, output, fps=4, speedup=10.0, dpi=40, progress=True)
    # 37.2 s at 10x and 4 fps: frames 2.5 plan seconds apart, 0 to 37.2 s.
    assert summary.frames == math.ceil(plan["makespan"] / 2.5) + 1
    assert summary.size == (512, 288)
    with Image.open(output) as gif:
        assert gif.n_frames == summary.frames and gif.size == (512, 288)
        assert gif.info["duration"] == 250
    assert "frame" in capsys.readouterr().err, "no progress bar"


def test_animation_of_the_callers_figure_is_written_at_its_size(tmp_path: Path) -> None:
    scene = make_scene()
    fig = Figure(figsize=(4.0, 3.0), dpi=72)
    ax = fig.add_subplot()
    summary = animate_plan(scene, make_plan(scene), tmp_path / "mine.gif", ax=ax, max_frames=4, dpi=50,
                           progress=False)
    assert summary.size == (200, 150) and summary.figure is fig
    assert fig.dpi == 72, "the caller's dpi is given back"
    with Image.open(tmp_path / "mine.gif") as gif:
        assert gif.size == (200, 150) and gif.n_frames == summary.frames


def test_animation_default_frame_is_1280_pixels_wide(tmp_path: Path) -> None:
    scene = make_scene()
    summary = animate_plan(scene, make_plan(scene), tmp_path / "plan.gif", max_frames=3, progress=False)
    assert summary.size == (1280, 720)
    with pytest.raises(ValueError, match="dpi"):
        animate_plan(scene, make_plan(scene), tmp_path / "other.gif", dpi=5)
    with pytest.raises(ValueError, match="fps"):
        animate_plan(scene, make_plan(scene), tmp_path / "other.gif", fps=0)
    assert not (tmp_path / "other.gif").exists()


def test_animation_text_is_readable_and_apart_at_1280_pixels(tmp_path: Path) -> None:
    scene, plan = _crowded_scene()
    summary = animate_plan(scene, plan, tmp_path / "plan.gif", max_frames=2, progress=False)
    assert summary.figure is not None
    extents = _text_extents(summary.figure)
    heights = [box.height for _, box in extents]
    assert min(heights) >= 11.0, f"text {min(heights):.1f} px high"
    assert _overlaps([(text, box) for text, box in extents if str(text.get_gid()).startswith(("label:", "depot"))]) \
        == []


# -- the command line ---------------------------------------------------------------------


@pytest.mark.parametrize(("arguments", "named"), [
    (["--kind", "snapshot", "--fps", "5"], "--fps"),
    (["--kind", "animation", "--speed", "-1"], "--speed"),
    (["--kind", "animation", "--dpi", "5"], "--dpi"),
    (["--kind", "animation", "--speed", "0.1"], "--speed 0.1: at --fps 10"),
    (["--kind", "profile", "--from", "30", "--to", "20"], "--to"),
    (["--kind", "profile", "--to", "9999"], "--to"),
    (["--kind", "spacetime", "--heights", "0,1"], "--heights"),
    (["--kind", "snapshot", "--heights", "0.3,0.1"], "--heights"),
    (["--kind", "snapshot", "--column", "single"], "--column"),
    (["--kind", "snapshot", "--style", "poster"], "--style"),
])
def test_cli_refuses_bad_figure_options_naming_them(tmp_path: Path, plan_file: Path, arguments: list[str],
                                                    named: str) -> None:
    output = tmp_path / ("figure.gif" if "animation" in arguments else "figure.png")
    result = CliRunner().invoke(main, ["plot", str(plan_file), "--scene", str(SCENE_PATH), *arguments,
                                       "-o", str(output)])
    assert result.exit_code == 2, result.output
    assert named in result.output
    assert not output.exists()


@pytest.mark.parametrize("kind", [*STILL_KINDS, "animation"])
def test_cli_writes_every_kind_in_paper_style(tmp_path: Path, plan_file: Path, kind: str) -> None:
    output = tmp_path / ("figure.gif" if kind == "animation" else "figure.png")
    extra = {"animation": ["--fps", "2", "--speed", "20", "--dpi", "30"],
             "profile": ["--from", "5", "--to", "25"], "spacetime": ["--from", "5"],
             "snapshot": ["--heights", "0,0.5", "--column", "double"]}[kind]
    result = CliRunner().invoke(main, ["plot", str(plan_file), "--scene", str(SCENE_PATH), "--kind", kind,
                                       "--style", "paper", *extra, "-o", str(output)])
    assert result.exit_code == 0, result.output
    with Image.open(output) as image:
        width = image.size[0]
    expected = {"animation": 384, "snapshot": 2148, "profile": 2148, "spacetime": 2148}[kind]
    assert width == expected


def test_the_python_example_of_docs_figures_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import re

    text = (ROOT / "docs" / "figures.md").read_text()
    example = re.search(r"```python\n(.*?)```", text, re.S)
    assert example is not None
    code = example.group(1).replace('"scenes/special/', f'"{ROOT}/scenes/special/')
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/figures.md", "exec"), {})
    assert (tmp_path / "snapshot.pdf").read_bytes().startswith(b"%PDF")
    with Image.open(tmp_path / "mine.png") as image:
        assert image.size == (1000, 600)
