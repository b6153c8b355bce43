"""The paper's method (Hoxey & Stephenson): stage 1 (:mod:`.correction`), then stage 2
(:mod:`.kalman`), whose measurement noise comes from stage 1's provenance."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from ...model.jit import P_PREDICTED, P_UNTRACKED, Arr, jit_kernel, jit_noalloc
from ...model.skeleton import Topology
from ..base import FloatArray, Stage
from .correction import BoneCorrection, CorrectionParams, correction_kernel, limb_joints
from .kalman import KalmanParams, KalmanStage, Noise, kalman_kernel

__all__ = [
    "BoneCorrection",
    "CorrectionParams",
    "KalmanParams",
    "KalmanStage",
    "Noise",
    "PaperMethod",
    "limb_joints",
]


@jit_noalloc
def _stage2_noise(prov: Arr, on_est: Arr, by_prov: Arr, estimated: float, active: Arr,
                  sigma: Arr) -> None:  # fmt: skip
    """σ per joint for stage 2: as estimated where stage 1 built on an estimate."""
    n_bodies, n_joints = prov.shape
    for b in range(n_bodies):
        if active[b]:
            for j in range(n_joints):
                sigma[b, j] = estimated if on_est[b, j] else by_prov[prov[b, j]]


@jit_noalloc
def _final_provenance(out: Arr, measured: Arr, active: Arr, prov: Arr) -> None:
    n_bodies, n_joints = measured.shape
    for b in range(n_bodies):
        if not active[b]:
            continue
        for j in range(n_joints):
            if math.isnan(out[b, j, 0]):
                prov[b, j] = P_UNTRACKED
            elif not measured[b, j]:
                prov[b, j] = P_PREDICTED


@jit_kernel
def paper_kernel(t: Arr, positions: Arr, states: Arr, active: Arr, out: Arr, prov: Arr,
                 order: Arr, parents: Arr, limb: Arr, length_sum: Arr,
                 length_count: Arr, last_dir: Arr, last_root: Arr,
                 band: float, feed_tracked: bool, warmup: int, anchor_raw: bool, outside: int,
                 reestimate: bool, corrected: Arr, on_est: Arr,
                 by_prov: Arr, estimated: float, x: Arr,
                 v: Arr, cov: Arr, t_last: Arr, t_meas: Arr,
                 alive: Arr, q: float, max_coast: float, init_var: float,
                 sigma: Arr, measured: Arr) -> None:  # fmt: skip
    """Stage 1, the noise it implies, and stage 2, in one compiled call, for the bodies where
    ``active`` (``corrected``, ``on_est``: stage 1's output; ``sigma``, ``measured``
    ``(B, J)``: scratch)."""
    correction_kernel(positions, states, active, order, parents, limb, length_sum,
                      length_count, last_dir, last_root, band, feed_tracked, warmup, anchor_raw,
                      outside, reestimate, corrected, prov, on_est)  # fmt: skip
    _stage2_noise(prov, on_est, by_prov, estimated, active, sigma)
    kalman_kernel(t, corrected, sigma, active, x, v, cov, t_last, t_meas, alive, q, max_coast,
                  init_var, out, measured)  # fmt: skip
    _final_provenance(out, measured, active, prov)


@jit_noalloc
def paper_frames(times: Arr, positions: Arr, states: Arr, present: Arr, f0: int, f1: int,
                 out: Arr, prov: Arr, rest: tuple[Any, ...]) -> None:  # fmt: skip
    """:func:`paper_kernel` over frames ``f0``..``f1`` of a batch in one compiled call (the
    arrays as :meth:`~skelfix.methods.base.Stage.frames` has them; ``rest``: the kernel's
    arguments after ``prov``)."""
    for f in range(f0, f1):
        paper_kernel(times[:, f], positions[f], states[f], present[:, f], out[:, f], prov[:, f],
                     *rest)  # fmt: skip


class PaperMethod(Stage):
    """Stage 1 then stage 2; stage 2's measurement noise comes from stage 1's provenance."""

    predicts = True
    has_frames = True

    def __init__(
        self,
        topology: Topology,
        correction: CorrectionParams | None = None,
        kalman: KalmanParams | None = None,
        batch: int = 1,
    ) -> None:
        self.correction = BoneCorrection(topology, correction, batch)
        self.kalman = KalmanStage(topology.n_joints, kalman, batch)
        shape = (batch, topology.n_joints)  # the kernel's scratch, made once
        self._scratch = (np.empty(shape), np.empty(shape, dtype=bool))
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

    def _rest(self, corrected: FloatArray, on_est: npt.NDArray[np.bool_]) -> tuple[Any, ...]:
        """The kernel's arguments after ``prov``: stage 1's settings and state, where its
        output goes, stage 2's noise, state and settings, the scratch."""
        k, kp = self.kalman, self.kalman.params
        return (
            *self.correction.kernel_args(), corrected, on_est, kp.noise.prov_table,
            kp.noise.estimated, k.x, k.v, k.cov, k.t_last, k.t_meas, k.alive, kp.accel_psd,
            kp.max_coast_s, kp.init_speed_m_s**2, *self._scratch,
        )  # fmt: skip

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        c, k = self.correction, self.kalman
        corrected = np.empty_like(positions, dtype=np.float64)
        prov = np.empty(states.shape, dtype=np.uint8)
        on_est = np.empty(states.shape, dtype=bool)
        out = np.empty_like(corrected)
        paper_kernel(
            np.ascontiguousarray(t, dtype=np.float64),
            np.ascontiguousarray(positions, dtype=np.float64), np.ascontiguousarray(states),
            self.everyone, out, prov, *self._rest(corrected, on_est),
        )  # fmt: skip
        c.last_out, c.on_estimate = corrected, on_est
        k.last_out = self.last_out = out
        return out, prov

    def frames(self, times: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8],
               present: npt.NDArray[np.bool_], f0: int, f1: int, out: FloatArray,
               prov: npt.NDArray[np.uint8]) -> None:  # fmt: skip
        shape = (self.batch, self.n_joints)  # stage 1's output, each frame afresh
        rest = self._rest(np.empty((*shape, 3)), np.zeros(shape, dtype=bool))
        paper_frames(times, positions, states, present, f0, f1, out, prov, rest)

    def sample(self, t: FloatArray) -> FloatArray:
        return self.kalman.sample(t)

    def motion(self) -> tuple[int, FloatArray]:
        return self.kalman.motion()
