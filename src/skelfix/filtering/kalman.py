"""Stage 2 (paper §4): a Kalman filter on every joint's 3-D position, with render-time output.

Motion model: constant velocity per axis, state (position, velocity), driven by white
acceleration noise of spectral density ``accel_psd`` (m²/s³), so over a step of ``dt`` seconds

    F = [[1, dt], [0, 1]],   Q = accel_psd · [[dt³/3, dt²/2], [dt²/2, dt]].

The three axes of a joint share one 2×2 covariance (noise is isotropic), so the filter holds
``P`` as three ``(B, J)`` arrays. Measurement noise is a standard deviation per measurement,
chosen by the caller from the joint's tracking state or stage-1 provenance (:class:`Noise`).

- A joint without a measurement is predicted (provenance ``predicted``); after ``max_coast_s``
  without one its output is NaN (a constant-velocity guess diverges: ~0.5 m after 1 s) and the
  filter restarts at the next measurement.
- A joint's first measurement starts it at that position with zero velocity and velocity
  variance ``init_speed_m_s²``.
- :meth:`KalmanStage.sample` gives ``x + v · (t − t_k)`` for any render time ``t ≥ t_k``: output
  at the display's rate between camera frames (the paper's Figure 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .._kernels import kalman_kernel
from ..recording import Provenance, State
from ..stage import Backend, FloatArray, Stage, finite_points, use_compiled

__all__ = ["KalmanParams", "KalmanStage", "Noise"]

_PROVENANCE_ESTIMATED = int(Provenance.ESTIMATED)
_PROVENANCE_FITTED = int(Provenance.FITTED)
_PROVENANCE_PREDICTED = int(Provenance.PREDICTED)
_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)
_STATE_INFERRED = int(State.INFERRED)
_STATE_TRACKED = int(State.TRACKED)


@dataclass(frozen=True)
class Noise:
    """Measurement standard deviations in metres, by how the measurement was obtained.

    Ordered as ``design/method.md`` asks: tracked < fitted < estimated < Kinect-inferred.
    """

    tracked: float = 0.005
    fitted: float = 0.006
    estimated: float = 0.03
    inferred: float = 0.05
    _state_table: FloatArray = field(init=False, repr=False, compare=False)
    prov_table: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("tracked", "fitted", "estimated", "inferred"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"noise {name} must be a positive number of metres, got {v}")

        by_state = np.full(256, np.nan)
        by_state[[_STATE_TRACKED, _STATE_INFERRED]] = [self.tracked, self.inferred]
        by_prov = np.full(256, np.nan)
        codes = [
            _PROVENANCE_TRACKED,
            _PROVENANCE_FITTED,
            _PROVENANCE_ESTIMATED,
            _PROVENANCE_UNTRACKED,
        ]
        by_prov[codes] = [self.tracked, self.fitted, self.estimated, self.inferred]
        object.__setattr__(self, "_state_table", by_state)
        object.__setattr__(self, "prov_table", by_prov)

    def by_state(self, states: npt.NDArray[np.int8]) -> FloatArray:
        """σ per joint from raw Kinect states (NaN for not tracked)."""
        return np.asarray(self._state_table[states.astype(np.uint8, copy=False)])

    def by_provenance(self, prov: npt.NDArray[np.uint8]) -> FloatArray:
        """σ per joint from stage-1 provenance (``untracked`` = the camera's inferred guess)."""
        return np.asarray(self.prov_table[prov])


@dataclass(frozen=True)
class KalmanParams:
    """Stage-2 settings: ``accel_psd`` m²/s³, ``max_coast_s`` s, ``init_speed_m_s`` m/s."""

    accel_psd: float = 2.0
    max_coast_s: float = 0.5
    init_speed_m_s: float = 1.0
    noise: Noise = Noise()

    def __post_init__(self) -> None:
        if not (np.isfinite(self.accel_psd) and self.accel_psd > 0):
            raise ValueError(f"accel_psd must be positive (m²/s³), got {self.accel_psd}")
        if not self.max_coast_s >= 0:
            raise ValueError(f"max_coast_s must be >= 0 s, got {self.max_coast_s}")
        if not self.init_speed_m_s > 0:
            raise ValueError(f"init_speed_m_s must be positive, got {self.init_speed_m_s}")


class KalmanStage(Stage):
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
        backend: Backend = "auto",
    ) -> None:
        self.params = params or KalmanParams()
        self.compiled = use_compiled(backend)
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
        if self.compiled:
            out = np.empty_like(self.x)
            measured = np.empty(sigma.shape, dtype=bool)
            kalman_kernel(
                np.ascontiguousarray(t, dtype=np.float64),
                np.ascontiguousarray(z),
                np.ascontiguousarray(sigma, dtype=np.float64),
                self.x,
                self.v,
                self.p00,
                self.p01,
                self.p11,
                self.t_last,
                self.t_meas,
                self.alive,
                self.params.accel_psd,
                self.params.max_coast_s,
                self.params.init_speed_m_s**2,
                out,
                measured,
            )
            self.last_out = out
            return out, measured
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
        out, has = self.update(t, positions, self.params.noise.by_state(states))
        prov = np.where(has, _PROVENANCE_TRACKED, _PROVENANCE_PREDICTED).astype(np.uint8)
        prov[~finite_points(out)] = _PROVENANCE_UNTRACKED
        return out, prov

    def sample(self, t: FloatArray) -> FloatArray:
        """Render-time output ``x + v · (t − t_last)``; ``t`` ``(B,)`` s, not before ``t_last``."""
        dt = np.maximum(np.asarray(t, dtype=np.float64) - self.t_last, 0.0)
        dt = np.where(np.isfinite(dt), dt, 0.0)
        return np.where(self.alive[..., None], self.x + self.v * dt[:, None, None], np.nan)
