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
:func:`skelfix.mapping.to_kinect_v2` (Kinect v1, Azure Kinect, BlazePose, CMU BVH).

Frames here are skelfix's room frame (:data:`skelfix.frames.ROOM`): right-handed, +Y up,
metres, the rest pose facing −Z with its left at −X (as a person facing the camera).
:func:`to_unity` converts positions and rotations into Unity's frame through
:data:`skelfix.frames.ENGINE_FRAMES` (the one statement of it): the rest pose then faces +Z
with its left at −X, as every Unity humanoid does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..frames import engine_positions, engine_rotations
from ..skeleton import KINECT_V2

__all__ = [
    "BONES",
    "Bone",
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
_INDEX = {b.name: k for k, b in enumerate(BONES)}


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


def _unit(v: FloatArray) -> FloatArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.asarray(v / np.maximum(n, 1e-12))


def _frame(
    axis: FloatArray, ref: FloatArray, fallback: FloatArray, reliability: FloatArray
) -> FloatArray:
    """``(T, 3, 3)`` columns (x, y, z): y along ``axis``, x towards ``ref`` projected off it.

    Where ``reliability`` (0–1: the sine of the angle that makes ``ref`` meaningful) is small,
    ``ref`` blends into ``fallback``, so the frame turns smoothly instead of flipping.
    """
    y = _unit(axis)

    def perp(v: FloatArray) -> FloatArray:
        return _unit(v - np.sum(v * y, -1, keepdims=True) * y)

    w = np.clip(reliability / 0.3, 0.0, 1.0)[..., None]
    x = _unit(w * perp(ref) + (1 - w) * perp(fallback))
    z = np.cross(x, y)
    out: FloatArray = np.stack([x, y, z], axis=-1)
    return out


def _sine(a: FloatArray, b: FloatArray) -> FloatArray:
    c = np.linalg.norm(np.cross(a, b), axis=-1)
    norms = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
    return np.asarray(c / np.maximum(norms, 1e-12))


def _refs(pos: FloatArray, b: Bone) -> tuple[FloatArray, FloatArray]:
    """The bone's twist reference and how reliable it is, ``(T, 3)`` and ``(T,)``."""
    axis = pos[:, _J(b.tip)] - pos[:, _J(b.joint)]
    if b.twist in ("shoulders", "hips"):
        left, right = (
            ("ShoulderLeft", "ShoulderRight") if b.twist == "shoulders" else ("HipLeft", "HipRight")
        )
        ref = pos[:, _J(right)] - pos[:, _J(left)]
        return ref, _sine(ref, axis)
    if b.twist.startswith("bend:"):
        mid = b.twist.split(":")[1]
        side = "Left" if mid.endswith("Left") else "Right"
        nxt = ("Wrist" if mid.startswith("Elbow") else "Ankle") + side
        a = pos[:, _J(mid)] - pos[:, KINECT_V2.parents[_J(mid)]]
        c = pos[:, _J(nxt)] - pos[:, _J(mid)]
        return np.cross(a, c), _sine(a, c)
    if b.twist.startswith("thumb:"):
        side = b.twist.split(":")[1]
        ref = pos[:, _J(f"Thumb{side}")] - pos[:, _J(f"Wrist{side}")]
        return ref, _sine(ref, axis)
    return np.zeros_like(axis), np.zeros(axis.shape[0])


def _rest_refs() -> dict[str, FloatArray]:
    """Each bone's twist reference in the rest pose (bending planes: the natural bend)."""
    rest = t_pose()[None]
    out = {}
    fwd = np.array([0.0, 0.0, -1.0])
    for b in BONES:
        axis = rest[0, _J(b.tip)] - rest[0, _J(b.joint)]
        if b.twist.startswith("bend:"):
            # Elbows bend the forearm forward, knees the shin backward.
            bend = fwd if "Elbow" in b.twist else -fwd
            base = (
                rest[0, _J(b.twist.split(":")[1])]
                - rest[0, KINECT_V2.parents[_J(b.twist.split(":")[1])]]
            )
            out[b.name] = np.cross(base, bend)
        elif b.twist == "parent" or b.name == "Head":
            out[b.name] = (
                np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
            )
        else:
            out[b.name] = _refs(rest, b)[0][0]
    return out


_REST_REF = _rest_refs()


def _frames(pos: FloatArray, rest: FloatArray | None) -> FloatArray:
    """Global frames ``(T, B, 3, 3)`` of :data:`BONES` from joints ``(T, 25, 3)``.

    ``rest`` = the rest frames (``None`` while computing them: parents then count as unturned).
    """
    n = pos.shape[0]
    frames = np.zeros((n, len(BONES), 3, 3))
    glob = np.zeros((n, len(BONES), 3, 3))
    for k, b in enumerate(BONES):
        if b.name == "Head":  # Kinect gives no head orientation: it follows the neck
            frames[:, k] = frames[:, _INDEX["Neck"]]
            glob[:, k] = glob[:, _INDEX["Neck"]]
            continue
        axis = pos[:, _J(b.tip)] - pos[:, _J(b.joint)]
        parent_rot = (
            glob[:, _INDEX[b.parent]] if b.parent else np.broadcast_to(np.eye(3), (n, 3, 3))
        )
        if rest is None:
            parent_rot = np.broadcast_to(np.eye(3), (n, 3, 3))
        fallback = parent_rot @ _REST_REF[b.name]
        ref, rel = _refs(pos, b)
        frames[:, k] = _frame(axis, ref, fallback, rel)
        glob[:, k] = frames[:, k] @ (rest[k].T if rest is not None else np.eye(3))
    return frames


_REST = _frames(t_pose()[None], None)[0]


def bone_rotations(pos: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(global, local) rotation matrices ``(T, B, 3, 3)`` of :data:`BONES` from ``(T, 25, 3)``.

    Global: from the rest pose's orientation to the observed one, in skelfix's frame. Local: in
    the parent bone's frame (the root's local is its global).
    """
    frames = _frames(np.asarray(pos, dtype=np.float64), _REST)
    glob = frames @ np.swapaxes(_REST, -1, -2)[None]
    local = glob.copy()
    for k, b in enumerate(BONES):
        if b.parent:
            local[:, k] = np.swapaxes(glob[:, _INDEX[b.parent]], -1, -2) @ glob[:, k]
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
