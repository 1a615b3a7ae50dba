"""Make the example figures in docs/figures/, every kind in both styles.

Usage::

    python tools/make_figures.py [--out DIR] [--pdf]

It plans two scenes with the library, as ``mrcr plan`` would: the bundled
``scenes/exp1/clutter-k2-n9-s0.json`` (dp, vg-rvo) and a generated four-robot
clutter scene (``clutter``, k = 4, n = 12, seed 1; greedy, vg-rvo), both with
``deterministic=True`` so that a rerun plans the same. For each it writes the
scene, snapshot, space-time and profile figures as ``<k>-<kind>-<style>.png``
in the ``screen`` and ``paper`` styles, and for the two-robot plan the
animation as a GIF in both styles (1280 x 720 pixels; 5 frames a second and at
most 120 frames, to keep the repository small). ``--pdf`` also writes the
paper-style stills as PDF. It prints each file with the time it took. Planning
takes about two minutes in all.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

from mrcr_ompl.feasibility import removable
from mrcr_ompl.generate import generate_scene
from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.plan_format import Plan
from mrcr_ompl.plot import animate_plan, plot_plan, plot_profiles, plot_scene, plot_spacetime
from mrcr_ompl.scene import Scene

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / "docs" / "figures"


def _examples() -> list[tuple[str, Scene, PlanRequest]]:
    """(file prefix, scene, plan request) of the example plans."""
    bundled = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n9-s0.json")
    four = generate_scene("clutter", 4, 12, 1, feasibility=removable)
    return [
        ("k2", bundled, PlanRequest(task="dp", motion="vg-rvo", time_limit=60, deterministic=True)),
        ("k4", four, PlanRequest(task="greedy", motion="vg-rvo", time_limit=60, deterministic=True)),
    ]


def _timed(path: Path, draw: Callable[[Path], object]) -> None:
    """Draw into ``path`` and print how long it took."""
    began = time.perf_counter()
    draw(path)
    print(f"{path}: {time.perf_counter() - began:.1f} s")


def write_figures(out: Path, prefix: str, scene: Scene, plan: Plan, pdf: bool, animation: bool) -> None:
    """Every figure kind of ``plan`` in both styles, as ``<prefix>-<kind>-<style>.png``."""
    for style in ("screen", "paper"):
        for suffix in [".png", ".pdf"] if pdf and style == "paper" else [".png"]:
            _timed(out / f"{prefix}-scene-{style}{suffix}", partial(plot_scene, scene, style=style))
            _timed(out / f"{prefix}-snapshot-{style}{suffix}", partial(plot_plan, scene, plan, style=style))
            _timed(out / f"{prefix}-spacetime-{style}{suffix}", partial(plot_spacetime, scene, plan, style=style))
            _timed(out / f"{prefix}-profile-{style}{suffix}", partial(plot_profiles, scene, plan, style=style))
        if animation:
            _timed(out / f"{prefix}-animation-{style}.gif",
                   partial(animate_plan, scene, plan, style=style, fps=5, max_frames=120))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder to write into (default: docs/figures)")
    parser.add_argument("--pdf", action="store_true", help="also write the paper-style stills as PDF")
    arguments = parser.parse_args(argv)
    arguments.out.mkdir(parents=True, exist_ok=True)
    for prefix, scene, request in _examples():
        began = time.perf_counter()
        plan = plan_scene(scene, request)
        print(f"{scene.name}: {request.task}/{request.motion} plan, makespan {plan.makespan:.2f} s, planned in "
              f"{time.perf_counter() - began:.1f} s")
        write_figures(arguments.out, prefix, scene, plan, arguments.pdf, animation=prefix == "k2")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
