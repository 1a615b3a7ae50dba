"""Benchmark of the task planners on the experiment-1 suites (Tang, Han, Yu, IROS 2020).

For every scene of ``scenes/exp1`` (k = 2, n = 5..15, clutter and scattered) and
every task planner, with lookahead on and off: the plan is made on the oracle's
``vg`` model and executed with the waiting executor (``vg``) or with ``vg-rvo``
(``--motion vg-rvo``: search on ``vg-exit``). Prints, per kind, n, planner and
lookahead, the medians over seeds of

* the executed makespan over the optimal single-robot makespan (the paper's
  optimality ratio; ``single`` is exact up to n = 24),
* the executed makespan over the best proven lower bound
  (:func:`mrcr_ompl.task.bounds.best_lower_bound`, with the planner's own bound),
* the planning time (s),

then the lookahead gain (makespan without / with), and writes a figure in the
style of the paper's (ratio against n, one line per planner) when ``--figure``
is given. Every executed plan is validated by the executor; a planner that
fails or runs out of time on a scene is counted in the ``failed`` column.

Usage::

    python tools/bench_tasks.py --quick                      # n = 5, 9; seeds 0-1; 4 planners
    python tools/bench_tasks.py --figure out/ratio.pdf       # everything (long: about 1 h)
    python tools/bench_tasks.py --tasks greedy,mcts --sizes 15 --seeds 5
"""

from __future__ import annotations

import argparse
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from table import print_table  # tools/table.py (the scripts run from tools/)

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_TASKS = ("greedy", "mcts", "dp", "astar", "cpsat")


def _one(job: tuple[str, str, bool, str, float]) -> dict:
    """Plan and execute one (scene, planner, lookahead); a row of results."""
    from mrcr_ompl.execute import execute_task_plan
    from mrcr_ompl.motion.vg_rvo import VgRvoStatus, execute_vg_rvo
    from mrcr_ompl.oracle import CostOracle
    from mrcr_ompl.scene import Scene
    from mrcr_ompl.task import TASK_PLANNERS, Budget
    from mrcr_ompl.task.bounds import best_lower_bound

    path, task, lookahead, motion, time_limit = job
    scene = Scene.load(path)
    row = {"scene": Path(path).stem, "kind": scene.name.split("-")[0], "n": len(scene.objects), "task": task,
           "lookahead": lookahead, "makespan": None}
    single = TASK_PLANNERS["single"](CostOracle(scene), False, Budget()).predicted_makespan
    oracle = CostOracle(scene, motion="vg-exit" if motion == "vg-rvo" else "vg")
    started = time.perf_counter()
    task_plan = TASK_PLANNERS[task](oracle, lookahead, Budget(time_limit))
    row["planning_time"] = time.perf_counter() - started
    if not task_plan.solved:
        row["failure"] = f"{task_plan.status.value}: {task_plan.message[:80]}"
        return row
    bound, _ = best_lower_bound(CostOracle(scene), ("task_planner", task_plan.lower_bound))
    if motion == "vg-rvo":
        result = execute_vg_rvo(oracle, task_plan, lookahead=lookahead, task_planner=task, seed=0,
                                planning_time=row["planning_time"])
        plan = result.plan if result.status is VgRvoStatus.SOLVED else None
    else:
        plan = execute_task_plan(oracle, task_plan, lookahead=lookahead, task_planner=task, motion_planner="vg",
                                 seed=0, planning_time=row["planning_time"]).plan
    if plan is None:
        row["failure"] = "execution failed"
        return row
    row.update(makespan=plan.makespan, single=single, bound=bound)
    return row


def _figure(rows: list[dict], tasks: list[str], path: str) -> None:
    """Optimality ratio against n per planner (lookahead on), one panel per kind."""
    from matplotlib import rcParams
    from matplotlib.figure import Figure

    rcParams["pdf.fonttype"] = 42
    figure = Figure(figsize=(7.0, 2.8), constrained_layout=True)
    axes = figure.subplots(1, 2, sharey=True)
    for axis, kind in zip(axes, ("clutter", "scattered")):
        for task in tasks:
            points = sorted({r["n"] for r in rows if r["kind"] == kind and r["task"] == task})
            medians = []
            for n in points:
                ratios = [r["makespan"] / r["single"] for r in rows if r["kind"] == kind and r["task"] == task
                          and r["n"] == n and r["lookahead"] and r["makespan"] is not None]
                medians.append(statistics.median(ratios) if ratios else float("nan"))
            axis.plot(points, medians, marker="o", label=task)
        axis.axhline(0.5, color="0.6", linewidth=0.8, linestyle="--")
        axis.set_title(kind)
        axis.set_xlabel("objects n")
    axes[0].set_ylabel("makespan / single robot")
    axes[1].legend(frameon=False)
    figure.savefig(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="n = 5 and 9, seeds 0-1, greedy/mcts/dp/cpsat")
    parser.add_argument("--tasks", default=",".join(DEFAULT_TASKS))
    parser.add_argument("--sizes", default="5,7,9,11,13,15")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--motion", choices=["vg", "vg-rvo"], default="vg")
    parser.add_argument("--time-limit", type=float, default=400.0, help="per planning run (s)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--figure", default=None, help="write the ratio figure (.pdf/.png)")
    arguments = parser.parse_args()
    tasks = arguments.tasks.split(",")
    sizes = [int(n) for n in arguments.sizes.split(",")]
    seeds = arguments.seeds
    if arguments.quick:
        tasks, sizes, seeds = ["greedy", "mcts", "dp", "cpsat"], [5, 9], 2
    from mrcr_ompl.task import TASK_PLANNERS

    unknown = [task for task in tasks if task not in TASK_PLANNERS]
    if unknown:
        parser.error(f"--tasks: unknown task planners {', '.join(unknown)} (available: {', '.join(TASK_PLANNERS)})")
    jobs = [(str(path), task, lookahead, arguments.motion, arguments.time_limit)
            for kind in ("clutter", "scattered") for n in sizes
            for path in sorted((ROOT / "scenes" / "exp1").glob(f"{kind}-k2-n{n}-s*.json"))[:seeds]
            for task in tasks for lookahead in (True, False)]
    with ProcessPoolExecutor(arguments.jobs) as pool:
        rows = list(pool.map(_one, jobs))

    table = []
    for kind in ("clutter", "scattered"):
        for n in sizes:
            for task in tasks:
                for lookahead in (True, False):
                    group = [r for r in rows if (r["kind"], r["n"], r["task"], r["lookahead"]) == (kind, n, task,
                                                                                              lookahead)]
                    done = [r for r in group if r["makespan"] is not None]
                    cells = [kind, n, task, "on" if lookahead else "off", len(done), len(group) - len(done)]
                    if done:
                        cells += [f"{statistics.median(r['makespan'] / r['single'] for r in done):.3f}",
                                  f"{statistics.median(r['makespan'] / r['bound'] for r in done):.3f}",
                                  f"{statistics.median(r['planning_time'] for r in done):.2f}"]
                    else:
                        cells += ["-", "-", "-"]
                    table.append(cells)
    print_table(f"task planners on scenes/exp1 (k = 2), executed with {arguments.motion}; medians over seeds",
                ["kind", "n", "task", "lookahead", "plans", "failed", "exec / single", "exec / lower bound",
                "planning (s)"], table)

    gains = []
    for kind in ("clutter", "scattered"):
        for task in tasks:
            pairs = []
            for r in rows:
                if (r["kind"], r["task"], r["lookahead"]) == (kind, task, True) and r["makespan"] is not None:
                    off = [o for o in rows if (o["scene"], o["task"], o["lookahead"]) == (r["scene"], task, False)]
                    if off and off[0]["makespan"] is not None:
                        pairs.append(off[0]["makespan"] / r["makespan"])
            if pairs:
                gains.append([kind, task, len(pairs), f"{statistics.median(pairs):.3f}", f"{max(pairs):.3f}"])
    print_table("lookahead gain: executed makespan without / with lookahead",
                ["kind", "task", "scenes", "median", "max"], gains)
    for r in rows:
        if r["makespan"] is None:
            print(f"  {r['scene']} {r['task']} lookahead={'on' if r['lookahead'] else 'off'}: {r.get('failure')}")
    if arguments.figure:
        _figure(rows, tasks, arguments.figure)
        print(f"\nfigure: {arguments.figure}")


if __name__ == "__main__":
    main()
