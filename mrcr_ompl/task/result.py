"""What a task planner returns: a status and, when solved, the ordered decisions."""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the oracle is heavy to import; a result only holds its retrievals
    from mrcr_ompl.oracle import Retrieval


class PlanStatus(enum.Enum):
    """Outcome of a planner run."""

    SOLVED = "solved"
    #: The time limit cut an anytime planner's search: the plan is the best complete
    #: one found so far, not proven the planner's best.
    TIMEOUT_WITH_SOLUTION = "timeout-with-solution"
    INFEASIBLE = "infeasible"
    TIMEOUT = "timeout"


@dataclass
class TaskPlanResult:
    """A task plan: the trips in decision order and the makespan the planner
    predicts for them (seconds). ``message`` explains a failure, naming objects.
    ``lower_bound`` is a bound (s) the planner proved on the makespan of every
    valid plan of the instance (0 when it proved none). ``candidates`` are other
    complete plans the search found good (trips in decision order, best
    predicted first), for execution in the loop to choose among
    (:mod:`mrcr_ompl.execution.refinement`)."""

    status: PlanStatus
    trips: list[Retrieval] = field(default_factory=list)
    predicted_makespan: float = float("inf")
    message: str = ""
    expanded: int = 0
    lower_bound: float = 0.0
    candidates: list[list[Retrieval]] = field(default_factory=list)

    @property
    def solved(self) -> bool:
        """Whether the result holds a complete plan (possibly cut short by the time limit)."""
        return self.status in (PlanStatus.SOLVED, PlanStatus.TIMEOUT_WITH_SOLUTION)


class Budget:
    """A wall-clock limit in seconds (None: no limit) and where progress goes.

    Planners call :meth:`expired` in their loops and :meth:`report` with how much
    of their work is done; ``progress`` (e.g. a tqdm bar's update) receives
    (done, total) and is optional, so library runs stay silent.

    ``enough_gap`` (a ratio, e.g. 0.02) tells a planner that proves bounds (A*)
    that a plan proven within that relative gap of the optimum (incumbent over
    proven lower bound, less one) is worth no more of the budget, nor is a
    search that will not reach that gap in the budget left: set when the plan
    is then judged by execution, which the cost model predicts only to within
    a few per cent. None: search to the proof or the limit.
    """

    def __init__(self, seconds: float | None = None,
                 progress: Callable[[int, int], None] | None = None, *,
                 enough_gap: float | None = None) -> None:
        if enough_gap is not None and not enough_gap >= 0.0:
            raise ValueError(f"enough_gap: must be a ratio >= 0 or None, got {enough_gap!r}")
        self.seconds = seconds
        self.progress = progress
        self.enough_gap = enough_gap
        self._end = None if seconds is None else time.monotonic() + seconds

    def expired(self) -> bool:
        return self._end is not None and time.monotonic() > self._end

    def remaining(self) -> float | None:
        """Seconds left (0 once expired); None without a limit."""
        return None if self._end is None else max(0.0, self._end - time.monotonic())

    def report(self, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(done, total)


def assignment_key(trips: list[Retrieval], robots: int) -> tuple[tuple[int, ...], ...]:
    """Each robot's objects in order: what two plans must share to be the same plan."""
    sequences: list[list[int]] = [[] for _ in range(robots)]
    for trip in trips:
        sequences[trip.robot_index].append(trip.object_index)
    return tuple(tuple(sequence) for sequence in sequences)


class CandidatePool:
    """The ``capacity`` best distinct complete plans a search meets (by predicted
    makespan, ties kept in arrival order), for :attr:`TaskPlanResult.candidates`."""

    def __init__(self, robots: int, capacity: int = 8) -> None:
        self.robots = robots
        self.capacity = capacity
        self._plans: dict[tuple[tuple[int, ...], ...], tuple[float, int, list[Retrieval]]] = {}
        self._arrivals = 0

    def offer(self, makespan: float, trips: list[Retrieval]) -> None:
        """Keep the plan if it is among the best distinct ones so far."""
        key = assignment_key(trips, self.robots)
        known = self._plans.get(key)
        if known is not None and known[0] <= makespan:
            return
        if known is None and len(self._plans) >= self.capacity:
            worst = max(self._plans, key=lambda item: self._plans[item][:2])
            if self._plans[worst][0] <= makespan:
                return
            del self._plans[worst]
        self._arrivals += 1
        self._plans[key] = (makespan, self._arrivals, list(trips))

    def admits(self, makespan: float) -> bool:
        """Whether a plan of this predicted makespan (s) could be kept; lets a
        search skip collecting the trips of one that could not."""
        if len(self._plans) < self.capacity:
            return True
        return makespan < max(plan[0] for plan in self._plans.values())

    def best_first(self) -> list[list[Retrieval]]:
        """The kept plans' trips, best predicted makespan first."""
        return [trips for _, _, trips in sorted(self._plans.values(), key=lambda item: item[:2])]
