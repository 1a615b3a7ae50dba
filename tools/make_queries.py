"""Write the committed multi-robot motion queries under scenes/queries/ (deterministic).

Every query (``mrcr-query/1``, docs/formats.md) is drawn on a scattered MRCR
scene of :data:`OBJECTS` objects made by :func:`mrcr_ompl.generate.generate_scene`
with k = 2..6 robots; for k >= 3 the exit is widened to :data:`WIDE_EXIT` so that
two robots pass side by side (as in scenes/exp2, see tools/make_suites.py). Three
kinds, :data:`SEEDS` seeds each, named ``<kind>-k<k>-s<seed>`` where k is the
number of robots in the scene:

* ``exit-swap``: ceil(k/2) robots drive from their parking spots to grasp poses
  beside objects in the room, the others drive from grasp poses back to their
  parking spots, so the two groups swap through the exit;
* ``enter-leave``: two robots of the scene move, one entering (parking spot to a
  grasp pose), one leaving (grasp pose to parking spot); the other k - 2 stay
  parked and are static discs;
* ``cross``: all k robots start on a circle around the room centre and go to the
  opposite side, so their straight lines all cross in the middle.

Grasp poses are the end points of the cost oracle's shortest paths
(``CostOracle(scene).path(robot, object, present).waypoints[-1]``). Objects a
robot drives to are present (it is about to pick them), objects a robot comes from
are absent (it carries them), plus at most :data:`EXTRA_PRESENT` untargeted
objects; ``cross`` keeps :data:`EXTRA_PRESENT` objects clear of its starts and
goals. Every query is checked by the loader (all starts and goals valid, no two
overlapping) and every robot's start and goal are connected for the robot alone
(:func:`connected_alone`). Draws come from a ``numpy.random.default_rng`` seeded
per query, so a rerun writes the same files byte for byte.

Files go to ``scenes/queries/<kind>/<name>.json``: one level deeper than the
scene suites, because tests and tools read ``scenes/*/*.json`` as scene files.

Usage: python tools/make_queries.py [--out DIR] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Point

from mrcr_ompl.coupled.query import MultiRobotQuery, QueryError
from mrcr_ompl.generate import generate_scene
from mrcr_ompl.geometry import FreeSpace, inflate, object_polygon
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.scene import Scene

ROOT = Path(__file__).resolve().parent.parent
OUTPUT = ROOT / "scenes" / "queries"

KINDS = ("exit-swap", "enter-leave", "cross")
ROBOT_COUNTS = range(2, 7)
SEEDS = range(3)
#: Objects per generated scene: enough targets for six robots plus spares.
OBJECTS = 9
#: Exit width (m) for k >= 3: two youBots side by side with 0.3 m to spare.
WIDE_EXIT = 1.7
#: Untargeted objects kept in the world.
EXTRA_PRESENT = 2
TIME_LIMIT = 10.0
#: Grasp poses in the room keep at least this far (m) from the exit gap, so that
#: no robot starts or ends standing in the doorway.
EXIT_DISTANCE = 1.2
#: Extra gap (m) between any two discs a query places in the room.
DISC_GAP = 0.05
#: Radius (m) range of the circle the ``cross`` robots start on, around the centre.
CROSS_RADIUS = (1.4, 1.9)
#: Draws per query before the generator gives up.
ATTEMPTS = 500


def scene_for(robots: int, seed: int) -> Scene:
    """The scattered scene the queries with ``robots`` robots and ``seed`` use."""
    if robots >= 3:
        return generate_scene("scattered", robots, OBJECTS, seed, exit_width=WIDE_EXIT,
                              name=f"scattered-wide-k{robots}-n{OBJECTS}-s{seed}")
    return generate_scene("scattered", robots, OBJECTS, seed)


def connected_alone(scene: Scene, robot_index: int, present: int, static_discs: np.ndarray,
                    start: np.ndarray, goal: np.ndarray) -> bool:
    """Whether one robot, alone, can drive from ``start`` to ``goal`` (m).

    The configuration space of its radius (free space less walls, present objects
    and static discs, all inflated by polygons that circumscribe the true Minkowski
    sums, so it is a subset of the true one) must hold both points in one piece.
    """
    radius = scene.robots[robot_index].radius
    space = FreeSpace(scene).configuration_space(radius)
    obstacles = [inflate(object_polygon(scene, i), radius) for i in range(len(scene.objects)) if present >> i & 1]
    obstacles += [inflate(Point(x, y), radius + other) for x, y, other in static_discs]
    if obstacles:
        space = space.difference(shapely.union_all(obstacles))
    pieces = [space] if space.geom_type == "Polygon" else list(space.geoms)
    start_point, goal_point = Point(*start), Point(*goal)
    return any(piece.covers(start_point) and piece.covers(goal_point) for piece in pieces)


def _distance_to_exit(scene: Scene, point: np.ndarray) -> float:
    return shapely.LineString(scene.exit_segment()).distance(Point(*point))


def _discs_apart(points: list[np.ndarray], radii: list[float]) -> bool:
    return all(math.dist(points[i], points[j]) >= radii[i] + radii[j] + DISC_GAP
               for i in range(len(points)) for j in range(i + 1, len(points)))


def _mask(indices: Iterable[int]) -> int:
    return sum(1 << int(i) for i in set(indices))


def _document(name: str, scene: Scene, present: int, robots: list[tuple[int, np.ndarray, np.ndarray]],
              seed: int) -> dict:
    return {
        "format": "mrcr-query/1", "name": name,
        "scene": scene.model_dump(mode="json", exclude_none=True),
        "present": [o.name for i, o in enumerate(scene.objects) if present >> i & 1],
        "robots": [{"name": scene.robots[index].name, "start": [round(float(v), 4) for v in start],
                    "goal": [round(float(v), 4) for v in goal]} for index, start, goal in robots],
        "time_limit": TIME_LIMIT, "seed": seed,
    }


def _accept(document: dict) -> MultiRobotQuery | None:
    """The query if the loader takes it and every robot is connected alone."""
    try:
        query = MultiRobotQuery.from_dict(document)
    except QueryError:
        return None
    for position, index in enumerate(query.robot_indices):
        if not connected_alone(query.scene, index, query.present, query.static_discs,
                               query.starts[position], query.goals[position]):
            return None
    return query


def _depot_trips(name: str, seed: int, oracle: CostOracle, rng: np.random.Generator, entering: list[int],
                 leaving: list[int]) -> MultiRobotQuery | None:
    """One draw of robots driving in (``entering``) and out (``leaving``)."""
    scene = oracle.scene
    movers = entering + leaving
    order = [int(i) for i in rng.permutation(len(scene.objects))]
    targets, spare = order[:len(movers)], order[len(movers):]
    extras = spare[:EXTRA_PRESENT]
    present = _mask(targets[:len(entering)]) | _mask(extras)
    robots, grasps, radii = [], [], []
    for robot_index, object_index in zip(movers, targets):
        path = oracle.path(robot_index, object_index, present)
        if path is None:
            return None
        grasp = np.round(path.waypoints[-1], 4)
        if _distance_to_exit(scene, grasp) < EXIT_DISTANCE:
            return None
        parking = np.array(scene.robots[robot_index].start[:2])
        robots.append((robot_index, parking, grasp) if robot_index in entering else (robot_index, grasp, parking))
        grasps.append(grasp)
        radii.append(scene.robots[robot_index].radius)
    if not _discs_apart(grasps, radii):
        return None
    robots.sort(key=lambda robot: robot[0])
    return _accept(_document(name, scene, present, robots, seed))


def exit_swap(name: str, seed: int, oracle: CostOracle, rng: np.random.Generator) -> MultiRobotQuery | None:
    """ceil(k/2) robots enter, the rest leave; all robots of the scene move."""
    robots = [int(i) for i in rng.permutation(len(oracle.scene.robots))]
    entering = math.ceil(len(robots) / 2)
    return _depot_trips(name, seed, oracle, rng, robots[:entering], robots[entering:])


def enter_leave(name: str, seed: int, oracle: CostOracle, rng: np.random.Generator) -> MultiRobotQuery | None:
    """One robot enters and one leaves; the others stay parked."""
    first, second = (int(i) for i in rng.choice(len(oracle.scene.robots), size=2, replace=False))
    return _depot_trips(name, seed, oracle, rng, [first], [second])


def cross(name: str, seed: int, oracle: CostOracle, rng: np.random.Generator) -> MultiRobotQuery | None:
    """Every robot starts on a circle around the room centre and goes across it."""
    scene = oracle.scene
    robots = len(scene.robots)
    centre = np.array([scene.workspace.width / 2, scene.workspace.height / 2])
    phase = rng.uniform(0.0, 2 * math.pi)
    jitter = 0.15 * math.pi / robots
    angles = phase + 2 * math.pi * np.arange(robots) / robots + rng.uniform(-jitter, jitter, robots)
    start_radii = rng.uniform(*CROSS_RADIUS, robots)
    goal_angles = angles + math.pi + rng.uniform(-jitter, jitter, robots)
    goal_radii = rng.uniform(*CROSS_RADIUS, robots)
    starts = np.round(centre + start_radii[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1), 4)
    goals = np.round(centre + goal_radii[:, None] * np.stack([np.cos(goal_angles), np.sin(goal_angles)], axis=1), 4)
    order = [int(i) for i in rng.permutation(robots)]
    ends = np.concatenate([starts, goals])
    radius = max(robot.radius for robot in scene.robots)
    clear = [i for i in rng.permutation(len(scene.objects))
             if min(object_polygon(scene, int(i)).distance(Point(*end)) for end in ends) >= radius + DISC_GAP]
    present = _mask(clear[:EXTRA_PRESENT])
    entries = [(robot_index, starts[position], goals[position]) for position, robot_index in enumerate(order)]
    entries.sort(key=lambda entry: entry[0])
    return _accept(_document(name, scene, present, entries, seed))


DRAWS: dict[str, Callable[[str, int, CostOracle, np.random.Generator], MultiRobotQuery | None]] = {
    "exit-swap": exit_swap, "enter-leave": enter_leave, "cross": cross,
}


def make_query(kind: str, robots: int, seed: int) -> MultiRobotQuery:
    """The committed query of ``kind`` with ``robots`` robots and ``seed``."""
    name = f"{kind}-k{robots}-s{seed}"
    oracle = CostOracle(scene_for(robots, seed))
    rng = np.random.default_rng([KINDS.index(kind), robots, seed])
    for _ in range(ATTEMPTS):
        query = DRAWS[kind](name, seed, oracle, rng)
        if query is not None:
            return query
    raise RuntimeError(f"{name}: no valid query in {ATTEMPTS} draws")


def query_names() -> list[tuple[str, int, int]]:
    """Every committed (kind, robots, seed)."""
    return [(kind, robots, seed) for kind in KINDS for robots in ROBOT_COUNTS for seed in SEEDS]


def query_path(root: Path, kind: str, robots: int, seed: int) -> Path:
    """Where the query file of (kind, robots, seed) lives under ``root``."""
    return root / kind / f"{kind}-k{robots}-s{seed}.json"


def write_queries(root: Path, only: set[str] | None = None) -> list[Path]:
    """Write the queries (those named in ``only``, or all) under ``root``."""
    written = []
    for kind, robots, seed in query_names():
        path = query_path(root, kind, robots, seed)
        if only is not None and path.stem not in only:
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        make_query(kind, robots, seed).save(path)
        written.append(path)
    return written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUTPUT, help="output folder (default: scenes/queries)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="write only these queries, e.g. cross-k4-s1")
    arguments = parser.parse_args()
    for path in write_queries(arguments.out, set(arguments.only) if arguments.only else None):
        print(path)


if __name__ == "__main__":
    main()
