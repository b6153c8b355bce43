"""The Azure Kinect / Orbbec Femto bridge: runs on the PC with the sensor (the Body Tracking SDK
and ``pykinect_azure``; Orbbec's Femto cameras through Orbbec's K4A wrapper, the same API) and
sends its bodies to ``skelfix serve --listen udp://HOST:PORT`` on any machine.

``skelfix send --from azure --to udp://HOST:PORT``. The Body Tracking SDK gives per body a
``k4abt_skeleton_t``: 32 joints (``K4ABT_JOINT_PELVIS`` = 0 … ``EAR_RIGHT`` = 31), each with
``position.xyz`` in **millimetres** in the depth camera's frame (+x right, +y down, +z forward,
as OpenCV) and a ``confidence_level`` (NONE 0, LOW 1: occluded and predicted, MEDIUM 2: the
highest the SDK gives, HIGH 3: reserved). :func:`from_skeletons` turns them into Kinect v2
joints in Kinect camera space (metres, ``(−x, −y, z)``; the 32 joints mapped as in
:mod:`skelfix.model.mapping`); confidence NONE → NotTracked, LOW → Inferred, MEDIUM and HIGH →
Tracked. The sensor's gravity: its accelerometer sample (m/s², specific force, so pointing up at
rest), turned into the depth camera's frame by the calibration's accel→depth extrinsic rotation
(:func:`up_from_accelerometer`), is sent as ``up``; the floor's height is fitted from the feet.

Not run on hardware here (no sensor): the conversion is tested on skeletons built in the SDK's
own ctypes layout (``tests/test_bridges.py``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Generator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...errors import CameraError, ConfigError
from ...model.mapping import to_kinect_v2
from ...model.recording import Body, Recording, State
from ...model.skeleton import AZURE_KINECT
from ..mediapipe_pose import TO_KINECT

if TYPE_CHECKING:
    from .send import BridgeFrame

__all__ = ["CONFIDENCE_STATES", "from_skeletons", "run_bridge", "up_from_accelerometer"]

log = logging.getLogger("skelfix.azure")
N_JOINTS = 32
#: k4abt_joint_confidence_level_t → Kinect tracking state
CONFIDENCE_STATES = {0: State.NOT_TRACKED, 1: State.INFERRED, 2: State.TRACKED, 3: State.TRACKED}


def from_skeletons(
    skeletons: Sequence[Any], ids: Sequence[int]
) -> dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]]:
    """``{body id: ((25, 3) m, (25,) states)}`` in Kinect camera space from Body Tracking
    skeletons (``k4abt_skeleton_t`` or the same layout: ``joints[j].position.xyz.x`` mm,
    ``joints[j].confidence_level``)."""
    if len(skeletons) != len(ids):
        raise ConfigError(f"{len(skeletons)} skeletons but {len(ids)} ids")
    if not skeletons:
        return {}
    n = len(skeletons)
    pos = np.full((n, N_JOINTS, 3), np.nan)
    states = np.zeros((n, N_JOINTS), dtype=np.int8)
    for b, sk in enumerate(skeletons):
        for j in range(N_JOINTS):
            joint = sk.joints[j]
            level = int(joint.confidence_level)
            if level not in CONFIDENCE_STATES:
                raise ConfigError(f"joint {AZURE_KINECT.joints[j]}: unknown confidence {level}")
            states[b, j] = CONFIDENCE_STATES[level]
            if states[b, j] != State.NOT_TRACKED:
                xyz = joint.position.xyz
                pos[b, j] = (xyz.x, xyz.y, xyz.z)
    pos = pos / 1000.0 * TO_KINECT
    out: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]] = {}
    for b, bid in enumerate(ids):
        body = Body(str(int(bid)), pos[b][None], states[b][None], np.ones(1, dtype=bool))
        rec = Recording(np.zeros(1), AZURE_KINECT, [body], {})
        mapped = to_kinect_v2(rec).bodies[0]
        out[body.id] = (mapped.positions[0], mapped.states[0])
    return out


def up_from_accelerometer(
    acc: Sequence[float], accel_to_depth: Sequence[float]
) -> tuple[float, float, float] | None:
    """The up direction in Kinect camera space from one accelerometer sample (m/s², the
    sensor's own frame) and the calibration's accel→depth rotation (9 numbers, row-major);
    ``None`` while the sensor is being moved (not about 1 g)."""
    a = np.asarray(acc, dtype=np.float64)
    r = np.asarray(accel_to_depth, dtype=np.float64).reshape(3, 3)
    g = float(np.linalg.norm(a))
    if not np.isfinite(g) or abs(g - 9.81) > 1.0:
        return None
    up = (r @ a) / g * TO_KINECT
    return (float(up[0]), float(up[1]), float(up[2]))


def run_bridge(to: str, *, seconds: float | None = None) -> int:
    """Send every body frame of the local Azure Kinect (or Orbbec Femto) to ``to``
    (``udp://HOST:PORT``) until Ctrl-C (or ``seconds``); returns the messages sent."""
    from .send import bridge

    try:
        import pykinect_azure as pykinect
        from pykinect_azure.k4abt import _k4abt
    except ImportError as e:
        raise CameraError(
            "the Azure Kinect bridge needs the Azure Kinect Sensor and Body Tracking SDKs and "
            f"pip install pykinect_azure: {e}"
        ) from None
    pykinect.initialize_libraries(track_body=True)
    config = pykinect.default_configuration
    config.color_resolution = pykinect.K4A_COLOR_RESOLUTION_OFF
    config.depth_mode = pykinect.K4A_DEPTH_MODE_NFOV_UNBINNED
    device = pykinect.start_device(config=config)
    tracker = pykinect.start_body_tracker()
    rotation = None
    try:
        calib = device.get_calibration(config.depth_mode, config.color_resolution)
        ext = calib._handle.extrinsics[pykinect.K4A_CALIBRATION_TYPE_ACCEL]
        rotation = list(ext[pykinect.K4A_CALIBRATION_TYPE_DEPTH].rotation)
    except Exception as e:  # an SDK without the IMU calibration: the floor is fitted instead
        log.warning("no accelerometer calibration (%s): the floor comes from the feet only", e)

    def frames() -> Generator[BridgeFrame, None, None]:
        start = time.monotonic()
        while seconds is None or time.monotonic() - start < seconds:
            device.update()
            frame = tracker.update()
            n = frame.get_num_bodies()
            t = _k4abt.k4abt_frame_get_device_timestamp_usec(frame.handle()) / 1e6
            bodies = from_skeletons(
                [frame.get_body_skeleton(i) for i in range(n)],
                [frame.get_body_id(i) for i in range(n)],
            )
            up = None
            if rotation is not None:
                up = up_from_accelerometer(device.update_imu().get_acc(), rotation)
            yield t, bodies, None, up

    return bridge(to, frames(), "azure")
