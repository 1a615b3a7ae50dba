"""The ``mrcr`` command line: files written whole, the documented exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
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
    assert "the search stopped without proving this plan its best" in result.output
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


# -- every input file goes through the safe reader: exit 2 with one line ---------------

BLOCKED_PAIR = ROOT / "scenes" / "special" / "blocked-pair.json"
QUERY = ROOT / "scenes" / "queries" / "enter-leave" / "enter-leave-k2-s0.json"

UNSAFE_BYTES = {
    "utf-16": lambda text: text.encode("utf-16"),
    "latin-1": lambda text: text.replace("{", '{"\xf6": 0, ', 1).encode("latin-1"),
    "nul": lambda text: text.encode() + b"\x00",
    "deep": lambda text: b"[" * 100_000,
    "1e400": lambda text: text.replace("{", '{"huge": 1e400, ', 1).encode(),
    "400-digit integer": lambda text: text.replace("{", '{"huge": ' + "9" * 400 + ", ", 1).encode(),
    # Beyond Python's own limit on the digits of an integer read from text.
    "5000-digit integer": lambda text: text.replace("{", '{"huge": ' + "9" * 5000 + ", ", 1).encode(),
}


def _unsafe(tmp_path: Path, source: Path, case: str, name: str) -> Path:
    path = tmp_path / name
    path.write_bytes(UNSAFE_BYTES[case](source.read_text()))
    return path


def _assert_refused_in_one_line(result, *expected: str) -> None:
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert isinstance(result.exception, SystemExit)
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mrcr: "), result.output
    assert all(text in lines[0] for text in expected), lines[0]


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("plan") / "plan.json"
    result = CliRunner().invoke(main, ["plan", str(BLOCKED_PAIR), "-o", str(path), "--task", "greedy", "--no-refine"])
    assert result.exit_code == 0, result.output
    return path


@pytest.mark.parametrize("case", UNSAFE_BYTES)
def test_unsafe_scene_files_exit_2_in_every_command(runner, tmp_path, plan_file, case):
    scene = _unsafe(tmp_path, BLOCKED_PAIR, case, "scene.json")
    out = tmp_path / "out"
    commands = [
        ["scene", "validate", str(scene)],
        ["plan", str(scene), "-o", f"{out}.json"],
        ["validate", str(plan_file), "--scene", str(scene)],
        ["plot", str(scene), "-o", f"{out}.png"],
        ["plot", str(plan_file), "--scene", str(scene), "-o", f"{out}.png"],
        ["bench", "--scenes", str(scene), "--tasks", "greedy", "--db", f"{out}.db"],
    ]
    for command in commands:
        _assert_refused_in_one_line(runner.invoke(main, command), str(scene))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.json"]


@pytest.mark.parametrize("case", UNSAFE_BYTES)
def test_unsafe_plan_files_exit_2_in_validate_and_plot(runner, tmp_path, plan_file, case):
    plan = _unsafe(tmp_path, plan_file, case, "plan.json")
    for command in (["validate", str(plan), "--scene", str(BLOCKED_PAIR)],
                    ["plot", str(plan), "--scene", str(BLOCKED_PAIR), "-o", str(tmp_path / "out.png")]):
        _assert_refused_in_one_line(runner.invoke(main, command), str(plan))
    assert not (tmp_path / "out.png").exists()


@pytest.mark.parametrize("case", UNSAFE_BYTES)
def test_unsafe_query_and_preset_files_exit_2_in_compare(runner, tmp_path, case):
    query = _unsafe(tmp_path, QUERY, case, "query.json")
    preset = tmp_path / "preset.json"
    preset.write_text(json.dumps({"planner": "ompl-rrtconnect", "params": {"range": 0.5}}))
    preset = _unsafe(tmp_path, preset, case, "preset.json")
    # One short run, should the refusal ever fail to happen.
    run = ["--runs", "1", "--time-limit", "0.1", "--db", str(tmp_path / "out.db")]
    _assert_refused_in_one_line(runner.invoke(main, ["compare", "--scenes", str(query), "--planners",
                                                     "ompl-rrtconnect", *run]), str(query))
    _assert_refused_in_one_line(runner.invoke(main, ["compare", "--scenes", str(QUERY), "--planners", str(preset),
                                                     *run]), f"--planners {preset}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["preset.json", "query.json"]


def test_a_file_of_another_kind_says_what_it_is(runner, tmp_path, plan_file):
    db = str(tmp_path / "out.db")
    cases = [
        (["plan", str(plan_file), "-o", str(tmp_path / "p.json")],
         f"{plan_file}: this is a plan (mrcr-plan/1), not a scene; pass it as PLAN, with --scene SCENE"),
        (["scene", "validate", str(QUERY)],
         f"{QUERY}: this is a motion query (mrcr-query/1), not a scene; pass it to mrcr compare --queries"),
        (["validate", str(BLOCKED_PAIR), "--scene", str(BLOCKED_PAIR)],
         f"{BLOCKED_PAIR}: this is a scene (mrcr-scene/1), not a plan; pass it as SCENE"),
        (["plot", str(plan_file), "-o", str(tmp_path / "f.png")], "this is a plan (mrcr-plan/1), not a scene"),
        (["compare", "--scenes", str(BLOCKED_PAIR), "--planners", "ompl-rrtconnect", "--db", db],
         f"{BLOCKED_PAIR}: this is a scene (mrcr-scene/1), not a motion query"),
        (["compare", "--scenes", str(QUERY), "--planners", str(plan_file), "--db", db],
         f"--planners {plan_file}: this is a plan (mrcr-plan/1), not a planner preset"),
    ]
    for command, message in cases:
        _assert_refused_in_one_line(runner.invoke(main, command), message)


@pytest.mark.parametrize("edit,message", [
    (lambda d: d["objects"][0].update(x="1.1"), "objects[0].x: expected a number, got a string"),
    (lambda d: d["objects"][1].update(width="5.0"), "objects[1].width: expected a number, got a string"),
    (lambda d: d["robots"][0].update(reach=True), "robots[0].reach: expected a number, got a boolean"),
    (lambda d: d["robots"][0].update(max_speed=1e308), "robots[0].max_speed: must be between 0.001 and 100 m/s"),
    (lambda d: d["robots"][0].update(max_accel=1e-308), "robots[0].max_accel: must be between 0.001 and 1000"),
    (lambda d: d.update(pick_time=1e308), "pick_time: must be between 0 and 3600 s"),
    (lambda d: d["objects"][0].update(name="r1"), "objects[0].name: 'r1' is also the name of robots[0]"),
], ids=["x-string", "width-string", "reach-true", "max-speed-huge", "max-accel-tiny", "pick-time-huge",
        "shared-name"])
def test_scenes_that_were_coerced_or_crashed_planning_exit_2_naming_the_field(runner, tmp_path, edit, message):
    document = json.loads(BLOCKED_PAIR.read_text())
    edit(document)
    bad = _write(tmp_path, document)
    for command in (["scene", "validate", str(bad)], ["plan", str(bad), "-o", str(tmp_path / "plan.json")]):
        _assert_refused_in_one_line(runner.invoke(main, command), f"{bad}: {message}")
    assert not (tmp_path / "plan.json").exists()


def test_a_query_seed_of_2_to_the_70_exits_2_before_any_run(runner, tmp_path):
    query = tmp_path / "query.json"
    query.write_text(QUERY.read_text().replace('"seed": 0', f'"seed": {2**70}'))
    db = tmp_path / "out.db"
    result = runner.invoke(main, ["compare", "--scenes", str(query), "--planners", "ompl-rrtconnect", "--runs", "1",
                                  "--time-limit", "1", "--db", str(db)])
    _assert_refused_in_one_line(result, f"{query}: seed: Input should be less than or equal to 4294967295")
    assert not db.exists()


def _big_scene(tmp_path: Path, count: int) -> Path:
    document = json.loads(BLOCKED_PAIR.read_text())
    document["workspace"] = {"width": 60.0, "height": 60.0}
    document["objects"] = [{"name": f"o{i + 1}", "x": 1.25 + (i % 23) * 2.5, "y": 1.25 + (i // 23) * 2.5,
                            "yaw": 0.3 * (i % 7), "length": 0.3, "width": 0.15, "height": 0.1} for i in range(count)]
    return _write(tmp_path, document, f"big-{count}.json")


def test_scene_validate_checks_500_objects_within_2_seconds(runner, tmp_path):
    path = _big_scene(tmp_path, 500)
    started = time.perf_counter()
    result = runner.invoke(main, ["scene", "validate", str(path)])
    assert result.exit_code == 0, result.output
    assert "500 objects" in result.output
    assert time.perf_counter() - started < 2.0


def test_scene_validate_refuses_5000_objects_at_once_naming_objects(runner, tmp_path):
    path = _big_scene(tmp_path, 5000)
    started = time.perf_counter()
    result = runner.invoke(main, ["scene", "validate", str(path)])
    _assert_refused_in_one_line(result, f"{path}: objects: 5000 objects, at most 500 are allowed")
    assert time.perf_counter() - started < 2.0


def _unwritable_outputs(tmp_path: Path) -> dict[str, Path]:
    """Output paths that cannot be written even by root: a folder, a file inside a
    regular file, a file in a folder that does not exist."""
    (tmp_path / "folder.json").mkdir()
    (tmp_path / "folder.png").mkdir()
    (tmp_path / "regular").write_text("")
    return {"is a folder": tmp_path / "folder.json", "is not a folder": tmp_path / "regular" / "out.json",
            "does not exist": tmp_path / "missing" / "out.json"}


@pytest.mark.parametrize("reason", ["is a folder", "is not a folder", "does not exist"])
def test_plan_refuses_an_output_it_cannot_write_before_planning(runner, scene_file, tmp_path, reason):
    output = _unwritable_outputs(tmp_path)[reason]
    before = sorted(tmp_path.rglob("*"))
    result = runner.invoke(main, ["plan", str(scene_file), "-o", str(output), "--task", "greedy"])
    assert result.exit_code == 2, result.output
    assert f"--output {output}" in result.output and reason in result.output
    assert "plan, makespan" not in result.output
    assert sorted(tmp_path.rglob("*")) == before


def test_plan_refuses_a_figure_it_cannot_write_before_writing_the_plan(runner, scene_file, tmp_path):
    folder = tmp_path / "figure.png"
    folder.mkdir()
    result = runner.invoke(main, ["plan", str(scene_file), "-o", str(tmp_path / "plan.json"), "--task", "greedy",
                                  "--figure", str(folder)])
    assert result.exit_code == 2, result.output
    assert f"--figure {folder}: is a folder" in result.output
    assert not (tmp_path / "plan.json").exists()


def test_plot_and_scene_generate_refuse_an_output_they_cannot_write(runner, scene_file, tmp_path):
    outputs = _unwritable_outputs(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    for reason, output in outputs.items():
        figure = output.with_suffix(".png")
        drawn = runner.invoke(main, ["plot", str(scene_file), "-o", str(figure)])
        assert drawn.exit_code == 2 and f"--output {figure}" in drawn.output and reason in drawn.output, drawn.output
        generated = runner.invoke(main, ["scene", "generate", "--kind", "clutter", "--robots", "2", "--objects", "3",
                                         "--seed", "0", "-o", str(output)])
        assert generated.exit_code == 2 and f"--output {output}" in generated.output, generated.output
    assert sorted(tmp_path.rglob("*")) == before


def _folder_root_cannot_write_in() -> Path | None:
    """A folder that refuses new files even to root (sysfs), or None if this machine has none."""
    import tempfile

    for candidate in (Path("/sys"), Path("/proc")):
        if candidate.is_dir():
            try:
                with tempfile.TemporaryFile(dir=candidate):
                    pass
            except OSError:
                return candidate
    return None


def test_plan_refuses_an_output_in_a_folder_that_refuses_new_files(runner, scene_file):
    folder = _folder_root_cannot_write_in()
    if folder is None:
        pytest.skip("no folder here refuses new files to this user")
    output = folder / "plan.json"
    result = runner.invoke(main, ["plan", str(scene_file), "-o", str(output), "--task", "greedy"])
    assert result.exit_code == 2, result.output
    assert f"--output {output}: cannot write in folder {folder}" in result.output


@pytest.mark.parametrize("value", ["1e308", "inf", "nan", "0", "-1", "1000001"])
@pytest.mark.parametrize("command", ["plan", "compare", "bench"])
def test_a_time_limit_outside_its_range_is_refused_at_parse_time_naming_it(runner, scene_file, tmp_path, command,
                                                                            value):
    arguments = {"plan": ["plan", str(scene_file), "-o", str(tmp_path / "plan.json")],
                 "compare": ["compare", "--scenes", str(tmp_path / "query.json"), "--planners", "drrt",
                             "--db", str(tmp_path / "out.db")],
                 "bench": ["bench", "--scenes", str(scene_file), "--tasks", "greedy", "--db", str(tmp_path / "out.db")]}
    before = sorted(tmp_path.rglob("*"))
    result = runner.invoke(main, arguments[command] + ["--time-limit", value])
    assert result.exit_code == 2, result.output
    assert "'--time-limit'" in result.output and "(0, 1e+06] seconds" in result.output
    assert sorted(tmp_path.rglob("*")) == before


@pytest.mark.parametrize("value", ["0", "-2", "1.5", "many"])
@pytest.mark.parametrize("command", ["plan", "bench"])
def test_a_worker_count_below_one_is_refused_at_parse_time_naming_it(runner, scene_file, tmp_path, command, value):
    arguments = {"plan": ["plan", str(scene_file), "-o", str(tmp_path / "plan.json")],
                 "bench": ["bench", "--scenes", str(scene_file), "--tasks", "greedy", "--db", str(tmp_path / "out.db")]}
    before = sorted(tmp_path.rglob("*"))
    result = runner.invoke(main, arguments[command] + ["--workers", value])
    assert result.exit_code == 2, result.output
    assert "'--workers'" in result.output
    assert sorted(tmp_path.rglob("*")) == before


@pytest.mark.parametrize("arguments,option", [
    (["scene", "generate", "--kind", "clutter", "--robots", "2", "--objects", "3", "--seed", "-1"], "--seed"),
    (["scene", "generate", "--kind", "clutter", "--robots", "2", "--objects", "3", "--seed", str(2**70)], "--seed"),
    (["scene", "generate", "--kind", "clutter", "--robots", "2", "--objects", "3", "--seed", "0",
      "--size", "nan"], "--size"),
    (["scene", "generate", "--kind", "clutter", "--robots", "2", "--objects", "3", "--seed", "0",
      "--exit-width", "-1"], "--exit-width"),
    (["scene", "generate", "--kind", "clutter", "--robots", "9", "--objects", "3", "--seed", "0"], "--robots"),
    (["plan", "SCENE", "--seed", "-1"], "--seed"),
    (["plan", "SCENE", "--seed", str(2**70)], "--seed"),
    (["compare", "--scenes", "q.json", "--planners", "drrt", "--db", "out.db", "--memory-limit", "inf"],
     "--memory-limit"),
    (["compare", "--scenes", "q.json", "--planners", "drrt", "--db", "out.db", "--runs", "0"], "--runs"),
    (["bench", "--scenes", "SCENE", "--tasks", "greedy", "--db", "out.db", "--jobs", "0"], "--jobs"),
], ids=["generate-seed-negative", "generate-seed-2^70", "generate-size-nan", "generate-exit-width-negative",
        "generate-robots-9", "plan-seed-negative", "plan-seed-2^70", "compare-memory-limit-inf", "compare-runs-0",
        "bench-jobs-0"])
def test_a_number_option_out_of_range_exits_2_naming_the_option(runner, scene_file, tmp_path, monkeypatch,
                                                                 arguments, option):
    monkeypatch.chdir(tmp_path)
    arguments = [str(scene_file) if a == "SCENE" else a for a in arguments]
    if arguments[0] in ("plan", "scene"):
        arguments += ["-o", "out.json"]
    before = sorted(tmp_path.rglob("*"))
    result = runner.invoke(main, arguments)
    assert result.exit_code == 2, result.output
    assert f"'{option}'" in result.output
    assert sorted(tmp_path.rglob("*")) == before


def test_deterministic_plans_of_the_same_seed_are_byte_identical(scene_file, tmp_path):
    # Separate processes, as a user would run them twice.
    paths = [tmp_path / "first.json", tmp_path / "second.json"]
    for path in paths:
        subprocess.run([sys.executable, "-m", "mrcr_ompl.cli", "plan", str(scene_file), "-o", str(path), "--task",
                        "greedy", "--motion", "vg", "--deterministic", "--seed", "0"], check=True, capture_output=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert json.loads(paths[0].read_text())["planning_time"] == 0


def test_without_deterministic_the_plan_records_its_planning_time(runner, scene_file, tmp_path):
    plan = tmp_path / "plan.json"
    assert runner.invoke(main, ["plan", str(scene_file), "-o", str(plan), "--task", "greedy"]).exit_code == 0
    assert json.loads(plan.read_text())["planning_time"] > 0


def test_a_deterministic_plan_does_not_depend_on_the_loops_own_seconds(runner, scene_file, tmp_path, monkeypatch):
    from mrcr_ompl.execution import refinement

    arguments = ["plan", str(scene_file), "--task", "greedy", "--motion", "vg", "--deterministic"]
    assert runner.invoke(main, arguments + ["-o", str(tmp_path / "unhurried.json")]).exit_code == 0
    # As if every execution took the loop's whole default budget: the clock would stop it at once.
    monkeypatch.setattr(refinement, "DEFAULT_SECONDS", 0.0)
    assert runner.invoke(main, arguments + ["-o", str(tmp_path / "hurried.json")]).exit_code == 0
    assert (tmp_path / "unhurried.json").read_bytes() == (tmp_path / "hurried.json").read_bytes()
    hurried = runner.invoke(main, ["plan", str(scene_file), "--task", "greedy", "-o", str(tmp_path / "clocked.json")])
    assert hurried.exit_code == 0
    clocked = json.loads((tmp_path / "clocked.json").read_text())
    assert clocked["stats"]["refinement"]["plans_simulated"] == 1


def test_a_plan_without_wall_clock_keeps_everything_else():
    from mrcr_ompl.plan_format import Plan

    plan = Plan(scene_name="s", scene_sha256="0" * 64, task_planner="greedy", motion_planner="drrt", lookahead=True,
                seed=0, makespan=1.0, planning_time=2.5, assignments={}, events=[], trajectories={},
                stats={"execution_time": 1.25, "rounds": 3})
    same = plan.without_wall_clock()
    assert same.planning_time == 0.0 and same.stats == {"rounds": 3}
    assert same.to_json() | {"planning_time": 2.5, "stats": plan.stats} == plan.to_json()


@pytest.mark.parametrize("task", ["greedy", "dp"])
def test_a_scene_with_no_objects_gives_an_empty_valid_plan(runner, tmp_path, task):
    scene_path, plan = tmp_path / "empty.json", tmp_path / "plan.json"
    make_scene([], name="empty-room").save(scene_path)
    result = runner.invoke(main, ["plan", str(scene_path), "-o", str(plan), "--task", task])
    assert result.exit_code == 0, result.output
    document = json.loads(plan.read_text())
    assert document["makespan"] == 0 and all(not objects for objects in document["assignments"].values())
    checked = runner.invoke(main, ["validate", str(plan), "--scene", str(scene_path)])
    assert checked.exit_code == 0, checked.output


def _with_reaches(tmp_path: Path, reaches: list[float]) -> Path:
    document = make_scene(random_objects(4, seed=3, spacing=0.8), name="short-reach").model_dump(mode="json")
    for robot, reach in zip(document["robots"], reaches):
        robot["reach"] = reach
    return _write(tmp_path, document, "short-reach.json")


def test_robots_too_short_to_reach_from_any_grasp_pose_exit_3_naming_the_reach(runner, tmp_path):
    result = runner.invoke(main, ["plan", str(_with_reaches(tmp_path, [0.02, 0.02])), "-o",
                                  str(tmp_path / "plan.json"), "--task", "greedy"])
    assert result.exit_code == 3, result.output
    assert "reach 0.02 m is shorter" in result.output and not (tmp_path / "plan.json").exists()


def test_a_robot_too_short_to_reach_is_left_out_of_the_plan(runner, tmp_path):
    scene_path, plan = _with_reaches(tmp_path, [0.02, 0.25]), tmp_path / "plan.json"
    result = runner.invoke(main, ["plan", str(scene_path), "-o", str(plan), "--task", "greedy", "--motion", "vg-rvo"])
    assert result.exit_code == 0, result.output
    assert json.loads(plan.read_text())["assignments"]["r1"] == []
    assert runner.invoke(main, ["validate", str(plan), "--scene", str(scene_path)]).exit_code == 0


def test_plan_with_a_cache_file_gives_the_same_plan_even_after_a_row_is_damaged(runner, scene_file, tmp_path):
    import sqlite3

    cache = tmp_path / "oracle.sqlite"
    command = ["plan", str(scene_file), "--task", "greedy", "--deterministic", "--cache", str(cache), "-o"]
    outputs = [tmp_path / f"plan{i}.json" for i in range(3)]
    for output in outputs[:2]:
        result = runner.invoke(main, [*command, str(output)])
        assert result.exit_code == 0, result.output
    assert outputs[0].read_bytes() == outputs[1].read_bytes()
    with sqlite3.connect(cache) as connection:
        # One changed digit in every stored drive: a new process must not serve them.
        connection.execute("UPDATE drives SET drive = CAST(replace(CAST(drive AS TEXT), '1', '2') AS BLOB)")
    result = runner.invoke(main, [*command, str(outputs[2])])
    assert result.exit_code == 0, result.output
    assert "failing the digest check" in result.output
    assert outputs[2].read_bytes() == outputs[0].read_bytes()


@pytest.mark.parametrize("make, reason", [(lambda path: path.mkdir(), "is a folder"),
                                          (lambda path: path.write_bytes(b"\x00not sqlite" * 20), "corrupt")])
def test_plan_refuses_a_cache_it_cannot_use_naming_the_option(runner, scene_file, tmp_path, make, reason):
    cache = tmp_path / "oracle.sqlite"
    make(cache)
    result = runner.invoke(main, ["plan", str(scene_file), "--task", "greedy", "--cache", str(cache), "-o",
                                  str(tmp_path / "plan.json")])
    assert result.exit_code == 2 and "--cache" in result.output and reason in result.output
    assert not (tmp_path / "plan.json").exists()
