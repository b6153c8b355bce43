"""NTU RGB+D ``.skeleton`` files (Kinect v2, plain text, no timestamps: 30 Hz nominal).

Layout: line 1 the frame count; per frame the body count (0 is legal); per body a 10-field info
line ``bodyID clippedEdges handLeftConfidence handLeftState handRightConfidence handRightState
isRestricted leanX leanY trackingState``, a joint-count line (25) and 25 joint lines ``x y z depthX
depthY colorX colorY orientationW orientationX orientationY orientationZ trackingState``. Lines
are split on whitespace, so CRLF and LF both read.

Bodies are matched across frames by ``bodyID`` (the 64-bit Kinect tracking id, kept as decimal
text in ``Body.id``). Per-joint extras kept for writing back: ``depth_xy`` ``(T, J, 2)`` pixels,
``color_xy`` ``(T, J, 2)`` pixels, ``orientation_wxyz`` ``(T, J, 4)``; per frame ``ntu_info``
``(T, 9)``: the info line after ``bodyID``. A joint with state 0 has no position (NaN).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import numpy.typing as npt

from ..errors import FormatError, TruncatedFileError
from ..model.frames import CAMERA
from ..model.jit import COMPILED, Arr, jit
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V2
from ._budget import check_arrays
from ._scan import NOT_INT, scan_numbers
from ._text import (
    cut_short,
    fmt_float,
    fmt_floats,
    parse_floats,
    parse_int,
    recording_meta,
    require_topology,
)

__all__ = ["NTU_RATE_HZ", "read_ntu", "write_ntu"]

log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]
#: NTU files have no timestamps: frames are 1/30 s apart
NTU_RATE_HZ = 30.0
_J = KINECT_V2.n_joints
_INFO_INT = (True, True, True, True, True, True, False, False, True)  # after bodyID
_MAX_BODIES = 64
#: distinct body ids in one take (NTU takes have a handful)
_MAX_BODY_IDS = 64
#: bytes a body's arrays take per frame: positions, state, depth and colour pixels, orientation
#: (float64 and int8 per joint), the body's info line and its presence
_BODY_FRAME_BYTES = _J * (3 * 8 + 1 + 2 * 8 + 2 * 8 + 4 * 8) + 9 * 8 + 1


class _Lines:
    """Non-blank lines as token lists, with 1-based line numbers."""

    def __init__(self, text: str, path: str) -> None:
        self.lines = text.splitlines()
        self.k = 0
        self.path = path
        self.frame = 0
        self.text = text
        #: what was read before a truncation (built only when one happens)
        self.partial: Callable[[], Recording | None] = lambda: None

    def next(self, expected: str) -> tuple[int, list[str]]:
        while self.k < len(self.lines):
            self.k += 1
            toks = self.lines[self.k - 1].split()
            if toks:
                return self.k, toks
        raise TruncatedFileError(
            "file ends early",
            path=self.path,
            line=len(self.lines) + 1,
            frame=self.frame,
            expected=expected,
            found="end of file",
            partial=self.partial(),
        )

    def cut(self, ln: int, found: int, expected: int) -> bool:
        """Whether line ``ln`` (short by fields) is where the file was cut off."""
        return cut_short(self.text, ln, len(self.lines), found, expected)

    def rest_is_blank(self) -> int | None:
        for k in range(self.k, len(self.lines)):
            if self.lines[k].strip():
                return k + 1
        return None


def _count(lines: _Lines, what: str, limit: int) -> int:
    ln, toks = lines.next(what)
    if len(toks) != 1:
        raise FormatError(
            f"expected {what}",
            path=lines.path,
            line=ln,
            frame=lines.frame,
            expected="one integer",
            found=" ".join(toks),
        )
    n = parse_int(toks[0], path=lines.path, line=ln, what=what)
    if n < 0 or n > limit:
        raise FormatError(
            f"{what} out of range",
            path=lines.path,
            line=ln,
            frame=lines.frame,
            expected=f"0..{limit}",
            found=toks[0],
        )
    return n


class _Builder:
    """Bodies that grow with the frames actually read (never with what the header claims):
    capacity doubles as needed, and all of it stays within the file's allowance
    (:mod:`._budget`)."""

    def __init__(self, n_frames: int, text: str, where: str) -> None:
        self.n = min(n_frames, 256)
        self.bodies: dict[str, Body] = {}
        self.text_bytes, self.where = len(text), where
        # The frames the take will have if the file holds what it says (a frame takes a line).
        self.frames_bound = min(n_frames, text.count("\n") + 1)

    def _check(self, n_bodies: int, n_frames: int) -> None:
        check_arrays(n_bodies * n_frames * _BODY_FRAME_BYTES, self.text_bytes,
                     f"{n_bodies} bodies over {n_frames:,} frames", self.where)  # fmt: skip

    def grow(self, frame: int) -> None:
        """Make room for ``frame`` in every body."""
        if frame < self.n:
            return
        new = max(2 * self.n, frame + 1)
        self._check(len(self.bodies), new)
        for b in self.bodies.values():
            _resize(b, new)
        self.n = new

    def body(self, body_id: str, where: str, line: int, frame: int) -> Body:
        b = self.bodies.get(body_id)
        if b is None:
            if len(self.bodies) >= _MAX_BODY_IDS:
                raise FormatError(f"more than {_MAX_BODY_IDS} body ids in one take", path=where,
                                  line=line, frame=frame, found=f"body {body_id}")  # fmt: skip
            self._check(len(self.bodies) + 1, max(self.n, self.frames_bound))
            b = Body.empty(body_id, self.n, _J)
            b.extras = {
                "depth_xy": np.zeros((self.n, _J, 2)),
                "color_xy": np.zeros((self.n, _J, 2)),
                "orientation_wxyz": np.zeros((self.n, _J, 4)),
                "ntu_info": np.zeros((self.n, 9)),
            }
            self.bodies[body_id] = b
        return b

    def recording(self, n_frames: int, path: str) -> Recording:
        bodies = [b.take(slice(0, n_frames)) for b in self.bodies.values()]
        return Recording(
            times=np.arange(n_frames) / NTU_RATE_HZ,
            topology=KINECT_V2,
            bodies=[b for b in bodies if b.present.any()],
            meta=recording_meta("ntu", path, CAMERA, 30.0, True),
        )


def _resize(b: Body, n: int) -> None:
    """Body ``b``'s arrays to ``n`` frames, the new ones absent."""
    old = b.positions.shape[0]

    def grown(a: npt.NDArray[Any], fill: float) -> npt.NDArray[Any]:
        out = np.full((n, *a.shape[1:]), fill, dtype=a.dtype)
        out[:old] = a
        return out

    b.positions = grown(b.positions, np.nan)
    b.states = grown(b.states, 0)
    b.present = grown(b.present, False)
    b.extras = {k: grown(v, 0.0) for k, v in b.extras.items()}


@jit
def _layout(counts: Arr, ints: Arr, n_numbers: int, max_bodies: int,
            n_joints: int) -> tuple[int, Arr, Arr, Arr]:  # fmt: skip
    """The layout of a scanned NTU file (``counts`` tokens per line, ``ints`` each token's
    integer value): ``(frames, frame, body id, token offset of the info line)`` per body-frame;
    frames ``-1`` at the first line out of its place (the careful reader then says which)."""
    cap = counts.shape[0] // (n_joints + 2) + 1
    frame = np.empty(cap, dtype=np.int64)
    ids = np.empty(cap, dtype=np.int64)
    starts = np.empty(cap, dtype=np.int64)
    bad = (-1, frame[:0], ids[:0], starts[:0])
    n_lines = counts.shape[0]
    if n_lines == 0 or counts[0] != 1 or ints[0] == NOT_INT:
        return bad
    n_frames = ints[0]
    if not 0 <= n_frames <= 10_000_000:
        return bad
    li, t, k = 1, 1, 0
    per_body = 10 + 1 + n_joints * 12
    for f in range(n_frames):
        if li >= n_lines or counts[li] != 1 or ints[t] == NOT_INT:
            return bad
        n_bodies = ints[t]
        li, t = li + 1, t + 1
        if not 0 <= n_bodies <= max_bodies:
            return bad
        first = k
        for _ in range(n_bodies):
            if li + 2 + n_joints > n_lines or k >= cap:
                return bad
            if counts[li] != 10 or counts[li + 1] != 1 or ints[t + 10] != n_joints:
                return bad
            for q in range(li + 2, li + 2 + n_joints):
                if counts[q] != 12:
                    return bad
            if ints[t] == NOT_INT:
                return bad
            for q in range(first, k):
                if ids[q] == ints[t]:
                    return bad  # one body twice in a frame
            frame[k], ids[k], starts[k] = f, ints[t], t
            k += 1
            li, t = li + 2 + n_joints, t + per_body
    if li != n_lines or t != n_numbers:
        return bad
    return n_frames, frame[:k], ids[:k], starts[:k]


@jit
def _fill(numbers: Arr, starts: Arr, slot: Arr, frame: Arr, pos: Arr, states: Arr,
          present: Arr, depth: Arr, color: Arr, orient: Arr, info: Arr) -> bool:  # fmt: skip
    """Each body-frame ``k``'s numbers (after its id: 9 info values, the joint count, a row of
    12 per joint) into body ``slot[k]``'s arrays ``(B, F, ...)`` at ``frame[k]`` (``pos`` NaN
    and the state ``NOT_TRACKED`` where the file has state 0 or the point 0, 0, 0); ``False``
    at a value that is not finite or a state not 0-2."""
    n_joints = pos.shape[2]
    for k in range(starts.shape[0]):
        s, f, t = slot[k], frame[k], starts[k] + 1
        present[s, f] = True
        for q in range(10 + 12 * n_joints):
            if not math.isfinite(numbers[t + q]):
                return False
        for q in range(9):
            info[s, f, q] = numbers[t + q]
        for j in range(n_joints):
            r = t + 10 + 12 * j
            x, y, z, st = numbers[r], numbers[r + 1], numbers[r + 2], numbers[r + 11]
            if not (st == 0.0 or st == 1.0 or st == 2.0):
                return False
            lost = st == 0.0 or (x == 0.0 and y == 0.0 and z == 0.0)
            pos[s, f, j, 0] = math.nan if lost else x
            pos[s, f, j, 1] = math.nan if lost else y
            pos[s, f, j, 2] = math.nan if lost else z
            states[s, f, j] = 0 if lost else int(st)
            depth[s, f, j, 0], depth[s, f, j, 1] = numbers[r + 3], numbers[r + 4]
            color[s, f, j, 0], color[s, f, j, 1] = numbers[r + 5], numbers[r + 6]
            for q in range(4):
                orient[s, f, j, q] = numbers[r + 7 + q]
    return True


def _read_fast(text: str, where: str) -> Recording | None:
    """A well-formed file in one compiled pass over its numbers (:mod:`._scan`); ``None`` at
    the first thing out of the ordinary (the careful reader then says what and where, or reads
    what it can). Gives exactly what the careful reader gives for a well-formed file."""
    if not COMPILED:
        return None  # interpreted, the byte-by-byte scan would be the slow path
    scanned = scan_numbers(text)
    if scanned is None:
        return None
    numbers, ints, counts = scanned
    n_frames, frame, ids_int, starts = _layout(counts, ints, len(numbers), _MAX_BODIES, _J)
    if n_frames < 0:
        return None
    # Body ids in the order they first appear; each body-frame's slot among them.
    uniq, first, slot = np.unique(ids_int, return_index=True, return_inverse=True)
    order = np.argsort(first)
    if len(order) > _MAX_BODY_IDS:
        return None
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    slot, ids = rank[slot], [str(int(uniq[o])) for o in order]
    nb = len(ids)
    check_arrays(nb * n_frames * _BODY_FRAME_BYTES, len(text),
                 f"{nb} bodies over {n_frames:,} frames", where)  # fmt: skip
    pos = np.full((nb, n_frames, _J, 3), np.nan)
    states = np.zeros((nb, n_frames, _J), dtype=np.int8)
    present = np.zeros((nb, n_frames), dtype=bool)
    extras = (np.zeros((nb, n_frames, _J, 2)), np.zeros((nb, n_frames, _J, 2)),
              np.zeros((nb, n_frames, _J, 4)), np.zeros((nb, n_frames, 9)))  # fmt: skip
    if not _fill(numbers, starts, slot, frame, pos, states, present, *extras):
        return None
    bodies = []
    for k, bid in enumerate(ids):
        b = Body(bid, pos[k], states[k], present[k])
        b.extras = {"depth_xy": extras[0][k], "color_xy": extras[1][k],
                    "orientation_wxyz": extras[2][k], "ntu_info": extras[3][k]}  # fmt: skip
        bodies.append(b)
    return Recording(
        times=np.arange(n_frames) / NTU_RATE_HZ, topology=KINECT_V2,
        bodies=[b for b in bodies if b.present.any()],
        meta=recording_meta("ntu", where, CAMERA, 30.0, True),
    )  # fmt: skip


def read_ntu(path: Path, text: str) -> Recording:
    where = str(path)
    fast = _read_fast(text, where)
    if fast is not None:
        return fast
    return _read_careful(text, where)


def _read_careful(text: str, where: str) -> Recording:
    lines = _Lines(text, where)
    if not text.strip():
        raise FormatError("empty file", path=where, expected="the frame count on line 1")
    n_frames = _count(lines, "frame count", 10_000_000)
    build = _Builder(n_frames, text, where)
    for f in range(n_frames):
        lines.frame = f
        lines.partial = lambda f=f: build.recording(f, where) if f else None  # type: ignore[misc]
        build.grow(f)
        n_bodies = _count(lines, "body count", _MAX_BODIES)
        seen: set[str] = set()
        for _ in range(n_bodies):
            ln, info = lines.next("a body info line")
            if len(info) != 10:
                raise FormatError(
                    "body info line has the wrong number of fields",
                    path=where,
                    line=ln,
                    frame=f,
                    expected="10 fields",
                    found=f"{len(info)} fields",
                )
            body_id = str(parse_int(info[0], path=where, line=ln, what="bodyID"))
            if body_id in seen:
                raise FormatError(
                    f"body {body_id} appears twice in one frame", path=where, line=ln, frame=f
                )
            seen.add(body_id)
            info_vals = parse_floats(info[1:], path=where, line=ln, what="body info")
            _read_joints(lines, build.body(body_id, where, ln, f), f, info_vals, where)
    extra = lines.rest_is_blank()
    if extra is not None:
        raise FormatError(
            "content after the last frame",
            path=where,
            line=extra,
            expected=f"{n_frames} frames as declared on line 1",
        )
    return build.recording(n_frames, where)


def _read_joints(lines: _Lines, body: Body, f: int, info_vals: list[float], where: str) -> None:
    """One body's joint count and 25 joint lines of frame ``f`` into ``body``."""
    n_joints = _count(lines, "joint count", 1000)
    if n_joints != _J:
        raise FormatError(
            "wrong joint count",
            path=where,
            line=lines.k,
            frame=f,
            expected=str(_J),
            found=str(n_joints),
        )
    body.present[f] = True
    body.extras["ntu_info"][f] = info_vals
    for j in range(_J):
        ln, toks = lines.next(f"joint line for {KINECT_V2.joints[j]}")
        if len(toks) != 12 and lines.cut(ln, len(toks), 12):
            raise TruncatedFileError(
                "file ends inside a joint line", path=where, line=ln, frame=f,
                expected="12 fields", found=f"{len(toks)} fields", partial=lines.partial(),
            )  # fmt: skip
        if len(toks) != 12:
            raise FormatError(
                f"joint line for {KINECT_V2.joints[j]} has {len(toks)} fields",
                path=where,
                line=ln,
                frame=f,
                expected="12 fields",
            )
        v = parse_floats(toks, path=where, line=ln, what=KINECT_V2.joints[j])
        state = v[11]
        if state not in (0.0, 1.0, 2.0):
            raise FormatError(
                f"tracking state of {KINECT_V2.joints[j]} is not 0, 1 or 2",
                path=where,
                line=ln,
                frame=f,
                found=toks[11],
            )
        xyz = v[0:3]
        if state == State.NOT_TRACKED or xyz == [0.0, 0.0, 0.0]:
            body.states[f, j] = State.NOT_TRACKED
        else:
            body.positions[f, j] = xyz
            body.states[f, j] = int(state)
        body.extras["depth_xy"][f, j] = v[3:5]
        body.extras["color_xy"][f, j] = v[5:7]
        body.extras["orientation_wxyz"][f, j] = v[7:11]


def _ntu_id(body_id: str, k: int) -> str:
    return body_id if body_id.isdigit() else str(k + 1)


def _slots(times: FloatArray) -> tuple[npt.NDArray[np.intp], int]:
    """Each frame's 30 Hz slot from the first frame, and how many frames share a slot (NTU has
    no timestamps: a dropped frame keeps its slot, empty; a faster take keeps one per slot)."""
    slot = np.rint((times - times[0]) * NTU_RATE_HZ).astype(np.intp) if len(times) else times
    return np.asarray(slot, dtype=np.intp), int(len(slot) - len(np.unique(slot)))


def write_ntu(rec: Recording, out: TextIO) -> None:
    """Write every body, a frame per 30 Hz slot (a slot without a frame is written with no
    body); missing extras are written as zeros, unknown ids as 1, 2, ..."""
    require_topology(rec, KINECT_V2, "NTU .skeleton")
    zeros = {"depth_xy": 2, "color_xy": 2, "orientation_wxyz": 4}
    slots, shared = _slots(np.asarray(rec.times, dtype=np.float64))
    if shared:
        log.warning("NTU is 30 Hz without timestamps: %d frames sharing a slot were left out",
                    shared)  # fmt: skip
    frame_at = np.full(int(slots.max()) + 1 if len(slots) else 0, -1)
    for f in range(len(slots) - 1, -1, -1):
        frame_at[slots[f]] = f  # the first frame of each slot
    out.write(f"{len(frame_at)}\n")
    for f in map(int, frame_at):
        here = [(k, b) for k, b in enumerate(rec.bodies) if f >= 0 and b.present[f]]
        out.write(f"{len(here)}\n")
        for k, b in here:
            info = b.extras.get("ntu_info")
            vals = info[f] if info is not None else np.array([0, 0, 0, 0, 0, 0, 0, 0, 2.0])
            text = [
                str(int(v)) if is_int else fmt_float(v)
                for v, is_int in zip(vals, _INFO_INT, strict=True)
            ]
            out.write(_ntu_id(b.id, k) + " " + " ".join(text) + "\n")
            out.write(f"{_J}\n")
            # Per joint: x y z, depth x y, colour x y, orientation w x y z (zeros if unknown).
            cols = np.zeros((_J, 11))
            seen = np.isfinite(b.positions[f]).all(axis=-1)
            cols[seen, :3] = b.positions[f][seen]
            at = 3
            for name, width in zeros.items():
                arr = b.extras.get(name)
                if arr is not None:
                    cols[:, at : at + width] = arr[f]
                at += width
            tokens = fmt_floats(cols)
            states = np.where(seen, b.states[f], 0).tolist()
            out.write("".join(" ".join(tokens[j * 11 : (j + 1) * 11]) + f" {states[j]}\n"
                              for j in range(_J)))  # fmt: skip
