"""The ``mrcr`` command line, thin over the library.

Exit codes: 0 done; 2 bad input (the message names the field); 3 the instance is
infeasible (the message names the object or robot); 4 no solution within the time
limit; 1 an internal error (a bug: it says so and where). A sweep (compare,
bench) in which a run crashed writes its outputs, lists the crashed runs and
exits 1. Bad input is found before any work starts: options when the command
line is read, outputs (folder there, new file possible) before planning.
Results go only to the files the user names, and they are written whole or not
at all.
"""

from __future__ import annotations

import functools
import math
import os
import shlex
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn, cast

import click
from tqdm import tqdm

from mrcr_ompl.scene import Scene, SceneError

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_TIMEOUT = 0, 1, 2, 3, 4


def _fail(code: int, message: str) -> NoReturn:
    click.echo(f"mrcr: {message}", err=True)
    sys.exit(code)


def _load_scene(path: str) -> Scene:
    """The scene file ``path``, or, when there is no such file, the bundled scene
    of that name (``mrcr scene list``)."""
    if not Path(path).exists():
        from mrcr_ompl.bundled import scene_names, scene_path

        if path.removesuffix(".json").rpartition("/")[2] in scene_names():
            try:
                path = str(scene_path(path))
            except KeyError:
                pass  # another folder: the reader says the file is missing
    try:
        return Scene.load(path)
    except SceneError as error:  # the message starts with the file
        _fail(EXIT_BAD_INPUT, str(error))


def _load_plan_document(path: str) -> dict[str, Any]:
    """A plan file's JSON object, for the validator and the plots to check."""
    from mrcr_ompl.documents import DocumentError
    from mrcr_ompl.plan_format import read_plan_document

    try:
        return read_plan_document(path)
    except DocumentError as error:  # the message starts with the file
        _fail(EXIT_BAD_INPUT, str(error))


def _check_output(path: str, suffixes: tuple[str, ...], option: str) -> Path:
    """The output file ``path`` of ``option``, checked before any work starts: its
    suffix, and that it can be written (exit 2 naming the option otherwise)."""
    output = Path(path)
    if output.suffix.lower() not in suffixes:
        _fail(EXIT_BAD_INPUT, f"{option} {path}: must end in {' or '.join(suffixes)}")
    _check_writable_file(output, f"{option} {path}")
    return output


def _check_writable_file(output: Path, label: str) -> None:
    """Refuse an output file that could not be written: a folder, or a file in a
    folder that is missing or cannot be written. Files are written through a
    temporary file in the same folder and a rename, so the folder decides."""
    if output.is_dir():
        _fail(EXIT_BAD_INPUT, f"{label}: is a folder, not a file")
    _check_writable_folder(output.parent, label)


def _check_writable_folder(folder: Path, label: str) -> None:
    """Refuse a folder that is missing, not a folder, or that this process cannot
    create files in. The last is tried, not inferred from permission bits (which
    say nothing for root, or on a read-only file system): with O_TMPFILE, where
    the file system has it, the trial leaves no name in the folder even for an
    instant."""
    if not folder.exists():
        _fail(EXIT_BAD_INPUT, f"{label}: folder {folder} does not exist")
    if not folder.is_dir():
        _fail(EXIT_BAD_INPUT, f"{label}: {folder} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        _fail(EXIT_BAD_INPUT, f"{label}: cannot write in folder {folder} ({error.strerror or error})")


def _check_journal(db_path: Path, journal: Path) -> None:
    """Refuse a sweep's journal (appended to in place, next to the database) that
    could not be appended to, and a lock file that could not be made."""
    from mrcr_ompl.bench.runner import lock_path

    if journal.is_dir():
        _fail(EXIT_BAD_INPUT, f"--db {db_path}: its journal {journal} is a folder")
    if journal.exists() and not os.access(journal, os.W_OK):
        _fail(EXIT_BAD_INPUT, f"--db {db_path}: its journal {journal} cannot be appended to (no write permission)")
    if lock_path(db_path).is_dir():
        _fail(EXIT_BAD_INPUT, f"--db {db_path}: its lock file {lock_path(db_path)} is a folder")


def _fail_if_runs_crashed(crashed: list[str], total: int, status: str, journal: Path) -> None:
    """End a sweep with exit 1 if any of its runs crashed (``crashed`` describes
    each): its outputs are written all the same, but a crash is a bug of a
    planner or of the run machinery, or a run over its limits, never a result to
    pass over in silence."""
    if not crashed:
        return
    shown = "\n  ".join(crashed[:3]) + (f"\n  ... and {len(crashed) - 3} more" if len(crashed) > 3 else "")
    _fail(EXIT_INTERNAL, f"{len(crashed)} of {total} runs crashed (status {status!r} in the outputs and in "
                         f"{journal}; they are not run again while the journal keeps them):\n  {shown}")


def _command_line(db_path: Path) -> str:
    """This command's line, for the lock of a sweep: whoever finds it held reads it."""
    context = click.get_current_context()
    arguments = sys.argv[1:]
    if arguments[:1] == [context.info_name]:
        return f"{context.find_root().info_name or 'mrcr'} {shlex.join(arguments)}"
    return f"{context.command_path} --db {db_path}"  # called from Python, not from a shell


@contextmanager
def _sweep_lock(db_path: Path, outputs: list[Path]) -> Iterator[None]:
    """Hold the lock of the sweep writing ``db_path`` (exit 2 naming the holder if
    another sweep holds it); say what was left by a sweep that was killed."""
    from mrcr_ompl.bench.runner import SweepLocked, sweep_lock

    try:
        with sweep_lock(db_path, _command_line(db_path), outputs) as lock:
            if lock.previous is not None:
                click.echo(f"mrcr: {db_path}: took over the lock left by {lock.previous.describe()}, "
                           f"which has ended", err=True)
            if lock.removed:
                click.echo(f"mrcr: removed {len(lock.removed)} temporary file(s) a killed sweep left: "
                           f"{', '.join(str(path) for path in lock.removed)}", err=True)
            yield
    except SweepLocked as error:
        _fail(EXIT_BAD_INPUT, f"--db {db_path}: {error}; wait for it to end, or give another --db")


@contextmanager
def _run_progress(total: int, label: str) -> Iterator[Callable[[str, str], None]]:
    """Report finished runs of a sweep: a tqdm bar on a terminal, one plain line
    per run on stderr otherwise (piped, under nohup), so a log shows progress as
    it happens. Yields ``report(run, outcome)``."""
    terminal = sys.stderr.isatty()
    with tqdm(total=total, desc=label, unit="run", disable=not terminal, leave=False) as bar:
        done = 0

        def report(run: str, outcome: str) -> None:
            nonlocal done
            done += 1
            if terminal:
                bar.set_postfix_str(f"{run}: {outcome.split()[0]}")
                bar.update(1)
            else:
                click.echo(f"{label}: {done}/{total} {run}: {outcome}", err=True)

        yield report


def _show_cache_warnings() -> None:
    """Print the oracle cache's warnings (rows it refused and recomputed) on stderr."""
    import logging

    handler = logging.StreamHandler(sys.stderr)
    handler.set_name("mrcr-cli")
    handler.setFormatter(logging.Formatter("mrcr: %(message)s"))
    cache_logger = logging.getLogger("mrcr_ompl.oracle.cache")
    for old in [old for old in cache_logger.handlers if old.get_name() == "mrcr-cli"]:
        cache_logger.removeHandler(old)
    cache_logger.addHandler(handler)
    cache_logger.setLevel(logging.WARNING)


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


#: The longest time limit accepted, in seconds (about 11.6 days): a run's
#: wall-clock guard must stay a time the watchdog can arm.
MAX_TIME_LIMIT = 1e6
#: The largest seed accepted: it fits the SQLite INTEGER of the benchmark databases.
MAX_SEED = 2**63 - 1


class _Bounded(click.ParamType):
    """A finite number in ``(low, high]`` (``[low, high]`` with ``low_closed``),
    refused at parse time otherwise; click names the option in its message and
    exits 2. Unlike ``click.FloatRange`` it refuses NaN."""

    name = "number"

    def __init__(self, low: float, high: float, unit: str, *, low_closed: bool = False) -> None:
        self.low, self.high, self.unit, self.low_closed = low, high, unit, low_closed
        self.name = unit  # the metavar in --help

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> float:
        try:
            number = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number ({self.unit})", param, ctx)
        above_low = number >= self.low if self.low_closed else number > self.low
        if not (above_low and number <= self.high):  # also refuses NaN
            interval = f"{'[' if self.low_closed else '('}{self.low:g}, {self.high:g}]"
            self.fail(f"{value} is not in {interval} {self.unit}", param, ctx)
        return number


TIME_LIMIT = _Bounded(0.0, MAX_TIME_LIMIT, "seconds")
SEED = click.IntRange(0, MAX_SEED)


class _RegistryHelpOption(click.Option):
    """An option whose help names a registry's entries, built only when help is shown.

    The registries import numpy and the planning modules (the task planners also
    OR-Tools, about half a second); ``mrcr --help`` and the other commands must
    not wait for them.
    """

    def __init__(self, *args: Any, help_text: Callable[[], str], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._help_text = help_text

    def get_help_record(self, ctx: click.Context) -> tuple[str, str] | None:
        if self.help is None:
            self.help = self._help_text()
        return super().get_help_record(ctx)


def _task_planner_help() -> str:
    from mrcr_ompl.task.registry import task_planner_help

    return f"Task planner: {task_planner_help()}."


def _motion_planner_help() -> str:
    from mrcr_ompl.execution.registry import motion_planner_help

    return f"Motion planner: {motion_planner_help()}."


def _coupled_planners_help() -> str:
    from mrcr_ompl.coupled.planners import coupled_planner_names

    return f"Coupled planners: {', '.join(coupled_planner_names())}, or paths of preset files (planners/*.json)."


def _task_planners_help() -> str:
    from mrcr_ompl.task import TASK_PLANNERS

    return f"Task planners: {', '.join(TASK_PLANNERS)}."


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mrcr-ompl")
def main() -> None:
    """Multi-robot clutter removal: plan, validate, generate and plot."""


@main.command()
@click.argument("scene_path", metavar="SCENE", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, help="Plan file to write (.json).")
@click.option("--task", default="dp", show_default=True, cls=_RegistryHelpOption, help_text=_task_planner_help)
@click.option("--motion", default="vg", show_default=True, cls=_RegistryHelpOption, help_text=_motion_planner_help)
@click.option("--lookahead/--no-lookahead", default=True, show_default=True,
              help="Count objects other robots are about to lift as gone from their lift time.")
@click.option("--seed", default=0, show_default=True, type=SEED, help="Random seed (recorded in the plan).")
@click.option("--time-limit", type=TIME_LIMIT, default=None,
              help=f"Wall-clock limit in seconds, at most {MAX_TIME_LIMIT:g}.")
@click.option("--refine/--no-refine", default=True, show_default=True,
              help="Return the plan that executes best among the planner's candidates, the cost model's "
                   "local optima near them and their neighbours, judged by the executor within the time "
                   "limit (vg and vg-rvo); --no-refine returns the planner's own plan.")
@click.option("--figure", default=None, help="Also write a snapshot figure (.png or .pdf).")
@click.option("--deterministic", is_flag=True,
              help="Write the same bytes for the same scene, options and seed: planning_time 0, no wall-clock "
                   "stats, and execution in the loop stopped by its plan count rather than its clock. Holds when "
                   "no stage is cut by --time-limit; not for cpsat or the coupled motion planners, which plan "
                   "on a clock.")
@click.option("--cache", "cache_path", default=None, metavar="FILE",
              help="The oracle's SQLite cache of paths and drive timings: read, extended, and shared safely by "
                   "processes planning the same scene. A damaged row is recomputed, never used.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Processes execution in the loop executes plans in [default: $MRCR_WORKERS, else the cores "
                   "available, at most 4]. More judge more plans within --time-limit; without a limit the plan "
                   "is the same.")
def plan(scene_path: str, output: str, task: str, motion: str, lookahead: bool, seed: int,
         time_limit: float | None, refine: bool, figure: str | None, deterministic: bool,
         cache_path: str | None, workers: int | None) -> None:
    """Plan SCENE and write a validated mrcr-plan/1 file."""
    from mrcr_ompl.oracle.cache import OracleCacheError
    from mrcr_ompl.pipeline import InfeasibleScene, InvalidPlanError, PlanningFailure, PlanRequest, plan_scene

    scene = _load_scene(scene_path)
    plan_path = _check_output(output, (".json",), "--output")
    figure_path = _check_output(figure, (".png", ".pdf", ".svg"), "--figure") if figure else None
    if cache_path is not None:
        _show_cache_warnings()

    def body() -> None:
        # A bar on a terminal, nothing when piped (tqdm's disable=None).
        with tqdm(total=1, desc=f"{task}", unit="step", disable=None, leave=False) as bar:
            def progress(done: int, total: int) -> None:
                bar.total = total
                bar.update(done - bar.n)

            started = time.perf_counter()
            try:
                result = plan_scene(scene, PlanRequest(task, motion, lookahead, seed, time_limit, refine,
                                                       deterministic, cache_path, workers), progress)
            except OracleCacheError as error:
                _fail(EXIT_BAD_INPUT, f"--cache: {error}")
            except InfeasibleScene as error:
                _fail(EXIT_INFEASIBLE, f"{scene_path}: infeasible: {error}")
            except PlanningFailure as error:
                _fail(EXIT_TIMEOUT, f"{scene_path}: no plan: {error}")
            except InvalidPlanError as error:
                _fail(EXIT_INTERNAL, f"internal error (a bug): {error}")
            except ValueError as error:
                _fail(EXIT_BAD_INPUT, str(error))
        result.save(plan_path)
        # A deterministic plan records no planning time; the user still sees it.
        planned = time.perf_counter() - started if deterministic else result.planning_time
        message = (f"{plan_path}: {task}/{motion} plan, makespan {result.makespan:.2f} s "
                   f"(predicted {result.stats['predicted_makespan']:.2f} s, lower bound "
                   f"{result.stats['lower_bound']:.2f} s), planned in {planned:.2f} s")
        refinement = result.stats.get("refinement")
        if refinement and refinement.get("improvement"):
            beside = (f", {refinement['beside_planner']} of them beside the planner"
                      if refinement.get("beside_planner") else "")
            message += (f"; execution in the loop improved the planner's own plan by {refinement['improvement']:.2f} s "
                        f"({refinement['plans_simulated']} plans simulated{beside})")
        if result.stats.get("task_status") == "timeout-with-solution":
            message += (f"; the search stopped without proving this plan its best (the time limit, or astar's "
                        f"early stop for the loop: {result.stats['task_message']})")
            if deterministic:
                message += "; so another run may find another plan, --deterministic notwithstanding"
        if figure_path is not None:
            from mrcr_ompl.plot import plot_plan

            plot_plan(scene, result, figure_path)
            message += f"; figure {figure_path}"
        click.echo(message)

    _guard(body)


@main.command()
@click.argument("plan_path", metavar="PLAN", type=click.Path(dir_okay=False))
@click.option("--scene", "scene_path", required=True, type=click.Path(dir_okay=False), help="The plan's scene.")
def validate(plan_path: str, scene_path: str) -> None:
    """Check PLAN against every rule of the plan format (exit 0 valid, 2 invalid)."""
    from mrcr_ompl.validate import validate_plan

    scene = _load_scene(scene_path)
    document = _load_plan_document(plan_path)

    def body() -> None:
        report = validate_plan(document, scene)
        if not report.valid:
            _fail(EXIT_BAD_INPUT, f"{plan_path}: invalid plan:\n{report.summary()}")
        click.echo(f"{plan_path}: valid (makespan {document.get('makespan')} s)")

    _guard(body)


PLOT_KINDS = ("snapshot", "spacetime", "profile", "animation")


@main.command()
@click.argument("inputs", nargs=-1, required=True, metavar="(SCENE | PLAN --scene SCENE | QUERY | SOLUTION)")
@click.option("--scene", "scene_path", default=None, help="The scene of a plan file.")
@click.option("--kind", type=click.Choice(PLOT_KINDS), default="snapshot", show_default=True,
              help="Figure kind: snapshot (of a scene or a plan); spacetime (exit use over time), profile "
                   "(speed and acceleration) or animation (of a plan).")
@click.option("-o", "--output", required=True,
              help="Figure file (.png, .pdf or .svg; .gif, or .mp4 with ffmpeg, for --kind animation).")
@click.option("--at", "times", default=None,
              help="Snapshot of a plan: comma-separated times in seconds at which to draw the robots "
                   "(default: three times while the robots move).")
@click.option("--style", "style", type=click.Choice(["screen", "paper"]), default="screen", show_default=True,
              help="screen, or paper: serif fonts and print sizes at column widths.")
@click.option("--column", type=click.Choice(["single", "double"]), default=None,
              help="With --style paper: single (3.5 in) or double (7.16 in) column width "
                   "(default single for a snapshot, double otherwise).")
@click.option("--heights", default=None, metavar="LOW,HIGH",
              help="Snapshot: a fixed object-height colour scale in metres, the same for every figure.")
@click.option("--from", "window_start", type=float, default=None, metavar="SECONDS",
              help="Profile or spacetime: start of the time window shown (default 0).")
@click.option("--to", "window_end", type=float, default=None, metavar="SECONDS",
              help="Profile or spacetime: end of the time window shown (default the makespan).")
@click.option("--fps", type=float, default=None, help="Animation: frames per second of playback (default 10).")
@click.option("--speed", type=float, default=None,
              help="Animation: plan seconds per second of playback (default: fit the plan into 300 frames).")
@click.option("--dpi", type=float, default=None,
              help="Resolution in dots per inch: of a PNG (default 170 screen, 300 paper) or of an animation's "
                   "12.8 x 7.2 in frame (default 100: 1280 x 720 pixels).")
def plot(inputs: tuple[str, ...], scene_path: str | None, kind: str, output: str, times: str | None, style: str,
         column: str | None, heights: str | None, window_start: float | None, window_end: float | None,
         fps: float | None, speed: float | None, dpi: float | None) -> None:
    """Draw a scene, a plan on its scene, a motion query, or a solution mrcr compare kept."""
    from mrcr_ompl import plot as figures

    snapshot_times = None
    if times is not None:
        try:
            snapshot_times = [float(value) for value in times.split(",") if value.strip()]
        except ValueError:
            _fail(EXIT_BAD_INPUT, f"--at {times}: give comma-separated times in seconds")
        if kind != "snapshot" or scene_path is None:
            _fail(EXIT_BAD_INPUT, "--at applies to a plan snapshot (PLAN --scene SCENE --kind snapshot)")
    options = _figure_options(kind, style, column, heights, window_start, window_end, fps, speed, dpi)

    if len(inputs) != 1:
        _fail(EXIT_BAD_INPUT, "give one SCENE, or one PLAN with --scene")
    if scene_path is None and _plot_query_or_solution(inputs[0], kind, output):
        return
    if scene_path is None and kind != "snapshot":
        _fail(EXIT_BAD_INPUT, f"--kind {kind} draws a plan: give PLAN --scene SCENE "
                              f"(a scene alone has only --kind snapshot)")
    suffixes = tuple(figures.ANIMATION_FORMATS) if kind == "animation" else tuple(figures.FIGURE_FORMATS)
    figure_path = _check_output(output, suffixes, "--output")
    if scene_path is None:
        scene = _load_scene(inputs[0])

        def draw_scene() -> None:
            figures.plot_scene(scene, figure_path, **options)

        _guard(draw_scene)
        click.echo(f"{figure_path}: {kind} written")
        return

    scene = _load_scene(scene_path)
    document = _load_plan_document(inputs[0])
    _check_plan_to_draw(inputs[0], document, scene_path, scene)
    if snapshot_times is not None:
        _check_snapshot_times(times or "", snapshot_times, inputs[0], document)
    _check_time_window(window_start, window_end, inputs[0], document)
    if kind == "animation":
        _check_animation_frames(options, document)
    drawers: dict[str, Callable[..., object]] = {
        "snapshot": functools.partial(figures.plot_plan, times=snapshot_times), "spacetime": figures.plot_spacetime,
        "profile": figures.plot_profiles, "animation": figures.animate_plan}
    draw = drawers[kind]

    def body() -> None:
        try:
            result = draw(scene, document, figure_path, **options)
        except ValueError as error:  # e.g. an .mp4 without ffmpeg
            _fail(EXIT_BAD_INPUT, str(error))
        detail = ""
        if isinstance(result, figures.AnimationSummary):
            detail = f" ({result.frames} frames at {result.fps:g} fps, {result.speedup:g}x real time"
            detail += f", {result.size[0]} x {result.size[1]} px)" if result.size != (0, 0) else ")"
        click.echo(f"{figure_path}: {kind} written{detail}")

    _guard(body)


# Which ``mrcr plot`` options each kind takes, by option name.
_KIND_OPTIONS = {"--heights": ("snapshot",), "--from": ("profile", "spacetime"), "--to": ("profile", "spacetime"),
                 "--fps": ("animation",), "--speed": ("animation",)}


def _figure_options(kind: str, style: str, column: str | None, heights: str | None, window_start: float | None,
                    window_end: float | None, fps: float | None, speed: float | None,
                    dpi: float | None) -> dict[str, Any]:
    """The figure function's keyword arguments from ``mrcr plot``'s options,
    checked before any file is read (exit 2 naming the option)."""
    given = {"--heights": heights, "--from": window_start, "--to": window_end, "--fps": fps, "--speed": speed}
    for option, value in given.items():
        if value is not None and kind not in _KIND_OPTIONS[option]:
            _fail(EXIT_BAD_INPUT, f"{option} applies to --kind {' or '.join(_KIND_OPTIONS[option])}, "
                                  f"not {kind}")
    if column is not None and style != "paper":
        _fail(EXIT_BAD_INPUT, f"--column {column} applies to --style paper (the screen style sizes "
                              f"figures to the scene)")
    options: dict[str, Any] = {"style": style}
    if column is not None and kind != "animation":
        options["column"] = column
    elif column is not None:
        _fail(EXIT_BAD_INPUT, "--column applies to still figures; an animation's size is set by --dpi")
    if heights is not None:
        try:
            low, high = (float(value) for value in heights.split(","))
        except ValueError:
            _fail(EXIT_BAD_INPUT, f"--heights {heights}: give LOW,HIGH in metres, e.g. 0.05,0.3")
        if not (math.isfinite(low) and math.isfinite(high) and 0.0 <= low < high):
            _fail(EXIT_BAD_INPUT, f"--heights {heights}: need 0 <= LOW < HIGH, finite, in metres")
        options["heights"] = (low, high)
    for option, value in (("--from", window_start), ("--to", window_end)):
        if value is not None and not (math.isfinite(value) and value >= 0.0):
            _fail(EXIT_BAD_INPUT, f"{option} {value:g}: give a time in seconds, 0 or more")
    if window_start is not None:
        options["start"] = window_start
    if window_end is not None:
        options["end"] = window_end
    if fps is not None:
        if not (math.isfinite(fps) and 0.0 < fps <= 100.0):
            _fail(EXIT_BAD_INPUT, f"--fps {fps:g}: give a frame rate above 0 and at most 100 frames per second")
        options["fps"] = fps
    if speed is not None:
        if not (math.isfinite(speed) and speed > 0.0):
            _fail(EXIT_BAD_INPUT, f"--speed {speed:g}: give a positive factor (plan seconds per second)")
        options["speedup"] = speed
    if dpi is not None:
        top = 600.0 if kind == "animation" else 1200.0
        if not (math.isfinite(dpi) and 10.0 <= dpi <= top):
            _fail(EXIT_BAD_INPUT, f"--dpi {dpi:g}: give a resolution from 10 to {top:g} dots per inch")
        options["dpi"] = dpi
    return options


def _check_animation_frames(options: dict[str, Any], document: dict[str, Any]) -> None:
    """Refuse a ``--speed`` too slow for the plan at ``--fps`` (more than the
    animation's 300 frames), naming both (exit 2)."""
    from mrcr_ompl.plot.animation import DEFAULT_MAX_FRAMES

    makespan = document.get("makespan")
    speed, fps = options.get("speedup"), options.get("fps", 10.0)
    if speed is None or isinstance(makespan, bool) or not isinstance(makespan, (int, float)):
        return
    frames = math.ceil(makespan * fps / speed - 1e-9) + 1
    if frames > DEFAULT_MAX_FRAMES:
        _fail(EXIT_BAD_INPUT, f"--speed {speed:g}: at --fps {fps:g} the {makespan:.1f} s plan needs {frames} frames, "
                              f"more than {DEFAULT_MAX_FRAMES}; raise --speed to at least "
                              f"{makespan * fps / (DEFAULT_MAX_FRAMES - 1):.2f} or lower --fps")


def _check_time_window(window_start: float | None, window_end: float | None, plan_path: str,
                       document: dict[str, Any]) -> None:
    """Refuse a ``--from``/``--to`` window outside the plan or empty (exit 2)."""
    if window_start is None and window_end is None:
        return
    makespan = document.get("makespan")
    if isinstance(makespan, bool) or not isinstance(makespan, (int, float)) or not math.isfinite(makespan):
        _fail(EXIT_BAD_INPUT, f"{plan_path}: makespan: not a finite number of seconds, so --from/--to cannot be "
                              f"checked")
    for option, value in (("--from", window_start), ("--to", window_end)):
        if value is not None and value > makespan:
            _fail(EXIT_BAD_INPUT, f"{option} {value:g}: after the plan's end, {makespan:g} s")
    if window_start is not None and window_end is not None and window_end <= window_start:
        _fail(EXIT_BAD_INPUT, f"--to {window_end:g}: not after --from {window_start:g}")


def _plot_query_or_solution(path: str, kind: str, output: str) -> bool:
    """Draw a motion query or a kept compare solution, if ``path`` is one; False
    for any other file (the scene reader then says what it is)."""
    from mrcr_ompl.coupled.query import MultiRobotQuery, QueryError
    from mrcr_ompl.coupled.solution import QuerySolution
    from mrcr_ompl.documents import DocumentError, document_kind, read_json_document

    try:
        found = document_kind(read_json_document(path, None))
    except DocumentError:
        return False
    if found not in ("query", "solution"):
        return False
    if kind != "snapshot":
        _fail(EXIT_BAD_INPUT, f"--kind {kind} draws a plan; a {found} has only --kind snapshot")
    figure_path = _check_output(output, (".png", ".pdf", ".svg"), "--output")
    try:
        document = MultiRobotQuery.load(path) if found == "query" else QuerySolution.load(path)
    except QueryError as error:
        _fail(EXIT_BAD_INPUT, str(error))

    def body() -> None:
        from mrcr_ompl.coupled import query_figure

        if isinstance(document, QuerySolution):
            query_figure.plot_solution(document, figure_path)
        else:
            query_figure.plot_query(document, figure_path)
        click.echo(f"{figure_path}: {found} figure written")

    _guard(body)
    return True


def _check_plan_to_draw(plan_path: str, document: dict[str, Any], scene_path: str, scene: Scene) -> None:
    """Refuse to draw a plan on a scene it was not made for, or a plan with
    nothing to draw (exit 2). The figure functions draw whatever they are
    given; the command line is where a wrong file is caught."""
    reference = document.get("scene")
    if not (isinstance(reference, dict) and isinstance(reference.get("name"), str)
            and isinstance(reference.get("sha256"), str)):
        _fail(EXIT_BAD_INPUT, f"{plan_path}: scene: missing, or not {{name, sha256}}: it cannot say which scene "
                              f"the plan was made for")
    name, digest = reference["name"], reference["sha256"]
    if name != scene.name or digest != scene.sha256():
        same_name = " (another version of it)" if name == scene.name else ""
        _fail(EXIT_BAD_INPUT, f"{plan_path} was made for scene {name!r} (sha256 {digest[:12]}...), not for "
                              f"{scene_path}: scene {scene.name!r} (sha256 {scene.sha256()[:12]}...){same_name}")
    trajectories = document.get("trajectories")
    if not (isinstance(trajectories, dict) and any(isinstance(samples, dict) and samples.get("t")
                                                   for samples in trajectories.values())):
        _fail(EXIT_BAD_INPUT, f"{plan_path}: trajectories: none with a sample, nothing to draw")
    if scene.objects and not document.get("events"):
        _fail(EXIT_BAD_INPUT, f"{plan_path}: events: none, the plan removes none of the {len(scene.objects)} "
                              f"objects of {scene_path}")


def _check_snapshot_times(option_value: str, snapshot_times: list[float], plan_path: str,
                          document: dict[str, Any]) -> None:
    """Refuse ``--at`` times outside the plan's time range [0, makespan] (exit 2)."""
    if not snapshot_times:
        _fail(EXIT_BAD_INPUT, f"--at {option_value!r}: give at least one time in seconds")
    makespan = document.get("makespan")
    if isinstance(makespan, bool) or not isinstance(makespan, (int, float)) or not math.isfinite(makespan):
        _fail(EXIT_BAD_INPUT, f"{plan_path}: makespan: not a finite number of seconds, so --at cannot be checked")
    outside = [moment for moment in snapshot_times if not 0.0 <= moment <= makespan]
    if outside:
        _fail(EXIT_BAD_INPUT, f"--at {option_value}: {outside[0]:g} s is outside the plan's time range "
                              f"[0, {makespan:g}] s")


@main.group("scene")
def scene_group() -> None:
    """Generate, validate and fetch scene files."""


@scene_group.command("list")
def scene_list() -> None:
    """List the scenes that ship with mrcr-ompl: name, suite, robots and objects."""
    from mrcr_ompl.bundled import scene_folder, scene_names

    for name in scene_names():
        scene = Scene.bundled(name)
        click.echo(f"{name}\t{scene_folder(name)}\t{len(scene.robots)} robots\t{len(scene.objects)} objects")


@scene_group.command("get")
@click.argument("name", metavar="NAME")
@click.option("-o", "--output", required=True, help="Scene file to write (.json).")
def scene_get(name: str, output: str) -> None:
    """Write the bundled scene NAME (see mrcr scene list) to a file."""
    from mrcr_ompl.bundled import scene_path
    from mrcr_ompl.documents import write_text_atomically
    from mrcr_ompl.errors import UnknownName

    path = _check_output(output, (".json",), "--output")
    try:
        source = scene_path(name)
    except UnknownName as error:
        _fail(EXIT_BAD_INPUT, f"NAME: {error}")
    scene = _load_scene(str(source))
    # The file as shipped, byte for byte: its sha256 is what plans of it record.
    _guard(lambda: write_text_atomically(path, source.read_text(encoding="utf-8")))
    click.echo(f"{path}: {scene.name} ({len(scene.robots)} robots, {len(scene.objects)} objects)")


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
@click.option("--seed", type=SEED, required=True)
@click.option("--exit-side", type=click.Choice(["south", "north", "west", "east"]), default="south",
              show_default=True)
@click.option("--exit-width", type=_Bounded(0.0, 1000.0, "metres"), default=None,
              help="Exit width in metres (default by k).")
@click.option("--size", type=_Bounded(0.0, 1000.0, "metres"), default=None,
              help="Workspace side in metres (default by n).")
@click.option("--feasible/--any", default=True, show_default=True,
              help="Resample until every object can be removed by the planner's rules.")
@click.option("-o", "--output", required=True, help="Scene file to write (.json).")
def scene_generate(kind: str, robots: int, objects: int, seed: int, exit_side: str, exit_width: float | None,
                   size: float | None, feasible: bool, output: str) -> None:
    """Generate a seeded, deterministic scene modelled on the seed paper."""
    from mrcr_ompl.generate import SceneKind, generate_scene
    from mrcr_ompl.scene import WallSide

    path = _check_output(output, (".json",), "--output")

    def body() -> None:
        from mrcr_ompl.feasibility import removable

        try:
            # click.Choice has checked both against the literal types' values.
            scene = generate_scene(cast(SceneKind, kind), robots, objects, seed,
                                   exit_side=cast(WallSide, exit_side), exit_width=exit_width,
                                   workspace_size=size, feasibility=removable if feasible else None)
        except ValueError as error:
            _fail(EXIT_BAD_INPUT, str(error))
        scene.save(path)
        click.echo(f"{path}: {scene.name}")

    _guard(body)


@main.group("query")
def query_group() -> None:
    """Make and check motion queries (mrcr-query/1) and the solutions compare keeps."""


def _robot_targets(values: tuple[str, ...], option: str) -> dict[str, Any]:
    """``ROBOT=x,y``, ``ROBOT=OBJECT`` or ``ROBOT=parking`` options by robot (exit 2 naming the option)."""
    from mrcr_ompl.coupled.query_make import parse_target

    targets: dict[str, Any] = {}
    for value in values:
        robot, equals, target = value.partition("=")
        if not equals or not robot.strip() or not target.strip():
            _fail(EXIT_BAD_INPUT, f"{option} {value}: give ROBOT=x,y, ROBOT=OBJECT or ROBOT=parking")
        if robot.strip() in targets:
            _fail(EXIT_BAD_INPUT, f"{option} {value}: robot {robot.strip()!r} is given twice")
        try:
            targets[robot.strip()] = parse_target(target)
        except ValueError as error:
            _fail(EXIT_BAD_INPUT, f"{option} {value}: {error}")
    return targets


def _names(value: str | None) -> list[str] | None:
    return None if value is None else [name.strip() for name in value.split(",") if name.strip()]


def _describe_query(query: Any) -> str:
    scene = query.scene
    moves = ", ".join(f"{scene.robots[index].name} ({query.starts[position][0]:.2f}, {query.starts[position][1]:.2f})"
                      f" -> ({query.goals[position][0]:.2f}, {query.goals[position][1]:.2f})"
                      for position, index in enumerate(query.robot_indices))
    present = bin(query.present).count("1")
    text = f"query {query.name!r} on scene {scene.name!r}: {moves} m; {present} of {len(scene.objects)} objects present"
    if query.standing:
        text += "; standing: " + ", ".join(f"{scene.robots[index].name} at ({x:.2f}, {y:.2f})"
                                           for index, x, y in query.standing)
    return text + f"; time limit {query.time_limit:g} s, seed {query.seed}"


@query_group.command("make")
@click.argument("scene_argument", metavar="[SCENE]", required=False, type=click.Path(dir_okay=False))
@click.option("--from-plan", "plan_path", default=None, type=click.Path(dir_okay=False),
              help="Take the query from a moment of this plan (with --scene and --at or --leg).")
@click.option("--scene", "scene_path", default=None, type=click.Path(dir_okay=False), help="The plan's scene.")
@click.option("--robots", "robot_names", default=None, metavar="NAME[,NAME...]",
              help="The robots that move (default: those given a --start or --goal).")
@click.option("--goal", "goal_options", multiple=True, metavar="ROBOT=TARGET",
              help="A robot's goal: x,y in metres, an object (the grasp pose beside it) or 'parking' (its start "
                   "in the scene, the default for a robot that starts elsewhere). Repeat per robot.")
@click.option("--start", "start_options", multiple=True, metavar="ROBOT=TARGET",
              help="A robot's start, as for --goal (default: parking). A robot starting beside an object carries "
                   "it: the object is gone, unless --present lists it.")
@click.option("--present", "present_names", default=None, metavar="NAME[,NAME...]|none",
              help="The objects in the world (default: every object not carried or --removed).")
@click.option("--removed", "removed_names", default=None, metavar="NAME[,NAME...]",
              help="Objects already removed from the world.")
@click.option("--at", "at_time", type=_Bounded(0.0, 1e9, "seconds", low_closed=True), default=None,
              help="With --from-plan: the moment of the plan, in seconds.")
@click.option("--leg", "leg_option", default=None, metavar="ROBOT:N",
              help="With --from-plan: the moment leg N (from 1) of ROBOT starts, its drive between two events.")
@click.option("--name", "query_name", default=None, help="The query's name (default: the output file's name).")
@click.option("--time-limit", type=TIME_LIMIT, default=10.0, show_default=True,
              help="Seconds a planner may spend on the query.")
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=0, show_default=True,
              help="The query's seed (run i of a comparison uses seed + i).")
@click.option("-o", "--output", required=True, help="Query file to write (.json).")
def query_make(scene_argument: str | None, plan_path: str | None, scene_path: str | None, robot_names: str | None,
               goal_options: tuple[str, ...], start_options: tuple[str, ...], present_names: str | None,
               removed_names: str | None, at_time: float | None, leg_option: str | None, query_name: str | None,
               time_limit: float, seed: int, output: str) -> None:
    """Write a motion query from SCENE (robots, starts, goals, objects present) or
    from a moment of a plan (--from-plan PLAN --scene SCENE --at T | --leg ROBOT:N)."""
    from mrcr_ompl.coupled.query import QueryError
    from mrcr_ompl.coupled.query_make import clearance_warnings, query_from_plan, query_from_scene

    path = _check_output(output, (".json",), "--output")
    name = query_name if query_name is not None else path.stem[:64]
    from_scene_options = {"--robots": robot_names, "--goal": goal_options, "--start": start_options,
                          "--present": present_names, "--removed": removed_names}
    if plan_path is None:
        if scene_argument is None or scene_path is not None:
            _fail(EXIT_BAD_INPUT, "give SCENE, or --from-plan PLAN with --scene SCENE")
        for option, value in (("--at", at_time), ("--leg", leg_option)):
            if value is not None:
                _fail(EXIT_BAD_INPUT, f"{option} applies to a query from a plan (--from-plan PLAN --scene SCENE)")
        scene = _load_scene(scene_argument)
        goals, starts = _robot_targets(goal_options, "--goal"), _robot_targets(start_options, "--start")
        present = _names(present_names)
        if present == ["none"]:
            present = []

        def make() -> Any:
            return query_from_scene(scene, robots=_names(robot_names), goals=goals, starts=starts, present=present,
                                    removed=_names(removed_names) or (), name=name, time_limit=time_limit, seed=seed)
    else:
        if scene_path is None or scene_argument is not None:
            _fail(EXIT_BAD_INPUT, "--from-plan PLAN: give its scene as --scene SCENE (and no SCENE argument)")
        for scene_option, given in from_scene_options.items():
            if given:
                _fail(EXIT_BAD_INPUT, f"{scene_option} applies to a query from a scene; a plan says who moves where")
        if (at_time is None) == (leg_option is None):
            _fail(EXIT_BAD_INPUT, "--from-plan: give the moment as --at SECONDS or --leg ROBOT:N")
        leg = None
        if leg_option is not None:
            robot, colon, number = leg_option.rpartition(":")
            if not colon or not robot or not number.strip().isdigit():
                _fail(EXIT_BAD_INPUT, f"--leg {leg_option}: give ROBOT:N, N a leg number from 1")
            leg = (robot, int(number))
        scene = _load_scene(scene_path)
        document = _load_plan_document(plan_path)
        _check_plan_to_draw(plan_path, document, scene_path, scene)

        def make() -> Any:
            return query_from_plan(document, scene, at=at_time, leg=leg, name=name, time_limit=time_limit, seed=seed)

    def body() -> None:
        try:
            query = make()
        except QueryError as error:
            # The maker names its parameters; here they are options.
            head = error.reason.split(":", 1)[0]
            option = {"goals": "--goal", "starts": "--start", "robots": "--robots", "present": "--present",
                      "removed": "--removed", "at": "--at", "leg": "--leg"}.get(head)
            _fail(EXIT_BAD_INPUT, option + error.reason[len(head):] if option
                  else f"{plan_path or scene_argument}: {error}")
        query.save(path)
        click.echo(f"{path}: {_describe_query(query)}")
        for warning in clearance_warnings(query):
            click.echo(f"mrcr: warning: {path}: {warning}; the sampling planners (drrt, drrt-star, ompl-*) keep "
                       f"that clearance and will call this query invalid, vg-rvo does not", err=True)

    _guard(body)


@query_group.command("validate")
@click.argument("path", metavar="QUERY|SOLUTION", type=click.Path(dir_okay=False))
@click.option("--query", "query_path", default=None, type=click.Path(dir_okay=False),
              help="For a solution: check it against this query file instead of the one it embeds.")
def query_validate(path: str, query_path: str | None) -> None:
    """Check a query file, or a solution mrcr compare kept (its timed path checked
    exactly in its query's world). Exit 0 valid, 2 invalid."""
    from mrcr_ompl.coupled.query import MultiRobotQuery, QueryError
    from mrcr_ompl.coupled.solution import QuerySolution
    from mrcr_ompl.documents import DocumentError, document_kind, read_json_document

    try:
        kind = document_kind(read_json_document(path, None))
    except DocumentError as error:
        _fail(EXIT_BAD_INPUT, str(error))
    if kind not in ("query", "solution"):
        _fail(EXIT_BAD_INPUT, f"{path}: format: not a query (mrcr-query/1) or a solution (mrcr-solution/1)")
    if kind == "query" and query_path is not None:
        _fail(EXIT_BAD_INPUT, "--query applies to a solution file")
    try:
        if kind == "query":
            query = MultiRobotQuery.load(path)
            click.echo(f"{path}: valid {_describe_query(query)}")
            return
        solution = QuerySolution.load(path)
        against = MultiRobotQuery.load(query_path) if query_path is not None else None
    except QueryError as error:
        _fail(EXIT_BAD_INPUT, str(error))

    def body() -> None:
        problems = solution.check(against)
        what = (f"solution of query {solution.query.name!r} by {solution.planner} run {solution.run} (seed "
                f"{solution.seed}): {len(solution.trajectory.t)} samples, makespan {solution.makespan:.2f} s, "
                f"cost {solution.path_length:.2f} m")
        if problems:
            more = f"\n  ... and {len(problems) - 20} more" if len(problems) > 20 else ""
            shown = "\n  ".join(problems[:20]) + more
            _fail(EXIT_BAD_INPUT, f"{path}: invalid {what}:\n  {shown}")
        click.echo(f"{path}: valid {what}; the motion between samples is collision-free and within the robots' "
                   f"limits")

    _guard(body)


def _executor_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """The options that say where a sweep's runs go: --executor and --scheduler."""
    command = click.option("--scheduler", default=None, metavar="ADDRESS",
                           help="With --executor dask: the address of a running Dask scheduler "
                                "(tcp://host:8786); without it a local cluster of --jobs workers is started.")(command)
    return click.option("--executor", "executor_kind", type=click.Choice(["local", "dask"]), default="local",
                        show_default=True,
                        help="Where the runs go: local processes, or a Dask cluster (each run still in a fresh "
                             "process; needs the dask extra).")(command)


def _executor(kind: str, scheduler: str | None) -> Any:
    """The sweep's :class:`~mrcr_ompl.bench.executors.Executor`, checked before any work (exit 2)."""
    from mrcr_ompl.bench.executors import Executor, ExecutorError, check_available

    if scheduler is not None and kind != "dask":
        _fail(EXIT_BAD_INPUT, f"--scheduler {scheduler}: only with --executor dask")
    if scheduler is not None and not scheduler.strip():
        _fail(EXIT_BAD_INPUT, "--scheduler: give the scheduler's address, e.g. tcp://host:8786")
    executor = Executor(cast(Any, kind), scheduler)
    try:
        check_available(executor)
    except ExecutorError as error:
        _fail(EXIT_BAD_INPUT, f"--executor {kind}: {error}")
    return executor


def _run_sweep(run: Callable[[], list[Any]]) -> list[Any]:
    """Run a sweep's runs; an executor that cannot go on (a Dask scheduler that
    does not answer or was lost) is exit 2 with its reason."""
    from mrcr_ompl.bench.executors import ExecutorError

    try:
        return run()
    except ExecutorError as error:
        _fail(EXIT_BAD_INPUT, f"--executor: {error}")


@main.command()
@click.option("--queries", "--scenes", "scene_options", multiple=True, required=True, metavar="FILE...",
              help="Motion query files (mrcr-query/1; mrcr query make writes them); several may follow one "
                   "--queries. --scenes is the same option.")
@click.argument("more_scenes", nargs=-1, type=click.Path(dir_okay=False), metavar="")
@click.option("--planners", "planner_names", required=True, metavar="NAME[,NAME...]", cls=_RegistryHelpOption,
              help_text=_coupled_planners_help)
@click.option("--runs", type=click.IntRange(min=1), default=10, show_default=True,
              help="Runs per query and planner; run i uses seed query seed + i.")
@click.option("--time-limit", type=TIME_LIMIT, default=None,
              help=f"Seconds per run, at most {MAX_TIME_LIMIT:g} (default: each query's own time limit).")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Runs at a time, each in its own process.")
@click.option("--memory-limit", type=_Bounded(0.0, 1e9, "MB", low_closed=True), default=4096.0, show_default=True,
              help="Address space a run may add, in MB (0: no limit); a run that exceeds it is a crash.")
@click.option("--db", "db_output", required=True,
              help="Planner Arena database to write (.db); runs are added to it if it exists.")
@click.option("--overwrite", is_flag=True,
              help="Replace the database instead of adding to it: its journal, logs, kept queries and paths go.")
@click.option("--csv", "csv_output", default=None, help="Also write one row per run of the database (.csv).")
@click.option("--logs", "logs_output", default=None,
              help="Folder for the OMPL benchmark logs, one per query (default: next to the database, "
                   "OUT.db.logs).")
@_executor_options
def compare(scene_options: tuple[str, ...], more_scenes: tuple[str, ...], planner_names: str, runs: int,
            time_limit: float | None, jobs: int, memory_limit: float, db_output: str, overwrite: bool,
            csv_output: str | None, logs_output: str | None, executor_kind: str, scheduler: str | None) -> None:
    """Run coupled motion planners on motion queries and write a Planner Arena database.

    Every (query, planner, run) runs in a fresh process with the same time limit;
    finished runs are kept in OUT.db.runs.jsonl, so the same command run again
    resumes, and a sweep into an existing database adds its runs to those there
    (other queries, other planners, more runs; --overwrite starts afresh). Each
    solved run's timed path is kept in OUT.db.paths/QUERY/PLANNER-runN.json
    (mrcr query validate and mrcr plot take it), each query in OUT.db.queries.
    Writes one OMPL benchmark log per query, the database made from them by
    ompl_benchmark_statistics, the CSV if asked, and prints a summary per query
    and per planner. One sweep at a time writes OUT.db (lock OUT.db.lock).
    Exits 1, after writing, if any run crashed.
    """
    from mrcr_ompl.bench import compare as comparison
    from mrcr_ompl.bench.ompl_log import BenchmarkLogError, build_database, format_benchmark_log
    from mrcr_ompl.bench.runner import journal_path
    from mrcr_ompl.coupled.presets import PresetError, resolve_planners
    from mrcr_ompl.coupled.query import MultiRobotQuery, QueryError
    from mrcr_ompl.documents import write_text_atomically

    executor = _executor(executor_kind, scheduler)
    db_path = _check_output(db_output, (".db", ".sqlite", ".sqlite3"), "--db")
    csv_path = _check_output(csv_output, (".csv",), "--csv") if csv_output else None
    _check_journal(db_path, journal_path(db_path))
    logs_path = Path(logs_output) if logs_output else db_path.with_name(db_path.name + ".logs")
    logs_label = f"--logs {logs_path}" if logs_output else f"--db {db_output}: logs folder {logs_path}"
    if logs_path.exists() and not logs_path.is_dir():
        _fail(EXIT_BAD_INPUT, f"{logs_label}: exists and is not a folder")
    _check_writable_folder(logs_path if logs_path.is_dir() else logs_path.parent, logs_label)
    queries_path, solutions_path = comparison.queries_folder(db_path), comparison.solutions_folder(db_path)
    for folder in (queries_path, solutions_path):
        if folder.exists() and not folder.is_dir():
            _fail(EXIT_BAD_INPUT, f"--db {db_output}: {folder} exists and is not a folder")
    queries: list[tuple[str, MultiRobotQuery]] = []
    for path in scene_options + more_scenes:
        try:
            query = MultiRobotQuery.load(path)
        except QueryError as error:
            _fail(EXIT_BAD_INPUT, f"{path}: {error}" if not str(error).startswith(str(path)) else str(error))
        for other_path, other in queries:
            if comparison.log_file_name(other.name) == comparison.log_file_name(query.name):
                _fail(EXIT_BAD_INPUT, f"{path}: name: query name {query.name!r} is also used by {other_path}")
        queries.append((path, query))
    for path, query in queries:
        if query.seed > MAX_SEED:
            _fail(EXIT_BAD_INPUT, f"{path}: seed: {query.seed} is above the largest seed, {MAX_SEED}")
        if query.seed + runs - 1 > MAX_SEED:
            _fail(EXIT_BAD_INPUT, f"--runs {runs}: the last run of {path} would have seed {query.seed + runs - 1}, "
                                  f"above {MAX_SEED}")
        if (logs_path / comparison.log_file_name(query.name)).is_dir():
            _fail(EXIT_BAD_INPUT, f"{logs_label}: {logs_path / comparison.log_file_name(query.name)}, the log of "
                                  f"{path}, is a folder")
    try:
        choices = resolve_planners(name.strip() for name in planner_names.split(",") if name.strip())
    except PresetError as error:
        _fail(EXIT_BAD_INPUT, str(error))

    def body() -> None:
        with _sweep_lock(db_path, [logs_path / comparison.log_file_name(q.name) for _, q in queries]):
            run_and_write()

    def start_afresh(journal: Path) -> None:
        """--overwrite: remove the database and everything beside it that made it."""
        import shutil

        old = {record.query for record in comparison.read_comparison_journal(journal).values()}
        old |= set(comparison.stored_queries(queries_path)) if queries_path.is_dir() else set()
        for name in old | {q.name for _, q in queries}:
            (logs_path / comparison.log_file_name(name)).unlink(missing_ok=True)
        for folder in (queries_path, solutions_path):
            shutil.rmtree(folder, ignore_errors=True)
        journal.unlink(missing_ok=True)
        db_path.unlink(missing_ok=True)

    def run_and_write() -> None:
        journal = journal_path(db_path)
        try:
            if overwrite:
                start_afresh(journal)
            stored = comparison.stored_queries(queries_path)
        except QueryError as error:
            _fail(EXIT_BAD_INPUT, f"--db {db_output}: its kept query {error}")
        tasks = comparison.make_tasks([q for _, q in queries], choices, runs, time_limit, memory_limit)
        conflicts = comparison.append_conflicts(tasks, stored, [q for _, q in queries],
                                                comparison.read_comparison_journal(journal))
        if conflicts:
            _fail(EXIT_BAD_INPUT, f"--db {db_output}: cannot add these runs: {'; '.join(conflicts)}; give another "
                                  f"--db, or --overwrite to replace it")
        queries_path.mkdir(exist_ok=True)
        for _, query in queries:
            if query.name not in stored:
                query.save(comparison.query_file(queries_path, query.name))
                stored[query.name] = query
        todo = comparison.pending_comparison_count(tasks, journal)
        with _run_progress(todo, "compare") as report:
            def progress(record: comparison.RunRecord) -> None:
                detail = f"in {record.planning_time:.2f} s"
                if record.solved and record.path_length is not None:
                    detail += f", cost {record.path_length:.2f} m"
                elif record.message:
                    detail += f": {' '.join(record.message.split())[:120]}"
                report(f"{record.query} {record.planner} run {record.run} (seed {record.seed})",
                       f"{record.status} {detail}")

            _run_sweep(lambda: comparison.run_comparison(tasks, jobs, journal, progress, solutions=solutions_path,
                                                         executor=executor))
        records = list(comparison.read_comparison_journal(journal).values())
        experiments, missing = comparison.database_experiments(records, stored, choices)
        for name in missing:
            click.echo(f"mrcr: {journal}: runs of query {name!r} are left out of the database: the query is not "
                       f"kept in {queries_path} (run it again with its query file)", err=True)
        logs_path.mkdir(exist_ok=True)
        log_paths = []
        for experiment in experiments:
            log = comparison.experiment_log(experiment.query, experiment.choices, experiment.records,
                                            experiment.runs, experiment.time_limit, memory_limit)
            log_path = logs_path / comparison.log_file_name(experiment.query.name)
            write_text_atomically(log_path, format_benchmark_log(log))
            log_paths.append(log_path)
        kept = [r for experiment in experiments for r in experiment.records]
        try:
            build_database(log_paths, db_path)
        except BenchmarkLogError as error:
            _fail(EXIT_INTERNAL, f"internal error (a bug): {error}")
        if csv_path is not None:
            write_text_atomically(csv_path, comparison.csv_text(kept))
        moving = {e.query.name: [e.query.scene.robots[i].name for i in e.query.robot_indices] for e in experiments}
        click.echo(comparison.query_summary_table(kept, moving))
        click.echo()
        if len({r.robots for r in kept}) > 1:
            click.echo(comparison.summary_table(comparison.summarize(kept), note=False))
            click.echo()
        click.echo(comparison.planner_summary_table(kept))
        from mrcr_ompl.coupled.solution import solution_file

        solved = sum(solution_file(solutions_path, r.query, r.planner, r.run).exists() for r in kept if r.solved)
        runs_text = f"{len(kept)} run{'s' * (len(kept) != 1)} of {len(experiments)} quer" + (
            "y" if len(experiments) == 1 else "ies")
        written = (f"{db_path} ({runs_text}, {todo} new; logs in {logs_path}; {solved} solved "
                   f"path{'s' * (solved != 1)} in {solutions_path}")
        click.echo(written + (f"; {csv_path})" if csv_path else ")"))
        _fail_if_runs_crashed([f"{r.query} {r.planner} run {r.run} (seed {r.seed}): {r.message}"
                               for r in kept if r.status == comparison.STATUS_CRASH], len(kept),
                              comparison.STATUS_CRASH, journal)

    _guard(body)


@main.command()
@click.option("--scenes", "scene_options", multiple=True, required=True, metavar="FILE...",
              help="Scene files; several may follow one --scenes.")
@click.argument("more_scenes", nargs=-1, type=click.Path(dir_okay=False), metavar="")
@click.option("--tasks", "task_names", required=True, metavar="NAME[,NAME...]", cls=_RegistryHelpOption,
              help_text=_task_planners_help)
@click.option("--motion", default="vg", show_default=True, help="Motion planner for every run (see mrcr plan).")
@click.option("--lookahead", "lookahead_mode", flag_value="on", help="Only runs with lookahead.")
@click.option("--no-lookahead", "lookahead_mode", flag_value="off", help="Only runs without lookahead.")
@click.option("--both", "lookahead_mode", flag_value="both", default=True,
              help="Runs with and without lookahead (the default).")
@click.option("--refine", "refine_mode", type=click.Choice(["on", "off", "both"]), default="on", show_default=True,
              help="Execution in the loop (mrcr plan --refine): on, off (the planners' own plans) or both, so "
                   "the two can be compared side by side.")
@click.option("--runs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Runs per scene, task planner and lookahead; run i uses seed i.")
@click.option("--time-limit", type=TIME_LIMIT, default=60.0, show_default=True,
              help=f"Seconds per run, at most {MAX_TIME_LIMIT:g}.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Runs at a time, each in its own process.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Processes each run's execution in the loop uses (mrcr plan --workers) [default: the cores "
                   "available over --jobs, at least 1; 1 with --executor dask].")
@click.option("--db", "db_output", required=True, help="SQLite database to write (.db).")
@click.option("--csv", "csv_output", default=None, help="Also write one row per run (.csv).")
@_executor_options
def bench(scene_options: tuple[str, ...], more_scenes: tuple[str, ...], task_names: str, motion: str,
          lookahead_mode: str, refine_mode: str, runs: int, time_limit: float, jobs: int, workers: int | None,
          db_output: str, csv_output: str | None, executor_kind: str, scheduler: str | None) -> None:
    """Benchmark task planners on scenes and write a SQLite database of the runs.

    Every (scene, task planner, lookahead, run) runs mrcr plan's pipeline in a
    fresh process with the same time limit; finished runs are kept in
    OUT.db.runs.jsonl, so the same command run again resumes. Writes the tables
    scenes and runs, the CSV if asked, and prints a summary per (task, lookahead).
    One sweep at a time writes OUT.db (lock OUT.db.lock). Exits 1, after
    writing, if any run ended in error.
    """
    from mrcr_ompl.bench import task_planners as benchmark
    from mrcr_ompl.documents import write_text_atomically

    executor = _executor(executor_kind, scheduler)
    db_path = _check_output(db_output, (".db", ".sqlite", ".sqlite3"), "--db")
    csv_path = _check_output(csv_output, (".csv",), "--csv") if csv_output else None
    _check_journal(db_path, benchmark.bench_journal_path(db_path))
    try:
        tasks = benchmark.parse_tasks(task_names)
        benchmark.check_motion(motion)
    except benchmark.BenchError as error:
        _fail(EXIT_BAD_INPUT, str(error))
    scenes = {path: _load_scene(path) for path in scene_options + more_scenes}
    lookaheads = {"on": (True,), "off": (False,), "both": (True, False)}[lookahead_mode]
    refines = {"on": (True,), "off": (False,), "both": (True, False)}[refine_mode]

    def body() -> None:
        with _sweep_lock(db_path, []):
            run_and_write()

    def run_and_write() -> None:
        loop_workers = workers if workers is not None else (
            1 if executor_kind == "dask" else benchmark.loop_workers(jobs))
        runs_to_do = benchmark.make_bench_tasks(list(scenes.values()), tasks, motion, lookaheads, runs, time_limit,
                                                refines, loop_workers)
        journal = benchmark.bench_journal_path(db_path)
        todo = benchmark.pending_bench_count(runs_to_do, journal)
        with _run_progress(todo, "bench") as report:
            def progress(record: benchmark.BenchRecord) -> None:
                outcome = record.status
                if record.executed_makespan is not None:
                    outcome += f", makespan {record.executed_makespan:.2f} s"
                report(f"{record.scene} {record.task} {'lookahead' if record.lookahead else 'no lookahead'} "
                       f"seed {record.seed}", f"{outcome} in {record.wall_time:.1f} s")

            records = _run_sweep(lambda: benchmark.run_bench(runs_to_do, jobs, journal, progress, executor))
        benchmark.write_database(db_path, benchmark.scene_rows(scenes), records)
        if csv_path is not None:
            write_text_atomically(csv_path, benchmark.csv_text(records))
        click.echo(benchmark.summary_table(benchmark.summarize(records)))
        written = f"{db_path} ({len(records)} runs, {todo} new; journal {journal}"
        click.echo(written + (f"; {csv_path})" if csv_path else ")"))
        _fail_if_runs_crashed([f"{r.scene} {r.task} seed {r.seed}: {r.message}"
                               for r in records if r.status == benchmark.STATUS_ERROR], len(records),
                              benchmark.STATUS_ERROR, journal)

    _guard(body)


@main.command()
@click.argument("db_path", metavar="DB", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, help="Report to write: .html (images embedded) or .pdf.")
def report(db_path: str, output: str) -> None:
    """Write the figures of a Planner Arena database (from mrcr compare) as one HTML
    page or PDF: success rate against time, time to first solution, final cost and
    cost over time, per query set and per k (robots moving)."""
    from mrcr_ompl.bench.report import ReportError, write_report

    report_path = _check_output(output, (".html", ".htm", ".pdf"), "--output")

    def body() -> None:
        started = time.perf_counter()
        try:
            data = write_report(db_path, report_path)
        except ReportError as error:
            _fail(EXIT_BAD_INPUT, str(error))
        click.echo(f"{report_path}: {len(data.runs)} runs of {len(data.planners)} planners on {data.experiments} "
                   f"queries, {len(data.query_sets())} query sets, in {time.perf_counter() - started:.1f} s")

    _guard(body)


@main.command()
@click.argument("db_path", metavar="DB", type=click.Path(dir_okay=False))
@click.option("--port", type=click.IntRange(1, 65535), default=8888, show_default=True,
              help="Port on 127.0.0.1 to serve the page on.")
def arena(db_path: str, port: int) -> None:
    """Serve OMPL's Planner Arena on http://127.0.0.1:PORT with DB loaded, until
    Ctrl-C (needs the arena extra)."""
    from mrcr_ompl.bench.arena import DEFAULT_HOST, ArenaError, check_available, check_database, check_port_free, serve

    database = Path(db_path)
    try:
        check_available()
        check_database(database)
    except ArenaError as error:
        _fail(EXIT_BAD_INPUT, str(error))
    try:
        check_port_free(port)
    except ArenaError as error:
        _fail(EXIT_BAD_INPUT, f"--port {port}: {error}")

    def body() -> None:
        click.echo(f"Planner Arena: http://{DEFAULT_HOST}:{port} ({database}); Ctrl-C stops it", err=True)
        try:
            serve(database, port)
        except ArenaError as error:
            _fail(EXIT_BAD_INPUT, str(error))
        click.echo("Planner Arena stopped", err=True)

    _guard(body)


if __name__ == "__main__":
    main()
