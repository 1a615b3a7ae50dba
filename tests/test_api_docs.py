"""docs/api.md runs as written: every code block, in order, from an empty folder,
and the names it documents are exactly the ones mrcr_ompl exports."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys

import pytest

import mrcr_ompl
from tests.helpers import ROOT

API_DOC = ROOT / "docs" / "api.md"
BLOCKS = re.findall(r"```python\n(.*?)```", API_DOC.read_text(), re.S)


def _is_figure_block(block: str) -> bool:
    return "from mrcr_ompl.plot import" in block


def _run(blocks: list[str], folder, monkeypatch) -> dict:
    monkeypatch.chdir(folder)
    namespace: dict = {"__name__": "api_doc"}
    for number, block in enumerate(blocks):
        exec(compile(block, f"docs/api.md block {number + 1}", "exec"), namespace)
    return namespace


def test_api_doc_blocks_run_and_do_what_they_say(tmp_path, monkeypatch, capsys):
    namespace = _run([block for block in BLOCKS if not _is_figure_block(block)], tmp_path, monkeypatch)
    scene, plan = namespace["scene"], namespace["plan"]
    assert namespace["validate_plan"](plan, scene).valid
    assert (tmp_path / "plan.json").exists() and namespace["same"].scene_name == "blocked-pair"
    # The TAMP block's search ends in a finished world; the oracle block's next world is still there.
    assert namespace["world"].finished and namespace["world2"].present == {"o2"}
    assert namespace["done"].finished and namespace["done"].makespan > 0
    assert sorted(o for _, o in namespace["decisions"]) == sorted(o.name for o in scene.objects)
    out = capsys.readouterr()
    assert "2 time_limit: must be a finite number" in out.out
    assert "failed with exit code 2: task: unknown task planner 'no-such-planner'" in out.err
    assert "no robot named 'r9' (the scene's robots: r1, r2)" in out.out
    assert "False True" in out.out and "['o1']" in out.out


def test_api_doc_names_are_the_exports():
    text = API_DOC.read_text()
    table = text[:text.index("\n## ")]
    documented = set()
    for row in re.findall(r"^\| (.+?) \|", table, re.M):
        documented |= {re.match(r"\w+", name).group(0) for name in re.findall(r"`([^`]+)`", row)}
    documented.discard("name")
    assert documented == set(mrcr_ompl.__all__)
    for name in mrcr_ompl.__all__:
        value = getattr(mrcr_ompl, name)
        if inspect.isclass(value) or inspect.isfunction(value):
            assert value.__doc__ and len(value.__doc__.strip()) > 20, name


def test_every_export_has_a_numpy_style_docstring_where_it_takes_arguments():
    for name in ("plan_scene", "plan_decisions", "validate_plan"):
        doc = getattr(mrcr_ompl, name).__doc__
        assert "Parameters\n    ----------" in doc and ("Returns" in doc or "Raises" in doc), name
    assert "Parameters" in mrcr_ompl.CostOracle.__doc__ and "Raises" in mrcr_ompl.CostOracle.apply.__doc__


def test_figure_block_draws_into_the_callers_axes(tmp_path, monkeypatch):
    _run(BLOCKS, tmp_path, monkeypatch)
    assert (tmp_path / "my-figure.png").stat().st_size > 0


def test_importing_the_package_loads_nothing_heavy():
    code = ("import sys, mrcr_ompl; heavy = [m for m in ('numpy', 'pydantic', 'shapely', 'matplotlib', 'ompl') "
            "if m in sys.modules]; print(heavy)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert result.stdout.strip() == "[]"


def test_exports_resolve_lazily_and_the_deprecated_motion_keyword_warns():
    assert set(dir(mrcr_ompl)) >= set(mrcr_ompl.__all__)
    with pytest.raises(AttributeError, match="no attribute 'plan_everything'"):
        mrcr_ompl.plan_everything  # noqa: B018
    scene = mrcr_ompl.Scene.bundled("blocked-pair")
    with pytest.warns(DeprecationWarning):
        mrcr_ompl.CostOracle(scene, motion="vg")
