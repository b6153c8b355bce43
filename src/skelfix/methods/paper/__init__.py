"""The paper's method (Hoxey & Stephenson): stage 1 (:mod:`.correction`), then stage 2
(:mod:`.kalman`), whose measurement noise comes from stage 1's provenance."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from ...skeleton import Topology
from .._jit import P_PREDICTED, P_UNTRACKED, jit
from ..base import FloatArray, Stage
from .correction import BoneCorrection, CorrectionParams, limb_joints
from .kalman import KalmanParams, KalmanStage, Noise

__all__ = [
    "BoneCorrection",
    "CorrectionParams",
    "KalmanParams",
    "KalmanStage",
    "Noise",
    "PaperMethod",
    "limb_joints",
]


@jit
def _stage2_noise(prov: np.ndarray, on_est: np.ndarray, by_prov: np.ndarray, estimated: float,
                  sigma: np.ndarray) -> None:  # fmt: skip
    """σ per joint for stage 2: as estimated where stage 1 built on an estimate."""
    n_bodies, n_joints = prov.shape
    for b in range(n_bodies):
        for j in range(n_joints):
            sigma[b, j] = estimated if on_est[b, j] else by_prov[prov[b, j]]


@jit
def _final_provenance(out: np.ndarray, measured: np.ndarray, prov: np.ndarray) -> None:
    n_bodies, n_joints = measured.shape
    for b in range(n_bodies):
        for j in range(n_joints):
            if math.isnan(out[b, j, 0]):
                prov[b, j] = P_UNTRACKED
            elif not measured[b, j]:
                prov[b, j] = P_PREDICTED


class PaperMethod(Stage):
    """Stage 1 then stage 2; stage 2's measurement noise comes from stage 1's provenance."""

    predicts = True

    def __init__(
        self,
        topology: Topology,
        correction: CorrectionParams | None = None,
        kalman: KalmanParams | None = None,
        batch: int = 1,
    ) -> None:
        self.correction = BoneCorrection(topology, correction, batch)
        self.kalman = KalmanStage(topology.n_joints, kalman, batch)
        super().__init__(topology.n_joints, batch)

    def reset(self) -> None:
        if hasattr(self, "kalman"):
            self.correction.reset()
            self.kalman.reset()
        self.last_out = np.full((self.batch, self.n_joints, 3), np.nan)

    def reset_rows(self, rows: npt.NDArray[np.bool_]) -> None:
        self.correction.reset_rows(rows)
        self.kalman.reset_rows(rows)

    def snapshot(self) -> dict[str, Any]:
        return {"c": self.correction.snapshot(), "k": self.kalman.snapshot()}

    def restore(self, snap: dict[str, Any], rows: npt.NDArray[np.bool_]) -> None:
        self.correction.restore(snap["c"], rows)
        self.kalman.restore(snap["k"], rows)

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        c, k = self.correction, self.kalman
        corrected, prov = c.step(t, positions, states)
        noise = k.params.noise
        sigma = np.empty(prov.shape)
        _stage2_noise(prov, c.on_estimate, noise.prov_table, noise.estimated, sigma)
        out, measured = k.update(t, corrected, sigma)
        _final_provenance(out, measured, prov)
        self.last_out = out
        return out, prov

    def sample(self, t: FloatArray) -> FloatArray:
        return self.kalman.sample(t)
