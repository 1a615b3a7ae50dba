"""Show that a change left planning behaviour alone: the same plans before and after.

Plans every bundled scene under ``scenes/special`` and three of ``scenes/exp1``
with the task planners greedy and dp and the motion planners vg and vg-rvo, once
with the code of a base revision and once with the working tree, each through
``mrcr plan --deterministic`` in its own process (execution in the loop stopped
by its plan count, not its clock, so that a faster executor judges the same
plans), and compares the two plan files field by field.
Only ``planning_time`` (wall-clock) may differ. Prints a table and exits 1 on any
other difference::

    python tools/check_plans_unchanged.py --base HEAD~5
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from table import print_table  # noqa: E402

SCENES = sorted((ROOT / "scenes" / "special").glob("*.json")) + [
    ROOT / "scenes" / "exp1" / name
    for name in ("clutter-k2-n7-s2.json", "clutter-k2-n9-s0.json", "scattered-k2-n11-s1.json")
]
TASKS = ("greedy", "dp")
MOTIONS = ("vg", "vg-rvo")

#: Fields that measure the machine, not the plan.
WALL_CLOCK_FIELDS = ("planning_time",)

#: Runs the ``mrcr`` entry point of whichever ``mrcr_ompl`` comes first on sys.path.
CLI = "import sys; sys.path.insert(0, sys.argv.pop(1)); from mrcr_ompl.cli import main; main()"


def export_revision(revision: str, folder: Path) -> Path:
    """Unpack ``revision``'s package into ``folder`` (git archive, no checkout)."""
    archive = folder / "base.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), revision, "mrcr_ompl"],
                   check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(folder / "base", filter="data")
    return folder / "base"


def plan_with(code_root: Path, scene: Path, task: str, motion: str, output: Path) -> str:
    """Run ``mrcr plan`` with the package found at ``code_root``; returns the error text, or ''."""
    command = [sys.executable, "-c", CLI, str(code_root), "plan", str(scene), "-o", str(output),
               "--task", task, "--motion", motion, "--deterministic"]
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=output.parent)
    return "" if done.returncode == 0 else f"exit {done.returncode}: {done.stderr.strip()[-200:]}"


def differences(before: dict, after: dict, prefix: str = "") -> list[str]:
    """Paths of the JSON values that differ, wall-clock fields left out."""
    if isinstance(before, dict) and isinstance(after, dict):
        found = []
        for key in sorted(set(before) | set(after)):
            if not prefix and key in WALL_CLOCK_FIELDS:
                continue
            if key not in before or key not in after:
                found.append(f"{prefix}{key} (only in {'after' if key not in before else 'before'})")
            else:
                found += differences(before[key], after[key], f"{prefix}{key}.")
        return found
    return [] if before == after else [prefix.rstrip(".")]


def without_wall_clock(plan: dict) -> str:
    """The plan as JSON text, fields in file order, the wall-clock fields left out."""
    return json.dumps({key: value for key, value in plan.items() if key not in WALL_CLOCK_FIELDS})


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="The revision to compare the working tree against.")
    parser.add_argument("--jobs", type=int, default=2, help="Plans at a time.")
    arguments = parser.parse_args()
    cases = list(itertools.product(SCENES, TASKS, MOTIONS))
    with tempfile.TemporaryDirectory(prefix="plans-unchanged-") as scratch:
        folder = Path(scratch)
        roots = {"before": export_revision(arguments.base, folder), "after": ROOT}
        for side in roots:
            (folder / side).mkdir(exist_ok=True)

        def run(case: tuple[Path, str, str]) -> list[str]:
            scene, task, motion = case
            name = f"{scene.stem}-{task}-{motion}.json"
            outputs = {side: folder / side / name for side in roots}
            errors = {side: plan_with(roots[side], scene, task, motion, outputs[side]) for side in roots}
            if any(errors.values()):
                if errors["before"] == errors["after"]:
                    return [scene.stem, task, motion, "same failure", errors["after"][:60]]
                return [scene.stem, task, motion, "DIFFERENT", f"before: {errors['before'][:40]} after: "
                                                               f"{errors['after'][:40]}"]
            plans = {side: json.loads(path.read_text()) for side, path in outputs.items()}
            found = differences(plans["before"], plans["after"])
            if not found and without_wall_clock(plans["before"]) != without_wall_clock(plans["after"]):
                found = ["the order of fields"]
            verdict = "identical" if not found else "DIFFERENT"
            return [scene.stem, task, motion, verdict, ", ".join(found[:4]) or f"makespan {plans['after']['makespan']}"]

        with ThreadPoolExecutor(arguments.jobs) as pool:
            rows = list(pool.map(run, cases))
    print_table(f"Plans of {arguments.base} against the working tree",
                ["scene", "task", "motion", "plans", "detail"], rows)
    changed = [row for row in rows if row[3] == "DIFFERENT"]
    print(f"{len(rows) - len(changed)} of {len(rows)} plans identical apart from {', '.join(WALL_CLOCK_FIELDS)}")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
