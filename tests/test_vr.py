"""VR outputs against real OSC receivers on loopback (python-osc), and the pose round trip."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.performer import perform
from skelfix.pipeline import clean
from skelfix.simulator import observe
from skelfix.sinks.avatar import BONES, quat_to_matrix, unity_positions
from skelfix.sinks.stream import room_frame
from skelfix.sinks.vr import MAX_DATAGRAM, TRACKERS, VmcSender, VmtSender, VrchatSender
from skelfix.skeleton import KINECT_V2

from .conftest import as_params, path_id, shared_files

osc_packet = pytest.importorskip("pythonosc.osc_packet", reason="python-osc not installed")


class Receiver:
    """A UDP socket on loopback, read by a thread, keeping every datagram; python-osc decodes."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.3)
        self.port = int(self.sock.getsockname()[1])
        self.datagrams: list[bytes] = []
        self.quiet = threading.Event()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        while True:
            try:
                self.datagrams.append(self.sock.recv(65536))
                self.quiet.clear()
            except TimeoutError:
                self.quiet.set()
            except OSError:
                return

    def drain(self) -> list[tuple[str, list[object]]]:
        time.sleep(0.05)
        self.quiet.clear()
        self.quiet.wait(5)
        msgs = []
        for d in self.datagrams:
            for m in osc_packet.OscPacket(d).messages:
                msgs.append((m.message.address, list(m.message.params)))
        self.datagrams_seen = len(self.datagrams)
        return msgs

    def close(self) -> None:
        self.sock.close()
        self.thread.join(2)


def _cleaned(motion: str = "squat", seconds: float = 4.0) -> skelfix.Recording:
    obs, _ = observe(perform(motion, seconds=seconds, seed=2), seed=5)
    return room_frame(clean(obs, "skelfix"))


def _vmc_fk(
    frames: list[list[tuple[str, list[object]]]], lengths: list[dict[str, float]] | None = None
) -> list[dict[str, np.ndarray]]:
    """Rebuild bone positions from VMC root + local bone poses (forward kinematics).

    With ``lengths`` (per frame, per bone) each sent offset keeps its direction but takes that
    length: this checks the rotations alone, apart from the rest offsets' fixed lengths.
    """
    out = []
    index = {b.name: b for b in BONES}
    for f, msgs in enumerate(frames):
        root = next(p for a, p in msgs if a == "/VMC/Ext/Root/Pos")
        bones = {p[0]: p[1:] for a, p in msgs if a == "/VMC/Ext/Bone/Pos"}
        pos: dict[str, np.ndarray] = {}
        rot: dict[str, np.ndarray] = {}
        for b in BONES:
            v = np.asarray(bones[b.name], dtype=float)
            local_r = quat_to_matrix(v[3:7])
            if b.parent is None:
                pos[b.name] = np.asarray(root[1:4], dtype=float)
                rot[b.name] = quat_to_matrix(np.asarray(root[4:8], dtype=float))
            else:
                pr = rot[index[b.parent].name]
                offset = v[:3]
                if lengths is not None and np.linalg.norm(offset) > 0:
                    offset = offset / np.linalg.norm(offset) * lengths[f][b.name]
                pos[b.name] = pos[b.parent] + pr @ offset
                rot[b.name] = pr @ local_r
        out.append(pos)
    return out


def _split_frames(msgs: list[tuple[str, list[object]]]) -> list[list[tuple[str, list[object]]]]:
    frames: list[list[tuple[str, list[object]]]] = []
    for a, p in msgs:
        if a == "/VMC/Ext/OK":
            frames.append([])
        frames[-1].append((a, p))
    return frames


def _vmc_round_trip(rec: skelfix.Recording) -> tuple[float, float, int, int]:
    """(largest error with the measured lengths, with the sent rest offsets, datagram, msgs)."""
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
    frames = _split_frames(msgs)
    assert len(frames) == complete  # a frame with a joint missing is not sent
    j = KINECT_V2.index
    sent = [f for f in range(rec.n_frames) if np.all(np.isfinite(body.positions[f]))]
    parent_joint = {
        b.name: next(x.joint for x in BONES if x.name == b.parent) for b in BONES if b.parent
    }
    lengths = [
        {
            name: float(
                np.linalg.norm(
                    body.positions[f, j(next(b.joint for b in BONES if b.name == name))]
                    - body.positions[f, j(pj)]
                )
            )
            for name, pj in parent_joint.items()
        }
        for f in sent
    ]
    # 1. Rotations: each bone's vector from its parent, rebuilt with the measured length, equals
    #    the cleaned skeleton's — except where the hips sit off the pelvis's rigid frame
    #    (Kinect's SpineBase moves against the hips), which is reported, not hidden.
    # 2. The whole chain with the sent rest offsets: the position error an engine would show.
    exact = 0.0
    rest_err = 0.0
    for f, pos, pos_rest in zip(sent, _vmc_fk(frames, lengths), _vmc_fk(frames), strict=True):
        truth = unity_positions(body.positions[f])
        for b in BONES:
            rest_err = max(rest_err, float(np.linalg.norm(pos_rest[b.name] - truth[j(b.joint)])))
            if b.parent is None or b.name.endswith("UpperLeg"):
                continue
            got = pos[b.name] - pos[b.parent]
            want = truth[j(b.joint)] - truth[j(parent_joint[b.name])]
            exact = max(exact, float(np.linalg.norm(got - want)))
    return exact, rest_err, largest, len(msgs)


def test_vmc_round_trip_on_simulated_motions() -> None:
    for motion in ("squat", "arm-raise", "walk-circle", "shoulder-stretch", "quad-stretch"):
        exact, rest, largest, n = _vmc_round_trip(_cleaned(motion))
        assert largest <= MAX_DATAGRAM
        assert n > 0
        print(
            f"{motion}: VMC round trip, bone vectors within {exact * 1000:.2f} mm, "
            f"positions from the sent rest offsets within {rest * 1000:.1f} mm"
        )
        assert exact < 0.001, (motion, exact)  # float32 on the wire


@pytest.mark.parametrize(
    "path", as_params(shared_files("kinect2_msft_labanotation/*.csv")), ids=path_id
)
def test_vmc_round_trip_on_real_recordings(path: Path) -> None:
    rec = room_frame(clean(skelfix.read(path), "skelfix"))
    exact, rest, largest, _ = _vmc_round_trip(rec)
    assert largest <= MAX_DATAGRAM
    print(
        f"{path.name}: VMC round trip, bone vectors within {exact * 1000:.2f} mm, "
        f"lengths, {rest * 1000:.1f} mm with the sent rest offsets"
    )
    assert exact < 0.001, exact  # float32 on the wire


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
