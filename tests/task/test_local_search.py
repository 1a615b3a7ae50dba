"""Iterated local search on the cost model: neighbours are plans, the optima it
returns are local optima no worse than where it started, and its budget binds."""

from __future__ import annotations

import itertools

import pytest

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.local_search import model_optima, neighbours
from mrcr_ompl.task.result import assignment_key
from mrcr_ompl.task.schedule import replay, replay_sequences
from tests.helpers import ROOT, make_scene, random_objects


@pytest.fixture(scope="module", params=[(2, 7, 31), (3, 7, 32)], ids=["k2", "k3"])
def oracle(request) -> CostOracle:
    robots, objects, seed = request.param
    scene = make_scene(random_objects(objects, seed=seed, spacing=0.8), robots=robots, name=f"ils-{seed}")
    return CostOracle(scene, model="vg-exit")


def _greedy_sequences(oracle: CostOracle) -> tuple[tuple[int, ...], ...]:
    return assignment_key(plan_greedy(oracle, True).trips, len(oracle.scene.robots))


def test_every_neighbour_removes_every_object_once_and_differs_from_the_plan():
    plan = ((0, 1, 2), (3, 4))
    found = list(neighbours(plan))
    assert len(found) == len(set(found)) and plan not in found
    for candidate in found:
        assert sorted(itertools.chain(*candidate)) == [0, 1, 2, 3, 4]
    # Moves (3 objects to 3 places, 2 objects to 4 places), cross swaps (3 x 2) and
    # adjacent swaps (2 + 1), less the duplicates among them.
    assert ((1, 2), (0, 3, 4)) in found and ((3, 1, 2), (0, 4)) in found and ((1, 0, 2), (3, 4)) in found
    assert len(found) <= 3 * 3 + 2 * 4 + 3 * 2 + 3


def test_the_optima_are_local_optima_best_first_and_no_worse_than_the_start(oracle):
    start = _greedy_sequences(oracle)
    start_makespan = replay_sequences(oracle, start, True).makespan
    optima = model_optima(oracle, [start], True, seed=3, evaluations=3000)
    assert optima
    makespans = [state.makespan for state in optima]
    assert makespans == sorted(makespans) and makespans[0] <= start_makespan + 1e-9
    robots = len(oracle.scene.robots)
    keys = [assignment_key(state.trips(), robots) for state in optima]
    assert len(set(keys)) == len(keys)
    for state, key in zip(optima, keys):
        # Each is the model's schedule of its own sequences...
        assert replay_sequences(oracle, key, True).makespan == pytest.approx(state.makespan, abs=1e-9)
        # ...and no plan one move away is faster (the budget was enough to finish the descents).
        for neighbour in neighbours(key):
            replayed = replay_sequences(oracle, neighbour, True)
            assert replayed is None or replayed.makespan >= state.makespan - 1e-9


def test_the_same_seed_gives_the_same_optima(oracle):
    start = _greedy_sequences(oracle)
    robots = len(oracle.scene.robots)
    first, second = (model_optima(oracle, [start], True, seed=5, evaluations=800) for _ in range(2))
    assert [assignment_key(s.trips(), robots) for s in first] == [assignment_key(s.trips(), robots) for s in second]


def test_a_budget_of_one_evaluation_returns_the_start_as_it_is(oracle):
    start = _greedy_sequences(oracle)
    optima = model_optima(oracle, [start], True, seed=0, evaluations=1)
    assert [assignment_key(state.trips(), len(oracle.scene.robots)) for state in optima] == [start]


def test_a_deadline_in_the_past_returns_the_starts_unchanged(oracle):
    start = _greedy_sequences(oracle)
    assert model_optima(oracle, [start], True, seed=0, evaluations=1000, deadline=0.0) == []


def test_starts_that_deadlock_are_skipped():
    oracle = CostOracle(Scene.load(ROOT / "scenes" / "special" / "blocked-pair.json"))
    # o2 (index 1) is reachable only once o1 (index 0) is gone: one robot taking o2 first deadlocks.
    deadlocked = ((1, 0), ())
    assert replay_sequences(oracle, deadlocked, False) is None
    assert model_optima(oracle, [deadlocked], False, seed=0, evaluations=100) == []
    optima = model_optima(oracle, [deadlocked, ((0, 1), ())], False, seed=0, evaluations=100)
    assert optima and all(state.makespan < float("inf") for state in optima)


@pytest.mark.parametrize("sequences", [((), ()), ((0,),)], ids=["no-objects", "one-robot-one-object"])
def test_a_plan_without_neighbours_is_its_own_optimum(sequences):
    robots = len(sequences)
    objects = [{"name": "o1", "x": 2.5, "y": 3.0}] if any(sequences) else []
    oracle = CostOracle(make_scene(objects, robots=robots, name="tiny"), model="vg-exit")
    assert list(neighbours(sequences)) == []
    optima = model_optima(oracle, [sequences], True, seed=0, evaluations=100)
    assert [assignment_key(state.trips(), robots) for state in optima] == [sequences]


@pytest.mark.parametrize("evaluations", [0, -3, 2.5, True])
def test_a_bad_evaluation_budget_is_refused_by_name(oracle, evaluations):
    with pytest.raises(ValueError, match="evaluations"):
        model_optima(oracle, [_greedy_sequences(oracle)], True, seed=0, evaluations=evaluations)


def test_a_replay_near_another_plan_gives_the_schedule_replayed_from_the_start(oracle):
    current = _greedy_sequences(oracle)
    near = replay(oracle, current, True)
    assert near is not None and near.state.makespan == replay_sequences(oracle, current, True).makespan
    checked = reused = 0
    for neighbour in itertools.islice(neighbours(current), 0, None, 3):
        alone, resumed = replay(oracle, neighbour, True), replay(oracle, neighbour, True, near)
        assert (alone is None) == (resumed is None)
        if alone is None or resumed is None:
            continue
        assert resumed.state.makespan == alone.state.makespan
        assert [(t.robot_index, t.object_index, t.departure, t.end) for t in resumed.state.trips()] == \
            [(t.robot_index, t.object_index, t.departure, t.end) for t in alone.state.trips()]
        assert resumed.positions == alone.positions
        checked += 1
        reused += resumed.states[1] is near.states[1]
    assert checked >= 10 and reused >= 1
    # The same plan again is the replay it is near.
    assert replay(oracle, current, True, near).state is near.state
