"""Live rooms over a real NATS server (127.0.0.1:4222, JetStream not needed): serve publishes,
relays serve viewers; skipped with the reason where no NATS server runs."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import time
from typing import Any

import pytest

from .server_helpers import free_port, get_json, running_server, wait_for

pytest.importorskip("nats", reason="nats-py not installed (skelfix[scale])")
aiohttp = pytest.importorskip("aiohttp", reason="the server needs aiohttp")
NATS_URL = os.environ.get("SKELFIX_TEST_NATS", "nats://127.0.0.1:4222")


def _nats_up() -> bool:
    host, port = NATS_URL.removeprefix("nats://").split(":")
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex((host, int(port))) == 0


pytestmark = pytest.mark.skipif(not _nats_up(), reason=f"no NATS server at {NATS_URL}")


def _room() -> str:
    return f"test{os.getpid()}x{time.monotonic_ns() % 10**9}"


async def _frames(port: int, n: int, query: str = "", timeout: float = 30.0) -> list[bytes]:
    """The first ``n`` binary frames a real WebSocket client gets from ``/ws``."""
    got: list[bytes] = []
    url = f"ws://127.0.0.1:{port}/ws{query}"
    async with aiohttp.ClientSession() as session, session.ws_connect(url) as ws:
        first = await ws.receive(timeout=10)
        assert json.loads(first.data)["type"] == "config"
        async with asyncio.timeout(timeout):
            async for msg in ws:
                if msg.type == aiohttp.WSMsgType.BINARY:
                    got.append(msg.data)
                    if len(got) >= n:
                        break
    return got


def _seq(frame: bytes) -> int:
    return int.from_bytes(frame[12:16], "little")


def test_published_frames_reach_relay_clients_unchanged() -> None:
    room = _room()
    publish = ("--simulate", "arm-raise", "--nats", NATS_URL, "--room-name", room)
    with (
        running_server(*publish) as (base, port),
        running_server("--nats", NATS_URL, "--room", room, command="relay") as (rbase, rport),
    ):

        async def both() -> tuple[list[bytes], list[bytes]]:
            direct, relayed = await asyncio.gather(_frames(port, 60), _frames(rport, 60))
            return direct, relayed

        direct, relayed = asyncio.run(both())
        metrics = get_json(rbase + "/metrics")
        config = get_json(rbase + "/config")
        published = get_json(base + "/metrics")["nats"][0]
    by_seq = {_seq(f): f for f in direct}
    common = [f for f in relayed if _seq(f) in by_seq]
    assert len(common) >= 30  # the same frames, seen both ways
    for f in common:
        assert f == by_seq[_seq(f)]  # byte for byte what serve's own viewers get
    assert config["type"] == "config"
    assert config["method"] == "skelfix"
    assert metrics["rooms"][room]["frames_in"] >= 60
    assert published["connected"]
    assert published["dropped"] == 0


def test_a_killed_relay_started_again_resumes() -> None:
    room = _room()
    rport = free_port()
    with running_server("--simulate", "arm-raise", "--nats", NATS_URL, "--room-name", room):
        with running_server("--nats", NATS_URL, "--room", room, command="relay", port=rport):
            before = asyncio.run(_frames(rport, 10))
            pid = _pid_on(rport)
            os.kill(pid, signal.SIGKILL)  # no clean shutdown
        with running_server("--nats", NATS_URL, "--room", room, command="relay", port=rport):
            after = asyncio.run(_frames(rport, 10))
    assert _seq(after[0]) > _seq(before[-1])  # newer frames, the same room


def _pid_on(port: int) -> int:
    out = subprocess.run(["ss", "-ltnpH", f"sport = :{port}"], capture_output=True, text=True)
    text = out.stdout
    if "pid=" not in text:
        pytest.skip("ss cannot name the relay's process here")
    return int(text.split("pid=")[1].split(",")[0])


def test_a_slow_relay_does_not_slow_the_publisher() -> None:
    import nats

    room = _room()

    async def slow_consumer(stop: asyncio.Event, got: list[int]) -> None:
        nc = await nats.connect(NATS_URL)

        async def crawl(msg: Any) -> None:
            got.append(1)
            await asyncio.sleep(0.25)  # a relay 8 times too slow for a 30 Hz room

        await nc.subscribe(f"skelfix.{room}.frames", cb=crawl, pending_msgs_limit=8)
        await stop.wait()
        await nc.close()

    publish = ("--simulate", "arm-raise", "--nats", NATS_URL, "--room-name", room)
    with (
        running_server(*publish) as (base, _),
        running_server("--nats", NATS_URL, "--room", room, command="relay") as (_, rport),
    ):

        async def run() -> tuple[list[bytes], list[int]]:
            stop = asyncio.Event()
            got: list[int] = []
            task = asyncio.create_task(slow_consumer(stop, got))
            await asyncio.sleep(0.5)
            t0 = time.monotonic()
            frames = await _frames(rport, 120)
            elapsed = time.monotonic() - t0
            stop.set()
            await task
            assert elapsed < 6.5  # 120 frames at 30 Hz: about 4 s, not 30 s
            return frames, got

        frames, slow = asyncio.run(run())
        pub = wait_for(lambda: get_json(base + "/metrics")["nats"][0])
    seqs = [_seq(f) for f in frames]
    assert seqs == sorted(seqs)
    assert seqs[-1] - seqs[0] < 140
    assert len(slow) < 60  # the slow one fell behind (and NATS dropped for it) ...
    assert pub["dropped"] == 0  # ... while the publisher lost nothing


def test_relay_without_nats_is_one_line(tmp_path: Any) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "skelfix", "relay", "--nats", "nats://127.0.0.1:1",
         "--port", str(free_port())], capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode != 0
    assert "cannot reach NATS at nats://127.0.0.1:1" in done.stderr
