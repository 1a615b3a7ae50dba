"""The validator's reach rule: a pick is within radius + reach of the object and
its reach segment (robot centre to the object's nearest point) crosses no wall.

The scene is the validator tests' room: 5 m x 5 m, the exit gap x in [2, 3] on
the south wall, the depot x in [1.3, 3.7], y in [-1.6, 0]; robots of radius 0.35 m
and reach 0.25 m (so picks from at most 0.6 m); objects 0.4 m x 0.2 m.
"""

from __future__ import annotations

import pytest

from mrcr_ompl.scene import Scene
from mrcr_ompl.validate import ValidationReport, validate_plan
from tests.test_validate import PlanBuilder, make_scene

ROOM = 5.0  # side of the square room, in metres


def _world(side: str, along: float, inward: float) -> tuple[float, float]:
    """The point (m) ``along`` metres along the exit wall and ``inward`` metres into
    the room from it (negative: out into the depot), for an exit on ``side``."""
    if side == "south":
        return along, inward
    if side == "north":
        return along, ROOM - inward
    if side == "west":
        return inward, along
    return ROOM - inward, along


def _pick_from(scene: Scene, pose: tuple[float, float], object_name: str = "o1",
               via: tuple[tuple[float, float], ...] = ()) -> ValidationReport:
    """Validate the plan in which r1 drives (through ``via``) to ``pose``, picks the
    object there, drives back the same way and drops it where it started."""
    builder = PlanBuilder(scene)
    start = scene.robots[0].start[:2]
    for x, y in (*via, pose):
        builder.move("r1", x, y)
    builder.pick("r1", object_name)
    for x, y in (*reversed(via), start):
        builder.move("r1", x, y)
    builder.drop("r1", object_name)
    return validate_plan(builder.build(), scene)


def _reach_messages(report: ValidationReport) -> list[str]:
    return [violation.message for violation in report.violations if violation.rule == "reach"]


@pytest.mark.parametrize("side", ["south", "north", "west", "east"])
def test_robot_in_the_depot_cannot_reach_through_the_wall_beside_the_exit(side: str) -> None:
    # o1 lies just inside the room beside the gap; r1 never leaves the depot and
    # stands right behind the wall, 0.56 m from o1: near enough, but the wall is between.
    scene = make_scene(starts=[_world(side, 2.5, -0.8)], objects=[("o1", *_world(side, 1.7, 0.3))], side=side)
    report = _pick_from(scene, _world(side, 1.7, -0.36))
    assert report.rules == {"reach"}, report.summary()
    (violation,) = report.violations
    assert violation.robot == "r1" and violation.time is not None and violation.time > 0.0
    assert violation.message.startswith("r1's pick of o1 [")
    assert f"crosses the {side} wall beside the exit gap" in violation.message
    assert "reach segment" in violation.message


def test_hand_made_plan_below_the_lower_bound_is_refused() -> None:
    # The plan that once passed: o1 hugs the exit wall just west of the gap and r1
    # picks it from the depot right behind the wall, never entering the room.
    scene = make_scene(starts=[(1.7, -0.8)], objects=[("o1", 1.7, 0.15)])
    report = _pick_from(scene, (1.7, -0.36))
    assert report.rules == {"reach"}, report.summary()
    assert _reach_messages(report) == [
        "r1's pick of o1 [1.500, 3.500] s: the reach segment from the robot centre (1.7, -0.36) to the nearest "
        "point of o1 (1.7, 0.05) crosses the south wall beside the exit gap at (1.7, 0)"]


@pytest.mark.parametrize("depth", [0.0, -0.05, 0.1], ids=["in_the_gap_line", "depot_side", "room_side"])
def test_robot_standing_in_the_exit_gap_reaches_into_the_room(depth: float) -> None:
    scene = make_scene(starts=[(2.5, -0.8)], objects=[("o1", 2.5, 0.6)])
    report = _pick_from(scene, (2.5, depth))
    assert report.valid, report.summary()


def test_robot_in_the_exit_gap_reaches_over_the_gap_end_into_the_room() -> None:
    # o1 lies beside the gap; its nearest point (1.95, 0.15) is reached from
    # (2.4, 0) over the gap's west end, 0.13 m above it, inside the room.
    scene = make_scene(starts=[(2.4, -0.8)], objects=[("o1", 1.75, 0.25)])
    report = _pick_from(scene, (2.4, 0.0))
    assert report.valid, report.summary()


def test_robot_in_the_depot_reaches_through_the_open_gap() -> None:
    # From (2.45, -0.1) to o1's corner (2.0, 0.2) the segment passes the wall line
    # at x = 2.3, inside the gap: 0.54 m, within reach.
    scene = make_scene(starts=[(2.45, -0.8)], objects=[("o1", 1.8, 0.3)])
    report = _pick_from(scene, (2.45, -0.1))
    assert report.valid, report.summary()


@pytest.mark.parametrize(("offset", "crosses"), [(1e-4, False), (1e-5, False), (1e-6, True), (0.0, True),
                                                 (-1e-6, True), (-1e-4, True)])
def test_reach_grazing_the_gap_end_is_a_wall_crossing(offset: float, crosses: bool) -> None:
    # From the depot r1 reaches for o1's south-east corner (1.9, 0.05) past the
    # gap's west end (2, 0): its segment passes the wall line ``offset`` metres
    # east of that end (into the gap when positive). The gap end belongs to the
    # wall, and so does everything within 1e-6 m of it (the segment then passes
    # within 0.45 * offset of the end).
    scene = make_scene(starts=[(2.4, -1.0)], objects=[("o1", 1.7, 0.15)])
    report = _pick_from(scene, (2.4 + 5.0 * offset, -0.2))
    if crosses:
        assert report.rules == {"reach"}, report.summary()
        # Named where the segment first meets the room: in the gap, near its end, or on the wall.
        wall = "end of the exit gap (2, 0)" if offset >= 0.0 else "south wall beside the exit gap"
        assert wall in _reach_messages(report)[0]
    else:
        assert report.valid, report.summary()


@pytest.mark.parametrize(("depth", "crossing"), [
    (0.01, None),
    (1e-7, "the south wall at the end of the exit gap (2, 0)"),
    (0.0, "the south wall at the end of the exit gap (2, 0)"),
    (-1e-7, "the south wall beside the exit gap at (1.9, 0)"),
    (-0.01, "the south wall beside the exit gap at (1.9, 0)"),
])
def test_reach_along_the_exit_wall_line_past_the_gap_end(depth: float, crossing: str | None) -> None:
    # o1 lies on the wall just west of the gap (its bottom edge on y = 0); r1
    # stands in the gap at (2.4, depth) and reaches west for o1's edge at x = 1.9.
    # Inside the room its segment runs above the wall; on the gap line (within
    # 1e-6 m on the room side, or exactly) it runs along the wall through the gap
    # end; from the depot side it ends on the wall's outer face.
    scene = make_scene(starts=[(2.4, -0.8)], objects=[("o1", 1.7, 0.1)])
    report = _pick_from(scene, (2.4, depth))
    if crossing is None:
        assert report.valid, report.summary()
    else:
        assert report.rules == {"reach"}, report.summary()
        assert _reach_messages(report)[0].endswith(f"crosses {crossing}")


def test_reach_from_too_far_and_through_the_wall_reports_both() -> None:
    scene = make_scene(starts=[(1.7, -0.8)], objects=[("o1", 1.7, 0.4)])
    messages = _reach_messages(_pick_from(scene, (1.7, -0.36)))
    assert len(messages) == 2
    assert "from 0.66 m away" in messages[0] and "crosses the south wall" in messages[1]
