"""Live rooms over a real NATS server (127.0.0.1:4222): serve publishes, relays serve viewers,
JetStream records a room and a relay plays it back (those tests need JetStream on); skipped with
the reason where no NATS server runs."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from datetime import UTC, datetime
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


# --- JetStream: a room recorded by serve, played back by a relay -----------------------------


def _jetstream_up() -> bool:
    import nats

    async def ask() -> bool:
        nc = await nats.connect(NATS_URL, connect_timeout=2, max_reconnect_attempts=0)
        try:
            await nc.jetstream().account_info()
            return True
        except Exception:
            return False
        finally:
            await nc.close()

    return asyncio.run(ask())


needs_jetstream = pytest.mark.skipif(
    not _nats_up() or not _jetstream_up(), reason=f"no JetStream on the NATS server at {NATS_URL}"
)


async def _recorded(room: str) -> list[tuple[bytes, float]]:
    """The room's frames as JetStream holds them (its own reading: an instant ordered
    consumer), each with the time JetStream stored it (s since the epoch)."""
    import nats

    nc = await nats.connect(NATS_URL)
    js = nc.jetstream()
    n = (await js.stream_info(f"SKELFIX_{room}")).state.messages
    sub = await js.subscribe(f"skelfix.{room}.frames", stream=f"SKELFIX_{room}",
                             ordered_consumer=True)  # fmt: skip
    out: list[tuple[bytes, float]] = []
    with contextlib.suppress(TimeoutError, nats.errors.TimeoutError):
        for _ in range(n):
            msg = await sub.next_msg(timeout=2)
            out.append((msg.data, msg.metadata.timestamp.timestamp()))
    await nc.close()
    return out


async def _drop_stream(room: str) -> None:
    import nats

    nc = await nats.connect(NATS_URL)
    with contextlib.suppress(Exception):
        await nc.jetstream().delete_stream(f"SKELFIX_{room}")
    await nc.close()


async def _timed_frames(port: int, n: int) -> list[tuple[bytes, float]]:
    got: list[tuple[bytes, float]] = []
    url = f"ws://127.0.0.1:{port}/ws"
    async with aiohttp.ClientSession() as session, session.ws_connect(url) as ws:
        first = await ws.receive(timeout=10)
        assert json.loads(first.data)["type"] == "config"
        async with asyncio.timeout(60):
            async for msg in ws:
                if msg.type == aiohttp.WSMsgType.BINARY:
                    got.append((msg.data, time.monotonic()))
                    if len(got) >= n:
                        break
    return got


@needs_jetstream
def test_a_recorded_room_replays_through_a_relay_in_order_at_its_pace() -> None:
    room = _room()
    try:
        publish = ("--simulate", "arm-raise", "--nats", NATS_URL, "--room-name", room,
                   "--nats-record")  # fmt: skip
        with running_server(*publish) as (base, _):
            wait_for(lambda: get_json(base + "/metrics")["nats"][0]["published"] > 200, 30)
            assert get_json(base + "/metrics")["nats"][0]["recording"] == f"SKELFIX_{room}"
        stored = asyncio.run(_recorded(room))
        assert len(stored) > 150
        index = {data: k for k, (data, _) in enumerate(stored)}
        assert len(index) == len(stored)  # every frame distinct (its sequence number)

        replay = ("--nats", NATS_URL, "--room", room, "--replay")
        with running_server(*replay, command="relay") as (rbase, rport):
            got = asyncio.run(_timed_frames(rport, 60))
            metrics = get_json(rbase + "/metrics")
            config = get_json(rbase + "/config")
        at = [index[data] for data, _ in got]  # KeyError: a frame that was never recorded
        assert at == sorted(set(at))  # in the recorded order, none twice
        assert sum(b - a == 1 for a, b in itertools.pairwise(at)) >= 0.8 * (len(at) - 1)
        # At its own pace (a lower bound only: a slow machine can only take longer).
        recorded_span = stored[at[-1]][1] - stored[at[0]][1]
        assert got[-1][1] - got[0][1] >= 0.7 * recorded_span > 1.0
        assert metrics["replay"]["delivered"] >= len(got)
        assert config["type"] == "config"
        assert config["method"] == "skelfix"  # the recorded meta

        # From a time: nothing recorded before it is served.
        mid = stored[len(stored) // 2][1]
        when = datetime.fromtimestamp(mid, UTC).isoformat()
        with running_server("--nats", NATS_URL, "--room", room, "--replay", when,
                            command="relay") as (_, rport):  # fmt: skip
            later = asyncio.run(_timed_frames(rport, 10))
        assert min(index[data] for data, _ in later) >= len(stored) // 2 - 1
    finally:
        asyncio.run(_drop_stream(room))


@needs_jetstream
def test_replaying_a_room_never_recorded_is_one_line() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "skelfix", "relay", "--nats", NATS_URL, "--room", _room(),
         "--replay", "--port", str(free_port())], capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode != 0
    assert "no recording of room" in done.stderr
    assert "--nats-record" in done.stderr
    assert "Traceback" not in done.stderr


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_recording_on_a_server_without_jetstream_is_one_line(tmp_path: Any) -> None:
    binary = shutil.which("nats-server")
    if binary is None:
        pytest.skip("no nats-server binary to start one without JetStream")
    port = free_port()
    server = subprocess.Popen([binary, "-a", "127.0.0.1", "-p", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        wait_for(lambda: _listening(port), 10)
        url = f"nats://127.0.0.1:{port}"
        for cmd in (["serve", "--simulate", "arm-raise", "--nats", url, "--nats-record"],
                    ["relay", "--nats", url, "--replay"]):  # fmt: skip
            done = subprocess.run(
                [sys.executable, "-m", "skelfix", *cmd, "--port", str(free_port())],
                capture_output=True, text=True, timeout=60,
            )  # fmt: skip
            assert done.returncode != 0, cmd
            assert f"NATS at {url} has no JetStream" in done.stderr, done.stderr
            assert "Traceback" not in done.stderr
    finally:
        server.terminate()
        server.wait(timeout=10)
