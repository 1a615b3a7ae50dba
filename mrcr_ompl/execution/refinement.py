"""Execution in the loop: the task plan that is best when executed.

A task planner is only as good as its cost model: the harder it searches the
model, the more it picks plans whose prediction errors flatter them. This module
judges plans by the executor itself, within a time budget:

1. **Pool.** The planner's plan; greedy's plan; once the planner's plan is
   executed, the best :data:`MODEL_OPTIMA` local optima of the cost model that
   an iterated local search reaches from the plans offered
   (:func:`~mrcr_ompl.task.local_search.model_optima`, at most
   :data:`MODEL_EVALUATIONS` plans timed by the model and
   :data:`MODEL_SEARCH_SHARE` of the time left, and none when the time left
   would not hold :data:`MODEL_SEARCH_RESERVE` executions after the search);
   and the other good plans the planner's search found
   (:attr:`~mrcr_ompl.task.result.TaskPlanResult.candidates`, best predicted
   first). Each is executed by the real executor of the motion planner
   (distinct plans only: two plans are the same when every robot removes the
   same objects in the same order). With a time limit the first
   :data:`POOL_FIRST` are executed at once and the rest as the budget allows;
   without one, all of them.
2. **Local search** from the best executed plan, on executed makespan. The
   neighbours of a plan (each robot's object order;
   :func:`~mrcr_ompl.task.local_search.neighbours`) are: an object moved to
   another robot (at every position), two objects of different robots swapped,
   two consecutive objects of one robot swapped. Each neighbour is replayed
   under the cost model (:func:`~mrcr_ompl.task.schedule.replay`, milliseconds,
   from the decisions it shares with the plan), the neighbours are executed in
   the order of their predicted makespan, and the first that executes faster
   than the current plan becomes it (first improvement). A search stops when :data:`PROBES_PER_ROUND`
   neighbours in a row execute no faster.
3. **Restarts.** While budget is left, a new local search starts from the best
   executed plan of the pool no search has passed through (executing more of
   the pool when there is none; once the pool is done, from the best plan a
   search probed), so the budget goes to other basins rather than unused.
   Everything stops at the budget: the loop starts an execution while one as
   short as the shortest so far would end by the deadline (the time left is
   otherwise unused), and an execution still running at the deadline is cut
   there and not counted (only the planner's own plan is always executed
   whole). Without a time limit there is one search.

**Workers.** An execution takes seconds (about 4 s for two robots and 15
objects under vg-rvo) and uses one core. With ``workers`` > 1 the loop runs,
beside the plan it executes, the plans it would execute next if that one does
not change its course (the next plans of the pool, the next neighbours in
predicted order) in forked worker processes, and keeps their results until it
asks for them. Its choices are those of one worker, in the same order: it only
reaches them sooner, so that within a time limit it judges more plans, and
without one (:data:`DEFAULT_MAX_PLANS`, counted over the plans it asked for)
it returns the same plan with any number of workers. A result it never asks
for (the neighbour after one that improved) is the price. While this process
searches the cost model for its local optima (seconds, on one core), all
workers but one execute what the loop will ask for first after the search: the
plans of the pool waiting, then the first neighbours of the best plan executed
so far (:meth:`_Executions.run_meanwhile`), so that the search does not leave
the other cores idle.

**Beside the planner.** With a time limit and a second worker,
:class:`~mrcr_ompl.execution.head_start.HeadStart` runs this loop from
greedy's plan in a forked process while the planner searches; what it executed
reaches the loop after the planner as ``known``: never executed again, its
best plan in the pool.

The executors are deterministic for a given seed, so the execution the loop
measured for the chosen plan is the plan's execution: it is returned, not run
again. What a plan reports as predicted stays the cost model's value for the
returned plan.
"""

from __future__ import annotations

import functools
import logging
import math
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.pool import Pool
from types import TracebackType
from typing import TypeVar

from mrcr_ompl.execution.registry import executor_entry
from mrcr_ompl.execution.result import ExecutionResult, ExecutionStatus
from mrcr_ompl.oracle import CostOracle, Retrieval
from mrcr_ompl.task.greedy import plan_greedy
from mrcr_ompl.task.local_search import Sequences, model_optima, neighbours
from mrcr_ompl.task.result import TaskPlanResult, assignment_key
from mrcr_ompl.task.schedule import ScheduleState, replay

logger = logging.getLogger(__name__)

#: Neighbours executed without improvement before a local search stops.
PROBES_PER_ROUND = 6

#: Plans of the pool executed before the first local search (the planner's,
#: greedy's and the model's best local optima); the rest of the pool waits for
#: budget left after a local search has stopped.
POOL_FIRST = 5

#: The model's local optima (:func:`~mrcr_ompl.task.local_search.model_optima`)
#: added to the pool, best predicted first.
MODEL_OPTIMA = 3

#: The search for them times at most this many plans under the model (about
#: 10 s at two robots and 15 objects) and takes at most this share of the time
#: left once the planner's plan is executed, leaving time for at least this
#: many executions after it.
MODEL_EVALUATIONS, MODEL_SEARCH_SHARE, MODEL_SEARCH_RESERVE = 6000, 0.2, 3

#: Without a time limit, the loop stops after this many seconds or this many
#: distinct plans executed, whichever comes first (with a limit, only the limit
#: stops it).
DEFAULT_SECONDS, DEFAULT_MAX_PLANS = 20.0, 60

#: Seconds past the deadline the loop waits for a plan run beside the model's
#: search that it asks for (the execution itself is cut at the deadline).
SETTLE_GRACE = 5.0

#: At most this many worker processes by default (:func:`default_workers`):
#: beyond it, most of what the workers execute ahead goes unused.
MAX_DEFAULT_WORKERS = 4

#: The environment variable that sets the default worker count (as
#: ``OMP_NUM_THREADS`` does for OpenMP): for a process that runs several plans at
#: once, e.g. a test suite spread over the cores.
WORKERS_VARIABLE = "MRCR_WORKERS"

Executed = tuple[float, TaskPlanResult, ExecutionResult]

_Result = TypeVar("_Result")


@dataclass
class KnownExecutions:
    """Plans executed before the loop, with its executor and seed (by a
    :class:`~mrcr_ompl.execution.head_start.HeadStart` beside the planner):
    ``executed`` by their sequences, and each execution's wall time (s), which
    the loop's budget rules use as its own."""

    executed: dict[Sequences, Executed] = field(default_factory=dict)
    durations: list[float] = field(default_factory=list)


def default_workers() -> int:
    """The worker count :data:`WORKERS_VARIABLE` names, or else the cores this
    process may run on, at most :data:`MAX_DEFAULT_WORKERS`.

    Raises
    ------
    ValueError
        The variable is set but not an integer >= 1 (the message names it).
    """
    named = os.environ.get(WORKERS_VARIABLE)
    if named is not None:
        try:
            count = int(named)
        except ValueError:
            count = 0
        if count < 1:
            raise ValueError(f"{WORKERS_VARIABLE}: must be an integer >= 1, got {named!r}")
        return count
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, MAX_DEFAULT_WORKERS))


def can_fork_workers() -> bool:
    """Whether this process can start forked worker processes (POSIX, and not
    itself a daemonic :mod:`multiprocessing` worker)."""
    return "fork" in multiprocessing.get_all_start_methods() and not multiprocessing.current_process().daemon


@dataclass(frozen=True)
class Refinement:
    """What the loop chose and what it measured.

    Attributes
    ----------
    task_plan
        The chosen plan, timed by the cost model (its ``predicted_makespan`` is
        the model's value for it), with the planner's status and message.
    execution
        The chosen plan's execution.
    initial_executed
        Executed makespan (s) of the planner's own plan (``inf`` if it failed).
    executions
        Distinct plans executed, pool and local search together.
    pool_size
        Distinct plans in the pool, the model's local optima included.
    model_optima
        The model's local optima added to the pool (some may equal plans the
        planner offered).
    improvements
        Local-search steps that executed faster.
    workers
        Processes the plans were executed in.
    simulations
        Executions run, including those the workers ran ahead that the loop
        never asked for (at least ``executions``).
    beside_planner
        Of the ``executions``, those run beside the planner (``known``).
    """

    task_plan: TaskPlanResult
    execution: ExecutionResult
    initial_executed: float
    executions: int
    pool_size: int
    model_optima: int
    improvements: int
    workers: int
    simulations: int
    beside_planner: int = 0

    @property
    def executed(self) -> float:
        """Executed makespan (s) of the chosen plan."""
        return self.execution.makespan

    def stats(self) -> dict[str, float | int | None]:
        """The loop's entries for a plan's ``stats.refinement``: the simulated
        makespan (s) of the planner's own plan and of the chosen one, the
        improvement (s), the plans simulated (judged by the loop), the pool's
        size and the model's local optima in it, the local search's improving
        steps, the worker processes and the simulations they ran (judged or
        not), and the plans executed beside the planner."""
        initial = round(self.initial_executed, 6) if math.isfinite(self.initial_executed) else None
        return {"initial_simulated_makespan": initial, "simulated_makespan": round(self.executed, 6),
                "improvement": None if initial is None else round(self.initial_executed - self.executed, 6),
                "plans_simulated": self.executions, "pool": self.pool_size, "model_optima": self.model_optima,
                "local_improvements": self.improvements, "workers": self.workers,
                "simulations": self.simulations, "beside_planner": self.beside_planner}


def _sequences(trips: Sequence[Retrieval], robots: int) -> Sequences:
    return assignment_key(list(trips), robots)


# -- executing plans, ahead in worker processes --------------------------------------

#: What a plan is executed with: the executor, the oracle, the motion planner's
#: name, lookahead and the seed.
Setup = tuple[Callable[..., ExecutionResult], CostOracle, str, bool, int]

#: In a worker process: its :data:`Setup` (installed by :func:`_install_worker`
#: when the worker is forked).
_WORKER: Setup | None = None


def _execute(setup: Setup, plan: TaskPlanResult, time_limit: float | None) -> ExecutionResult:
    """Execute one plan within ``time_limit`` wall-clock seconds (None: no limit;
    past it the result is TIMEOUT)."""
    executor, oracle, motion_planner, lookahead, seed = setup
    return executor(oracle, plan, motion_planner=motion_planner, lookahead=lookahead, seed=seed,
                    time_limit=time_limit, progress=None)


def _install_worker(setup: Setup) -> None:
    """Initialise a forked worker: it executes with the parent's oracle, read from
    the memory it shares until written, never with the parent's on-disk cache."""
    global _WORKER
    setup[1].forget_disk_cache()
    _WORKER = setup


def _execute_in_worker(plan: TaskPlanResult, time_limit: float | None) -> ExecutionResult:
    """Execute one plan in a worker, as :func:`_execute`."""
    assert _WORKER is not None, "the worker was not installed"
    return _execute(_WORKER, plan, time_limit)


class _Executions:
    """The plans the loop executed, by their sequences, and the executor that
    executes more: in this process, or with ``workers`` > 1 the plan asked for
    together with the next plans the loop named, in forked workers (see the
    module docstring). Every execution ends by ``deadline`` (a
    :func:`time.perf_counter` instant): one that would run past it is cut, and
    once one the loop asked for is cut, :attr:`cut` is set and the loop stops.
    Use it as a context manager, which ends the workers."""

    def __init__(self, oracle: CostOracle, motion_planner: str, lookahead: bool, seed: int, workers: int,
                 deadline: float, on_executed: Callable[[Sequences, Executed, float], None] | None = None) -> None:
        self.oracle, self.lookahead, self.seed, self.deadline = oracle, lookahead, seed, deadline
        self.on_executed = on_executed
        self.setup: Setup = (executor_entry(motion_planner).load(), oracle, motion_planner, lookahead, seed)
        self.robots = len(oracle.scene.robots)
        self.executed: dict[Sequences, Executed] = {}
        self.ahead: dict[Sequences, Executed] = {}
        self.durations: list[float] = []
        self.simulations = 0
        # The plans of run_meanwhile: waiting, running and finished (guarded by _condition).
        self._condition = threading.Condition()
        self._queue: list[tuple[TaskPlanResult, Sequences]] = []
        self._running: dict[Sequences, TaskPlanResult] = {}
        self._finished: dict[Sequences, tuple[TaskPlanResult, ExecutionResult, float | None, float, float]] = {}
        self.cut = False
        self.workers = workers if workers > 1 and can_fork_workers() else 1
        self._pool: Pool | None = None
        if self.workers > 1:
            context = multiprocessing.get_context("fork")
            self._pool = context.Pool(self.workers, initializer=_install_worker, initargs=(self.setup,))

    def __enter__(self) -> _Executions:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def key(self, plan: TaskPlanResult) -> Sequences:
        return _sequences(plan.trips, self.robots)

    def value(self, key: Sequences) -> float:
        """Executed makespan (s) of an executed plan (``inf`` if it failed)."""
        return self.executed[key][0]

    def execute(self, plan: TaskPlanResult, then: Sequence[TaskPlanResult] = (), *,
                bounded: bool = True) -> float | None:
        """Executed makespan (s) of ``plan`` (``inf`` if it fails), executing it if
        it was not yet; the workers left execute the first of ``then`` not yet
        executed, at the same time, for later calls. None when the deadline cut
        ``plan``; with ``bounded`` False (the planner's own plan) ``plan`` has
        no deadline."""
        key = self.key(plan)
        self.settle(key)
        if key in self.executed:
            return self.value(key)
        if key in self.ahead:
            self.executed[key] = self.ahead.pop(key)
            return self.value(key)
        batch, keys = [plan], [key]
        for following in then:
            if len(batch) >= self.workers:
                break
            following_key = self.key(following)
            if not self._known(following_key) and following_key not in keys:
                batch.append(following)
                keys.append(following_key)
        begun = time.perf_counter()
        limit = self.deadline - begun if math.isfinite(self.deadline) else None
        limits = [limit if bounded or index > 0 else None for index in range(len(batch))]
        if self._pool is None or len(batch) == 1:
            results = [_execute(self.setup, plan, limits[0])]
        else:
            results = self._pool.starmap(_execute_in_worker, zip(batch, limits))
        ended = time.perf_counter()
        self.durations.append(ended - begun)
        self.simulations += len(batch)
        for index, (batch_plan, batch_key, result) in enumerate(zip(batch, keys, results)):
            self._keep(batch_plan, batch_key, result, limits[index], ended, ended - begun, asked=index == 0)
        if key not in self.executed:
            self.cut = True
            return None
        return self.value(key)

    def _keep(self, plan: TaskPlanResult, key: Sequences, result: ExecutionResult, limit: float | None,
              ended: float, seconds: float, asked: bool) -> None:
        """File one execution that ended at ``ended`` (a :func:`time.perf_counter`
        instant) as asked for or as run ahead; one cut by the deadline is dropped."""
        # A TIMEOUT before the deadline is the simulation's own bound on
        # simulated time: a failed plan, not a cut one.
        if result.status is ExecutionStatus.TIMEOUT and limit is not None and ended >= self.deadline:
            return
        entry = (result.makespan if result.solved else math.inf, plan, result)
        (self.executed if asked else self.ahead)[key] = entry
        if self.on_executed is not None:
            self.on_executed(key, entry, seconds)

    def run_meanwhile(self, plans: Sequence[TaskPlanResult], work: Callable[[], _Result]) -> _Result:
        """Return ``work()``, run in this process, while the workers execute
        ``plans`` in order (those not executed yet), on all workers but one:
        ``work`` computes on a core too, and the workers were counted as the
        cores to execute on. No plan starts once ``work`` has returned; those
        still running end in the background. The results wait as run ahead,
        for :meth:`execute` to hand out when asked (waiting for one still
        running). Each execution ends by the deadline. Without workers, only
        ``work()``.

        The loop's choices stay those of one worker: a plan run here is one it
        executes when it asks for it, sooner.
        """
        if self._pool is None:
            return work()
        with self._condition:
            self._queue = []
            for plan in plans:
                key = self.key(plan)
                if not self._known(key) and all(key != queued for _, queued in self._queue):
                    self._queue.append((plan, key))
            self._submit()
        try:
            return work()
        finally:
            with self._condition:
                self._queue = []

    def _known(self, key: Sequences) -> bool:
        """Whether ``key`` was executed, run ahead, is running or has ended and
        waits to be settled."""
        return key in self.executed or key in self.ahead or key in self._running or key in self._finished

    def _submit(self) -> None:
        """Start the next plans of :meth:`run_meanwhile` on idle workers (with
        ``_condition`` held)."""
        assert self._pool is not None
        while self._queue and len(self._running) < self.workers - 1:
            plan, key = self._queue.pop(0)
            begun = time.perf_counter()
            limit = self.deadline - begun if math.isfinite(self.deadline) else None
            if limit is not None and limit <= 0.0:
                self._queue = []
                return
            self._running[key] = plan
            self._pool.apply_async(_execute_in_worker, (plan, limit),
                                   callback=functools.partial(self._ended, plan, key, limit, begun),
                                   error_callback=functools.partial(self._failed, key))

    def _ended(self, plan: TaskPlanResult, key: Sequences, limit: float | None, begun: float,
               result: ExecutionResult) -> None:
        """A plan of :meth:`run_meanwhile` executed (in the pool's result thread)."""
        ended = time.perf_counter()
        with self._condition:
            del self._running[key]
            self._finished[key] = (plan, result, limit, ended, ended - begun)
            self._submit()
            self._condition.notify_all()

    def _failed(self, key: Sequences, error: BaseException) -> None:
        """A plan of :meth:`run_meanwhile` raised: the loop executes it again if
        it asks for it, and meets the error there."""
        logger.debug("refine: an execution run ahead failed: %r", error)
        with self._condition:
            del self._running[key]
            self._submit()
            self._condition.notify_all()

    def settle(self, key: Sequences | None = None) -> None:
        """File the finished plans of :meth:`run_meanwhile` as run ahead, after
        waiting for ``key`` if it is still running."""
        if self._pool is None:
            return
        with self._condition:
            if key is not None:
                # Every execution ends by the deadline; a worker that never
                # answers leaves the plan to be executed again when asked.
                timeout = self.deadline - time.perf_counter() + SETTLE_GRACE if math.isfinite(self.deadline) else None
                self._condition.wait_for(lambda: key not in self._running, timeout)
            finished, self._finished = self._finished, {}
        for finished_key, (plan, result, limit, ended, seconds) in finished.items():
            self.simulations += 1
            self._keep(plan, finished_key, result, limit, ended, seconds, asked=False)


def refine(oracle: CostOracle, task_plan: TaskPlanResult, *, motion_planner: str, lookahead: bool, seed: int,
           seconds: float | None, progress: Callable[[int, int], None] | None = None,
           add_greedy: bool = True, clock: bool = True, workers: int = 1,
           plans: int | None = None, known: KnownExecutions | None = None,
           stop: Callable[[], bool] | None = None,
           on_executed: Callable[[Sequences, Executed, float], None] | None = None) -> Refinement | None:
    """Choose, among the planner's plans and their neighbours, the one that executes fastest.

    Parameters
    ----------
    oracle
        The oracle the task plan was made with.
    task_plan
        A solved task plan, with its candidates.
    motion_planner
        The motion planner whose executor judges the plans.
    lookahead, seed
        As for the executor.
    seconds
        Wall-clock budget of the loop; None: :data:`DEFAULT_SECONDS` and at most
        :data:`DEFAULT_MAX_PLANS` plans executed. The planner's own plan is
        always executed.
    progress
        Receives (plans executed, plans executed + neighbours left) now and then.
    add_greedy
        Whether to add greedy's plan to the pool (pointless when the task plan is
        greedy's).
    clock
        False: without ``seconds``, only :data:`DEFAULT_MAX_PLANS` stops the loop,
        not :data:`DEFAULT_SECONDS`, so that it executes the same plans on any
        machine (``mrcr plan --deterministic``).
    workers
        Processes to execute plans in (see the module docstring); 1, or where
        processes cannot be forked: this one alone.
    plans
        Stop once this many distinct plans are executed (None: at
        :data:`DEFAULT_MAX_PLANS` without ``seconds``, only at the budget with
        it). With ``seconds`` too large to end the loop, the loop, restarts
        included, executes the same plans on any machine.
    known
        Plans already executed with the same executor and seed: never executed
        again. The best joins the pool; the others count as searched from.
    stop
        Asked before each execution: True ends the loop as the budget would.
    on_executed
        Receives each execution's sequences, (makespan, plan, result) and wall
        time (s) as it is kept, ahead or not.

    Returns
    -------
    Refinement or None
        None when no plan of the pool executes (the caller reports the planner's
        own plan's failure).
    """
    _require_count("workers", workers)
    if plans is not None:
        _require_count("plans", plans, " or None")
    if plans is None and seconds is None:
        plans = DEFAULT_MAX_PLANS
    started = time.perf_counter()
    if seconds is None:
        deadline = started + DEFAULT_SECONDS if clock else math.inf
    else:
        deadline = started + max(0.0, seconds)
    with _Executions(oracle, motion_planner, lookahead, seed, workers, deadline, on_executed) as executions:
        return _refine(executions, task_plan, seconds, progress, add_greedy, plans, known or KnownExecutions(), stop)


def _require_count(name: str, value: object, alternative: str = "") -> None:
    """Refuse, by name, a ``value`` that is not an integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name}: must be an integer >= 1{alternative}, got {value!r}")


def _refine(executions: _Executions, task_plan: TaskPlanResult, seconds: float | None,
            progress: Callable[[int, int], None] | None, add_greedy: bool, plans: int | None,
            prior: KnownExecutions, stop: Callable[[], bool] | None) -> Refinement | None:
    """:func:`refine` once its executions are set up (their deadline is the loop's)."""
    oracle, lookahead, executed = executions.oracle, executions.lookahead, executions.executed
    known = prior.executed
    executions.durations.extend(prior.durations)
    for key, (value, plan, result) in known.items():  # in the planner's name, as every plan the loop returns
        executed[key] = (value, TaskPlanResult(task_plan.status, plan.trips, plan.predicted_makespan,
                                               task_plan.message, lower_bound=task_plan.lower_bound), result)

    def affordable() -> bool:
        """Whether one more execution, as short as the shortest so far, would end
        by the deadline (one that runs past it is cut there)."""
        if executions.cut or (plans is not None and len(executed) >= plans) or (stop is not None and stop()):
            return False
        return time.perf_counter() + min(executions.durations, default=0.0) <= executions.deadline

    # The planner's plan, then greedy's, then the planner's other plans best
    # first; the model's local optima near them join after the first execution.
    offered = [task_plan.trips]
    if add_greedy:
        greedy = plan_greedy(oracle, lookahead)
        if greedy.solved:
            offered.append(greedy.trips)
    offered.extend(task_plan.candidates)
    solved_known = [key for key in known if math.isfinite(known[key][0])]
    if solved_known:
        # Where the search beside the planner got to; the rest it passed through.
        offered.insert(1, known[min(solved_known, key=lambda key: known[key][0])][1].trips)
    distinct: dict[Sequences, list[Retrieval]] = {}
    for trips in offered:
        distinct.setdefault(_sequences(trips, executions.robots), trips)
    waiting = list(distinct.values())

    def pool_plan(trips: list[Retrieval]) -> TaskPlanResult:
        return TaskPlanResult(task_plan.status, list(trips), max(trip.end for trip in trips), task_plan.message,
                              lower_bound=task_plan.lower_bound)

    own_key = executions.key(task_plan)

    def execute_next_of_pool() -> None:
        trips = waiting.pop(0)
        plan = task_plan if _sequences(trips, executions.robots) == own_key else pool_plan(trips)
        executions.execute(plan, [pool_plan(following) for following in waiting[:executions.workers - 1]],
                           bounded=plan is not task_plan)

    execute_next_of_pool()
    initial = executions.value(own_key)
    # While the model is searched, the workers execute what comes after it:
    # the pool waiting, then the first probes from the best plan so far.
    meanwhile = [pool_plan(trips) for trips in waiting]
    best_so_far = [key for key, entry in executed.items() if math.isfinite(entry[0])]
    if best_so_far and executions.workers > 1 and affordable():
        best = min(best_so_far, key=executions.value)
        meanwhile += _probes(_ranked_neighbours(executions, best), task_plan)
    optima = executions.run_meanwhile(meanwhile,
                                      lambda: _pooled_optima(executions, list(distinct), affordable))
    for state in reversed(optima):
        trips = state.trips()
        key = _sequences(trips, executions.robots)
        if key not in distinct:
            distinct[key] = trips
            waiting.insert(0, trips)
    # Without a time limit the whole pool is executed and one search made.
    first_batch = POOL_FIRST if seconds is not None else len(distinct)
    # Counted apart from the known plans: the planner's pool has its first batch.
    while waiting and len(executed) - len(known) < first_batch and affordable():
        execute_next_of_pool()
    pooled = set(distinct)
    searched: set[Sequences] = set(known) - pooled
    improvements = 0
    while affordable():
        finished = [key for key, entry in executed.items() if math.isfinite(entry[0]) and key not in searched]
        starts = [key for key in finished if key in pooled]
        if not starts and waiting:
            execute_next_of_pool()
            continue
        # With the pool done, the best plans the searches probed start new ones.
        starts = starts or finished
        if not starts:
            break
        if searched and seconds is None:
            break
        current = min(starts, key=executions.value)
        improvements += _descend(current, executions, searched, affordable, task_plan, progress)
    executions.settle()  # counts what ran ahead beside the search and has ended
    solved = {key: entry for key, entry in executed.items() if math.isfinite(entry[0])}
    if not solved:
        return None
    best_key = min(solved, key=lambda key: solved[key][0])
    _, plan, execution = executed[best_key]
    return Refinement(plan, execution, initial, len(executed), len(distinct), len(optima), improvements,
                      executions.workers, executions.simulations + len(known), len(known))


def _pooled_optima(executions: _Executions, starts: list[Sequences],
                   affordable: Callable[[], bool]) -> list[ScheduleState]:
    """The model's best local optima near ``starts`` (:data:`MODEL_OPTIMA` at
    most), searched for at most :data:`MODEL_SEARCH_SHARE` of the time left and
    never so long that fewer than :data:`MODEL_SEARCH_RESERVE` executions as
    short as the shortest so far would fit after it (none when they would not
    fit at all: with executions of seconds and a budget for few of them, the
    plans offered are the better use of it)."""
    if not affordable():
        return []
    deadline = executions.deadline
    if math.isfinite(deadline):
        now = time.perf_counter()
        left = deadline - now
        seconds = min(MODEL_SEARCH_SHARE * left, left - MODEL_SEARCH_RESERVE * min(executions.durations))
        if seconds <= 0.0:
            return []
        deadline = now + seconds
    return model_optima(executions.oracle, starts, executions.lookahead, seed=executions.seed,
                        evaluations=MODEL_EVALUATIONS, deadline=deadline)[:MODEL_OPTIMA]


def _ranked_neighbours(executions: _Executions, current: Sequences,
                       affordable: Callable[[], bool] | None = None) -> list[tuple[float, Sequences, ScheduleState]]:
    """The neighbours of ``current`` not executed yet, each replayed under the
    cost model (from the decisions it shares with ``current``), in the order of
    their predicted makespan (s): (predicted, sequences, timed state). Stops
    replaying once ``affordable`` says the budget is spent."""
    oracle, lookahead = executions.oracle, executions.lookahead
    ranked = []
    near = replay(oracle, current, lookahead)
    for neighbour in neighbours(current):
        if neighbour in executions.executed:
            continue
        if affordable is not None and not affordable():
            break
        replayed = replay(oracle, neighbour, lookahead, near)
        if replayed is not None:
            ranked.append((replayed.state.makespan, neighbour, replayed.state))
    ranked.sort(key=lambda item: item[0])
    return ranked


def _probes(ranked: Sequence[tuple[float, Sequences, ScheduleState]],
            task_plan: TaskPlanResult) -> list[TaskPlanResult]:
    """The first :data:`PROBES_PER_ROUND` of ``ranked`` as plans in the planner's name."""
    return [TaskPlanResult(task_plan.status, state.trips(), state.makespan, task_plan.message,
                           lower_bound=task_plan.lower_bound) for _, _, state in ranked[:PROBES_PER_ROUND]]


def _descend(current: Sequences, executions: _Executions, searched: set[Sequences], affordable: Callable[[], bool],
             task_plan: TaskPlanResult, progress: Callable[[int, int], None] | None) -> int:
    """First-improvement local search from ``current`` on executed makespan (the
    module docstring); adds every plan it passes through to ``searched`` and
    returns its improving steps."""
    executed = executions.executed
    improvements = 0
    searched.add(current)
    while affordable():
        improved = False
        ranked = _ranked_neighbours(executions, current, affordable)
        probes = _probes(ranked, task_plan)
        for probe, (predicted, neighbour, _state) in enumerate(ranked[:PROBES_PER_ROUND]):
            if not affordable():
                break
            value = executions.execute(probes[probe], probes[probe + 1:])
            if value is None:
                break
            if progress is not None:
                progress(len(executed), len(executed) + len(ranked) - probe - 1)
            if value < executions.value(current) - 1e-9:
                logger.debug("refine: %.3f s -> %.3f s (predicted %.3f s)", executions.value(current), value,
                             predicted)
                current = neighbour
                searched.add(current)
                improvements += 1
                improved = True
                break
        if not improved:
            break
    return improvements
