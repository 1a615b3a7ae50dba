"""Regenerate constraints.txt: exactly what the package and all its extras install.

Makes a fresh virtual environment, installs the package (not editable) with
every extra pyproject.toml declares, and writes that environment's
``pip freeze`` without the package itself. Run it after adding or changing a
dependency or an extra, then run the tests in that environment::

    python3.11 tools/make_constraints.py            # keep the pins already tested
    python3.11 tools/make_constraints.py --upgrade  # newest versions the bounds allow

With the current constraints.txt as constraints (the default), pins already
there stay as they are and only new packages get the newest version; a package
no longer installed drops out.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONSTRAINTS = ROOT / "constraints.txt"
PACKAGE = "mrcr-ompl"


def _header(extras: list[str]) -> str:
    return (f"# What mrcr-ompl and all its extras ({', '.join(extras)}) install, as tested: the\n"
            f"# pip freeze of a fresh environment after 'pip install -c constraints.txt .[{','.join(extras)}]'\n"
            f"# on CPython {sys.version_info.major}.{sys.version_info.minor} (tools/make_constraints.py). "
            "The library itself\n# gives only lower bounds (pyproject.toml).\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--upgrade", action="store_true", help="Ignore the current pins: newest allowed versions.")
    arguments = parser.parse_args()
    extras = sorted(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
    with tempfile.TemporaryDirectory() as folder:
        python = Path(folder) / "venv" / "bin" / "python"
        subprocess.run([sys.executable, "-m", "venv", str(python.parent.parent)], check=True)
        install = [str(python), "-m", "pip", "install", "-q"]
        if not arguments.upgrade:
            install += ["-c", str(CONSTRAINTS)]
        subprocess.run([*install, f"{ROOT}[{','.join(extras)}]"], check=True)
        frozen = subprocess.run([str(python), "-m", "pip", "freeze", "--exclude", PACKAGE], check=True,
                                capture_output=True, text=True).stdout
    lines = sorted((line for line in frozen.splitlines() if line and not line.startswith("-e")),
                   key=lambda line: line.partition("==")[0].lower())
    temporary = CONSTRAINTS.with_suffix(".txt.tmp")
    temporary.write_text(_header(extras) + "\n".join(lines) + "\n")
    os.replace(temporary, CONSTRAINTS)
    print(f"{CONSTRAINTS}: {len(lines)} packages for extras {', '.join(extras)}")


if __name__ == "__main__":
    main()
