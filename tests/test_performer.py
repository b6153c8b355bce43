"""The built-in performer: rigid bones, feet on the floor, facing the camera, seeded takes."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix.model.anthropometry import bone_ratios
from skelfix.model.metrics import bone_length_cv
from skelfix.model.skeleton import KINECT_V2
from skelfix.synth.performer import MOTIONS, Proportions, perform

J = KINECT_V2.index


@pytest.mark.parametrize("motion", [*MOTIONS, "pace-turn", "throw"])
def test_motion_is_a_rigid_body_on_the_floor(motion: str) -> None:
    rec = perform(motion, seconds=8.0, rate_hz=30.0, seed=3)
    p = rec.bodies[0].positions
    assert np.all(np.isfinite(p))
    assert max(c.cv for c in bone_length_cv(rec)) < 1e-9
    ankles = p[:, [J("AnkleLeft"), J("AnkleRight")], 1].min(axis=1)
    np.testing.assert_allclose(ankles, Proportions().length("ankle_h"), atol=1e-12)
    assert np.all(p[:, J("Head"), 1] > p[:, J("SpineBase"), 1])
    assert np.all(p[..., 1] > -1e-9)  # nothing under the floor


def _every_motion() -> list[str]:
    from skelfix.synth.performer import SCENARIO_MOTIONS, TUNING_MOTIONS

    return [*MOTIONS, *SCENARIO_MOTIONS, *TUNING_MOTIONS]


@pytest.mark.parametrize("motion", _every_motion())
def test_no_bone_of_the_truth_turns_further_in_a_frame_than_a_body_can(motion: str) -> None:
    """A ground truth that teleports is no truth: at 30 Hz no bone may turn 45° in a frame
    (1350°/s; the fastest motion here, the throw, reaches 29°). The old bend rule turned
    the thumbs over by 78-82° whenever an elbow passed 90° (jab, throw, shoulder stretch)."""
    for seed in (0, 1):
        p = perform(motion, seconds=20.0, rate_hz=30.0, seed=seed).bodies[0].positions
        parents = KINECT_V2.own_parents()
        bones = np.flatnonzero(parents != np.arange(KINECT_V2.n_joints))
        u = p[:, bones] - p[:, parents[bones]]
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        turn = np.degrees(np.arccos(np.clip(np.sum(u[1:] * u[:-1], axis=-1), -1.0, 1.0)))
        worst = np.unravel_index(np.argmax(turn), turn.shape)
        assert turn.max() < 45.0, (
            f"{motion} seed {seed}: {KINECT_V2.joints[bones[worst[1]]]} turned "
            f"{turn.max():.0f} deg between frames {worst[0]} and {worst[0] + 1}"
        )


def test_the_performer_faces_the_camera_with_left_at_minus_x() -> None:
    p = perform("arm-raise", seconds=1.0, rate_hz=30.0).bodies[0].positions
    assert np.all(p[:, J("ShoulderLeft"), 0] < p[:, J("ShoulderRight"), 0])
    assert np.all(p[:, J("FootLeft"), 2] < p[:, J("AnkleLeft"), 2])  # toes towards −Z


def test_height_scales_the_body() -> None:
    tall = perform("squat", seconds=1.0, proportions=Proportions(height_m=2.0))
    short = perform("squat", seconds=1.0, proportions=Proportions(height_m=1.5))
    ht = tall.bodies[0].positions[0, J("Head"), 1]
    hs = short.bodies[0].positions[0, J("Head"), 1]
    assert ht / hs == pytest.approx(2.0 / 1.5, rel=0.02)
    with pytest.raises(ValueError, match="height"):
        Proportions(height_m=4.0)


def test_seeds_are_takes_and_reproduce() -> None:
    a = perform("squat", seconds=4.0, seed=1).bodies[0].positions
    b = perform("squat", seconds=4.0, seed=1).bodies[0].positions
    c = perform("squat", seconds=4.0, seed=2).bodies[0].positions
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.01


def test_walk_circle_turns_round() -> None:
    p = perform("walk-circle", seconds=10.0, rate_hz=30.0).bodies[0].positions
    left = p[:, J("HipLeft")] - p[:, J("HipRight")]
    heading = np.unwrap(np.arctan2(left[:, 2], left[:, 0]))
    assert heading.max() - heading.min() > np.pi  # more than half a turn: side-on on the way
    with pytest.raises(ValueError, match="unknown motion"):
        perform("moonwalk")


def test_pace_turn_shows_the_camera_its_back_half_the_time() -> None:
    rec = perform("pace-turn", seconds=30.0, rate_hz=30.0, seed=500)
    p = rec.bodies[0].positions
    left_x = p[:, J("HipLeft"), 0] - p[:, J("HipRight"), 0]
    assert 0.35 < np.mean(left_x > 0) < 0.65  # left at +X: the back to the camera
    root = p[:, J("SpineBase")]
    assert np.ptp(root[:, 2]) > 1.1  # paces towards the camera and away
    accel = np.diff(root, n=2, axis=0) * 30.0**2
    assert np.abs(accel[:, [0, 2]]).max() < 3.0  # eased: no jolt where it stops or turns


def test_tuning_motions_stay_out_of_the_benchmark() -> None:
    from skelfix.bench.cases import BENCH_SEEDS, TUNING_SEEDS, sim_cases, tuning_cases
    from skelfix.synth.performer import SCENARIO_MOTIONS, TUNING_MOTIONS

    assert not set(TUNING_MOTIONS) & set(MOTIONS)
    assert not set(TUNING_SEEDS) & set(BENCH_SEEDS)
    bench = {c.name.split("/")[0] for c in sim_cases(None, quick=True)}
    assert bench == set(MOTIONS) | set(SCENARIO_MOTIONS)  # seated: with the legs out of view
    assert not bench & set(TUNING_MOTIONS)
    tuning = tuning_cases(seconds=2.0)
    assert {c.name.split("/")[0] for c in tuning} == set(TUNING_MOTIONS)
    heights = {round(float(np.ptp(c.truth.bodies[0].positions[0, :, 1])), 1) for c in tuning}
    assert len(heights) >= 3  # several body sizes
    for c in tuning:
        assert np.isfinite(c.truth.bodies[0].positions).all()


def test_a_person_has_their_own_proportions_left_and_right_alike() -> None:
    """The benchmark's and tuning takes' performers are people drawn by the simulator apart from
    any method's prior: each segment around its own centre (as a Kinect v2 measures people) by
    a factor of its own, within the clip; left and right alike; heights in the adult range."""
    from skelfix.bench.cases import tuning_cases
    from skelfix.synth.performer import (
        _RATIOS,
        ADULT_HEIGHTS_M,
        CAMERA_SHARES,
        PEOPLE_CLIP,
        PEOPLE_SPREAD,
    )

    factors = []
    for seed in range(40):
        prop = Proportions.person(None, seed)
        assert ADULT_HEIGHTS_M[0] <= prop.height_m <= ADULT_HEIGHTS_M[1]
        for name in _RATIOS:
            f = prop.scale[name] / CAMERA_SHARES.get(name, 1.0)
            assert 1 - PEOPLE_CLIP - 1e-12 <= f <= 1 + PEOPLE_CLIP + 1e-12
            factors.append(f)
    assert 0.7 * PEOPLE_SPREAD < np.std(factors) < 1.2 * PEOPLE_SPREAD
    body = perform("arm-raise", seconds=1.0, seed=3, proportions=Proportions.person(1.75, 11))
    p = body.bodies[0].positions[0]
    for a, b in (("ElbowLeft", "ElbowRight"), ("KneeLeft", "KneeRight")):
        la = np.linalg.norm(p[J(a)] - p[KINECT_V2.parents[J(a)]])
        lb = np.linalg.norm(p[J(b)] - p[KINECT_V2.parents[J(b)]])
        assert la == pytest.approx(lb, rel=1e-9)
    again = perform("arm-raise", seconds=1.0, seed=3, proportions=Proportions.person(1.75, 11))
    np.testing.assert_array_equal(again.bodies[0].positions, body.bodies[0].positions)
    other = perform("arm-raise", seconds=1.0, seed=3, proportions=Proportions.person(1.75, 12))
    assert not np.allclose(other.bodies[0].positions, body.bodies[0].positions)
    # The tuning takes' people are not one table either.
    kids = [j for j, q in enumerate(KINECT_V2.parents) if q >= 0]
    truth = tuning_cases(seconds=1.0)[0].truth.bodies[0].positions[0]
    t_len = np.linalg.norm(truth[kids] - truth[[KINECT_V2.parents[j] for j in kids]], axis=-1)
    ratio = t_len / bone_ratios()[kids]
    assert np.std(ratio / np.median(ratio)) > 0.03


def test_the_simulator_draws_its_people_without_the_methods_prior() -> None:
    """Ground truth never comes from the method's assumptions: the performer and simulator
    import nothing of ``skelfix.model.anthropometry`` (the ``skelfix`` length prior)."""
    import ast
    from pathlib import Path

    import skelfix.synth

    for path in Path(skelfix.synth.__file__).parent.glob("*.py"):
        if path.name == "calibration.py":  # it measures the real files against the prior
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        assert not any("anthropometry" in n for n in names), path.name


def test_the_bend_direction_is_across_the_segment_and_turns_smoothly_with_it() -> None:
    from skelfix.model.rotations import bend_direction

    fwd, up = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(bend_direction(-up, fwd, up), fwd, atol=1e-12)  # hanging
    np.testing.assert_allclose(bend_direction(fwd, fwd, up), up, atol=1e-12)  # pointing ahead
    # Every direction at least 20° from backward-up, and one 0.5° away from each: the bend is
    # across the segment and moves by less than 10° (the old rule jumped by up to 180°).
    rng = np.random.default_rng(4)
    d = rng.normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    bad = -(fwd - up) / np.sqrt(2)
    d = d[d @ bad < np.cos(np.radians(20))]
    step = rng.normal(size=d.shape)
    step -= np.sum(step * d, -1, keepdims=True) * d
    step /= np.linalg.norm(step, axis=-1, keepdims=True)
    near = np.cos(np.radians(0.5)) * d + np.sin(np.radians(0.5)) * step
    a, b = bend_direction(d, fwd, up), bend_direction(near, fwd, up)
    np.testing.assert_allclose(np.linalg.norm(a, axis=-1), 1.0, atol=1e-12)
    assert np.abs(np.sum(a * d, -1)).max() < 1e-12
    assert np.degrees(np.arccos(np.clip(np.sum(a * b, -1), -1, 1))).max() < 10.0
