"""The constant-velocity Kalman filter of one point, the one definition every method uses.

State: a 3-D position (or bone vector) ``x`` and its velocity ``v``; the three axes share one
isotropic 2×2 covariance held as ``cov = [p00, p01, p11]`` (m², m²/s, m²/s²). Over a step of
``dt`` seconds, with white acceleration noise of spectral density ``q`` (m²/s³) and a velocity
decay factor ``decay`` (1 = none; < 1 lets an unmeasured point's velocity die out)::

    x ← x + v·dt,   v ← decay·v
    F = [[1, dt], [0, decay]],   P ← F P Fᵀ + q·[[dt³/3, dt²/2·decay], [dt²/2·decay, dt·decay²]]

A measurement ``z`` of variance ``r`` (m²) updates with the gains ``k0 = p00/(p00 + r)``,
``k1 = p01/(p00 + r)``. A point's first measurement starts it at ``z`` with zero velocity,
``p00 = r`` and velocity variance ``init_var``. Used by the paper's stage 2
(:mod:`skelfix.methods.paper.kalman`) and by the ``skelfix`` tracker
(:mod:`skelfix.methods.skelfix.kernel`).

Each helper works on point ``j`` of body ``b`` of the ``(B, J, 3)`` state arrays, by index, and
takes the measurement as three numbers: compiled, a slice such as ``x[b, j]`` would be a new
array view (a reference count taken and given back) per point per frame, most of a kernel's time.
"""

from __future__ import annotations

from ..model.jit import Arr, jit_noalloc

__all__ = ["cv_predict", "cv_start", "cv_update"]


@jit_noalloc
def cv_predict(x: Arr, v: Arr, cov: Arr, b: int, j: int, dt: float, q: float,
               decay: float) -> None:  # fmt: skip
    for k in range(3):
        x[b, j, k] = x[b, j, k] + v[b, j, k] * dt
        v[b, j, k] = v[b, j, k] * decay
    p00, p01, p11 = cov[b, j, 0], cov[b, j, 1], cov[b, j, 2]
    cov[b, j, 0] = p00 + dt * (2 * p01 + dt * p11) + q * (dt * dt * dt) / 3
    cov[b, j, 1] = (p01 + dt * p11 + q * (dt * dt) / 2) * decay
    cov[b, j, 2] = (p11 + q * dt) * (decay * decay)


@jit_noalloc
def cv_update(x: Arr, v: Arr, cov: Arr, b: int, j: int, z0: float, z1: float, z2: float,
              r: float) -> None:  # fmt: skip
    inv_s = 1.0 / (cov[b, j, 0] + r)
    k0, k1 = cov[b, j, 0] * inv_s, cov[b, j, 1] * inv_s
    for k in range(3):
        innov = (z0 if k == 0 else z1 if k == 1 else z2) - x[b, j, k]
        x[b, j, k] = x[b, j, k] + k0 * innov
        v[b, j, k] = v[b, j, k] + k1 * innov
    p01 = cov[b, j, 1]
    cov[b, j, 2] = cov[b, j, 2] - k1 * p01
    cov[b, j, 1] = (1 - k0) * p01
    cov[b, j, 0] = (1 - k0) * cov[b, j, 0]


@jit_noalloc
def cv_start(x: Arr, v: Arr, cov: Arr, b: int, j: int, z0: float, z1: float, z2: float,
             r: float, init_var: float) -> None:  # fmt: skip
    x[b, j, 0], x[b, j, 1], x[b, j, 2] = z0, z1, z2
    v[b, j, 0], v[b, j, 1], v[b, j, 2] = 0.0, 0.0, 0.0
    cov[b, j, 0], cov[b, j, 1], cov[b, j, 2] = r, 0.0, init_var
