"""The package installs anywhere: bundled scenes and presets ship as package data,
one version number, the license and citation files."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from click.testing import CliRunner

import mrcr_ompl
from mrcr_ompl import Scene, bundled
from mrcr_ompl.cli import main
from mrcr_ompl.coupled.presets import resolve_planner
from tests.helpers import ROOT

SOURCE_DATA = sorted(path.relative_to(ROOT).as_posix()
                     for folder in ("scenes", "planners") for path in (ROOT / folder).rglob("*.json"))


#: What a build reads from the source tree.
BUILD_INPUTS = ("mrcr_ompl", "scenes", "planners", "setup.py", "pyproject.toml", "MANIFEST.in", "README.md",
                "LICENSE", "CHANGELOG.md", "CITATION.cff", "constraints.txt")


def _source_copy(folder: Path) -> Path:
    """A copy of what a build reads, so that building writes nothing into the repository."""
    for name in BUILD_INPUTS:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, folder / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(source, folder / name)
    return folder


def test_build_copies_every_scene_and_preset_into_the_package(tmp_path):
    # setup.py's build_py step, as a wheel build runs it (offline, with the
    # setuptools already installed).
    source = _source_copy(tmp_path / "source")
    subprocess.run([sys.executable, "setup.py", "-q", "build_py", "--build-lib", str(tmp_path / "lib")], cwd=source,
                   check=True, capture_output=True, timeout=120)
    data = tmp_path / "lib" / "mrcr_ompl" / "_data"
    shipped = sorted(path.relative_to(data).as_posix() for path in data.rglob("*.json"))
    assert shipped == SOURCE_DATA and len(shipped) > 100
    assert (data / "scenes" / "special" / "blocked-pair.json").read_bytes() == \
        (ROOT / "scenes" / "special" / "blocked-pair.json").read_bytes()
    assert (tmp_path / "lib" / "mrcr_ompl" / "py.typed").exists()


def test_wheel_lists_the_data_license_and_version(tmp_path):
    """A real wheel build (pip, isolated): needs the package index or pip's cache."""
    source = _source_copy(tmp_path / "source")
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(source)],
                           capture_output=True, text=True, timeout=300)
    if built.returncode != 0 and re.search(r"(?i)connection|network|resolve|no matching distribution", built.stderr):
        pytest.skip(f"no package index to fetch the build backend from: {built.stderr.strip().splitlines()[-1]}")
    assert built.returncode == 0, built.stderr
    wheel = next(tmp_path.glob("mrcr_ompl-*.whl"))
    assert wheel.name.startswith(f"mrcr_ompl-{mrcr_ompl.__version__}-py3-none-any")
    names = zipfile.ZipFile(wheel).namelist()
    shipped = sorted(name.removeprefix("mrcr_ompl/_data/") for name in names if name.startswith("mrcr_ompl/_data/"))
    assert shipped == SOURCE_DATA
    assert any(name.endswith("licenses/LICENSE") for name in names)
    assert "mrcr_ompl/py.typed" in names and not any(name.startswith(("tests/", "tools/")) for name in names)


def test_one_version_number():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and project["project"]["dynamic"] == ["version"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "mrcr_ompl.__version__"}
    citation = (ROOT / "CITATION.cff").read_text()
    assert f'version: "{mrcr_ompl.__version__}"' in citation
    assert f"## [{mrcr_ompl.__version__}]" in (ROOT / "CHANGELOG.md").read_text()


def test_license_is_the_bsd_3_clause_license_pyproject_names():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert project["project"]["license"] == {"text": "BSD-3-Clause"}
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License") and "Neither the name of the copyright holder" in text


def test_citation_names_the_package_and_the_paper_it_implements():
    text = (ROOT / "CITATION.cff").read_text()
    assert text.startswith("cff-version: 1.2.0") and "title: mrcr-ompl" in text
    assert "Computing High-Quality Clutter Removal Solutions for Multiple Robots" in text
    for author in ("Tang", "Han", "Yu"):
        assert f"family-names: {author}" in text


def test_bundled_scenes_are_found_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert len(bundled.scene_names()) == len([p for p in SOURCE_DATA if "/queries/" not in p and "scenes/" in p])
    scene = Scene.bundled("blocked-pair")
    assert scene.name == "blocked-pair"
    assert Scene.bundled("special/blocked-pair") == scene == Scene.bundled("scenes/special/blocked-pair.json")
    assert len(bundled.query_paths()) == 45
    with pytest.raises(KeyError, match=r"no scene named 'exp2/blocked-pair' \(the bundled scenes: blocked-pair"):
        Scene.bundled("exp2/blocked-pair")


def test_scene_list_and_get_write_the_shipped_file(tmp_path):
    runner = CliRunner()
    listed = runner.invoke(main, ["scene", "list"])
    assert listed.exit_code == 0
    rows = [line.split("\t") for line in listed.output.splitlines()]
    assert len(rows) == len(bundled.scene_names())
    assert ["clutter-k2-n9-s0", "exp1", "2 robots", "9 objects"] in rows
    target = tmp_path / "scene.json"
    fetched = runner.invoke(main, ["scene", "get", "clutter-k2-n9-s0", "-o", str(target)])
    assert fetched.exit_code == 0, fetched.output
    assert target.read_bytes() == (ROOT / "scenes" / "exp1" / "clutter-k2-n9-s0.json").read_bytes()


def test_scene_get_of_an_unknown_name_exits_2_listing_the_scenes(tmp_path):
    result = CliRunner().invoke(main, ["scene", "get", "clutter-k9", "-o", str(tmp_path / "s.json")])
    assert result.exit_code == 2 and "no scene named 'clutter-k9' (the bundled scenes: blocked-pair" in result.output
    assert list(tmp_path.iterdir()) == []


def test_plan_takes_a_bundled_scene_name_where_no_file_is(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["plan", "blocked-pair", "-o", "plan.json", "--no-refine"])
    assert result.exit_code == 0, result.output
    checked = CliRunner().invoke(main, ["validate", "plan.json", "--scene", "scenes/special/blocked-pair.json"])
    assert checked.exit_code == 0 and "valid" in checked.output


def test_presets_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("rrtconnect-short-range", "planners/rrtconnect-short-range.json"):
        choice = resolve_planner(name)
        assert (choice.label, choice.planner, dict(choice.params)) == ("rrtconnect-short-range", "ompl-rrtconnect",
                                                                       {"range": 0.5})
    # A file of that path wins over the bundled preset.
    Path("planners").mkdir()
    Path("planners/rrtconnect-short-range.json").write_text(
        '{"planner": "ompl-rrtconnect", "name": "mine", "params": {"range": 0.25}}')
    assert resolve_planner("planners/rrtconnect-short-range.json").label == "mine"


def test_constraints_pin_every_dependency_and_extra_once():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = [line for line in (ROOT / "constraints.txt").read_text().splitlines() if line and not line.startswith("#")]
    names = [re.fullmatch(r"([A-Za-z0-9_.\-]+)==[\w.+\-]+", pin).group(1).lower().replace("_", "-") for pin in pins]
    assert len(names) == len(set(names)) and "mrcr-ompl" not in names
    required = list(project["dependencies"]) + [requirement for extra in project["optional-dependencies"].values()
                                                 for requirement in extra]
    for requirement in required:
        name = re.match(r"[A-Za-z0-9_.\-]+", requirement).group(0).lower().replace("_", "-")
        assert name == "mrcr-ompl" or name in names, f"{requirement} is not pinned in constraints.txt"
