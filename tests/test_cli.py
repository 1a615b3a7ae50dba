"""The ``mrcr`` command line: files written whole, the documented exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from mrcr_ompl.cli import main
from tests.helpers import ROOT, make_scene, random_objects


@pytest.fixture()
def runner() -> CliRunner:
    return CliRunner()


@pytest.fixture()
def scene_file(tmp_path: Path) -> Path:
    path = tmp_path / "scene.json"
    make_scene(random_objects(6, seed=8, spacing=0.8), name="cli-test").save(path)
    return path


def _write(tmp_path: Path, document: dict, name: str = "bad.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(document))
    return path


def test_plan_writes_a_plan_that_validates_and_a_figure(runner, scene_file, tmp_path):
    plan, figure = tmp_path / "plan.json", tmp_path / "plan.png"
    result = runner.invoke(main, ["plan", str(scene_file), "-o", str(plan), "--task", "greedy",
                                  "--figure", str(figure)])
    assert result.exit_code == 0, result.output
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    document = json.loads(plan.read_text())
    assert document["format"] == "mrcr-plan/1" and document["task_planner"] == "greedy"
    checked = runner.invoke(main, ["validate", str(plan), "--scene", str(scene_file)])
    assert checked.exit_code == 0, checked.output


def test_validate_refuses_a_tampered_plan(runner, scene_file, tmp_path):
    plan = tmp_path / "plan.json"
    assert runner.invoke(main, ["plan", str(scene_file), "-o", str(plan), "--task", "greedy"]).exit_code == 0
    document = json.loads(plan.read_text())
    document["makespan"] += 5.0
    tampered = _write(tmp_path, document, "tampered.json")
    result = runner.invoke(main, ["validate", str(tampered), "--scene", str(scene_file)])
    assert result.exit_code == 2 and "makespan" in result.output


@pytest.mark.parametrize("edit,field", [
    (lambda d: d["objects"][1].update(x=d["objects"][0]["x"], y=d["objects"][0]["y"]),
     "objects[0]: overlaps objects[1]"),
    (lambda d: d.update(colour="red"), "colour: unknown field"),
    (lambda d: d.pop("depot"), "depot: missing field"),
    (lambda d: d.update(format="mrcr-scene/2"), "format: must be 'mrcr-scene/1'"),
    (lambda d: d["objects"][2].update(length=-0.1), "objects[2].length: must be between 0.001 and 1000 m, got -0.1"),
    (lambda d: d["objects"][2].update(height=float("nan")), "objects[2].height"),
    (lambda d: d["objects"][0].update(x=4.99), "objects[0]: o1 leaves the workspace"),
    (lambda d: d["exit"].update(width=0.6), "exit.width 0.6 is narrower than robot r1"),
    (lambda d: d["depot"].update(depth=0.5), "depot: 2.6 x 0.5 cannot hold robot r1"),
    (lambda d: d["robots"][0].update(start=[2.5, 2.5, 0.0]), "robots[0].start: robot r1"),
    (lambda d: d["robots"][1].update(start=d["robots"][0]["start"]), "robots[1].start: robot r2 overlaps robots[0]"),
])
def test_bad_scenes_exit_2_naming_the_field_and_write_nothing(runner, scene_file, tmp_path, edit, field):
    document = json.loads(scene_file.read_text())
    edit(document)
    bad = _write(tmp_path, document)
    output = tmp_path / "never.json"
    result = runner.invoke(main, ["plan", str(bad), "-o", str(output)])
    assert result.exit_code == 2
    assert field in result.output
    assert not output.exists()
    assert runner.invoke(main, ["scene", "validate", str(bad)]).exit_code == 2


def test_object_too_wide_to_grasp_exits_3_naming_it(runner, tmp_path):
    scene = make_scene([{"name": "crate", "x": 2.5, "y": 3.0, "length": 0.5, "width": 0.4}], name="wide")
    path = tmp_path / "wide.json"
    scene.save(path)
    result = runner.invoke(main, ["plan", str(path), "-o", str(tmp_path / "plan.json")])
    assert result.exit_code == 3 and "object crate" in result.output
    assert not (tmp_path / "plan.json").exists()


def test_object_wedged_in_a_corner_exits_3_naming_it(runner, tmp_path):
    # Against two walls, with the free faces' poses outside the room for a 0.7 m robot.
    scene = make_scene([{"name": "wedged", "x": 0.16, "y": 4.84, "length": 0.3, "width": 0.3, "height": 0.05}] +
                       [{"name": "ok", "x": 2.5, "y": 3.0}], name="wedged")
    path = tmp_path / "wedged.json"
    scene.save(path)
    result = runner.invoke(main, ["plan", str(path), "-o", str(tmp_path / "plan.json")])
    assert result.exit_code == 3 and "wedged" in result.output


def test_robot_that_cannot_pass_the_exit_exits_3_naming_it(runner, tmp_path):
    scene = make_scene([{"name": "o1", "x": 2.5, "y": 3.0}], exit_width=0.72, name="narrow")
    path = tmp_path / "narrow.json"
    scene.save(path)
    result = runner.invoke(main, ["plan", str(path), "-o", str(tmp_path / "plan.json")])
    assert result.exit_code == 3 and "robot r1" in result.output


def test_time_limit_exits_4(runner, tmp_path):
    path = tmp_path / "dense.json"
    make_scene(random_objects(12, seed=5, spacing=0.45)).save(path)
    result = runner.invoke(main, ["plan", str(path), "-o", str(tmp_path / "plan.json"), "--task", "dp",
                                  "--time-limit", "0.01"])
    assert result.exit_code == 4, result.output
    assert not (tmp_path / "plan.json").exists()


def test_unknown_task_planner_exits_2_naming_the_option(runner, scene_file, tmp_path):
    result = runner.invoke(main, ["plan", str(scene_file), "-o", str(tmp_path / "p.json"), "--task", "magic"])
    assert result.exit_code == 2 and "task" in result.output


def test_scene_generate_is_deterministic(runner, tmp_path):
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    arguments = ["scene", "generate", "--kind", "clutter", "--robots", "2", "--objects", "6", "--seed", "4"]
    assert runner.invoke(main, arguments + ["-o", str(first)]).exit_code == 0
    assert runner.invoke(main, arguments + ["-o", str(second)]).exit_code == 0
    assert first.read_text() == second.read_text()
    assert runner.invoke(main, ["scene", "validate", str(first)]).exit_code == 0


def test_plot_scene_and_plan_to_pdf(runner, scene_file, tmp_path):
    plan = tmp_path / "plan.json"
    assert runner.invoke(main, ["plan", str(scene_file), "-o", str(plan), "--task", "greedy"]).exit_code == 0
    for arguments in (["plot", str(scene_file), "-o", str(tmp_path / "scene.pdf")],
                      ["plot", str(plan), "--scene", str(scene_file), "-o", str(tmp_path / "plan.pdf")]):
        result = runner.invoke(main, arguments)
        assert result.exit_code == 0, result.output
    assert (tmp_path / "plan.pdf").read_bytes()[:4] == b"%PDF"


def test_snapshot_at_chosen_times(runner, scene_file, tmp_path):
    plan = tmp_path / "plan.json"
    assert runner.invoke(main, ["plan", str(scene_file), "-o", str(plan), "--task", "greedy"]).exit_code == 0
    figure = tmp_path / "at.png"
    result = runner.invoke(main, ["plot", str(plan), "--scene", str(scene_file), "--at", "1.5,10", "-o", str(figure)])
    assert result.exit_code == 0 and figure.exists()
    bad = runner.invoke(main, ["plot", str(plan), "--scene", str(scene_file), "--at", "soon", "-o", str(figure)])
    assert bad.exit_code == 2 and "--at" in bad.output


def test_plan_with_vg_rvo_motion_writes_a_valid_plan(runner, tmp_path):
    scene = ROOT / "scenes" / "special" / "blocked-pair.json"
    plan = tmp_path / "rvo.json"
    result = runner.invoke(main, ["plan", str(scene), "-o", str(plan), "--task", "dp", "--motion", "vg-rvo"])
    assert result.exit_code == 0, result.output
    document = json.loads(plan.read_text())
    assert document["motion_planner"] == "vg-rvo"
    assert document["stats"]["predicted_makespan"] <= document["makespan"] + 1e-6
    assert runner.invoke(main, ["validate", str(plan), "--scene", str(scene)]).exit_code == 0


def test_unknown_motion_planner_exits_2(runner, scene_file, tmp_path):
    result = runner.invoke(main, ["plan", str(scene_file), "-o", str(tmp_path / "p.json"), "--motion", "teleport"])
    assert result.exit_code == 2 and "motion" in result.output


def test_an_anytime_planner_cut_by_the_time_limit_writes_its_best_plan(tmp_path):
    from mrcr_ompl.scene import Scene
    from mrcr_ompl.validate import validate_plan

    # A* needs over 400 s to prove this scene; greedy's incumbent needs about 1 s,
    # so 8 s leaves room for a busy machine.
    scene_path = ROOT / "scenes" / "exp1" / "scattered-k2-n15-s0.json"
    output = tmp_path / "plan.json"
    result = CliRunner().invoke(main, ["plan", str(scene_path), "-o", str(output), "--task", "astar",
                                       "--time-limit", "8"])
    assert result.exit_code == 0, result.output
    assert "the time limit cut the search" in result.output
    plan = json.loads(output.read_text())
    assert plan["stats"]["task_status"] == "timeout-with-solution"
    assert "optimality not proven" in plan["stats"]["task_message"]
    assert validate_plan(plan, Scene.load(scene_path)).valid


def _option_help(command: str, option: str) -> str:
    """The help of ``option`` of ``mrcr command --help``, on one line."""
    result = CliRunner().invoke(main, [command, "--help"], terminal_width=1000, max_content_width=1000)
    assert result.exit_code == 0, result.output
    [line] = [line for line in result.output.splitlines() if line.strip().startswith(option + " ")]
    return line


def test_compare_help_names_every_coupled_planner_of_the_registry():
    from mrcr_ompl.coupled.planners import coupled_planner_names

    assert f"Coupled planners: {', '.join(coupled_planner_names())}, or paths of preset files" in \
        _option_help("compare", "--planners")


def test_bench_help_names_every_task_planner_of_the_registry():
    from mrcr_ompl.task import TASK_PLANNERS

    assert f"Task planners: {', '.join(TASK_PLANNERS)}." in _option_help("bench", "--tasks")


def test_top_level_help_does_not_import_the_planner_registries():
    # A fresh interpreter: in this one, other tests have imported them already.
    probe = ("import sys\nfrom mrcr_ompl.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
             "print(sorted(m for m in sys.modules if m.startswith(('mrcr_ompl.task', 'mrcr_ompl.coupled', 'ompl'))))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert done.stdout.splitlines()[-1] == "[]"
