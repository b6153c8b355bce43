"""Amethyst / KinectToVR position smoothing: ``out ← out + α · (raw − out)`` each update.

``α = 0.31`` by default (Amethyst's). The first valid sample is passed through; a missing sample
(NaN) gives no output and leaves the state as it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..recording import Provenance
from ..stage import FloatArray, Stage, finite_points

__all__ = ["LerpFilter", "LerpParams"]

_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)


@dataclass(frozen=True)
class LerpParams:
    alpha: float = 0.31

    def __post_init__(self) -> None:
        if not 0 < self.alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")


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
        valid = finite_points(positions)[..., None]
        a = self.params.alpha
        new = np.where(np.isfinite(self.y), self.y + a * (positions - self.y), positions)
        self.y = np.where(valid, new, self.y)
        out = np.where(valid, self.y, np.nan)
        self.last_out = out
        return out, np.where(valid[..., 0], _PROVENANCE_TRACKED, _PROVENANCE_UNTRACKED).astype(
            np.uint8
        )
