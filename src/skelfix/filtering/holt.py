"""The Kinect SDK's Holt double-exponential joint filter (Microsoft sample ``KinectJointFilter``).

Per joint, implemented from its published description (``design/facts.md``):

- an invalid raw position (NaN here; the SDK's (0, 0, 0)) resets the joint's history and is
  passed through (no output);
- the first valid frame outputs the raw position with trend 0; the second outputs the mean of the
  two raw positions, trend ``c · Δ + (1 − c) · trend``;
- later frames: jitter filter — ``d = |raw − f_prev|``; if ``d ≤ J`` the input is
  ``raw · d/J + f_prev · (1 − d/J)``, else ``raw`` (``J`` floored at 0.1 mm); smoothing —
  ``f = (1 − s) · jittered + s · (f_prev + trend_prev)``, ``trend = c · (f − f_prev) + (1 − c) ·
  trend_prev``;
- output ``f + p · trend``, pulled back to within ``maxDeviationRadius`` of the raw position; the
  history keeps ``f``;
- ``Inferred`` joints use double the jitter radius and the maximum deviation.

Parameter sets (smoothing s, correction c, prediction p, jitter radius J m, max deviation m):
:data:`HOLT_PRESETS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..recording import Provenance, State
from ..stage import FloatArray, Stage, finite_points

__all__ = ["HOLT_PRESETS", "HoltFilter", "HoltParams"]

_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)
_STATE_INFERRED = int(State.INFERRED)


@dataclass(frozen=True)
class HoltParams:
    smoothing: float = 0.5
    correction: float = 0.5
    prediction: float = 0.5
    jitter_radius: float = 0.05
    max_deviation_radius: float = 0.04

    def __post_init__(self) -> None:
        for name in ("smoothing", "correction"):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
        for name in ("prediction", "jitter_radius", "max_deviation_radius"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


HOLT_PRESETS: dict[str, HoltParams] = {
    "default": HoltParams(0.5, 0.5, 0.5, 0.05, 0.04),
    "some-latency": HoltParams(0.5, 0.1, 0.5, 0.1, 0.1),
    "very-smooth": HoltParams(0.7, 0.3, 1.0, 1.0, 1.0),
    "v2-port": HoltParams(0.25, 0.25, 0.25, 0.03, 0.05),
}


def _norm(v: FloatArray) -> FloatArray:
    out: FloatArray = np.sqrt(np.einsum("...i,...i->...", v, v))
    return out


class HoltFilter(Stage):
    STATE = ("raw_prev", "f", "trend", "count")
    raw_prev: FloatArray
    f: FloatArray
    trend: FloatArray
    count: npt.NDArray[np.int64]

    def __init__(self, n_joints: int, params: HoltParams | None = None, batch: int = 1) -> None:
        self.params = params or HOLT_PRESETS["default"]
        super().__init__(n_joints, batch)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64 | np.int64]]:
        j = self.n_joints
        return {
            "raw_prev": np.full((batch, j, 3), np.nan),
            "f": np.full((batch, j, 3), np.nan),
            "trend": np.zeros((batch, j, 3)),
            "count": np.zeros((batch, j), dtype=np.int64),
        }

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        prm = self.params
        raw = positions
        valid = finite_points(raw)
        self.count = np.where(valid, self.count, 0)
        inferred = (states == _STATE_INFERRED)[..., None]
        jr = np.maximum(prm.jitter_radius, 1e-4) * np.where(inferred, 2.0, 1.0)
        md = prm.max_deviation_radius * np.where(inferred, 2.0, 1.0)
        s, c, p = prm.smoothing, prm.correction, prm.prediction
        f_prev, tr_prev = self.f, self.trend
        # Frame 0: raw, trend 0.
        f0, tr0 = raw, np.zeros_like(raw)
        # Frame 1: mean of the two raws.
        f1 = 0.5 * (raw + self.raw_prev)
        tr1 = c * (f1 - f_prev) + (1 - c) * tr_prev
        # Later frames: jitter filter, then double exponential smoothing.
        d = _norm(raw - f_prev)[..., None]
        with np.errstate(invalid="ignore"):
            w = d / jr
            jittered = np.where(d <= jr, raw * w + f_prev * (1 - w), raw)
        f2 = (1 - s) * jittered + s * (f_prev + tr_prev)
        tr2 = c * (f2 - f_prev) + (1 - c) * tr_prev
        n = self.count[..., None]
        f = np.where(n == 0, f0, np.where(n == 1, f1, f2))
        tr = np.where(n == 0, tr0, np.where(n == 1, tr1, tr2))
        pred = f + p * tr
        dev = pred - raw
        dist = _norm(dev)[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            k = np.where(dist > md, md / dist, 1.0)
        out = raw + dev * k
        self.f = np.where(valid[..., None], f, np.nan)
        self.trend = np.where(valid[..., None], tr, 0.0)
        self.raw_prev = raw.copy()
        self.count = np.where(valid, self.count + 1, 0)
        out = np.where(valid[..., None], out, np.nan)
        self.last_out = out
        return out, np.where(valid, _PROVENANCE_TRACKED, _PROVENANCE_UNTRACKED).astype(np.uint8)
