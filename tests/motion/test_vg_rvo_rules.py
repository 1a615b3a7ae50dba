"""VG-RVO's rules one at a time, on a world built by hand: free spots, yields,
the waiting rule at the depot, the priority order and the braking invariant."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.ops import substring

from mrcr_ompl.motion.vg_rvo.departures import ExitPassages, departure_clear, pose_clear
from mrcr_ompl.motion.vg_rvo.guidance import preferred_velocity, sees_its_path, start_leg
from mrcr_ompl.motion.vg_rvo.safety import commit_in_order
from mrcr_ompl.motion.vg_rvo.settings import KEEPER_PATH_LOOKAHEAD, SPOT_CLEARANCE, YIELD_SPEED_FRACTION, VgRvoSettings
from mrcr_ompl.motion.vg_rvo.stalls import free_spot, priority, resolve_stall
from mrcr_ompl.motion.vg_rvo.state import Phase, Robot, World, Yield, bounding_box
from mrcr_ompl.scene import Scene
from tests.helpers import make_scene

DT = VgRvoSettings().time_step


def _world(scene: Scene) -> World:
    """Every robot of the scene standing at its parking spot, done."""
    robots = [Robot(index, robot.name, robot.radius, robot.max_speed, robot.max_accel, robot.reach,
                    np.array(robot.start[:2], float), np.zeros(2), [], phase=Phase.DONE)
              for index, robot in enumerate(scene.robots)]
    return World(scene, robots)


def _drive(world: World, index: int, waypoints: list[tuple[float, float]], phase: Phase = Phase.TRANSIT) -> Robot:
    """Put robot ``index`` at the first waypoint, on its way along them."""
    robot = world.robots[index]
    robot.position = np.array(waypoints[0], float)
    start_leg(world, robot, np.array(waypoints, float), phase, 0.0)
    return robot


@pytest.fixture
def room() -> Scene:
    # One object in a corner, out of every robot's way.
    return make_scene([{"name": "o1", "x": 0.5, "y": 4.5}], robots=3)


@pytest.mark.parametrize("position", [(2.5, 2.0), (2.2, 2.5), (3.0, 1.5), (3.2, 3.0)])
def test_a_free_spot_is_never_on_the_keepers_path(room, position):
    world = _world(room)
    keeper = _drive(world, 0, [(2.5, 4.2), (2.5, 0.3), (2.5, -1.0)])
    member = _drive(world, 1, [position, (4.0, 4.0)])
    spot = free_spot(world, member, keeper)
    assert spot is not None
    # The keeper's next metres of path, measured without the simulation's code.
    ahead = substring(shapely.LineString(keeper.waypoints), 0.0, KEEPER_PATH_LOOKAHEAD)
    assert ahead.distance(shapely.Point(spot)) >= member.radius + keeper.radius + SPOT_CLEARANCE - 1e-9
    assert world.visible(member, spot[None, :])[0]


def test_a_yield_to_a_free_spot_ends_with_the_robot_rejoining_its_path(room):
    world = _world(room)
    robot = _drive(world, 0, [(1.0, 1.0), (1.0, 4.0), (4.0, 4.0)])
    left_at, spot = np.array([1.0, 2.0]), np.array([1.8, 2.0])
    robot.position = left_at.copy()
    robot.yielding = Yield(until=1.0, origin=left_at.copy(), retreat=0, spot=spot)
    # While yielding it drives to the spot, slowly.
    velocity = preferred_velocity(world, robot, 0.5, DT)
    assert np.dot(velocity, spot - left_at) > 0.0
    assert np.linalg.norm(velocity) <= YIELD_SPEED_FRACTION * robot.max_speed + 1e-12
    # It waits there until the yield is over ...
    robot.position = spot.copy()
    assert np.linalg.norm(preferred_velocity(world, robot, 0.9, DT)) == 0.0
    # ... then rejoins its path at the furthest waypoint in sight, not back where it left it.
    velocity = preferred_velocity(world, robot, 1.0, DT)
    assert robot.yielding is None and robot.detour is None
    assert robot.aim == 2
    assert np.dot(velocity, robot.waypoints[2] - spot) > 0.0


def test_a_yield_without_a_free_spot_backs_off_then_resumes_its_path(room):
    world = _world(room)
    robot = _drive(world, 0, [(1.0, 1.0), (1.0, 2.5), (1.0, 4.0)])
    robot.aim, robot.position = 2, np.array([1.0, 2.6])
    robot.yielding = Yield(until=1.0, origin=robot.position.copy(), retreat=1, spot=None)
    # Backing off along its own path, towards the waypoint behind it.
    assert preferred_velocity(world, robot, 0.2, DT)[1] < 0.0
    # Once there it backs off to the one before.
    robot.position = np.array([1.0, 2.5])
    assert preferred_velocity(world, robot, 0.5, DT)[1] < 0.0
    assert robot.yielding is not None and robot.yielding.retreat == 0
    # The yield over, it drives on along its path from where it backed off to.
    velocity = preferred_velocity(world, robot, 1.0, DT)
    assert robot.yielding is None
    assert velocity[1] > 0.0 and robot.aim == 2


def test_a_robot_waits_at_the_depot_while_one_carrying_an_object_home_is_near_its_first_metres(room):
    world = _world(room)
    leaving = world.robots[0]
    path = np.array([leaving.position, (2.5, -0.2), (2.5, 3.0)])
    home_bound = world.robots[1]
    home_bound.phase = Phase.RETURNING
    home_bound.position = np.array([2.5, 0.3])     # on the first metres of the path
    assert not departure_clear(world, leaving, path)
    home_bound.position = np.array([2.5, 3.5])     # beyond them
    assert departure_clear(world, leaving, path)


def test_a_robot_waits_at_the_depot_while_one_that_just_left_is_beside_it(room):
    world = _world(room)
    leaving = world.robots[0]
    path = np.array([leaving.position, (2.5, -0.2), (2.5, 3.0)])
    just_left = world.robots[1]
    just_left.phase = Phase.OUTBOUND
    just_left.position = leaving.position + np.array([0.9, 0.0])
    assert not departure_clear(world, leaving, path)
    just_left.position = leaving.position + np.array([0.0, 1.5])
    assert departure_clear(world, leaving, path)


def test_a_robot_waits_at_the_depot_while_one_coming_home_would_meet_it_in_the_exit(room):
    world = _world(room)
    leaving = world.robots[0]
    path = np.array([leaving.position, (2.5, -0.2), (2.5, 3.0)])
    passages = ExitPassages(room)
    assert passages.capacity == 1
    # 1.5 m into the room: past the first metres of the path, so the waiting
    # rule lets it go, but it reaches the gap as the leaving robot does.
    _drive(world, 1, [(2.5, 1.5), (2.5, -0.3), (2.5, -1.4)], Phase.RETURNING)
    assert departure_clear(world, leaving, path)
    assert not passages.clear(world, leaving, path, 0.0, room.pick_duration)
    # From the back of the room it comes through long after the leaving robot.
    home_bound = _drive(world, 1, [(2.5, 4.5), (2.5, -0.3), (2.5, -1.4)], Phase.RETURNING)
    assert passages.clear(world, leaving, path, 0.0, room.pick_duration)
    home_bound.phase = Phase.DONE
    assert passages.clear(world, leaving, path, 0.0, room.pick_duration)


def test_the_exit_rule_waits_for_a_pick_near_the_exit_but_never_for_a_robot_that_awaits(room):
    world = _world(room)
    leaving = world.robots[0]
    path = np.array([leaving.position, (2.5, -0.2), (2.5, 3.0)])
    passages = ExitPassages(room)
    pick_time = 0.5
    picker = _drive(world, 1, [(2.5, -1.4), (2.5, 0.2), (2.5, 1.2)], Phase.OUTBOUND)
    picker.position, picker.aim = np.array([2.5, 1.2]), 2
    picker.phase, picker.event_end = Phase.PICKING, 0.5    # back through the gap in about 2 s
    assert not passages.clear(world, leaving, path, 0.0, pick_time)
    picker.event_end = 30.0
    assert passages.clear(world, leaving, path, 0.0, pick_time)
    # Driving out to a pick next to the exit: its return would meet the leaving robot ...
    picker.phase = Phase.OUTBOUND
    picker.position = np.array([2.5, 1.1])
    assert not passages.clear(world, leaving, path, 0.0, pick_time)
    # ... unless it awaits an object, which the leaving robot may be the one to lift.
    picker.awaited = 1 << 0
    assert passages.clear(world, leaving, path, 0.0, pick_time)


def test_priority_puts_an_awaited_robot_first_then_a_carrying_one_then_the_lower_index(room):
    world = _world(room)
    first, second, third = world.robots
    for robot in world.robots:
        robot.phase = Phase.OUTBOUND
    second.phase = Phase.RETURNING
    first.target = 0
    third.awaited = 1 << 0   # the third robot waits for the object the first goes to lift
    ranked = sorted(world.robots, key=lambda robot: priority(world, robot), reverse=True)
    assert [robot.name for robot in ranked] == [first.name, second.name, third.name]
    first.target = None
    ranked = sorted(world.robots, key=lambda robot: priority(world, robot), reverse=True)
    assert [robot.name for robot in ranked] == [second.name, first.name, third.name]


def _dense_min_distance(first: np.ndarray, second: np.ndarray, per_interval: int = 200) -> float:
    """Smallest distance (m) between two motions sampled at the same times, each
    holding its last sample, by dense sampling of the straight lines between."""
    length = max(len(first), len(second))
    first = np.vstack([first, np.repeat(first[-1:], length - len(first), axis=0)])
    second = np.vstack([second, np.repeat(second[-1:], length - len(second), axis=0)])
    fractions = np.linspace(0.0, 1.0, per_interval)[:, None, None]
    a = first[None, :-1] + fractions * (first[None, 1:] - first[None, :-1])
    b = second[None, :-1] + fractions * (second[None, 1:] - second[None, :-1])
    return float(np.linalg.norm(a - b, axis=2).min())


@pytest.mark.parametrize("gap", [1.35, 1.5, 2.0])
def test_robots_driving_at_each_other_commit_only_motions_that_can_still_stop_apart(room, gap):
    world = _world(room)
    south = _drive(world, 0, [(2.5, 2.0), (2.5, 4.0)])
    north = _drive(world, 1, [(2.5, 2.0 + gap), (2.5, 0.5)])
    south.velocity, north.velocity = np.array([0.0, 0.8]), np.array([0.0, -0.8])
    proposals = {south.index: south.velocity.copy(), north.index: north.velocity.copy()}
    committed = commit_in_order(world, [south, north], proposals, DT)
    # Each committed motion is the next step and the stop after it.
    distance = _dense_min_distance(committed[south.index].points, committed[north.index].points)
    assert distance >= south.radius + north.radius
    if gap == 1.35:
        # Both keeping their speed would not leave room to stop: the second committed gives way.
        assert south.last_choice == 0 and north.last_choice > 0


@pytest.fixture
def barrier() -> Scene:
    # A row of objects across the room from x = 1.5 to 3.5 at y = 3.
    return make_scene([{"name": f"o{i + 1}", "x": 1.65 + 0.3 * i, "y": 3.0} for i in range(7)], robots=3)


def _pocketed(world: World) -> Robot:
    """Robot 0 on a leg that ends south of the barrier, swept around its east end
    into the pocket north of it: its trail is the way it came."""
    robot = _drive(world, 0, [(2.0, 1.0), (2.0, 2.0)], Phase.OUTBOUND)
    corners = [(2.0, 2.0), (4.1, 2.0), (4.1, 3.6), (2.0, 3.6)]
    robot.trail = [np.array(point) for a, b in zip(corners, corners[1:])
                   for point in np.linspace(a, b, int(np.hypot(b[0] - a[0], b[1] - a[1]) / 0.1), endpoint=False)]
    robot.position = np.array(corners[-1], float)
    return robot


def test_a_lost_robot_drives_back_along_its_trail_until_it_sees_its_path(barrier):
    world = _world(barrier)
    robot = _pocketed(world)
    assert not sees_its_path(world, robot)
    # Not lost, it aims straight at its waypoint, through the barrier.
    assert preferred_velocity(world, robot, 0.0, DT)[1] < 0.0
    # Lost, it heads back the way it came: east, round the barrier's end.
    robot.lost = True
    velocity = preferred_velocity(world, robot, 0.0, DT)
    assert velocity[0] > 0.5 * robot.max_speed and robot.lost
    # Back where it sees its waypoint, it follows its path again.
    robot.position = np.array([4.1, 2.3])
    velocity = preferred_velocity(world, robot, 0.0, DT)
    assert not robot.lost and velocity[0] < 0.0


def test_a_stalled_robot_is_lost_only_when_it_sees_none_of_its_path_far_from_its_goal(barrier):
    world = _world(barrier)
    robot = _pocketed(world)
    resolve_stall(world, robot, 10.0, VgRvoSettings().stall_seconds, np.random.default_rng(0))
    assert robot.lost
    seeing = _drive(world, 1, [(4.5, 1.0), (4.5, 4.0)], Phase.OUTBOUND)
    resolve_stall(world, seeing, 10.0, VgRvoSettings().stall_seconds, np.random.default_rng(0))
    assert not seeing.lost


@pytest.mark.parametrize("seed", range(3))
def test_the_float_lookups_of_walls_and_objects_equal_the_array_ones(seed):
    # The executor's one-pair checks find their walls and objects through
    # bounding boxes of floats; they must see what the array lookups see,
    # removed objects included.
    rng = np.random.default_rng(seed)
    objects = [{"name": f"o{i}", "x": float(x), "y": float(y), "yaw": float(yaw)}
               for i, (x, y, yaw) in enumerate(zip(rng.uniform(0.6, 4.4, 8), rng.uniform(0.6, 4.4, 8),
                                                   rng.uniform(-np.pi, np.pi, 8)))]
    world = _world(make_scene(objects, robots=2))
    for removed in rng.choice(8, 3, replace=False).tolist():
        world.remove_object(removed)
    for _ in range(50):
        points = rng.uniform(-1.0, 6.0, (int(rng.integers(1, 5)), 2))
        inflation = float(rng.uniform(0.0, 1.0))
        box = bounding_box(points.tolist())
        assert box == (*points.min(axis=0).tolist(), *points.max(axis=0).tolist())
        walls = [tuple(wall) for wall in world.walls_near(points, inflation).reshape(-1, 4).tolist()]
        assert world.wall_floats_near(box, inflation) == walls
        assert [index for index, _ in world.footprints_near(box, inflation)] == \
            world.nearby_objects(points, inflation).tolist()


def test_the_pose_rule_waits_for_a_robot_picking_beside_its_grasp_pose_until_it_has_driven_clear(room):
    world = _world(room)
    leaving = world.robots[0]
    clashing = np.array([leaving.position, (2.5, -0.2), (2.9, 3.0)])     # its pose 0.4 m from the picker's
    apart = np.array([leaving.position, (2.5, -0.2), (3.8, 3.0)])        # 1.3 m from it
    picker = _drive(world, 1, [(2.5, -1.4), (2.5, 3.0)], Phase.OUTBOUND)
    picker.position, picker.aim = np.array([2.5, 3.0]), 1
    picker.phase, picker.event_end, picker.target = Phase.PICKING, 10.0, 0
    assert not pose_clear(world, leaving, clashing, 0.0, room.pick_duration)
    assert pose_clear(world, leaving, apart, 0.0, room.pick_duration)
    # Done picking before the leaving robot could be there (about 5 s from rest): it may go.
    picker.event_end = 2.0
    assert pose_clear(world, leaving, clashing, 0.0, room.pick_duration)
    # Driving out to the pose, 1 m short of it, it picks and drives clear only after the other arrives.
    picker.phase, picker.position = Phase.OUTBOUND, np.array([2.5, 2.0])
    assert not pose_clear(world, leaving, clashing, 0.0, 4.0)
    # Never for a robot on its way home.
    picker.phase = Phase.RETURNING
    assert pose_clear(world, leaving, clashing, 0.0, 4.0)


@pytest.mark.parametrize("spacing", [0.45, 0.65])
def test_robots_with_clashing_grasp_poses_pick_one_after_the_other_without_a_stall(spacing):
    from mrcr_ompl.execution.concurrent import execute_concurrently
    from mrcr_ompl.oracle import CostOracle
    from mrcr_ompl.task.greedy import plan_greedy

    # Two objects side by side at the back of the room: their grasp poses, on the
    # south side, are closer than two robot radii.
    scene = make_scene([{"name": "o1", "x": 2.5 - spacing / 2, "y": 3.0, "yaw": 1.5708},
                        {"name": "o2", "x": 2.5 + spacing / 2, "y": 3.0, "yaw": 1.5708}])
    oracle = CostOracle(scene, model="vg-exit")
    plan = plan_greedy(oracle, True)
    assert sorted(trip.robot_index for trip in plan.trips) == [0, 1]
    runs = {rule: execute_concurrently(oracle, plan, lookahead=True, seed=0, settings=VgRvoSettings(pose_rule=rule))
            for rule in (False, True)}
    assert all(run.solved for run in runs.values())
    first, second = sorted((event for event in runs[True].events if event.kind == "pick"), key=lambda e: e.start)
    assert second.start > first.end and runs[True].stats["stalls_resolved"] == 0
    # Without the rule the second robot drives into the first and the stall rule has to part them.
    assert runs[False].stats["stalls_resolved"] >= 1 and runs[False].makespan > runs[True].makespan
