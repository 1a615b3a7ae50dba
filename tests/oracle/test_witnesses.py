"""The vectorized witness search finds the witness a scan in the order found finds."""

from __future__ import annotations

import numpy as np

from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.oracle.witnesses import SCAN_LENGTH
from mrcr_ompl.scene import Scene
from tests.helpers import ROOT


def _scan(witnesses, present):
    # The definition, written out: W in the world and none of the path's conflicts.
    for witness, answer in witnesses:
        if witness & ~present == 0 and (answer is None or answer.conflicts & present == 0):
            return witness, answer
    return None


def test_the_first_witness_that_holds_is_the_one_a_scan_finds():
    scene = Scene.load(ROOT / "scenes" / "exp1" / "clutter-k2-n11-s0.json")
    oracle = CostOracle(scene)
    generator = np.random.default_rng(4)
    n = len(scene.objects)
    # Random worlds grow long witness lists, as a search does.
    for _ in range(600):
        oracle.path(int(generator.integers(2)), int(generator.integers(n)), int(generator.integers(1 << n)))
    lists = list(oracle._witnesses.values())
    assert max(len(witnesses) for witnesses in lists) > SCAN_LENGTH
    checked = found = 0
    for witnesses in lists:
        for _ in range(40):
            present = oracle.obstacle_mask(0, int(generator.integers(1 << n)))
            expected = _scan(witnesses, present)
            assert witnesses.first_holding(present) == expected
            checked += 1
            found += expected is not None
    assert checked and 0 < found < checked
