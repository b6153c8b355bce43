"""``skelfix stream``: a recording, cleaned, sent to VR engines at its own pace."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..errors import RecordingError
from ..formats import read
from ..model.mapping import to_kinect_v2
from ..model.person import KnownBody
from ..pipeline import clean
from ..scene.room import FloorEstimator, room_frame
from ..sources.replay import paced
from . import Sink

__all__ = ["Sink", "stream"]


def stream(
    path: Path,
    sinks: Sequence[Sink],
    *,
    method: str = "skelfix",
    rate_hz: float | None = None,
    speed: float = 1.0,
    loop: bool = False,
    floor: FloorEstimator | None = None,
    body: KnownBody | None = None,
) -> int:
    """Clean ``path`` and send its first body to every sink; returns the frames sent.
    ``body``: a person known from an earlier session (:func:`skelfix.pipeline.clean_many`)."""
    rec = to_kinect_v2(read(path))
    if not rec.bodies:
        raise RecordingError(f"{path}: no body to stream")
    cleaned = room_frame(clean(rec, method, rate=rate_hz, body=body), floor)
    first = cleaned.bodies[0]
    sent = 0
    for f, t in paced(cleaned.times, speed=speed, loop=loop):
        if first.present[f]:
            for s in sinks:
                s.send(t, first.positions[f])
            sent += 1
    for s in sinks:
        s.close()
    return sent
