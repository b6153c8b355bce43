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
"""

from __future__ import annotations

from ._jit import Arr, jit_inline

__all__ = ["cv_predict", "cv_start", "cv_update"]


@jit_inline
def cv_predict(x: Arr, v: Arr, cov: Arr, dt: float, q: float,
               decay: float) -> None:  # fmt: skip
    """Predict ``x`` ``(3,)``, ``v`` ``(3,)`` and ``cov`` ``(3,)`` by ``dt`` s, in place."""
    for k in range(3):
        x[k] = x[k] + v[k] * dt
        v[k] = v[k] * decay
    p00, p01, p11 = cov[0], cov[1], cov[2]
    cov[0] = p00 + dt * (2 * p01 + dt * p11) + q * dt**3 / 3
    cov[1] = (p01 + dt * p11 + q * dt**2 / 2) * decay
    cov[2] = (p11 + q * dt) * decay**2


@jit_inline
def cv_update(x: Arr, v: Arr, cov: Arr, z: Arr, r: float) -> None:
    """Update with the measurement ``z`` ``(3,)`` m of variance ``r`` m², in place."""
    s = cov[0] + r
    k0, k1 = cov[0] / s, cov[1] / s
    for k in range(3):
        innov = z[k] - x[k]
        x[k] = x[k] + k0 * innov
        v[k] = v[k] + k1 * innov
    p01 = cov[1]
    cov[2] = cov[2] - k1 * p01
    cov[1] = (1 - k0) * p01
    cov[0] = (1 - k0) * cov[0]


@jit_inline
def cv_start(x: Arr, v: Arr, cov: Arr, z: Arr, r: float,
             init_var: float) -> None:  # fmt: skip
    """Start the filter at ``z`` with zero velocity, in place."""
    for k in range(3):
        x[k] = z[k]
        v[k] = 0.0
    cov[0], cov[1], cov[2] = r, 0.0, init_var
