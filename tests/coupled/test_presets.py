"""Planner presets and parameters: every committed preset runs through ``solve``,
parameters change what the real planners do, bad ones are refused naming the
field, and ``mrcr compare`` records a preset's parameters in the Planner Arena
database."""

from __future__ import annotations

import json
import logging
import re
import sqlite3

import numpy as np
import pytest
from click.testing import CliRunner

from mrcr_ompl.bench import compare
from mrcr_ompl.cli import main
from mrcr_ompl.coupled import ompl_planners, presets
from mrcr_ompl.coupled.planners import accepted_params, coupled_planner_names, solve
from mrcr_ompl.coupled.query import MultiRobotQuery, QueryStatus
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT

SCENE = ROOT / "scenes" / "exp2" / "scattered-wide-k3-n10-s0.json"
PRESETS = sorted((ROOT / "planners").glob("*.json"))
DOCS = ROOT / "docs" / "planner-presets.md"
#: Goals inside the 5 m room, well apart (m).
ROOM_GOALS = [(1.0, 3.8), (4.0, 3.8)]
OMPL_LOGGER = "mrcr_ompl.coupled.ompl_planners"


def two_robot_query(goals: list[tuple[float, float]] | None = None, time_limit: float = 2.0,
                    name: str = "park-to-room-k2") -> MultiRobotQuery:
    """Robots r1 and r2 of the scene from their parking spots to ``goals`` (m;
    default: into the room), no objects present."""
    scene = Scene.load(SCENE)
    starts = np.array([scene.robots[i].start[:2] for i in (0, 1)], float)
    targets = np.array(goals if goals is not None else ROOM_GOALS, float)
    return MultiRobotQuery(scene, (0, 1), starts, targets, 0, time_limit, 7, name)


def parking_swap_query() -> MultiRobotQuery:
    """r1 and r2 trade parking spots: the straight joint move collides, so dRRT*
    has to search (the park-to-room query it solves before its first expansion)."""
    scene = Scene.load(SCENE)
    spots = [tuple(scene.robots[i].start[:2]) for i in (1, 0)]
    return two_robot_query(spots, time_limit=5.0, name="parking-swap-k2")


def ompl_parameters_logged(records: list[logging.LogRecord], planner: str) -> dict[str, str]:
    """The ``name=value`` pairs of the planner's 'OMPL parameters in effect' line."""
    lines = [r.getMessage() for r in records if r.name == OMPL_LOGGER and "parameters in effect" in r.getMessage()]
    assert lines, "no parameter line logged"
    text = lines[-1].split("in effect: ", 1)[1]
    assert lines[-1].startswith(planner)
    return dict(pair.split("=", 1) for pair in text.split(", ")) if text != "none" else {}


def segment_lengths(path: np.ndarray) -> np.ndarray:
    """Per composite segment, the sum of the robots' displacements (m): the
    distance of the compound space RRT-Connect plans on."""
    return np.linalg.norm(np.diff(path, axis=0), axis=2).sum(axis=1)


# ----------------------------------------------------------------------------- committed presets


@pytest.mark.parametrize("preset", PRESETS, ids=lambda path: path.stem)
def test_every_committed_preset_loads_and_solves_a_small_query(preset):
    choice = presets.resolve_planner(str(preset))
    assert choice.label == preset.stem and choice.params
    result = solve(two_robot_query(), choice.planner, params=choice.params)
    assert result.status is QueryStatus.SOLVED, result.message
    assert result.trajectory is not None and result.stats.makespan > 0


def test_every_committed_preset_and_accepted_parameter_is_documented():
    assert len(PRESETS) >= 4
    text = DOCS.read_text()
    for preset in PRESETS:
        assert f"`planners/{preset.name}`" in text
    for name in coupled_planner_names():
        for param in accepted_params(name):
            assert f"| `{param}` |" in text, (name, param)


def test_ompl_registry_and_planner_module_agree_on_the_parameters():
    for name in coupled_planner_names():
        if name.startswith("ompl-"):
            assert accepted_params(name) == ompl_planners.accepted_parameters(name)


# ----------------------------------------------------------------------------- parameters take effect


def test_drrt_star_max_iterations_decides_whether_a_parking_swap_is_solved():
    query = parking_swap_query()
    few = solve(query, "drrt-star", params={"max_iterations": 1})
    many = solve(query, "drrt-star", params={"max_iterations": 2000})
    assert few.status is QueryStatus.TIMEOUT and "1 expansions" in few.message
    assert many.status is QueryStatus.SOLVED, many.message
    assert many.stats.collision_checks > few.stats.collision_checks


@pytest.mark.parametrize("planner,params", [
    ("ompl-rrtconnect", {"range": 0.5, "simplify": False}),
    ("ompl-rrtstar", {"range": 1.0, "goal_bias": 0.2, "rewire_factor": 1.5}),
    ("ompl-kpiece", {"range": 0.75, "goal_bias": 0.1, "border_fraction": 0.5}),
    ("ompl-bitstar", {"samples_per_batch": 25, "rewire_factor": 1.5}),
    ("ompl-aorrtc", {"range": 1.0}),
])
def test_ompl_parameters_are_read_back_from_the_planner(caplog, planner, params):
    caplog.set_level(logging.DEBUG, logger=OMPL_LOGGER)
    solve(two_robot_query(time_limit=0.3), planner, params=params)
    in_effect = ompl_parameters_logged(caplog.records, planner)
    for name, value in params.items():
        assert in_effect[name] == repr(value)


def test_without_params_ompl_picks_a_fifth_of_the_space_extent_as_range(caplog):
    caplog.set_level(logging.DEBUG, logger=OMPL_LOGGER)
    query = two_robot_query()
    solve(query, "ompl-rrtconnect")
    in_effect = ompl_parameters_logged(caplog.records, "ompl-rrtconnect")
    # The compound space's extent is the sum of the robots' box diagonals.
    bounds = ompl_planners.robot_bounds(query)
    extent = np.linalg.norm(bounds[:, 1] - bounds[:, 0], axis=1).sum()
    assert float(in_effect["range"]) == pytest.approx(extent / 5.0)
    assert in_effect["simplify"] == "True"


def test_rrtconnect_steps_stay_within_range_unless_the_path_is_simplified():
    query = two_robot_query()
    raw = solve(query, "ompl-rrtconnect", params={"range": 0.5, "simplify": False})
    simplified = solve(query, "ompl-rrtconnect", params={"range": 0.5})
    assert raw.solved and simplified.solved
    # RRT-Connect extends by at most `range`; the simplifier's shortcuts do not.
    assert segment_lengths(raw.path).max() <= 0.5 + 1e-6
    assert len(raw.path) - 1 >= raw.stats.path_length / 0.5 - 1e-6
    assert segment_lengths(simplified.path).max() > 0.5


# ----------------------------------------------------------------------------- bad parameters


@pytest.mark.parametrize("planner,params,message", [
    ("ompl-rrtconnect", {"range": -1}, "params.range: must be a positive number, got -1"),
    ("ompl-rrtconnect", {"goal_bias": 0.1},
     "params.goal_bias: unknown parameter of ompl-rrtconnect (accepted: range, simplify)"),
    ("ompl-prmstar", {"range": 1.0}, "params.range: unknown parameter of ompl-prmstar (accepted: none)"),
    ("ompl-kpiece", {"simplify": "yes"}, "params.simplify: must be true or false, got 'yes'"),
    ("ompl-kpiece", {"border_fraction": 0.0}, "params.border_fraction: must lie in (0, 1], got 0"),
    ("ompl-bitstar", {"samples_per_batch": 0}, "params.samples_per_batch: must be at least 1, got 0"),
    ("drrt-star", {"max_iterations": 2.5}, "params.max_iterations: must be an integer, got 2.5"),
    ("drrt-star", {"wait_probability": 1.5}, "params.wait_probability: must lie in [0, 1], got 1.5"),
    ("drrt", {"goal_bias": 0.2}, "params.goal_bias: unknown parameter of drrt (accepted: milestones,"),
    ("vg-rvo", {"time_horizon": 0}, "params.time_horizon: must be a positive finite number"),
    ("vg-rvo", {"time_step": 0.01}, "params.time_step: unknown parameter of vg-rvo (accepted: time_horizon,"),
    ("vg-rvo", {"max_neighbors": None}, "params.max_neighbors: must not be null"),
])
def test_bad_parameters_are_refused_naming_the_field(planner, params, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        solve(two_robot_query(), planner, params=params)


# ----------------------------------------------------------------------------- mrcr compare


def test_compare_records_preset_params_in_planner_configs(tmp_path):
    query = tmp_path / "query.json"
    two_robot_query().save(query)
    db = tmp_path / "out.db"
    preset = ROOT / "planners" / "rrtconnect-short-range.json"
    result = CliRunner().invoke(main, ["compare", "--scenes", str(query), "--planners", f"ompl-rrtconnect,{preset}",
                                       "--runs", "1", "--time-limit", "1", "--jobs", "2", "--db", str(db)])
    assert result.exit_code == 0, result.output
    with sqlite3.connect(db) as connection:
        configs = dict(connection.execute("SELECT name, settings FROM plannerConfigs").fetchall())
        solved = dict(connection.execute("SELECT p.name, r.solved FROM runs r JOIN plannerConfigs p "
                                         "ON r.plannerid = p.id").fetchall())
    assert "params.range = 0.5" in configs["geometric_rrtconnect-short-range"]
    assert "planner = ompl-rrtconnect" in configs["geometric_rrtconnect-short-range"]
    assert "params." not in configs["geometric_ompl-rrtconnect"]
    assert solved == {"geometric_ompl-rrtconnect": 1, "geometric_rrtconnect-short-range": 1}


def test_changed_preset_params_change_the_resume_key(tmp_path):
    preset = tmp_path / "tuned.json"
    query = two_robot_query()
    keys = []
    for value in (0.5, 0.25, 0.5):
        preset.write_text(json.dumps({"planner": "ompl-rrtconnect", "name": "tuned", "params": {"range": value}}))
        keys.append(compare.make_tasks([query], [presets.resolve_planner(str(preset))], 1, 1.0)[0].key)
    assert keys[0] != keys[1] and keys[0] == keys[2]


def test_compare_refuses_a_bad_preset_with_exit_2_naming_file_and_field(tmp_path):
    query = tmp_path / "query.json"
    two_robot_query().save(query)
    preset = tmp_path / "bad.json"
    preset.write_text(json.dumps({"planner": "ompl-rrtconnect", "params": {"range": -1}}))
    before = sorted(p.name for p in tmp_path.iterdir())
    result = CliRunner().invoke(main, ["compare", "--scenes", str(query), "--planners", f"drrt-star,{preset}",
                                       "--runs", "1", "--db", str(tmp_path / "out.db"),
                                       "--csv", str(tmp_path / "out.csv")])
    assert result.exit_code == 2, result.output
    assert "bad.json" in result.output and "params.range: must be a positive number, got -1" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("content,message", [
    ('{"planner": "ompl-rrtconnect"}'.encode("utf-16"), "not UTF-8 JSON: it is UTF-16 text"),
    (b'{"planner": "ompl-rrtconnect", "params": {"range": \xff}}', "not UTF-8 JSON: invalid start byte at byte"),
    (b'{"planner": "ompl-rrtconnect"}\x00', "not UTF-8 JSON: a NUL byte at byte 30"),
    (b'{"planner": "ompl-rrtconnect", "params": {"range": ' + b"[" * 100_000, "nested 100002 levels deep"),
    (b'{"planner": "ompl-rrtconnect", "params": {"range": 1e400}}', "params.range: 1e400 does not fit a double"),
    (b'{"planner": "ompl-rrtconnect", "params": {"range": NaN}}', "params.range: NaN is not a number JSON allows"),
    (b'{"planner": "ompl-rrtconnect", "params": {"range": ' + b"9" * 400 + b"}}",
     "params.range: an integer of 400 digits does not fit a double"),
    (b'{"format": "mrcr-scene/1", "name": "s"}',
     "this is a scene (mrcr-scene/1), not a planner preset; pass it as SCENE"),
], ids=["utf-16", "not-utf8", "nul", "deep", "1e400", "nan", "huge-integer", "a-scene"])
def test_a_preset_file_that_is_not_plain_json_is_refused_naming_option_and_file(tmp_path, content, message):
    preset = tmp_path / "bad.json"
    preset.write_bytes(content)
    with pytest.raises(presets.PresetError) as error:
        presets.resolve_planner(str(preset))
    assert str(error.value).startswith(f"--planners {preset}: {message}"), str(error.value)
    assert "\n" not in str(error.value)
