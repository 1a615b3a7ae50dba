"""Adapters from the cost oracle to the shape task-and-motion-planning frameworks
expect, all by robot and object name on a :class:`~mrcr_ompl.oracle.WorldState`:

* a cost (seconds, ``math.inf`` when infeasible): :func:`retrieval_cost`, or the
  callable :class:`OracleCostFunction`;
* a feasibility test: :func:`can_retrieve`;
* optimistic bounds for admissible heuristics: :func:`optimistic_retrieval_cost`
  per trip in every world, :func:`makespan_lower_bound` for every completion of
  a world;
* generators, as PDDLStream-style streams are written: :func:`accessible_objects`
  (what a robot can take now) and :func:`successors` (every decision
  :meth:`~mrcr_ompl.oracle.CostOracle.apply` accepts, with the next world).

Example
-------
>>> from mrcr_ompl import Scene
>>> from mrcr_ompl.oracle import CostOracle
>>> oracle = CostOracle(Scene.bundled("blocked-pair"))
>>> world = oracle.initial_world()
>>> can_retrieve(oracle, world, "r1", "o1")
True
>>> optimistic_retrieval_cost(oracle, "r1", "o1") <= retrieval_cost(oracle, world, "r1", "o1")
True
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from mrcr_ompl.errors import BadInput
from mrcr_ompl.oracle import CostOracle, WorldState


def retrieval_cost(oracle: CostOracle, world: WorldState, robot: str, scene_object: str,
                   lookahead: bool = False) -> float:
    """Seconds from ``world.time`` to the end of the object's drop (non-negative),
    or ``math.inf`` when the robot cannot retrieve it from this world."""
    return oracle.retrieval_time(robot, scene_object, world, lookahead)


def can_retrieve(oracle: CostOracle, world: WorldState, robot: str, scene_object: str,
                 lookahead: bool = False) -> bool:
    """Whether the robot can grasp and carry out the object in this world."""
    return oracle.accessible(robot, scene_object, world, lookahead)


def accessible_objects(oracle: CostOracle, world: WorldState, robot: str,
                       lookahead: bool = False) -> Iterator[str]:
    """The present objects the robot can retrieve from this world, in scene order,
    one at a time (a stream: each answer costs an oracle query, made only when
    the next object is asked for)."""
    taken = {c.lifting for c in world.robots.values() if c.lifting is not None}
    for scene_object in oracle.scene.objects:
        if scene_object.name in world.present and scene_object.name not in taken and \
                oracle.accessible(robot, scene_object.name, world, lookahead):
            yield scene_object.name


def successors(oracle: CostOracle, world: WorldState,
               lookahead: bool = False) -> Iterator[tuple[str, str, WorldState]]:
    """Every decision the scheduling model allows from ``world``, as
    (robot, object, next world) with the next world of
    :meth:`~mrcr_ompl.oracle.CostOracle.apply`: robots in scene order, then
    objects in scene order.

    Without lookahead this includes objects that become accessible once an
    object in flight is lifted (the robot waits for the lift), which
    :func:`accessible_objects` leaves out.
    """
    for robot in oracle.scene.robots:
        for scene_object in oracle.scene.objects:
            if scene_object.name not in world.present:
                continue
            try:
                yield robot.name, scene_object.name, oracle.apply(world, robot.name, scene_object.name, lookahead)
            except BadInput:
                continue  # this robot cannot retrieve it from this world


def makespan_lower_bound(oracle: CostOracle, world: WorldState,
                         trip_bound: Callable[[str, str], float] | None = None) -> float:
    """A lower bound (s) on the makespan of every way to finish ``world`` by
    :meth:`~mrcr_ompl.oracle.CostOracle.apply` decisions: an admissible
    heuristic for a search over worlds that minimizes the makespan.

    With ``b(r, o)`` :func:`optimistic_retrieval_cost`, ``ready_r`` each robot's
    ready time and ``start_r = max(ready_r, world.time)``, the bound is the
    largest of

    * ``world.makespan`` (committed trips only end later if nothing is added);
    * for each present object, ``min_r start_r + b(r, o)`` (some robot takes it,
      leaving no earlier than its decision time);
    * ``(sum_r ready_r + sum_o min_r b(r, o)) / k`` for k robots (each robot makes
      its trips one after another, and the last one ends by the makespan).

    ``math.inf`` when a present object has no retrieval in any world.
    ``trip_bound(robot, object)`` replaces :func:`optimistic_retrieval_cost`, e.g.
    the memoized :meth:`OracleCostFunction.heuristic`.
    """
    if trip_bound is None:
        def trip_bound(robot: str, scene_object: str) -> float:
            return optimistic_retrieval_cost(oracle, robot, scene_object)
    robots = [robot.name for robot in oracle.scene.robots]
    ready = {name: world.robots[name].ready_time if name in world.robots else world.time for name in robots}
    bound = world.makespan
    work = sum(ready.values())
    for scene_object in world.present:
        trips = {name: trip_bound(name, scene_object) for name in robots}
        bound = max(bound, min(max(ready[name], world.time) + trips[name] for name in robots))
        work += min(trips.values())
    return max(bound, work / len(robots))


def rest_to_rest_time(distance: float, max_speed: float, max_accel: float) -> float:
    """The least time (s) to move ``distance`` metres from rest to rest with speed at
    most ``max_speed`` (m/s) and acceleration at most ``max_accel`` (m/s^2): the
    bang-bang profile, ``d/v + v/a`` if it cruises (``d >= v^2/a``), else ``2 sqrt(d/a)``."""
    if distance >= max_speed * max_speed / max_accel:
        return distance / max_speed + max_speed / max_accel
    return 2.0 * math.sqrt(distance / max_accel)


def optimistic_retrieval_cost(oracle: CostOracle, robot: str, scene_object: str) -> float:
    """A lower bound (s) on :func:`retrieval_cost` of this robot and object in *every*
    world state (any objects present, any time, with or without lookahead), for
    admissible heuristics; ``math.inf`` only when no world allows the retrieval.

    The bound is ``2 T(d) + pick + drop``, where ``d`` is the straight-line distance
    from the robot's parking spot to the nearest grasp base pose that is free in the
    emptiest world E (only the target and the other robots' parking spots present)
    and ``T`` is :func:`rest_to_rest_time` under the robot's limits.

    Proof. Take any world Q in which the retrieval exists; its obstacles contain E
    (the target is present while it is picked, and the parking spots always are).
    (1) The trip ends no earlier than ``departure + 2 drive + pick + drop`` and
    ``departure >= world.time``: exit bookings only delay a departure, lookahead
    only delays it until a blocker is lifted, and the name-based API never stretches
    a drive (congestion factor 1). (2) The drive is a rest-to-rest motion from the
    parking spot to a base pose p free in Q, so p is free in E (fewer obstacles) and
    ``|p - start| >= d``; the drive back is its time reverse. (3) A motion that
    covers a net displacement of at least d with ``|v| <= v_max`` and
    ``|a| <= a_max`` lasts at least T(d): the time-optimal 1-D profile of the
    projected motion along the displacement is bang-bang (Pontryagin), and the
    projection obeys the same bounds. Hence every retrieval time is at least
    ``2 T(d) + pick + drop``. If no path exists even in E, the oracle's witness for E
    is None, which by the witness property holds for every world containing E,
    i.e. for every world: the bound ``inf`` is then exact.

    The shortest *path* in E is deliberately not used: the timed drive fillets the
    polyline's corners inside the clearance margin, so a drive in a fuller world may
    be shorter than the emptiest world's polyline minus its fillet savings.
    """
    robot_index = oracle.scene.robot_index(robot)
    object_index = oracle.scene.object_index(scene_object)
    emptiest = oracle.obstacle_mask(robot_index, 1 << object_index)
    if oracle.witness(robot_index, object_index, emptiest)[1] is None:
        return math.inf
    roadmap = oracle.roadmap(robot_index)
    sinks = [sink for sink in roadmap.sinks_of_object[object_index]
             if roadmap.node_alive[sink] and not int(roadmap.node_cover[sink]) & emptiest]
    start = roadmap.node_xy[roadmap.start_nodes[robot_index]]
    distance = float(np.min(np.linalg.norm(roadmap.node_xy[sinks] - start, axis=1)))
    limits = oracle.scene.robots[robot_index]
    return 2.0 * rest_to_rest_time(distance, limits.max_speed, limits.max_accel) + oracle.pick_time + \
        oracle.drop_time


class OracleCostFunction:
    """A cost function ``cost(world, robot, object) -> seconds or inf`` over one
    oracle, for planners that take a callable; ``heuristic(robot, object)`` is the
    matching admissible lower bound (memoized: it depends on no world).

    Parameters
    ----------
    oracle
        The cost oracle (give it ``cache=...`` to share answers between runs).
    lookahead
        Whether objects other robots are about to lift count as gone from their
        lift time.
    """

    def __init__(self, oracle: CostOracle, lookahead: bool = False) -> None:
        self.oracle = oracle
        self.lookahead = lookahead
        self._heuristics: dict[tuple[str, str], float] = {}

    def __call__(self, world: WorldState, robot: str, scene_object: str) -> float:
        return retrieval_cost(self.oracle, world, robot, scene_object, self.lookahead)

    def feasible(self, world: WorldState, robot: str, scene_object: str) -> bool:
        """Whether the retrieval is possible in this world."""
        return can_retrieve(self.oracle, world, robot, scene_object, self.lookahead)

    def accessible(self, world: WorldState, robot: str) -> Iterator[str]:
        """The objects the robot can retrieve from this world (:func:`accessible_objects`)."""
        return accessible_objects(self.oracle, world, robot, self.lookahead)

    def apply(self, world: WorldState, robot: str, scene_object: str) -> WorldState:
        """The next world (:meth:`~mrcr_ompl.oracle.CostOracle.apply`, with this lookahead)."""
        return self.oracle.apply(world, robot, scene_object, self.lookahead)

    def heuristic(self, robot: str, scene_object: str) -> float:
        """A lower bound (s) on the cost in every world (:func:`optimistic_retrieval_cost`)."""
        key = (robot, scene_object)
        if key not in self._heuristics:
            self._heuristics[key] = optimistic_retrieval_cost(self.oracle, robot, scene_object)
        return self._heuristics[key]
