"""Shared pieces of the tests: the repository root and small, hand-checked
scenes built in code."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrcr_ompl.scene import Scene

#: The repository's root folder (scenes/, tools/, docs/ live there).
ROOT = Path(__file__).resolve().parents[1]

ROBOT = {"radius": 0.35, "max_speed": 0.8, "max_accel": 1.0, "max_jerk": 5.0, "max_yaw_rate": 1.5, "reach": 0.25}


def make_scene(objects: list[dict], robots: int = 2, name: str = "test", exit_width: float = 1.05,
               size: float = 5.0, pick_time: float | None = 2.0) -> Scene:
    """A square room with a centred south exit and robots parked in a row at the
    back of the depot; objects as dicts (name, x, y, yaw, length, width, height)."""
    depot_width = max(2.6, robots * 0.85 + 0.2)
    starts = [size / 2 + (i - (robots - 1) / 2) * 0.85 for i in range(robots)]
    document = {
        "format": "mrcr-scene/1", "name": name,
        "workspace": {"width": size, "height": size},
        "exit": {"side": "south", "center": size / 2, "width": exit_width},
        "depot": {"width": depot_width, "depth": 1.8},
        "robots": [dict(ROBOT, name=f"r{i + 1}", start=[x, -1.4, 1.5708]) for i, x in enumerate(starts)],
        "objects": [dict({"yaw": 0.0, "length": 0.3, "width": 0.12, "height": 0.1}, **o) for o in objects],
    }
    if pick_time is not None:
        document["pick_time"] = pick_time
        document["drop_time"] = pick_time
    return Scene.from_dict(document)


def random_objects(count: int, seed: int, spacing: float = 0.5, size: float = 5.0) -> list[dict]:
    """Objects at random positions at least ``spacing`` apart (centre to centre)."""
    rng = np.random.default_rng(seed)
    objects: list[dict] = []
    while len(objects) < count:
        x, y = rng.uniform(0.5, size - 0.5, 2)
        if y < 1.0 or any((x - o["x"]) ** 2 + (y - o["y"]) ** 2 < spacing ** 2 for o in objects):
            continue
        objects.append({"name": f"o{len(objects) + 1}", "x": float(x), "y": float(y),
                        "yaw": float(rng.uniform(0, np.pi))})
    return objects
