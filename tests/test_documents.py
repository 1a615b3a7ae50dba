"""The one reader of every JSON document: what it refuses, with one line that
names the file and, where there is one, the field."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mrcr_ompl.coupled.query import MultiRobotQuery, QueryError
from mrcr_ompl.documents import DocumentError, parse_json_text, read_json_document
from mrcr_ompl.scene import Scene, SceneError
from tests.helpers import ROOT

SCENE = ROOT / "scenes" / "special" / "blocked-pair.json"
QUERY = ROOT / "scenes" / "queries" / "enter-leave" / "enter-leave-k3-s0.json"


def _scene_text() -> str:
    return SCENE.read_text()


def _edited(old: str, new: str) -> bytes:
    """The bundled scene with the first ``old`` replaced by ``new``."""
    text = _scene_text()
    assert old in text
    return text.replace(old, new, 1).encode()


def _write(tmp_path: Path, data: bytes | str, name: str = "document.json") -> Path:
    path = tmp_path / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


# -- what the reader refuses, through the scene and query loaders ---------------------


BAD_FILES = {
    "utf-16 with a byte-order mark": (_scene_text().encode("utf-16"), "it is UTF-16 text"),
    "utf-16 without a byte-order mark": (_scene_text().encode("utf-16-le"), "it looks like UTF-16 text"),
    "utf-8 byte-order mark": (b"\xef\xbb\xbf" + _scene_text().encode(), "it starts with a byte-order mark"),
    "latin-1 byte": (_scene_text().replace('"blocked-pair"', '"blocked-p\xe4ir"').encode("latin-1"),
                     "not UTF-8 JSON: invalid continuation byte at byte"),
    "NUL byte": (_scene_text().encode().replace(b'"blocked-pair"', b'"blocked\x00pair"'), "a NUL byte at byte"),
    "100000 brackets": (b"[" * 100_000, "nested 100000 levels deep; at most 32"),
    "deep objects": (b'{"a":' * 5000 + b"1" + b"}" * 5000, "nested 5000 levels deep"),
    "1e400": (_edited('"max_jerk": 5.0', '"max_jerk": 1e400'), "robots[0].max_jerk: 1e400 does not fit a double"),
    "400-digit integer": (_edited('"max_jerk": 5.0', '"max_jerk": ' + "7" * 400),
                          "robots[0].max_jerk: an integer of 400 digits does not fit a double"),
    "5000-digit integer": (_edited('"max_jerk": 5.0', '"max_jerk": ' + "7" * 5000),
                           "robots[0].max_jerk: an integer of 5000 digits"),
    "NaN": (_edited('"height": 0.15', '"height": NaN'), "objects[1].height: NaN is not a number JSON allows"),
    "-Infinity": (_edited('"y": 2.7', '"y": -Infinity'), "objects[1].y: -Infinity"),
    "a field twice": (_edited('"max_jerk": 5.0', '"max_jerk": 5.0, "max_jerk": 1.0'),
                      "robots[0]: field 'max_jerk' is given twice"),
    "not JSON": (b"{", "not valid JSON (Expecting property name"),
    "empty": (b"", "not valid JSON (Expecting value"),
    "an array": (b"[1, 2]", "expected a JSON object (a scene), got an array"),
}


@pytest.mark.parametrize("case", BAD_FILES)
def test_scene_loader_refuses_with_one_line_naming_the_file(tmp_path, case):
    data, message = BAD_FILES[case]
    path = _write(tmp_path, data)
    with pytest.raises(SceneError) as error:
        Scene.load(path)
    text = str(error.value)
    assert text.startswith(f"{path}: ") and message in text, text
    assert "\n" not in text and len(text) < 400


@pytest.mark.parametrize("case", BAD_FILES)
def test_query_loader_refuses_the_same_files(tmp_path, case):
    data, message = BAD_FILES[case]
    # The same bytes inside a query: its scene is embedded under "scene".
    if data.startswith(b"{") and b'"format": "mrcr-scene/1"' in data[:40]:
        query = QUERY.read_text().encode()
        data = query.replace(b'"scene": ', b'"scene": ' + data + b', "ignored": ', 1)
    path = _write(tmp_path, data)
    with pytest.raises(QueryError) as error:
        MultiRobotQuery.load(path)
    text = str(error.value)
    assert text.startswith(f"{path}: ") and "\n" not in text, text


def test_a_number_refused_inside_a_query_is_named_by_its_field_under_scene(tmp_path):
    document = json.loads(QUERY.read_text())
    text = json.dumps(document).replace('"max_jerk": ', '"max_jerk": 1e999, "x": ', 1)
    with pytest.raises(QueryError, match=r"scene\.robots\[0\]\.max_jerk: 1e999 does not fit a double"):
        MultiRobotQuery.load(_write(tmp_path, text))


def test_a_sparse_file_of_65_mib_is_refused(tmp_path):
    path = tmp_path / "huge.json"
    with open(path, "wb") as stream:
        stream.truncate(65 * 2**20)
    with pytest.raises(SceneError, match=r"huge\.json: too large \(65\.0 MiB\); at most 64 MiB"):
        Scene.load(path)


def test_unreadable_paths_are_refused(tmp_path):
    with pytest.raises(DocumentError, match=r"missing\.json: cannot be read \(No such file or directory\)"):
        read_json_document(tmp_path / "missing.json", "scene")
    with pytest.raises(DocumentError, match="cannot be read"):
        read_json_document(tmp_path, "scene")


# -- a document of another kind says what it is ---------------------------------------


KINDS = {
    "plan": {"format": "mrcr-plan/1", "scene": {"name": "s", "sha256": "0"}},
    "scene": json.loads(_scene_text()),
    "query": {"format": "mrcr-query/1", "name": "q"},
    "solution": {"format": "mrcr-solution/1", "planner": "drrt"},
    "planner preset": {"planner": "ompl-rrtconnect", "params": {"range": 0.5}},
}
WHAT_AND_HOW = {
    "plan": "a plan (mrcr-plan/1), not {expected}; pass it as PLAN, with --scene SCENE (mrcr validate, mrcr plot)",
    "scene": "a scene (mrcr-scene/1), not {expected}; pass it as SCENE, or as --scene SCENE beside a plan",
    "query": ("a motion query (mrcr-query/1), not {expected}; pass it to mrcr compare --queries, "
              "mrcr query validate or mrcr plot"),
    "solution": "a compare solution (mrcr-solution/1), not {expected}; pass it to mrcr query validate or mrcr plot",
    "planner preset": "a planner preset, not {expected}; pass it to mrcr compare --planners",
}
ARTICLES = {"scene": "a scene", "plan": "a plan", "query": "a motion query", "solution": "a compare solution",
            "planner preset": "a planner preset"}


@pytest.mark.parametrize("expected", KINDS)
@pytest.mark.parametrize("found", KINDS)
def test_a_document_of_another_kind_says_what_it_is_and_how_to_pass_it(tmp_path, found, expected):
    path = _write(tmp_path, json.dumps(KINDS[found]))
    if found == expected:
        assert read_json_document(path, expected) == KINDS[found]
        return
    with pytest.raises(DocumentError) as error:
        read_json_document(path, expected)
    assert str(error.value) == f"{path}: this is " + WHAT_AND_HOW[found].format(expected=ARTICLES[expected])


def test_an_unknown_format_tag_is_left_to_the_reader_of_the_kind(tmp_path):
    path = _write(tmp_path, json.dumps({"format": "mrcr-scene/7"}))
    assert read_json_document(path, "scene") == {"format": "mrcr-scene/7"}
    with pytest.raises(SceneError, match="format: must be 'mrcr-scene/1', got 'mrcr-scene/7'"):
        Scene.load(path)


# -- parse_json_text -----------------------------------------------------------------


def test_plain_documents_parse_as_json_does():
    text = '{"a": [1, 2.5, -0, 1e308, 1e-400, "x[{\\"]", null, true], "b": {"c": -17}}'
    assert parse_json_text(text) == json.loads(text)
    assert isinstance(parse_json_text("[7]")[0], int)


def test_nesting_of_32_levels_is_accepted_and_33_refused():
    assert parse_json_text("[" * 32 + "]" * 32) is not None
    with pytest.raises(DocumentError, match="nested 33 levels deep; at most 32"):
        parse_json_text("[" * 33 + "]" * 33)


def test_brackets_inside_strings_do_not_count_as_nesting():
    text = json.dumps({"name": "[" * 1000 + "{" * 1000, "quoted": '\\"' + "[" * 100})
    assert parse_json_text(text) == json.loads(text)


@pytest.mark.parametrize("number", ["1.7976931348623157e308", "-1.7976931348623157e308", "1" + "0" * 308,
                                    "1e-400", "4.9e-324", "1E+2", "123456789012345678901234567890"])
def test_numbers_that_fit_a_double_are_kept(number):
    assert parse_json_text(f"[{number}]") == json.loads(f"[{number}]")


@pytest.mark.parametrize("number", ["1e400", "-1e400", "1.8e308", "1E+0309", "9" * 309, "-" + "9" * 309,
                                    "9" * 400 + ".5", "NaN", "Infinity", "-Infinity"])
def test_numbers_beyond_a_double_are_refused_naming_the_field(number):
    with pytest.raises(DocumentError) as error:
        parse_json_text('{"robots": [{"start": [0, NUMBER, 0]}]}'.replace("NUMBER", number))
    text = str(error.value)
    assert text.startswith("robots[0].start[1]: ") and len(text) < 200, text


def test_a_duplicate_field_is_named_where_it_is():
    with pytest.raises(DocumentError, match=r"^objects\[1\]: field 'x' is given twice"):
        parse_json_text('{"objects": [{"x": 1}, {"x": 1, "y": 2, "x": 3}]}')


def test_odd_field_names_are_quoted_and_shortened_in_messages():
    with pytest.raises(DocumentError) as error:
        parse_json_text(json.dumps({"a\nb" + "c" * 1000: [1]}).replace("[1]", "NaN"))
    text = str(error.value)
    assert text.startswith("['a\\nbccccc") and "\n" not in text and len(text) < 200, text


def test_a_lone_surrogate_escape_is_refused_naming_the_field_and_a_pair_is_text():
    with pytest.raises(DocumentError, match=r"^objects\[0\]\.name: '\\ud800' holds a lone surrogate escape"):
        parse_json_text('{"objects": [{"name": "\\ud800"}]}')
    with pytest.raises(DocumentError, match=r"^objects\[0\]\['\\udc00'\]: '\\udc00' holds a lone surrogate"):
        parse_json_text('{"objects": [{"\\udc00": 1}]}')
    assert parse_json_text('["\\ud83d\\ude00", "\\\\ud800"]') == ["\U0001f600", "\\ud800"]
