"""Can the instance be solved at all? Checks that name the culprit.

Accessibility only grows as objects are removed (an obstacle gone never blocks a
path or a grasp), so peeling off any accessible object, repeatedly, removes every
object exactly when some order does: a greedy peel decides removability.
"""

from __future__ import annotations

from shapely.geometry import box

from mrcr_ompl.errors import InfeasibleScene
from mrcr_ompl.grasp import REACH_ARRIVAL_SLACK
from mrcr_ompl.oracle import CostOracle
from mrcr_ompl.scene import Scene

__all__ = ["InfeasibleScene", "check_feasible", "removable", "removable_order"]


def check_feasible(oracle: CostOracle) -> None:
    """Raise :class:`InfeasibleScene` for a robot that cannot pass the exit or an
    object that no robot can ever grasp (even with every other object gone)."""
    scene = oracle.scene
    room = box(0.0, 0.0, scene.workspace.width, scene.workspace.height)
    for robot_index, robot in enumerate(scene.robots):
        roadmap = oracle.roadmap(robot_index)
        margin = oracle.settings.clearance_margin
        if not roadmap.start_alive(robot_index):
            raise InfeasibleScene(f"robot {robot.name}: its start is closer than radius + {margin:g} m "
                                  "to a wall, so it cannot move safely")
        start_node = roadmap.start_nodes[robot_index]
        for other_index, other in enumerate(scene.robots):
            bit = 1 << (oracle.n_objects + other_index)
            if other_index != robot_index and int(roadmap.node_cover[start_node]) & bit:
                raise InfeasibleScene(f"robot {robot.name}: parked within {margin:g} m of robot {other.name}; "
                                      "parked robots need that clearance to drive past each other")
        if not roadmap.configuration_space.intersects(room.buffer(-1e-6)) or \
                roadmap.configuration_space.intersection(room).area < 1e-9:
            raise InfeasibleScene(f"robot {robot.name}: cannot pass the {scene.exit.width:g} m exit "
                                  f"(it needs {2 * (robot.radius + margin):.3g} m with the {margin:g} m "
                                  "clearance margin)")
    if scene.objects and not any(oracle.reaches(index) for index in range(len(scene.robots))):
        robot = scene.robots[0]
        standoff = oracle.roadmap(0).standoff
        raise InfeasibleScene(f"robot {robot.name}: reach {robot.reach:g} m is shorter than the "
                              f"{standoff + REACH_ARRIVAL_SLACK:.3g} m a grasp needs (its grasp poses stand "
                              f"{standoff:.3g} m off an object, plus {REACH_ARRIVAL_SLACK:g} m for where it "
                              "stops), and no robot reaches further")
    for object_index, scene_object in enumerate(scene.objects):
        grasps = oracle.roadmap(0).grasps[object_index]
        if not any(grasp.possible for grasp in grasps):
            raise InfeasibleScene(f"object {scene_object.name}: no top grasp fits ("
                                  + "; ".join(grasp.reason for grasp in grasps) + ")")
        if all(oracle.path(i, object_index, 1 << object_index) is None for i in range(len(scene.robots))):
            raise InfeasibleScene(f"object {scene_object.name}: no robot can reach a free grasp pose beside it, "
                                  "even with every other object removed")


def removable_order(oracle: CostOracle, robot_index: int = 0) -> list[int] | None:
    """An order in which one robot can remove every object (greedy peel), or None."""
    present = oracle.all_objects
    order = []
    while present:
        for object_index in range(oracle.n_objects):
            if present >> object_index & 1 and oracle.path(robot_index, object_index, present) is not None:
                order.append(object_index)
                present &= ~(1 << object_index)
                break
        else:
            return None
    return order


def removable(scene: Scene) -> bool:
    """Whether the planners can solve ``scene``: robots fit, and one robot can
    remove every object in some order. Used to filter generated scenes."""
    oracle = CostOracle(scene)
    try:
        check_feasible(oracle)
    except InfeasibleScene:
        return False
    return removable_order(oracle) is not None
