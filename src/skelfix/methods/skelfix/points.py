"""The ``skelfix`` kernel's point tests: whether a joint has a position, read by index."""

from __future__ import annotations

import math

from ...model.jit import (
    Arr,
    jit_noalloc,
)


@jit_noalloc
def nan3(x: float, y: float, z: float) -> bool:
    """Whether a point is missing (any coordinate NaN: missing points are NaN by then)."""
    return math.isnan(x) or math.isnan(y) or math.isnan(z)


@jit_noalloc
def is_seen(a: Arr, j: int) -> bool:
    """Whether point ``j`` of ``a`` ``(J, 3)`` is present."""
    return not nan3(a[j, 0], a[j, 1], a[j, 2])


@jit_noalloc
def is_seen_at(a: Arr, bi: int, j: int) -> bool:
    """:func:`seen` for point ``j`` of body ``bi`` of ``a`` ``(B, J, 3)``."""
    return not nan3(a[bi, j, 0], a[bi, j, 1], a[bi, j, 2])
