"""The oracle cache's row decoders refuse what their encoders never write
(mrcr_ompl.oracle.cache)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrcr_ompl.grasp import BasePose, TopGrasp
from mrcr_ompl.motion.roadmap import RoadmapPath
from mrcr_ompl.oracle.cache import decode_drive, decode_path, encode_drive, encode_path
from mrcr_ompl.timing import TimedPath, read_only_array

# -- the decoders on their own -----------------------------------------------------


def a_path() -> RoadmapPath:
    return RoadmapPath(0, 3, (1, 2), read_only_array(np.array([[0.0, 0.0], [1.0, 1.0]])), math.sqrt(2), 6,
                       BasePose(3, 1, (1.0, 1.0), 0.5), TopGrasp(3, "width", True, 4, ""))


def a_drive() -> TimedPath:
    return TimedPath(read_only_array(np.array([0.0, 0.5, 1.0])), read_only_array(np.zeros((3, 2))), 1.0, "ruckig")


def test_decoders_read_back_what_the_encoders_wrote() -> None:
    path = decode_path(encode_path(a_path()))
    assert path is not None and path.nodes == (1, 2) and path.conflicts == 6 and path.grasp.conflicts == 4
    assert np.array_equal(path.waypoints, a_path().waypoints) and path.base_pose == a_path().base_pose
    drive = decode_drive(encode_drive(a_drive()))
    assert np.array_equal(drive.t, a_drive().t) and drive.duration == 1.0 and drive.method == "ruckig"


@pytest.mark.parametrize("blob", [
    b"[0,3,[1,2],[[0.0,0.0],[1.0,NaN]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],Infinity,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],-1.0,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[\"1.0\",1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0,0.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,6,[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"-6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,7,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"diagonal\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",1,\"4\",\"\"]]",
    b"[0,3,[true,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5],[3,\"width\",true,\"4\",\"\"]]",
    b"[0,3,[1,2],[[0.0,0.0],[1.0,1.0]],1.4,\"6\",[3,1,[1.0,1.0],0.5]]",
    b"{\"robot\":0}", b"\xff\xfe", b"[" * 100_000,
], ids=["nan-waypoint", "infinite-length", "negative-length", "string-coordinate", "3d-waypoint", "number-mask",
        "negative-mask", "face-7", "unknown-axis", "int-for-bool", "bool-for-node", "missing-grasp", "object",
        "not-utf8", "deep-nesting"])
def test_decode_path_refuses_wrong_types_shapes_and_nan(blob: bytes) -> None:
    with pytest.raises(ValueError):
        decode_path(blob)


def test_decode_drive_refuses_wrong_counts_and_nan() -> None:
    good = encode_drive(a_drive())
    header, samples = good.split(b"\n", 1)
    nan = np.frombuffer(samples, "<f8").copy()
    nan[4] = np.nan
    for blob in [header + b"\n" + samples[:-8], header + b"\n" + samples + b"\0", header + b"\n" + nan.tobytes(),
                 b'["warp",1.0,3]\n' + samples, b'["ruckig",NaN,3]\n' + samples, b'["ruckig",1.0,0]\n',
                 b'["ruckig",2.0,3]\n' + samples, samples]:
        with pytest.raises(ValueError):
            decode_drive(blob)
