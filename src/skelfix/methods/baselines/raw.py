"""``raw``: the input unchanged, the floor every method is measured against."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..base import FloatArray, Stage

__all__ = ["RawMethod"]


class RawMethod(Stage):
    """The input, unchanged (provenance left empty: nothing was done)."""

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        self.last_out = np.array(positions, dtype=np.float64)
        return self.last_out, np.zeros(states.shape, dtype=np.uint8)
