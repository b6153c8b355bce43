"""The live service's core: frames in, the live pipeline per body, the newest frame out.

Sources call :meth:`Hub.submit` once per camera frame. The hub cleans it with the current
method, places it in the room frame, encodes it once (binary, and JSON only if a client asked
for it) and offers it to every client. A client holds one slot: a slow client gets the newest
frame, never a backlog. Counters and latencies are kept for ``/metrics``.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import FormatError, MethodError, RecordingError
from ..formats import write_atomically
from ..methods import live_method_names, named_live_methods, parse_method
from ..model.person import KnownBody
from ..model.skeleton import KINECT_V2
from ..pipeline import BodyFrame, LivePipeline
from ..scene.calibration import HeadsetCalibration
from ..scene.room import FloorEstimator, FloorOptions
from ..sinks import Sink
from ..sinks.recorder import Recorder
from ..sources.ingest_schema import DROP_REASONS
from .feed import DETAIL_EVERY, ViewBody, decode_headset, encode_frame, frame_json, schema
from .stats import p50_p99, percentile, rate_hz

__all__ = ["Client", "Hub"]

log = logging.getLogger(__name__)

#: the joint the headset calibration pairs with the headset
_HEAD = KINECT_V2.index("Head")


def _warm(method: str) -> None:
    """Check ``method`` and run one throw-away frame and one render-time sample through it, so
    that compiled code is loaded before the first real frame and the first VR tick (the first
    call of a numba kernel costs a few hundred ms, which in the event loop would stall every
    output). A bad spec raises here, before anything is kept."""
    scratch = LivePipeline(method, KINECT_V2)
    pos = np.tile(np.linspace(0.0, 1.0, KINECT_V2.n_joints)[:, None], (1, 3)) + np.array(
        [0.0, 0.0, 2.0]
    )
    scratch.process(0.0, {"warm": BodyFrame(pos, np.full(KINECT_V2.n_joints, 2, np.int8))})
    scratch.sample(0.01)


#: the frames a method is tried on before it takes over (about two seconds at 30 Hz)
TRIAL_FRAMES = 60
#: seconds a method's trial may take over them, in a worker thread
TRIAL_BUDGET_S = 2.0


def _trial(spec: str, frames: list[tuple[str, float, dict[str, BodyFrame]]]) -> str | None:
    """What is wrong with ``spec`` on ``frames`` (source, time, bodies), or ``None``: it raised,
    or gave no finite joint where the frames had some."""
    try:
        pipelines: dict[str, LivePipeline] = {}
        finite_in = finite_out = 0
        for source, t, bodies in frames:
            pipe = pipelines.setdefault(source, LivePipeline(spec, KINECT_V2))
            if pipe.last_t is not None and t < pipe.last_t:
                pipe = pipelines[source] = LivePipeline(spec, KINECT_V2)
            with np.errstate(all="ignore"):
                out = pipe.process(t, bodies)
            finite_in += sum(bool(np.isfinite(b.positions).any()) for b in bodies.values())
            finite_out += sum(bool(np.isfinite(b.positions).all(axis=-1).any())
                              for b in out.values())  # fmt: skip
    except (ArithmeticError, ValueError, MethodError) as e:
        return f"it failed on the last frames ({type(e).__name__}: {str(e)[:120]})"
    if finite_in and not finite_out:
        return f"it gave no finite joint in {finite_in} body-frames of the last frames"
    return None


class Client:
    """One viewer connection: the newest frame waits in ``slot`` until the sender takes it."""

    def __init__(self, fmt: str) -> None:
        self.fmt = fmt
        self.slot: tuple[bytes | str, float] | None = None
        self.wake = asyncio.Event()
        self.sent = 0
        self.skipped = 0

    def offer(self, payload: bytes | str, arrived: float) -> None:
        if self.slot is not None:
            self.skipped += 1  # the previous frame was never sent: replaced, not queued
        self.slot = (payload, arrived)
        self.wake.set()

    def take(self) -> tuple[bytes | str, float] | None:
        item, self.slot = self.slot, None
        self.wake.clear()
        return item


#: a body's time may run ahead of the wall clock by at most this (s) between two frames
MAX_TIME_LEAD_S = 5.0
#: after this many frames in a row refused as a jump, a source's new clock is taken
RESYNC_AFTER = 30
#: a body silent this long (s) may start over on a new clock
RESTART_AFTER_S = 2.0
#: sources and bodies not seen this long (s) are forgotten
FORGET_AFTER_S = 10.0
#: at most this many sources at once (each its own clock and state)
MAX_SOURCES = 32


#: sources whose drops are counted by name (beyond: under "(others)")
MAX_DROP_NAMES = 64


@dataclass
class _Source:
    pipeline: LivePipeline
    last_t: float | None = None
    last_mono: float = 0.0
    frames: int = 0
    times: deque[float] = field(default_factory=lambda: deque(maxlen=90))


@dataclass
class Hub:
    method: str = "skelfix"
    record: Path | None = None
    #: the floor set by hand: FloorEstimator's plane, height_m, tilt_deg
    floor_options: FloorOptions = field(default_factory=lambda: FloorOptions())
    started: float = field(default_factory=time.monotonic)
    #: a person known from an earlier session (``serve --body``): new bodies start from their
    #: lengths (with the skelfix method; any other has none to start from)
    known: KnownBody | None = None

    def __post_init__(self) -> None:
        parse_method(self.method)
        _warm(self.method)
        if self.known is not None:
            self._pipeline(self.method)  # a method that cannot start from it: said now
        #: per source (a replay, a bridge's address): its own clock and clean-up state, so that
        #: one sender on another clock, or a spoofed time, touches nothing of the others'
        self.sources: dict[str, _Source] = {}
        self.clients: set[Client] = set()
        self.floor = FloorEstimator(**self.floor_options)
        self.numbers: dict[tuple[str, str], int] = {}
        self.next_number = 0
        self.detail_due: dict[tuple[str, str], int] = {}
        self.last_source = "local"
        #: datagrams the kernel dropped on the UDP ingest socket (set by the app)
        self.udp_drops: Any = None
        #: the connection guard (set by the app): open connections and those closed
        self.connections: Any = None
        self._pruned = 0.0
        self.failing_since: float | None = None
        #: when a frame with bodies last arrived, and when the output last had a finite joint
        #: (monotonic s): /health is degraded while bodies arrive and none comes out
        self.last_bodies_in: float | None = None
        self.last_finite_out: float | None = None
        self._stats_text, self._stats_made = "", -1.0
        self.seq = 0
        self.frames_in = 0
        self.frames_out = 0
        self.bytes_out = 0
        self.drops: dict[str, int] = dict.fromkeys(DROP_REASONS, 0)
        #: dropped messages per source (bounded: MAX_DROP_NAMES names)
        self.source_drops: dict[str, int] = {}
        self.errors = 0
        self.last_ingest_t: dict[tuple[str, str], tuple[float, float]] = {}
        self.jumps: dict[tuple[str, str], int] = {}
        self.stage_ms: dict[str, deque[float]] = {
            k: deque(maxlen=600) for k in ("pipeline", "encode", "calibration")
        }
        self.latency_ms: deque[float] = deque(maxlen=5000)
        self.in_times: deque[float] = deque(maxlen=120)
        self.out_times: deque[float] = deque(maxlen=120)
        self.recorder = Recorder(self.record) if self.record else None
        self.bodies_seen = 0
        #: the last frames that came, a method's trial before it takes over (switch_method)
        self.recent: deque[tuple[str, float, dict[str, BodyFrame]]] = deque(maxlen=TRIAL_FRAMES)
        #: bodies a source's pipeline let go to make room (LivePipeline.max_bodies)
        self.bodies_evicted = 0
        #: local cameras by source name: their CameraStats (rate, drops, latency)
        self.cameras: dict[str, Any] = {}
        #: NATS publishers (serve --nats): every frame's binary message, offered
        self.publishers: list[Any] = []
        self.sinks: list[Sink] = []  # VR outputs: .send(t, room-frame joints) for one body
        #: a viewer may set any method spec (serve --allow-method-specs), not only named ones
        self.allow_method_specs = False
        #: the network senders (host, or host:port) whose floor and up hints are taken
        #: (serve --floor-from); the others' are refused and counted in ``hints_refused``
        self.floor_from: set[str] = set()
        self.hints_refused = 0
        #: VR outputs at their own rate (Hz; None: at the camera's frames)
        self.sink_rate_hz: float | None = None
        #: the room in the headset's space (viewers in XR send the headset's pose)
        self.calibration = HeadsetCalibration()
        #: where the calibration is kept between runs (serve --calibration FILE); None: not kept
        self.calibration_file: Path | None = None
        self.headset_poses = 0

    # -- input ---------------------------------------------------------------------------
    def restore_calibration(self, path: Path) -> None:
        """Keep the calibration in ``path``: the one saved there is used now (if any), and each
        new lock is written there (whole or not at all)."""
        self.calibration_file = path
        if path.exists():
            self.calibration.restore(path)

    def headset(self, data: bytes, arrived: float) -> None:
        """A viewer's headset-pose message (:func:`~skelfix.server.feed.decode_headset`): to
        the calibration; a malformed one dropped and counted."""
        try:
            pose = decode_headset(data)
        except FormatError as e:
            self.drop("headset_malformed", str(e), "viewer")
            return
        self.headset_poses += 1
        head = pose.devices.get("headset")
        if head is not None:
            self.calibration.add_headset(pose.t, head[0], head[1], arrived)

    def calibration_command(self, cmd: dict[str, Any]) -> None:
        """``{"type": "calibration", "action": "reset" | "nudge" | "clear", ...}`` from a
        viewer; ``ValueError`` for one that makes no sense (sent back to it)."""
        action = cmd.get("action")
        now = time.perf_counter()
        if action == "reset":
            self.calibration.reset(now)
        elif action == "clear":
            self.calibration = HeadsetCalibration(self.calibration.options)
        elif action == "nudge":
            yaw = cmd.get("yaw_deg", 0.0)
            move = cmd.get("move", [0.0, 0.0, 0.0])
            ok = isinstance(yaw, int | float) and isinstance(move, list) and len(move) == 3
            ok = ok and all(isinstance(v, int | float) for v in move)
            if not ok or not (abs(yaw) <= 45 and all(abs(v) <= 1 for v in move)):
                raise ValueError(
                    "a nudge is yaw_deg (at most 45) and move [x, y, z] (m, at most 1 each)"
                )
            self.calibration.nudge(float(yaw), (float(move[0]), float(move[1]), float(move[2])))
        else:
            raise ValueError(f"calibration action {action!r}: reset, nudge or clear")

    def _calibrate(self, arrived: float, view: list[ViewBody]) -> None:
        """This frame's head joints (room frame) to the calibration; a new lock saved."""
        if not self.headset_poses:
            return  # no headset has spoken: nothing to pair
        try:
            locks = self.calibration.locks
            heads = {str(v.number): v.cleaned[_HEAD] for v in view}
            t0 = time.perf_counter()
            self.calibration.add_heads(arrived, heads)
            self.stage_ms["calibration"].append((time.perf_counter() - t0) * 1000)
            if self.calibration.locks > locks and self.calibration_file is not None:
                write_atomically(self.calibration_file, self.calibration.saved())
        except Exception:  # the calibration must not take the service down; logged, counted
            self.errors += 1
            log.exception("the headset calibration failed")

    def room_to_output(self, room: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Room-frame joints where the VR outputs want them: in the headset's space once the
        calibration is locked, else as they are."""
        xf = self.calibration.transform
        if self.calibration.state != "locked" or xf is None:
            return room
        return xf.apply(room)

    def _sink_body(self, numbers: list[int]) -> int:
        """Which body the VR outputs follow: the wearer once locked, else the first."""
        fit = self.calibration.fit
        locked = self.calibration.state == "locked" and fit is not None and fit.body.isdigit()
        if locked and fit is not None and int(fit.body) in numbers:
            return int(fit.body)
        return min(numbers)

    def drop(self, reason: str, detail: str = "", source: str | None = None) -> None:
        self.drops[reason] = self.drops.get(reason, 0) + 1
        if source is not None:
            if source not in self.source_drops and len(self.source_drops) >= MAX_DROP_NAMES:
                source = "(others)"
            self.source_drops[source] = self.source_drops.get(source, 0) + 1
        total = sum(self.drops.values())
        if total <= 10 or total % 100 == 0:
            log.warning(
                "dropped an ingest message (%s) %s [%d dropped so far]", reason, detail, total
            )

    def check_time(self, t: float, bodies: dict[str, Any], source: str = "local") -> bool:
        """Ingest: per source and body, time must move forward, and not further than the wall
        clock did since that body's last frame (plus :data:`MAX_TIME_LEAD_S`); otherwise the
        frame is dropped. A body silent for :data:`RESTART_AFTER_S` may start over (a bridge
        restarted on a new clock)."""
        now = time.monotonic()
        for bid in bodies:
            last = self.last_ingest_t.get((source, bid))
            if last is None or now - last[1] > RESTART_AFTER_S:
                continue
            if t <= last[0]:
                self.drop("time_backwards", f"body {bid} from {source}: {t} after {last[0]}",
                          source)  # fmt: skip
                return False
            if t - last[0] > (now - last[1]) + MAX_TIME_LEAD_S:
                refused = self.jumps.get((source, bid), 0) + 1
                self.jumps[(source, bid)] = refused
                if refused < RESYNC_AFTER:  # a clock that stays jumped is taken, in time
                    self.drop("time_jump", f"body {bid} from {source}: {t} after {last[0]}",
                              source)  # fmt: skip
                    return False
        for bid in bodies:
            self.last_ingest_t[(source, bid)] = (t, now)
            self.jumps.pop((source, bid), None)
        return True

    def _may_choose(self, spec: str, from_viewer: bool) -> None:
        """A viewer may choose only the registry's named live methods and their presets
        (``NAME`` or ``NAME:PRESET``) unless the service was started with
        ``allow_method_specs``: a spec's settings are any number a stranger on the page types."""
        if from_viewer and not self.allow_method_specs and spec not in named_live_methods():
            named = ", ".join(named_live_methods())
            raise MethodError(f"a viewer may choose one of {named}; got {spec[:80]!r} (serve "
                              "--allow-method-specs takes any spec)")  # fmt: skip

    async def switch_method(self, spec: str, *, from_viewer: bool = False) -> None:
        """:meth:`set_method` after a trial: the method is run over the last frames that came
        (:data:`TRIAL_FRAMES`, every source) in a worker thread, off the event loop, within
        :data:`TRIAL_BUDGET_S`; one that takes longer, raises, or gives no finite joint where
        the frames had some is refused and the method in use is kept."""
        self._may_choose(spec, from_viewer)
        parse_method(spec)  # a bad spec: its own message
        frames = list(self.recent)
        # Loaded (or, after an upgrade, compiled) first and outside the budget: the budget is
        # for the method's work on the frames, not for the compiler's.
        await asyncio.to_thread(_warm, spec)
        try:
            verdict = await asyncio.wait_for(asyncio.to_thread(_trial, spec, frames),
                                             TRIAL_BUDGET_S)  # fmt: skip
        except TimeoutError:
            verdict = (f"it took more than {TRIAL_BUDGET_S:g} s over the last {len(frames)} "
                       "frames")  # fmt: skip
        if verdict is not None:
            raise MethodError(f"method {spec[:80]} refused: {verdict}; {self.method} kept")
        self.set_method(spec)

    def set_method(self, spec: str, *, from_viewer: bool = False) -> None:
        """Switch the live method; a bad spec raises and changes nothing (a viewer's choice:
        :meth:`switch_method`, which tries it first)."""
        self._may_choose(spec, from_viewer)
        _warm(spec)  # checked before it is kept
        self.method = spec
        for src in self.sources.values():
            src.pipeline = self._pipeline(spec)
        log.info("method now %s", spec)

    def _pipeline(self, spec: str) -> LivePipeline:
        """A source's live clean-up with ``spec``, its new bodies started from the known
        person where the method can (``skelfix``; the others start every body afresh)."""
        knows = self.known is not None and parse_method(spec)[0].name == "skelfix"
        return LivePipeline(spec, KINECT_V2, body=self.known if knows else None)

    def known_body(self, body_id: str | None) -> KnownBody:
        """What the live method has learned of a body's bones (``/body``): the body
        ``body_id`` (a source's id or the viewer's number), else the one most measured."""
        found = []
        for name, src in self.sources.items():
            for bid, live in src.pipeline.bodies.items():
                number = self.numbers.get((name, bid))
                if body_id is None or body_id in (bid, str(number)):
                    n = getattr(live.stage, "len_n", None)
                    found.append((0.0 if n is None else float(np.sum(n)), bid, src.pipeline))
        if not found:
            which = f"no live body {body_id!r}" if body_id else "nobody is in view"
            raise RecordingError(f"{which}: the lengths come from a body being tracked")
        _, bid, pipeline = max(found, key=lambda f: f[0])
        return pipeline.known_body(bid)

    @property
    def bodies_tracked(self) -> int:
        return sum(len(s.pipeline.bodies) for s in self.sources.values())

    def _hints_from(self, source: str) -> bool:
        """Whether ``source`` (``"udp HOST:PORT"``, ``"ws HOST:PORT"``, a camera's name) may set
        the floor and up: a camera of this service, or a host named in ``floor_from``."""
        if not source.startswith(("udp ", "ws ")):
            return True  # a local source: the service's own camera, replay or simulator
        address = source.split(" ", 1)[1]
        host = address.rsplit(":", 1)[0].strip("[]")
        return host in self.floor_from or address in self.floor_from

    def degraded(self, now: float, after_s: float = 1.0) -> str | None:
        """Why the output is unusable, or None: bodies have arrived within ``after_s`` but no
        finite joint has come out for longer than that."""
        if self.last_bodies_in is None or now - self.last_bodies_in > after_s:
            return None
        since = self.last_finite_out if self.last_finite_out is not None else self.started
        if now - since <= after_s:
            return None
        return (f"no finite joint in the output for {now - since:.1f} s while frames arrive "
                f"(method {self.method})")  # fmt: skip

    def forget_idle(self, now: float) -> None:
        """:meth:`_prune`, and every source's bodies not seen for its pipeline's drop time."""
        self._prune(now)
        for src in self.sources.values():
            src.pipeline.forget_stale(now - src.last_mono)

    def _prune(self, now: float) -> None:
        """Forget sources and bodies not seen for :data:`FORGET_AFTER_S` (memory stays bounded
        however many ids a sender makes up)."""
        for name in [n for n, s in self.sources.items() if now - s.last_mono > FORGET_AFTER_S]:
            del self.sources[name]
        live = {(n, b) for n, s in self.sources.items() for b in s.pipeline.bodies}
        for key in [k for k in self.numbers if k not in live]:
            del self.numbers[key]
            self.detail_due.pop(key, None)
        for key in [k for k, v in self.last_ingest_t.items() if now - v[1] > FORGET_AFTER_S]:
            del self.last_ingest_t[key]
            self.jumps.pop(key, None)

    def submit(
        self,
        t: float,
        bodies: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]],
        floor: tuple[float, float, float, float] | None = None,
        source: str = "local",
        *,
        up: tuple[float, float, float] | None = None,
        captured: float | None = None,
    ) -> None:
        """One camera frame of ``source``, camera space; never raises on content (counts an
        error instead). ``floor``: the camera's own floor plane, ``up``: its gravity (up)
        direction, when the source gives them; ``captured``: ``time.monotonic()`` when a
        local camera grabbed the frame (for its capture→clean latency)."""
        arrived = time.perf_counter()
        try:
            if (floor is not None or up is not None) and not self._hints_from(source):
                self.hints_refused += 1  # any sender could roll the room for everyone
            elif floor is not None:
                self.floor.set_plane(floor, "the camera's own")
            elif up is not None:
                self.floor.set_up(up, "the camera's gravity sensor")
            self._submit(t, bodies, arrived, source)
            self.failing_since = None
            camera = self.cameras.get(source)
            if camera is not None and captured is not None:
                camera.latency_ms.append((time.monotonic() - captured) * 1000)
        except Exception:  # a bug must not take the service down; it is logged and counted
            self.errors += 1
            self.failing_since = self.failing_since or time.monotonic()
            if self.errors <= 10 or self.errors % 100 == 0:
                log.exception("frame at t=%s could not be processed [%d so far]", t, self.errors)

    def _submit(
        self,
        t: float,
        bodies: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]],
        arrived: float,
        source: str = "local",
    ) -> None:
        now = time.monotonic()
        src = self.sources.get(source)
        if src is None:
            if len(self.sources) >= MAX_SOURCES:
                self._prune(now)
            if len(self.sources) >= MAX_SOURCES:
                self.drop("too_many_sources", f"{source}: {len(self.sources)} already", source)
                return
            src = self.sources[source] = _Source(self._pipeline(self.method))
        if src.last_t is not None and t < src.last_t:
            # The source restarted (a replay looping): its clean-up starts afresh.
            src.pipeline = self._pipeline(self.method)
        src.last_t, src.last_mono = t, now
        src.frames += 1
        src.times.append(now)
        self.last_source = source
        if now - self._pruned >= 1.0:
            self._pruned = now
            self._prune(now)
        self.frames_in += 1
        self.in_times.append(time.monotonic())
        frame = {bid: BodyFrame(p, s) for bid, p, s in ((k, v[0], v[1]) for k, v in bodies.items())}
        self.recent.append((source, t, frame))
        t0 = time.perf_counter()
        evicted = src.pipeline.evicted
        cleaned = src.pipeline.process(t, frame)
        self.bodies_evicted += src.pipeline.evicted - evicted
        t1 = time.perf_counter()
        if frame:
            self.last_bodies_in = time.monotonic()
        if any(np.isfinite(out.positions).any() for out in cleaned.values()):
            self.last_finite_out = time.monotonic()
        view = []
        seen: list[tuple[str, npt.NDArray[np.float64], npt.NDArray[np.int8]]] = []
        motion = src.pipeline.motion()
        for bid, out in cleaned.items():
            key = (source, bid)
            if key not in self.numbers:
                self.next_number += 1
                self.numbers[key] = self.next_number
                self.bodies_seen += 1
                self.detail_due[key] = 0
            seen.append((f"{source} {bid}", out.positions, out.states))
            raw = frame[bid]
            model, velocity = motion[bid]
            due = self.detail_due.get(key, 0)
            self.detail_due[key] = (due + 1) % DETAIL_EVERY
            view.append(ViewBody(
                number=self.numbers[key], id=bid,
                cleaned=self.floor.to_room(out.positions), raw=self.floor.to_room(raw.positions),
                states=raw.states,
                provenance=(out.provenance if out.provenance is not None
                            else np.zeros(KINECT_V2.n_joints, dtype=np.uint8)),
                model=model, velocity=velocity @ self.floor.rotation.T, detail=due == 0,
            ))  # fmt: skip
        if self.sinks and view and self.sink_rate_hz is None:
            number = self._sink_body([v.number for v in view])  # the wearer, else the first
            chosen = next(v for v in view if v.number == number)
            for s in self.sinks:
                s.send(t, self.room_to_output(chosen.cleaned))
        self.seq += 1
        binary = encode_frame(t, self.seq, view)
        text = frame_json(t, self.seq, view) if any(c.fmt == "json" for c in self.clients) else ""
        t2 = time.perf_counter()
        self.stage_ms["pipeline"].append((t1 - t0) * 1000)
        self.stage_ms["encode"].append((t2 - t1) * 1000)
        for c in self.clients:
            c.offer(text if c.fmt == "json" else binary, arrived)
        for p in self.publishers:
            p.offer("frames", binary)
        self._after_sending(self._update_floor, seen)
        self._after_sending(self._calibrate, arrived, view)
        if self.recorder:
            self.recorder.write(t, frame, cleaned)

    def tick_sinks(self, max_ahead_s: float = 0.1) -> None:
        """VR outputs at their own rate: the first body as the method predicts it now (at most
        ``max_ahead_s`` past the last frame), in the room frame."""
        src = self.sources.get(self.last_source)
        if not self.sinks or src is None or src.last_t is None:
            return
        ahead = min(time.monotonic() - src.last_mono, max_ahead_s)
        t = src.last_t + ahead
        try:
            poses = src.pipeline.sample(t)
            live = [b for b in poses if (self.last_source, b) in self.numbers]
            if not live:
                return
            by_number = {self.numbers[(self.last_source, b)]: b for b in live}
            chosen = by_number[self._sink_body(list(by_number))]  # the wearer, else the first
            room = self.room_to_output(self.floor.to_room(poses[chosen]))
            for s in self.sinks:
                s.send(t, room)
        except Exception:  # an output must not take the service down; logged and counted
            self.errors += 1
            log.exception("VR outputs at t=%s failed", t)

    def _update_floor(
        self, seen: list[tuple[str, npt.NDArray[np.float64], npt.NDArray[np.int8]]]
    ) -> None:
        """What this frame's bodies say about the floor (and a refit now and then)."""
        try:
            for body, positions, states in seen:
                self.floor.add(positions, states, body)
            self.floor.frame_done()
        except Exception:  # the floor must not take the service down; logged and counted
            self.errors += 1
            log.exception("the floor fit failed")

    @staticmethod
    def _after_sending(fn: Any, *args: Any) -> None:
        """Run ``fn`` once the clients woken by this frame have sent it (in the event loop's
        next turn): the floor's work is then off the frame's latency. Without a running loop
        (a direct caller), now."""
        try:
            asyncio.get_running_loop().call_soon(fn, *args)
        except RuntimeError:
            fn(*args)

    # -- output --------------------------------------------------------------------------
    def sent(self, client: Client, nbytes: int, arrived: float) -> None:
        self.frames_out += 1
        self.bytes_out += nbytes
        client.sent += 1
        self.out_times.append(time.monotonic())
        self.latency_ms.append((time.perf_counter() - arrived) * 1000)

    def source_stats(self) -> dict[str, dict[str, Any]]:
        """Per live source: frames taken, measured rate, drops; for a local camera also its
        state, grabbed/dropped frames and capture→clean latency. (A bridge's capture time is
        on its own clock: its latency cannot be measured here.)"""
        out: dict[str, dict[str, Any]] = {}
        for name in dict.fromkeys([*self.cameras, *self.sources]):
            src = self.sources.get(name)
            row: dict[str, Any] = {
                "frames": src.frames if src else 0,
                "rate_hz": round(rate_hz(src.times), 2) if src else 0.0,
                "dropped": self.source_drops.get(name, 0),
            }
            camera = self.cameras.get(name)
            if camera is not None:
                row.update({k: v for k, v in camera.as_dict().items() if k != "pose_ms"})
            out[name] = row
        return out

    def config(self, room_url: str | None) -> dict[str, Any]:
        return {
            "type": "config", "version": 1, "wire": schema(), "joints": list(KINECT_V2.joints),
            "bones": [list(b) for b in KINECT_V2.bones],
            "camera": {**self.floor.describe(), "fov_deg": [70.6, 60.0]},
            "room": room_url, "method": self.method,
            "methods": live_method_names(),
            "calibration": self.calibration.describe(),
        }  # fmt: skip

    def stats_json(self) -> str:
        """:meth:`stats` as JSON, made at most once a second for every client."""
        now = time.monotonic()
        if now - self._stats_made >= 0.5:
            self._stats_text, self._stats_made = json.dumps(self.stats()), now
        return self._stats_text

    def stats(self) -> dict[str, Any]:
        return {
            "type": "stats", "fps_in": round(rate_hz(self.in_times), 2),
            "fps_out": round(rate_hz(self.out_times), 2),
            "latency_ms_p50": percentile(self.latency_ms, 50),
            "latency_ms_p99": percentile(self.latency_ms, 99),
            "drops": sum(self.drops.values()), "clients": len(self.clients), "method": self.method,
            "bodies": self.bodies_tracked,
            "camera": self.floor.describe(),
            "sources": self.source_stats(),
            "calibration": self.calibration.describe(),
        }  # fmt: skip

    def metrics(self) -> dict[str, Any]:
        udp = self.udp_drops() if self.udp_drops is not None else None
        conns = self.connections
        return {
            "udp_kernel_drops": udp,
            "connections": None if conns is None else {"open": conns.active, **conns.closed},
            "uptime_s": round(time.monotonic() - self.started, 1),
            "frames_in": self.frames_in, "frames_out": self.frames_out,
            "bytes_out": self.bytes_out, "drops": dict(self.drops),
            "drops_total": sum(self.drops.values()), "errors": self.errors,
            "floor_hints_refused": self.hints_refused,
            "clients": len(self.clients), "bodies_tracked": self.bodies_tracked,
            "bodies_seen": self.bodies_seen, "bodies_evicted": self.bodies_evicted,
            "method": self.method,
            "latency_ms": p50_p99(self.latency_ms),
            "stage_ms": {k: p50_p99(v) for k, v in self.stage_ms.items()},
            "skipped_for_slow_clients": sum(c.skipped for c in self.clients),
            "sources": self.source_stats(),
            "cameras": {n: c.as_dict() for n, c in self.cameras.items()},
            "nats": [p.metrics() for p in self.publishers],
            "calibration": {**self.calibration.describe(), "headset_poses": self.headset_poses},
        }  # fmt: skip
