"""Hypothesis strategies for recordings (seeded synthetic data, no files)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from skelfix.model.recording import Body, Provenance, Recording, State
from skelfix.model.skeleton import KINECT_V2, Topology


@st.composite
def recordings(
    draw: st.DrawFn,
    topology: Topology = KINECT_V2,
    max_bodies: int = 3,
    with_provenance: bool = False,
    min_bodies: int = 0,
    numeric_ids: bool = False,
) -> Recording:
    n = draw(st.integers(1, 6))
    j = topology.n_joints
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    steps = rng.integers(1, 400_000, size=n)  # 100 ns ticks
    times = np.cumsum(steps) / 1e7
    times -= times[0]
    n_bodies = draw(st.integers(min_bodies, max_bodies))
    bodies = []
    for k in range(n_bodies):
        present = rng.random(n) < 0.8
        if not present.any():
            present[0] = True
        scale = draw(st.sampled_from([1.0, 1e-3, 37.5]))
        pos = rng.normal(size=(n, j, 3)) * scale
        states = rng.choice([State.TRACKED, State.INFERRED, State.NOT_TRACKED], size=(n, j))
        states = states.astype(np.int8)
        pos[states == State.NOT_TRACKED] = np.nan
        pos[~present] = np.nan
        states[~present] = State.NOT_TRACKED
        prov = None
        if with_provenance:
            prov = rng.choice(list(Provenance), size=(n, j)).astype(np.uint8)
            prov[~present] = Provenance.NONE
        bid = str(72057594037927936 + k * 17) if numeric_ids else f"body-{k}"
        bodies.append(Body(bid, pos, states, present, prov))
    return Recording(times=times, topology=topology, bodies=bodies, meta={"frame_rate_hz": 30.0})
