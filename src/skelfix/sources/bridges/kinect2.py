"""The Kinect v2 bridge: runs on the Windows PC with the sensor (Kinect SDK 2.0 and PyKinect2)
and sends its bodies to ``skelfix serve --listen udp://HOST:PORT`` on any machine.

``skelfix send --from kinect2 --to udp://HOST:PORT``. PyKinect2's body frame
(``PyKinectRuntime.get_last_body_frame()``) has ``bodies`` (six slots, each with
``is_tracked``, ``tracking_id`` and ``joints``: 25 ``_Joint`` structures indexed by the SDK's
``JointType``, ``Position.x/y/z`` in metres in Kinect camera space, ``TrackingState`` 0
NotTracked, 1 Inferred, 2 Tracked), ``floor_clip_plane`` (``_Vector4`` x, y, z, w: the floor's
unit up normal and the camera's height, all zero when the SDK has not seen the floor) and
``relative_time`` (a TIMESPAN: 100 ns ticks). :func:`from_body_frame` turns one such frame into
skelfix's ingest frame; it reads fields by name, so it works on PyKinect2's own objects and on
any object of the same layout.

Not run on hardware here (no sensor, no Windows): the conversion is tested on frames built in
the SDK's own ctypes layout (``tests/test_bridges.py``).
"""

from __future__ import annotations

import time
from collections.abc import Generator
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...errors import CameraError, RecordingError
from ...model.recording import State
from ...model.skeleton import KINECT_V2

if TYPE_CHECKING:
    from .send import BridgeFrame

__all__ = ["JOINT_TYPES", "from_body_frame", "run_bridge"]


#: the SDK's JointType enum, in its order (Kinect.h: JointType_SpineBase = 0 … ThumbRight = 24)
JOINT_TYPES = (
    "SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft",
    "HandLeft", "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft", "KneeLeft",
    "AnkleLeft", "FootLeft", "HipRight", "KneeRight", "AnkleRight", "FootRight",
    "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip
_TO_SKELFIX = np.array([KINECT_V2.index(n) for n in JOINT_TYPES])
#: TIMESPAN ticks per second
TICKS_PER_S = 10_000_000


def from_body_frame(
    frame: Any,
) -> tuple[
    float,
    dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]],
    tuple[float, float, float, float] | None,
]:
    """``(t s, {tracking id: ((25, 3) m, (25,) states)}, floor plane or None)`` of one
    PyKinect2 body frame; joints in skelfix's Kinect v2 order, NotTracked ones NaN."""
    t = float(frame.relative_time) / TICKS_PER_S
    bodies: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]] = {}
    for body in frame.bodies if frame.bodies is not None else ():
        if body is None or not body.is_tracked:
            continue
        pos = np.full((KINECT_V2.n_joints, 3), np.nan)
        states = np.zeros(KINECT_V2.n_joints, dtype=np.int8)
        for k, j in enumerate(_TO_SKELFIX):
            joint = body.joints[k]
            state = int(joint.TrackingState)
            if state not in (State.NOT_TRACKED, State.INFERRED, State.TRACKED):
                raise RecordingError(f"joint {JOINT_TYPES[k]}: unknown TrackingState {state}")
            states[j] = state
            if state != State.NOT_TRACKED:
                p = joint.Position
                pos[j] = (p.x, p.y, p.z)
        bodies[str(int(body.tracking_id))] = (pos, states)
    plane = frame.floor_clip_plane
    floor = None
    if plane is not None:
        v = (float(plane.x), float(plane.y), float(plane.z), float(plane.w))
        if any(v[:3]) and all(np.isfinite(v)):
            floor = v
    return t, bodies, floor


def run_bridge(to: str, *, seconds: float | None = None) -> int:
    """Send every new body frame of the local Kinect v2 to ``to`` (``udp://HOST:PORT``) until
    Ctrl-C (or ``seconds``); returns the number of messages sent."""
    from .send import bridge

    try:
        from pykinect2 import PyKinectRuntime, PyKinectV2
    except ImportError as e:
        raise CameraError(
            "the Kinect v2 bridge runs on Windows with the Kinect SDK 2.0 and "
            f"pip install pykinect2: {e}"
        ) from None

    def frames() -> Generator[BridgeFrame, None, None]:
        kinect = PyKinectRuntime.PyKinectRuntime(PyKinectV2.FrameSourceTypes_Body)
        last_t, start = None, time.monotonic()
        try:
            while seconds is None or time.monotonic() - start < seconds:
                if not kinect.has_new_body_frame():
                    time.sleep(0.002)
                    continue
                t, bodies, floor = from_body_frame(kinect.get_last_body_frame())
                if t != last_t:
                    last_t = t
                    yield t, bodies, floor, None
        finally:
            kinect.close()

    return bridge(to, frames(), "kinect2")
