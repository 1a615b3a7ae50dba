"""The exit-reservation model: passages never overbook the exit."""

from __future__ import annotations

import pytest

from mrcr_ompl.oracle import CostOracle, trip_samples
from mrcr_ompl.oracle.exit_reservation import HEAD_ON_DEPTH, HEAD_ON_MARGIN, ExitReservation, congestion_stretch
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.dp import plan_dp
from mrcr_ompl.task.greedy import plan_greedy
from tests.helpers import ROOT

SCENES = ROOT / "scenes"


def _most_at_once(windows: list[tuple[float, float]]) -> int:
    events = sorted([(s, 1) for s, _ in windows] + [(e, -1) for _, e in windows])
    count = most = 0
    for _, step in events:
        count += step
        most = max(most, count)
    return most


def test_capacity_follows_the_exit_width():
    narrow = ExitReservation.from_scene(Scene.load(SCENES / "exp1" / "clutter-k2-n9-s0.json"))
    wide = ExitReservation.from_scene(Scene.load(SCENES / "exp2" / "scattered-wide-k3-n10-s0.json"))
    assert (narrow.capacity, wide.capacity) == (1, 2)


def test_earliest_departure_waits_for_a_booked_passage():
    model = ExitReservation.from_scene(Scene.load(SCENES / "exp1" / "clutter-k2-n9-s0.json"))
    windows = [(1.0, 2.0), (10.0, 11.0)]
    assert model.earliest_departure(0.0, windows, ()) == 0.0
    assert model.earliest_departure(0.0, windows, ((5.0, 6.0),)) == 0.0
    assert model.earliest_departure(0.0, windows, ((0.5, 1.5),)) == pytest.approx(0.5, abs=1e-5)
    assert model.earliest_departure(0.0, windows, ((0.5, 1.5), (10.6, 12.0))) == pytest.approx(2.0, abs=1e-5)


@pytest.mark.parametrize("planner", [plan_greedy, plan_dp])
@pytest.mark.parametrize("name", ["exp1/clutter-k2-n7-s1", "exp2/scattered-wide-k3-n10-s0"])
def test_planned_passages_never_exceed_the_capacity(planner, name):
    scene = Scene.load(SCENES / f"{name}.json")
    oracle = CostOracle(scene, model="vg-exit", exit_rule="reservation")
    result = planner(oracle, True)
    assert result.solved
    windows = [w for trip in result.trips for w in trip.passages]
    # Two passages a trip, or one through the pick of a grasp pose inside the exit zone.
    assert all(len(trip.passages) in (1, 2) for trip in result.trips)
    assert _most_at_once([(s + 1e-7, e - 1e-7) for s, e in windows]) <= oracle.exit_model.capacity


def test_congestion_stretch_counts_overlapping_trips_and_pending_objects():
    window = (10.0, 20.0)
    assert congestion_stretch(window, (), 0, 4, 0.1, 0.0) == 1.0
    # Half the window overlapped by one trip, all of it by another.
    assert congestion_stretch(window, ((0.0, 15.0), (5.0, 30.0)), 0, 4, 0.1, 0.0) == pytest.approx(1.15)
    # Trips before or after the window do not count.
    assert congestion_stretch(window, ((0.0, 10.0), (20.0, 25.0)), 0, 4, 0.1, 0.0) == 1.0
    # Pending objects count as concurrent trips, up to the other robots there are.
    assert congestion_stretch(window, ((0.0, 15.0),), 2, 4, 0.1, 0.0) == pytest.approx(1.25)
    assert congestion_stretch(window, ((0.0, 30.0),), 9, 4, 0.1, 0.0) == pytest.approx(1.4)
    assert congestion_stretch(window, (), 9, 0, 0.1, 0.0) == 1.0


def test_each_further_robot_slows_the_others_more_with_growth():
    from mrcr_ompl.oracle.exit_reservation import stretch_of

    # One other robot: growth does not apply; four: each adds 3 growth steps.
    assert stretch_of(1.0, 0.1, 0.5) == pytest.approx(1.1)
    assert stretch_of(4.0, 0.1, 0.5) == pytest.approx(1.0 + 0.1 * 4 * (1 + 0.5 * 3))
    assert stretch_of(0.5, 0.1, 0.5) == pytest.approx(1.05)
    values = [stretch_of(m / 4, 0.06, 0.3) for m in range(0, 17)]
    assert values == sorted(values) and values[0] == 1.0
    assert congestion_stretch((10.0, 20.0), ((0.0, 30.0),), 9, 4, 0.1, 0.5) == pytest.approx(stretch_of(4.0, 0.1, 0.5))


def test_congestion_slows_scheduled_trips_but_not_the_name_api():
    scene = Scene.load(SCENES / "exp2" / "scattered-wide-k3-n10-s0.json")
    oracle = CostOracle(scene, model="vg-exit")
    alone = oracle.retrieval(0, 0, oracle.all_objects, 0.0)
    scheduled = oracle.retrieval(0, 0, oracle.all_objects, 0.0, busy=())
    # Nine objects wait and two other robots exist: two concurrent trips.
    assert scheduled.stretch == pytest.approx(1 + 2 * oracle.congestion_per_robot * (1 + oracle.congestion_growth))
    assert scheduled.lift - scheduled.departure == pytest.approx(
        scheduled.stretch * alone.drive.duration + oracle.pick_time)
    assert oracle.retrieval_time("r1", scene.objects[0].name, oracle.initial_world()) == pytest.approx(alone.end)
    with pytest.raises(ValueError, match="retrieval.stretch"):
        trip_samples(scheduled, oracle.pick_time, oracle.drop_time)


@pytest.mark.parametrize("value", [-0.1, float("nan")])
def test_congestion_constant_must_be_non_negative(value):
    scene = Scene.load(SCENES / "exp1" / "clutter-k2-n7-s1.json")
    with pytest.raises(ValueError, match="congestion_per_robot"):
        CostOracle(scene, model="vg-exit", congestion_per_robot=value)


@pytest.mark.parametrize("value", [-0.1, float("nan"), float("inf")])
def test_exit_zone_depth_must_be_finite_and_non_negative(value):
    scene = Scene.load(SCENES / "exp1" / "clutter-k2-n7-s1.json")
    with pytest.raises(ValueError, match="exit_zone_depth"):
        CostOracle(scene, model="vg-exit", exit_zone_depth=value)


def test_a_deeper_exit_zone_books_a_longer_passage_around_the_shallow_one():
    scene = Scene.load(SCENES / "exp1" / "clutter-k2-n7-s1.json")
    shallow = CostOracle(scene, model="vg-exit", exit_zone_depth=0.1)
    deep = CostOracle(scene, model="vg-exit", exit_zone_depth=0.5)
    assert deep.exit_model.zone_depth == 0.5
    path = shallow.path(0, 0, shallow.all_objects)
    assert path is not None
    (shallow_in, shallow_out), (deep_in, deep_out) = shallow.passage_windows(0, path), deep.passage_windows(0, path)
    # In on the way out of the depot, then back: each deep passage contains the shallow one.
    assert deep_in[0] < shallow_in[0] < shallow_in[1] < deep_in[1]
    assert deep_out[0] < shallow_out[0] < shallow_out[1] < deep_out[1]
    # The namespace of a persistent cache tells the two models apart.
    assert shallow.cache_namespace() != deep.cache_namespace()


def test_a_grasp_pose_in_the_exit_books_one_passage_through_the_pick():
    # Drive out of 10 s, pick of 3 s: in the zone from 4 s to 6 s on the way out...
    assert ExitReservation.trip_windows((4.0, 6.0), 10.0, 3.0) == [(4.0, 6.0), (17.0, 19.0)]
    # ... or from 8 s to the grasp pose, where it stands while it picks and until it leaves the zone again.
    assert ExitReservation.trip_windows((8.0, 10.0), 10.0, 3.0) == [(8.0, 15.0)]
    # Stretched drives, the pick unstretched.
    assert ExitReservation.trip_windows((8.0, 10.0), 10.0, 3.0, 1.5) == [(12.0, 21.0)]
    assert ExitReservation.trip_windows(None, 10.0, 3.0) == []


def test_the_head_on_rule_holds_a_passage_in_clear_of_passages_home_only():
    model = ExitReservation.from_scene(Scene.load(SCENES / "exp1" / "clutter-k2-n9-s0.json"))
    inbound = (2.0, 3.0)
    assert model.earliest_head_on(0.0, inbound, ()) == 0.0
    # A passage home long after the passage in, or one over before it with the margin to spare.
    assert model.earliest_head_on(0.0, inbound, ((10.0, 11.0),)) == 0.0
    assert model.earliest_head_on(0.0, inbound, ((0.5, 1.4),)) == 0.0
    # Within the margin of a passage home: in only once it is over, plus the margin.
    assert model.earliest_head_on(0.0, inbound, ((1.0, 2.2),), margin=0.5) == pytest.approx(0.7, abs=1e-5)
    assert model.earliest_head_on(0.0, inbound, ((3.4, 4.0),), margin=0.5) == pytest.approx(2.5, abs=1e-5)


def test_a_gap_two_robots_wide_lets_one_passage_home_by_a_passage_in():
    wide = ExitReservation.from_scene(Scene.load(SCENES / "exp2" / "scattered-wide-k3-n10-s0.json"))
    inbound = (2.0, 3.0)
    assert wide.earliest_head_on(0.0, inbound, ((2.0, 3.0),)) == 0.0
    # Two at once: in once the first of them is over, beside the second.
    assert wide.earliest_head_on(0.0, inbound, ((2.0, 3.0), (2.5, 5.0))) == pytest.approx(1.5, abs=1e-5)


def test_the_head_on_rule_books_passages_home_that_the_next_passage_in_keeps_clear_of():
    scene = Scene.load(SCENES / "exp1" / "clutter-k2-n9-s0.json")
    oracle = CostOracle(scene, model="vg-exit", exit_rule="head-on")
    assert oracle.exit_model.zone_depth == HEAD_ON_DEPTH
    result = plan_greedy(oracle, True)
    assert result.solved
    assert all(len(trip.passages) <= 1 for trip in result.trips)
    for trip in result.trips:
        window = oracle._passage(trip.robot_index, trip.path)
        if window is None:
            continue
        inbound, home = oracle.exit_model.inbound_and_home(window, trip.drive.duration, oracle.pick_time,
                                                           trip.stretch)
        assert trip.passages == ((trip.departure + home[0], trip.departure + home[1]),)
        enter, leave = trip.departure + inbound[0], trip.departure + inbound[1]
        for other in result.trips:
            if other.robot_index == trip.robot_index or other.departure >= trip.departure or not other.passages:
                continue
            start, end = other.passages[0]
            if start < trip.departure:       # over before this trip was decided: not booked against it
                continue
            assert not (enter < end + HEAD_ON_MARGIN - 1e-6 and start < leave + HEAD_ON_MARGIN - 1e-6)


def test_the_model_s_head_on_rule_uses_the_executor_s_exit_rule():
    from mrcr_ompl.motion.vg_rvo import settings

    assert (HEAD_ON_DEPTH, HEAD_ON_MARGIN) == (settings.EXIT_PASSAGE_DEPTH, settings.EXIT_PASSAGE_MARGIN)


def test_an_unknown_exit_rule_is_refused_by_name():
    scene = Scene.load(SCENES / "exp1" / "clutter-k2-n9-s0.json")
    with pytest.raises(ValueError, match="exit_rule: unknown rule 'sideways'"):
        CostOracle(scene, model="vg-exit", exit_rule="sideways")
