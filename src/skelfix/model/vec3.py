"""Scalar 3-vector helpers for the kernels (compiled with them; see :mod:`._jit`).

Points are read by index (``a[b, j, k]``) and vectors passed as three numbers: compiled, a slice
such as ``a[b, j]`` is a new array view with a reference count taken and given back, which in a
per-joint loop costs more than the arithmetic.
"""

from __future__ import annotations

import math

from .jit import Arr, jit_noalloc

__all__ = ["finite3", "norm", "unit"]


@jit_noalloc
def finite3(a: Arr, b: int, j: int) -> bool:
    """Whether point ``j`` of body ``b`` of ``a`` ``(B, J, 3)`` is finite."""
    return math.isfinite(a[b, j, 0]) and math.isfinite(a[b, j, 1]) and math.isfinite(a[b, j, 2])


@jit_noalloc
def norm(x: float, y: float, z: float) -> float:
    return float(math.sqrt(x * x + y * y + z * z))


@jit_noalloc
def unit(x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """The unit vector along ``(x, y, z)`` and the length (a length ≤ 1e-9 is left as is)."""
    n = norm(x, y, z)
    inv = 1.0 / n if n > 1e-9 else 1.0
    return x * inv, y * inv, z * inv, n
