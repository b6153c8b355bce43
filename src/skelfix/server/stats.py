"""Live figures of the service and the capture loop: percentiles and rates for ``/metrics``."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["p50_p99", "percentile", "rate_hz"]


def percentile(values: Iterable[float], q: float, digits: int | None = None) -> float | None:
    """The ``q``-th percentile of live figures (latencies, ms), ``None`` when there are none."""
    v = np.fromiter(values, dtype=np.float64)
    if v.size == 0:
        return None
    out = float(np.percentile(v, q))
    return round(out, digits) if digits is not None else out


def p50_p99(values: Iterable[float], digits: int | None = None) -> dict[str, float | None]:
    """``{"p50", "p99"}`` of live figures, as ``/metrics`` shows them."""
    v = list(values)
    return {"p50": percentile(v, 50, digits), "p99": percentile(v, 99, digits)}


def rate_hz(times: Sequence[float]) -> float:
    """Events per second over a window of their (monotonic) times; 0 with fewer than two."""
    if len(times) < 2:
        return 0.0
    span = times[-1] - times[0]
    return (len(times) - 1) / span if span > 0 else 0.0
