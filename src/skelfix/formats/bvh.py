"""BVH (Biovision hierarchy) motion files: hierarchy, channels in any order, forward kinematics.

The file brings its own topology: every ``ROOT``/``JOINT`` becomes a joint, and every
``End Site`` a joint named ``<parent>_End`` (so a head top or a fingertip has a position). The
topology is named ``bvh:<file name>``.

Conventions (those of BVH as written by MotionBuilder, cgspeed and Blender):

- a joint's local transform is a translation followed by the rotations in the order its
  ``CHANNELS`` list them: ``Zrotation Yrotation Xrotation`` means ``R = Rz · Ry · Rx``; angles in
  degrees;
- position channels, where present, give the joint's translation (the ``OFFSET`` is the rest
  value and is then not added); otherwise the translation is the ``OFFSET``;
- a joint's world position is its parent's world transform applied to its translation.

BVH declares no unit. The caller passes ``unit_m`` (metres per file unit); the default is the
CMU "ASF unit" of the CMU motion-capture database conversions, (1/0.45) · 2.54 / 100 ≈ 0.05644 m,
except for files whose joints carry every Kinect v2 joint name (skelfix's own exports), which
are in metres.
Positions are in the file's frame (+Y up for CMU files), ``meta["frame"] == WORLD``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError, FormatError, TruncatedFileError
from ..model.frames import WORLD
from ..model.recording import Body, Recording, State
from ..model.rotations import axis_rotation
from ..model.skeleton import KINECT_V2, Topology
from ._budget import check_arrays
from ._text import cut_short, parse_float, parse_floats, parse_int, recording_meta

__all__ = ["CMU_UNIT_M", "BvhJoint", "parse_bvh_hierarchy", "read_bvh"]

CMU_UNIT_M = (1.0 / 0.45) * 2.54 / 100.0
#: bytes a joint takes per frame while the file is read: its position and rotation in forward
#: kinematics, the body's position, state and more (float64)
_JOINT_FRAME_BYTES = (3 + 9 + 3) * 8 + 2
_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


@dataclass
class BvhJoint:
    """One joint of a BVH hierarchy (an ``End Site`` has no channels)."""

    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: list[str] = field(default_factory=list)
    first_channel: int = 0


class _Tokens:
    def __init__(self, text: str, path: str) -> None:
        self.path = path
        self.toks: list[tuple[str, int]] = []
        self.lines = text.splitlines()
        self.motion_line = len(self.lines)
        for ln, line in enumerate(self.lines, start=1):
            words = line.split()
            if words and words[0] == "MOTION":
                self.motion_line = ln - 1
                self.toks.append(("MOTION", ln))
                break
            self.toks.extend((w, ln) for w in words)
        self.k = 0

    def next(self, expected: str) -> tuple[str, int]:
        if self.k >= len(self.toks):
            line = self.toks[-1][1] if self.toks else 1
            raise TruncatedFileError(
                "file ends inside the hierarchy",
                path=self.path,
                line=line,
                expected=expected,
                found="end of file",
            )
        self.k += 1
        return self.toks[self.k - 1]

    def peek(self) -> tuple[str, int]:
        """The next word, left to be read (the end of the file as for :meth:`next`)."""
        tok = self.next("CHANNELS, JOINT, End Site or }")
        self.k -= 1
        return tok

    def number(self, what: str) -> float:
        tok, ln = self.next("a number")
        return parse_float(tok, path=self.path, line=ln, what=what)

    def expect(self, word: str) -> int:
        tok, ln = self.next(word)
        if tok != word:
            raise FormatError("unexpected word", path=self.path, line=ln, expected=word, found=tok)
        return ln


def _joint_head(tk: _Tokens, name: str, parent: int, joints: list[BvhJoint], n_ch: int) -> int:
    """A joint's ``{``, OFFSET and CHANNELS (appended to ``joints``); the channel count after."""
    tk.expect("{")
    tk.expect("OFFSET")
    off = [tk.number("OFFSET") for _ in range(3)]
    joint = BvhJoint(name, parent, (off[0], off[1], off[2]))
    joints.append(joint)
    tok, ln = tk.peek()
    if tok != "CHANNELS":
        return n_ch
    tk.next("CHANNELS")
    count_tok, ln = tk.next("a channel count")
    count = parse_int(count_tok, path=tk.path, line=ln, what="channel count")
    if not 0 <= count <= 6:
        raise FormatError(
            "channel count out of range",
            path=tk.path,
            line=ln,
            expected="0..6",
            found=count_tok,
        )
    for _ in range(count):
        ch, ln = tk.next("a channel name")
        if ch not in _CHANNELS:
            raise FormatError(
                "unknown channel",
                path=tk.path,
                line=ln,
                expected=" / ".join(_CHANNELS),
                found=ch,
            )
        joint.channels.append(ch)
    if len(set(joint.channels)) != len(joint.channels):
        raise FormatError(f"joint {name} repeats a channel", path=tk.path, line=ln)
    joint.first_channel = n_ch
    return n_ch + count


def _parse_joints(tk: _Tokens, name: str, joints: list[BvhJoint]) -> int:
    """The ROOT and every joint below it, however deep (an explicit stack of the open joints,
    not Python's call stack); returns the channel count."""
    n_ch = _joint_head(tk, name, -1, joints, 0)
    open_joints = [0]  # indices into ``joints`` of the joints whose ``}`` is still to come
    while open_joints:
        me = open_joints[-1]
        tok, ln = tk.next("JOINT, End Site or }")
        if tok == "}":
            open_joints.pop()
        elif tok == "JOINT":
            child, ln = tk.next("a joint name")
            n_ch = _joint_head(tk, child, me, joints, n_ch)
            open_joints.append(len(joints) - 1)
        elif tok == "End":
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            vals = [tk.number("End Site OFFSET") for _ in range(3)]
            tk.expect("}")
            joints.append(BvhJoint(f"{joints[me].name}_End", me, (vals[0], vals[1], vals[2])))
        else:
            raise FormatError(
                "unexpected word in a joint",
                path=tk.path,
                line=ln,
                expected="JOINT, End Site or }",
                found=tok,
            )
    return n_ch


def parse_bvh_hierarchy(text: str, path: str = "<input>") -> tuple[list[BvhJoint], int, _Tokens]:
    """Parse the HIERARCHY section: joints in file order and the total channel count."""
    tk = _Tokens(text, path)
    if not tk.toks:
        raise FormatError("empty file", path=path, expected="HIERARCHY")
    tk.expect("HIERARCHY")
    tk.expect("ROOT")
    name, _ = tk.next("the root's name")
    joints: list[BvhJoint] = []
    n_ch = _parse_joints(tk, name, joints)
    tok, ln = tk.next("MOTION")
    if tok != "MOTION":
        raise FormatError(
            "one ROOT per file is supported", path=path, line=ln, expected="MOTION", found=tok
        )
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise FormatError("joint names repeat", path=path)
    return joints, n_ch, tk


def forward_kinematics(
    joints: list[BvhJoint], motion: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """World positions of every joint.

    Args:
        joints: the hierarchy, parents before children.
        motion: ``(T, C)`` channel values (file units, degrees).

    Returns:
        ``(T, J, 3)`` positions in file units.
    """
    n = motion.shape[0]
    pos = np.zeros((n, len(joints), 3))
    rot = np.zeros((n, len(joints), 3, 3))
    for j, jt in enumerate(joints):
        trans = np.broadcast_to(np.asarray(jt.offset), (n, 3)).copy()
        r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        has_pos = False
        for k, ch in enumerate(jt.channels):
            v = motion[:, jt.first_channel + k]
            if ch.endswith("position"):
                if not has_pos:
                    trans[:] = 0.0
                    has_pos = True
                trans[:, "XYZ".index(ch[0])] = v
            else:
                r = r @ axis_rotation(ch[0], np.radians(v))
        if jt.parent < 0:
            pos[:, j] = trans
            rot[:, j] = r
        else:
            pr = rot[:, jt.parent]
            pos[:, j] = pos[:, jt.parent] + np.einsum("tij,tj->ti", pr, trans)
            rot[:, j] = pr @ r
    return pos


def _mirror_pairs(names: list[str]) -> tuple[tuple[str, str], ...]:
    """Left/right twins by name: ``Left``/``Right``, ``left``/``right``, or ``L``/``R`` prefix."""
    have = set(names)
    pairs: list[tuple[str, str]] = []
    for n in names:
        twins = [n.replace("Left", "Right"), n.replace("left", "right")]
        if n[:1] == "L" and n[1:2].isupper():
            twins.append("R" + n[1:])
        if n[:1] == "l":
            twins.append("r" + n[1:])
        for twin in twins:
            if twin != n and twin in have and (n, twin) not in pairs:
                pairs.append((n, twin))
    return tuple(pairs)


def _motion_header(lines: list[str], k: int, word: str, where: str) -> tuple[str, int]:
    """The value after ``word`` on the next non-blank line from ``k``, and the line after it."""
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise TruncatedFileError("file ends in the MOTION header", path=where, line=k,
                                 expected=word, found="end of file")  # fmt: skip
    line = lines[k].strip()
    k += 1
    if not line.startswith(word):
        raise FormatError("bad MOTION header", path=where, line=k, expected=word, found=line)
    return line[len(word) :].strip(), k


def _bvh_recording(path: Path, joints: list[BvhJoint], rows: list[list[float]], dt: float,
                   scale: float) -> Recording:  # fmt: skip
    """Frames of channel values as a recording: forward kinematics, in metres."""
    topo = Topology(
        f"bvh:{path.name}", tuple(j.name for j in joints), tuple(j.parent for j in joints),
        _mirror_pairs([j.name for j in joints]), "hierarchy read from a BVH file",
    )  # fmt: skip
    n_ch = sum(len(j.channels) for j in joints)
    motion = np.asarray(rows, dtype=np.float64).reshape(len(rows), n_ch)
    body = Body.empty("0", len(rows), len(joints))
    body.positions = forward_kinematics(joints, motion) * scale
    body.states[:] = State.TRACKED
    body.present[:] = True
    body.extras["bvh_channels"] = motion
    meta = recording_meta("bvh", str(path), WORLD, 1.0 / dt, False, bvh_unit_m=scale,
                          bvh_joints=joints)  # fmt: skip
    times = np.arange(len(rows), dtype=np.float64) * dt
    return Recording(times=times, topology=topo, bodies=[body] if rows else [], meta=meta)


def read_bvh(path: Path, text: str, unit_m: float | None = None) -> Recording:
    where = str(path)
    joints, n_ch, tk = parse_bvh_hierarchy(text, where)
    if unit_m is None and {j.name for j in joints} >= set(KINECT_V2.joints):
        unit_m = 1.0  # a Kinect v2 skeleton, as skelfix writes it: metres
    scale = CMU_UNIT_M if unit_m is None else float(unit_m)
    if not np.isfinite(scale) or scale <= 0:
        raise ConfigError(f"unit_m must be a positive number of metres, got {unit_m}")
    lines = tk.lines
    count_text, ln = _motion_header(lines, tk.motion_line + 1, "Frames:", where)
    n_frames = parse_int(count_text, path=where, line=ln, what="frame count")
    if n_frames < 0:
        raise FormatError("negative frame count", path=where, line=ln, found=count_text)
    dt_text, k = _motion_header(lines, ln, "Frame Time:", where)
    dt = parse_float(dt_text, path=where, line=k, what="frame time")
    if dt <= 0:
        raise FormatError("frame time must be positive", path=where, line=k, found=dt_text)
    frames_here = min(n_frames, len(lines) - k)  # a frame takes a line: no more than remain
    check_arrays(frames_here * (len(joints) * _JOINT_FRAME_BYTES + 8 * n_ch), len(text),
                 f"{len(joints):,} joints over {frames_here:,} frames", where)  # fmt: skip
    values: list[list[float]] = []

    def cut(message: str, line: int, found: str) -> TruncatedFileError:
        partial = _bvh_recording(path, joints, values, dt, scale) if values else None
        expected = f"{n_frames} frames" if "count" in message else f"{n_ch} values"
        return TruncatedFileError(message, path=where, line=line, frame=len(values),
                                  expected=expected, found=found, partial=partial)  # fmt: skip

    while len(values) < n_frames:
        if k >= len(lines):
            raise cut("file ends before the declared frame count", k + 1, f"{len(values)} frames")
        toks = lines[k].split()
        k += 1
        if not toks:
            continue
        if len(toks) != n_ch:
            if cut_short(text, k, len(lines), len(toks), n_ch):
                raise cut("file ends inside a frame", k, f"{len(toks)} values")
            raise FormatError("frame has the wrong number of values", path=where, line=k,
                              frame=len(values), expected=f"{n_ch} values",
                              found=f"{len(toks)} values")  # fmt: skip
        values.append(parse_floats(toks, path=where, line=k, what="channel"))
    for rest in range(k, len(lines)):
        if lines[rest].strip():
            raise FormatError("content after the declared frames", path=where, line=rest + 1,
                              expected=f"{n_frames} frames")  # fmt: skip
    return _bvh_recording(path, joints, values, dt, scale)
