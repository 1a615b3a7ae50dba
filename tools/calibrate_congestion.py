"""Measure the congestion constant of the ``vg-exit`` model against ``vg-rvo``.

For each candidate ``congestion_per_robot`` (see
:mod:`mrcr_ompl.oracle.exit_reservation`), plans generated scenes with greedy on
``vg-exit``, executes the plans with ``vg-rvo`` and prints the median signed and
absolute relative error of the predicted makespan against the executed one, and
the executed makespans' sum (the constant changes the plans too). The scenes use
seeds from 1000 on, disjoint from ``tools/bench_vgrvo.py`` (seeds from 100),
which checks the chosen constant on scenes it was not fitted to. ``--zone-depth``
measures the depth of the booked exit zone (:data:`ZONE_DEPTH`) the same way,
and ``--waiting-rules on,off`` whether the model books the executor's waiting
rule at the depot (``CostOracle(waiting_rules=...)``). The IQR column is the
spread of the signed errors: what ranking plans by the model suffers from.

Usage::

    python tools/calibrate_congestion.py                     # 0 .. 0.2, 48 scenes
    python tools/calibrate_congestion.py --values 0.08,0.1,0.12 --scenes 24
    python tools/calibrate_congestion.py --values 0.06 --growth 0.3 --schedule timetable \
        --zone-depth 0.1,0.5 --objects 12,15,25 --scenes 96 --first-seed 3000
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor

from mrcr_ompl.feasibility import removable
from mrcr_ompl.generate import generate_scene
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.exit_reservation import ZONE_DEPTH
from mrcr_ompl.task import TASK_PLANNERS


def _one(job: tuple[str, int, int, int, float, str, float, float, bool]
         ) -> tuple[float, str, float, float | None, int, float, float, bool]:
    """(constant, follow, predicted, executed or None, robots, growth, zone depth,
    waiting rules) for one scene."""
    from mrcr_ompl.execution.concurrent import execute_concurrently
    from mrcr_ompl.motion.vg_rvo import VgRvoSettings

    kind, robots, objects, seed, constant, follow, growth, depth, waiting = job
    scene = generate_scene(kind, robots, objects, seed, feasibility=removable)
    oracle = CostOracle(scene, model="vg-exit", congestion_per_robot=constant, congestion_growth=growth,
                        exit_zone_depth=depth, waiting_rules=waiting)
    task_plan = TASK_PLANNERS["greedy"](oracle, lookahead=True, budget=None, seed=0)
    result = execute_concurrently(oracle, task_plan, lookahead=True, seed=seed,
                                  settings=VgRvoSettings(schedule=follow))
    executed = result.makespan if result.solved else None
    return constant, follow, task_plan.predicted_makespan, executed, robots, growth, depth, waiting


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--values", default="0,0.05,0.1,0.15,0.2", help="comma-separated constants to try")
    parser.add_argument("--scenes", type=int, default=48, help="scenes per constant, spread over kind x k x n")
    parser.add_argument("--growth", default="0", help="comma-separated congestion growths to try (stretch_of)")
    parser.add_argument("--robots", default="2,3,4,5", help="comma-separated robot counts k")
    parser.add_argument("--objects", default="5,9,12", help="comma-separated object counts n, in turn")
    parser.add_argument("--schedule", default="free,order,timetable",
                        help="comma-separated schedule rules of the executor (VgRvoSettings.schedule)")
    parser.add_argument("--zone-depth", default=str(ZONE_DEPTH),
                        help="comma-separated depths (m) of the booked exit zone to try (ZONE_DEPTH)")
    parser.add_argument("--waiting-rules", default="on",
                        help="comma-separated on/off: whether the model books the executor's waiting rule "
                             "at the depot (CostOracle waiting_rules)")
    parser.add_argument("--first-seed", type=int, default=1000, help="seed of the first scene; the rest follow")
    parser.add_argument("--jobs", type=int, default=2)
    arguments = parser.parse_args()
    constants = [float(value) for value in arguments.values.split(",")]
    robot_counts = [int(value) for value in arguments.robots.split(",")]
    object_counts = [int(value) for value in arguments.objects.split(",")]
    follows = arguments.schedule.split(",")
    growths = [float(value) for value in arguments.growth.split(",")]
    depths = [float(value) for value in arguments.zone_depth.split(",")]
    waitings = [_on_off(value) for value in arguments.waiting_rules.split(",")]
    scenes = []
    index = 0
    while len(scenes) < arguments.scenes:
        for kind in ("clutter", "scattered"):
            for robots in robot_counts:
                if len(scenes) < arguments.scenes:
                    scenes.append((kind, robots, object_counts[index % len(object_counts)],
                                   arguments.first_seed + index))
        index += 1
    variants = [(c, f, g, d, w) for c in constants for f in follows for g in growths for d in depths
                for w in waitings]
    jobs = [scene + variant for variant in variants for scene in scenes]
    with ProcessPoolExecutor(arguments.jobs) as pool:
        rows = list(pool.map(_one, jobs))
    print(f"vg-exit congestion constant over {len(scenes)} scenes (greedy, executed with vg-rvo)")
    header = ["constant", "growth", "zone (m)", " schedule", "waiting", "solved", "median (pred - exec) / exec",
              "median |pred - exec| / exec", "IQR of (pred - exec) / exec", "sum exec (s)"]
    print("  ".join(header))
    for constant, follow, growth, depth, waiting in variants:
        solved = [(p, e, k) for c, f, p, e, k, g, d, w in rows
                  if (c, f, g, d, w) == (constant, follow, growth, depth, waiting) and e is not None]
        signed = [(p - e) / e for p, e, _ in solved]
        quartiles = statistics.quantiles(signed, n=4) if len(signed) > 1 else [0.0, 0.0, 0.0]
        per_k = ", ".join(f"k={k}: {100 * statistics.median((p - e) / e for p, e, kk in solved if kk == k):+.1f} %"
                          f" of {sum(e for _, e, kk in solved if kk == k):.0f} s"
                          for k in robot_counts if any(kk == k for _, _, kk in solved))
        print("  ".join([f"{constant:8.3f}", f"{growth:6.3f}", f"{depth:8.2f}", f"{follow:>9}",
                         f"{'on' if waiting else 'off':>7}", f"{len(solved):6d}",
                         f"{100 * statistics.median(signed):26.1f} %",
                         f"{100 * statistics.median(abs(x) for x in signed):27.1f} %",
                         f"{100 * (quartiles[2] - quartiles[0]):27.1f} %",
                         f"{sum(e for _, e, _ in solved):12.0f}", f"  ({per_k})"]))

def _on_off(value: str) -> bool:
    if value not in ("on", "off"):
        raise SystemExit(f"--waiting-rules: expected on or off, got {value!r}")
    return value == "on"


if __name__ == "__main__":
    main()
