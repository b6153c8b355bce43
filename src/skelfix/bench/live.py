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
import os
import signal
import socket
import struct
import subprocess
import sys
import time
import urllib.request

import numpy as np

from ..server.send import ingest_messages
from ..sources.replay import apaced
from ..synthetic import waving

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


async def _run(
    port: int, udp: int, bodies: int, rate: float, seconds: float, clients: int
) -> tuple[list[list[float]], list[int], float]:
    stop = asyncio.Event()
    lat: list[list[float]] = [[] for _ in range(clients)]
    sizes: list[int] = []
    tasks = [
        asyncio.create_task(
            _client(f"ws://127.0.0.1:{port}/ws", lat[k], sizes if k == 0 else [], stop)
        )
        for k in range(clients)
    ]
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.live", description=__doc__)
    ap.add_argument("--bodies", type=int, default=6)
    ap.add_argument("--rate", type=float, default=30.0)
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--method", default="skelfix")
    args = ap.parse_args(argv)
    port, udp = _free_port(socket.SOCK_STREAM), _free_port(socket.SOCK_DGRAM)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "skelfix",
            "serve",
            "--port",
            str(port),
            "--no-source",
            "--listen",
            f"udp://127.0.0.1:{udp}",
            "--method",
            args.method,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        for _ in range(300):
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=1)
                break
            except OSError:
                time.sleep(0.1)
        cpu0 = _cpu_seconds(proc.pid)
        lat, sizes, wall = asyncio.run(
            _run(port, udp, args.bodies, args.rate, args.seconds, args.clients)
        )
        cpu = _cpu_seconds(proc.pid) - cpu0
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5) as r:
            metrics = json.loads(r.read())
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
    all_lat = np.concatenate([np.asarray(x) for x in lat if x])
    per_client = [len(x) for x in lat]
    print(
        f"{args.bodies} bodies at {args.rate:g} Hz for {args.seconds:g} s, {args.clients} "
        f"clients, method {args.method}"
    )
    print(
        f"frames in {metrics['frames_in']}, drops {metrics['drops_total']}, frames per client "
        f"min {min(per_client)} max {max(per_client)}"
    )
    print(
        f"ingest -> client latency: p50 {np.percentile(all_lat, 50):.2f} ms, "
        f"p99 {np.percentile(all_lat, 99):.2f} ms, max {all_lat.max():.2f} ms"
    )
    per_body = np.mean(sizes) / args.bodies if sizes else float("nan")
    print(
        f"bandwidth: {np.mean(sizes):.0f} B per frame, {per_body * args.rate / 1000:.2f} kB/s "
        f"per body at {args.rate:g} Hz"
    )
    print(
        f"server CPU: {cpu:.2f} s over {wall:.1f} s = {100 * cpu / wall:.1f} % of a core, "
        f"{100 * cpu / wall / args.bodies:.2f} % per body"
    )
    srv = metrics["latency_ms"]
    print(
        f"server-side latency (arrival -> sent to each client): p50 {srv['p50']:.2f} ms, "
        f"p99 {srv['p99']:.2f} ms"
    )
    stage = metrics["stage_ms"]
    print(
        f"server stages p50/p99 ms: pipeline {stage['pipeline']['p50']:.3f}/"
        f"{stage['pipeline']['p99']:.3f}, encode {stage['encode']['p50']:.3f}/"
        f"{stage['encode']['p99']:.3f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
