"""BVH: forward kinematics pinned on a hand-made hierarchy with mixed channel orders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.errors import FormatError
from skelfix.formats.bvh import CMU_UNIT_M
from skelfix.model.mapping import bvh_family
from skelfix.model.skeleton import KINECT_V2

from .conftest import as_params, path_id, shared_files
from .samples import TINY_BVH


def _read(tmp_path: Path, text: str = TINY_BVH, unit: float = 1.0) -> skelfix.Recording:
    p = tmp_path / "t.bvh"
    p.write_text(text)
    return skelfix.read(p, options=skelfix.ReadOptions(bvh_unit_m=unit))


def test_hierarchy_and_end_sites_become_joints(tmp_path: Path) -> None:
    rec = _read(tmp_path)
    topo = rec.topology
    assert topo.joints == (
        "Hips",
        "LeftUpLeg",
        "LeftLeg",
        "LeftLeg_End",
        "RightUpLeg",
        "RightUpLeg_End",
    )
    assert topo.parents == (-1, 0, 1, 2, 0, 4)
    assert ("LeftUpLeg", "RightUpLeg") in topo.mirror_pairs
    assert rec.frame_rate == pytest.approx(120.0, rel=1e-4)


def test_forward_kinematics_by_hand(tmp_path: Path) -> None:
    pos = _read(tmp_path).bodies[0].positions
    # Frame 0: rest pose translated to (0, 10, 0).
    np.testing.assert_allclose(pos[0, 3], [1, 1, 0], atol=1e-12)  # 10 - 1 - 4 - 4
    # Frame 1: root at (1, 10, 0) turned Ry(90): (x, y, z) -> (z, y, -x). LeftUpLeg's channels
    # are Z X Y with Z = 90, so the knee's offset (0, -4, 0) turns by Ry(90) · Rz(90).
    np.testing.assert_allclose(pos[1, 1], [1, 9, -1], atol=1e-12)
    np.testing.assert_allclose(pos[1, 2], [1, 9, -5], atol=1e-12)
    # Frame 2: root channels Z Y X = (90, 0, 0) -> Rz(90); LeftLeg's X rotation 45 turns its End
    # Site offset (0, -4, 0) about x.
    r = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    knee = np.array([2, 10, 0]) + r @ np.array([1, -1, 0]) + r @ np.array([0, -4, 0])
    np.testing.assert_allclose(pos[2, 2], knee, atol=1e-12)
    c = np.cos(np.radians(45))
    rx = np.array([[1, 0, 0], [0, c, -c], [0, c, c]])
    np.testing.assert_allclose(pos[2, 3], knee + r @ rx @ np.array([0, -4, 0]), atol=1e-12)


def test_unit_scales_positions(tmp_path: Path) -> None:
    a = _read(tmp_path, unit=1.0).bodies[0].positions
    b = _read(tmp_path, unit=0.01).bodies[0].positions
    np.testing.assert_allclose(b, a * 0.01)
    p = tmp_path / "t.bvh"
    default = skelfix.read(p).bodies[0].positions
    np.testing.assert_allclose(default, a * CMU_UNIT_M)
    assert pytest.approx(0.056444, abs=1e-6) == CMU_UNIT_M


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (
            TINY_BVH.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation"),
            "unknown channel",
        ),
        (TINY_BVH.replace("Frames: 3", "Frames: 4"), "declared frame count"),
        (TINY_BVH.replace("Frames: 3", "Frames: 2"), "content after"),
        (TINY_BVH.replace("2 10 0 90 0 0", "2 10 0 90 0"), "wrong number of values"),
        (TINY_BVH.replace("OFFSET 1 -1 0", "OFFSET 1 -1 zero"), "not a number"),
        (TINY_BVH.replace("Frame Time: 0.0083333", "Frame Time: 0"), "positive"),
        (TINY_BVH.split("MOTION")[0], "ends"),
    ],
)
def test_bad_bvh_names_the_problem(tmp_path: Path, bad: str, message: str) -> None:
    with pytest.raises(FormatError, match=message):
        _read(tmp_path, bad)


@pytest.mark.parametrize("path", as_params(shared_files("cmu_mocap_bvh/*.bvh")), ids=path_id)
def test_cmu_files_map_to_a_plausible_kinect_v2_body(path: Path) -> None:
    rec = skelfix.read(path)
    assert bvh_family(rec.topology.joints) is not None
    k = skelfix.to_kinect_v2(rec)
    p = k.bodies[0].positions
    idx = KINECT_V2.index
    assert np.all(np.isfinite(p))
    # Head above the spine above the feet; a human's size in metres.
    height = p[:, idx("Head"), 1] - np.minimum(p[:, idx("FootLeft"), 1], p[:, idx("FootRight"), 1])
    assert 1.1 < np.median(height) < 2.0
    thigh = np.linalg.norm(p[:, idx("KneeLeft")] - p[:, idx("HipLeft")], axis=-1)
    assert 0.3 < thigh.mean() < 0.55
    assert np.std(thigh) < 1e-9  # mocap bones are rigid
    for side in ("Left", "Right"):
        tip = np.linalg.norm(p[:, idx(f"HandTip{side}")] - p[:, idx(f"Hand{side}")], axis=-1)
        assert 0.005 < tip.mean() < 0.12
