"""World states of the public, name-based oracle API: which objects are still
present, and what each robot is committed to (times in seconds)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field


@dataclass(frozen=True)
class RobotCommitment:
    """What a robot is doing in a world state: free from ``ready_time`` (s) on, and
    possibly on its way to lift ``lifting`` at ``lift_time`` (s)."""

    ready_time: float = 0.0
    lifting: str | None = None
    lift_time: float | None = None


@dataclass(frozen=True)
class WorldState:
    """A world for the public oracle API: the objects still present at ``time``
    (seconds) and each robot's commitment, by name."""

    present: frozenset[str]
    robots: Mapping[str, RobotCommitment] = field(default_factory=dict)
    time: float = 0.0
