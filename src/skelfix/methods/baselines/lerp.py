"""Amethyst / KinectToVR position smoothing: ``out ← out + α · (raw − out)`` each update.

``α = 0.31`` by default (Amethyst's). The first valid sample is passed through; a missing sample
(NaN) gives no output and leaves the state as it was.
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

__all__ = ["LerpFilter", "LerpParams", "lerp_kernel"]


@dataclass(frozen=True)
class LerpParams:
    alpha: float = 0.31

    def __post_init__(self) -> None:
        if not 0 < self.alpha <= 1:
            raise MethodError(f"alpha must be in (0, 1], got {self.alpha}")


@jit_noalloc
def lerp_kernel(x: Arr, y: Arr, alpha: float, out: Arr,
                prov: Arr) -> None:  # fmt: skip
    """One frame of ``(B, J)`` joints; the state ``y`` in place."""
    n_bodies, n_joints = prov.shape
    for b in range(n_bodies):
        for j in range(n_joints):
            valid = finite3(x, b, j)
            for k in range(3):
                if valid:
                    old = y[b, j, k]
                    y[b, j, k] = (
                        old + alpha * (x[b, j, k] - old) if math.isfinite(old) else x[b, j, k]
                    )
                out[b, j, k] = y[b, j, k] if valid else math.nan
            prov[b, j] = P_TRACKED if valid else P_UNTRACKED


class LerpFilter(Stage):
    STATE = ("y",)
    y: FloatArray

    def __init__(self, n_joints: int, params: LerpParams | None = None, batch: int = 1) -> None:
        self.params = params or LerpParams()
        super().__init__(n_joints, batch)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64]]:
        return {"y": np.full((batch, self.n_joints, 3), np.nan)}

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        out = np.empty((self.batch, self.n_joints, 3))
        prov = np.empty((self.batch, self.n_joints), dtype=np.uint8)
        lerp_kernel(np.ascontiguousarray(positions, dtype=np.float64), self.y, self.params.alpha,
                    out, prov)  # fmt: skip
        self.last_out = out
        return out, prov
