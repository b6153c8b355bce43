"""Where the room stands in the headset's space: the camera-to-headset calibration, continuously.

The room frame (:data:`skelfix.model.frames.ROOM`) and the headset's reference space (WebXR's
``local-floor``, OpenXR's stage) both have their floor at y = 0 and +Y against gravity, so the
transform between them is a turn about the vertical and a translation — four degrees of freedom,
no roll or pitch to get wrong. :class:`HeadsetCalibration` solves it from the wearer's Kinect
``Head`` joint (room frame, from the cleaned bodies) against the headset's pose, over a sliding
window, together with:

- **the headset's offset from the head joint**, in the headset's own frame (a headset sits some
  centimetres in front of and above the joint Kinect calls the head; −Z is forward in WebXR), held
  near :data:`HEADSET_OFFSET_M` unless the wearer turns enough to tell;
- **the camera's latency**: the camera's frames are stamped when they arrive, some tens of
  milliseconds after the moment they show; the lag that best pairs the two paths is searched
  over 0 to :attr:`CalibrationOptions.max_latency_s`, refined between the grid's points, and
  reported;
- **the wearer**: every body is tried; the one whose head follows the headset (a fit well
  within :attr:`CalibrationOptions.lock_rms_m`, and much better than any other body's) is the
  wearer; a path too small to fix the turn (a wearer standing still) locks nothing.

The fit, per lag: ``h − Q·o = R(θ)·p + t`` for every pair of a head joint ``p`` and the
headset's position ``h`` and orientation ``Q`` at the same moment, linear least squares in
``(cos θ, sin θ, t, o)``, then ``θ`` put on the circle and ``t``, ``o`` solved again for it.

States: ``searching`` (never locked), ``locked``, ``lost`` (a recenter, a sleep, a moved camera:
the residual jumped, or the wearer left; the window starts again and it re-locks by itself). The
result can be saved per camera and reused at the next start (:meth:`HeadsetCalibration.saved`,
:meth:`HeadsetCalibration.restore`), where it stands as ``locked`` until the residual says it
no longer holds.
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

__all__ = [
    "HEADSET_OFFSET_M",
    "CalibrationOptions",
    "HeadsetCalibration",
    "RoomToHeadset",
    "quat_matrix",
]

FloatArray = npt.NDArray[np.float64]

#: where a headset's tracked point sits from Kinect's Head joint, in the headset's frame (x
#: right, y up, −z forward), metres: a few centimetres up, about nine in front — a prior the fit
#: leaves once the wearer has turned enough to measure it
HEADSET_OFFSET_M = (0.0, 0.03, -0.09)


def quat_matrix(q: FloatArray) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` in (x, y, z, w) order
    (WebXR's and three.js's)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


@dataclass(frozen=True)
class RoomToHeadset:
    """``p_headset = R_y(yaw)·p_room + t``: the room frame in the headset's space."""

    yaw_rad: float
    t: tuple[float, float, float]

    def rotation(self) -> FloatArray:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    def apply(self, p: npt.ArrayLike) -> FloatArray:
        """Room-frame points ``(..., 3)`` in the headset's space."""
        out: FloatArray = np.asarray(p, dtype=np.float64) @ self.rotation().T + np.asarray(self.t)
        return out

    def matrix(self) -> list[float]:
        """The 4×4 matrix, column-major (three.js's ``Matrix4.fromArray``, WebGL's order)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation()
        m[:3, 3] = self.t
        return [float(x) for x in m.T.ravel()]

    def nudged(self, yaw_deg: float = 0.0, move: tuple[float, float, float] = (0, 0, 0)
               ) -> RoomToHeadset:  # fmt: skip
        """Turned by ``yaw_deg`` about the vertical through its own origin in headset space's
        terms and moved by ``move`` (m, headset space): a hand correction."""
        a = math.radians(yaw_deg)
        c, s = math.cos(a), math.sin(a)
        tx, ty, tz = self.t
        t = (c * tx + s * tz + move[0], ty + move[1], -s * tx + c * tz + move[2])
        return RoomToHeadset(self.yaw_rad + a, t)


@dataclass(frozen=True)
class CalibrationOptions:
    """How the calibration decides (metres, seconds)."""

    #: the sliding window of pairs the fit uses
    window_s: float = 6.0
    #: the least paired time before a body is tried
    min_pairs_s: float = 1.5
    #: the camera's latency is searched from 0 to this, on a grid of ``latency_step_s``
    max_latency_s: float = 0.25
    latency_step_s: float = 0.01
    #: the first look at every body's lag: this grid, then the best body's within one step
    coarse_step_s: float = 0.05
    #: the wearer's fit: its RMS residual at most this ...
    lock_rms_m: float = 0.035
    #: ... and at most this share of any other body's
    ambiguity: float = 0.4
    #: the headset's path must spread this far horizontally (RMS about its mean) to fix the turn
    min_spread_m: float = 0.15
    #: a fit whose vertical shift (the two floors' disagreement) or headset offset (from
    #: :data:`HEADSET_OFFSET_M`) is beyond these is nobody's head
    max_floor_m: float = 0.15
    max_offset_m: float = 0.15
    #: successive solves that must agree before a lock
    lock_solves: int = 2
    #: the fit is solved again this often
    solve_every_s: float = 0.25
    #: locked: the median miss over the last ``lost_s`` beyond this means the calibration is lost
    lost_m: float = 0.12
    lost_s: float = 0.5
    #: locked: the wearer unseen this long means lost
    wearer_gone_s: float = 3.0
    #: the offset's prior weight: how many pairs' worth of evidence it counts as, per axis
    offset_prior_pairs: float = 30.0
    #: a pair missing by more than this many times the median miss (and by more than
    #: ``outlier_floor_m``) is an outlier of the camera's and left out of the fit, as long as
    #: at least ``min_inliers`` of the pairs stay
    outlier_factor: float = 2.5
    outlier_floor_m: float = 0.02
    min_inliers: float = 0.75
    #: the clock offset between headset and server is taken as the least seen gap over this many
    #: samples (the one with the least network delay)
    clock_samples: int = 200

    def __post_init__(self) -> None:
        for name in ("window_s", "min_pairs_s", "latency_step_s", "lock_rms_m", "solve_every_s",
                     "lost_m", "lost_s", "wearer_gone_s"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"calibration {name} must be > 0, got {v}", parameter=name)
        if not 0 <= self.max_latency_s <= 2:
            raise ConfigError(f"calibration max_latency_s must be 0-2 s, got "
                              f"{self.max_latency_s}", parameter="max_latency_s")  # fmt: skip
        if not 0 < self.ambiguity < 1:
            raise ConfigError(f"calibration ambiguity must be in (0, 1), got {self.ambiguity}",
                              parameter="ambiguity")  # fmt: skip


@dataclass
class _Fit:
    body: str
    transform: RoomToHeadset
    offset: FloatArray
    latency_s: float
    rms_m: float
    pairs: int


@dataclass
class _Track:
    """One body's head joint, room frame, on the server's clock."""

    t: deque[float] = field(default_factory=deque)
    p: deque[FloatArray] = field(default_factory=deque)


class HeadsetCalibration:
    """The room-to-headset transform, kept continuously (see the module's text).

    Feed it :meth:`add_headset` (the headset's pose, its own clock, with the server's clock at
    arrival) and :meth:`add_heads` (every body's head joint in the room frame at a camera frame,
    the server's clock); read :attr:`state`, :attr:`transform` and :meth:`describe`.
    """

    def __init__(self, options: CalibrationOptions | None = None) -> None:
        self.options = options or CalibrationOptions()
        self.state = "searching"
        self.transform: RoomToHeadset | None = None
        self.fit: _Fit | None = None
        self.locks = 0
        self.losses = 0
        self.locked_at: float | None = None
        self.lost_at: float | None = None
        self.restored = False
        self._h_t: deque[float] = deque()
        self._h_p: deque[FloatArray] = deque()
        self._h_q: deque[FloatArray] = deque()
        self._gaps: deque[float] = deque(maxlen=self.options.clock_samples)
        self._tracks: dict[str, _Track] = {}
        self._misses: deque[tuple[float, float]] = deque()
        self._agree: tuple[str, int] = ("", 0)
        self._last_solve = -math.inf
        self._wearer_seen = -math.inf
        self._now = -math.inf
        #: each body's latest first look (RMS, lag), one body a camera frame in turn
        self._looks: dict[str, tuple[float, float]] = {}
        self._look_turn = 0
        #: the headset's path as arrays, and how many samples had been added when they were made
        self._h_cache: tuple[int, tuple[FloatArray, FloatArray, FloatArray]] | None = None
        self._h_added = 0
        self.why = "no headset yet"

    # -- input ----------------------------------------------------------------------------------

    def add_headset(self, t_headset: float, position: npt.ArrayLike, orientation: npt.ArrayLike,
                    arrived: float) -> None:  # fmt: skip
        """The headset at ``position`` (m) and ``orientation`` (quaternion x, y, z, w) in its
        reference space at ``t_headset`` on its own clock, received at ``arrived`` on the
        server's. Its clock is mapped onto the server's by the least gap seen (the sample that
        met the least network delay)."""
        p = np.asarray(position, dtype=np.float64).reshape(3)
        q = np.asarray(orientation, dtype=np.float64).reshape(4)
        self._gaps.append(arrived - t_headset)
        t = t_headset + min(self._gaps)
        if self._h_t and t <= self._h_t[-1]:
            return  # out of order or repeated: the path keeps one time each
        self._h_t.append(t)
        self._h_added += 1
        self._h_p.append(p)
        self._h_q.append(q / np.linalg.norm(q))
        self._trim(t)

    def add_heads(self, t: float, heads: dict[str, npt.ArrayLike]) -> None:
        """Every body's head joint (room frame, m; bodies without one left out) at a camera
        frame stamped ``t`` on the server's clock; solves again now and then."""
        self._now = t
        for body, p in heads.items():
            arr = np.asarray(p, dtype=np.float64).reshape(3)
            if not np.isfinite(arr).all():
                continue
            track = self._tracks.setdefault(body, _Track())
            track.t.append(t)
            track.p.append(arr)
        for body in [b for b, tr in self._tracks.items() if tr.t and t - tr.t[-1] > 2.0]:
            del self._tracks[body]  # gone from view
        self._trim(t)
        if self.state == "locked":
            self._watch(t, heads)
        else:
            self._look_at_next()
        if t - self._last_solve >= self.options.solve_every_s:
            self._last_solve = t
            self._solve(t)

    def _look_at_next(self) -> None:
        """One body's first look per camera frame, in turn: a search's work spread over the
        frames (a few bodies' looks at once would hold the live service up for milliseconds)."""
        bodies = sorted(self._tracks)
        for gone in [b for b in self._looks if b not in self._tracks]:
            del self._looks[gone]
        if not bodies:
            return
        self._look_turn = (self._look_turn + 1) % len(bodies)
        body = bodies[self._look_turn]
        look = self._coarse(body)
        if look is None:
            self._looks.pop(body, None)
        else:
            self._looks[body] = look

    def reset(self, now: float, why: str = "the headset's reference space was reset") -> None:
        """Forget the paths (a recenter the viewer announced): the fit starts again."""
        if self.state == "locked":
            self.losses += 1
        self.state = "lost" if self.locks or self.restored else "searching"
        self.lost_at = now
        self.why = why
        self._clear()

    def nudge(self, yaw_deg: float = 0.0, move: tuple[float, float, float] = (0, 0, 0)) -> None:
        """A hand correction of the current transform (a controller's stick, the keyboard)."""
        if self.transform is not None:
            self.transform = self.transform.nudged(yaw_deg, move)

    # -- the fit --------------------------------------------------------------------------------

    def _clear(self) -> None:
        self._h_t.clear()
        self._h_p.clear()
        self._h_q.clear()
        self._h_cache = None
        self._tracks.clear()
        self._misses.clear()
        self._looks.clear()
        self._agree = ("", 0)

    def _trim(self, now: float) -> None:
        keep = now - self.options.window_s - self.options.max_latency_s - 0.5
        while self._h_t and self._h_t[0] < keep:
            self._h_t.popleft()
            self._h_p.popleft()
            self._h_q.popleft()
        for tr in self._tracks.values():
            while tr.t and tr.t[0] < now - self.options.window_s:
                tr.t.popleft()
                tr.p.popleft()

    def _headset_arrays(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The headset's path as arrays, kept up to date by the samples added since (a solve
        reads it for every body and lag; building it anew every frame was most of the work)."""
        n, added = len(self._h_t), self._h_added
        cache = self._h_cache
        if cache is not None and cache[0] == added and len(cache[1][0]) == n:
            return cache[1]
        k = added - cache[0] if cache is not None else n + 1
        if cache is None or k > n:
            arrays = (np.fromiter(self._h_t, dtype=np.float64), np.asarray(self._h_p),
                      np.asarray(self._h_q))  # fmt: skip
        else:
            keep = n - k  # the older samples still in the window: the cached arrays' last ones
            (old_t, old_p, old_q), new = cache[1], range(n - k, n)
            arrays = (
                np.concatenate([old_t[len(old_t) - keep :], [self._h_t[i] for i in new]]),
                np.concatenate([old_p[len(old_p) - keep :],
                                np.reshape([self._h_p[i] for i in new], (-1, 3))]),
                np.concatenate([old_q[len(old_q) - keep :],
                                np.reshape([self._h_q[i] for i in new], (-1, 4))]),
            )  # fmt: skip
        self._h_cache = (added, arrays)
        return arrays

    def _headset_at(
        self, times: FloatArray
    ) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
        """The headset's position and rotation matrix at ``times`` (linear and normalised
        linear interpolation between its samples) and where they are known."""
        ht, hp, hq = self._headset_arrays()
        ok = (times >= ht[0]) & (times <= ht[-1])
        i = np.clip(np.searchsorted(ht, times) - 1, 0, len(ht) - 2)
        span = np.maximum(ht[i + 1] - ht[i], 1e-9)
        w = np.clip((times - ht[i]) / span, 0.0, 1.0)[:, None]
        ok &= span < 0.25  # no pairing across a gap in the headset's stream
        pos = hp[i] * (1 - w) + hp[i + 1] * w
        q0, q1 = hq[i], hq[i + 1]
        q1 = np.where(np.sum(q0 * q1, axis=1, keepdims=True) < 0, -q1, q1)
        return pos, quat_matrix(q0 * (1 - w) + q1 * w), ok

    def _fit_at(self, cam_t: FloatArray, cam_p: FloatArray, lag: float
                ) -> tuple[float, RoomToHeadset, FloatArray, int] | None:  # fmt: skip
        """The fit pairing each head joint with the headset ``lag`` s before its stamp:
        (RMS residual, transform, offset, pairs). Robust to the camera's outliers (a head joint
        thrown off for a few frames): pairs missing by more than ``outlier_factor`` times the
        median miss are left out and the fit solved again, as long as most pairs stay."""
        h, rot, ok = self._headset_at(cam_t - lag)
        n = int(ok.sum())
        if n < 10:
            return None
        p, h, rot = cam_p[ok], h[ok], rot[ok]
        xf, off, miss = self._solve_pairs(p, h, rot)
        o = self.options
        keep = miss <= max(o.outlier_factor * float(np.median(miss)), o.outlier_floor_m)
        if not keep.all() and keep.mean() >= o.min_inliers:
            xf, off, _ = self._solve_pairs(p[keep], h[keep], rot[keep])
            miss = self._misses_of(xf, off, p[keep], h[keep], rot[keep])
        rms = float(np.sqrt(np.mean(miss * miss)))
        return rms, xf, off, n

    def _scores(self, cam_t: FloatArray, cam_p: FloatArray, lags: FloatArray) -> FloatArray:
        """The RMS residual of the plain fit (:meth:`_solve_pairs`, no outliers left out) at
        every lag at once, by its normal equations; inf where fewer than 10 pairs meet."""
        n, nl = len(cam_t), len(lags)
        h, rot, ok = self._headset_at((cam_t[None, :] - lags[:, None]).ravel())
        h, rot, ok = h.reshape(nl, n, 3), rot.reshape(nl, n, 3, 3), ok.reshape(nl, n)
        w = ok.astype(np.float64)
        p = cam_p
        wp = math.sqrt(self.options.offset_prior_pairs)
        # The rows of :meth:`_solve_pairs` per pair and axis (x, y, z), then the prior's.
        a = np.zeros((nl, n, 3, 8))
        a[:, :, 0, 0], a[:, :, 0, 1], a[:, :, 0, 2] = p[:, 0], p[:, 2], 1.0
        a[:, :, 1, 3] = 1.0
        a[:, :, 2, 0], a[:, :, 2, 1], a[:, :, 2, 4] = p[:, 2], -p[:, 0], 1.0
        a[:, :, :, 5:8] = rot
        y = np.stack([h[..., 0], h[..., 1] - p[:, 1], h[..., 2]], axis=-1)
        prior_a = np.zeros((3, 8))
        prior_a[:, 5:8] = wp * np.eye(3)
        prior_y = wp * np.asarray(HEADSET_OFFSET_M)
        # Flattened to (lag, row, column) for BLAS: the pairs' rows weighted by whether they met.
        a2 = a.reshape(nl, 3 * n, 8)
        y2 = y.reshape(nl, 3 * n)
        w2 = np.repeat(w, 3, axis=1)
        aw = a2 * w2[..., None]
        ata = aw.transpose(0, 2, 1) @ a2 + prior_a.T @ prior_a
        aty = (aw.transpose(0, 2, 1) @ y2[..., None])[..., 0] + prior_a.T @ prior_y
        sol = np.linalg.solve(ata, aty[..., None])[..., 0]
        yaw = np.arctan2(sol[:, 1], sol[:, 0])
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        moved = y.copy()
        moved[..., 0] -= c * p[:, 0] + s * p[:, 2]
        moved[..., 2] -= -s * p[:, 0] + c * p[:, 2]
        m2 = moved.reshape(nl, 3 * n)
        b2, bw = a2[..., 2:], aw[..., 2:]
        pb = prior_a[:, 2:]
        btb = bw.transpose(0, 2, 1) @ b2 + pb.T @ pb
        bty = (bw.transpose(0, 2, 1) @ m2[..., None])[..., 0] + pb.T @ prior_y
        rest = np.linalg.solve(btb, bty[..., None])[..., 0]
        miss = (b2 @ rest[..., None])[..., 0] - m2
        count = w.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(np.sum(miss * miss * w2, axis=1) / count)
        return np.asarray(np.where(count >= 10, rms, np.inf))

    @staticmethod
    def _misses_of(xf: RoomToHeadset, off: FloatArray, p: FloatArray, h: FloatArray,
                   rot: FloatArray) -> FloatArray:  # fmt: skip
        miss = xf.apply(p) + np.einsum("nij,j->ni", rot, off) - h
        return np.asarray(np.linalg.norm(miss, axis=1))

    def _solve_pairs(self, p: FloatArray, h: FloatArray, rot: FloatArray
                     ) -> tuple[RoomToHeadset, FloatArray, FloatArray]:  # fmt: skip
        """Least squares over the pairs (head ``p``, headset ``h`` turned ``rot``) with the
        offset's prior: (transform, offset, each pair's miss). The offset's height is the
        prior's: a nod barely changes it, so it cannot be told from the floors' disagreement,
        which the vertical shift takes."""
        n = len(p)
        prior = np.asarray(HEADSET_OFFSET_M)
        wp = math.sqrt(self.options.offset_prior_pairs)
        a = np.zeros((3 * n + 3, 8))
        y = np.zeros(3 * n + 3)
        a[0 : 3 * n : 3, 0], a[0 : 3 * n : 3, 1], a[0 : 3 * n : 3, 2] = p[:, 0], p[:, 2], 1.0
        a[1 : 3 * n : 3, 3] = 1.0
        a[2 : 3 * n : 3, 0], a[2 : 3 * n : 3, 1], a[2 : 3 * n : 3, 4] = p[:, 2], -p[:, 0], 1.0
        a[: 3 * n, 5:8] = rot.reshape(3 * n, 3)
        y[0 : 3 * n : 3], y[1 : 3 * n : 3], y[2 : 3 * n : 3] = h[:, 0], h[:, 1] - p[:, 1], h[:, 2]
        a[3 * n :, 5:8] = wp * np.eye(3)
        y[3 * n :] = wp * prior
        sol = np.linalg.lstsq(a, y, rcond=None)[0]
        yaw = math.atan2(sol[1], sol[0])
        c, s = math.cos(yaw), math.sin(yaw)
        # The turn on the circle; the translation and offset solved again for it.
        moved = y.copy()
        moved[0 : 3 * n : 3] -= c * p[:, 0] + s * p[:, 2]
        moved[2 : 3 * n : 3] -= -s * p[:, 0] + c * p[:, 2]
        rest = np.linalg.lstsq(a[:, 2:], moved, rcond=None)[0]
        t, off = rest[:3], rest[3:]
        xf = RoomToHeadset(yaw, (float(t[0]), float(t[1]), float(t[2])))
        return xf, off, self._misses_of(xf, off, p, h, rot)

    def _pairs(self, body: str) -> tuple[FloatArray, FloatArray] | None:
        """``body``'s head path (times, positions), if it is long enough to fit."""
        track = self._tracks.get(body)
        if track is None or len(self._h_t) < 10 or not track.t:
            return None
        cam_t = np.fromiter(track.t, dtype=np.float64)
        if cam_t[-1] - cam_t[0] < self.options.min_pairs_s:
            return None
        return cam_t, np.asarray(track.p)

    def _coarse(self, body: str) -> tuple[float, float] | None:
        """A first look at ``body``: (RMS, lag) of the plain fit at its best lag on the coarse
        grid, over every other pair."""
        pairs = self._pairs(body)
        if pairs is None:
            return None
        lags = np.arange(0.0, self.options.max_latency_s + 1e-9, self.options.coarse_step_s)
        score = self._scores(pairs[0][::2], pairs[1][::2], lags)
        k = int(np.argmin(score))
        return (float(score[k]), float(lags[k])) if np.isfinite(score[k]) else None

    def _fit_body(self, body: str, around: float) -> _Fit | None:
        """``body``'s fit at its best lag on the fine grid within a coarse step of ``around``,
        refined between the grid's points, over every pair, the camera's outliers left out."""
        pairs = self._pairs(body)
        if pairs is None:
            return None
        cam_t, cam_p = pairs
        o = self.options
        lo = max(0.0, around - o.coarse_step_s)
        hi = min(o.max_latency_s, around + o.coarse_step_s)
        lags = np.arange(lo, hi + 1e-9, o.latency_step_s)
        score = self._scores(cam_t, cam_p, lags)
        if not np.isfinite(score).any():
            return None
        k = int(np.argmin(score))
        lag = float(lags[k])
        if 0 < k < len(lags) - 1 and np.isfinite(score[[k - 1, k + 1]]).all():
            # The least squared residual between the grid's points (a parabola through three).
            e0, e1, e2 = score[k - 1] ** 2, score[k] ** 2, score[k + 1] ** 2
            den = e0 - 2 * e1 + e2
            if den > 0:
                lag += float(np.clip(0.5 * (e0 - e2) / den, -0.5, 0.5)) * o.latency_step_s
        best = self._fit_at(cam_t, cam_p, lag) or self._fit_at(cam_t, cam_p, float(lags[k]))
        if best is None:
            return None
        rms, xf, off, n = best
        return _Fit(body, xf, off, lag, rms, n)

    def _spread(self) -> float:
        hp = np.asarray(self._h_p)[:, [0, 2]]
        return float(np.sqrt(np.mean(np.sum((hp - hp.mean(axis=0)) ** 2, axis=1))))

    def _solve(self, now: float) -> None:
        o = self.options
        if len(self._h_t) < 10:
            self.why = "no headset poses yet" if not self._h_t else "too few headset poses"
            return
        if self.state == "locked" and self.fit is not None:
            fit = self._fit_body(self.fit.body, around=self.fit.latency_s)
            if fit is not None and fit.rms_m <= 2 * o.lock_rms_m:
                self._take(fit)
            return
        spread = self._spread()
        if spread < o.min_spread_m:
            self.why = (f"the headset has moved {spread * 100:.0f} cm across the room; "
                        f"{o.min_spread_m * 100:.0f} cm are needed to fix the turn")  # fmt: skip
            self._agree = ("", 0)
            return
        # Every body on the coarse grid, then the best one finely (the solve's cost stays a
        # few milliseconds with six people in view).
        for body in self._tracks:  # a body new in view is looked at now, once
            if body not in self._looks and (look := self._coarse(body)) is not None:
                self._looks[body] = look
        looks = sorted((c, b) for b, c in self._looks.items() if b in self._tracks)
        if not looks:
            self.why = "no body in view long enough"
            return
        (first_rms, first_lag), first = looks[0]
        best = self._fit_body(first, around=first_lag)
        if best is None:
            self.why = "no body in view long enough"
            return
        # Alike by the same measure: the first look's RMS, each at its own best lag.
        rival = looks[1][0][0] if len(looks) > 1 else math.inf
        if best.rms_m > o.lock_rms_m:
            self.why = (f"no body's head follows the headset (best {best.rms_m * 100:.1f} cm "
                        "RMS)")  # fmt: skip
            self._agree = ("", 0)
            return
        if not self._plausible(best):
            self.why = (f"body {best.body} follows the headset only with an implausible fit "
                        f"(floor {best.transform.t[1] * 100:+.0f} cm, headset offset "
                        f"{np.linalg.norm(best.offset - HEADSET_OFFSET_M) * 100:.0f} cm from "
                        "the usual)")  # fmt: skip
            self._agree = ("", 0)
            return
        if first_rms > o.ambiguity * rival:
            self.why = "two bodies fit the headset alike"
            self._agree = ("", 0)
            return
        body, count = self._agree
        self._agree = (best.body, count + 1 if body == best.body else 1)
        if self._agree[1] >= o.lock_solves:
            self._take(best)
            self.state = "locked"
            self.locks += 1
            self.locked_at = now
            self._wearer_seen = now
            self.why = f"locked on body {best.body}"

    def _plausible(self, fit: _Fit) -> bool:
        """Both floors are at y = 0, so the fit's vertical shift is the floor fit's error
        only; and a headset sits within a hand's width of where it usually does."""
        o = self.options
        off = float(np.linalg.norm(fit.offset - np.asarray(HEADSET_OFFSET_M)))
        return abs(fit.transform.t[1]) <= o.max_floor_m and off <= o.max_offset_m

    def _take(self, fit: _Fit) -> None:
        self.fit = fit
        self.transform = fit.transform

    def _watch(self, t: float, heads: dict[str, npt.ArrayLike]) -> None:
        """Locked: how far the wearer's head misses the headset now; lost when it keeps
        missing, or the wearer is gone."""
        assert self.fit is not None
        assert self.transform is not None
        o = self.options
        if not self.fit.body and self._h_t:
            self._adopt(t, heads)  # restored: which body is the wearer is not yet known
        head = heads.get(self.fit.body)
        if head is not None and self._h_t:
            self._wearer_seen = t
            h, rot, ok = self._headset_at(np.array([t - self.fit.latency_s]))
            if ok[0]:
                p = (
                    self.transform.apply(np.asarray(head, dtype=np.float64))
                    + rot[0] @ self.fit.offset
                )
                self._misses.append((t, float(np.linalg.norm(p - h[0]))))
        while self._misses and self._misses[0][0] < t - o.lost_s:
            self._misses.popleft()
        span = self._misses[-1][0] - self._misses[0][0] if self._misses else 0.0
        median = float(np.median([m for _, m in self._misses])) if self._misses else 0.0
        jumped = len(self._misses) >= 5 and span > 0.8 * o.lost_s and median > o.lost_m
        gone = t - self._wearer_seen > o.wearer_gone_s
        if jumped or gone:
            self.state = "lost"
            self.losses += 1
            self.lost_at = t
            self.why = ("the wearer's head left the headset (recentred, asleep or the camera "
                        "moved)" if jumped else "the wearer is out of view")  # fmt: skip
            self._clear()

    def _adopt(self, t: float, heads: dict[str, npt.ArrayLike]) -> None:
        """A restored calibration's wearer: the body whose head is within ``lost_m`` of where
        the saved transform puts the headset (the nearest, if several)."""
        assert self.fit is not None
        assert self.transform is not None
        h, rot, ok = self._headset_at(np.array([t - self.fit.latency_s]))
        if not ok[0]:
            return
        best, body = self.options.lost_m, ""
        for name, head in heads.items():
            p = np.asarray(head, dtype=np.float64)
            if np.isfinite(p).all():
                miss = float(
                    np.linalg.norm(self.transform.apply(p) + rot[0] @ self.fit.offset - h[0])
                )
                if miss < best:
                    best, body = miss, name
        if body:
            self.fit.body = body
            self._wearer_seen = t

    # -- output ---------------------------------------------------------------------------------

    def describe(self) -> dict[str, Any]:
        """The state for ``/config``, the stats and the viewer."""
        fit = self.fit
        out: dict[str, Any] = {"state": self.state, "why": self.why, "locks": self.locks,
                               "losses": self.losses, "restored": self.restored}  # fmt: skip
        if self.transform is not None:
            out["matrix"] = self.transform.matrix()
            out["yaw_deg"] = round(math.degrees(self.transform.yaw_rad), 3)
            out["translation_m"] = [round(x, 4) for x in self.transform.t]
        if fit is not None:
            out.update(wearer=fit.body, rms_m=round(fit.rms_m, 4),
                       latency_ms=round(fit.latency_s * 1000, 1),
                       offset_m=[round(float(x), 4) for x in fit.offset])  # fmt: skip
        return out

    def saved(self) -> bytes:
        """The locked transform, latency and offset as JSON, to keep per camera (the caller
        writes it whole or not at all)."""
        if self.fit is None or self.transform is None:
            raise ConfigError("no calibration to save: nothing has locked yet")
        data = {"yaw_rad": self.transform.yaw_rad, "t": list(self.transform.t),
                "latency_s": self.fit.latency_s, "offset": [float(x) for x in self.fit.offset],
                "rms_m": self.fit.rms_m}  # fmt: skip
        return json.dumps(data, indent=1).encode()

    def restore(self, path: Path) -> None:
        """A saved calibration, standing as locked until the residual says otherwise."""
        try:
            data = json.loads(path.read_text())
            xf = RoomToHeadset(float(data["yaw_rad"]), tuple(float(x) for x in data["t"]))  # type: ignore[arg-type]
            offset = np.asarray([float(x) for x in data["offset"]])
            latency = float(data["latency_s"])
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ConfigError(f"{path}: not a saved calibration ({e})") from e
        if offset.shape != (3,) or not np.isfinite([xf.yaw_rad, *xf.t, latency, *offset]).all():
            raise ConfigError(f"{path}: not a saved calibration (numbers out of place)")
        self.fit = _Fit("", xf, offset, latency, float(data.get("rms_m", math.nan)), 0)
        self.transform = xf
        self.restored = True
        self.state = "locked"
        self.why = f"restored from {path.name}; the first wearer to follow the headset is checked"
