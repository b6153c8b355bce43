"""UI-PRMD rehabilitation-exercise files: Kinect (22 joints) and Vicon (39 markers).

Each recording is a *pair* of comma-separated files with no header, one frame per row, named
``mMM_sSS_eEE_positions[_inc].txt`` and ``..._angles[_inc].txt``. Either file of a pair can be
given; the other is found beside it.

**Kinect** (66 columns = 22 joints × 3, order of
:data:`skelfix.model.skeleton.UIPRMD_KINECT`, 30 Hz):
in ``positions`` the first triplet is the Waist's absolute position in centimetres and every
other triplet the joint's offset from its parent *in the parent's rotated frame*; ``angles``
holds each joint's Euler angles in degrees relative to its parent, columns (x, y, z), composed as
``R = Rz(z) · Rx(x) · Ry(y)`` (the dataset's stated "YXZ" order: Y applied first). Of the twelve
compositions and transposes tried, this one keeps the feet still during the squat and
sit-to-stand takes (std of foot height 6.7 cm on m01_s01_e01 against 24 cm for
``Rz · Ry · Rx``, the order a public visualisation port uses).
Forward kinematics: ``R_world[j] = R_world[parent] · R[j]`` and
``p[j] = p[parent] + R_world[parent] · offset[j]``, the root's rotation being its own angles.
(The public port rotates the collar and hip offsets by the chest's or waist's *local* angles
only; here the full chain is used.) Positions are then brought into Kinect camera space.

**Vicon** (117 columns = 39 markers × 3, Plug-in Gait order, ~100 Hz): ``positions`` are
absolute millimetres with Z up, rotated here to Y up (``meta["frame"] == WORLD``); the ``angles``
file (39 × 3 degrees) is kept in ``extras["angles_deg"]``. No tracking states in either.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import FormatError, TruncatedFileError
from ..model.frames import CAMERA, WORLD, uiprmd_kinect_to_camera, z_up_to_y_up
from ..model.recording import Body, Recording, State
from ..model.rotations import euler_matrix
from ..model.skeleton import UIPRMD_KINECT, VICON_PLUGIN_GAIT_39, Topology
from ._text import cut_short, parse_floats, read_text, recording_meta

__all__ = ["read_uiprmd_kinect", "read_uiprmd_vicon", "uiprmd_pair"]

_NAME = re.compile(r"^(?P<stem>.*)_(?P<kind>positions|angles)(?P<inc>_inc)?\.txt(?P<gz>\.gz)?$")
VICON_RATE_HZ = 100.0
EULER_ORDER = "ZXY"  # R = Rz · Rx · Ry, see the module docstring


def uiprmd_pair(path: Path) -> tuple[Path, Path]:
    """(positions, angles) paths of the pair ``path`` belongs to."""
    m = _NAME.match(path.name)
    if m is None:
        raise FormatError(
            "not a UI-PRMD file name",
            path=str(path),
            expected="<episode>_positions[_inc].txt or <episode>_angles[_inc].txt",
            found=path.name,
        )
    inc = m["inc"] or ""

    def named(kind: str) -> Path:
        plain = path.with_name(f"{m['stem']}_{kind}{inc}.txt")
        zipped = plain.with_name(plain.name + ".gz")
        return zipped if not plain.is_file() and zipped.is_file() else plain

    return named("positions"), named("angles")


def _table(path: Path, text: str, columns: int) -> tuple[npt.NDArray[np.float64], bool]:
    """Rows of ``columns`` floats; the flag says the last row was cut short (rows kept before)."""
    where = str(path)
    rows: list[list[float]] = []
    lines = text.splitlines()
    for ln, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        fields = line.strip().rstrip(",").split(",")
        if len(fields) != columns:
            if cut_short(text, ln, len(lines), len(fields), columns):
                return np.asarray(rows).reshape(len(rows), columns), True
            raise FormatError(
                "row has the wrong number of values",
                path=where,
                line=ln,
                frame=len(rows),
                expected=f"{columns} comma-separated numbers",
                found=f"{len(fields)} values",
            )
        rows.append(parse_floats([f.strip() for f in fields], path=where, line=ln, what="column"))
    if not rows:
        raise FormatError("no frames", path=where, expected=f"rows of {columns} numbers")
    return np.asarray(rows).reshape(len(rows), columns), False


def uiprmd_forward_kinematics(
    local: npt.NDArray[np.float64], angles_deg: npt.NDArray[np.float64], topo: Topology
) -> npt.NDArray[np.float64]:
    """``(T, J, 3)`` root position + parent-frame offsets and ``(T, J, 3)`` angles → positions."""
    rot_local = euler_matrix(angles_deg, EULER_ORDER)
    pos = np.zeros_like(local)
    rot = np.zeros_like(rot_local)
    for j in topo.order():
        p = topo.parents[j]
        if p < 0:
            pos[:, j] = local[:, j]
            rot[:, j] = rot_local[:, j]
        else:
            pos[:, j] = pos[:, p] + np.einsum("tij,tj->ti", rot[:, p], local[:, j])
            rot[:, j] = rot[:, p] @ rot_local[:, j]
    return pos


def _load_pair(
    path: Path, columns: int, need_angles: bool = True
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None, bool, Path]:
    """(positions, angles or None when absent and not needed, cut short, positions path)."""
    pos_path, ang_path = uiprmd_pair(path)
    if not pos_path.is_file():
        raise FormatError("the positions file of the UI-PRMD pair is missing", path=str(path),
                          expected=str(pos_path))  # fmt: skip
    if not ang_path.is_file():
        if need_angles:
            raise FormatError(
                "the angles file of the UI-PRMD pair is missing: Kinect positions are offsets "
                "in the parent's rotated frame, so the angles are needed", path=str(path),
                expected=str(ang_path),
            )  # fmt: skip
        pos, cut_p = _table(pos_path, read_text(pos_path), columns)
        return pos, None, cut_p, pos_path
    pos, cut_p = _table(pos_path, read_text(pos_path), columns)
    ang, cut_a = _table(ang_path, read_text(ang_path), columns)
    n = min(len(pos), len(ang))
    if len(pos) != len(ang) and not (cut_p or cut_a):
        raise FormatError(
            "positions and angles files differ in frame count",
            path=str(path),
            expected=f"{len(pos)} frames in {ang_path.name}",
            found=f"{len(ang)} frames",
        )
    return pos[:n], ang[:n], cut_p or cut_a, pos_path


def _finish(rec: Recording, cut: bool, path: Path) -> Recording:
    if cut:
        raise TruncatedFileError(
            "file ends inside a row",
            path=str(path),
            frame=rec.n_frames,
            partial=rec if rec.n_frames else None,
        )
    return rec


def _single_body(positions: npt.NDArray[np.float64]) -> Body:
    n, j = positions.shape[:2]
    body = Body.empty("0", n, j)
    body.positions = positions
    body.states[:] = State.TRACKED
    body.present[:] = True
    return body


def read_uiprmd_kinect(path: Path, text: str) -> Recording:
    del text  # the pair is read from disk
    j = UIPRMD_KINECT.n_joints
    local, ang, cut, pos_path = _load_pair(path, 3 * j)
    assert ang is not None  # needed: _load_pair refuses a Kinect pair without angles
    n = local.shape[0]
    xyz = uiprmd_forward_kinematics(local.reshape(n, j, 3), ang.reshape(n, j, 3), UIPRMD_KINECT)
    body = _single_body(uiprmd_kinect_to_camera(xyz))
    body.extras["angles_deg"] = ang.reshape(n, j, 3)
    body.extras["local_cm"] = local.reshape(n, j, 3)
    rec = Recording(
        times=np.arange(n) / 30.0,
        topology=UIPRMD_KINECT,
        bodies=[body],
        meta=recording_meta("uiprmd-kinect", str(pos_path), CAMERA, 30.0, False),
    )
    return _finish(rec, cut, path)


def read_uiprmd_vicon(path: Path, text: str) -> Recording:
    del text
    j = VICON_PLUGIN_GAIT_39.n_joints
    pos, ang, cut, pos_path = _load_pair(path, 3 * j, need_angles=False)
    n = pos.shape[0]
    body = _single_body(z_up_to_y_up(pos.reshape(n, j, 3), 0.001))
    if ang is not None:  # markers are absolute: a positions-only take reads as well
        body.extras["angles_deg"] = ang.reshape(n, j, 3)
    rec = Recording(
        times=np.arange(n) / VICON_RATE_HZ,
        topology=VICON_PLUGIN_GAIT_39,
        bodies=[body],
        meta=recording_meta("uiprmd-vicon", str(pos_path), WORLD, VICON_RATE_HZ, False),
    )
    return _finish(rec, cut, path)
