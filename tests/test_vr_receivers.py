"""What Unity (EVMC4U) and VRChat *show* for what skelfix sends, modelled from their specs.

The receivers live in ``tests/unity_receiver.py`` (written from the VMC spec and EVMC4U's
documented behaviour, importing nothing of skelfix's avatar code). On real Kinect v2 takes of a
person standing and facing the camera, and on simulated takes, the avatar must have the
person's left hand on its left, hands above/below the shoulder where the person's are, an
upright spine and hips at a person's height; VRChat's head must face where the trackers' body
faces.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import skelfix
from skelfix.model.skeleton import KINECT_V2
from skelfix.scene.room import room_frame
from skelfix.synth.performer import perform
from skelfix.synth.simulator import observe

from .conftest import as_params, path_id, shared_files
from .unity_receiver import apply_vmc, split_frames, vrchat_yaw_deg

pytest.importorskip("pythonosc", reason="python-osc not installed")

from skelfix.sinks.vr import VmcSender, VrchatSender

from .osc_helpers import Receiver

J = KINECT_V2.index
REAL = shared_files("kinect2_msft_labanotation/*.csv")


def _send(
    rec: skelfix.Recording, make: type, **kw: object
) -> tuple[list[int], list[tuple[str, list[object]]]]:
    """Every complete frame of the first body through a real UDP receiver."""
    rx = Receiver()
    try:
        sender = make(("127.0.0.1", rx.port), **kw)
        body = rec.bodies[0]
        sent = []
        for f in range(rec.n_frames):
            if body.present[f] and np.isfinite(body.positions[f]).all():
                sender.send(float(rec.times[f]), body.positions[f])
                sent.append(f)
                time.sleep(0.001)
        sender.close()
        msgs = rx.drain()
    finally:
        rx.close()
    return sent, msgs


def _standing_take(path: Path | None) -> skelfix.Recording:
    if path is None:
        obs, _ = observe(perform("arm-raise", seconds=8.0, seed=3), seed=4)
        return room_frame(skelfix.clean(obs))
    return room_frame(skelfix.clean(skelfix.read(path)))


def _agree(
    rec_values: npt.NDArray[Any], avatar_values: npt.NDArray[Any], margin: float
) -> tuple[int, int]:
    """(frames where the signs agree, frames compared): only where the person is clearly on
    one side (``|value| > margin``)."""
    clear = np.abs(rec_values) > margin
    return int(np.sum(np.sign(rec_values[clear]) == np.sign(avatar_values[clear]))), int(
        clear.sum()
    )


@pytest.mark.parametrize("bone_positions", [True, False], ids=["bone-pos-sync", "rotations-only"])
@pytest.mark.parametrize("path", [None, *as_params(REAL)], ids=path_id)
def test_unity_avatar_shows_the_person_as_they_stand(
    path: Path | None, bone_positions: bool
) -> None:
    rec = _standing_take(path)
    sent, msgs = _send(rec, VmcSender)
    frames = split_frames(msgs)
    assert len(frames) == len(sent)
    pos = rec.bodies[0].positions[sent]
    avatars = [apply_vmc(m, bone_positions=bone_positions) for m in frames]

    def av(name: str) -> npt.NDArray[Any]:
        return np.array([a.position[name] for a in avatars])

    left_rec = pos[:, J("HipLeft")] - pos[:, J("HipRight")]
    left_av = av("LeftUpperLeg") - av("RightUpperLeg")
    report = []
    for side in ("Left", "Right"):
        # The humanoid's hand bone is the Kinect's wrist (skelfix.model.mapping), not its hand
        # joint.
        hand_rec = np.sum((pos[:, J(f"Wrist{side}")] - pos[:, J("SpineBase")]) * left_rec, -1)
        hand_av = np.sum((av(f"{side}Hand") - av("Hips")) * left_av, -1)
        # "Clearly on one side": 0.15 hip widths (2.4 cm) from the midline. The avatar's own
        # bone offsets (VMC sends rotations on fixed offsets) put its hand bone 1.3-1.4 cm from
        # the sent wrist (median; 95th percentile 2.4-2.6 cm) on the real takes, so a wrist
        # 1.6 cm (0.10) out showed on the midline's other side once in 127 frames of
        # Ges01_wavehand.csv with nothing wrong in what was sent.
        ok, n = _agree(hand_rec / np.linalg.norm(left_rec, axis=-1),
                       hand_av / np.linalg.norm(left_av, axis=-1), 0.15)  # fmt: skip
        # With the avatar's own proportions (rotations only) a hand near the midline may cross.
        need = n if bone_positions else 0.99 * n
        assert ok >= need, f"{side} hand on the avatar's wrong side in {n - ok} of {n} frames"
        up_rec = pos[:, J(f"Wrist{side}"), 1] - pos[:, J(f"Shoulder{side}"), 1]
        up_av = av(f"{side}Hand")[:, 1] - av(f"{side}UpperArm")[:, 1]
        ok2, n2 = _agree(up_rec, up_av, 0.10)
        assert ok2 >= 0.98 * n2, f"{side} hand above/below the shoulder wrong in {n2 - ok2}/{n2}"
        report.append(f"{side.lower()} hand side {ok}/{n}, height {ok2}/{n2}")
    spine = av("Neck") - av("Hips")
    tilt = np.degrees(np.arccos(np.clip(spine[:, 1] / np.linalg.norm(spine, axis=-1), -1, 1)))
    hips = av("Hips")[:, 1]
    what = "positions" if bone_positions else "rotations"
    print(f"{path_id(path) if path else 'simulated'} ({what}):"
          f" {'; '.join(report)}; spine from vertical median {np.median(tilt):.1f}°, "
          f"95th pct {np.percentile(tilt, 95):.1f}°; hips {np.median(hips):.2f} m "
          f"({np.percentile(hips, 5):.2f}–{np.percentile(hips, 95):.2f})")  # fmt: skip
    # The simulated take's body is the adult averages', its limbs a fifth longer than the length
    # prior's Kinect shares: 10.3 degrees (rotations only) since the prior keeps a share against
    # the camera's fixed misplacement (length_bias_m); under 10 before
    assert np.median(tilt) < 11
    assert np.percentile(hips, 5) >= 0.7
    assert np.percentile(hips, 95) <= 1.15


@pytest.mark.parametrize("path", [None, *as_params(REAL)], ids=path_id)
def test_vrchat_head_faces_where_the_trackers_body_faces(path: Path | None) -> None:
    """The head's yaw against the body's: the hip tracker's heading, and where the legs are in
    view, the forward of the body the knee and foot trackers lay out."""
    rec = _standing_take(path)
    trackers = ["hip", "left_foot", "right_foot", "left_knee", "right_knee"]
    _, msgs = _send(rec, VrchatSender, trackers=trackers)
    pos: dict[int, list[npt.NDArray[Any]]] = {n: [] for n in range(1, 6)}
    hip: list[float] = []
    head: list[float] = []
    for a, p in msgs:
        if a.startswith("/tracking/trackers/") and a.endswith("/position") and "head" not in a:
            pos[int(a.split("/")[3])].append(np.asarray(p, dtype=float))
        elif a == "/tracking/trackers/1/rotation":
            hip.append(vrchat_yaw_deg(np.asarray(p, dtype=float)))
        elif a == "/tracking/trackers/head/rotation":
            head.append(vrchat_yaw_deg(np.asarray(p, dtype=float)))

    def off(a: npt.NDArray[Any], b: npt.NDArray[Any]) -> npt.NDArray[Any]:
        return np.asarray(np.abs((a - b + 180) % 360 - 180))

    d_hip = off(np.array(head), np.array(hip))
    line = f"head yaw − hip tracker yaw median {np.median(d_hip):.1f}°, 95th pct " \
        f"{np.percentile(d_hip, 95):.1f}°"  # fmt: skip
    assert np.percentile(d_hip, 95) < 30
    legs = [J(n) for n in ("KneeLeft", "KneeRight", "AnkleLeft", "AnkleRight")]
    raw = skelfix.read(path) if path is not None else None
    legs_seen = raw is None or np.mean(raw.bodies[0].states[:, legs] == 2) > 0.8
    if legs_seen:
        # The right from left to right knee and foot; Unity is left-handed with +Y up, so the
        # forward is right × up.
        right = (np.array(pos[5]) - np.array(pos[4])) + (np.array(pos[3]) - np.array(pos[2]))
        fwd = np.cross(right, [0.0, 1.0, 0.0])
        d_legs = off(np.array(head), np.degrees(np.arctan2(fwd[:, 0], fwd[:, 2])))
        line += f"; − legs' forward median {np.median(d_legs):.1f}°, 95th pct " \
            f"{np.percentile(d_legs, 95):.1f}°"  # fmt: skip
        assert np.percentile(d_legs, 95) < 30
    print(f"{path_id(path) if path else 'simulated'}: {line}")
