"""Benchmark mrcr_ompl.timing.planar: median wall time per time_parameterize call.

Straight segments go to ruckig, polylines with corners to TOPP-RA over the
filleted path. The polylines are seeded random walks shaped like visibility
graph paths (segments 0.2-1.0 m, turns up to 120 degrees). youBot-like limits.

Usage::

    .venv/bin/python tools/bench_timing.py [--runs 30] [--seed 0]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from mrcr_ompl.timing import MotionLimits, time_parameterize

LIMITS = MotionLimits(max_speed=0.8, max_accel=1.0, max_jerk=5.0)


def random_polyline(count: int, rng: np.random.Generator) -> np.ndarray:
    """A random walk of ``count`` waypoints, in metres."""
    heading = rng.uniform(-np.pi, np.pi)
    points = [np.zeros(2)]
    for _ in range(count - 1):
        length = rng.uniform(0.2, 1.0)
        points.append(points[-1] + length * np.array([np.cos(heading), np.sin(heading)]))
        heading += rng.uniform(-2 * np.pi / 3, 2 * np.pi / 3)
    return np.array(points)


def median_call_ms(waypoints: np.ndarray, runs: int) -> tuple[float, float, str]:
    """Median and 90th percentile call time (ms), and the method used."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        timed = time_parameterize(waypoints, LIMITS)
        times.append(time.perf_counter() - start)
    times.sort()
    return 1e3 * statistics.median(times), 1e3 * times[int(0.9 * (len(times) - 1))], timed.method


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=30, help="calls per case (default 30)")
    parser.add_argument("--paths", type=int, default=5, help="random polylines per waypoint count (default 5)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)

    warm_up = time.perf_counter()
    time_parameterize(random_polyline(3, rng), LIMITS)  # imports toppra
    print(f"first call (imports toppra): {1e3 * (time.perf_counter() - warm_up):.0f} ms\n")

    cases: list[tuple[str, list[np.ndarray]]] = [
        (f"straight {length:g} m", [np.array([[0.0, 0.0], [length * 0.6, length * 0.8]])])
        for length in (0.01, 1.0, 4.0, 10.0)
    ]
    cases += [(f"{count} waypoints", [random_polyline(count, rng) for _ in range(args.paths)])
              for count in (3, 6, 12, 24)]

    header = f"{'case':<16} {'method':<8} {'length m':>9} {'duration s':>11} {'median ms':>10} {'p90 ms':>8}"
    print(header)
    print("-" * len(header))
    for name, polylines in cases:
        medians, p90s, lengths, durations = [], [], [], []
        for waypoints in polylines:
            median, p90, method = median_call_ms(waypoints, args.runs)
            medians.append(median)
            p90s.append(p90)
            lengths.append(float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum()))
            durations.append(time_parameterize(waypoints, LIMITS).duration)
        print(f"{name:<16} {method:<8} {statistics.mean(lengths):>9.2f} {statistics.mean(durations):>11.2f} "
              f"{statistics.median(medians):>10.3f} {statistics.median(p90s):>8.3f}")
    print(f"\n(median over {args.runs} calls per path, then median over {args.paths} random paths per row; "
          "length and duration are means)")


if __name__ == "__main__":
    main()
