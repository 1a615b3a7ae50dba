"""Exact, vectorized collision checks of composite (k-robot) states and motions.

A composite state places robot i's disc centre at ``states[..., i, :]`` (metres).
It is valid when every disc lies in the free space (room, exit gap, depot; the
walls are zero-thickness segments), clears every object still in the world and
every static disc (robots parked outside the query), and no two discs overlap.

A composite *motion* between two states is synchronized straight-line motion:
every robot moves along its segment at a speed proportional to its length, all
starting and arriving together. Its check is exact, not sampled:

* a disc sweeping a segment clears a wall or an oriented rectangle when the
  segment keeps the radius from it (segment-segment and segment-box distances);
* two robots i, j moving linearly have a relative position that moves linearly,
  so their closest approach is the distance from the origin to the segment from
  ``a_i - a_j`` to ``b_i - b_j``.

A ``clearance`` (m) is added to every radius: planners plan with it so that the
timed motion, which follows the same straight lines, keeps a margin.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from mrcr_ompl.geometry import (
    FreeSpace,
    ObjectArrays,
    point_segment_distance,
    segment_rectangle_distances,
    segment_segment_distance,
)
from mrcr_ompl.scene import Scene


@dataclass
class CompositeChecker:
    """Validity of composite states and synchronized motions for some robots.

    Parameters
    ----------
    scene
        The instance (room, exit, depot, objects).
    radii
        Shape (k,). Radius of each query robot (m).
    present
        Bit mask of the objects still in the world.
    static_discs
        Shape (s, 3). Discs that do not move (x, y, radius in m): robots parked
        outside the query.
    clearance
        Metres added to every radius in every check.

    Attributes
    ----------
    checks
        How many composite states plus composite motions have been checked.
    """

    scene: Scene
    radii: np.ndarray
    present: int
    static_discs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    clearance: float = 0.0
    checks: int = 0

    def __post_init__(self) -> None:
        self.radii = np.asarray(self.radii, float).reshape(-1)
        self.static_discs = np.asarray(self.static_discs, float).reshape(-1, 3)
        free = FreeSpace(self.scene)
        self._region = free.region
        shapely.prepare(self._region)
        self._walls = free.wall_array
        objects = ObjectArrays.from_scene(self.scene)
        indices = np.array([i for i in range(len(self.scene.objects)) if self.present >> i & 1], int)
        self._objects = objects
        self._object_indices = indices
        self._inflated = self.radii + self.clearance
        pairs = [(i, j) for i in range(len(self.radii)) for j in range(i + 1, len(self.radii))]
        self._pair_i = np.array([i for i, _ in pairs], int)
        self._pair_j = np.array([j for _, j in pairs], int)
        self._pair_gap = self.radii[self._pair_i] + self.radii[self._pair_j] + 2 * self.clearance

    @property
    def robots(self) -> int:
        return len(self.radii)

    def states_valid(self, states: np.ndarray) -> np.ndarray:
        """Shape (m,) booleans for composite states of shape (m, k, 2) (or (k, 2))."""
        states = np.asarray(states, float).reshape(-1, self.robots, 2)
        self.checks += len(states)
        points = states.reshape(-1, 2)
        radii = np.tile(self._inflated, len(states))
        inside = shapely.contains_xy(self._region, points[:, 0], points[:, 1])
        ok = inside & (point_segment_distance(points[:, None, :], self._walls[None, :, 0],
                                              self._walls[None, :, 1]).min(axis=1) >= radii)
        if self._object_indices.size:
            distances = self._objects.distances(points)[:, self._object_indices]
            ok &= (distances >= radii[:, None]).all(axis=1)
        if self.static_discs.size:
            gaps = np.linalg.norm(points[:, None, :] - self.static_discs[None, :, :2], axis=2)
            ok &= (gaps >= radii[:, None] + self.static_discs[None, :, 2]).all(axis=1)
        ok = ok.reshape(len(states), self.robots).all(axis=1)
        if self._pair_i.size:
            gaps = np.linalg.norm(states[:, self._pair_i] - states[:, self._pair_j], axis=2)
            ok &= (gaps >= self._pair_gap[None, :]).all(axis=1)
        return ok

    def motions_valid(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Shape (m,) booleans for synchronized straight-line motions between
        composite states ``starts`` and ``ends`` of shape (m, k, 2) (or (k, 2)).
        Both end states must be valid too (they are checked)."""
        starts = np.asarray(starts, float).reshape(-1, self.robots, 2)
        ends = np.asarray(ends, float).reshape(-1, self.robots, 2)
        self.checks += len(starts)
        a, b = starts.reshape(-1, 2), ends.reshape(-1, 2)
        radii = np.tile(self._inflated, len(starts))
        # Inside the region at both ends and never within the radius of a wall:
        # the walls bound the region, so the whole segment stays inside.
        ok = shapely.contains_xy(self._region, a[:, 0], a[:, 1]) & shapely.contains_xy(self._region, b[:, 0], b[:, 1])
        walls = segment_segment_distance(a[:, None, :], b[:, None, :], self._walls[None, :, 0], self._walls[None, :, 1])
        ok &= walls.min(axis=1) >= radii
        if self._object_indices.size:
            ok &= (segment_rectangle_distances(a, b, self._objects, self._object_indices) >= radii[:, None]).all(axis=1)
        if self.static_discs.size:
            gaps = point_segment_distance(self.static_discs[None, :, :2], a[:, None, :], b[:, None, :])
            ok &= (gaps >= radii[:, None] + self.static_discs[None, :, 2]).all(axis=1)
        ok = ok.reshape(len(starts), self.robots).all(axis=1)
        if self._pair_i.size:
            relative_a = starts[:, self._pair_i] - starts[:, self._pair_j]
            relative_b = ends[:, self._pair_i] - ends[:, self._pair_j]
            closest = point_segment_distance(np.zeros_like(relative_a), relative_a, relative_b)
            ok &= (closest >= self._pair_gap[None, :]).all(axis=1)
        return ok

    def path_valid(self, path: np.ndarray) -> bool:
        """Whether a composite path (m, k, 2) is valid along every segment."""
        path = np.asarray(path, float)
        if len(path) == 1:
            return bool(self.states_valid(path)[0])
        return bool(self.motions_valid(path[:-1], path[1:]).all())
