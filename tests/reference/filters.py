"""Numpy reference of the Holt, One Euro and LERP filters.

The vectorised code that was once the definition, kept in tests only to check the compiled
kernels against an independent formulation and to make the golden files
(``tests/golden/make.py``). Not part of the package.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from skelfix.methods.base import FloatArray, finite_points
from skelfix.methods.baselines import HoltFilter, LerpFilter, OneEuroFilter
from skelfix.model.recording import Provenance, State

__all__ = ["ReferenceHolt", "ReferenceLerp", "ReferenceOneEuro"]


def one_euro_alpha(cutoff_hz: FloatArray | float, te_s: FloatArray | float) -> FloatArray:
    """Smoothing factor ``1 / (1 + τ/Te)``, ``τ = 1/(2π·cutoff)``."""
    tau = 1.0 / (2 * np.pi * np.asarray(cutoff_hz, dtype=np.float64))
    return np.asarray(1.0 / (1.0 + tau / np.asarray(te_s, dtype=np.float64)), dtype=np.float64)


_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)
_STATE_INFERRED = int(State.INFERRED)


def _norm(v: FloatArray) -> FloatArray:
    out: FloatArray = np.sqrt(np.einsum("...i,...i->...", v, v))
    return out


class ReferenceHolt(HoltFilter):
    """The same state, stepped by numpy."""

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


_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)


class ReferenceOneEuro(OneEuroFilter):
    """The same state, stepped by numpy."""

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        prm = self.params
        x = positions
        valid = finite_points(x)
        first = valid & ~np.isfinite(self.t_prev)
        te = (t[:, None] - self.t_prev)[..., None]
        te = np.where(te > 0, te, np.nan)
        with np.errstate(invalid="ignore"):
            dx = (x - self.x_prev) / te
            a_d = one_euro_alpha(prm.dcutoff, te)
            dx_hat = a_d * dx + (1 - a_d) * self.dx_hat
            cutoff = prm.mincutoff + prm.beta * np.abs(dx_hat)
            a = one_euro_alpha(cutoff, te)
            x_hat = a * x + (1 - a) * self.x_hat
        ok = (valid & ~first & np.isfinite(te[..., 0]))[..., None]
        f3 = first[..., None]
        self.x_hat = np.where(ok, x_hat, np.where(f3, x, self.x_hat))
        self.dx_hat = np.where(ok, dx_hat, np.where(f3, 0.0, self.dx_hat))
        upd = valid & (first | ok[..., 0])
        self.x_prev = np.where(upd[..., None], x, self.x_prev)
        self.t_prev = np.where(upd, t[:, None], self.t_prev)
        out = np.where(upd[..., None], self.x_hat, np.nan)
        self.last_out = out
        return out, np.where(upd, _PROVENANCE_TRACKED, _PROVENANCE_UNTRACKED).astype(np.uint8)


_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)


class ReferenceLerp(LerpFilter):
    """The same state, stepped by numpy."""

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        valid = finite_points(positions)[..., None]
        a = self.params.alpha
        new = np.where(np.isfinite(self.y), self.y + a * (positions - self.y), positions)
        self.y = np.where(valid, new, self.y)
        out = np.where(valid, self.y, np.nan)
        self.last_out = out
        return out, np.where(valid[..., 0], _PROVENANCE_TRACKED, _PROVENANCE_UNTRACKED).astype(
            np.uint8
        )
