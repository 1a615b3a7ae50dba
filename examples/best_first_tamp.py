"""A task planner of one's own over the public cost oracle: best-first search over worlds.

Written only against the documented API (``CostOracle.initial_world`` and
``CostOracle.apply``, and the adapters of ``mrcr_ompl.tamp``), as TAMP code would
use it. Each node is a world; its children are the worlds after every decision
(robot, object) the oracle accepts; nodes are expanded in the order of
``max(makespan so far, admissible bound on the rest)``. Because the bound never
overestimates and makespans never decrease along a branch, the first finished
world taken from the queue has the smallest makespan of the oracle's scheduling
model, the same optimum the ``exhaustive`` task planner finds by brute force::

    python examples/best_first_tamp.py                  # a bundled scene
    python examples/best_first_tamp.py --scene my-scene.json --no-lookahead
"""

from __future__ import annotations

import argparse
import heapq
import itertools
from dataclasses import dataclass

from mrcr_ompl import CostOracle, Scene
from mrcr_ompl.oracle import WorldState
from mrcr_ompl.tamp import OracleCostFunction, makespan_lower_bound, successors


@dataclass(frozen=True)
class SearchResult:
    """The best schedule found: its makespan (s), the decisions in order, the
    finished world, and how many worlds were expanded."""

    makespan: float
    decisions: list[tuple[str, str]]
    world: WorldState
    expanded: int


def best_first(oracle: CostOracle, lookahead: bool = True) -> SearchResult:
    """The schedule of smallest makespan, by A* over worlds (see the module docstring)."""
    cost = OracleCostFunction(oracle, lookahead=lookahead)
    tie = itertools.count()  # worlds are not ordered: ties go first in, first out
    start = oracle.initial_world()
    queue: list[tuple[float, int, WorldState, list[tuple[str, str]]]] = [
        (makespan_lower_bound(oracle, start, cost.heuristic), next(tie), start, [])]
    seen: set[WorldState] = set()
    while queue:
        _, _, world, decisions = heapq.heappop(queue)
        if world.finished:
            return SearchResult(world.makespan, decisions, world, len(seen))
        if world in seen:
            continue  # equal worlds have equal futures
        seen.add(world)
        for robot, scene_object, child in successors(oracle, world, lookahead):
            priority = makespan_lower_bound(oracle, child, cost.heuristic)
            heapq.heappush(queue, (priority, next(tie), child, [*decisions, (robot, scene_object)]))
    raise RuntimeError("no schedule removes every object")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default=None, help="Scene file (default: the bundled scene clutter-k2-n5-s0).")
    parser.add_argument("--lookahead", action=argparse.BooleanOptionalAction, default=True)
    arguments = parser.parse_args()
    scene = Scene.load(arguments.scene) if arguments.scene else Scene.bundled("clutter-k2-n5-s0")
    result = best_first(CostOracle(scene, model="vg"), arguments.lookahead)
    print(f"{scene.name}: makespan {result.makespan:.3f} s after expanding {result.expanded} worlds")
    for robot, scene_object in result.decisions:
        print(f"  {robot} takes {scene_object}")


if __name__ == "__main__":
    main()
