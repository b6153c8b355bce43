"""The floor and gravity fit (``skelfix.scene.room``): known camera poses, real takes, bad input."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import skelfix
from skelfix.bench.floor import errors, fit_floor, floor_cases
from skelfix.model.skeleton import KINECT_V2
from skelfix.scene.room import FOOT_JOINT_HEIGHT_M, FloorEstimator

from .conftest import as_params, path_id, shared_files

J = KINECT_V2.index
CASES = {c.name: c for c in floor_cases()}
#: known misses of the 3 cm height target, by how far the tilt's error carries over the
#: distance to the feet (1° at 3 m is 5 cm); the fit's tilt is within 2° but for
#: :data:`TILT_MISSES`. The seeded draws move with the method: over five other seeds' 50
#: takes the tree fit left the count of height misses as it was (13 against 12).
HEIGHT_MISSES = {
    "standing: quad-stretch, camera 3 m away, 2.2 m high",
    "sitting: seated, camera 2.5 m away, 1 m high",
    # legs never seen: their lengths are the prior at the height the trunk and arms give, and
    # this person (drawn by the simulator, each segment its own) has legs off that: 3.2 cm
    "legs out of view: shoulder-stretch, camera 1 m away, 1 m high",
}  # the seated take 2.8 m away, 1.8 m high: 3.0 cm with the calibrated length prior, at the bar
#: known misses of the 2° tilt target: the seated body's axis (shins and seat) is the weakest
#: of the floor's clues. Over five other seeds the seated takes' tilt error is 4.6° on average
#: (at most 7.6°) with or without the tree fit (4.7°); this seed's draw was 1.6° before it,
#: 2.45° after
TILT_MISSES = {"sitting: seated, camera 2.5 m away, 1 m high"}
#: known misses since the simulated camera keeps hidden trunk joints "tracked" but off by a
#: few cm (as real Kinects do): the height from the trunk's proportions carries that error
#: (none of the takes here since the simulated camera places joints off their centres too:
#: the seeded take's draw now lands within the bar)
WANDER_MISSES: set[str] = set()


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="seated axis"))
        if n in TILT_MISSES
        else n
        for n in CASES
    ],
)
def test_tilt_within_two_degrees_of_the_true_camera_pose(name: str) -> None:
    case = CASES[name]
    floor = fit_floor(case.observation)
    tilt_err, h_err = errors(case, floor)
    print(f"{name}: tilt error {tilt_err:.2f}°, height error {h_err * 100:+.1f} cm "
          f"({floor.floor.source}, confidence {floor.floor.confidence:.2f})")  # fmt: skip
    assert tilt_err <= 2.0


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="tilt error × distance"))
        if n in HEIGHT_MISSES
        else pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="hidden trunk wanders"))
        if n in WANDER_MISSES
        else n
        for n in CASES
    ],
)
def test_height_within_three_centimetres_of_the_true_camera_pose(name: str) -> None:
    case = CASES[name]
    _, h_err = errors(case, fit_floor(case.observation))
    assert abs(h_err) <= 0.03


def _standing(b: skelfix.Body) -> npt.NDArray[Any]:
    """Frames where the body visibly stands: legs and neck tracked, both knees straight (thigh
    and shin within 15° of one line)."""
    legs = [J(f"{n}{s}") for n in ("Hip", "Knee", "Ankle", "Foot") for s in ("Left", "Right")]
    ok = b.present & (b.states[:, [*legs, J("Neck")]] == 2).all(axis=1)
    for side in ("Left", "Right"):
        thigh = b.positions[:, J(f"Knee{side}")] - b.positions[:, J(f"Hip{side}")]
        shin = b.positions[:, J(f"Ankle{side}")] - b.positions[:, J(f"Knee{side}")]
        cos = np.sum(thigh * shin, -1) / (
            np.linalg.norm(thigh, axis=-1) * np.linalg.norm(shin, axis=-1)
        )
        ok &= np.nan_to_num(cos) > np.cos(np.radians(15))
    return np.asarray(ok)


def _body_axis_tilt(b: skelfix.Body, frames: npt.NDArray[Any]) -> float:
    """A truth-free up from the raw take, apart from the fit's code: the mean direction from
    the ankles' midpoint to the neck over the standing frames."""
    p = b.positions[frames]
    v = p[:, J("Neck")] - 0.5 * (p[:, J("AnkleLeft")] + p[:, J("AnkleRight")])
    up = (v / np.linalg.norm(v, axis=-1, keepdims=True)).mean(axis=0)
    return float(np.degrees(np.arctan2(-up[2], up[1])))


REAL = shared_files("kinect2_msft_labanotation/*.csv") + shared_files("ntu_rgbd_*/*.skeleton")


@pytest.mark.parametrize("path", as_params(REAL), ids=path_id)
def test_real_takes_floor_agrees_with_the_body_axis(path: Path) -> None:
    """On every shared take where someone stands: the fitted tilt within 3° of that body's
    own axis, their soles within 3 cm of the fitted floor while standing."""
    rec = skelfix.read(path)
    floor = fit_floor(rec)
    cleaned = skelfix.clean(rec)
    checked = 0
    for b, c in zip(rec.bodies, cleaned.bodies, strict=True):
        frames = _standing(b)
        if frames.sum() < 30:
            continue
        tilt = _body_axis_tilt(b, frames)
        room = floor.to_room(c.positions[frames])
        feet = room[:, [J("FootLeft"), J("FootRight")], 1].min(axis=1) - FOOT_JOINT_HEIGHT_M
        soles = float(np.median(feet))
        print(f"{path_id(path)} body {b.id}: fitted tilt {floor.tilt_deg:.1f}°, its axis "
              f"{tilt:.1f}° ({int(frames.sum())} standing frames), camera "
              f"{floor.height_m:.2f} m high, soles at {soles * 100:+.1f} cm "
              f"({floor.floor.source}, confidence {floor.floor.confidence:.2f})")  # fmt: skip
        assert abs(floor.tilt_deg - tilt) <= 3.0
        assert abs(soles) <= 0.03
        checked += 1
    if not checked:
        pytest.skip(f"{path.name}: nobody stands in view (fit: {floor.floor.source})")


def _standing_frames() -> tuple[npt.NDArray[Any], npt.NDArray[Any]]:
    case = CASES["standing: arm-raise, camera 2.5 m away, 1.8 m high"]
    b = skelfix.clean(case.observation).bodies[0]
    return b.positions, b.states


def test_absurd_coordinates_do_not_move_the_floor() -> None:
    pos, states = _standing_frames()
    clean_fit = FloorEstimator()
    hostile = FloorEstimator()
    for f in range(len(pos)):
        for est in (clean_fit, hostile):
            est.add(pos[f], states[f])
        if f % 50 == 0:  # now and then a spoofed body far outside any room, or NaN
            hostile.add(np.full((25, 3), 1e300), np.full(25, 2, np.int8))
            hostile.add(np.full((25, 3), np.nan), np.full(25, 2, np.int8))
    clean_fit.fit()
    hostile.fit()
    assert hostile.height_m == pytest.approx(clean_fit.height_m, abs=1e-9)
    assert hostile.tilt_deg == pytest.approx(clean_fit.tilt_deg, abs=1e-9)


def test_set_by_hand() -> None:
    pos, states = _standing_frames()
    tilt_only = FloorEstimator(tilt_deg=10.0)
    height_only = FloorEstimator(height_m=1.5)
    plane = FloorEstimator(plane=(0.0, 0.98, -0.2, 1.2))
    for f in range(len(pos)):
        for est in (tilt_only, height_only):
            est.add(pos[f], states[f])
    tilt_only.fit()
    height_only.fit()
    assert tilt_only.tilt_deg == pytest.approx(10.0)
    assert height_only.height_m == 1.5
    assert plane.fitted
    assert plane.height_m == pytest.approx(1.2 / np.hypot(0.98, 0.2))
    assert plane.tilt_deg == pytest.approx(np.degrees(np.arctan2(0.2, 0.98)))
    with pytest.raises(ValueError, match="camera height"):
        FloorEstimator(height_m=-1.0)
    with pytest.raises(ValueError, match="tilt"):
        FloorEstimator(tilt_deg=95.0)


def test_nothing_seen_is_the_default_with_no_confidence() -> None:
    est = FloorEstimator()
    est.fit()
    assert not est.fitted
    assert est.floor.confidence == 0.0
    assert est.height_m == 1.0


def test_a_ghost_far_from_the_people_does_not_move_the_floor() -> None:
    """The attack of the last round: a plausible body from another sender, 3 m below the
    person (or 12 m), dragged the camera's height to 4.65 m or 13.14 m, since the fit took
    the lowest tenth of every foot. Each body's floor is now weighed against the others' and
    the floor the most samples agree on is fitted; a second real person agrees and counts."""
    from skelfix.server.hub import Hub
    from skelfix.synth.waving import waving

    rec = waving(seconds=10.0, seed=2)
    b = rec.bodies[0]
    heights = {}
    for ghost_drop in (0.0, 3.0, 12.0):
        hub = Hub()
        for f in range(rec.n_frames):
            t = float(rec.times[f])
            hub.submit(t, {"person": (b.positions[f], b.states[f])}, source="udp 10.0.0.2:1")
            if f % 2 and ghost_drop:  # the ghost sends half as many frames
                ghost = b.positions[f] + [1.5, -ghost_drop, 1.0]
                hub.submit(t, {"ghost": (ghost, b.states[f])}, source="udp 10.0.0.66:9")
            elif f % 2:  # a second person beside the first, on the same floor
                friend = b.positions[f] + [1.0, 0.0, 0.5]
                hub.submit(t, {"friend": (friend, b.states[f])}, source="udp 10.0.0.3:1")
        hub.floor.fit()
        heights[ghost_drop] = hub.floor.height_m
    alone = FloorEstimator()
    for f in range(rec.n_frames):
        alone.add(b.positions[f], b.states[f])
    alone.fit()
    print({k: round(v, 3) for k, v in heights.items()}, round(alone.height_m, 3))
    for drop, h in heights.items():
        assert abs(h - alone.height_m) < 0.03, (drop, h)
