"""Grasp planning: base poses beside each side face and a two-finger top grasp.

A robot picks an object by parking beside one of its four side faces (a *base
pose*) and closing a parallel two-finger gripper over it from above. A grasp is
possible when

* some base pose is collision-free (checked with the motion planner's inflated
  obstacles; see :mod:`mrcr_ompl.motion.roadmap`), within reach (the scene's
  reach rule: the distance from the robot centre to the object's rectangle is at most
  radius + reach, and the straight segment from the centre to the rectangle's
  nearest point crosses no wall; see :func:`reach_clears_walls`), and reachable
  from the depot; and
* the open fingers and the palm, lowered around the object, miss every
  neighbouring cuboid *in 3D*: a low neighbour under the palm is fine, a tall one
  beside the finger is not. That check uses python-fcl boxes, because heights
  matter and a planar footprint test would refuse grasps a real gripper makes.

Everything here depends only on the scene, so it is computed once per scene; the
masks say which *other* objects, when present, spoil a grasp. Lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import fcl
import numpy as np

from mrcr_ompl.scene import Scene, SceneObject

ClosingAxis = Literal["width", "length"]

#: How far (m) the reach segment of a base pose that is not well inside the room
#: keeps from the exit gap's end points. The executors pick from within
#: ARRIVAL_TOLERANCE (0.01 m) of the pose; three times that keeps the reach of
#: every such stop clear of the walls.
REACH_WALL_CLEARANCE = 0.03

#: How much reach (m) a robot needs beyond its grasp poses' standoff: the
#: executors pick from within ARRIVAL_TOLERANCE (0.01 m) of the pose.
REACH_ARRIVAL_SLACK = 0.01


def reach_suffices(reach: float, standoff: float) -> bool:
    """Whether a robot of ``reach`` (m) can grasp from base poses ``standoff``
    metres beyond its disc, wherever within the arrival tolerance it stops."""
    return reach >= standoff + REACH_ARRIVAL_SLACK

#: The unit vector along the exit wall and the one into the room, per exit side.
_EXIT_FRAMES = {"south": ((1.0, 0.0), (0.0, 1.0)), "north": ((1.0, 0.0), (0.0, -1.0)),
                "west": ((0.0, 1.0), (1.0, 0.0)), "east": ((0.0, 1.0), (-1.0, 0.0))}


@dataclass(frozen=True)
class GripperModel:
    """A parallel two-finger gripper for a top grasp (youBot-like, in metres).

    Attributes
    ----------
    max_opening
        Largest distance between the inner finger faces.
    clearance
        How far beyond the object each finger opens before closing.
    finger_thickness, finger_width
        Finger size along and across the closing direction.
    finger_depth
        How far below the object's top face the fingertips reach.
    palm_height
        Height of the gripper body above the object's top face that must be clear.
    """

    max_opening: float = 0.20
    clearance: float = 0.01
    finger_thickness: float = 0.02
    finger_width: float = 0.04
    finger_depth: float = 0.04
    palm_height: float = 0.12


@dataclass(frozen=True)
class TopGrasp:
    """One way to close the fingers over an object.

    ``conflicts`` is a bit mask over object indices: the grasp is blocked while any
    of those objects is present. ``possible`` is False when the gripper cannot open
    wide enough or a finger would pass through a wall.
    """

    object_index: int
    closing_axis: ClosingAxis
    possible: bool
    conflicts: int
    reason: str = ""


@dataclass(frozen=True)
class BasePose:
    """A robot position beside a side face: ``xy`` in metres, ``yaw`` facing the
    object (radians), ``face`` 0..3 counter-clockwise from the +length face."""

    object_index: int
    face: int
    xy: tuple[float, float]
    yaw: float


def _box_object(size: tuple[float, float, float], centre: tuple[float, float, float],
                yaw: float) -> fcl.CollisionObject:
    rotation = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    return fcl.CollisionObject(fcl.Box(*size), fcl.Transform(rotation, np.asarray(centre, float)))


def _cuboid(scene_object: SceneObject) -> fcl.CollisionObject:
    return _box_object((scene_object.length, scene_object.width, scene_object.height),
                       (scene_object.x, scene_object.y, scene_object.height / 2), scene_object.yaw)


def _gripper_boxes(scene_object: SceneObject, axis: ClosingAxis,
                   gripper: GripperModel) -> list[tuple[tuple[float, float, float], np.ndarray]]:
    """Finger and palm boxes (size in the object frame, centre in the world) of an
    open gripper lowered over ``scene_object``."""
    span = scene_object.width if axis == "width" else scene_object.length
    along_closing = np.array([-math.sin(scene_object.yaw), math.cos(scene_object.yaw)]) if axis == "width" \
        else np.array([math.cos(scene_object.yaw), math.sin(scene_object.yaw)])
    top = scene_object.height
    finger_bottom = max(0.002, top - gripper.finger_depth)
    finger_top = top + gripper.palm_height
    finger_offset = span / 2 + gripper.clearance + gripper.finger_thickness / 2
    centre = np.array([scene_object.x, scene_object.y])
    boxes = []
    for sign in (-1.0, 1.0):
        xy = centre + sign * finger_offset * along_closing
        size = (gripper.finger_width, gripper.finger_thickness) if axis == "width" \
            else (gripper.finger_thickness, gripper.finger_width)
        boxes.append(((size[0], size[1], finger_top - finger_bottom),
                      np.array([xy[0], xy[1], (finger_bottom + finger_top) / 2])))
    outer_span = span + 2 * (gripper.clearance + gripper.finger_thickness)
    palm_size = (gripper.finger_width, outer_span) if axis == "width" else (outer_span, gripper.finger_width)
    palm_bottom = top + 0.01
    boxes.append(((palm_size[0], palm_size[1], finger_top - palm_bottom),
                  np.array([centre[0], centre[1], (palm_bottom + finger_top) / 2])))
    return boxes


def top_grasps(scene: Scene, gripper: GripperModel = GripperModel()) -> list[list[TopGrasp]]:
    """For each object, its possible top grasps with the neighbours that block them.

    The fingers and palm are fcl boxes in the object's frame; every other object is
    an fcl box of its true height. Opening wider than ``max_opening`` or a finger
    outside the room makes a grasp impossible.
    """
    cuboids = [_cuboid(scene_object) for scene_object in scene.objects]
    request = fcl.CollisionRequest()
    width, height = scene.workspace.width, scene.workspace.height
    grasps: list[list[TopGrasp]] = []
    for index, scene_object in enumerate(scene.objects):
        options = []
        for axis in ("width", "length"):
            span = scene_object.width if axis == "width" else scene_object.length
            possible = span + 2 * gripper.clearance <= gripper.max_opening
            reason = "" if possible else (f"{axis} {span:g} m needs an opening of {span + 2 * gripper.clearance:g} m, "
                                          f"the gripper opens {gripper.max_opening:g} m")
            conflicts = 0
            if possible:
                for size, centre in _gripper_boxes(scene_object, axis, gripper):
                    half_diagonal = math.hypot(size[0], size[1]) / 2
                    if not (half_diagonal <= centre[0] <= width - half_diagonal
                            and half_diagonal <= centre[1] <= height - half_diagonal):
                        # A finger near a wall: test its corners exactly.
                        corners = _footprint_corners(centre[:2], size[:2], scene_object.yaw)
                        if (corners < 0).any() or (corners[:, 0] > width).any() or (corners[:, 1] > height).any():
                            possible = False
                            reason = f"closing across the {axis}, a finger would pass through a wall"
                    box = _box_object(size, tuple(centre), scene_object.yaw)
                    for other_index, cuboid in enumerate(cuboids):
                        if other_index == index or conflicts >> other_index & 1:
                            continue
                        if fcl.collide(box, cuboid, request, fcl.CollisionResult()):
                            conflicts |= 1 << other_index
            options.append(TopGrasp(index, axis, possible, conflicts, reason))
        grasps.append(options)
    return grasps


def _footprint_corners(centre: np.ndarray, size: tuple[float, float], yaw: float) -> np.ndarray:
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) * [size[0] / 2, size[1] / 2]
    rotation = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    return half @ rotation.T + centre


def base_poses(scene_object: SceneObject, object_index: int, standoff: float,
               radius: float, along_fractions: tuple[float, ...] = (0.0, -0.6, 0.6)) -> list[BasePose]:
    """Base poses beside the four side faces of an object.

    The robot centre sits ``radius + standoff`` metres out along each face's outward
    normal, at the face centre and at ``along_fractions`` of the face's half length
    to either side, so its distance to the rectangle is exactly radius + standoff.
    """
    c, s = math.cos(scene_object.yaw), math.sin(scene_object.yaw)
    axis_length = np.array([c, s])
    axis_width = np.array([-s, c])
    half_length, half_width = scene_object.length / 2, scene_object.width / 2
    centre = np.array([scene_object.x, scene_object.y])
    faces = [(axis_length, half_length, axis_width, half_width),
             (axis_width, half_width, -axis_length, half_length),
             (-axis_length, half_length, -axis_width, half_width),
             (-axis_width, half_width, axis_length, half_length)]
    poses = []
    for face, (normal, normal_half, tangent, tangent_half) in enumerate(faces):
        for fraction in along_fractions:
            point = centre + normal * (normal_half + radius + standoff) + tangent * (fraction * tangent_half)
            yaw = math.atan2(-normal[1], -normal[0])
            poses.append(BasePose(object_index, face, (float(point[0]), float(point[1])), yaw))
    return poses


def nearest_footprint_point(point: tuple[float, float], scene_object: SceneObject) -> np.ndarray:
    """The point (m) of the object's footprint nearest to ``point`` (itself when inside)."""
    c, s = math.cos(scene_object.yaw), math.sin(scene_object.yaw)
    dx, dy = point[0] - scene_object.x, point[1] - scene_object.y
    along = min(max(dx * c + dy * s, -scene_object.length / 2), scene_object.length / 2)
    across = min(max(-dx * s + dy * c, -scene_object.width / 2), scene_object.width / 2)
    return np.array([scene_object.x + along * c - across * s, scene_object.y + along * s + across * c])


def _distance_to_segment(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    """Distance (m) from ``point`` to the segment from ``start`` to ``end``."""
    span = end - start
    length_sq = float(span @ span)
    fraction = 0.0 if length_sq == 0.0 else min(max(float((point - start) @ span) / length_sq, 0.0), 1.0)
    return float(np.linalg.norm(point - (start + fraction * span)))


def reach_clears_walls(scene: Scene, xy: tuple[float, float], scene_object: SceneObject,
                       clearance: float = REACH_WALL_CLEARANCE) -> bool:
    """Whether a robot centred at ``xy`` reaches the object without reaching across a wall.

    The reach segment runs from the centre to the footprint's nearest point. The
    room's walls are its four sides except the exit gap, so a centre at least
    ``clearance`` metres inside the room (from every wall) reaches freely. A
    centre in the gap or out in the depot (less than ``clearance`` inside the
    exit wall's line, or beyond it) must reach in through the gap: its segment
    meets that line inside the gap (or starts there) and keeps ``clearance`` from
    both gap ends, so that a robot stopping up to ``clearance / 3`` away from
    ``xy`` still reaches through the open gap. Any other centre is refused.

    Parameters
    ----------
    scene
        The scene whose room and exit gap bound the reach.
    xy
        The robot centre, in metres.
    scene_object
        The object to grasp.
    clearance
        Margin in metres, see above.
    """
    along_axis, inward_axis = (np.array(axis) for axis in _EXIT_FRAMES[scene.exit.side])
    gap_start, gap_end = (np.array(end, float) for end in scene.exit_segment())
    width, height = scene.workspace.width, scene.workspace.height
    room_depth = height if scene.exit.side in ("south", "north") else width
    wall_length = width if scene.exit.side in ("south", "north") else height
    centre = np.array(xy, float)
    target = np.clip(nearest_footprint_point(xy, scene_object), (0.0, 0.0), (width, height))
    # Coordinates along the exit wall (from its low end) and into the room (from the wall).
    origin = gap_start - along_axis * float(gap_start @ along_axis)
    centre_along, centre_in = float((centre - origin) @ along_axis), float((centre - origin) @ inward_axis)
    target_along, target_in = float((target - origin) @ along_axis), float((target - origin) @ inward_axis)
    if clearance <= centre_in <= room_depth - clearance and clearance <= centre_along <= wall_length - clearance:
        return True
    if centre_in < 0.0:
        # Out in the depot: where the segment meets the exit wall's line (the target is in the room).
        crossing = centre_along + (target_along - centre_along) * (-centre_in) / (target_in - centre_in)
    elif centre_in < clearance:
        # In the gap, on the exit wall's line or just inside it.
        crossing = centre_along
    else:
        # Near another wall (no robot disc fits there) or beyond it.
        return False
    gap_low, gap_high = float(gap_start @ along_axis), float(gap_end @ along_axis)
    return (gap_low < crossing < gap_high
            and _distance_to_segment(gap_start, centre, target) >= clearance
            and _distance_to_segment(gap_end, centre, target) >= clearance)


def grasp_base_poses(scene: Scene, object_index: int, standoff: float, radius: float) -> list[BasePose]:
    """The base poses beside the object's faces (:func:`base_poses`) from which its
    reach crosses no wall (:func:`reach_clears_walls`); metres."""
    scene_object = scene.objects[object_index]
    return [pose for pose in base_poses(scene_object, object_index, standoff, radius)
            if reach_clears_walls(scene, pose.xy, scene_object)]
