"""mrcr-ompl: multi-robot clutter removal planning (Tang, Han, Yu, IROS 2020).

The importable surface is the scene model and the cost oracle::

    from mrcr_ompl import Scene, CostOracle, VgRvoModel
    oracle = CostOracle(Scene.load("scenes/special/blocked-pair.json"), model="vg")

``VgRvoModel(oracle)`` answers retrieval times by simulating the robots together
(model ``vg-rvo``); see :mod:`mrcr_ompl.execution.vg_rvo_model`.
"""

import logging

from mrcr_ompl.scene import Scene, SceneError

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = ["CostOracle", "Scene", "SceneError", "VgRvoModel"]
__version__ = "0.1.0"


def __getattr__(name: str):
    # The oracle pulls in the motion stack; import it only when asked for.
    if name == "CostOracle":
        from mrcr_ompl.oracle import CostOracle

        return CostOracle
    if name == "VgRvoModel":
        from mrcr_ompl.execution.vg_rvo_model import VgRvoModel

        return VgRvoModel
    raise AttributeError(name)
