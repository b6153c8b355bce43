"""Metrics against ground truth, pinned on hand-made signals."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from skelfix.model.metrics import error_jitter_mm, lag_ms, mpjpe_mm, step_overshoot_pct
from skelfix.model.recording import Body, Recording, State
from skelfix.model.skeleton import KINECT_V1, KINECT_V2
from skelfix.synth.calibration import camera_stats, foot_turns

FloatArr = npt.NDArray[Any]


def test_mpjpe_by_hand() -> None:
    truth = np.zeros((2, 2, 3))
    out = truth.copy()
    out[0, 0] = [0.003, 0.004, 0]  # 5 mm
    out[1, 1] = np.nan
    mm, cover = mpjpe_mm(out, truth)
    assert mm == pytest.approx(5 / 3)
    assert cover == pytest.approx(0.75)
    mask = np.array([[True, False], [False, False]])
    masked_mm, masked_cover = mpjpe_mm(out, truth, mask)
    assert masked_mm == pytest.approx(5.0)
    assert masked_cover == 1.0


def test_lag_of_a_delayed_signal() -> None:
    t = np.arange(300) / 30
    truth = np.zeros((300, 1, 3))
    truth[:, 0, 0] = np.sin(2 * np.pi * 0.7 * t)
    late = np.roll(truth, 2, axis=0)  # two frames late
    assert lag_ms(late, truth, t) == pytest.approx(2000 / 30, abs=2)
    assert lag_ms(truth, truth, t) == pytest.approx(0, abs=0.5)


def test_error_jitter_skips_dropped_frames() -> None:
    truth = np.zeros((5, 1, 3))
    out = truth.copy()
    out[2, 0, 0] = 0.001  # a 1 mm bump: second differences -2, 1 ... mm
    idx = np.arange(5)
    assert error_jitter_mm(out, truth, idx) == pytest.approx(np.sqrt((1 + 4 + 1) / 3))
    assert np.isnan(error_jitter_mm(out, truth, np.array([0, 2, 4, 6, 8])))


def test_overshoot() -> None:
    assert step_overshoot_pct(np.array([0.0, 0.05, 0.12, 0.1]), 0.1) == pytest.approx(20.0)
    assert step_overshoot_pct(np.array([0.0, 0.05, 0.1]), 0.1) == 0.0


def test_camera_stats_runs_and_shares() -> None:
    n = 20
    st = np.full((n, KINECT_V2.n_joints), State.TRACKED, dtype=np.int8)
    st[2:5, 7] = State.INFERRED  # a 3-frame run
    st[10:11, 7] = State.INFERRED  # a 1-frame run
    pos = np.random.default_rng(0).normal(size=(n, KINECT_V2.n_joints, 3))
    rec = Recording(np.arange(n) / 30, KINECT_V2, [Body("b", pos, st, np.ones(n, dtype=bool))])
    s = camera_stats(rec)
    assert s.inferred_pct == pytest.approx(100 * 4 / (n * KINECT_V2.n_joints))
    assert s.inferred_run_mean_frames == 2.0
    assert s.inferred_run_max_frames == 3


def test_foot_turns_by_hand() -> None:
    # Hips along x (left at +x), so the body faces +z: the left foot steps straight that way,
    # the right one 60 degrees off it, inwards; the right ankle is inferred in half the frames.
    n = 10
    j = KINECT_V2.index
    pos = np.random.default_rng(1).normal(size=(n, KINECT_V2.n_joints, 3))  # the rest anywhere
    pos[:, j("HipLeft")], pos[:, j("HipRight")] = [0.1, 1.0, 2.0], [-0.1, 1.0, 2.0]
    pos[:, j("AnkleLeft")], pos[:, j("AnkleRight")] = [0.1, 0.1, 2.0], [-0.1, 0.1, 2.0]
    pos[:, j("FootLeft")] = [0.1, 0.05, 2.1]
    c, s = np.cos(np.radians(60)), np.sin(np.radians(60))
    pos[:, j("FootRight")] = [-0.1 + 0.1 * s, 0.05, 2.0 + 0.1 * c]
    st = np.full((n, KINECT_V2.n_joints), State.TRACKED, dtype=np.int8)
    st[::2, j("AnkleRight")] = State.INFERRED
    pos[::2, j("FootRight")] = [-0.1, 0.05, 1.9]  # backwards, but not tracked: not counted
    rec = Recording(np.arange(n) / 30, KINECT_V2, [Body("b", pos, st, np.ones(n, dtype=bool))])
    assert foot_turns(rec) == pytest.approx([0.0, 60.0])
    assert camera_stats(rec).feet_turned_far_pct == pytest.approx(50.0)
    assert foot_turns(Recording(rec.times, KINECT_V1, [])) == []


def test_camera_stats_of_a_body_with_every_joint_at_one_point() -> None:
    # A degenerate body (a broken exporter's zeros): no proportions, no warning, no crash.
    n = 12
    pos = np.zeros((n, KINECT_V2.n_joints, 3))
    st = np.full((n, KINECT_V2.n_joints), State.TRACKED, dtype=np.int8)
    rec = Recording(np.arange(n) / 30, KINECT_V2, [Body("b", pos, st, np.ones(n, dtype=bool))])
    s = camera_stats(rec)
    assert np.isnan(s.limb_proportion)
    assert s.inferred_pct == 0.0


def test_camera_stats_noise_shape_and_inferred_exit_by_hand() -> None:
    n, nj = 12, KINECT_V2.n_joints
    pos = np.zeros((n, nj, 3))
    for j in range(nj):
        pos[:, j, 0] = j * 0.1  # a still body: every bone 0.1 m or more, no acceleration
    elbow = KINECT_V2.index("ElbowLeft")
    # Two 2 cm pops (second differences 20, 40, 20 mm at frames 8-10): 6 of ~250 joint-frames.
    pos[9, elbow, 1] = 0.02
    pos[9, KINECT_V2.index("KneeRight"), 1] = 0.02
    st = np.full((n, nj), State.TRACKED, dtype=np.int8)
    st[3:5, elbow] = State.INFERRED  # an inferred run ending at frame 4; frame 5 tracked
    pos[3:5, elbow, 2] = 0.03  # off by 3 cm while inferred: a 30 mm jump back
    rec = Recording(np.arange(n) / 30, KINECT_V2, [Body("b", pos, st, np.ones(n, dtype=bool))])
    s = camera_stats(rec)
    assert s.accel_p50_mm == pytest.approx(0.0, abs=1e-9)
    assert 20.0 <= s.accel_p99_mm <= 40.0
    # ElbowLeft's bone and the bone of its child WristLeft both jump by 30 mm at that frame.
    assert s.inferred_exit_mm == pytest.approx(30.0)
    shoulder = KINECT_V2.parents[elbow]
    tracked_len = abs(pos[0, elbow, 0] - pos[0, shoulder, 0])
    off_len = float(np.hypot(tracked_len, 0.03))
    assert s.inferred_length_ratio == pytest.approx(off_len / tracked_len)


def _limbs_scaled(pos: FloatArr, factor: float, whole: float = 1.0) -> FloatArr:
    """``pos`` ``(T, J, 3)`` with every long limb bone (to an elbow, wrist, knee, ankle)
    ``factor`` times as long, the joints below following, and the whole body ``whole`` times."""
    out = pos.copy()
    for j in KINECT_V2.order()[1:]:
        p = KINECT_V2.parents[j]
        name = KINECT_V2.joints[j]
        f = factor if name.startswith(("Elbow", "Wrist", "Knee", "Ankle")) else 1.0
        out[:, j] = out[:, p] + f * (pos[:, j] - pos[:, p])
    return out * whole


def test_limb_proportion_by_hand() -> None:
    # A body with the adult averages' proportions measures 1; its long limb bones a fifth short,
    # 0.8; the whole body larger, still 1 (a share, not a size).
    from skelfix.synth.performer import perform

    truth = perform("arm-raise", seconds=1.0, seed=0).bodies[0]
    n = truth.positions.shape[0]
    st = np.full((n, KINECT_V2.n_joints), State.TRACKED, dtype=np.int8)

    def measured(pos: FloatArr) -> float:
        body = Body("b", pos, st, np.ones(n, dtype=bool))
        return camera_stats(Recording(np.arange(n) / 30, KINECT_V2, [body])).limb_proportion

    assert measured(truth.positions) == pytest.approx(1.0, abs=1e-6)
    assert measured(_limbs_scaled(truth.positions, 0.8)) == pytest.approx(0.8, abs=1e-6)
    assert measured(_limbs_scaled(truth.positions, 1.0, whole=1.3)) == pytest.approx(1.0, abs=1e-6)


def test_segment_shares_by_hand() -> None:
    # Two bodies built segment by segment: the shares come back as built (the trunk's own
    # three bones the reference, so they measure 1 while the trunk keeps its proportions), the
    # median over bodies and their spread too; a body of another skeleton is refused.
    from skelfix.synth.calibration import segment_shares
    from skelfix.synth.performer import Proportions, perform

    def rec(scale: dict[str, float]) -> Recording:
        body = perform("arm-raise", seconds=1.0, seed=0,
                       proportions=Proportions(1.7, scale)).bodies[0]  # fmt: skip
        return Recording(np.arange(body.positions.shape[0]) / 30, KINECT_V2, [body])

    shares = segment_shares([rec({"thigh": 0.8, "forearm": 1.1}), rec({"thigh": 0.9})])
    assert shares["thigh"][0] == pytest.approx(0.85, abs=1e-6)
    assert shares["thigh"][1] == pytest.approx(0.05, abs=1e-6)
    assert shares["thigh"][2] == 2
    assert shares["forearm"][0] == pytest.approx(1.05, abs=1e-6)
    for segment in ("spine_low", "spine_high", "neck", "upper_arm", "shin", "head"):
        assert shares[segment][0] == pytest.approx(1.0, abs=1e-6), segment
    other = Recording(np.arange(3) / 30, KINECT_V1, [])
    with pytest.raises(ValueError, match="Kinect v2"):
        segment_shares([other])


def test_bone_cv_by_part_by_hand() -> None:
    # A still body whose left hip bone alternates 9 and 11 cm (CV 10 %) and whose right elbow
    # bone alternates 27 and 33 cm (CV 10 %); every other bone keeps its length.
    from skelfix.synth.performer import perform

    still = perform("shoulder-stretch", seconds=1.0, seed=1).bodies[0].positions[:1]
    pos = np.repeat(still, 40, axis=0)
    j = KINECT_V2.index

    def stretch(joint: str, lengths: FloatArr) -> None:
        parent = KINECT_V2.parents[j(joint)]
        bone = pos[:, j(joint)] - pos[:, parent]
        moved = pos[:, parent] + bone / np.linalg.norm(bone, axis=-1)[:, None] * lengths[:, None]
        shift = moved - pos[:, j(joint)]
        for k in range(KINECT_V2.n_joints):  # the joint and everything below it move together
            a = k
            while a >= 0 and a != j(joint):
                a = KINECT_V2.parents[a]
            if a == j(joint):
                pos[:, k] += shift

    stretch("HipLeft", np.tile([0.09, 0.11], 20))
    stretch("ElbowRight", np.tile([0.27, 0.33], 20))
    body = Body("b", pos, np.full(pos.shape[:2], State.TRACKED, dtype=np.int8), np.ones(40, bool))
    s = camera_stats(Recording(np.arange(40) / 30, KINECT_V2, [body]))
    # Girdles: four bones (shoulders, hips), one at 10 %: median of 0, 0, 0, 10.
    assert s.bone_cv_girdles_pct == pytest.approx(0.0, abs=1e-6)
    # Limbs: eight bones, one at 10 %: the median is still 0.
    assert s.bone_cv_limbs_pct == pytest.approx(0.0, abs=1e-6)
    stretch("HipRight", np.tile([0.09, 0.11], 20))
    stretch("ShoulderLeft", np.tile([0.18, 0.22], 20))
    body.positions = pos
    s = camera_stats(Recording(np.arange(40) / 30, KINECT_V2, [body]))
    assert s.bone_cv_girdles_pct == pytest.approx(10.0, abs=1e-6)  # 0, 10, 10, 10
