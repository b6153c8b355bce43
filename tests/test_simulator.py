"""The simulated Kinect: seeded, in camera space, with the faults it promises."""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt
import pytest

from skelfix.errors import RecordingError
from skelfix.model.frames import CAMERA
from skelfix.model.recording import State
from skelfix.model.skeleton import KINECT_V2
from skelfix.synth.calibration import FOOT_FAR_DEG, CameraStats, camera_stats, foot_turns
from skelfix.synth.performer import Proportions, perform
from skelfix.synth.simulator import CAMERAS, Camera, SimParams, observe

J = KINECT_V2.index


@pytest.fixture(scope="module")
def walk() -> tuple:  # type: ignore[type-arg]
    gt = perform("walk-circle", seconds=20.0, seed=0)
    return gt, *observe(gt, seed=7)


def test_same_seed_same_observation(walk: tuple) -> None:  # type: ignore[type-arg]
    gt, obs, _ = walk
    again, _ = observe(gt, seed=7)
    np.testing.assert_array_equal(obs.bodies[0].positions, again.bodies[0].positions)
    other, _ = observe(gt, seed=8)
    assert other.n_frames != obs.n_frames or not np.array_equal(
        other.bodies[0].positions, obs.bodies[0].positions, equal_nan=True
    )


def test_camera_space_and_rate(walk: tuple) -> None:  # type: ignore[type-arg]
    _, obs, truth = walk
    assert obs.meta["frame"] == CAMERA
    assert obs.frame_rate == pytest.approx(30.0, rel=0.02)
    z = truth.bodies[0].positions[:, J("SpineBase"), 2]
    assert z.min() > 1.0
    assert z.max() < 4.0
    frames = obs.bodies[0].extras["source_frame"]
    assert np.any(np.diff(frames) > 1)  # dropped frames
    assert obs.n_frames < 20 * 30 + 1


def test_tracked_joints_are_near_the_truth(walk: tuple) -> None:  # type: ignore[type-arg]
    _, obs, truth = walk
    st = obs.bodies[0].states
    err = np.linalg.norm(obs.bodies[0].positions - truth.bodies[0].positions, axis=-1)
    tracked = (st == State.TRACKED) & ~obs.bodies[0].extras["swapped"][:, None]
    assert 0.005 < np.median(err[tracked]) < 0.04
    assert np.mean(st == State.INFERRED) > 0.03  # walking side-on hides limbs
    assert np.all(np.isnan(obs.bodies[0].positions[st == State.NOT_TRACKED]))


def test_swaps_happen_only_side_on(walk: tuple) -> None:  # type: ignore[type-arg]
    _, obs, truth = walk
    swapped = obs.bodies[0].extras["swapped"]
    assert swapped.any()
    t = truth.bodies[0].positions
    left = t[:, J("HipLeft")] - t[:, J("HipRight")]
    facing = np.cross(left, [0.0, 1.0, 0.0])[:, [0, 2]]
    to_cam = -t[:, J("SpineBase")][:, [0, 2]]
    cos = (
        np.sum(facing * to_cam, -1)
        / np.linalg.norm(facing, axis=-1)
        / np.linalg.norm(to_cam, axis=-1)
    )
    assert np.all(np.degrees(np.arccos(np.clip(cos[swapped], -1, 1))) > 60)


def test_noise_grows_with_distance() -> None:
    gt = perform("arm-raise", seconds=10.0, seed=1)
    quiet = SimParams(
        flicker_rate=0.0,
        swap_rate=0.0,
        bias_m=0.0,
        corr_noise_m=0.0,
        placement_m=0.0,
        foot_far_share=0.0,
    )
    errs = []
    for cam in (Camera(1.6, 1.0), Camera(3.6, 1.0)):
        obs, truth = observe(gt, camera=cam, params=quiet, seed=3)
        ok = obs.bodies[0].states == State.TRACKED
        e = obs.bodies[0].positions - truth.bodies[0].positions
        errs.append(np.std(e[ok]))
    assert errs[1] > 1.5 * errs[0]


def test_occlusion_hides_the_far_arm_when_side_on() -> None:
    gt = perform("arm-raise", seconds=4.0, seed=0)
    # Camera off to the performer's right (+X) looking across: the left arm is behind the body.
    obs, _ = observe(
        gt, camera=Camera(2.5, 1.0, 0.0, yaw_deg=0.0), seed=0, params=SimParams(flicker_rate=0.0)
    )
    side = perform("arm-raise", seconds=4.0, seed=0)
    p = side.bodies[0].positions
    c, s = np.cos(np.pi / 2), np.sin(np.pi / 2)
    side.bodies[0].positions = np.stack(
        [c * p[..., 0] + s * p[..., 2], p[..., 1], -s * p[..., 0] + c * p[..., 2]], axis=-1
    )
    obs_side, _ = observe(side, seed=0, params=SimParams(flicker_rate=0.0, swap_rate=0.0))
    hidden_front = np.mean(obs.bodies[0].states != State.TRACKED)
    hidden_side = np.mean(obs_side.bodies[0].states != State.TRACKED)
    assert hidden_side > hidden_front + 0.03


def test_refuses_what_it_cannot_observe() -> None:
    gt = perform("squat", seconds=1.0)
    gt.meta["frame"] = CAMERA
    with pytest.raises(RecordingError, match="world"):
        observe(gt)
    with pytest.raises(ValueError, match="distance"):
        Camera(distance_m=10.0)
    assert set(CAMERAS) == {"front", "near-low", "far-high"}


def test_a_leg_out_of_the_picture_hangs_down_at_its_length() -> None:
    # A camera close to a standing performer sees the trunk, not the legs: the real
    # legs-out-of-view file's inferred legs point 9-13 degrees from straight down at steady
    # lengths; folded or mirrored guesses would fail both bounds below.
    gt = perform("arm-raise", seconds=4.0, seed=1)
    cam = Camera(1.2, 1.25, 0.0, aim_height_m=1.25)
    obs, truth = observe(gt, camera=cam, params=SimParams(fov_deg=(70.6, 60.0)), seed=2)
    b, t = obs.bodies[0], truth.bodies[0]
    down = obs.meta["camera_rotation"] @ np.array([0.0, -1.0, 0.0])
    for knee, ankle in (("KneeLeft", "AnkleLeft"), ("KneeRight", "AnkleRight")):
        shin = b.positions[:, J(ankle)] - b.positions[:, J(knee)]
        out = b.states[:, J(ankle)] == State.INFERRED
        assert out.mean() > 0.9  # out of the picture nearly all the take
        length = np.linalg.norm(shin[out], axis=-1)
        true_len = np.linalg.norm(t.positions[out, J(ankle)] - t.positions[out, J(knee)], axis=-1)
        assert np.all(np.abs(length / true_len - 1) < 0.05)
        angle = np.degrees(np.arccos(np.clip(shin[out] @ down / length, -1, 1)))
        assert np.median(angle) < 20.0


@functools.cache
def _real_and_simulated_stats() -> tuple[list[CameraStats], list[CameraStats]]:
    """:func:`camera_stats` of the shared real Kinect v2 files (read in place; the test skips
    where they are absent) and of simulated plain takes: three motions, every camera, each
    motion by another of the benchmark's people (:meth:`Proportions.person`)."""
    from skelfix.bench.cases import real_recordings

    from .conftest import SHARED_DATA

    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not present at {SHARED_DATA}")
    real = [camera_stats(r) for _, r in real_recordings(SHARED_DATA)]
    sims = []
    for k, motion in enumerate(("arm-raise", "squat", "shoulder-stretch")):
        gt = perform(motion, seconds=10.0, seed=k, proportions=Proportions.person(1.75, 7000 + k))
        for cam in CAMERAS.values():
            sims.append(camera_stats(observe(gt, camera=cam, seed=k)[0]))
    return real, sims


def test_noise_and_guesses_within_the_real_files_range() -> None:
    # Calibrated joint by joint against the shared real Kinect v2 files (read in place): the
    # simulated plain takes' noise shape and inferred guesses must lie within the real files'
    # range, each figure on its own.
    real, sims = _real_and_simulated_stats()
    for name in ("accel_p50_mm", "accel_p99_mm", "inferred_exit_mm", "inferred_length_ratio"):
        lo = min(getattr(s, name) for s in real)
        hi = max(getattr(s, name) for s in real)
        values = [getattr(s, name) for s in sims if np.isfinite(getattr(s, name))]
        assert values, name
        print(f"{name}: real {lo:.2f}-{hi:.2f}, simulated {min(values):.2f}-{max(values):.2f}")
        assert lo <= np.median(values) <= hi, name
        assert lo / 2 <= min(values), name
        assert max(values) <= hi * 2, name


def test_limb_proportions_within_the_real_files_quartiles() -> None:
    # A Kinect v2 measures its long limb bones short against its trunk, as a share of the adult
    # averages (the length prior's table): the real files put the median of the ten takes at
    # 0.81. The simulator's people are calibrated to it (anthropometry.KINECT_V2_SHARES); before,
    # they were drawn around the averages themselves (0.96-1.05 here), so that tuning takes
    # favoured a tight length prior which the real files did not.
    real, sims = _real_and_simulated_stats()
    lo, hi = np.percentile([s.limb_proportion for s in real], [25, 75])
    sim = float(np.median([s.limb_proportion for s in sims]))
    print(f"limb proportion: real quartiles {lo:.2f}-{hi:.2f}, simulated median {sim:.2f}")
    assert lo <= sim <= hi


def test_the_kinect_v2_shares_are_the_real_files() -> None:
    # The people of the benchmark and the skelfix length prior are KINECT_V2_SHARES: each share
    # must be the shared real files' median (read in place) to its rounding, each spread at
    # most theirs (their own camera scatter widens it) and not far under it.
    from skelfix.bench.cases import real_recordings
    from skelfix.model.anthropometry import KINECT_V2_SHARES
    from skelfix.synth.calibration import segment_shares

    from .conftest import SHARED_DATA

    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not present at {SHARED_DATA}")
    real = segment_shares([r for _, r in real_recordings(SHARED_DATA)])
    assert set(KINECT_V2_SHARES) <= set(real)
    for segment, (share, spread) in KINECT_V2_SHARES.items():
        median, sd, bodies = real[segment]
        print(
            f"{segment}: real {median:.3f} (sd {sd:.3f}, {bodies} bodies), table {share}, {spread}"
        )
        assert bodies >= 10, segment
        assert abs(share - median) <= 0.006, segment
        assert 0.6 * sd <= spread <= sd * 1.01, segment


def test_the_slow_error_is_what_the_camera_adds_when_nothing_else_goes_wrong() -> None:
    gt = perform("arm-raise", seconds=6.0, seed=2)
    only_slow = SimParams(noise_m=0.0, corr_noise_m=0.0, pop_rate=0.0, flicker_rate=0.0,
                          swap_rate=0.0, drop_rate=0.0, time_jitter_s=0.0)  # fmt: skip
    obs, truth = observe(gt, params=only_slow, seed=5)
    body = obs.bodies[0]
    slow = body.extras["slow_error"]
    tracked = body.states == State.TRACKED
    np.testing.assert_allclose(
        (body.positions - truth.bodies[0].positions)[tracked], slow[tracked], atol=1e-12
    )
    # The placement part stays all take; shoulders and hips are placed furthest off.
    assert np.linalg.norm(slow, axis=-1).mean() > 0.005
    none = SimParams(bias_m=0.0, placement_m=0.0, foot_far_share=0.0)
    assert not observe(gt, params=none, seed=5)[0].bodies[0].extras["slow_error"].any()


def test_without_its_fast_faults_the_camera_keeps_its_slow_error_and_loses_the_rest() -> None:
    from skelfix.bench.cases import placed

    gt = placed(perform("squat", seconds=8.0, seed=3), 90.0)  # side-on: the camera swaps sides
    full, truth = observe(gt, seed=7)
    calm, calm_truth = observe(gt, seed=7, params=SimParams().without_fast_faults())
    a, b = full.bodies[0], calm.bodies[0]
    np.testing.assert_array_equal(a.extras["source_frame"], b.extras["source_frame"])
    np.testing.assert_array_equal(truth.bodies[0].positions, calm_truth.bodies[0].positions)
    np.testing.assert_array_equal(a.extras["slow_error"], b.extras["slow_error"])
    assert a.extras["swapped"].any()
    assert not b.extras["swapped"].any()
    # What is left of the error on tracked joints changes slowly: its second difference is
    # a small part of the full camera's (white noise and pops gone: pops back, 0.31).
    both = (a.states == State.TRACKED) & (b.states == State.TRACKED)
    both = both[2:] & both[1:-1] & both[:-2]

    def accel(body_positions: npt.NDArray[np.float64]) -> float:
        e = body_positions - truth.bodies[0].positions
        d2 = np.linalg.norm(e[2:] - 2 * e[1:-1] + e[:-2], axis=-1)
        return float(np.sqrt(np.mean(d2[both] ** 2)))

    assert accel(b.positions) < 0.10 * accel(a.positions)  # 0.09; the white noise back: 0.12
    # Flicker gone: facing the camera, its hands are never hidden.
    front = perform("arm-raise", seconds=8.0, seed=3)
    hands = [J(n + s) for n in ("Hand", "HandTip", "Thumb") for s in ("Left", "Right")]
    flicker = observe(front, seed=7)[0].bodies[0].states[:, hands]
    calm_hands = observe(front, seed=7, params=SimParams().without_fast_faults())[0]
    assert (flicker != State.TRACKED).any()
    assert (calm_hands.bodies[0].states[:, hands] == State.TRACKED).all()
    assert SimParams(noise_m=0.001).without_fast_faults().corr_noise_m == SimParams().corr_noise_m


def test_the_placement_is_largest_at_the_shoulders_and_hips() -> None:
    gt = perform("arm-raise", seconds=2.0, seed=2)
    still = SimParams(bias_m=0.0)
    place = np.stack([observe(gt, params=still, seed=s)[0].bodies[0].extras["slow_error"][0]
                      for s in range(40)])  # fmt: skip
    size = np.sqrt((place**2).mean(axis=(0, 2)))  # per joint, per axis (m)
    wide = [J(n) for n in ("ShoulderLeft", "ShoulderRight", "HipLeft", "HipRight")]
    assert size[wide].min() > 2 * size[J("Head")]
    assert 0.012 < size[wide].mean() < 0.03  # placement_m 5 mm × 4


def _squat_feet(seeds: range, params: SimParams | None = None) -> npt.NDArray[np.float64]:
    """:func:`~skelfix.synth.calibration.foot_turns` of simulated squats, one take per seed."""
    turns = []
    for seed in seeds:
        obs, _ = observe(perform("squat", seconds=2.0, seed=seed), params=params, seed=seed)
        turns += foot_turns(obs)
    return np.asarray(turns)


def test_the_camera_turns_about_one_foot_in_five_far_as_the_real_files_show() -> None:
    # The real files, per foot and take: 17 of 24 feet within 20 degrees of straight, four
    # turned 74-100 degrees. The built-in performer's feet point straight from its hips.
    far = float(np.mean(_squat_feet(range(40)) > FOOT_FAR_DEG))
    assert 0.1 <= far <= 0.3
    assert _squat_feet(range(10), SimParams(foot_far_share=0.0)).max() < FOOT_FAR_DEG
    from .conftest import SHARED_DATA

    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not present at {SHARED_DATA} (the simulated share of "
                    "far-turned feet was checked)")  # fmt: skip
    from skelfix.bench.cases import real_recordings

    real = np.asarray([a for _, r in real_recordings(SHARED_DATA) for a in foot_turns(r)])
    assert len(real) >= 10
    assert abs(far - float(np.mean(real > FOOT_FAR_DEG))) <= 0.1


def test_the_slow_drift_is_as_large_in_the_first_frames_as_later() -> None:
    """The camera's drift and correlated noise (:func:`_smooth_ou`) have their stationary spread
    from the first frame, as a camera that has been running: a take's first second, where a
    body's bone lengths are learnt, is seen no worse than the rest. Started at its OU's value,
    the spread began at 1.41 of it and took ~3 τ to settle."""
    from skelfix.synth.simulator import _smooth_ou

    for tau in (0.25, 1.5):
        x = _smooth_ou(np.random.default_rng(0), 200, (20_000,), 1.0, tau, 1 / 30)
        spread = x.std(axis=1)
        assert 0.95 < spread[0] < 1.05, tau
        assert np.all(spread[:60] < 1.1), tau
        assert 0.95 < spread[150:].mean() < 1.05, tau


def test_the_girdles_keep_their_length_as_in_the_real_files() -> None:
    # A Kinect fits a shoulder or hip with the trunk joint it hangs from: the shared real
    # files' shoulder and hip bones vary by a median 3.8 % (the limb bones' 4.1). The plain
    # simulated takes must be within a quarter of that median; with each joint's error its
    # own (girdle_share 0) they vary by 7.0 %, which fails here.
    real, sims = _real_and_simulated_stats()
    want = float(np.median([s.bone_cv_girdles_pct for s in real]))
    got = float(np.median([s.bone_cv_girdles_pct for s in sims]))
    print(f"shoulder and hip bone CV: real median {want:.2f} %, simulated {got:.2f} %")
    assert 0.75 * want <= got <= 1.25 * want
