"""The scene model: the committed schema is current, files round-trip, errors name
fields, numbers are strict and bounded, and large scenes validate quickly."""

from __future__ import annotations

import json
import os
import time

import jsonschema
import numpy as np
import pytest
import shapely

from mrcr_ompl.scene import Scene, SceneError, SceneObject, scene_json_schema
from tests.helpers import ROOT

SCHEMA = ROOT / "mrcr_ompl" / "schemas" / "mrcr-scene-1.schema.json"
COMMITTED = sorted((ROOT / "scenes").glob("*/*.json"))


def test_committed_schema_matches_the_models():
    assert json.loads(SCHEMA.read_text()) == json.loads(json.dumps(scene_json_schema(), sort_keys=True)), \
        "run python tools/write_schema.py"


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.stem)
def test_committed_scenes_load_and_satisfy_the_schema(path):
    document = json.loads(path.read_text())
    jsonschema.validate(document, json.loads(SCHEMA.read_text()))
    scene = Scene.load(path)
    assert Scene.from_dict(json.loads(scene.canonical_json())) == scene


def test_suites_are_complete():
    names = {path.stem for path in COMMITTED}
    for kind in ("clutter", "scattered"):
        for n in (5, 7, 9, 11, 13, 15):
            assert sum(name.startswith(f"{kind}-k2-n{n}-s") for name in names) >= 5
    for k in range(1, 6):
        for n in (10, 15, 20, 25):
            assert any(name.startswith(f"scattered-wide-k{k}-n{n}-") for name in names)
    for side in ("south", "north", "west", "east"):
        assert f"exit-{side}-k2-n5" in names
    assert {"blocked-pair", "boxed-in"} <= names


def test_saving_is_atomic_and_round_trips(tmp_path):
    scene = Scene.load(ROOT / "scenes" / "special" / "boxed-in.json")
    target = tmp_path / "copy.json"
    scene.save(target)
    assert Scene.load(target) == scene
    assert [p.name for p in tmp_path.iterdir()] == ["copy.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask


def test_sha256_ignores_formatting(tmp_path):
    path = ROOT / "scenes" / "special" / "boxed-in.json"
    compact = tmp_path / "compact.json"
    compact.write_text(json.dumps(json.loads(path.read_text()), separators=(",", ":")))
    assert Scene.load(compact).sha256() == Scene.load(path).sha256()


def test_unreadable_and_malformed_files_are_refused(tmp_path):
    with pytest.raises(SceneError, match="cannot be read"):
        Scene.load(tmp_path / "missing.json")
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(SceneError, match="not valid JSON"):
        Scene.load(broken)


def test_default_pick_time_is_half_the_longer_side_at_the_slowest_speed():
    document = json.loads((ROOT / "scenes" / "special" / "blocked-pair.json").read_text())
    document.pop("pick_time", None)
    document.pop("drop_time", None)
    document["robots"][1]["max_speed"] = 0.5
    scene = Scene.from_dict(document)
    assert scene.pick_duration == pytest.approx(0.5 * 5.0 / 0.5)
    assert scene.drop_duration == scene.pick_duration


# -- strict numbers, physical bounds, names and counts ---------------------------------

BLOCKED_PAIR = ROOT / "scenes" / "special" / "blocked-pair.json"


def _document() -> dict:
    return json.loads(BLOCKED_PAIR.read_text())


def _refusal(edit) -> str:
    document = _document()
    edit(document)
    with pytest.raises(SceneError) as error:
        Scene.from_dict(document)
    return str(error.value)


@pytest.mark.parametrize("edit,message", [
    (lambda d: d["objects"][1].update(x="1.1"), "objects[1].x: expected a number, got a string"),
    (lambda d: d["workspace"].update(width="5.0"), "workspace.width: expected a number, got a string"),
    (lambda d: d["robots"][0].update(reach=True), "robots[0].reach: expected a number, got a boolean"),
    (lambda d: d["robots"][1].update(max_speed=False), "robots[1].max_speed: expected a number, got a boolean"),
    (lambda d: d["robots"][0].update(start=[0.925, "-1.38", 1.272]),
     "robots[0].start[1]: expected a number, got a string"),
    (lambda d: d.update(pick_time="3"), "pick_time: expected a number, got a string"),
    (lambda d: d["exit"].update(center=None), "exit.center: expected a number, got null"),
    (lambda d: d["depot"].update(depth=[1.4]), "depot.depth: expected a number, got an array"),
    (lambda d: d["objects"][0].update(name=7), "objects[0].name: expected a string, got a number"),
    (lambda d: d.update(workspace=[4.0, 5.0]), "workspace: expected an object, got an array"),
], ids=["x-string", "width-string", "reach-true", "speed-false", "start-string", "pick-time-string", "center-null",
        "depth-array", "name-number", "workspace-array"])
def test_a_string_or_boolean_is_never_read_as_a_number(edit, message):
    assert _refusal(edit) == message


def test_integers_are_numbers_and_read_as_floats():
    document = _document()
    document["workspace"] = {"width": 4, "height": 5}
    document["robots"][0]["reach"] = 0
    scene = Scene.from_dict(document)
    assert scene.workspace.width == 4.0 and isinstance(scene.workspace.width, float)
    assert scene.robots[0].reach == 0.0


BOUNDS = [
    # (where, field, lowest, highest, unit)
    (("workspace",), "width", 0.001, 1000, "m"),
    (("workspace",), "height", 0.001, 1000, "m"),
    (("exit",), "width", 0.001, 1000, "m"),
    (("depot",), "width", 0.001, 1000, "m"),
    (("depot",), "depth", 0.001, 1000, "m"),
    (("robots", 0), "radius", 0.001, 1000, "m"),
    (("robots", 0), "reach", 0, 1000, "m"),
    (("robots", 0), "max_speed", 0.001, 100, "m/s"),
    (("robots", 0), "max_yaw_rate", 0.001, 100, "rad/s"),
    (("robots", 0), "max_accel", 0.001, 1000, "m/s^2"),
    (("robots", 0), "max_jerk", 0.001, 100000, "m/s^3"),
    (("objects", 1), "length", 0.001, 1000, "m"),
    (("objects", 1), "width", 0.001, 1000, "m"),
    (("objects", 1), "height", 0.001, 1000, "m"),
    ((), "pick_time", 0, 3600, "s"),
    ((), "drop_time", 0, 3600, "s"),
]


def _location(where: tuple, field: str) -> str:
    text = ""
    for part in (*where, field):
        text += f"[{part}]" if isinstance(part, int) else ("." if text else "") + part
    return text


@pytest.mark.parametrize("where,field,lowest,highest,unit", BOUNDS, ids=lambda v: str(v))
def test_physical_bounds_are_enforced_at_load(where, field, lowest, highest, unit):
    def setter(value):
        def edit(document):
            target = document
            for part in where:
                target = target[part]
            target[field] = value
        return edit

    expected = f"{_location(where, field)}: must be between {lowest:g} and {highest:g} {unit}"
    for value in (lowest / 2 if lowest else -1e-9, highest * 1.0001, 1e308, -1e308, 1e-308 if lowest else -1.0):
        assert _refusal(setter(value)).startswith(expected), value


@pytest.mark.parametrize("field,value", [("max_speed", 1e308), ("max_accel", 1e-308), ("pick_time", 1e308)])
def test_the_absurd_values_that_crashed_planning_are_refused(field, value):
    def edit(document):
        (document if field == "pick_time" else document["robots"][0])[field] = value
    assert "must be between" in _refusal(edit)


def test_yaw_and_start_coordinates_may_be_any_finite_number():
    document = _document()
    document["objects"][1]["yaw"] = 1e300
    document["robots"][0]["start"][2] = -1e300
    Scene.from_dict(document)
    document["robots"][0]["start"][0] = float("inf")
    with pytest.raises(SceneError, match=r"robots\[0\]\.start\[0\]: Input should be a finite number"):
        Scene.from_dict(document)


@pytest.mark.parametrize("name,message", [
    ("", "String should have at least 1 character"),
    ("x" * 65, "String should have at most 64 characters"),
    ("o\n1", "'o\\n1' has a control or unprintable character (names are 1 to 64 printable characters)"),
    ("o\x001", "'o\\x001' has a control or unprintable character"),
    ("o\u200b1", "'o\\u200b1' has a control or unprintable character"),
])
def test_names_are_1_to_64_printable_characters(name, message):
    def edit(document):
        document["objects"][0]["name"] = name
    assert _refusal(edit).startswith(f"objects[0].name: {message}")


def test_a_name_of_64_printable_characters_is_fine():
    document = _document()
    document["objects"][0]["name"] = "Kiste ä-" + "x" * 56
    document["name"] = "élan " * 12
    assert Scene.from_dict(document).objects[0].name == document["objects"][0]["name"]


def test_a_robot_and_an_object_may_not_share_a_name():
    def edit(document):
        document["objects"][1]["name"] = "r2"
    assert _refusal(edit) == "objects[1].name: 'r2' is also the name of robots[1]"


def test_committed_scenes_keep_robot_and_object_names_apart():
    for path in COMMITTED:
        scene = Scene.load(path)
        names = [robot.name for robot in scene.robots] + [o.name for o in scene.objects]
        assert len(set(names)) == len(names), path


def _objects_in_a_grid(count: int, side: float, spacing: float) -> list[dict]:
    per_row = int(side // spacing)
    return [{"name": f"o{i + 1}", "x": (i % per_row + 0.5) * spacing, "y": (i // per_row + 0.5) * spacing,
             "yaw": 0.3 * (i % 7), "length": 0.3, "width": 0.15, "height": 0.1} for i in range(count)]


def _big_room(objects: list[dict], side: float = 60.0) -> dict:
    document = _document()
    document["workspace"] = {"width": side, "height": side}
    document["exit"]["center"] = 1.35
    document["objects"] = objects
    return document


def test_more_than_500_objects_are_refused_before_they_are_checked():
    document = _big_room([{"name": "o", "x": "not even a number"}] * 5000)
    started = time.perf_counter()
    with pytest.raises(SceneError) as error:
        Scene.from_dict(document)
    assert str(error.value) == "objects: 5000 objects, at most 500 are allowed"
    assert time.perf_counter() - started < 0.5
    assert "objects: 501 objects" in str(pytest.raises(SceneError, Scene.from_dict,
                                                       _big_room(_objects_in_a_grid(501, 60.0, 2.0))).value)


def test_more_than_32_robots_are_refused():
    document = _document()
    document["robots"] = [dict(document["robots"][0], name=f"r{i}") for i in range(33)]
    with pytest.raises(SceneError, match="^robots: 33 robots, at most 32 are allowed$"):
        Scene.from_dict(document)


def test_a_valid_500_object_scene_validates_quickly():
    document = _big_room(_objects_in_a_grid(500, 58.0, 2.5))
    started = time.perf_counter()
    scene = Scene.from_dict(document)
    assert len(scene.objects) == 500
    assert time.perf_counter() - started < 1.0


def test_500_objects_on_one_spot_list_20_problems_and_count_the_rest():
    document = _big_room([dict(_objects_in_a_grid(1, 58.0, 2.5)[0], name=f"o{i}") for i in range(500)])
    started = time.perf_counter()
    message = _refusal(lambda d: d.update(document))
    assert time.perf_counter() - started < 5.0
    problems = message.split("; ")
    assert len(problems) == 21 and problems[-1] == f"... and {500 * 499 // 2 - 20} more"
    assert problems[0] == "objects[0]: overlaps objects[1] (o0 and o1)"
    assert problems[19] == "objects[0]: overlaps objects[20] (o0 and o20)"


def test_32_robots_on_one_spot_list_20_problems_and_count_the_rest():
    def edit(document):
        document["robots"] = [dict(document["robots"][0], name=f"r{i}") for i in range(32)]
    problems = _refusal(edit).split("; ")
    assert len(problems) == 21 and problems[-1] == f"... and {32 * 31 // 2 - 20} more"
    assert problems[0] == "robots[1].start: robot r1 overlaps robots[0] (r0) by 0.7 m"


def test_object_overlaps_agree_with_shapely():
    # An independent method: exact polygon intersection.
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(40):
        objects = [{"name": f"o{i}", "x": float(x), "y": float(y), "yaw": float(yaw), "length": float(length),
                    "width": float(width), "height": 0.1}
                   for i, (x, y, yaw, length, width) in enumerate(zip(
                       rng.uniform(1, 9, 30), rng.uniform(1, 9, 30), rng.uniform(-4, 4, 30),
                       rng.uniform(0.05, 1.5, 30), rng.uniform(0.01, 0.4, 30)))]
        document = _big_room(objects, side=10.0)
        polygons = [shapely.Polygon(SceneObject(**o).corners()) for o in objects]
        expected = []
        for i in range(len(polygons)):
            for j in range(i + 1, len(polygons)):
                area = polygons[i].intersection(polygons[j]).area
                if 0 < area < 1e-9:
                    pytest.skip("a near-touching pair; change the seed")
                if area > 0:
                    expected.append(f"objects[{i}]: overlaps objects[{j}] (o{i} and o{j})")
        try:
            Scene.from_dict(document)
            found: list[str] = []
        except SceneError as error:
            found = [p for p in str(error).split("; ") if "overlaps" in p]
        if len(expected) > 20:
            assert found[:20] == expected[:20] and found[20] == f"... and {len(expected) - 20} more"
        else:
            assert found == expected
        checked += len(expected)
    assert checked > 100
