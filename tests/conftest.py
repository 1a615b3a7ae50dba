"""Shared scenes for the tests, as session fixtures (built in tests/helpers.py)."""

from __future__ import annotations

import os

import pytest

from mrcr_ompl.scene import Scene
from tests.helpers import make_scene, random_objects

# The suite runs its tests side by side on every core already: one process per
# loop by default (the tests of the workers ask for more by name).
os.environ.setdefault("MRCR_WORKERS", "1")


@pytest.fixture(scope="session")
def scattered_scene() -> Scene:
    return make_scene(random_objects(8, seed=3, spacing=0.9), name="scattered-test")


@pytest.fixture(scope="session")
def dense_scene() -> Scene:
    return make_scene(random_objects(12, seed=5, spacing=0.45), name="dense-test")
