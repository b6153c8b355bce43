"""The compiled stage 1 equals the joint-by-joint reference on random skeletons."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from skelfix.methods.paper import BoneCorrection, CorrectionParams
from skelfix.model.skeleton import KINECT_V2
from skelfix.synth.waving import waving

from .reference.correction_oracle import ReferenceCorrection


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    band=st.sampled_from([0.02, 0.05, 0.2]),
    outside=st.sampled_from(["clamp", "keep", "fit"]),
    anchor=st.sampled_from(["corrected", "raw"]),
    feed=st.sampled_from(["tracked", "measured"]),
    reestimate=st.booleans(),
    warmup=st.integers(1, 8),
    drop=st.floats(0.0, 0.4),
)
def test_vectorised_equals_reference(
    seed: int,
    band: float,
    outside: str,
    anchor: str,
    feed: str,
    reestimate: bool,
    warmup: int,
    drop: float,
) -> None:
    rng = np.random.default_rng(seed)
    rec = waving(seconds=1.0, seed=seed)
    body = rec.bodies[0]
    pos = body.positions + rng.normal(size=body.positions.shape) * 0.02
    states = body.states.copy()
    flip = rng.random(states.shape) < drop
    states[flip] = rng.choice([0, 1], size=int(flip.sum()))
    pos[states == 0] = np.nan
    settings_ = {"outside": outside, "anchor": anchor, "feed": feed}
    params = CorrectionParams(band=band, reestimate_inferred=reestimate, warmup=warmup, **settings_)  # type: ignore[arg-type]
    fast = BoneCorrection(KINECT_V2, params)
    ref = ReferenceCorrection(KINECT_V2, params)
    for f in range(rec.n_frames):
        a, pa = fast.step(rec.times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        b, pb = ref.step(pos[f], states[f])
        np.testing.assert_allclose(a[0], b, atol=1e-9, rtol=0, equal_nan=True, err_msg=f"frame {f}")
        np.testing.assert_array_equal(pa[0], pb, err_msg=f"frame {f}")
