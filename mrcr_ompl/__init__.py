"""mrcr-ompl: multi-robot clutter removal planning (Tang, Han, Yu, IROS 2020).

The importable surface is the scene model and the cost oracle::

    from mrcr_ompl import Scene, CostOracle
    oracle = CostOracle(Scene.load("scenes/special/blocked-pair.json"), motion="vg")
"""

import logging

from mrcr_ompl.scene import Scene, SceneError

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = ["CostOracle", "Scene", "SceneError"]
__version__ = "0.1.0"


def __getattr__(name: str):
    # The oracle pulls in the motion stack; import it only when asked for.
    if name == "CostOracle":
        from mrcr_ompl.oracle import CostOracle

        return CostOracle
    raise AttributeError(name)
