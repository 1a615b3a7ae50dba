"""Write the committed experiment suites under scenes/ (deterministic).

* scenes/exp1: the seed paper's experiment 1 -- k = 2, n = 5, 7, ..., 15,
  clutter and scattered, seeds 0-4 (60 scenes);
* scenes/exp2: experiment 2 -- scattered, k = 1..5, n = 10, 15, 20, 25, with the
  exit widened so that two robots pass (1.7 m), seeds 0-1 (40 scenes).

Every scene passes :func:`mrcr_ompl.feasibility.removable` (each object can be
removed in some order), so every planner must solve every suite scene.

Usage: python tools/make_suites.py
"""

from __future__ import annotations

from pathlib import Path

from mrcr_ompl.feasibility import removable
from mrcr_ompl.generate import generate_scene

ROOT = Path(__file__).resolve().parent.parent
WIDE_EXIT = 1.7


def main() -> None:
    exp1, exp2 = ROOT / "scenes" / "exp1", ROOT / "scenes" / "exp2"
    exp1.mkdir(parents=True, exist_ok=True)
    exp2.mkdir(parents=True, exist_ok=True)
    for kind in ("clutter", "scattered"):
        for objects in (5, 7, 9, 11, 13, 15):
            for seed in range(5):
                scene = generate_scene(kind, 2, objects, seed, feasibility=removable)
                scene.save(exp1 / f"{scene.name}.json")
                print(exp1 / f"{scene.name}.json")
    for robots in range(1, 6):
        for objects in (10, 15, 20, 25):
            for seed in range(2):
                scene = generate_scene("scattered", robots, objects, seed, exit_width=WIDE_EXIT,
                                       name=f"scattered-wide-k{robots}-n{objects}-s{seed}", feasibility=removable)
                scene.save(exp2 / f"{scene.name}.json")
                print(exp2 / f"{scene.name}.json")


if __name__ == "__main__":
    main()
