"""Iterated local search on the cost model's makespan: good plans near given ones.

A plan here is its *sequences*: for every robot, the objects it removes in
order (:func:`~mrcr_ompl.task.result.assignment_key`). The cost model times
any sequences in a few milliseconds, and a plan one move away from one it
timed replays only from where the two part
(:func:`~mrcr_ompl.task.schedule.replay`). So a local search on the model's
makespan reaches a local optimum in about a second at two robots and 15
objects, where the same search on executed makespan
(:mod:`mrcr_ompl.execution.refinement`) needs an execution of seconds per
plan it judges.

The neighbourhood (:func:`neighbours`) is the loop's: an object moved to another
robot (at every position), two objects of different robots swapped, two
consecutive objects of one robot swapped. :func:`model_optima`:

1. descends (first improvement, the neighbours in a random order) from each
   start in turn;
2. then, while its budget lasts, perturbs the best local optimum found so far
   by :data:`KICK_MOVES` random moves and descends again (iterated local
   search, Lourenço, Martin and Stützle, "Iterated Local Search", Handbook of
   Metaheuristics, 2003).

It returns the distinct local optima it reached, best predicted first: often
plans the planner's own search did not return (on held-out k = 2, n = 15
scenes the search from greedy's plan predicted 1-25 s less than greedy's
plan). They are predictions like any other: the model
errs by a few per cent on a plan, and more on plans a search picks for their
low prediction, so the caller executes them before it trusts them.

Deterministic for a given seed and count of evaluations; a ``deadline`` (a
:func:`time.perf_counter` instant) may end it sooner, with the optima reached.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Iterator, Sequence

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.schedule import ScheduleState, SequenceReplay, replay

Sequences = tuple[tuple[int, ...], ...]

#: Random moves of one perturbation: one move is undone by the next descent,
#: two leave it somewhere a descent does not return from at once.
KICK_MOVES = 2


def neighbours(sequences: Sequences) -> Iterator[Sequences]:
    """Every plan one move away (see the module docstring), each once."""
    robots = len(sequences)
    seen: set[Sequences] = {sequences}

    def fresh(candidate: list[list[int]]) -> Iterator[Sequences]:
        key = tuple(tuple(sequence) for sequence in candidate)
        if key not in seen:
            seen.add(key)
            yield key

    for source in range(robots):
        for position, scene_object in enumerate(sequences[source]):
            rest = list(sequences[source][:position] + sequences[source][position + 1:])
            for target in range(robots):
                if target == source:
                    continue
                for insert in range(len(sequences[target]) + 1):
                    moved = [list(sequence) for sequence in sequences]
                    moved[source] = rest
                    moved[target] = list(sequences[target][:insert]) + [scene_object] + list(sequences[target][insert:])
                    yield from fresh(moved)
    for first in range(robots):
        for second in range(first + 1, robots):
            for i, a in enumerate(sequences[first]):
                for j, b in enumerate(sequences[second]):
                    swapped = [list(sequence) for sequence in sequences]
                    swapped[first][i], swapped[second][j] = b, a
                    yield from fresh(swapped)
    for robot in range(robots):
        for position in range(len(sequences[robot]) - 1):
            reordered = [list(sequence) for sequence in sequences]
            reordered[robot][position], reordered[robot][position + 1] = (reordered[robot][position + 1],
                                                                          reordered[robot][position])
            yield from fresh(reordered)


class _Evaluations:
    """The model's makespan of sequences, memoised, within a count of
    evaluations (a memoised one counts too, so that a search circling among
    plans it knows still ends) and a deadline."""

    def __init__(self, oracle: CostOracle, lookahead: bool, evaluations: int, deadline: float) -> None:
        self.oracle, self.lookahead, self.left, self.deadline = oracle, lookahead, evaluations, deadline
        self.replays: dict[Sequences, SequenceReplay | None] = {}

    @property
    def spent(self) -> bool:
        return self.left <= 0 or time.perf_counter() >= self.deadline

    def makespan(self, sequences: Sequences, near: Sequences | None = None) -> float:
        """The model's makespan (s) of ``sequences``, replayed from the decisions
        it shares with ``near`` (evaluated before); ``inf`` when they deadlock."""
        self.left -= 1
        if sequences not in self.replays:
            self.replays[sequences] = replay(self.oracle, sequences, self.lookahead,
                                             None if near is None else self.replays[near])
        return self.known(sequences)

    def known(self, sequences: Sequences) -> float:
        """The makespan (s) of sequences already evaluated, free of charge."""
        replayed = self.replays[sequences]
        return math.inf if replayed is None else replayed.state.makespan


def _descend(current: Sequences, evaluations: _Evaluations, generator: random.Random) -> tuple[Sequences, bool]:
    """First-improvement descent from ``current``, the neighbours of each plan
    tried in a random order: where it ended, and whether that is a local optimum
    (False: the budget cut it)."""
    value = evaluations.makespan(current)
    while not evaluations.spent:
        candidates = list(neighbours(current))
        generator.shuffle(candidates)
        for candidate in candidates:
            if evaluations.spent:
                return current, False
            candidate_value = evaluations.makespan(candidate, current)
            if candidate_value < value - 1e-9:
                current, value = candidate, candidate_value
                break
        else:
            return current, True
    return current, False


def _kick(current: Sequences, generator: random.Random) -> Sequences | None:
    """:data:`KICK_MOVES` random moves from ``current``; None when a plan on the
    way has no neighbours (no objects, or one robot with one object)."""
    for _ in range(KICK_MOVES):
        moves = list(neighbours(current))
        if not moves:
            return None
        current = generator.choice(moves)
    return current


def model_optima(oracle: CostOracle, starts: Sequence[Sequences], lookahead: bool, *, seed: int, evaluations: int,
                 deadline: float = math.inf) -> list[ScheduleState]:
    """Local optima of the cost model's makespan near ``starts``, best first.

    Parameters
    ----------
    oracle
        The cost model (its trips and timing).
    starts
        Plans to descend from, in the order given (sequences per robot; plans
        that deadlock under the model are skipped).
    lookahead
        As for the model's schedules.
    seed
        Seeds the order of the neighbours and the perturbations.
    evaluations
        At most this many plans timed by the model (each about 1-3 ms at
        n = 15; one timed before counts again, at no cost): the budget that
        makes the result the same on any machine.
    deadline
        A :func:`time.perf_counter` instant that ends the search sooner.

    Returns
    -------
    list of ScheduleState
        The distinct local optima the descents reached, best predicted first,
        and where a descent from a start ended if the budget cut it (no worse
        than that start); empty when no start is feasible.
    """
    if isinstance(evaluations, bool) or not isinstance(evaluations, int) or evaluations < 1:
        raise ValueError(f"evaluations: must be an integer >= 1, got {evaluations!r}")
    generator = random.Random(seed)
    budget = _Evaluations(oracle, lookahead, evaluations, deadline)
    optima: set[Sequences] = set()
    for start in starts:
        if budget.spent:
            break
        if math.isfinite(budget.makespan(start)):
            # Kept even when cut: it is no worse than the start.
            optima.add(_descend(start, budget, generator)[0])
    while optima and not budget.spent:
        best = min(optima, key=budget.known)
        kicked = _kick(best, generator)
        if kicked is None:
            break
        if math.isfinite(budget.makespan(kicked, best)):
            ended, optimal = _descend(kicked, budget, generator)
            if optimal:
                optima.add(ended)
    ranked = sorted(optima, key=lambda sequences: (budget.known(sequences), sequences))
    return [replayed.state for replayed in (budget.replays[sequences] for sequences in ranked) if replayed is not None]
