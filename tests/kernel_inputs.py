"""Seeded inputs that exercise every branch of the methods' kernels (tests and golden files)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from skelfix.recording import State
from skelfix.synthetic import waving


def noisy_waving(
    seed: int, seconds: float = 2.0
) -> tuple[npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[Any]]:
    """Waving with noise, random inferred / untracked joints and a gap over the coasting limit."""
    rng = np.random.default_rng(seed)
    rec = waving(seconds=seconds, seed=seed)
    b = rec.bodies[0]
    pos = b.positions + rng.normal(size=b.positions.shape) * 0.01
    states = b.states.copy()
    flip = rng.random(states.shape) < 0.15
    states[flip] = rng.choice([State.NOT_TRACKED, State.INFERRED], size=int(flip.sum()))
    pos[states == State.NOT_TRACKED] = np.nan
    times = rec.times.copy()
    times[40:] += 0.7  # a gap longer than the Kalman's coasting limit
    return times, pos, states


def side_on_walk(
    seed: int, seconds: float = 6.0
) -> tuple[npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[Any]]:
    """A walk seen side-on: occlusion, inferred guesses, left/right swaps, dropped frames."""
    from skelfix.performer import perform
    from skelfix.simulator import SimParams, observe

    params = SimParams(swap_rate=0.2, not_tracked_share=0.3)
    obs, _ = observe(perform("walk-circle", seconds=seconds, seed=seed), params=params, seed=seed)
    b = obs.bodies[0]
    pos = b.positions.copy()
    n = len(obs.times)
    lost = slice(n * 100 // 180, n * 140 // 180)
    pos[lost] = np.nan  # the body lost for over a second
    states = b.states.copy()
    states[lost] = State.NOT_TRACKED
    return obs.times, pos, states
