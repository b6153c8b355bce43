"""The One Euro filter (Casiez, Roussel, Vogel, CHI 2012), as MediaPipe applies it to landmarks.

Per coordinate: ``α(fc) = 1 / (1 + τ/Te)`` with ``τ = 1/(2π·fc)`` and ``Te`` the time since the
previous sample (s); the speed is the low-passed derivative (cut-off ``dcutoff`` Hz) and the
position's cut-off is ``fc = mincutoff + β·|speed|`` (Hz). As in MediaPipe, the derivative is taken
against the previous *raw* value (the PyPI ``OneEuroFilter`` uses the previous filtered value).
Defaults: MediaPipe's pose world-landmark settings, ``mincutoff = 0.1``, ``β = 40``,
``dcutoff = 1`` (value scaling off). A missing sample (NaN) gives no output and leaves the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...errors import MethodError
from ...model.jit import P_TRACKED, P_UNTRACKED, Arr, jit_noalloc
from ...model.vec3 import finite3
from ..base import FloatArray, Stage

__all__ = ["OneEuroFilter", "OneEuroParams", "one_euro_alpha", "one_euro_kernel"]


@dataclass(frozen=True)
class OneEuroParams:
    """``mincutoff`` Hz, ``beta`` s/m (per unit speed), ``dcutoff`` Hz."""

    mincutoff: float = 0.1
    beta: float = 40.0
    dcutoff: float = 1.0

    def __post_init__(self) -> None:
        if not self.mincutoff > 0:
            raise MethodError(f"mincutoff must be a positive frequency (Hz), got {self.mincutoff}")
        if not self.dcutoff > 0:
            raise MethodError(f"dcutoff must be a positive frequency (Hz), got {self.dcutoff}")
        if not self.beta >= 0:
            raise MethodError(f"beta must be >= 0, got {self.beta}")


@jit_noalloc
def one_euro_alpha(cutoff_hz: float, te_s: float) -> float:
    """Smoothing factor ``1 / (1 + τ/Te)``, ``τ = 1/(2π·cutoff)``."""
    tau = 1.0 / (2 * math.pi * cutoff_hz)
    return 1.0 / (1.0 + tau / te_s)


@jit_noalloc
def one_euro_kernel(t: Arr, x: Arr, x_prev: Arr, x_hat: Arr,
                    dx_hat: Arr, t_prev: Arr, mincutoff: float, beta: float,
                    dcutoff: float, out: Arr, prov: Arr) -> None:  # fmt: skip
    """One frame of ``(B, J)`` joints, each coordinate filtered on its own; state in place."""
    n_bodies, n_joints = t_prev.shape
    for b in range(n_bodies):
        for j in range(n_joints):
            valid = finite3(x, b, j)
            first = valid and not math.isfinite(t_prev[b, j])
            te = t[b] - t_prev[b, j]
            ok = valid and not first and te > 0
            if first:
                for k in range(3):
                    x_hat[b, j, k], dx_hat[b, j, k] = x[b, j, k], 0.0
            elif ok:
                a_d = one_euro_alpha(dcutoff, te)
                for k in range(3):
                    # The derivative against the previous raw value, as MediaPipe does.
                    dx = (x[b, j, k] - x_prev[b, j, k]) / te
                    dx_hat[b, j, k] = a_d * dx + (1 - a_d) * dx_hat[b, j, k]
                    a = one_euro_alpha(mincutoff + beta * abs(dx_hat[b, j, k]), te)
                    x_hat[b, j, k] = a * x[b, j, k] + (1 - a) * x_hat[b, j, k]
            upd = first or ok
            for k in range(3):
                if upd:
                    x_prev[b, j, k] = x[b, j, k]
                out[b, j, k] = x_hat[b, j, k] if upd else math.nan
            if upd:
                t_prev[b, j] = t[b]
            prov[b, j] = P_TRACKED if upd else P_UNTRACKED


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
        out = np.empty((self.batch, self.n_joints, 3))
        prov = np.empty((self.batch, self.n_joints), dtype=np.uint8)
        one_euro_kernel(
            np.ascontiguousarray(t, dtype=np.float64),
            np.ascontiguousarray(positions, dtype=np.float64), self.x_prev, self.x_hat,
            self.dx_hat, self.t_prev, prm.mincutoff, prm.beta, prm.dcutoff, out, prov,
        )  # fmt: skip
        self.last_out = out
        return out, prov
