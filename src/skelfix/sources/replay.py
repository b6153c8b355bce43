"""Replaying a recording in real time: one schedule, used by ``serve --replay``, the simulated
source, ``skelfix send`` and ``skelfix stream``.

A frame at time ``t`` (s) is due ``(t − t0) / speed`` seconds after the replay starts
(``speed`` 0: as fast as possible). Looped, each pass follows the last after one frame gap
(``gap_s``) and its times go on from there, so time never goes backwards. Due times are from
one start, not re-based per frame, so the replay does not drift behind its own clock.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Iterator, Sequence

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..model.recording import Recording

__all__ = ["apaced", "frames", "paced", "schedule"]

#: one frame at 30 Hz: the gap between two passes of a looped replay
GAP_S = 1.0 / 30


def schedule(
    times: Sequence[float] | npt.NDArray[np.float64],
    *,
    speed: float = 1.0,
    loop: bool = False,
    gap_s: float = GAP_S,
) -> Iterator[tuple[int, float, float]]:
    """``(frame index, output time from 0 s, due seconds after the start)`` for every frame,
    pass after pass when ``loop``."""
    if not speed >= 0:
        raise ConfigError(f"speed must be >= 0 (0: as fast as possible), got {speed}")
    ts = np.asarray(times, dtype=np.float64)
    if ts.size == 0:
        return
    t0 = float(ts[0])
    span = float(ts[-1]) - t0 + gap_s
    n_pass = 0
    while True:
        for i, t in enumerate(ts):
            t_out = n_pass * span + (float(t) - t0)
            yield i, t_out, (t_out / speed if speed > 0 else 0.0)
        if not loop:
            return
        n_pass += 1


def paced(
    times: Sequence[float] | npt.NDArray[np.float64], **kw: float | bool
) -> Iterator[tuple[int, float]]:
    """:func:`schedule`, sleeping until each frame is due: ``(frame index, output time)``."""
    start = time.monotonic()
    for i, t_out, due in schedule(times, **kw):  # type: ignore[arg-type]
        delay = start + due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        yield i, t_out


async def apaced(
    times: Sequence[float] | npt.NDArray[np.float64], **kw: float | bool
) -> AsyncIterator[tuple[int, float]]:
    """:func:`paced` for asyncio (awaits instead of sleeping)."""
    start = time.monotonic()
    for i, t_out, due in schedule(times, **kw):  # type: ignore[arg-type]
        delay = start + due - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)
        yield i, t_out


def frames(
    rec: Recording,
) -> list[dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]]]:
    """Per frame, the bodies present: ``{id: (positions (J, 3) m, states (J,))}``."""
    return [
        {b.id: (b.positions[f], b.states[f]) for b in rec.bodies if b.present[f]}
        for f in range(rec.n_frames)
    ]
