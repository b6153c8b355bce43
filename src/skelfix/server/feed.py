"""Wire formats of ``skelfix serve``: frames to viewers, and frames from capture bridges.

**To viewers** (``/ws``), version 2, little-endian binary, one WebSocket message per frame::

    offset size  field
    0      1     magic 0x53 ('S')
    1      1     version = 2
    2      1     kind = 1 (frame)
    3      1     number of bodies B
    4      8     float64 t: the frame's time on the stream's clock, seconds
    12     4     uint32 frame sequence number
    16     ...   B body blocks

    body block (J joints):
    0      4     uint32 body number (small, stable for as long as the body is tracked)
    4      1     uint8 J
    5      1     uint8 flags: bit 0 detail included, bit 1 motion included
    6      1     uint8 motion model: 0 hold, 1 joint CV, 2 bone CV (below)
    7      1     reserved (0)
    8      6J    cleaned positions: J × (x, y, z) int16, millimetres, room frame; -32768 = none
    [motion, flag bit 1]
    +0     3J    velocities: J × (vx, vy, vz) int8 in 4 cm/s units (±5.08 m/s, saturating): of
                 each joint (model 1), or of the root and of each bone vector (model 2)
    [detail, flag bit 0: every DETAIL_EVERY-th frame, and a body's first]
    +0     3J    raw positions as J × (dx, dy, dz) int8 offsets from the cleaned joint in 4 mm
                 units (±508 mm); -128 = none; larger offsets saturate and set bit 6 below
    +3J    J     per joint uint8: bits 0-1 Kinect state, bits 2-4 provenance, bit 5 raw missing,
                 bit 6 raw offset saturated

The motion lets a display render the method's own prediction at its own rate between frames,
``dt`` seconds after the frame (``t`` on the stream's clock): model 1, ``p + v·dt``; model 2, the
root at ``p + v·dt`` and, parent before child, each joint at its predicted parent plus its bone
(``p_joint − p_parent`` at the frame) moved by ``v·dt`` and put back on that bone's length —
:meth:`skelfix.methods.skelfix.SkelfixTracker.sample`'s equations. A viewer keeps the last detail
it got (raw overlay, states, provenance colours).

With 25 joints a body costs 233 bytes a frame plus the detail's 100 every third: 7.99 kB/s at
30 Hz (plus 16 bytes per frame for the header). The room frame: metres (sent as mm), floor at
y = 0, +Y up, the camera at (0, height, 0) looking along +Z, tilted as ``config`` says. Text
messages are JSON: ``{"type": "config", ...}`` on connect (its ``wire`` is this layout as data:
:func:`schema`) and ``{"type": "stats", ...}`` once a second. ``/ws?format=json`` sends every
frame as JSON text instead: ``{"type": "frame", "t", "seq", "bodies": [{"id", "cleaned", "raw",
"state", "provenance", "model", "velocity"}]}`` (metres, m/s, ``null`` for none), for
debugging.

**From a viewer in an XR session** (``/ws``, the other way), kind 2, the headset's pose (and
the controllers', when present) in the XR reference space (``local-floor``: metres, floor at
y = 0, +Y up, −Z forward), at 20 Hz or more; a SteamVR/OpenXR bridge may send the same::

    offset size  field
    0      1     magic 0x53 ('S')
    1      1     version = 2
    2      1     kind = 2 (headset pose)
    3      1     number of poses P (1-3)
    4      8     float64 t: when the pose held, on the sender's own clock, seconds
    12     32P   P pose blocks

    pose block:
    0      1     uint8 device: 0 headset, 1 left controller, 2 right controller
    1      3     reserved (0)
    4      12    float32 x, y, z: position, metres
    16     16    float32 qx, qy, qz, qw: orientation, a unit quaternion

The sender's clock is mapped onto the server's by the least gap seen between a message's ``t``
and its arrival (:class:`skelfix.scene.calibration.HeadsetCalibration`). A message of another
length, version or kind, a device twice or unknown, a number not finite, a position more than
:data:`MAX_HEADSET_RANGE_M` from the origin or a quaternion whose norm is off 1 by more than
0.05 is dropped and counted (``/metrics`` ``drops.headset_malformed``). Text messages from a
viewer: ``{"type": "method", "name"}``; ``{"type": "calibration", "action": "reset"}`` (the
reference space was reset: a recenter), ``"nudge"`` with ``yaw_deg`` and ``move`` ``[x, y, z]``
(m), or ``"clear"`` (forget the calibration).

Messages from capture bridges: :mod:`skelfix.sources.ingest_schema`.
"""

from __future__ import annotations

import functools
import json
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import FormatError
from ..methods.base import finite_points
from ..model.recording import PROVENANCE_WORDS, STATE_WORDS

__all__ = [
    "HeadsetPose",
    "decode_frame",
    "decode_headset",
    "encode_frame",
    "frame_json",
    "predict",
    "schema",
    "track_lengths",
]

WIRE_VERSION = 2
MAGIC = 0x53
KIND_FRAME = 1
#: The one statement of the binary layout (the table in the module docstring): each block's
#: fields in order with their struct codes, from which the structs and the schema's offsets
#: are built; the flag and packed-byte bits the same way.
HEADER_FIELDS = (("magic", "B"), ("version", "B"), ("kind", "B"), ("bodies", "B"), ("t", "d"),
                 ("seq", "I"))  # fmt: skip
BODY_FIELDS = (("number", "I"), ("joints", "B"), ("flags", "B"), ("model", "B"),
               ("reserved", "B"))  # fmt: skip
#: a body block's flags: which optional parts follow its positions
FLAG_BITS = {"detail": 1, "motion": 2}
#: the per-joint byte of the detail: field -> (first bit, width)
PACKED_BITS = {"state": (0, 2), "provenance": (2, 3), "raw_missing": (5, 1),
               "raw_saturated": (6, 1)}  # fmt: skip
MOTION_MODELS = {"hold": 0, "joint_cv": 1, "bone_cv": 2}


KIND_HEADSET = 2
HEADSET_FIELDS = (("magic", "B"), ("version", "B"), ("kind", "B"), ("poses", "B"), ("t", "d"))
POSE_FIELDS = (("device", "B"), ("reserved", "3x"), ("x", "f"), ("y", "f"), ("z", "f"),
               ("qx", "f"), ("qy", "f"), ("qz", "f"), ("qw", "f"))  # fmt: skip
DEVICES = {"headset": 0, "left": 1, "right": 2}
#: a headset pose further than this from the reference space's origin is refused (metres)
MAX_HEADSET_RANGE_M = 100.0


def _struct(fields: tuple[tuple[str, str], ...]) -> struct.Struct:
    return struct.Struct("<" + "".join(code for _, code in fields))


def _offsets(fields: tuple[tuple[str, str], ...]) -> dict[str, int]:
    return {name: struct.calcsize("<" + "".join(c for _, c in fields[:k]))
            for k, (name, _) in enumerate(fields)}  # fmt: skip


def _pack_bits(**values: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """The per-joint detail byte from its fields (:data:`PACKED_BITS`), each masked to width."""
    out = np.zeros_like(next(iter(values.values())), dtype=np.uint8)
    for name, v in values.items():
        first, width = PACKED_BITS[name]
        out |= ((v.astype(np.uint8) & ((1 << width) - 1)) << first).astype(np.uint8)
    return out


def _bits(packed: npt.NDArray[np.uint8], name: str) -> npt.NDArray[np.uint8]:
    first, width = PACKED_BITS[name]
    return np.asarray((packed >> first) & ((1 << width) - 1), dtype=np.uint8)


_HEADER = _struct(HEADER_FIELDS)
_BODY = _struct(BODY_FIELDS)
_HEADSET = _struct(HEADSET_FIELDS)
_POSE = _struct(POSE_FIELDS)
#: cleaned positions: int16 millimetres; raw positions: int8 offsets in 4 mm units
POSITION_UNIT_M = 0.001
RAW_OFFSET_UNIT_M = 0.004
NO_POSITION, NO_OFFSET = -32768, -128
VELOCITY_UNIT_M_S = 0.04
#: a body's detail (raw overlay, states, provenance) goes with every this-many-th frame
DETAIL_EVERY = 3


@dataclass
class ViewBody:
    """One body of an outgoing frame (room frame, metres)."""

    number: int
    id: str
    cleaned: npt.NDArray[np.float64]  # (J, 3)
    raw: npt.NDArray[np.float64] | None  # (J, 3)
    states: npt.NDArray[np.int8]
    provenance: npt.NDArray[np.uint8]
    model: int = 0  # motion model (skelfix.methods.base: HOLD, JOINT_CV, BONE_CV)
    velocity: npt.NDArray[np.float64] | None = None  # (J, 3) m/s, room frame
    detail: bool = True  # whether this frame carries the raw overlay, states and provenance


def schema() -> dict[str, Any]:
    """The binary frame layout above as data, sent to viewers in ``config`` (``/config``): the
    viewer decodes frames from this, never from a copy of the layout."""
    return {
        "version": WIRE_VERSION, "magic": MAGIC, "kind_frame": KIND_FRAME,
        "header": {"size": _HEADER.size,
                   **{k: v for k, v in _offsets(HEADER_FIELDS).items()
                      if k in ("kind", "bodies", "t", "seq")}},
        "body": {"size": _BODY.size,
                 **{k: v for k, v in _offsets(BODY_FIELDS).items()
                    if k in ("number", "joints", "flags", "model")},
                 **{f"flag_{k}": v for k, v in FLAG_BITS.items()}},
        "models": dict(MOTION_MODELS),
        "position_unit_m": POSITION_UNIT_M, "no_position": NO_POSITION,
        "velocity_unit_m_s": VELOCITY_UNIT_M_S,
        "raw_offset_unit_m": RAW_OFFSET_UNIT_M, "no_offset": NO_OFFSET,
        "packed": {"state_bits": list(PACKED_BITS["state"]),
                   "provenance_bits": list(PACKED_BITS["provenance"]),
                   "raw_missing_bit": PACKED_BITS["raw_missing"][0],
                   "raw_saturated_bit": PACKED_BITS["raw_saturated"][0]},
        "provenance": {(w or "none"): int(c) for c, w in PROVENANCE_WORDS.items()},
        "state": {w: int(c) for c, w in STATE_WORDS.items()},
        "headset": {"kind": KIND_HEADSET, "size": _HEADSET.size,
                    **{k: v for k, v in _offsets(HEADSET_FIELDS).items() if k in ("poses", "t")},
                    "pose_size": _POSE.size, "devices": dict(DEVICES),
                    "pose": {k: v for k, v in _offsets(POSE_FIELDS).items()
                             if k in ("device", "x", "qx")}},
    }  # fmt: skip


@dataclass(frozen=True)
class HeadsetPose:
    """One kind-2 message: the sender's time and each device's position and quaternion."""

    t: float
    devices: dict[str, tuple[tuple[float, float, float], tuple[float, float, float, float]]]


def decode_headset(data: bytes) -> HeadsetPose:
    """A viewer's headset-pose message (the layout above); :class:`FormatError` saying what is
    wrong with it otherwise."""
    if len(data) < _HEADSET.size:
        raise FormatError(f"headset pose: {len(data)} bytes, the header alone is {_HEADSET.size}")
    magic, version, kind, n, t = _HEADSET.unpack_from(data)
    if (magic, version, kind) != (MAGIC, WIRE_VERSION, KIND_HEADSET):
        raise FormatError(f"headset pose: magic/version/kind {magic}/{version}/{kind}, expected "
                          f"{MAGIC}/{WIRE_VERSION}/{KIND_HEADSET}")  # fmt: skip
    if not 1 <= n <= len(DEVICES):
        raise FormatError(f"headset pose: {n} poses, 1-{len(DEVICES)} expected")
    if len(data) != _HEADSET.size + n * _POSE.size:
        raise FormatError(f"headset pose: {len(data)} bytes for {n} poses, expected "
                          f"{_HEADSET.size + n * _POSE.size}")  # fmt: skip
    if not math.isfinite(t):
        raise FormatError("headset pose: its time is not finite")
    names = {v: k for k, v in DEVICES.items()}
    devices: dict[str, Any] = {}
    for i in range(n):
        device, *vals = _POSE.unpack_from(data, _HEADSET.size + i * _POSE.size)
        name = names.get(device)
        if name is None or name in devices:
            raise FormatError(f"headset pose: device {device} unknown or given twice")
        if not all(math.isfinite(v) for v in vals):
            raise FormatError(f"headset pose: {name}'s numbers are not all finite")
        pos, quat = tuple(vals[:3]), tuple(vals[3:])
        if math.hypot(*pos) > MAX_HEADSET_RANGE_M:
            raise FormatError(f"headset pose: {name} is {math.hypot(*pos):.0f} m from the origin")
        if abs(math.hypot(*quat) - 1) > 0.05:
            raise FormatError(f"headset pose: {name}'s quaternion has norm {math.hypot(*quat):.3f}")
        devices[name] = (pos, quat)
    return HeadsetPose(float(t), devices)


def _q(a: npt.NDArray[np.float64], unit: float, lo: int, hi: int, missing: int) -> Any:
    """Quantised to ``unit`` and clipped to ``[lo, hi]``; ``missing`` where not finite."""
    ok = np.isfinite(a)
    return np.where(ok, np.clip(np.rint(np.nan_to_num(a) / unit), lo, hi), missing)


def encode_frame(t: float, seq: int, bodies: list[ViewBody]) -> bytes:
    """One binary frame (layout in the module docstring); every body quantised in one pass."""
    parts = [_HEADER.pack(MAGIC, WIRE_VERSION, KIND_FRAME, len(bodies), t, seq & 0xFFFFFFFF)]
    if not bodies:
        return parts[0]
    j = bodies[0].cleaned.shape[0]
    cleaned = np.stack([b.cleaned for b in bodies])  # (B, J, 3)
    c_ok = finite_points(cleaned)
    ci = _q(np.where(c_ok[..., None], cleaned, np.nan), POSITION_UNIT_M, -32767, 32767,
            NO_POSITION).astype("<i2")  # fmt: skip
    zeros = np.zeros((j, 3))
    vel = np.stack([b.velocity if b.velocity is not None else zeros for b in bodies])
    vi = _q(vel, VELOCITY_UNIT_M_S, -127, 127, 0).astype(np.int8)
    raw = np.stack([b.raw if b.raw is not None else np.full((j, 3), np.nan) for b in bodies])
    d = (raw - ci.astype(np.float64) * POSITION_UNIT_M) / RAW_OFFSET_UNIT_M
    ok = finite_points(d) & c_ok
    sat = ok & (np.abs(np.nan_to_num(d)) > 127).any(axis=-1)
    di = np.where(ok[..., None], np.clip(np.rint(np.nan_to_num(d)), -127, 127), NO_OFFSET)
    di = di.astype(np.int8)
    states = np.stack([b.states for b in bodies]).astype(np.uint8)
    prov = np.stack([b.provenance for b in bodies]).astype(np.uint8)
    packed = _pack_bits(state=states, provenance=prov, raw_missing=(~ok).astype(np.uint8),
                        raw_saturated=sat.astype(np.uint8))  # fmt: skip
    for k, b in enumerate(bodies):
        motion = b.velocity is not None
        flags = (FLAG_BITS["detail"] if b.detail else 0) | (FLAG_BITS["motion"] if motion else 0)
        parts.append(_BODY.pack(b.number, j, flags, b.model if motion else 0, 0))
        parts.append(ci[k].tobytes())
        if motion:
            parts.append(vi[k].tobytes())
        if b.detail:
            parts.append(di[k].tobytes())
            parts.append(packed[k].tobytes())
    return b"".join(parts)


def decode_frame(data: bytes) -> dict[str, Any]:
    """The inverse of :func:`encode_frame` (for tests and Python clients); metres, NaN = none;
    ``raw``/``state``/``provenance`` are None in a frame without the body's detail."""
    magic, version, kind, n, t, seq = _HEADER.unpack_from(data, 0)
    if magic != MAGIC or version != WIRE_VERSION or kind != KIND_FRAME:
        raise FormatError(
            "not a skelfix frame",
            path="<frame>",
            expected=f"magic {MAGIC}, version {WIRE_VERSION}, kind {KIND_FRAME}",
            found=f"magic {magic}, version {version}, kind {kind}",
        )
    off = _HEADER.size
    bodies = []
    for _ in range(n):
        number, j, flags, model, _r = _BODY.unpack_from(data, off)
        off += _BODY.size
        ci = np.frombuffer(data, "<i2", 3 * j, off).reshape(j, 3).astype(np.float64)
        off += 6 * j
        cleaned = np.where(ci == NO_POSITION, np.nan, ci * POSITION_UNIT_M)
        body: dict[str, Any] = {"number": number, "cleaned": cleaned, "model": model,
                                "velocity": None, "raw": None, "state": None,
                                "provenance": None, "raw_saturated": None}  # fmt: skip
        if flags & FLAG_BITS["motion"]:
            v = np.frombuffer(data, np.int8, 3 * j, off).reshape(j, 3).astype(np.float64)
            body["velocity"] = v * VELOCITY_UNIT_M_S
            off += 3 * j
        if flags & FLAG_BITS["detail"]:
            di = np.frombuffer(data, np.int8, 3 * j, off).reshape(j, 3).astype(np.float64)
            off += 3 * j
            packed = np.frombuffer(data, np.uint8, j, off)
            off += j
            raw_missing = _bits(packed, "raw_missing") == 1
            body["raw"] = np.where(raw_missing[:, None] | (di == NO_OFFSET), np.nan,
                                   cleaned + di * RAW_OFFSET_UNIT_M)  # fmt: skip
            body.update(state=_bits(packed, "state"), provenance=_bits(packed, "provenance"),
                        raw_saturated=_bits(packed, "raw_saturated") == 1)  # fmt: skip
        bodies.append(body)
    return {"t": t, "seq": seq, "bodies": bodies}


def predict(
    cleaned: npt.NDArray[np.float64],
    model: int,
    velocity: npt.NDArray[np.float64] | None,
    parents: Sequence[int],
    dt: float,
    lengths: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64]:
    """A body ``dt`` s after its frame, by the frame's motion model (the module docstring), as
    a Python client (or a benchmark of one) renders it; the viewer states the same in JS.
    ``lengths`` ``(J,)``: the bone lengths to keep (default: the frame's own)."""
    if velocity is None or model == 0:
        return cleaned.copy()
    if model == 1:
        return np.asarray(cleaned + velocity * dt)
    out = np.full_like(cleaned, np.nan)
    for j in _tree_order(tuple(parents)):
        p = parents[j]
        if p < 0:
            out[j] = cleaned[j] + velocity[j] * dt
            continue
        bone = cleaned[j] - cleaned[p]
        length = float(np.linalg.norm(bone)) if lengths is None else float(lengths[j])
        moved = bone + velocity[j] * dt
        n = float(np.linalg.norm(moved))
        out[j] = out[p] + (moved * (length / n) if n > 1e-9 else moved)
    return out


def track_lengths(
    lengths: npt.NDArray[np.float64] | None,
    cleaned: npt.NDArray[np.float64],
    parents: Sequence[int],
) -> npt.NDArray[np.float64]:
    """Bone lengths ``(J,)`` for :func:`predict` across frames, as the viewer keeps them:
    positions arrive in whole millimetres, so each frame's ``|child − parent|`` wobbles by up to
    ±0.9 mm; it is smoothed (a tenth of the way each frame), and a change of more than 5 mm
    (a method still learning a length) is taken at once."""
    out = np.full(len(parents), np.nan) if lengths is None else lengths.copy()
    for j, p in enumerate(parents):
        if p < 0:
            continue
        length = float(np.linalg.norm(cleaned[j] - cleaned[p]))
        if not np.isfinite(length):
            continue
        old = out[j]
        out[j] = length if not np.isfinite(old) or abs(length - old) > 0.005 else (
            old + 0.1 * (length - old))  # fmt: skip
    return out


@functools.cache
def _tree_order(parents: tuple[int, ...]) -> tuple[int, ...]:
    """Joints parent before child (by depth), computed once per skeleton."""

    def depth(j: int) -> int:
        d = 0
        while parents[j] >= 0:
            j, d = parents[j], d + 1
        return d

    return tuple(sorted(range(len(parents)), key=depth))


def _listify(a: npt.NDArray[np.float64] | None) -> list[list[float | None]] | None:
    if a is None:
        return None
    return [[None if not math.isfinite(v) else round(float(v), 4) for v in p] for p in a]


def frame_json(t: float, seq: int, bodies: list[ViewBody]) -> str:
    return json.dumps({
        "type": "frame", "t": t, "seq": seq,
        "bodies": [{"id": b.id, "number": b.number, "cleaned": _listify(b.cleaned),
                    "raw": _listify(b.raw), "state": b.states.tolist(),
                    "provenance": b.provenance.tolist(), "model": b.model,
                    "velocity": _listify(b.velocity)} for b in bodies],
    })  # fmt: skip
