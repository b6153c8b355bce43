"""What a depth camera cannot see: body parts as capsules, and the joints behind them along each
joint's ray from the camera (the simulated Kinect's self-occlusion and occlusion by others).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..model.skeleton import KINECT_V2

FloatArray = npt.NDArray[np.float64]
_J = KINECT_V2.index
_N = KINECT_V2.n_joints


# Capsules (parent joint, child joint, radius m): the body's volumes for occlusion.
_CAPSULES = [
    ("SpineBase", "SpineShoulder", 0.14), ("SpineShoulder", "Neck", 0.06), ("Head", "Head", 0.1),
    ("ShoulderLeft", "ElbowLeft", 0.05), ("ElbowLeft", "WristLeft", 0.04),
    ("ShoulderRight", "ElbowRight", 0.05), ("ElbowRight", "WristRight", 0.04),
    ("HipLeft", "KneeLeft", 0.08), ("KneeLeft", "AnkleLeft", 0.06),
    ("HipRight", "KneeRight", 0.08), ("KneeRight", "AnkleRight", 0.06),
]  # fmt: skip


def _capsule_hits(ray: FloatArray, dist_j: FloatArray, a: FloatArray, b: FloatArray,
                  radius: float, margin: float) -> npt.NDArray[np.bool_]:  # fmt: skip
    """``(T, J)``: the ray to each joint (unit ``ray`` ``(T, J, 3)``, length ``dist_j``) passes
    within ``radius`` of the segment ``a``–``b`` ``(T, 3)`` in front of the joint."""
    ab = b - a
    ab_len2 = np.maximum(np.sum(ab * ab, -1), 1e-12)
    # Closest points between each ray (s·r, s in [0, dist]) and the segment a + u·ab.
    d1 = np.einsum("tji,ti->tj", ray, ab)
    d2 = np.einsum("tji,ti->tj", ray, a)
    ab_a = np.sum(ab * a, -1)[:, None]
    denom = ab_len2[:, None] - d1 * d1
    u = np.where(denom > 1e-9, (d1 * d2 - ab_a) / np.maximum(denom, 1e-9), 0.0)
    u = np.clip(u, 0.0, 1.0)
    seg = a[:, None, :] + u[..., None] * ab[:, None, :]
    s = np.clip(np.einsum("tji,tji->tj", ray, seg), 0.0, dist_j)
    gap = np.linalg.norm(s[..., None] * ray - seg, axis=-1)
    with np.errstate(invalid="ignore"):
        return np.asarray((gap < radius) & (s < dist_j - margin - radius * 0.5))


def _rays(cam: FloatArray) -> tuple[FloatArray, FloatArray]:
    dist_j = np.linalg.norm(cam, axis=-1)  # (T, J)
    return cam / dist_j[..., None], dist_j


def occluded(cam: FloatArray, margin: float) -> npt.NDArray[np.bool_]:
    """``(T, J)``: the line of sight from the camera (origin) to the joint crosses a capsule of
    its own body."""
    occ = np.zeros((cam.shape[0], _N), dtype=bool)
    ray, dist_j = _rays(cam)
    for a_name, b_name, radius in _CAPSULES:
        own = {_J(a_name), _J(b_name)}
        hit = _capsule_hits(ray, dist_j, cam[:, _J(a_name)], cam[:, _J(b_name)], radius, margin)
        for j in own:
            hit[:, j] = False
        # A joint is not hidden by the capsule of the bone it ends or starts.
        for j in range(_N):
            p = KINECT_V2.parents[j]
            if p in own or any(KINECT_V2.parents[k] == j for k in own):
                hit[:, j] = False
        occ |= hit
    return occ


def occluded_by(cam: FloatArray, other: FloatArray, margin: float) -> npt.NDArray[np.bool_]:
    """``(T, J)``: the line of sight to each joint of ``cam`` crosses a capsule of another
    body ``other`` ``(T, J, 3)`` (camera space)."""
    occ = np.zeros((cam.shape[0], _N), dtype=bool)
    ray, dist_j = _rays(cam)
    for a_name, b_name, radius in _CAPSULES:
        occ |= _capsule_hits(ray, dist_j, other[:, _J(a_name)], other[:, _J(b_name)], radius,
                             margin)  # fmt: skip
    return occ
