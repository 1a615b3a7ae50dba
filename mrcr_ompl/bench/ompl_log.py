"""OMPL benchmark logs, and the Planner Arena database made from them.

:func:`format_benchmark_log` writes the text format that ``ompl::tools::Benchmark::
saveResultsToStream`` writes (OMPL 2.0, ``src/ompl/tools/benchmark/src/Benchmark.cpp``)
and that ``ompl_benchmark_statistics`` parses; :func:`build_database` runs that real
script on the logs, so the SQLite schema is exactly the one Planner Arena
(plannerarena.org) reads: tables ``experiments``, ``plannerConfigs``, ``enums``,
``runs`` and ``progress``, views ``bestPlannerConfigs`` and
``bestPlannerConfigsPerExperiment``.

The layout, one log per experiment (one motion query)::

    OMPL version 2.0.1
    Experiment <name>
    <n> experiment properties
    <name TYPE> = <value>                    (one word before TYPE: the parser drops spaces)
    Running on <host>
    Starting at <YYYY-MM-DD HH:MM:SS>
    <<<|
    <setup text>
    |>>>
    <<<|
    <cpu text>
    |>>>
    <seed> is the random seed
    <limit> seconds per run
    <limit> MB per run
    <runs> runs per planner
    <seconds> seconds spent to collect the data
    1 enum type
    status|Unknown status|Invalid start|...
    <p> planners
    geometric_<planner>                      (then, per planner:)
    <c> common properties
    <name> = <value>
    <m> properties for each run
    <name TYPE>                              (sorted, as OMPL sorts them)
    <r> runs
    <v1>; <v2>; ...; <vm>;                   (every value followed by "; ", else the last is lost)
    <q> progress properties for each run     (optional section)
    <name TYPE>
    <r> runs
    <a>,<b>,;<a>,<b>,;                       (one line per run, one "...,;" per sample)
    .

Values ``inf`` and ``nan`` and empty values become NULL in the database.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mrcr_ompl.documents import move_into_place

#: Names of OMPL's ``base::PlannerStatus`` values in enum order (the ``status ENUM``
#: column stores the index).
PLANNER_STATUS_NAMES = ("Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type", "Timeout",
                        "Approximate solution", "Exact solution", "Crash", "Abort", "Infeasible")
STATUS_TIMEOUT = PLANNER_STATUS_NAMES.index("Timeout")
STATUS_EXACT_SOLUTION = PLANNER_STATUS_NAMES.index("Exact solution")
STATUS_CRASH = PLANNER_STATUS_NAMES.index("Crash")
STATUS_ABORT = PLANNER_STATUS_NAMES.index("Abort")

#: Value types the parser turns into SQL column types.
PropertyValue = float | int | bool | str | None


class BenchmarkLogError(RuntimeError):
    """``ompl_benchmark_statistics`` could not turn the logs into a database."""


@dataclass
class LoggedPlanner:
    """One planner's block of a log.

    Attributes
    ----------
    name
        As OMPL writes it, e.g. ``geometric_drrt-star``.
    common
        Settings shared by all runs (``name = value`` lines); they identify the
        planner configuration in ``plannerConfigs``.
    runs
        Per run, property ``"name TYPE"`` -> value; a property missing from a run
        is written empty (NULL).
    progress
        Per run, samples of ``"name TYPE"`` -> value over time (each must carry
        ``"time REAL"``); empty lists for runs without progress. Leave the whole
        list empty to write no progress section.
    """

    name: str
    common: dict[str, str] = field(default_factory=dict)
    runs: list[dict[str, PropertyValue]] = field(default_factory=list)
    progress: list[list[dict[str, PropertyValue]]] = field(default_factory=list)


@dataclass
class LoggedExperiment:
    """Everything one benchmark log holds (see the module docstring).

    ``time_limit`` is in seconds per run, ``memory_limit`` in MB per run,
    ``total_time`` the seconds spent collecting the data, ``start_time`` a
    ``YYYY-MM-DD HH:MM:SS`` string.
    """

    name: str
    host: str
    start_time: str
    setup: str
    cpu_info: str
    seed: int
    time_limit: float
    memory_limit: float
    run_count: int
    total_time: float
    planners: list[LoggedPlanner]
    version: str = "OMPL version 0.0.0"
    properties: dict[str, PropertyValue] = field(default_factory=dict)


def format_value(value: PropertyValue) -> str:
    """A property value as the log holds it: booleans as 0/1, floats at full
    precision, ``inf``/``nan`` (read back as NULL), None as an empty field."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf"
        return repr(value)
    return _one_field(str(value))


def _one_field(text: str) -> str:
    # ";" separates run values and "," progress values; a newline ends a record.
    return " ".join(text.replace(";", ",").split())


def _block(text: str) -> str:
    # A line starting with "|>>>" would end the block early.
    lines = [("  " + line if line.startswith("|>>>") else line) for line in text.splitlines()]
    return "<<<|\n" + "".join(line + "\n" for line in lines) + "|>>>\n"


def _property_name(name: str) -> None:
    parts = name.split()
    if len(parts) < 2 or any(c in name for c in ";,=\n"):
        raise ValueError(f"property {name!r}: write 'name TYPE' without ';', ',' or '='")


def format_benchmark_log(experiment: LoggedExperiment) -> str:
    """The text of an OMPL benchmark log for ``experiment``."""
    out: list[str] = [experiment.version, f"Experiment {_one_field(experiment.name) or 'NO_NAME'}",
                      f"{len(experiment.properties)} experiment properties"]
    for name, value in experiment.properties.items():
        _property_name(name)
        if len(name.split()) != 2:
            raise ValueError(f"experiment property {name!r}: the parser joins the words; use one word and a type")
        out.append(f"{name} = {format_value(value)}")
    out.append(f"Running on {_one_field(experiment.host) or 'UNKNOWN'}")
    out.append(f"Starting at {experiment.start_time}")
    text = "\n".join(out) + "\n" + _block(experiment.setup) + _block(experiment.cpu_info)
    out = [f"{experiment.seed} is the random seed",
           f"{format_value(float(experiment.time_limit))} seconds per run",
           f"{format_value(float(experiment.memory_limit))} MB per run",
           f"{experiment.run_count} runs per planner",
           f"{format_value(float(experiment.total_time))} seconds spent to collect the data",
           "1 enum type",
           "status|" + "|".join(PLANNER_STATUS_NAMES),
           f"{len(experiment.planners)} planners"]
    for planner in experiment.planners:
        out.append(planner.name)
        out.append(f"{len(planner.common)} common properties")
        out.extend(f"{key} = {_one_field(str(planner.common[key]))}" for key in sorted(planner.common))
        names = sorted({name for run in planner.runs for name in run})
        for name in names:
            _property_name(name)
        out.append(f"{len(names)} properties for each run")
        out.extend(names)
        out.append(f"{len(planner.runs)} runs")
        out.extend("".join(format_value(run.get(name)) + "; " for name in names) for run in planner.runs)
        if planner.progress:
            if len(planner.progress) != len(planner.runs):
                raise ValueError(f"{planner.name}: progress for {len(planner.progress)} of {len(planner.runs)} runs")
            progress_names = sorted({name for run in planner.progress for sample in run for name in sample}
                                    | {"time REAL"})
            for name in progress_names:
                _property_name(name)
            out.append(f"{len(progress_names)} progress properties for each run")
            out.extend(progress_names)
            out.append(f"{len(planner.progress)} runs")
            out.extend("".join("".join(format_value(sample.get(name)) + "," for name in progress_names) + ";"
                               for sample in run) for run in planner.progress)
        out.append(".")
    return text + "\n".join(out) + "\n"


def benchmark_statistics_command() -> list[str]:
    """How to call ``ompl_benchmark_statistics``: the console script of the
    ompl wheel next to this interpreter, else on PATH, else its module."""
    beside = Path(sys.executable).with_name("ompl_benchmark_statistics")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("ompl_benchmark_statistics")
    if found:
        return [found]
    return [sys.executable, "-m", "ompl.ompl_benchmark_statistics"]


def build_database(log_paths: Sequence[Path], database: Path) -> None:
    """Run ``ompl_benchmark_statistics LOG... -d DB`` into a temporary file next to
    ``database`` and rename it into place, so the database is whole or unchanged.

    Raises :class:`BenchmarkLogError` with the script's output if it fails.
    """
    if not log_paths:
        raise ValueError("build_database: no logs")
    descriptor, temporary = tempfile.mkstemp(prefix=f".{database.name}.", suffix=".tmp", dir=database.parent)
    os.close(descriptor)
    try:
        command = benchmark_statistics_command() + [str(Path(p).resolve()) for p in log_paths]
        command += ["-d", temporary]
        # The script prints a line per log and planner; it is not ours to show.
        done = subprocess.run(command, capture_output=True, text=True, cwd=database.parent)
        if done.returncode != 0:
            raise BenchmarkLogError(f"ompl_benchmark_statistics failed (exit {done.returncode}): "
                                    f"{(done.stderr or done.stdout).strip()[-2000:]}")
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    move_into_place(Path(temporary), database)
