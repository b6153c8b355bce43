"""Kinect v1 text formats and UI-PRMD pairs on hand-made files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.errors import FormatError
from skelfix.formats.kinect_v1 import MSR_ORDER
from skelfix.formats.uiprmd import uiprmd_forward_kinematics
from skelfix.model.recording import State
from skelfix.model.skeleton import KINECT_V1, UIPRMD_KINECT

from .conftest import as_params, path_id, shared_files


def test_msr_rows_are_reordered_to_sdk_order(tmp_path: Path) -> None:
    rows = [f"{k}.5 {k}.25 2.0 0.5" for k in range(20)]
    p = tmp_path / "a01_s01_e01_skeleton3D.txt"
    p.write_text("\n".join(rows * 2) + "\n")
    rec = skelfix.read(p)
    pos = rec.bodies[0].positions
    for k, name in enumerate(MSR_ORDER):
        np.testing.assert_array_equal(pos[:, KINECT_V1.index(name)], [[k + 0.5, k + 0.25, 2.0]] * 2)
    assert rec.frame_rate == 15.0
    assert rec.meta["has_states"] is False


def test_utkinect_keeps_repeated_indices_with_increasing_times(tmp_path: Path) -> None:
    vals = " ".join(["1.0"] * 60)
    p = tmp_path / "joints_s01_e01.txt"
    p.write_text("\n".join(f"{i} {vals}" for i in (10, 10, 10, 16, 20)) + "\n")
    (tmp_path / "actionLabel.txt").write_text("s01_e01\nwalk: 10 16\ncarry:  NaN NaN\n")
    rec = skelfix.read(p)
    assert rec.n_frames == 5
    np.testing.assert_allclose(rec.times, [10 / 30, 12 / 30, 14 / 30, 16 / 30, 20 / 30])
    np.testing.assert_array_equal(rec.bodies[0].extras["image_index"], [10, 10, 10, 16, 20])
    assert rec.meta["actions"] == [("walk", 10, 16), ("carry", None, None)]
    assert np.all(rec.bodies[0].states == State.TRACKED)


def test_zero_joints_are_missing_not_at_the_camera(tmp_path: Path) -> None:
    vals = ["1.0"] * 60
    vals[3:6] = ["0", "0", "0"]
    p = tmp_path / "joints_s02_e01.txt"
    p.write_text("5 " + " ".join(vals) + "\n")
    b = skelfix.read(p).bodies[0]
    assert np.all(np.isnan(b.positions[0, 1]))
    assert b.states[0, 1] == State.NOT_TRACKED


def test_uiprmd_forward_kinematics_by_hand() -> None:
    n = 1
    local = np.zeros((n, 22, 3))
    local[0, 0] = [0, 80, -200]
    for j in range(1, 22):
        local[0, j] = [0, 10, 0]
    angles = np.zeros((n, 22, 3))
    angles[0, 1] = [0, 0, 90]  # Spine turned 90 about z: children's offsets (0,10,0) -> (-10,0,0)
    pos = uiprmd_forward_kinematics(local, angles, UIPRMD_KINECT)
    i = UIPRMD_KINECT.index
    np.testing.assert_allclose(pos[0, i("Spine")], [0, 90, -200], atol=1e-12)
    np.testing.assert_allclose(pos[0, i("Chest")], [-10, 90, -200], atol=1e-12)
    np.testing.assert_allclose(pos[0, i("LeftCollar")], [-20, 90, -200], atol=1e-12)
    np.testing.assert_allclose(pos[0, i("LeftUpperLeg")], [0, 90, -200], atol=1e-12)


def test_uiprmd_kinect_pair_needs_both_files(tmp_path: Path) -> None:
    p = tmp_path / "m01_s01_e01_positions.txt"
    p.write_text(",".join(["1.0"] * 66) + "\n")
    with pytest.raises(FormatError, match="angles file of the UI-PRMD pair is missing"):
        skelfix.read(p)
    a = tmp_path / "m02_s01_e01_angles.txt"
    a.write_text(",".join(["1.0"] * 66) + "\n")
    with pytest.raises(FormatError, match="positions file of the UI-PRMD pair is missing"):
        skelfix.read(a)


@pytest.mark.parametrize(
    "path", as_params(shared_files("ui_prmd/*/Kinect/*positions*")), ids=path_id
)
def test_uiprmd_kinect_is_a_standing_person_in_camera_space(path: Path) -> None:
    rec = skelfix.read(path)
    p = rec.bodies[0].positions
    i = UIPRMD_KINECT.index
    assert np.all(p[:, i("Head"), 1] > p[:, i("LeftFoot"), 1])
    assert np.median(p[:, i("Waist"), 2]) > 1.0  # in front of the camera, +z
    # Facing the camera: the left shoulder at smaller x than the right.
    assert np.median(p[:, i("LeftUpperArm"), 0] - p[:, i("RightUpperArm"), 0]) < 0
    # Feet stay near the floor (the Euler order's check): under 12 cm of spread.
    assert np.std(p[:, i("LeftFoot"), 1]) < 0.12


def test_uiprmd_gzipped_and_positions_only(tmp_path: Path) -> None:
    """A ``.txt.gz`` pair reads as the plain one; a Vicon take without its angles file reads
    (markers are absolute); a Kinect one says why it needs the angles."""
    import gzip

    rng = np.random.default_rng(3)
    rows = "\n".join(",".join(f"{v:.3f}" for v in rng.normal(500, 50, 117)) for _ in range(40))
    plain = tmp_path / "m01_s01_e01_positions.txt"
    plain.write_text(rows + "\n")
    only = skelfix.read(plain, "uiprmd-vicon")
    assert only.n_frames == 40
    assert "angles_deg" not in only.bodies[0].extras
    zipped = tmp_path / "z" / "m01_s01_e01_positions.txt.gz"
    zipped.parent.mkdir()
    zipped.write_bytes(gzip.compress((rows + "\n").encode()))
    back = skelfix.read(zipped, "uiprmd-vicon")
    np.testing.assert_array_equal(back.bodies[0].positions, only.bodies[0].positions)
    kinect = tmp_path / "k" / "m01_s01_e01_positions.txt"
    kinect.parent.mkdir()
    kinect.write_text("\n".join(",".join(["1.0"] * 66) for _ in range(5)) + "\n")
    with pytest.raises(skelfix.FormatError, match="the angles are needed"):
        skelfix.read(kinect, "uiprmd-kinect")
