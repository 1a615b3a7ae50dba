"""Query files (``mrcr-query/1``): they round-trip, the committed sets are what the
generator writes, and bad input is refused with a message that names the field."""

from __future__ import annotations

import copy
import importlib.util
import json
import math
import re

import numpy as np
import pytest

from mrcr_ompl.coupled.query import MultiRobotQuery, QueryError
from tests.helpers import ROOT

QUERIES = ROOT / "scenes" / "queries"
COMMITTED = sorted(QUERIES.glob("*/*.json"))


def _load_tool():
    spec = importlib.util.spec_from_file_location("make_queries", ROOT / "tools" / "make_queries.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


make_queries = _load_tool()


def _document(name: str = "enter-leave-k3-s0") -> dict:
    """A committed query as a dict: r1 enters, r2 leaves, r3 is parked."""
    return json.loads((QUERIES / name.rsplit("-k", 1)[0] / f"{name}.json").read_text())


# -- round trip and the committed files ----------------------------------------------


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.stem)
def test_committed_query_loads_and_saves_byte_for_byte(path, tmp_path):
    query = MultiRobotQuery.load(path)
    assert query.name == path.stem
    query.save(tmp_path / "again.json")
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.stem)
def test_committed_query_robots_are_each_connected_alone(path):
    query = MultiRobotQuery.load(path)
    for position, index in enumerate(query.robot_indices):
        assert make_queries.connected_alone(query.scene, index, query.present, query.static_discs,
                                            query.starts[position], query.goals[position])


def test_committed_sets_are_complete():
    names = {path.stem for path in COMMITTED}
    for kind in ("exit-swap", "enter-leave", "cross"):
        for robots in range(2, 7):
            assert {f"{kind}-k{robots}-s{seed}" for seed in range(3)} <= names
    assert len(names) == len(COMMITTED) == 45


def test_query_kinds_move_the_robots_they_promise():
    for path in COMMITTED:
        query = MultiRobotQuery.load(path)
        robots = len(query.scene.robots)
        parking = np.array([query.scene.robots[i].start[:2] for i in query.robot_indices])
        starts_parked = np.all(np.isclose(query.starts, parking), axis=1)
        goals_parked = np.all(np.isclose(query.goals, parking), axis=1)
        kind = path.parent.name
        if kind == "exit-swap":
            assert query.robots == robots
            assert starts_parked.sum() == math.ceil(robots / 2) and goals_parked.sum() == robots // 2
            assert not (starts_parked & goals_parked).any()
        elif kind == "enter-leave":
            assert query.robots == 2 and len(query.static_discs) == robots - 2
            assert starts_parked.sum() == 1 and goals_parked.sum() == 1
        else:
            assert query.robots == robots and not starts_parked.any() and not goals_parked.any()
            centre = np.array([query.scene.workspace.width, query.scene.workspace.height]) / 2
            # Opposite sides of the centre: start and goal directions differ by > 90 degrees.
            assert (np.sum((query.starts - centre) * (query.goals - centre), axis=1) < 0).all()
        assert query.time_limit == 10.0


def test_generator_reproduces_the_committed_files(tmp_path):
    written = make_queries.write_queries(tmp_path)
    assert sorted(p.relative_to(tmp_path) for p in written) == sorted(p.relative_to(QUERIES) for p in COMMITTED)
    for path in written:
        assert path.read_bytes() == (QUERIES / path.relative_to(tmp_path)).read_bytes(), path.name


def test_round_trip_through_a_dict_keeps_everything(tmp_path):
    query = MultiRobotQuery.load(QUERIES / "exit-swap" / "exit-swap-k4-s1.json")
    again = MultiRobotQuery.from_dict(json.loads(json.dumps(query.to_dict())))
    assert again.scene == query.scene and again.robot_indices == query.robot_indices
    assert np.array_equal(again.starts, query.starts) and np.array_equal(again.goals, query.goals)
    assert (again.present, again.time_limit, again.seed, again.name) == \
        (query.present, query.time_limit, query.seed, query.name)


def test_defaults_every_object_present_ten_seconds_seed_zero():
    document = _document()
    for key in ("present", "time_limit", "seed"):
        del document[key]
    document["robots"] = [document["robots"][0]]
    document["robots"][0]["goal"] = document["robots"][0]["start"]     # r1 stays parked
    query = MultiRobotQuery.from_dict(document)
    assert query.present == (1 << len(query.scene.objects)) - 1
    assert (query.time_limit, query.seed) == (10.0, 0)
    assert "present" not in query.to_dict()


def test_a_start_may_overlap_an_absent_object():
    document = _document()
    absent = next(o for o in document["scene"]["objects"] if o["name"] not in document["present"])
    document["robots"][1]["start"] = [absent["x"], absent["y"]]
    MultiRobotQuery.from_dict(document)


def test_static_discs_are_the_parked_robots_outside_the_query():
    query = MultiRobotQuery.from_dict(_document())
    parked = query.scene.robots[2]
    assert query.robot_indices == (0, 1)
    assert query.static_discs.tolist() == [[parked.start[0], parked.start[1], parked.radius]]


# -- bad input -----------------------------------------------------------------------


def _present_object(document: dict) -> dict:
    return next(o for o in document["scene"]["objects"] if o["name"] in document["present"])


def _set(path: tuple, value):
    def edit(document: dict) -> None:
        target = document
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return edit


def _delete(key: str):
    return lambda document: document.pop(key)


def _duplicate_robot(document: dict) -> None:
    document["robots"][1]["name"] = document["robots"][0]["name"]


def _start_on_present_object(document: dict) -> None:
    scene_object = _present_object(document)
    document["robots"][1]["start"] = [scene_object["x"], scene_object["y"]]


def _start_on_parked_robot(document: dict) -> None:
    parked = document["scene"]["robots"][2]
    document["robots"][1]["start"] = [parked["start"][0] - 0.3, parked["start"][1]]


def _overlapping_starts(document: dict) -> None:
    x, y = document["robots"][0]["start"]
    document["robots"][1]["start"] = [x + 0.5, y]          # r2 0.5 m east of r1, both in the depot


def _overlapping_goals(document: dict) -> None:
    x, y = document["robots"][1]["goal"]                 # r2's parking spot
    document["robots"][0]["goal"] = [x - 0.6, y]


def _overlapping_objects_in_scene(document: dict) -> None:
    first, second = document["scene"]["objects"][:2]
    second["x"], second["y"] = first["x"], first["y"]


def _present_twice(document: dict) -> None:
    document["present"].append(document["present"][0])


BAD = {
    "unknown field": (_set(("colour",), "red"), "colour: unknown field"),
    "unknown robot field": (_set(("robots", 0, "speed"), 1.0), "robots[0].speed: unknown field"),
    "missing robots": (_delete("robots"), "robots: missing field"),
    "missing scene": (_delete("scene"), "scene: missing field"),
    "no robots": (_set(("robots",), []), "robots: List should have at least 1 item"),
    "wrong format tag": (_set(("format",), "mrcr-query/2"), "format: must be 'mrcr-query/1', got 'mrcr-query/2'"),
    "scene format tag": (_set(("scene", "format"), "mrcr-scene/9"), "scene.format: must be 'mrcr-scene/1'"),
    "invalid embedded scene": (_overlapping_objects_in_scene, "scene: objects[0]: overlaps objects[1]"),
    "empty name": (_set(("name",), ""), "name: String should have at least 1 character"),
    "robot not in scene": (_set(("robots", 1, "name"), "r9"), "robots[1].name: no robot 'r9' in the scene"),
    "duplicate robot": (_duplicate_robot, "robots[1].name: robot 'r1' appears twice"),
    "object not in scene": (_set(("present",), ["o1", "o99"]), "present[1]: no object 'o99' in the scene"),
    "object listed twice": (_present_twice, "present[3]: object"),
    "present not a list": (_set(("present",), "o1"), "present: expected an array, got a string"),
    "start on an object": (_start_on_present_object, "robots[1].start: the disc at"),
    "start on a parked robot": (_start_on_parked_robot, "robots[1].start: the disc at"),
    "goal outside the free space": (_set(("robots", 0, "goal"), [-1.0, 2.5]), "robots[0].goal: the disc at"),
    "goal in a wall": (_set(("robots", 0, "goal"), [2.5, 4.8]), "robots[0].goal: the disc at (2.500, 4.800) leaves"),
    "goal at infinity": (_set(("robots", 0, "goal"), [math.inf, 1.0]), "robots[0].goal[0]: Input should be a finite"),
    "goal with three numbers": (_set(("robots", 0, "goal"), [1.0, 2.0, 0.0]),
                                "robots[0].goal: Tuple should have at most 2"),
    "start as strings": (_set(("robots", 0, "start"), ["1.0", "2.0"]),
                         "robots[0].start[0]: expected a number, got a string"),
    "overlapping starts": (_overlapping_starts, "robots[1].start: overlaps robots[0].start (r2 and r1)"),
    "overlapping goals": (_overlapping_goals, "robots[1].goal: overlaps robots[0].goal (r2 and r1)"),
    "zero time limit": (_set(("time_limit",), 0.0), "time_limit: Input should be greater than 0"),
    "negative time limit": (_set(("time_limit",), -5.0), "time_limit: Input should be greater than 0"),
    "NaN time limit": (_set(("time_limit",), math.nan), "time_limit: Input should be a finite number"),
    "infinite time limit": (_set(("time_limit",), math.inf), "time_limit: Input should be a finite number"),
    "boolean time limit": (_set(("time_limit",), True), "time_limit: expected a number, got a boolean"),
    "negative seed": (_set(("seed",), -1), "seed: Input should be greater than or equal to 0"),
    "fractional seed": (_set(("seed",), 1.5), "seed: expected an integer, got 1.5"),
    "boolean seed": (_set(("seed",), True), "seed: expected an integer, got a boolean"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_query_is_refused_naming_the_field(case):
    edit, message = BAD[case]
    document = copy.deepcopy(_document())
    edit(document)
    with pytest.raises(QueryError) as error:
        MultiRobotQuery.from_dict(document)
    assert str(error.value).startswith(message), str(error.value)


def test_overlap_messages_say_what_is_hit():
    document = _document()
    _start_on_present_object(document)
    with pytest.raises(QueryError, match=r"overlaps object 'o\d+' \(objects\[\d+\]\)"):
        MultiRobotQuery.from_dict(document)
    document = _document()
    _start_on_parked_robot(document)
    with pytest.raises(QueryError, match="overlaps parked robot 'r3'"):
        MultiRobotQuery.from_dict(document)


def test_a_document_that_is_not_an_object_is_refused():
    with pytest.raises(QueryError, match="expected an object, got an array"):
        MultiRobotQuery.from_dict([1, 2])


def test_unreadable_file_is_refused(tmp_path):
    with pytest.raises(QueryError, match=r"missing\.json: cannot be read \(No such file or directory\)"):
        MultiRobotQuery.load(tmp_path / "missing.json")
    with pytest.raises(QueryError, match="cannot be read"):
        MultiRobotQuery.load(tmp_path)


@pytest.mark.parametrize("content,message", [
    (b"{\"format\": \"mrcr-query/1\",", "not valid JSON"), (b"", "not valid JSON"),
    (b"\xff\xfe\x00garbage", "not UTF-8 JSON: it is UTF-16 text"),
], ids=["truncated", "empty", "not-utf8"])
def test_invalid_json_is_refused(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_bytes(content)
    with pytest.raises(QueryError, match=rf"bad\.json: {message}"):
        MultiRobotQuery.load(path)


def test_nan_in_a_file_is_refused_by_field(tmp_path):
    path = tmp_path / "nan.json"
    text = json.dumps(_document(), indent=2).replace('"time_limit": 10.0', '"time_limit": NaN')
    path.write_text(text)
    with pytest.raises(QueryError, match=r"nan\.json: time_limit: NaN is not a number JSON allows"):
        MultiRobotQuery.load(path)


@pytest.mark.parametrize("seed,accepted", [(0, True), (2**32 - 1, True), (2**32, False), (2**70, False)])
def test_seeds_are_what_the_random_generators_accept(seed, accepted):
    document = _document()
    document["seed"] = seed
    if accepted:
        assert MultiRobotQuery.from_dict(document).seed == seed
        return
    with pytest.raises(QueryError, match="^seed: Input should be less than or equal to 4294967295$"):
        MultiRobotQuery.from_dict(document)


def test_a_seed_of_2_to_the_70_in_a_file_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "query.json"
    path.write_text(json.dumps(_document()).replace('"seed": 0', f'"seed": {2**70}'))
    with pytest.raises(QueryError, match=r"query\.json: seed: Input should be less than or equal to 4294967295"):
        MultiRobotQuery.load(path)


@pytest.mark.parametrize("document,message", [
    ({"format": "mrcr-scene/1"}, "this is a scene (mrcr-scene/1), not a motion query; pass it as SCENE"),
    ({"format": "mrcr-plan/1"}, "this is a plan (mrcr-plan/1), not a motion query; pass it as PLAN"),
])
def test_a_scene_or_plan_given_as_a_query_says_what_it_is(tmp_path, document, message):
    path = tmp_path / "other.json"
    path.write_text(json.dumps(document))
    with pytest.raises(QueryError, match=re.escape(f"{path}: {message}")):
        MultiRobotQuery.load(path)


def test_robot_and_present_lists_are_bounded_by_the_scene_limits():
    document = _document()
    document["present"] = document["present"] * 200
    with pytest.raises(QueryError, match="^present: List should have at most 500 items"):
        MultiRobotQuery.from_dict(document)
    document = _document()
    document["robots"] = document["robots"] * 17
    with pytest.raises(QueryError, match="^robots: List should have at most 32 items"):
        MultiRobotQuery.from_dict(document)
