"""Measure how well model ``vg-exit`` predicts executed makespans, and fit its prediction terms.

Plans generated scenes with a task planner on ``vg-exit`` (the search's
cautious terms), executes each plan with ``vg-rvo`` (optionally with the
execution loop first, which returns the plan that executed fastest), and times
the returned plan's object orders again with prediction terms
(:mod:`mrcr_ompl.oracle.prediction`). Prints, per robot count (and for the
7 m rooms of n = 25 apart), the median signed error (exec - pred) / pred, the
median absolute error and the IQR, for the search's own timetable, for the
shipped terms (:data:`~mrcr_ompl.oracle.prediction.PREDICTION`) and, with
``--grid``, for the best of a grid of terms (ranked by the worst group's
median signed error plus half the median absolute error).

Executions take seconds; ``--journal`` keeps one JSON line per scene (the plan's
orders and its executed makespan), and ``--from`` refits a grid from such a file
without executing again; ``--keep`` holds grid dimensions at the shipped
terms (``free`` and ``meeting_cost`` alone decide k = 2). Fit on some seeds,
check on others (docs/benchmarks.md names the seeds of the shipped terms).

Usage::

    python tools/calibrate_prediction.py --scenes 96 --objects 12,15,25 --first-seed 9600 \\
        --journal out/prediction-9600.jsonl --grid
    python tools/calibrate_prediction.py --from out/prediction-9600.jsonl --grid
    python tools/calibrate_prediction.py --scenes 32 --first-seed 9500 --loop 40   # with the loop
    python tools/calibrate_prediction.py --from out/loop-9600.jsonl --grid --keep free,meeting_cost
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import statistics
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from scene_spread import Scenario, spread_scenes  # tools/scene_spread.py (the scripts run from tools/)

from mrcr_ompl.feasibility import removable
from mrcr_ompl.generate import generate_scene
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.prediction import PREDICTION, PredictionTerms
from mrcr_ompl.task import TASK_PLANNERS
from mrcr_ompl.task.result import assignment_key
from mrcr_ompl.task.schedule import replay_sequences

#: The grid ``--grid`` searches: per robot, growth, free robots, the exponent of
#: the room's area scale (0: none, 1: ``reference_area / area``), meeting cost (s).
GRID = {"per_robot": (0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08), "growth": (0.0, 0.3, 0.6, 1.0, 1.5),
        "free": (0.5, 0.75, 1.0), "area_exponent": (0.0, 0.5, 1.0), "meeting_cost": (0.0, 1.0, 2.0, 3.0, 4.0)}


def _scene(row: dict[str, Any]) -> Any:
    return generate_scene(row["kind"], row["k"], row["n"], row["seed"], feasibility=removable)


def _execute(job: tuple[Scenario, str, float, int]) -> dict[str, Any]:
    """One scene: plan, execute (with the loop when ``loop`` > 0, in ``workers``
    processes), and the returned plan's orders, search makespan and executed
    makespan."""
    from mrcr_ompl.execution.concurrent import execute_concurrently
    from mrcr_ompl.execution.refinement import refine

    (kind, robots, objects, seed), planner, loop, workers = job
    row: dict[str, Any] = {"kind": kind, "k": robots, "n": objects, "seed": seed, "planner": planner, "loop": loop,
                           "workers": workers}
    oracle = CostOracle(_scene(row), model="vg-exit")
    plan = TASK_PLANNERS[planner](oracle, lookahead=True, budget=None if planner == "greedy" else 20.0, seed=0)
    if not plan.solved:
        return {**row, "executed": None}
    if loop > 0:
        refined = refine(oracle, plan, motion_planner="vg-rvo", lookahead=True, seed=0, seconds=loop,
                         workers=workers)
        if refined is None:
            return {**row, "executed": None}
        plan, executed = refined.task_plan, refined.executed
    else:
        execution = execute_concurrently(oracle, plan, lookahead=True, seed=0)
        executed = execution.makespan if execution.solved else None
    return {**row, "executed": executed, "searched": plan.predicted_makespan,
            "orders": assignment_key(plan.trips, robots)}


def _terms(point: tuple[float, ...]) -> PredictionTerms:
    """The terms at a grid point (the dimensions of :data:`GRID` are fields of
    :class:`PredictionTerms`; the rest as shipped)."""
    return dataclasses.replace(PREDICTION, **dict(zip(GRID, point)))


def _grid(keep: frozenset[str]) -> list[tuple[float, ...]]:
    """The grid's points, with the dimensions named in ``keep`` at the shipped terms' value."""
    axes = [(getattr(PREDICTION, name),) if name in keep else values for name, values in GRID.items()]
    return list(itertools.product(*axes))


def _predict(job: tuple[dict[str, Any], list[tuple[float, ...]]]) -> dict[str, Any]:
    """The row's predictions: under the shipped terms and at every point of ``grid``."""
    row, grid = job
    scene = _scene(row)
    oracle = CostOracle(scene, model="vg-exit")
    orders = [list(order) for order in row["orders"]]

    def predict(terms: PredictionTerms) -> float | None:
        replayed = replay_sequences(oracle.predicting(terms), orders, True)
        return None if replayed is None else replayed.makespan

    predictions: dict[str, float | None] = {"shipped": predict(PREDICTION)}
    for point in grid:
        predictions[",".join(map(str, point))] = predict(_terms(point))
    return {**row, "predictions": predictions}


def _groups(rows: list[dict[str, Any]]) -> list[tuple[str, list[dict[str, Any]]]]:
    """Rows by robot count, the n = 25 scenes (7 m rooms) apart."""
    keys = sorted({(row["k"], row["n"] >= 25) for row in rows})
    return [(f"k={k}{' n=25' if large else ''}", [row for row in rows if (row["k"], row["n"] >= 25) == (k, large)])
            for k, large in keys]


def _errors(rows: Iterable[dict[str, Any]], name: str) -> list[float]:
    errors = []
    for row in rows:
        predicted = row["searched"] if name == "search" else row["predictions"][name]
        if predicted:
            errors.append((row["executed"] - predicted) / predicted)
    return errors


def _score(rows: list[dict[str, Any]], name: str) -> tuple[float, float]:
    worst = max(abs(statistics.median(_errors(group, name))) for _, group in _groups(rows))
    return worst, statistics.median(abs(error) for error in _errors(rows, name))


def _print(rows: list[dict[str, Any]], names: list[str]) -> None:
    groups = _groups(rows)
    print("  ".join(["terms".ljust(26), "median signed", "median |e|", "IQR",
                     *(f"{label} ({len(group)})".rjust(14) for label, group in groups)]))
    for name in names:
        errors = _errors(rows, name)
        quartiles = statistics.quantiles(errors, n=4) if len(errors) > 1 else [0.0, 0.0, 0.0]
        print("  ".join([name.ljust(26), f"{100 * statistics.median(errors):+12.1f} %",
                         f"{100 * statistics.median(abs(e) for e in errors):9.1f} %",
                         f"{100 * (quartiles[2] - quartiles[0]):4.1f} %",
                         *(f"{100 * statistics.median(_errors(group, name)):+12.1f} %" for _, group in groups)]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=64, help="scenes, spread over kind x k x n")
    parser.add_argument("--robots", default="2,3,4,5", help="comma-separated robot counts k")
    parser.add_argument("--objects", default="12,15,25", help="comma-separated object counts n, in turn")
    parser.add_argument("--first-seed", type=int, default=9800, help="seed of the first scene; the rest follow")
    parser.add_argument("--planner", default="greedy", choices=sorted(TASK_PLANNERS))
    parser.add_argument("--loop", type=float, default=0.0,
                        help="seconds of the execution loop per scene; 0: execute the plan")
    parser.add_argument("--workers", type=int, default=1,
                        help="worker processes of the loop (as mrcr plan --workers)")
    parser.add_argument("--grid", action="store_true", help="also fit the prediction's terms over GRID")
    parser.add_argument("--keep", default="", help="comma-separated grid dimensions held at the shipped terms "
                        f"({', '.join(GRID)})")
    parser.add_argument("--journal", type=Path, help="write the executed rows (JSON lines) here")
    parser.add_argument("--from", dest="source", type=Path, help="read executed rows from here, execute none")
    parser.add_argument("--jobs", type=int, default=2)
    arguments = parser.parse_args()
    if arguments.workers < 1:
        parser.error(f"--workers: must be an integer >= 1, got {arguments.workers}")
    keep = frozenset(filter(None, arguments.keep.split(",")))
    unknown = keep - set(GRID)
    if unknown:
        parser.error(f"--keep: no grid dimension {', '.join(sorted(unknown))} (dimensions: {', '.join(GRID)})")
    with ProcessPoolExecutor(arguments.jobs) as pool:
        if arguments.source is not None:
            rows = [json.loads(line) for line in arguments.source.read_text().splitlines() if line.strip()]
        else:
            scenes = spread_scenes(arguments.scenes, [int(k) for k in arguments.robots.split(",")],
                                   [int(n) for n in arguments.objects.split(",")], arguments.first_seed)
            rows = list(pool.map(_execute, [(scene, arguments.planner, arguments.loop, arguments.workers)
                                              for scene in scenes]))
            if arguments.journal is not None:
                arguments.journal.parent.mkdir(parents=True, exist_ok=True)
                arguments.journal.write_text("".join(json.dumps(row) + "\n" for row in rows))
        executed = [row for row in rows if row["executed"] is not None]
        grid = _grid(keep) if arguments.grid else []
        predicted = list(pool.map(_predict, [(row, grid) for row in executed], chunksize=4))
    print(f"vg-exit predictions against vg-rvo executions: {len(predicted)} of {len(rows)} scenes executed "
          f"({rows[0]['planner'] if rows else '-'}, loop {rows[0]['loop'] if rows else 0} s)")
    names = ["search", "shipped"]
    if arguments.grid:
        ranked = sorted((name for name in predicted[0]["predictions"] if name != "shipped"),
                        key=lambda name: sum(w * s for w, s in zip((1.0, 0.5), _score(predicted, name))))
        print("grid points: per_robot,growth,free,area_exponent,meeting_cost")
        names += ranked[:10]
    _print(predicted, names)


if __name__ == "__main__":
    main()
