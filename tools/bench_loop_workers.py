"""How many plans execution in the loop judges in a fixed time, by worker count.

For each scene, makes greedy's plan on the ``vg-exit`` model and runs the loop
(:func:`mrcr_ompl.execution.refinement.refine`, vg-rvo, lookahead on) for
``--seconds`` with each worker count in turn, then prints the plans judged, the
executions run (judged or run ahead and never asked for), the executions per
second and the executed makespan of the plan chosen. Run it on a quiet machine:
the workers share its cores with whatever else runs.

    python tools/bench_loop_workers.py --seconds 30 --workers 1,2 \\
        scenes/exp1/clutter-k2-n15-s0.json scenes/exp1/scattered-k2-n15-s1.json
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from table import print_table  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenes", nargs="+", help="scene files")
    parser.add_argument("--seconds", type=float, default=30.0, help="the loop's budget per run (s)")
    parser.add_argument("--workers", default="1,2", help="worker counts to compare, e.g. 1,2")
    arguments = parser.parse_args()
    counts = [int(count) for count in arguments.workers.split(",")]
    if any(count < 1 for count in counts):
        parser.error("--workers: every count must be >= 1")

    from mrcr_ompl.execution.refinement import refine
    from mrcr_ompl.oracle import CostOracle
    from mrcr_ompl.scene import Scene
    from mrcr_ompl.task.greedy import plan_greedy

    rows, rates = [], {count: [] for count in counts}
    for path in arguments.scenes:
        scene = Scene.load(path)
        for count in counts:
            oracle = CostOracle(scene, model="vg-exit")
            task_plan = plan_greedy(oracle, True)
            started = time.perf_counter()
            refinement = refine(oracle, task_plan, motion_planner="vg-rvo", lookahead=True, seed=0,
                                seconds=arguments.seconds, add_greedy=False, workers=count)
            wall = time.perf_counter() - started
            if refinement is None:
                rows.append([scene.name, str(count), "-", "-", "-", "-", f"{wall:.1f}"])
                continue
            rate = refinement.executions / wall
            rates[count].append(rate)
            rows.append([scene.name, str(refinement.workers), str(refinement.executions),
                         str(refinement.simulations), f"{rate:.2f}", f"{refinement.executed:.2f}", f"{wall:.1f}"])
    print_table(f"execution in the loop, {arguments.seconds:g} s per run (greedy's plan, vg-rvo, lookahead on)",
                ["scene", "workers", "plans judged", "executions", "judged / s", "executed (s)", "wall (s)"], rows)
    base = counts[0]
    for count in counts[1:]:
        ratios = [mine / theirs for mine, theirs in zip(rates[count], rates[base]) if theirs > 0]
        if ratios:
            print(f"plans judged per second, {count} workers over {base}: median {statistics.median(ratios):.2f} "
                  f"(range {min(ratios):.2f}-{max(ratios):.2f}, {len(ratios)} scenes)")


if __name__ == "__main__":
    main()
