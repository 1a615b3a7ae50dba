"""The scene model: the committed schema is current, files round-trip, errors name fields."""

from __future__ import annotations

import json
import os

import jsonschema
import pytest

from mrcr_ompl.scene import Scene, SceneError, scene_json_schema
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
