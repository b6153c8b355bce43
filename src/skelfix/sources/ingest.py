"""Network ingest: frames from capture bridges on other machines (UDP datagrams to
``--listen udp://HOST:PORT`` and text messages to the ``/ingest`` WebSocket).

Message format: :mod:`skelfix.server.feed`. A message that does not parse, or whose time does
not move forward, is dropped and counted by reason (the hub's ``drops``); nothing raises.
"""

from __future__ import annotations

import asyncio
import logging
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt

from .ingest_schema import IngestError, parse_ingest

if TYPE_CHECKING:
    from aiohttp import web

__all__ = ["FrameSink", "UdpIngest", "ingest", "ingest_websocket", "kernel_drops"]

log = logging.getLogger(__name__)


class FrameSink(Protocol):
    """What ingest feeds: the live service's hub."""

    def drop(self, reason: str, detail: str = "", source: str | None = None) -> None: ...

    def check_time(self, t: float, bodies: dict[str, Any], source: str = "local") -> bool: ...

    def submit(
        self,
        t: float,
        bodies: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]],
        floor: tuple[float, float, float, float] | None = None,
        source: str = "local",
        *,
        up: tuple[float, float, float] | None = None,
        captured: float | None = None,
    ) -> None: ...


def ingest(hub: FrameSink, data: bytes | str, source: str = "ingest") -> bool:
    """One ingest message from ``source`` (its address) into ``hub``; whether it was taken.
    Never raises: a message the parser did not foresee is dropped as ``bad_schema`` and logged
    (at most once a second), not a traceback per datagram."""
    try:
        msg = parse_ingest(data)
    except IngestError as e:
        hub.drop(e.reason, f"from {source}: {e}", source)
        return False
    except Exception as e:  # a case the schema's checks missed: counted, the service goes on
        _throttled(f"ingest from {source}: {type(e).__name__}: {str(e)[:120]}")
        hub.drop("bad_schema", f"from {source}: {type(e).__name__}", source)
        return False
    if not hub.check_time(msg.t, msg.bodies, source):
        return False
    hub.submit(msg.t, msg.bodies, floor=msg.floor, source=source, up=msg.up)
    return True


_last_logged = [0.0]


def _throttled(text: str) -> None:
    now = time.monotonic()
    if now - _last_logged[0] >= 1.0:
        _last_logged[0] = now
        log.warning("%s (such errors are logged at most once a second)", text)


class UdpIngest(asyncio.DatagramProtocol):
    """``--listen udp://HOST:PORT``: every datagram is one ingest message."""

    def __init__(self, hub: FrameSink) -> None:
        self.hub = hub

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        ingest(self.hub, data, f"udp {addr[0]}:{addr[1]}")


async def ingest_websocket(request: web.Request, hub: FrameSink) -> web.WebSocketResponse:
    """The ``/ingest`` WebSocket: every text or binary message is one ingest message."""
    from aiohttp import WSMsgType, web

    ws = web.WebSocketResponse(heartbeat=20, max_msg_size=1 << 20, compress=False)
    await ws.prepare(request)
    peer = request.transport.get_extra_info("peername") if request.transport else None
    source = f"ws {peer[0]}:{peer[1]}" if peer else "ws"
    async for msg in ws:
        if msg.type in (WSMsgType.TEXT, WSMsgType.BINARY):
            ingest(hub, msg.data, source)
        elif msg.type == WSMsgType.ERROR:  # e.g. a message over the size limit: counted
            hub.drop("too_large" if "size" in str(ws.exception()) else "bad_schema",
                     f"from {source}: {ws.exception()}")  # fmt: skip
    return ws


def kernel_drops(sock: Any) -> int | None:
    """Datagrams the kernel dropped on ``sock`` (its receive buffer full) since it was opened,
    from Linux's ``/proc/net/udp`` (None where that is not there): the losses a flood causes
    before skelfix sees a byte."""
    try:
        inode = os.fstat(sock.fileno()).st_ino
    except (OSError, AttributeError, ValueError):
        return None
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            cols = row.split()
            if len(cols) > 12 and cols[9] == str(inode):
                return int(cols[12])
    return None
