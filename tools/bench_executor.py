"""Speed of the vg-rvo executor alone, and a fingerprint of what it executed.

Generates scenes (clutter and scattered, k = 2..5, seeded), plans each with
greedy on the executor's own search model, and times only the execution of that
plan (``execute_concurrently``), in this process, one scene after another. Prints
per scene the executed makespan, the simulation steps, the seconds and a
fingerprint of the events and trajectories, then per k the median seconds per
execution and the steps per second.

Run it once with the code of one revision and once with another (``PYTHONPATH``
pointing at each) to compare them: equal fingerprints say the two executed the
same motions to the last bit, so any difference in seconds is speed alone::

    python tools/bench_executor.py                       # 16 scenes, n = 12 and 15, k = 5 n = 25 too
    python tools/bench_executor.py --scenes 8 --repeat 3
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import sys
import time

import numpy as np
from scene_spread import spread_scenes  # tools/scene_spread.py (the scripts run from tools/)
from table import print_table  # tools/table.py (the scripts run from tools/)

from mrcr_ompl.execution.concurrent import execute_concurrently
from mrcr_ompl.execution.registry import executor_entry
from mrcr_ompl.execution.result import ExecutionResult
from mrcr_ompl.feasibility import removable
from mrcr_ompl.generate import generate_scene
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.greedy import plan_greedy


def fingerprint(result: ExecutionResult) -> str:
    """Ten hex digits of a hash over every event and trajectory sample, exact to the bit."""
    digest = hashlib.sha1()
    for event in result.events:
        digest.update(repr((event.robot, event.kind, event.object, event.start, event.end)).encode())
    for name in sorted(result.trajectories):
        trajectory = result.trajectories[name]
        for samples in (trajectory.t, trajectory.x, trajectory.y):
            digest.update(np.ascontiguousarray(samples, float).tobytes())
    return digest.hexdigest()[:10]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=16, help="Scenes over kind x k = 2..5 (n = 12 and 15).")
    parser.add_argument("--first-seed", type=int, default=900, help="Seed of the first scene.")
    parser.add_argument("--repeat", type=int, default=1, help="Executions per scene (the median is kept).")
    parser.add_argument("--no-large", action="store_true", help="Leave out the k = 5, n = 25 scene.")
    arguments = parser.parse_args()
    jobs = spread_scenes(arguments.scenes, (2, 3, 4, 5), (12, 15), arguments.first_seed)
    if not arguments.no_large:
        jobs.append(("scattered", 5, 25, max(seed for *_, seed in jobs) + 1 if jobs else arguments.first_seed))
    model = executor_entry("vg-rvo").search_model
    rows, per_k = [], {}
    for kind, robots, objects, seed in jobs:
        scene = generate_scene(kind, robots, objects, seed, feasibility=removable)
        oracle = CostOracle(scene, model=model)
        plan = plan_greedy(oracle, True)
        seconds = []
        for _ in range(arguments.repeat):
            started = time.perf_counter()
            result = execute_concurrently(oracle, plan, lookahead=True, seed=0)
            seconds.append(time.perf_counter() - started)
        wall = statistics.median(seconds)
        steps = int(result.stats["steps"])
        makespan = f"{result.makespan:.3f}" if result.solved else result.status.value
        rows.append([f"{kind}-k{robots}-n{objects}-s{seed}", makespan, str(steps), f"{wall:.2f}",
                     f"{steps / wall:,.0f}", fingerprint(result)])
        per_k.setdefault((robots, objects == 25), []).append((wall, steps))
        print(" ".join(rows[-1]), file=sys.stderr, flush=True)
    print_table("vg-rvo executions of greedy's plans (one process)",
                ["scene", "makespan (s)", "steps", "seconds", "steps/s", "fingerprint"], rows)
    summary = [[f"{robots}" + (" (n = 25)" if large else ""), str(len(group)),
                f"{statistics.median(wall for wall, _ in group):.2f}",
                f"{sum(steps for _, steps in group) / sum(wall for wall, _ in group):,.0f}"]
               for (robots, large), group in sorted(per_k.items())]
    total_wall = sum(wall for group in per_k.values() for wall, _ in group)
    total_steps = sum(steps for group in per_k.values() for _, steps in group)
    summary.append(["all", str(len(rows)), f"{total_wall:.2f} (sum)", f"{total_steps / total_wall:,.0f}"])
    print_table("per k", ["k", "scenes", "median seconds per execution", "steps/s"], summary)


if __name__ == "__main__":
    main()
