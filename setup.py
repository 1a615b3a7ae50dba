"""Build step that ships the bundled scenes and planner presets inside the package.

The source tree keeps them in ``scenes/`` and ``planners/`` at the top (tests,
tools and documents name those paths); a built wheel carries copies in
``mrcr_ompl/_data/``, where :mod:`mrcr_ompl.bundled` looks first. An editable
install needs no copy: it reads the source tree's folders. Everything else is
in pyproject.toml.
"""

from __future__ import annotations

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
#: Top-level folders copied into the package, as mrcr_ompl/_data/<folder>/.
BUNDLED_FOLDERS = ("scenes", "planners")


class BuildPyWithBundledData(build_py):
    """build_py that also copies the bundled JSON files into the built package."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:
            return
        for source in self._bundled_files():
            target = Path(self.build_lib, "mrcr_ompl", "_data", source.relative_to(ROOT))
            self.mkpath(str(target.parent))
            self.copy_file(str(source), str(target), preserve_mode=False)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = list(super().get_outputs(include_bytecode))
        if not self.editable_mode:
            outputs += [str(Path(self.build_lib, "mrcr_ompl", "_data", source.relative_to(ROOT)))
                        for source in self._bundled_files()]
        return outputs

    @staticmethod
    def _bundled_files() -> list[Path]:
        return sorted(path for folder in BUNDLED_FOLDERS for path in (ROOT / folder).rglob("*.json"))


setup(cmdclass={"build_py": BuildPyWithBundledData})
