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

**From capture bridges** (UDP datagrams to ``--listen udp://HOST:PORT``, or text messages to the
``/ingest`` WebSocket), version 1, UTF-8 JSON, one frame per message, at most
:data:`MAX_INGEST_BYTES`::

    {"v": 1, "t": 12.345, "topology": "kinect_v2",
     "bodies": [{"id": "72057594037927936", "joints": [[x, y, z, state], ... 25 ...]}]}

``t``: capture time in seconds on the sender's clock, increasing per body; ``topology``
optional (only ``kinect_v2``); ``floor`` optional, the camera's own floor plane
``[A, B, C, D]`` (Kinect's FloorClipPlane: unit up normal in camera space, camera height);
``up`` optional, ``[x, y, z]``: the camera's up direction from its gravity sensor (camera space;
the height is then fitted from the feet);
``joints``: Kinect v2 camera space in metres, ``state`` 0/1/2;
a not-tracked joint may give ``null`` coordinates. Anything else is dropped and counted by
reason (:data:`DROP_REASONS`).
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

from ..methods.base import finite_points
from ..model.recording import PROVENANCE_WORDS, STATE_WORDS, State
from ..model.skeleton import KINECT_V2

__all__ = [
    "DROP_REASONS",
    "MAX_BODIES",
    "MAX_INGEST_BYTES",
    "IngestError",
    "IngestFrame",
    "decode_frame",
    "encode_frame",
    "frame_json",
    "parse_ingest",
    "predict",
    "schema",
    "track_lengths",
]

WIRE_VERSION = 2
INGEST_VERSION = 1
MAX_INGEST_BYTES = 65_000
MAX_BODIES = 6
MAGIC = 0x53
KIND_FRAME = 1
_HEADER = struct.Struct("<BBBBdI")
_BODY = struct.Struct("<IBBBB")
#: cleaned positions: int16 millimetres; raw positions: int8 offsets in 4 mm units
POSITION_UNIT_M = 0.001
RAW_OFFSET_UNIT_M = 0.004
NO_POSITION, NO_OFFSET = -32768, -128
VELOCITY_UNIT_M_S = 0.04
_NOT_TRACKED = int(State.NOT_TRACKED)
#: a body's detail (raw overlay, states, provenance) goes with every this-many-th frame
DETAIL_EVERY = 3
DROP_REASONS = (
    "too_large", "not_json", "bad_version", "bad_schema", "wrong_joint_count", "not_finite",
    "bad_state", "too_many_bodies", "time_backwards", "time_jump", "implausible", "bad_id",
    "too_many_sources", "foreign_origin", "foreign_host",
)  # fmt: skip
#: a coordinate further than this from the camera (m) is not a room's
MAX_COORDINATE_M = 20.0
#: body ids: at most this many characters, printable, no commas or line breaks
MAX_ID_CHARS = 64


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
        "header": {"size": _HEADER.size, "kind": 2, "bodies": 3, "t": 4, "seq": 12},
        "body": {"size": _BODY.size, "number": 0, "joints": 4, "flags": 5, "model": 6,
                 "flag_detail": 1, "flag_motion": 2},
        "models": {"hold": 0, "joint_cv": 1, "bone_cv": 2},
        "position_unit_m": POSITION_UNIT_M, "no_position": NO_POSITION,
        "velocity_unit_m_s": VELOCITY_UNIT_M_S,
        "raw_offset_unit_m": RAW_OFFSET_UNIT_M, "no_offset": NO_OFFSET,
        "packed": {"state_bits": [0, 2], "provenance_bits": [2, 3], "raw_missing_bit": 5,
                   "raw_saturated_bit": 6},
        "provenance": {(w or "none"): int(c) for c, w in PROVENANCE_WORDS.items()},
        "state": {w: int(c) for c, w in STATE_WORDS.items()},
    }  # fmt: skip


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
    packed = ((states & 3) | ((prov & 7) << 2) | ((~ok).astype(np.uint8) << 5)
              | (sat.astype(np.uint8) << 6))  # fmt: skip
    for k, b in enumerate(bodies):
        motion = b.velocity is not None
        flags = (1 if b.detail else 0) | (2 if motion else 0)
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
        raise ValueError(f"not a skelfix frame (magic {magic}, version {version}, kind {kind})")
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
        if flags & 2:
            v = np.frombuffer(data, np.int8, 3 * j, off).reshape(j, 3).astype(np.float64)
            body["velocity"] = v * VELOCITY_UNIT_M_S
            off += 3 * j
        if flags & 1:
            di = np.frombuffer(data, np.int8, 3 * j, off).reshape(j, 3).astype(np.float64)
            off += 3 * j
            packed = np.frombuffer(data, np.uint8, j, off)
            off += j
            raw_missing = (packed >> 5) & 1 == 1
            body["raw"] = np.where(raw_missing[:, None] | (di == NO_OFFSET), np.nan,
                                   cleaned + di * RAW_OFFSET_UNIT_M)  # fmt: skip
            body.update(state=packed & 3, provenance=(packed >> 2) & 7,
                        raw_saturated=(packed >> 6) & 1 == 1)  # fmt: skip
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


class IngestError(ValueError):
    """An ingest message was refused; ``reason`` is one of :data:`DROP_REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        self.reason = reason
        super().__init__(f"{reason}: {detail}")


@dataclass
class IngestFrame:
    t: float
    bodies: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]]
    #: the camera's own floor plane (Kinect FloorClipPlane A, B, C, D), when the bridge sends one
    floor: tuple[float, float, float, float] | None = None
    #: the camera's up direction from its gravity sensor (Azure Kinect IMU), camera space
    up: tuple[float, float, float] | None = None


def parse_ingest(data: bytes | str) -> IngestFrame:
    """Validate one ingest message (see the module docstring); :class:`IngestError` if bad."""
    raw = data.encode() if isinstance(data, str) else data
    if len(raw) > MAX_INGEST_BYTES:
        raise IngestError("too_large", f"{len(raw)} bytes > {MAX_INGEST_BYTES}")
    try:
        msg = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise IngestError("not_json", str(e)[:80]) from None
    if not isinstance(msg, dict):
        raise IngestError("bad_schema", "the message must be a JSON object")
    if msg.get("v") != INGEST_VERSION:
        raise IngestError("bad_version", f"v must be {INGEST_VERSION}, got {msg.get('v')!r}")
    if msg.get("topology", "kinect_v2") != "kinect_v2":
        raise IngestError("bad_schema", "only topology kinect_v2 is accepted")
    t = msg.get("t")
    if not isinstance(t, int | float) or isinstance(t, bool) or not math.isfinite(t):
        raise IngestError("not_finite" if isinstance(t, float) else "bad_schema", "t")
    bodies = msg.get("bodies")
    if not isinstance(bodies, list):
        raise IngestError("bad_schema", "bodies must be a list")
    if len(bodies) > MAX_BODIES:
        raise IngestError("too_many_bodies", f"{len(bodies)} > {MAX_BODIES}")
    out: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]] = {}
    n_joints = KINECT_V2.n_joints
    for b in bodies:
        if not isinstance(b, dict) or not isinstance(b.get("id"), str | int):
            raise IngestError("bad_schema", "each body needs an id (string or integer)")
        bid = str(b["id"])
        if not 0 < len(bid) <= MAX_ID_CHARS or not bid.isprintable() or "," in bid:
            raise IngestError("bad_id", f"body ids are 1-{MAX_ID_CHARS} printable characters "
                              f"without commas, got {bid[:80]!r}")  # fmt: skip
        joints = b.get("joints")
        if not isinstance(joints, list):
            raise IngestError("bad_schema", "joints must be a list")
        if len(joints) != n_joints:
            raise IngestError("wrong_joint_count", f"{len(joints)} joints, expected {n_joints}")
        parsed = _joints_fast(joints)
        pos, states = parsed if parsed is not None else _joints_checked(joints)
        if np.nanmax(np.abs(pos), initial=0.0) > MAX_COORDINATE_M:
            raise IngestError(
                "implausible", f"body {bid}: a joint over {MAX_COORDINATE_M:g} m away"
            )
        if bid in out:
            raise IngestError("bad_schema", f"body {bid} twice in one frame")
        out[bid] = (pos, states)
    return IngestFrame(float(t), out, _floor(msg.get("floor")), _up(msg.get("up")))


_NUMBER_OR_NONE = (int, float, type(None))


def _joints_fast(
    joints: list[Any],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]] | None:
    """The common well-formed case in a few array operations; None: let the checked path
    decide (and name what is wrong)."""
    if not all(type(jt) is list and len(jt) == 4 for jt in joints):
        return None
    flat = [v for jt in joints for v in jt]
    if not all(type(v) in _NUMBER_OR_NONE for v in flat):
        return None
    try:
        arr = np.array(joints, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        return None
    states = arr[:, 3]
    if not np.isin(states, (0.0, 1.0, 2.0)).all():
        return None
    xyz = arr[:, :3]
    missing = ~np.isfinite(xyz)
    # Only a not-tracked joint may leave its coordinates out, all three (null, not NaN).
    if (
        missing.sum() != flat.count(None)
        or not (
            (missing.all(axis=1) | ~missing.any(axis=1)) & (~missing.any(axis=1) | (states == 0))
        ).all()
    ):
        return None
    pos = np.where((states != 0)[:, None], xyz, np.nan)
    return pos, np.where(states != 0, states, 0).astype(np.int8)


def _joints_checked(joints: list[Any]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]:
    """Joint by joint, with the reason for the first one that is wrong."""
    n_joints = len(joints)
    pos = np.full((n_joints, 3), np.nan)
    states = np.zeros(n_joints, dtype=np.int8)
    for k, jt in enumerate(joints):
        if not isinstance(jt, list) or len(jt) != 4:
            raise IngestError("bad_schema", f"joint {k} must be [x, y, z, state]")
        state = jt[3]
        if state not in (0, 1, 2) or isinstance(state, bool):
            raise IngestError("bad_state", f"joint {k} state {state!r}")
        xyz = jt[:3]
        if state == _NOT_TRACKED and all(v is None for v in xyz):
            continue
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in xyz):
            raise IngestError("bad_schema", f"joint {k} coordinates must be numbers")
        try:
            finite = all(math.isfinite(v) for v in xyz)
        except OverflowError:  # an integer too large for a float
            finite = False
        if not finite:
            raise IngestError("not_finite", f"joint {k}")
        if state != _NOT_TRACKED:
            pos[k] = xyz
            states[k] = state
    return pos, states


def _up(value: Any) -> tuple[float, float, float] | None:
    """The optional ``up`` field: three finite numbers, not all zero."""
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 3:
        raise IngestError("bad_schema", "up must be [x, y, z] (the camera's up direction)")
    try:
        x, y, z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise IngestError("bad_schema", "up must be three numbers") from None
    if not all(math.isfinite(v) for v in (x, y, z)) or x * x + y * y + z * z < 1e-6:
        raise IngestError("bad_schema", "up must be finite and not zero")
    return (x, y, z)


def _floor(value: Any) -> tuple[float, float, float, float] | None:
    """The optional ``floor`` field: four finite numbers with a non-zero normal, else dropped."""
    if value is None:
        return None
    if not (isinstance(value, list) and len(value) == 4):
        raise IngestError("bad_schema", "floor must be [A, B, C, D] (Kinect FloorClipPlane)")
    try:
        a, b, c, d = (float(v) for v in value)
    except (TypeError, ValueError, OverflowError):
        raise IngestError("bad_schema", "floor must be four numbers") from None
    if not all(math.isfinite(v) for v in (a, b, c, d)) or a * a + b * b + c * c < 0.25:
        raise IngestError("bad_schema", "floor must be finite with a unit normal (A, B, C)")
    return a, b, c, d
