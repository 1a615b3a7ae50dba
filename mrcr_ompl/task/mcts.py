"""Monte Carlo tree search task planner, anytime and seeded.

After the seed paper's MCTS planner (Tang, Han, Yu, IROS 2020): at each committed
decision a search tree grows from the current schedule state; a child is one
(robot, object) decision of the scheduling model in :mod:`mrcr_ompl.task.schedule`;
leaves are valued by a greedy rollout; and once the tree below the root is three
decisions deep (or the per-decision iteration budget is spent) the planner
commits to the most visited child, re-roots there and repeats.

Two departures from the paper:

* the selection rule *minimizes* makespan. A rollout ending at makespan ``m`` is
  rewarded ``(upper - m) / (upper - lower)`` clipped to [0, 1], where ``lower``
  is the model-free lower bound of :mod:`mrcr_ompl.task.bounds` and ``upper``
  is :data:`REWARD_CEILING` times greedy's makespan, so shorter schedules earn
  more and UCB1's exploration term works on a fixed scale;
* the planner is anytime: it keeps the best complete schedule any rollout
  found and returns the better of that and the committed one. The very first
  rollout is :func:`~mrcr_ompl.task.greedy.plan_greedy`'s plan, so MCTS is never
  worse than greedy.

Children follow the decision order of the model as greedy does: the robot that is
free first decides (ties: lower index); when it can retrieve nothing, the next
one. Later rollouts are the cheap "distance over speed" policy: the same robot
takes the object with the least lower bound on its trip end
(:func:`~mrcr_ompl.task.schedule.retrieval_end_bound`, which times no path),
perturbed by seeded noise so that rollouts differ; only the chosen trip is timed.
Subtrees whose partial makespan already reaches the best complete one are
pruned (makespans never decrease), and fully explored subtrees are closed, so on
small instances the search ends with the model's optimum over this decision order.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.task.bounds import makespan_lower_bound

# Greedy's exact step, private there: the first rollout must be greedy's plan.
from mrcr_ompl.task.greedy import nearest_retrieval, plan_greedy
from mrcr_ompl.task.result import Budget, CandidatePool, PlanStatus, TaskPlanResult
from mrcr_ompl.task.schedule import ScheduleState, advance, retrieval_end_bound

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

#: Iterations per committed decision when none are given: a cap that the
#: depth rule (:data:`COMMIT_DEPTH`) reaches first on the exp1 n = 15, k = 2
#: scenes, which then take 2-8 s (commit_depth=None: about 8 s, slightly shorter plans).
DEFAULT_ITERATIONS = 200
#: Depth of the tree below the root (in decisions) at which the planner commits.
COMMIT_DEPTH = 3
#: UCB1's exploration weight, for rewards in [0, 1].
EXPLORATION = 0.3
#: Rollouts this many times slower than greedy's plan are worth nothing.
REWARD_CEILING = 1.2
#: Relative spread of the seeded noise on a rollout's trip-time estimates.
ROLLOUT_NOISE = 0.3

_EPS = 1e-9


@dataclass(eq=False)
class _Node:
    """A tree node: a schedule state and the statistics of rollouts through it."""

    state: ScheduleState
    depth: int
    parent: _Node | None = None
    untried: list[tuple[int, int]] | None = None
    children: list[_Node] = field(default_factory=list)
    visits: int = 0
    reward_sum: float = 0.0
    best_makespan: float = math.inf
    deepest: int = 0
    closed: bool = False

    @property
    def mean_reward(self) -> float:
        return self.reward_sum / self.visits if self.visits else 0.0


def plan_mcts(oracle: CostOracle, lookahead: bool = True, budget: Budget | None = None, *, seed: int = 0,
              iterations: int | None = None, commit_depth: int | None = COMMIT_DEPTH) -> TaskPlanResult:
    """Plan by Monte Carlo tree search; deterministic for a given ``seed``.

    Parameters
    ----------
    oracle
        Trip feasibility and timing.
    lookahead
        Whether robots may plan around objects other robots are about to lift.
    budget
        Wall-clock limit. When it runs out the plan is completed greedily from
        the committed state (the result is still SOLVED; ``message`` says so).
    seed
        Seed of :func:`numpy.random.default_rng`, for expansion order and rollouts.
    iterations
        Rollouts per committed decision at most (default :data:`DEFAULT_ITERATIONS`).
    commit_depth
        Commit as soon as the tree below the root is this many decisions deep;
        None: only after ``iterations`` rollouts (or when the subtree is exhausted).

    Returns
    -------
    TaskPlanResult
        SOLVED with the best schedule found, or INFEASIBLE (naming the objects)
        when greedy gets stuck: then no schedule removes every object.
    """
    budget = budget or Budget()
    iterations = DEFAULT_ITERATIONS if iterations is None else iterations
    if iterations < 1:
        raise ValueError(f"iterations: must be at least 1, got {iterations}")
    search = _Search(oracle, lookahead, np.random.default_rng(seed))
    root_state = ScheduleState.initial(len(oracle.scene.robots))
    greedy_end = search.greedy_rollout(root_state)
    if greedy_end is None:
        # Lifting only frees paths, so what greedy cannot reach once everything
        # else is gone no schedule reaches: greedy's verdict is the problem's.
        stuck = plan_greedy(oracle, lookahead)
        return TaskPlanResult(PlanStatus.INFEASIBLE, message=f"mcts: {stuck.message}", expanded=search.expanded)
    upper = REWARD_CEILING * greedy_end.makespan
    lower = min(makespan_lower_bound(oracle.scene), greedy_end.makespan)
    search.reward_scale = (upper, max(upper - lower, _EPS))
    root = _Node(root_state, 0)
    search.backpropagate(root, greedy_end.makespan)

    cut = False
    committed = 0
    while root.state.assigned != oracle.all_objects:
        for _ in range(iterations):
            if budget.expired():
                cut = True
                break
            if root.closed or (commit_depth is not None and root.deepest - root.depth >= commit_depth):
                break
            search.iterate(root)
        if cut:
            break
        child = search.most_visited_child(root)
        if child is None:  # every continuation was pruned or is stuck: nothing here beats the best plan
            break
        child.parent = None  # re-root; the subtree and its statistics are kept
        root = child
        committed += 1
        budget.report(committed, oracle.n_objects)

    completion = root.state if root.state.assigned == oracle.all_objects else search.greedy_rollout(root.state)
    best = search.incumbent()
    if completion is not None and completion.makespan < best.makespan - _EPS:
        best = completion
    message = (f"mcts: the time budget cut the search after {committed} committed decisions; "
               "the rest was completed greedily") if cut else ""
    logger.debug("mcts: %d rollouts, makespan %.3f s (greedy %.3f s)", search.rollouts, best.makespan,
                 greedy_end.makespan)
    status = PlanStatus.TIMEOUT_WITH_SOLUTION if cut else PlanStatus.SOLVED
    return TaskPlanResult(status, best.trips(), best.makespan, message=message, expanded=search.expanded,
                          candidates=search.pool.best_first())


class _Search:
    """The tree operations, sharing the oracle, the random stream and the best plan."""

    def __init__(self, oracle: CostOracle, lookahead: bool, rng: np.random.Generator) -> None:
        self.oracle = oracle
        self.lookahead = lookahead
        self.rng = rng
        self.best: ScheduleState | None = None
        self.pool = CandidatePool(len(oracle.scene.robots))
        self.reward_scale = (1.0, 1.0)
        self.expanded = 0
        self.rollouts = 0

    def incumbent(self) -> ScheduleState:
        """The best complete schedule so far. :func:`plan_mcts` runs greedy's rollout
        (which finds one, or the instance is infeasible) before anything asks."""
        if self.best is None:
            raise RuntimeError("mcts: no complete schedule yet; the greedy rollout must come first")
        return self.best

    # -- one iteration: selection, expansion, rollout, backpropagation -------------

    def iterate(self, root: _Node) -> None:
        node = root
        while True:
            if node.untried is None:
                node.untried = self._decisions(node.state)
            if node.untried or node.state.assigned == self.oracle.all_objects:
                break
            open_children = [child for child in node.children if not child.closed]
            if not open_children:
                self._close(node)
                return
            node = self._select(node, open_children)
        if node.state.assigned == self.oracle.all_objects:
            self._close(node)
            self.backpropagate(node, node.state.makespan)
            return
        robot_index, object_index = node.untried.pop()
        self.expanded += 1
        state = advance(self.oracle, node.state, robot_index, object_index, self.lookahead)
        if state is None or state.makespan >= self.incumbent().makespan - _EPS:
            # Cannot beat the best plan (makespans only grow): prune, and close the
            # parent if that was its last way on.
            if not node.untried and all(child.closed for child in node.children):
                self._close(node)
            return
        child = _Node(state, node.depth + 1, node, deepest=node.depth + 1)
        node.children.append(child)
        end = self.cheap_rollout(state)
        self.backpropagate(child, math.inf if end is None else end.makespan)

    def _select(self, node: _Node, children: list[_Node]) -> _Node:
        """UCB1 on the mean reward (rewards grow as makespans shrink)."""
        log_visits = math.log(max(node.visits, 1))
        return max(children, key=lambda child: child.mean_reward
                   + EXPLORATION * math.sqrt(log_visits / max(child.visits, 1)))

    def _close(self, node: _Node) -> None:
        """Mark a fully explored subtree, and ancestors that have nothing else open."""
        current: _Node | None = node
        while current is not None:
            current.closed = True
            current = current.parent
            if current is None or current.untried or any(not child.closed for child in current.children):
                return

    def backpropagate(self, node: _Node, makespan: float) -> None:
        upper, scale = self.reward_scale
        reward = min(1.0, max(0.0, (upper - makespan) / scale))
        deepest = node.deepest
        current: _Node | None = node
        while current is not None:
            current.visits += 1
            current.reward_sum += reward
            current.best_makespan = min(current.best_makespan, makespan)
            current.deepest = max(current.deepest, deepest)
            current = current.parent

    def most_visited_child(self, root: _Node) -> _Node | None:
        if not root.children:
            return None
        return max(root.children, key=lambda child: (child.visits, -child.best_makespan))

    # -- the decisions of the model ------------------------------------------------

    def _robot_order(self, state: ScheduleState) -> list[int]:
        robots = len(state.ready)
        return sorted(range(robots), key=lambda index: (max(state.ready[index], state.decision_time), index))

    def _bounds(self, state: ScheduleState, robot_index: int) -> list[tuple[float, int]]:
        """(lower bound on the trip's end, object) for every object the robot can take."""
        decision_time = max(state.ready[robot_index], state.decision_time)
        unassigned = self.oracle.all_objects & ~state.assigned
        in_flight = state.in_flight(decision_time, robot_index)
        bounds = []
        for object_index in range(self.oracle.n_objects):
            if unassigned >> object_index & 1:
                bound = retrieval_end_bound(self.oracle, unassigned, in_flight, robot_index, object_index,
                                            decision_time, self.lookahead)
                if bound < math.inf:
                    bounds.append((bound - decision_time, object_index))
        return bounds

    def _decisions(self, state: ScheduleState) -> list[tuple[int, int]]:
        """The children's decisions, in the seeded order they will be expanded
        (the list is popped from its end)."""
        for robot_index in self._robot_order(state):
            bounds = self._bounds(state, robot_index)
            if bounds:
                decisions = [(robot_index, object_index) for _, object_index in bounds]
                order = self.rng.permutation(len(decisions))
                return [decisions[index] for index in order]
        return []

    # -- rollouts -----------------------------------------------------------------

    def _finish(self, state: ScheduleState | None) -> ScheduleState | None:
        self.rollouts += 1
        if state is not None:
            if self.pool.admits(state.makespan):
                self.pool.offer(state.makespan, state.trips())
            if self.best is None or state.makespan < self.best.makespan - _EPS:
                self.best = state
        return state

    def greedy_rollout(self, state: ScheduleState) -> ScheduleState | None:
        """Complete ``state`` exactly as :func:`~mrcr_ompl.task.greedy.plan_greedy`
        does; None if it gets stuck."""
        while state.assigned != self.oracle.all_objects:
            following = None
            for robot_index in self._robot_order(state):
                following = nearest_retrieval(self.oracle, state, robot_index, self.lookahead)
                self.expanded += self.oracle.n_objects
                if following is not None:
                    break
            if following is None:
                return self._finish(None)
            state = following
        return self._finish(state)

    def cheap_rollout(self, state: ScheduleState) -> ScheduleState | None:
        """Complete ``state`` by distance over speed: the robot free first takes the
        object with the least noisy lower bound on its trip time; one timing a step."""
        while state.assigned != self.oracle.all_objects:
            following = None
            for robot_index in self._robot_order(state):
                bounds = self._bounds(state, robot_index)
                if not bounds:
                    continue
                noise = 1.0 + ROLLOUT_NOISE * self.rng.random(len(bounds))
                _, object_index = min(zip((bound * factor for (bound, _), factor in zip(bounds, noise)),
                                          (object_index for _, object_index in bounds)))
                following = advance(self.oracle, state, robot_index, object_index, self.lookahead)
                self.expanded += 1
                if following is not None:
                    break
            if following is None:
                return self._finish(None)
            state = following
        return self._finish(state)
