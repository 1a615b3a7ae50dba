"""How the vg-rvo executor follows the booked schedule: the order, the times,
or (the default) the booked time or the order, whichever comes first."""

from __future__ import annotations

import pytest

from mrcr_ompl.execution.concurrent import robot_queues
from mrcr_ompl.motion.vg_rvo import VgRvoSettings, simulate
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.greedy import plan_greedy
from tests.helpers import ROOT


def _departures(name: str, schedule: str | None) -> list[tuple[int, float, float]]:
    """(booked rank, booked departure, executed departure) of every trip of greedy's
    plan with lookahead, in the order the robots left."""
    scene = Scene.load(ROOT / "scenes" / f"{name}.json")
    oracle = CostOracle(scene, model="vg-exit")
    plan = plan_greedy(oracle, True)
    queues = robot_queues(plan, len(scene.robots))
    booked = {(robot, queued.object_index): (queued.rank, queued.not_before)
              for robot, queue in enumerate(queues) for queued in queue}
    settings = VgRvoSettings() if schedule is None else VgRvoSettings(schedule=schedule)
    run = simulate(scene, oracle, queues, pick_time=oracle.pick_time, drop_time=oracle.drop_time, lookahead=True,
                   seed=0, settings=settings)
    assert run.simulation is not None
    left = sorted(run.simulation.departures_at, key=lambda departure: departure[2])
    assert len(left) == len(plan.trips)
    return [(*booked[(robot, object_index)], time) for robot, object_index, time in left]


@pytest.mark.parametrize("name", ["exp1/clutter-k2-n9-s0", "exp2/scattered-wide-k3-n10-s0"])
def test_under_the_order_rule_robots_leave_in_the_booked_order_and_may_leave_early(name):
    departures = _departures(name, "order")
    ranks = [rank for rank, _, _ in departures]
    assert ranks == sorted(ranks)
    # Not at the booked times: some trip leaves more than a second before its own.
    assert any(executed < booked - 1.0 for _, booked, executed in departures)


@pytest.mark.parametrize("name", ["exp1/clutter-k2-n9-s0", "exp2/scattered-wide-k3-n10-s0"])
def test_under_the_timetable_no_robot_leaves_before_its_booked_departure(name):
    departures = _departures(name, "timetable")
    assert all(executed >= booked - 1e-9 for _, booked, executed in departures)


@pytest.mark.parametrize("name", ["exp1/clutter-k2-n9-s0", "exp2/scattered-wide-k3-n10-s0"])
def test_by_default_a_trip_leaves_at_its_time_or_once_every_earlier_trip_has_left(name):
    departures = _departures(name, None)
    for place, (rank, booked, executed) in enumerate(departures):
        earlier_all_gone = all(other_rank > rank or other_executed <= executed
                               for other_rank, _, other_executed in departures)
        assert executed >= booked - 1e-9 or earlier_all_gone, (place, rank)
    assert any(executed < booked - 1.0 for _, booked, executed in departures)
