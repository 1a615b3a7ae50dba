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
    valid plan of the instance (0 when it proved none)."""

    status: PlanStatus
    trips: list[Retrieval] = field(default_factory=list)
    predicted_makespan: float = float("inf")
    message: str = ""
    expanded: int = 0
    lower_bound: float = 0.0

    @property
    def solved(self) -> bool:
        """Whether the result holds a complete plan (possibly cut short by the time limit)."""
        return self.status in (PlanStatus.SOLVED, PlanStatus.TIMEOUT_WITH_SOLUTION)


class Budget:
    """A wall-clock limit in seconds (None: no limit) and where progress goes.

    Planners call :meth:`expired` in their loops and :meth:`report` with how much
    of their work is done; ``progress`` (e.g. a tqdm bar's update) receives
    (done, total) and is optional, so library runs stay silent.
    """

    def __init__(self, seconds: float | None = None,
                 progress: Callable[[int, int], None] | None = None) -> None:
        self.seconds = seconds
        self.progress = progress
        self._end = None if seconds is None else time.monotonic() + seconds

    def expired(self) -> bool:
        return self._end is not None and time.monotonic() > self._end

    def remaining(self) -> float | None:
        """Seconds left (0 once expired); None without a limit."""
        return None if self._end is None else max(0.0, self._end - time.monotonic())

    def report(self, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(done, total)
