"""Skeleton topologies as data: joint names, parent table, bones, left/right mirror, root.

A :class:`Topology` is immutable and identified by its ``name``. Joints are looked up by name
(``KINECT_V2.index("ElbowLeft")``) so that code never depends on bare indices. A topology whose
joints all have parent ``-1`` is a *marker set* (for example Vicon markers): it has no bones.

Topologies defined here (facts from each vendor's documentation, see ``design/facts.md``):

- ``KINECT_V2``: Microsoft Kinect v2 ``JointType``, 25 joints, root SpineBase.
- ``KINECT_V1``: Kinect for Windows SDK 1.x NUI order, 20 joints, root HipCenter.
- ``AZURE_KINECT``: Azure Kinect Body Tracking, 32 joints, root PELVIS.
- ``BLAZEPOSE``: MediaPipe BlazePose, 33 landmarks **plus two synthetic joints** appended at
  indices 33 ``mid_hip`` (the mean of the two hips, the root) and 34 ``mid_shoulder`` (the mean of
  the two shoulders). BlazePose is a graph, not a tree; the tree chosen here is: mid_hip → hips →
  knees → ankles → heels and foot indices; mid_hip → mid_shoulder → shoulders → elbows → wrists →
  pinky, index and thumb; mid_shoulder → nose → eyes (inner → eye → outer → ear) and mouth corners.
  Indices 0–32 keep MediaPipe's numbering; :func:`blazepose_with_synthetic` adds 33 and 34.
- ``UIPRMD_KINECT``: the 22-joint hierarchy of the UI-PRMD Kinect files.
- ``VICON_PLUGIN_GAIT_39``: the 39 markers of the UI-PRMD Vicon files (a marker set, no bones).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError, RecordingError, UnknownNameError

__all__ = [
    "AZURE_KINECT",
    "BLAZEPOSE",
    "KINECT_V1",
    "KINECT_V2",
    "TOPOLOGIES",
    "UIPRMD_KINECT",
    "VICON_PLUGIN_GAIT_39",
    "Topology",
    "blazepose_with_synthetic",
    "topology_by_name",
]


@dataclass(frozen=True)
class Topology:
    """A named skeleton: joints, each joint's parent (``-1`` for a root) and mirror pairs.

    ``mirror_pairs`` holds (left, right) joint-name pairs. ``joints`` are unique names.
    """

    name: str
    joints: tuple[str, ...]
    parents: tuple[int, ...]
    mirror_pairs: tuple[tuple[str, str], ...] = ()
    description: str = ""
    _index: dict[str, int] = field(init=False, repr=False, compare=False)
    _children: tuple[tuple[int, ...], ...] = field(init=False, repr=False, compare=False)
    _order: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.joints) != len(self.parents):
            raise ConfigError(
                f"topology {self.name}: {len(self.joints)} joints but {len(self.parents)} parents"
            )
        if len(set(self.joints)) != len(self.joints):
            raise ConfigError(f"topology {self.name}: joint names are not unique")
        index = {name: i for i, name in enumerate(self.joints)}
        object.__setattr__(self, "_index", index)
        for i, p in enumerate(self.parents):
            if p < -1 or p >= len(self.joints) or p == i:
                raise ConfigError(f"topology {self.name}: joint {self.joints[i]} has parent {p}")
        # The tree's tables, made once (a new body's method asks for them hundreds of times).
        kids: list[list[int]] = [[] for _ in self.joints]
        for j, p in enumerate(self.parents):
            if p >= 0:
                kids[p].append(j)
        object.__setattr__(self, "_children", tuple(tuple(k) for k in kids))
        order = [j for j, p in enumerate(self.parents) if p == -1]
        k = 0
        while k < len(order):
            order.extend(kids[order[k]])
            k += 1
        object.__setattr__(self, "_order", tuple(order))
        for left, right in self.mirror_pairs:
            if left not in index or right not in index:
                raise ConfigError(f"topology {self.name}: mirror pair {left}/{right} unknown")
        # Every joint must reach a root without a cycle.
        for i in range(len(self.joints)):
            seen = 0
            j = i
            while self.parents[j] != -1:
                j = self.parents[j]
                seen += 1
                if seen > len(self.joints):
                    raise ConfigError(f"topology {self.name}: cycle through {self.joints[i]}")

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def root(self) -> int:
        """Index of the first joint without a parent."""
        return self.parents.index(-1)

    @property
    def has_bones(self) -> bool:
        return any(p >= 0 for p in self.parents)

    @property
    def bones(self) -> tuple[tuple[int, int], ...]:
        """(parent, child) index pairs, one per joint that has a parent, in joint order."""
        return tuple((p, j) for j, p in enumerate(self.parents) if p >= 0)

    def bone_names(self) -> tuple[str, ...]:
        """``"Parent-Child"`` names of :attr:`bones`."""
        return tuple(f"{self.joints[p]}-{self.joints[j]}" for p, j in self.bones)

    def index(self, joint: str) -> int:
        """Index of a joint by name; ``KeyError`` naming the topology when unknown."""
        try:
            return self._index[joint]
        except KeyError:
            raise UnknownNameError(f"topology {self.name} has no joint {joint!r}") from None

    def children(self, joint: int) -> tuple[int, ...]:
        if 0 <= joint < len(self._children):
            return self._children[joint]
        return tuple(j for j, p in enumerate(self.parents) if p == joint)  # -1: the roots

    def order(self) -> tuple[int, ...]:
        """Joint indices with every parent before its children (breadth-first from roots)."""
        return self._order

    def mirror(self) -> tuple[int, ...]:
        """For each joint, the index of its left/right twin (itself when on the midline)."""
        m = list(range(self.n_joints))
        for left, right in self.mirror_pairs:
            a, b = self.index(left), self.index(right)
            m[a], m[b] = b, a
        return tuple(m)

    def parent_array(self) -> npt.NDArray[np.intp]:
        return np.asarray(self.parents, dtype=np.intp)

    @property
    def roots(self) -> tuple[int, ...]:
        """Every joint without a parent (one for a skeleton; each marker of a marker set)."""
        return tuple(j for j, p in enumerate(self.parents) if p < 0)

    def own_parents(self) -> npt.NDArray[np.intp]:
        """``(J,)`` each joint's parent, a root its own (the kernels' tables: no -1 to test, and
        a root's "bone" from itself has length 0)."""
        parents = self.parent_array()
        return np.where(parents < 0, np.arange(self.n_joints), parents)


def _tree(
    name: str,
    spec: Sequence[tuple[str, str | None]],
    mirror: Sequence[tuple[str, str]],
    description: str,
) -> Topology:
    """Build a topology from (joint, parent-name) pairs in index order."""
    joints = tuple(j for j, _ in spec)
    lookup = {j: i for i, j in enumerate(joints)}
    parents = tuple(-1 if p is None else lookup[p] for _, p in spec)
    return Topology(name, joints, parents, tuple(mirror), description)


def _left_right(*parts: str) -> tuple[tuple[str, str], ...]:
    return tuple((f"{part}Left", f"{part}Right") for part in parts)


KINECT_V2 = Topology(
    "kinect_v2",
    (
        "SpineBase",
        "SpineMid",
        "Neck",
        "Head",
        "ShoulderLeft",
        "ElbowLeft",
        "WristLeft",
        "HandLeft",
        "ShoulderRight",
        "ElbowRight",
        "WristRight",
        "HandRight",
        "HipLeft",
        "KneeLeft",
        "AnkleLeft",
        "FootLeft",
        "HipRight",
        "KneeRight",
        "AnkleRight",
        "FootRight",
        "SpineShoulder",
        "HandTipLeft",
        "ThumbLeft",
        "HandTipRight",
        "ThumbRight",
    ),
    (-1, 0, 20, 2, 20, 4, 5, 6, 20, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18, 1, 7, 6, 11, 10),
    (
        *_left_right("Shoulder", "Elbow", "Wrist", "Hand", "Hip", "Knee", "Ankle", "Foot"),
        ("HandTipLeft", "HandTipRight"),
        ("ThumbLeft", "ThumbRight"),
    ),
    "Microsoft Kinect v2 JointType (25 joints); parents from the SDK BodyBasics bone list",
)

KINECT_V1 = Topology(
    "kinect_v1",
    (
        "HipCenter",
        "Spine",
        "ShoulderCenter",
        "Head",
        "ShoulderLeft",
        "ElbowLeft",
        "WristLeft",
        "HandLeft",
        "ShoulderRight",
        "ElbowRight",
        "WristRight",
        "HandRight",
        "HipLeft",
        "KneeLeft",
        "AnkleLeft",
        "FootLeft",
        "HipRight",
        "KneeRight",
        "AnkleRight",
        "FootRight",
    ),
    (-1, 0, 1, 2, 2, 4, 5, 6, 2, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18),
    _left_right("Shoulder", "Elbow", "Wrist", "Hand", "Hip", "Knee", "Ankle", "Foot"),
    "Kinect for Windows SDK 1.x NUI skeleton (20 joints)",
)

_AZURE_NAMES = (
    "PELVIS",
    "SPINE_NAVEL",
    "SPINE_CHEST",
    "NECK",
    "CLAVICLE_LEFT",
    "SHOULDER_LEFT",
    "ELBOW_LEFT",
    "WRIST_LEFT",
    "HAND_LEFT",
    "HANDTIP_LEFT",
    "THUMB_LEFT",
    "CLAVICLE_RIGHT",
    "SHOULDER_RIGHT",
    "ELBOW_RIGHT",
    "WRIST_RIGHT",
    "HAND_RIGHT",
    "HANDTIP_RIGHT",
    "THUMB_RIGHT",
    "HIP_LEFT",
    "KNEE_LEFT",
    "ANKLE_LEFT",
    "FOOT_LEFT",
    "HIP_RIGHT",
    "KNEE_RIGHT",
    "ANKLE_RIGHT",
    "FOOT_RIGHT",
    "HEAD",
    "NOSE",
    "EYE_LEFT",
    "EAR_LEFT",
    "EYE_RIGHT",
    "EAR_RIGHT",
)
AZURE_KINECT = Topology(
    "azure_kinect",
    _AZURE_NAMES,
    (
        *(-1, 0, 1, 2, 2, 4, 5, 6, 7, 8, 7, 2, 11, 12, 13, 14, 15, 14, 0, 18, 19, 20, 0, 22),
        *(23, 24, 3, 26, 26, 26, 26, 26),
    ),
    tuple((n, n.replace("_LEFT", "_RIGHT")) for n in _AZURE_NAMES if n.endswith("_LEFT")),
    "Azure Kinect Body Tracking SDK (32 joints)",
)

_BLAZEPOSE_SPEC: list[tuple[str, str | None]] = [
    ("nose", "mid_shoulder"),
    ("left_eye_inner", "nose"),
    ("left_eye", "left_eye_inner"),
    ("left_eye_outer", "left_eye"),
    ("right_eye_inner", "nose"),
    ("right_eye", "right_eye_inner"),
    ("right_eye_outer", "right_eye"),
    ("left_ear", "left_eye_outer"),
    ("right_ear", "right_eye_outer"),
    ("mouth_left", "nose"),
    ("mouth_right", "nose"),
    ("left_shoulder", "mid_shoulder"),
    ("right_shoulder", "mid_shoulder"),
    ("left_elbow", "left_shoulder"),
    ("right_elbow", "right_shoulder"),
    ("left_wrist", "left_elbow"),
    ("right_wrist", "right_elbow"),
    ("left_pinky", "left_wrist"),
    ("right_pinky", "right_wrist"),
    ("left_index", "left_wrist"),
    ("right_index", "right_wrist"),
    ("left_thumb", "left_wrist"),
    ("right_thumb", "right_wrist"),
    ("left_hip", "mid_hip"),
    ("right_hip", "mid_hip"),
    ("left_knee", "left_hip"),
    ("right_knee", "right_hip"),
    ("left_ankle", "left_knee"),
    ("right_ankle", "right_knee"),
    ("left_heel", "left_ankle"),
    ("right_heel", "right_ankle"),
    ("left_foot_index", "left_ankle"),
    ("right_foot_index", "right_ankle"),
    ("mid_hip", None),
    ("mid_shoulder", "mid_hip"),
]
BLAZEPOSE = _tree(
    "blazepose",
    _BLAZEPOSE_SPEC,
    [
        (n, n.replace("left", "right"))
        for n, _ in _BLAZEPOSE_SPEC
        if "left" in n and not n.startswith("mouth")
    ]
    + [("mouth_left", "mouth_right")],
    "MediaPipe BlazePose 33 landmarks + synthetic mid_hip (root) and mid_shoulder",
)

_UIPRMD_SPEC: list[tuple[str, str | None]] = [
    ("Waist", None),
    ("Spine", "Waist"),
    ("Chest", "Spine"),
    ("Neck", "Chest"),
    ("Head", "Neck"),
    ("HeadTip", "Head"),
    ("LeftCollar", "Chest"),
    ("LeftUpperArm", "LeftCollar"),
    ("LeftForearm", "LeftUpperArm"),
    ("LeftHand", "LeftForearm"),
    ("RightCollar", "Chest"),
    ("RightUpperArm", "RightCollar"),
    ("RightForearm", "RightUpperArm"),
    ("RightHand", "RightForearm"),
    ("LeftUpperLeg", "Waist"),
    ("LeftLowerLeg", "LeftUpperLeg"),
    ("LeftFoot", "LeftLowerLeg"),
    ("LeftLegToes", "LeftFoot"),
    ("RightUpperLeg", "Waist"),
    ("RightLowerLeg", "RightUpperLeg"),
    ("RightFoot", "RightLowerLeg"),
    ("RightLegToes", "RightFoot"),
]
UIPRMD_KINECT = _tree(
    "uiprmd_kinect",
    _UIPRMD_SPEC,
    [(n, n.replace("Left", "Right")) for n, _ in _UIPRMD_SPEC if n.startswith("Left")],
    "UI-PRMD Kinect v2 hierarchy (22 joints; each joint sits at the start of the named segment)",
)

_VICON_MARKERS = (
    "LFHD RFHD LBHD RBHD C7 T10 CLAV STRN RBAK LSHO LUPA LELB LFRM LWRA LWRB LFIN RSHO RUPA "
    "RELB RFRM RWRA RWRB RFIN LASI RASI LPSI RPSI LTHI LKNE LTIB LANK LHEE LTOE RTHI RKNE RTIB "
    "RANK RHEE RTOE"
).split()
VICON_PLUGIN_GAIT_39 = Topology(
    "vicon_plugin_gait_39",
    tuple(_VICON_MARKERS),
    tuple(-1 for _ in _VICON_MARKERS),
    tuple(
        (m, "R" + m[1:])
        for m in _VICON_MARKERS
        if m.startswith("L") and "R" + m[1:] in _VICON_MARKERS
    ),
    "Vicon Plug-in Gait full-body markers as in UI-PRMD (marker set: no bones)",
)

TOPOLOGIES: dict[str, Topology] = {
    t.name: t
    for t in (KINECT_V2, KINECT_V1, AZURE_KINECT, BLAZEPOSE, UIPRMD_KINECT, VICON_PLUGIN_GAIT_39)
}


def topology_by_name(name: str) -> Topology:
    """A built-in topology by name; ``KeyError`` listing the known names otherwise."""
    try:
        return TOPOLOGIES[name]
    except KeyError:
        known = ", ".join(sorted(TOPOLOGIES))
        raise UnknownNameError(f"unknown topology {name!r}; known: {known}") from None


def blazepose_with_synthetic(landmarks: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Append BlazePose's synthetic joints to raw landmarks.

    Args:
        landmarks: ``(..., 33, 3)`` float, MediaPipe landmark positions in any one frame.

    Returns:
        ``(..., 35, 3)`` float64: the landmarks, then ``mid_hip`` and ``mid_shoulder``.
    """
    x = np.asarray(landmarks, dtype=np.float64)
    if x.shape[-2:] != (33, 3):
        raise RecordingError(f"expected (..., 33, 3) landmarks, got shape {x.shape}")
    li, ri = BLAZEPOSE.index("left_hip"), BLAZEPOSE.index("right_hip")
    ls, rs = BLAZEPOSE.index("left_shoulder"), BLAZEPOSE.index("right_shoulder")
    mid_hip = 0.5 * (x[..., li, :] + x[..., ri, :])
    mid_sh = 0.5 * (x[..., ls, :] + x[..., rs, :])
    return np.concatenate([x, mid_hip[..., None, :], mid_sh[..., None, :]], axis=-2)
