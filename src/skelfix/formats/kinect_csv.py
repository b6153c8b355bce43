"""Microsoft Kinect v2 CSV, the layout written by the KinectReader tool (LabanotationSuite).

No header; one frame a line: ``timestamp`` (sensor time in 100 ns ticks) then 25 joints in
``JointType`` order, each ``x,y,z,trackingState`` (camera space, metres), and a trailing comma.
One body per file. A joint with state 0 or at exactly (0, 0, 0) has no position (NaN here).

Reading: times are seconds since the first frame; the first tick count is kept in
``meta["time_origin_ticks"]`` so that writing reproduces the original timestamps; a take without
one starts at :data:`DEFAULT_ORIGIN_TICKS` (Microsoft's loader reads a first column below 1e8 as
milliseconds). Writing: one body (frames where it is absent are left out); a joint without a
position is written ``0,0,0,0``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TextIO

import numpy as np

from ..errors import FormatError, TruncatedFileError
from ..model.frames import CAMERA
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V2
from ._text import cut_short, fmt_points, parse_floats, parse_int, recording_meta, require_topology

__all__ = ["TICKS_PER_SECOND", "read_kinect_csv", "write_kinect_csv"]

TICKS_PER_SECOND = 10_000_000
#: the first tick written for a take that has none of its own (1000 s of sensor time): in the
#: range of Microsoft's own files (3e10-9e10), since Microsoft's loader reads a first column
#: below 1e8 as milliseconds
DEFAULT_ORIGIN_TICKS = 10_000_000_000
_J = KINECT_V2.n_joints
_FIELDS = 1 + 4 * _J


def _frames_to_recording(ticks: list[int], rows: list[list[float]], path: str) -> Recording:
    n = len(ticks)
    data = np.asarray(rows, dtype=np.float64).reshape(n, _J, 4)
    body = Body.empty("0", n, _J)
    states = data[..., 3].astype(np.int8)
    xyz = data[..., :3]
    missing = (states == State.NOT_TRACKED) | np.all(xyz == 0.0, axis=-1)
    body.positions = np.where(missing[..., None], np.nan, xyz)
    body.states = np.where(missing, State.NOT_TRACKED, states).astype(np.int8)
    body.present[:] = True
    origin = ticks[0] if ticks else 0
    times = (np.asarray(ticks, dtype=np.int64) - origin) / TICKS_PER_SECOND
    return Recording(
        times=times,
        topology=KINECT_V2,
        bodies=[body] if n else [],
        meta=recording_meta("kinect-csv", path, CAMERA, 30.0, True, time_origin_ticks=origin),
    )


def read_kinect_csv(path: Path, text: str) -> Recording:
    where = str(path)
    ticks: list[int] = []
    rows: list[list[float]] = []
    lines = text.splitlines()
    for ln, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        fields = line.split(",")
        if fields and fields[-1].strip() == "":
            fields = fields[:-1]
        if len(fields) != _FIELDS:
            msg = f"a frame line has {len(fields)} fields"
            expected = f"{_FIELDS} fields (timestamp + 25 x (x,y,z,state))"
            if cut_short(text, ln, len(lines), len(fields), _FIELDS):
                partial = _frames_to_recording(ticks, rows, where) if ticks else None
                raise TruncatedFileError(
                    "file ends inside a frame line",
                    path=where,
                    line=ln,
                    frame=len(ticks),
                    expected=expected,
                    found=f"{len(fields)} fields",
                    partial=partial,
                )
            raise FormatError(msg, path=where, line=ln, frame=len(ticks), expected=expected)
        tick = parse_int(fields[0].strip(), path=where, line=ln, what="timestamp")
        if not 0 <= tick < 2**63:  # the SDK's TimeSpan ticks: a signed 64-bit count
            raise FormatError("timestamp out of range", path=where, line=ln, frame=len(ticks),
                              expected="0 to 2^63 - 1 (100 ns ticks)",
                              found=fields[0].strip()[:40])  # fmt: skip
        if ticks and tick <= ticks[-1]:
            raise FormatError(
                "timestamp does not increase",
                path=where,
                line=ln,
                frame=len(ticks),
                expected=f"more than {ticks[-1]}",
                found=str(tick),
            )
        values = parse_floats(fields[1:], path=where, line=ln, what="joint")
        for j in range(_J):
            state = values[4 * j + 3]
            if state not in (0.0, 1.0, 2.0):
                raise FormatError(
                    f"tracking state of {KINECT_V2.joints[j]} is not 0, 1 or 2",
                    path=where,
                    line=ln,
                    frame=len(ticks),
                    found=fields[1 + 4 * j + 3],
                )
        ticks.append(tick)
        rows.append(values)
    if not ticks:
        raise FormatError("no frames", path=where, expected="at least one frame line")
    return _frames_to_recording(ticks, rows, where)


def write_kinect_csv(rec: Recording, out: TextIO) -> None:
    """Write the recording's only body; ``FormatError`` when it has several or another topology."""
    require_topology(rec, KINECT_V2, "Kinect v2 CSV")
    if len(rec.bodies) != 1:
        raise FormatError(
            "Kinect v2 CSV holds exactly one body",
            expected="1 body (choose one)",
            parameter="body",
            found=f"{len(rec.bodies)} bodies",
        )
    body = rec.bodies[0]
    origin = int(rec.meta.get("time_origin_ticks", DEFAULT_ORIGIN_TICKS))
    if origin < 10**8:  # read back as milliseconds by Microsoft's loader: move it into range
        origin += DEFAULT_ORIGIN_TICKS
    for f in np.flatnonzero(body.present):
        tick = origin + round(float(rec.times[f]) * TICKS_PER_SECOND)
        parts = [str(tick)]
        seen = np.isfinite(body.positions[f]).all(axis=-1).tolist()
        states = body.states[f].tolist()
        for j, xyz in enumerate(fmt_points(body.positions[f])):
            parts.append(f"{xyz},{states[j]}" if seen[j] else "0,0,0,0")
        out.write(",".join(parts) + ",\n")
