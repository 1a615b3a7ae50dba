"""The exact composite checker agrees with a dense, independently written reference.

The reference shares no geometry code with :mod:`mrcr_ompl.coupled.collision`: it
samples every synchronized motion every :data:`STEP` metres of the longest robot
displacement and checks each sample with shapely's exact point-to-polygon and
point-to-line distances (walls, objects), shapely containment (the free space) and
numpy (static discs, robot pairs). Sampling can miss a closest approach by at most
half a sample step per disc, so the reference classifies a motion twice, with every
radius grown and shrunk by :data:`MARGIN`; where the two agree the exact checker
must give the same answer, and only motions within a few millimetres of touching
are left undecided.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from mrcr_ompl.coupled.collision import CompositeChecker
from mrcr_ompl.geometry import FreeSpace
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT

#: Sample spacing (m) of the reference along the longest robot displacement.
STEP = 0.002
#: Radius offset (m) of the two reference classifications; sampling errs by at most
#: STEP per robot pair (each disc moves at most STEP between samples).
MARGIN = 0.005

SCENES = {
    "clutter-k2-n9-s0": ROOT / "scenes" / "exp1" / "clutter-k2-n9-s0.json",
    "scattered-wide-k3-n10-s0": ROOT / "scenes" / "exp2" / "scattered-wide-k3-n10-s0.json",
}


class DenseReference:
    """Sampled validity of composite motions, from shapely and numpy only."""

    def __init__(self, scene: Scene, radii: np.ndarray, present: int, static_discs: np.ndarray,
                 clearance: float = 0.0) -> None:
        free = FreeSpace(scene)
        self.region = free.region
        self.walls = free.walls
        self.objects = [shapely.Polygon(o.corners()) for i, o in enumerate(scene.objects) if present >> i & 1]
        self.radii = np.asarray(radii, float) + clearance
        self.static_discs = np.asarray(static_discs, float).reshape(-1, 3)
        self.clearance = clearance

    def states_valid(self, states: np.ndarray, offset: float) -> np.ndarray:
        """Shape (m,): validity of composite states (m, k, 2) with every radius
        changed by ``offset`` metres."""
        m, k, _ = states.shape
        radii = np.tile(self.radii + offset, m)
        points = states.reshape(-1, 2)
        geometries = shapely.points(points)
        ok = shapely.contains_xy(self.region, points[:, 0], points[:, 1])
        ok &= shapely.distance(geometries, self.walls) >= radii
        for polygon in self.objects:
            ok &= shapely.distance(geometries, polygon) >= radii
        for x, y, radius in self.static_discs:
            ok &= np.hypot(points[:, 0] - x, points[:, 1] - y) >= radii + radius
        ok = ok.reshape(m, k).all(axis=1)
        for i in range(k):
            for j in range(i + 1, k):
                gap = np.linalg.norm(states[:, i] - states[:, j], axis=1)
                ok &= gap >= self.radii[i] + self.radii[j] + 2 * offset
        return ok

    def motion_valid(self, start: np.ndarray, end: np.ndarray, offset: float) -> bool:
        """Validity of one synchronized straight-line motion (k, 2) -> (k, 2)."""
        longest = float(np.linalg.norm(end - start, axis=1).max())
        samples = max(2, math.ceil(longest / STEP) + 1)
        t = np.linspace(0.0, 1.0, samples)[:, None, None]
        return bool(self.states_valid(start[None] + t * (end - start)[None], offset).all())

    def classify_motion(self, start: np.ndarray, end: np.ndarray) -> bool | None:
        """True (clearly valid), False (clearly invalid) or None (within MARGIN)."""
        if self.motion_valid(start, end, +MARGIN):
            return True
        if not self.motion_valid(start, end, -MARGIN):
            return False
        return None

    def classify_states(self, states: np.ndarray) -> np.ndarray:
        """1 clearly valid, 0 clearly invalid, -1 within MARGIN, per state."""
        wide, narrow = self.states_valid(states, +MARGIN), self.states_valid(states, -MARGIN)
        return np.where(wide, 1, np.where(~narrow, 0, -1))


def _setup(scene_name: str, robots: int, present_fraction: float, seed: int, clearance: float = 0.0):
    """A checker and its reference: the first ``robots`` robots move, the others
    are parked static discs; a random subset of objects is present."""
    scene = Scene.load(SCENES[scene_name])
    rng = np.random.default_rng(seed)
    present = sum(1 << i for i in range(len(scene.objects)) if rng.random() < present_fraction)
    radii = np.array([r.radius for r in scene.robots[:robots]])
    static = np.array([[r.start[0], r.start[1], r.radius] for r in scene.robots[robots:]]).reshape(-1, 3)
    checker = CompositeChecker(scene, radii, present, static, clearance)
    return scene, rng, checker, DenseReference(scene, radii, present, static, clearance)


def _sample_positions(scene: Scene, reference: DenseReference, rng: np.random.Generator, count: int) -> np.ndarray:
    """Single-disc positions that are valid for the largest radius (or close)."""
    xmin, ymin, xmax, ymax = FreeSpace(scene).region.bounds
    radius = float(reference.radii.max())
    found = []
    while len(found) < count:
        points = rng.uniform([xmin, ymin], [xmax, ymax], size=(4 * count, 2))
        geometries = shapely.points(points)
        ok = shapely.contains_xy(reference.region, points[:, 0], points[:, 1])
        ok &= shapely.distance(geometries, reference.walls) >= radius - 0.1
        for polygon in reference.objects:
            ok &= shapely.distance(geometries, polygon) >= radius - 0.1
        found.extend(points[ok])
    return np.array(found[:count])


def _valid_states(scene: Scene, reference: DenseReference, rng: np.random.Generator, count: int,
                  robots: int) -> np.ndarray:
    """Composite states (count, robots, 2) the reference calls clearly valid."""
    found: list[np.ndarray] = []
    while len(found) < count:
        states = _sample_positions(scene, reference, rng, 8 * count * robots).reshape(8 * count, robots, 2)
        found.extend(states[reference.classify_states(states) == 1])
    return np.array(found[:count])


CASES = [
    ("clutter-k2-n9-s0", 2, 1.0, 0.0),
    ("clutter-k2-n9-s0", 2, 0.5, 0.02),
    ("scattered-wide-k3-n10-s0", 3, 1.0, 0.0),
    ("scattered-wide-k3-n10-s0", 2, 0.6, 0.0),      # r3 parked: one static disc
    ("scattered-wide-k3-n10-s0", 1, 1.0, 0.01),     # r2 and r3 parked
]


@pytest.mark.parametrize("scene_name, robots, present_fraction, clearance", CASES)
def test_random_states_agree_with_the_dense_reference(scene_name, robots, present_fraction, clearance):
    scene, rng, checker, reference = _setup(scene_name, robots, present_fraction, 11, clearance)
    xmin, ymin, xmax, ymax = FreeSpace(scene).region.bounds
    # Half anywhere in the bounding box (walls, outside), half near valid positions.
    anywhere = rng.uniform([xmin - 0.3, ymin - 0.3], [xmax + 0.3, ymax + 0.3], size=(300, robots, 2))
    near = _sample_positions(scene, reference, rng, 300 * robots).reshape(300, robots, 2)
    states = np.concatenate([anywhere, near])
    exact = checker.states_valid(states)
    expected = reference.classify_states(states)
    decided = expected >= 0
    assert np.array_equal(exact[decided], expected[decided].astype(bool))
    assert (expected == 1).sum() >= 30 and (expected == 0).sum() >= 30, "too few cases of one kind"


@pytest.mark.parametrize("scene_name, robots, present_fraction, clearance", CASES)
def test_random_straight_line_motions_agree_with_the_dense_reference(scene_name, robots, present_fraction,
                                                                      clearance):
    scene, rng, checker, reference = _setup(scene_name, robots, present_fraction, 5, clearance)
    count = 200
    starts = _valid_states(scene, reference, rng, count, robots)
    # Ends a random distance up to 1.5 m away: some stay clear, some hit something.
    steps = rng.normal(size=(count, robots, 2))
    steps *= rng.uniform(0.0, 1.5, size=(count, robots, 1)) / np.linalg.norm(steps, axis=2, keepdims=True)
    ends = starts + steps
    waiting = rng.random((count, robots)) < 0.15          # some robots wait (start == end)
    ends[waiting] = starts[waiting]
    exact = checker.motions_valid(starts, ends)
    verdicts = [reference.classify_motion(starts[m], ends[m]) for m in range(count)]
    disagreements = [m for m, verdict in enumerate(verdicts) if verdict is not None and verdict != exact[m]]
    assert not disagreements, [(starts[m].tolist(), ends[m].tolist(), verdicts[m]) for m in disagreements[:3]]
    assert sum(v is True for v in verdicts) >= 20 and sum(v is False for v in verdicts) >= 20
    assert sum(v is None for v in verdicts) <= count // 10


def _empty_room_pair() -> tuple[CompositeChecker, DenseReference]:
    scene = Scene.load(SCENES["clutter-k2-n9-s0"])
    radii = np.array([r.radius for r in scene.robots])
    return CompositeChecker(scene, radii, 0), DenseReference(scene, radii, 0, np.zeros((0, 3)))


# Two robots of radius 0.35 m in the empty room (5 m x 5 m, exit at x in [1.975, 3.025]
# on the south wall); each case: start (2, 2), end (2, 2), exact verdict.
CRAFTED = {
    # B starts where A passes half-way through; A arrives there when B is 0.85 m
    # on: the swept discs overlap but the robots never do (closest 0.74 m).
    "cross-paths-at-different-times": ([[1.0, 2.5], [2.5, 2.5]], [[4.0, 2.5], [2.5, 4.2]], True),
    "follow-through-the-leaders-start": ([[1.5, 2.5], [0.7, 2.5]], [[3.0, 2.5], [2.2, 2.5]], True),
    "head-on-swap": ([[1.5, 2.5], [3.5, 2.5]], [[3.5, 2.5], [1.5, 2.5]], False),
    "swap-in-two-lanes": ([[1.5, 2.1], [3.5, 2.9]], [[3.5, 2.1], [1.5, 2.9]], True),
    "swap-in-lanes-too-close": ([[1.5, 2.2], [3.5, 2.8]], [[3.5, 2.2], [1.5, 2.8]], False),
    "waiting-robot-passed-with-room": ([[2.5, 2.5], [1.0, 3.25]], [[2.5, 2.5], [4.0, 3.25]], True),
    "waiting-robot-grazed": ([[2.5, 2.5], [1.0, 3.15]], [[2.5, 2.5], [4.0, 3.15]], False),
    "both-wait": ([[2.5, 2.5], [3.5, 2.5]], [[2.5, 2.5], [3.5, 2.5]], True),
    "through-the-exit-gap": ([[2.5, -0.8], [1.0, 3.0]], [[2.5, 1.0], [1.0, 3.5]], True),
    # Both ends inside the free space, but the line crosses the wall beside the gap.
    "cut-through-the-wall": ([[1.0, 1.0], [4.0, 3.0]], [[2.3, -0.6], [4.0, 3.0]], False),
    "clip-the-gap-corner": ([[2.5, -0.8], [1.0, 3.0]], [[1.9, 0.8], [1.0, 3.0]], False),
}


@pytest.mark.parametrize("name", CRAFTED)
def test_crafted_motions(name):
    start, end, valid = CRAFTED[name]
    checker, reference = _empty_room_pair()
    start, end = np.array(start), np.array(end)
    assert checker.states_valid(start)[0] and checker.states_valid(end)[0]
    assert bool(checker.motions_valid(start, end)[0]) is valid
    assert reference.classify_motion(start, end) is valid
    assert checker.path_valid(np.stack([start, end])) is valid


def test_a_waiting_motion_is_its_state():
    checker, _ = _empty_room_pair()
    states = np.array([[[2.5, 2.5], [3.0, 2.5]], [[2.5, 2.5], [3.5, 2.5]], [[0.2, 2.5], [3.5, 2.5]]])
    assert np.array_equal(checker.motions_valid(states, states), checker.states_valid(states))
    assert checker.states_valid(states).tolist() == [False, True, False]


def test_static_disc_blocks_a_motion_through_it():
    scene = Scene.load(SCENES["scattered-wide-k3-n10-s0"])
    parked = scene.robots[2]                                 # r3 at its parking spot
    checker = CompositeChecker(scene, [0.35], 0, [[parked.start[0], parked.start[1], parked.radius]])
    x, y = parked.start[:2]
    # Passing right over its centre: 0.5 m < 0.7 m collides, 0.72 m clears.
    assert not checker.motions_valid([[x - 0.8, y + 0.5]], [[x + 0.05, y + 0.5]])[0]
    assert checker.motions_valid([[x - 0.8, y + 0.72]], [[x + 0.05, y + 0.72]])[0]


def test_checks_are_counted():
    checker, _ = _empty_room_pair()
    checker.states_valid(np.zeros((7, 2, 2)))
    checker.motions_valid(np.zeros((5, 2, 2)), np.ones((5, 2, 2)))
    assert checker.checks == 12
