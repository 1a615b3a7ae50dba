"""Benchmark of the oracle's on-disk cache: the warm read path, and what the row
digests cost on it.

Fills a cache file with the answers to random (robot, object, world) queries on
a committed scene, then prints the median of several runs of:

1. ``oracle``: a fresh :class:`~mrcr_ompl.oracle.CostOracle` answering the same
   queries (path and drive) from the warm file, per query -- what a planner's
   second run does. Uses the public API only, so it also times older versions;
2. ``rows``: :class:`~mrcr_ompl.oracle.cache.OracleCache` reading every stored
   witness and drive row (SELECT, digest check and decode), per row, beside the
   digest check alone and the decode alone (type, shape and NaN checks
   included) on the same rows, and the digest's share of the read.

Usage::

    python tools/bench_cache.py                  # both tables (about a minute)
    python tools/bench_cache.py --only oracle    # table 1
    python tools/bench_cache.py --queries 500 --runs 3
"""

from __future__ import annotations

import argparse
import sqlite3
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from table import print_table  # tools/table.py (the scripts run from tools/)

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.scene import Scene

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "exp1" / "clutter-k2-n15-s0.json"


def random_queries(scene: Scene, count: int, seed: int = 0) -> list[tuple[int, int, int]]:
    """(robot, object, present objects mask) triples over random worlds."""
    rng = np.random.default_rng(seed)
    n = len(scene.objects)
    return [(int(rng.integers(len(scene.robots))), int(rng.integers(n)), int(rng.integers(1 << n)))
            for _ in range(count)]


def ask_all(oracle: CostOracle, queries: list[tuple[int, int, int]]) -> list[tuple[int, tuple[int, ...]]]:
    """Answer every query (path and drive); the (robot, roadmap nodes) of the drives."""
    drives = []
    for robot, scene_object, present in queries:
        path = oracle.path(robot, scene_object, present)
        if path is not None:
            oracle.drive(robot, path)
            drives.append((robot, path.nodes))
    return drives


def bench_oracle(scene: Scene, cache: Path, queries: list[tuple[int, int, int]], runs: int) -> None:
    times, hits = [], 0
    for _ in range(runs):
        started = time.perf_counter()
        with CostOracle(scene, cache=cache) as oracle:
            ask_all(oracle, queries)
        times.append(time.perf_counter() - started)
        hits = oracle.stats.disk_hits
        assert oracle.stats.dijkstra_runs == 0 and oracle.stats.timings == 0, "the cache is not warm"
    median = statistics.median(times)
    print_table(f"oracle: a fresh oracle answering {len(queries)} queries from the warm cache ({SCENE.stem})",
                ["queries", "disk hits", "total [ms]", "per query [us]", "runs"],
                [[len(queries), hits, f"{median * 1e3:.1f}", f"{median / len(queries) * 1e6:.1f}", runs]])


def bench_rows(scene: Scene, cache: Path, drives: list[tuple[int, tuple[int, ...]]], runs: int) -> None:
    from mrcr_ompl.oracle.cache import OracleCache, decode_drive, decode_path

    namespace = CostOracle(scene).cache_namespace()
    with sqlite3.connect(cache) as connection:
        witness_rows = connection.execute("SELECT robot, object, mask, path, digest FROM witnesses").fetchall()
        drive_rows = connection.execute("SELECT key, drive, digest FROM drives").fetchall()
    connection.close()
    pairs = sorted({(robot, scene_object) for robot, scene_object, *_ in witness_rows})
    drives = sorted(set(drives))
    read_witnesses, read_drives, check_witnesses, check_drives, decode_witnesses, decode_drives = [], [], [], [], [], []
    for _ in range(runs):
        with OracleCache(cache, namespace) as disk:
            started = time.perf_counter()
            served = sum(len(list(disk.witnesses(robot, scene_object))) for robot, scene_object in pairs)
            read_witnesses.append((time.perf_counter() - started) / len(witness_rows))
            started = time.perf_counter()
            found = sum(disk.drive(robot, nodes) is not None for robot, nodes in drives)
            read_drives.append((time.perf_counter() - started) / len(drives))
            assert served == len(witness_rows) and found == len(drives) and not disk.rejected_rows
            started = time.perf_counter()
            for robot, scene_object, mask, path, digest in witness_rows:
                assert disk.witness_digest(robot, scene_object, mask, path) == digest
            check_witnesses.append((time.perf_counter() - started) / len(witness_rows))
            started = time.perf_counter()
            for key, drive, digest in drive_rows:
                assert disk.drive_digest(key, drive) == digest
            check_drives.append((time.perf_counter() - started) / len(drive_rows))
        started = time.perf_counter()
        for *_, path, _digest in witness_rows:
            decode_path(path)
        decode_witnesses.append((time.perf_counter() - started) / len(witness_rows))
        started = time.perf_counter()
        for _key, drive, _digest in drive_rows:
            decode_drive(drive)
        decode_drives.append((time.perf_counter() - started) / len(drive_rows))
    table = []
    for label, count, size, read, check, decode in (
            ("witness", len(witness_rows), np.mean([len(row[3] or b"") for row in witness_rows]), read_witnesses,
             check_witnesses, decode_witnesses),
            ("drive", len(drive_rows), np.mean([len(row[1]) for row in drive_rows]), read_drives, check_drives,
             decode_drives)):
        read_median, check_median = statistics.median(read), statistics.median(check)
        table.append([label, count, f"{size:.0f}", f"{read_median * 1e6:.2f}", f"{check_median * 1e6:.2f}",
                      f"{statistics.median(decode) * 1e6:.2f}", f"{check_median / read_median:.0%}", runs])
    print_table("rows: reading every stored row (SELECT, digest check, decode), the digest and the decode alone",
                ["row", "rows", "mean bytes", "read [us/row]", "digest [us/row]", "decode [us/row]", "digest share",
                 "runs"], table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=2000)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--only", choices=["oracle", "rows"])
    arguments = parser.parse_args()
    scene = Scene.load(SCENE)
    queries = random_queries(scene, arguments.queries)
    with tempfile.TemporaryDirectory() as folder:
        cache = Path(folder) / "oracle.db"
        with CostOracle(scene, cache=cache) as oracle:
            drives = ask_all(oracle, queries)
        if arguments.only in (None, "oracle"):
            bench_oracle(scene, cache, queries, arguments.runs)
        if arguments.only in (None, "rows"):
            bench_rows(scene, cache, drives, arguments.runs)


if __name__ == "__main__":
    main()
