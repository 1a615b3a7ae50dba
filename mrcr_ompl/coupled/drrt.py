"""dRRT* and dRRT: search trees over the implicit tensor product of per-robot roadmaps.

dRRT (Solovey, Salzman and Halperin, "Finding a needle in an exponential haystack:
discrete RRT for exploration of implicit roadmaps in multi-robot motion
planning", IJRR 2016) and dRRT* (Shome, Solovey, Dobson, Halperin and Bekris,
"dRRT*: Scalable and informed asymptotically-optimal multi-robot motion
planning", Autonomous Robots 2020, arXiv:1903.00994) plan k robots together
without sampling the 2k-dimensional space. Each robot gets a roadmap of its own
(OMPL PRM*, :mod:`mrcr_ompl.coupled.roadmaps`), free of the static world. A
composite vertex is a tuple of roadmap milestones, one per robot; two composite
vertices are adjacent when every robot is at the same milestone or at a roadmap
neighbour. That tensor-product roadmap is never built: the tree stores only the
tuples it reaches (a dict from tuple to tree id plus numpy arrays), and
neighbourhoods are computed from the per-robot adjacency on demand.

A composite edge is synchronized straight-line motion (every robot along its
roadmap edge, all arriving together; a waiting robot stays put), checked exactly
for robot-robot contact (and again against the world) by
:meth:`~mrcr_ompl.coupled.collision.CompositeChecker.motions_valid`, in batches.

The expansion step ("direction oracle", Solovey et al. Sec. 4): draw a random
composite point q in the bounding box, take the tree vertex nearest to it
(Euclidean in R^2k), and move each robot to its roadmap neighbour whose direction
makes the smallest angle with the direction to its part of q; a robot stays
when no neighbour points within 90 degrees of it, or with a small probability,
so that robots can wait for each other.

dRRT* adds (Shome et al., Algorithm 2):

* cost = sum over robots of path lengths (m), waiting is free; h = sum of the
  robots' shortest roadmap distances to their goals (Dijkstra per robot), an
  admissible heuristic;
* informed expansion: after an expansion that lowered h, the next one continues
  from the new vertex towards the goal, each robot stepping to the neighbour on
  its shortest roadmap path (and, with a small probability, a random iteration
  does so from the vertex nearest to the goal). When the joint step collides we
  also try the steps where one robot waits, or only one robot moves (one batch
  check), and keep the valid one with the lowest h -- our addition, which lets
  the greedy step resolve a crossing by waiting;
* rewiring: the new vertex takes the best parent among its tensor-product
  neighbours already in the tree, then becomes the parent of those it reaches
  more cheaply; costs propagate down the subtree;
* branch and bound: a vertex whose cost + h is not below the best solution is
  not added; the search stops early once the best solution reaches the root's h,
  which no composite path on these roadmaps can beat.

Both planners try the dRRT "local connector" from every new vertex: each robot
follows its shortest roadmap path to its goal, all stepping together and waiting
at the goal once there; if every composite step is valid the steps join the tree
and reach the goal. dRRT stops at its first solution; dRRT* keeps improving until
the time limit, recording each improvement in ``stats.cost_progress``.

Reproducibility: the roadmaps depend on the seed only (see
:mod:`mrcr_ompl.coupled.roadmaps`) and the search draws from
``numpy.random.default_rng(seed)``, so a run is repeatable when it ends on
``max_iterations`` (or dRRT's first solution, or dRRT*'s lower bound) and the
roadmap budget was not hit; a run cut by the wall clock stops at a
machine-dependent point.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from mrcr_ompl.coupled.collision import CompositeChecker
from mrcr_ompl.coupled.query import MultiRobotQuery, MultiRobotResult, QueryStats, QueryStatus, path_length
from mrcr_ompl.coupled.roadmaps import Roadmap, build_roadmaps, roadmap_milestones

logger = logging.getLogger(__name__)

_EPSILON = 1e-9
_ompl_seed: list[int] = []


@dataclass(frozen=True)
class DrrtSettings:
    """Tuning of dRRT and dRRT*.

    Attributes
    ----------
    milestones
        PRM* milestones per robot, start and goal included; None picks
        :func:`~mrcr_ompl.coupled.roadmaps.roadmap_milestones` for k robots.
    roadmap_share
        Fraction of the time limit the roadmaps may take, all robots together.
    goal_bias
        dRRT* only: probability that an iteration without a pending greedy step
        expands greedily towards the goal from the tree vertex nearest to it.
    wait_probability
        Probability that the direction oracle keeps a robot where it is.
    max_iterations
        Stop after this many expansions (None: only the time limit); with it a
        run is repeatable.

    Every check raises ValueError as ``"<field>: <reason>"``, so that a preset's
    parameter can be named (:func:`mrcr_ompl.coupled.planners.planner_settings`).
    """

    milestones: int | None = None
    roadmap_share: float = 0.25
    goal_bias: float = 0.1
    wait_probability: float = 0.1
    max_iterations: int | None = None

    def __post_init__(self) -> None:
        if self.milestones is not None and self.milestones < 2:
            raise ValueError(f"milestones: must be at least 2 (start and goal), got {self.milestones}")
        for name in ("roadmap_share", "goal_bias", "wait_probability"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:   # also refuses NaN
                raise ValueError(f"{name}: must lie in [0, 1], got {value:g}")
        if self.max_iterations is not None and self.max_iterations < 1:
            raise ValueError(f"max_iterations: must be at least 1, got {self.max_iterations}")


@dataclass
class DrrtReport:
    """What a dRRT / dRRT* run did, beyond :class:`QueryStats`.

    Attributes
    ----------
    iterations
        Expansions made.
    tree_vertices
        Composite vertices in the tree at the end.
    composite_checks
        Composite motions checked by the search (robot-robot and world).
    roadmap_checks
        Single-robot states and edges checked while building the roadmaps.
    roadmap_time, search_time
        Seconds spent building the roadmaps and searching.
    milestones, edges
        Per robot, the roadmap's milestones and undirected edges.
    lower_bound
        Sum of the robots' shortest roadmap distances (m): no solution is shorter.
    roadmaps_truncated
        Whether the roadmap time budget cut a roadmap short.
    """

    iterations: int = 0
    tree_vertices: int = 0
    composite_checks: int = 0
    roadmap_checks: int = 0
    roadmap_time: float = 0.0
    search_time: float = 0.0
    milestones: list[int] = field(default_factory=list)
    edges: list[int] = field(default_factory=list)
    lower_bound: float = math.inf
    roadmaps_truncated: bool = False

    @property
    def checks_per_second(self) -> float:
        """Composite motion checks per second of search."""
        return self.composite_checks / self.search_time if self.search_time > 0 else 0.0


def solve_drrt_star(query: MultiRobotQuery, clearance: float,
                    settings: DrrtSettings | None = None) -> MultiRobotResult:
    """Answer ``query`` with dRRT* (anytime, asymptotically optimal on the roadmaps).

    Parameters
    ----------
    query
        The robots, world, time limit (s) and seed.
    clearance
        Metres added to every radius.
    settings
        Tuning; defaults when None.
    """
    return plan_drrt(query, clearance, settings, optimize=True)[0]


def solve_drrt(query: MultiRobotQuery, clearance: float, settings: DrrtSettings | None = None) -> MultiRobotResult:
    """Answer ``query`` with dRRT: random expansion, no rewiring, first solution."""
    return plan_drrt(query, clearance, settings, optimize=False)[0]


def plan_drrt(query: MultiRobotQuery, clearance: float, settings: DrrtSettings | None = None,
              optimize: bool = True) -> tuple[MultiRobotResult, DrrtReport]:
    """Run dRRT* (``optimize``) or dRRT and return the result with a report.

    The status is SOLVED with the composite path (m, k, 2) in metres from the
    starts to the goals, TIMEOUT when the time limit passed without a solution,
    FAILED when a roadmap does not join a robot's start to its goal or the
    starts collide.
    """
    settings = settings or DrrtSettings()
    name = "drrt-star" if optimize else "drrt"
    started = time.perf_counter()
    deadline = started + query.time_limit
    _seed_ompl(query.seed)
    rng = np.random.default_rng(query.seed)
    report = DrrtReport()
    stats = QueryStats()

    def finish(status: QueryStatus, path: np.ndarray | None = None, message: str = "") -> tuple[
            MultiRobotResult, DrrtReport]:
        stats.planning_time = time.perf_counter() - started
        stats.collision_checks = report.composite_checks + report.roadmap_checks
        if path is not None:
            stats.path_length = path_length(path)
        return MultiRobotResult(status, name, path, stats=stats, message=message), report

    milestones = settings.milestones or roadmap_milestones(query.robots)
    roadmaps, roadmap_checks = build_roadmaps(query, clearance, milestones, rng,
                                              settings.roadmap_share * query.time_limit)
    report.roadmap_time = time.perf_counter() - started
    report.roadmap_checks = roadmap_checks
    report.milestones = [r.milestones for r in roadmaps]
    report.edges = [r.edges for r in roadmaps]
    report.roadmaps_truncated = any(r.truncated for r in roadmaps)
    for position, roadmap in enumerate(roadmaps):
        if not roadmap.connected:
            robot = query.scene.robots[query.robot_indices[position]].name
            status = QueryStatus.TIMEOUT if roadmap.truncated else QueryStatus.FAILED
            return finish(status, message=f"the roadmap of {robot} ({roadmap.milestones} milestones) does not "
                                          "join its start to its goal")
    checker = query.checker(clearance)
    search = _Search(roadmaps, checker, rng, settings, optimize)
    report.lower_bound = float(search.lower_bound)
    if not checker.states_valid(search.tree.position(0)[None])[0]:
        return finish(QueryStatus.FAILED, message=f"the start discs overlap with {clearance} m clearance")

    search_started = time.perf_counter()

    def note_solution() -> bool:
        improved = search.update_best()
        if improved:
            elapsed = time.perf_counter() - started
            stats.cost_progress.append((elapsed, search.best))
            if not math.isfinite(stats.time_to_first):
                stats.time_to_first = elapsed
        return improved

    if time.perf_counter() < deadline:
        search.connect(0)
        note_solution()
    greedy_from: int | None = None
    while time.perf_counter() < deadline:
        if settings.max_iterations is not None and report.iterations >= settings.max_iterations:
            break
        if search.goal_id is not None and (not optimize or search.best <= search.lower_bound + _EPSILON):
            break
        report.iterations += 1
        if optimize:
            greedy_from = search.expand_star(greedy_from)
        else:
            search.expand_plain()
        note_solution()
    report.search_time = time.perf_counter() - search_started
    report.tree_vertices = search.tree.size
    report.composite_checks = checker.checks
    logger.debug("%s: %d iterations, %d tree vertices, %d composite checks in %.3f s, best %.3f m (bound %.3f m)",
                 name, report.iterations, report.tree_vertices, report.composite_checks, report.search_time,
                 search.best, search.lower_bound)
    if search.goal_id is None:
        return finish(QueryStatus.TIMEOUT, message=f"no solution within {query.time_limit} s "
                                                   f"({report.iterations} expansions, {search.tree.size} vertices)")
    return finish(QueryStatus.SOLVED, search.tree.path(search.goal_id))


def _seed_ompl(seed: int) -> None:
    """Seed OMPL's RNG once per process (a later call is refused by OMPL with an
    error line). OMPL refuses 0 as a seed, hence the offset. The roadmaps do not
    draw from OMPL's RNG, so later queries lose nothing."""
    if _ompl_seed:
        if _ompl_seed[0] != seed:
            logger.debug("OMPL's RNG keeps seed %d; the roadmaps do not depend on it", _ompl_seed[0])
        return
    import ompl.util as ou

    ou.RNG.setSeed(seed + 1)
    _ompl_seed.append(seed)


class _CompositeTree:
    """A tree of composite vertices (tuples of milestone indices) with costs.

    Row ``t`` of the arrays describes tree vertex ``t``; ``index`` maps a tuple to
    its row. Costs are path lengths (m) from the root along parents."""

    def __init__(self, roadmaps: list[Roadmap], root: tuple[int, ...]) -> None:
        self.roadmaps = roadmaps
        self.robots = len(roadmaps)
        capacity = 1024
        self.vertices = np.zeros((capacity, self.robots), int)
        self.positions = np.zeros((capacity, self.robots, 2))
        self.cost = np.zeros(capacity)
        self.heuristic = np.zeros(capacity)
        self.parent = np.full(capacity, -1, int)
        self.children: list[set[int]] = []
        self.index: dict[tuple[int, ...], int] = {}
        self.size = 0
        self._append(root, -1, 0.0)

    def positions_of(self, vertex: tuple[int, ...] | np.ndarray) -> np.ndarray:
        """Shape (k, 2): the robots' positions (m) at a composite vertex."""
        return np.array([self.roadmaps[i].points[v] for i, v in enumerate(vertex)])

    def heuristic_of(self, vertex: tuple[int, ...] | np.ndarray) -> float:
        """Sum of the robots' shortest roadmap distances to their goals (m)."""
        return float(sum(self.roadmaps[i].cost_to_go[v] for i, v in enumerate(vertex)))

    def position(self, row: int) -> np.ndarray:
        return self.positions[row]

    def _append(self, vertex: tuple[int, ...], parent: int, cost: float) -> int:
        if self.size == len(self.cost):
            grow = len(self.cost)
            self.vertices = np.concatenate([self.vertices, np.zeros((grow, self.robots), int)])
            self.positions = np.concatenate([self.positions, np.zeros((grow, self.robots, 2))])
            self.cost = np.concatenate([self.cost, np.zeros(grow)])
            self.heuristic = np.concatenate([self.heuristic, np.zeros(grow)])
            self.parent = np.concatenate([self.parent, np.full(grow, -1, int)])
        row = self.size
        self.vertices[row] = vertex
        self.positions[row] = self.positions_of(vertex)
        self.cost[row] = cost
        self.heuristic[row] = self.heuristic_of(vertex)
        self.parent[row] = parent
        self.children.append(set())
        if parent >= 0:
            self.children[parent].add(row)
        self.index[vertex] = row
        self.size += 1
        return row

    def add(self, vertex: tuple[int, ...], parent: int) -> int:
        """Add ``vertex`` as a child of row ``parent``; returns its row."""
        return self._append(vertex, parent, self.cost[parent] + self.edge_cost(parent, vertex))

    def edge_cost(self, row: int, vertex: tuple[int, ...]) -> float:
        """Sum of the robots' straight-line distances (m) from row to vertex."""
        return float(np.linalg.norm(self.positions[row] - self.positions_of(vertex), axis=1).sum())

    def reparent(self, row: int, parent: int, cost: float) -> None:
        """Hang ``row`` under ``parent`` with the new cost (m); the subtree follows."""
        self.children[self.parent[row]].discard(row)
        self.children[parent].add(row)
        self.parent[row] = parent
        delta = cost - self.cost[row]
        stack = [row]
        while stack:
            current = stack.pop()
            self.cost[current] += delta
            stack.extend(self.children[current])

    def nearest(self, point: np.ndarray) -> int:
        """Row of the vertex nearest to a composite point (k, 2), Euclidean in R^2k."""
        differences = self.positions[:self.size] - point[None]
        return int(np.argmin(np.einsum("rkd,rkd->r", differences, differences)))

    def neighbours(self, vertex: tuple[int, ...]) -> np.ndarray:
        """Rows of the tree vertices adjacent to ``vertex`` in the tensor-product
        roadmap (every robot at the same milestone or a neighbour), itself excluded."""
        mask = np.ones(self.size, bool)
        for robot, milestone in enumerate(vertex):
            mask &= self.roadmaps[robot].adjacent_or_same[milestone][self.vertices[:self.size, robot]]
        row = self.index.get(vertex)
        if row is not None:
            mask[row] = False
        return np.flatnonzero(mask)

    def path(self, row: int) -> np.ndarray:
        """Shape (m, k, 2): positions (m) from the root to ``row``."""
        rows = []
        while row >= 0:
            rows.append(row)
            row = int(self.parent[row])
        return self.positions[rows[::-1]].copy()


class _Search:
    """The state of one dRRT / dRRT* search: tree, best solution, samplers."""

    def __init__(self, roadmaps: list[Roadmap], checker: CompositeChecker, rng: np.random.Generator,
                 settings: DrrtSettings, optimize: bool) -> None:
        self.roadmaps = roadmaps
        self.checker = checker
        self.rng = rng
        self.settings = settings
        self.optimize = optimize
        self.robots = len(roadmaps)
        self.tree = _CompositeTree(roadmaps, tuple(r.start for r in roadmaps))
        self.goal = tuple(r.goal for r in roadmaps)
        self.goal_positions = self.tree.positions_of(self.goal)
        self.lower_bound = self.tree.heuristic[0]
        self.goal_id: int | None = None
        self.best = math.inf
        points = np.concatenate([r.points for r in roadmaps])
        self.low, self.high = points.min(axis=0), points.max(axis=0)
        # Unit directions (milestone -> neighbour) for the direction oracle.
        self.directions = [[(r.points[n] - r.points[v]) / np.maximum(r.lengths[v], 1e-12)[:, None]
                            for v, n in enumerate(r.neighbours)] for r in roadmaps]

    def update_best(self) -> bool:
        """Take the goal vertex's current cost as the best; True if it improved."""
        if self.goal_id is None:
            self.goal_id = self.tree.index.get(self.goal)
        if self.goal_id is not None and self.tree.cost[self.goal_id] < self.best - _EPSILON:
            self.best = float(self.tree.cost[self.goal_id])
            return True
        return False

    # -- expansion ----------------------------------------------------------------

    def direction_oracle(self, row: int, target: np.ndarray) -> tuple[int, ...] | None:
        """Each robot's neighbour most in the direction of its part of ``target``
        (k, 2), or its own milestone (wait); None when every robot waits."""
        vertex = self.tree.vertices[row]
        here = self.tree.positions[row]
        new = []
        for robot, milestone in enumerate(vertex):
            neighbours = self.roadmaps[robot].neighbours[milestone]
            direction = target[robot] - here[robot]
            if len(neighbours) == 0 or self.rng.random() < self.settings.wait_probability:
                new.append(int(milestone))
                continue
            cosines = self.directions[robot][milestone] @ direction
            best = int(np.argmax(cosines))
            new.append(int(neighbours[best]) if cosines[best] > 0.0 else int(milestone))
        vertex_new = tuple(new)
        return None if vertex_new == tuple(int(v) for v in vertex) else vertex_new

    def random_target(self) -> np.ndarray:
        return self.rng.uniform(self.low, self.high, size=(self.robots, 2))

    def greedy_step(self, row: int) -> tuple[int, ...] | None:
        """The valid step from ``row`` towards the goal with the lowest h: all robots
        along their shortest paths, else all but one (it waits), else one alone."""
        vertex = self.tree.vertices[row]
        step = np.array([self.roadmaps[i].next_hop[v] for i, v in enumerate(vertex)])
        moving = np.flatnonzero(step != vertex)
        if len(moving) == 0:
            return None
        candidates = [step]
        if len(moving) > 1:
            for robot in moving:
                waits = step.copy()
                waits[robot] = vertex[robot]
                candidates.append(waits)
            if len(moving) > 2:
                for robot in moving:
                    alone = vertex.copy()
                    alone[robot] = step[robot]
                    candidates.append(alone)
        candidates_array = np.array(candidates)
        ends = np.array([self.tree.positions_of(c) for c in candidates_array])
        valid = self.checker.motions_valid(np.broadcast_to(self.tree.positions[row], ends.shape), ends)
        if not valid.any():
            return None
        heuristics = np.array([self.tree.heuristic_of(c) for c in candidates_array])
        heuristics[~valid] = np.inf
        return tuple(int(v) for v in candidates_array[int(np.argmin(heuristics))])

    def expand_plain(self) -> None:
        """dRRT: extend the vertex nearest to a random point one oracle step."""
        target = self.random_target()
        near = self.tree.nearest(target)
        new = self.direction_oracle(near, target)
        if new is None or new in self.tree.index:
            return
        if not self.checker.motions_valid(self.tree.positions[near], self.tree.positions_of(new))[0]:
            return
        self.connect(self.tree.add(new, near))

    def expand_star(self, greedy_from: int | None) -> int | None:
        """dRRT* (Shome et al., Algorithm 2): one expansion, greedy towards the goal
        from ``greedy_from`` if given; returns the new row when it lowered h (the
        next expansion continues greedily from it), else None."""
        if greedy_from is None and self.rng.random() < self.settings.goal_bias:
            greedy_from = self.tree.nearest(self.goal_positions)
        if greedy_from is not None:
            near = greedy_from
            new = self.greedy_step(near)
        else:
            target = self.random_target()
            near = self.tree.nearest(target)
            new = self.direction_oracle(near, target)
        if new is None:
            return None
        row, changed = self.insert_with_rewiring(new)
        if row is None:
            return None
        if changed:
            self.connect(row)
        # Keep going greedily only while the tree grows (or improves) towards the goal.
        return row if changed and self.tree.heuristic[row] < self.tree.heuristic[near] - _EPSILON else None

    def insert_with_rewiring(self, vertex: tuple[int, ...]) -> tuple[int | None, bool]:
        """Add or improve ``vertex`` through its best valid tree neighbour, then
        rewire the neighbours it reaches more cheaply. Returns its row (None when
        no neighbour reaches it or branch and bound prunes it) and whether the
        vertex was added or got cheaper."""
        tree = self.tree
        neighbours = tree.neighbours(vertex)
        if len(neighbours) == 0:
            return None, False
        here = tree.positions_of(vertex)
        heuristic = tree.heuristic_of(vertex)
        edge_costs = np.linalg.norm(tree.positions[neighbours] - here[None], axis=2).sum(axis=1)
        through = tree.cost[neighbours] + edge_costs
        row = tree.index.get(vertex)
        current = tree.cost[row] if row is not None else math.inf
        # Check only motions that could matter: better parents, or neighbours the
        # vertex could rewire even at its cheapest possible cost.
        as_parent = (through < current - _EPSILON) & (through + heuristic < self.best - _EPSILON)
        cheapest = min(current, float(through.min()))
        as_child = tree.cost[neighbours] > cheapest + edge_costs + _EPSILON
        relevant = as_parent | as_child
        if not relevant.any():
            return row, False
        candidates = neighbours[relevant]
        valid = np.zeros(len(neighbours), bool)
        valid[relevant] = self.checker.motions_valid(tree.positions[candidates],
                                                     np.broadcast_to(here, (len(candidates),) + here.shape))
        parents = valid & as_parent
        changed = bool(parents.any())
        if changed:
            best = int(np.argmin(np.where(parents, through, np.inf)))
            if row is None:
                row = tree.add(vertex, int(neighbours[best]))
            else:
                tree.reparent(row, int(neighbours[best]), float(through[best]))
        if row is None:
            return None, False
        rewire = valid & (tree.cost[neighbours] > tree.cost[row] + edge_costs + _EPSILON)
        for index in np.flatnonzero(rewire):
            tree.reparent(int(neighbours[index]), row, float(tree.cost[row] + edge_costs[index]))
        return row, changed

    # -- local connector ------------------------------------------------------------

    def connect(self, row: int) -> bool:
        """dRRT's local connector: every robot follows its shortest roadmap path to
        its goal, all stepping together, waiting at the goal once there. If every
        step is valid the steps join the tree (improving vertices already in it)."""
        tree = self.tree
        if tree.cost[row] + tree.heuristic[row] >= self.best - _EPSILON:
            return False
        paths = [self.roadmaps[i].shortest_path(int(v)) for i, v in enumerate(tree.vertices[row])]
        steps = max(len(p) for p in paths)
        if steps == 1:
            return True
        sequence = np.array([[p[min(t, len(p) - 1)] for p in paths] for t in range(steps)])
        positions = np.array([tree.positions_of(v) for v in sequence])
        if not self.checker.motions_valid(positions[:-1], positions[1:]).all():
            return False
        previous = row
        for vertex_array in sequence[1:]:
            vertex = tuple(int(v) for v in vertex_array)
            cost = tree.cost[previous] + tree.edge_cost(previous, vertex)
            existing = tree.index.get(vertex)
            if existing is None:
                previous = tree.add(vertex, previous)
            else:
                if cost < tree.cost[existing] - _EPSILON:
                    tree.reparent(existing, previous, cost)
                previous = existing
        return True
