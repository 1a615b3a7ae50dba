"""The oracle cache never serves a row it cannot vouch for, and says plainly why a
cache location cannot be used (mrcr_ompl.oracle.cache).

Rows are damaged with sqlite3 directly, the way a stray edit or a bad disk would,
and every answer is compared with a fresh oracle that has no cache at all.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import re
import shutil
import sqlite3
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from mrcr_ompl.grasp import BasePose, TopGrasp
from mrcr_ompl.motion.roadmap import RoadmapPath
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.cache import (
    CACHE_FORMAT,
    CacheCorruptError,
    CacheNotWritableError,
    OracleCache,
    OracleCacheError,
    decode_drive,
    decode_path,
    encode_drive,
    encode_path,
)
from mrcr_ompl.scene import Scene
from mrcr_ompl.timing import TimedPath, read_only_array
from tests.oracle.test_cache import CLUTTER, _worker, answer, random_queries

#: The user id unprivileged children switch to when the tests run as root.
NOBODY = 65534


@pytest.fixture(scope="module")
def clutter() -> Scene:
    return Scene.load(CLUTTER)


@pytest.fixture(scope="module")
def queries(clutter: Scene) -> list[tuple[int, int, int]]:
    return random_queries(clutter, 40, seed=1)


@pytest.fixture(scope="module")
def fresh_answers(clutter: Scene, queries: list[tuple[int, int, int]]) -> dict[tuple[int, int, int], tuple | None]:
    oracle = CostOracle(clutter)
    return {query: answer(oracle, query) for query in queries}


@pytest.fixture(scope="module")
def warm_file(clutter: Scene, queries: list[tuple[int, int, int]], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache file holding the answers of ``queries`` (closed: no WAL left)."""
    path = tmp_path_factory.mktemp("warm") / "oracle.db"
    with CostOracle(clutter, cache=path) as oracle:
        for query in queries:
            answer(oracle, query)
    assert not Path(f"{path}-wal").exists()
    return path


@pytest.fixture
def cache(warm_file: Path, tmp_path: Path) -> Path:
    """A private copy of the warm cache file, free to damage."""
    return Path(shutil.copy(warm_file, tmp_path / "oracle.db"))


def rows(cache: Path, sql: str, *parameters: object) -> list[tuple]:
    with sqlite3.connect(cache) as connection:
        found = connection.execute(sql, parameters).fetchall()
    connection.close()
    return found


def execute(cache: Path, sql: str, *parameters: object) -> None:
    with sqlite3.connect(cache) as connection:
        connection.execute(sql, parameters)
    connection.close()


def changed_digit(text: bytes, pattern: bytes) -> bytes:
    """``text`` with the first digit matched by the group of ``pattern`` changed to
    another non-zero digit (the number stays valid JSON)."""
    match = re.search(pattern, text)
    assert match is not None, text[:80]
    digit = int(text[match.start(1):match.start(1) + 1])
    return text[:match.start(1)] + str(digit % 9 + 1).encode() + text[match.start(1) + 1:]


def change_drive_duration(cache: Path) -> tuple[str, str]:
    """One digit of a stored drive's duration, 7.87 s becoming 8.87 s."""
    rowid, blob = rows(cache, "SELECT rowid, drive FROM drives ORDER BY rowid LIMIT 1")[0]
    execute(cache, "UPDATE drives SET drive = ? WHERE rowid = ?", changed_digit(blob, rb'^\["\w+",(\d)'), rowid)
    return "drives", f"rowid = {rowid}"


def change_path_length(cache: Path) -> tuple[str, str]:
    """One digit of a stored path's length."""
    rowid, blob = rows(cache, "SELECT rowid, path FROM witnesses WHERE path IS NOT NULL ORDER BY rowid LIMIT 1")[0]
    execute(cache, "UPDATE witnesses SET path = ? WHERE rowid = ?", changed_digit(blob, rb"\]\],(\d)"), rowid)
    return "witnesses", f"rowid = {rowid}"


def change_witness_mask(cache: Path) -> tuple[str, str]:
    """A witness claimed for fewer obstacles than it was found with."""
    rowid, mask = rows(cache, "SELECT rowid, mask FROM witnesses WHERE path IS NOT NULL ORDER BY rowid LIMIT 1")[0]
    smaller = format(int(mask, 16) & (int(mask, 16) - 1), "x")  # the lowest obstacle bit cleared
    execute(cache, "UPDATE witnesses SET mask = ? WHERE rowid = ?", smaller, rowid)
    return "witnesses", f"rowid = {rowid}"


def swap_drive_keys(cache: Path) -> tuple[str, str]:
    """Two drives filed under each other's roadmap nodes."""
    (first, first_key), (second, second_key) = rows(cache, "SELECT rowid, key FROM drives ORDER BY rowid LIMIT 2")
    execute(cache, "UPDATE drives SET key = 'swapping' WHERE rowid = ?", first)
    execute(cache, "UPDATE drives SET key = ? WHERE rowid = ?", first_key, second)
    execute(cache, "UPDATE drives SET key = ? WHERE rowid = ?", second_key, first)
    return "drives", f"rowid IN ({first}, {second})"


def warnings_of(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [record.getMessage() for record in caplog.records
            if record.name == "mrcr_ompl.oracle.cache" and record.levelno == logging.WARNING]


@pytest.mark.parametrize("damage", [change_drive_duration, change_path_length, change_witness_mask, swap_drive_keys],
                         ids=lambda damage: damage.__name__)
def test_a_changed_digit_is_never_served_and_the_row_is_repaired(
        clutter: Scene, fresh_answers: dict, cache: Path, caplog: pytest.LogCaptureFixture,
        damage: Callable[[Path], tuple[str, str]]) -> None:
    table, where = damage(cache)
    damaged = rows(cache, f"SELECT * FROM {table} WHERE {where}")
    assert rows(cache, "PRAGMA integrity_check") == [("ok",)]  # SQLite itself sees nothing wrong
    with caplog.at_level(logging.WARNING, logger="mrcr_ompl.oracle.cache"):
        with CostOracle(clutter, cache=cache) as reader:
            assert {query: answer(reader, query) for query in fresh_answers} == fresh_answers
            assert reader.stats.disk_hits > 0
    assert any(str(cache) in message and "digest" in message for message in warnings_of(caplog))
    # Repaired: the damaged row is gone, its answer rewritten with a digest that
    # matches, and the next reader hears no complaint and recomputes nothing.
    assert not set(rows(cache, f"SELECT * FROM {table}")) & set(damaged)
    assert rows(cache, "SELECT COUNT(*) FROM witnesses WHERE digest IS NULL") == [(0,)]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="mrcr_ompl.oracle.cache"):
        with CostOracle(clutter, cache=cache) as again:
            assert {query: answer(again, query) for query in fresh_answers} == fresh_answers
            assert again.stats.dijkstra_runs == 0 and again.stats.timings == 0
    assert warnings_of(caplog) == []


def test_a_kind_of_damage_is_logged_once_with_a_count(clutter: Scene, fresh_answers: dict, cache: Path,
                                                      caplog: pytest.LogCaptureFixture) -> None:
    execute(cache, "UPDATE drives SET drive = CAST(drive || x'00' AS BLOB)")  # every drive one byte longer
    count = rows(cache, "SELECT COUNT(*) FROM drives")[0][0]
    with caplog.at_level(logging.WARNING, logger="mrcr_ompl.oracle.cache"):
        with CostOracle(clutter, cache=cache) as reader:
            assert {query: answer(reader, query) for query in fresh_answers} == fresh_answers
    messages = warnings_of(caplog)
    assert len(messages) == 2, messages  # the first such row, then the total at close
    assert f"{count} drive rows" in messages[1]


def test_two_processes_repairing_one_file_at_once_agree(clutter: Scene, cache: Path,
                                                      caplog: pytest.LogCaptureFixture) -> None:
    execute(cache, "UPDATE drives SET drive = CAST(drive || x'00' AS BLOB)")
    execute(cache, "UPDATE witnesses SET path = CAST(path || x'00' AS BLOB) WHERE path IS NOT NULL")
    # Both read the same damaged rows, delete them and write the same answers.
    with multiprocessing.get_context("fork").Pool(2) as pool:
        outcomes = pool.starmap(_worker, [(str(cache), 1), (str(cache), 1)])
    fresh = CostOracle(clutter)
    for results in outcomes:
        for query, cached in results:
            assert cached == answer(fresh, query)
    with caplog.at_level(logging.WARNING, logger="mrcr_ompl.oracle.cache"):
        with CostOracle(clutter, cache=cache) as reader:
            for query, cached in outcomes[0]:
                assert answer(reader, query) == cached
            assert reader.stats.dijkstra_runs == 0 and reader.stats.timings == 0
    assert warnings_of(caplog) == []


@pytest.mark.parametrize("value", [b"garbage", "not json at all", b"[1,2", b""])
def test_garbage_in_a_row_is_a_miss_not_an_exception(clutter: Scene, fresh_answers: dict, cache: Path,
                                                     value: bytes | str) -> None:
    execute(cache, "UPDATE witnesses SET path = ? WHERE rowid IN (SELECT rowid FROM witnesses LIMIT 3)", value)
    execute(cache, "UPDATE drives SET drive = ? WHERE rowid IN (SELECT rowid FROM drives LIMIT 3)", value)
    with CostOracle(clutter, cache=cache) as reader:
        assert {query: answer(reader, query) for query in fresh_answers} == fresh_answers


def nan_length(blob: bytes) -> bytes:
    return re.sub(rb"\]\],[0-9.e-]+,", b"]],NaN,", blob, count=1)


def wrong_robot(blob: bytes) -> bytes:
    data = json.loads(blob)
    data[0] += 1
    return json.dumps(data).encode()


def string_node(blob: bytes) -> bytes:
    data = json.loads(blob)
    data[2][0] = str(data[2][0])
    return json.dumps(data).encode()


@pytest.mark.parametrize("spoil", [nan_length, wrong_robot, string_node], ids=lambda spoil: spoil.__name__)
def test_a_row_with_a_valid_digest_that_does_not_decode_is_a_miss(
        clutter: Scene, fresh_answers: dict, cache: Path, caplog: pytest.LogCaptureFixture,
        spoil: Callable[[bytes], bytes]) -> None:
    """What a bug in an encoder would write: the digest vouches for the bytes, the
    decoder still refuses them."""
    robot, scene_object, mask, blob, rowid = rows(
        cache, "SELECT robot, object, mask, path, rowid FROM witnesses WHERE path IS NOT NULL LIMIT 1")[0]
    spoiled = spoil(blob)
    with OracleCache(cache, CostOracle(clutter).cache_namespace()) as disk:
        digest = disk.witness_digest(robot, scene_object, mask, spoiled)
    execute(cache, "UPDATE witnesses SET path = ?, digest = ? WHERE rowid = ?", spoiled, digest, rowid)
    with caplog.at_level(logging.WARNING, logger="mrcr_ompl.oracle.cache"):
        with CostOracle(clutter, cache=cache) as reader:
            assert {query: answer(reader, query) for query in fresh_answers} == fresh_answers
    assert any("cannot be decoded" in message for message in warnings_of(caplog))
    assert rows(cache, "SELECT path FROM witnesses WHERE path = ?", spoiled) == []


def test_a_file_without_digests_is_migrated_and_its_rows_recomputed(
        clutter: Scene, fresh_answers: dict, cache: Path, caplog: pytest.LogCaptureFixture) -> None:
    # The file as the previous format wrote it: no digest column, format /1.
    execute(cache, "ALTER TABLE witnesses DROP COLUMN digest")
    execute(cache, "ALTER TABLE drives DROP COLUMN digest")
    execute(cache, "UPDATE meta SET value = 'mrcr-oracle-cache/1' WHERE key = 'format'")
    before = rows(cache, "SELECT COUNT(*) FROM witnesses")[0][0] + rows(cache, "SELECT COUNT(*) FROM drives")[0][0]
    with caplog.at_level(logging.WARNING, logger="mrcr_ompl.oracle.cache"):
        with CostOracle(clutter, cache=cache) as reader:
            assert {query: answer(reader, query) for query in fresh_answers} == fresh_answers
            assert reader.stats.disk_hits == 0  # nothing unverified is trusted
    assert any("without a digest" in message for message in warnings_of(caplog))
    assert rows(cache, "SELECT value FROM meta WHERE key = 'format'") == [(CACHE_FORMAT,)]
    assert rows(cache, "SELECT COUNT(*) FROM witnesses WHERE digest IS NULL") == [(0,)]
    assert rows(cache, "SELECT COUNT(*) FROM drives WHERE digest IS NULL") == [(0,)]
    after = rows(cache, "SELECT COUNT(*) FROM witnesses")[0][0] + rows(cache, "SELECT COUNT(*) FROM drives")[0][0]
    assert after == before


# -- the decoders on their own -----------------------------------------------------


def a_path() -> RoadmapPath:
    return RoadmapPath(0, 3, (1, 2), read_only_array(np.array([[0.0, 0.0], [1.0, 1.0]])), math.sqrt(2), 6,
                       BasePose(3, 1, (1.0, 1.0), 0.5), TopGrasp(3, "width", True, 4, ""))


def a_drive() -> TimedPath:
    return TimedPath(read_only_array(np.array([0.0, 0.5, 1.0])), read_only_array(np.zeros((3, 2))), 1.0, "ruckig")


def test_decoders_read_back_what_the_encoders_wrote() -> None:
    path = decode_path(encode_path(a_path()))
    assert path is not None and path.nodes == (1, 2) and path.conflicts == 6 and path.grasp.conflicts == 4
    assert np.array_equal(path.waypoints, a_path().waypoints) and path.base_pose == a_path().base_pose
    drive = decode_drive(encode_drive(a_drive()))
    assert np.array_equal(drive.t, a_drive().t) and drive.duration == 1.0 and drive.method == "ruckig"


@pytest.mark.parametrize("blob", [
    b"[0,3,[1,2],[[0.0,0.0],[1.0,NaN]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],Infinity,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],-1.0,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[\"1.0\",1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0,0.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,6,[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"-6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,7,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"diagonal\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",1,\"4\",\"\"]]",
    b"[0,3,[true,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5]]",
    b"{\"robot\":0}", b"\xff\xfe", b"[" * 100_000,
], ids=["nan-waypoint", "infinite-length", "negative-length", "string-coordinate", "3d-waypoint", "number-mask",
        "negative-mask", "face-7", "unknown-axis", "int-for-bool", "bool-for-node", "missing-grasp", "object",
        "not-utf8", "deep-nesting"])
def test_decode_path_refuses_wrong_types_shapes_and_nan(blob: bytes) -> None:
    with pytest.raises(ValueError):
        decode_path(blob)


def test_decode_drive_refuses_wrong_counts_and_nan() -> None:
    good = encode_drive(a_drive())
    header, samples = good.split(b"\n", 1)
    nan = np.frombuffer(samples, "<f8").copy()
    nan[4] = np.nan
    for blob in [header + b"\n" + samples[:-8], header + b"\n" + samples + b"\0", header + b"\n" + nan.tobytes(),
                 b'["warp",1.0,3]\n' + samples, b'["ruckig",NaN,3]\n' + samples, b'["ruckig",1.0,0]\n',
                 b'["ruckig",2.0,3]\n' + samples, samples]:
        with pytest.raises(ValueError):
            decode_drive(blob)


# -- locations that cannot be used ---------------------------------------------------


@pytest.fixture
def open_folder() -> Iterator[Path]:
    """A folder every user can enter (pytest's own are private to their owner)."""
    folder = Path(tempfile.mkdtemp(prefix="mrcr-cache-test-"))
    folder.chmod(0o755)
    yield folder
    for inner in [folder, *folder.rglob("*")]:
        if inner.is_dir():
            inner.chmod(0o755)
    shutil.rmtree(folder)


def open_unprivileged(clutter: Scene, path: Path) -> tuple[str, str]:
    """Open ``path`` as a cache in a child process without root's power to write
    anywhere (as root, the child becomes ``nobody``); returns ("writable", "") if
    the location is writable all the same, ("opened", "") if the cache opened,
    else the error's class name and message."""
    context = multiprocessing.get_context("fork")
    receiver, sender = context.Pipe(duplex=False)

    def child() -> None:
        if os.geteuid() == 0:
            try:
                os.setgroups([])
                os.setgid(NOBODY)
                os.setuid(NOBODY)
            except PermissionError:  # root without the capability to switch users
                sender.send(("writable", ""))
                return
        # SQLite needs to write the file and, for its -wal and -shm files, the folder.
        if os.access(path.parent, os.W_OK) and (not path.exists() or os.access(path, os.W_OK)):
            sender.send(("writable", ""))
            return
        try:
            CostOracle(clutter, cache=path).close()
            sender.send(("opened", ""))
        except Exception as error:  # noqa: BLE001 -- reported to the parent as it is
            sender.send((type(error).__name__, str(error)))

    process = context.Process(target=child)
    process.start()
    process.join(60)
    assert process.exitcode == 0
    return receiver.recv()


def make_read_only_file(folder: Path) -> Path:
    path = folder / "oracle.db"
    OracleCache(path, {"scene": "any"}).close()
    path.chmod(0o444)
    return path


def make_read_only_folder(folder: Path) -> Path:
    inner = folder / "read-only"
    inner.mkdir()
    inner.chmod(0o555)
    return inner / "oracle.db"


def make_writable_file_in_a_read_only_folder(folder: Path) -> Path:
    inner = folder / "read-only"
    inner.mkdir()
    path = inner / "oracle.db"
    OracleCache(path, {"scene": "any"}).close()
    path.chmod(0o666)
    inner.chmod(0o555)
    return path


@pytest.mark.parametrize(("make", "expected"), [
    (make_read_only_file, "the file is not writable"),
    (make_read_only_folder, "the folder .* is not writable"),
    (make_writable_file_in_a_read_only_folder, "the folder .* is not writable"),
], ids=["read-only file", "read-only folder", "writable file, read-only folder"])
def test_an_unwritable_location_is_reported_as_such(clutter: Scene, open_folder: Path,
                                                    make: Callable[[Path], Path], expected: str) -> None:
    path = make(open_folder)
    kind, message = open_unprivileged(clutter, path)
    if kind == "writable":
        pytest.skip("cannot produce an unwritable location here (root that cannot switch to an unprivileged user)")
    assert kind == CacheNotWritableError.__name__, message
    assert message.startswith(f"oracle cache {path}: ") and "\n" not in message
    assert re.search(expected, message), message
    assert "corrupt" not in message and "delete" not in message


@pytest.mark.parametrize(("where", "expected"), [
    (lambda folder: folder, "is a folder, not a file"),
    (lambda folder: folder / "missing" / "oracle.db", "the folder .*missing does not exist"),
    (lambda folder: folder / "a-file" / "oracle.db", ".*a-file is a file, not a folder"),
], ids=["a folder", "missing parent", "parent is a file"])
def test_a_path_that_cannot_be_a_cache_file_is_reported_as_such(
        clutter: Scene, tmp_path: Path, where: Callable[[Path], Path], expected: str) -> None:
    (tmp_path / "a-file").write_text("not a folder")
    path = where(tmp_path)
    with pytest.raises(CacheNotWritableError) as raised:
        CostOracle(clutter, cache=path)
    message = str(raised.value)
    assert message.startswith(f"oracle cache {path}: ") and "\n" not in message
    assert re.search(expected, message), message


def test_a_file_that_is_not_a_database_is_called_corrupt(clutter: Scene, tmp_path: Path) -> None:
    path = tmp_path / "oracle.db"
    path.write_bytes(np.random.default_rng(0).bytes(8192))
    with pytest.raises(CacheCorruptError) as raised:
        CostOracle(clutter, cache=path)
    message = str(raised.value)
    assert message.startswith(f"oracle cache {path}: ") and "\n" not in message
    assert "corrupt" in message and "delete it" in message


def test_a_lock_held_too_long_is_called_a_lock_not_corruption(clutter: Scene, cache: Path) -> None:
    holder = sqlite3.connect(cache, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")  # another process writing, and never done
    try:
        with pytest.raises(OracleCacheError) as raised:
            OracleCache(cache, CostOracle(clutter).cache_namespace(), timeout=0.2)
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    message = str(raised.value)
    assert message.startswith(f"oracle cache {cache}: ") and "another process held the lock" in message
    assert not isinstance(raised.value, CacheCorruptError) and "corrupt" not in message
