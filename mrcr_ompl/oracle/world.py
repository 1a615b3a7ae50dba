"""World states of the public, name-based oracle API: which objects are still
waiting to be taken, and what each robot is committed to (times in seconds).

A world is a value: :meth:`~mrcr_ompl.oracle.CostOracle.apply` returns a new one
and never changes the old, so a search may keep every world it has seen, and
worlds are hashable (usable as dictionary keys and in sets).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

#: An exit passage booked by a trip: absolute (start, end) in seconds.
Passage = tuple[float, float]


@dataclass(frozen=True)
class RobotCommitment:
    """What a robot is doing in a world state: free from ``ready_time`` (s) on, and
    possibly on its way to lift ``lifting`` at ``lift_time`` (s).

    ``departure`` (s), ``passages`` (absolute exit intervals, s), ``route``
    (the roadmap nodes of its path) and ``stretch`` (its drives' congestion
    factor) describe the robot's latest trip for the ``vg-exit`` cost model,
    which books the exit and keeps trips from meeting in the room
    (:meth:`~mrcr_ompl.oracle.CostOracle.apply` fills them in; other models
    ignore them).
    """

    ready_time: float = 0.0
    lifting: str | None = None
    lift_time: float | None = None
    departure: float | None = None
    passages: tuple[Passage, ...] = ()
    route: tuple[int, ...] = ()
    stretch: float = 1.0


@dataclass(frozen=True)
class WorldState:
    """A world for the public oracle API: the objects still present at ``time``
    (seconds) and each robot's commitment, by name.

    ``present`` are the objects no robot has taken yet. An object a robot is on
    its way to lift (``robots[name].lifting``) is still an obstacle until its
    ``lift_time``, whether or not it is also listed in ``present``; with
    lookahead it counts as gone from then on. ``time`` is when the latest
    decision was taken: no robot leaves before it.
    """

    present: frozenset[str]
    robots: Mapping[str, RobotCommitment] = field(default_factory=dict)
    time: float = 0.0

    def __hash__(self) -> int:
        return hash((self.present, tuple(sorted(self.robots.items())), self.time))

    @property
    def in_flight(self) -> frozenset[str]:
        """Objects robots have taken but not lifted yet at ``time``."""
        return frozenset(commitment.lifting for commitment in self.robots.values()
                         if commitment.lifting is not None and commitment.lift_time is not None
                         and commitment.lift_time > self.time)

    @property
    def finished(self) -> bool:
        """Whether every object has been given to a robot."""
        return not self.present

    @property
    def makespan(self) -> float:
        """When the last committed trip ends (s): the makespan of a finished world."""
        return max((commitment.ready_time for commitment in self.robots.values()), default=self.time)
