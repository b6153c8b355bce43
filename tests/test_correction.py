"""Stage 1 rules pinned on small hand-made skeletons."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from skelfix.methods.paper import BoneCorrection, CorrectionParams, limb_joints
from skelfix.model.recording import Provenance, State
from skelfix.model.skeleton import KINECT_V2, VICON_PLUGIN_GAIT_39, Topology

from .reference.bones import ReferenceBones

# root -> a -> b -> c is a chain; root -> d is a branch.
CHAIN = Topology("chain", ("root", "a", "b", "c", "d"), (-1, 0, 1, 2, 0))
T, INF, N = State.TRACKED, State.INFERRED, State.NOT_TRACKED


def _frame(points: Sequence[Sequence[float]]) -> npt.NDArray[Any]:
    return np.asarray(points, dtype=np.float64)[None]


REST: list[Sequence[float]] = [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (1, 0, 0)]


def _warm(bc: BoneCorrection, frames: int = 3) -> None:
    for _ in range(frames):
        bc.step(np.zeros(1), _frame(REST), np.full((1, 5), T, dtype=np.int8))


def test_limb_rule_is_documented_for_kinect_v2() -> None:
    limbs = {KINECT_V2.joints[j] for j in np.flatnonzero(limb_joints(KINECT_V2))}
    assert limbs == {"WristLeft", "WristRight", "AnkleLeft", "AnkleRight", "FootLeft", "FootRight"}
    assert list(limb_joints(CHAIN)) == [False, False, False, True, False]


@pytest.mark.parametrize("outside", ["keep", "clamp", "fit"])
def test_inside_the_band_is_fitted_and_outside_follows_the_setting(outside: str) -> None:
    bc = BoneCorrection(CHAIN, CorrectionParams(warmup=3, outside=outside))  # type: ignore[arg-type]
    _warm(bc)
    pts = list(REST)
    pts[1] = (0, 1.03, 0)  # bone root-a 3 % long: inside the 5 % band
    pts[4] = (1.2, 0, 0)  # bone root-d 20 % long: outside
    out, prov = bc.step(np.zeros(1), _frame(pts), np.full((1, 5), T, dtype=np.int8))
    np.testing.assert_allclose(out[0, 1], [0, 1.0, 0], atol=1e-12)
    assert prov[0, 1] == Provenance.FITTED
    # b keeps its measured direction from the raw a, anchored on the corrected a.
    np.testing.assert_allclose(out[0, 2], [0, 2.0, 0], atol=1e-12)
    expected = {"keep": 1.2, "clamp": 1.05, "fit": 1.0}[outside]
    np.testing.assert_allclose(out[0, 4], [expected, 0, 0], atol=1e-12)
    want = Provenance.TRACKED if outside == "keep" else Provenance.FITTED
    assert prov[0, 4] == want


def test_the_average_is_cumulative_over_frames_with_both_ends_tracked() -> None:
    bc = BoneCorrection(CHAIN, CorrectionParams(warmup=1))
    for length, state in ((1.0, T), (1.02, T), (5.0, INF)):
        pts = list(REST)
        pts[1] = (0, length, 0)
        states = np.full((1, 5), T, dtype=np.int8)
        states[0, 1] = state
        bc.step(np.zeros(1), _frame(pts), states)
    assert bc.mean_length[0, 1] == pytest.approx(1.01)  # the inferred frame did not count
    assert bc.length_count[0, 1] == 2


def test_no_fitting_before_the_warmup() -> None:
    bc = BoneCorrection(CHAIN, CorrectionParams(warmup=5))
    _warm(bc, 4)
    pts = list(REST)
    pts[1] = (0, 1.03, 0)
    out, prov = bc.step(np.zeros(1), _frame(pts), np.full((1, 5), T, dtype=np.int8))
    np.testing.assert_allclose(out[0, 1], [0, 1.03, 0])
    assert prov[0, 1] == Provenance.TRACKED


def test_untracked_limb_joint_follows_its_parents_direction() -> None:
    bc = BoneCorrection(CHAIN, CorrectionParams(warmup=3))
    _warm(bc)
    # Bend the chain at b: b tracked going sideways, c not tracked (and its raw guess is junk).
    pts: list[Sequence[float]] = [(0, 0, 0), (0, 1, 0), (1, 1, 0), (9, 9, 9), (1, 0, 0)]
    states = np.array([[T, T, T, INF, T]], dtype=np.int8)
    out, prov = bc.step(np.zeros(1), _frame(pts), states)
    assert prov[0, 3] == Provenance.ESTIMATED
    # c continues b's corrected bone (a -> b, along +x) at c's average length 1.
    np.testing.assert_allclose(out[0, 3], [2, 1, 0], atol=1e-12)


def test_untracked_fixed_joint_keeps_its_last_direction() -> None:
    bc = BoneCorrection(CHAIN, CorrectionParams(warmup=3))
    _warm(bc)
    # d now along +z
    moved: list[Sequence[float]] = [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0), (0, 0, 1)]
    bc.step(np.zeros(1), _frame(moved), np.full((1, 5), T, dtype=np.int8))
    # Root moves; d is lost (NaN): it keeps the +z direction at its average length from root.
    lost = (np.nan, np.nan, np.nan)
    pts: list[Sequence[float]] = [(5, 0, 0), (5, 1, 0), (5, 2, 0), (5, 3, 0), lost]
    states = np.array([[T, T, T, T, N]], dtype=np.int8)
    out, prov = bc.step(np.zeros(1), _frame(pts), states)
    assert prov[0, 4] == Provenance.ESTIMATED
    np.testing.assert_allclose(out[0, 4], [5, 0, 1], atol=1e-12)


def test_inferred_kept_as_measured_when_not_reestimated() -> None:
    bc = BoneCorrection(CHAIN, CorrectionParams(warmup=3, reestimate_inferred=False))
    _warm(bc)
    pts: list[Sequence[float]] = [(0, 0, 0), (0, 1, 0), (1, 1, 0), (1.2, 1.7, 0.3), (1, 0, 0)]
    states = np.array([[T, T, T, INF, T]], dtype=np.int8)
    out, prov = bc.step(np.zeros(1), _frame(pts), states)
    # The camera's guess counts as a measurement: 21 % short, so clamped to the band's edge.
    assert prov[0, 3] == Provenance.FITTED
    assert np.linalg.norm(out[0, 3] - out[0, 2]) == pytest.approx(0.95)
    direction = (out[0, 3] - out[0, 2]) / 0.95
    np.testing.assert_allclose(
        direction, np.array([0.2, 0.7, 0.3]) / np.linalg.norm([0.2, 0.7, 0.3])
    )


def test_nothing_to_estimate_from_passes_through_as_untracked() -> None:
    bc = BoneCorrection(CHAIN)
    pts: list[Sequence[float]] = [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0.1, 2.9, 0), (1, 0, 0)]
    states = np.array([[T, T, T, INF, T]], dtype=np.int8)
    out, prov = bc.step(np.zeros(1), _frame(pts), states)
    assert prov[0, 3] == Provenance.UNTRACKED
    np.testing.assert_array_equal(out[0, 3], pts[3])


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="band"):
        CorrectionParams(band=5)
    with pytest.raises(ValueError, match="warmup"):
        CorrectionParams(warmup=0)
    with pytest.raises(ValueError, match="outside"):
        CorrectionParams(outside="ignore")  # type: ignore[arg-type]


# Two trees and a loose marker: root0 -> a, root1 -> b, m alone.
FOREST = Topology("forest", ("root0", "a", "root1", "b", "m"), (-1, 0, -1, 2, -1))


def test_a_joint_without_a_parent_has_no_bone_to_joint_0() -> None:
    """Every parentless joint is a root: nothing measures or fits its distance from joint 0 (a
    marker set's markers move freely), and a second tree's bone hangs from its own root. This
    fails where parentless joints were taken as children of joint 0 (their distance to it
    clamped into the band)."""
    bc = BoneCorrection(FOREST, CorrectionParams(warmup=1))
    states = np.full((1, 5), T, dtype=np.int8)
    rest = [(0, 0, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0), (5, 0, 0)]
    bc.step(np.zeros(1), _frame(rest), states)
    moved = [(0, 0, 0), (0, 1.02, 0), (3, 0, 0), (3, 1.02, 0), (9, 0, 0)]
    out, prov = bc.step(np.zeros(1), _frame(moved), states)
    np.testing.assert_allclose(out[0, [0, 2, 4]], np.asarray(moved)[[0, 2, 4]], atol=0)
    np.testing.assert_allclose(out[0, 3], [3, 1.0, 0], atol=1e-12)  # fitted from root1
    assert list(prov[0]) == [Provenance.TRACKED, Provenance.FITTED, Provenance.TRACKED,
                             Provenance.FITTED, Provenance.TRACKED]  # fmt: skip
    np.testing.assert_allclose(bc.mean_length[0, [1, 3]], [1.01, 1.01], atol=1e-12)
    inferred = states.copy()
    inferred[0, 4] = INF
    _, prov = bc.step(np.zeros(1), _frame(moved), inferred)
    assert prov[0, 4] == Provenance.UNTRACKED  # the camera's guess passes through as one


def test_marker_set_markers_pass_stage_1_as_the_numpy_reference_has_them() -> None:
    """The Vicon marker set (39 markers, no bones) through the kernel and through the numpy
    reference (an independent definition): the same output, every marker as measured (a lost
    one stays lost: stage 2 predicts it)."""
    vicon = VICON_PLUGIN_GAIT_39
    rng = np.random.default_rng(2)
    kernel, ref = BoneCorrection(vicon), ReferenceBones(vicon)
    base = rng.normal(0, 0.3, (vicon.n_joints, 3))
    for f in range(30):
        x = (base + rng.normal(0, 0.05, base.shape))[None]
        states = np.where(rng.random((1, vicon.n_joints)) < 0.2, INF, T).astype(np.int8)
        x[0, rng.integers(1, vicon.n_joints)] = np.nan  # (marker 0, the first root, is held)
        out, prov = kernel.step(np.full(1, f / 30), x, states)
        r_out, r_prov = ref.step(np.full(1, f / 30), x, states)
        np.testing.assert_array_equal(out, x)
        np.testing.assert_array_equal(out, r_out)
        np.testing.assert_array_equal(prov, r_prov)
