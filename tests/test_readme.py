"""The README's oracle example runs as written."""

from __future__ import annotations

import re

from tests.helpers import ROOT


def test_readme_starts_with_exactly_two_commands():
    text = (ROOT / "README.md").read_text()
    first_block = re.search(r"```bash\n(.*?)```", text, re.S).group(1).strip().splitlines()
    assert len(first_block) == 2
    assert text.index("```bash") < text.index("\n## ")


def test_readme_oracle_example_runs_from_any_folder(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    example = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(example, "README.md", "exec"), namespace)
    assert namespace["oracle"].accessible_objects("r1", namespace["world"]) == ["o1"]
    assert namespace["times"][-1] > 0 and namespace["world2"].present == {"o2"}
    assert list(tmp_path.iterdir()) == []


def test_readme_tamp_example_runs_and_reuses_its_cache(tmp_path, monkeypatch, capsys):
    text = (ROOT / "README.md").read_text()
    section = text[text.index("### From TAMP code"):]
    example = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    example = example.replace('"scenes/special/', f'"{ROOT}/scenes/special/')
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        exec(compile(example, "README.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("True ")
    assert float(lines[0].split()[1]) >= float(lines[1]) > 0
    assert lines[2].startswith("0 ") and int(lines[5].split()[0]) > 0
    assert (tmp_path / "oracle.db").exists()


def test_readme_pipeline_example_plans_and_saves_a_valid_plan(tmp_path, monkeypatch):
    from mrcr_ompl.validate import validate_plan_file

    text = (ROOT / "README.md").read_text()
    example = next(block for block in re.findall(r"```python\n(.*?)```", text, re.S) if "plan_scene" in block)
    example = example.replace('"scenes/special/', f'"{ROOT}/scenes/special/')
    monkeypatch.chdir(tmp_path)
    exec(compile(example, "README.md", "exec"), {})
    report = validate_plan_file(tmp_path / "plan.json", ROOT / "scenes" / "special" / "blocked-pair.json")
    assert report.valid, report.summary()


def test_readme_motion_query_example_solves_and_saves_a_query(tmp_path, monkeypatch, capsys):
    from mrcr_ompl.coupled.query import MultiRobotQuery

    text = (ROOT / "README.md").read_text()
    section = text[text.index("### Motion queries, from Python"):]
    example = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    example = example.replace('"scenes/special/', f'"{ROOT}/scenes/special/')
    monkeypatch.chdir(tmp_path)
    exec(compile(example, "README.md", "exec"), {})
    status, makespan, unit = capsys.readouterr().out.split()
    assert status == "solved" and float(makespan) > 0 and unit == "s"
    saved = MultiRobotQuery.load(tmp_path / "at-5s.json")
    assert saved.name == "at-5s" and saved.robots >= 1
