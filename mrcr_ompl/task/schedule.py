"""The scheduling model every task planner searches: states and the one transition.

A schedule is a sequence of *decisions* (robot, object). Decision times never go
backwards: decision ``m`` is taken at ``max(ready time of its robot, time of
decision m - 1)``, and the robot then leaves as soon as the world allows. This is
the list-scheduling view of the seed paper's planners (Tang, Han, Yu, IROS 2020):
robots never idle on purpose, they only wait for an object to become accessible.

Because decisions are ordered in time, the only objects whose lift lies in the
future at a decision are the ones on the last trip of each other robot, so a
state needs per robot just its ready time and its last trip.

Accessibility at a decision:

* without lookahead, a robot sees the world as it is: objects other robots are
  about to lift are obstacles. If its object is not accessible yet, the robot
  waits for the next lift and looks again;
* with lookahead, objects in flight count as gone from their lift time, and the
  robot may leave early enough to arrive just after the lift.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from mrcr_ompl.oracle import CostOracle, Retrieval, TripUnderWay


@dataclass(frozen=True)
class ScheduleState:
    """A partial schedule. ``assigned`` is the bit mask of objects already given to a
    robot; ``ready`` per robot the time (s) it is back and free; ``last_trip`` per
    robot its latest retrieval; ``parent`` the state before the latest decision."""

    assigned: int
    ready: tuple[float, ...]
    last_trip: tuple[Retrieval | None, ...]
    decision_time: float
    makespan: float
    parent: ScheduleState | None = None
    trip: Retrieval | None = None

    @classmethod
    def initial(cls, robots: int) -> ScheduleState:
        return cls(0, (0.0,) * robots, (None,) * robots, 0.0, 0.0)

    def decided_trip(self) -> Retrieval:
        """``trip``, the retrieval of the latest decision, which every state but the
        initial one has (:func:`advance` and :func:`successor` always set it)."""
        if self.trip is None:
            raise ValueError("the initial schedule state has no decided trip")
        return self.trip

    def trips(self) -> list[Retrieval]:
        """The decisions so far, in decision order."""
        trips = []
        state: ScheduleState | None = self
        while state is not None and state.trip is not None:
            trips.append(state.trip)
            state = state.parent
        trips.reverse()
        return trips

    def booked(self, time: float, robot_index: int) -> tuple[tuple[float, float], ...]:
        """Exit passages other robots' last trips hold after ``time`` (s)."""
        return tuple(passage for index, trip in enumerate(self.last_trip)
                     if trip is not None and index != robot_index for passage in trip.passages if passage[1] > time)

    def busy(self, time: float, robot_index: int) -> tuple[tuple[float, float], ...]:
        """(departure, end) of other robots' last trips not over at ``time`` (s)."""
        return tuple((trip.departure, trip.end) for index, trip in enumerate(self.last_trip)
                     if trip is not None and index != robot_index and trip.end > time)

    def under_way(self, time: float, robot_index: int) -> tuple[TripUnderWay, ...]:
        """Other robots' last trips not over at ``time`` (s), for the meetings rule."""
        return tuple(TripUnderWay(index, trip.path.nodes, trip.departure, trip.stretch)
                     for index, trip in enumerate(self.last_trip)
                     if trip is not None and index != robot_index and trip.end > time)

    def in_flight(self, time: float, robot_index: int) -> tuple[tuple[int, float], ...]:
        """Objects other robots lift after ``time``: (object index, lift time)."""
        return tuple((trip.object_index, trip.lift) for index, trip in enumerate(self.last_trip)
                     if trip is not None and index != robot_index and trip.lift > time)


def mask_indices(mask: int) -> list[int]:
    """The indices of the set bits of a bit mask (objects, in the masks the
    schedule keeps), in increasing order."""
    return [index for index in range(mask.bit_length()) if mask >> index & 1]


def _worlds_while_waiting(unassigned: int, in_flight: tuple[tuple[int, float], ...],
                          decision_time: float) -> list[tuple[int, float]]:
    """(present objects, start time) a robot without lookahead tries in turn: the
    world now, then the world after each lift in flight."""
    present = unassigned
    for flying_index, _ in in_flight:
        present |= 1 << flying_index
    worlds = [(present, decision_time)]
    for flying_index, lift in sorted(in_flight, key=lambda item: item[1]):
        present &= ~(1 << flying_index)
        worlds.append((present, max(decision_time, lift)))
    return worlds


def plan_retrieval(oracle: CostOracle, unassigned: int, in_flight: tuple[tuple[int, float], ...],
                   robot_index: int, object_index: int, decision_time: float, lookahead: bool,
                   booked: tuple[tuple[float, float], ...] = (),
                   busy: tuple[tuple[float, float], ...] = (),
                   under_way: tuple[TripUnderWay, ...] = ()) -> Retrieval | None:
    """The trip a robot makes for an object from a decision at ``decision_time``.

    ``unassigned`` is the mask of objects no robot has taken yet; ``in_flight`` the
    objects taken but still in the world. Without lookahead, a robot whose object
    is inaccessible waits for the next lift and tries again. Returns None when the
    object stays inaccessible after every lift in flight. ``booked`` are the exit
    passages of other robots, ``busy`` their trips and ``under_way`` the same
    trips with their paths (for the oracle's ``vg-exit`` model).
    """
    if lookahead:
        present = _worlds_while_waiting(unassigned, in_flight, decision_time)[0][0]
        return oracle.retrieval(robot_index, object_index, present, decision_time, in_flight, lookahead=True,
                                booked=booked, busy=busy, under_way=under_way)
    for present, start in _worlds_while_waiting(unassigned, in_flight, decision_time):
        retrieval = oracle.retrieval(robot_index, object_index, present, start, booked=booked, busy=busy,
                                     under_way=under_way)
        if retrieval is not None:
            return retrieval
    return None


def retrieval_end_bound(oracle: CostOracle, unassigned: int, in_flight: tuple[tuple[int, float], ...],
                        robot_index: int, object_index: int, decision_time: float, lookahead: bool) -> float:
    """A lower bound (s) on the end of :func:`plan_retrieval`'s trip, timing no path;
    ``inf`` exactly when that trip does not exist."""
    def bound(present: int, start: float, flying: tuple[tuple[int, float], ...], ahead: bool) -> float:
        return oracle.retrieval_end_bound(robot_index, object_index, present, start, flying, ahead)

    return _bound_in_the_world_tried(bound, unassigned, in_flight, decision_time, lookahead)


def retrieval_end_floor(oracle: CostOracle, unassigned: int, in_flight: tuple[tuple[int, float], ...],
                        robot_index: int, object_index: int, decision_time: float, lookahead: bool) -> float:
    """A lower bound (s) on the end of :func:`plan_retrieval`'s trip inside a
    schedule (given ``busy``), with the timed drives the oracle has and the
    least congestion stretch (:meth:`CostOracle.retrieval_end_floor`); ``inf``
    exactly when that trip does not exist."""
    def bound(present: int, start: float, flying: tuple[tuple[int, float], ...], ahead: bool) -> float:
        return oracle.retrieval_end_floor(robot_index, object_index, present, start, flying, ahead, stretched=True)

    return _bound_in_the_world_tried(bound, unassigned, in_flight, decision_time, lookahead)


def _bound_in_the_world_tried(bound: Callable[[int, float, tuple[tuple[int, float], ...], bool], float],
                              unassigned: int, in_flight: tuple[tuple[int, float], ...], decision_time: float,
                              lookahead: bool) -> float:
    """``bound(present, start, in_flight, lookahead)`` in the world
    :func:`plan_retrieval` times the trip in: with lookahead the world now,
    with the objects in flight; without, the first world while waiting (the
    world now, then after each lift) where the bound is finite. ``inf`` when
    there is none."""
    if lookahead:
        present = _worlds_while_waiting(unassigned, in_flight, decision_time)[0][0]
        return bound(present, decision_time, in_flight, True)
    for present, start in _worlds_while_waiting(unassigned, in_flight, decision_time):
        found = bound(present, start, (), False)
        if found < float("inf"):
            return found
    return float("inf")


def advance(oracle: CostOracle, state: ScheduleState, robot_index: int, object_index: int,
            lookahead: bool) -> ScheduleState | None:
    """The state after giving ``object_index`` to ``robot_index``, or None if the
    robot cannot retrieve it (even after every lift in flight)."""
    decision_time = max(state.ready[robot_index], state.decision_time)
    in_flight = state.in_flight(decision_time, robot_index)
    unassigned = oracle.all_objects & ~state.assigned
    retrieval = plan_retrieval(oracle, unassigned, in_flight, robot_index, object_index, decision_time, lookahead,
                               state.booked(decision_time, robot_index), state.busy(decision_time, robot_index),
                               state.under_way(decision_time, robot_index))
    if retrieval is None:
        return None
    return successor(state, retrieval, decision_time)


def successor(state: ScheduleState, retrieval: Retrieval, decision_time: float) -> ScheduleState:
    """The state after ``retrieval``, decided at ``decision_time``."""
    robot_index = retrieval.robot_index
    ready = list(state.ready)
    ready[robot_index] = retrieval.end
    last_trip = list(state.last_trip)
    last_trip[robot_index] = retrieval
    return ScheduleState(state.assigned | (1 << retrieval.object_index), tuple(ready), tuple(last_trip),
                         decision_time, max(state.makespan, retrieval.end), state, retrieval)


@dataclass(frozen=True)
class SequenceReplay:
    """The model's schedule of per-robot object orders, decision by decision
    (:func:`replay`): ``states[j]`` is the state after ``j`` decisions and
    ``positions[j]`` how far each robot's order had got then. A plan that
    shares the decisions' objects with this one replays only from where they
    part (see :func:`replay`)."""

    sequences: tuple[tuple[int, ...], ...]
    states: tuple[ScheduleState, ...]
    positions: tuple[tuple[int, ...], ...]

    @property
    def state(self) -> ScheduleState:
        """The complete schedule."""
        return self.states[-1]


def _shared_decisions(near: SequenceReplay, sequences: Sequence[Sequence[int]]) -> int:
    """How many of ``near``'s decisions ``sequences`` takes the same way.

    A decision looks at each robot's next object (the robots it tries in turn,
    and which robots have objects left), so it repeats exactly when every
    robot's next object is the same in both orders, or neither order has one.
    Positions only grow, so the decisions that repeat are a prefix."""
    common = []
    for old, new in zip(near.sequences, sequences):
        if tuple(old) == tuple(new):
            common.append(len(old) + 1)
            continue
        length = 0
        while length < min(len(old), len(new)) and old[length] == new[length]:
            length += 1
        common.append(length)
    shared = 0
    while shared < len(near.states) - 1 and all(position < limit for position, limit
                                                 in zip(near.positions[shared], common)):
        shared += 1
    return shared


def replay(oracle: CostOracle, sequences: Sequence[Sequence[int]], lookahead: bool,
           near: SequenceReplay | None = None) -> SequenceReplay | None:
    """The schedule of given per-robot object orders, as the model times it,
    with every decision on the way.

    Decisions are taken as the model takes them, in time order: the robot free
    first (ties: the lower index) takes the next object of its own sequence; if
    it cannot retrieve that object even after every lift in flight (another
    robot's later trip must lift a blocker first), the robot free next goes
    first. None when no robot can go on (the orders deadlock or an object is out
    of reach).

    Parameters
    ----------
    oracle
        Trip feasibility and timing.
    sequences
        For every robot, the object indices it removes, in order; every object
        exactly once over all robots.
    lookahead
        Whether robots may count objects in flight as gone from their lift time.
    near
        The replay of another plan of the same oracle and lookahead: the
        decisions the two share are taken from it, not timed again (the same
        schedule, sooner; a local search's neighbours share a third to a half
        of them).
    """
    robots = len(oracle.scene.robots)
    if len(sequences) != robots:
        raise ValueError(f"sequences: one per robot ({robots}), got {len(sequences)}")
    shared = 0 if near is None else _shared_decisions(near, sequences)
    if near is None or shared == 0:
        states, trail = [ScheduleState.initial(robots)], [(0,) * robots]
    else:
        states, trail = list(near.states[:shared + 1]), list(near.positions[:shared + 1])
    positions, state = list(trail[-1]), states[-1]
    while any(positions[index] < len(sequences[index]) for index in range(robots)):
        order = sorted((index for index in range(robots) if positions[index] < len(sequences[index])),
                       key=lambda index: (max(state.ready[index], state.decision_time), index))
        for robot_index in order:
            following = advance(oracle, state, robot_index, sequences[robot_index][positions[robot_index]],
                                lookahead)
            if following is not None:
                state = following
                positions[robot_index] += 1
                states.append(state)
                trail.append(tuple(positions))
                break
        else:
            return None
    return SequenceReplay(tuple(tuple(sequence) for sequence in sequences), tuple(states), tuple(trail))


def replay_sequences(oracle: CostOracle, sequences: Sequence[Sequence[int]], lookahead: bool) -> ScheduleState | None:
    """The schedule of given per-robot object orders, as the model times it
    (:func:`replay`, without the decisions on the way); None when they
    deadlock."""
    replayed = replay(oracle, sequences, lookahead)
    return None if replayed is None else replayed.state
