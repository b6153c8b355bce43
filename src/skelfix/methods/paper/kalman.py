"""Stage 2 (paper §4): a Kalman filter on every joint's 3-D position, with render-time output.

Motion model: constant velocity per axis (:mod:`skelfix.methods.cv`), driven by white
acceleration noise of spectral density ``accel_psd`` (m²/s³); the three axes of a joint share one
2×2 covariance. Measurement noise is a standard deviation per measurement, chosen by the caller
from the joint's tracking state or stage-1 provenance (:class:`Noise`).

- A joint without a measurement is predicted (provenance ``predicted``); after ``max_coast_s``
  without one its output is NaN (a constant-velocity guess diverges: ~0.5 m after 1 s) and the
  filter restarts at the next measurement.
- A joint's first measurement starts it at that position with zero velocity and velocity
  variance ``init_speed_m_s²``.
- :meth:`KalmanStage.sample` gives ``x + v · (t − t_k)`` for any render time ``t ≥ t_k``: output
  at the display's rate between camera frames (the paper's Figure 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ...errors import MethodError
from ...model.jit import (
    P_ESTIMATED,
    P_FITTED,
    P_PREDICTED,
    P_TRACKED,
    P_UNTRACKED,
    S_INFERRED,
    S_TRACKED,
    Arr,
    jit_noalloc,
)
from ..base import JOINT_CV, FloatArray, Stage
from ..cv import cv_predict, cv_start, cv_update

__all__ = ["KalmanParams", "KalmanStage", "Noise", "kalman_kernel", "sample_kernel"]


@dataclass(frozen=True)
class Noise:
    """Measurement standard deviations in metres, by how the measurement was obtained.

    Ordered as ``docs/method.md`` asks: tracked < fitted < estimated < Kinect-inferred.
    """

    tracked: float = 0.005
    fitted: float = 0.006
    estimated: float = 0.03
    inferred: float = 0.05
    #: σ by Kinect state (NaN: no measurement), for stage 2 alone on raw input
    state_table: FloatArray = field(init=False, repr=False, compare=False)
    #: σ by stage-1 provenance (``untracked`` = the camera's inferred guess)
    prov_table: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("tracked", "fitted", "estimated", "inferred"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise MethodError(f"noise {name} must be a positive number of metres, got {v}")
        by_state = np.full(256, np.nan)
        by_state[[S_TRACKED, S_INFERRED]] = [self.tracked, self.inferred]
        by_prov = np.full(256, np.nan)
        codes = [P_TRACKED, P_FITTED, P_ESTIMATED, P_UNTRACKED]
        by_prov[codes] = [self.tracked, self.fitted, self.estimated, self.inferred]
        object.__setattr__(self, "state_table", by_state)
        object.__setattr__(self, "prov_table", by_prov)


@dataclass(frozen=True)
class KalmanParams:
    """Stage-2 settings: ``accel_psd`` m²/s³, ``max_coast_s`` s, ``init_speed_m_s`` m/s."""

    accel_psd: float = 2.0
    max_coast_s: float = 0.5
    init_speed_m_s: float = 1.0
    noise: Noise = Noise()

    def __post_init__(self) -> None:
        if not (np.isfinite(self.accel_psd) and self.accel_psd > 0):
            raise MethodError(f"accel_psd must be positive (m²/s³), got {self.accel_psd}")
        if not self.max_coast_s >= 0:
            raise MethodError(f"max_coast_s must be >= 0 s, got {self.max_coast_s}")
        if not self.init_speed_m_s > 0:
            raise MethodError(f"init_speed_m_s must be positive, got {self.init_speed_m_s}")


@jit_noalloc
def kalman_kernel(
    t: Arr,
    z: Arr,
    sigma: Arr,
    active: Arr,
    x: Arr,
    v: Arr,
    cov: Arr,
    t_last: Arr,
    t_meas: Arr,
    alive: Arr,
    q: float,
    max_coast: float,
    init_var: float,
    out: Arr,
    measured: Arr,
) -> None:
    """One frame for ``(B, J)`` joints: ``t`` ``(B,)`` s, ``z`` ``(B, J, 3)`` m, ``sigma``
    ``(B, J)`` m (NaN: no measurement), for the bodies where ``active`` ``(B,)``. Writes
    ``out`` (NaN where not alive) and ``measured``."""
    n_bodies, n_joints = sigma.shape
    for b in range(n_bodies):
        if not active[b]:
            continue
        dt = t[b] - t_last[b] if not math.isnan(t_last[b]) else 0.0
        for j in range(n_joints):
            s = sigma[b, j]
            has = not math.isnan(s) and not (
                math.isnan(z[b, j, 0]) or math.isnan(z[b, j, 1]) or math.isnan(z[b, j, 2])
            )
            cv_predict(x, v, cov, b, j, dt, q, 1.0)
            if t[b] - t_meas[b, j] > max_coast:
                alive[b, j] = False
            if has and alive[b, j]:
                cv_update(x, v, cov, b, j, z[b, j, 0], z[b, j, 1], z[b, j, 2], s * s)
            elif has:
                cv_start(x, v, cov, b, j, z[b, j, 0], z[b, j, 1], z[b, j, 2], s * s, init_var)
                alive[b, j] = True
            if has:
                t_meas[b, j] = t[b]
            measured[b, j] = has
            for a in range(3):
                out[b, j, a] = x[b, j, a] if alive[b, j] else math.nan
        t_last[b] = t[b]


@jit_noalloc
def sample_kernel(t: Arr, x: Arr, v: Arr, t_last: Arr,
                  alive: Arr, out: Arr) -> None:  # fmt: skip
    """Render-time output ``x + v · (t − t_last)`` (``t`` not before ``t_last``)."""
    n_bodies, n_joints = alive.shape
    for b in range(n_bodies):
        dt = t[b] - t_last[b]
        dt = max(dt, 0.0) if math.isfinite(dt) else 0.0
        for j in range(n_joints):
            for a in range(3):
                out[b, j, a] = x[b, j, a] + v[b, j, a] * dt if alive[b, j] else math.nan


@jit_noalloc
def _raw_provenance(measured: Arr, out: Arr, prov: Arr) -> None:
    n_bodies, n_joints = measured.shape
    for b in range(n_bodies):
        for j in range(n_joints):
            if math.isnan(out[b, j, 0]):
                prov[b, j] = P_UNTRACKED
            else:
                prov[b, j] = P_TRACKED if measured[b, j] else P_PREDICTED


class KalmanStage(Stage):
    """Constant-velocity Kalman filters for ``(B, J)`` joints."""

    STATE = ("x", "v", "cov", "t_last", "t_meas", "alive")
    predicts = True
    x: FloatArray
    v: FloatArray
    cov: FloatArray
    t_last: FloatArray
    t_meas: FloatArray
    alive: npt.NDArray[np.bool_]

    def __init__(self, n_joints: int, params: KalmanParams | None = None, batch: int = 1) -> None:
        self.params = params or KalmanParams()
        super().__init__(n_joints, batch)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64 | np.bool_]]:
        j = self.n_joints
        return {
            "x": np.full((batch, j, 3), np.nan),
            "v": np.zeros((batch, j, 3)),
            "cov": np.zeros((batch, j, 3)),  # p00, p01, p11 per joint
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
        out = np.empty_like(self.x)
        measured = np.empty(sigma.shape, dtype=bool)
        p = self.params
        kalman_kernel(
            np.ascontiguousarray(t, dtype=np.float64), np.ascontiguousarray(z),
            np.ascontiguousarray(sigma, dtype=np.float64), self.everyone, self.x, self.v,
            self.cov, self.t_last,
            self.t_meas, self.alive, p.accel_psd, p.max_coast_s, p.init_speed_m_s**2, out,
            measured,
        )  # fmt: skip
        self.last_out = out
        return out, measured

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        """Stage 2 alone on raw input: noise from the Kinect tracking state."""
        sigma = self.params.noise.state_table[states.astype(np.uint8, copy=False)]
        out, measured = self.update(t, positions, sigma)
        prov = np.empty(measured.shape, dtype=np.uint8)
        _raw_provenance(measured, out, prov)
        return out, prov

    def motion(self) -> tuple[int, FloatArray]:
        """Each alive joint's velocity (:data:`~skelfix.methods.base.JOINT_CV`)."""
        return JOINT_CV, np.where(self.alive[..., None], self.v, 0.0)

    def sample(self, t: FloatArray) -> FloatArray:
        """Render-time output ``x + v · (t − t_last)``; ``t`` ``(B,)`` s, not before ``t_last``."""
        out = np.empty_like(self.x)
        tt = np.ascontiguousarray(np.broadcast_to(t, self.t_last.shape), dtype=np.float64)
        sample_kernel(tt, self.x, self.v, self.t_last, self.alive, out)
        return out
