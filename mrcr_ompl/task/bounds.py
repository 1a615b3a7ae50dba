"""Lower bounds on the makespan, each with its proof.

Two tiers, because two sets of plans are bounded:

* **any plan**: every plan the validator accepts. A robot starts
  at rest at its parking spot h; for each of its objects it drives (rest to rest)
  to a pose within ``radius + reach`` of the object's rectangle, picks, drives
  (rest to rest) to *any* point of the depot, and drops. Robots are never slowed
  down by each other in these bounds (interaction only adds constraints).
* **model** (:mod:`mrcr_ompl.oracle`): plans whose trips start and end at the
  robot's parking spot and whose picks use the oracle's grasp poses and roadmap
  (the schedule model of :mod:`mrcr_ompl.task.schedule`; every plan this package
  executes). Model bounds are stronger and hold for the model's optimum, but not
  for a hypothetical plan that drops right behind the exit or grasps from a pose
  the grasp model does not offer.

Free-space legs. The robot's centre enters and leaves the workspace by crossing
the exit wall at a point g of the gap shrunk by its radius (the disc keeps its
radius from the gap ends). With ``b(g, o) = max(0, dist(g, o) - radius - reach)``,
a drive between the depot and a pick of o is at least ``B = min_g b(g, o)`` long,
and one that starts (or ends) at h at least ``A = min_g |h - g| + b(g, o)``. No
rest-to-rest motion over a path of length L with |v| <= v_max, |a| <= a_max is
faster than the bang-bang profile ``T(L) = L / v_max + v_max / a_max`` (or
``2 sqrt(L / a_max)`` when it never cruises); T is increasing. Both minimands
are Lipschitz in g (constants 1 and 2), so sampling g with spacing s and
subtracting s keeps them lower bounds. Per robot r and object o:

* any plan: a trip lasts at least ``q(r, o) = 2 T(B) + pick + drop``, and robot
  r's first trip at least ``x_r(o) = T(A) - T(B) >= 0`` more; so a robot that
  makes any trip finishes at least ``e_r = min_o x_r(o)`` after the sum of its
  ``q``'s;
* model: a trip lasts at least ``p(r, o) = 2 T(A) + pick + drop`` and ``e_r = 0``.

With ``w(o) = min_r w(r, o)`` (w = q or p) and ``e = min_r e_r``, for k robots:

* **longest trip**: whoever removes o finishes after ``e_r + w(r, o)``, so
  ``makespan >= max_o min_r (e_r + w(r, o))``.
* **work over k**: the m <= min(k, n) robots that work finish after
  ``e_r + `` their trips' ``w``; the trips' ``w`` add up to at least
  ``sum_o w(o)``, and the latest of m robots finishes no earlier than their
  average: ``makespan >= sum_o w(o) / min(k, n) + e``.
* **k-th plus (k+1)-th trip**: with n > k, among the k + 1 objects of largest
  ``w(o)`` two go to one robot (pigeonhole), which then works at least ``e`` plus
  both their ``w``'s, at least the two smallest of those k + 1: ``makespan >=
  e + w_(k) + w_(k+1)`` (sorted in decreasing order). 0 when n <= k.
* **pigeonhole** (the same argument for every m >= 1 with m k + 1 <= n): among
  the m k + 1 objects of largest ``w`` some robot removes at least m + 1, so it
  works at least ``e`` plus the m + 1 smallest of them, ``w_(mk-m+1) + ... +
  w_(mk+1)``; the bound is the largest over m (m = 1 is the bound above). These
  are the classic load bounds of identical-machine scheduling, which for k >= 3
  the partition bound's exact split is too costly to replace.
* **blocking chain** (model only): b blocks a when no robot that can reach a in the
  world {a} can reach it in {a, b} (other parking spots always included). Adding
  obstacles never opens a path, so then a is inaccessible in every world holding
  b, and a model trip for a has its pick begin no earlier than b's lift, even
  with lookahead (a lookahead path through b leaves late enough to find b gone
  on coming near it, which is before the pick begins). For a chain
  b_1 -> b_2 -> ... -> b_m (each blocks the next) the lifts are thus sequential,
  ``lift(b_{i+1}) >= lift(b_i) + pick``, whoever does them; b_1's lift comes after
  some robot's drive out and pick, and b_m's drop after its drive back and drop:
  ``makespan >= min_r T(A_r(b_1)) + m pick + min_r T(A_r(b_m)) + drop``. The bound
  is the longest such chain (longest path in the blocking DAG).
* **partition** (model only, k = 2): every plan splits the objects between the
  two robots, and a robot's trips follow one another, each lasting at least its
  floor ``p(r, o)`` (:func:`trip_floors`, which also counts the emptiest-world
  roadmap path). So the makespan is at least the least, over every split, of the
  larger robot's sum of floors (:mod:`mrcr_ompl.task.partition_bound`, computed
  exactly); it implies the longest-trip and work-over-k bounds of the same floors.
* **exit occupancy** (any plan): the centre of a robot of radius r that is
  closer than d < r to the exit wall's line on the room side (0 < s < d, s the
  signed distance into the room) keeps r from the wall segments beside the gap
  and from the gap's ends, so it lies within the gap, at least
  ``a = sqrt(r^2 - d^2)`` from either end: in a band of depth d and length
  ``L = width - 2 a``. Two discs there have ``|ds| < d`` and centres at least
  ``2 r`` apart, so ``|du| >= sqrt(4 r^2 - d^2)`` for every pair, and the band
  holds at most ``C = floor(L / sqrt(4 r^2 - d^2)) + 1`` robots at once (r the
  smallest radius). An object whose rectangle lies further than
  ``r + reach + d`` from the line (for every robot) is picked with the centre at
  ``s >= d``, and dropped, like every object, with the centre in the depot
  (``s <= 0``); a robot carries one object at a time and starts in the depot,
  so each such trip crosses the band inwards and outwards, each time for at
  least ``d / v_max`` (the centre's s changes no faster than its speed), and
  one robot's crossings are disjoint in time. With W the crossing time of all
  such objects, the band is occupied for at least ``W / C`` seconds, all after
  the first robot can reach it from rest and before the last drop begins:
  ``makespan >= min_r T0_r(|h_r - gap|) + W / C + drop``, with ``T0`` the least
  time from rest to cover a distance. The depth d is chosen on a grid in
  (0, r) for the largest bound. The validator's slack (speed, distances) is
  allowed for. On the bundled suites the bound is small (10-20 s against trip
  bounds of 100 s and more): a pick and a drop take seconds, a crossing a
  third of a second, so the exit binds only with many robots and short
  dwells.
* **T/k is not proven** here, so it is not used: serializing a k-robot plan into
  one robot's plan needs (1) that robot's trips to remain valid from its own
  parking spot, where the oracle's worlds hold the *other* robots' parking spots
  as obstacles, and (2) the oracle's trip time to be monotone in the world, but
  it times the *shortest* path, which a smaller world may replace by a shorter
  path with sharper corners that takes longer to drive. Neither holds in
  general, and T itself is a roadmap-and-timing optimum, not a geometric one, so
  T/k says nothing about *any plan* either. It is reported as the seed paper's
  optimality baseline (``single_robot_makespan``), not as a bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np

from mrcr_ompl.geometry import ExitGap, ObjectArrays, point_segment_distance
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.exit_reservation import stretch_of
from mrcr_ompl.scene import Scene
from mrcr_ompl.task.partition_bound import PartitionBound
from mrcr_ompl.timing import from_rest_time
from mrcr_ompl.validate import (
    ACCEL_SLACK_ABSOLUTE,
    ACCEL_SLACK_FRACTION,
    GEOMETRIC_TOLERANCE,
    SPEED_SLACK_ABSOLUTE,
    SPEED_SLACK_FRACTION,
)

#: Crossing points sampled along the exit gap.
GAP_SAMPLES = 400

#: The bounds that hold for every plan the validator accepts; the others hold in
#: the oracle's model (see the module docstring).
ANY_PLAN_BOUNDS = ("longest_trip_any_plan", "work_over_k_any_plan", "kth_plus_next_trip_any_plan",
                   "pigeonhole_any_plan", "exit_occupancy_any_plan")

#: Band depths tried by :func:`exit_occupancy_bound`, as fractions of the smallest radius.
EXIT_BAND_FRACTIONS = np.linspace(0.02, 0.98, 49)


def bang_bang_time(distance: float, max_speed: float, max_accel: float) -> float:
    """Least time (s) to cover ``distance`` (m) from rest to rest."""
    if distance <= 0.0:
        return 0.0
    if distance >= max_speed * max_speed / max_accel:
        return distance / max_speed + max_speed / max_accel
    return 2.0 * float(np.sqrt(distance / max_accel))


@dataclass(frozen=True)
class LegBounds:
    """Least drive times (s) of one robot, per object (see the module docstring):
    ``from_parking[o] = T(A)`` between its parking spot and a pick of o,
    ``from_depot[o] = T(B)`` between any depot point and a pick of o
    (``inf`` when the robot does not fit through the exit)."""

    from_parking: np.ndarray
    from_depot: np.ndarray


def leg_bounds(scene: Scene) -> list[LegBounds]:
    """:class:`LegBounds` of every robot, in robot order."""
    (x0, y0), (x1, y1) = scene.exit_segment()
    objects = ObjectArrays.from_scene(scene)
    n = len(scene.objects)
    gap_direction = np.array([x1 - x0, y1 - y0]) / scene.exit.width
    legs = []
    for robot in scene.robots:
        usable = scene.exit.width - 2 * robot.radius
        if usable < 0 or n == 0:
            legs.append(LegBounds(np.full(n, np.inf), np.full(n, np.inf)))
            continue
        along = np.linspace(robot.radius, robot.radius + usable, GAP_SAMPLES)
        crossings = np.array([x0, y0]) + along[:, None] * gap_direction
        spacing = usable / (GAP_SAMPLES - 1)
        to_gap = np.linalg.norm(crossings - np.array(robot.start[:2]), axis=1)
        beyond = np.maximum(0.0, objects.distances(crossings) - robot.radius - robot.reach)
        parking = np.maximum(0.0, (to_gap[:, None] + beyond).min(axis=0) - spacing)
        depot = np.maximum(0.0, beyond.min(axis=0) - spacing)
        # This robot's limits, bound as defaults: the lambda must never see a later robot's.
        timed = np.vectorize(lambda d, speed=robot.max_speed, accel=robot.max_accel:
                             bang_bang_time(float(d), speed, accel), otypes=[float])
        legs.append(LegBounds(timed(parking), timed(depot)))
    return legs


def exit_occupancy_bound(scene: Scene) -> float:
    """Any-plan tier: the exit-occupancy bound (s), 0 when no object needs a robot
    to enter the room (module docstring, **exit occupancy**).

    The limits are those the validator accepts (its speed, acceleration and
    distance slack), so the bound holds for every plan it passes.
    """
    if not scene.objects or not scene.robots:
        return 0.0
    start, end = (np.array(point, float) for point in scene.exit_segment())
    inward = ExitGap.from_scene(scene).inward
    tolerance = 2 * GEOMETRIC_TOLERANCE
    # The object's nearest point to the exit wall's line is one of its corners.
    depth_into_room = np.array([float(((scene_object.corners() - start) @ inward).min())
                                for scene_object in scene.objects])
    # Where the pick puts the centre at the least (every robot): s >= margin.
    margin = np.min([depth_into_room - robot.radius - robot.reach for robot in scene.robots], axis=0) - tolerance
    speeds = [robot.max_speed * (1 + SPEED_SLACK_FRACTION) + SPEED_SLACK_ABSOLUTE for robot in scene.robots]
    first_arrival = min(
        from_rest_time(float(point_segment_distance(np.array(robot.start[:2], float), start, end)) - tolerance,
                       speed, robot.max_accel * (1 + ACCEL_SLACK_FRACTION) + ACCEL_SLACK_ABSOLUTE)
        for robot, speed in zip(scene.robots, speeds))
    smallest = min(robot.radius for robot in scene.robots) - tolerance
    best = 0.0
    for fraction in EXIT_BAND_FRACTIONS:
        depth = float(fraction) * smallest
        band_length = scene.exit.width - 2 * math.sqrt(smallest * smallest - depth * depth)
        crossing_objects = int(np.count_nonzero(margin >= depth))
        if band_length < 0 or crossing_objects == 0:
            continue
        spacing = math.sqrt(4 * smallest * smallest - depth * depth)
        capacity = math.floor(band_length / spacing) + 1
        occupied = crossing_objects * 2 * (depth - tolerance) / max(speeds) / capacity
        best = max(best, first_arrival + occupied + scene.drop_duration)
    return best


def trip_time_lower_bounds(scene: Scene) -> list[float]:
    """Model tier: ``p(o) = min_r 2 T(A_r(o)) + pick + drop`` (s) for every object,
    a bound on any trip from and back to the parking spot."""
    fixed = scene.pick_duration + scene.drop_duration
    legs = leg_bounds(scene)
    return [min((2 * float(leg.from_parking[o]) + fixed for leg in legs), default=np.inf)
            for o in range(len(scene.objects))]


def trip_floors(oracle: CostOracle) -> list[list[float]]:
    """``p(r, o)`` (s) per robot and object, model tier: a lower bound on the
    duration of any trip of robot r for object o in any world; ``inf`` when no
    world lets r reach o.

    ``p(r, o) = 2 * drive + pick + drop`` with ``drive`` the larger of the
    free-space leg ``T(A_r(o))`` and :meth:`CostOracle.drive_lower_bound` of the
    shortest roadmap path to o in the emptiest world (o alone, plus the other
    robots' parking spots, which are in every world): removing objects only
    shortens paths, so every path the robot can take later is at least as long.
    The drive bound subtracts what filleting may save per corner; a longer path
    with many more corners could in principle save more, which is why
    :func:`mrcr_ompl.task.astar.plan_astar` checks every trip it times against
    ``p(r, o)`` and reports any violation.
    """
    fixed = oracle.pick_time + oracle.drop_time
    floors = []
    for robot_index, robot in enumerate(oracle.scene.robots):
        free_space = trip_time_lower_bounds(oracle.scene.model_copy(update={"robots": [robot]}))
        row = []
        for object_index in range(oracle.n_objects):
            path = oracle.path(robot_index, object_index, 0)
            if path is None:
                row.append(math.inf)
                continue
            roadmap_trip = 2 * oracle.drive_lower_bound(robot_index, path) + fixed
            row.append(max(free_space[object_index], roadmap_trip))
        floors.append(row)
    return floors


def congested_trip_floors(oracle: CostOracle, floors: list[list[float]]) -> list[list[float]] | None:
    """Floors (s) of the trips the ``vg-exit`` model stretches fully, in the model's
    own terms (not a bound on any plan): a trip decided while at least k - 1 other
    objects are unassigned has its drives stretched by exactly
    ``s(k - 1)`` (:func:`mrcr_ompl.oracle.exit_reservation.stretch_of`),
    so its floor is ``pick + drop + (p(r, o) - pick - drop) s(k - 1)``.
    None when the oracle's model has no congestion (or there is one robot)."""
    robots = len(oracle.scene.robots)
    if oracle.exit_model is None or robots < 2 or oracle.congestion_per_robot <= 0:
        return None
    fixed = oracle.pick_time + oracle.drop_time
    stretch = stretch_of(robots - 1, oracle.congestion_per_robot, oracle.congestion_growth)
    return [[fixed + (floor - fixed) * stretch for floor in row] for row in floors]


def pigeonhole_bound(weights: np.ndarray, robots: int) -> float:
    """The largest, over m >= 1 with ``m * robots + 1 <= len(weights)``, of the sum
    of the m + 1 smallest among the ``m * robots + 1`` largest ``weights`` (s);
    0 when there are at most ``robots`` weights (module docstring)."""
    ordered = np.sort(np.asarray(weights, float))[::-1]
    best = 0.0
    m = 1
    while m * robots + 1 <= len(ordered):
        best = max(best, float(ordered[m * robots - m:m * robots + 1].sum()))
        m += 1
    return best


def _free_space_bounds(trips: np.ndarray, extra: np.ndarray, robots: int) -> tuple[float, float, float]:
    """(longest trip, work over k, k-th plus (k+1)-th) from per-(robot, object) trip
    bounds ``trips[r, o]`` and per-robot first-trip extras ``extra[r]``."""
    n = trips.shape[1]
    if n == 0:
        return 0.0, 0.0, 0.0
    cheapest = trips.min(axis=0)
    least_extra = float(extra.min())
    longest = float((trips + extra[:, None]).min(axis=0).max())
    work = float(cheapest.sum()) / min(robots, n) + least_extra
    ordered = np.sort(cheapest)[::-1]
    pair = float(ordered[robots - 1] + ordered[robots]) + least_extra if n > robots else 0.0
    return longest, work, pair


def free_space_bounds(scene: Scene) -> dict[str, float]:
    """The longest-trip, work-over-k and k-th plus (k+1)-th bounds (s) of both tiers."""
    legs = leg_bounds(scene)
    fixed = scene.pick_duration + scene.drop_duration
    robots = len(scene.robots)
    model = np.array([2 * leg.from_parking + fixed for leg in legs])
    any_plan = np.array([2 * leg.from_depot + fixed for leg in legs])
    with np.errstate(invalid="ignore"):
        first_extra = np.array([np.nanmin(np.where(np.isfinite(leg.from_parking), leg.from_parking - leg.from_depot,
                                                   np.inf)) if len(leg.from_depot) else 0.0 for leg in legs])
    bounds = {}
    for suffix, trips, extra in (("", model, np.zeros(robots)), ("_any_plan", any_plan, first_extra)):
        longest, work, pair = _free_space_bounds(trips, extra, robots)
        bounds["longest_trip" + suffix] = longest
        bounds["work_over_k" + suffix] = work
        bounds["kth_plus_next_trip" + suffix] = pair
        # With no objects every bound is 0 s.
        bounds["pigeonhole" + suffix] = (pigeonhole_bound(trips.min(axis=0), robots) + float(extra.min())
                                         if trips.size else 0.0)
    bounds["exit_occupancy_any_plan"] = exit_occupancy_bound(scene)
    return bounds


def makespan_lower_bound(scene: Scene) -> float:
    """Model tier: the larger of the longest-trip and work-over-k bounds (s)."""
    bounds = trip_time_lower_bounds(scene)
    if not bounds:
        return 0.0
    return max(max(bounds), sum(bounds) / len(scene.robots))


def blockers(oracle: CostOracle) -> list[list[int]]:
    """``blockers[a]``: the objects b that block a for every robot (module docstring)."""
    n = oracle.n_objects
    robots = range(len(oracle.scene.robots))
    reachable = {(r, a): oracle.path(r, a, 0) is not None for r in robots for a in range(n)}
    found: list[list[int]] = []
    for a in range(n):
        able = [r for r in robots if reachable[r, a]]
        found.append([b for b in range(n) if b != a and able
                      and all(oracle.path(r, a, 1 << b) is None for r in able)])
    return found


def blocking_chain_bound(oracle: CostOracle) -> tuple[float, list[int]]:
    """Model tier: the longest blocking chain's bound (s) and the chain (object
    indices, first lifted first); (0, []) when no object blocks another for
    every robot."""
    scene = oracle.scene
    legs = leg_bounds(scene)
    drive = np.array([leg.from_parking for leg in legs]).min(axis=0) if legs else np.zeros(0)
    blocked_by = blockers(oracle)
    pick = scene.pick_duration

    @cache
    def heaviest(a: int, visiting: frozenset[int]) -> tuple[float, tuple[int, ...]]:
        """The largest first drive out + picks of a chain ending at a."""
        best: tuple[float, tuple[int, ...]] = (float(drive[a]) + pick, (a,))
        for b in blocked_by[a]:
            if b in visiting:  # a cycle: the instance is infeasible; cut it
                continue
            value, chain = heaviest(b, visiting | {a})
            if value + pick > best[0]:
                best = (value + pick, chain + (a,))
        return best

    result: tuple[float, list[int]] = (0.0, [])
    for a in range(oracle.n_objects):
        if not blocked_by[a]:
            continue
        value, chain = heaviest(a, frozenset())
        total = value + float(drive[a]) + scene.drop_duration
        if total > result[0]:
            result = (total, list(chain))
    return result


def best_lower_bound(oracle: CostOracle, *extra: tuple[str, float]) -> tuple[float, dict[str, float]]:
    """The best bound (s) and the breakdown (name -> s) it is the maximum of.

    ``extra`` adds (name, seconds) pairs proven elsewhere, e.g. a task planner's
    own bound. :data:`ANY_PLAN_BOUNDS` names the entries valid for any plan.
    """
    breakdown = free_space_bounds(oracle.scene)
    breakdown["blocking_chain"] = blocking_chain_bound(oracle)[0]
    if len(oracle.scene.robots) == 2 and oracle.n_objects:
        breakdown["partition"] = PartitionBound(trip_floors(oracle))(oracle.all_objects, (0.0, 0.0))
    for name, value in extra:
        breakdown[name] = float(value)
    return max(breakdown.values(), default=0.0), breakdown
