"""The Kinect v2 and Azure Kinect bridges' conversions, on frames built in each SDK's own ctypes
layout (Kinect.h / PyKinect2's ``_Joint``; k4abttypes.h / pykinect_azure's
``k4abt_skeleton_t``): joint enum order, units, axes and states. The SDKs cannot run here."""

from __future__ import annotations

import ctypes
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import skelfix
from skelfix.model.recording import State
from skelfix.model.skeleton import KINECT_V2
from skelfix.sources.bridges import azure, kinect2
from skelfix.sources.bridges.send import ingest_message
from skelfix.sources.ingest_schema import parse_ingest

J = KINECT_V2.index


# -- Kinect SDK 2.0 (Kinect.h), as PyKinect2 declares it -------------------------------------
class CameraSpacePoint(ctypes.Structure):
    _fields_ = [("x", ctypes.c_float), ("y", ctypes.c_float), ("z", ctypes.c_float)]


class Joint(ctypes.Structure):
    _fields_ = [("JointType", ctypes.c_int), ("Position", CameraSpacePoint),
                ("TrackingState", ctypes.c_int)]  # fmt: skip


class Vector4(ctypes.Structure):
    _fields_ = [(n, ctypes.c_float) for n in "xyzw"]


def _kinect_body(rows: list[tuple[float, float, float, int]], tracking_id: int) -> Any:
    joints = (Joint * 25)()
    for k, (x, y, z, st) in enumerate(rows):
        joints[k] = Joint(k, CameraSpacePoint(x, y, z), st)
    return SimpleNamespace(is_tracked=True, tracking_id=tracking_id, joints=joints)


def _ntu_first_frame(path: Path) -> tuple[int, list[tuple[float, float, float, int]]]:
    """The first body of the first frame, read the way the official NTU reader lays it out:
    frame count; body count; body info (id first); joint count; per joint x y z depthX depthY
    colorX colorY orientation(w x y z) trackingState."""
    lines = path.read_text().split("\n")
    body_id = int(lines[2].split()[0])
    n = int(lines[3])
    rows = []
    for line in lines[4 : 4 + n]:
        v = line.split()
        rows.append((float(v[0]), float(v[1]), float(v[2]), int(v[11])))
    return body_id, rows


def test_kinect2_frame_in_sdk_layout_matches_the_ntu_reader(shared_data: Path) -> None:
    # NTU RGB+D files hold the Kinect v2 SDK's joints in its JointType order.
    path = shared_data / "ntu_rgbd_levelca" / "S001C001P001R001A011.skeleton"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    body_id, rows = _ntu_first_frame(path)
    frame = SimpleNamespace(
        bodies=[None, _kinect_body(rows, body_id), SimpleNamespace(is_tracked=False)],
        floor_clip_plane=Vector4(0.0, 0.97, -0.24, 0.95),
        relative_time=123_456_789,
    )
    t, bodies, floor = kinect2.from_body_frame(frame)
    assert t == pytest.approx(12.3456789)
    assert list(bodies) == [str(body_id)]
    pos, states = bodies[str(body_id)]
    rec = skelfix.read(path)  # the project's NTU reader, in skelfix's joint order
    ref = rec.bodies[0]
    np.testing.assert_allclose(pos, ref.positions[0], atol=1e-6)  # float32 in the SDK
    np.testing.assert_array_equal(states, ref.states[0])
    assert floor == pytest.approx((0.0, 0.97, -0.24, 0.95), abs=1e-6)


def test_kinect2_states_units_and_an_unseen_floor() -> None:
    rows = [(0.01 * k, 0.5 - 0.02 * k, 2.0 + 0.001 * k, 2) for k in range(25)]
    rows[7] = (9.0, 9.0, 9.0, 0)  # HandLeft NotTracked: the SDK's coordinates mean nothing
    rows[15] = (rows[15][0], rows[15][1], rows[15][2], 1)  # FootLeft Inferred
    frame = SimpleNamespace(bodies=[_kinect_body(rows, 72057594037927936)],
                            floor_clip_plane=Vector4(0, 0, 0, 0), relative_time=0)  # fmt: skip
    t, bodies, floor = kinect2.from_body_frame(frame)
    pos, states = bodies["72057594037927936"]
    assert floor is None  # all zero: the SDK has not seen the floor
    assert states[J("HandLeft")] == State.NOT_TRACKED
    assert np.isnan(pos[J("HandLeft")]).all()
    assert states[J("FootLeft")] == State.INFERRED
    # JointType 20 is SpineShoulder, 24 ThumbRight (Kinect.h's enum, not alphabetical).
    np.testing.assert_allclose(pos[J("SpineShoulder")], rows[20][:3], atol=1e-6)
    np.testing.assert_allclose(pos[J("ThumbRight")], rows[24][:3], atol=1e-6)
    # The bridge's message is one the live service takes, as it was.
    msg = parse_ingest(ingest_message(t, bodies, floor=floor))
    np.testing.assert_allclose(msg.bodies["72057594037927936"][0], pos, atol=1e-6)
    np.testing.assert_array_equal(msg.bodies["72057594037927936"][1], states)
    bad = [(0.0, 0.0, 2.0, 2)] * 24 + [(0.0, 0.0, 2.0, 5)]
    frame = SimpleNamespace(bodies=[_kinect_body(bad, 1)], floor_clip_plane=None,
                            relative_time=0)  # fmt: skip
    with pytest.raises(ValueError, match="unknown TrackingState 5"):
        kinect2.from_body_frame(frame)


# -- Azure Kinect Body Tracking SDK (k4abttypes.h), as pykinect_azure declares it -------------
class _Xyz(ctypes.Structure):
    _fields_ = [("x", ctypes.c_float), ("y", ctypes.c_float), ("z", ctypes.c_float)]


class Float3(ctypes.Union):
    _fields_ = [("xyz", _Xyz), ("v", ctypes.c_float * 3)]


class _Wxyz(ctypes.Structure):
    _fields_ = [(n, ctypes.c_float) for n in "wxyz"]


class Quaternion(ctypes.Union):
    _fields_ = [("wxyz", _Wxyz), ("v", ctypes.c_float * 4)]


class K4abtJoint(ctypes.Structure):
    _fields_ = [("position", Float3), ("orientation", Quaternion),
                ("confidence_level", ctypes.c_int)]  # fmt: skip


class K4abtSkeleton(ctypes.Structure):
    _fields_ = [("joints", K4abtJoint * 32)]


def _skeleton(mm: np.ndarray[Any, Any], levels: list[int]) -> K4abtSkeleton:
    sk = K4abtSkeleton()
    for j in range(32):
        sk.joints[j].position.v[:] = [float(v) for v in mm[j]]
        sk.joints[j].confidence_level = levels[j]
    return sk


def test_azure_skeleton_in_sdk_layout() -> None:
    assert ctypes.sizeof(K4abtJoint) == 32
    assert ctypes.sizeof(K4abtSkeleton) == 1024
    rng = np.random.default_rng(5)
    # Depth-camera millimetres, OpenCV axes: a body 2.5 m away, its head up (−y).
    mm = np.column_stack([rng.uniform(-300, 300, 32), rng.uniform(-800, 800, 32),
                          rng.uniform(2300, 2700, 32)])  # fmt: skip
    levels = [2] * 32
    levels[7] = 1  # WRIST_LEFT: LOW (occluded, predicted)
    levels[14] = 0  # WRIST_RIGHT: NONE
    levels[26] = 3  # HEAD: HIGH (reserved, taken as tracked)
    bodies = azure.from_skeletons([_skeleton(mm, levels)], [7])
    pos, states = bodies["7"]

    def kinect(j: int) -> np.ndarray[Any, Any]:
        metres: np.ndarray[Any, Any] = np.array([-mm[j, 0], -mm[j, 1], mm[j, 2]]) / 1000.0
        return metres

    # K4ABT_JOINT_PELVIS 0 → SpineBase, SHOULDER_LEFT 5, KNEE_RIGHT 23, HEAD 26 (the SDK's enum).
    for name, k in (("SpineBase", 0), ("ShoulderLeft", 5), ("KneeRight", 23), ("Head", 26)):
        np.testing.assert_allclose(pos[J(name)], kinect(k), atol=1e-5)
    assert states[J("WristLeft")] == State.INFERRED
    assert states[J("WristRight")] == State.NOT_TRACKED
    assert np.isnan(pos[J("WristRight")]).all()
    assert states[J("Head")] == State.TRACKED
    assert states[J("SpineBase")] == State.TRACKED
    with pytest.raises(ValueError, match="unknown confidence 4"):
        azure.from_skeletons([_skeleton(mm, [4] + [2] * 31)], [1])


def test_azure_gravity_is_the_cameras_up() -> None:
    # A level camera: at rest the accelerometer's specific force points up, −y in the depth
    # camera's frame; with an identity accel→depth rotation that is Kinect +Y.
    up = azure.up_from_accelerometer([0.0, -9.81, 0.0], [1, 0, 0, 0, 1, 0, 0, 0, 1])
    assert up == pytest.approx((0.0, 1.0, 0.0))
    # A sensor frame turned 90° about x from the depth camera's: the same gravity read on z.
    rot = [1, 0, 0, 0, 0, 1, 0, -1, 0]  # depth = R · accel
    up = azure.up_from_accelerometer([0.0, 0.0, -9.81], rot)
    assert up == pytest.approx((0.0, 1.0, 0.0))
    assert azure.up_from_accelerometer([0.0, -15.0, 0.0], rot) is None  # being moved
    # The live service takes it as the floor's normal.
    msg = parse_ingest(ingest_message(0.0, {}, up=(0.0, 0.9, -0.1)))
    assert msg.up == pytest.approx((0.0, 0.9, -0.1))


def test_the_bridge_loop_sends_each_frame_with_a_body_and_releases_the_camera() -> None:
    import socket

    from skelfix.sources.bridges.send import bridge

    released: list[bool] = []
    pos = np.zeros((25, 3)) + [0.0, 0.0, 2.0]
    states = np.full(25, 2, dtype=np.int8)

    def frames() -> Any:
        try:
            yield 1.0, {"7": (pos, states)}, (0.0, 1.0, 0.0, 1.2), None
            yield 1.1, {}, None, None  # nobody in view: nothing sent
            yield 1.2, {"7": (pos, states)}, None, (0.0, 0.9, -0.1)
        finally:
            released.append(True)

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx:
        rx.bind(("127.0.0.1", 0))
        rx.settimeout(5)
        port = rx.getsockname()[1]
        assert bridge(f"udp://127.0.0.1:{port}", frames(), "test") == 2
        got = [parse_ingest(rx.recv(65536)) for _ in range(2)]
    assert released == [True]
    assert [m.t for m in got] == [1.0, 1.2]
    assert got[0].floor == pytest.approx((0.0, 1.0, 0.0, 1.2))
    assert got[1].up == pytest.approx((0.0, 0.9, -0.1))
    with pytest.raises(ValueError, match="a camera bridge sends over UDP"):
        bridge("ws://127.0.0.1:1/ingest", frames(), "test")
