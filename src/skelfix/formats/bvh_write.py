"""Writing BVH: Kinect v2 skeletons with real joint rotations, loadable in Blender at scale.

The hierarchy is the Kinect v2 tree rooted at SpineBase; every joint's ``OFFSET`` is its T-pose
offset scaled to the recording's mean bone lengths, in **metres** (Blender's BVH import at scale
1.0 then gives real size; +Y up, the performer facing −Z). Every joint has six channels,
``Xposition Yposition Zposition Zrotation Xrotation Yrotation``: the rotation is the joint's
bone rotation from :mod:`skelfix.sinks.avatar` (leaf joints and joints without an avatar bone turn
with their parent), and the position channels carry each frame's exact local offset, so a
reader reproduces the joint positions (to the written precision, 1 µm) while an animator sees
a rotation-driven rig. Leaves end in an ``End Site`` at zero offset.

One body is written (the first, or the one chosen with ``--body``); frames follow the
recording's (``Frame Time`` is the median frame interval). A joint without a position holds
its last one (counted and logged): BVH has no way to say "missing".
"""

from __future__ import annotations

import logging
from typing import TextIO

import numpy as np
import numpy.typing as npt

from ..errors import FormatError
from ..recording import Recording
from ..sinks.avatar import BONES, bone_rotations, t_pose
from ..skeleton import KINECT_V2
from ._text import require_topology

__all__ = ["write_bvh"]

log = logging.getLogger(__name__)
_JOINT_BONE = {
    b.joint: k
    for k, b in enumerate(BONES)
    if not (b.name.endswith("Shoulder") and b.joint == "SpineShoulder")
}


def _fill(pos: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], int]:
    out = pos.copy()
    held = 0
    for f in range(out.shape[0]):
        bad = ~np.isfinite(out[f]).all(axis=-1)
        if bad.any():
            held += int(bad.sum())
            if f == 0:
                raise FormatError(
                    "BVH needs every joint in the first frame",
                    expected="25 joints with positions",
                    found=f"{int(bad.sum())} missing",
                )
            out[f, bad] = out[f - 1, bad]
    return out, held


def _euler_zxy(m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Degrees (z, x, y) with ``M = Rz · Rx · Ry``."""
    x = np.arcsin(np.clip(m[..., 2, 1], -1.0, 1.0))
    z = np.arctan2(-m[..., 0, 1], m[..., 1, 1])
    y = np.arctan2(-m[..., 2, 0], m[..., 2, 2])
    return np.asarray(np.degrees(np.stack([z, x, y], axis=-1)))


def write_bvh(rec: Recording, out: TextIO) -> None:
    require_topology(rec, KINECT_V2, "BVH export")
    if not rec.bodies:
        raise FormatError("no body to write", expected="a recording with a body")
    body = rec.bodies[0]
    idx = np.flatnonzero(body.present)
    pos, held = _fill(body.positions[idx])
    if held:
        log.warning("BVH export: %d joint-frames had no position and hold their last one", held)
    n = pos.shape[0]
    glob, _ = bone_rotations(pos)
    parents = KINECT_V2.parents
    rot = np.zeros((n, KINECT_V2.n_joints, 3, 3))
    for j in KINECT_V2.order():
        name = KINECT_V2.joints[j]
        if name in _JOINT_BONE:
            rot[:, j] = glob[:, _JOINT_BONE[name]]
        else:
            rot[:, j] = rot[:, parents[j]]
    rest = t_pose()
    lengths = np.ones(KINECT_V2.n_joints)
    for j, p in enumerate(parents):
        if p >= 0:
            rest_len = np.linalg.norm(rest[j] - rest[p])
            meas = np.linalg.norm(pos[:, j] - pos[:, p], axis=-1).mean()
            lengths[j] = meas / rest_len if rest_len > 0 else 1.0
    children: dict[int, list[int]] = {j: [] for j in range(KINECT_V2.n_joints)}
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    lines = ["HIERARCHY"]
    chans = "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        p = parents[j]
        off = np.zeros(3) if p < 0 else (rest[j] - rest[p]) * lengths[j]
        lines.append(f"{pad}{'ROOT' if p < 0 else 'JOINT'} {KINECT_V2.joints[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        lines.append(f"{pad}  {chans}")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            end = ["End Site", "{", "  OFFSET 0.000000 0.000000 0.000000", "}"]
            lines.extend(f"{pad}  {e}" for e in end)
        lines.append(f"{pad}}}")

    emit(KINECT_V2.root, 0)
    order: list[int] = []

    def walk(j: int) -> None:
        order.append(j)
        for c in children[j]:
            walk(c)

    walk(KINECT_V2.root)
    times = rec.times[idx]
    dt = float(np.median(np.diff(times))) if n > 1 else 1 / 30
    lines += ["MOTION", f"Frames: {n}", f"Frame Time: {dt:.6f}"]
    local_rot = rot.copy()
    trans = pos.copy()
    for j, p in enumerate(parents):
        if p >= 0:
            local_rot[:, j] = np.swapaxes(rot[:, p], -1, -2) @ rot[:, j]
            trans[:, j] = np.einsum("tji,tj->ti", rot[:, p], pos[:, j] - pos[:, p])
    angles = _euler_zxy(local_rot)
    for f in range(n):
        vals: list[str] = []
        for j in order:
            vals.extend(f"{v:.6f}" for v in trans[f, j])
            vals.extend(f"{v:.6f}" for v in angles[f, j])
        lines.append(" ".join(vals))
    out.write("\n".join(lines) + "\n")
