"""examples/best_first_tamp.py: a task planner written against the public oracle
finds the optimum the exhaustive task planner finds."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import pytest

from mrcr_ompl import CostOracle, Scene
from mrcr_ompl.task import task_planner
from tests.helpers import ROOT

EXAMPLE = ROOT / "examples" / "best_first_tamp.py"


def _example_module():
    spec = importlib.util.spec_from_file_location("best_first_tamp", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("scene_name", ["clutter-k2-n5-s0", "exit-south-k2-n5", "blocked-pair"])
@pytest.mark.parametrize("lookahead", [True, False])
def test_best_first_over_worlds_matches_exhaustive(scene_name, lookahead):
    scene = Scene.bundled(scene_name)
    result = _example_module().best_first(CostOracle(scene, model="vg"), lookahead)
    optimum = task_planner("exhaustive")(CostOracle(scene, model="vg"), lookahead=lookahead)
    assert result.makespan == pytest.approx(optimum.predicted_makespan, abs=1e-9)
    assert sorted(o for _, o in result.decisions) == sorted(o.name for o in scene.objects)
    assert result.world.finished


@pytest.mark.parametrize("lookahead", [True, False])
def test_best_first_matches_exhaustive_with_the_exit_booked(lookahead):
    # Model vg-exit: apply books the exit and stretches drives as the planners' model does.
    scene = Scene.bundled("exit-south-k2-n5")
    result = _example_module().best_first(CostOracle(scene, model="vg-exit"), lookahead)
    optimum = task_planner("exhaustive")(CostOracle(scene, model="vg-exit"), lookahead=lookahead)
    assert result.makespan == pytest.approx(optimum.predicted_makespan, abs=1e-9)


def test_best_first_example_runs_from_another_folder(tmp_path):
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    completed = subprocess.run([sys.executable, str(EXAMPLE)], cwd=tmp_path, env=environment, capture_output=True,
                               text=True, timeout=120, check=True)
    first = completed.stdout.splitlines()[0]
    assert first.startswith("clutter-k2-n5-s0: makespan ") and " worlds" in first
    assert list(tmp_path.iterdir()) == []
