"""``skelfix serve``: one asyncio process — sources in, the live pipeline, viewers out.

HTTP routes (aiohttp): ``/`` the viewer, ``/static/...`` its files (three.js from the npm
registry, copied into the package by ``scripts/build-viewer``), ``/ws`` the viewer feed,
``/ingest`` the WebSocket ingest endpoint, ``/health``, ``/metrics`` (JSON), ``/config`` and
``/room`` (the user's room file, if any). Sources: a simulated performer, a replayed recording
paced by its timestamps, UDP ingest and WebSocket ingest (formats in :mod:`.wire`).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import ipaddress
import json
import logging
import signal
import socket
import ssl
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlparse

from aiohttp import WSMsgType, web

from ..errors import RecordingError
from ..formats import read
from ..formats.body import body_json
from ..model.mapping import to_kinect_v2
from ..model.person import KnownBody
from ..model.recording import Recording
from ..scene.room import FloorOptions
from ..sinks import Sink
from ..sources import apaced, frames, simulated
from ..sources.ingest import UdpIngest, ingest_websocket, kernel_drops
from .hub import Client, Hub

if TYPE_CHECKING:
    from ..sources.camera import CameraSpec
    from ..sources.mediapipe_pose import PoseSettings

__all__ = ["ServeOptions", "make_app", "serve"]

log = logging.getLogger(__name__)
STATIC = Path(__file__).parent / "static"


#: new connections a second one peer (an IP address) may open; a browser opens a handful
PEER_CONNECTIONS_PER_S = 50


@dataclass
class ServeOptions:
    host: str = "127.0.0.1"
    port: int = 8765
    simulate: str | None = "walk-circle"
    replay: Path | None = None
    loop: bool = False
    listen_udp: tuple[str, int] | None = None
    method: str = "skelfix"
    room: Path | None = None
    https: bool = False
    cert_dir: Path | None = None
    record: Path | None = None
    seed: int = 0
    sinks: list[Sink] | None = None
    #: the floor set by hand (FloorEstimator's plane, height_m, tilt_deg)
    floor: FloorOptions | None = None
    #: VR outputs at this rate (Hz), predicted between camera frames; None: at camera frames
    vr_rate_hz: float | None = None
    #: origins (scheme://host[:port]) besides the page's own allowed on /ws and /ingest
    allow_origins: list[str] | None = None
    #: open connections at most (beyond: closed at once, counted)
    max_connections: int = 256
    #: a viewer may switch to any method spec (settings included), not only named methods
    allow_method_specs: bool = False
    #: network senders (host or host:port) whose floor and up hints are taken
    floor_from: list[str] | None = None
    #: new connections one peer may open a second (beyond: closed at once, counted)
    peer_connections_per_s: int = PEER_CONNECTIONS_PER_S
    #: a connection that has not sent a complete request head by then is closed (s)
    header_timeout_s: float = 10.0
    #: a live camera through MediaPipe (skelfix.sources.camera.CameraSpec) and its settings
    camera: CameraSpec | None = None
    pose: PoseSettings | None = None
    #: the headset calibration kept here between runs (one file per camera); None: not kept
    calibration: Path | None = None
    #: publish the room on NATS (serve --nats URL --room NAME)
    nats_url: str | None = None
    nats_room: str = "default"
    #: also record the room in JetStream: (max age s, max bytes); None: do not
    nats_record: tuple[float, int] | None = None
    #: a person known from an earlier session (serve --body): new bodies start from them
    body: KnownBody | None = None


async def _replay(hub: Hub, rec: Recording, loop: bool) -> None:
    """Play a recording's frames at their own pace (its timestamps), forever if ``loop``."""
    by_frame = frames(rec)
    async for f, t in apaced(rec.times, loop=loop):
        hub.submit(t, by_frame[f])


HUB = web.AppKey("hub", Hub)
OPTS = web.AppKey("opts", ServeOptions)
_LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1"}


def _host_allowed(hostname: str, opts: ServeOptions) -> bool:
    """The ``Host`` a browser sent names this machine: a loopback name, an IP address, this
    machine's own name, or an allowed origin's host — never another DNS name (rebinding)."""
    if hostname in _LOOPBACK_NAMES or hostname in (socket.gethostname(), opts.host):
        return True
    if any(urlparse(o).hostname == hostname for o in opts.allow_origins or []):
        return True
    try:
        ipaddress.ip_address(hostname)
    except ValueError:
        return False
    return opts.host not in _LOOPBACK_NAMES  # an address: only when listening beyond loopback


def _origin_allowed(origin: str, request: web.Request, opts: ServeOptions) -> bool:
    """Same origin as the page (scheme, host and port of this server), or allowed by hand."""
    if origin.rstrip("/") in {o.rstrip("/") for o in opts.allow_origins or []}:
        return True
    o = urlparse(origin)
    scheme = "https" if opts.https else "http"
    default = 443 if o.scheme == "https" else 80
    try:
        port = o.port or default
    except ValueError:  # a port out of range or not a number: no page of this server
        return False
    return o.scheme == scheme and f"{o.hostname}:{port}" == f"{_hostname(request.host)}:{opts.port}"


def _hostname(host_header: str) -> str:
    if host_header.startswith("["):
        return host_header[1:].split("]", 1)[0]
    return host_header.rsplit(":", 1)[0] if host_header.count(":") == 1 else host_header


@web.middleware
async def _guard(request: web.Request, handler: Any) -> web.StreamResponse:
    """No web page elsewhere can drive this service: ``Host`` must name this machine (DNS
    rebinding), and the WebSocket endpoints take only this page's origin (a foreign page's
    script would otherwise switch the method or feed frames)."""
    opts = request.app[OPTS]
    if not _host_allowed(_hostname(request.host), opts):
        request.app[HUB].drop("foreign_host", f"Host {request.host!r}")
        return web.Response(status=421, text="unexpected Host header\n")
    origin = request.headers.get("Origin")
    watched = request.path in ("/ws", "/ingest")
    if origin is not None and watched and not _origin_allowed(origin, request, opts):
        request.app[HUB].drop("foreign_origin", f"Origin {origin!r} on {request.path}")
        return web.Response(
            status=403, text="a page from another origin may not use this (--allow-origin)\n"
        )
    response: web.StreamResponse = await handler(request)
    return response


def _room_url(opts: ServeOptions) -> str | None:
    return f"/room{opts.room.suffix.lower()}" if opts.room else None


class _Guarded(asyncio.Protocol):
    """One connection: counted, closed when over the cap or slow to send its request head,
    everything else passed to aiohttp's protocol."""

    def __init__(self, guard: ConnectionGuard, inner: asyncio.Protocol) -> None:
        self.guard, self.inner = guard, inner
        self.head = b""
        self.timer: asyncio.TimerHandle | None = None
        self.transport: asyncio.BaseTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport
        g = self.guard
        g.active += 1
        if g.active > g.cap:
            g.count("over_cap")
            transport.close()
            return
        peer = transport.get_extra_info("peername")
        if peer and not g.admit(str(peer[0]), time.monotonic()):
            g.count("peer_rate")
            transport.close()
            return
        self.timer = asyncio.get_running_loop().call_later(g.timeout_s, self._slow)
        self.inner.connection_made(transport)

    def _slow(self) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.guard.count("slow_header")
            self.transport.close()

    def data_received(self, data: bytes) -> None:
        if self.timer is not None:
            self.head = (self.head + data)[-4096:]
            if b"\r\n\r\n" in self.head:  # a complete request head: no more watching
                self.timer.cancel()
                self.timer = None
        self.inner.data_received(data)

    def eof_received(self) -> bool | None:
        return self.inner.eof_received()

    def pause_writing(self) -> None:
        self.inner.pause_writing()

    def resume_writing(self) -> None:
        self.inner.resume_writing()

    def connection_lost(self, exc: Exception | None) -> None:
        self.guard.active -= 1
        if self.timer is not None:
            self.timer.cancel()
        with contextlib.suppress(Exception):  # the inner protocol never started when refused
            self.inner.connection_lost(exc)


class _RateLimited(logging.Filter):
    """At most 5 records a minute pass (with their traceback); then one a minute says how many
    were held back."""

    def __init__(self) -> None:
        super().__init__()
        self.window, self.passed, self.held = 0.0, 0, 0

    def filter(self, record: logging.LogRecord) -> bool:
        now = time.monotonic()
        if now - self.window >= 60.0:
            if self.held:
                record.msg = f"{record.msg} [{self.held} similar records held back]"
            self.window, self.passed, self.held = now, 0, 0
        if self.passed < 5:
            self.passed += 1
            return True
        self.held += 1
        return False


class ConnectionGuard:
    """The listening socket's protocol factory: at most ``cap`` open connections, and a head
    within ``timeout_s`` — half-open or slow clients cannot starve the descriptors."""

    def __init__(self, inner: Any, cap: int, timeout_s: float,
                 per_peer_per_s: int = PEER_CONNECTIONS_PER_S) -> None:  # fmt: skip
        self.inner, self.cap, self.timeout_s = inner, cap, timeout_s
        self.per_peer_per_s = per_peer_per_s
        self.active = 0
        self.closed = {"over_cap": 0, "slow_header": 0, "peer_rate": 0}
        #: each peer's connection times over the last second (peers idle for longer let go)
        self.recent: dict[str, collections.deque[float]] = {}

    def admit(self, host: str, now: float) -> bool:
        """Whether ``host`` may open another connection: at most :attr:`per_peer_per_s` a
        second each, so that one client reopening half-open connections cannot keep the
        service from everyone else (the cap alone is global)."""
        times = self.recent.setdefault(host, collections.deque())
        while times and now - times[0] > 1.0:
            times.popleft()
        if len(self.recent) > 4096:  # many peers: forget the idle ones
            for h in [h for h, q in self.recent.items() if not q or now - q[-1] > 1.0]:
                del self.recent[h]
            times = self.recent.setdefault(host, times)
        if len(times) >= self.per_peer_per_s:
            return False
        times.append(now)
        return True

    def count(self, why: str) -> None:
        self.closed[why] += 1
        n = sum(self.closed.values())
        if n <= 5 or n % 100 == 0:
            log.warning("closed a connection (%s) [%d so far]", why.replace("_", " "), n)

    def __call__(self) -> asyncio.Protocol:
        return _Guarded(self, self.inner())


async def _tick_sinks(hub: Hub, rate_hz: float) -> None:
    """The VR outputs at ``rate_hz``, on a schedule that does not drift."""
    period = 1.0 / rate_hz
    next_at = time.monotonic()
    while True:
        next_at += period
        await asyncio.sleep(max(0.0, next_at - time.monotonic()))
        hub.tick_sinks()


async def _index(_: web.Request) -> web.StreamResponse:
    return web.FileResponse(STATIC / "index.html")


async def _favicon(_: web.Request) -> web.Response:
    return web.Response(status=204)


async def _health(request: web.Request) -> web.Response:
    """``ok``; ``failing`` (HTTP 503) while every frame for the last 2 s raised; ``degraded``
    (503, with the ``reason``) while frames arrive and no finite joint has come out for 1 s."""
    hub = request.app[HUB]
    now = time.monotonic()
    failing = hub.failing_since is not None and now - hub.failing_since > 2.0
    reason = None if failing else hub.degraded(now)
    status = "failing" if failing else "degraded" if reason else "ok"
    body: dict[str, Any] = {"status": status, "errors": hub.errors,
                            "uptime_s": round(now - hub.started, 1)}  # fmt: skip
    if reason:
        body["reason"] = reason
    return web.json_response(body, status=200 if status == "ok" else 503)


async def _metrics(request: web.Request) -> web.Response:
    return web.json_response(request.app[HUB].metrics())


async def _config(request: web.Request) -> web.Response:
    return web.json_response(request.app[HUB].config(_room_url(request.app[OPTS])))


async def _body(request: web.Request) -> web.Response:
    """``GET /body[?id=ID]``: a live body's bone lengths as a body file (``serve --body``,
    ``clean --body``); ID a source's body id or the viewer's number, default the body most
    measured. 404 with the reason when there is none or too little of it was seen."""
    wanted = request.query.get("id")
    try:
        known = request.app[HUB].known_body(wanted[:64] if wanted else None)
    except RecordingError as e:
        return web.json_response({"error": str(e)}, status=404)
    return web.json_response(
        body_json(known), headers={"Content-Disposition": 'attachment; filename="body.json"'}
    )


async def _room(request: web.Request) -> web.StreamResponse:
    room = request.app[OPTS].room
    if room is None:
        raise web.HTTPNotFound(text="no room file: start with --room FILE")
    return web.FileResponse(room)


async def _feed(ws: web.WebSocketResponse, hub: Hub, client: Client) -> None:
    """Send the client the newest frame whenever there is one, and stats once a second."""
    last_stats = 0.0
    while not ws.closed:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(1.0):
                await client.wake.wait()
        item = client.take()
        if item is not None:
            payload, arrived = item
            if isinstance(payload, bytes):
                await ws.send_bytes(payload)
            else:
                await ws.send_str(payload)
            hub.sent(client, len(payload), arrived)
        if time.monotonic() - last_stats >= 1.0:
            last_stats = time.monotonic()
            await ws.send_str(hub.stats_json())


async def _answer(ws: web.WebSocketResponse, pending: Awaitable[None]) -> None:
    """Await a command's work; its ``ValueError``/``TypeError`` back to the viewer."""
    try:
        await pending
    except (ValueError, TypeError) as e:
        with contextlib.suppress(ConnectionError, RuntimeError):
            await ws.send_str(json.dumps({"type": "error", "message": str(e)}))


async def viewer_session(
    request: web.Request, feed: Any, clients: set[Client], config: dict[str, Any],
    command: Callable[[str], Awaitable[None] | None], fmt: str = "binary",
    binary: Callable[[bytes, float], None] | None = None,
) -> web.WebSocketResponse:  # fmt: skip
    """One viewer's WebSocket (``serve``'s and a relay's): ``config`` on connect, then the
    newest frame of ``feed`` (its ``sent``/``stats_json``) as it comes; each text message goes
    to ``command`` (awaited when it returns an awaitable: a method's trial), whose
    ``ValueError``/``TypeError`` is sent back as an error message; each
    binary one to ``binary`` with its arrival (``time.perf_counter``), if given."""
    # No per-message deflate: frames are compact already, and compressing each one for each
    # client was the live path's largest cost and the source of its latency tail.
    ws = web.WebSocketResponse(heartbeat=20, max_msg_size=1 << 16, compress=False)
    await ws.prepare(request)
    client = Client(fmt)
    clients.add(client)
    await ws.send_str(json.dumps(config))
    task = asyncio.create_task(_feed(ws, feed, client))
    trials: set[asyncio.Task[None]] = set()
    try:
        async for msg in ws:
            if msg.type == WSMsgType.BINARY and binary is not None:
                binary(msg.data, time.perf_counter())
                continue
            if msg.type != WSMsgType.TEXT:
                continue
            try:
                pending = command(msg.data)
                if pending is not None:  # a method's trial: this viewer's messages go on
                    trials.add(asyncio.create_task(_answer(ws, pending)))
                    trials = {t for t in trials if not t.done()}
            except (ValueError, TypeError) as e:
                await ws.send_str(json.dumps({"type": "error", "message": str(e)}))
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, ConnectionError):
            await task
        clients.discard(client)
    return ws


async def _viewer_ws(request: web.Request) -> web.WebSocketResponse:
    """``/ws``: config on connect, then frames (:mod:`.wire`); takes ``{"type": "method"}``."""
    hub = request.app[HUB]

    def command(text: str) -> Awaitable[None] | None:
        cmd = json.loads(text)
        if isinstance(cmd, dict) and cmd.get("type") == "method":
            return hub.switch_method(str(cmd.get("name")), from_viewer=True)
        elif isinstance(cmd, dict) and cmd.get("type") == "calibration":
            hub.calibration_command(cmd)
        return None

    fmt = "json" if request.query.get("format") == "json" else "binary"
    config = hub.config(_room_url(request.app[OPTS]))
    return await viewer_session(request, hub, hub.clients, config, command, fmt, hub.headset)


async def _ingest_ws(request: web.Request) -> web.WebSocketResponse:
    return await ingest_websocket(request, request.app[HUB])


async def _publish_stats(hub: Hub, publisher: Any) -> None:
    while True:
        await asyncio.sleep(1.0)
        publisher.offer("stats", hub.stats_json().encode())
        publisher.note_config()  # a method switched from a viewer reaches the recording


def _start_camera(hub: Hub, spec: CameraSpec, pose: PoseSettings | None) -> Any:
    """The live camera's threads; each pose-estimated frame is handed to the hub on the
    event loop."""
    from ..sources.camera import CameraFrame, CameraRunner
    from ..sources.mediapipe_pose import PoseSettings

    loop = asyncio.get_running_loop()
    name = spec.name

    def take(f: CameraFrame) -> None:
        hub.submit(f.t, f.bodies(), source=name, captured=f.captured)

    def deliver(f: CameraFrame) -> None:
        if not loop.is_closed():
            loop.call_soon_threadsafe(take, f)

    runner = CameraRunner(spec, pose or PoseSettings(), deliver, loop=True)
    hub.cameras[name] = runner.stats
    return runner.start()


async def _forget(hub: Hub, every_s: float = 1.0) -> None:
    """Sources and bodies not seen for a while are forgotten on a timer, not only when a frame
    arrives: a flood of made-up ids that stops leaves nothing held."""
    while True:
        await asyncio.sleep(every_s)
        hub.forget_idle(time.monotonic())


async def _sources(app: web.Application) -> AsyncIterator[None]:
    """The sources run for as long as the app: a replay or the simulator, and UDP ingest."""
    hub, opts = app[HUB], app[OPTS]
    tasks = []
    if opts.replay is not None:
        rec = to_kinect_v2(read(opts.replay))
        tasks.append(asyncio.create_task(_replay(hub, rec, opts.loop)))
    elif opts.simulate:
        rec = await asyncio.to_thread(simulated, opts.simulate, opts.seed)
        tasks.append(asyncio.create_task(_replay(hub, rec, True)))
    camera = _start_camera(hub, opts.camera, opts.pose) if opts.camera is not None else None
    if opts.nats_url:
        from .nats_link import NatsPublisher

        publisher = NatsPublisher(opts.nats_url, opts.nats_room, lambda: hub.config(None),
                                  opts.nats_record)  # fmt: skip
        await publisher.start()
        hub.publishers.append(publisher)
        tasks.append(asyncio.create_task(_publish_stats(hub, publisher)))
    if opts.vr_rate_hz and hub.sinks:
        hub.sink_rate_hz = opts.vr_rate_hz
        tasks.append(asyncio.create_task(_tick_sinks(hub, opts.vr_rate_hz)))
    tasks.append(asyncio.create_task(_forget(hub)))
    transport = None
    if opts.listen_udp:
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: UdpIngest(hub), local_addr=opts.listen_udp
        )
        sock = transport.get_extra_info("socket")
        hub.udp_drops = lambda: kernel_drops(sock)
    yield
    if camera is not None:
        await asyncio.to_thread(camera.stop)
    for p in hub.publishers:
        await p.close()
    for t in tasks:
        t.cancel()
    if transport is not None:
        transport.close()
    if hub.recorder:
        hub.recorder.close()


def make_app(opts: ServeOptions) -> web.Application:
    """The service: sources → hub (pipeline, room frame, encoding, sinks) → viewers."""
    hub = Hub(method=opts.method, record=opts.record,
              floor_options=FloorOptions(**(opts.floor or {})), known=opts.body)  # fmt: skip
    hub.sinks = list(opts.sinks or [])
    hub.allow_method_specs = opts.allow_method_specs
    hub.floor_from = set(opts.floor_from or [])
    if opts.calibration is not None:
        hub.restore_calibration(opts.calibration)
    app = web.Application(client_max_size=1 << 20, middlewares=[_guard])
    app[HUB] = hub
    app[OPTS] = opts
    routes = {"/": _index, "/favicon.ico": _favicon, "/health": _health, "/metrics": _metrics,
              "/config": _config, "/ws": _viewer_ws, "/ingest": _ingest_ws,
              "/body": _body}  # fmt: skip
    for path, handler in routes.items():
        app.router.add_get(path, handler)
    room_url = _room_url(opts)
    if room_url:
        app.router.add_get(room_url, _room)
    app.router.add_static("/static", STATIC)
    app.cleanup_ctx.append(_sources)
    return app


def _ssl_context(opts: ServeOptions) -> ssl.SSLContext:
    from .tls import ensure_certificate

    lan = [a for a in _addresses(opts.host) if not a.startswith("<")]
    cert, key, fingerprint = ensure_certificate(
        opts.cert_dir or Path.home() / ".skelfix", opts.host, lan
    )
    log.info("HTTPS certificate %s (SHA-256 %s); accept it once in the headset", cert, fingerprint)
    ctx = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    ctx.load_cert_chain(cert, key)
    return ctx


def _addresses(host: str) -> list[str]:
    """The addresses a browser elsewhere can open when listening on ``host``."""
    if host not in ("0.0.0.0", "::", ""):
        return [host]
    found = set()
    with contextlib.suppress(OSError):
        for a in socket.gethostbyname_ex(socket.gethostname())[2]:
            if not a.startswith("127."):
                found.add(a)
    return sorted(found) or ["<this machine's address>"]


def serve(opts: ServeOptions) -> None:
    """Run the service until Ctrl+C: bound first, so that a port in use is one line."""
    if opts.host not in ("127.0.0.1", "localhost", "::1"):
        log.warning(
            "listening on %s: anyone on that network can connect and send frames", opts.host
        )
    if opts.listen_udp and opts.listen_udp[0] not in ("127.0.0.1", "localhost", "::1"):
        log.warning("UDP ingest on %s: anyone on that network can send frames", opts.listen_udp[0])
    from ..methods import COMPILED

    if not COMPILED:
        log.warning(
            "SKELFIX_NO_JIT is set: the methods run interpreted (milliseconds per body and "
            "frame instead of microseconds)"
        )
    # aiohttp logs each malformed request with a traceback: a flood must not flood the log.
    logging.getLogger("aiohttp.server").addFilter(_RateLimited())
    app = make_app(opts)
    ssl_context = _ssl_context(opts) if opts.https else None
    asyncio.run(_run(app, opts, ssl_context))


async def _run(
    app: web.Application, opts: ServeOptions, ssl_context: ssl.SSLContext | None
) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError):  # not on every platform
            loop.add_signal_handler(sig, stop.set)
    runner = web.AppRunner(app)
    await runner.setup()
    server: asyncio.base_events.Server | None = None
    try:
        assert runner.server is not None  # set up above
        guard = ConnectionGuard(runner.server, opts.max_connections, opts.header_timeout_s,
                                opts.peer_connections_per_s)  # fmt: skip
        app[HUB].connections = guard
        try:
            server = await loop.create_server(
                guard, opts.host, opts.port, ssl=ssl_context, reuse_address=True
            )
        except OSError as e:
            raise OSError(f"cannot listen on {opts.host}:{opts.port}: {e.strerror or e}") from None
        scheme = "https" if opts.https else "http"
        urls = ", ".join(f"{scheme}://{a}:{opts.port}/" for a in _addresses(opts.host))
        log.info("serving %s (Ctrl+C stops)", urls)
        await stop.wait()  # SIGINT or SIGTERM: stop cleanly (recordings closed, sockets freed)
        log.info("stopping")
    finally:
        if server is not None:
            server.close()
        await runner.cleanup()
