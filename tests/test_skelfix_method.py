"""The default method ``skelfix`` and its offline smoother: each component does its job."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skelfix.methods.skelfix import SkelfixParams, SkelfixTracker
from skelfix.model.recording import Body, Provenance, Recording, State
from skelfix.model.skeleton import KINECT_V2
from skelfix.pipeline import LivePipeline, clean
from skelfix.synth.performer import Proportions, perform
from skelfix.synth.simulator import SimParams, observe

from .kernel_inputs import QUIET, side_on_swap_hips_turned

J = KINECT_V2.index


def _take(motion: str = "arm-raise", seconds: float = 8.0) -> tuple[Recording, Recording]:
    """A take the camera sees whole (no occlusion, no swaps), slight white noise."""
    obs, truth = observe(perform(motion, seconds=seconds, seed=3), params=QUIET, seed=5)
    assert (obs.bodies[0].states == State.TRACKED).all()
    return obs, truth


def _copy(obs: Recording) -> Recording:
    """The one-body recording ``obs`` with its own arrays, to be changed by a test."""
    return Recording(obs.times, obs.topology, [obs.bodies[0].take(slice(None))], obs.meta)


def _pop_moves(
    obs: Recording, joint: str, specs: tuple[str, ...], frames: int = 2
) -> dict[str, npt.NDArray[Any]]:
    """Per method, how far (m) each joint's output moves ``(T, J)`` when the camera puts
    ``joint`` 8 cm off (along x) for ``frames`` frames from frame 150: the camera's pop."""
    popped = _copy(obs)
    popped.bodies[0].positions[150 : 150 + frames, J(joint), 0] += 0.08
    return {spec: np.linalg.norm(clean(popped, spec).bodies[0].positions
                                 - clean(obs, spec).bodies[0].positions, axis=-1)
            for spec in specs}  # fmt: skip


def _lengths(pos: npt.NDArray[Any]) -> npt.NDArray[Any]:
    kids = [j for j, p in enumerate(KINECT_V2.parents) if p >= 0]
    par = [KINECT_V2.parents[j] for j in kids]
    return np.asarray(np.linalg.norm(pos[:, kids] - pos[:, par], axis=-1))


def _err(out: Recording, truth: Recording, rows: slice, joint: int) -> float:
    d = out.bodies[0].positions[rows, joint] - truth.bodies[0].positions[rows, joint]
    return float(np.nanmean(np.linalg.norm(d, axis=-1)))


def test_bones_keep_one_length_once_estimated() -> None:
    obs, _ = _take(seconds=12.0)
    out = clean(obs, "skelfix").bodies[0].positions
    lengths = _lengths(out)
    assert np.isfinite(lengths).all()
    # Refined for 30 samples (a few refused as outliers), then fixed: constant afterwards.
    assert np.ptp(lengths[200:], axis=0).max() < 1e-9
    raw = _lengths(obs.bodies[0].positions)
    assert np.ptp(raw[200:], axis=0).max() > 0.005
    free = _lengths(clean(obs, "skelfix:constrain=false").bodies[0].positions)
    assert np.ptp(free[200:], axis=0).max() > 0.005


def test_left_right_swap_is_repaired() -> None:
    # Side-on to the camera, where cameras swap left and right (the simulator's swaps are off
    # in this quiet take; one is put in by hand).
    from skelfix.bench.cases import placed

    obs, truth = observe(placed(perform("squat", seconds=8.0, seed=3), 70.0), params=QUIET,
                         seed=5)  # fmt: skip
    body = obs.bodies[0]
    mirror = list(KINECT_V2.mirror())
    seg = slice(120, 132)
    body.positions[seg] = body.positions[seg][:, mirror]
    wrist = J("WristLeft")
    raw_err = _err(obs, truth, seg, wrist)
    fixed = clean(obs, "skelfix")
    off = clean(obs, "skelfix:swap_repair=false")
    assert raw_err > 0.15
    assert _err(fixed, truth, seg, wrist) < 0.03
    assert _err(off, truth, seg, wrist) > 0.1
    prov = fixed.bodies[0].provenance
    assert prov is not None
    assert (prov[seg, wrist] == Provenance.SWAPPED).all()
    assert not (prov[:120] == Provenance.SWAPPED).any()


def test_a_swap_side_on_is_repaired_even_where_the_hips_alone_look_turned_to_the_camera() -> None:
    # Side-on, the camera's hips are its worst joints (their line lies along its depth): here
    # they turn 60° towards it for three seconds while the body stays at 70°, and the camera
    # swaps left and right for 2.7 s in the middle of that. Judged by the hips alone the body
    # faced the camera and the repair stopped (wrists 0.47 m off); judged by hips and
    # shoulders it is side-on.
    obs, truth, seg = side_on_swap_hips_turned()
    wrists = [J("WristLeft"), J("WristRight")]
    fixed = clean(obs, "skelfix")
    assert min(_err(obs, truth, seg, w) for w in wrists) > 0.15  # the camera's swap
    assert max(_err(fixed, truth, seg, w) for w in wrists) < 0.03


def test_a_swap_facing_the_camera_is_not_believed() -> None:
    # Facing the camera left and right are plain to see: a "swap" there is the prediction's
    # mistake (e.g. after the arms left the view), and the measurement is kept. (The feet are
    # out of the judgement here, which would see the mirror: the next test.)
    obs, _ = _take("squat")
    body = obs.bodies[0]
    body.positions[120:132] = body.positions[120:132][:, list(KINECT_V2.mirror())]
    kept = clean(obs, "skelfix:swap_feet_m=0").bodies[0].provenance
    exchanged = clean(obs, "skelfix:swap_feet_m=0,swap_facing_deg=90").bodies[0].provenance
    assert kept is not None
    assert exchanged is not None
    # The first frames of it are kept as measured (the gate); without the gate they are
    # exchanged at once. (A mirrored input that goes on is followed, and then looks like a
    # body with its back to the camera: there the repair is allowed again.)
    assert not (kept[:123] == Provenance.SWAPPED).any()
    assert (exchanged[120:123] == Provenance.SWAPPED).any()


def test_a_body_mirrored_facing_the_camera_is_exchanged_back_by_where_its_feet_point() -> None:
    # Labels mirrored, the feet point the way the hips' line says is backwards: that is no
    # body turned away (its feet would point away from the camera), but a mirror. It is
    # exchanged back in every frame; without the feet the filter follows it and then
    # "repairs" the honest frames after it for seconds.
    obs, truth = _take("squat")
    body = obs.bodies[0]
    seg = slice(120, 132)
    body.positions[seg] = body.positions[seg][:, list(KINECT_V2.mirror())]
    wrist = J("WristLeft")
    fixed = clean(obs, "skelfix")
    blind = clean(obs, "skelfix:swap_feet_m=0")
    prov = fixed.bodies[0].provenance
    assert prov is not None
    assert (prov[seg, wrist] == Provenance.SWAPPED).all()
    assert not (prov[:120] == Provenance.SWAPPED).any()
    assert not (prov[132:] == Provenance.SWAPPED).any()
    assert _err(fixed, truth, slice(120, 200), wrist) < 0.02
    assert _err(blind, truth, slice(120, 200), wrist) > 0.2


def test_a_hip_line_turned_from_the_shoulders_alone_is_no_mirror() -> None:
    # A real camera can put the hips' line far from the shoulders' (NTU's kicks: 50-100
    # degrees): then the hips face away from the feet while the shoulders do not, and nothing
    # is exchanged. (Both lines turned, it would be a mirror.)
    from skelfix.bench.cases import placed

    obs, _ = observe(placed(perform("squat", seconds=8.0, seed=3), 60.0), params=QUIET, seed=5)
    body = obs.bodies[0]
    seg = slice(120, 150)
    hips = [J("HipLeft"), J("HipRight")]
    body.positions[seg, hips] = body.positions[seg][:, hips[::-1]]  # the hips' line reversed
    prov = clean(obs, "skelfix").bodies[0].provenance
    assert prov is not None
    assert not (prov == Provenance.SWAPPED).any()
    # the same reversal with the shoulders' line too is taken for a mirror
    shoulders = [J("ShoulderLeft"), J("ShoulderRight")]
    body.positions[seg, shoulders] = body.positions[seg][:, shoulders[::-1]]
    prov = clean(obs, "skelfix").bodies[0].provenance
    assert prov is not None
    assert (prov[seg] == Provenance.SWAPPED).any(axis=1).all()


def test_one_foot_turned_back_does_not_stop_a_swap_repair() -> None:
    # A foot can point backwards (a pivot, in CMU 131_03): alone it would say the camera's
    # swap is the right way round. With the other foot not tracked the feet do not judge,
    # and the prediction repairs the swap as before.
    from skelfix.bench.cases import placed

    obs, truth = observe(placed(perform("squat", seconds=8.0, seed=3), 60.0), params=QUIET,
                         seed=5)  # fmt: skip
    body = obs.bodies[0]
    foot, ankle = J("FootRight"), J("AnkleRight")
    turned = slice(100, 150)
    body.positions[turned, foot] = 2 * body.positions[turned, ankle] - body.positions[turned, foot]
    body.states[turned, J("AnkleLeft")] = State.INFERRED
    seg = slice(120, 132)
    mirror = list(KINECT_V2.mirror())
    body.positions[seg] = body.positions[seg][:, mirror]
    body.states[seg] = body.states[seg][:, mirror]
    wrist = J("WristLeft")
    assert _err(obs, truth, seg, wrist) > 0.15
    assert _err(clean(obs, "skelfix"), truth, seg, wrist) < 0.03


def test_hidden_elbow_is_placed_by_ik_from_the_tracked_wrist() -> None:
    obs, truth = _take("arm-raise")
    body = obs.bodies[0]
    seg = slice(100, 160)  # 2 s of a moving arm
    elbow = J("ElbowRight")
    body.positions[seg, elbow] = np.nan
    body.states[seg, elbow] = State.NOT_TRACKED
    ik = _err(clean(obs, "skelfix"), truth, seg, elbow)
    no_ik = _err(clean(obs, "skelfix:use_ik=false"), truth, seg, elbow)
    paper = _err(clean(obs, "paper"), truth, seg, elbow)
    assert ik < 0.03
    assert ik < 0.5 * no_ik
    assert ik < 0.5 * paper


def test_output_between_frames_keeps_the_bone_lengths() -> None:
    obs, _ = _take()
    out = clean(obs, "skelfix", rate=90.0)
    lengths = _lengths(out.bodies[0].positions)
    assert out.n_frames > 2.9 * obs.n_frames
    assert np.isfinite(lengths[300:]).all()
    assert np.ptp(lengths[300:], axis=0).max() < 1e-6


def test_a_body_lost_then_found_again() -> None:
    obs, truth = _take(seconds=5.0)
    body = obs.bodies[0]
    body.positions[50:100] = np.nan  # nothing for 1.7 s (longer than max_root_coast_s)
    body.states[50:100] = State.NOT_TRACKED
    out = clean(obs, "skelfix").bodies[0].positions
    assert np.isnan(out[95]).all()  # no guess after a second of nothing
    assert np.isfinite(out[110]).all()
    assert _err(Recording(obs.times, KINECT_V2, [Body("x", out, body.states, body.present)], {}),
                truth, slice(110, None), J("HandRight")) < 0.03  # fmt: skip


def test_offline_smoother_fixes_lengths_and_beats_the_live_method() -> None:
    obs, truth = observe(perform("walk-circle", seconds=10.0, seed=4), seed=9)
    live = clean(obs, "skelfix")
    offline = clean(obs, "skelfix-offline")
    lengths = _lengths(offline.bodies[0].positions)
    assert np.nanmax(np.nanstd(lengths, axis=0) / np.nanmean(lengths, axis=0)) < 1e-9

    def mpjpe(r: Recording) -> float:
        d = r.bodies[0].positions - truth.bodies[0].positions
        return float(np.nanmean(np.linalg.norm(d, axis=-1)))

    assert mpjpe(offline) < mpjpe(live) < mpjpe(obs)


def test_offline_smoother_refuses_the_live_path() -> None:
    with pytest.raises(ValueError, match="cannot run live"):
        LivePipeline("skelfix-offline", KINECT_V2)
    obs, _ = _take(seconds=2.0)
    with pytest.raises(ValueError, match="give no rate"):
        clean(obs, "skelfix-offline", rate=90.0)


def test_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="swap_ratio"):
        SkelfixParams(swap_ratio=0.0)
    with pytest.raises(ValueError, match="noise_tracked"):
        SkelfixParams(noise_tracked=float("nan"))
    with pytest.raises(ValueError, match="noise_ik"):
        SkelfixParams(noise_ik=0.0)
    with pytest.raises(ValueError, match="length_samples"):
        SkelfixParams(length_samples=-1)
    with pytest.raises(ValueError, match="swap_max_frames"):
        SkelfixParams(swap_max_frames=0)
    with pytest.raises(ValueError, match="unknown setting"):
        clean(_take(seconds=1.0)[0], "skelfix:nope=1")


def test_garbage_frames_do_not_break_the_tracker() -> None:
    tracker = SkelfixTracker(KINECT_V2, batch=2)
    rng = np.random.default_rng(0)
    for f in range(60):
        pos = rng.normal(size=(2, KINECT_V2.n_joints, 3)) + [0.0, 0.0, 2.5]
        pos[0, rng.random(KINECT_V2.n_joints) < 0.3] = np.nan
        pos[1, :, 1] = np.inf if f == 30 else pos[1, :, 1]
        states = rng.integers(0, 3, size=(2, KINECT_V2.n_joints)).astype(np.int8)
        out, prov = tracker.step(np.full(2, f / 30), pos, states)
        assert out.shape == pos.shape
        assert prov.shape == states.shape
        assert not np.isinf(out).any()


_SIDE_ON = observe(perform("walk-circle", seconds=4.0, seed=7), seed=11)[0]


def _moved(rot: np.ndarray[Any, Any], shift: Any) -> Recording:
    body = _SIDE_ON.bodies[0]
    moved = Body(body.id, body.positions @ rot.T + shift, body.states, body.present)
    return Recording(_SIDE_ON.times, KINECT_V2, [moved], dict(_SIDE_ON.meta))


def _check_moved(rot: np.ndarray[Any, Any], shift: Any, method: str) -> None:
    want = clean(_SIDE_ON, method).bodies[0].positions @ rot.T + shift
    got = clean(_moved(rot, shift), method).bodies[0]
    np.testing.assert_allclose(got.positions, want, atol=1e-6, equal_nan=True)
    prov = clean(_SIDE_ON, method).bodies[0].provenance
    assert prov is not None
    assert got.provenance is not None
    np.testing.assert_array_equal(got.provenance, prov)
    # The take exercises the swap repair and the estimates, not only tracked joints.
    assert (prov == Provenance.SWAPPED).any()
    assert (prov == Provenance.ESTIMATED).any()


@settings(max_examples=8, deadline=None)
@given(
    st.floats(-np.pi, np.pi), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
    st.tuples(*[st.floats(-3.0, 3.0)] * 3),
)  # fmt: skip
def test_a_rigid_motion_of_the_input_moves_the_output_the_same_way(
    angle: float, ax: float, ay: float, shift: tuple[float, float, float]
) -> None:
    """With swap repair at any heading and the feet out of its judgement (both read the
    ground, +Y up), every rule uses distances and angles only."""
    axis = np.array([ax, ay, 1.0]) / np.linalg.norm([ax, ay, 1.0])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    _check_moved(rot, shift, "skelfix:swap_facing_deg=90,swap_feet_m=0")


@settings(max_examples=6, deadline=None)
@given(st.floats(-np.pi, np.pi))
def test_turning_the_scene_about_the_camera_moves_the_output_the_same_way(angle: float) -> None:
    """The default swap repair depends on how the body faces the camera: turning everything
    about the camera's vertical axis keeps that, and the output turns with the input."""
    c, s = np.cos(angle), np.sin(angle)
    _check_moved(np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]), np.zeros(3), "skelfix")


def test_offline_smoother_keeps_bodies_apart_and_absent_frames_absent() -> None:
    a, _ = observe(perform("squat", seconds=4.0, seed=1), seed=3)
    b, _ = observe(perform("arm-raise", seconds=4.0, seed=2), seed=4)
    n = min(a.n_frames, b.n_frames)
    second = b.bodies[0].take(slice(0, n))
    second.id = "second"
    second.present[40:70] = False
    second.positions[~second.present] = np.nan
    second.states[~second.present] = State.NOT_TRACKED
    first = a.bodies[0].take(slice(0, n))
    rec = Recording(a.times[:n], KINECT_V2, [first, second], dict(a.meta))
    out = clean(rec, "skelfix-offline")
    assert [x.id for x in out.bodies] == [first.id, "second"]
    gone = out.bodies[1]
    assert np.isnan(gone.positions[40:70]).all()
    assert np.isfinite(gone.positions[75:]).all()
    # One length per bone and body; batching the bodies together changes nothing for either.
    la, lb = _lengths(out.bodies[0].positions), _lengths(gone.positions[75:])
    assert np.nanmax(np.nanstd(la, axis=0)) < 1e-9
    assert np.nanmax(np.nanstd(lb, axis=0)) < 1e-9
    alone = clean(Recording(a.times[:n], KINECT_V2, [first], dict(a.meta)), "skelfix-offline")
    np.testing.assert_allclose(out.bodies[0].positions, alone.bodies[0].positions, atol=1e-9)


def _left_leg(obs: Recording) -> tuple[Body, npt.NDArray[Any], npt.NDArray[Any]]:
    """The performer, and per frame the unit vectors down its left leg (hip to ankle) and
    across it (sideways, out of the plane of the leg and the hips)."""
    body = obs.bodies[0]
    down = body.positions[:, J("AnkleLeft")] - body.positions[:, J("HipLeft")]
    down /= np.linalg.norm(down, axis=-1, keepdims=True)
    across = np.cross(down, body.positions[:, J("HipLeft")] - body.positions[:, J("HipRight")])
    across /= np.linalg.norm(across, axis=-1, keepdims=True)
    return body, down, across


def _hidden_knee_error(obs: Recording, seen: npt.NDArray[Any], seconds: tuple[float, float],
                       methods: tuple[str, str]) -> tuple[float, float]:  # fmt: skip
    """The left knee hidden over ``seconds``: each method's mean distance (m) there from the
    knee as the camera had it (``seen``, every frame)."""
    body, knee = obs.bodies[0], J("KneeLeft")
    t = obs.times - obs.times[0]
    seg = slice(int(np.searchsorted(t, seconds[0])), int(np.searchsorted(t, seconds[1])))
    body.positions[seg, knee] = np.nan
    body.states[seg, knee] = State.NOT_TRACKED

    def error(method: str) -> float:
        out = clean(obs, method).bodies[0].positions[seg, knee]
        return float(np.mean(np.linalg.norm(out - seen[seg], axis=-1)))

    return error(methods[0]), error(methods[1])


def test_a_hidden_knee_stays_where_the_camera_put_it_not_where_the_mean_lengths_do() -> None:
    """Cameras place a joint a few centimetres off from where the take's mean bone lengths
    would, and the offset wanders: a knee hidden from a still leg should stay where the camera
    last had it (``ik_residual_s``) instead of jumping onto the mean lengths' answer."""
    obs, _ = _take("arm-raise")
    body, _, across = _left_leg(obs)
    t = obs.times - obs.times[0]
    # The camera's knee moves 4 cm off the hip-ankle line over seconds 2-4, after the lengths
    # are learnt (as a camera's knee on the kneecap, or its wandering bias, does).
    slide = 0.04 * np.clip((t - 2.0) / 2.0, 0.0, 1.0)
    body.positions[:, J("KneeLeft")] += slide[:, None] * across
    seen = body.positions[:, J("KneeLeft")].copy()
    kept, plain = _hidden_knee_error(obs, seen, (5.0, 6.5), ("skelfix", "skelfix:ik_residual_s=0"))
    assert kept < 0.015
    assert kept < 0.5 * plain


def test_a_hidden_knee_of_a_still_straight_leg_stays_put_while_the_camera_shin_shrinks() -> None:
    """Near full stretch a centimetre on the hip-ankle distance moves a two-bone IK's knee by
    several, and real cameras' limb lengths wander by 3-36 mm: a knee hidden on a still,
    nearly straight leg keeps the place it was seen at relative to the leg (``ik_hold_m``)
    instead of bending out as the camera's ankle creeps up."""
    obs, _ = _take("arm-raise")
    body, down, across = _left_leg(obs)
    body.positions[:, J("KneeLeft")] += 0.025 * across  # the camera's knee 2.5 cm off the line
    seen = body.positions[:, J("KneeLeft")].copy()
    # While the knee is hidden (5-6.5 s) the camera's ankle creeps 3 cm up the leg (its shin
    # shrinking, as a real camera's did), with a few millimetres of jitter on top.
    t = obs.times - obs.times[0]
    seg = slice(int(np.searchsorted(t, 5.0)), int(np.searchsorted(t, 6.5)))
    n = seg.stop - seg.start
    creep = -0.03 * np.linspace(0.0, 1.0, n) + np.random.default_rng(7).normal(0.0, 0.003, n)
    body.positions[seg, J("AnkleLeft")] += creep[:, None] * down[seg]
    held, ik_alone = _hidden_knee_error(obs, seen, (5.0, 6.5), ("skelfix", "skelfix:ik_hold_m=0"))
    assert held < 0.015
    assert held < 0.4 * ik_alone  # 0.34 (the IK alone's knee depends on the learnt shin)


def _bone(pos: npt.NDArray[Any], joint: str) -> npt.NDArray[Any]:
    """The length (m) per frame of the bone ending at ``joint``."""
    j = J(joint)
    return np.asarray(np.linalg.norm(pos[:, j] - pos[:, KINECT_V2.parents[j]], axis=-1))


def test_a_hand_seen_in_flashes_stops_changing_length_once_the_body_is_learnt() -> None:
    """A hand tracked for two frames a second (behind the other person the rest of the time)
    would take its length samples one by one all through the take, its length changing with
    each; after ``length_learn_s`` it takes only what it lacks of the warm-up."""
    obs, _ = _take(seconds=12.0)
    body = obs.bodies[0]
    hidden = (np.arange(obs.n_frames) % 30) >= 2
    for name in ("HandLeft", "HandTipLeft", "ThumbLeft", "HandRight", "HandTipRight",
                 "ThumbRight"):  # fmt: skip
        body.states[hidden, J(name)] = State.NOT_TRACKED
        body.positions[hidden, J(name)] = np.nan
    late = obs.times - obs.times[0] > 9.0  # 2 s of learning, then up to the warm-up's 10
    learnt = _bone(clean(obs, "skelfix").bodies[0].positions, "HandLeft")[late]
    endless = _bone(clean(obs, "skelfix:length_learn_s=0").bodies[0].positions, "HandLeft")[late]
    assert np.ptp(learnt) < 1e-9
    assert np.ptp(endless) > 1e-4  # the same take, learning without end: it keeps changing


def test_legs_that_come_into_view_late_still_learn_their_length() -> None:
    """Legs out of view for the first 4 s (the user close to the camera, then stepping back):
    past ``length_learn_s`` they still take their warm-up's samples, so the shins end near the
    camera's length instead of staying at the population prior."""
    gt = perform("arm-raise", seconds=10.0, seed=3, proportions=Proportions.person(1.75, 11))
    obs, truth = observe(gt, params=QUIET, seed=5)
    body = obs.bodies[0]
    early = obs.times - obs.times[0] < 4.0
    for name in ("KneeLeft", "AnkleLeft", "FootLeft", "KneeRight", "AnkleRight", "FootRight"):
        body.states[early, J(name)] = State.NOT_TRACKED
        body.positions[early, J(name)] = np.nan
    shin = float(_bone(truth.bodies[0].positions, "AnkleLeft")[0])
    prior = Proportions(1.75).length("shin")
    assert abs(prior - shin) > 0.01  # this person's shins are not the average's
    out = _bone(clean(obs, "skelfix").bodies[0].positions, "AnkleLeft")[-1]
    assert abs(out - shin) < 0.35 * abs(prior - shin)


def test_a_knee_seen_in_flashes_at_the_frame_edge_gets_its_thigh_length() -> None:
    """Legs below the view but for the knees, tracked a few frames at a time as they rise: the
    thigh's length samples must not be projected on a direction predicted without seeing the
    knee (hanging down while the knee is forward: each sample the cosine of the miss short, the
    tracked knee put short of where the camera had it)."""
    gt = perform("march", seconds=10.0, seed=3, proportions=Proportions.person(1.75, 11))
    obs, truth = observe(gt, params=QUIET, seed=5)
    body = obs.bodies[0]
    seen = (np.arange(obs.n_frames) % 20) < 3
    for side in ("Left", "Right"):
        for name in ("Knee", "Ankle", "Foot"):
            gone = ~seen if name == "Knee" else slice(None)
            body.states[gone, J(name + side)] = State.NOT_TRACKED
            body.positions[gone, J(name + side)] = np.nan
    thigh = float(_bone(truth.bodies[0].positions, "KneeLeft")[0])
    out = float(_bone(clean(obs, "skelfix").bodies[0].positions, "KneeLeft")[-1])
    # Projected on the guess: 18 mm short. This person's thigh is 7.6 % over the length
    # prior's. Each flash is a knee found again, gliding to the camera (found_again_s), its
    # prediction behind it: its samples are projected only when nearer it then, else taken
    # as measured (7.9 mm short at the first frame's limit alone; 10.5 with the glide and the
    # projection's usual guard). Now 5.2 mm, all but 0.6 of it the prior's pull.
    assert abs(out - thigh) < 0.007


def test_a_pop_of_the_camera_is_weighed_down() -> None:
    # Real Kinect v2 files jump now and then by centimetres for a frame or two while the joint
    # is still: an 8 cm jump of the head for two frames. A Gaussian update (the default)
    # follows it most of the way; Huber's rule (robust_sigmas, an option) caps each frame's pull.
    # This body's head and neck are the adult averages', 3-4 % longer than the length prior's
    # Kinect v2 shares: the noise each joint learns takes in the bones' small miss, and the cap
    # (2.5 of its σ) is looser than on a body of the prior's own proportions (4.2 cm against
    # 2.8 of the default's 6.8). Both without the manoeuvre rule: a jump held two frames is,
    # on its second, what the start of a fast move is (two innovations far out the same way),
    # and the rule widens the filter's spread, the cap's σ with it (5.1 cm against 6.9).
    obs, _ = _take()
    off = "maneuver_sigmas=0,length_prior=0"  # the bones the camera's own (see above)
    moves = _pop_moves(obs, "Head", (f"skelfix:robust_sigmas=2.5,{off}", f"skelfix:{off}"))
    moved = {spec: float(m[:, J("Head")].max()) for spec, m in moves.items()}
    assert moved[f"skelfix:robust_sigmas=2.5,{off}"] < 0.7 * moved[f"skelfix:{off}"]
    assert moved[f"skelfix:{off}"] > 0.045


def test_a_whole_body_move_is_not_taken_for_a_jump() -> None:
    # The whole body 10 cm to the side in one frame: every bone as measured is unchanged, so
    # Huber's rule must not hold the bones back while the root's filter catches up (measured
    # on their anchors alone it did: 31 % overshoot against 21 % without the rule).
    obs, _ = _take()
    moved = _copy(obs)
    moved.bodies[0].positions[150:, :, 0] += 0.10
    shift = {}
    for spec in ("skelfix:robust_sigmas=2.5", "skelfix"):
        a = clean(obs, spec).bodies[0].positions[:, J("HandLeft"), 0]
        b = clean(moved, spec).bodies[0].positions[:, J("HandLeft"), 0]
        shift[spec] = b - a
    on, off = shift["skelfix:robust_sigmas=2.5"], shift["skelfix"]
    assert np.abs(on[150:170] - off[150:170]).max() < 0.005
    assert on[160] > 0.09  # followed within a third of a second


def _placed_take() -> tuple[Recording, Recording]:
    """A take seen whole, slight noise, each joint put off its centre the same way all take
    (the camera's own placement, most at the shoulders and hips, as the simulator has it)."""
    params = SimParams(**{**QUIET.__dict__, "placement_m": 0.008})
    obs, truth = observe(perform("shoulder-stretch", seconds=8.0, seed=4), params=params, seed=9)
    assert (obs.bodies[0].states == State.TRACKED).all()
    return obs, truth


def test_the_tree_fit_keeps_every_length_and_brings_the_joints_to_the_camera() -> None:
    # Placed parent first, every joint inherits its parent's miss; the fit moves the whole
    # tree (translation, then each bone's direction) towards the camera's joints instead.
    obs, truth = _placed_take()
    fit = clean(obs, "skelfix").bodies[0].positions
    plain = clean(obs, "skelfix:tree_fit_sweeps=0").bodies[0].positions
    # Every bone keeps the length the filter gave it, in every frame.
    np.testing.assert_allclose(_lengths(fit), _lengths(plain), atol=1e-9)
    rows = slice(60, None)
    cam = obs.bodies[0].positions[rows]
    to_cam = {k: np.linalg.norm(p[rows] - cam, axis=-1).mean(axis=0) for k, p in
              (("fit", fit), ("plain", plain))}  # fmt: skip
    to_truth = {k: float(np.linalg.norm(p[rows] - truth.bodies[0].positions[rows], axis=-1).mean())
                for k, p in (("fit", fit), ("plain", plain))}  # fmt: skip
    print("to the camera (mm):", (to_cam["plain"].mean() * 1e3).round(1), "->",
          (to_cam["fit"].mean() * 1e3).round(1), "; to the truth:",
          round(to_truth["plain"] * 1e3, 1), "->", round(to_truth["fit"] * 1e3, 1))  # fmt: skip
    assert to_cam["fit"].mean() < 0.9 * to_cam["plain"].mean()
    assert to_truth["fit"] < 0.95 * to_truth["plain"]


def test_the_tree_fit_does_not_learn_a_pop() -> None:
    # An 8 cm jump of a wrist for two frames is beyond the fit's gate: the fit follows it no
    # more than the filters do.
    obs, _ = _placed_take()
    moves = _pop_moves(obs, "WristLeft", ("skelfix", "skelfix:tree_fit_sweeps=0"))
    moved = {spec: m.max(axis=1) for spec, m in moves.items()}
    fit, plain = moved["skelfix"], moved["skelfix:tree_fit_sweeps=0"]
    after = slice(154, 170)  # (later the two runs part by the filters' own adaptation)
    print(
        "moved (mm):",
        (fit.max() * 1e3).round(1),
        (plain.max() * 1e3).round(1),
        "after:",
        (fit[after].max() * 1e3).round(1),
        (plain[after].max() * 1e3).round(1),
    )
    assert fit.max() < plain.max() + 0.003
    assert fit[after].max() < plain[after].max() + 0.002  # nothing of it is kept


def test_a_length_prior_set_in_code_is_the_one_the_tracker_starts_from() -> None:
    # The default prior is people as a Kinect v2 measures them; a tracker given the adult
    # averages' table instead (a clean_many stage built in code) starts this averages-built
    # body's forearms at their true length, the default short (its prior is a fifth short, the
    # first frame's sample pulls it most of the way); a prior of another shape is refused.
    from skelfix.errors import MethodError
    from skelfix.model.anthropometry import bone_ratios
    from skelfix.pipeline import clean_many

    obs, truth = _take(seconds=2.0)
    true = float(_bone(truth.bodies[0].positions, "WristLeft")[0])

    def first_forearm(prior: npt.NDArray[Any] | None) -> float:
        def build(topo: Any, n: int) -> SkelfixTracker:
            return SkelfixTracker(topo, batch=n, prior=prior)

        out = clean_many([obs], "skelfix", build=build)[0]
        assert out.meta["method"] == "skelfix"
        return float(_bone(out.bodies[0].positions, "WristLeft")[0])

    averages, default = first_forearm(bone_ratios()), first_forearm(None)
    assert abs(averages / true - 1) < 0.02
    assert default / true < 0.98  # 0.97: the first frame's sample weighs less than the prior
    assert default < averages - 0.005  # 9 mm: the first frame's sample weighs as much
    with pytest.raises(MethodError, match="length prior"):
        SkelfixTracker(KINECT_V2, prior=np.ones(20))


def _started_mirrored(yaw_deg: float = 90.0) -> tuple[Recording, Recording]:
    """Turned ``yaw_deg`` from the camera, which swaps left and right for the first half
    second, and after that for 3 frames of every 30."""
    from skelfix.bench.cases import placed

    gt = placed(perform("arm-raise", seconds=12.0, seed=3), yaw_deg)
    obs, truth = observe(gt, params=QUIET, seed=5)
    body = obs.bodies[0]
    mirror = list(KINECT_V2.mirror())
    swapped = np.zeros(obs.n_frames, dtype=bool)
    swapped[:15] = True
    swapped[(np.arange(obs.n_frames) % 30) < 3] = True  # 3 frames of every 30
    body.positions[swapped] = body.positions[swapped][:, mirror]
    body.states[swapped] = body.states[swapped][:, mirror]
    return obs, truth


def _mirrored_frames(out: Recording, truth: Recording) -> npt.NDArray[np.bool_]:
    """Per frame: the output's left limbs nearer the truth's right ones than its left."""
    o, t = out.bodies[0].positions, truth.bodies[0].positions
    limbs = [J("WristLeft"), J("ElbowLeft"), J("KneeLeft"), J("AnkleLeft")]
    right = [KINECT_V2.mirror()[j] for j in limbs]
    own = np.linalg.norm(o[:, limbs] - t[:, limbs], axis=-1).mean(axis=1)
    other = np.linalg.norm(o[:, limbs] - t[:, right], axis=-1).mean(axis=1)
    return np.asarray(own > other)


def test_a_filter_started_on_a_swapped_body_recovers_though_the_camera_swaps_now_and_then() -> None:
    # Without the feet to judge by, the filter starts on the mirrored body; the camera's own
    # short swaps interrupt the repairs of the wrong body. The repair must give way to the
    # camera (it repairs nearly every frame: over 90 % of about the last 45), and the output
    # must end the right way round.
    obs, truth = _started_mirrored()
    mirrored = _mirrored_frames(clean(obs, "skelfix:swap_feet_m=0"), truth)
    late = obs.times - obs.times[0] > 6.0
    assert mirrored[:15].all()  # it did start mirrored
    assert np.mean(mirrored[late]) < 0.05


def test_a_body_the_camera_starts_mirrored_is_never_mirrored_where_the_feet_are_seen() -> None:
    # The same take turned 60 degrees, where both feet are tracked: by where they point the
    # filter starts the right way round, and stays. (90 degrees, the far ankle is inferred
    # and the feet do not judge.)
    obs, truth = _started_mirrored(60.0)
    assert not _mirrored_frames(clean(obs, "skelfix"), truth).any()


def _crossed(motion: str, seed: int) -> tuple[Recording, Recording]:
    """``motion`` seen from the front while someone walks to and fro between the camera and
    the performer, 1 m nearer, 1.6 m either side (the performer's joints hidden and found
    again each time the walker passes)."""
    from skelfix.bench.cases import placed
    from skelfix.synth.simulator import Camera

    gt = perform(motion, seconds=8.0, seed=seed)
    walker = placed(perform("walk-circle", seconds=8.0, seed=seed + 1), 0.0, dz=-1.0)
    walker.bodies[0].positions[..., 0] += 1.6 * np.sin(2 * np.pi * walker.times / 7.0)[:, None]
    return observe(gt, camera=Camera(2.8, 1.0), params=SimParams(fov_deg=(70.6, 60.0)),
                   seed=seed, others=[walker])  # fmt: skip


def test_a_joint_found_again_glides_to_the_camera_where_people_cross() -> None:
    # Where someone crosses in front, most of the output's jitter comes within a few frames of
    # a joint changing state; the first frame a joint is tracked again it moves at most
    # found_again_pull of the way, and the limit rises to none over found_again_s. Measured
    # here, against found_again_pull=1: jitter -11.0, -2.0, -2.1 % on these three takes,
    # MPJPE +0.65, -0.02, +0.02 % (with the first frame's limit alone, at 0.6: jitter -5.3,
    # -1.2, -0.5 %, MPJPE +0.09, 0.00, -0.01 %).
    from skelfix.model.metrics import error_jitter_mm, mpjpe_mm

    jitter, mpjpe = [], []
    for motion, seed in (("squat", 11), ("arm-raise", 12), ("shoulder-stretch", 13)):
        obs, truth = _crossed(motion, seed)
        t, frames = truth.bodies[0].positions, obs.bodies[0].extras["source_frame"]
        outs = [clean(obs, spec).bodies[0].positions
                for spec in ("skelfix:found_again_pull=1", "skelfix")]  # fmt: skip
        jitter.append(error_jitter_mm(outs[1], t, frames) / error_jitter_mm(outs[0], t, frames))
        mpjpe.append(mpjpe_mm(outs[1], t)[0] / mpjpe_mm(outs[0], t)[0])
    print("jitter / without:", np.round(jitter, 4), "MPJPE / without:", np.round(mpjpe, 4))
    assert np.mean(jitter) < 0.97
    assert max(mpjpe) < 1.01


def _foot_found_again(spec: str) -> tuple[npt.NDArray[np.float64], float, npt.NDArray[Any]]:
    """A still body whose left ankle and foot the camera only guesses for a second, 20 cm
    ahead of where they are (as a near camera guesses feet out of its view), then tracks again
    from frame 60 where they are: the ankle's output under ``spec``, how far the camera's
    ankle is from the output's frame 59, and the still pose."""
    obs, _ = _take("squat", seconds=4.0)
    body = obs.bodies[0]
    still = body.positions[:1].copy()
    body.positions[:] = still + np.random.default_rng(8).normal(0, 0.002, body.positions.shape)
    feet = [J("AnkleLeft"), J("FootLeft")]
    body.positions[30:60, feet, 2] -= 0.20
    body.states[30:60, feet] = State.INFERRED
    ankle = J("AnkleLeft")
    out = clean(obs, spec).bodies[0].positions[:, ankle]
    return out, float(np.linalg.norm(body.positions[60, ankle] - out[59])), still[0, ankle]


def test_a_foot_stepping_back_into_view_glides_to_the_camera_not_jumps() -> None:
    # The first frame goes at most found_again_pull of the way, the next few the rest; with
    # the rule off (1) it jumps all the way at once.
    for pull in (0.4, 0.6, 1.0):
        out, gap, still = _foot_found_again(f"skelfix:found_again_pull={pull}")
        first = np.linalg.norm(out[60] - out[59])
        assert gap > 0.08  # the guesses had pulled the output well away
        if pull < 1:
            assert (pull - 0.15) * gap < first < (pull + 0.05) * gap
            assert np.linalg.norm(out[66] - still) < 0.02  # there within 0.2 s
        else:
            assert first > 0.9 * gap


def test_a_foot_found_again_glides_over_several_frames_not_one_and_a_step() -> None:
    # With the limit on the first frame alone, the second frame took the rest in one step; the
    # limit rising evenly over found_again_s spreads it, so the ankle's path bends less
    # (its second differences over the frames around frame 60) and arrives all the same.
    bends = []
    for glide in (0.0, 0.2):
        out, gap, still = _foot_found_again(f"skelfix:found_again_s={glide}")
        d2 = out[59:68] - 2 * out[58:67] + out[57:66]
        bends.append(float(np.sum(d2 * d2)) / gap**2)
        assert np.linalg.norm(out[70] - still) < 0.02  # there within 1/3 s either way
    print(f"ankle's squared bend / gap²: first frame only {bends[0]:.3f}, glide {bends[1]:.3f}")
    assert bends[1] < 0.7 * bends[0]


def test_a_skeleton_of_several_trees_is_refused_not_cleaned_to_nan() -> None:
    """A topology made in code with two trees and a loose marker (a body and a prop): the
    kernel places one tree from its root, and left every joint of the others NaN. ``skelfix``
    refuses it, naming the joints without a parent and the methods that take it, and ``paper``
    cleans it with every joint kept."""
    from skelfix.errors import MethodError
    from skelfix.model.skeleton import Topology

    forest = Topology("forest", ("root0", "a", "root1", "b", "m"), (-1, 0, -1, 2, -1))
    rng = np.random.default_rng(4)
    n = 60
    rest = np.array([[0, 1, 2], [0, 1.3, 2], [0.5, 1, 2], [0.5, 1.3, 2], [1, 1, 2]])
    pos = rest + rng.normal(size=(n, 5, 3)) * 0.003
    states = np.full((n, 5), State.TRACKED, dtype=np.int8)
    rec = Recording(np.arange(n) / 30.0, forest, [Body("0", pos, states, np.ones(n, bool))])
    with pytest.raises(
        MethodError, match=r"needs one tree.*\(root0, root1, m\).*paper or paper-kalman"
    ):
        clean(rec, "skelfix")
    with pytest.raises(MethodError, match="needs one tree"):
        LivePipeline("skelfix", forest)
    out = clean(rec, "paper").bodies[0].positions
    assert np.isfinite(out).all()
    assert np.abs(out - pos).max() < 0.02


def test_a_leg_only_ever_guessed_follows_its_guesses_slowly_and_a_seen_one_as_before() -> None:
    """A leg the camera has only ever guessed (out of its view from the first frame: every
    guess a few centimetres off, a new offset every 5 frames) is followed with never_tracked_q
    of the process noise: its output jitters less than with the full noise. An arm inferred
    only after it was tracked is not such a joint, nor is an elbow only ever guessed whose wrist
    the camera tracks (the elbow carries it): their output is the same either way."""
    obs, _ = _take("arm-raise", 6.0)
    rec = _copy(obs)
    b = rec.bodies[0]
    rng = np.random.default_rng(2)
    leg = [J(n) for n in ("KneeLeft", "AnkleLeft", "FootLeft")]
    offsets = np.repeat(rng.normal(0, 0.03, size=(rec.n_frames // 5 + 1, 1, 3)), 5, axis=0)
    b.positions[:, leg] += offsets[: rec.n_frames]
    b.states[:, leg] = State.INFERRED
    arm = J("WristRight")
    b.states[90:, arm] = State.INFERRED
    b.positions[:, J("ElbowLeft")] += offsets[: rec.n_frames, 0]
    b.states[:, J("ElbowLeft")] = State.INFERRED  # its wrist stays tracked
    outs = {q: clean(rec, f"skelfix:never_tracked_q={q}").bodies[0].positions for q in (0.1, 1)}

    def jitter(p: npt.NDArray[np.float64]) -> float:
        return float(np.nanmean(np.linalg.norm(np.diff(p[30:], 2, axis=0), axis=-1)))

    slow, full = jitter(outs[0.1][:, leg]), jitter(outs[1][:, leg])
    assert slow < 0.8 * full, (slow, full)
    np.testing.assert_allclose(outs[0.1][:, arm], outs[1][:, arm], atol=1e-9)
    upper = [j for j in range(KINECT_V2.n_joints) if j not in leg]
    np.testing.assert_allclose(outs[0.1][:, upper], outs[1][:, upper], atol=1e-9)


def test_fast_punches_are_caught_up_with_and_a_one_frame_pop_is_not_chased() -> None:
    """Two innovations beyond maneuver_sigmas the same way are a manoeuvre: on shadow boxing
    (the wrists at up to 2.9 m/s) the hands' filters catch up, and their error and its jitter
    are lower than without the rule (measured: 18.3 and 20.7 mm against 19.9 and 22.0, jitter
    11.8 and 12.1 against 17.1 and 17.3; raw 17.1 and 19.7 mm, jitter 17.9 and 20.7). A pop
    (one frame off, then back) is no manoeuvre: the output moves by it exactly as without the
    rule. A 10 cm step overshoots less than without it (5.7 % against 19.8: the rule grows the
    variances, not their covariance, so the velocity is not pulled harder than the position)."""
    from skelfix.bench.score import step_overshoot
    from skelfix.model.metrics import error_jitter_mm

    hands = [J(n) for n in ("WristLeft", "WristRight", "HandLeft", "HandRight")]
    for seed in (3, 4):
        obs, truth = observe(perform("jab", seconds=8.0, seed=seed), seed=seed + 10)
        t, frames = truth.bodies[0].positions[:, hands], obs.bodies[0].extras["source_frame"]
        err, jit = {}, {}
        for spec in ("skelfix", "skelfix:maneuver_sigmas=0", "raw"):
            o = clean(obs, spec).bodies[0].positions[:, hands]
            err[spec] = float(np.nanmean(np.linalg.norm(o - t, axis=-1)))
            jit[spec] = error_jitter_mm(o, t, frames)
        assert err["skelfix"] < 0.97 * err["skelfix:maneuver_sigmas=0"], err
        assert jit["skelfix"] < 0.85 * jit["skelfix:maneuver_sigmas=0"], jit  # 0.82
        assert jit["skelfix"] < jit["raw"], jit
    obs, _ = _take("arm-raise", 6.0)
    wrist = J("WristRight")
    moves = _pop_moves(obs, "WristRight", ("skelfix", "skelfix:maneuver_sigmas=0"), frames=1)
    assert moves["skelfix"][150:, wrist].max() > 0.005  # the pop did reach the output
    np.testing.assert_allclose(moves["skelfix"], moves["skelfix:maneuver_sigmas=0"], atol=1e-9)
    # 4.6 % against 9.0 (19.8 before the lengths' prior was weighed by its spread)
    assert step_overshoot("skelfix") < 0.55 * step_overshoot("skelfix:maneuver_sigmas=0")


def test_a_camera_that_never_shows_the_pelvis_still_gives_every_tracked_joint_from_frame_0() -> (
    None
):
    """An upper-body capture: the camera tracks the trunk, head and arms but never SpineBase,
    the hips or the legs. Before, the root never started and no joint came out in any frame."""
    from skelfix.synth.waving import waving

    rec = waving(seconds=2.0)
    body = rec.bodies[0]
    lower = [KINECT_V2.index(n) for n in ("SpineBase", "HipLeft", "HipRight", "KneeLeft",
             "KneeRight", "AnkleLeft", "AnkleRight", "FootLeft", "FootRight")]  # fmt: skip
    body.positions[:, lower] = np.nan
    body.states[:, lower] = State.NOT_TRACKED
    out = clean(rec, "skelfix").bodies[0]
    tracked = body.states == State.TRACKED
    seen = np.isfinite(out.positions).all(axis=-1)
    assert seen[tracked].all(), f"{(~seen[tracked]).sum()} tracked joints without a position"
    assert seen[0, tracked[0]].all()
    err = np.linalg.norm(out.positions - body.positions, axis=-1)[tracked]
    assert np.nanmean(err) < 0.03  # where the camera put them, within its noise
