"""The project's JSON documents on disk: written whole or not at all, and read
back with one-line errors that name the field.

Every file the software writes (scenes, plans, queries, databases, logs) goes
through :func:`write_text_atomically` or :func:`move_into_place`, so a reader
sees the old file or the whole new one, never a part, even if the writer is
killed. Readers validate with pydantic and report its errors through
:func:`describe_validation_error`, in the form ``objects[3].x: <reason>``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import ValidationError


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a
    rename, so readers see the old file or the whole new one, never a part."""
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(descriptor, "w") as stream:
            stream.write(text)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    move_into_place(Path(temporary), path)


def move_into_place(temporary: Path, path: Path) -> None:
    """Rename a finished temporary file (made by ``tempfile.mkstemp`` in the same
    folder) onto ``path`` atomically, with the mode a plain ``open()`` would give;
    the temporary file is removed if that fails."""
    try:
        # mkstemp makes the file private.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def format_location(location: tuple[Any, ...]) -> str:
    """A pydantic error location as a field path: ``("objects", 3, "x")`` is
    ``objects[3].x``."""
    text = ""
    for part in location:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + str(part)
    return text


def describe_validation_error(error: ValidationError, formats: Mapping[str, str] | None = None) -> str:
    """Every problem of a pydantic validation as ``field: reason``, joined by ``; ``.

    Parameters
    ----------
    error
        What pydantic raised.
    formats
        Field path -> the format tag that field must hold (e.g. ``{"format":
        "mrcr-scene/1"}``), so a wrong tag reads ``format: must be
        'mrcr-scene/1', got ...`` rather than pydantic's literal message.
    """
    formats = formats or {}
    lines = []
    for item in error.errors():
        location = format_location(item["loc"])
        message = item["msg"]
        if item["type"] == "extra_forbidden":
            message = "unknown field"
        elif item["type"] == "missing":
            message = "missing field"
        elif item["type"] == "literal_error" and location in formats:
            message = f"must be {formats[location]!r}, got {item.get('input')!r}"
        else:
            message = message.removeprefix("Value error, ")
        lines.append(f"{location}: {message}" if location else message)
    return "; ".join(lines)
