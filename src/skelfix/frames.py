"""Coordinate frames: the one internal convention and every change of frame.

Inside skelfix every position is in metres in a **right-handed, +Y-up** frame. Which one is
named by ``Recording.meta["frame"]``:

- ``CAMERA`` (``"kinect_camera"``): Kinect camera space. Origin at the depth sensor, +X to the
  sensor's own left, +Y up, +Z out of the sensor into the room. A person facing the camera has
  their *left* joints at smaller x. Kinect v1/v2, NTU, UTKinect and MSR Action3D data are already
  in this frame; UI-PRMD Kinect data are brought into it here.
- ``WORLD`` (``"world_y_up"``): a motion-capture room frame with +Y up (BVH files; Vicon data
  rotated here from its Z-up frame). It has no camera; the simulator places one.

Readers call the functions below; nothing else changes frames.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["CAMERA", "WORLD", "uiprmd_kinect_to_camera", "z_up_to_y_up"]

CAMERA = "kinect_camera"
WORLD = "world_y_up"


def uiprmd_kinect_to_camera(xyz_cm: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """UI-PRMD Kinect positions to Kinect camera space.

    Args:
        xyz_cm: ``(..., 3)`` float, centimetres, in UI-PRMD's frame (Y up, the person at negative
            z, facing +z towards the camera, their left at +x).

    Returns:
        ``(..., 3)`` metres in ``CAMERA``: a half turn about Y, ``(x, y, z) -> (-x, y, -z)``.
    """
    flip = np.array([-0.01, 0.01, -0.01])
    out: npt.NDArray[np.float64] = np.asarray(xyz_cm, dtype=np.float64) * flip
    return out


def z_up_to_y_up(xyz: npt.NDArray[np.float64], scale: float = 1.0) -> npt.NDArray[np.float64]:
    """Z-up right-handed coordinates to Y-up right-handed: ``(x, y, z) -> (x, z, -y) * scale``."""
    a = np.asarray(xyz, dtype=np.float64)
    out: npt.NDArray[np.float64] = np.stack([a[..., 0], a[..., 2], -a[..., 1]], axis=-1) * scale
    return out
