"""The exceptions of the public API, each carrying the exit code ``mrcr`` gives it.

Every failure the library reports on purpose is a :class:`MrcrError`; its
``exit_code`` is what the command line exits with for it, so scripts that call
the library and scripts that call ``mrcr`` can treat failures alike:

=======================  =========  ==============================================
exception                exit code  what happened
=======================  =========  ==============================================
:class:`BadInput`        2          a file, option or argument is wrong (the
                                    message names the field and the reason)
:class:`InfeasibleScene` 3          the instance has no solution (the message
                                    names the object or robot)
:class:`NoPlanInTime`    4          no plan within the time limit, or the planner
                                    gave up
:class:`InvalidPlanError` 1         the software made a plan its own validator
                                    refuses: a bug
=======================  =========  ==============================================

:class:`BadInput` is also a :class:`ValueError`, and :class:`UnknownName` also a
:class:`KeyError`, so code written against the older exceptions keeps working.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mrcr_ompl.task.result import PlanStatus

#: How many valid names an :class:`UnknownName` message lists before "... and N more".
MAX_LISTED_NAMES = 30


class MrcrError(Exception):
    """The base of every failure the library reports on purpose."""

    #: The exit code ``mrcr`` gives this failure.
    exit_code: int = 1


class BadInput(MrcrError, ValueError):
    """A file, option or argument is wrong; the message names the field and why (exit code 2)."""

    exit_code = 2


class UnknownName(BadInput, KeyError):
    """A robot or object name the scene does not have; the message lists the valid ones (exit code 2).

    Parameters
    ----------
    kind
        What was looked up: ``"robot"`` or ``"object"``.
    name
        The name asked for.
    valid
        The names there are, in their order.
    owner
        Whose names they are, for the message (``"the scene's"``, ``"the bundled"``).
    """

    def __init__(self, kind: str, name: object, valid: Iterable[str], owner: str = "the scene's") -> None:
        names = list(valid)
        shown = ", ".join(names[:MAX_LISTED_NAMES])
        if len(names) > MAX_LISTED_NAMES:
            shown += f", ... and {len(names) - MAX_LISTED_NAMES} more"
        message = f"no {kind} named {name!r} ({owner} {kind}s: {shown or 'none'})"
        super().__init__(message)
        self.kind, self.name, self.valid = kind, name, tuple(names)
        self.message = message

    def __str__(self) -> str:
        # KeyError would show the message in quotes.
        return self.message


class InfeasibleScene(MrcrError):
    """The instance has no solution; the message names the object or robot (exit code 3)."""

    exit_code = 3


class NoPlanInTime(MrcrError):
    """No plan within the time limit, or the planner gave up (exit code 4).

    Parameters
    ----------
    status
        The task planner's status (a :class:`mrcr_ompl.task.PlanStatus`).
    message
        What stopped the planner.
    """

    exit_code = 4

    def __init__(self, status: PlanStatus, message: str) -> None:
        super().__init__(message)
        self.status = status


class InvalidPlanError(MrcrError, RuntimeError):
    """The software produced a plan its own validator refuses: a bug (exit code 1)."""

    exit_code = 1
