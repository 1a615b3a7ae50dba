"""The project's JSON documents on disk: read safely, written whole or not at
all, with one-line errors that name the field.

Every JSON file the software reads (scenes, plans, queries, planner presets)
goes through :func:`read_json_document`, which refuses, with a one-line
:class:`DocumentError`, anything that is not a plain JSON document of a sane
size: files over 64 MiB, text that is not UTF-8 (a byte-order mark, UTF-16, a
NUL byte), nesting deeper than 32 levels, numbers that are not finite or do
not fit a double, a field given twice, a lone surrogate escape, and a document
of another kind (a plan where a scene belongs says so and how to pass it).
Readers then validate the parsed document with pydantic and report its errors
through :func:`describe_validation_error`, in the form ``objects[3].x: <reason>``.

Every file the software writes (scenes, plans, queries, databases, logs) goes
through :func:`write_text_atomically` or :func:`move_into_place`, so a reader
sees the old file or the whole new one, never a part, even if the writer is
killed.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from mrcr_ompl.errors import BadInput

#: The largest document file a reader accepts, in bytes.
MAX_DOCUMENT_BYTES = 64 * 1024 * 1024

#: The deepest nesting of arrays and objects a reader accepts (the document itself is level 1).
MAX_NESTING_DEPTH = 32

#: How many problems an error message lists before it says how many more there are.
MAX_LISTED_PROBLEMS = 20

#: Format tag -> the kind of document that carries it.
DOCUMENT_KINDS = {"mrcr-scene/1": "scene", "mrcr-plan/1": "plan", "mrcr-query/1": "query",
                  "mrcr-solution/1": "solution"}

#: How each kind of document is passed to ``mrcr``, for a file given in the wrong place.
_HOW_TO_PASS = {
    "scene": "pass it as SCENE, or as --scene SCENE beside a plan",
    "plan": "pass it as PLAN, with --scene SCENE (mrcr validate, mrcr plot)",
    "query": "pass it to mrcr compare --queries, mrcr query validate or mrcr plot",
    "solution": "pass it to mrcr query validate or mrcr plot",
    "planner preset": "pass it to mrcr compare --planners",
}

_KIND_ARTICLE = {"scene": "a scene", "plan": "a plan", "query": "a motion query", "solution": "a compare solution",
                 "planner preset": "a planner preset"}

# A JSON string: quotes around anything but quotes and backslashes, or escapes.
_JSON_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)

# Any integer of more digits than this is larger than the largest double (1.8e308).
_MAX_INTEGER_DIGITS = 309

# A positive exponent of three digits or more: the number may be too large for a
# double. Without it (and without a run of 309 digits), the parser's fast C path
# reads numbers; with it, every number is checked.
_LARGE_EXPONENT = re.compile(rb"[eE]\+?0*[1-9][0-9]{2}")

# A \\u escape of a UTF-16 surrogate (D800-DFFF): one alone is not a character.
_SURROGATE_ESCAPE = re.compile(rb"\\[uU][dD][89a-fA-F]")

# bytes.translate tables: every digit as b"1" (to find long runs of digits), and
# the brackets as +1 and -1 (to find the nesting depth).
_DIGITS_AS_ONES = bytes(0x31 if chr(code).isdigit() and code < 128 else 0x30 for code in range(256))
_BRACKET_STEPS = bytes(1 if code in b"[{" else 255 if code in b"]}" else 0 for code in range(256))
_NOT_BRACKETS = bytes(code for code in range(256) if code not in b"[]{}")


class DocumentError(BadInput):
    """A document that cannot be accepted: the message is one line that starts
    with the file (when there is one), then the field and the reason.

    Attributes
    ----------
    reason
        The message without the file: ``objects[3].x: expected a number, got a string``.
    path
        The file, or None for a document that did not come from one.
    """

    def __init__(self, reason: str, path: str | Path | None = None) -> None:
        self.reason = reason
        self.path = None if path is None else str(path)
        super().__init__(reason if path is None else f"{path}: {reason}")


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


# -- reading -------------------------------------------------------------------


def read_json_document(path: str | Path, kind: str | None,
                       error: type[DocumentError] = DocumentError) -> dict[str, Any]:
    """Read one JSON document of ``kind`` from ``path``, refusing anything unsafe.

    Parameters
    ----------
    path
        The file.
    kind
        What the caller expects: ``"scene"``, ``"plan"``, ``"query"`` or
        ``"planner preset"``. A document whose ``format`` tag says it is of
        another kind is refused with what it is and how to pass it. None
        takes a JSON object of any kind (see :func:`document_kind`).
    error
        The :class:`DocumentError` subclass to raise (e.g. ``SceneError``).

    Returns
    -------
    dict
        The parsed JSON object; its fields are the caller's to validate.

    Raises
    ------
    DocumentError
        (as ``error``) with the file, and the field when there is one: the file
        cannot be read, is larger than :data:`MAX_DOCUMENT_BYTES`, is not UTF-8,
        is not JSON, nests deeper than :data:`MAX_NESTING_DEPTH`, holds a number
        that is not finite or does not fit a double, or is not a JSON object of
        ``kind``.
    """
    path = Path(path)
    try:
        with open(path, "rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            if size > MAX_DOCUMENT_BYTES:
                raise error(_too_large(size), path)
            # Read one byte past the limit: a file may grow, or not report its size.
            data = stream.read(MAX_DOCUMENT_BYTES + 1)
    except OSError as failure:
        raise error(f"cannot be read ({failure.strerror or failure})", path) from None
    if len(data) > MAX_DOCUMENT_BYTES:
        raise error(_too_large(len(data)), path)
    try:
        document = parse_json_bytes(data)
    except DocumentError as failure:
        raise error(failure.reason, path) from None
    problem = (document_kind_problem(document, kind) if kind is not None else
               None if isinstance(document, dict) else f"expected a JSON object, got {json_type_name(document)}")
    if problem is not None:
        raise error(problem, path)
    assert isinstance(document, dict)  # document_kind_problem refuses anything else
    return document


def parse_json_bytes(data: bytes) -> Any:
    """Parse the bytes of a JSON file: UTF-8 text (no byte-order mark, no NUL
    byte), then :func:`parse_json_text`; raises :class:`DocumentError`."""
    if data.startswith(b"\xef\xbb\xbf"):
        raise DocumentError("not UTF-8 JSON: it starts with a byte-order mark; save it as UTF-8 without one")
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise DocumentError("not UTF-8 JSON: it is UTF-16 text (it starts with a UTF-16 byte-order mark); "
                            "save it as UTF-8")
    nul = data.find(b"\x00")
    if nul >= 0:
        if nul <= 1 and len(data) > 1 and (data[0] == 0) != (data[1] == 0):
            raise DocumentError("not UTF-8 JSON: it looks like UTF-16 text (every other byte is NUL); "
                                "save it as UTF-8")
        raise DocumentError(f"not UTF-8 JSON: a NUL byte at byte {nul}")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as failure:
        raise DocumentError(f"not UTF-8 JSON: {failure.reason} at byte {failure.start}") from None
    return parse_json_text(text)


def parse_json_text(text: str) -> Any:
    """Parse JSON text strictly; raises :class:`DocumentError` with one line.

    Refused: invalid JSON; nesting deeper than :data:`MAX_NESTING_DEPTH`;
    ``NaN``, ``Infinity`` and numbers beyond the range of a double (``1e400``,
    a 400-digit integer), a field given twice in one object, and strings with
    a lone surrogate escape (``"\\ud800"``), each named by its field. Integers
    stay integers, other numbers are floats.
    """
    data = text.encode("utf-8", "surrogatepass")
    if data.count(b"[") + data.count(b"{") > MAX_NESTING_DEPTH:
        depth = _nesting_depth(data)
        if depth > MAX_NESTING_DEPTH:
            raise DocumentError(f"nested {depth} levels deep; at most {MAX_NESTING_DEPTH} are allowed")
    refused: list[bool] = []
    numbers: dict[str, Any] = {}
    if _LARGE_EXPONENT.search(data) or b"1" * _MAX_INTEGER_DIGITS in data.translate(_DIGITS_AS_ONES):
        numbers = {"parse_float": _float_hook(refused), "parse_int": _int_hook(refused)}
    try:
        document = json.loads(text, parse_constant=_constant_hook(refused), object_pairs_hook=_object_hook(refused),
                              **numbers)
    except json.JSONDecodeError as failure:
        raise DocumentError(f"not valid JSON ({failure})") from None
    except RecursionError:
        # Only if the depth scan above were wrong; never let it escape.
        raise DocumentError(f"nested too deeply; at most {MAX_NESTING_DEPTH} levels are allowed") from None
    if refused or _SURROGATE_ESCAPE.search(data):
        for location, value in _walk(document, ()):
            if isinstance(value, str) and not _is_text(value):
                value = _Refused(f"{_shown(repr(value))} holds a lone surrogate escape, which is not a character")
            if isinstance(value, _Refused):
                where = format_location(location)
                raise DocumentError(f"{where}: {value.reason}" if where else value.reason)
    if refused:
        raise DocumentError("holds a number that is not finite or a field given twice")  # not reached
    return document


def document_kind_problem(document: Any, kind: str) -> str | None:
    """Why ``document`` is not a JSON object of ``kind`` (see :func:`read_json_document`), or None.

    Only a document that says it is of another kind (its ``format`` tag, or a
    planner preset's ``planner`` field) or is not an object is refused here; a
    missing or unknown tag is left to the reader of ``kind`` to report.
    """
    if not isinstance(document, dict):
        return f"expected a JSON object ({_KIND_ARTICLE.get(kind, kind)}), got {json_type_name(document)}"
    tag = document.get("format")
    found = DOCUMENT_KINDS.get(tag) if isinstance(tag, str) else None
    if found is None and kind != "planner preset" and "format" not in document and "planner" in document:
        found = "planner preset"
    if found is None or found == kind:
        return None
    what = _KIND_ARTICLE[found] + (f" ({tag})" if found in DOCUMENT_KINDS.values() else "")
    return f"this is {what}, not {_KIND_ARTICLE.get(kind, kind)}; {_HOW_TO_PASS[found]}"


def document_kind(document: Mapping[str, Any]) -> str | None:
    """The kind of a document by its ``format`` tag (:data:`DOCUMENT_KINDS`), or None."""
    tag = document.get("format")
    return DOCUMENT_KINDS.get(tag) if isinstance(tag, str) else None


def json_type_name(value: Any) -> str:
    """What a parsed JSON value is, as a message says it: ``a string``, ``a boolean``, ``null``..."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return f"a {type(value).__name__}"


def join_problems(problems: Iterable[str], limit: int = MAX_LISTED_PROBLEMS) -> str:
    """Problems joined by ``; ``: the first ``limit``, then ``... and N more``."""
    problems = list(problems)
    listed = "; ".join(problems[:limit])
    hidden = len(problems) - limit
    return f"{listed}; ... and {hidden} more" if hidden > 0 else listed


def _too_large(size: int) -> str:
    return f"too large ({size / 2**20:.1f} MiB); at most {MAX_DOCUMENT_BYTES // 2**20} MiB are allowed"


def _nesting_depth(data: bytes) -> int:
    """The deepest nesting of arrays and objects in JSON bytes, without parsing
    (and so without recursion): the running sum of the brackets outside strings."""
    import numpy as np

    brackets = _JSON_STRING.sub(b"", data).translate(_BRACKET_STEPS, _NOT_BRACKETS)
    steps = np.frombuffer(brackets, dtype=np.int8)
    return int(np.cumsum(steps, dtype=np.int64).max(initial=0))


class _Refused:
    """Stands in for a value the parser refused, until the walk names its field."""

    def __init__(self, reason: str) -> None:
        self.reason = reason


class _DuplicateFields(dict[str, Any]):
    """An object with a field given twice, until the walk names it."""

    duplicate: str = ""


def _shown(text: str) -> str:
    return text if len(text) <= 24 else f"{text[:12]}...{text[-6:]} ({len(text)} characters)"


def _float_hook(refused: list[bool]) -> Any:
    def parse(text: str) -> float | _Refused:
        value = float(text)
        if math.isinf(value):
            refused.append(True)
            return _Refused(f"{_shown(text)} does not fit a double (numbers must be finite, "
                            f"at most {sys.float_info.max:.4g} in size)")
        return value
    return parse


def _int_hook(refused: list[bool]) -> Any:
    def parse(text: str) -> int | _Refused:
        if len(text.lstrip("-")) <= _MAX_INTEGER_DIGITS:
            value = int(text)
            if abs(value) <= sys.float_info.max:
                return value
        refused.append(True)
        return _Refused(f"an integer of {len(text.lstrip('-'))} digits does not fit a double "
                        f"(numbers must be finite, at most {sys.float_info.max:.4g} in size)")
    return parse


def _constant_hook(refused: list[bool]) -> Any:
    def parse(name: str) -> _Refused:
        refused.append(True)
        return _Refused(f"{name} is not a number JSON allows (numbers must be finite)")
    return parse


def _object_hook(refused: list[bool]) -> Any:
    def build(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        document = dict(pairs)
        if len(document) == len(pairs):
            return document
        refused.append(True)
        marked = _DuplicateFields(document)
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                marked.duplicate = key
                break
            seen.add(key)
        return marked
    return build


def _is_text(value: str) -> bool:
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _walk(value: Any, location: tuple[Any, ...]) -> Iterator[tuple[tuple[Any, ...], Any]]:
    """Every value of a parsed document with its location, in document order,
    and every field name as a value at its own location (the depth is bounded,
    so recursion is safe)."""
    if isinstance(value, _DuplicateFields):
        yield location, _Refused(f"field {_shown(repr(value.duplicate))} is given twice")
    yield location, value
    if isinstance(value, dict):
        for key, item in value.items():
            yield (*location, key), key
            yield from _walk(item, (*location, key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _walk(item, (*location, index))


# -- reporting -------------------------------------------------------------------

_PLAIN_FIELD = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]{0,39}")

#: pydantic error type -> what was expected, for messages like ``expected a number, got a string``.
_EXPECTED = {
    "float_type": "a number", "float_parsing": "a number", "int_type": "an integer", "int_parsing": "an integer",
    "int_from_float": "an integer", "string_type": "a string", "bool_type": "a boolean", "bool_parsing": "a boolean",
    "list_type": "an array", "tuple_type": "an array", "dict_type": "an object", "model_type": "an object",
    "model_attributes_type": "an object",
}


def format_location(location: tuple[Any, ...]) -> str:
    """A pydantic error location as a field path: ``("objects", 3, "x")`` is
    ``objects[3].x``. A key that is not a plain short name is shown quoted and
    shortened (``objects[3]['a\\nb']``), so the path stays one short line."""
    text = ""
    for part in location:
        if isinstance(part, int):
            text += f"[{part}]"
        elif _PLAIN_FIELD.fullmatch(str(part)):
            text += ("." if text else "") + str(part)
        else:
            text += f"[{_shown(repr(str(part)))}]"
    return text


def describe_validation_error(error: ValidationError, formats: Mapping[str, str] | None = None) -> str:
    """The problems of a pydantic validation as ``field: reason``, joined by
    ``; `` (at most :data:`MAX_LISTED_PROBLEMS`, then how many more).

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
            message = f"must be {formats[location]!r}, got {_shown(repr(item.get('input')))}"
        elif item["type"] in _EXPECTED:
            expected, got = _EXPECTED[item["type"]], item.get("input")
            # A fraction where an integer belongs is shown; anything else by its type.
            shown = repr(got) if expected == "an integer" and isinstance(got, float) else json_type_name(got)
            message = f"expected {expected}, got {shown}"
        else:
            message = message.removeprefix("Value error, ")
        lines.append(f"{location}: {message}" if location else message)
    return join_problems(lines)
