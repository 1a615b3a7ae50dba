"""Scene generators: determinism, spacing rules, depot layout and the special structures.

Geometry is checked with shapely, independently of the generator's own
separating-axis code.
"""

from __future__ import annotations

import importlib.util
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon, box

from mrcr_ompl.generate import (
    EXIT_SIDES,
    YOUBOT,
    blocked_pair,
    boxed_in,
    default_exit_width,
    exits_on_each_wall,
    footprint_corners,
    footprint_gaps,
    generate_scene,
    special_scenes,
)
from mrcr_ompl.scene import Scene, SceneError
from tests.helpers import ROOT

ROBOT_DIAMETER = 2 * YOUBOT.radius
#: Coordinates are rounded to 0.1 mm; allow for that in spacing checks.
ROUNDING = 2e-4
#: A disc radius with the motion planner's margin, for "is reachable" checks.
PLANNING_RADIUS = 0.38
TOOL = ROOT / "tools" / "make_special_scenes.py"


def footprints(scene: Scene) -> list[Polygon]:
    return [Polygon(scene_object.corners()) for scene_object in scene.objects]


def pairwise_gaps(scene: Scene) -> np.ndarray:
    polygons = np.array(footprints(scene), dtype=object)
    gaps = shapely.distance(polygons[:, None], polygons[None, :])
    np.fill_diagonal(gaps, np.inf)
    return gaps


def inward_direction(side: str) -> tuple[float, float]:
    return {"south": (0.0, 1.0), "north": (0.0, -1.0), "west": (1.0, 0.0), "east": (-1.0, 0.0)}[side]


def reachable_free_space(scene: Scene, radius: float, removed: tuple[str, ...] = ()):
    """Robot centres that a disc of ``radius`` can reach from the exit, as a shapely geometry."""
    room = box(radius, radius, scene.workspace.width - radius, scene.workspace.height - radius)
    obstacles = [Polygon(o.corners()).buffer(radius, quad_segs=32) for o in scene.objects if o.name not in removed]
    free = room.difference(shapely.union_all(obstacles)) if obstacles else room
    (x0, y0), (x1, y1) = scene.exit_segment()
    dx, dy = inward_direction(scene.exit.side)
    entry = Point((x0 + x1) / 2 + dx * (radius + 0.01), (y0 + y1) / 2 + dy * (radius + 0.01))
    for part in getattr(free, "geoms", [free]):
        if part.buffer(1e-9).contains(entry):
            return part
    return Polygon()


def accessible(scene: Scene, name: str, radius: float, removed: tuple[str, ...] = ()) -> bool:
    """Whether some reachable robot centre is within radius + reach of the object
    (the scene format's reach rule, the most permissive grasp model)."""
    target = Polygon(scene.objects[scene.object_index(name)].corners())
    within_reach = target.buffer(radius + scene.robots[0].reach, quad_segs=32)
    return reachable_free_space(scene, radius, removed).intersection(within_reach).area > 1e-6


def check_robots_parked_in_depot(scene: Scene) -> None:
    xmin, ymin, xmax, ymax = scene.depot_bounds()
    radius = scene.robots[0].radius
    depth = scene.depot.depth
    assert depth >= 4 * radius + 0.35 - 1e-9
    wall = scene.workspace.width if scene.exit.side in ("south", "north") else scene.workspace.height
    assert min(scene.exit.width + 0.6, wall) - 1e-9 <= scene.depot.width <= wall + 1e-9
    assert [robot.name for robot in scene.robots] == [f"r{i + 1}" for i in range(len(scene.robots))]
    exit_a, exit_b = scene.exit_segment()
    exit_centre = np.mean([exit_a, exit_b], axis=0)
    for robot in scene.robots:
        x, y, yaw = robot.start
        clearance = min(x - radius - xmin, xmax - x - radius, y - radius - ymin, ymax - y - radius)
        assert clearance >= 0.02 - ROUNDING, robot.name
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        to_exit = (exit_centre - [x, y]) / np.linalg.norm(exit_centre - [x, y])
        assert heading @ to_exit == pytest.approx(1.0, abs=1e-6), robot.name
    for first, second in itertools.combinations(scene.robots, 2):
        gap = math.dist(first.start[:2], second.start[:2]) - first.radius - second.radius
        assert gap >= 0.1 - ROUNDING, (first.name, second.name)


def check_objects_inside_room(scene: Scene) -> None:
    room = box(0.0, 0.0, scene.workspace.width, scene.workspace.height)
    walls = room.exterior
    for polygon, scene_object in zip(footprints(scene), scene.objects):
        assert room.contains(polygon), scene_object.name
        assert walls.distance(polygon) >= 0.05 - ROUNDING, scene_object.name
        assert 0.08 <= scene_object.width <= 0.18 and 0.2 <= scene_object.length <= 0.4
        assert 0.05 <= scene_object.height <= 0.30


def distance_from_exit_wall(scene: Scene, polygon: Polygon) -> float:
    xmin, ymin, xmax, ymax = polygon.bounds
    return {"south": ymin, "north": scene.workspace.height - ymax,
            "west": xmin, "east": scene.workspace.width - xmax}[scene.exit.side]


# -- determinism ----------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["clutter", "scattered"])
def test_same_seed_gives_identical_scene_json(kind: str) -> None:
    first = generate_scene(kind, 3, 12, seed=42)
    second = generate_scene(kind, 3, 12, seed=42)
    assert first.canonical_json() == second.canonical_json()


@pytest.mark.parametrize("kind", ["clutter", "scattered"])
def test_different_seeds_give_different_scenes(kind: str) -> None:
    layouts = {generate_scene(kind, 2, 10, seed=seed).model_dump_json(include={"objects"}) for seed in range(5)}
    assert len(layouts) == 5


def test_generator_leaves_global_random_state_alone() -> None:
    np.random.seed(123)
    expected = np.random.random()
    np.random.seed(123)
    generate_scene("scattered", 2, 8, seed=1)
    assert np.random.random() == expected


# -- the spacing rules, for every kind x exit side x k x n ----------------------------


@pytest.mark.parametrize("objects", [5, 15, 25])
@pytest.mark.parametrize("robots", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("exit_side", EXIT_SIDES)
def test_clutter_scene_is_valid_and_clustered(exit_side: str, robots: int, objects: int) -> None:
    scene = generate_scene("clutter", robots, objects, seed=robots * 100 + objects, exit_side=exit_side)
    assert Scene.from_dict(scene.model_dump(mode="json")) == scene
    assert [o.name for o in scene.objects] == [f"o{i + 1}" for i in range(objects)]
    check_objects_inside_room(scene)
    check_robots_parked_in_depot(scene)
    gaps = pairwise_gaps(scene)
    assert gaps.min() >= 0.02 - ROUNDING
    nearest = gaps.min(axis=1)
    assert np.median(nearest) < ROBOT_DIAMETER
    depth = scene.workspace.height if exit_side in ("south", "north") else scene.workspace.width
    for polygon in footprints(scene):
        assert distance_from_exit_wall(scene, polygon) >= 0.35 * depth - ROUNDING


@pytest.mark.parametrize("objects", [5, 15, 25])
@pytest.mark.parametrize("robots", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("exit_side", EXIT_SIDES)
def test_scattered_scene_is_valid_and_passable(exit_side: str, robots: int, objects: int) -> None:
    scene = generate_scene("scattered", robots, objects, seed=robots * 100 + objects, exit_side=exit_side)
    assert Scene.from_dict(scene.model_dump(mode="json")) == scene
    assert [o.name for o in scene.objects] == [f"o{i + 1}" for i in range(objects)]
    check_objects_inside_room(scene)
    check_robots_parked_in_depot(scene)
    assert pairwise_gaps(scene).min() >= ROBOT_DIAMETER
    # Nothing in the band where robots come in: one diameter deep in front of the exit.
    (x0, y0), (x1, y1) = scene.exit_segment()
    dx, dy = inward_direction(exit_side)
    front = box(min(x0, x1, x0 + dx * ROBOT_DIAMETER), min(y0, y1, y0 + dy * ROBOT_DIAMETER),
                max(x0, x1, x1 + dx * ROBOT_DIAMETER), max(y0, y1, y1 + dy * ROBOT_DIAMETER))
    for polygon, scene_object in zip(footprints(scene), scene.objects):
        assert not polygon.intersects(front), scene_object.name


def test_rooms_grow_for_many_objects() -> None:
    assert generate_scene("scattered", 2, 15, seed=0).workspace.width == 5.0
    assert generate_scene("scattered", 2, 20, seed=0).workspace.width == 6.0
    assert generate_scene("scattered", 2, 25, seed=0).workspace.width == 7.0


def test_default_exit_lets_two_robots_pass_from_three_robots_on() -> None:
    assert default_exit_width(1) == pytest.approx(1.05)
    assert default_exit_width(2) == pytest.approx(1.05)
    assert default_exit_width(3) >= 4 * YOUBOT.radius + 0.3 - 1e-9
    assert generate_scene("clutter", 4, 5, seed=0).exit.width == pytest.approx(1.7)


def test_default_name_mentions_exit_side_unless_south() -> None:
    assert generate_scene("clutter", 2, 5, seed=3).name == "clutter-k2-n5-s3"
    assert generate_scene("scattered", 2, 5, seed=3, exit_side="west").name == "scattered-k2-n5-s3-west"
    assert generate_scene("scattered", 2, 5, seed=3, name="mine").name == "mine"


def test_pick_and_drop_times_are_left_to_the_spec_default() -> None:
    scene = generate_scene("clutter", 2, 5, seed=0)
    assert scene.pick_time is None and scene.drop_time is None
    assert scene.pick_duration == pytest.approx(2.5 / 0.8)


def test_overrides_of_exit_width_and_workspace_size() -> None:
    scene = generate_scene("scattered", 2, 6, seed=5, exit_width=1.3, workspace_size=(6.0, 4.0), exit_side="east")
    assert scene.exit.width == 1.3
    assert (scene.workspace.width, scene.workspace.height) == (6.0, 4.0)
    assert scene.exit.center == pytest.approx(2.0)
    check_objects_inside_room(scene)
    check_robots_parked_in_depot(scene)


def test_exit_narrower_than_a_robot_is_refused_naming_the_field() -> None:
    with pytest.raises(SceneError, match="exit.width"):
        generate_scene("scattered", 2, 5, seed=0, exit_width=0.5)


def test_robots_that_do_not_fit_in_one_row_park_in_two() -> None:
    scene = generate_scene("scattered", 7, 5, seed=0)
    check_robots_parked_in_depot(scene)
    assert scene.depot.width <= scene.workspace.width
    assert len({robot.start[1] for robot in scene.robots}) == 2


def test_scattered_scene_that_cannot_fit_raises_value_error() -> None:
    with pytest.raises(ValueError, match="could not place all 10 objects"):
        generate_scene("scattered", 2, 10, seed=0, workspace_size=2.0)


def test_unknown_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="kind"):
        generate_scene("tidy", 2, 5, seed=0)  # type: ignore[arg-type]


# -- the feasibility hook -----------------------------------------------------------


def test_feasibility_check_redraws_deterministically() -> None:
    calls: list[str] = []

    def reject_first_two(scene: Scene) -> bool:
        calls.append(scene.canonical_json())
        return len(calls) > 2

    first = generate_scene("clutter", 2, 8, seed=9, feasibility=reject_first_two)
    assert len(calls) == 3 and len(set(calls)) == 3
    assert first.canonical_json() == calls[-1]
    assert calls[0] == generate_scene("clutter", 2, 8, seed=9).canonical_json()
    calls.clear()
    again = generate_scene("clutter", 2, 8, seed=9, feasibility=reject_first_two)
    assert again.canonical_json() == first.canonical_json()


def test_feasibility_check_gives_up_after_bounded_attempts() -> None:
    with pytest.raises(ValueError, match="feasibility"):
        generate_scene("scattered", 2, 5, seed=0, feasibility=lambda scene: False, max_feasibility_attempts=3)


# -- the generator's own geometry agrees with shapely -------------------------------


def test_footprint_gaps_match_shapely_distances() -> None:
    rng = np.random.default_rng(0)
    count = 60
    poses = rng.uniform([0, 0, -math.pi, 0.05, 0.05], [2, 2, math.pi, 0.6, 0.3], size=(count, 5))
    corners = footprint_corners(*poses.T)
    polygons = np.array([Polygon(c) for c in corners], dtype=object)
    expected = shapely.distance(polygons[:, None], polygons[None, :])
    assert np.allclose(footprint_gaps(corners, corners), expected, atol=1e-9)
    assert (expected == 0).any() and (expected > 0).any()


def test_footprint_corners_match_the_scene_model() -> None:
    scene = generate_scene("clutter", 1, 5, seed=2)
    for scene_object in scene.objects:
        corners = footprint_corners(scene_object.x, scene_object.y, scene_object.yaw, scene_object.length,
                                    scene_object.width)[0]
        assert np.allclose(corners, scene_object.corners())


# -- special structures -------------------------------------------------------------


def test_blocked_pair_frees_o2_only_when_o1_is_lifted() -> None:
    scene = blocked_pair()
    assert len(scene.robots) == 2 and [o.name for o in scene.objects] == ["o1", "o2"]
    assert accessible(scene, "o1", PLANNING_RADIUS)
    assert not accessible(scene, "o2", YOUBOT.radius)
    assert accessible(scene, "o2", PLANNING_RADIUS, removed=("o1",))
    check_robots_parked_in_depot(scene)


def test_blocked_pair_lets_b_drive_past_a_picking_o1() -> None:
    scene = blocked_pair()
    o1 = scene.objects[0]
    south_face = Polygon(o1.corners()).bounds[1]
    picker = Point(o1.x, south_face - PLANNING_RADIUS - 0.05)
    waiting = Point(picker.x + 2 * PLANNING_RADIUS + 0.04, picker.y)
    free_now = reachable_free_space(scene, PLANNING_RADIUS)
    assert free_now.contains(picker) and free_now.contains(waiting)
    # Once o1 is lifted, B goes from its waiting spot to o2 while A still stands there.
    room = box(PLANNING_RADIUS, PLANNING_RADIUS, scene.workspace.width - PLANNING_RADIUS,
               scene.workspace.height - PLANNING_RADIUS)
    o2 = Polygon(scene.objects[1].corners())
    free_after = room.difference(o2.buffer(PLANNING_RADIUS)).difference(picker.buffer(2 * PLANNING_RADIUS))
    component = next(part for part in getattr(free_after, "geoms", [free_after]) if part.contains(waiting))
    assert component.intersects(o2.buffer(PLANNING_RADIUS + scene.robots[0].reach))


def test_boxed_in_object_needs_one_neighbour_removed() -> None:
    scene = boxed_in()
    neighbours = [o.name for o in scene.objects[1:]]
    assert len(neighbours) == 4
    assert not accessible(scene, "o1", YOUBOT.radius)
    for name in neighbours:
        assert accessible(scene, name, PLANNING_RADIUS), name
        assert accessible(scene, "o1", PLANNING_RADIUS, removed=(name,)), name
    centre = Polygon(scene.objects[0].corners())
    for polygon in footprints(scene)[1:]:
        assert centre.distance(polygon) < 0.5 * ROBOT_DIAMETER


def test_exits_on_each_wall_rotate_one_layout() -> None:
    scenes = exits_on_each_wall()
    assert [s.name for s in scenes] == [f"exit-{side}-k2-n5" for side in EXIT_SIDES]
    assert [s.exit.side for s in scenes] == list(EXIT_SIDES)
    for scene in scenes:
        assert len(scene.robots) == 2 and len(scene.objects) == 5
        assert pairwise_gaps(scene).min() >= ROBOT_DIAMETER
        check_robots_parked_in_depot(scene)
    dimensions = {tuple(sorted((o.length, o.width) for o in s.objects)) for s in scenes}
    assert len(dimensions) == 1
    centre = np.array([2.5, 2.5])
    radii = {tuple(np.round(sorted(np.hypot(*(np.array([o.x, o.y]) - centre)) for o in s.objects), 3))
             for s in scenes}
    assert len(radii) == 1


def test_special_scenes_tool_writes_loadable_files(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("make_special_scenes", TOOL)
    assert spec is not None and spec.loader is not None
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main(["--out", str(tmp_path)]) == 0
    expected = {scene.name: scene for scene in special_scenes()}
    written = {path.stem: Scene.load(path) for path in tmp_path.glob("*.json")}
    assert written == expected
