"""The One Euro filter (Casiez, Roussel, Vogel, CHI 2012), as MediaPipe applies it to landmarks.

Per coordinate: ``α(fc) = 1 / (1 + τ/Te)`` with ``τ = 1/(2π·fc)`` and ``Te`` the time since the
previous sample (s); the speed is the low-passed derivative (cut-off ``dcutoff`` Hz) and the
position's cut-off is ``fc = mincutoff + β·|speed|`` (Hz). As in MediaPipe, the derivative is taken
against the previous *raw* value (the PyPI ``OneEuroFilter`` uses the previous filtered value).
Defaults: MediaPipe's pose world-landmark settings, ``mincutoff = 0.1``, ``β = 40``,
``dcutoff = 1`` (value scaling off). A missing sample (NaN) gives no output and leaves the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..recording import Provenance
from ..stage import FloatArray, Stage, finite_points

__all__ = ["OneEuroFilter", "OneEuroParams", "one_euro_alpha"]

_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)


@dataclass(frozen=True)
class OneEuroParams:
    """``mincutoff`` Hz, ``beta`` s/m (per unit speed), ``dcutoff`` Hz."""

    mincutoff: float = 0.1
    beta: float = 40.0
    dcutoff: float = 1.0

    def __post_init__(self) -> None:
        if not self.mincutoff > 0:
            raise ValueError(f"mincutoff must be a positive frequency (Hz), got {self.mincutoff}")
        if not self.dcutoff > 0:
            raise ValueError(f"dcutoff must be a positive frequency (Hz), got {self.dcutoff}")
        if not self.beta >= 0:
            raise ValueError(f"beta must be >= 0, got {self.beta}")


def one_euro_alpha(cutoff_hz: FloatArray | float, te_s: FloatArray | float) -> FloatArray:
    """Smoothing factor ``1 / (1 + τ/Te)``, ``τ = 1/(2π·cutoff)``."""
    tau = 1.0 / (2 * np.pi * np.asarray(cutoff_hz, dtype=np.float64))
    return np.asarray(1.0 / (1.0 + tau / np.asarray(te_s, dtype=np.float64)), dtype=np.float64)


class OneEuroFilter(Stage):
    STATE = ("x_prev", "x_hat", "dx_hat", "t_prev")
    x_prev: FloatArray
    x_hat: FloatArray
    dx_hat: FloatArray
    t_prev: FloatArray

    def __init__(self, n_joints: int, params: OneEuroParams | None = None, batch: int = 1) -> None:
        self.params = params or OneEuroParams()
        super().__init__(n_joints, batch)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64]]:
        j = self.n_joints
        return {
            "x_prev": np.full((batch, j, 3), np.nan),
            "x_hat": np.full((batch, j, 3), np.nan),
            "dx_hat": np.zeros((batch, j, 3)),
            "t_prev": np.full((batch, j), np.nan),
        }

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
