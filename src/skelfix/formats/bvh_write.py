"""Writing BVH: Kinect v2 skeletons driven by joint rotations, the portable way.

As CMU's and MotionBuilder's files: **position channels on the root only**
(``Xposition Yposition Zposition Zrotation Xrotation Yrotation``), every other joint
``Zrotation Xrotation Yrotation``, and ``OFFSET``s that are the rest pose's bone vectors at the
take's median bone lengths — which ``skelfix`` holds constant, so a reader that adds, subtracts
or ignores non-root position channels (three.js's ``BVHLoader``, Blender, many others) gets
the joints back. Units: metres (Blender's import at scale 1.0 gives real size); the **room
frame** (:data:`skelfix.model.frames.ROOM`: floor at y = 0, +Y up, the person facing the camera
along −Z), fitted by :func:`skelfix.scene.room.room_frame` for a camera-space recording; a
recording in a motion-capture frame (:data:`~skelfix.model.frames.WORLD`, +Y up: a BVH read
back) is written in its own.

Rotations: a joint with an avatar bone (:mod:`skelfix.scene.avatar`) takes that bone's
rotation, which puts its main child exactly on the measured bone; a joint without one takes
its parent's turned by the least rotation that does the same. A joint with several children
(SpineBase, SpineShoulder, the wrists) reaches its other children through a zero-length link
joint of their own (``<child>Link``, as CMU's ``LHipJoint``), whose rotation points that
child's bone; so every bone's direction is the measured one. Leaves end in an ``End Site``.

Frames are on a **uniform grid** at the median frame interval (``Frame Time``), from the first
to the last frame: a frame the camera dropped is interpolated between its neighbours, so the
file's duration is the take's. One body is written (the first); a joint without a position
holds its last one (counted and logged): BVH has no way to say "missing".
"""

from __future__ import annotations

import logging
from typing import TextIO

import numpy as np
import numpy.typing as npt

from ..errors import FormatError
from ..model.frames import WORLD
from ..model.recording import Recording
from ..model.skeleton import KINECT_V2
from ..scene.avatar import BONES, bone_rotations, t_pose
from ..scene.room import room_frame
from ._text import require_topology

__all__ = ["LINK_SUFFIX", "bvh_frames", "write_bvh"]

log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]
#: the name of the zero-length joint that leads to a joint's non-main sibling branch
LINK_SUFFIX = "Link"
_J = KINECT_V2.index
#: joint → avatar bone starting there whose tip is one of its children (its main child)
_BONE_AT = {
    b.joint: (k, b.tip)
    for k, b in enumerate(BONES)
    if b.joint != b.tip and KINECT_V2.parents[_J(b.tip)] == _J(b.joint)
}


def _fill(pos: FloatArray) -> tuple[FloatArray, int, list[int]]:
    """Every joint of every frame given a position: a joint missing in some frames holds its
    nearest earlier one (its first, before it is first seen); a joint never seen in the take
    keeps the rest pose (:func:`t_pose`, at the body's size) from a neighbour that has one.
    Returns (positions, joint-frames held, joints never seen)."""
    out = pos.copy()
    n, n_joints = out.shape[:2]
    finite = np.isfinite(out).all(axis=-1)
    seen = finite.any(axis=0)
    held = int((~finite[:, seen]).sum())
    frames = np.arange(n)
    for j in np.flatnonzero(seen):
        last = np.maximum.accumulate(np.where(finite[:, j], frames, -1))
        last[last < 0] = int(np.flatnonzero(finite[:, j])[0])
        out[:, j] = out[last, j]
    never = [int(j) for j in np.flatnonzero(~seen)]
    if not seen.any():
        raise FormatError("the body has no joint in any frame", expected="a joint with a position")
    rest = t_pose()
    parents = KINECT_V2.parents
    ratios = [np.median(np.linalg.norm(out[:, j] - out[:, p], axis=-1))
              / np.linalg.norm(rest[j] - rest[p])
              for j, p in enumerate(parents) if p >= 0 and seen[j] and seen[p]]  # fmt: skip
    scale = float(np.median(ratios)) if ratios else 1.0
    pending = set(never)
    while pending:
        for j in sorted(pending):
            p = parents[j]
            placed = [c for c in range(n_joints) if parents[c] == j and c not in pending]
            if p >= 0 and p not in pending:
                out[:, j] = out[:, p] + (rest[j] - rest[p]) * scale
            elif placed:
                out[:, j] = out[:, placed[0]] - (rest[placed[0]] - rest[j]) * scale
            else:
                continue
            pending.discard(j)
    return out, held, never


def _grid(times: FloatArray) -> tuple[float, int]:
    """(frame time, frames) of the uniform grid from the first to the last of ``times``."""
    if len(times) < 2:
        return 1 / 30, len(times)
    dt = float(np.median(np.diff(times)))
    return dt, int(np.floor((times[-1] - times[0]) / dt + 0.5)) + 1


def bvh_frames(rec: Recording) -> int:
    """The frames :func:`write_bvh` writes for ``rec``: its first body's, on the grid."""
    if not rec.bodies:
        return 0
    return _grid(rec.times[rec.bodies[0].present])[1]


def _uniform(times: FloatArray, pos: FloatArray) -> tuple[float, FloatArray]:
    """(frame time, positions on the uniform grid from the first to the last frame)."""
    if len(times) < 2:
        return 1 / 30, pos
    dt, n = _grid(times)
    grid = times[0] + np.arange(n) * dt
    k = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, len(times) - 2)
    w = np.clip((grid - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)[:, None, None]
    return dt, (1 - w) * pos[k] + w * pos[k + 1]


def _align(a: FloatArray, b: FloatArray) -> FloatArray:
    """``(T, 3, 3)``: the least rotation taking unit vectors ``a`` to ``b`` ``(T, 3)``."""
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    kx = np.zeros((len(a), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    kx[:, 1, 0], kx[:, 2, 0], kx[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    scale = np.where(c > -1 + 1e-9, 1.0 / (1.0 + c), 0.0)[:, None, None]
    out: FloatArray = np.eye(3)[None] + kx + kx @ kx * scale
    return out


def _unit(v: FloatArray) -> FloatArray:
    return np.asarray(v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12))


def _euler_zxy(m: FloatArray) -> FloatArray:
    """Degrees (z, x, y) with ``M = Rz · Rx · Ry``."""
    x = np.arcsin(np.clip(m[..., 2, 1], -1.0, 1.0))
    z = np.arctan2(-m[..., 0, 1], m[..., 1, 1])
    y = np.arctan2(-m[..., 2, 0], m[..., 2, 2])
    return np.asarray(np.degrees(np.stack([z, x, y], axis=-1)))


class _Rig:
    """The BVH hierarchy: Kinect v2 joints plus one link joint per non-main child."""

    def __init__(self) -> None:
        children = {j: list(KINECT_V2.children(j)) for j in range(KINECT_V2.n_joints)}
        self.main: dict[int, str] = {}
        for j, kids in children.items():
            name = KINECT_V2.joints[j]
            if kids:
                self.main[j] = _BONE_AT[name][1] if name in _BONE_AT else KINECT_V2.joints[kids[0]]
        self.names: list[str] = []
        self.parent: list[int] = []  # index into names
        self.kinect: list[int] = []  # Kinect joint, or -1 for a link
        self.link_of: list[int] = []  # the Kinect joint a link leads to, or -1

        def add(j: int, parent: int) -> None:
            me = len(self.names)
            self.names.append(KINECT_V2.joints[j])
            self.parent.append(parent)
            self.kinect.append(j)
            self.link_of.append(-1)
            for c in children[j]:
                if KINECT_V2.joints[c] == self.main[j]:
                    add(c, me)
                else:
                    link = len(self.names)
                    self.names.append(KINECT_V2.joints[c] + LINK_SUFFIX)
                    self.parent.append(me)
                    self.kinect.append(-1)
                    self.link_of.append(c)
                    add(c, link)

        add(KINECT_V2.root, -1)


_RIG = _Rig()


def _rotations(pos: FloatArray) -> FloatArray:
    """Global rotations ``(T, N, 3, 3)`` of every rig joint from the joints ``(T, 25, 3)``."""
    glob, _ = bone_rotations(pos)
    rest = t_pose()
    n = pos.shape[0]
    rot = np.zeros((n, len(_RIG.names), 3, 3))
    for i, name in enumerate(_RIG.names):
        p = _RIG.parent[i]
        parent_rot = rot[:, p] if p >= 0 else np.broadcast_to(np.eye(3), (n, 3, 3))
        j = _RIG.kinect[i]
        if j < 0:  # a link: points its child's bone from the branching joint
            c = _RIG.link_of[i]
            b = KINECT_V2.parents[c]
            want = _unit(pos[:, c] - pos[:, b])
            have = _unit(parent_rot @ _unit(rest[c] - rest[b]))
            rot[:, i] = _align(have, want) @ parent_rot
        elif name in _BONE_AT:
            rot[:, i] = glob[:, _BONE_AT[name][0]]
        elif j in _RIG.main:
            c = _J(_RIG.main[j])
            want = _unit(pos[:, c] - pos[:, j])
            have = _unit(parent_rot @ _unit(rest[c] - rest[j]))
            rot[:, i] = _align(have, want) @ parent_rot
        else:
            rot[:, i] = parent_rot
    return rot


def write_bvh(rec: Recording, out: TextIO) -> None:
    require_topology(rec, KINECT_V2, "BVH export")
    if not rec.bodies:
        raise FormatError("no body to write", expected="a recording with a body")
    if rec.meta.get("frame") != WORLD:  # a motion-capture frame (a BVH read) is +Y up already
        rec = room_frame(rec)
    body = rec.bodies[0]
    idx = np.flatnonzero(body.present)
    if idx.size == 0:
        raise FormatError("the body has no frame", expected="a body present in some frame")
    pos, held, never = _fill(body.positions[idx])
    if held:
        log.warning("BVH export: %d joint-frames had no position and hold their nearest one", held)
    if never:
        names = ", ".join(KINECT_V2.joints[j] for j in never)
        log.warning("BVH export: %d joints never seen keep the rest pose: %s", len(never), names)
    dt, pos = _uniform(rec.times[idx], pos)
    rot = _rotations(pos)
    rest = t_pose()
    offsets = np.zeros((len(_RIG.names), 3))
    for i, j in enumerate(_RIG.kinect):
        p = KINECT_V2.parents[j] if j >= 0 else -1
        if p >= 0:
            length = float(np.median(np.linalg.norm(pos[:, j] - pos[:, p], axis=-1)))
            offsets[i] = _unit(rest[j] - rest[p]) * length
    lines = ["HIERARCHY"]
    kids: dict[int, list[int]] = {i: [] for i in range(len(_RIG.names))}
    for i, p in enumerate(_RIG.parent):
        if p >= 0:
            kids[p].append(i)

    def emit(i: int, depth: int) -> None:
        pad = "  " * depth
        off = offsets[i]
        lines.append(f"{pad}{'ROOT' if i == 0 else 'JOINT'} {_RIG.names[i]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        channels = "6 Xposition Yposition Zposition" if i == 0 else "3"
        lines.append(f"{pad}  CHANNELS {channels} Zrotation Xrotation Yrotation")
        for c in kids[i]:
            emit(c, depth + 1)
        if not kids[i]:
            lines.extend(f"{pad}  {e}" for e in ("End Site", "{", "  OFFSET 0 0 0", "}"))
        lines.append(f"{pad}}}")

    emit(0, 0)
    order: list[int] = []

    def walk(i: int) -> None:
        order.append(i)
        for c in kids[i]:
            walk(c)

    walk(0)
    local = rot.copy()
    for i, p in enumerate(_RIG.parent):
        if p >= 0:
            local[:, i] = np.swapaxes(rot[:, p], -1, -2) @ rot[:, i]
    angles = _euler_zxy(local)
    lines += ["MOTION", f"Frames: {pos.shape[0]}", f"Frame Time: {dt:.6f}"]
    root = pos[:, KINECT_V2.root]
    for f in range(pos.shape[0]):
        vals = [f"{v:.6f}" for v in root[f]]
        for i in order:
            vals.extend(f"{v:.6f}" for v in angles[f, i])
        lines.append(" ".join(vals))
    out.write("\n".join(lines) + "\n")
