"""Coordinate frames: the one internal convention and every change of frame.

Inside skelfix every position is in metres in a **right-handed, +Y-up** frame. Which one is
named by ``Recording.meta["frame"]``:

- ``CAMERA`` (``"kinect_camera"``): Kinect camera space. Origin at the depth sensor, +X to the
  sensor's own left, +Y up, +Z out of the sensor into the room. A person facing the camera has
  their *left* joints at smaller x. Kinect v1/v2, NTU, UTKinect and MSR Action3D data are already
  in this frame; UI-PRMD Kinect data are brought into it here.
- ``WORLD`` (``"world_y_up"``): a motion-capture room frame with +Y up (BVH files; Vicon data
  rotated here from its Z-up frame). It has no camera; the simulator places one.
- ``ROOM`` (``"room_y_up"``): the live room frame (:mod:`skelfix.scene.room`): the floor at y = 0,
  +Y up (against gravity), the camera at ``(0, height, 0)`` looking along +Z with its tilt
  removed. A person facing the camera faces −Z and has their left at −X.

Engines have frames of their own; :data:`ENGINE_FRAMES` states each once, as the matrix ``C``
taking room-frame positions into the engine's world (``p' = C·p``; rotations ``R' = C·R·Cᵀ``):

- ``unity`` (VMC, VRChat OSC, VMT): left-handed, +Y up, +Z forward; a humanoid in its rest
  pose faces +Z with its left at −X. ``C = diag(1, 1, −1)``: the person facing the camera
  (−Z here) faces +Z there and keeps their left at −X; the reflection is what turns our
  right-handed frame into Unity's left-handed one, so a Unity quaternion is the usual
  quaternion of ``C·R·C``.
- ``threejs`` (the browser viewer, WebXR): right-handed, +Y up, metres: the room frame itself.

Readers call the functions below; nothing else changes frames.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

__all__ = [
    "CAMERA",
    "ENGINE_FRAMES",
    "ROOM",
    "WORLD",
    "engine_positions",
    "engine_rotations",
    "uiprmd_kinect_to_camera",
    "z_up_to_y_up",
]

CAMERA = "kinect_camera"
WORLD = "world_y_up"
ROOM = "room_y_up"

#: room frame → engine world frame, ``p' = C·p`` (see the module docstring)
ENGINE_FRAMES: dict[str, npt.NDArray[np.float64]] = {
    "unity": np.diag([1.0, 1.0, -1.0]),
    "threejs": np.eye(3),
}


def _engine(name: str) -> npt.NDArray[np.float64]:
    try:
        return ENGINE_FRAMES[name]
    except KeyError:
        raise ConfigError(
            f"unknown engine frame {name!r}; known: {', '.join(ENGINE_FRAMES)}"
        ) from None


def engine_positions(name: str, positions: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Room-frame positions ``(..., 3)`` m in engine ``name``'s world frame."""
    c = _engine(name)
    out: npt.NDArray[np.float64] = np.asarray(positions, dtype=np.float64) @ c.T
    return out


def engine_rotations(name: str, rotations: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Room-frame rotation matrices ``(..., 3, 3)`` in engine ``name``'s frame (``C·R·Cᵀ``)."""
    c = _engine(name)
    out: npt.NDArray[np.float64] = c @ np.asarray(rotations, dtype=np.float64) @ c.T
    return out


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
