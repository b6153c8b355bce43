"""Into VR engines over OSC/UDP: VMC protocol, VRChat OSC trackers, SteamVR through VMT.

All three take a cleaned body in the room frame (metres, floor at y = 0, see
:mod:`skelfix.scene.room`) and send Unity-frame poses (:func:`skelfix.scene.avatar.to_unity`).
Messages are encoded by python-osc; bundles are framed here as OSC 1.0 states them (a
python-osc bundle re-parses every message it is given: 1.3 of a VMC frame's 4 ms on a 2 GHz
core). Datagrams stay under :data:`MAX_DATAGRAM` bytes (bundles are split).

- **VMC** (:class:`VmcSender`, a VMC *Performer*; default port 39539): per frame
  ``/VMC/Ext/OK 1``, ``/VMC/Ext/T time``, ``/VMC/Ext/Root/Pos "root" px py pz qx qy qz qw``
  and ``/VMC/Ext/Bone/Pos <bone> px py pz qx qy qz qw`` for every mapped bone. Root/Pos is the
  pose of the model's root object, as the protocol's reference sender sends it: the point on
  the floor under the hips, turned with the body about the vertical (yaw only). Hips is
  relative to that root (its height and lean), every other bone to its parent: its local
  rotation and its rest offset scaled to the person's measured bone lengths (a running mean).
  Why this root: EVMC4U (and VSeeFace) apply Root/Pos to the model's transform when their
  root position/rotation options are on (the default: the avatar walks and turns in the room)
  and keep the model where it is when off; either way the hips' local pose still stands the
  avatar on its floor, upright or leaning as the person, and no rotation is applied twice.
- **VRChat** (:class:`VrchatSender`; port 9000): ``/tracking/trackers/{n}/position`` and
  ``/rotation`` (Unity world metres, Euler degrees) for a chosen subset of hip, chest, feet,
  knees, elbows, plus ``/tracking/trackers/head/position|rotation`` for alignment; positions
  scaled by the user's real height over the measured one.
- **VMT** (:class:`VmtSender`; port 39570): ``/VMT/Room/Unity i index, i enable, f timeoffset,
  f x y z, f qx qy qz qw`` per tracker, for SteamVR through the Virtual Motion Tracker driver.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..address import parse_address, resolvable
from ..errors import ConfigError
from ..model.skeleton import KINECT_V2
from ..scene.avatar import (
    BONE_INDEX,
    BONES,
    bone_offsets,
    bone_rotations,
    heading,
    matrix_to_quat,
    t_pose,
    to_unity,
    unity_euler_deg,
)

__all__ = [
    "MAX_DATAGRAM",
    "TRACKERS",
    "VmcSender",
    "VmtSender",
    "VrchatSender",
    "udp_target",
]

MAX_DATAGRAM = 1400
log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]
_J = KINECT_V2.index
# Trackers: name → (joint whose position it takes, bone whose rotation it takes).
TRACKERS: dict[str, tuple[str, str]] = {
    "hip": ("SpineBase", "Hips"), "chest": ("SpineShoulder", "Chest"),
    "left_foot": ("AnkleLeft", "LeftFoot"), "right_foot": ("AnkleRight", "RightFoot"),
    "left_knee": ("KneeLeft", "LeftLowerLeg"), "right_knee": ("KneeRight", "RightLowerLeg"),
    "left_elbow": ("ElbowLeft", "LeftLowerArm"), "right_elbow": ("ElbowRight", "RightLowerArm"),
}  # fmt: skip


def udp_target(text: str, default_port: int, parameter: str = "target") -> tuple[str, int]:
    """``udp://HOST[:PORT]`` (or ``HOST[:PORT]``) → (host, port), the host resolved
    (:func:`skelfix.address.parse_address`)."""
    a = parse_address(text, ("udp",), default_port=default_port, bare=True, parameter=parameter)
    resolvable(a.host)
    return a.host, a.port


def _osc() -> Any:
    try:
        from pythonosc import osc_message_builder
    except ImportError:
        raise RuntimeError("VR outputs need python-osc: pip install 'skelfix[vr]'") from None
    return osc_message_builder


def _message(address: str, *args: object) -> bytes:
    mb = _osc()
    m = mb.OscMessageBuilder(address=address)
    for a in args:
        m.add_arg(a)
    return bytes(m.build().dgram)


#: an OSC 1.0 bundle's head: the string "#bundle" padded to 8 bytes, then the time tag 1
#: ("immediately")
_BUNDLE_HEAD = b"#bundle\x00" + (1).to_bytes(8, "big")


def bundles(messages: Sequence[bytes], limit: int = MAX_DATAGRAM) -> list[bytes]:
    """Pack OSC messages into as few bundles as fit ``limit`` bytes each (in order)."""
    out: list[bytes] = []
    size, current = len(_BUNDLE_HEAD), list[bytes]()
    for m in messages:
        if current and size + 4 + len(m) > limit:
            out.append(_bundle(current))
            size, current = len(_BUNDLE_HEAD), list[bytes]()
        current.append(m)
        size += 4 + len(m)
    if current:
        out.append(_bundle(current))
    return out


def _bundle(messages: list[bytes]) -> bytes:
    """OSC 1.0: the head, then each element as its size (int32, big-endian) and its bytes."""
    return _BUNDLE_HEAD + b"".join(len(m).to_bytes(4, "big") + m for m in messages)


@dataclass
class _Udp:
    target: tuple[str, int]
    sent: int = 0
    largest: int = 0
    failed: int = 0
    sock: socket.socket = field(init=False)

    def __post_init__(self) -> None:
        self.sock = socket.socket(
            socket.AF_INET6 if ":" in self.target[0] else socket.AF_INET, socket.SOCK_DGRAM
        )

    def send(self, datagrams: Sequence[bytes]) -> None:
        for d in datagrams:
            if len(d) > MAX_DATAGRAM:
                raise ConfigError(f"an OSC datagram of {len(d)} bytes exceeds {MAX_DATAGRAM}")
            try:
                self.sock.sendto(d, self.target)
            except OSError as e:  # nobody listening (ICMP unreachable) must not stop the sender
                self.failed += 1
                if self.failed == 1 or self.failed % 1000 == 0:
                    log.warning("UDP to %s:%d: %s (%d datagrams not sent so far)",
                                *self.target, e, self.failed)  # fmt: skip
                continue
            self.sent += 1
            self.largest = max(self.largest, len(d))

    def close(self) -> None:
        self.sock.close()


#: the T-pose's offsets (skelfix frame) and their lengths
_REST_OFFSETS = bone_offsets(t_pose())
_REST_LENGTHS = np.linalg.norm(_REST_OFFSETS, axis=-1)


def _complete(pos: FloatArray) -> bool:
    return bool(np.all(np.isfinite(pos)))


class VmcSender:
    """A VMC Performer: local bone poses for every mapped bone, in bundles under the MTU."""

    def __init__(self, target: tuple[str, int]) -> None:
        self.udp = _Udp(target)
        self.lengths = np.zeros(len(BONES))
        self.count = 0

    def frame_messages(self, t: float, pos: FloatArray) -> list[bytes]:
        """The OSC messages of one frame (``pos``: ``(25, 3)`` room frame, all finite)."""
        glob, local = bone_rotations(pos[None])
        # Rest offsets scaled to this person: running mean of each bone's measured offset.
        meas = np.linalg.norm(bone_offsets(pos), axis=-1)
        self.count += 1
        self.lengths += (meas - self.lengths) / self.count
        scale = np.divide(self.lengths, _REST_LENGTHS, out=np.zeros_like(_REST_LENGTHS),
                          where=_REST_LENGTHS > 0)  # fmt: skip
        local_pos = _REST_OFFSETS * scale[:, None]
        # The model's root: on the floor under the hips, turned with the body (yaw only); the
        # hips relative to it, so that a receiver composing root · hips applies the turn once.
        hips = pos[_J("SpineBase")]
        root_rot = heading(glob[0, 0])
        root_pos = np.array([hips[0], 0.0, hips[2]])
        local_pos[0] = root_rot.T @ (hips - root_pos)
        local_rot = local[0].copy()
        local_rot[0] = root_rot.T @ glob[0, 0]
        up, ur = to_unity(local_pos, local_rot)
        root_p, root_r = to_unity(root_pos, root_rot)
        q = matrix_to_quat(ur)
        rq = matrix_to_quat(root_r)
        msgs = [
            _message("/VMC/Ext/OK", 1),
            _message("/VMC/Ext/T", float(t)),
            _message("/VMC/Ext/Root/Pos", "root", *map(float, root_p), *map(float, rq)),
        ]
        for k, b in enumerate(BONES):
            msgs.append(
                _message("/VMC/Ext/Bone/Pos", b.name, *map(float, up[k]), *map(float, q[k]))
            )
        return msgs

    def close(self) -> None:
        self.udp.close()

    def send(self, t: float, pos: FloatArray) -> None:
        if _complete(pos):
            self.udp.send(bundles(self.frame_messages(t, pos)))


class VrchatSender:
    """VRChat OSC trackers (hip, chest, feet, knees, elbows: any subset) with head alignment."""

    def __init__(
        self,
        target: tuple[str, int],
        trackers: Sequence[str] = tuple(TRACKERS),
        user_height_m: float | None = None,
    ) -> None:
        unknown = set(trackers) - set(TRACKERS)
        if unknown:
            raise ConfigError(f"unknown trackers {sorted(unknown)}; known: {', '.join(TRACKERS)}")
        if not 1 <= len(trackers) <= 8:
            raise ConfigError("VRChat takes 1 to 8 trackers")
        self.udp = _Udp(target)
        self.trackers = list(trackers)
        self.user_height_m = user_height_m
        self.height_sum = 0.0
        self.height_n = 0

    def measured_height(self) -> float:
        return self.height_sum / self.height_n if self.height_n else float("nan")

    def frame_messages(self, pos: FloatArray) -> list[bytes]:
        head = pos[_J("Head")]
        feet = min(pos[_J("FootLeft"), 1], pos[_J("FootRight"), 1])
        self.height_sum += float(head[1] - feet) + 0.1  # head joint to crown ≈ 10 cm
        self.height_n += 1
        scale = (self.user_height_m / self.measured_height()) if self.user_height_m else 1.0
        glob, _ = bone_rotations(pos[None])
        msgs = []
        for n, name in enumerate(self.trackers, start=1):
            joint, bone = TRACKERS[name]
            p, r = to_unity(pos[_J(joint)] * scale, glob[0, BONE_INDEX[bone]])
            msgs.append(_message(f"/tracking/trackers/{n}/position", *map(float, p)))
            msgs.append(
                _message(f"/tracking/trackers/{n}/rotation", *map(float, unity_euler_deg(r)))
            )
        hp, hr = to_unity(head * scale, glob[0, BONE_INDEX["Head"]])
        msgs.append(_message("/tracking/trackers/head/position", *map(float, hp)))
        msgs.append(_message("/tracking/trackers/head/rotation", *map(float, unity_euler_deg(hr))))
        return msgs

    def close(self) -> None:
        self.udp.close()

    def send(self, t: float, pos: FloatArray) -> None:
        if _complete(pos):
            self.udp.send(bundles(self.frame_messages(pos)))


class VmtSender:
    """Virtual Motion Tracker: one SteamVR tracker per chosen body part."""

    def __init__(self, target: tuple[str, int], trackers: Sequence[str] = tuple(TRACKERS)) -> None:
        self.udp = _Udp(target)
        self.trackers = list(trackers)

    def frame_messages(self, pos: FloatArray) -> list[bytes]:
        glob, _ = bone_rotations(pos[None])
        msgs = []
        for index, name in enumerate(self.trackers):
            joint, bone = TRACKERS[name]
            p, r = to_unity(pos[_J(joint)], glob[0, BONE_INDEX[bone]])
            q = matrix_to_quat(r)
            msgs.append(_message("/VMT/Room/Unity", index, 1, 0.0, *map(float, p), *map(float, q)))
        return msgs

    def close(self) -> None:
        self.udp.close()

    def send(self, t: float, pos: FloatArray) -> None:
        if _complete(pos):
            self.udp.send(bundles(self.frame_messages(pos)))
