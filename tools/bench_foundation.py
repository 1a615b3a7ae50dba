"""Benchmark of the foundation: planner times, oracle throughput, optimality ratio.

Prints tables (medians of several runs, each with a fresh oracle so nothing is
cached between runs):

1. ``single`` planning time for n = 5..20 (clutter, k = 2 scene, robot r1 alone);
2. ``dp`` planning time with k = 2 for n = 5..15 (clutter);
3. ``greedy`` planning time with k = 5, n = 25 (scattered);
4. oracle path queries per second, uncached (fresh oracle, random worlds) and
   cached (the same queries again);
5. the optimality ratio, executed dp makespan / optimal single-robot makespan, on
   the committed experiment-1 suites (scenes/exp1), per kind and n.

Usage::

    python tools/bench_foundation.py              # everything (about 15-25 minutes)
    python tools/bench_foundation.py --quick      # fewer sizes and runs
    python tools/bench_foundation.py --only ratio # one table
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from table import print_table  # tools/table.py (the scripts run from tools/)

from mrcr_ompl.feasibility import InfeasibleScene, removable
from mrcr_ompl.generate import generate_scene
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.pipeline import PlanningFailure
from mrcr_ompl.scene import Scene
from mrcr_ompl.task import TASK_PLANNERS, Budget

ROOT = Path(__file__).resolve().parent.parent


def _time_planner(scene: Scene, task: str, runs: int, lookahead: bool = True) -> tuple[float, float]:
    """Median planning time (s) over ``runs`` fresh oracles, and the makespan."""
    times, makespan = [], float("nan")
    for _ in range(runs):
        oracle = CostOracle(scene)
        started = time.perf_counter()
        result = TASK_PLANNERS[task](oracle, lookahead=lookahead, budget=Budget(), seed=0)
        times.append(time.perf_counter() - started)
        makespan = result.predicted_makespan
    return statistics.median(times), makespan


def bench_single(sizes: list[int], runs: int) -> None:
    rows = []
    for n in sizes:
        scene = generate_scene("clutter", 2, n, 0, feasibility=removable)
        median, makespan = _time_planner(scene, "single", runs if n <= 16 else 1)
        rows.append([n, f"{median:.2f}", f"{makespan:.1f}", runs if n <= 16 else 1])
    print_table("single: exact single-robot DP (clutter-k2-nN-s0, robot r1)",
                ["n", "time [s]", "makespan [s]", "runs"], rows)


def bench_dp(sizes: list[int], runs: int) -> None:
    rows = []
    for n in sizes:
        scene = generate_scene("clutter", 2, n, 0, feasibility=removable)
        median, makespan = _time_planner(scene, "dp", runs)
        rows.append([n, f"{median:.2f}", f"{makespan:.1f}", runs])
    print_table("dp: k = 2, lookahead (clutter-k2-nN-s0)",
                ["n", "time [s]", "predicted makespan [s]", "runs"], rows)


def bench_greedy(runs: int) -> None:
    scene = generate_scene("scattered", 5, 25, 0, feasibility=removable)
    rows = []
    for lookahead in (True, False):
        median, makespan = _time_planner(scene, "greedy", runs, lookahead)
        rows.append(["on" if lookahead else "off", f"{median:.3f}", f"{makespan:.1f}", runs])
    print_table("greedy: k = 5, n = 25 (scattered-k5-n25-s0)",
                ["lookahead", "time [s]", "predicted makespan [s]", "runs"], rows)


def bench_oracle(queries: int, runs: int) -> None:
    scene = generate_scene("clutter", 2, 15, 1, feasibility=removable)
    n = len(scene.objects)
    rng = np.random.default_rng(0)
    worlds = [(int(rng.integers(2)), int(rng.integers(n)), int(rng.integers(1 << n))) for _ in range(queries)]
    rows = []
    for label, ask in (("path", lambda oracle, robot, target, present: oracle.path(robot, target, present)),
                       ("retrieval (path + timing)", lambda oracle, robot, target, present:
                        oracle.retrieval(robot, target, present | 1 << target, 0.0))):
        uncached, cached = [], []
        for _ in range(runs):
            oracle = CostOracle(scene)
            oracle.roadmap(0)
            oracle.roadmap(1)
            started = time.perf_counter()
            for robot, target, present in worlds:
                ask(oracle, robot, target, present)
            uncached.append(queries / (time.perf_counter() - started))
            started = time.perf_counter()
            for robot, target, present in worlds:
                ask(oracle, robot, target, present)
            cached.append(queries / (time.perf_counter() - started))
        rows.append([label, "uncached", f"{statistics.median(uncached):,.0f}", runs])
        rows.append([label, "cached", f"{statistics.median(cached):,.0f}", runs])
    print_table(f"oracle: queries per second ({queries} random (robot, object, world) queries, clutter-k2-n15-s1)",
                ["query", "cache", "queries/s", "runs"], rows)


def bench_ratio(sizes: list[int], seeds: int, motion: str = "vg", tasks: tuple[str, ...] = ("dp",)) -> None:
    """Executed makespan over the optimal single-robot makespan, per kind and n.

    With ``motion="vg-rvo"`` the search runs on the exit-reservation model and the
    plan is executed with ORCA (:mod:`mrcr_ompl.execution.concurrent`).
    """
    from mrcr_ompl.pipeline import PlanRequest, execute_plan

    rows = []
    for kind in ("clutter", "scattered"):
        for n in sizes:
            paths = sorted((ROOT / "scenes" / "exp1").glob(f"{kind}-k2-n{n}-s*.json"))[:seeds]
            for task in tasks:
                ratios, predicted_ratios = [], []
                for path in paths:
                    scene = Scene.load(path)
                    single = TASK_PLANNERS["single"](CostOracle(scene), lookahead=False, budget=Budget(),
                                                     seed=0).predicted_makespan
                    oracle = CostOracle(scene, model="vg-exit" if motion == "vg-rvo" else "vg")
                    task_plan = TASK_PLANNERS[task](oracle, lookahead=True, budget=Budget(), seed=0)
                    try:
                        plan = execute_plan(oracle, task_plan, PlanRequest(task, motion, lookahead=True))
                    except (InfeasibleScene, PlanningFailure):
                        plan = None
                    if plan is not None:
                        ratios.append(plan.makespan / single)
                        predicted_ratios.append(task_plan.predicted_makespan / single)
                if ratios:
                    rows.append([kind, n, task, len(ratios), f"{statistics.median(predicted_ratios):.3f}",
                                 f"{statistics.median(ratios):.3f}", f"{min(ratios):.3f}", f"{max(ratios):.3f}"])
    print_table(f"optimality ratio: makespan (k = 2, lookahead, motion {motion}) / optimal single-robot makespan, "
                "scenes/exp1", ["kind", "n", "task", "scenes", "predicted (median)", "executed (median)", "min", "max"],
                rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer sizes and runs")
    parser.add_argument("--only", choices=["single", "dp", "greedy", "oracle", "ratio"], default=None)
    parser.add_argument("--motion", choices=["vg", "vg-rvo"], default="vg",
                        help="execution for the ratio table (vg-rvo also runs greedy)")
    arguments = parser.parse_args()
    runs = 1 if arguments.quick else 3
    tables = {
        "single": lambda: bench_single([5, 10, 15] if arguments.quick else list(range(5, 21)), runs),
        "dp": lambda: bench_dp([5, 10, 15] if arguments.quick else list(range(5, 16)), runs),
        "greedy": lambda: bench_greedy(3 if arguments.quick else 5),
        "oracle": lambda: bench_oracle(20000, runs),
        "ratio": lambda: bench_ratio([5, 9, 15] if arguments.quick else [5, 7, 9, 11, 13, 15],
                                     2 if arguments.quick else 5, arguments.motion,
                                     ("dp", "greedy") if arguments.motion == "vg-rvo" else ("dp",)),
    }
    for name, table in tables.items():
        if arguments.only in (None, name):
            table()


if __name__ == "__main__":
    main()
