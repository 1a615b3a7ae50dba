"""The scenes, motion queries and planner presets that ship with the package.

An installed package carries them as package data in ``mrcr_ompl/_data/``
(``scenes/`` and ``planners/`` of the source tree, copied there when the wheel
is built); a source checkout or an editable install reads the source tree's own
``scenes/`` and ``planners/`` folders. Either way they are found by name, from
any working directory:

>>> from mrcr_ompl.bundled import scene_names, scene_path
>>> "blocked-pair" in scene_names()
True
>>> scene_path("blocked-pair").name
'blocked-pair.json'

A scene's name is its file name without ``.json`` (which is also the ``name``
inside the file); ``folder/name`` (e.g. ``special/blocked-pair``, or the
source tree's path ``scenes/special/blocked-pair.json``) names the same file.
Query files (``scenes/queries/``) are motion queries for ``mrcr compare``, not
scenes: :func:`query_paths` lists them.
"""

from __future__ import annotations

import functools
from pathlib import Path

from mrcr_ompl.errors import UnknownName

_PACKAGE = Path(__file__).resolve().parent
#: The folder query files live in, below the scenes' folder.
QUERIES_FOLDER = "queries"


def data_folder(kind: str) -> Path:
    """The folder of the bundled ``"scenes"`` or ``"planners"``.

    Raises
    ------
    FileNotFoundError
        When neither the installed package data nor a source tree has it (a
        broken installation).
    """
    for folder in (_PACKAGE / "_data" / kind, _PACKAGE.parent / kind):
        if folder.is_dir():
            return folder
    raise FileNotFoundError(f"the bundled {kind} are missing: neither {_PACKAGE / '_data' / kind} nor "
                            f"{_PACKAGE.parent / kind} exists (reinstall mrcr-ompl)")


@functools.cache
def _scene_files() -> dict[str, Path]:
    root = data_folder("scenes")
    return {path.stem: path for path in sorted(root.rglob("*.json"))
            if path.relative_to(root).parts[0] != QUERIES_FOLDER}


def scene_names() -> list[str]:
    """Names of the bundled scenes, sorted."""
    return sorted(_scene_files())


def scene_folder(name: str) -> str:
    """The suite a bundled scene belongs to (``exp1``, ``exp2``, ``special``, ...)."""
    return scene_folder_of(scene_path(name))


def scene_path(name: str) -> Path:
    """The file of the bundled scene ``name`` (``clutter-k2-n9-s0`` or
    ``exp1/clutter-k2-n9-s0``; a trailing ``.json`` is allowed).

    Raises
    ------
    mrcr_ompl.errors.UnknownName
        Listing the bundled scenes (a ValueError and a KeyError).
    """
    files = _scene_files()
    stem = name.removesuffix(".json")
    folder, _, short = stem.rpartition("/")
    path = files.get(short)
    # A folder names the suite; a longer one (scenes/exp1/...) is read by its end.
    if path is None or (folder and not ("/" + folder).endswith("/" + scene_folder_of(path))):
        raise UnknownName("scene", name, scene_names(), "the bundled")
    return path


def scene_folder_of(path: Path) -> str:
    """The suite folder of a bundled scene file, relative to the scenes' folder."""
    return path.parent.relative_to(data_folder("scenes")).as_posix()


def query_paths() -> list[Path]:
    """The bundled motion query files (``mrcr-query/1``), sorted."""
    return sorted((data_folder("scenes") / QUERIES_FOLDER).rglob("*.json"))


@functools.cache
def _preset_files() -> dict[str, Path]:
    return {path.stem: path for path in sorted(data_folder("planners").glob("*.json"))}


def preset_names() -> list[str]:
    """Names of the bundled planner presets, sorted."""
    return sorted(_preset_files())


def preset_path(name: str) -> Path:
    """The file of the bundled planner preset ``name`` (``rrtconnect-short-range``,
    also as ``planners/rrtconnect-short-range.json``).

    Raises
    ------
    mrcr_ompl.errors.UnknownName
        Listing the bundled presets.
    """
    stem = name.removesuffix(".json")
    if stem.startswith("planners/"):
        stem = stem.removeprefix("planners/")
    path = _preset_files().get(stem)
    if path is None:
        raise UnknownName("planner preset", name, preset_names(), "the bundled")
    return path
