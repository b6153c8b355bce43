"""The ingest message: frames from capture bridges, its schema and its parser.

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

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import IngestError
from ..model.recording import State
from ..model.skeleton import KINECT_V2

__all__ = [
    "DROP_REASONS",
    "MAX_BODIES",
    "MAX_INGEST_BYTES",
    "IngestError",
    "IngestFrame",
    "parse_ingest",
]

_NOT_TRACKED = int(State.NOT_TRACKED)


INGEST_VERSION = 1


MAX_INGEST_BYTES = 65_000


MAX_BODIES = 6


DROP_REASONS = (
    "too_large", "not_json", "bad_version", "bad_schema", "wrong_joint_count", "not_finite",
    "bad_state", "too_many_bodies", "time_backwards", "time_jump", "implausible", "bad_id",
    "too_many_sources", "foreign_origin", "foreign_host", "headset_malformed",
)  # fmt: skip


#: a coordinate further than this from the camera (m) is not a room's
MAX_COORDINATE_M = 20.0


#: body ids: at most this many characters, printable, no commas or line breaks
MAX_ID_CHARS = 64


class _NumberError(ValueError):
    """A number no frame can hold (checked while the JSON is read, before Python's own
    conversions: an integer of thousands of digits, NaN, Infinity)."""


#: an integer of more digits than this is refused as read (ids: 20 digits at most)
MAX_INT_DIGITS = 24


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _NumberError(f"an integer of {len(text)} digits")
    return int(text)


def _no_constant(text: str) -> float:
    raise _NumberError(f"{text} is not a number a frame can hold")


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
        msg = json.loads(raw, parse_int=_bounded_int, parse_constant=_no_constant)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise IngestError("not_json", str(e)[:80]) from None
    except _NumberError as e:
        raise IngestError("not_finite", str(e)) from None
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
