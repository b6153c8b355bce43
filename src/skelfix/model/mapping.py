"""Mapping other skeletons onto Kinect v2 joints.

**CMU BVH** (both naming families of the cgspeed conversions) → Kinect v2. Each Kinect joint is
the position of one BVH joint, the mean of two where Kinect's joint sits between them, or
derived where Kinect puts its joint elsewhere than the mocap does:

==============  ==============================  ==============================
Kinect v2       MotionBuilder-friendly names    3dsMax-friendly names
==============  ==============================  ==============================
SpineBase       mean(LeftUpLeg, RightUpLeg)     mean(LeftHip, RightHip)
SpineMid        Spine                           Chest
SpineShoulder   mean(LeftArm, RightArm)         mean(LeftShoulder, RightShoulder)
Neck            derived (below)                 derived (below)
Head            Head                            mean(Head, Head_End)
Shoulder*       LeftArm                         LeftShoulder
Elbow*          LeftForeArm                     LeftElbow
Wrist*          LeftHand                        LeftWrist
Hand*           LeftHandIndex1                  LFingers
HandTip*        derived (below)                 LFingers_End
Thumb*          derived (below)                 LThumb_End
Hip*            LeftUpLeg                       LeftHip
Knee*           LeftLeg                         LeftKnee
Ankle*          LeftFoot                        LeftAnkle
Foot*           LeftToeBase                     LeftToe
==============  ==============================  ==============================

(``*`` = Left, and the same for Right.) Kinect's SpineBase lies between the hip joints, not at the
mocap root, which sits about 10 cm higher. Mocap has no separate hand tip or thumb where the file's
end sites sit on their joints; those are **derived**: ``HandTip = Hand + 0.6 · (Hand − Wrist)``
and ``Thumb = Wrist + 0.6 · (Hand − Wrist) + 0.35 · |Hand − Wrist| · n``, where ``n`` is the
unit vector perpendicular to the forearm pointing from the wrist towards SpineMid (the thumb side
of a relaxed hand turned towards the body). Ratios from Kinect v2 recordings (hand tip ≈ 0.6 hand
lengths beyond the hand). Kinect's Neck is not the mocap's neck joint (which sits 1.5–4.5 cm
above the shoulders' midpoint in the CMU takes, where Kinect reports 6–7.6 cm): it is derived as
``Neck = SpineShoulder + 0.345 · (Head − SpineShoulder)``, the share along that line measured on
the shared Kinect v2 and NTU recordings (0.29–0.36, median 0.345, within 0.2–2.8 cm of the line).
The derived joints are only as good as those rules; the other joints are the mocap's own.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import RecordingError
from .recording import Body, Recording, State
from .skeleton import KINECT_V2

__all__ = ["CMU_FAMILIES", "bvh_family", "to_kinect_v2"]

_MB = {
    "SpineMid": "Spine",
    "Head": "Head",
    "ShoulderLeft": "LeftArm",
    "ElbowLeft": "LeftForeArm",
    "WristLeft": "LeftHand",
    "HandLeft": "LeftHandIndex1",
    "HipLeft": "LeftUpLeg",
    "KneeLeft": "LeftLeg",
    "AnkleLeft": "LeftFoot",
    "FootLeft": "LeftToeBase",
}
_MAX = {
    "SpineMid": "Chest",
    "ShoulderLeft": "LeftShoulder",
    "ElbowLeft": "LeftElbow",
    "WristLeft": "LeftWrist",
    "HandLeft": "LFingers",
    "HandTipLeft": "LFingers_End",
    "ThumbLeft": "LThumb_End",
    "HipLeft": "LeftHip",
    "KneeLeft": "LeftKnee",
    "AnkleLeft": "LeftAnkle",
    "FootLeft": "LeftToe",
}


def _both_sides(m: dict[str, str]) -> dict[str, str]:
    out = dict(m)
    for k, v in m.items():
        if k.endswith("Left"):
            twin = v.replace("Left", "Right")
            if twin == v and v[:1] == "L":
                twin = "R" + v[1:]
            out[k.replace("Left", "Right")] = twin
    return out


CMU_FAMILIES: dict[str, dict[str, str]] = {
    "cmu-motionbuilder": _both_sides(_MB),
    "cmu-3dsmax": _both_sides(_MAX),
}
_BETWEEN = {  # Kinect joint -> the two family joints it lies between, per family
    "cmu-motionbuilder": {
        "SpineBase": ("LeftUpLeg", "RightUpLeg"),
        "SpineShoulder": ("LeftArm", "RightArm"),
    },
    "cmu-3dsmax": {
        "SpineBase": ("LeftHip", "RightHip"),
        "SpineShoulder": ("LeftShoulder", "RightShoulder"),
        "Head": ("Head", "Head_End"),
    },
}


def bvh_family(names: tuple[str, ...]) -> str | None:
    """Which CMU naming family a BVH's joint names belong to, if any."""
    have = set(names)
    for family, m in CMU_FAMILIES.items():
        needed = set(m.values()) | {n for pair in _BETWEEN[family].values() for n in pair}
        if needed <= have:
            return family
    return None


#: where Kinect v2 puts its Neck on the line from SpineShoulder to Head (shared real recordings)
NECK_SHARE = 0.345


def _derive_hand(
    pos: npt.NDArray[np.float64], side: str, spine_mid: npt.NDArray[np.float64]
) -> None:
    k = KINECT_V2.index
    wrist, hand = pos[:, k(f"Wrist{side}")], pos[:, k(f"Hand{side}")]
    elbow = pos[:, k(f"Elbow{side}")]
    d = hand - wrist
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    pos[:, k(f"HandTip{side}")] = hand + 0.6 * d
    fore = wrist - elbow
    fore_u = fore / np.maximum(np.linalg.norm(fore, axis=-1, keepdims=True), 1e-9)
    inward = spine_mid - wrist
    inward -= np.sum(inward * fore_u, axis=-1, keepdims=True) * fore_u
    inward /= np.maximum(np.linalg.norm(inward, axis=-1, keepdims=True), 1e-9)
    pos[:, k(f"Thumb{side}")] = wrist + 0.6 * d + 0.35 * length * inward


# Other camera topologies: Kinect v2 joint → a source joint name, or a weighted mix of them.
_MIX = dict[str, list[tuple[str, float]]]


def _sides(table: dict[str, list[tuple[str, float]]], left: str, right: str) -> _MIX:
    out = dict(table)
    for k, v in table.items():
        if k.endswith("Left"):
            out[k.replace("Left", "Right")] = [(n.replace(left, right), w) for n, w in v]
    return out


_V1: _MIX = _sides({
    "SpineBase": [("HipCenter", 1.0)], "SpineMid": [("Spine", 1.0)],
    "SpineShoulder": [("ShoulderCenter", 1.0)],
    "Neck": [("ShoulderCenter", 1 - NECK_SHARE), ("Head", NECK_SHARE)], "Head": [("Head", 1.0)],
    "ShoulderLeft": [("ShoulderLeft", 1.0)], "ElbowLeft": [("ElbowLeft", 1.0)],
    "WristLeft": [("WristLeft", 1.0)], "HandLeft": [("HandLeft", 1.0)],
    "HipLeft": [("HipLeft", 1.0)], "KneeLeft": [("KneeLeft", 1.0)],
    "AnkleLeft": [("AnkleLeft", 1.0)], "FootLeft": [("FootLeft", 1.0)],
}, "Left", "Right")  # fmt: skip
_AZURE: _MIX = _sides({
    "SpineBase": [("PELVIS", 1.0)], "SpineMid": [("SPINE_NAVEL", 1.0)],
    "SpineShoulder": [("SPINE_CHEST", 0.5), ("NECK", 0.5)], "Neck": [("NECK", 1.0)],
    "Head": [("HEAD", 1.0)], "ShoulderLeft": [("SHOULDER_LEFT", 1.0)],
    "ElbowLeft": [("ELBOW_LEFT", 1.0)], "WristLeft": [("WRIST_LEFT", 1.0)],
    "HandLeft": [("HAND_LEFT", 1.0)], "HandTipLeft": [("HANDTIP_LEFT", 1.0)],
    "ThumbLeft": [("THUMB_LEFT", 1.0)], "HipLeft": [("HIP_LEFT", 1.0)],
    "KneeLeft": [("KNEE_LEFT", 1.0)], "AnkleLeft": [("ANKLE_LEFT", 1.0)],
    "FootLeft": [("FOOT_LEFT", 1.0)],
}, "LEFT", "RIGHT")  # fmt: skip
_BLAZE: _MIX = _sides({
    "SpineBase": [("mid_hip", 1.0)], "SpineMid": [("mid_hip", 0.5), ("mid_shoulder", 0.5)],
    "SpineShoulder": [("mid_shoulder", 1.0)],
    "Neck": [("mid_shoulder", 0.75), ("nose", 0.25)],
    "Head": [("left_ear", 0.5), ("right_ear", 0.5)],
    "ShoulderLeft": [("left_shoulder", 1.0)], "ElbowLeft": [("left_elbow", 1.0)],
    "WristLeft": [("left_wrist", 1.0)], "HandLeft": [("left_index", 0.5), ("left_pinky", 0.5)],
    "HandTipLeft": [("left_index", 1.0)], "ThumbLeft": [("left_thumb", 1.0)],
    "HipLeft": [("left_hip", 1.0)], "KneeLeft": [("left_knee", 1.0)],
    "AnkleLeft": [("left_ankle", 1.0)], "FootLeft": [("left_foot_index", 1.0)],
}, "left", "right")  # fmt: skip
_CAMERA_MAPS = {"kinect_v1": _V1, "azure_kinect": _AZURE, "blazepose": _BLAZE}


def _mixed(rec: Recording, table: _MIX) -> Recording:
    src = rec.topology.index
    bodies = []
    for b in rec.bodies:
        n = rec.n_frames
        out = Body.empty(b.id, n, KINECT_V2.n_joints)
        for j, name in enumerate(KINECT_V2.joints):
            parts = table.get(name)
            if not parts:
                continue
            out.positions[:, j] = sum(w * b.positions[:, src(s)] for s, w in parts)
            out.states[:, j] = np.min([b.states[:, src(s)] for s, _ in parts], axis=0)
        for side in ("Left", "Right"):
            if f"HandTip{side}" not in table:
                _derive_hand(out.positions, side, out.positions[:, KINECT_V2.index("SpineMid")])
                for part in ("HandTip", "Thumb"):
                    k = KINECT_V2.index(f"{part}{side}")
                    out.states[:, k] = np.minimum(
                        out.states[:, KINECT_V2.index(f"Hand{side}")], State.INFERRED
                    )
        out.present = b.present.copy()
        out.positions[~out.present] = np.nan
        out.states[~out.present] = State.NOT_TRACKED
        bodies.append(out)
    meta = dict(rec.meta, mapped_from=rec.topology.name)
    return Recording(times=rec.times.copy(), topology=KINECT_V2, bodies=bodies, meta=meta)


def _by_name(rec: Recording) -> Recording:
    """The Kinect v2 joints of a skeleton that has them all by name (and more, such as the end
    sites of a BVH), each with its own states and provenance."""
    pick = np.array([rec.topology.index(name) for name in KINECT_V2.joints])
    bodies = []
    for b in rec.bodies:
        out = Body(b.id, b.positions[:, pick].copy(), b.states[:, pick].copy(), b.present.copy(),
                   None if b.provenance is None else b.provenance[:, pick].copy())  # fmt: skip
        bodies.append(out)
    meta = dict(rec.meta, mapped_from=f"{rec.topology.name} (Kinect v2 joint names)")
    meta.pop("bvh_joints", None)
    return Recording(times=rec.times.copy(), topology=KINECT_V2, bodies=bodies, meta=meta)


def to_kinect_v2(rec: Recording) -> Recording:
    """A recording mapped onto Kinect v2 joints (identity for Kinect v2 input).

    Supported: Kinect v1, Azure Kinect and BlazePose (tables above: a Kinect v2 joint is one of
    theirs or a weighted mean; hand tips and thumbs that Kinect v1 lacks are derived, and
    marked ``inferred``), and BVH files of either CMU naming family. Raises
    :class:`RecordingError` otherwise.
    """
    if rec.topology is KINECT_V2:
        return rec
    if rec.topology.name in _CAMERA_MAPS:
        return _mixed(rec, _CAMERA_MAPS[rec.topology.name])
    if set(rec.topology.joints) >= set(KINECT_V2.joints):
        return _by_name(rec)  # a Kinect v2 skeleton with more joints (a BVH skelfix wrote)
    family = bvh_family(rec.topology.joints)
    if family is None:
        raise RecordingError(
            f"no mapping from topology {rec.topology.name} to kinect_v2 "
            f"(supported: Kinect v2, and BVH with {' or '.join(CMU_FAMILIES)} joint names)"
        )
    src = rec.topology.index
    table = CMU_FAMILIES[family]
    between = _BETWEEN[family]
    bodies = []
    for b in rec.bodies:
        n = rec.n_frames
        pos = np.full((n, KINECT_V2.n_joints, 3), np.nan)
        for j, name in enumerate(KINECT_V2.joints):
            if name in between:
                a, c = between[name]
                pos[:, j] = 0.5 * (b.positions[:, src(a)] + b.positions[:, src(c)])
            elif name in table:
                pos[:, j] = b.positions[:, src(table[name])]
        for side in ("Left", "Right"):
            if f"HandTip{side}" not in table:
                _derive_hand(pos, side, pos[:, KINECT_V2.index("SpineMid")])
        shoulders, head = pos[:, KINECT_V2.index("SpineShoulder")], pos[:, KINECT_V2.index("Head")]
        pos[:, KINECT_V2.index("Neck")] = shoulders + NECK_SHARE * (head - shoulders)
        out = Body.empty(b.id, n, KINECT_V2.n_joints)
        out.positions = np.where(b.present[:, None, None], pos, np.nan)
        out.present = b.present.copy()
        tracked = np.broadcast_to(b.present[:, None], out.states.shape)
        out.states = np.where(tracked, State.TRACKED, State.NOT_TRACKED).astype(np.int8)
        bodies.append(out)
    meta = dict(rec.meta)
    meta.pop("bvh_joints", None)
    meta["mapped_from"] = f"{rec.topology.name} ({family})"
    return Recording(times=rec.times.copy(), topology=KINECT_V2, bodies=bodies, meta=meta)
