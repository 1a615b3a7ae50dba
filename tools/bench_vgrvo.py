"""Benchmark of vg-rvo: valid plans, stuck runs, prediction error, simulation speed.

Generates scenes (clutter and scattered, k = 2..5, seeded, each removable by the
planners' rules), plans each with a task planner searching on the cheap
exit-reservation model (``vg-exit``) and executes the plan with ``vg-rvo``, and
also with the waiting executor (``vg``). Prints per (kind, k) and overall: the
share of valid plans and of stuck runs, the median absolute and signed error
of the predicted makespan (:mod:`mrcr_ompl.task.prediction`) against the
executed one, the signed error of the timetable the search ranked the plan by,
the executed makespan over the waiting executor's, and simulation steps per
second.

Usage::

    python tools/bench_vgrvo.py                      # 104 scenes, greedy, 2 processes
    python tools/bench_vgrvo.py --scenes 16 --max-objects 9
"""

from __future__ import annotations

import argparse
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

from scene_spread import spread_scenes  # tools/scene_spread.py (the scripts run from tools/)

from mrcr_ompl.feasibility import removable
from mrcr_ompl.generate import generate_scene
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task import TASK_PLANNERS
from mrcr_ompl.task.prediction import predicted_makespan


def _one(job: tuple[str, int, int, int, str]) -> dict:
    from mrcr_ompl.execution.concurrent import execute_concurrently
    from mrcr_ompl.execution.waiting import execute_with_waiting

    kind, robots, objects, seed, task = job
    scene = generate_scene(kind, robots, objects, seed, feasibility=removable)
    oracle = CostOracle(scene, model="vg-exit")
    started = time.perf_counter()
    task_plan = TASK_PLANNERS[task](oracle, lookahead=True, budget=None, seed=0)
    # The model's prediction for the plan (mrcr_ompl.task.prediction), not the
    # cautious timetable the search ranked it by.
    row = {"kind": kind, "k": robots, "n": objects, "seed": seed,
           "predicted": predicted_makespan(oracle, task_plan.trips, True), "searched": task_plan.predicted_makespan}
    started = time.perf_counter()
    result = execute_concurrently(oracle, task_plan, lookahead=True, seed=seed)
    row.update(status=result.status.value, steps=result.stats["steps"], wall=time.perf_counter() - started,
               stalls=result.stats["stalls_resolved"], executed=result.makespan if result.solved else float("nan"))
    plain = CostOracle(scene)
    waiting = execute_with_waiting(plain, TASK_PLANNERS[task](plain, lookahead=True, budget=None, seed=0),
                                   lookahead=True)
    row["waiting"] = waiting.makespan
    return row


def _summary(group: list[dict]) -> list[str]:
    solved = [r for r in group if r["status"] == "solved"]
    signed = [(r["predicted"] - r["executed"]) / r["executed"] for r in solved]
    errors = [abs(error) for error in signed]
    searched = [(r["searched"] - r["executed"]) / r["executed"] for r in solved]
    versus = [r["executed"] / r["waiting"] for r in solved]
    rate = sum(r["steps"] for r in group) / max(sum(r["wall"] for r in group), 1e-9)
    return [str(len(group)), f"{100 * len(solved) / len(group):.0f} %",
            f"{100 * sum(r['status'] == 'stuck' for r in group) / len(group):.0f} %",
            f"{100 * statistics.median(errors):.1f} %" if errors else "-",
            f"{100 * statistics.median(signed):+.1f} %" if signed else "-",
            f"{100 * statistics.median(searched):+.1f} %" if searched else "-",
            f"{statistics.median(versus):.3f}" if versus else "-",
            str(sum(r["stalls"] for r in group)), f"{rate:,.0f}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=104, help="number of scenes, spread over kind x k")
    parser.add_argument("--task", default="greedy")
    parser.add_argument("--max-objects", type=int, default=15)
    parser.add_argument("--jobs", type=int, default=2)
    arguments = parser.parse_args()
    sizes = [n for n in (5, 9, 12, 15) if n <= arguments.max_objects]
    jobs = [(*scene, arguments.task) for scene in spread_scenes(arguments.scenes, (2, 3, 4, 5), sizes, 100)]
    with ProcessPoolExecutor(arguments.jobs) as pool:
        rows = list(pool.map(_one, jobs))

    header = ["kind", "k", "scenes", "valid", "stuck", "median |pred - exec| / exec", "median bias",
              "bias of the search's timetable", "exec / waiting exec",
              "stalls resolved", "steps/s"]
    table = [[kind, str(robots)] + _summary(group)
             for kind in ("clutter", "scattered") for robots in (2, 3, 4, 5)
             if (group := [r for r in rows if r["kind"] == kind and r["k"] == robots])]
    table.append(["all", "-"] + _summary(rows))
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *table)]
    print(f"vg-rvo: task planner {arguments.task} with lookahead, searching on vg-exit, executed with vg-rvo")
    print("  ".join(h.rjust(w) for h, w in zip(header, widths)))
    print("  ".join("-" * w for w in widths))
    for row in table:
        print("  ".join(c.rjust(w) for c, w in zip(row, widths)))
    for row in rows:
        if row["status"] != "solved":
            print(f"  {row['status']}: {row['kind']}-k{row['k']}-n{row['n']}-s{row['seed']}")


if __name__ == "__main__":
    main()
