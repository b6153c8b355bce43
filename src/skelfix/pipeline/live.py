"""Methods run over bodies: live (one frame at a time) and offline (whole recordings, batched).

Both paths run the same :class:`~skelfix.methods.base.Stage` code once per frame:

- :class:`LivePipeline` keeps one state per body id, starts it when a body appears, and drops it
  when the body has been gone for more than ``drop_after_s``; :meth:`LivePipeline.sample` gives
  every live body at a render time after the last frame.
- :func:`clean` / :func:`clean_many` stack the bodies of one or many recordings into one batch
  and step it frame by frame; a body absent from a frame keeps its state untouched, and a body
  that comes back after more than ``drop_after_s`` starts afresh — exactly what the live
  pipeline does. With ``rate_hz`` the output is sampled on a regular grid at that rate (render
  times between frames come from :meth:`Stage.sample`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, overload

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError, RecordingError
from ..methods import make_method, parse_method
from ..methods.base import FloatArray, Stage
from ..model.frames import CAMERA
from ..model.metrics import bone_lengths
from ..model.person import KnownBody, measured_lengths
from ..model.recording import Body, Provenance, Recording, State
from ..model.skeleton import KINECT_V2, TOPOLOGIES, Topology, topology_by_name

__all__ = ["BodyFrame", "LivePipeline", "clean", "clean_many", "learn_body"]

DROP_AFTER_S = 1.0
#: bodies one live pipeline holds at most: a Kinect tracks 6, and a person who leaves and comes
#: back within :data:`DROP_AFTER_S` has a new id while the old is still held
MAX_LIVE_BODIES = 12


@dataclass
class BodyFrame:
    """One body in one frame: ``positions`` ``(J, 3)`` m, ``states`` ``(J,)``, provenance."""

    positions: FloatArray
    states: npt.NDArray[np.int8]
    provenance: npt.NDArray[np.uint8] | None = None


BodyInput = FloatArray | tuple[FloatArray, npt.NDArray[np.int8]] | BodyFrame


def _default_states(positions: FloatArray) -> npt.NDArray[np.int8]:
    """Tracked where a joint has a position, not tracked elsewhere."""
    finite = np.isfinite(positions).all(axis=-1)
    return np.where(finite, State.TRACKED, State.NOT_TRACKED).astype(np.int8)


def _body_frame(bid: str, body: BodyInput) -> BodyFrame:
    if isinstance(body, BodyFrame):
        return body
    if isinstance(body, tuple):
        pos, states = body
        return BodyFrame(np.asarray(pos, dtype=np.float64), np.asarray(states, dtype=np.int8))
    pos = np.asarray(body, dtype=np.float64)
    return BodyFrame(pos, _default_states(pos))


@dataclass
class _Live:
    stage: Stage
    last_seen: float


@dataclass
class LivePipeline:
    """A method applied live, per body id: :meth:`push` once per camera frame, :meth:`sample`
    at any render time after it (the display's rate, between camera frames).

    ``topology`` is a :class:`~skelfix.model.skeleton.Topology` or its name (``"kinect_v2"``);
    a body not seen for ``drop_after_s`` seconds is forgotten and starts afresh when it comes back.
    At most ``max_bodies`` are held: a new one beyond them lets go of the one seen longest ago
    (counted in ``evicted``), so a sender that makes up ids without end holds no more.
    """

    method: str = "skelfix"
    topology: Topology | str = KINECT_V2
    drop_after_s: float = DROP_AFTER_S
    max_bodies: int = MAX_LIVE_BODIES
    bodies: dict[str, _Live] = field(default_factory=dict)
    last_t: float | None = None
    #: bodies let go to make room for new ones (:attr:`max_bodies`)
    evicted: int = 0
    #: a person known from an earlier session (:mod:`skelfix.model.person`): each new body
    #: starts from their lengths until its own bones say it is someone else
    body: KnownBody | None = None

    def __post_init__(self) -> None:
        if isinstance(self.topology, str):
            self.topology = topology_by_name(self.topology)
        self._topology: Topology = self.topology
        probe = make_method(self.method, self._topology)  # fail now on a bad spec
        if self.body is not None:
            _knower(probe, self.method).know(self.body)  # the topology checked now
        if not self.drop_after_s > 0:
            raise ConfigError(f"drop_after_s must be positive, got {self.drop_after_s}")
        if self.max_bodies < 1:
            raise ConfigError(f"max_bodies must be 1 or more, got {self.max_bodies}")

    def push(self, t: float, bodies: Mapping[str, BodyInput]) -> dict[str, BodyFrame]:
        """One camera frame at ``t`` s (non-decreasing): per body id its positions ``(J, 3)`` m
        (NaN: missing; every finite joint then counts as tracked), ``(positions, states)`` or
        a :class:`BodyFrame`. Returns every body's cleaned frame."""
        return self.process(t, {bid: _body_frame(bid, b) for bid, b in bodies.items()})

    def forget_stale(self, idle_s: float) -> int:
        """Forget every body when no frame has come for ``idle_s`` seconds of the caller's clock
        (more than ``drop_after_s``): a source that stopped sending holds nothing. Returns how
        many were forgotten."""
        if idle_s <= self.drop_after_s or not self.bodies:
            return 0
        n = len(self.bodies)
        self.bodies.clear()
        return n

    def process(self, t: float, frame: Mapping[str, BodyFrame]) -> dict[str, BodyFrame]:
        """Clean one frame of every body present (``t`` seconds, non-decreasing)."""
        if self.last_t is not None and t < self.last_t:
            raise RecordingError(f"time went backwards: {t} after {self.last_t}")
        self.last_t = t
        for bid in [b for b, s in self.bodies.items() if t - s.last_seen > self.drop_after_s]:
            del self.bodies[bid]
        topo = self._topology
        j = topo.n_joints
        for bid, bf in frame.items():
            # Checked before any state changes: compiled stages index without bounds checks.
            if np.shape(bf.positions) != (j, 3) or np.shape(bf.states) != (j,):
                raise RecordingError(
                    f"body {bid}: expected positions ({j}, 3) and states ({j},) for "
                    f"{topo.name}, got {np.shape(bf.positions)} and {np.shape(bf.states)}"
                )
        if len(frame) > self.max_bodies:
            raise RecordingError(f"{len(frame)} bodies in one frame: at most {self.max_bodies}")
        out: dict[str, BodyFrame] = {}
        tt = np.array([t], dtype=np.float64)
        for bid, bf in frame.items():
            live = self.bodies.get(bid)
            if live is None:
                self._make_room(frame)
                stage = make_method(self.method, topo)
                if self.body is not None:
                    _knower(stage, self.method).know(self.body)
                live = self.bodies[bid] = _Live(stage, t)
            pos, prov = live.stage.step(tt, bf.positions[None], bf.states[None])
            live.last_seen = t
            out[bid] = BodyFrame(pos[0], bf.states.copy(), prov[0])
        return out

    def _make_room(self, frame: Mapping[str, BodyFrame]) -> None:
        """Room for one more body: the one not in ``frame`` seen longest ago let go."""
        while len(self.bodies) >= self.max_bodies:
            oldest = min((b for b in self.bodies if b not in frame),
                         key=lambda b: self.bodies[b].last_seen)  # fmt: skip
            del self.bodies[oldest]
            self.evicted += 1

    def known_body(self, body_id: str) -> KnownBody:
        """What the method has learned of a live body's bones, to start from when the person
        comes back (``clean --body``, ``serve --body``); raises when too little was seen."""
        live = self.bodies.get(body_id)
        if live is None:
            known = ", ".join(self.bodies) or "none"
            raise RecordingError(f"no live body {body_id!r} (live: {known})")
        stage = _knower(live.stage, self.method)
        counts, lengths = stage.len_n[0], stage.lengths()[0]
        return KnownBody.from_measurements(self._topology, lengths, counts, f"live body {body_id}")

    def motion(self) -> dict[str, tuple[int, FloatArray]]:
        """Every live body's motion model and velocities ``(J, 3)`` m/s after the last frame
        (:meth:`skelfix.methods.base.Stage.motion`): what a display predicts with."""
        out = {}
        for bid, live in self.bodies.items():
            model, v = live.stage.motion()
            out[bid] = (model, np.asarray(v[0]))
        return out

    def sample(self, t: float) -> dict[str, FloatArray]:
        """Every live body's output at render time ``t`` (≥ the last frame), ``(J, 3)`` each."""
        tt = np.array([t], dtype=np.float64)
        return {bid: np.asarray(live.stage.sample(tt)[0]) for bid, live in self.bodies.items()}


def _knower(stage: Stage, method: str) -> Any:
    """``stage`` as one that starts from a known person's lengths (the ``skelfix`` tracker's
    :meth:`~skelfix.methods.skelfix.SkelfixTracker.know`); raises for any other."""
    if not hasattr(stage, "know"):
        raise ConfigError(
            f"a known body's lengths are the skelfix methods' (skelfix, skelfix-offline); "
            f"{method} has none to start from", parameter="body")  # fmt: skip
    return stage


def _grid(times: FloatArray, rate_hz: float) -> FloatArray:
    if not rate_hz > 0:
        raise ConfigError(f"rate must be a positive frequency in Hz, got {rate_hz}")
    n = max(int(np.floor((times[-1] - times[0]) * rate_hz + 1e-9)) + 1, 1)
    grid: FloatArray = times[0] + np.arange(n) / rate_hz
    return grid


@dataclass
class _Batch:
    """Every body of several recordings stacked frame-major (one contiguous block per frame)."""

    slots: list[tuple[int, Body]]  # (recording index, body) per batch row
    pos: FloatArray  # (F, B, J, 3)
    states: npt.NDArray[np.int8]  # (F, B, J)
    present: npt.NDArray[np.bool_]  # (B, F)
    times: FloatArray  # (B, F), inf past a recording's end

    @classmethod
    def stack(cls, recordings: Sequence[Recording]) -> _Batch:
        slots = [(k, b) for k, r in enumerate(recordings) for b in r.bodies]
        n_frames = max(r.n_frames for r in recordings)
        batch, j = len(slots), recordings[0].topology.n_joints
        pos = np.empty((n_frames, batch, j, 3))  # written once: each row, then NaN past its end
        st = np.zeros((n_frames, batch, j), dtype=np.int8)
        present = np.zeros((batch, n_frames), dtype=bool)
        times = np.full((batch, n_frames), np.inf)
        for s, (k, b) in enumerate(slots):
            n = recordings[k].n_frames
            pos[:n, s], st[:n, s], present[s, :n] = b.positions, b.states, b.present
            pos[n:, s] = np.nan
            times[s, :n] = recordings[k].times
        return cls(slots, pos, st, present, times)


def _steps(
    stage: Stage, batch: _Batch, drop_after_s: float, progress: Callable[[int], Any] | None = None
) -> Iterator[tuple[int, npt.NDArray[np.bool_], FloatArray, npt.NDArray[np.uint8]]]:
    """Step ``stage`` frame by frame: ``(frame, bodies present, output, provenance)``.

    A body absent from a frame keeps its state untouched; one back after more than
    ``drop_after_s`` starts afresh (as :class:`LivePipeline` does).
    """
    resets = _resets(batch, drop_after_s)
    for f in range(batch.pos.shape[0]):
        if progress is not None and f % 256 == 255:
            progress(256)
        here = batch.present[:, f]
        if not here.any():
            continue
        tf = batch.times[:, f]
        t = np.where(here, tf, np.where(np.isfinite(tf), tf, 0.0))
        if f in resets:
            stage.reset_rows(resets[f])
        snap = stage.snapshot() if not here.all() else None
        res, prov = stage.step(t, batch.pos[f], batch.states[f])
        if snap is not None:
            stage.restore(snap, ~here)
        yield f, here, res, prov


def _resets(batch: _Batch, drop_after_s: float) -> dict[int, npt.NDArray[np.bool_]]:
    """The frames where a body comes back after more than ``drop_after_s`` and starts afresh
    (as :class:`LivePipeline` does): frame -> rows."""
    out: dict[int, npt.NDArray[np.bool_]] = {}
    for s in range(len(batch.slots)):
        idx = np.flatnonzero(batch.present[s])
        back = idx[1:][batch.times[s, idx[1:]] - batch.times[s, idx[:-1]] > drop_after_s]
        for f in back.tolist():
            out.setdefault(f, np.zeros(len(batch.slots), dtype=bool))[s] = True
    return out


def _at_frames(
    stage: Stage, batch: _Batch, recordings: Sequence[Recording], drop_after_s: float,
    progress: Callable[[int], Any] | None = None,
) -> list[tuple[FloatArray, npt.NDArray[np.uint8], npt.NDArray[np.bool_]]]:  # fmt: skip
    """Per batch row: output positions, provenance and presence at the input's frames."""
    n_rows, n_frames = len(batch.slots), batch.pos.shape[0]
    # Body-major, so that each row's output is one contiguous block (no gather at the end);
    # written where a body is present, NaN (and provenance 0) wherever it is absent.
    all_pos = np.empty((n_rows,) + batch.pos.shape[:1] + batch.pos.shape[2:])
    all_prov = np.zeros((n_rows,) + batch.states.shape[:1] + batch.states.shape[2:], np.uint8)
    args = (batch.times, batch.pos, batch.states, batch.present)
    if stage.has_frames:
        # The whole frame loop compiled; it stops only where a body starts afresh (and every
        # 256 frames, for progress and so that an interrupt is heard).
        resets = _resets(batch, drop_after_s)
        cuts = sorted(set(resets) | set(range(0, n_frames, 256)) | {n_frames})
        for f0, f1 in itertools.pairwise(cuts):
            if f0 in resets:
                stage.reset_rows(resets[f0])
            stage.frames(*args, f0, f1, all_pos, all_prov)
            if progress is not None and f1 % 256 == 0:
                progress(256)
    else:
        for f, here, res, prov in _steps(stage, batch, drop_after_s, progress):
            all_pos[here, f], all_prov[here, f] = res[here], prov[here]
    all_pos[~batch.present] = np.nan
    out = []
    for s, (k, _) in enumerate(batch.slots):
        n = recordings[k].n_frames
        out.append((all_pos[s, :n], all_prov[s, :n], batch.present[s, :n]))
    return out


def _on_grid(
    stage: Stage, batch: _Batch, recordings: Sequence[Recording], grids: list[FloatArray],
    drop_after_s: float, progress: Callable[[int], Any] | None = None,
) -> list[tuple[FloatArray, npt.NDArray[np.uint8], npt.NDArray[np.bool_]]]:  # fmt: skip
    """Per batch row, the output sampled on its recording's regular grid: a grid time between
    a body's frames comes from :meth:`Stage.sample` after the earlier frame."""
    j, n_rows = batch.pos.shape[2], len(batch.slots)
    rows = [(np.full((len(grids[k]), j, 3), np.nan), np.zeros((len(grids[k]), j), dtype=np.uint8),
             np.zeros(len(grids[k]), dtype=bool)) for k, _ in batch.slots]  # fmt: skip
    cursor = [0] * n_rows
    for f, here, res, prov in _steps(stage, batch, drop_after_s, progress):
        # Each present body's grid points from this frame to its next one.
        spans = []
        for s in map(int, np.flatnonzero(here)):
            k = batch.slots[s][0]
            g, t_f = grids[k], batch.times[s, f]
            end = batch.times[s, f + 1] if f + 1 < recordings[k].n_frames else np.inf
            c0 = cursor[s] + int(np.searchsorted(g[cursor[s] :], t_f))  # none before the frame
            c1 = c0 + int(np.searchsorted(g[c0:], end))
            cursor[s] = c1
            if c1 > c0:
                spans.append((s, g, c0, c1, t_f))
        # The q-th point of every body at once: one render-time sample for all of them.
        for q in range(max((c1 - c0 for _, _, c0, c1, _ in spans), default=0)):
            now = [(s, g, c0 + q, t_f) for s, g, c0, c1, t_f in spans if c0 + q < c1]
            t_at = np.zeros(n_rows)
            for s, g, c, _ in now:
                t_at[s] = g[c]
            between = any(g[c] != t_f for _, g, c, t_f in now)
            sample = stage.sample(t_at) if between else res
            for s, g, c, t_f in now:
                o_pos, o_prov, o_present = rows[s]
                exact = g[c] == t_f
                o_pos[c] = res[s] if exact else sample[s]
                o_prov[c] = prov[s] if exact or not stage.predicts else Provenance.PREDICTED
                o_present[c] = True
    return rows


def clean_many(
    recordings: Sequence[Recording],
    method: str,
    *,
    rate_hz: float | None = None,
    drop_after_s: float = DROP_AFTER_S,
    progress: Callable[[int], Any] | None = None,
    build: Callable[[Topology, int], Stage] | None = None,
    body: KnownBody | None = None,
) -> list[Recording]:
    """Clean several recordings of one topology in one batch (every body of every recording).

    ``body``: a person known from an earlier session; the bodies that are them
    (:meth:`~skelfix.model.person.KnownBody.claims`, judged on the whole take) start from
    their lengths.

    ``progress(n)``: called now and then with the number of frames done since the last call.
    ``build(topology, bodies)``: makes the live method's stage instead of ``method``'s defaults
    (a stage set up in code, such as a ``skelfix`` tracker with its own length prior);
    ``method`` still names it in the output's ``meta``.
    """
    if not recordings:
        return []
    topo = recordings[0].topology
    for r in recordings:
        if r.topology is not topo:
            raise RecordingError(
                f"clean_many needs one topology; got {topo.name} and {r.topology.name}"
            )
    spec, kw = parse_method(method)
    if spec.smooth is not None:
        if rate_hz is not None:
            raise ConfigError(
                f"method {spec.name} works at the recording's frames; give no rate",
                parameter="rate",
            )
        return spec.smooth(recordings, topo, kw, method, body)
    batch = _Batch.stack(recordings)
    n = max(len(batch.slots), 1)
    stage = make_method(method, topo, n) if build is None else build(topo, n)
    if body is not None:
        theirs = body.claims([b for _, b in batch.slots])
        _knower(stage, method).know(body, theirs, judged=True)
    if rate_hz is None:
        rows = _at_frames(stage, batch, recordings, drop_after_s, progress)
        grids: list[FloatArray] | None = None
    else:
        grids = [_grid(r.times, rate_hz) for r in recordings]
        rows = _on_grid(stage, batch, recordings, grids, drop_after_s, progress)
    results = []
    for k, r in enumerate(recordings):
        bodies = []
        for (kk, b), (o_pos, o_prov, o_present) in zip(batch.slots, rows, strict=True):
            if kk == k:
                states = b.states if grids is None else _states_on_grid(b, r.times, grids[k])
                bodies.append(
                    Body(b.id, o_pos, np.asarray(states, dtype=np.int8), o_present, o_prov)
                )
        meta = dict(r.meta, method=method)
        if rate_hz is not None:
            meta["frame_rate_hz"] = rate_hz
        t_out = r.times if grids is None else grids[k]
        results.append(Recording(times=np.asarray(t_out), topology=topo, bodies=bodies, meta=meta))
    return results


def _states_on_grid(body: Body, times: FloatArray, grid: FloatArray) -> npt.NDArray[np.int8]:
    """The camera's states of the last frame at or before each grid time."""
    idx = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, len(times) - 1)
    return body.states[idx]


@overload
def clean(
    data: Recording,
    method: str = ...,
    *,
    topology: Topology | str | None = ...,
    times: npt.ArrayLike | None = ...,
    states: npt.ArrayLike | None = ...,
    rate: float | None = ...,
    drop_after_s: float = ...,
    body: KnownBody | None = ...,
) -> Recording: ...


@overload
def clean(
    data: npt.ArrayLike,
    method: str = ...,
    *,
    topology: Topology | str | None = ...,
    times: npt.ArrayLike | None = ...,
    states: npt.ArrayLike | None = ...,
    rate: float | None = ...,
    drop_after_s: float = ...,
    body: KnownBody | None = ...,
) -> FloatArray: ...


def clean(
    data: Recording | npt.ArrayLike,
    method: str = "skelfix",
    *,
    topology: Topology | str | None = None,
    times: npt.ArrayLike | None = None,
    states: npt.ArrayLike | None = None,
    rate: float | None = None,
    drop_after_s: float = DROP_AFTER_S,
    body: KnownBody | None = None,
) -> Recording | FloatArray:
    """Clean a recording, or one body's positions, with ``method`` (names: ``skelfix methods``).

    ``data`` is a :class:`~skelfix.model.recording.Recording` (returned cleaned, every body), or an
    array ``(T, J, 3)`` of metres (NaN: missing) for one body of ``topology`` (a topology or
    its name; by default the one with ``J`` joints), at ``times`` ``(T,)`` s (default 30 Hz)
    with Kinect ``states`` ``(T, J)`` (default: tracked where finite) — returned as an array
    of the same shape, or on the regular grid at ``rate`` Hz when given. ``body``: a person
    known from an earlier session (:func:`clean_many`).
    """
    if isinstance(data, Recording):
        return clean_many([data], method, rate_hz=rate, drop_after_s=drop_after_s, body=body)[0]
    rec = _as_recording(data, topology, times, states)
    out = clean_many([rec], method, rate_hz=rate, drop_after_s=drop_after_s, body=body)[0]
    positions: FloatArray = out.bodies[0].positions
    return positions


def learn_body(rec: Recording, body_id: str | None = None) -> KnownBody:
    """A recorded person's bone lengths, to start from when they come back (``clean
    --save-body``): those ``skelfix-offline`` learns over the whole take (the camera's raw
    joint-to-joint distances are long and noisy: on the simulator's takes their median is
    twice as far from the truth), each with the frames that measured it. ``body_id``: whose
    (default: the body tracked most)."""
    if not rec.bodies:
        raise RecordingError("nobody is in the recording: no lengths to learn")
    topo = rec.topology
    candidates = rec.bodies if body_id is None else [rec.body(body_id)]
    counts_of = [measured_lengths(b, topo)[1] for b in candidates]
    most = int(np.argmax([c.sum() for c in counts_of]))
    chosen, counts = candidates[most], counts_of[most]
    alone = Recording(rec.times, topo, [chosen], dict(rec.meta))
    out = clean_many([alone], "skelfix-offline")[0].bodies[0]
    span = bone_lengths(out.positions[out.present], topo)  # (frames, bones)
    ok = np.isfinite(span).any(axis=0)
    lengths = np.full(topo.n_joints, np.nan)
    lengths[np.asarray(topo.bones, dtype=np.intp).reshape(-1, 2)[ok, 1]] = np.nanmedian(
        span[:, ok], axis=0
    )
    name = Path(str(rec.meta.get("source", "recording"))).name
    return KnownBody.from_measurements(topo, lengths, counts, f"{name} body {chosen.id}")


def _as_recording(
    data: npt.ArrayLike,
    topology: Topology | str | None,
    times: npt.ArrayLike | None,
    states: npt.ArrayLike | None,
) -> Recording:
    """One body's ``(T, J, 3)`` array as a recording (checked: shapes, topology)."""
    pos = np.asarray(data, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[-1] != 3 or pos.shape[0] == 0:
        raise RecordingError(f"positions must be (T, J, 3) with T >= 1, got {pos.shape}")
    if isinstance(topology, str):
        topology = topology_by_name(topology)
    if topology is None:
        fits = [t for t in TOPOLOGIES.values() if t.n_joints == pos.shape[1]]
        if len(fits) != 1:
            names = ", ".join(t.name for t in fits) or "none"
            raise RecordingError(
                f"{pos.shape[1]} joints: give topology= (topologies with that many: {names})"
            )
        topology = fits[0]
    t = np.arange(pos.shape[0]) / 30.0 if times is None else np.asarray(times, dtype=np.float64)
    st = _default_states(pos) if states is None else np.asarray(states, dtype=np.int8)
    body = Body("0", pos, st, np.ones(pos.shape[0], dtype=bool))
    return Recording(t, topology, [body], {"frame": CAMERA})
