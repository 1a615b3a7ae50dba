"""``mrcr bench``: run task planners on scenes, each run in a fresh process, and
keep every run in a SQLite database.

Every (scene, task planner, lookahead, run index) is one run of
:func:`mrcr_ompl.pipeline.plan_scene` with seed = run index and the same time
limit, through :mod:`mrcr_ompl.bench.runner`: spawned processes, one run each (a
planner's memory and crashes stay in its process), a wall-clock guard that stops
a run at :func:`~mrcr_ompl.bench.runner.guard_seconds` of its limit (the run is
recorded as an error), and a JSON-lines journal next to the database
(:func:`bench_journal_path`) so that the same command run again only runs what
the journal lacks. The journal key includes the scene's sha256, so an edited
scene file is run again.

The database (written whole, through a temporary file and a rename) has two
tables: ``scenes`` (one row per scene) and ``runs`` (one row per run, columns
:data:`RUN_COLUMNS`). Times in seconds.
"""

from __future__ import annotations

import functools
import json
import os
import sqlite3
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from mrcr_ompl.bench import tables
from mrcr_ompl.bench.executors import LOCAL, Executor, run_fresh
from mrcr_ompl.bench.runner import (
    guard_seconds,
    journal_path,
    pending_count,
    read_journal,
    run_journaled,
    worker_guard,
)
from mrcr_ompl.documents import move_into_place
from mrcr_ompl.scene import Scene

STATUS_SOLVED = "solved"
STATUS_TIMEOUT_WITH_SOLUTION = "timeout-with-solution"
STATUS_TIMEOUT = "timeout"
STATUS_INFEASIBLE = "infeasible"
STATUS_ERROR = "error"
#: A run with one of these statuses produced a valid plan.
SOLVED_STATUSES = (STATUS_SOLVED, STATUS_TIMEOUT_WITH_SOLUTION)

#: Seconds per run when no time limit is given (the guard needs a finite one).
DEFAULT_TIME_LIMIT = 60.0


class BenchError(ValueError):
    """Bad input to a benchmark; the message names the option or task name."""


def parse_tasks(names: str) -> list[str]:
    """The comma-separated task planner names, checked; raises :class:`BenchError`
    naming the unknown one."""
    from mrcr_ompl.task import TASK_PLANNERS

    tasks = [name.strip() for name in names.split(",") if name.strip()]
    if not tasks:
        raise BenchError("--tasks: give at least one task planner")
    for name in tasks:
        if name not in TASK_PLANNERS:
            raise BenchError(f"--tasks: unknown task planner {name!r} (available: {', '.join(TASK_PLANNERS)})")
    if len(set(tasks)) != len(tasks):
        raise BenchError(f"--tasks {names}: a task planner is named twice")
    return tasks


def check_motion(name: str) -> str:
    """``name`` if it is a motion planner :func:`~mrcr_ompl.pipeline.plan_scene` knows."""
    from mrcr_ompl.execution import motion_planner_names

    if name not in motion_planner_names():
        raise BenchError(f"--motion: unknown motion planner {name!r} (available: "
                         f"{', '.join(motion_planner_names())})")
    return name


# ----------------------------------------------------------------------------- runs


#: (scene sha256, task, motion, lookahead, seed, time limit in s, refine)
BenchKey = tuple[str, str, str, bool, int, float, bool]


@dataclass(frozen=True)
class BenchTask:
    """One run for a worker process (plain data, so it pickles)."""

    scene_document: dict
    scene_name: str
    scene_sha256: str
    n_objects: int
    k_robots: int
    task: str
    motion: str
    lookahead: bool
    seed: int
    time_limit: float
    refine: bool = True
    #: Processes the run's execution in the loop may use (``PlanRequest.workers``).
    workers: int = 1

    @property
    def guard_seconds(self) -> float:
        return guard_seconds(self.time_limit)

    @property
    def key(self) -> BenchKey:
        return (self.scene_sha256, self.task, self.motion, self.lookahead, self.seed, self.time_limit, self.refine)


@dataclass
class BenchRecord:
    """The outcome of one run, as the journal and the ``runs`` table keep it.

    Makespans and times in seconds; ``None`` where there is no value.
    ``executed_makespan`` is the validated plan's, ``predicted_makespan`` what
    the cost model predicts for it, ``single_robot_makespan`` the one-robot baseline
    (computed by :func:`~mrcr_ompl.pipeline.plan_scene` for n <= 15 when the time
    limit is at least 10 s). ``planning_time`` is the plan's, ``wall_time`` the
    worker's whole run. With ``vg-rvo``, the fields from ``departure`` to
    ``model_allowance`` are the plan's ``stats.time_breakdown``: the mean
    seconds per trip that execution took beyond the cost model's prediction, by
    cause (:mod:`mrcr_ompl.execution.attribution`).
    """

    scene: str
    scene_sha256: str
    n_objects: int
    k_robots: int
    task: str
    motion: str
    lookahead: bool
    seed: int
    time_limit: float
    status: str
    executed_makespan: float | None = None
    predicted_makespan: float | None = None
    lower_bound: float | None = None
    single_robot_makespan: float | None = None
    planning_time: float | None = None
    wall_time: float = 0.0
    message: str = ""
    #: Execution in the loop (:mod:`mrcr_ompl.execution.refinement`). A journal
    #: line without the field predates it: the run was not refined.
    refine: bool = False
    simulated_makespan: float | None = None
    initial_simulated_makespan: float | None = None
    plans_simulated: int | None = None
    departure: float | None = None
    exit: float | None = None
    depot_lane: float | None = None
    room: float | None = None
    yielding: float | None = None
    lift_wait: float | None = None
    model_allowance: float | None = None
    #: Processes the loop executed plans in (the run's ``stats.refinement.workers``;
    #: the count asked for when the run failed; not part of the key, so a journal
    #: resumed with another count mixes both); None without the loop, and in a
    #: journal line that predates the field (one).
    workers: int | None = None
    #: Of ``plans_simulated``, those executed beside the planner, by greedy's
    #: loop on the second core (:mod:`mrcr_ompl.execution.head_start`); None
    #: without the loop, and in a journal line that predates the field.
    beside_planner: int | None = None
    #: The cautious timetable the search ranked the returned plan by (the
    #: plan's ``stats.search_makespan``); ``predicted_makespan`` is the model's
    #: prediction for it (:mod:`mrcr_ompl.task.prediction`). None in a journal
    #: line that predates the field, where the two were one value.
    search_makespan: float | None = None

    @property
    def key(self) -> BenchKey:
        return (self.scene_sha256, self.task, self.motion, bool(self.lookahead), int(self.seed),
                float(self.time_limit), bool(self.refine))

    @property
    def solved(self) -> bool:
        return self.status in SOLVED_STATUSES

    def to_json(self) -> str:
        return json.dumps(asdict(self), allow_nan=False, separators=(",", ":"))


#: The causes of :mod:`mrcr_ompl.execution.attribution` a record keeps (seconds per trip).
TIME_CAUSES = ("departure", "exit", "depot_lane", "room", "yielding", "lift_wait", "model_allowance")

#: The columns of the ``runs`` table and the CSV, in order.
RUN_COLUMNS = tuple(f.name for f in fields(BenchRecord))


def _record(task: BenchTask, status: str, message: str = "", wall_time: float = 0.0,
            **values: Any) -> BenchRecord:
    values.setdefault("workers", task.workers if task.refine else None)
    return BenchRecord(task.scene_name, task.scene_sha256, task.n_objects, task.k_robots, task.task, task.motion,
                       task.lookahead, task.seed, task.time_limit, status, wall_time=wall_time, refine=task.refine,
                       message=" ".join(message.split()), **values)


def _number(value: Any) -> float | None:
    return None if value is None else float(value)


def execute_bench_run(task: BenchTask) -> dict:
    """Run one task in this (fresh) worker process.

    The run is under :func:`~mrcr_ompl.bench.runner.worker_guard`: its watchdog
    ends the process at the task's guard even while a planner holds the GIL,
    and the parent then records the run as an error. A planner's exception is
    returned as an error record with its message.

    Returns
    -------
    dict
        The run's :class:`BenchRecord` as a dict (it pickles back to the parent).
    """
    started = time.perf_counter()
    with worker_guard(task.guard_seconds):
        from mrcr_ompl.pipeline import InfeasibleScene, InvalidPlanError, PlanningFailure, PlanRequest, plan_scene

        request = PlanRequest(task.task, task.motion, task.lookahead, task.seed, task.time_limit, task.refine,
                              workers=task.workers)
        try:
            plan = plan_scene(Scene.from_dict(task.scene_document), request)
        except InfeasibleScene as error:
            return asdict(_record(task, STATUS_INFEASIBLE, str(error), time.perf_counter() - started))
        except PlanningFailure as error:
            return asdict(_record(task, STATUS_TIMEOUT, f"{error.status.value}: {error}",
                                  time.perf_counter() - started))
        except InvalidPlanError as error:
            return asdict(_record(task, STATUS_ERROR, f"invalid plan (a bug): {error}",
                                  time.perf_counter() - started))
        except Exception as error:  # noqa: BLE001 - a planner's failure is a recorded error, not ours
            return asdict(_record(task, STATUS_ERROR, f"{type(error).__name__}: {error}",
                                  time.perf_counter() - started))
        stats = plan.stats
        breakdown = stats.get("time_breakdown", {})
        refinement = stats.get("refinement", {})
        timed_out = stats.get("task_status") == STATUS_TIMEOUT_WITH_SOLUTION
        record = _record(task, STATUS_TIMEOUT_WITH_SOLUTION if timed_out else STATUS_SOLVED,
                         str(stats.get("task_message", "")), time.perf_counter() - started,
                         executed_makespan=float(plan.makespan),
                         predicted_makespan=_number(stats.get("predicted_makespan")),
                         search_makespan=_number(stats.get("search_makespan")),
                         lower_bound=_number(stats.get("lower_bound")),
                         single_robot_makespan=_number(stats.get("single_robot_makespan")),
                         planning_time=float(plan.planning_time),
                         simulated_makespan=_number(refinement.get("simulated_makespan")),
                         initial_simulated_makespan=_number(refinement.get("initial_simulated_makespan")),
                         plans_simulated=refinement.get("plans_simulated"), workers=refinement.get("workers"),
                         beside_planner=refinement.get("beside_planner"),
                         **{cause: _number(breakdown.get(cause)) for cause in TIME_CAUSES})
        return asdict(record)


def make_bench_tasks(scenes: Sequence[Scene], tasks: Sequence[str], motion: str, lookaheads: Sequence[bool],
                     runs: int, time_limit: float, refines: Sequence[bool] = (True,),
                     workers: int = 1) -> list[BenchTask]:
    """Every (scene, task planner, lookahead, refine, run index) of a benchmark,
    in that order; run i has seed i. Each run's loop executes in ``workers``
    processes (:func:`loop_workers`)."""
    bench_tasks = []
    for scene in scenes:
        document = scene.model_dump(mode="json")
        sha = scene.sha256()
        for task in tasks:
            for lookahead in lookaheads:
                for refine in refines:
                    for seed in range(runs):
                        bench_tasks.append(BenchTask(document, scene.name, sha, len(scene.objects),
                                                     len(scene.robots), task, motion, lookahead, seed,
                                                     float(time_limit), refine, workers))
    return bench_tasks


def loop_workers(jobs: int, cores: int | None = None) -> int:
    """Processes for each run's execution loop when ``jobs`` runs share this
    machine's ``cores`` (default: those this process may use, as
    :func:`~mrcr_ompl.execution.refinement.default_workers` counts them): the
    cores over the jobs, at least one, so that the runs do not oversubscribe."""
    from mrcr_ompl.execution.refinement import default_workers

    return max(1, (default_workers() if cores is None else cores) // max(1, jobs))


def run_bench_tasks(tasks: Sequence[BenchTask], jobs: int, on_record: Callable[[BenchRecord], None],
                    executor: Executor = LOCAL) -> None:
    """Run ``tasks`` in fresh processes, at most ``jobs`` at a time, through
    ``executor`` (:func:`~mrcr_ompl.bench.executors.run_fresh`), handing each
    record to ``on_record``; a run whose worker dies is recorded as an error."""
    def failure(task: BenchTask, message: str, started_at: float, elapsed: float) -> BenchRecord:
        return _record(task, STATUS_ERROR, message, elapsed)

    run_fresh(tasks, jobs, execute_bench_run, lambda result: BenchRecord(**result), failure, on_record, executor)


# ----------------------------------------------------------------------------- journal


def read_bench_journal(path: Path) -> dict[BenchKey, BenchRecord]:
    """The runs recorded in a bench journal by key (the latest wins)."""
    return read_journal(path, lambda document: BenchRecord(**document))


def pending_bench_count(tasks: Sequence[BenchTask], journal: Path) -> int:
    """How many of ``tasks`` the journal does not hold yet."""
    return pending_count(tasks, journal, read_bench_journal)


def run_bench(tasks: Sequence[BenchTask], jobs: int, journal: Path,
              progress: Callable[[BenchRecord], None] | None = None, executor: Executor = LOCAL) -> list[BenchRecord]:
    """Run the tasks the journal does not hold yet through ``executor``, appending
    each result to it, and return the records of all ``tasks`` in task order."""
    return run_journaled(tasks, jobs, journal, read_bench_journal,
                         functools.partial(run_bench_tasks, executor=executor), progress)


# ----------------------------------------------------------------------------- outputs


_SQL_TYPES = {"scene": "TEXT", "scene_sha256": "TEXT", "n_objects": "INTEGER", "k_robots": "INTEGER",
              "task": "TEXT", "motion": "TEXT", "lookahead": "INTEGER", "seed": "INTEGER", "status": "TEXT",
              "refine": "INTEGER", "plans_simulated": "INTEGER", "workers": "INTEGER", "beside_planner": "INTEGER",
              "message": "TEXT"}


def write_database(path: Path, scenes: Iterable[tuple[str, Scene]], records: Sequence[BenchRecord]) -> None:
    """Write the ``scenes`` and ``runs`` tables to ``path``, whole or not at all
    (built in a temporary file next to it, then renamed over it)."""
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(descriptor)
    try:
        connection = sqlite3.connect(temporary)
        try:
            connection.execute("CREATE TABLE scenes (name TEXT NOT NULL, sha256 TEXT PRIMARY KEY, file TEXT, "
                               "n_objects INTEGER NOT NULL, k_robots INTEGER NOT NULL)")
            connection.executemany("INSERT OR REPLACE INTO scenes VALUES (?, ?, ?, ?, ?)",
                                   [(scene.name, scene.sha256(), file, len(scene.objects), len(scene.robots))
                                    for file, scene in scenes])
            columns = ", ".join(f"{name} {_SQL_TYPES.get(name, 'REAL')}" for name in RUN_COLUMNS)
            connection.execute(f"CREATE TABLE runs (id INTEGER PRIMARY KEY, {columns}, "
                               "FOREIGN KEY (scene_sha256) REFERENCES scenes (sha256))")
            placeholders = ", ".join("?" for _ in RUN_COLUMNS)
            connection.executemany(f"INSERT INTO runs ({', '.join(RUN_COLUMNS)}) VALUES ({placeholders})",
                                   [tuple(getattr(r, name) for name in RUN_COLUMNS) for r in records])
            connection.commit()
        finally:
            connection.close()
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    move_into_place(Path(temporary), path)


def csv_text(records: Sequence[BenchRecord]) -> str:
    """One CSV row per run (columns :data:`RUN_COLUMNS`; empty where no value)."""
    return tables.csv_text(RUN_COLUMNS, ([getattr(record, name) for name in RUN_COLUMNS] for record in records))


@dataclass(frozen=True)
class BenchSummaryRow:
    """Aggregates of one (task planner, lookahead, refine) group; medians over the
    solved runs (None if none, or no run has the baseline or bound)."""

    task: str
    lookahead: bool
    refine: bool
    runs: int
    solved: int
    makespan_over_single: float | None
    makespan_over_lower_bound: float | None
    planning_time: float | None

    @property
    def solved_share(self) -> float:
        return self.solved / self.runs if self.runs else 0.0


def _ratio(numerator: float | None, denominator: float | None) -> float | None:
    if numerator is None or denominator is None or denominator <= 0:
        return None
    return numerator / denominator


def summarize(records: Sequence[BenchRecord]) -> list[BenchSummaryRow]:
    """Solved share and medians per (task planner, lookahead, refine), in first-seen order."""
    groups: dict[tuple[str, bool, bool], list[BenchRecord]] = {}
    for record in records:
        groups.setdefault((record.task, bool(record.lookahead), bool(record.refine)), []).append(record)
    rows = []
    for (task, lookahead, refine), group in groups.items():
        solved = [r for r in group if r.solved]
        rows.append(BenchSummaryRow(
            task, lookahead, refine, len(group), len(solved),
            tables.median_or_none(_ratio(r.executed_makespan, r.single_robot_makespan) for r in solved),
            tables.median_or_none(_ratio(r.executed_makespan, r.lower_bound) for r in solved),
            tables.median_or_none(r.planning_time for r in solved)))
    return rows


def summary_table(rows: Sequence[BenchSummaryRow]) -> str:
    """The summary as an aligned text table, with a note on what the cells are."""
    header = ("task", "lookahead", "refine", "runs", "solved", "makespan/single", "makespan/bound", "planning (s)")
    cells = [(r.task, "on" if r.lookahead else "off", "on" if r.refine else "off", str(r.runs),
              f"{100 * r.solved_share:.0f}%",
              tables.number_cell(r.makespan_over_single, 3), tables.number_cell(r.makespan_over_lower_bound, 3),
              tables.number_cell(r.planning_time, 2)) for r in rows]
    return tables.aligned_table(header, cells, name_column=0) + (
        "\n(medians over solved runs of the executed makespan over the single-robot makespan and over the lower bound)")


def bench_journal_path(database: Path) -> Path:
    """Where the runs of a benchmark writing ``database`` are kept (OUT.db.runs.jsonl)."""
    return journal_path(database)


def scene_rows(scenes: Mapping[str, Scene]) -> list[tuple[str, Scene]]:
    """(file, scene) pairs for :func:`write_database`, one per distinct scene content."""
    seen: dict[str, tuple[str, Scene]] = {}
    for file, scene in scenes.items():
        seen.setdefault(scene.sha256(), (file, scene))
    return list(seen.values())


__all__ = ["BenchError", "BenchRecord", "BenchSummaryRow", "BenchTask", "RUN_COLUMNS", "SOLVED_STATUSES",
           "bench_journal_path", "csv_text", "execute_bench_run", "make_bench_tasks", "parse_tasks", "run_bench",
           "pending_bench_count", "summarize", "summary_table", "write_database"]
