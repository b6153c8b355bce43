"""Numpy reference of the paper's stage 2 and the whole paper method.

The vectorised code that was once the definition, kept in tests only to check the compiled
kernels against an independent formulation and to make the golden files
(``tests/golden/make.py``). Not part of the package.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from skelfix.methods.base import FloatArray, Stage, finite_points
from skelfix.methods.paper import KalmanParams
from skelfix.model.recording import Provenance, State
from skelfix.model.skeleton import Topology

from .bones import ReferenceBones

__all__ = ["ReferenceKalman", "ReferencePaper"]

_PROVENANCE_ESTIMATED = int(Provenance.ESTIMATED)
_PROVENANCE_FITTED = int(Provenance.FITTED)
_PROVENANCE_PREDICTED = int(Provenance.PREDICTED)
_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)
_STATE_INFERRED = int(State.INFERRED)
_STATE_TRACKED = int(State.TRACKED)


class ReferenceKalman(Stage):
    """Constant-velocity Kalman filters for ``(B, J)`` joints."""

    STATE = ("x", "v", "p00", "p01", "p11", "t_last", "t_meas", "alive")
    predicts = True
    x: FloatArray
    v: FloatArray
    p00: FloatArray
    p01: FloatArray
    p11: FloatArray
    t_last: FloatArray
    t_meas: FloatArray
    alive: npt.NDArray[np.bool_]

    def __init__(
        self,
        n_joints: int,
        params: KalmanParams | None = None,
        batch: int = 1,
    ) -> None:
        self.params = params or KalmanParams()
        super().__init__(n_joints, batch)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64 | np.bool_]]:
        j = self.n_joints
        return {
            "x": np.full((batch, j, 3), np.nan),
            "v": np.zeros((batch, j, 3)),
            "p00": np.zeros((batch, j)),
            "p01": np.zeros((batch, j)),
            "p11": np.zeros((batch, j)),
            "t_last": np.full(batch, np.nan),  # time of the last step, per body
            "t_meas": np.full((batch, j), np.nan),  # time of each joint's last measurement
            "alive": np.zeros((batch, j), dtype=bool),
        }

    def update(
        self, t: FloatArray, z: FloatArray, sigma: FloatArray
    ) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
        """Predict to ``t`` ``(B,)``, then update with ``z`` ``(B, J, 3)`` of std ``sigma``.

        ``sigma`` ``(B, J)`` metres; NaN there (or in ``z``) means no measurement. Returns the
        filtered positions ``(B, J, 3)`` (NaN where the joint is not alive) and ``(B, J)``
        "measured" flags.
        """
        q = self.params.accel_psd
        has = np.isfinite(sigma) & finite_points(z)
        dt = np.where(np.isfinite(self.t_last), t - self.t_last, 0.0)[:, None]  # (B, 1)
        # Predict every alive joint.
        self.x = self.x + self.v * dt[..., None]
        p11 = self.p11
        self.p00 = self.p00 + dt * (2 * self.p01 + dt * p11) + q * dt**3 / 3
        self.p01 = self.p01 + dt * p11 + q * dt**2 / 2
        self.p11 = p11 + q * dt
        # Joints coasting too long die; new measurements (re)start dead joints.
        coast = t[:, None] - self.t_meas
        self.alive &= ~(coast > self.params.max_coast_s)
        r = np.where(has, sigma, 1.0) ** 2
        start = has & ~self.alive
        upd = has & self.alive
        s = self.p00 + r
        k0 = np.where(upd, self.p00 / s, 0.0)
        k1 = np.where(upd, self.p01 / s, 0.0)
        innov = np.where(upd[..., None], z - self.x, 0.0)
        self.x = self.x + k0[..., None] * innov
        self.v = self.v + k1[..., None] * innov
        p01 = self.p01
        self.p11 = self.p11 - k1 * p01
        self.p01 = (1 - k0) * p01
        self.p00 = (1 - k0) * self.p00
        if start.any():
            s3 = start[..., None]
            self.x = np.where(s3, z, self.x)
            self.v = np.where(s3, 0.0, self.v)
            self.p00 = np.where(start, r, self.p00)
            self.p01 = np.where(start, 0.0, self.p01)
            self.p11 = np.where(start, self.params.init_speed_m_s**2, self.p11)
            self.alive = self.alive | start
        self.t_meas = np.where(has, t[:, None], self.t_meas)
        self.t_last = t.astype(np.float64).copy()
        out = np.where(self.alive[..., None], self.x, np.nan)
        self.last_out = out
        return out, has

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        """Stage 2 alone on raw input: noise from the Kinect tracking state."""
        out, has = self.update(
            t, positions, self.params.noise.state_table[states.astype(np.uint8, copy=False)]
        )
        prov = np.where(has, _PROVENANCE_TRACKED, _PROVENANCE_PREDICTED).astype(np.uint8)
        prov[~finite_points(out)] = _PROVENANCE_UNTRACKED
        return out, prov

    def sample(self, t: FloatArray) -> FloatArray:
        """Render-time output ``x + v · (t − t_last)``; ``t`` ``(B,)`` s, not before ``t_last``."""
        dt = np.maximum(np.asarray(t, dtype=np.float64) - self.t_last, 0.0)
        dt = np.where(np.isfinite(dt), dt, 0.0)
        return np.where(self.alive[..., None], self.x + self.v * dt[:, None, None], np.nan)


class ReferencePaper(Stage):
    """Stage 1 then stage 2, stage 2's noise from stage 1's provenance."""

    predicts = True

    def __init__(self, topology: Topology, kalman: KalmanParams | None = None) -> None:
        self.correction = ReferenceBones(topology)
        self.kalman = ReferenceKalman(topology.n_joints, kalman)
        super().__init__(topology.n_joints, 1)

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        corrected, prov = self.correction.step(t, positions, states)
        noise = self.kalman.params.noise
        sigma = np.where(self.correction.on_estimate, noise.estimated, noise.prov_table[prov])
        out, measured = self.kalman.update(t, corrected, sigma)
        prov = np.where(measured, prov, _PROVENANCE_PREDICTED).astype(np.uint8)
        prov[~finite_points(out)] = _PROVENANCE_UNTRACKED
        self.last_out = out
        return out, prov

    def sample(self, t: FloatArray) -> FloatArray:
        return self.kalman.sample(t)
