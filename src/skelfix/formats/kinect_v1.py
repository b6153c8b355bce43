"""Kinect v1 research text files: UTKinect-Action3D and MSR Action3D (no tracking states).

**UTKinect** (``joints_sSS_eEE.txt``): whitespace-separated, one frame per row, 61 numbers:
the RGB/depth image index, then 20 joints × (x, y, z) in SDK 1.x order, metres, camera space.
The image index advances irregularly and repeats. Every row is kept: time is the image index at
30 images/s (the image stream's rate), and rows sharing an index are spread evenly over the
interval up to the next index (a shared index at the end gets steps of 1/30 s / count). The
index is kept in ``extras["image_index"]``. When ``actionLabel.txt`` lies beside the file, the
action segments of that sequence go into ``meta["actions"]`` as ``[label, first_index,
last_index]``.

**MSR Action3D** (``aAA_sSS_eEE_skeleton3D.txt``, real-world coordinates): 20 rows of ``x y z c``
per frame, metres, camera space, 15 frames/s, in the dataset's own joint order, reordered here
to the SDK 1.x order. ``c`` (described by the authors as unreliable) is kept in
``extras["confidence"]``.

Neither gives tracking states: every joint with a position is marked tracked and
``meta["has_states"]`` is false. A joint at exactly (0, 0, 0) has no position.

**UTKinect labels** (``actionLabel.txt``): a sequence name line (``s01_e01``) followed by
``action: first last`` lines (``NaN NaN`` when the take lacks the action);
:func:`read_utkinect_labels` reads it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import FormatError, TruncatedFileError
from ..model.frames import CAMERA
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V1
from ._text import cut_short, parse_float, parse_floats, parse_int, read_text, recording_meta

__all__ = ["MSR_ORDER", "read_msr_action3d", "read_utkinect", "read_utkinect_labels"]

_J = KINECT_V1.n_joints
_IMAGE_RATE_HZ = 30.0
# MSR Action3D joint order (1-based in its docs), as Kinect v1 names.
MSR_ORDER = (
    "ShoulderLeft", "ShoulderRight", "ShoulderCenter", "Spine", "HipLeft", "HipRight",
    "HipCenter", "ElbowLeft", "ElbowRight", "WristLeft", "WristRight", "HandLeft", "HandRight",
    "KneeLeft", "KneeRight", "AnkleLeft", "AnkleRight", "FootLeft", "FootRight", "Head",
)  # fmt: skip
_SEQ = re.compile(r"^s\d+_e\d+$")


def _body_from(xyz: npt.NDArray[Any]) -> Body:
    n = xyz.shape[0]
    body = Body.empty("0", n, _J)
    missing = np.all(xyz == 0.0, axis=-1)
    body.positions = np.where(missing[..., None], np.nan, xyz)
    body.states = np.where(missing, State.NOT_TRACKED, State.TRACKED).astype(np.int8)
    body.present[:] = True
    return body


def _utk_times(index: npt.NDArray[Any]) -> npt.NDArray[Any]:
    t = index.astype(np.float64) / _IMAGE_RATE_HZ
    out = t.copy()
    k = 0
    while k < len(t):
        m = k
        while m + 1 < len(t) and index[m + 1] == index[k]:
            m += 1
        count = m - k + 1
        if count > 1:
            span = (t[m + 1] - t[k]) if m + 1 < len(t) else 1.0 / _IMAGE_RATE_HZ
            out[k : m + 1] = t[k] + span * np.arange(count) / count
        k = m + 1
    return out


def read_utkinect(path: Path, text: str) -> Recording:
    where = str(path)
    index: list[int] = []
    rows: list[list[float]] = []
    lines = text.splitlines()
    for ln, line in enumerate(lines, start=1):
        toks = line.split()
        if not toks:
            continue
        if len(toks) != 1 + 3 * _J:
            if cut_short(text, ln, len(lines), len(toks), 1 + 3 * _J):
                partial = None
                if rows:
                    partial = _utk_recording(where, path, index, rows)
                raise TruncatedFileError(
                    "file ends inside a row",
                    path=where,
                    line=ln,
                    frame=len(rows),
                    expected="61 numbers",
                    found=f"{len(toks)} numbers",
                    partial=partial,
                )
            raise FormatError(
                "row has the wrong number of values",
                path=where,
                line=ln,
                frame=len(rows),
                expected="61 numbers (index + 20 joints x 3)",
                found=f"{len(toks)} numbers",
            )
        idx = parse_int(toks[0], path=where, line=ln, what="image index")
        if not 0 <= idx < 2**62:  # an image index, 0 on: stored as int64
            raise FormatError("image index out of range", path=where, line=ln,
                              expected="0 to 2^62", found=toks[0][:40])  # fmt: skip
        if index and idx < index[-1]:
            raise FormatError(
                "image index goes backwards",
                path=where,
                line=ln,
                expected=f">= {index[-1]}",
                found=toks[0],
            )
        index.append(idx)
        rows.append(parse_floats(toks[1:], path=where, line=ln, what="joint coordinate"))
    if not rows:
        raise FormatError("no frames", path=where, expected="rows of 61 numbers")
    return _utk_recording(where, path, index, rows)


def _utk_recording(where: str, path: Path, index: list[int], rows: list[list[float]]) -> Recording:
    xyz = np.asarray(rows).reshape(len(rows), _J, 3)
    body = _body_from(xyz)
    idx = np.asarray(index, dtype=np.int64)
    body.extras["image_index"] = idx
    meta = recording_meta("utkinect", where, CAMERA, _IMAGE_RATE_HZ, False)
    labels = path.parent / "actionLabel.txt"
    seq = path.stem.removeprefix("joints_")
    if labels.is_file():
        try:
            actions = read_utkinect_labels(labels, read_text(labels)).get(seq)
        except FormatError:
            actions = None
        if actions:
            meta["actions"] = actions
    return Recording(times=_utk_times(idx), topology=KINECT_V1, bodies=[body], meta=meta)


def read_utkinect_labels(
    path: Path, text: str
) -> dict[str, list[tuple[str, int | None, int | None]]]:
    """Action segments per sequence: ``{"s01_e01": [("walk", 252, 390), ...], ...}``."""
    where = str(path)
    out: dict[str, list[tuple[str, int | None, int | None]]] = {}
    current: list[tuple[str, int | None, int | None]] | None = None
    for ln, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s:
            continue
        if _SEQ.match(s):
            current = out.setdefault(s, [])
            continue
        label, sep, rest = s.partition(":")
        nums = rest.split()
        if not sep or len(nums) != 2 or current is None:
            raise FormatError(
                "not a UTKinect label line",
                path=where,
                line=ln,
                expected="'sNN_eNN' or 'action: first last'",
                found=s,
            )
        if [n.lower() for n in nums] == ["nan", "nan"]:
            current.append((label.strip(), None, None))  # the action is absent from the take
            continue
        first = parse_int(nums[0], path=where, line=ln, what="first frame")
        last = parse_int(nums[1], path=where, line=ln, what="last frame")
        current.append((label.strip(), first, last))
    if not out:
        raise FormatError("no sequences", path=where, expected="a line like 's01_e01'")
    return out


def read_msr_action3d(path: Path, text: str) -> Recording:
    where = str(path)
    values: list[list[float]] = []
    lines = text.splitlines()
    for ln, line in enumerate(lines, start=1):
        toks = line.split()
        if not toks:
            continue
        if len(toks) != 4:
            if cut_short(text, ln, len(lines), len(toks), 4):
                toks = []  # handled below as truncation
                break
            raise FormatError(
                "joint row has the wrong number of values",
                path=where,
                line=ln,
                frame=len(values) // _J,
                expected="4 numbers (x y z c)",
                found=f"{len(toks)} numbers",
            )
        v = parse_floats(toks[:3], path=where, line=ln, what="coordinate")
        v.append(parse_float(toks[3], path=where, line=ln, what="confidence"))
        values.append(v)
    complete = len(values) // _J
    broken = len(values) % _J != 0 or (lines and len(lines[-1].split()) not in (0, 4))
    if broken:
        partial = _msr_recording(where, values[: complete * _J]) if complete else None
        raise TruncatedFileError(
            "file ends inside a frame",
            path=where,
            line=len(lines),
            frame=complete,
            expected=f"a multiple of {_J} joint rows",
            found=f"{len(values)} rows",
            partial=partial,
        )
    if not values:
        raise FormatError("no frames", path=where, expected=f"rows of 'x y z c', {_J} per frame")
    return _msr_recording(where, values)


def _msr_recording(where: str, values: list[list[float]]) -> Recording:
    arr = np.asarray(values).reshape(-1, _J, 4)
    order = [KINECT_V1.index(n) for n in MSR_ORDER]
    xyz = np.empty((arr.shape[0], _J, 3))
    conf = np.empty((arr.shape[0], _J))
    xyz[:, order] = arr[..., :3]
    conf[:, order] = arr[..., 3]
    body = _body_from(xyz)
    body.extras["confidence"] = conf
    return Recording(
        times=np.arange(arr.shape[0]) / 15.0,
        topology=KINECT_V1,
        bodies=[body],
        meta=recording_meta("msr-action3d", where, CAMERA, 15.0, False),
    )
