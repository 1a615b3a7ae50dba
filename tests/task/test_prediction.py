"""The predicted makespan: a plan's object orders timed with the prediction's terms."""

from __future__ import annotations

import dataclasses

import pytest

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.exit_reservation import CONGESTION_GROWTH, CONGESTION_PER_ROBOT, stretch_of
from mrcr_ompl.oracle.meetings import MEETING_PENALTY
from mrcr_ompl.oracle.prediction import PREDICTION, PredictionTerms
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.prediction import predicted_makespan
from mrcr_ompl.task.schedule import replay_sequences
from tests.helpers import ROOT

K2 = ROOT / "scenes" / "exp1" / "clutter-k2-n11-s0.json"
K4 = ROOT / "scenes" / "exp2" / "scattered-wide-k4-n10-s0.json"


def _area(scene: Scene) -> float:
    return scene.workspace.width * scene.workspace.height


def test_the_first_robot_beyond_the_free_ones_costs_per_robot_and_the_room_scales_it():
    assert stretch_of(1.0, 0.05, 1.0, free=1.0) == 1.0
    assert stretch_of(0.5, 0.05, 1.0, free=1.0) == 1.0
    assert stretch_of(2.0, 0.05, 1.0, free=1.0) == pytest.approx(1.05)
    # Two robots beyond the free one: 2 * 0.05 * (1 + 1.0 * 1), halved by the room.
    assert stretch_of(3.0, 0.05, 1.0, free=1.0, scale=0.5) == pytest.approx(1.1)
    # The search's stretch is unchanged by the new parameters' defaults.
    assert stretch_of(3.0) == pytest.approx(1.0 + CONGESTION_PER_ROBOT * 3.0 * (1.0 + CONGESTION_GROWTH * 2.0))


def test_with_the_search_terms_the_prediction_is_the_makespan_the_search_ranked_by():
    scene = Scene.load(K4)
    oracle = CostOracle(scene, model="vg-exit")
    plan = plan_greedy(oracle, True)
    searched = PredictionTerms(per_robot=CONGESTION_PER_ROBOT, growth=CONGESTION_GROWTH, free=0.0,
                               reference_area=_area(scene), meeting_cost=MEETING_PENALTY)
    assert predicted_makespan(oracle, plan.trips, True, searched) == pytest.approx(plan.predicted_makespan,
                                                                                   abs=1e-9)


def test_the_prediction_times_the_same_orders_with_its_own_terms():
    scene = Scene.load(K4)
    oracle = CostOracle(scene, model="vg-exit")
    plan = plan_greedy(oracle, True)
    separately = CostOracle(scene, model="vg-exit", congestion_per_robot=PREDICTION.per_robot,
                            congestion_growth=PREDICTION.growth, congestion_free=PREDICTION.free,
                            congestion_scale=PREDICTION.scale(scene), meeting_penalty=PREDICTION.meeting_cost)
    orders = [[trip.object_index for trip in plan.trips if trip.robot_index == robot]
              for robot in range(len(scene.robots))]
    expected = replay_sequences(separately, orders, True)
    assert expected is not None
    predicted = predicted_makespan(oracle, plan.trips, True)
    assert predicted == pytest.approx(expected.makespan, abs=1e-9)
    # Four robots in a room: the prediction is not the search's cautious timetable.
    assert abs(predicted - plan.predicted_makespan) > 1.0


def test_with_two_robots_the_prediction_is_faster_than_the_search_timetable():
    oracle = CostOracle(Scene.load(K2), model="vg-exit")
    plan = plan_greedy(oracle, True)
    # The one other robot is free: no congestion stretch at all, where the search adds 6 %.
    assert predicted_makespan(oracle, plan.trips, True) < plan.predicted_makespan - 1.0
    assert all(trip.stretch == 1.0 for trip in replay_sequences(
        oracle.predicting(), [[t.object_index for t in plan.trips if t.robot_index == robot] for robot in (0, 1)],
        True).trips())


def test_models_without_congestion_predict_with_the_timetable_they_searched():
    oracle = CostOracle(Scene.load(K2), model="vg")
    plan = plan_greedy(oracle, True)
    assert oracle.predicting() is oracle
    assert predicted_makespan(oracle, plan.trips, True) == plan.predicted_makespan


def test_the_predicting_oracle_leaves_the_search_oracle_and_its_file_alone(tmp_path):
    oracle = CostOracle(Scene.load(K2), model="vg-exit", cache=tmp_path / "cache.sqlite")
    predicting = oracle.predicting()
    assert (oracle.congestion_per_robot, oracle.congestion_free, oracle.meeting_penalty) == (
        CONGESTION_PER_ROBOT, 0.0, MEETING_PENALTY)
    assert predicting.congestion_free == PREDICTION.free
    assert predicting._disk is None and oracle._disk is not None
    predicting.close()
    plan_greedy(oracle, True)
    oracle.close()


def test_the_area_exponent_decides_how_the_room_scales_the_slow_down():
    scene = Scene.load(K4)
    terms = dataclasses.replace(PREDICTION, reference_area=2.0 * _area(scene))
    assert dataclasses.replace(terms, area_exponent=1.0).scale(scene) == pytest.approx(2.0)
    assert dataclasses.replace(terms, area_exponent=0.5).scale(scene) == pytest.approx(2.0 ** 0.5)
    assert dataclasses.replace(terms, area_exponent=0.0).scale(scene) == 1.0


@pytest.mark.parametrize("field", ["per_robot", "growth", "free", "meeting_cost", "reference_area", "area_exponent"])
def test_bad_prediction_terms_are_refused_by_name(field):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(PREDICTION, **{field: -1.0})


@pytest.mark.parametrize("field", ["congestion_free", "congestion_scale"])
def test_bad_congestion_terms_of_the_oracle_are_refused_by_name(field):
    with pytest.raises(ValueError, match=field):
        CostOracle(Scene.load(K2), model="vg-exit", **{field: float("nan")})
