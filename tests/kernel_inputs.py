"""Seeded inputs that exercise every branch of the methods' kernels (tests and golden files)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from skelfix.model.recording import State
from skelfix.model.rotations import axis_rotation
from skelfix.synth.simulator import SimParams
from skelfix.synth.waving import waving

#: a camera with only a little white noise and its occlusion: no pops, swaps, flicker, drops,
#: bias or placement error (tests put in the fault they are about by hand)
QUIET = SimParams(
    noise_m=0.002, corr_noise_m=0.0, bias_m=0.0, flicker_rate=0.0, swap_rate=0.0, drop_rate=0.0,
    not_tracked_share=0.0, occlusion_margin_m=-10.0, time_jitter_s=0.0, placement_m=0.0,
    pop_rate=0.0, foot_far_share=0.0,
)  # fmt: skip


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
    from skelfix.synth.performer import perform
    from skelfix.synth.simulator import SimParams, observe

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


def side_on_swap_hips_turned() -> tuple[Any, Any, slice]:
    """A squat seen side-on (70°) by a quiet camera whose hips turn 60° towards it for three
    seconds (its worst joints side-on), with a left/right swap put in for 2.7 s in the middle of
    that: the observation, the truth, and the swap's frames."""
    from skelfix.bench.cases import placed
    from skelfix.model.skeleton import KINECT_V2
    from skelfix.synth.performer import perform
    from skelfix.synth.simulator import observe

    obs, truth = observe(placed(perform("squat", seconds=10.0, seed=3), 70.0), params=QUIET,
                         seed=5)  # fmt: skip
    p = obs.bodies[0].positions
    hips = [KINECT_V2.index("HipLeft"), KINECT_V2.index("HipRight")]
    turn, base = np.radians(-60.0), p[90:180, KINECT_V2.root]
    rel = p[90:180][:, hips] - base[:, None]
    p[90:180, hips] = base[:, None] + rel @ axis_rotation("Y", turn).T
    seg = slice(100, 180)
    p[seg] = p[seg][:, list(KINECT_V2.mirror())]
    return obs, truth, seg
