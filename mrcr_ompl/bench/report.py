"""``mrcr report``: the figures of a Planner Arena database, offline, as one HTML
page (images embedded) or one PDF.

The database is the one ``mrcr compare`` writes (OMPL's ``ompl_benchmark_statistics``
schema, :mod:`mrcr_ompl.bench.ompl_log`): experiments (one per motion query),
plannerConfigs, runs and progress. Any database of that schema can be read; the
columns that ``mrcr compare`` adds (``robots``) are used where present.

Runs are grouped by **query set** and by **k**:

* the query set is the experiment's name without a trailing ``-k<K>`` and
  ``-s<SEED>`` (``exit-swap-k3-s1`` is in ``exit-swap``), so the bundled sets
  and queries named the same way group as one expects; any other name is a set
  of its own;
* k is the number of robots that move in the query (the experiment's ``robots``
  column; without it all runs share one k).

For every query set there are four figures, one panel per k and one colour per
planner throughout:

1. **success rate against time**: the share of runs that had found a solution by
   each time, up to the time limit (from ``time_to_first_solution``);
2. **time to first solution**: box plots over the solved runs;
3. **final cost**: box plots of each solved run's best cost over the best cost
   any planner reached on the same query (1 is the best on that query), so that
   queries of different sizes share one axis;
4. **cost over time**: the median over all runs of that ratio against time, from
   the progress table; a run without a solution yet counts as infinitely
   costly, so a planner's line starts once half its runs have a solution.

Figures are drawn with matplotlib's Figure API on the Agg canvas (no pyplot, no
display needed). The HTML page embeds them as base64 PNG; the PDF has a summary
page and one page per figure. Both are written whole or not at all.
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
import sqlite3
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mrcr_ompl.documents import move_into_place

if TYPE_CHECKING:  # annotations only: matplotlib is imported when a figure is drawn
    from matplotlib.artist import Artist
    from matplotlib.figure import Figure

#: Suffixes :func:`write_report` accepts, by format.
REPORT_FORMATS = {".html": "html", ".htm": "html", ".pdf": "pdf"}

#: Resolution of the PNG images embedded in HTML, in dots per inch.
HTML_DPI = 110

#: The figures of each query set, in page order: (key, title).
FIGURE_KINDS: tuple[tuple[str, str], ...] = (
    ("success", "Success rate against time"),
    ("first", "Time to first solution"),
    ("cost", "Final cost"),
    ("progress", "Cost over time"),
)

_SET_SUFFIX = re.compile(r"-k\d+(?:-s\d+)?$")


class ReportError(ValueError):
    """The database cannot be reported on; the message names the table or column and why."""


@dataclass(frozen=True)
class ArenaRun:
    """One run read from a Planner Arena database.

    Times in seconds; ``best_cost`` in the planner's cost unit (``mrcr compare``:
    the sum of path lengths in metres), None without a solution. ``progress`` is
    the (time, best cost) samples of the progress table, in time order.
    """

    query: str
    query_set: str
    robots: int | None
    planner: str
    solved: bool
    status: str
    time: float
    time_to_first: float | None
    best_cost: float | None
    time_limit: float
    progress: tuple[tuple[float, float], ...] = ()


@dataclass
class ArenaData:
    """The runs of a database and what they are grouped by."""

    path: Path
    runs: list[ArenaRun]
    planners: list[str]
    experiments: int
    hosts: list[str] = field(default_factory=list)
    dates: list[str] = field(default_factory=list)

    def query_sets(self) -> list[str]:
        """The query sets in first-seen order."""
        return list(dict.fromkeys(run.query_set for run in self.runs))

    def ks(self, query_set: str) -> list[int | None]:
        """The values of k in ``query_set``, ascending."""
        values = {run.robots for run in self.runs if run.query_set == query_set}
        return sorted(values, key=lambda k: -1 if k is None else k)

    def group(self, query_set: str, k: int | None, planner: str | None = None) -> list[ArenaRun]:
        """The runs of one (query set, k), of one planner if given."""
        return [run for run in self.runs if run.query_set == query_set and run.robots == k
                and (planner is None or run.planner == planner)]


def query_set_of(name: str) -> str:
    """The query set of an experiment name: the name without ``-k<K>[-s<SEED>]``."""
    stripped = _SET_SUFFIX.sub("", name)
    return stripped or name


def _planner_label(name: str) -> str:
    return name.removeprefix("geometric_")


def _columns(connection: sqlite3.Connection, table: str) -> set[str]:
    return {row[1] for row in connection.execute(f"PRAGMA table_info({table})")}


def _finite_or_none(value: object) -> float | None:
    if value is None or isinstance(value, (bytes, str)):
        return None
    number = float(value)  # type: ignore[arg-type]
    return number if math.isfinite(number) else None


def read_arena_database(path: str | Path) -> ArenaData:
    """Read the runs of a Planner Arena database (read-only).

    Raises
    ------
    ReportError
        The file is missing, not SQLite, or lacks a table or column the report needs.
    """
    database = Path(path)
    if not database.is_file():
        raise ReportError(f"{database}: no such file")
    try:
        connection = sqlite3.connect(f"{database.resolve().as_uri()}?mode=ro", uri=True)
    except sqlite3.Error as error:
        raise ReportError(f"{database}: cannot open: {error}") from error
    try:
        try:
            tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        except sqlite3.DatabaseError as error:
            raise ReportError(f"{database}: not an SQLite database ({error})") from error
        for table in ("experiments", "plannerConfigs", "runs"):
            if table not in tables:
                raise ReportError(f"{database}: not a Planner Arena database: no table {table!r}")
        experiment_columns, run_columns = _columns(connection, "experiments"), _columns(connection, "runs")
        for table, columns, needed in (("experiments", experiment_columns, ("id", "name", "timelimit")),
                                       ("runs", run_columns, ("id", "experimentid", "plannerid", "solved", "time"))):
            missing = [column for column in needed if column not in columns]
            if missing:
                raise ReportError(f"{database}: table {table} has no column {missing[0]!r}")
        robots = "robots" if "robots" in experiment_columns else "NULL"
        hostname = "hostname" if "hostname" in experiment_columns else "''"
        date = "date" if "date" in experiment_columns else "''"
        experiments = {row[0]: row[1:] for row in connection.execute(
            f"SELECT id, name, timelimit, {robots}, {hostname}, {date} FROM experiments")}
        planners = {row[0]: _planner_label(str(row[1])) for row in
                    connection.execute("SELECT id, name FROM plannerConfigs ORDER BY id")}
        status_names: dict[int, str] = {}
        if "enums" in tables:
            status_names = {int(value): str(text) for value, text in connection.execute(
                "SELECT value, description FROM enums WHERE name = 'status'")}
        first = "time_to_first_solution" if "time_to_first_solution" in run_columns else "NULL"
        cost = "best_cost" if "best_cost" in run_columns else "NULL"
        status = "status" if "status" in run_columns else "NULL"
        progress: dict[int, list[tuple[float, float]]] = {}
        if "progress" in tables and {"runid", "time", "best_cost"} <= _columns(connection, "progress"):
            for run_id, moment, best in connection.execute(
                    "SELECT runid, time, best_cost FROM progress ORDER BY runid, time"):
                moment, best = _finite_or_none(moment), _finite_or_none(best)
                if moment is not None and best is not None:
                    progress.setdefault(run_id, []).append((moment, best))
        runs = []
        for run_id, experiment_id, planner_id, solved, run_time, time_first, best_cost, status_value in \
                connection.execute(f"SELECT id, experimentid, plannerid, solved, time, {first}, {cost}, {status} "
                                   f"FROM runs ORDER BY id"):
            if experiment_id not in experiments or planner_id not in planners:
                raise ReportError(f"{database}: runs row {run_id} names an experiment or planner that is not there")
            name, limit, k, _, _ = experiments[experiment_id]
            is_solved = bool(solved)
            run_seconds = _finite_or_none(run_time) or 0.0
            first_seconds = _finite_or_none(time_first) if is_solved else None
            if is_solved and first_seconds is None:
                first_seconds = run_seconds
            runs.append(ArenaRun(
                query=str(name), query_set=query_set_of(str(name)), robots=None if k is None else int(k),
                planner=planners[planner_id], solved=is_solved,
                status=status_names.get(int(status_value), str(status_value)) if status_value is not None
                else ("solved" if is_solved else "not solved"),
                time=run_seconds, time_to_first=first_seconds,
                best_cost=_finite_or_none(best_cost) if is_solved else None,
                time_limit=_finite_or_none(limit) or max(run_seconds, 1.0),
                progress=tuple(progress.get(run_id, ()))))
    except sqlite3.DatabaseError as error:
        raise ReportError(f"{database}: cannot read: {error}") from error
    finally:
        connection.close()
    if not runs:
        raise ReportError(f"{database}: holds no runs")
    used = list(dict.fromkeys(run.planner for run in runs))
    return ArenaData(database, runs, used, len(experiments),
                     hosts=sorted({str(row[3]) for row in experiments.values() if row[3]}),
                     dates=sorted({str(row[4]) for row in experiments.values() if row[4]}))


# ----------------------------------------------------------------------------- numbers


def best_costs_by_query(runs: Iterable[ArenaRun]) -> dict[str, float]:
    """The lowest final cost any planner reached on each query (solved runs only)."""
    best: dict[str, float] = {}
    for run in runs:
        if run.best_cost is not None and run.best_cost > 0:
            best[run.query] = min(best.get(run.query, math.inf), run.best_cost)
    return best


def success_curve(runs: Sequence[ArenaRun], times: np.ndarray) -> np.ndarray:
    """The share of ``runs`` with a solution by each of ``times`` (s)."""
    if not runs:
        return np.zeros_like(times)
    firsts = np.sort([run.time_to_first for run in runs if run.time_to_first is not None])
    return np.searchsorted(firsts, times, side="right") / len(runs)


def median_cost_ratio_over_time(runs: Sequence[ArenaRun], best: dict[str, float], times: np.ndarray) -> np.ndarray:
    """The median over ``runs`` of best cost / the query's best final cost at each
    of ``times`` (s); inf for a run without a solution yet, so the median is inf
    (NaN in the result) until half the runs have one."""
    if not runs:
        return np.full_like(times, np.nan)
    ratios = np.full((len(runs), len(times)), np.inf)
    for row, run in enumerate(runs):
        reference = best.get(run.query)
        samples = list(run.progress)
        if not samples and run.time_to_first is not None and run.best_cost is not None:
            samples = [(run.time_to_first, run.best_cost)]
        if reference is None or not samples:
            continue
        sample_times = np.array([t for t, _ in samples])
        sample_costs = np.minimum.accumulate(np.array([c for _, c in samples])) / reference
        index = np.searchsorted(sample_times, times, side="right") - 1
        ratios[row] = np.where(index >= 0, sample_costs[np.maximum(index, 0)], np.inf)
    median = np.median(ratios, axis=0)
    return np.where(np.isfinite(median), median, np.nan)


@dataclass(frozen=True)
class GroupSummary:
    """One (query set, k, planner): run count, solved count, medians over solved runs."""

    query_set: str
    robots: int | None
    planner: str
    runs: int
    solved: int
    time_to_first: float | None
    cost_ratio: float | None
    crashes: int


def summarize(data: ArenaData) -> list[GroupSummary]:
    """A row per (query set, k, planner), in the report's order."""
    best = best_costs_by_query(data.runs)
    rows = []
    for query_set in data.query_sets():
        for k in data.ks(query_set):
            for planner in data.planners:
                group = data.group(query_set, k, planner)
                if not group:
                    continue
                solved = [run for run in group if run.solved]
                firsts = [run.time_to_first for run in solved if run.time_to_first is not None]
                ratios = [run.best_cost / best[run.query] for run in solved
                          if run.best_cost is not None and run.query in best]
                rows.append(GroupSummary(query_set, k, planner, len(group), len(solved),
                                         float(np.median(firsts)) if firsts else None,
                                         float(np.median(ratios)) if ratios else None,
                                         sum(run.status.lower() == "crash" for run in group)))
    return rows


# ----------------------------------------------------------------------------- figures


def _k_label(k: int | None) -> str:
    if k is None:
        return "all runs"
    return f"k = {k} robot{'s' if k != 1 else ''} moving"


def planner_colours(planners: Sequence[str]) -> dict[str, str]:
    """One colour per planner, the same in every figure (matplotlib's tab10, then tab20)."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    palette = colormaps["tab10"] if len(planners) <= 10 else colormaps["tab20"]
    return {planner: to_hex(palette(index % palette.N)) for index, planner in enumerate(planners)}


def _draw_success(ax, data: ArenaData, query_set: str, k: int | None, colours: dict[str, str]) -> None:
    group = data.group(query_set, k)
    limit = max(run.time_limit for run in group)
    times = np.linspace(0.0, limit, 400)
    for planner in data.planners:
        mine = data.group(query_set, k, planner)
        if mine:
            ax.step(times, 100.0 * success_curve(mine, times), where="post", color=colours[planner],
                    label=planner, linewidth=1.8)
    ax.set_xlim(0.0, limit)
    ax.set_ylim(-3.0, 103.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("runs solved (%)")


def _box_positions(data: ArenaData, query_set: str, k: int | None) -> list[str]:
    return [planner for planner in data.planners if data.group(query_set, k, planner)]


def _draw_boxes(ax, data: ArenaData, query_set: str, k: int | None, colours: dict[str, str],
                values_of: dict[str, list[float]], ylabel: str) -> None:
    """A box per planner (its colour, as in the legend), over the solved runs;
    under each box the solved and all runs."""
    planners = _box_positions(data, query_set, k)
    positions = np.arange(1, len(planners) + 1)
    filled = [(position, planner) for position, planner in zip(positions, planners) if values_of[planner]]
    if filled:
        boxes = ax.boxplot([values_of[planner] for _, planner in filled], positions=[p for p, _ in filled],
                           widths=0.6, patch_artist=True, showfliers=True,
                           medianprops={"color": "black", "linewidth": 1.5},
                           flierprops={"marker": "o", "markersize": 3, "markerfacecolor": "none"})
        for patch, (_, planner) in zip(boxes["boxes"], filled):
            patch.set_facecolor(colours[planner])
            patch.set_alpha(0.8)
    labels = [f"{len(values_of[planner])}/{len(data.group(query_set, k, planner))}" for planner in planners]
    ax.set_xticks(positions, labels, fontsize=8)
    ax.set_xlim(0.4, len(planners) + 0.6)
    ax.set_xlabel("solved / runs", fontsize=8)
    ax.set_ylabel(ylabel)
    for position, planner in zip(positions, planners):
        if not values_of[planner]:
            ax.text(position, 0.5, "none\nsolved", transform=ax.get_xaxis_transform(), ha="center", va="center",
                    fontsize=7, color=colours[planner])


def _first_values(data: ArenaData, query_set: str, k: int | None) -> dict[str, list[float]]:
    return {planner: [run.time_to_first for run in data.group(query_set, k, planner)
                      if run.time_to_first is not None] for planner in data.planners}


def _draw_first(ax, data: ArenaData, query_set: str, k: int | None, colours: dict[str, str]) -> None:
    _draw_boxes(ax, data, query_set, k, colours, _first_values(data, query_set, k), "time to first solution (s)")


def _cost_values(data: ArenaData, query_set: str, k: int | None, best: dict[str, float]) -> dict[str, list[float]]:
    return {planner: [run.best_cost / best[run.query] for run in data.group(query_set, k, planner)
                      if run.best_cost is not None and run.query in best] for planner in data.planners}


def _draw_cost(ax, data: ArenaData, query_set: str, k: int | None, colours: dict[str, str],
               best: dict[str, float]) -> None:
    _draw_boxes(ax, data, query_set, k, colours, _cost_values(data, query_set, k, best),
                "final cost / best on the query")
    ax.axhline(1.0, color="0.6", linewidth=0.8, linestyle=":", zorder=0)


def _wants_log_scale(data: ArenaData, query_set: str) -> bool:
    """Log time axis when the times to first solution of a set span more than 20x."""
    every = [value for k in data.ks(query_set) for values in _first_values(data, query_set, k).values()
             for value in values if value > 0]
    return bool(every) and max(every) / min(every) > 20.0


def _draw_progress(ax, data: ArenaData, query_set: str, k: int | None, colours: dict[str, str],
                   best: dict[str, float]) -> None:
    group = data.group(query_set, k)
    limit = max(run.time_limit for run in group)
    times = np.linspace(0.0, limit, 400)
    drawn = False
    for planner in data.planners:
        mine = data.group(query_set, k, planner)
        if not mine:
            continue
        median = median_cost_ratio_over_time(mine, best, times)
        if np.isfinite(median).any():
            ax.step(times, median, where="post", color=colours[planner], label=planner, linewidth=1.8)
            drawn = True
    ax.set_xlim(0.0, limit)
    ax.axhline(1.0, color="0.6", linewidth=0.8, linestyle=":", zorder=0)
    if not drawn:
        ax.text(0.5, 0.5, "fewer than half the runs\nof every planner solved", transform=ax.transAxes,
                ha="center", va="center", fontsize=8, color="0.4")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("median cost / best on the query")


def _caption(kind: str) -> str:
    return {
        "success": "Share of runs that had found a solution by each time, up to the time limit.",
        "first": "Time to the first solution over the solved runs (under each box: solved / runs).",
        "cost": "Best cost at the end of each solved run over the best final cost any planner reached on the "
                "same query; 1 is the best (under each box: solved / runs).",
        "progress": "Median over all runs of the best cost so far over the query's best final cost; a run "
                    "without a solution yet counts as infinitely costly, so a line starts once half its runs "
                    "have one.",
    }[kind]


def figure(data: ArenaData, query_set: str, kind: str, colours: dict[str, str] | None = None,
           best: dict[str, float] | None = None) -> Figure:
    """One figure of the report: ``kind`` (a key of :data:`FIGURE_KINDS`) for
    ``query_set``, one panel per k. Returns a :class:`matplotlib.figure.Figure`."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    colours = colours if colours is not None else planner_colours(data.planners)
    best = best if best is not None else best_costs_by_query(data.runs)
    ks = data.ks(query_set)
    fig = Figure(figsize=(max(2.9 * len(ks) + 1.8, 6.0), 3.2), layout="constrained")
    # One y axis for every k, so that panels compare at a glance.
    axes = fig.subplots(1, len(ks), squeeze=False, sharey=True)[0]
    for ax, k in zip(axes, ks):
        if kind == "success":
            _draw_success(ax, data, query_set, k, colours)
        elif kind == "first":
            _draw_first(ax, data, query_set, k, colours)
        elif kind == "cost":
            _draw_cost(ax, data, query_set, k, colours, best)
        elif kind == "progress":
            _draw_progress(ax, data, query_set, k, colours, best)
        else:
            raise ValueError(f"figure kind {kind!r}: not one of {', '.join(key for key, _ in FIGURE_KINDS)}")
        queries = len({run.query for run in data.group(query_set, k)})
        ax.set_title(f"{_k_label(k)}\n({queries} quer{'y' if queries == 1 else 'ies'})", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
        if ax is not axes[0]:
            ax.set_ylabel("")
    if kind == "first" and _wants_log_scale(data, query_set):
        axes[0].set_yscale("log")
    shown = [planner for planner in data.planners if any(data.group(query_set, k, planner) for k in ks)]
    handles: list[Artist]
    if kind in ("success", "progress"):
        handles = [Line2D([], [], color=colours[planner], linewidth=1.8) for planner in shown]
    else:
        handles = [Patch(facecolor=colours[planner], edgecolor="black", alpha=0.8) for planner in shown]
    fig.legend(handles, shown, loc="outside right upper", fontsize=8, frameon=False)
    title = dict(FIGURE_KINDS)[kind]
    fig.suptitle(f"{query_set}: {title.lower()}", fontsize=11)
    return fig


# ----------------------------------------------------------------------------- the report


def _number(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _summary_rows(data: ArenaData) -> list[list[str]]:
    return [[row.query_set, "-" if row.robots is None else str(row.robots), row.planner, str(row.runs),
             f"{100.0 * row.solved / row.runs:.0f}%", _number(row.time_to_first), _number(row.cost_ratio, 3),
             str(row.crashes)] for row in summarize(data)]


SUMMARY_HEADER = ("query set", "k (moving)", "planner", "runs", "solved", "median t first (s)",
                  "median cost / best", "crashes")


def _overview(data: ArenaData) -> str:
    limits = sorted({run.time_limit for run in data.runs})
    return (f"{len(data.runs)} runs of {len(data.planners)} planners on {data.experiments} queries in "
            f"{len(data.query_sets())} query sets; time limit {', '.join(f'{limit:g}' for limit in limits)} s per run"
            + (f"; run on {', '.join(data.hosts)}" if data.hosts else "")
            + (f", {data.dates[0]} to {data.dates[-1]}" if data.dates else ""))


def _png(fig: Figure) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=HTML_DPI, metadata={"Software": "mrcr-ompl (matplotlib)"})
    return buffer.getvalue()


def report_figures(data: ArenaData) -> list[tuple[str, str, Figure]]:
    """Every figure of the report in page order: (query set, figure kind, Figure)."""
    colours = planner_colours(data.planners)
    best = best_costs_by_query(data.runs)
    return [(query_set, kind, figure(data, query_set, kind, colours, best))
            for query_set in data.query_sets() for kind, _ in FIGURE_KINDS]


def html_report(data: ArenaData) -> str:
    """The report as one self-contained HTML page (figures as base64 PNG)."""
    escape = html.escape
    parts: list[str] = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
             f"<title>Planner comparison: {escape(data.path.name)}</title>",
             "<style>body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#222}"
             "table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #ccc;padding:0.2em 0.6em}"
             "td.n{text-align:right}th{background:#f2f2f2}img{max-width:100%;height:auto}"
             "figcaption{font-size:0.9em;color:#555;margin-bottom:1.5em}</style></head><body>",
             f"<h1>Planner comparison: {escape(data.path.name)}</h1>",
             f"<p>{escape(_overview(data))}.</p>",
             "<p>k is the number of robots that move in a query. Costs are the planners' best cost (for "
             "<code>mrcr compare</code>: the sum of the robots' path lengths, m), divided by the best final cost "
             "any planner reached on the same query.</p>",
             "<h2>Summary</h2>", "<table><tr>" + "".join(f"<th>{escape(h)}</th>" for h in SUMMARY_HEADER) + "</tr>"]
    for row in _summary_rows(data):
        parts.append("<tr>" + "".join(f"<td>{escape(cell)}</td>" if index < 3 else f"<td class='n'>{escape(cell)}</td>"
                                      for index, cell in enumerate(row)) + "</tr>")
    parts.append("</table>")
    current = None
    for query_set, kind, fig in report_figures(data):
        if query_set != current:
            parts.append(f"<h2 id='{escape(query_set)}'>{escape(query_set)}</h2>")
            current = query_set
        encoded = base64.b64encode(_png(fig)).decode("ascii")
        title = dict(FIGURE_KINDS)[kind]
        parts.append(f"<figure><img alt='{escape(query_set)}: {escape(title.lower())}' "
                     f"src='data:image/png;base64,{encoded}'><figcaption>{escape(title)}. "
                     f"{escape(_caption(kind))}</figcaption></figure>")
    parts.append(f"<p><small>Made by mrcr report on {time.strftime('%Y-%m-%d %H:%M:%S')}.</small></p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _summary_page(data: ArenaData) -> list[Figure]:
    from matplotlib.figure import Figure

    rows = _summary_rows(data)
    per_page = 32
    pages = []
    for start in range(0, max(len(rows), 1), per_page):
        chunk = rows[start:start + per_page]
        fig = Figure(figsize=(11.69, 8.27))
        fig.text(0.05, 0.95, f"Planner comparison: {data.path.name}", fontsize=14, weight="bold", va="top")
        fig.text(0.05, 0.91, _overview(data) + ".", fontsize=8, va="top", wrap=True)
        fig.text(0.05, 0.885, "k: robots moving in the query. Cost / best: a run's final cost over the best final "
                              "cost any planner reached on the same query (medians over solved runs).",
                 fontsize=8, va="top")
        ax = fig.add_axes((0.05, 0.04, 0.9, 0.82))
        ax.axis("off")
        if chunk:
            table = ax.table(cellText=chunk, colLabels=list(SUMMARY_HEADER), loc="upper center", cellLoc="center")
            table.auto_set_font_size(False)
            table.set_fontsize(7)
            table.scale(1.0, 1.15)
        pages.append(fig)
    return pages


def pdf_report(data: ArenaData, output: Path) -> None:
    """Write the report as a PDF: summary page(s), then a page per figure with its caption."""
    import matplotlib as mpl
    from matplotlib.backends.backend_pdf import PdfPages

    with mpl.rc_context({"pdf.fonttype": 42}), PdfPages(output, metadata={"Creator": "mrcr-ompl (matplotlib)"}) \
            as pages:
        for fig in _summary_page(data):
            pages.savefig(fig)
        for _, kind, fig in report_figures(data):
            fig.text(0.01, 0.005, f"{dict(FIGURE_KINDS)[kind]}. {_caption(kind)}", fontsize=7, color="0.35",
                     ha="left", va="bottom", wrap=True)
            engine: Any = fig.get_layout_engine()
            engine.set(rect=(0.0, 0.06, 1.0, 0.94))
            pages.savefig(fig)


def write_report(database: str | Path, output: str | Path) -> ArenaData:
    """Read ``database`` and write its report to ``output`` (``.html`` or ``.pdf``),
    whole or not at all. Returns the data reported on.

    Raises
    ------
    ReportError
        The database cannot be read, or the suffix of ``output`` is not one of
        :data:`REPORT_FORMATS`.
    """
    import tempfile

    output = Path(output)
    report_format = REPORT_FORMATS.get(output.suffix.lower())
    if report_format is None:
        raise ReportError(f"{output}: must end in .html or .pdf")
    data = read_arena_database(database)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{output.name}.", suffix=".tmp", dir=output.parent)
    try:
        if report_format == "html":
            with open(descriptor, "w", encoding="utf-8") as stream:
                stream.write(html_report(data))
        else:
            import os

            os.close(descriptor)
            pdf_report(data, Path(temporary))
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    move_into_place(Path(temporary), output)
    return data
