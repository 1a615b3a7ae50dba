"""The oracle's persistent cache: its expensive answers in an SQLite file that
survives restarts and is shared safely between processes.

What is stored are the answers that are deterministic functions of the scene, the
roadmap settings and the code: the path *witnesses* of
:meth:`mrcr_ompl.oracle.CostOracle.witness` (a robot, an object, an obstacle mask
W and the shortest path that is optimal in every world containing W and none of
its conflicts, or None) and the timed drives of
:meth:`mrcr_ompl.oracle.CostOracle.drive` (a robot and the path's roadmap nodes).
Everything else the oracle answers is cheap arithmetic on these.

Keys. A *namespace* is the sha256 of the canonical JSON of everything an answer
depends on besides the query: the scene's content, the oracle model, the
:class:`~mrcr_ompl.motion.roadmap.RoadmapSettings`, the gripper, each robot's
limits, :data:`~mrcr_ompl.oracle.ORACLE_VERSION` and the package version. Each
namespace is one row (scene hash, settings hash) of the ``namespaces`` table, and
every answer row names its namespace, so a scene moved by 1 cm or a changed
margin simply finds no rows. Canonical JSON sorts keys, drops spaces, quantizes
floats to 12 significant digits (far below any length that matters, far above
float noise such as ``0.1 + 0.2``), folds -0.0 into 0.0 and rejects NaN
(:func:`canonical_json`). A witness row's key is (namespace, robot, object, mask),
a drive row's (namespace, sha256 of the robot and the nodes).

Integrity. SQLite's integrity check looks at pages, not at answers: one changed
digit in a stored duration passes it. Every row therefore carries a *digest*, the
first :data:`DIGEST_BYTES` bytes of the sha256 of the namespace's two hashes, the
row's key columns and its value bytes (:meth:`OracleCache.witness_digest`,
:meth:`OracleCache.drive_digest`), written with the row and checked on every read
before the row is decoded; the decoders (:func:`decode_path`,
:func:`decode_drive`) then check each field's type, shape and range and refuse
NaN and infinities. A row that has no digest, fails it or does not decode is a
miss: never returned nor raised, logged (one ``logging.warning`` per kind of
problem and table, the total at :meth:`~OracleCache.close`; counted in
:attr:`OracleCache.rejected_rows`) and deleted at the next flush; the oracle
recomputes the answer and writes it afresh. Because the key is in the digest, a
row filed under another key or namespace fails it too. The digest is against
accidents (a stray edit, a damaged disk, a bug), not against someone who
recomputes it on purpose. A file of :data:`LEGACY_FORMAT` (no digests) is migrated
when opened: the digest columns are added and the format tag becomes
:data:`CACHE_FORMAT`, so older code refuses the file instead of failing on its
inserts; its rows have no digest and are recomputed as they are read. Checking
costs a few microseconds per row (``tools/bench_cache.py``).

Opening. A location this process cannot write is refused at once, before any
query, with :class:`CacheNotWritableError` naming what is wrong: the file is not
writable; the folder is not writable (WAL keeps ``-wal`` and ``-shm`` files beside
the cache, so a writable file in a read-only folder is not enough either); a
folder where the file should be; a missing folder. The planning does not go on
without the cache that was asked for: pass ``cache=None`` for that. A file that is
not an SQLite database, or a damaged one, raises :class:`CacheCorruptError`, which
says to delete it; an SQLite database of another kind or format, and a lock held
longer than ``timeout``, raise :class:`OracleCacheError`. Each message is one line
that starts with ``oracle cache <path>:``.

Concurrency. The file is in WAL mode (readers never block and are never blocked),
writes are batched (:attr:`OracleCache.batch_size` rows, and at :meth:`flush`,
:meth:`close`, garbage collection and interpreter exit) into one ``BEGIN
IMMEDIATE`` transaction each -- the write lock is taken up front, so two writers
cannot deadlock upgrading read locks -- and every connection waits up to
``timeout`` seconds for the lock. Answers are only inserted (``INSERT OR
IGNORE``): two processes computing the same answer write the same bytes. A row is
deleted only when it failed its check, by rowid *and* the bad digest it was read
with, before the transaction's inserts: a row another process has repaired in the
meantime no longer matches and is left alone. WAL needs a local file system (not
NFS).

A connection is never used across ``fork``: a child process that inherits a cache
opens its own connection and leaves the parent's pending rows to the parent.
Worker processes that exit through ``os._exit`` (``multiprocessing``) skip
``atexit``: call :meth:`flush` (or ``CostOracle.flush``) before a worker returns.
"""

from __future__ import annotations

import atexit
import enum
import hashlib
import json
import logging
import math
import os
import sqlite3
import weakref
from collections import Counter
from collections.abc import Container, Iterator, Mapping
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any, get_args

import numpy as np

from mrcr_ompl.errors import BadInput
from mrcr_ompl.grasp import BasePose, ClosingAxis, TopGrasp
from mrcr_ompl.motion.roadmap import RoadmapPath
from mrcr_ompl.timing import TimedPath, read_only_array
from mrcr_ompl.timing.planar import TimingMethod

logger = logging.getLogger(__name__)

#: Written into every cache file; a file with another format is refused.
CACHE_FORMAT = "mrcr-oracle-cache/2"

#: The format before rows carried digests; such a file is migrated when opened.
LEGACY_FORMAT = "mrcr-oracle-cache/1"

#: SQLite ``application_id`` of a cache file ("MRCR" in ASCII).
APPLICATION_ID = 0x4D524352

#: Significant digits kept of every float in a key.
KEY_DIGITS = 12

#: Bytes kept of a row's sha256 digest.
DIGEST_BYTES = 16

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS namespaces (
    id INTEGER PRIMARY KEY,
    scene_sha256 TEXT NOT NULL,
    settings_sha256 TEXT NOT NULL,
    description TEXT NOT NULL,
    UNIQUE (scene_sha256, settings_sha256));
CREATE TABLE IF NOT EXISTS witnesses (
    namespace INTEGER NOT NULL REFERENCES namespaces (id),
    robot INTEGER NOT NULL,
    object INTEGER NOT NULL,
    mask TEXT NOT NULL,
    path BLOB,
    digest BLOB,
    PRIMARY KEY (namespace, robot, object, mask));
CREATE TABLE IF NOT EXISTS drives (
    namespace INTEGER NOT NULL REFERENCES namespaces (id),
    key TEXT NOT NULL,
    drive BLOB NOT NULL,
    digest BLOB,
    PRIMARY KEY (namespace, key));
"""


class OracleCacheError(BadInput, RuntimeError):
    """A cache file that cannot be used: corrupt, foreign, locked or unwritable.
    The message is one line that starts with ``oracle cache <path>:`` (bad input,
    exit code 2)."""


class CacheNotWritableError(OracleCacheError):
    """The cache location cannot be written: a read-only file or folder, a folder
    where the file should be, a missing folder. Pass ``cache=None`` to run
    without a persistent cache instead."""


class CacheCorruptError(OracleCacheError):
    """The cache file is not an SQLite database, or a damaged one: delete it."""


class RowProblem(enum.Enum):
    """Why a stored row was not served (it is a miss, recomputed and replaced)."""

    NO_DIGEST = "without a digest (written before rows carried one)"
    DIGEST_MISMATCH = "failing the digest check (edited or damaged on disk)"
    UNDECODABLE = "that cannot be decoded"


# -- keys ------------------------------------------------------------------------------


def _canonical(value: Any) -> Any:
    """``value`` as plain JSON data with quantized floats (see :func:`canonical_json`)."""
    if isinstance(value, (bool, np.bool_)) or value is None or isinstance(value, str):
        return bool(value) if isinstance(value, np.bool_) else value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        if math.isnan(number):
            raise ValueError("cache key: NaN has no canonical form")
        if math.isinf(number):
            return "inf" if number > 0 else "-inf"
        number = float(f"{number:.{KEY_DIGITS}g}")
        return 0.0 if number == 0.0 else number  # folds -0.0
    if isinstance(value, Mapping):
        return {str(key): _canonical(item) for key, item in value.items()}
    if is_dataclass(value) and not isinstance(value, type):
        return {field.name: _canonical(getattr(value, field.name)) for field in fields(value)}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_canonical(item) for item in value]
    raise TypeError(f"cache key: cannot canonicalize a {type(value).__name__}")


def canonical_json(value: Any) -> str:
    """Canonical JSON of ``value``: sorted keys, no spaces, floats rounded to
    :data:`KEY_DIGITS` significant digits, -0.0 as 0.0, infinities as ``"inf"``.

    Raises
    ------
    ValueError
        If ``value`` contains a NaN.
    """
    return json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


def key_sha256(value: Any) -> str:
    """Hex sha256 of :func:`canonical_json`."""
    return hashlib.sha256(canonical_json(value).encode()).hexdigest()


# -- serialization ---------------------------------------------------------------------

#: What a row decoder may raise on bytes it does not understand (always turned into
#: ValueError by :func:`decode_path` and :func:`decode_drive`).
_DECODE_ERRORS = (ValueError, TypeError, KeyError, IndexError, AttributeError, RecursionError)

_TIMING_METHODS = frozenset(get_args(TimingMethod))
_CLOSING_AXES = frozenset(get_args(ClosingAxis))


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number")


#: One decoder for every row: json.loads(..., parse_constant=...) would build one per call.
_JSON = json.JSONDecoder(parse_constant=_refuse_constant)


def _load_json(data: bytes) -> Any:
    """JSON with NaN and infinities refused (no stored number may be either)."""
    return _JSON.decode(data.decode())


def _integer(value: Any, what: str, low: int = 0, high: int | None = None) -> int:
    if type(value) is not int or value < low or (high is not None and value > high):
        raise ValueError(f"{what}: expected an integer in [{low}, {high if high is not None else 'inf'}], "
                         f"got {value!r}")
    return value


def _number(value: Any, what: str, low: float = -math.inf) -> float:
    if type(value) not in (int, float) or not math.isfinite(value) or value < low:
        raise ValueError(f"{what}: expected a finite number >= {low}, got {value!r}")
    return float(value)


def _bit_mask(value: Any, what: str) -> int:
    if type(value) is not str or not value.isascii() or not value.isdigit():
        raise ValueError(f"{what}: expected a bit mask in decimal digits, got {value!r}")
    return int(value)


def _items(value: Any, what: str, count: int | None = None) -> list[Any]:
    if type(value) is not list or (count is not None and len(value) != count):
        raise ValueError(f"{what}: expected a list{'' if count is None else f' of {count}'}, got {value!r:.60}")
    return value


def encode_path(path: RoadmapPath | None) -> bytes | None:
    """A roadmap path as compact JSON (floats round-trip exactly); None stays None."""
    if path is None:
        return None
    pose, grasp = path.base_pose, path.grasp
    return json.dumps([path.robot_index, path.object_index, list(path.nodes), path.waypoints.tolist(),
                       path.length, str(path.conflicts),
                       [pose.object_index, pose.face, list(pose.xy), pose.yaw],
                       [grasp.object_index, grasp.closing_axis, grasp.possible, str(grasp.conflicts), grasp.reason]],
                      separators=(",", ":")).encode()


def decode_path(blob: bytes | None) -> RoadmapPath | None:
    """Inverse of :func:`encode_path`; every field is checked for its type, shape
    and range, and NaN and infinities are refused.

    Raises
    ------
    ValueError
        If ``blob`` is not what :func:`encode_path` writes.
    """
    if blob is None:
        return None
    try:
        robot, scene_object, nodes, waypoints, length, conflicts, pose, grasp = _items(_load_json(blob), "path", 8)
        # Strings and nulls make another dtype, ragged lists another shape or an error.
        points = np.array(_items(waypoints, "waypoints"))
        if points.dtype != np.float64 or points.ndim != 2 or points.shape[1] != 2 or not len(points) or \
                not np.isfinite(points).all():
            raise ValueError(f"waypoints: expected (m, 2) finite coordinates, got {waypoints!r:.60}")
        if not all(type(node) is int and node >= 0 for node in _items(nodes, "nodes")):
            raise ValueError(f"nodes: expected integers >= 0, got {nodes!r:.60}")
        pose_object, face, pose_xy, yaw = _items(pose, "base pose", 4)
        x, y = (_number(coordinate, "base pose xy") for coordinate in _items(pose_xy, "base pose xy", 2))
        grasp_object, axis, possible, grasp_conflicts, reason = _items(grasp, "grasp", 5)
        if axis not in _CLOSING_AXES or type(possible) is not bool or type(reason) is not str:
            raise ValueError(f"grasp: unexpected {grasp!r:.80}")
        return RoadmapPath(_integer(robot, "robot"), _integer(scene_object, "object"),
                           tuple(nodes), read_only_array(points), _number(length, "length", 0.0),
                           _bit_mask(conflicts, "conflicts"),
                           BasePose(_integer(pose_object, "base pose object"), _integer(face, "face", 0, 3), (x, y),
                                    _number(yaw, "yaw")),
                           TopGrasp(_integer(grasp_object, "grasp object"), axis, possible,
                                    _bit_mask(grasp_conflicts, "grasp conflicts"), reason))
    except _DECODE_ERRORS as error:
        raise ValueError(f"path: {error}") from None


def encode_drive(drive: TimedPath) -> bytes:
    """A timed drive as a JSON header line and its samples as little-endian float64."""
    header = json.dumps([drive.method, drive.duration, len(drive.t)], separators=(",", ":")).encode()
    return header + b"\n" + np.ascontiguousarray(drive.t, "<f8").tobytes() + \
        np.ascontiguousarray(drive.xy, "<f8").tobytes()


def decode_drive(blob: bytes) -> TimedPath:
    """Inverse of :func:`encode_drive`; the header's types, the number of samples,
    their finiteness and the end times (0 and the duration) are checked.

    Raises
    ------
    ValueError
        If ``blob`` is not what :func:`encode_drive` writes.
    """
    try:
        split = blob.index(b"\n")
        method, duration, samples = _items(_load_json(blob[:split]), "drive header", 3)
        if method not in _TIMING_METHODS:
            raise ValueError(f"unknown timing method {method!r}")
        duration = _number(duration, "duration", 0.0)
        samples = _integer(samples, "samples", 1)
        values = np.frombuffer(blob, "<f8", offset=split + 1)
        if values.size != 3 * samples:
            raise ValueError(f"{values.size} values for {samples} samples")
        if not np.isfinite(values).all():
            raise ValueError("samples that are not finite")
        times = values[:samples]
        if times[0] != 0.0 or times[-1] != duration:
            raise ValueError(f"samples from {times[0]} s to {times[-1]} s for a duration of {duration} s")
        return TimedPath(read_only_array(times), read_only_array(values[samples:].reshape(samples, 2)), duration,
                         method)
    except _DECODE_ERRORS as error:
        raise ValueError(f"drive: {error}") from None


# -- the database ----------------------------------------------------------------------


_OPEN_CACHES: weakref.WeakSet[OracleCache] = weakref.WeakSet()
#: Connections inherited through fork: never used nor closed in the child (closing
#: one could checkpoint or delete the parent's WAL under it).
_ORPHANED: list[sqlite3.Connection] = []


@atexit.register
def _flush_open_caches() -> None:
    for cache in list(_OPEN_CACHES):
        try:
            cache.close()
        except Exception:  # noqa: BLE001 -- exit must go on; the rows are only a cache
            logger.exception("oracle cache %s: could not write at exit", cache.path)


def _location_problem(path: Path) -> str | None:
    """What makes ``path`` unusable as a cache file, as far as the file system
    tells without opening it (None: nothing found)."""
    try:
        if path.is_dir():
            return "is a folder, not a file"
        folder = path.absolute().parent
        if not folder.exists():
            return f"the folder {folder} does not exist"
        if not folder.is_dir():
            return f"{folder} is a file, not a folder"
        if path.exists():
            if not os.access(path, os.R_OK):
                return "the file is not readable"
            if not os.access(path, os.W_OK):
                return "the file is not writable"
    except OSError as error:
        return f"cannot be looked at ({error.strerror})"
    return None


class OracleCache:
    """One namespace of an oracle cache file.

    Parameters
    ----------
    path
        The SQLite file; created if missing.
    namespace
        What the answers depend on besides the query, as JSON-able data with keys
        ``"scene"`` and the rest (settings, model, versions); hashed into the
        namespace row (see the module docstring).
    batch_size
        Rows kept in memory before they are written in one transaction.
    timeout
        Seconds a connection waits for another process's write lock.

    Attributes
    ----------
    rows_written
        Answer rows this object has written (``INSERT OR IGNORE``: a row another
        process wrote first counts too).
    rejected_rows
        Stored rows that were not served, by table (``"witness"``, ``"drive"``)
        and :class:`RowProblem`; each is deleted at the next :meth:`flush`.

    Raises
    ------
    CacheNotWritableError
        If the location cannot hold a cache this process writes: a read-only
        file or folder, a folder at ``path``, a missing parent folder.
    CacheCorruptError
        If the file is not an SQLite database, or a damaged one.
    OracleCacheError
        If the file is an SQLite database that is not an oracle cache, has
        another format, or stays locked longer than ``timeout``.
    ValueError
        If ``namespace`` contains a NaN.
    """

    def __init__(self, path: str | os.PathLike[str], namespace: Mapping[str, Any], batch_size: int = 64,
                 timeout: float = 30.0) -> None:
        if batch_size < 1:
            raise ValueError(f"batch_size: must be >= 1, got {batch_size!r}")
        self.path = Path(path)
        self.batch_size = batch_size
        self.timeout = float(timeout)
        rest = {key: value for key, value in namespace.items() if key != "scene"}
        self.scene_sha256 = key_sha256(namespace.get("scene"))
        self.settings_sha256 = key_sha256(rest)
        self._description = canonical_json(rest)
        self._digest_prefix = f"{self.scene_sha256}\0{self.settings_sha256}\0".encode()
        self._pending_witnesses: list[tuple[int, int, int, str, bytes | None, bytes]] = []
        self._pending_drives: list[tuple[int, str, bytes, bytes]] = []
        # Rejected rows to delete at the next flush, as (rowid, stored digest):
        # a row another process has replaced since no longer has that digest.
        self._doomed_witnesses: list[tuple[int, object]] = []
        self._doomed_drives: list[tuple[int, object]] = []
        self._doomed_rowids: set[tuple[str, int]] = set()
        self._connection: sqlite3.Connection | None = None
        self._seen_rowid: dict[tuple[int, int], int] = {}
        self._pid = os.getpid()
        self.rows_written = 0
        self.rejected_rows: Counter[tuple[str, RowProblem]] = Counter()
        problem = _location_problem(self.path)
        if problem is not None:
            raise CacheNotWritableError(self._message(problem))
        self._open()
        _OPEN_CACHES.add(self)

    # -- connection ---------------------------------------------------------------

    def _message(self, what: str) -> str:
        return f"oracle cache {self.path}: {what}"

    def _failure(self, action: str, error: sqlite3.Error) -> OracleCacheError:
        """The error to raise for an SQLite failure, told apart by SQLite's code."""
        name = getattr(error, "sqlite_errorname", "")
        if name.startswith(("SQLITE_READONLY", "SQLITE_CANTOPEN", "SQLITE_PERM", "SQLITE_AUTH")):
            problem = _location_problem(self.path)
            folder = self.path.absolute().parent
            if problem is None and not os.access(folder, os.W_OK | os.X_OK):
                problem = f"the folder {folder} is not writable (the cache needs its -wal and -shm files beside it)"
            return CacheNotWritableError(self._message(problem or f"{action}: SQLite may not write here ({error})"))
        if name.startswith(("SQLITE_NOTADB", "SQLITE_CORRUPT")):
            return CacheCorruptError(self._message(f"corrupt or not an SQLite database ({error}); delete it to start "
                                                   "afresh"))
        if name.startswith(("SQLITE_BUSY", "SQLITE_LOCKED")):
            return OracleCacheError(self._message(f"{action}: another process held the lock for more than "
                                                  f"{self.timeout:g} s ({error})"))
        return OracleCacheError(self._message(f"{action} ({error})"))

    def _open(self) -> None:
        try:
            connection = sqlite3.connect(self.path, timeout=self.timeout, isolation_level=None)
        except sqlite3.Error as error:
            raise self._failure("cannot open", error) from error
        try:
            connection.execute(f"PRAGMA busy_timeout = {int(self.timeout * 1000)}")
            tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            application_id = connection.execute("PRAGMA application_id").fetchone()[0]
            if tables and ("meta" not in tables or application_id != APPLICATION_ID):
                raise OracleCacheError(self._message(f"an SQLite database that is not an oracle cache (tables: "
                                                     f"{', '.join(sorted(tables))}); refusing to write into it"))
            if connection.execute("PRAGMA journal_mode = WAL").fetchone()[0].lower() != "wal":
                raise OracleCacheError(self._message("cannot switch to WAL mode"))
            connection.execute("PRAGMA synchronous = NORMAL")
            connection.execute("BEGIN IMMEDIATE")
            try:
                # One by one: executescript() would commit the transaction.
                for statement in _SCHEMA.split(";"):
                    if statement.strip():
                        connection.execute(statement)
                connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                stored = connection.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()
                if stored is None:
                    connection.execute("INSERT INTO meta VALUES ('format', ?)", (CACHE_FORMAT,))
                elif stored[0] == LEGACY_FORMAT:
                    self._migrate(connection)
                elif stored[0] != CACHE_FORMAT:
                    raise OracleCacheError(self._message(f"format {stored[0]!r}, expected {CACHE_FORMAT!r}; delete "
                                                         "the file to start afresh"))
                connection.execute("INSERT OR IGNORE INTO namespaces (scene_sha256, settings_sha256, description) "
                                   "VALUES (?, ?, ?)", (self.scene_sha256, self.settings_sha256, self._description))
                self.namespace_id = connection.execute(
                    "SELECT id FROM namespaces WHERE scene_sha256 = ? AND settings_sha256 = ?",
                    (self.scene_sha256, self.settings_sha256)).fetchone()[0]
                connection.execute("COMMIT")
            except BaseException:
                if connection.in_transaction:  # SQLite rolls back by itself after some errors
                    connection.execute("ROLLBACK")
                raise
        except OracleCacheError:
            connection.close()
            raise
        except sqlite3.Error as error:
            connection.close()
            raise self._failure("cannot open", error) from error
        self._connection = connection

    def _migrate(self, connection: sqlite3.Connection) -> None:
        """Add the digest columns to a file of :data:`LEGACY_FORMAT`: its rows have
        none, so each is a miss when read, and replaced."""
        for table in ("witnesses", "drives"):
            if "digest" not in {row[1] for row in connection.execute(f"PRAGMA table_info({table})")}:
                connection.execute(f"ALTER TABLE {table} ADD COLUMN digest BLOB")
        connection.execute("UPDATE meta SET value = ? WHERE key = 'format'", (CACHE_FORMAT,))
        logger.info("oracle cache %s: migrated from %s to %s; its rows are recomputed as they are read", self.path,
                    LEGACY_FORMAT, CACHE_FORMAT)

    def _db(self) -> sqlite3.Connection:
        if self._pid != os.getpid():
            # Forked: the parent owns the inherited connection and its pending rows.
            if self._connection is not None:
                _ORPHANED.append(self._connection)
            self._connection = None
            for queue in (self._pending_witnesses, self._pending_drives, self._doomed_witnesses, self._doomed_drives,
                          self._doomed_rowids, self.rejected_rows):
                queue.clear()
            self._pid = os.getpid()
            self._open()
        if self._connection is None:
            raise OracleCacheError(self._message("closed"))
        return self._connection

    # -- integrity ----------------------------------------------------------------

    def witness_digest(self, robot_index: int, object_index: int, mask: str, path: bytes | None) -> bytes:
        """The digest stored with a witness row: sha256 of this namespace, the key
        columns and the path's bytes, truncated to :data:`DIGEST_BYTES`."""
        key = b"witness\0" + self._digest_prefix + f"{robot_index}\0{object_index}\0{mask}\0".encode()
        return hashlib.sha256(key + (b"\0" if path is None else b"\1" + path)).digest()[:DIGEST_BYTES]

    def drive_digest(self, key: str, drive: bytes) -> bytes:
        """The digest stored with a drive row: sha256 of this namespace, the key
        and the drive's bytes, truncated to :data:`DIGEST_BYTES`."""
        digest = hashlib.sha256(b"drive\0" + self._digest_prefix + key.encode() + b"\0")
        digest.update(drive)
        return digest.digest()[:DIGEST_BYTES]

    def _reject(self, table: str, problem: RowProblem, rowid: int, digest: object) -> None:
        """Count a row that is not served and queue its deletion."""
        if (table, rowid) in self._doomed_rowids:
            return
        self._doomed_rowids.add((table, rowid))
        (self._doomed_witnesses if table == "witness" else self._doomed_drives).append((rowid, digest))
        self.rejected_rows[table, problem] += 1
        if self.rejected_rows[table, problem] == 1:
            logger.warning("oracle cache %s: a %s row %s was not used; it is deleted and its answer recomputed "
                           "(further such rows are counted, the total is logged at close)", self.path, table,
                           problem.value)

    # -- reads --------------------------------------------------------------------

    def witnesses(self, robot_index: int, object_index: int,
                  known: Container[int] = ()) -> Iterator[tuple[int, RoadmapPath | None]]:
        """The stored witnesses (mask, path or None) of this robot and object that
        this object has not returned before (rows written since the last call),
        except those whose mask is in ``known`` (not even decoded). A row that
        fails its digest or does not decode is left out (see :meth:`_reject`)."""
        seen = self._seen_rowid.get((robot_index, object_index), 0)
        try:
            rows = self._db().execute("SELECT rowid, mask, path, digest FROM witnesses WHERE namespace = ? AND "
                                      "robot = ? AND object = ? AND rowid > ?",
                                      (self.namespace_id, robot_index, object_index, seen)).fetchall()
        except sqlite3.Error as error:
            raise self._failure("cannot read", error) from error
        if rows:
            self._seen_rowid[(robot_index, object_index)] = max(row[0] for row in rows)
        found = []
        for rowid, mask_text, blob, digest in rows:
            try:
                mask: int | None = int(mask_text, 16)
            except (TypeError, ValueError):
                mask = None
            if mask is not None and mask in known:
                continue
            if digest is None:
                self._reject("witness", RowProblem.NO_DIGEST, rowid, digest)
            elif not isinstance(blob, (bytes, type(None))) or \
                    digest != self.witness_digest(robot_index, object_index, mask_text, blob):
                self._reject("witness", RowProblem.DIGEST_MISMATCH, rowid, digest)
            else:
                try:
                    if mask is None:
                        raise ValueError(f"mask {mask_text!r}")
                    path = decode_path(blob)
                    if path is not None and (path.robot_index, path.object_index, path.base_pose.object_index,
                                             path.grasp.object_index) != (robot_index, *[object_index] * 3):
                        raise ValueError("the path of another robot or object")
                except ValueError:
                    self._reject("witness", RowProblem.UNDECODABLE, rowid, digest)
                    continue
                found.append((mask, path))
        return iter(found)

    def drive(self, robot_index: int, nodes: tuple[int, ...]) -> TimedPath | None:
        """The stored drive along these roadmap nodes, or None (also for a row that
        fails its digest or does not decode, see :meth:`_reject`)."""
        key = self._drive_key(robot_index, nodes)
        try:
            row = self._db().execute("SELECT rowid, drive, digest FROM drives WHERE namespace = ? AND key = ?",
                                     (self.namespace_id, key)).fetchone()
        except sqlite3.Error as error:
            raise self._failure("cannot read", error) from error
        if row is None:
            return None
        rowid, blob, digest = row
        if digest is None:
            self._reject("drive", RowProblem.NO_DIGEST, rowid, digest)
        elif not isinstance(blob, bytes) or digest != self.drive_digest(key, blob):
            self._reject("drive", RowProblem.DIGEST_MISMATCH, rowid, digest)
        else:
            try:
                return decode_drive(blob)
            except ValueError:
                self._reject("drive", RowProblem.UNDECODABLE, rowid, digest)
        return None

    # -- writes -------------------------------------------------------------------

    @staticmethod
    def _drive_key(robot_index: int, nodes: tuple[int, ...]) -> str:
        """``key_sha256({"robot": robot_index, "nodes": nodes})``, spelled out for
        integers: the general canonicalization cost more than the rest of a read."""
        canonical = f'{{"nodes":[{",".join(str(int(node)) for node in nodes)}],"robot":{int(robot_index)}}}'
        return hashlib.sha256(canonical.encode()).hexdigest()

    def add_witness(self, robot_index: int, object_index: int, mask: int, path: RoadmapPath | None) -> None:
        """Queue a witness for writing."""
        self._db()
        mask_text, blob = format(mask, "x"), encode_path(path)
        self._pending_witnesses.append((self.namespace_id, robot_index, object_index, mask_text, blob,
                                        self.witness_digest(robot_index, object_index, mask_text, blob)))
        self._maybe_flush()

    def add_drive(self, robot_index: int, nodes: tuple[int, ...], drive: TimedPath) -> None:
        """Queue a drive for writing."""
        self._db()
        key, blob = self._drive_key(robot_index, nodes), encode_drive(drive)
        self._pending_drives.append((self.namespace_id, key, blob, self.drive_digest(key, blob)))
        self._maybe_flush()

    @property
    def pending(self) -> int:
        """Rows queued and not yet written or deleted."""
        return (len(self._pending_witnesses) + len(self._pending_drives) + len(self._doomed_witnesses)
                + len(self._doomed_drives))

    def _maybe_flush(self) -> None:
        if self.pending >= self.batch_size:
            self.flush()

    def flush(self) -> None:
        """Delete the rejected rows and write the queued ones, in one ``BEGIN
        IMMEDIATE`` transaction."""
        if not self.pending or self._connection is None:
            return
        connection = self._db()
        if not self.pending:  # forked: the rows were the parent's
            return
        try:
            connection.execute("BEGIN IMMEDIATE")
            try:
                # Deletions first, so that a repaired row's fresh answer takes its key.
                connection.executemany("DELETE FROM witnesses WHERE rowid = ? AND digest IS ?", self._doomed_witnesses)
                connection.executemany("DELETE FROM drives WHERE rowid = ? AND digest IS ?", self._doomed_drives)
                connection.executemany("INSERT OR IGNORE INTO witnesses (namespace, robot, object, mask, path, digest) "
                                       "VALUES (?, ?, ?, ?, ?, ?)", self._pending_witnesses)
                connection.executemany("INSERT OR IGNORE INTO drives (namespace, key, drive, digest) "
                                       "VALUES (?, ?, ?, ?)", self._pending_drives)
                connection.execute("COMMIT")
            except BaseException:
                if connection.in_transaction:  # SQLite rolls back by itself after some errors
                    connection.execute("ROLLBACK")
                raise
        except sqlite3.Error as error:
            raise self._failure("cannot write", error) from error
        self.rows_written += len(self._pending_witnesses) + len(self._pending_drives)
        for queue in (self._pending_witnesses, self._pending_drives, self._doomed_witnesses, self._doomed_drives,
                      self._doomed_rowids):
            queue.clear()

    def close(self) -> None:
        """Flush and close the connection (idempotent); log how many rows of each
        kind were rejected, when more than the one already logged."""
        if self._connection is None:
            return
        if self._pid == os.getpid():
            try:
                self.flush()
            finally:
                self._connection.close()
                for (table, problem), count in self.rejected_rows.items():
                    if count > 1:
                        logger.warning("oracle cache %s: %d %s rows %s were not used, deleted and their answers "
                                       "recomputed", self.path, count, table, problem.value)
        else:
            _ORPHANED.append(self._connection)
        self._connection = None
        _OPEN_CACHES.discard(self)

    def __enter__(self) -> OracleCache:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 -- a finalizer must not raise
            pass
