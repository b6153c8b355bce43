"""``serve --record``: the raw and the cleaned streams appended as skelfix CSV."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from ..formats.table import TableWriter
from ..model.skeleton import KINECT_V2
from ..pipeline import BodyFrame

__all__ = ["Recorder"]

log = logging.getLogger(__name__)


class Recorder:
    """Appends the raw and the cleaned streams as skelfix CSV (``formats.table``), flushed at
    least every second."""

    def __init__(self, path: Path) -> None:
        stem = path.with_suffix("")
        self.paths = (Path(f"{stem}.raw.csv"), Path(f"{stem}.clean.csv"))
        self.files = [p.open("w", encoding="utf-8") for p in self.paths]
        self.writers = [TableWriter(f, KINECT_V2) for f in self.files]
        #: added to every time written, so that a source that starts again (its clock back at
        #: 0) continues the recording instead of making it run backwards
        self.offset = 0.0
        self.last_t: float | None = None
        self.flush()

    def write(self, t: float, raw: dict[str, BodyFrame], clean: dict[str, BodyFrame]) -> None:
        if self.last_t is not None and t + self.offset <= self.last_t:
            self.offset = self.last_t - t + 1 / 30
            log.info("recording: the source's time went back to %.3f s; continuing at %.3f s",
                     t, t + self.offset)  # fmt: skip
        t = t + self.offset
        self.last_t = t
        for w, frame in zip(self.writers, (raw, clean), strict=True):
            w.write_frame(t, [(bid, bf.positions, bf.states, bf.provenance)
                              for bid, bf in frame.items()])  # fmt: skip
        if time.monotonic() - self.last_flush >= 1.0:
            self.flush()

    def flush(self) -> None:
        for f in self.files:
            f.flush()
        self.last_flush = time.monotonic()

    def close(self) -> None:
        for f in self.files:
            f.close()
