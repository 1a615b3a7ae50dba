"""Per-robot PRM* roadmaps (OMPL) read out as numpy graphs, for dRRT and dRRT*.

Each query robot gets its own roadmap in the plane, built by OMPL's ``PRMstar``
(Karaman and Frazzoli, "Sampling-based algorithms for optimal motion planning",
IJRR 2011: every new milestone is joined to its ``e (1 + 1/d) log n`` nearest
milestones, d = 2) on a ``RealVectorStateSpace(2)``. Validity is that robot alone
against the walls, the objects still present and the parked robots (a 1-robot
:class:`~mrcr_ompl.coupled.collision.CompositeChecker`); every edge is checked
exactly by a Python ``MotionValidator`` that calls ``motions_valid``. Because
the milestones are known in advance (below), the edges PRM* will try -- each
milestone to its ``ceil(e (1 + 1/d) log(j + 1))`` nearest predecessors -- are
checked first in one vectorized batch (about 10 times cheaper per edge than one
call per edge); the validator answers from that table and checks anything else
on the spot.

Reproducibility. OMPL's ``PRMstar.solve`` and ``growRoadmap(seconds)`` stop on the
wall clock, and OMPL's RNG can be seeded only once per process, so a roadmap grown
that way differs from run to run. Here the milestones come from our own
``ValidStateSampler`` that replays seeded numpy samples (the robot's start and
goal first, so both are milestones), and the roadmap is grown with
``growRoadmapPtc`` until a fixed milestone count. PRM*'s connection rule is a
function of the milestones alone (exact k-nearest neighbours), so the roadmap is
the same for the same seed, in one process or in several. A time budget still
caps construction: if it runs out first the roadmap is smaller (and then depends
on the machine's speed; :attr:`Roadmap.truncated` says so).

The termination condition is a Python callable without a period: OMPL evaluates
it in the calling thread. (``PRMstar.solve`` would evaluate it from a second
thread too, where a Python callable can deadlock; it is not used.) All OMPL
objects live inside :func:`build_roadmap`; only numpy leaves it.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mrcr_ompl.coupled.collision import CompositeChecker

if TYPE_CHECKING:
    from mrcr_ompl.coupled.query import MultiRobotQuery

logger = logging.getLogger(__name__)

#: Candidate samples drawn per batch, as a multiple of the milestones still wanted.
_OVERSAMPLING = 3
#: PRM*'s constant e (1 + 1/d) for d = 2 (OMPL's KStarStrategy).
_K_PRM_STAR = math.e * 1.5


@dataclass(frozen=True)
class Roadmap:
    """One robot's roadmap as arrays.

    Attributes
    ----------
    points
        Shape (n, 2). Milestone positions (m).
    neighbours
        ``neighbours[v]`` is an int array of the milestones joined to ``v``.
    lengths
        ``lengths[v]`` (m) are the Euclidean lengths of those edges.
    start, goal
        Indices of the milestones at the robot's start and goal.
    cost_to_go
        Shape (n,). Shortest roadmap distance (m) from each milestone to the goal
        (Dijkstra; ``inf`` if not connected).
    next_hop
        Shape (n,). The neighbour after ``v`` on a shortest path to the goal
        (``v`` itself at the goal, -1 where the goal is unreachable).
    adjacent_or_same
        Shape (n, n) booleans: ``v`` and ``w`` are joined by an edge or equal (the
        moves of one robot in one step of the tensor-product roadmap).
    truncated
        The time budget ran out before the requested milestone count.
    """

    points: np.ndarray
    neighbours: tuple[np.ndarray, ...]
    lengths: tuple[np.ndarray, ...]
    start: int
    goal: int
    cost_to_go: np.ndarray
    next_hop: np.ndarray
    adjacent_or_same: np.ndarray
    truncated: bool = False

    @property
    def milestones(self) -> int:
        return len(self.points)

    @property
    def edges(self) -> int:
        """Undirected edges."""
        return sum(len(n) for n in self.neighbours) // 2

    @property
    def connected(self) -> bool:
        """Whether the start reaches the goal on the roadmap."""
        return bool(np.isfinite(self.cost_to_go[self.start]))

    def shortest_path(self, vertex: int) -> np.ndarray:
        """Milestone indices from ``vertex`` to the goal along ``next_hop``."""
        path = [vertex]
        while path[-1] != self.goal:
            path.append(int(self.next_hop[path[-1]]))
        return np.array(path, int)


def roadmap_milestones(robots: int) -> int:
    """Default milestones per robot: denser roadmaps for few robots, where the
    composite search is cheap, sparser ones for many."""
    return int(max(120, 260 - 30 * robots))


def build_roadmap(checker: CompositeChecker, bounds: tuple[float, float, float, float], start: np.ndarray,
                  goal: np.ndarray, milestones: int, rng: np.random.Generator,
                  time_budget: float = math.inf) -> Roadmap:
    """Build one robot's PRM* roadmap with OMPL and read it out.

    Parameters
    ----------
    checker
        A 1-robot checker for this robot (its radius plus the planning clearance).
    bounds
        (xmin, ymin, xmax, ymax) of the sampling box (m).
    start, goal
        Shape (2,). The robot's start and goal (m); both become milestones.
    milestones
        Milestones to grow, start and goal included.
    rng
        Draws the samples; the roadmap depends on nothing else.
    time_budget
        Seconds construction may take; when it runs out the roadmap stops growing.
    """
    import ompl.base as ob
    import ompl.geometric as og

    started = time.perf_counter()
    low, high = np.array(bounds[:2], float), np.array(bounds[2:], float)
    samples = _valid_samples(checker, low, high, np.array([start, goal], float), milestones, rng)
    known_edges = _candidate_edge_validity(checker, samples)
    sample_index = {(float(x), float(y)): index for index, (x, y) in enumerate(samples)}

    class ReplaySampler(ob.ValidStateSampler):
        """Hands PRM* the start, the goal, then the seeded uniform valid samples."""

        def __init__(self, si: ob.SpaceInformation) -> None:
            super().__init__(si)
            self.used = 0

        def sample(self, state: ob.State) -> bool:
            if self.used == len(samples):
                return False
            x, y = samples[self.used]
            state[0], state[1] = float(x), float(y)
            self.used += 1
            return True

        def sampleNear(self, state: ob.State, near: ob.State, distance: float) -> bool:
            return self.sample(state)

    class ExactMotionValidator(ob.MotionValidator):
        """A straight edge is valid when the swept disc clears everything (exact).
        Edges PRM* is expected to try were checked beforehand in one batch."""

        def checkMotion(self, first: ob.State, second: ob.State) -> bool:
            a, b = (first[0], first[1]), (second[0], second[1])
            pair = (sample_index.get(a, -1), sample_index.get(b, -1))
            known = known_edges.get((min(pair), max(pair)))
            if known is not None:
                return known
            return bool(checker.motions_valid(np.array([[a]]), np.array([[b]]))[0])

    space = ob.RealVectorStateSpace(2)
    space_bounds = ob.RealVectorBounds(2)
    for axis in range(2):
        space_bounds.setLow(axis, float(low[axis]))
        space_bounds.setHigh(axis, float(high[axis]))
    space.setBounds(space_bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda state: bool(checker.states_valid(np.array([[state[0], state[1]]]))[0]))
    validator = ExactMotionValidator(si)
    si.setMotionValidator(validator)
    samplers: list[ReplaySampler] = []

    def allocate(space_information: ob.SpaceInformation) -> ReplaySampler:
        sampler = ReplaySampler(space_information)
        samplers.append(sampler)  # keep the Python object alive while OMPL uses it
        return sampler

    si.setValidStateSamplerAllocator(allocate)
    si.setup()
    planner = og.PRMstar(si)
    planner.setProblemDefinition(ob.ProblemDefinition(si))
    planner.setup()
    deadline = started + time_budget
    # The ends are always added, whatever the budget.
    done = ob.PlannerTerminationCondition(
        lambda: planner.milestoneCount() >= len(samples)
        or (planner.milestoneCount() >= 2 and time.perf_counter() > deadline))
    planner.growRoadmapPtc(done)
    truncated = planner.milestoneCount() < len(samples)
    data = ob.PlannerData(si)
    planner.getPlannerData(data)
    count = data.numVertices()
    points = np.empty((count, 2))
    for index in range(count):
        state = data.getVertex(index).getState()
        points[index] = state[0], state[1]
    edge_lists = [np.array(sorted(data.getEdges(index)), int) for index in range(count)]
    # Release OMPL's objects in this order before the roadmap is built from numpy
    # (the closures above keep their names, so those are emptied, not deleted).
    del data
    planner = None
    del si, validator
    samplers.clear()

    # PlannerData lists PRM*'s milestones through its edges: an isolated start or
    # goal is missing and comes back as a vertex without edges.
    indices = []
    for end in (np.asarray(start, float), np.asarray(goal, float)):
        matches = np.flatnonzero(np.all(points == end, axis=1))
        if len(matches) == 0:
            points = np.vstack([points, end])
            edge_lists.append(np.zeros(0, int))
            matches = np.array([len(points) - 1])
        indices.append(int(matches[0]))
    start_index, goal_index = indices
    count = len(points)
    lengths = tuple(np.linalg.norm(points[n] - points[v], axis=1) for v, n in enumerate(edge_lists))
    rows = np.repeat(np.arange(count), [len(n) for n in edge_lists])
    columns = np.concatenate(edge_lists) if count else np.zeros(0, int)
    graph = csr_matrix((np.concatenate(lengths) if count else np.zeros(0), (rows, columns)), shape=(count, count))
    cost_to_go, predecessors = dijkstra(graph, directed=False, indices=goal_index, return_predecessors=True)
    # Dijkstra from the goal: the predecessor of v on its tree is v's next hop to the goal.
    next_hop = np.where(predecessors < 0, -1, predecessors)
    next_hop[goal_index] = goal_index
    adjacent = np.eye(count, dtype=bool)
    adjacent[rows, columns] = True
    logger.debug("PRM* roadmap: %d milestones, %d edges in %.3f s%s", count, len(rows) // 2,
                 time.perf_counter() - started, " (time budget hit)" if truncated else "")
    return Roadmap(points, tuple(edge_lists), lengths, start_index, goal_index, cost_to_go, next_hop.astype(int),
                   adjacent, truncated)


def _valid_samples(checker: CompositeChecker, low: np.ndarray, high: np.ndarray, ends: np.ndarray,
                   milestones: int, rng: np.random.Generator) -> np.ndarray:
    """Shape (milestones, 2): the ends, then uniform samples (m) the robot may occupy."""
    batches = [ends]
    found = len(ends)
    for _ in range(100):
        if found >= milestones:
            break
        wanted = milestones - found
        candidates = rng.uniform(low, high, size=(wanted * _OVERSAMPLING, 2))
        valid = candidates[checker.states_valid(candidates[:, None, :])][:wanted]
        batches.append(valid)
        found += len(valid)
    return np.concatenate(batches)


def _candidate_edge_validity(checker: CompositeChecker, samples: np.ndarray) -> dict[tuple[int, int], bool]:
    """Exact validity of the edges PRM* will try, checked in one vectorized batch.

    PRM* (OMPL's KStarStrategy) joins the j-th milestone to its
    ceil(e (1 + 1/d) log(j + 1)) nearest predecessors; we check two more per
    milestone for slack. Edges outside this set are checked when PRM* asks."""
    first, second = [], []
    for j in range(1, len(samples)):
        wanted = min(j, int(math.ceil(_K_PRM_STAR * math.log(j + 1))) + 2)
        distances = np.linalg.norm(samples[:j] - samples[j], axis=1)
        nearest = np.argpartition(distances, wanted - 1)[:wanted] if wanted < j else np.arange(j)
        first.extend(nearest.tolist())
        second.extend([j] * len(nearest))
    if not first:
        return {}
    a, b = np.array(first), np.array(second)
    valid = checker.motions_valid(samples[a][:, None, :], samples[b][:, None, :])
    return {(int(i), int(j)): bool(ok) for i, j, ok in zip(a, b, valid)}


def build_roadmaps(query: MultiRobotQuery, clearance: float, milestones: int, rng: np.random.Generator,
                   time_budget: float = math.inf) -> tuple[list[Roadmap], int]:
    """One PRM* roadmap per query robot, in query order, and the number of
    single-robot state and motion checks their construction made.

    Each robot is checked alone (radius plus ``clearance``, m) against the walls,
    the objects in ``query.present`` and the parked robots; the budget (s) is
    shared evenly, a robot's unused share passing to the next.
    """
    from mrcr_ompl.geometry import FreeSpace

    xmin, ymin, xmax, ymax = (float(v) for v in FreeSpace(query.scene).region.bounds)
    bounds = (xmin, ymin, xmax, ymax)
    started = time.perf_counter()
    roadmaps = []
    checks = 0
    for position in range(query.robots):
        alone = CompositeChecker(query.scene, query.radii[position:position + 1], query.present,
                                 query.static_discs, clearance)
        remaining = started + time_budget - time.perf_counter()
        share = remaining / (query.robots - position)
        roadmaps.append(build_roadmap(alone, bounds, query.starts[position], query.goals[position], milestones,
                                      rng, share))
        checks += alone.checks
    return roadmaps, checks
