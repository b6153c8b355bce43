"""Mapping other skeletons onto Kinect v2 joints.

**CMU BVH** (both naming families of the cgspeed conversions) → Kinect v2. Each Kinect joint is
the position of one BVH joint, or the mean of two where Kinect's joint sits between them:

==============  ==============================  ==============================
Kinect v2       MotionBuilder-friendly names    3dsMax-friendly names
==============  ==============================  ==============================
SpineBase       mean(LeftUpLeg, RightUpLeg)     mean(LeftHip, RightHip)
SpineMid        Spine                           Chest
SpineShoulder   mean(LeftArm, RightArm)         mean(LeftShoulder, RightShoulder)
Neck            Neck1                           Neck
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
lengths beyond the hand). The derived joints are only as good as that rule; the other joints are
the mocap's own.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .errors import RecordingError
from .recording import Body, Recording, State
from .skeleton import KINECT_V2

__all__ = ["CMU_FAMILIES", "bvh_family", "to_kinect_v2"]

_MB = {
    "SpineMid": "Spine",
    "Neck": "Neck1",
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
    "Neck": "Neck",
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


def to_kinect_v2(rec: Recording) -> Recording:
    """A recording mapped onto Kinect v2 joints (identity for Kinect v2 input).

    Supported: BVH files of either CMU naming family. Raises :class:`RecordingError` otherwise.
    """
    if rec.topology is KINECT_V2:
        return rec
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
