"""Every plan made on the committed suites validates.

CI runs greedy on every committed scene (both lookahead modes) and dp and single
on the small ones; the full sweep (dp on every k = 2 scene and on experiment 2 up
to n = 15) is marked slow: ``pytest -m slow tests/test_suites.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mrcr_ompl.pipeline import PlanRequest, plan_scene
from mrcr_ompl.scene import Scene
from mrcr_ompl.validate import validate_plan
from tests.helpers import ROOT

SCENES = ROOT / "scenes"
ALL = sorted(SCENES.glob("*/*.json"))
SMALL = [p for p in ALL if len(Scene.load(p).objects) <= 9 and len(Scene.load(p).robots) <= 2]
DP_SWEEP = [p for p in ALL if p not in SMALL and len(Scene.load(p).objects) <= 15]


def _check(path: Path, task: str, lookahead: bool, refine: bool = True) -> None:
    scene = Scene.load(path)
    plan = plan_scene(scene, PlanRequest(task, lookahead=lookahead, refine=refine))
    report = validate_plan(plan.to_json(), scene)
    assert report.valid, report.summary()
    assert sorted(sum(plan.assignments.values(), [])) == sorted(o.name for o in scene.objects)
    assert plan.stats["lower_bound"] <= plan.makespan + 1e-6


@pytest.mark.parametrize("lookahead", [True, False], ids=["lookahead", "no-lookahead"])
@pytest.mark.parametrize("path", ALL, ids=lambda p: p.stem)
def test_greedy_plans_on_every_committed_scene_validate(path, lookahead):
    # With lookahead (the default) through execution in the loop; without it,
    # the planner's plan alone (--no-refine), which the loop starts from: each
    # half of the sweep checks one of the two, and the loop costs nine tenths
    # of a run.
    _check(path, "greedy", lookahead, refine=lookahead)


@pytest.mark.parametrize("task", ["dp", "single"])
@pytest.mark.parametrize("path", SMALL, ids=lambda p: p.stem)
def test_dp_and_single_plans_on_small_committed_scenes_validate(path, task):
    _check(path, task, True)


@pytest.mark.slow
@pytest.mark.parametrize("lookahead", [True, False], ids=["lookahead", "no-lookahead"])
@pytest.mark.parametrize("path", DP_SWEEP, ids=lambda p: p.stem)
def test_dp_plans_on_larger_committed_scenes_validate(path, lookahead):
    _check(path, "dp", lookahead)
