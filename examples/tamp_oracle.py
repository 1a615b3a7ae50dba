"""Ask the MRCR cost oracle what a TAMP planner asks, with a persistent cache.

Run twice: the second run reads its paths and drives from the cache file
(``disk hits``), and several runs may share one file at the same time::

    python examples/tamp_oracle.py --cache /tmp/oracle.db
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mrcr_ompl import CostOracle, Scene
from mrcr_ompl.oracle.cache import OracleCacheError
from mrcr_ompl.tamp import OracleCostFunction, can_retrieve, optimistic_retrieval_cost, retrieval_cost


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", type=Path, default=None, help="Scene file (default: the bundled blocked-pair).")
    parser.add_argument("--cache", type=Path, default=Path("oracle-cache.db"), help="SQLite cache file")
    arguments = parser.parse_args()

    try:
        scene = Scene.load(arguments.scene) if arguments.scene else Scene.bundled("blocked-pair")
        oracle = CostOracle(scene, model="vg", cache=arguments.cache)
    except OracleCacheError as error:
        print(f"--cache: {error}", file=sys.stderr)
        sys.exit(2)
    with oracle:
        world = oracle.initial_world()
        cost = OracleCostFunction(oracle, lookahead=True)
        for robot in (r.name for r in oracle.scene.robots):
            for scene_object in (o.name for o in oracle.scene.objects):
                line = (f"{robot} {scene_object}: accessible={can_retrieve(oracle, world, robot, scene_object)} "
                        f"time={retrieval_cost(oracle, world, robot, scene_object):.3f} s "
                        f"with lookahead={cost(world, robot, scene_object):.3f} s "
                        f"optimistic={optimistic_retrieval_cost(oracle, robot, scene_object):.3f} s")
                trajectory = oracle.trajectory(robot, scene_object, world)
                if trajectory is not None:
                    times, positions = trajectory
                    line += f" trajectory={len(times)} samples to t={times[-1]:.3f} s"
                print(line)
    stats = oracle.stats
    print(f"disk hits: {stats.disk_hits} dijkstra runs: {stats.dijkstra_runs} timings: {stats.timings}")


if __name__ == "__main__":
    main()
