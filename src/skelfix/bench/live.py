"""Latency, bandwidth and CPU of ``skelfix serve``, on loopback: ``python -m skelfix.bench.live``.

Starts ``skelfix serve --no-source --listen udp://127.0.0.1:PORT`` as its own process, sends
frames of ``--bodies`` bodies at ``--rate`` Hz over UDP for ``--seconds``, and reads the binary
feed with ``--clients`` WebSocket clients in this process. Each frame's ``t`` is the sender's
``perf_counter`` time, which the server passes through, so ingest→client latency is measured
on one clock. Prints p50/p99 latency, bytes/s per body (one client) and the server's CPU time
per body. Everything stays on 127.0.0.1 and stops by itself.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import time
import urllib.request
from typing import Any

import numpy as np

from ..sources.bridges.send import ingest_messages
from ..sources.replay import apaced
from ..synth.waving import waving

__all__ = ["main"]

_T = struct.Struct("<d")


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def _client(url: str, latencies: list[float], sizes: list[int], stop: asyncio.Event) -> None:
    import aiohttp

    async with aiohttp.ClientSession() as s, s.ws_connect(url) as ws:
        while not stop.is_set():
            try:
                msg = await ws.receive(timeout=0.5)
            except TimeoutError:
                continue
            if msg.type == aiohttp.WSMsgType.BINARY:
                now = time.perf_counter()
                t = _T.unpack_from(msg.data, 4)[
                    0
                ]  # the header's t; full decoding is the client's business
                latencies.append((now - t) * 1000)
                sizes.append(len(msg.data))
            elif msg.type in (aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.ERROR):
                return


# The headset-pose message as ``server/feed.py`` lays it out: header, then one pose block.
_HEADSET = struct.Struct("<BBBBd")
_POSE = struct.Struct("<B3x3f4f")


async def _headset(url: str, stop: asyncio.Event) -> None:
    """A viewer in XR: reads the feed and sends the headset's pose at 60 Hz (walking a circle),
    so that the calibration works on every frame's bodies (searching: its costliest state)."""
    import aiohttp

    async with aiohttp.ClientSession() as s, s.ws_connect(url) as ws:
        reader = asyncio.create_task(ws.receive())
        start = time.perf_counter()
        while not stop.is_set():
            t = time.perf_counter() - start
            pose = _POSE.pack(0, math.sin(0.8 * t), 1.6, -2.0 + math.cos(0.8 * t), 0, 0, 0, 1)
            await ws.send_bytes(_HEADSET.pack(0x53, 2, 2, 1, t) + pose)
            if reader.done():
                reader = asyncio.create_task(ws.receive())
            await asyncio.sleep(1 / 60)
        reader.cancel()


async def _run(
    ports: list[int], udp: int, bodies: int, rate: float, seconds: float, clients: int,
    headset: bool = False,
) -> tuple[list[list[float]], list[int], float]:  # fmt: skip
    """Clients split over ``ports`` (serve's own, or relays'), frames sent to ``udp``; with
    ``headset``, one more viewer sending the headset's pose."""
    stop = asyncio.Event()
    lat: list[list[float]] = [[] for _ in range(clients)]
    sizes: list[int] = []
    tasks = [
        asyncio.create_task(
            _client(
                f"ws://127.0.0.1:{ports[k % len(ports)]}/ws", lat[k], sizes if k == 0 else [], stop
            )
        )
        for k in range(clients)
    ]
    if headset:
        tasks.append(asyncio.create_task(_headset(f"ws://127.0.0.1:{ports[0]}/ws", stop)))
    await asyncio.sleep(1.0)
    frames = [json.loads(m) for _, m in ingest_messages(waving(seconds=10.0, seed=5))]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        start = time.perf_counter()
        n = int(seconds * rate)
        async for k, _ in apaced(np.arange(n) / rate):
            base = frames[k % len(frames)]["bodies"][0]["joints"]
            msg = {
                "v": 1,
                "t": time.perf_counter(),
                "bodies": [
                    {
                        "id": f"body{b}",
                        "joints": [
                            [j[0] + 0.7 * b, j[1], j[2], j[3]] if j[0] is not None else j
                            for j in base
                        ],
                    }
                    for b in range(bodies)
                ],
            }
            sock.sendto(json.dumps(msg, separators=(",", ":")).encode(), ("127.0.0.1", udp))
    await asyncio.sleep(1.0)
    stop.set()
    await asyncio.gather(*tasks)
    return lat, sizes, time.perf_counter() - start


def _start(args: list[str], port: int) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen([sys.executable, "-m", "skelfix", *args, "--port", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    # Up to two minutes: a first start after an install or an edit compiles the kernels.
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=1)
            return proc
        except OSError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"skelfix {args[0]} did not come up on port {port} in 120 s")


def _json(url: str) -> dict[str, object]:
    with urllib.request.urlopen(url, timeout=5) as r:
        out: dict[str, object] = json.loads(r.read())
        return out


def measure(bodies: int, rate: float, seconds: float, clients: int, method: str,
            relays: int = 0, nats: str = "nats://127.0.0.1:4222", headset: bool = False
            ) -> dict[str, object]:  # fmt: skip
    """One run: serve (and ``relays`` relays over NATS, the clients split over them)."""
    port, udp = _free_port(socket.SOCK_STREAM), _free_port(socket.SOCK_DGRAM)
    room = f"bench{os.getpid()}"
    serve = ["serve", "--no-source", "--listen", f"udp://127.0.0.1:{udp}", "--method", method]
    if relays:
        serve += ["--nats", nats, "--room-name", room]
    procs = [_start(serve, port)]
    try:
        ports = []
        for _ in range(relays):
            ports.append(_free_port(socket.SOCK_STREAM))
            procs.append(_start(["relay", "--nats", nats, "--room", room], ports[-1]))
        cpu0 = _cpu_seconds(procs[0].pid)
        lat, sizes, wall = asyncio.run(
            _run(ports or [port], udp, bodies, rate, seconds, clients, headset)
        )
        cpu = _cpu_seconds(procs[0].pid) - cpu0
        metrics = _json(f"http://127.0.0.1:{port}/metrics")
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            proc.wait(timeout=10)
    all_lat = np.concatenate([np.asarray(x) for x in lat if x])
    per_client = [len(x) for x in lat]
    nats_out: Any = metrics.get("nats") or [{}]
    room_bytes = nats_out[0].get("bytes", 0) if relays else float(np.sum(sizes))
    return {
        "clients": clients, "relays": relays, "frames_in": metrics["frames_in"],
        "frames_per_client_min": min(per_client), "frames_per_client_max": max(per_client),
        "fps_per_client": float(np.mean(per_client)) / wall,
        "p50_ms": float(np.percentile(all_lat, 50)), "p99_ms": float(np.percentile(all_lat, 99)),
        "bytes_per_frame": float(np.mean(sizes)) if sizes else float("nan"),
        "room_bytes_per_s": room_bytes / wall,
        "serve_cpu_pct": 100 * cpu / wall, "metrics": metrics,
    }  # fmt: skip


def _ms(x: float | None) -> str:
    """A figure of /metrics (None where nothing was measured) as the bench prints it."""
    return "-" if x is None else f"{x:.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.live", description=__doc__)
    ap.add_argument("--bodies", type=int, default=6)
    ap.add_argument("--rate", type=float, default=30.0)
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--method", default="skelfix")
    ap.add_argument("--relays", type=int, default=0,
                    help="viewers through this many relays over NATS (0: direct)")  # fmt: skip
    ap.add_argument("--nats", default="nats://127.0.0.1:4222")
    ap.add_argument("--headset", choices=("off", "on", "both"), default="off",
                    help="a viewer in XR sending the headset's pose at 60 Hz as well; both: "
                         "a run without, then one with, side by side")  # fmt: skip
    args = ap.parse_args(argv)
    if args.headset == "both":
        runs = [measure(args.bodies, args.rate, args.seconds, args.clients, args.method,
                        args.relays, args.nats, headset=h) for h in (False, True)]  # fmt: skip
        for r, h in zip(runs, ("without", "with"), strict=True):
            srv = r["metrics"]["latency_ms"]  # type: ignore[index]
            cal = r["metrics"].get("calibration", {})  # type: ignore[attr-defined]
            solve = r["metrics"]["stage_ms"]["calibration"]  # type: ignore[index]
            print(f"{h} a headset: ingest -> client p50 {r['p50_ms']:.2f} ms, p99 "
                  f"{r['p99_ms']:.2f} ms; server-side p99 {srv['p99']:.2f} ms; serve CPU "
                  f"{r['serve_cpu_pct']:.1f} %; calibration {cal.get('state', '-')} "
                  f"({cal.get('headset_poses', 0)} poses; its work per frame p50/p99 "
                  f"{_ms(solve['p50'])}/{_ms(solve['p99'])} ms)")  # fmt: skip
        return 0
    r = measure(args.bodies, args.rate, args.seconds, args.clients, args.method, args.relays,
                args.nats, headset=args.headset == "on")  # fmt: skip
    metrics = r["metrics"]
    assert isinstance(metrics, dict)
    via = f"through {args.relays} relay(s) over NATS" if args.relays else "direct"
    print(f"{args.bodies} bodies at {args.rate:g} Hz for {args.seconds:g} s, {args.clients} "
          f"clients {via}, method {args.method}")  # fmt: skip
    print(f"frames in {r['frames_in']}, drops {metrics['drops_total']}, frames per client "
          f"min {r['frames_per_client_min']} max {r['frames_per_client_max']}")  # fmt: skip
    print(f"ingest -> client latency: p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms")
    per_body = float(r["bytes_per_frame"]) / args.bodies  # type: ignore[arg-type]
    print(f"bandwidth: {r['bytes_per_frame']:.0f} B per frame, "
          f"{per_body * args.rate / 1000:.2f} kB/s per body at {args.rate:g} Hz; "
          f"the room: {r['room_bytes_per_s']:.0f} B/s")  # fmt: skip
    print(f"serve CPU: {r['serve_cpu_pct']:.1f} % of a core")
    srv, stage = metrics["latency_ms"], metrics["stage_ms"]
    if not args.relays:
        print(f"server-side latency (arrival -> sent to each client): p50 {srv['p50']:.2f} ms, "
              f"p99 {srv['p99']:.2f} ms")  # fmt: skip
    print(f"server stages p50/p99 ms: pipeline {stage['pipeline']['p50']:.3f}/"
          f"{stage['pipeline']['p99']:.3f}, encode {stage['encode']['p50']:.3f}/"
          f"{stage['encode']['p99']:.3f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
