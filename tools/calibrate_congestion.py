"""Measure the congestion constant of the ``vg-exit`` model against ``vg-rvo``.

For each candidate ``congestion_per_robot`` (see
:mod:`mrcr_ompl.oracle.exit_reservation`), plans generated scenes with greedy on
``vg-exit``, executes the plans with ``vg-rvo`` and prints the median signed and
absolute relative error of the search's timetable (the makespan greedy ranked
its plan by) against the executed one, and the executed makespans' sum (the
constant changes the plans too). These are the search's terms, judged by the
plans they lead to; the terms a plan's predicted makespan is timed with are
fitted by ``tools/calibrate_prediction.py``. The scenes use
seeds from 1000 on, disjoint from ``tools/bench_vgrvo.py`` (seeds from 100),
which checks the chosen constant on scenes it was not fitted to. ``--zone-depth``
measures the depth of the booked exit zone (:data:`ZONE_DEPTH`) the same way,
and ``--waiting-rules on,off`` whether the model books the executor's waiting
rule at the depot (``CostOracle(waiting_rules=...)``); ``--exit-rule``,
``--room-meetings`` and ``--meeting-penalty`` the model's exit rule and how
it books room meetings (``CostOracle(exit_rule=..., room_meetings=...,
meeting_penalty=...)``). The IQR column is the
spread of the signed errors: what ranking plans by the model suffers from;
``--per-scene`` shows where each scene's executed time went.

Usage::

    python tools/calibrate_congestion.py                     # 0 .. 0.2, 48 scenes
    python tools/calibrate_congestion.py --values 0.08,0.1,0.12 --scenes 24
    python tools/calibrate_congestion.py --values 0.06 --growth 0.3 --schedule timetable \
        --zone-depth 0.1,0.5 --objects 12,15,25 --scenes 96 --first-seed 3000
    python tools/calibrate_congestion.py --values 0.06 --growth 0.3 --schedule early \
        --exit-rule reservation,head-on --meeting-penalty none,4 --objects 12,15 --scenes 48 \
        --first-seed 4400 --per-scene
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor

from scene_spread import Scenario, spread_scenes  # tools/scene_spread.py (the scripts run from tools/)

from mrcr_ompl.feasibility import removable
from mrcr_ompl.generate import generate_scene
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.exit_reservation import EXIT_RULES
from mrcr_ompl.oracle.meetings import MEETING_PENALTY
from mrcr_ompl.task import TASK_PLANNERS

Variant = tuple[float, str, float, float | None, bool, str, bool, float | None]


def _one(job: tuple[Scenario, Variant]) -> tuple[Variant, float, float | None, int, dict]:
    """(variant, predicted, executed or None, robots, details) for one scene and
    variant: (constant, follow, growth, zone depth, waiting rules, exit rule,
    room meetings, meeting penalty); the details name the scene and give the
    stalls resolved and the time breakdown per trip (s) of the execution."""
    from mrcr_ompl.execution.concurrent import execute_concurrently
    from mrcr_ompl.motion.vg_rvo import VgRvoSettings

    (kind, robots, objects, seed), variant = job
    constant, follow, growth, depth, waiting, rule, meetings, penalty = variant
    scene = generate_scene(kind, robots, objects, seed, feasibility=removable)
    oracle = CostOracle(scene, model="vg-exit", congestion_per_robot=constant, congestion_growth=growth,
                        exit_zone_depth=depth, waiting_rules=waiting, exit_rule=rule, room_meetings=meetings,
                        meeting_penalty=penalty)
    task_plan = TASK_PLANNERS["greedy"](oracle, lookahead=True, budget=None, seed=0)
    result = execute_concurrently(oracle, task_plan, lookahead=True, seed=seed,
                                  settings=VgRvoSettings(schedule=follow))
    executed = result.makespan if result.solved else None
    details = {"scene": f"{kind}-k{robots}-n{objects}-s{seed}", "stalls": result.stats.get("stalls_resolved"),
               **(result.stats.get("time_breakdown") or {})}
    return variant, task_plan.predicted_makespan, executed, robots, details


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--values", default="0,0.05,0.1,0.15,0.2", help="comma-separated constants to try")
    parser.add_argument("--scenes", type=int, default=48, help="scenes per constant, spread over kind x k x n")
    parser.add_argument("--growth", default="0", help="comma-separated congestion growths to try (stretch_of)")
    parser.add_argument("--robots", default="2,3,4,5", help="comma-separated robot counts k")
    parser.add_argument("--objects", default="5,9,12", help="comma-separated object counts n, in turn")
    parser.add_argument("--schedule", default="free,order,timetable",
                        help="comma-separated schedule rules of the executor (VgRvoSettings.schedule)")
    parser.add_argument("--zone-depth", default="rule",
                        help="comma-separated depths (m) of the booked exit zone to try; 'rule': the exit "
                             "rule's own (ZONE_DEPTH or HEAD_ON_DEPTH)")
    parser.add_argument("--waiting-rules", default="on",
                        help="comma-separated on/off: whether the model books the executor's waiting rule "
                             "at the depot (CostOracle waiting_rules)")
    parser.add_argument("--exit-rule", default="head-on",
                        help=f"comma-separated exit rules of the model to try ({', '.join(EXIT_RULES)})")
    parser.add_argument("--room-meetings", default="on",
                        help="comma-separated on/off: whether the model accounts for meetings in the room "
                             "(CostOracle room_meetings)")
    parser.add_argument("--meeting-penalty", default=str(MEETING_PENALTY),
                        help="comma-separated seconds a room meeting costs a trip instead of holding its "
                             "departure, or none (CostOracle meeting_penalty)")
    parser.add_argument("--per-scene", action="store_true",
                        help="also print each scene's error, stalls and time breakdown per trip")
    parser.add_argument("--first-seed", type=int, default=1000, help="seed of the first scene; the rest follow")
    parser.add_argument("--jobs", type=int, default=2)
    arguments = parser.parse_args()
    constants = [float(value) for value in arguments.values.split(",")]
    robot_counts = [int(value) for value in arguments.robots.split(",")]
    object_counts = [int(value) for value in arguments.objects.split(",")]
    follows = arguments.schedule.split(",")
    growths = [float(value) for value in arguments.growth.split(",")]
    depths = [None if value == "rule" else float(value) for value in arguments.zone_depth.split(",")]
    waitings = [_on_off(value, "--waiting-rules") for value in arguments.waiting_rules.split(",")]
    rules = arguments.exit_rule.split(",")
    for rule in rules:
        if rule not in EXIT_RULES:
            raise SystemExit(f"--exit-rule: expected one of {', '.join(EXIT_RULES)}, got {rule!r}")
    meetings = [_on_off(value, "--room-meetings") for value in arguments.room_meetings.split(",")]
    scenes = spread_scenes(arguments.scenes, robot_counts, object_counts, arguments.first_seed)
    penalties = [None if value == "none" else float(value) for value in arguments.meeting_penalty.split(",")]
    variants: list[Variant] = [(c, f, g, d, w, r, m, p) for c in constants for f in follows for g in growths
                               for d in depths for w in waitings for r in rules for m in meetings
                               for p in penalties]
    jobs = [(scene, variant) for variant in variants for scene in scenes]
    with ProcessPoolExecutor(arguments.jobs) as pool:
        rows = list(pool.map(_one, jobs))
    print(f"vg-exit congestion constant over {len(scenes)} scenes (greedy, executed with vg-rvo)")
    header = ["constant", "growth", "zone (m)", " schedule", "waiting", "exit rule", "meetings", "penalty", "solved",
              "median (pred - exec) / exec",
              "median |pred - exec| / exec", "IQR of (pred - exec) / exec", "sum exec (s)"]
    print("  ".join(header))
    for variant in variants:
        constant, follow, growth, depth, waiting, rule, meets, penalty = variant
        solved = [(p, e, k) for v, p, e, k, _ in rows if v == variant and e is not None]
        signed = [(p - e) / e for p, e, _ in solved]
        quartiles = statistics.quantiles(signed, n=4) if len(signed) > 1 else [0.0, 0.0, 0.0]
        per_k = ", ".join(f"k={k}: {100 * statistics.median((p - e) / e for p, e, kk in solved if kk == k):+.1f} %"
                          f" of {sum(e for _, e, kk in solved if kk == k):.0f} s"
                          for k in robot_counts if any(kk == k for _, _, kk in solved))
        print("  ".join([f"{constant:8.3f}", f"{growth:6.3f}", f"{'rule' if depth is None else f'{depth:.2f}':>8}",
                         f"{follow:>9}", f"{'on' if waiting else 'off':>7}", f"{rule:>11}",
                         f"{'on' if meets else 'off':>8}", f"{'none' if penalty is None else f'{penalty:.1f}':>7}",
                         f"{len(solved):6d}",
                         f"{100 * statistics.median(signed):26.1f} %",
                         f"{100 * statistics.median(abs(x) for x in signed):27.1f} %",
                         f"{100 * (quartiles[2] - quartiles[0]):27.1f} %",
                         f"{sum(e for _, e, _ in solved):12.0f}", f"  ({per_k})"]))
    if arguments.per_scene:
        _print_per_scene(rows)


def _print_per_scene(rows: list[tuple[Variant, float, float | None, int, dict]]) -> None:
    """One line per scene and variant, by error: where the executed time went
    (seconds per trip, :mod:`mrcr_ompl.execution.attribution`) and the stalls."""
    causes = ("departure", "exit", "depot_lane", "room", "yielding", "lift_wait", "model_allowance")
    print()
    print("  ".join(["scene", "variant", "(pred - exec) / exec", "stalls", *causes]))
    for variant, predicted, executed, _, details in sorted(
            rows, key=lambda row: (row[0], (row[1] - row[2]) / row[2] if row[2] else float("inf"))):
        error = f"{100 * (predicted - executed) / executed:+.1f} %" if executed else "not solved"
        print("  ".join([details["scene"], ",".join(map(str, variant)), error, str(details.get("stalls")),
                         *(f"{details.get(cause, float('nan')):.2f}" for cause in causes)]))

def _on_off(value: str, option: str) -> bool:
    if value not in ("on", "off"):
        raise SystemExit(f"{option}: expected on or off, got {value!r}")
    return value == "on"


if __name__ == "__main__":
    main()
