"""Joint rotations from positions, for avatars (Unity ``HumanBodyBones``, VMC, VRChat, BVH).

Every avatar bone gets an orthonormal frame built from the cleaned joints: its **axis** (from
the joint to the next along the bone) and a **twist reference** taken from the body — the
shoulder line for the spine, neck and head, the hip line for the pelvis, the elbow's and the
knee's bending plane for arms and legs, the thumb for the hands, the hip line for the feet.
Where a bone is nearly parallel to its twist reference (a straight arm, say) the reference
falls back smoothly to the parent's frame, so the twist never flips. The same recipe applied to
the rest pose (a T-pose, :func:`t_pose`) gives the rest frames; a bone's global rotation is
``frame · rest_frameᵀ`` and its local rotation ``parent_globalᵀ · global``. A T-pose therefore
gives identities, and a rigid turn of the whole body changes only the root's rotation.

Mapped bones (:data:`BONES`): Hips, Spine, Chest, Neck, Head, and per side Shoulder, UpperArm,
LowerArm, Hand, UpperLeg, LowerLeg, Foot. Bones the camera has no joints for — UpperChest, Toes,
fingers, eyes, jaw — are not produced: receivers keep them at their rest pose, and Chest carries
the whole upper-spine turn. Other topologies reach these bones through
:func:`skelfix.model.mapping.to_kinect_v2` (Kinect v1, Azure Kinect, BlazePose, CMU BVH).

Frames here are skelfix's room frame (:data:`skelfix.model.frames.ROOM`): right-handed, +Y up,
metres, the rest pose facing −Z with its left at −X (as a person facing the camera).
:func:`to_unity` converts positions and rotations into Unity's frame through
:data:`skelfix.model.frames.ENGINE_FRAMES` (the one statement of it): the rest pose then faces +Z
with its left at −X, as every Unity humanoid does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..model.frames import engine_positions, engine_rotations
from ..model.jit import Arr, jit_noalloc
from ..model.skeleton import KINECT_V2
from ..model.vec3 import norm

__all__ = [
    "BONES",
    "BONE_INDEX",
    "Bone",
    "bone_offsets",
    "bone_rotations",
    "heading",
    "matrix_to_quat",
    "quat_to_matrix",
    "t_pose",
    "to_unity",
    "unity_euler_deg",
    "unity_positions",
    "unity_rotations",
]

FloatArray = npt.NDArray[np.float64]
_J = KINECT_V2.index


@dataclass(frozen=True)
class Bone:
    """A Unity humanoid bone: where it starts, where its axis points, how its twist is found."""

    name: str
    parent: str | None
    joint: str  # Kinect v2 joint at the bone's origin
    tip: str  # Kinect v2 joint its axis points to
    twist: str  # "hips" | "shoulders" | "bend:<joint>" | "thumb:<side>" | "parent"


def _side(name: str, side: str) -> str:
    return name.replace("{S}", side)


_BONES: list[Bone] = [
    Bone("Hips", None, "SpineBase", "SpineMid", "hips"),
    Bone("Spine", "Hips", "SpineMid", "SpineShoulder", "shoulders"),
    Bone("Chest", "Spine", "SpineShoulder", "Neck", "shoulders"),
    Bone("Neck", "Chest", "Neck", "Head", "shoulders"),
    Bone("Head", "Neck", "Head", "Head", "parent"),
]
for _s in ("Left", "Right"):
    _BONES += [
        Bone(f"{_s}Shoulder", "Chest", "SpineShoulder", f"Shoulder{_s}", "parent"),
        Bone(f"{_s}UpperArm", f"{_s}Shoulder", f"Shoulder{_s}", f"Elbow{_s}", f"bend:Elbow{_s}"),
        Bone(f"{_s}LowerArm", f"{_s}UpperArm", f"Elbow{_s}", f"Wrist{_s}", f"bend:Elbow{_s}"),
        Bone(f"{_s}Hand", f"{_s}LowerArm", f"Wrist{_s}", f"Hand{_s}", f"thumb:{_s}"),
        Bone(f"{_s}UpperLeg", "Hips", f"Hip{_s}", f"Knee{_s}", f"bend:Knee{_s}"),
        Bone(f"{_s}LowerLeg", f"{_s}UpperLeg", f"Knee{_s}", f"Ankle{_s}", f"bend:Knee{_s}"),
        Bone(f"{_s}Foot", f"{_s}LowerLeg", f"Ankle{_s}", f"Foot{_s}", "hips"),
    ]
BONES: tuple[Bone, ...] = tuple(_BONES)
#: each bone's index in :data:`BONES` by name
BONE_INDEX = {b.name: k for k, b in enumerate(BONES)}


def t_pose(height_m: float = 1.75) -> FloatArray:
    """Kinect v2 joints ``(25, 3)`` of a T-pose, facing −Z, left at −X, feet on y = 0."""
    h = height_m
    p = np.zeros((KINECT_V2.n_joints, 3))
    pelvis = 0.53 * h
    p[_J("SpineBase")] = [0, pelvis, 0]
    p[_J("SpineMid")] = [0, pelvis + 0.155 * h, 0]
    p[_J("SpineShoulder")] = [0, pelvis + 0.275 * h, 0]
    p[_J("Neck")] = [0, pelvis + 0.315 * h, 0]
    p[_J("Head")] = [0, pelvis + 0.39 * h, 0]
    for side, sx in (("Left", -1.0), ("Right", 1.0)):
        sh = np.array([sx * 0.1 * h, pelvis + 0.27 * h, 0])
        p[_J(f"Shoulder{side}")] = sh
        p[_J(f"Elbow{side}")] = sh + [sx * 0.155 * h, 0, 0]
        p[_J(f"Wrist{side}")] = sh + [sx * 0.30 * h, 0, 0]
        p[_J(f"Hand{side}")] = sh + [sx * 0.345 * h, 0, 0]
        p[_J(f"HandTip{side}")] = sh + [sx * 0.38 * h, 0, 0]
        p[_J(f"Thumb{side}")] = sh + [sx * 0.32 * h, 0, -0.025 * h]
        hip = np.array([sx * 0.05 * h, pelvis - 0.02 * h, 0])
        p[_J(f"Hip{side}")] = hip
        p[_J(f"Knee{side}")] = hip + [0, -0.24 * h, 0]
        p[_J(f"Ankle{side}")] = hip + [0, -0.47 * h, 0]
        p[_J(f"Foot{side}")] = hip + [0, -0.49 * h, -0.07 * h]
    return p


#: how a bone's twist reference is found, as the compiled frame builder reads it
_K_NONE, _K_LINE, _K_BEND, _K_THUMB, _K_HEAD = 0, 1, 2, 3, 4


def _bone_table() -> npt.NDArray[np.intp]:
    """Per bone: its joint, its tip, its parent bone (-1: none), how its twist reference is
    found and the joints that reference reads (see :func:`_frames`)."""
    out = np.zeros((len(BONES), 7), dtype=np.intp)
    for k, b in enumerate(BONES):
        ref = [0, 0, 0]
        if b.name == "Head":  # Kinect gives no head orientation: it follows the neck
            kind, ref[0] = _K_HEAD, BONE_INDEX["Neck"]
        elif b.twist in ("shoulders", "hips"):  # the line from left to right
            kind = _K_LINE
            ref[:2] = [_J(f"{b.twist[:-1].title()}{s}") for s in ("Left", "Right")]
        elif b.twist.startswith("bend:"):  # the bending plane at the middle joint
            mid = b.twist.split(":")[1]
            side = "Left" if mid.endswith("Left") else "Right"
            nxt = ("Wrist" if mid.startswith("Elbow") else "Ankle") + side
            kind, ref = _K_BEND, [_J(mid), KINECT_V2.parents[_J(mid)], _J(nxt)]
        elif b.twist.startswith("thumb:"):  # from the wrist to the thumb
            side = b.twist.split(":")[1]
            kind, ref[:2] = _K_THUMB, [_J(f"Wrist{side}"), _J(f"Thumb{side}")]
        else:
            kind = _K_NONE
        parent = BONE_INDEX[b.parent] if b.parent else -1
        out[k] = [_J(b.joint), _J(b.tip), parent, kind, *ref]
    return out


_TABLE = _bone_table()


@jit_noalloc
def _unit3(x: float, y: float, z: float) -> tuple[float, float, float]:
    """``v / max(|v|, 1e-12)``: a unit vector, or a (near) zero one scaled as it is."""
    d = max(norm(x, y, z), 1e-12)
    return x / d, y / d, z / d


@jit_noalloc
def _cross(ax: float, ay: float, az: float, bx: float, by: float,
           bz: float) -> tuple[float, float, float]:  # fmt: skip
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@jit_noalloc
def _sine(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> float:
    """The sine of the angle between two vectors (0 where either is zero)."""
    cx, cy, cz = _cross(ax, ay, az, bx, by, bz)
    return norm(cx, cy, cz) / max(norm(ax, ay, az) * norm(bx, by, bz), 1e-12)


@jit_noalloc
def _perp(vx: float, vy: float, vz: float, yx: float, yy: float,
          yz: float) -> tuple[float, float, float]:  # fmt: skip
    """``v`` with its part along the unit ``y`` taken off, made a unit vector."""
    d = vx * yx + vy * yy + vz * yz
    return _unit3(vx - d * yx, vy - d * yy, vz - d * yz)


@jit_noalloc
def _frames_kernel(pos: Arr, table: Arr, rest_ref: Arr, rest: Arr, has_rest: bool,
                   frames: Arr, glob: Arr) -> None:  # fmt: skip
    """:func:`_frames` into ``frames`` and ``glob`` ``(T, B, 3, 3)`` (each frame times its rest
    frame's transpose; the frame itself without ``has_rest``)."""
    for t in range(pos.shape[0]):
        for k in range(table.shape[0]):
            joint, tip, parent, kind = table[k, 0], table[k, 1], table[k, 2], table[k, 3]
            if kind == _K_HEAD:
                for r in range(3):
                    for c in range(3):
                        frames[t, k, r, c] = frames[t, table[k, 4], r, c]
                        glob[t, k, r, c] = glob[t, table[k, 4], r, c]
                continue
            ax = pos[t, tip, 0] - pos[t, joint, 0]
            ay = pos[t, tip, 1] - pos[t, joint, 1]
            az = pos[t, tip, 2] - pos[t, joint, 2]
            # The fallback reference: the rest pose's, turned with the parent bone.
            fx, fy, fz = rest_ref[k, 0], rest_ref[k, 1], rest_ref[k, 2]
            if has_rest and parent >= 0:
                g = parent
                fx, fy, fz = (
                    glob[t, g, 0, 0] * fx + glob[t, g, 0, 1] * fy + glob[t, g, 0, 2] * fz,
                    glob[t, g, 1, 0] * fx + glob[t, g, 1, 1] * fy + glob[t, g, 1, 2] * fz,
                    glob[t, g, 2, 0] * fx + glob[t, g, 2, 1] * fy + glob[t, g, 2, 2] * fz,
                )
            # The twist reference and how reliable it is (the sine of the angle it makes).
            rx, ry, rz, rel = 0.0, 0.0, 0.0, 0.0
            a, b, c = table[k, 4], table[k, 5], table[k, 6]
            if kind == _K_BEND:
                ux = pos[t, a, 0] - pos[t, b, 0]
                uy = pos[t, a, 1] - pos[t, b, 1]
                uz = pos[t, a, 2] - pos[t, b, 2]
                vx = pos[t, c, 0] - pos[t, a, 0]
                vy = pos[t, c, 1] - pos[t, a, 1]
                vz = pos[t, c, 2] - pos[t, a, 2]
                rx, ry, rz = _cross(ux, uy, uz, vx, vy, vz)
                rel = _sine(ux, uy, uz, vx, vy, vz)
            elif kind in (_K_LINE, _K_THUMB):
                rx = pos[t, b, 0] - pos[t, a, 0]
                ry = pos[t, b, 1] - pos[t, a, 1]
                rz = pos[t, b, 2] - pos[t, a, 2]
                rel = _sine(rx, ry, rz, ax, ay, az)
            # y along the axis, x towards the reference (blended into the fallback where it is
            # unreliable, so that the frame turns smoothly instead of flipping), z = x × y.
            yx, yy, yz = _unit3(ax, ay, az)
            px, py, pz = _perp(rx, ry, rz, yx, yy, yz)
            qx, qy, qz = _perp(fx, fy, fz, yx, yy, yz)
            w = min(max(rel / 0.3, 0.0), 1.0)
            xx, xy, xz = _unit3(w * px + (1 - w) * qx, w * py + (1 - w) * qy,
                                w * pz + (1 - w) * qz)  # fmt: skip
            zx, zy, zz = _cross(xx, xy, xz, yx, yy, yz)
            for r, (cx, cy, cz) in enumerate(((xx, yx, zx), (xy, yy, zy), (xz, yz, zz))):
                frames[t, k, r, 0], frames[t, k, r, 1], frames[t, k, r, 2] = cx, cy, cz
                for col in range(3):
                    glob[t, k, r, col] = (
                        cx * rest[k, col, 0] + cy * rest[k, col, 1] + cz * rest[k, col, 2]
                        if has_rest else frames[t, k, r, col]
                    )  # fmt: skip


def _rest_refs() -> FloatArray:
    """Each bone's twist reference in the rest pose ``(B, 3)`` (bending planes: the natural
    bend)."""
    rest = t_pose()
    out = np.zeros((len(BONES), 3))
    fwd = np.array([0.0, 0.0, -1.0])
    for k, b in enumerate(BONES):
        axis = rest[_J(b.tip)] - rest[_J(b.joint)]
        _, _, _, kind, r0, r1, _ = _TABLE[k]
        if kind == _K_BEND:
            # Elbows bend the forearm forward, knees the shin backward.
            out[k] = np.cross(rest[r0] - rest[r1], fwd if "Elbow" in b.twist else -fwd)
        elif kind in (_K_NONE, _K_HEAD):
            out[k] = [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0]
        else:  # the line or the thumb, as the rest pose has it
            out[k] = rest[r1] - rest[r0]
    return out


_REST_REF = _rest_refs()


def _frames(pos: FloatArray, rest: FloatArray | None) -> tuple[FloatArray, FloatArray]:
    """Frames ``(T, B, 3, 3)`` of :data:`BONES` from joints ``(T, 25, 3)``: columns (x, y, z),
    y along the bone's axis, x towards its twist reference projected off the axis (where the
    axis is nearly parallel to the reference, by its sine under 0.3, the reference blends into
    the rest pose's turned with the parent bone, so the twist never flips), and the global
    rotations ``frame · rest_frameᵀ``.

    ``rest`` = the rest frames (``None`` while computing them: parents then count as unturned,
    and the "rotations" are the frames).
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    frames = np.zeros((pos.shape[0], len(BONES), 3, 3))
    glob = np.zeros_like(frames)
    rest_frames = np.zeros((len(BONES), 3, 3)) if rest is None else rest
    _frames_kernel(pos, _TABLE, _REST_REF, rest_frames, rest is not None, frames, glob)
    return frames, glob


_REST = _frames(t_pose()[None], None)[0][0]
_PARENT = _TABLE[:, 2]
_HAS_PARENT = _PARENT >= 0


def bone_offsets(pos: FloatArray) -> FloatArray:
    """Each bone's offset from its parent bone's origin ``(B, 3)`` (a root bone's: zero) in the
    pose ``pos`` ``(25, 3)``."""
    out = np.zeros((len(BONES), 3))
    out[_HAS_PARENT] = pos[_TABLE[_HAS_PARENT, 0]] - pos[_TABLE[_PARENT[_HAS_PARENT], 0]]
    return out


def bone_rotations(pos: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(global, local) rotation matrices ``(T, B, 3, 3)`` of :data:`BONES` from ``(T, 25, 3)``.

    Global: from the rest pose's orientation to the observed one, in skelfix's frame. Local: in
    the parent bone's frame (the root's local is its global).
    """
    _, glob = _frames(pos, _REST)
    local = glob.copy()
    kids = _HAS_PARENT
    local[:, kids] = np.swapaxes(glob[:, _PARENT[kids]], -1, -2) @ glob[:, kids]
    return glob, local


def heading(hips: FloatArray) -> FloatArray:
    """The body's yaw ``(..., 3, 3)``: the turn about +Y (the room's up) that takes the rest
    pose's facing to the body's, from the Hips bone's global rotation ``(..., 3, 3)``.

    The hip line (the rest pose's +X, to the right) projected on the floor gives it; a hip line
    nearly vertical (a body lying down) falls back to the rest pose's back (+Z).
    """
    h = np.asarray(hips, dtype=np.float64)
    right = h[..., :, 0].copy()
    back = h[..., :, 2].copy()
    right[..., 1] = 0.0
    back[..., 1] = 0.0
    n = np.linalg.norm(right, axis=-1, keepdims=True)
    # From the back direction (+Z at rest) turned a quarter about +Y: (bz, 0, −bx).
    alt = np.stack([back[..., 2], np.zeros_like(back[..., 0]), -back[..., 0]], axis=-1)
    right = np.where(n > 0.2, right, alt)
    right = right / np.maximum(np.linalg.norm(right, axis=-1, keepdims=True), 1e-12)
    up = np.broadcast_to(np.array([0.0, 1.0, 0.0]), right.shape)
    out: FloatArray = np.stack([right, up, np.cross(right, up)], axis=-1)
    return out


def matrix_to_quat(m: FloatArray) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` → unit quaternions ``(..., 4)`` as (x, y, z, w)."""
    m = np.asarray(m, dtype=np.float64)
    w = np.sqrt(np.maximum(0.0, 1 + m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2])) / 2
    x = np.sqrt(np.maximum(0.0, 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2])) / 2
    x = np.copysign(x, m[..., 2, 1] - m[..., 1, 2])
    y = np.copysign(y, m[..., 0, 2] - m[..., 2, 0])
    z = np.copysign(z, m[..., 1, 0] - m[..., 0, 1])
    q = np.stack([x, y, z, w], axis=-1)
    return np.asarray(q / np.linalg.norm(q, axis=-1, keepdims=True))


def quat_to_matrix(q: FloatArray) -> FloatArray:
    """Unit quaternions ``(..., 4)`` (x, y, z, w) → matrices ``(..., 3, 3)``."""
    x, y, z, w = (np.asarray(q, dtype=np.float64)[..., k] for k in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)  # fmt: skip


def unity_positions(positions: FloatArray) -> FloatArray:
    """Room-frame positions ``(..., 3)`` in Unity's frame."""
    return engine_positions("unity", positions)


def unity_rotations(rotations: FloatArray) -> FloatArray:
    """Room-frame rotation matrices ``(..., 3, 3)`` in Unity's frame.

    Quaternions for Unity: :func:`matrix_to_quat` of the returned matrices, read as Unity's
    (x, y, z, w).
    """
    return engine_rotations("unity", rotations)


def to_unity(positions: FloatArray, rotations: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(:func:`unity_positions`, :func:`unity_rotations`) of a pose."""
    return unity_positions(positions), unity_rotations(rotations)


def unity_euler_deg(m: FloatArray) -> FloatArray:
    """Unity ``eulerAngles`` ``(..., 3)`` degrees (x, y, z) of Unity-frame matrices.

    Unity applies z, then x, then y: ``M = Ry · Rx · Rz``.
    """
    m = np.asarray(m, dtype=np.float64)
    x = np.arcsin(np.clip(-m[..., 1, 2], -1.0, 1.0))
    y = np.arctan2(m[..., 0, 2], m[..., 2, 2])
    z = np.arctan2(m[..., 1, 0], m[..., 1, 1])
    return np.asarray(np.degrees(np.stack([x, y, z], axis=-1)) % 360.0)
