"""``skelfix send``: replay a recording into ``skelfix serve`` as a capture bridge would.

Each frame becomes one ingest message (format in :mod:`.wire`), paced by the recording's
timestamps (``speed`` × real time; 0 = as fast as possible), to ``udp://HOST:PORT`` or to the
``ws://HOST:PORT/ingest`` WebSocket.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import socket
from collections.abc import Generator
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ...address import parse_address, resolvable
from ...errors import ConfigError
from ...formats import read
from ...model.mapping import to_kinect_v2
from ...model.recording import Recording
from ..replay import apaced, paced

log = logging.getLogger("skelfix.send")

__all__ = ["BridgeFrame", "bridge", "ingest_message", "ingest_messages", "send"]


def ingest_message(
    t: float,
    bodies: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]],
    *,
    floor: tuple[float, float, float, float] | None = None,
    up: tuple[float, float, float] | None = None,
) -> str:
    """One ingest message (JSON text): ``bodies`` as ``{id: ((25, 3) m, (25,) states)}``,
    Kinect v2 camera space; non-finite coordinates are sent as ``null``."""
    out = []
    for bid, (positions, states) in bodies.items():
        joints: list[list[float | int | None]] = []
        for p, st in zip(positions, states, strict=True):
            if not all(math.isfinite(v) for v in p):
                joints.append([None, None, None, 0])
            else:
                joints.append([round(float(p[0]), 6), round(float(p[1]), 6),
                               round(float(p[2]), 6), int(st)])  # fmt: skip
        out.append({"id": bid, "joints": joints})
    msg: dict[str, object] = {"v": 1, "t": t, "bodies": out}
    if floor is not None:
        msg["floor"] = [round(float(v), 6) for v in floor]
    if up is not None:
        msg["up"] = [round(float(v), 6) for v in up]
    return json.dumps(msg, separators=(",", ":"))


def ingest_messages(rec: Recording) -> list[tuple[float, str]]:
    """(time, JSON text) per frame with at least one body; times start at 0."""
    out = []
    t0 = float(rec.times[0])
    for f in range(rec.n_frames):
        bodies = {b.id: (b.positions[f], b.states[f]) for b in rec.bodies if b.present[f]}
        if bodies:
            t = float(rec.times[f]) - t0
            out.append((t, ingest_message(t, bodies)))
    return out


#: one live frame of a camera bridge: time (s, the SDK's clock), bodies ``{id: ((25, 3) m,
#: (25,) states)}``, the camera's floor plane and its up direction (each ``None`` if unknown)
BridgeFrame = tuple[
    float,
    dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]],
    tuple[float, float, float, float] | None,
    tuple[float, float, float] | None,
]


def bridge(to: str, frames: Generator[BridgeFrame, None, None], name: str) -> int:
    """Send a camera bridge's ``frames`` (those with a body) to ``udp://HOST:PORT`` until they
    end or Ctrl-C; the iterator is closed either way (it releases the camera). Returns the
    messages sent."""
    scheme, host, port, _ = _target(to)
    if scheme != "udp":
        raise ConfigError(f"a camera bridge sends over UDP: udp://HOST:PORT, got {to!r}",
                          parameter="to")  # fmt: skip
    resolvable(host)
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sent = 0
    with socket.socket(family, socket.SOCK_DGRAM) as sock, contextlib.closing(frames):
        try:
            for t, bodies, floor, up in frames:
                if bodies:
                    sock.sendto(ingest_message(t, bodies, floor=floor, up=up).encode(),
                                (host, port))  # fmt: skip
                    sent += 1
        except KeyboardInterrupt:
            pass
    log.info("%s bridge: sent %d frames to %s", name, sent, to)
    return sent


def _target(to: str) -> tuple[str, str, int, str]:
    a = parse_address(to, ("udp", "ws", "wss"), default_path="/ingest", parameter="to")
    return a.scheme, a.host, a.port, a.path


#: seconds to connect and complete the WebSocket handshake before giving up
CONNECT_TIMEOUT_S = 5.0


async def _send_ws(url: str, messages: list[tuple[float, str]], speed: float, loop: bool) -> int:
    import aiohttp

    sent = 0
    timeout = aiohttp.ClientTimeout(total=None, sock_connect=CONNECT_TIMEOUT_S)
    try:
        async with aiohttp.ClientSession(timeout=timeout) as session:
            async with asyncio.timeout(CONNECT_TIMEOUT_S):
                ws = await session.ws_connect(url)
            async with ws:
                async for i, t in apaced([m[0] for m in messages], speed=speed, loop=loop):
                    await ws.send_str(_retimed(messages[i], t))
                    sent += 1
    except TimeoutError:
        raise ConnectionError(
            f"{url}: no WebSocket handshake within {CONNECT_TIMEOUT_S:g} s"
        ) from None
    except aiohttp.WSServerHandshakeError as e:
        raise ConnectionError(
            f"{url}: not a skelfix ingest WebSocket (HTTP {e.status} {e.message})"
        ) from None
    except aiohttp.ClientError as e:
        raise ConnectionError(f"{url}: {e}") from None
    return sent


def _retimed(message: tuple[float, str], t: float) -> str:
    """The message with time ``t`` (a looped replay's later passes go on in time)."""
    if t == message[0]:
        return message[1]
    msg = json.loads(message[1])
    msg["t"] = t
    return json.dumps(msg, separators=(",", ":"))


def send(path: Path, to: str, *, speed: float = 1.0, loop: bool = False) -> int:
    """Send every frame of ``path``; returns the number of messages sent."""
    scheme, host, port, route = _target(to)
    resolvable(host)
    rec = to_kinect_v2(read(path))
    messages = ingest_messages(rec)
    if scheme != "udp":
        return asyncio.run(_send_ws(f"{scheme}://{host}:{port}{route}", messages, speed, loop))
    sent = 0
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i, t in paced([m[0] for m in messages], speed=speed, loop=loop):
            s.sendto(_retimed(messages[i], t).encode(), (host, port))
            sent += 1
    return sent
