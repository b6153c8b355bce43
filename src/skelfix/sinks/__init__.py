"""Where cleaned frames go besides the viewer: VR engines over OSC (:mod:`.vr`), the recorder
(:mod:`.recorder`) and ``skelfix stream`` (:mod:`.stream`)."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

__all__ = ["Sink"]


class Sink(Protocol):
    """A live output: one body's room-frame joints ``(J, 3)`` m at ``t`` s, then closed."""

    def send(self, t: float, pos: npt.NDArray[np.float64]) -> None: ...

    def close(self) -> None: ...
