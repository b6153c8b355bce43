"""A Unity humanoid receiver of the VMC protocol, modelled from the spec, for the tests.

Written from the VMC protocol's description and EVMC4U's documented behaviour, not from
``skelfix.sinks``: nothing here imports skelfix's avatar code.

- Unity: left-handed, +Y up, +Z forward. A humanoid (VRM: normalised, rest rotations identity)
  stands in its rest pose facing +Z with its left at −X.
- ``/VMC/Ext/Root/Pos name px py pz qx qy qz qw``: the pose of the model's root object. EVMC4U
  applies its position when *RootPositionSynchronize* is on and its rotation when
  *RootRotationSynchronize* is on (both default on).
- ``/VMC/Ext/Bone/Pos HumanBodyBones px py pz qx qy qz qw``: the bone's local position and local
  rotation relative to its parent bone (Hips: relative to the model's root). EVMC4U always sets
  the local rotation; it sets the local position when *BonePositionSynchronize* is on (default),
  otherwise the avatar's own rest offsets stay.
- A bone's world pose is its parent's world pose composed with its local pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

#: HumanBodyBones used here → parent (None: child of the model's root)
PARENT: dict[str, str | None] = {
    "Hips": None, "Spine": "Hips", "Chest": "Spine", "Neck": "Chest", "Head": "Neck",
    "LeftShoulder": "Chest", "LeftUpperArm": "LeftShoulder", "LeftLowerArm": "LeftUpperArm",
    "LeftHand": "LeftLowerArm", "RightShoulder": "Chest", "RightUpperArm": "RightShoulder",
    "RightLowerArm": "RightUpperArm", "RightHand": "RightLowerArm", "LeftUpperLeg": "Hips",
    "LeftLowerLeg": "LeftUpperLeg", "LeftFoot": "LeftLowerLeg", "RightUpperLeg": "Hips",
    "RightLowerLeg": "RightUpperLeg", "RightFoot": "RightLowerLeg",
}  # fmt: skip

# A VRM-like rest rig of about 1.7 m, in Unity's frame: facing +Z, left at −X, feet at y = 0.
_REST_LEFT = {
    "Shoulder": (-0.04, 1.40, 0.0), "UpperArm": (-0.16, 1.40, 0.0),
    "LowerArm": (-0.44, 1.40, 0.0), "Hand": (-0.70, 1.40, 0.0),
    "UpperLeg": (-0.09, 0.90, 0.0), "LowerLeg": (-0.09, 0.49, 0.0), "Foot": (-0.09, 0.08, 0.0),
}  # fmt: skip
REST: dict[str, npt.NDArray[Any]] = {
    "Hips": np.array([0.0, 0.95, 0.0]), "Spine": np.array([0.0, 1.05, 0.0]),
    "Chest": np.array([0.0, 1.22, 0.0]), "Neck": np.array([0.0, 1.45, 0.0]),
    "Head": np.array([0.0, 1.55, 0.0]),
}  # fmt: skip
for _part, (_x, _y, _z) in _REST_LEFT.items():
    REST[f"Left{_part}"] = np.array([_x, _y, _z])
    REST[f"Right{_part}"] = np.array([-_x, _y, _z])


def unity_quaternion_matrix(q: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """Unity ``Quaternion`` (x, y, z, w) as the 3×3 matrix ``Quaternion * Vector3`` applies."""
    x, y, z, w = (float(v) for v in np.asarray(q, dtype=float) / np.linalg.norm(q))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


@dataclass
class Avatar:
    """One received frame applied to the rest rig: world position and rotation of each bone."""

    position: dict[str, npt.NDArray[Any]] = field(default_factory=dict)
    rotation: dict[str, npt.NDArray[Any]] = field(default_factory=dict)
    root_position: npt.NDArray[Any] = field(default_factory=lambda: np.zeros(3))
    root_rotation: npt.NDArray[Any] = field(default_factory=lambda: np.eye(3))


def apply_vmc(
    messages: list[tuple[str, list[object]]],
    *,
    bone_positions: bool = True,
    root_position: bool = True,
    root_rotation: bool = True,
) -> Avatar:
    """Pose the rest rig with one frame's VMC messages, as EVMC4U does with these options."""
    av = Avatar()
    bones: dict[str, tuple[npt.NDArray[Any], npt.NDArray[Any]]] = {}
    for address, args in messages:
        vals = np.asarray(args[1:8], dtype=float) if len(args) >= 8 else None
        if address == "/VMC/Ext/Root/Pos" and vals is not None:
            if root_position:
                av.root_position = vals[:3]
            if root_rotation:
                av.root_rotation = unity_quaternion_matrix(vals[3:7])
        elif address == "/VMC/Ext/Bone/Pos" and vals is not None:
            bones[str(args[0])] = (vals[:3], unity_quaternion_matrix(vals[3:7]))
    for name, parent in PARENT.items():  # parents come first in PARENT
        if parent is None:
            p_pos, p_rot = av.root_position, av.root_rotation
            rest_offset = REST[name]  # the root stands on the floor under the hips
        else:
            p_pos, p_rot = av.position[parent], av.rotation[parent]
            rest_offset = REST[name] - REST[parent]
        local_pos, local_rot = bones.get(name, (rest_offset, np.eye(3)))
        if not bone_positions:
            local_pos = rest_offset
        av.position[name] = p_pos + p_rot @ local_pos
        av.rotation[name] = p_rot @ local_rot
    return av


def split_frames(msgs: list[tuple[str, list[object]]]) -> list[list[tuple[str, list[object]]]]:
    """A VMC stream cut into frames (each starts with ``/VMC/Ext/OK``)."""
    frames: list[list[tuple[str, list[object]]]] = []
    for a, p in msgs:
        if a == "/VMC/Ext/OK":
            frames.append([])
        if frames:
            frames[-1].append((a, p))
    return frames


def vrchat_yaw_deg(euler_deg: npt.NDArray[Any]) -> float:
    """The heading (about +Y, degrees) of a VRChat tracker rotation given as Unity Euler angles
    (applied z, then x, then y): the direction its local +Z faces, projected on the floor."""
    x, y, z = np.radians(np.asarray(euler_deg, dtype=float))
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rx = np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])
    rz = np.array([[np.cos(z), -np.sin(z), 0], [np.sin(z), np.cos(z), 0], [0, 0, 1]])
    fwd = ry @ rx @ rz @ np.array([0.0, 0.0, 1.0])
    return float(np.degrees(np.arctan2(fwd[0], fwd[2])))
