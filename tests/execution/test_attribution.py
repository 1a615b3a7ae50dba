"""Where executed time goes that the model did not predict: the causes add up."""

from __future__ import annotations

from dataclasses import asdict

import pytest

from mrcr_ompl.execution.attribution import CAUSES, attribute_trips, summarize_trips
from mrcr_ompl.execution.concurrent import execute_concurrently, robot_queues
from mrcr_ompl.motion.vg_rvo import VgRvoSettings, simulate
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.prediction import predicted_trips
from tests.helpers import ROOT

SCENE = ROOT / "scenes" / "exp2" / "scattered-wide-k4-n10-s0.json"


@pytest.fixture(scope="module")
def executed():
    scene = Scene.load(SCENE)
    oracle = CostOracle(scene, model="vg-exit")
    plan = plan_greedy(oracle, True)
    run = simulate(scene, oracle, robot_queues(plan, len(scene.robots)), pick_time=oracle.pick_time,
                   drop_time=oracle.drop_time, lookahead=True, seed=0, settings=VgRvoSettings(), deadline=None)
    return scene, oracle, plan, run.simulation


def test_each_robots_causes_add_up_to_how_much_later_than_predicted_its_last_drop_ends(executed):
    scene, oracle, plan, simulation = executed
    predicted = predicted_trips(oracle, plan.trips, True)
    times = attribute_trips(scene, predicted, simulation, oracle.pick_time, oracle.drop_time)
    for index, robot in enumerate(scene.robots):
        mine = [(trip, spent) for trip, spent in zip(predicted, times) if trip.robot_index == index]
        late = sum(sum(asdict(spent)[cause] for cause in CAUSES if cause != "model_allowance")
                   - spent.model_allowance for _, spent in mine)
        last_drop = max(event.end for event in simulation.events if event.robot == robot.name)
        # Up to a few simulation steps of rounding per trip.
        assert late == pytest.approx(last_drop - max(trip.end for trip, _ in mine), abs=0.05 * len(mine))


def test_the_plans_breakdown_is_measured_against_the_prediction_not_the_search(executed):
    scene, oracle, plan, simulation = executed
    result = execute_concurrently(oracle, plan, lookahead=True, seed=0)
    against = {name: summarize_trips(attribute_trips(scene, trips, simulation, oracle.pick_time, oracle.drop_time))
               for name, trips in (("prediction", predicted_trips(oracle, plan.trips, True)),
                                   ("search", plan.trips))}
    assert result.stats["time_breakdown"] == against["prediction"]
    # The search's caution is a larger allowance than the prediction's.
    assert against["search"]["model_allowance"] > against["prediction"]["model_allowance"] + 0.1
