"""The compiled loops (numba, optional) and the numpy code give the same output."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix._kernels import ACCELERATED
from skelfix.filtering import KalmanStage
from skelfix.methods import PaperMethod
from skelfix.recording import State
from skelfix.skeleton import KINECT_V2
from skelfix.synthetic import waving

pytestmark = pytest.mark.skipif(not ACCELERATED, reason="numba not installed: one backend only")


def _noisy(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    rec = waving(seconds=2.0, seed=seed)
    b = rec.bodies[0]
    pos = b.positions + rng.normal(size=b.positions.shape) * 0.01
    states = b.states.copy()
    flip = rng.random(states.shape) < 0.15
    states[flip] = rng.choice([State.NOT_TRACKED, State.INFERRED], size=int(flip.sum()))
    pos[states == State.NOT_TRACKED] = np.nan
    times = rec.times.copy()
    times[40:] += 0.7  # a gap longer than the Kalman's coasting limit
    return times, pos, states


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kalman_backends_agree(seed: int) -> None:
    times, pos, states = _noisy(seed)
    a, b = KalmanStage(25, backend="numpy"), KalmanStage(25, backend="numba")
    for f in range(len(times)):
        ra, pa = a.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        rb, pb = b.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        np.testing.assert_allclose(ra, rb, atol=1e-9, rtol=0, equal_nan=True)
        np.testing.assert_array_equal(pa, pb)
    t = np.array([times[-1] + 0.01])
    np.testing.assert_allclose(a.sample(t), b.sample(t), atol=1e-9, equal_nan=True)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_backends_agree(seed: int) -> None:
    times, pos, states = _noisy(seed)
    a = PaperMethod(KINECT_V2, backend="numpy")
    b = PaperMethod(KINECT_V2, backend="numba")
    for f in range(len(times)):
        ra, pa = a.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        rb, pb = b.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        np.testing.assert_allclose(ra, rb, atol=1e-9, rtol=0, equal_nan=True, err_msg=str(f))
        np.testing.assert_array_equal(pa, pb)


def test_numba_backend_is_refused_without_numba(monkeypatch: pytest.MonkeyPatch) -> None:
    import skelfix._kernels as k

    monkeypatch.setattr(k, "ACCELERATED", False)
    with pytest.raises(ValueError, match="skelfix\\[fast\\]"):
        KalmanStage(3, backend="numba")
    assert not KalmanStage(3).compiled


def _sim_take(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A walk seen side-on: occlusion, inferred guesses, left/right swaps, dropped frames."""
    from skelfix.performer import perform
    from skelfix.simulator import SimParams, observe

    params = SimParams(swap_rate=0.2, not_tracked_share=0.3)
    obs, _ = observe(perform("walk-circle", seconds=6.0, seed=seed), params=params, seed=seed)
    b = obs.bodies[0]
    pos = b.positions.copy()
    pos[100:140] = np.nan  # the body lost for over a second
    states = b.states.copy()
    states[100:140] = State.NOT_TRACKED
    return obs.times, pos, states


@pytest.mark.parametrize(
    "spec",
    [
        {},
        {"constrain": False, "adapt_noise": False},
        {"use_ik": False, "use_inferred": False, "symmetric_lengths": False},
        {"swap_repair": False, "length_samples": 0},
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_skelfix_backends_agree(seed: int, spec: dict[str, bool | int]) -> None:
    from skelfix.tracker import SkelfixParams, SkelfixTracker

    times, pos, states = _sim_take(seed)
    assert (states == State.INFERRED).any()
    a = SkelfixTracker(KINECT_V2, SkelfixParams(**spec), backend="numpy")  # type: ignore[arg-type]
    b = SkelfixTracker(KINECT_V2, SkelfixParams(**spec), backend="numba")  # type: ignore[arg-type]
    swaps = 0
    for f in range(len(times)):
        ra, pa = a.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        rb, pb = b.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        np.testing.assert_allclose(ra, rb, atol=1e-9, rtol=0, equal_nan=True, err_msg=str(f))
        np.testing.assert_array_equal(pa, pb, err_msg=str(f))
        np.testing.assert_allclose(a.last_var, b.last_var, atol=1e-12, equal_nan=True)
        np.testing.assert_array_equal(a.last_swapped, b.last_swapped)
        swaps += int((pa == 6).any())
    if spec.get("swap_repair", True):
        assert swaps > 0  # the repair was exercised
    t = np.array([times[-1] + 0.01])
    np.testing.assert_allclose(a.sample(t), b.sample(t), atol=1e-9, equal_nan=True)
