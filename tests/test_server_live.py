"""A running `skelfix serve`: send → serve → WebSocket client, hostile input, recording, HTTPS."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import ssl
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.model.metrics import bone_lengths
from skelfix.model.skeleton import KINECT_V2
from skelfix.sources.bridges.send import ingest_messages
from skelfix.synth.waving import waving

from .server_helpers import free_port, get_json, running_server, wait_for

aiohttp = pytest.importorskip("aiohttp", reason="the server extra (aiohttp) is not installed")


async def _collect(url: str, want: int, timeout: float) -> list[dict[str, object]]:
    """Frames from the JSON feed until ``want`` arrived or 1.5 s pass without one."""
    frames: list[dict[str, object]] = []
    async with aiohttp.ClientSession() as s, s.ws_connect(url) as ws:
        deadline = time.monotonic() + timeout
        last_frame = time.monotonic()
        while len(frames) < want and time.monotonic() < deadline:
            quiet = 2.0 if frames else 15.0  # stats messages keep coming: count frames only
            if time.monotonic() - last_frame > quiet:
                break
            try:
                msg = await ws.receive(timeout=0.5)
            except TimeoutError:
                continue
            if msg.type == aiohttp.WSMsgType.TEXT:
                data = json.loads(msg.data)
                if data.get("type") == "frame":
                    frames.append(data)
                    last_frame = time.monotonic()
    return frames


def _example(tmp_path: Path) -> Path:
    path = tmp_path / "ex.skeleton"
    skelfix.write(waving(seconds=4.0, seed=2), path)
    return path


def test_send_serve_client_end_to_end(tmp_path: Path) -> None:
    udp = free_port(socket.SOCK_DGRAM)
    src = _example(tmp_path)
    rec = skelfix.read(src)
    with running_server("--no-source", "--listen", f"udp://127.0.0.1:{udp}", "--method", "raw") as (
        base,
        port,
    ):

        async def run() -> list[dict[str, object]]:
            collector = asyncio.create_task(
                _collect(f"ws://127.0.0.1:{port}/ws?format=json", rec.n_frames, 30.0)
            )
            await asyncio.sleep(0.5)
            sender = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "skelfix",
                "send",
                str(src),
                "--to",
                f"udp://127.0.0.1:{udp}",
                "--speed",
                "2",
            )
            assert await sender.wait() == 0
            return await collector

        frames = asyncio.run(run())
        metrics = get_json(base + "/metrics")
    assert metrics["frames_in"] == rec.n_frames
    assert metrics["drops_total"] == 0
    assert len(frames) >= 0.9 * rec.n_frames  # a slow client may skip, never lags behind
    by_t = {round(float(t), 6): k for k, t in enumerate(rec.times - rec.times[0])}
    body = rec.bodies[0]
    for fr in frames:
        k = by_t[round(float(fr["t"]), 6)]  # type: ignore[arg-type]
        got = fr["bodies"][0]  # type: ignore[index]
        raw = np.array([[np.nan if v is None else v for v in p] for p in got["raw"]])
        # The room frame is a rigid motion of camera space: bone lengths are kept exactly.
        np.testing.assert_allclose(
            bone_lengths(raw[None], KINECT_V2)[0],
            bone_lengths(body.positions[k : k + 1], KINECT_V2)[0],
            atol=2e-4,
            equal_nan=True,
        )
        np.testing.assert_array_equal(got["state"], body.states[k])


def test_hostile_ingest_is_counted_and_the_service_keeps_serving() -> None:
    udp = free_port(socket.SOCK_DGRAM)
    good = json.loads(ingest_messages(waving(seconds=1.0))[5][1])
    rng = np.random.default_rng(3)
    hostile: list[tuple[str, bytes]] = []
    for _ in range(20):
        hostile.append(
            (
                "not_json",
                bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8)).replace(
                    b"{", b"("
                ),
            )
        )
    hostile.append(("too_large", b"[" + b"1," * 32550 + b"1]"))  # > 65,000, < UDP max
    nan = json.dumps(good).replace(json.dumps(good["bodies"][0]["joints"][3][0]), "NaN", 1)
    hostile.append(("not_finite", nan.encode()))
    short = dict(good, bodies=[dict(good["bodies"][0], joints=good["bodies"][0]["joints"][:20])])
    hostile.append(("wrong_joint_count", json.dumps(short).encode()))
    hostile.append(("bad_version", json.dumps(dict(good, v=9)).encode()))
    hostile.append(("bad_schema", b'{"v": 1, "t": 1, "bodies": "many"}'))
    with running_server("--no-source", "--listen", f"udp://127.0.0.1:{udp}") as (base, port):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(json.dumps(dict(good, t=10.0)).encode(), ("127.0.0.1", udp))
            for _, data in hostile:
                s.sendto(data, ("127.0.0.1", udp))
            s.sendto(json.dumps(dict(good, t=9.0)).encode(), ("127.0.0.1", udp))  # backwards
            s.sendto(json.dumps(dict(good, t=11.0)).encode(), ("127.0.0.1", udp))
        wait_for(lambda: get_json(base + "/metrics")["frames_in"] >= 2)

        async def ws_hostile() -> None:
            async with (
                aiohttp.ClientSession() as sess,
                sess.ws_connect(f"ws://127.0.0.1:{port}/ingest") as ws,
            ):
                await ws.send_bytes(b"\x00\x01\x02")
                await ws.send_str(json.dumps(dict(good, t=12.0)))
                await ws.send_str("{}")
                await ws.close()

        asyncio.run(ws_hostile())
        try:
            metrics = wait_for(lambda: (m := get_json(base + "/metrics"))["frames_in"] >= 3 and m)
        except AssertionError:
            raise AssertionError(f"metrics: {get_json(base + '/metrics')}") from None
        assert get_json(base + "/health")["status"] == "ok"
    expected: dict[str, int] = {}
    for reason, _ in hostile:
        expected[reason] = expected.get(reason, 0) + 1
    expected["time_backwards"] = 1
    expected["not_json"] += 1  # the binary WebSocket message
    expected["bad_version"] += 1  # "{}" has no version
    for reason, n in expected.items():
        assert metrics["drops"][reason] == n, reason
    assert metrics["frames_in"] == 3
    assert metrics["errors"] == 0


def test_record_survives_a_kill(tmp_path: Path) -> None:
    port = free_port()
    out = tmp_path / "take.csv"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "skelfix",
            "serve",
            "--port",
            str(port),
            "--simulate",
            "arm-raise",
            "--record",
            str(out),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        raw_path = tmp_path / "take.raw.csv"
        wait_for(lambda: raw_path.exists() and raw_path.stat().st_size > 200_000, timeout=60)
        time.sleep(1.5)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    for name in ("take.raw.csv", "take.clean.csv"):
        rec = skelfix.read(tmp_path / name, partial=True)
        assert rec.n_frames > 30
        assert rec.bodies[0].present.all()


def test_https_serves_with_a_self_signed_certificate(tmp_path: Path) -> None:
    env = {"HOME": str(tmp_path)}
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "skelfix", "serve", "--port", str(port), "--https", "--no-source"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, **env},
    )
    try:
        ctx = ssl.create_default_context()
        ctx.check_hostname = False
        ctx.verify_mode = ssl.CERT_NONE

        def health() -> bool:
            import urllib.request

            try:
                with urllib.request.urlopen(
                    f"https://127.0.0.1:{port}/health", context=ctx, timeout=3
                ) as r:
                    return bool(json.loads(r.read())["status"] == "ok")
            except OSError:
                return False

        assert wait_for(health, timeout=60)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
    assert "SHA-256" in out
    assert (tmp_path / ".skelfix" / "skelfix-cert.pem").is_file()


def test_bad_options_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from skelfix.cli import main

    assert main(["serve", "--simulate", "moonwalk"]) == 2
    assert main(["serve", "--listen", "tcp://1.2.3.4:5"]) == 2
    assert main(["send", "nope.csv", "--to", "udp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3


def test_send_over_websocket_and_replay(tmp_path: Path) -> None:
    src = _example(tmp_path)
    n = skelfix.read(src).n_frames
    with running_server("--no-source") as (base, port):
        run = subprocess.run(
            [
                sys.executable,
                "-m",
                "skelfix",
                "send",
                str(src),
                "--to",
                f"ws://127.0.0.1:{port}/ingest",
                "--speed",
                "0",
            ],
            capture_output=True,
            text=True,
            check=False,
        )
        assert run.returncode == 0, run.stderr
        metrics = wait_for(lambda: (m := get_json(base + "/metrics"))["frames_in"] >= n and m)
        assert metrics["drops_total"] == 0
    room = tmp_path / "room.ply"
    room.write_text(
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
        "property float y\nproperty float z\nend_header\n0 0 1\n"
    )
    with running_server("--replay", str(src), "--room", str(room)) as (base, _):
        wait_for(lambda: get_json(base + "/metrics")["frames_in"] >= n // 2)
        assert get_json(base + "/config")["room"] == "/room.ply"
        import urllib.request

        with urllib.request.urlopen(base + "/room.ply", timeout=5) as r:
            assert r.read().startswith(b"ply")


def test_floor_set_by_hand_and_from_the_camera() -> None:
    """``--tilt``/``--camera-height`` fix the room frame; a bridge's own floor plane is used
    when nothing is set by hand, and shown with its source in ``/config``."""
    with running_server("--simulate", "arm-raise", "--tilt", "12", "--camera-height", "1.7") as (
        base,
        _,
    ):
        cam = get_json(base + "/config")["camera"]
    assert cam["tilt_deg"] == pytest.approx(12.0)
    assert cam["height_m"] == pytest.approx(1.7)
    assert cam["source"] == "manual"
    assert cam["confidence"] == 1.0
    udp = free_port(socket.SOCK_DGRAM)
    with running_server("--no-source", "--listen", f"udp://127.0.0.1:{udp}",
                        "--floor-from", "127.0.0.1") as (base, _):  # fmt: skip
        joints = [[0.01 * j, 0.05 * j, 2.0, 2] for j in range(25)]
        a = np.sin(np.radians(20))
        msg = {"v": 1, "t": 1.0, "floor": [0.0, np.cos(np.radians(20)), -a, 1.4],
               "bodies": [{"id": "1", "joints": joints}]}  # fmt: skip
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
        cam = wait_for(lambda: (c := get_json(base + "/config")["camera"])["tilt_deg"] > 1 and c)
    assert cam["tilt_deg"] == pytest.approx(20.0, abs=0.01)
    assert cam["height_m"] == pytest.approx(1.4, abs=0.001)
    assert cam["source"] == "the camera's own"
