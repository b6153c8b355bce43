"""The body's anthropometry as the ``skelfix`` method assumes it: each bone's length over the
body's height, for adults on average and as a Kinect v2 measures people.

The method's population prior of bone lengths (:func:`kinect_v2_bone_ratios`) lives here, with
the body model, so that the ground truth (:mod:`skelfix.synth`) can be drawn without it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from .skeleton import KINECT_V2

__all__ = [
    "AVERAGE_BONE_RATIOS",
    "KINECT_V2_SHARES",
    "SEGMENT_BONES",
    "TRUNK_BONES",
    "bone_ratios",
    "kinect_v2_bone_ratios",
]

FloatArray = npt.NDArray[np.float64]

#: each Kinect v2 bone (named by the joint it ends at) over standing height, for the adult
#: averages: the segments' shares of height (spine 0.155 + 0.12, neck 0.04, head 0.075, upper
#: arm 0.155, forearm 0.145, hand 0.045, hand tip and thumb 0.035, thigh 0.24, shin 0.23, foot
#: 0.075), the shoulders 0.10 out and 0.006 down from SpineShoulder, the hips 0.05 out and 0.02
#: down from SpineBase, as the standing rest pose places them
AVERAGE_BONE_RATIOS: dict[str, float] = {
    "SpineMid": 0.155,
    "Neck": 0.03999999999999998,
    "Head": 0.07500000000000001,
    "ShoulderLeft": 0.10017983829094555,
    "ElbowLeft": 0.15500000000000003,
    "WristLeft": 0.145,
    "HandLeft": 0.045000000000000005,
    "ShoulderRight": 0.10017983829094555,
    "ElbowRight": 0.15500000000000003,
    "WristRight": 0.145,
    "HandRight": 0.045000000000000005,
    "HipLeft": 0.05385164807134505,
    "KneeLeft": 0.24000000000000002,
    "AnkleLeft": 0.22999999999999998,
    "FootLeft": 0.07500000000000001,
    "HipRight": 0.05385164807134505,
    "KneeRight": 0.24000000000000002,
    "AnkleRight": 0.22999999999999998,
    "FootRight": 0.07500000000000001,
    "SpineShoulder": 0.12000000000000002,
    "HandTipLeft": 0.03500000000000001,
    "ThumbLeft": 0.034999999999999996,
    "HandTipRight": 0.03500000000000001,
    "ThumbRight": 0.034999999999999996,
}

#: People as a Kinect v2 measures them, calibrated on the shared real files (each tracked
#: bone's median length against the trunk, SpineBase to Neck, as a share of the averages; 12
#: bodies in 10 takes): per segment, the median share, rounded, and its spread between bodies (a
#: standard deviation as a fraction). The camera puts the limb joints short against its trunk
#: and the hips and shoulders narrow, and its trunk joints in nearly fixed proportion.
KINECT_V2_SHARES = {
    "spine_low": (1.02, 0.005), "spine_high": (0.98, 0.003), "neck": (0.97, 0.01),
    "head": (0.96, 0.08), "shoulder_w": (0.90, 0.06), "upper_arm": (0.86, 0.07),
    "forearm": (0.80, 0.11), "hand": (0.77, 0.22), "hand_tip": (0.98, 0.18), "thumb": (1.25, 0.28),
    "hip_w": (0.77, 0.10), "thigh": (0.79, 0.11), "shin": (0.85, 0.12), "foot": (0.78, 0.14),
}  # fmt: skip
#: the trunk the shares are measured against: the bones ending at these (SpineBase to Neck)
TRUNK_BONES = ("SpineMid", "SpineShoulder", "Neck")
#: the Kinect v2 bones (named by the joint they end at) whose length each segment sets
SEGMENT_BONES = {
    "spine_low": ("SpineMid",), "spine_high": ("SpineShoulder",), "neck": ("Neck",),
    "head": ("Head",), "shoulder_w": ("ShoulderLeft", "ShoulderRight"),
    "upper_arm": ("ElbowLeft", "ElbowRight"), "forearm": ("WristLeft", "WristRight"),
    "hand": ("HandLeft", "HandRight"), "hand_tip": ("HandTipLeft", "HandTipRight"),
    "thumb": ("ThumbLeft", "ThumbRight"),
    "hip_w": ("HipLeft", "HipRight"), "thigh": ("KneeLeft", "KneeRight"),
    "shin": ("AnkleLeft", "AnkleRight"), "foot": ("FootLeft", "FootRight"),
}  # fmt: skip


def bone_ratios(shares: Mapping[str, float] | None = None) -> FloatArray:
    """``(25,)`` each Kinect v2 bone's length (joint to parent) over body height: the adult
    averages (:data:`AVERAGE_BONE_RATIOS`), each bone of a segment of ``shares`` (segment name
    -> share, :data:`SEGMENT_BONES`) times its share; NaN for the root."""
    out = np.full(KINECT_V2.n_joints, np.nan)
    for name, ratio in AVERAGE_BONE_RATIOS.items():
        out[KINECT_V2.index(name)] = ratio
    for segment, share in (shares or {}).items():
        out[[KINECT_V2.index(n) for n in SEGMENT_BONES[segment]]] *= share
    return out


def kinect_v2_bone_ratios() -> FloatArray:
    """:func:`bone_ratios` of people as a Kinect v2 measures them (the median shares of
    :data:`KINECT_V2_SHARES`): the population prior of the ``skelfix`` method's bone lengths."""
    return bone_ratios({k: share for k, (share, _) in KINECT_V2_SHARES.items()})
