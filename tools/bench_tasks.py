"""Benchmark of the task planners on the experiment-1 suites (Tang, Han, Yu, IROS 2020).

For every scene of ``scenes/exp1`` (k = 2, n = 5..15, clutter and scattered),
every task planner and lookahead on and off, one run of ``mrcr plan``'s pipeline
(:func:`mrcr_ompl.pipeline.plan_scene`: plan, execute, validate) in a fresh
process, through ``mrcr bench``'s machinery
(:mod:`mrcr_ompl.bench.task_planners`). Runs are kept in a journal next to
``--db``, so the same command run again only runs what is missing. Prints, per
kind, n, planner and lookahead, the medians over seeds of

* the executed makespan over the optimal single-robot makespan (the paper's
  optimality ratio),
* the executed makespan over the best lower bound (``stats.lower_bound``: the
  bounds of :mod:`mrcr_ompl.task.bounds` and the planner's own),
* the planning time (s),

then the lookahead gain (executed makespan without / with lookahead, per scene)
and, with ``--figure``, a figure in the style of the paper's (ratio against n,
one line per planner). A run that fails or times out without a plan is counted
in the ``failed`` column; one whose planner stopped with a plan it had not
proven its best (its time limit, or astar's early stop before the loop) is
counted in ``cut``.

Usage::

    python tools/bench_tasks.py --quick                          # n = 5, 9; 2 seeds; 4 planners
    python tools/bench_tasks.py --motion vg-rvo --figure out/ratio.pdf
    python tools/bench_tasks.py --tasks greedy,mcts --sizes 15 --seeds 5 --limits astar=400
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

from table import print_table  # tools/table.py (the scripts run from tools/)

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_TASKS = ("greedy", "mcts", "dp", "astar", "cpsat")
#: Per-planner time limits (s); anytime planners use all of theirs on hard scenes.
DEFAULT_LIMITS = {"greedy": 60.0, "mcts": 60.0, "dp": 60.0, "astar": 60.0, "cpsat": 15.0}


def _parse_limits(text: str) -> dict[str, float]:
    limits = dict(DEFAULT_LIMITS)
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, _, value = item.partition("=")
        try:
            limits[name] = float(value)
        except ValueError:
            raise SystemExit(f"--limits {item!r}: expected planner=seconds") from None
        if not limits[name] > 0:
            raise SystemExit(f"--limits {item!r}: the time limit must be positive")
    return limits


def _kind(record) -> str:
    return record.scene.split("-")[0]


def _figure(records: list, tasks: list[str], path: Path) -> None:
    """Optimality ratio against n per planner (lookahead on), one panel per kind."""
    from matplotlib import rcParams
    from matplotlib.figure import Figure

    rcParams["pdf.fonttype"] = 42
    figure = Figure(figsize=(8.0, 2.8), layout="constrained")
    axes = figure.subplots(1, 2, sharey=True)
    for axis, kind in zip(axes, ("clutter", "scattered")):
        for task in tasks:
            runs = [r for r in records if _kind(r) == kind and r.task == task and r.lookahead and r.solved
                    and r.single_robot_makespan]
            sizes = sorted({r.n_objects for r in runs})
            medians = [statistics.median(r.executed_makespan / r.single_robot_makespan for r in runs
                                         if r.n_objects == n) for n in sizes]
            axis.plot(sizes, medians, marker="o", label=task)
        # The best lower bound over the same baseline: no plan of the model can go below it.
        bounded = [r for r in records if _kind(r) == kind and r.lookahead and r.solved and r.single_robot_makespan]
        sizes = sorted({r.n_objects for r in bounded})
        axis.plot(sizes, [statistics.median(r.lower_bound / r.single_robot_makespan for r in bounded
                                            if r.n_objects == n) for n in sizes],
                  color="black", linestyle="--", linewidth=1.0, label="lower bound")
        axis.axhline(0.5, color="0.6", linewidth=0.8, linestyle=":")
        axis.set_title(kind)
        axis.set_xlabel("objects n")
    axes[0].set_ylabel("makespan / single robot")
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside right upper", frameon=False)
    figure.savefig(path)


def _ratio_table(records: list, tasks: list[str]) -> list[list]:
    rows = []
    for kind, k in sorted({(_kind(r), r.k_robots) for r in records}):
        for n in sorted({r.n_objects for r in records if (_kind(r), r.k_robots) == (kind, k)}):
            for task in tasks:
                for lookahead, refine in sorted({(r.lookahead, r.refine) for r in records}, reverse=True):
                    group = [r for r in records if (_kind(r), r.k_robots, r.n_objects, r.task, r.lookahead,
                                                    r.refine) == (kind, k, n, task, lookahead, refine)]
                    if not group:
                        continue
                    done = [r for r in group if r.solved]
                    cut = sum(r.status == "timeout-with-solution" for r in done)
                    cells = [kind, k, n, task, "on" if lookahead else "off", "on" if refine else "off", len(done),
                             cut, len(group) - len(done)]
                    if done:
                        with_single = [r for r in done if r.single_robot_makespan]
                        ratios = [r.executed_makespan / r.single_robot_makespan for r in with_single]
                        cells += [f"{statistics.median(ratios):.3f}" if with_single else "-",
                                  f"{statistics.median(r.executed_makespan / r.lower_bound for r in done):.3f}",
                                  f"{statistics.median(r.predicted_makespan / r.lower_bound for r in done):.3f}",
                                  f"{statistics.median(r.planning_time for r in done):.2f}"]
                    else:
                        cells += ["-"] * 4
                    rows.append(cells)
    return rows


def _error_table(records: list, tasks: list[str]) -> list[list]:
    """Per kind, k and planner (lookahead on): the prediction error of the executed
    plans, signed (executed - predicted) / executed and absolute, and where the
    executed time went that the model did not predict (mean seconds per trip,
    median over the runs)."""
    rows = []
    for kind, k in sorted({(_kind(r), r.k_robots) for r in records}):
        for task in tasks:
            for refine in sorted({r.refine for r in records}, reverse=True):
                done = [r for r in records if (_kind(r), r.k_robots, r.task, r.refine) == (kind, k, task, refine)
                        and r.lookahead and r.solved]
                if done:
                    rows.append(_error_cells(kind, k, task, refine, done))
    return rows


def _error_cells(kind: str, k: int, task: str, refine: bool, done: list) -> list:
    from mrcr_ompl.bench.task_planners import TIME_CAUSES

    signed = [(r.executed_makespan - r.predicted_makespan) / r.executed_makespan for r in done]
    cells = [kind, k, task, "on" if refine else "off", len(done), f"{100 * statistics.median(signed):+.1f} %",
             f"{100 * statistics.median(abs(e) for e in signed):.1f} %",
             f"{100 * min(signed):+.1f} .. {100 * max(signed):+.1f} %"]
    for cause in TIME_CAUSES:
        values = [getattr(r, cause) for r in done if getattr(r, cause) is not None]
        cells.append(f"{statistics.median(values):+.2f}" if values else "-")
    return cells


def _ranking_table(records: list, tasks: list[str]) -> list[list]:
    """Per planner and refinement setting (lookahead on), over the scenes where
    both it and greedy have a plan: on how many it executes no worse than greedy,
    the median of its executed makespan over greedy's, and how many of its plans
    execute below their own lower bound (which would make the bound wrong)."""
    by_key = {(r.scene, r.task, r.lookahead, r.refine): r for r in records if r.solved}
    rows = []
    for task in tasks:
        for refine in sorted({r.refine for r in records}, reverse=True):
            pairs = [(r, by_key[(r.scene, "greedy", True, refine)]) for r in by_key.values()
                     if (r.task, r.lookahead, r.refine) == (task, True, refine)
                     and (r.scene, "greedy", True, refine) in by_key]
            own = [r for r in by_key.values() if (r.task, r.lookahead, r.refine) == (task, True, refine)]
            if not own:
                continue
            below = sum(r.executed_makespan < r.lower_bound * (1 - 1e-9) for r in own)
            if task == "greedy" or not pairs:
                rows.append([task, "on" if refine else "off", len(own), "-", "-", below])
                continue
            no_worse = sum(r.executed_makespan <= g.executed_makespan * (1 + 1e-9) for r, g in pairs)
            ratio = statistics.median(r.executed_makespan / g.executed_makespan for r, g in pairs)
            share = f"{no_worse} ({100 * no_worse / len(pairs):.0f} %)"
            rows.append([task, "on" if refine else "off", len(pairs), share, f"{ratio:.3f}", below])
    return rows


def _gain_table(records: list, tasks: list[str]) -> list[list]:
    by_key = {(r.scene, r.task, r.lookahead, r.refine): r for r in records}
    rows = []
    for kind in sorted({_kind(r) for r in records}):
        for task in tasks:
            gains = []
            for r in records:
                off = by_key.get((r.scene, task, False, r.refine))
                if (_kind(r), r.task, r.lookahead) == (kind, task, True) and r.solved and off and off.solved:
                    gains.append(off.executed_makespan / r.executed_makespan)
            if gains:
                rows.append([kind, task, len(gains), f"{statistics.median(gains):.3f}", f"{min(gains):.3f}",
                             f"{max(gains):.3f}"])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="n = 5 and 9, 2 seeds, greedy/mcts/dp/cpsat")
    parser.add_argument("--tasks", default=",".join(DEFAULT_TASKS))
    parser.add_argument("--sizes", default="5,7,9,11,13,15")
    parser.add_argument("--seeds", type=int, default=5, help="scenes per (kind, n): seeds 0..N-1 of scenes/exp1")
    parser.add_argument("--motion", choices=["vg", "vg-rvo"], default="vg")
    parser.add_argument("--limits", default="", help="per-planner time limits, e.g. astar=400,cpsat=30 (s); "
                        f"defaults {DEFAULT_LIMITS}")
    parser.add_argument("--scenes", nargs="+", default=None,
                        help="scene files to run instead of the scenes/exp1 suites (--sizes and --seeds then unused)")
    parser.add_argument("--lookahead", choices=["on", "off", "both"], default="both")
    parser.add_argument("--refine", choices=["on", "off", "both"], default="on",
                        help="execution in the loop (mrcr plan --refine); both: side by side")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--workers", type=int, default=None,
                        help="processes each run's execution loop uses (default: the cores over --jobs)")
    parser.add_argument("--db", default=None, help="the runs database (default out/bench-tasks-MOTION.db); "
                        "its journal makes a repeated command resume")
    parser.add_argument("--figure", default=None, help="write the ratio figure (.pdf/.png)")
    arguments = parser.parse_args()
    tasks = arguments.tasks.split(",")
    sizes = [int(n) for n in arguments.sizes.split(",")]
    seeds = arguments.seeds
    if arguments.quick:
        tasks, sizes, seeds = ["greedy", "mcts", "dp", "cpsat"], [5, 9], 2
    limits = _parse_limits(arguments.limits)
    lookaheads = {"on": (True,), "off": (False,), "both": (True, False)}[arguments.lookahead]

    from tqdm import tqdm

    from mrcr_ompl.bench import task_planners as bench
    from mrcr_ompl.scene import Scene

    try:
        bench.parse_tasks(",".join(tasks))
    except bench.BenchError as error:
        parser.error(str(error))
    if arguments.scenes:
        files = [Path(file).resolve() for file in arguments.scenes]
    else:
        files = [path for kind in ("clutter", "scattered") for n in sizes
                 for path in sorted((ROOT / "scenes" / "exp1").glob(f"{kind}-k2-n{n}-s*.json"))[:seeds]]
    scenes = {str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path): Scene.load(path) for path in files}
    refines = {"on": (True,), "off": (False,), "both": (True, False)}[arguments.refine]
    workers = arguments.workers if arguments.workers is not None else bench.loop_workers(arguments.jobs)
    if workers < 1:
        parser.error(f"--workers: must be >= 1, got {workers}")
    runs = [run for task in tasks for run in bench.make_bench_tasks(list(scenes.values()), [task], arguments.motion,
                                                                    lookaheads, 1, limits[task], refines,
                                                                    workers)]
    db_path = Path(arguments.db or ROOT / "out" / f"bench-tasks-{arguments.motion}.db")
    db_path.parent.mkdir(parents=True, exist_ok=True)
    journal = bench.bench_journal_path(db_path)
    todo = bench.pending_bench_count(runs, journal)
    print(f"{len(runs)} runs, {todo} to do (journal {journal})", file=sys.stderr)
    with tqdm(total=todo, desc="bench", unit="run", disable=None) as bar:
        def progress(record: bench.BenchRecord) -> None:
            bar.set_postfix_str(f"{record.scene} {record.task}: {record.status}")
            bar.update(1)

        records = bench.run_bench(runs, arguments.jobs, journal, progress)
    bench.write_database(db_path, bench.scene_rows(scenes), records)

    print_table(f"task planners on {'the given scenes' if arguments.scenes else 'scenes/exp1 (k = 2)'}, executed "
                f"with {arguments.motion}; medians over seeds "
                f"(time limits: {', '.join(f'{t} {limits[t]:g} s' for t in tasks)})",
                ["kind", "k", "n", "task", "lookahead", "refine", "plans", "cut", "failed", "exec / single",
                 "exec / lower bound", "predicted / lower bound", "planning (s)"],
                _ratio_table(records, tasks))
    print_table("prediction error of the executed plans (lookahead on): (executed - predicted) / executed, median "
                "and range over runs; then the executed time beyond the prediction, mean s per trip (median over "
                "runs): departure (left later than predicted), driving in the exit zone, the depot lane and the "
                "room beyond the robot alone, yielding, waiting for a lift, and the model's congestion allowance",
                ["kind", "k", "task", "refine", "plans", "signed", "|error|", "range", "departure", "exit", "lane",
                 "room", "yielding", "lift wait", "allowance"], _error_table(records, tasks))
    print_table("ranking after execution (lookahead on): scenes where the planner executes no worse than greedy "
                "with the same refinement setting, its executed makespan over greedy's (median), and plans that "
                "execute below their own lower bound",
                ["task", "refine", "scenes", "no worse than greedy", "exec / greedy", "below bound"],
                _ranking_table(records, tasks))
    print_table("lookahead gain: executed makespan without / with lookahead, per scene",
                ["kind", "task", "scenes", "median", "min", "max"], _gain_table(records, tasks))
    for r in records:
        if not r.solved:
            print(f"  {r.scene} {r.task} lookahead={'on' if r.lookahead else 'off'}: {r.status} {r.message[:100]}")
    print(f"\nruns: {db_path}")
    if arguments.figure:
        _figure(records, tasks, Path(arguments.figure))
        print(f"figure: {arguments.figure}")


if __name__ == "__main__":
    main()
