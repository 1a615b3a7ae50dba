"""Fuzzing the readers through the command line: whatever the bytes of a scene,
plan, query or compare solution file, ``mrcr`` answers with exit 0 or 2 and a message, never a
traceback or exit 1, and quickly.

Inputs are random bytes, random JSON-like documents and mutations of valid
bundled files (a value changed to another type or to an extreme number, a field
deleted or added, deep nesting, a broken encoding). The default run tries a few
hundred inputs; ``pytest -m slow tests/test_fuzz_readers.py`` tries many more.
"""

from __future__ import annotations

import json
import math
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrcr_ompl.cli import main
from tests.helpers import ROOT

SCENE = ROOT / "scenes" / "special" / "blocked-pair.json"
QUERY = ROOT / "scenes" / "queries" / "enter-leave" / "enter-leave-k2-s0.json"


def _profile(examples: int) -> settings:
    # No example database: nothing is written into the repository.
    return settings(max_examples=examples, deadline=timedelta(seconds=5), database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


QUICK, LONG = _profile(150), _profile(3000)


# -- the inputs --------------------------------------------------------------------------

EXTREME_NUMBERS = [0, -0.0, 1, -1, 1e-308, 5e-324, 1e308, -1e308, 1.7976931348623157e308, 2**32, 2**53 + 1,
                   2**63, 2**70, 10**400, math.nan, math.inf, -math.inf, 1e-3, 999.9999, 1000.0001, 3600.5]

json_scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.sampled_from(EXTREME_NUMBERS),
                         st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=30))
json_values = st.recursive(json_scalars, lambda children: st.one_of(
    st.lists(children, max_size=5), st.dictionaries(st.text(max_size=10), children, max_size=5)), max_leaves=30)


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    """Every location in a parsed document, the document itself first."""
    found = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            found += _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            found += _paths(item, (*prefix, index))
    return found


def _get(document: Any, path: tuple) -> Any:
    for part in path:
        document = document[part]
    return document


def _replace(document: Any, path: tuple, value: Any) -> Any:
    """A copy of ``document`` with ``value`` at ``path``."""
    if not path:
        return value
    copy = list(document) if isinstance(document, list) else dict(document)
    copy[path[0]] = _replace(document[path[0]], path[1:], value)
    return copy


def _delete(document: Any, path: tuple) -> Any:
    """A copy of ``document`` without the item at ``path`` (not the document itself)."""
    copy = list(document) if isinstance(document, list) else dict(document)
    if len(path) == 1:
        del copy[path[0]]
    else:
        copy[path[0]] = _delete(document[path[0]], path[1:])
    return copy


@st.composite
def mutated_documents(draw: st.DrawFn, original: Any) -> bytes:
    """A valid document with a few mutations, as the bytes of a file."""
    document = original
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_paths(document)))
        old = _get(document, path)
        action = draw(st.sampled_from(["value", "extreme", "delete", "add", "nest", "grow"]))
        if action == "delete" and path:
            document = _delete(document, path)
            continue
        new = old
        if action == "value":
            new = draw(json_values)
        elif action == "extreme":
            new = draw(st.sampled_from(EXTREME_NUMBERS))
        elif action == "add" and isinstance(old, dict):
            new = {**old, draw(st.text(max_size=8)): draw(json_values)}
        elif action == "add" and isinstance(old, list):
            new = [*old, draw(json_values)]
        elif action == "nest":
            depth = draw(st.sampled_from([5, 31, 33, 200]))
            new = json.loads("[" * depth + "0" + "]" * depth)
        elif action == "grow" and isinstance(old, list) and 0 < len(old) < 10:
            # Many copies of a list's items: the limits on robots and objects.
            new = old * draw(st.sampled_from([2, 40, 600]))
        document = _replace(document, path, new)
    data = json.dumps(document, indent=draw(st.sampled_from([None, 1]))).encode()
    return draw(st.one_of(st.just(data), broken_bytes(data)))


@st.composite
def broken_bytes(draw: st.DrawFn, data: bytes) -> bytes:
    """The bytes of a file broken the ways files get broken."""
    position = draw(st.integers(0, len(data)))
    kind = draw(st.sampled_from(["nul", "byte", "truncate", "utf-16", "bom", "deep", "huge-number"]))
    if kind == "nul":
        return data[:position] + b"\x00" + data[position:]
    if kind == "byte":
        return data[:position] + bytes([draw(st.integers(0, 255))]) + data[position + 1:]
    if kind == "truncate":
        return data[:position]
    if kind == "utf-16":
        return data.decode().encode(draw(st.sampled_from(["utf-16", "utf-16-le", "utf-32"])))
    if kind == "bom":
        return b"\xef\xbb\xbf" + data
    if kind == "deep":
        return b"[" * draw(st.sampled_from([33, 100_000])) + data
    number = draw(st.sampled_from([b"1e400", b"-1e999", b"9" * 400, b"9" * 5000, b"NaN", b"-Infinity"]))
    colon = data.find(b": ", position)
    return data if colon < 0 else data[:colon + 2] + number + b"," + data[colon + 2:]


def any_input(original: Any) -> st.SearchStrategy[bytes]:
    """Random bytes, random JSON-like documents, or a mutation of ``original``."""
    return st.one_of(
        st.binary(max_size=600),
        json_values.map(lambda value: json.dumps(value).encode()),
        mutated_documents(original),
    )


# -- the checks -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def plan_document(workdir) -> Any:
    """A valid plan of the bundled scene, as parsed JSON."""
    path = workdir / "valid-plan.json"
    result = CliRunner().invoke(main, ["plan", str(SCENE), "-o", str(path), "--task", "greedy", "--no-refine"])
    assert result.exit_code == 0, result.output
    return json.loads(path.read_text())


def _run(arguments: list[str]) -> None:
    result = CliRunner().invoke(main, arguments)
    assert result.exit_code in (0, 2), (result.exit_code, result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output and "internal error" not in result.output, result.output
    if result.exit_code == 2:
        assert result.output.startswith("mrcr: "), result.output


def _check_scene(workdir: Path, data: bytes) -> None:
    path = workdir / "scene.json"
    path.write_bytes(data)
    _run(["scene", "validate", str(path)])


def _check_plan(workdir: Path, data: bytes) -> None:
    path = workdir / "plan.json"
    path.write_bytes(data)
    _run(["validate", str(path), "--scene", str(SCENE)])


def _check_query(workdir: Path, data: bytes) -> None:
    path = workdir / "query.json"
    path.write_bytes(data)
    # An unknown planner: compare reads the query, then stops with exit 2 before any run.
    _run(["compare", "--scenes", str(path), "--planners", "no-such-planner", "--db", str(workdir / "out.db")])
    assert not (workdir / "out.db").exists()


def _check_solution(workdir: Path, data: bytes) -> None:
    path = workdir / "solution.json"
    path.write_bytes(data)
    _run(["query", "validate", str(path)])


SCENE_DOCUMENT = json.loads(SCENE.read_text())
QUERY_DOCUMENT = json.loads(QUERY.read_text())
#: A compare solution of the bundled query, well formed (straight from starts to
#: goals in 10 s, so its check may fail, with exit 2).
SOLUTION_DOCUMENT = {
    "format": "mrcr-solution/1", "query": QUERY_DOCUMENT, "planner": "drrt", "builtin": "drrt", "run": 0,
    "seed": 0, "planning_time": 0.5, "path_length": 4.0, "makespan": 10.0,
    "trajectory": {"t": [0.0, 10.0], "robots": {
        robot["name"]: {"x": [robot["start"][0], robot["goal"][0]], "y": [robot["start"][1], robot["goal"][1]]}
        for robot in QUERY_DOCUMENT["robots"]}}}


@QUICK
@given(data=any_input(SCENE_DOCUMENT))
def test_scene_validate_answers_every_input_with_exit_0_or_2(workdir, data):
    _check_scene(workdir, data)


@QUICK
@given(data=any_input(QUERY_DOCUMENT))
def test_the_query_reader_answers_every_input_with_exit_2(workdir, data):
    _check_query(workdir, data)


@QUICK
@given(data=any_input(SOLUTION_DOCUMENT))
def test_query_validate_answers_every_solution_input_with_exit_0_or_2(workdir, data):
    _check_solution(workdir, data)


@QUICK
@given(data=st.data())
def test_validate_answers_every_plan_input_with_exit_0_or_2(workdir, plan_document, data):
    _check_plan(workdir, data.draw(any_input(plan_document)))


@pytest.mark.slow
@LONG
@given(data=any_input(SCENE_DOCUMENT))
def test_scene_validate_answers_every_input_long(workdir, data):
    _check_scene(workdir, data)


@pytest.mark.slow
@LONG
@given(data=any_input(QUERY_DOCUMENT))
def test_the_query_reader_answers_every_input_long(workdir, data):
    _check_query(workdir, data)


@pytest.mark.slow
@LONG
@given(data=st.data())
def test_validate_answers_every_plan_input_long(workdir, plan_document, data):
    _check_plan(workdir, data.draw(any_input(plan_document)))


@pytest.mark.slow
@LONG
@given(data=any_input(SOLUTION_DOCUMENT))
def test_query_validate_answers_every_solution_input_long(workdir, data):
    _check_solution(workdir, data)
