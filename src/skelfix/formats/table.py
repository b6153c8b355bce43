"""The project's own CSV: tidy, one row per joint per body per frame.

Header ``frame,time_s,body,joint,x,y,z,state,provenance``:

- ``frame``: 0-based frame index, rows in ascending frame order, every frame from 0 to the last
  present; a frame without bodies is one row with ``body`` and ``joint`` empty;
- ``time_s``: seconds, the same on every row of a frame;
- ``body``: the body id (text); ``joint``: the joint's name in the topology;
- ``x,y,z``: metres, in the recording's frame; empty where the joint has no position;
- ``state``: ``tracked`` / ``inferred`` / ``not_tracked``;
- ``provenance``: empty for raw input, else ``tracked``, ``untracked``, ``fitted``,
  ``estimated``, ``predicted`` or ``swapped``.

Numbers are written as the shortest text that reads back to the same float, so a write → read
round trip is exact. The topology is the one whose joint names the file uses (every body-frame
lists every joint); give it explicitly when names are ambiguous. A file with no body at all
names no joint and reads as Kinect v2 unless a topology is given.
"""

from __future__ import annotations

import csv
import io
import itertools
from array import array
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TextIO

import numpy as np
import numpy.typing as npt

from ..errors import FormatError, TruncatedFileError
from ..model.frames import CAMERA
from ..model.recording import PROVENANCE_WORDS, STATE_WORDS, Body, FloatArray, Provenance, Recording
from ..model.skeleton import KINECT_V2, TOPOLOGIES, Topology
from ._budget import check_arrays
from ._text import (
    cut_short,
    fmt_float,
    fmt_floats,
    fmt_points,
    parse_float,
    parse_int,
    recording_meta,
)

__all__ = ["HEADER", "MAX_BODY_IDS", "TableWriter", "read_table", "write_table"]

#: distinct body ids in one take: memory is bodies × frames, so a file may not make up more
MAX_BODY_IDS = 256

HEADER = ("frame", "time_s", "body", "joint", "x", "y", "z", "state", "provenance")
_STATE_OF = {w: s for s, w in STATE_WORDS.items()}
_PROV_OF = {w: p for p, w in PROVENANCE_WORDS.items()}


def _infer_topology(names: set[str], path: str) -> Topology:
    if not names:
        return KINECT_V2  # no body in any frame: nothing tells the topology; the default
    exact = [t for t in TOPOLOGIES.values() if set(t.joints) == names]
    if len(exact) == 1:
        return exact[0]
    supersets = [t for t in TOPOLOGIES.values() if names <= set(t.joints)]
    if len(supersets) == 1:
        return supersets[0]
    if not supersets:
        sample = ", ".join(sorted(names)[:5])
        raise FormatError(
            "joint names match no known topology",
            path=path,
            found=sample,
            expected="names of one of: " + ", ".join(sorted(TOPOLOGIES)),
        )
    raise FormatError(
        "joint names fit several topologies; name one",
        path=path,
        found=", ".join(t.name for t in supersets),
    )


_Entry = tuple[int, str, str, float, float, float, int, int, int]


def _rows(text: str, where: str) -> Iterator[tuple[int, list[str], bool]]:
    """The non-empty rows after a checked header: ``(line number, fields, is the last)``,
    one at a time (the file's rows are never all held at once)."""
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise FormatError("empty file", path=where, expected="the header line") from None
    except csv.Error as e:
        raise FormatError(f"bad CSV: {e}", path=where, line=1) from None
    if tuple(h.strip() for h in header) != HEADER:
        raise FormatError("not a skelfix CSV header", path=where, line=1,
                          expected=",".join(HEADER), found=",".join(header))  # fmt: skip
    held: tuple[int, list[str]] | None = None
    try:
        for row in reader:
            if row:
                if held is not None:
                    yield held[0], held[1], False
                held = (reader.line_num, row)
    except csv.Error as e:
        raise FormatError(f"bad CSV: {e}", path=where, line=reader.line_num) from None
    if held is not None:
        yield held[0], held[1], True


class _Entries:
    """The parsed joint rows in compact columns (a few dozen bytes a row, not a tuple)."""

    def __init__(self) -> None:
        self.frame, self.body, self.joint, self.line = (array("l") for _ in range(4))
        self.xyz = array("d")
        self.state, self.prov = array("b"), array("B")
        self.bodies: dict[str, int] = {}
        self.joints: dict[str, int] = {}

    def add(self, e: _Entry, where: str) -> None:
        frame, body_id, joint, x, y, z, state, prov, ln = e
        if body_id not in self.bodies and len(self.bodies) >= MAX_BODY_IDS:
            raise FormatError(f"more than {MAX_BODY_IDS} body ids in one take", path=where,
                              line=ln, frame=frame, found=f"body {body_id}")  # fmt: skip
        self.frame.append(frame)
        self.body.append(self.bodies.setdefault(body_id, len(self.bodies)))
        self.joint.append(self.joints.setdefault(joint, len(self.joints)))
        self.line.append(ln)
        self.xyz.extend((x, y, z))
        self.state.append(state)
        self.prov.append(prov)


def _frame_time(row: list[str], ln: int, frames: list[float], where: str) -> int:
    """The row's frame (appending its time to ``frames`` when it starts a new one)."""
    frame = parse_int(row[0], path=where, line=ln, what="frame")
    t = parse_float(row[1], path=where, line=ln, what="time_s")
    if frame < 0:
        raise FormatError("a frame number is 0 or more", path=where, line=ln,
                          expected=f"frame {len(frames)}", found=row[0])  # fmt: skip
    if frame == len(frames):
        if frames and t < frames[-1]:
            raise FormatError("time goes backwards", path=where, line=ln, frame=frame,
                              expected=f"time_s >= {frames[-1]}", found=row[1])  # fmt: skip
        frames.append(t)
    elif frame != len(frames) - 1:
        expected = f"frame {len(frames) - 1} or {len(frames)}"
        raise FormatError("frames out of order", path=where, line=ln, expected=expected,
                          found=row[0])  # fmt: skip
    elif t != frames[-1]:
        raise FormatError("time_s differs within one frame", path=where, line=ln, frame=frame,
                          expected=repr(frames[-1]), found=row[1])  # fmt: skip
    return frame


def _joint_entry(row: list[str], ln: int, frame: int, where: str) -> _Entry | None:
    """One joint row parsed (None for the row of a frame without bodies)."""
    body_id, joint = row[2], row[3]
    if body_id == "" and joint == "":
        return None
    if body_id == "" or joint == "":
        raise FormatError("body and joint must both be given", path=where, line=ln)
    xyz_text = row[4:7]
    if all(v.strip() == "" for v in xyz_text):
        x, y, z = np.nan, np.nan, np.nan
    else:
        x, y, z = (parse_float(v, path=where, line=ln, what=n)
                   for v, n in zip(xyz_text, "xyz", strict=True))  # fmt: skip
    state = _STATE_OF.get(row[7].strip())
    if state is None:
        raise FormatError("unknown state", path=where, line=ln,
                          expected="tracked, inferred or not_tracked", found=row[7])  # fmt: skip
    prov = _PROV_OF.get(row[8].strip())
    if prov is None:
        known = "empty or one of " + ", ".join(w for w in _PROV_OF if w)
        raise FormatError("unknown provenance", path=where, line=ln, expected=known,
                          found=row[8])  # fmt: skip
    return (frame, body_id, joint, x, y, z, state, prov, ln)


def _bodies(entries: _Entries, n: int, topo: Topology, where: str,
            text_bytes: int) -> list[Body]:  # fmt: skip
    """The parsed rows as bodies of ``n`` frames (a joint given twice is an error), within the
    allowance of a file of ``text_bytes`` (:mod:`._budget`)."""
    to_topo = np.zeros(len(entries.joints), dtype=np.intp)
    for name, k in entries.joints.items():
        try:
            to_topo[k] = topo.index(name)
        except KeyError:
            first = int(np.flatnonzero(np.frombuffer(entries.joint, dtype=np.int_) == k)[0])
            raise FormatError(f"joint {name!r} is not in topology {topo.name}", path=where,
                              line=int(entries.line[first])) from None  # fmt: skip
    frame = np.frombuffer(entries.frame, dtype=np.int_)
    body = np.frombuffer(entries.body, dtype=np.int_)
    joint = to_topo[np.frombuffer(entries.joint, dtype=np.int_)]
    key = (frame.astype(np.int64) * len(entries.bodies) + body) * topo.n_joints + joint
    order = np.argsort(key, kind="stable")
    dup = np.flatnonzero(np.diff(key[order]) == 0)
    if dup.size:
        k = int(order[dup[0] + 1])
        name = next(nm for nm, i in entries.joints.items() if to_topo[i] == joint[k])
        bid = next(b for b, i in entries.bodies.items() if i == body[k])
        raise FormatError(f"{name} of body {bid} given twice", path=where,
                          line=int(entries.line[k]))  # fmt: skip
    xyz = np.frombuffer(entries.xyz, dtype=np.float64).reshape(-1, 3)
    state = np.frombuffer(entries.state, dtype=np.int8)
    prov = np.frombuffer(entries.prov, dtype=np.uint8)
    check_arrays(len(entries.bodies) * n * (topo.n_joints * (3 * 8 + 2) + 1), text_bytes,
                 f"{len(entries.bodies)} bodies over {n:,} frames", where)  # fmt: skip
    out = []
    for bid, i in entries.bodies.items():
        rows = body == i
        b = Body.empty(bid, n, topo.n_joints)
        f, j = frame[rows], joint[rows]
        b.present[f] = True
        b.positions[f, j] = xyz[rows]
        b.states[f, j] = state[rows]
        if np.any(prov[rows] != Provenance.NONE):
            b.provenance = np.zeros((n, topo.n_joints), dtype=np.uint8)
            b.provenance[f, j] = prov[rows]
        out.append(b)
    return out


def read_table(path: Path, text: str, topology: Topology | None = None) -> Recording:
    where = str(path)
    # Parse rows into per-frame records before knowing the topology.
    frames: list[float] = []
    entries = _Entries()
    for ln, row, last in _rows(text, where):
        if len(row) != len(HEADER):
            if last and cut_short(text, 1, 1, len(row), len(HEADER)):
                partial = None
                if len(frames) > 1:
                    kept = text[: _line_start(text, ln)]
                    partial = read_table(path, kept, topology).take(slice(0, len(frames) - 1))
                raise TruncatedFileError(
                    "file ends inside a row", path=where, line=ln,
                    frame=max(len(frames) - 1, 0), expected=f"{len(HEADER)} fields",
                    found=f"{len(row)} fields", partial=partial,
                )  # fmt: skip
            raise FormatError(
                "row has the wrong number of fields", path=where, line=ln,
                expected=f"{len(HEADER)} fields", found=f"{len(row)} fields",
            )  # fmt: skip
        entry = _joint_entry(row, ln, _frame_time(row, ln, frames, where), where)
        if entry is not None:
            entries.add(entry, where)
    if not frames:
        raise FormatError("no rows after the header", path=where, expected="at least one frame")
    topo = topology if topology is not None else _infer_topology(set(entries.joints), where)
    return Recording(
        times=np.asarray(frames),
        topology=topo,
        bodies=_bodies(entries, len(frames), topo, where, len(text)),
        meta=recording_meta("skelfix-csv", where, CAMERA, None, True),
    )


def _line_start(text: str, line: int) -> int:
    """The offset where 1-based ``line`` starts."""
    pos = 0
    for _ in range(line - 1):
        pos = text.index("\n", pos) + 1
    return pos


#: the end of a row (``,state,provenance`` and the newline) by state and provenance code; the
#: last column: no provenance (raw input)
_TAILS = np.array(
    [[f",{STATE_WORDS.get(st, '')},{PROVENANCE_WORDS.get(pv, '')}\n" for pv in
      range(max(PROVENANCE_WORDS) + 1)] + [f",{STATE_WORDS.get(st, '')},\n"]
     for st in range(max(STATE_WORDS) + 1)], dtype=object,
)  # fmt: skip
#: frames formatted together by :func:`write_table` (bounds the text held in memory)
_CHUNK_FRAMES = 2048


#: one row of the table as the four pieces that make it (frame, time and body; the joint's
#: name; ``x,y,z``; state, provenance and the newline)
_Row = tuple[str, str, str, str]


def _csv_field(text: str) -> str:
    """``text`` as one CSV field, quoted as the standard ``csv`` module quotes it (a comma or a
    quote inside): the id reads back as it was, in any CSV reader. A line break (which no
    camera's id has, and ingest refuses) becomes ``_``: a row is one line."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow([text.replace("\r", "_").replace("\n", "_")])
    return buf.getvalue()


def _body_rows(frames: Sequence[str], times: Sequence[str], bid: str, names: Sequence[str],
               pos: FloatArray, states: npt.NDArray[np.int8],
               prov: npt.NDArray[np.uint8] | None) -> list[_Row]:  # fmt: skip
    """One body's rows over ``n`` frames, frame by frame (``J`` rows a frame): ``frames`` and
    ``times`` ``(n,)`` as text, ``pos`` ``(n, J, 3)``, ``states``/``prov`` ``(n, J)``. The
    pieces are joined once, with every other body's, where the text is written (no string is
    made per row)."""
    n, j = states.shape
    bid = _csv_field(bid)
    cols = prov.reshape(-1) if prov is not None else _TAILS.shape[1] - 1
    tails = _TAILS[states.reshape(-1), cols].tolist()
    starts = [f"{f},{t},{bid}," for f, t in zip(frames, times, strict=True)]
    return list(zip([s for s in starts for _ in range(j)], [f"{name}," for name in names] * n,
                    fmt_points(pos), tails, strict=True))  # fmt: skip


def _text(rows: Sequence[tuple[str, ...]]) -> str:
    return "".join(itertools.chain.from_iterable(rows))


class TableWriter:
    """Writes a skelfix CSV frame by frame (``serve --record``; :func:`write_table` writes a
    whole recording with the same rows).

    ``write_frame`` takes the bodies present in one frame: ``(id, positions (J, 3) m, states
    (J,), provenance (J,) or None)``; frames are numbered in the order they are written.
    """

    def __init__(self, out: TextIO, topology: Topology) -> None:
        self.out = out
        self.names = topology.joints
        self.frame = 0
        out.write(",".join(HEADER) + "\n")

    def write_frame(
        self,
        t: float,
        bodies: Sequence[
            tuple[str, FloatArray, npt.NDArray[np.int8], npt.NDArray[np.uint8] | None]
        ],
    ) -> None:
        f, ts = str(self.frame), fmt_float(t)
        self.frame += 1
        if not bodies:
            self.out.write(f"{f},{ts},,,,,,,\n")
            return
        self.out.write("".join(
            _text(_body_rows([f], [ts], bid, self.names, np.asarray(pos)[None],
                             np.asarray(states)[None],
                             None if prov is None else np.asarray(prov)[None]))
            for bid, pos, states, prov in bodies
        ))  # fmt: skip


def write_table(rec: Recording, out: TextIO) -> None:
    """The whole recording, :data:`_CHUNK_FRAMES` frames at a time (rows as
    :meth:`TableWriter.write_frame` writes them)."""
    writer = TableWriter(out, rec.topology)
    times = fmt_floats(rec.times)
    j = rec.topology.n_joints
    for c0 in range(0, rec.n_frames, _CHUNK_FRAMES):
        c1 = min(c0 + _CHUNK_FRAMES, rec.n_frames)
        per_body = []  # each body's rows in the chunk, and where each frame's rows start
        for b in rec.bodies:
            idx = c0 + np.flatnonzero(b.present[c0:c1])
            prov = b.provenance[idx] if b.provenance is not None else None
            frames = idx.tolist()
            rows = _body_rows([str(f) for f in frames], [times[f] for f in frames], b.id,
                              writer.names, b.positions[idx], b.states[idx], prov)  # fmt: skip
            per_body.append((dict(zip(frames, range(0, len(rows), j), strict=True)), rows))
        if len(per_body) == 1 and len(per_body[0][0]) == c1 - c0:  # one body, every frame
            out.write(_text(per_body[0][1]))
            continue
        pieces: list[tuple[str, ...]] = []
        for f in range(c0, c1):
            n_before = len(pieces)
            for at, rows in per_body:
                if f in at:
                    pieces += rows[at[f] : at[f] + j]
            if len(pieces) == n_before:  # no body in this frame
                pieces.append((f"{f},{times[f]},,,,,,,\n",))
        out.write(_text(pieces))
    writer.frame = rec.n_frames
