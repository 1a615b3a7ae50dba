"""The oracle's persistent SQLite cache (mrcr_ompl.oracle.cache) and the TAMP
adapters on top of the oracle (mrcr_ompl.tamp)."""

from __future__ import annotations

import math
import multiprocessing
import re
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mrcr_ompl.motion.roadmap import RoadmapSettings
from mrcr_ompl.oracle import CostOracle, RobotCommitment, WorldState
from mrcr_ompl.oracle.cache import OracleCache, OracleCacheError, canonical_json, key_sha256
from mrcr_ompl.scene import Scene
from mrcr_ompl.tamp import OracleCostFunction, can_retrieve, optimistic_retrieval_cost, retrieval_cost
from tests.helpers import ROOT

CLUTTER = ROOT / "scenes" / "exp1" / "clutter-k2-n11-s0.json"
BLOCKED_PAIR = ROOT / "scenes" / "special" / "blocked-pair.json"
EXAMPLE = ROOT / "examples" / "tamp_oracle.py"


def random_queries(scene: Scene, count: int, seed: int) -> list[tuple[int, int, int]]:
    """(robot, object, present objects mask) triples over random worlds."""
    rng = np.random.default_rng(seed)
    n = len(scene.objects)
    return [(int(rng.integers(len(scene.robots))), int(rng.integers(n)), int(rng.integers(1 << n)))
            for _ in range(count)]


def answer(oracle: CostOracle, query: tuple[int, int, int]) -> tuple | None:
    """A path query and its drive as plain comparable data."""
    path = oracle.path(*query)
    if path is None:
        return None
    drive = oracle.drive(query[0], path)
    return (path.nodes, path.waypoints.tobytes(), path.length, path.conflicts, path.base_pose, path.grasp,
            drive.t.tobytes(), drive.xy.tobytes(), drive.duration, drive.method)


def moved(scene: Scene, metres: float) -> Scene:
    data = scene.model_dump(mode="json")
    data["objects"][0]["x"] += metres
    return Scene.model_validate(data)


@pytest.fixture(scope="module")
def clutter() -> Scene:
    return Scene.load(CLUTTER)


@pytest.fixture(scope="module")
def fresh_answers(clutter: Scene) -> dict[tuple[int, int, int], tuple | None]:
    oracle = CostOracle(clutter)
    return {query: answer(oracle, query) for query in random_queries(clutter, 40, seed=1)}


def test_cached_answers_equal_uncached_and_a_second_oracle_reads_them_from_disk(
        clutter: Scene, fresh_answers: dict, tmp_path: Path) -> None:
    cache = tmp_path / "oracle.db"
    with CostOracle(clutter, cache=cache) as first:
        assert {query: answer(first, query) for query in fresh_answers} == fresh_answers
        assert first.stats.disk_hits == 0
    second = CostOracle(clutter, cache=cache)
    assert {query: answer(second, query) for query in fresh_answers} == fresh_answers
    assert second.stats.disk_hits > 0
    assert second.stats.dijkstra_runs == 0 and second.stats.timings == 0
    second.close()


@pytest.mark.parametrize("change", ["object moved 1 cm", "clearance margin", "corner tolerance"])
def test_changed_scene_or_settings_gets_no_stale_answers(clutter: Scene, fresh_answers: dict, tmp_path: Path,
                                                         change: str) -> None:
    cache = tmp_path / "oracle.db"
    with CostOracle(clutter, cache=cache) as original:
        for query in fresh_answers:
            answer(original, query)
    scene, settings = clutter, RoadmapSettings()
    if change == "object moved 1 cm":
        scene = moved(clutter, 0.01)
    elif change == "clearance margin":
        settings = RoadmapSettings(clearance_margin=0.035)
    else:
        settings = RoadmapSettings(corner_tolerance=0.012)
    expected = CostOracle(scene, settings=settings)
    with CostOracle(scene, settings=settings, cache=cache) as changed:
        for query in fresh_answers:
            assert answer(changed, query) == answer(expected, query)
        assert changed.stats.disk_hits == 0
    with sqlite3.connect(cache) as connection:
        assert connection.execute("SELECT COUNT(*) FROM namespaces").fetchone()[0] == 2


def _worker(cache: str, seed: int) -> list[tuple]:
    scene = Scene.load(CLUTTER)
    oracle = CostOracle(scene, cache=cache)
    results = []
    for number, query in enumerate(random_queries(scene, 30, seed)):
        results.append((query, answer(oracle, query)))
        if number % 3 == 0:
            oracle.flush()  # many small BEGIN IMMEDIATE transactions, interleaved with the others' reads
    oracle.close()
    return results


def test_concurrent_processes_share_one_file_without_lock_errors(clutter: Scene, tmp_path: Path) -> None:
    cache = str(tmp_path / "shared.db")
    # Four workers on three processes, two of them asking the same queries at once.
    with multiprocessing.get_context("fork").Pool(3) as pool:
        outcomes = pool.starmap(_worker, [(cache, seed % 2) for seed in range(4)])
    fresh = CostOracle(clutter)
    for results in outcomes:
        for query, cached in results:
            assert cached == answer(fresh, query)
    with sqlite3.connect(cache) as connection:
        assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert connection.execute("SELECT COUNT(*) FROM witnesses").fetchone()[0] > 0


def clutter_all(scene: Scene) -> int:
    return (1 << len(scene.objects)) - 1


def test_a_forked_child_opens_its_own_connection(clutter: Scene, tmp_path: Path) -> None:
    cache = str(tmp_path / "forked.db")
    oracle = CostOracle(clutter, cache=cache)
    answer(oracle, (0, 3, oracle.all_objects))  # rows pending in the parent
    context = multiprocessing.get_context("fork")
    child = context.Process(target=lambda: (answer(oracle, (1, 4, oracle.all_objects)), oracle.flush()))
    child.start()
    child.join(60)
    assert child.exitcode == 0
    oracle.close()
    # The parent's rows (written at close) and the child's (its flush) are both there.
    reader, fresh = CostOracle(clutter, cache=cache), CostOracle(clutter)
    for query in [(0, 3, clutter_all(clutter)), (1, 4, clutter_all(clutter))]:
        assert answer(reader, query) == answer(fresh, query)
    assert reader.stats.dijkstra_runs == 0 and reader.stats.disk_hits > 0
    reader.close()


def test_keys_fold_negative_zero_quantize_and_reject_nan(clutter: Scene, tmp_path: Path) -> None:
    assert canonical_json({"x": -0.0}) == canonical_json({"x": 0.0})
    assert key_sha256([0.1 + 0.2]) == key_sha256([0.3])
    assert key_sha256([0.30001]) != key_sha256([0.3])
    assert canonical_json({"b": 1, "a": (2.5, True)}) == '{"a":[2.5,true],"b":1}'
    with pytest.raises(ValueError, match="NaN"):
        canonical_json({"x": [1.0, float("nan")]})
    with pytest.raises(ValueError, match="NaN"):
        CostOracle(clutter, settings=RoadmapSettings(clearance_margin=float("nan")), cache=tmp_path / "nan.db")


def test_corrupt_file_error_names_the_file(clutter: Scene, tmp_path: Path) -> None:
    corrupt = tmp_path / "corrupt.db"
    corrupt.write_bytes(b"this is not sqlite at all" * 100)
    with pytest.raises(OracleCacheError, match=re.escape(str(corrupt))):
        CostOracle(clutter, cache=corrupt)


def test_foreign_sqlite_database_is_refused_by_name(clutter: Scene, tmp_path: Path) -> None:
    foreign = tmp_path / "foreign.db"
    with sqlite3.connect(foreign) as connection:
        connection.execute("CREATE TABLE invoices (id INTEGER)")
    connection.close()
    with pytest.raises(OracleCacheError, match=re.escape(str(foreign)) + ".*not an oracle cache"):
        CostOracle(clutter, cache=foreign)
    with sqlite3.connect(foreign) as connection:  # left untouched
        assert [row[0] for row in connection.execute("SELECT name FROM sqlite_master")] == ["invoices"]
    connection.close()


def test_optimistic_cost_is_below_every_retrieval_cost(clutter: Scene) -> None:
    oracle = CostOracle(clutter)
    cost = OracleCostFunction(oracle, lookahead=True)
    rng = np.random.default_rng(7)
    names = [o.name for o in clutter.objects]
    robots = [r.name for r in clutter.robots]
    checked = 0
    for _ in range(25):
        present = frozenset(name for name in names if rng.random() < 0.6) or frozenset(names[:1])
        target = sorted(present)[int(rng.integers(len(present)))]
        lifting = next((name for name in sorted(present) if name != target), None)
        world = WorldState(present, {robots[1]: RobotCommitment(0.0, lifting, 3.0)} if lifting else {}, time=2.0)
        for lookahead in (False, True):
            actual = retrieval_cost(oracle, world, robots[0], target, lookahead)
            assert actual >= 0.0
            assert math.isinf(actual) != can_retrieve(oracle, world, robots[0], target, lookahead)
            assert optimistic_retrieval_cost(oracle, robots[0], target) <= actual + 1e-9
            checked += not math.isinf(actual)
        assert cost(world, robots[0], target) == retrieval_cost(oracle, world, robots[0], target, True)
        assert cost.heuristic(robots[0], target) == optimistic_retrieval_cost(oracle, robots[0], target)
    assert checked > 10


def test_optimistic_cost_of_a_blocked_object_is_finite_and_below_its_cost_once_unblocked() -> None:
    oracle = CostOracle(Scene.load(BLOCKED_PAIR))
    world = oracle.initial_world()
    assert not can_retrieve(oracle, world, "r1", "o2")
    assert retrieval_cost(oracle, world, "r1", "o2") == math.inf
    unblocked = WorldState(frozenset({"o2"}), world.robots)
    assert optimistic_retrieval_cost(oracle, "r1", "o2") <= retrieval_cost(oracle, unblocked, "r1", "o2")


def _run_example(cache: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(EXAMPLE), "--cache", str(cache)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _disk_hits(output: str) -> int:
    return int(re.search(r"disk hits: (\d+)", output).group(1))


def test_example_runs_warm_from_the_cache_and_from_two_processes_at_once(tmp_path: Path) -> None:
    outputs = []
    for _ in range(2):
        stdout, stderr = _run_example(tmp_path / "sequential.db").communicate(timeout=60)
        assert stderr == "" or "Traceback" not in stderr, stderr
        outputs.append(stdout)
    assert _disk_hits(outputs[0]) == 0 and _disk_hits(outputs[1]) > 0
    answers = outputs[0].splitlines()[:-1]
    assert answers == outputs[1].splitlines()[:-1] and "accessible=True" in outputs[0]
    together = [_run_example(tmp_path / "together.db") for _ in range(2)]
    for process in together:
        stdout, stderr = process.communicate(timeout=60)
        assert process.returncode == 0, stderr
        assert stdout.splitlines()[:-1] == answers


@pytest.mark.parametrize("nodes", [(), (0,), (212, 203, 159, 95), tuple(np.arange(30, dtype=np.int64))])
def test_drive_keys_are_the_canonical_key_of_robot_and_nodes(nodes: tuple[int, ...]) -> None:
    for robot in (0, 3, np.int64(1)):
        assert OracleCache._drive_key(robot, nodes) == key_sha256({"robot": robot, "nodes": nodes})
