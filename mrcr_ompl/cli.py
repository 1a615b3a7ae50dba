"""The ``mrcr`` command line (SPEC section 5), thin over the library.

Exit codes: 0 done; 2 bad input (the message names the field); 3 the instance is
infeasible (the message names the object or robot); 4 no solution within the time
limit; 1 an internal error (a bug: it says so and where). Results go only to the
files the user names, and they are written whole or not at all.
"""

from __future__ import annotations

import functools
import json
import sys
import traceback
from pathlib import Path
from typing import Callable, NoReturn

import click
from tqdm import tqdm

from mrcr_ompl.scene import Scene, SceneError

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_TIMEOUT = 0, 1, 2, 3, 4


def _fail(code: int, message: str) -> NoReturn:
    click.echo(f"mrcr: {message}", err=True)
    sys.exit(code)


def _load_scene(path: str) -> Scene:
    try:
        return Scene.load(path)
    except SceneError as error:
        _fail(EXIT_BAD_INPUT, f"{path}: {error}")


def _check_output(path: str, suffixes: tuple[str, ...], option: str) -> Path:
    output = Path(path)
    if output.suffix.lower() not in suffixes:
        _fail(EXIT_BAD_INPUT, f"{option} {path}: must end in {' or '.join(suffixes)}")
    if not output.parent.exists():
        _fail(EXIT_BAD_INPUT, f"{option} {path}: folder {output.parent} does not exist")
    return output


def _guard(action: Callable[[], None]) -> None:
    """Run a command body, mapping unexpected exceptions to exit code 1."""
    try:
        action()
    except SystemExit:
        raise
    except KeyboardInterrupt:
        _fail(EXIT_INTERNAL, "interrupted")
    except Exception as error:  # noqa: BLE001 - the last line of defence, reported as a bug
        frame = traceback.extract_tb(error.__traceback__)[-1]
        _fail(EXIT_INTERNAL, f"internal error (a bug) in {Path(frame.filename).name}:{frame.lineno}: "
                             f"{type(error).__name__}: {error}")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mrcr-ompl")
def main() -> None:
    """Multi-robot clutter removal: plan, validate, generate and plot."""


@main.command()
@click.argument("scene_path", metavar="SCENE", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, help="Plan file to write (.json).")
@click.option("--task", default="dp", show_default=True, help="Task planner: greedy, dp, single, exhaustive.")
@click.option("--motion", default="vg", show_default=True,
              help="Motion planner: vg (robots wait at the depot until their trip is clear) or vg-rvo "
                   "(robots move at once, ORCA resolves conflicts).")
@click.option("--lookahead/--no-lookahead", default=True, show_default=True,
              help="Count objects other robots are about to lift as gone from their lift time.")
@click.option("--seed", default=0, show_default=True, type=int, help="Random seed (recorded in the plan).")
@click.option("--time-limit", type=float, default=None, help="Wall-clock limit in seconds.")
@click.option("--figure", default=None, help="Also write a snapshot figure (.png or .pdf).")
def plan(scene_path: str, output: str, task: str, motion: str, lookahead: bool, seed: int,
         time_limit: float | None, figure: str | None) -> None:
    """Plan SCENE and write a validated mrcr-plan/1 file."""
    from mrcr_ompl.planning import InfeasibleScene, InvalidPlanError, PlanningFailure, PlanRequest, plan_scene

    scene = _load_scene(scene_path)
    plan_path = _check_output(output, (".json",), "--output")
    figure_path = _check_output(figure, (".png", ".pdf", ".svg"), "--figure") if figure else None
    if time_limit is not None and not time_limit > 0:
        _fail(EXIT_BAD_INPUT, f"--time-limit {time_limit}: must be positive")

    def body() -> None:
        # A bar on a terminal, nothing when piped (tqdm's disable=None).
        with tqdm(total=1, desc=f"{task}", unit="step", disable=None, leave=False) as bar:
            def progress(done: int, total: int) -> None:
                bar.total = total
                bar.update(done - bar.n)

            try:
                result = plan_scene(scene, PlanRequest(task, motion, lookahead, seed, time_limit), progress)
            except InfeasibleScene as error:
                _fail(EXIT_INFEASIBLE, f"{scene_path}: infeasible: {error}")
            except PlanningFailure as error:
                _fail(EXIT_TIMEOUT, f"{scene_path}: no plan: {error}")
            except InvalidPlanError as error:
                _fail(EXIT_INTERNAL, f"internal error (a bug): {error}")
            except ValueError as error:
                _fail(EXIT_BAD_INPUT, str(error))
        result.save(plan_path)
        message = (f"{plan_path}: {task}/{motion} plan, makespan {result.makespan:.2f} s "
                   f"(predicted {result.stats['predicted_makespan']:.2f} s, lower bound "
                   f"{result.stats['lower_bound']:.2f} s), planned in {result.planning_time:.2f} s")
        if figure_path is not None:
            from mrcr_ompl.plot import plot_plan

            plot_plan(scene, result.to_json(), figure_path)
            message += f"; figure {figure_path}"
        click.echo(message)

    _guard(body)


@main.command()
@click.argument("plan_path", metavar="PLAN", type=click.Path(dir_okay=False))
@click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False), help="The plan's scene.")
def validate(plan_path: str, scene_path: str) -> None:
    """Check PLAN against every rule of SPEC section 4 (exit 0 valid, 2 invalid)."""
    from mrcr_ompl.validate import validate_plan

    scene = _load_scene(scene_path)
    try:
        document = json.loads(Path(plan_path).read_text())
    except OSError as error:
        _fail(EXIT_BAD_INPUT, f"{plan_path}: cannot be read ({error.strerror})")
    except json.JSONDecodeError as error:
        _fail(EXIT_BAD_INPUT, f"{plan_path}: not valid JSON ({error})")

    def body() -> None:
        report = validate_plan(document, scene)
        if not report.valid:
            _fail(EXIT_BAD_INPUT, f"{plan_path}: invalid plan:\n{report.summary()}")
        click.echo(f"{plan_path}: valid (makespan {document.get('makespan')} s)")

    _guard(body)


PLOT_KINDS = ("snapshot", "spacetime", "profile", "animation")


@main.command()
@click.argument("inputs", nargs=-1, required=True, metavar="(SCENE | PLAN --scene SCENE)")
@click.option("--scene", "scene_path", default=None, help="The scene of a plan file.")
@click.option("--kind", type=click.Choice(PLOT_KINDS), default="snapshot", show_default=True,
              help="Figure kind: snapshot (of a scene or a plan); spacetime (exit use over time), profile "
                   "(speed and acceleration) or animation (of a plan).")
@click.option("-o", "--output", required=True,
              help="Figure file (.png, .pdf or .svg; .gif, or .mp4 with ffmpeg, for --kind animation).")
@click.option("--at", "times", default=None,
              help="Snapshot of a plan: comma-separated times in seconds at which to draw the robots.")
def plot(inputs: tuple[str, ...], scene_path: str | None, kind: str, output: str, times: str | None) -> None:
    """Draw a scene, or a plan on its scene."""
    from mrcr_ompl import plot as figures

    snapshot_times = None
    if times is not None:
        try:
            snapshot_times = [float(value) for value in times.split(",") if value.strip()]
        except ValueError:
            _fail(EXIT_BAD_INPUT, f"--at {times}: give comma-separated times in seconds")
        if kind != "snapshot" or scene_path is None:
            _fail(EXIT_BAD_INPUT, "--at applies to a plan snapshot (PLAN --scene SCENE --kind snapshot)")

    if len(inputs) != 1:
        _fail(EXIT_BAD_INPUT, "give one SCENE, or one PLAN with --scene")
    if scene_path is None and kind != "snapshot":
        _fail(EXIT_BAD_INPUT, f"--kind {kind} draws a plan: give PLAN --scene SCENE "
                              f"(a scene alone has only --kind snapshot)")
    suffixes = tuple(figures.ANIMATION_FORMATS) if kind == "animation" else tuple(figures.FIGURE_FORMATS)
    figure_path = _check_output(output, suffixes, "--output")
    if scene_path is None:
        scene = _load_scene(inputs[0])
        _guard(lambda: figures.plot_scene(scene, figure_path))
        click.echo(f"{figure_path}: {kind} written")
        return

    scene = _load_scene(scene_path)
    try:
        document = json.loads(Path(inputs[0]).read_text())
    except (OSError, json.JSONDecodeError) as error:
        _fail(EXIT_BAD_INPUT, f"{inputs[0]}: cannot be read as a plan ({error})")
    if not isinstance(document, dict):
        _fail(EXIT_BAD_INPUT, f"{inputs[0]}: not a plan (a JSON object is expected)")
    draw = {"snapshot": functools.partial(figures.plot_plan, times=snapshot_times), "spacetime": figures.plot_spacetime,
            "profile": figures.plot_profiles, "animation": figures.animate_plan}[kind]

    def body() -> None:
        try:
            result = draw(scene, document, figure_path)
        except ValueError as error:  # e.g. an .mp4 without ffmpeg
            _fail(EXIT_BAD_INPUT, str(error))
        detail = ""
        if isinstance(result, figures.AnimationSummary):
            detail = f" ({result.frames} frames at {result.fps:g} fps, {result.speedup:g}x real time)"
        click.echo(f"{figure_path}: {kind} written{detail}")

    _guard(body)


@main.group("scene")
def scene_group() -> None:
    """Generate and validate scene files."""


@scene_group.command("validate")
@click.argument("scene_path", metavar="SCENE", type=click.Path(dir_okay=False))
def scene_validate(scene_path: str) -> None:
    """Check a scene file (exit 0 valid, 2 invalid with the field named)."""
    scene = _load_scene(scene_path)
    click.echo(f"{scene_path}: valid ({len(scene.robots)} robots, {len(scene.objects)} objects)")


@scene_group.command("generate")
@click.option("--kind", type=click.Choice(["clutter", "scattered"]), required=True)
@click.option("--robots", type=click.IntRange(1, 8), required=True, help="Number of robots k.")
@click.option("--objects", type=click.IntRange(0, 40), required=True, help="Number of objects n.")
@click.option("--seed", type=int, required=True)
@click.option("--exit-side", type=click.Choice(["south", "north", "west", "east"]), default="south",
              show_default=True)
@click.option("--exit-width", type=float, default=None, help="Exit width in metres (default by k).")
@click.option("--size", type=float, default=None, help="Workspace side in metres (default by n).")
@click.option("--feasible/--any", default=True, show_default=True,
              help="Resample until every object can be removed by the planner's rules.")
@click.option("-o", "--output", required=True, help="Scene file to write (.json).")
def scene_generate(kind: str, robots: int, objects: int, seed: int, exit_side: str, exit_width: float | None,
                   size: float | None, feasible: bool, output: str) -> None:
    """Generate a seeded, deterministic scene modelled on the seed paper."""
    from mrcr_ompl.generate import generate_scene

    path = _check_output(output, (".json",), "--output")

    def body() -> None:
        from mrcr_ompl.feasibility import removable

        try:
            scene = generate_scene(kind, robots, objects, seed, exit_side=exit_side, exit_width=exit_width,
                                   workspace_size=size, feasibility=removable if feasible else None)
        except ValueError as error:
            _fail(EXIT_BAD_INPUT, str(error))
        scene.save(path)
        click.echo(f"{path}: {scene.name}")

    _guard(body)


if __name__ == "__main__":
    main()
