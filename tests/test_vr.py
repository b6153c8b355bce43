"""VR outputs against real OSC receivers on loopback (python-osc), and the pose round trip."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.model.skeleton import KINECT_V2
from skelfix.pipeline import clean
from skelfix.scene.avatar import BONES
from skelfix.scene.room import room_frame
from skelfix.sinks.vr import MAX_DATAGRAM, TRACKERS, VmcSender, VmtSender, VrchatSender
from skelfix.synth.performer import perform
from skelfix.synth.simulator import observe

from .conftest import as_params, path_id, shared_files
from .unity_receiver import PARENT, apply_vmc, split_frames

pytest.importorskip("pythonosc.osc_packet", reason="python-osc not installed")

from .osc_helpers import Receiver


def _cleaned(motion: str = "squat", seconds: float = 4.0) -> skelfix.Recording:
    obs, _ = observe(perform(motion, seconds=seconds, seed=2), seed=5)
    return room_frame(clean(obs, "skelfix"))


#: Unity's frame from the room frame, as receivers.md states Unity (left-handed, +Y up, +Z
#: forward, a humanoid facing +Z with its left at −X) against ours (the person facing the
#: camera along −Z, left at −X): z negated.
UNITY = np.diag([1.0, 1.0, -1.0])
#: each avatar bone's origin, as a Kinect v2 joint, and its tip
BONE_JOINTS = {b.name: (b.joint, b.tip) for b in BONES}


def _vmc_round_trip(rec: skelfix.Recording) -> tuple[float, float, int, int]:
    """(largest bone direction error in degrees, largest position error of the avatar with the
    sent offsets in m, largest datagram, messages) through a real UDP receiver and the
    test-side Unity humanoid receiver."""
    rx = Receiver()
    try:
        sender = VmcSender(("127.0.0.1", rx.port))
        body = rec.bodies[0]
        complete = 0
        for f in range(rec.n_frames):
            sender.send(float(rec.times[f]), body.positions[f])
            complete += bool(np.all(np.isfinite(body.positions[f])))
            time.sleep(0.002)  # paced, so that the reading thread keeps up
        sender.close()
        msgs = rx.drain()
        largest = max(len(d) for d in rx.datagrams)
    finally:
        rx.close()
    frames = split_frames(msgs)
    assert len(frames) == complete  # a frame with a joint missing is not sent
    j = KINECT_V2.index
    sent = [f for f in range(rec.n_frames) if np.all(np.isfinite(body.positions[f]))]
    angle = 0.0
    pos_err = 0.0
    for f, frame in zip(sent, frames, strict=True):
        avatar = apply_vmc(frame)
        truth = body.positions[f] @ UNITY.T
        for name, parent in PARENT.items():
            if name not in BONE_JOINTS:
                continue
            joint, _ = BONE_JOINTS[name]
            pos_err = max(pos_err, float(np.linalg.norm(avatar.position[name] - truth[j(joint)])))
            if parent is None or name.endswith("UpperLeg") or name.endswith("Shoulder"):
                continue  # SpineBase moves against the hips: those offsets are not rigid
            got = avatar.position[name] - avatar.position[parent]
            want = truth[j(joint)] - truth[j(BONE_JOINTS[parent][0])]
            cos = np.dot(got, want) / (np.linalg.norm(got) * np.linalg.norm(want))
            angle = max(angle, float(np.degrees(np.arccos(np.clip(cos, -1, 1)))))
    return angle, pos_err, largest, len(msgs)


def test_vmc_round_trip_on_simulated_motions() -> None:
    for motion in ("squat", "arm-raise", "walk-circle", "shoulder-stretch", "quad-stretch"):
        angle, rest, largest, n = _vmc_round_trip(_cleaned(motion))
        assert largest <= MAX_DATAGRAM
        assert n > 0
        print(
            f"{motion}: VMC into a Unity humanoid, bone directions within {angle:.3f}°, "
            f"joints within {rest * 1000:.1f} mm with the sent offsets"
        )
        assert angle < 0.1, (motion, angle)  # float32 on the wire


@pytest.mark.parametrize(
    "path", as_params(shared_files("kinect2_msft_labanotation/*.csv")), ids=path_id
)
def test_vmc_round_trip_on_real_recordings(path: Path) -> None:
    rec = room_frame(clean(skelfix.read(path), "skelfix"))
    angle, rest, largest, _ = _vmc_round_trip(rec)
    assert largest <= MAX_DATAGRAM
    print(
        f"{path.name}: VMC into a Unity humanoid, bone directions within {angle:.3f}°, "
        f"joints within {rest * 1000:.1f} mm with the sent offsets"
    )
    assert angle < 0.1, angle  # float32 on the wire


def test_vmc_messages_are_the_protocols() -> None:
    rec = _cleaned()
    rx = Receiver()
    try:
        sender = VmcSender(("127.0.0.1", rx.port))
        sender.send(0.5, rec.bodies[0].positions[10])
        sender.close()
        msgs = rx.drain()
    finally:
        rx.close()
    addresses = [a for a, _ in msgs]
    assert addresses[:3] == ["/VMC/Ext/OK", "/VMC/Ext/T", "/VMC/Ext/Root/Pos"]
    assert addresses.count("/VMC/Ext/T") == 1
    bones = {p[0] for a, p in msgs if a == "/VMC/Ext/Bone/Pos"}
    assert {
        "Hips",
        "Spine",
        "Chest",
        "Neck",
        "Head",
        "LeftUpperArm",
        "RightLowerLeg",
        "LeftFoot",
    } <= bones
    for a, p in msgs:
        if a == "/VMC/Ext/Bone/Pos":
            q = np.asarray(p[4:8], dtype=float)
            assert abs(np.linalg.norm(q) - 1) < 1e-5  # float32 on the wire


def test_vrchat_trackers_with_head_and_height_scaling() -> None:
    rec = _cleaned("arm-raise")
    pos = rec.bodies[0].positions[20]
    rx = Receiver()
    try:
        plain = VrchatSender(("127.0.0.1", rx.port))
        plain.send(0.0, pos)
        scaled = VrchatSender(("127.0.0.1", rx.port), ["hip", "left_foot"], user_height_m=None)
        scaled.height_sum, scaled.height_n = 0.0, 0
        scaled.send(0.0, pos)
        measured = scaled.measured_height()
        tall = VrchatSender(("127.0.0.1", rx.port), ["hip"], user_height_m=2 * measured)
        tall.send(0.0, pos)
        for s in (plain, scaled, tall):
            s.close()
        msgs = rx.drain()
    finally:
        rx.close()
    addrs = [a for a, _ in msgs]
    for n in range(1, 9):
        assert f"/tracking/trackers/{n}/position" in addrs
    assert "/tracking/trackers/head/position" in addrs
    hips = [np.asarray(p, dtype=float) for a, p in msgs if a == "/tracking/trackers/1/position"]
    assert hips[2][1] == pytest.approx(2 * hips[0][1], rel=1e-3)  # twice the height
    rots = np.array([p for a, p in msgs if a.endswith("/rotation")], dtype=float)
    assert np.all((rots >= 0) & (rots < 360))
    with pytest.raises(ValueError, match="unknown trackers"):
        VrchatSender(("127.0.0.1", 9), ["tail"])


def test_vmt_messages() -> None:
    rec = _cleaned()
    rx = Receiver()
    try:
        vmt = VmtSender(("127.0.0.1", rx.port))
        vmt.send(0.0, rec.bodies[0].positions[5])
        vmt.close()
        msgs = rx.drain()
    finally:
        rx.close()
    assert len(msgs) == len(TRACKERS)
    for k, (a, p) in enumerate(msgs):
        assert a == "/VMT/Room/Unity"
        assert p[:3] == [k, 1, 0.0]
        assert len(p) == 10


def test_stream_command_into_a_python_osc_server(tmp_path: Path) -> None:
    from pythonosc import dispatcher, osc_server

    got: list[str] = []
    disp = dispatcher.Dispatcher()
    disp.set_default_handler(lambda address, *args: got.append(address))
    server = osc_server.ThreadingOSCUDPServer(("127.0.0.1", 0), disp)
    # Flat out, a burst of datagrams: room for all of them while the handler threads start.
    server.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 23)
    port = server.server_address[1]
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        path = tmp_path / "take.csv"
        obs, _ = observe(perform("squat", seconds=2.0), seed=1)
        skelfix.write(obs, path)
        from skelfix.cli import main

        assert main(["stream", str(path), "--vmc", f"udp://127.0.0.1:{port}", "--speed", "0"]) == 0
        time.sleep(0.5)
    finally:
        server.shutdown()
        server.server_close()
    assert got.count("/VMC/Ext/T") == obs.n_frames
    assert got.count("/VMC/Ext/Bone/Pos") == obs.n_frames * len(BONES)


def test_serve_sends_vmc_and_vrchat_live() -> None:
    from .server_helpers import running_server, wait_for

    vmc, vrc = Receiver(), Receiver()
    try:
        with running_server(
            "--simulate",
            "arm-raise",
            "--vmc",
            f"udp://127.0.0.1:{vmc.port}",
            "--vrchat",
            f"udp://127.0.0.1:{vrc.port}",
            "--trackers",
            "hip,left_foot,right_foot",
        ):
            wait_for(lambda: len(vmc.datagrams) > 60 and len(vrc.datagrams) > 30, timeout=30)
        msgs = vmc.drain()
        tracker_msgs = vrc.drain()
    finally:
        vmc.close()
        vrc.close()
    assert max(len(d) for d in vmc.datagrams + vrc.datagrams) <= MAX_DATAGRAM
    assert {"/VMC/Ext/OK", "/VMC/Ext/T", "/VMC/Ext/Root/Pos", "/VMC/Ext/Bone/Pos"} <= {
        a for a, _ in msgs
    }
    addrs = {a for a, _ in tracker_msgs}
    assert "/tracking/trackers/3/position" in addrs
    assert "/tracking/trackers/4/position" not in addrs  # only the three asked for


def test_serve_sends_vmc_at_the_headsets_rate() -> None:
    """``--vr-rate 90``: VMC frames at 90 Hz between 30 Hz camera frames, each the method's
    prediction (times on the stream's clock, ~11 ms apart, bone directions moving between)."""
    from .server_helpers import running_server, wait_for

    vmc = Receiver()
    try:
        with running_server("--simulate", "arm-raise", "--vmc", f"udp://127.0.0.1:{vmc.port}",
                            "--vr-rate", "90"):  # fmt: skip
            wait_for(lambda: len(vmc.datagrams) > 400, timeout=30)
            # Over 4 s: the schedule does not drift, so a tick held up by the event loop is sent
            # late in a catch-up; a short window can hold the hold-up without the catch-up.
            start = len(vmc.datagrams)
            time.sleep(4.0)
            per_s = (len(vmc.datagrams) - start) / 4.0
        msgs = vmc.drain()
    finally:
        vmc.close()
    times = np.array([p[0] for a, p in msgs if a == "/VMC/Ext/T"], dtype=float)
    steps = np.diff(times)[-150:]
    bundles_per_frame = len(vmc.datagrams) / max(len(times), 1)
    print(f"VMC at --vr-rate 90: {per_s / bundles_per_frame:.1f} frames/s, median step "
          f"{np.median(steps) * 1000:.1f} ms")  # fmt: skip
    # Well above the camera's 30 frames/s, which is what a stream without the headset's rate
    # sends, but not a throughput bar that a busy machine fails: 90.0 frames/s measured alone.
    # (When each VMC frame took 12 ms of numpy on this 2 GHz core, the loop fell behind: 61-85
    # frames/s, the schedule's median step 12-16 ms.)
    assert 45 <= per_s / bundles_per_frame <= 100
    assert np.median(steps) == pytest.approx(1 / 90, abs=0.004)
