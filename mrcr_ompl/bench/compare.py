"""``mrcr compare``: run coupled motion planners on motion queries, repeatedly and
fairly, and keep every run.

Every (query, planner, run index) is one run with seed ``query.seed + run`` and
the same time limit, in a fresh process (:mod:`mrcr_ompl.bench.runner`): OMPL's
random generator can be seeded only once per process, so only a fresh process
gives every run its own seed. A run that outlives its limit by more than a grace
period is stopped and recorded as a crash, as ``ompl::tools::Benchmark`` records
a planner thread that does not come back; so is a run whose planner raises or
that exceeds its memory limit.

Completed runs are appended to a journal keyed by (query name, planner, run,
seed, time limit, setup digest); the same command run again skips them, so an
interrupted comparison resumes. The digest covers the query's content and the
planner's built-in name and parameters, so an edited query file or preset under
the same name is run again, not taken from the journal. From the journal the
command writes one OMPL benchmark log per query (:func:`experiment_log`, in the
format of :mod:`mrcr_ompl.bench.ompl_log`), the Planner Arena database made from
the logs by ``ompl_benchmark_statistics``, an optional CSV with a row per run
(:func:`csv_text`) and summary tables per (query, planner), per (k, planner) and
per planner (:func:`query_summary_table`, :func:`summary_table`,
:func:`planner_summary_table`).

A database is made from every run its journal holds, so sweeps into it add up:
the queries it holds are kept beside it (:func:`queries_folder`), runs that
would not be comparable are refused (:func:`append_conflicts`), and
:func:`database_experiments` gathers each query's runs of every planner. Each
solved run's timed path is kept too (:func:`solutions_folder`,
:func:`keep_solution`, ``mrcr-solution/1``).

Planners are named as :mod:`mrcr_ompl.coupled.presets` describes: by a built-in
name, or by a preset file whose parameters become part of the setup digest and
the planner's common properties in the logs.
"""

from __future__ import annotations

import functools
import json
import math
import os
import platform
import socket
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mrcr_ompl.bench import ompl_log as log
from mrcr_ompl.bench import tables
from mrcr_ompl.bench.executors import LOCAL, Executor, run_fresh
from mrcr_ompl.bench.ompl_log import LoggedExperiment, LoggedPlanner
from mrcr_ompl.bench.runner import (
    guard_seconds,
    peak_memory_mb,
    pending_count,
    read_journal,
    run_journaled,
    worker_guard,
)
from mrcr_ompl.coupled.presets import PlannerChoice

if TYPE_CHECKING:  # workers import the planning stack only after arming their guard
    from mrcr_ompl.coupled.query import MultiRobotQuery

#: Default memory limit per run in MB (OMPL's Benchmark default).
DEFAULT_MEMORY_LIMIT = 4096.0

STATUS_SOLVED, STATUS_TIMEOUT, STATUS_FAILED, STATUS_CRASH = "solved", "timeout", "failed", "crash"

CSV_COLUMNS = ("query", "k", "planner", "run", "seed", "status", "time", "time_to_first", "path_length",
               "makespan", "collision_checks", "message")


# ----------------------------------------------------------------------------- runs


#: (query name, planner display name, run index, seed, time limit in s, setup digest)
RunKey = tuple[str, str, int, int, float, str]


@dataclass(frozen=True)
class RunTask:
    """One run for a worker process (plain data, so it pickles).

    ``query_document`` is the query as an ``mrcr-query/1`` document; ``seed`` and
    ``time_limit`` (s) replace the document's. ``guard_seconds`` is the hard
    wall-clock bound of the run, ``memory_limit`` in MB (0: none).
    """

    query_document: dict
    query_name: str
    robots: int
    choice: PlannerChoice
    run: int
    seed: int
    time_limit: float
    guard_seconds: float
    memory_limit: float
    digest: str = ""

    @property
    def key(self) -> RunKey:
        return run_key(self.query_name, self.choice.label, self.run, self.seed, self.time_limit, self.digest)


def run_key(query: str, planner: str, run: int, seed: int, time_limit: float, digest: str) -> RunKey:
    """The journal key of a run."""
    return (query, planner, int(run), int(seed), float(time_limit), digest)


def setup_digest(query_document: Mapping[str, Any], choice: PlannerChoice) -> str:
    """A short hash of what a run's outcome depends on besides its seed and time
    limit: the query (without its own seed and time limit) and the planner."""
    import hashlib

    content = {key: value for key, value in query_document.items() if key not in ("seed", "time_limit")}
    canonical = json.dumps({"query": content, "planner": choice.planner, "params": dict(choice.params)},
                           sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


@dataclass
class RunRecord:
    """The outcome of one run, as the journal keeps it.

    Times in seconds, lengths in metres; ``None`` where there is no value (no
    solution). ``cost_progress`` holds (seconds, sum of path lengths) pairs.
    ``wall_time`` is the worker's elapsed time, ``started_at`` a Unix time,
    ``memory`` the worker's peak resident memory in MB. ``params`` are the
    planner's parameters (from its preset), so that a database appended to
    later can still describe every planner it holds.
    """

    query: str
    robots: int
    planner: str
    builtin: str
    run: int
    seed: int
    time_limit: float
    status: str
    message: str = ""
    planning_time: float = 0.0
    time_to_first: float | None = None
    path_length: float | None = None
    makespan: float | None = None
    collision_checks: int = 0
    graph_states: int | None = None
    cost_progress: list[tuple[float, float]] = field(default_factory=list)
    memory: float | None = None
    wall_time: float = 0.0
    started_at: float = 0.0
    host: str = ""
    digest: str = ""
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> RunKey:
        return run_key(self.query, self.planner, self.run, self.seed, self.time_limit, self.digest)

    @property
    def choice(self) -> PlannerChoice:
        """The planner the run used (without its preset file's path)."""
        return PlannerChoice(self.planner, self.builtin, dict(self.params))

    @property
    def solved(self) -> bool:
        return self.status == STATUS_SOLVED

    def to_json(self) -> str:
        return json.dumps(asdict(self), allow_nan=False, separators=(",", ":"))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunRecord:
        record = cls(**data)
        record.cost_progress = [(float(t), float(c)) for t, c in record.cost_progress]
        return record


def _finite(value: float | None) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _crash(task: RunTask, message: str, started_at: float, wall_time: float) -> RunRecord:
    return RunRecord(task.query_name, task.robots, task.choice.label, task.choice.planner, task.run, task.seed,
                     task.time_limit, STATUS_CRASH, message, planning_time=wall_time, wall_time=wall_time,
                     started_at=started_at, host=socket.gethostname(), digest=task.digest,
                     params=dict(task.choice.params))


def execute_run(task: RunTask) -> dict:
    """Run one task in this (fresh) worker process.

    The run is under :func:`~mrcr_ompl.bench.runner.worker_guard`: its watchdog
    ends the process at ``task.guard_seconds`` even while a planner holds the
    GIL, and the parent then records the run as a crash. An exception of the
    planner is returned as a crash record with its message.

    Returns
    -------
    dict
        The run's :class:`RunRecord` as a dict (it pickles back to the parent),
        with, for a solved run, its timed path under ``"solution"``
        (``{"t": [...], "xy": [...]}``, seconds and metres), which
        :func:`parse_result` takes off again.
    """
    started_at, started = time.time(), time.perf_counter()
    with worker_guard(task.guard_seconds, task.memory_limit):
        from mrcr_ompl.coupled.planners import solve
        from mrcr_ompl.coupled.query import MultiRobotQuery

        query = replace(MultiRobotQuery.from_dict(task.query_document), seed=task.seed, time_limit=task.time_limit)
        try:
            result = solve(query, task.choice.planner, params=dict(task.choice.params) or None)
        except Exception as error:  # noqa: BLE001 - a planner's failure is a recorded crash, not ours
            record = _crash(task, f"{type(error).__name__}: {error}", started_at, time.perf_counter() - started)
            record.memory = peak_memory_mb()
            return asdict(record)
        stats = result.stats
        graph_states = getattr(stats, "graph_states", None)
        record = RunRecord(
            task.query_name, task.robots, task.choice.label, task.choice.planner, task.run, task.seed,
            task.time_limit, result.status.value, result.message,
            planning_time=float(stats.planning_time),
            time_to_first=_finite(stats.time_to_first) if result.solved else None,
            path_length=_finite(stats.path_length) if result.solved else None,
            makespan=_finite(stats.makespan) if result.solved else None,
            collision_checks=int(stats.collision_checks),
            graph_states=int(graph_states) if graph_states is not None else None,
            cost_progress=[(float(t), float(c)) for t, c in stats.cost_progress
                           if math.isfinite(t) and math.isfinite(c)],
            memory=peak_memory_mb(), wall_time=time.perf_counter() - started, started_at=started_at,
            host=socket.gethostname(), digest=task.digest, params=dict(task.choice.params))
        outcome = asdict(record)
        if result.solved and result.trajectory is not None:
            outcome["solution"] = {"t": [float(v) for v in result.trajectory.t],
                                   "xy": [[[float(v) for v in point] for point in row] for row in result.trajectory.xy]}
        return outcome


def parse_result(data: dict) -> RunRecord:
    """The record of a worker's result, without the timed path it may carry."""
    return RunRecord.from_dict({key: value for key, value in data.items() if key != "solution"})


def make_tasks(queries: Sequence[MultiRobotQuery], choices: Sequence[PlannerChoice], runs: int,
               time_limit: float | None, memory_limit: float = DEFAULT_MEMORY_LIMIT) -> list[RunTask]:
    """Every (query, planner, run index) of a comparison, in that order.

    ``queries`` are :class:`~mrcr_ompl.coupled.query.MultiRobotQuery`; ``time_limit``
    (s) replaces each query's own when given.
    """
    tasks = []
    for query in queries:
        limit = float(time_limit if time_limit is not None else query.time_limit)
        document = query.to_dict()
        for choice in choices:
            digest = setup_digest(document, choice)
            for run in range(runs):
                tasks.append(RunTask(document, query.name, query.robots, choice, run, query.seed + run, limit,
                                     guard_seconds(limit), memory_limit, digest))
    return tasks


def run_tasks(tasks: Sequence[RunTask], jobs: int, on_record: Callable[[RunRecord], None],
              parse: Callable[[dict], RunRecord] = parse_result, executor: Executor = LOCAL) -> None:
    """Run comparison ``tasks`` in fresh processes through ``executor``
    (:func:`~mrcr_ompl.bench.executors.run_fresh`), at most ``jobs`` at a time,
    handing each record to ``on_record``; a run whose worker dies is recorded as
    a crash. ``parse`` makes a record of a worker's result (in this process,
    before ``on_record``)."""
    run_fresh(tasks, jobs, execute_run, parse, _crash, on_record, executor)


def read_comparison_journal(path: Path) -> dict[RunKey, RunRecord]:
    """The runs recorded in a comparison journal by key (the latest wins)."""
    return read_journal(path, RunRecord.from_dict)


def run_comparison(tasks: Sequence[RunTask], jobs: int, journal: Path,
                   progress: Callable[[RunRecord], None] | None = None,
                   solutions: Path | None = None, executor: Executor = LOCAL) -> list[RunRecord]:
    """Run the tasks the journal does not hold yet through ``executor``, appending
    each result to it, and return the records of all ``tasks`` in task order.

    With ``solutions`` (a folder), every solved run's timed path is written there
    (:func:`~mrcr_ompl.coupled.solution.solution_file`, ``mrcr-solution/1``)
    before its record goes into the journal, so a solved run in the journal has
    its path on disk."""
    if solutions is None:
        return run_journaled(tasks, jobs, journal, read_comparison_journal,
                             functools.partial(run_tasks, executor=executor), progress)
    folder = solutions

    def run_keeping_paths(todo: Sequence[RunTask], jobs: int, on_record: Callable[[RunRecord], None]) -> None:
        by_key = {task.key: task for task in todo}

        def parse(data: dict) -> RunRecord:
            record = parse_result(data)
            if data.get("solution") is not None and record.solved:
                keep_solution(folder, by_key[record.key], record, data["solution"])
            return record

        run_tasks(todo, jobs, on_record, parse, executor)

    return run_journaled(tasks, jobs, journal, read_comparison_journal, run_keeping_paths, progress)


def keep_solution(folder: Path, task: RunTask, record: RunRecord, samples: Mapping[str, Any]) -> Path:
    """Write a solved run's timed path (``{"t", "xy"}`` in s and m) as an
    ``mrcr-solution/1`` file under ``folder`` and return its path."""
    import numpy as np

    from mrcr_ompl.coupled.query import MultiRobotQuery
    from mrcr_ompl.coupled.solution import QuerySolution, solution_file
    from mrcr_ompl.timing import SynchronizedTrajectory

    query = replace(MultiRobotQuery.from_dict(task.query_document), seed=task.seed, time_limit=task.time_limit)
    trajectory = SynchronizedTrajectory(np.asarray(samples["t"], float), np.asarray(samples["xy"], float))
    solution = QuerySolution(query, record.planner, record.builtin, record.run, record.seed, record.planning_time,
                             record.path_length or 0.0, record.makespan or trajectory.duration, trajectory)
    path = solution_file(folder, record.query, record.planner, record.run)
    path.parent.mkdir(parents=True, exist_ok=True)
    solution.save(path)
    return path


def pending_comparison_count(tasks: Sequence[RunTask], journal: Path) -> int:
    """How many of ``tasks`` the journal does not hold yet."""
    return pending_count(tasks, journal, read_comparison_journal)


# ----------------------------------------------------------------------------- outputs


def _ompl_status(record: RunRecord) -> int:
    return {STATUS_SOLVED: log.STATUS_EXACT_SOLUTION, STATUS_TIMEOUT: log.STATUS_TIMEOUT,
            STATUS_FAILED: log.STATUS_ABORT}.get(record.status, log.STATUS_CRASH)


def _run_properties(record: RunRecord) -> dict[str, Any]:
    properties: dict[str, Any] = {
        "time REAL": record.planning_time,
        "solved BOOLEAN": record.solved,
        "approximate solution BOOLEAN": False,
        "status ENUM": _ompl_status(record),
        "solution length REAL": record.path_length,
        "best cost REAL": record.path_length,
        "makespan REAL": record.makespan,
        "collision checks INTEGER": record.collision_checks,
        "time to first solution REAL": record.time_to_first,
        "memory REAL": record.memory,
        "seed INTEGER": record.seed,
    }
    if record.graph_states is not None:
        properties["graph states INTEGER"] = record.graph_states
    return properties


def _run_progress(record: RunRecord) -> list[dict[str, Any]]:
    """Best cost over time: the planner's own reports, then the cost of the path
    it returned (after any simplification) at the end of planning."""
    samples = list(record.cost_progress)
    if record.solved and record.path_length is not None:
        if not samples and record.time_to_first is not None:
            samples = [(record.time_to_first, record.path_length)]
        last_time, last_cost = samples[-1] if samples else (-math.inf, math.inf)
        if not math.isclose(last_cost, record.path_length, rel_tol=1e-9) and record.planning_time > last_time:
            samples.append((record.planning_time, record.path_length))
    return [{"time REAL": t, "best cost REAL": c} for t, c in samples]


def _cpu_info() -> str:
    lines = [f"platform: {platform.platform()}", f"processors: {os.cpu_count()}"]
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                lines.append(f"model: {line.split(':', 1)[1].strip()}")
                break
    except OSError:
        pass
    return "\n".join(lines)


def _package_version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "0.0.0"


def experiment_log(query: MultiRobotQuery, choices: Sequence[PlannerChoice], records: Sequence[RunRecord],
                   runs: int, time_limit: float, memory_limit: float) -> LoggedExperiment:
    """The benchmark log of one query: its runs of every planner, in run order.

    ``time_limit`` in seconds per run, ``memory_limit`` in MB per run (0: none).
    """
    from mrcr_ompl.coupled.planners import PLANNING_CLEARANCE

    scene = query.scene
    robot_names = [scene.robots[i].name for i in query.robot_indices]
    present = [o.name for i, o in enumerate(scene.objects) if query.present >> i & 1]
    setup = [f"mrcr_ompl {_package_version('mrcr-ompl')} compare: multi-robot motion query {query.name!r}",
             f"scene {scene.name}: {query.robots} robots ({', '.join(robot_names)}), {len(present)} of "
             f"{len(scene.objects)} objects present ({', '.join(present) or 'none'})"]
    for position, name in enumerate(robot_names):
        (sx, sy), (gx, gy) = query.starts[position], query.goals[position]
        setup.append(f"robot {name}: start ({sx:.3f}, {sy:.3f}) m -> goal ({gx:.3f}, {gy:.3f}) m, radius "
                     f"{query.radii[position]:.3f} m")
    for index, x, y in query.standing:
        setup.append(f"robot {scene.robots[index].name}: not moving, standing at ({x:.3f}, {y:.3f}) m")
    setup.append(f"time limit {time_limit:g} s per run (stopped at {guard_seconds(time_limit):g} s), seeds "
                 f"{query.seed}..{query.seed + runs - 1} (query seed + run index), clearance "
                 f"{PLANNING_CLEARANCE:g} m, one process per run")
    setup.append("planners:")
    for choice in choices:
        source = f"preset {choice.preset}" if choice.preset else "built-in"
        params = ", ".join(f"{key}={json.dumps(value)}" for key, value in sorted(choice.params.items()))
        setup.append(f"  {choice.ompl_name}: {source} {choice.planner}" + (f" ({params})" if params else ""))
    messages = [f"  geometric_{r.planner} run {r.run} (seed {r.seed}): {r.status}: {r.message}"
                for r in records if r.message and not r.solved]
    if messages:
        setup.append("run messages:")
        setup.extend(messages)
    planners = []
    for choice in choices:
        mine = sorted((r for r in records if r.planner == choice.label), key=lambda r: r.run)
        common = {"planner": choice.planner, "clearance": repr(PLANNING_CLEARANCE)}
        common.update({f"params.{key}": json.dumps(value) for key, value in sorted(choice.params.items())})
        progress = [_run_progress(r) for r in mine]
        planners.append(LoggedPlanner(choice.ompl_name, common, [_run_properties(r) for r in mine],
                                      progress if any(progress) else []))
    hosts = sorted({r.host for r in records if r.host}) or [socket.gethostname()]
    first = min((r.started_at for r in records), default=time.time())
    return LoggedExperiment(
        name=query.name, host=",".join(hosts), start_time=time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(first)),
        setup="\n".join(setup), cpu_info=_cpu_info(), seed=query.seed, time_limit=time_limit,
        memory_limit=memory_limit, run_count=runs, total_time=sum(r.wall_time for r in records),
        planners=planners, version=f"OMPL version {_package_version('ompl')}",
        properties={"robots INTEGER": query.robots, "objects_present INTEGER": len(present),
                    "query_seed INTEGER": query.seed, "scene VARCHAR(512)": scene.name})


def _as_float(value: float | None) -> float | None:
    return None if value is None else float(value)


def _csv_row(r: RunRecord) -> list[Any]:
    return [r.query, r.robots, r.planner, r.run, r.seed, r.status, r.planning_time, _as_float(r.time_to_first),
            _as_float(r.path_length), _as_float(r.makespan), r.collision_checks, " ".join(r.message.split())]


def csv_text(records: Sequence[RunRecord]) -> str:
    """One CSV row per run (columns :data:`CSV_COLUMNS`; empty where no value)."""
    return tables.csv_text(CSV_COLUMNS, map(_csv_row, records))


@dataclass(frozen=True)
class SummaryRow:
    """Aggregates of one (k, planner) group; medians over the solved runs (None if none).

    ``cost`` is the sum of path lengths (m) at the end of the run, ``makespan``
    and ``time_to_first`` in seconds."""

    robots: int
    planner: str
    runs: int
    solved: int
    time_to_first: float | None
    cost: float | None
    makespan: float | None

    @property
    def success_rate(self) -> float:
        return self.solved / self.runs if self.runs else 0.0


def summarize(records: Sequence[RunRecord]) -> list[SummaryRow]:
    """Success rate and medians per (number of robots k, planner): by k, and the
    planners of one k in first-seen order."""
    groups: dict[tuple[int, str], list[RunRecord]] = {}
    for record in records:
        groups.setdefault((record.robots, record.planner), []).append(record)
    rows = []
    for (robots, planner), group in sorted(groups.items(), key=lambda item: item[0][0]):
        solved = [r for r in group if r.solved]
        rows.append(SummaryRow(robots, planner, len(group), len(solved),
                               tables.median_or_none(r.time_to_first for r in solved),
                               tables.median_or_none(r.path_length for r in solved),
                               tables.median_or_none(r.makespan for r in solved)))
    return rows


def summary_table(rows: Sequence[SummaryRow], note: bool = True) -> str:
    """The summary per (number of moving robots, planner) as an aligned text
    table, with a note on what the cells are (unless ``note`` is False)."""
    header = ("moving robots", "planner", "runs", "success", "t_first (s)", "cost (m)", "makespan (s)")
    cells = [(str(r.robots), r.planner, str(r.runs), f"{100 * r.success_rate:.0f}%",
              tables.number_cell(r.time_to_first, 2), tables.number_cell(r.cost, 2), tables.number_cell(r.makespan, 2))
             for r in rows]
    return tables.aligned_table(header, cells, name_column=1) + (SUMMARY_NOTE if note else "")


SUMMARY_NOTE = "\n(medians over solved runs; cost = sum of path lengths at the end of the run)"


def _medians(group: Sequence[RunRecord]) -> list[str]:
    solved = [r for r in group if r.solved]
    return [str(len(group)), f"{100 * len(solved) / len(group):.0f}%",
            tables.number_cell(tables.median_or_none(r.time_to_first for r in solved), 2),
            tables.number_cell(tables.median_or_none(r.path_length for r in solved), 2),
            tables.number_cell(tables.median_or_none(r.makespan for r in solved), 2)]


def query_summary_table(records: Sequence[RunRecord], moving_robots: Mapping[str, Sequence[str]]) -> str:
    """One row per (query, planner), in first-seen order: the query's moving
    robots by name (``moving_robots``: query name -> robot names; the count
    where a query is not in it), runs, success rate and medians over the solved
    runs."""
    groups: dict[tuple[str, str], list[RunRecord]] = {}
    for record in records:
        groups.setdefault((record.query, record.planner), []).append(record)
    header = ("query", "moving robots", "planner", "runs", "success", "t_first (s)", "cost (m)", "makespan (s)")
    cells = []
    for (query, planner), group in groups.items():
        names = moving_robots.get(query)
        moving = ", ".join(names) if names else f"{group[0].robots} robots"
        cells.append((query, moving, planner, *_medians(group)))
    return tables.aligned_table(header, cells, name_column=(0, 1, 2))


def planner_summary_table(records: Sequence[RunRecord]) -> str:
    """One row per planner over every query, in first-seen order, with a note
    on what the cells are."""
    groups: dict[str, list[RunRecord]] = {}
    for record in records:
        groups.setdefault(record.planner, []).append(record)
    header = ("planner", "queries", "runs", "success", "t_first (s)", "cost (m)", "makespan (s)")
    cells = [(planner, str(len({r.query for r in group})), *_medians(group)) for planner, group in groups.items()]
    return tables.aligned_table(header, cells, name_column=0) + SUMMARY_NOTE


def log_file_name(query_name: str) -> str:
    """A file name for a query's log: the name with anything but letters, digits,
    '-', '_' and '.' replaced."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in query_name)
    return f"{safe or 'query'}.log"


# ----------------------------------------------------------------------------- a database that runs add up in


def queries_folder(database: Path) -> Path:
    """Where a comparison keeps the queries its database holds (``OUT.db.queries``),
    one ``mrcr-query/1`` file per query, so that a later sweep into the same
    database can describe runs of queries it was not given."""
    return database.with_name(database.name + ".queries")


def query_file(folder: Path, query_name: str) -> Path:
    """Where a database's query folder keeps the query of that name (``NAME.json``,
    the name made safe for a file as for its log)."""
    return folder / (log_file_name(query_name).removesuffix(".log") + ".json")


def solutions_folder(database: Path) -> Path:
    """Where a comparison keeps its solved runs' timed paths (``OUT.db.paths``)."""
    return database.with_name(database.name + ".paths")


def _query_content(query: MultiRobotQuery) -> dict[str, Any]:
    """What makes two queries of one name the same experiment: all but the time limit."""
    return {key: value for key, value in query.to_dict().items() if key != "time_limit"}


def stored_queries(folder: Path) -> dict[str, MultiRobotQuery]:
    """The queries a database's query folder holds, by name (none if it is missing).

    Raises
    ------
    QueryError
        A file in it that is not a valid query, naming the file.
    """
    from mrcr_ompl.coupled.query import MultiRobotQuery

    if not folder.is_dir():
        return {}
    queries = {}
    for path in sorted(folder.glob("*.json")):
        query = MultiRobotQuery.load(path)
        queries[query.name] = query
    return queries


def append_conflicts(tasks: Sequence[RunTask], stored: Mapping[str, MultiRobotQuery],
                     queries: Sequence[MultiRobotQuery], recorded: Mapping[RunKey, RunRecord]) -> list[str]:
    """Why the runs of ``tasks`` cannot be added to a database that already holds
    ``stored`` queries and the ``recorded`` runs; empty when they can.

    A database is a set of experiments, one per query, each with one time limit
    and planners of fixed parameters, as in OMPL's benchmark logs. Adding runs of
    a new query, of a new planner or more runs is fine; a query whose name is
    taken by another query, a time limit other than the one its runs have, or a
    planner name that ran with other parameters would mix incomparable runs.
    """
    problems = []
    for query in queries:
        old = stored.get(query.name)
        if old is not None and _query_content(old) != _query_content(query):
            problems.append(f"query {query.name!r} is in the database as another query (other robots, world, "
                            f"starts, goals or seed)")
    by_query: dict[str, list[RunRecord]] = {}
    for record in recorded.values():
        by_query.setdefault(record.query, []).append(record)
    seen: set[tuple[str, ...]] = set()
    for task in tasks:
        for record in by_query.get(task.query_name, []):
            if record.time_limit != task.time_limit and ("limit", task.query_name) not in seen:
                seen.add(("limit", task.query_name))
                problems.append(f"query {task.query_name!r} has runs of {record.time_limit:g} s in the database, "
                                f"not {task.time_limit:g} s")
            if (record.planner == task.choice.label
                    and (record.builtin, dict(record.params)) != (task.choice.planner, dict(task.choice.params))
                    and ("planner", task.choice.label) not in seen):
                seen.add(("planner", task.choice.label))
                problems.append(f"planner {task.choice.label!r} ran with other parameters in the database "
                                f"({record.builtin} {json.dumps(record.params, sort_keys=True)})")
    return problems


@dataclass(frozen=True)
class Experiment:
    """One query's experiment in a database: its planners and all their runs;
    ``time_limit`` in seconds, ``runs`` the most runs of any of its planners."""

    query: MultiRobotQuery
    choices: tuple[PlannerChoice, ...]
    records: tuple[RunRecord, ...]
    time_limit: float
    runs: int


def database_experiments(records: Sequence[RunRecord], queries: Mapping[str, MultiRobotQuery],
                         choices: Sequence[PlannerChoice]) -> tuple[list[Experiment], list[str]]:
    """The experiments of a database from every run its journal holds.

    Queries come in the order their first run was recorded, planners likewise;
    a planner of ``choices`` (this sweep's) keeps its preset, the others are
    described by their records. Runs of a query that is not in ``queries`` are
    left out; the second value names those queries.
    """
    by_label = {choice.label: choice for choice in choices}
    grouped: dict[str, list[RunRecord]] = {}
    for record in records:
        grouped.setdefault(record.query, []).append(record)
    experiments, missing = [], []
    for name, mine in grouped.items():
        if name not in queries:
            missing.append(name)
            continue
        planners: dict[str, PlannerChoice] = {}
        for record in mine:
            planners.setdefault(record.planner, by_label.get(record.planner, record.choice))
        runs = max(sum(r.planner == label for r in mine) for label in planners)
        experiments.append(Experiment(queries[name], tuple(planners.values()), tuple(mine), mine[0].time_limit,
                                      runs))
    return experiments, missing
