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

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...errors import MethodError
from ...model.jit import P_TRACKED, P_UNTRACKED, S_INFERRED, Arr, jit
from ...model.vec3 import finite3
from ..base import FloatArray, Stage

__all__ = ["HOLT_PRESETS", "HoltFilter", "HoltParams", "holt_kernel"]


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
                raise MethodError(f"{name} must be in [0, 1], got {v}")
        # Finite and bounded: the SDK's own range is 0-1 m for the radii and a few frames of
        # prediction; inf or 1e308 turns every output into inf or NaN.
        for name, hi in (("prediction", 10.0), ("jitter_radius", 10.0),
                         ("max_deviation_radius", 10.0)):  # fmt: skip
            v = getattr(self, name)
            if not 0 <= v <= hi:
                raise MethodError(f"{name} must be in [0, {hi:g}], got {v}", parameter=name)


HOLT_PRESETS: dict[str, HoltParams] = {
    "default": HoltParams(0.5, 0.5, 0.5, 0.05, 0.04),
    "some-latency": HoltParams(0.5, 0.1, 0.5, 0.1, 0.1),
    "very-smooth": HoltParams(0.7, 0.3, 1.0, 1.0, 1.0),
    "v2-port": HoltParams(0.25, 0.25, 0.25, 0.03, 0.05),
}


@jit
def holt_kernel(raw: Arr, states: Arr, raw_prev: Arr, f: Arr,
                trend: Arr, count: Arr, smoothing: float, correction: float,
                prediction: float, jitter_radius: float, max_deviation: float, out: Arr,
                prov: Arr) -> None:  # fmt: skip
    """One frame of ``(B, J)`` joints; the state arrays are updated in place."""
    s, c, p = smoothing, correction, prediction
    fj, tj, dev = np.empty(3), np.empty(3), np.empty(3)
    n_bodies, n_joints = states.shape
    for b in range(n_bodies):
        for j in range(n_joints):
            valid = finite3(raw, b, j)
            n = count[b, j] if valid else 0
            scale = 2.0 if states[b, j] == S_INFERRED else 1.0
            jr = max(jitter_radius, 1e-4) * scale
            md = max_deviation * scale
            if n == 0:  # the first frame: raw, trend 0
                for k in range(3):
                    fj[k], tj[k] = raw[b, j, k], 0.0
            elif n == 1:  # the second: the mean of the two raws
                for k in range(3):
                    fj[k] = 0.5 * (raw[b, j, k] + raw_prev[b, j, k])
                    tj[k] = c * (fj[k] - f[b, j, k]) + (1 - c) * trend[b, j, k]
            else:  # later: jitter filter, then double exponential smoothing
                d = 0.0
                for k in range(3):
                    d += (raw[b, j, k] - f[b, j, k]) ** 2
                d = math.sqrt(d)
                w = d / jr
                for k in range(3):
                    x = raw[b, j, k] * w + f[b, j, k] * (1 - w) if d <= jr else raw[b, j, k]
                    fj[k] = (1 - s) * x + s * (f[b, j, k] + trend[b, j, k])
                    tj[k] = c * (fj[k] - f[b, j, k]) + (1 - c) * trend[b, j, k]
            dist = 0.0
            for k in range(3):
                dev[k] = fj[k] + p * tj[k] - raw[b, j, k]
                dist += dev[k] ** 2
            dist = math.sqrt(dist)
            pull = md / dist if dist > md else 1.0  # back to within the maximum deviation
            for k in range(3):
                out[b, j, k] = raw[b, j, k] + dev[k] * pull if valid else math.nan
                f[b, j, k] = fj[k] if valid else math.nan
                trend[b, j, k] = tj[k] if valid else 0.0
                raw_prev[b, j, k] = raw[b, j, k]
            count[b, j] = n + 1 if valid else 0
            prov[b, j] = P_TRACKED if valid else P_UNTRACKED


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
        out = np.empty((self.batch, self.n_joints, 3))
        prov = np.empty((self.batch, self.n_joints), dtype=np.uint8)
        holt_kernel(
            np.ascontiguousarray(positions, dtype=np.float64), np.ascontiguousarray(states),
            self.raw_prev, self.f, self.trend, self.count, prm.smoothing, prm.correction,
            prm.prediction, prm.jitter_radius, prm.max_deviation_radius, out, prov,
        )  # fmt: skip
        self.last_out = out
        return out, prov
