"""Writes the golden files: one seeded input, and per method the numpy reference's output.

``python -m tests.golden.make`` (from the project root). The expected outputs come from the
references in ``tests/reference`` — never from the kernels they check — so a golden file is the
spec that holds with or without a compiler. Re-run only when a rule changes on purpose.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from skelfix.methods.base import Stage
from skelfix.methods.baselines import HOLT_PRESETS
from skelfix.model.skeleton import KINECT_V2

from ..kernel_inputs import side_on_walk
from ..reference.bones import ReferenceBones
from ..reference.filters import ReferenceHolt, ReferenceLerp, ReferenceOneEuro
from ..reference.kalman import ReferenceKalman, ReferencePaper
from ..reference.tracker import ReferenceTracker

HERE = Path(__file__).parent
#: golden file name → the method spec it pins (its reference: :func:`reference`)
GOLDEN: dict[str, str] = {
    "skelfix": "skelfix",
    "paper": "paper",
    "paper-correction": "paper-correction",
    "paper-kalman": "paper-kalman",
    "kinect-holt": "kinect-holt",
    "kinect-holt-very-smooth": "kinect-holt:very-smooth",
    "one-euro": "one-euro",
    "lerp": "lerp",
}


def reference(name: str) -> Stage:
    """The numpy reference stage behind golden file ``name``."""
    j = KINECT_V2.n_joints
    makers: dict[str, Callable[[], Stage]] = {
        "skelfix": lambda: ReferenceTracker(KINECT_V2),
        "paper": lambda: ReferencePaper(KINECT_V2),
        "paper-correction": lambda: ReferenceBones(KINECT_V2),
        "paper-kalman": lambda: ReferenceKalman(j),
        "kinect-holt": lambda: ReferenceHolt(j),
        "kinect-holt-very-smooth": lambda: ReferenceHolt(j, HOLT_PRESETS["very-smooth"]),
        "one-euro": lambda: ReferenceOneEuro(j),
        "lerp": lambda: ReferenceLerp(j),
    }
    return makers[name]()


def golden_input() -> tuple[npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[Any]]:
    """2.5 s of a side-on walk with swaps, inferred joints and a lost body (seed 7)."""
    return side_on_walk(7, seconds=2.5)


def run(
    stage: Stage, times: npt.NDArray[Any], pos: npt.NDArray[Any], states: npt.NDArray[Any]
) -> dict[str, npt.NDArray[Any]]:
    """Step ``stage`` over the frames; its outputs, provenance and a render-time sample."""
    out = np.full(pos.shape, np.nan)
    prov = np.zeros(states.shape, dtype=np.uint8)
    for f in range(len(times)):
        o, p = stage.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        out[f], prov[f] = o[0], p[0]
    sample = stage.sample(np.array([times[-1] + 1 / 90]))[0]
    return {"positions": out, "provenance": prov, "sample": sample}


def main() -> None:
    times, pos, states = golden_input()
    np.savez_compressed(HERE / "input.npz", times=times, positions=pos, states=states)
    for name, spec in GOLDEN.items():
        res = run(reference(name), times, pos, states)
        np.savez_compressed(HERE / f"{name}.npz", spec=np.array(spec), **res)  # type: ignore[arg-type, unused-ignore]
        print(f"wrote {name}.npz ({spec})")


if __name__ == "__main__":
    main()
