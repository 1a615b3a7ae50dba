"""The room meetings of the vg-exit model: which departure offsets two trips may not take."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.meetings import MEETING_MARGIN, Meetings, earliest_clear
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.dp import plan_dp
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.timing import TimedPath
from tests.helpers import ROOT, make_scene


def _straight(start: tuple[float, float], end: tuple[float, float], speed: float = 0.8) -> TimedPath:
    """A drive along a straight line at constant speed, sampled every 0.05 s."""
    length = float(np.hypot(end[0] - start[0], end[1] - start[1]))
    duration = length / speed
    t = np.linspace(0.0, duration, int(np.ceil(duration / 0.05)) + 1)
    xy = np.array(start) + (t / duration)[:, None] * (np.array(end) - np.array(start))
    return TimedPath(t, xy, duration, "ruckig")


def _trip(meetings: Meetings, robot: int, nodes: tuple[int, ...], drive: TimedPath):
    return (robot, nodes, meetings.shape(robot, nodes, drive), 1.0)


def _contains(intervals: list[tuple[float, float]], offset: float) -> bool:
    return any(low < offset < high for low, high in intervals)


@pytest.fixture
def corridor() -> Scene:
    # Two long thin boxes leave a corridor 1.0 m wide along y = 2.5, too narrow
    # for two robots of radius 0.35 side by side.
    return make_scene([{"name": "north", "x": 2.5, "y": 3.05, "length": 3.0, "width": 0.1},
                       {"name": "south", "x": 2.5, "y": 1.95, "length": 3.0, "width": 0.1}])


def test_trips_head_on_in_a_narrow_corridor_may_not_overlap_there(corridor):
    meetings = Meetings(corridor, pick_time=2.0, departures=False)
    east = _trip(meetings, 0, (1,), _straight((1.0, 2.5), (4.0, 2.5)))
    west = _trip(meetings, 1, (2,), _straight((4.0, 2.52), (1.0, 2.52)))
    forbidden = meetings.forbidden(east, west)
    # Leaving together they meet in the middle; leaving after the other's trip is back, never.
    assert _contains(forbidden, 0.0)
    whole_trip = 2 * 3.0 / 0.8 + 2.0
    assert not _contains(forbidden, whole_trip + MEETING_MARGIN + 0.1)
    assert not _contains(forbidden, -(whole_trip + MEETING_MARGIN + 0.1))


def test_trips_head_on_in_the_open_or_one_behind_the_other_do_not_meet(corridor):
    # Room meetings only: these trips start in the room, where the waiting rule at the depot means nothing.
    meetings = Meetings(make_scene([{"name": "o1", "x": 0.5, "y": 4.5}]), pick_time=2.0, departures=False)
    east = _trip(meetings, 0, (1,), _straight((1.0, 2.5), (4.0, 2.5)))
    west = _trip(meetings, 1, (2,), _straight((4.0, 2.52), (1.0, 2.52)))
    assert meetings.forbidden(east, west) == []
    # In the corridor, a robot following another a second behind does not meet it
    # on the way out (they drive the same way) ...
    narrow = Meetings(corridor, pick_time=2.0, departures=False)
    ahead = _trip(narrow, 0, (1,), _straight((1.0, 2.5), (4.0, 2.5)))
    behind = _trip(narrow, 1, (2,), _straight((1.0, 2.52), (3.0, 2.52)))
    forbidden = narrow.forbidden(behind, ahead)
    assert not _contains(forbidden, 1.0)
    # ... but it would meet it coming back if it left once the first stood picking.
    assert _contains(forbidden, 3.0 / 0.8 + 1.0)


def test_a_robot_may_not_pass_through_another_standing_at_its_pick_in_a_corridor(corridor):
    meetings = Meetings(corridor, pick_time=2.0, departures=False)
    # The first robot picks in the middle of the corridor; the second drives through it.
    picker = _trip(meetings, 0, (1,), _straight((1.0, 2.5), (2.5, 2.5)))
    through = _trip(meetings, 1, (2,), _straight((1.0, 2.52), (4.0, 2.52)))
    # Both reach the middle 1.875 s after leaving; the picker stands there 2 s. Leaving
    # a second after it, the other robot would drive into it.
    assert _contains(meetings.forbidden(through, picker), 1.0)
    assert not _contains(meetings.forbidden(through, picker), 2 * 1.5 / 0.8 + 2.0 + MEETING_MARGIN + 0.1)


def test_earliest_clear_leaves_every_forbidden_interval():
    forbidden = [(10.0, [(-1.0, 2.0), (5.0, 6.0)]), (20.0, [(-3.0, -1.0)])]
    assert earliest_clear(0.0, forbidden) == 0.0
    assert earliest_clear(9.5, forbidden) == pytest.approx(12.0, abs=1e-5)
    # Out of the first robot's interval into the second's and out again.
    assert earliest_clear(17.5, [(10.0, [(7.0, 9.5)]), (20.0, [(-1.0, 1.0)])]) == pytest.approx(21.0, abs=1e-5)


@pytest.mark.parametrize("planner", [plan_greedy, plan_dp])
@pytest.mark.parametrize("name", ["exp1/clutter-k2-n9-s0", "exp2/scattered-wide-k3-n10-s0"])
def test_planned_trips_of_different_robots_never_meet_when_meetings_hold_departures(planner, name):
    scene = Scene.load(ROOT / "scenes" / f"{name}.json")
    oracle = CostOracle(scene, model="vg-exit", meeting_penalty=None)
    result = planner(oracle, True)
    assert result.solved
    meetings = oracle.meetings
    checked = 0
    for first, second in itertools.permutations(result.trips, 2):
        if first.robot_index == second.robot_index:
            continue
        # Only the trip decided later was kept clear of the earlier one under way.
        if not (second.departure <= first.departure < second.end):
            continue
        shapes = [(trip.robot_index, trip.path.nodes, meetings.shape(trip.robot_index, trip.path.nodes, trip.drive),
                   trip.stretch) for trip in (first, second)]
        assert not _contains(meetings.forbidden(*shapes), first.departure - second.departure)
        checked += 1
    assert checked > 0


def test_room_meetings_and_waiting_rules_can_be_switched_off_and_only_vg_exit_has_them():
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n9-s0.json")
    both = CostOracle(scene, model="vg-exit").meetings
    assert both is not None and both.room and both.departures
    depot_only = CostOracle(scene, model="vg-exit", room_meetings=False).meetings
    assert depot_only is not None and not depot_only.room and depot_only.departures
    assert CostOracle(scene, model="vg-exit", room_meetings=False, waiting_rules=False).meetings is None
    assert CostOracle(scene, model="vg").meetings is None
    assert not CostOracle(scene, model="vg").waiting_rules


def _homecoming() -> tuple[Meetings, Meetings, tuple, tuple, float]:
    """Two trips side by side, 0.5 m apart: robot 0 leaves from (2.0, -1.4) and
    robot 1 from (2.5, -1.4), both straight north through the exit."""
    scene = make_scene([{"name": "o1", "x": 0.5, "y": 4.5}])
    with_rules, without = Meetings(scene, pick_time=2.0), Meetings(scene, pick_time=2.0, departures=False)
    first = _straight((2.0, -1.4), (2.0, 3.0))
    second = _straight((2.5, -1.4), (2.5, 3.0))
    return with_rules, without, first, second, 4.4 / 0.8


def test_no_departure_while_another_robot_comes_home_past_the_first_metres_of_the_path():
    with_rules, without, first, second, drive = _homecoming()
    leaving, coming = _trip(with_rules, 0, (1,), first), _trip(with_rules, 1, (2,), second)
    forbidden = with_rules.forbidden(leaving, coming)
    home = 2 * drive + 2.0
    # Robot 1 is on its last metres home just before its drive back ends: robot 0 may not leave then ...
    assert _contains(forbidden, home - 0.5)
    # ... nor beside it as it leaves, but may once it is home, or well before it left.
    assert _contains(forbidden, 0.2)
    assert not _contains(forbidden, home + MEETING_MARGIN + 0.1)
    assert not _contains(forbidden, drive)
    # Neither is a room meeting (those are the two passages of the exit, head-on).
    room_only = without.forbidden(_trip(without, 0, (1,), first), _trip(without, 1, (2,), second))
    assert not _contains(room_only, home - 0.5) and not _contains(room_only, 0.2)
    assert all(any(low <= a and b <= high for low, high in forbidden) for a, b in room_only)


def test_the_waiting_rule_follows_a_stretched_trip_and_is_the_same_from_either_side():
    with_rules, _, first, second, drive = _homecoming()
    leaving = _trip(with_rules, 0, (1,), first)
    coming = (1, (2,), with_rules.shape(1, (2,), second), 1.2)
    stretched = with_rules.forbidden(leaving, coming)
    # Robot 1 comes home 1.2 times slower: held on its stretched last metres, free once it is home.
    home = 2 * drive * 1.2 + 2.0
    assert _contains(stretched, home - 0.5)
    assert not _contains(stretched, home + MEETING_MARGIN + 0.1)
    reverse = with_rules.forbidden(coming, leaving)
    for offset in np.linspace(-30.0, 30.0, 241):
        assert _contains(stretched, offset) == _contains(reverse, -offset)


def test_the_model_s_waiting_rule_uses_the_executor_s_distances():
    from mrcr_ompl.motion.vg_rvo import settings
    from mrcr_ompl.oracle import meetings

    assert meetings.DEPARTURE_LOOKAHEAD == settings.DEPARTURE_LOOKAHEAD
    assert meetings.DEPARTURE_CLEARANCE == settings.DEPARTURE_CLEARANCE
    assert meetings.POSE_CLEARANCE == settings.POSE_CLEARANCE


@pytest.mark.parametrize("pose_gap", [0.4, 0.6])
def test_trips_to_clashing_grasp_poses_may_not_stand_there_at_once(pose_gap):
    # Held at departure like the waiting rule at the depot (the executor's pose
    # rule), not a room meeting; the trips start in the room, clear of the depot.
    scene = make_scene([{"name": "o1", "x": 0.5, "y": 4.5}])
    meetings = Meetings(scene, pick_time=2.0)
    west = _straight((0.6, 0.6), (2.5 - pose_gap / 2, 4.0))
    east = _straight((4.4, 0.6), (2.5 + pose_gap / 2, 4.0))
    forbidden = meetings.forbidden(_trip(meetings, 0, (1,), west), _trip(meetings, 1, (2,), east), room=False)
    # Together they would stand side by side, closer than two radii: not both at once, ...
    assert _contains(forbidden, 0.0) and _contains(forbidden, 1.5) and _contains(forbidden, -1.5)
    # ... but one may arrive once the other has picked and left.
    assert not _contains(forbidden, 2.0 + 2.0 + MEETING_MARGIN + 0.1)
    assert not _contains(forbidden, -(2.0 + 2.0 + MEETING_MARGIN + 0.1))
    apart = Meetings(scene, pick_time=2.0)
    far_west, far_east = _straight((0.6, 0.6), (1.9, 4.0)), _straight((4.4, 0.6), (3.1, 4.0))
    assert apart.forbidden(_trip(apart, 0, (1,), far_west), _trip(apart, 1, (2,), far_east), room=False) == []


def test_the_name_api_keeps_a_new_trip_clear_of_the_one_under_way():
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n9-s0.json")
    oracle = CostOracle(scene, model="vg-exit")
    plan = plan_greedy(oracle, True)
    world = oracle.initial_world()
    for trip in plan.trips:
        robot = scene.robots[trip.robot_index].name
        world = oracle.apply(world, robot, scene.objects[trip.object_index].name, lookahead=True)
        commitment = world.robots[robot]
        # The world records the trip's route, so that the next decision sees it.
        assert commitment.route == trip.path.nodes and commitment.departure == pytest.approx(trip.departure)
    assert world.makespan == pytest.approx(plan.predicted_makespan)


def _lost(oracle: CostOracle, trip) -> float:
    """What the model added to a trip beyond its stretched drives, pick and drop (s)."""
    return trip.end - trip.departure - 2 * trip.drive.duration * trip.stretch - oracle.pick_time - oracle.drop_time


@pytest.mark.parametrize("name", ["clutter-k2-n9-s1", "clutter-k2-n9-s4", "scattered-k2-n9-s0"])
def test_a_meeting_penalty_costs_each_meeting_its_seconds_instead_of_holding_the_departure(name):
    scene = Scene.load(ROOT / "scenes" / "exp1" / f"{name}.json")
    oracle = CostOracle(scene, model="vg-exit", exit_rule="head-on", meeting_penalty=4.0)
    lost = [_lost(oracle, trip) for trip in plan_greedy(oracle, True).trips]
    assert all(abs(value / 4.0 - round(value / 4.0)) < 1e-6 and value > -1e-6 for value in lost)
    assert any(value > 1.0 for value in lost)
    # A free meeting is no meeting: penalty 0 plans as if room meetings were ignored.
    free = plan_greedy(CostOracle(scene, model="vg-exit", exit_rule="head-on", meeting_penalty=0.0), True)
    ignored = plan_greedy(CostOracle(scene, model="vg-exit", exit_rule="head-on", room_meetings=False), True)
    assert [(t.robot_index, t.object_index, t.departure, t.end) for t in free.trips] == \
        [(t.robot_index, t.object_index, t.departure, t.end) for t in ignored.trips]


def test_the_depot_rule_and_the_room_meetings_can_be_asked_for_apart(corridor):
    meetings = Meetings(corridor, pick_time=2.0)
    east = _trip(meetings, 0, (1,), _straight((1.0, 2.5), (4.0, 2.5)))
    west = _trip(meetings, 1, (2,), _straight((4.0, 2.52), (1.0, 2.52)))
    both = meetings.forbidden(east, west)
    room = meetings.forbidden(east, west, departures=False)
    assert room == Meetings(corridor, pick_time=2.0, departures=False).forbidden(east, west)
    assert meetings.forbidden(east, west, room=False, departures=False) == []
    for offset in np.linspace(-20.0, 20.0, 401):
        assert _contains(both, offset) == (_contains(room, offset)
                                           or _contains(meetings.forbidden(east, west, room=False), offset))


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf")])
def test_the_meeting_penalty_must_be_finite_and_non_negative(value):
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n9-s0.json")
    with pytest.raises(ValueError, match="meeting_penalty"):
        CostOracle(scene, model="vg-exit", meeting_penalty=value)
