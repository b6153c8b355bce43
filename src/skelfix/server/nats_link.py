"""Live rooms over NATS: ``serve --nats nats://HOST:4222 --room NAME`` publishes, relays on any
machine (:mod:`.relay`) serve the viewers.

Subjects, per room ``NAME`` (letters, digits, ``-`` and ``_``):

- ``skelfix.NAME.frames``: every cleaned frame, the viewer feed's binary message as it is
  (:mod:`.wire`);
- ``skelfix.NAME.stats``: the service's stats JSON, once a second;
- ``skelfix.NAME.config``: request/reply — the viewer's ``config`` message (wire layout,
  joints, camera, method);
- ``skelfix.NAME.meta``: the same config, published at the start and whenever it changes (so
  that a recording carries it).

Recording (``serve ... --nats-record``): a JetStream stream ``SKELFIX_NAME`` on the frames,
stats and meta subjects (file storage, the oldest messages go past ``--nats-keep`` or the size
limit). The publisher still only publishes: JetStream stores what passes. ``skelfix relay
--room NAME --replay [FROM]`` plays it back (:mod:`.relay`).

The publisher never waits for NATS: frames go through a bounded queue to one publishing task;
when NATS is slow or away the oldest queued frames are dropped and counted
(``published``/``dropped`` in ``/metrics``), and nats-py reconnects on its own. A slow relay is
NATS's business (its slow-consumer limit), never the camera's.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import re
import time
from collections.abc import Callable
from typing import Any
from urllib.parse import urlparse

from ..errors import ConfigError, MissingExtraError

__all__ = ["NatsPublisher", "check_room", "ensure_recording", "stream_name", "subject"]

log = logging.getLogger("skelfix.nats")
_ROOM = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
#: frames waiting for NATS at most (about 4 s at 30 Hz)
QUEUE = 128
#: the config republished for a moved camera estimate at most this often (s)
META_EVERY_S = 30.0


def check_room(name: str, option: str = "--room") -> str:
    """A room name that is one NATS subject token; ``ValueError`` otherwise."""
    if name != "*" and not _ROOM.match(name):
        raise ConfigError(f"{option} takes letters, digits, '-' and '_' (1-64), got {name!r}")
    return name


def subject(room: str, kind: str) -> str:
    return f"skelfix.{room}.{kind}"


def stream_name(room: str) -> str:
    """The JetStream stream that records ``room``."""
    return f"SKELFIX_{room}"


#: what a recording keeps (the config subject is request/reply: JetStream would answer it)
RECORDED = ("frames", "stats", "meta")


def no_jetstream(url: str, why: str) -> ConnectionError:
    return ConnectionError(f"NATS at {url} has no JetStream ({why}); start nats-server with -js")


def jetstream_missing() -> tuple[type[Exception], ...]:
    """What nats-py raises for a JetStream request to a server without JetStream."""
    from nats.errors import NoRespondersError
    from nats.errors import TimeoutError as NatsTimeout
    from nats.js.errors import ServiceUnavailableError

    return (NoRespondersError, ServiceUnavailableError, NatsTimeout)


async def ensure_recording(nc: Any, url: str, room: str, keep_s: float, max_bytes: int) -> None:
    """Make (or bring up to date) the stream that records ``room``; one-line errors."""
    from nats.js.api import DiscardPolicy, StorageType, StreamConfig
    from nats.js.errors import BadRequestError

    js = nc.jetstream()
    config = StreamConfig(
        name=stream_name(room), subjects=[subject(room, k) for k in RECORDED],
        description=f"skelfix room {room}", storage=StorageType.FILE, max_age=keep_s,
        max_bytes=max_bytes, discard=DiscardPolicy.OLD,
    )  # fmt: skip
    try:
        try:
            await js.add_stream(config)
        except BadRequestError:  # there with other limits: take these
            await js.update_stream(config)
    except jetstream_missing() as e:
        raise no_jetstream(url, type(e).__name__) from None
    except BadRequestError as e:
        raise ConnectionError(f"NATS at {url} refused the recording of {room}: {e}") from None
    log.info("recording room %s in JetStream stream %s", room, stream_name(room))


async def connect(url: str, name: str) -> Any:
    """A nats-py connection that keeps reconnecting; one-line errors when there is none."""
    try:
        import nats
    except ImportError:
        raise MissingExtraError("--nats needs nats-py: pip install 'skelfix[scale]'") from None

    conn: list[Any] = []

    async def disconnected() -> None:
        if conn and (conn[0].is_closed or conn[0].is_draining):
            return  # our own close
        log.warning("NATS %s: disconnected; reconnecting", url)

    async def reconnected() -> None:
        log.info("NATS %s: reconnected", url)

    async def error(e: Exception) -> None:
        log.warning("NATS %s: %s", url, e)

    # nats-py retries a first connection for as long as it retries reconnections (forever
    # here): a server that is not there at the start is one line instead.
    u = urlparse(url)
    try:
        _, writer = await asyncio.wait_for(
            asyncio.open_connection(u.hostname or "127.0.0.1", u.port or 4222), 3.0
        )
        writer.close()
    except (OSError, TimeoutError) as e:
        raise ConnectionError(f"cannot reach NATS at {url}: {e or 'no answer in 3 s'}") from None
    try:
        conn.append(await nats.connect(
            url, name=name, connect_timeout=3, max_reconnect_attempts=-1,
            reconnect_time_wait=0.5, disconnected_cb=disconnected,
            reconnected_cb=reconnected, error_cb=error,
        ))  # fmt: skip
        return conn[0]
    except Exception as e:  # nats-py raises several kinds; all mean the same here
        raise ConnectionError(f"cannot reach NATS at {url}: {e or type(e).__name__}") from None


class NatsPublisher:
    """One room's frames and stats onto NATS, without ever blocking the caller."""

    def __init__(
        self, url: str, room: str, config: Callable[[], dict[str, Any]],
        record: tuple[float, int] | None = None,
    ) -> None:  # fmt: skip
        """``record``: keep the room in JetStream, ``(max age s, max bytes)``."""
        self.url, self.room = url, check_room(room)
        self.config = config
        self.record = record
        self._meta, self._meta_rest, self._meta_at = b"", "", -math.inf
        self.queue: asyncio.Queue[tuple[str, bytes]] = asyncio.Queue(QUEUE)
        self.published = 0
        self.dropped = 0
        self.bytes = 0
        self.nc: Any = None
        self._task: asyncio.Task[None] | None = None

    async def start(self) -> None:
        self.nc = await connect(self.url, f"skelfix serve {self.room}")

        async def reply(msg: Any) -> None:
            await msg.respond(json.dumps(self.config()).encode())

        if self.record is not None:
            await ensure_recording(self.nc, self.url, self.room, *self.record)
        await self.nc.subscribe(subject(self.room, "config"), cb=reply)
        self._task = asyncio.create_task(self._run())
        self.note_config()
        log.info("publishing room %s on %s", self.room, self.url)

    def note_config(self) -> None:
        """Publish the config on ``meta`` when it changed: at once when the method or layout
        did, at most every :data:`META_EVERY_S` when only the camera's pose estimate moved
        (it is refined all the time, and a room's bytes are mostly frames)."""
        config = self.config()
        meta = json.dumps(config).encode()
        if meta == self._meta:
            return
        rest = json.dumps({k: v for k, v in config.items() if k != "camera"})
        now = time.monotonic()
        if rest == self._meta_rest and now - self._meta_at < META_EVERY_S:
            return
        self._meta, self._meta_rest, self._meta_at = meta, rest, now
        self.offer("meta", meta)

    def offer(self, kind: str, payload: bytes) -> None:
        """Queue one message (``frames`` or ``stats``); the oldest goes when the queue is full."""
        if self.queue.full():
            self.queue.get_nowait()
            self.dropped += 1
        self.queue.put_nowait((subject(self.room, kind), payload))

    async def _run(self) -> None:
        while True:
            subj, data = await self.queue.get()
            try:
                await self.nc.publish(subj, data)
            except Exception as e:  # closed or reconnecting: counted, the stream goes on
                self.dropped += 1
                if self.dropped <= 10 or self.dropped % 100 == 0:
                    log.warning("NATS publish failed (%s) [%d dropped]", e, self.dropped)
                continue
            self.published += 1
            self.bytes += len(data)

    def metrics(self) -> dict[str, Any]:
        connected = bool(self.nc is not None and self.nc.is_connected)
        return {"url": self.url, "room": self.room, "connected": connected,
                "published": self.published, "dropped": self.dropped, "bytes": self.bytes,
                "queued": self.queue.qsize(),
                "recording": None if self.record is None else stream_name(self.room)}  # fmt: skip

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
        if self.nc is not None:
            try:
                await asyncio.wait_for(self.nc.drain(), 2.0)
            except Exception:  # closing: nothing more to send
                await self.nc.close()
