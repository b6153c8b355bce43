"""Scalar 3-vector helpers for the kernels (compiled with them; see :mod:`._jit`)."""

from __future__ import annotations

import math

from ._jit import Arr, jit_inline

__all__ = ["dot3", "finite3", "norm3", "unit3"]


@jit_inline
def finite3(a: Arr) -> bool:
    """Whether all three coordinates of ``a`` are finite (not NaN, not ±inf)."""
    return math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])


@jit_inline
def norm3(a: Arr) -> float:
    return float(math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]))


@jit_inline
def unit3(a: Arr, out: Arr) -> float:
    """``out`` = ``a`` / |a| (zero stays zero; ``out`` may be ``a``); returns |a|."""
    n = norm3(a)
    d = n if n > 1e-9 else 1.0
    for k in range(3):
        out[k] = a[k] / d
    return n


@jit_inline
def dot3(a: Arr, b: Arr) -> float:
    return float(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
