"""``skelfix relay``: the viewer, its WebSocket feed and the health pages, served from NATS on any
machine, so that viewers scale by adding relays and rooms by adding cameras.

A relay subscribes to ``skelfix.ROOM.frames`` and ``skelfix.ROOM.stats`` (one room, or every
room with ``--rooms '*'``) and hands each frame to its viewers exactly as ``serve`` would (the
newest frame per viewer; a slow viewer skips frames, never lags). ``/ws?room=NAME`` picks the
room (default: the relay's room, or the first one seen); ``/config?room=NAME`` and the config
on connect come from the publishing ``serve`` (request/reply on ``skelfix.ROOM.config``). It
keeps no state worth keeping: a relay killed and started again serves the next frame.

``--replay [FROM]`` serves a room's JetStream recording (``serve --nats-record``) instead:
JetStream delivers it at the pace it was recorded (its ``original`` replay policy, an ordered
consumer), from the recording's start, a time ago or a given time, then carries on with the
room live if it is still being recorded. The viewer's config is the recording's last ``meta``
and follows the ones replayed.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections import deque
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from aiohttp import web

from ..errors import ConfigError
from ..sources.ingest_schema import DROP_REASONS
from .app import HUB, OPTS, STATIC, ServeOptions, _favicon, _guard, _index, viewer_session
from .hub import Client
from .nats_link import check_room, connect, jetstream_missing, no_jetstream, stream_name, subject
from .stats import p50_p99

__all__ = ["Relay", "RelayRoom", "Replay", "make_relay_app", "relay"]

log = logging.getLogger("skelfix.relay")


@dataclass
class RelayRoom:
    """One room's viewers on this relay."""

    name: str
    clients: set[Client] = field(default_factory=set)
    config: dict[str, Any] | None = None
    stats_text: str = '{"type": "stats"}'
    frames_in: int = 0
    bytes_in: int = 0
    frames_out: int = 0
    bytes_out: int = 0
    last_frame: float = 0.0
    latency_ms: deque[float] = field(default_factory=lambda: deque(maxlen=5000))

    def offer(self, payload: bytes) -> None:
        arrived = time.perf_counter()
        self.frames_in += 1
        self.bytes_in += len(payload)
        self.last_frame = time.monotonic()
        for c in self.clients:
            c.offer(payload, arrived)

    def sent(self, client: Client, nbytes: int, arrived: float) -> None:
        self.frames_out += 1
        self.bytes_out += nbytes
        client.sent += 1
        self.latency_ms.append((time.perf_counter() - arrived) * 1000)

    def stats_json(self) -> str:
        return self.stats_text

    def take_stats(self, data: bytes) -> None:
        """The publisher's stats message (kept as text for the viewers; undecodable: ignored)."""
        with contextlib.suppress(UnicodeDecodeError):
            self.stats_text = data.decode()


@dataclass
class Replay:
    """Serve one room's recording from ``start`` (None: its first message) at its own pace."""

    start: datetime | None = None
    delivered: int = 0
    #: when the newest message served was recorded (JetStream's timestamp)
    recorded_at: datetime | None = None

    def describe(self) -> dict[str, Any]:
        def iso(t: datetime | None) -> str | None:
            return None if t is None else t.isoformat()

        return {"from": iso(self.start) or "start", "delivered": self.delivered,
                "recorded_at": iso(self.recorded_at)}  # fmt: skip


class Relay:
    """The relay's NATS side and its rooms; duck-types the hub for the shared HTTP guard."""

    def __init__(self, url: str, rooms: str, replay: Replay | None = None) -> None:
        self.url, self.pattern = url, check_room(rooms)
        if replay is not None and rooms == "*":
            raise ConfigError("a replay is of one room, not '*'")
        self.replay = replay
        self.rooms: dict[str, RelayRoom] = {}
        if rooms != "*":
            self.rooms[rooms] = RelayRoom(rooms)
        self.nc: Any = None
        self.started = time.monotonic()
        self.drops: dict[str, int] = dict.fromkeys(DROP_REASONS, 0)
        self.errors = 0
        self.failing_since: float | None = None
        self.connections: Any = None

    def drop(self, reason: str, detail: str = "", source: str | None = None) -> None:
        self.drops[reason] = self.drops.get(reason, 0) + 1
        log.warning("refused a request (%s) %s", reason, detail)

    def room(self, name: str | None) -> RelayRoom | None:
        if name is None:
            return next(iter(self.rooms.values()), None)
        return self.rooms.get(name)

    async def start(self) -> None:
        self.nc = await connect(self.url, f"skelfix relay {self.pattern}")

        async def on_frame(msg: Any) -> None:
            name = msg.subject.split(".")[1]
            room = self.rooms.get(name)
            if room is None:
                if len(self.rooms) >= 256:
                    return  # a bounded relay: rooms beyond 256 are not served here
                room = self.rooms[name] = RelayRoom(name)
            room.offer(msg.data)

        async def on_stats(msg: Any) -> None:
            room = self.rooms.get(msg.subject.split(".")[1])
            if room is not None:
                room.take_stats(msg.data)

        if self.replay is not None:
            await self._start_replay(self.replay)
            return
        # A relay that falls behind is cut off by NATS (slow consumer), not the publisher.
        limits = {"pending_msgs_limit": 512, "pending_bytes_limit": 16 << 20}
        await self.nc.subscribe(subject(self.pattern, "frames"), cb=on_frame, **limits)
        await self.nc.subscribe(subject(self.pattern, "stats"), cb=on_stats, **limits)
        log.info("relaying %s from %s", subject(self.pattern, "frames"), self.url)

    async def _start_replay(self, replay: Replay) -> None:
        """Subscribe to the room's recording; one-line errors when there is none."""
        from nats.js.api import AckPolicy, ConsumerConfig, DeliverPolicy, ReplayPolicy
        from nats.js.errors import NotFoundError

        name, js = self.pattern, self.nc.jetstream()
        stream, room = stream_name(name), self.rooms[self.pattern]
        try:
            await js.stream_info(stream)
            with contextlib.suppress(NotFoundError):  # the config the viewers start with
                room.config = json.loads(
                    (await js.get_last_msg(stream, subject(name, "meta"))).data
                )
        except NotFoundError:
            raise ConnectionError(
                f"no recording of room {name} on {self.url} (serve --nats {self.url} "
                f"--room-name {name} --nats-record makes one)"
            ) from None
        except jetstream_missing() as e:
            raise no_jetstream(self.url, type(e).__name__) from None

        async def on_msg(msg: Any) -> None:
            kind = msg.subject.rsplit(".", 1)[1]
            replay.delivered += 1
            replay.recorded_at = msg.metadata.timestamp
            if kind == "frames":
                room.offer(msg.data)
            elif kind == "stats":
                room.take_stats(msg.data)
            elif kind == "meta":
                with contextlib.suppress(ValueError):
                    room.config = json.loads(msg.data)

        policy = DeliverPolicy.ALL if replay.start is None else DeliverPolicy.BY_START_TIME
        config = ConsumerConfig(deliver_policy=policy, opt_start_time=replay.start,
                                replay_policy=ReplayPolicy.ORIGINAL,
                                ack_policy=AckPolicy.NONE)  # fmt: skip
        await js.subscribe(subject(name, "*"), stream=stream, ordered_consumer=True,
                           config=config, cb=on_msg)  # fmt: skip
        log.info("replaying room %s from %s (JetStream %s)", name,
                 replay.describe()["from"], stream)  # fmt: skip

    async def config(self, room: RelayRoom) -> dict[str, Any]:
        """The publisher's viewer config (asked once, then kept; a replay's comes from the
        recording); a stand-in with the wire layout the viewer needs when there is none."""
        if room.config is None and self.replay is None:
            try:
                reply = await self.nc.request(subject(room.name, "config"), b"", timeout=1.0)
                room.config = json.loads(reply.data)
            except Exception as e:  # no publisher yet
                log.info("room %s: no config from its publisher (%s)", room.name, e)
        if room.config is None:
            from .feed import schema

            return {"type": "config", "version": 1, "wire": schema(), "room": None,
                    "method": None, "methods": []}  # fmt: skip
        return room.config

    def metrics(self) -> dict[str, Any]:
        return {
            "uptime_s": round(time.monotonic() - self.started, 1),
            "nats": {"url": self.url, "connected": bool(self.nc and self.nc.is_connected)},
            "connections": None if self.connections is None else {
                "open": self.connections.active, **self.connections.closed},
            "drops": dict(self.drops),
            "replay": None if self.replay is None else self.replay.describe(),
            "rooms": {
                n: {"clients": len(r.clients), "frames_in": r.frames_in, "bytes_in": r.bytes_in,
                    "frames_out": r.frames_out, "bytes_out": r.bytes_out,
                    "skipped_for_slow_clients": sum(c.skipped for c in r.clients),
                    "latency_ms": p50_p99(r.latency_ms)}
                for n, r in self.rooms.items()
            },
        }  # fmt: skip

    async def close(self) -> None:
        if self.nc is not None:
            with contextlib.suppress(Exception):
                await self.nc.close()


RELAY = web.AppKey("relay", Relay)


async def _health(request: web.Request) -> web.Response:
    relay = request.app[RELAY]
    ok = bool(relay.nc and relay.nc.is_connected)
    body = {"status": "ok" if ok else "no NATS", "rooms": sorted(relay.rooms),
            "uptime_s": round(time.monotonic() - relay.started, 1)}  # fmt: skip
    return web.json_response(body, status=200 if ok else 503)


async def _metrics(request: web.Request) -> web.Response:
    return web.json_response(request.app[RELAY].metrics())


async def _config(request: web.Request) -> web.Response:
    relay = request.app[RELAY]
    room = relay.room(request.query.get("room"))
    if room is None:
        raise web.HTTPNotFound(text="no such room on this relay (yet)")
    return web.json_response(await relay.config(room))


async def _viewer_ws(request: web.Request) -> web.WebSocketResponse:
    relay = request.app[RELAY]
    room = relay.room(request.query.get("room"))
    if room is None:
        raise web.HTTPNotFound(text="no such room on this relay (yet)")

    def command(_: str) -> None:
        raise ConfigError("a relay only relays: switch the method where the camera is")

    config = await relay.config(room)
    return await viewer_session(request, room, room.clients, config, command)


async def _lifetime(app: web.Application) -> Any:
    relay = app[RELAY]
    await relay.start()
    yield
    await relay.close()


def make_relay_app(
    opts: ServeOptions, url: str, rooms: str, replay: Replay | None = None
) -> web.Application:
    relay = Relay(url, rooms, replay)
    app = web.Application(client_max_size=1 << 16, middlewares=[_guard])
    app[RELAY] = relay
    app[HUB] = relay  # type: ignore[misc]  # the shared guard: drop(), connections
    app[OPTS] = opts
    routes = {"/": _index, "/favicon.ico": _favicon, "/health": _health, "/metrics": _metrics,
              "/config": _config, "/ws": _viewer_ws}  # fmt: skip
    for path, handler in routes.items():
        app.router.add_get(path, handler)
    app.router.add_static("/static", STATIC)
    app.cleanup_ctx.append(_lifetime)
    return app


def relay(opts: ServeOptions, url: str, rooms: str, replay: Replay | None = None) -> None:
    """Run a relay until Ctrl+C."""
    from .app import _run

    asyncio.run(_run(make_relay_app(opts, url, rooms, replay), opts, None))
