"""mrcr-ompl: multi-robot clutter removal planning (Tang, Han, Yu, IROS 2020).

The public API (docs/api.md documents every name)::

    from mrcr_ompl import Scene, PlanRequest, plan_scene, Plan, validate_plan
    scene = Scene.bundled("clutter-k2-n5-s0")          # or Scene.load("my-scene.json")
    plan = plan_scene(scene, PlanRequest(task="dp", motion="vg", time_limit=60))
    assert validate_plan(plan, scene).valid

    from mrcr_ompl import CostOracle                   # the cost oracle, for TAMP code
    oracle = CostOracle(scene, model="vg")
    world = oracle.apply(oracle.initial_world(), "r1", "o1")

Importing the package is cheap: each name is imported the first time it is
used (the planning stack pulls in numpy, shapely, OMPL and OR-Tools).
"""

from __future__ import annotations

import importlib
import logging
from typing import TYPE_CHECKING, Any

logging.getLogger(__name__).addHandler(logging.NullHandler())

__version__ = "0.1.0"

#: Every public name and the module that defines it.
_EXPORTS = {
    "Scene": "mrcr_ompl.scene",
    "SceneError": "mrcr_ompl.scene",
    "PlanRequest": "mrcr_ompl.pipeline",
    "plan_scene": "mrcr_ompl.pipeline",
    "plan_decisions": "mrcr_ompl.pipeline",
    "Plan": "mrcr_ompl.plan_format",
    "validate_plan": "mrcr_ompl.validate",
    "ValidationReport": "mrcr_ompl.validate",
    "CostOracle": "mrcr_ompl.oracle",
    "ORACLE_MODELS": "mrcr_ompl.oracle",
    "WorldState": "mrcr_ompl.oracle",
    "RobotCommitment": "mrcr_ompl.oracle",
    "VgRvoModel": "mrcr_ompl.execution.vg_rvo_model",
    "MrcrError": "mrcr_ompl.errors",
    "BadInput": "mrcr_ompl.errors",
    "UnknownName": "mrcr_ompl.errors",
    "InfeasibleScene": "mrcr_ompl.errors",
    "NoPlanInTime": "mrcr_ompl.errors",
    "InvalidPlanError": "mrcr_ompl.errors",
}

# The same names, spelled out for linters and type checkers.
__all__ = [
    "BadInput",
    "CostOracle",
    "InfeasibleScene",
    "InvalidPlanError",
    "MrcrError",
    "NoPlanInTime",
    "ORACLE_MODELS",
    "Plan",
    "PlanRequest",
    "RobotCommitment",
    "Scene",
    "SceneError",
    "UnknownName",
    "ValidationReport",
    "VgRvoModel",
    "WorldState",
    "plan_decisions",
    "plan_scene",
    "validate_plan",
]

if TYPE_CHECKING:
    from mrcr_ompl.errors import BadInput, InfeasibleScene, InvalidPlanError, MrcrError, NoPlanInTime, UnknownName
    from mrcr_ompl.execution.vg_rvo_model import VgRvoModel
    from mrcr_ompl.oracle import ORACLE_MODELS, CostOracle, RobotCommitment, WorldState
    from mrcr_ompl.pipeline import PlanRequest, plan_decisions, plan_scene
    from mrcr_ompl.plan_format import Plan
    from mrcr_ompl.scene import Scene, SceneError
    from mrcr_ompl.validate import ValidationReport, validate_plan


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mrcr_ompl' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
