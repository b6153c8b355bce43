"""Stage 2 and the reference filters against their published equations, computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skelfix.methods.base import Stage
from skelfix.methods.baselines import (
    HOLT_PRESETS,
    HoltFilter,
    HoltParams,
    LerpFilter,
    OneEuroFilter,
    OneEuroParams,
)
from skelfix.methods.paper import KalmanParams, KalmanStage
from skelfix.model.recording import Provenance, State


def _run(f: Stage, xs: list[float], dt: float = 1 / 30, state: int = State.TRACKED) -> list[float]:
    out = []
    for k, x in enumerate(xs):
        pos = np.array([[[x, 0.0, 0.0]]])
        res, _ = f.step(np.array([k * dt]), pos, np.array([[state]], dtype=np.int8))
        out.append(float(res[0, 0, 0]))
    return out


def test_holt_default_by_hand() -> None:
    out = _run(HoltFilter(1, HOLT_PRESETS["default"]), [0.0, 0.1, 0.2, 0.25, 0.23])
    s = c = p = 0.5
    jr = 0.05
    f1, t1 = 0.05, c * 0.05
    f2 = (1 - s) * 0.2 + s * (f1 + t1)
    t2 = c * (f2 - f1) + (1 - c) * t1
    f3 = (1 - s) * 0.25 + s * (f2 + t2)
    t3 = c * (f3 - f2) + (1 - c) * t2
    d = abs(0.23 - f3)
    jit = 0.23 * d / jr + f3 * (1 - d / jr)  # inside the jitter radius
    f4 = (1 - s) * jit + s * (f3 + t3)
    t4 = c * (f4 - f3) + (1 - c) * t3
    pred4 = f4 + p * t4
    assert pred4 - 0.23 > 0.04  # beyond the maximum deviation: pulled back to it
    want = [0.0, f1 + p * t1, f2 + p * t2, f3 + p * t3, 0.23 + 0.04]
    assert out == pytest.approx(want, abs=1e-12)


def test_holt_pulls_back_within_max_deviation_doubled_for_inferred() -> None:
    prm = HoltParams(0.5, 0.5, 0.5, 0.05, 0.01)
    tracked = _run(HoltFilter(1, prm), [0.0, 0.1])
    assert tracked[1] == pytest.approx(0.1 - 0.01)  # prediction 0.0625 was 3.75 cm from raw
    inferred = _run(HoltFilter(1, prm), [0.0, 0.1], state=State.INFERRED)
    assert inferred[1] == pytest.approx(0.1 - 0.02)


def test_holt_missing_input_resets_the_joint() -> None:
    out = _run(HoltFilter(1), [0.0, 0.1, math.nan, 0.5, 0.6])
    assert math.isnan(out[2])
    assert out[3] == 0.5  # first frame again: raw
    assert out[4] == pytest.approx(0.55 + 0.5 * 0.5 * (0.55 - 0.5))


def test_one_euro_by_hand_with_mediapipe_defaults() -> None:
    te = 1 / 30
    out = _run(OneEuroFilter(1, OneEuroParams()), [0.0, 0.3, 0.3])

    def alpha(fc: float) -> float:
        return 1 / (1 + (1 / (2 * math.pi * fc)) / te)

    dx1 = alpha(1.0) * (0.3 / te)
    x1 = alpha(0.1 + 40 * dx1) * 0.3
    dx2 = alpha(1.0) * 0.0 + (1 - alpha(1.0)) * dx1  # derivative against the previous raw value
    x2 = alpha(0.1 + 40 * dx2) * 0.3 + (1 - alpha(0.1 + 40 * dx2)) * x1
    assert out == pytest.approx([0.0, x1, x2], abs=1e-12)


def test_one_euro_refuses_bad_parameters() -> None:
    with pytest.raises(ValueError, match="mincutoff"):
        OneEuroParams(mincutoff=0)


def test_lerp_by_hand() -> None:
    assert _run(LerpFilter(1), [0.0, 1.0, 1.0]) == pytest.approx([0.0, 0.31, 0.31 + 0.69 * 0.31])


def test_kalman_first_update_by_hand() -> None:
    prm = KalmanParams(accel_psd=2.0)
    k = KalmanStage(1, prm)
    dt, sigma = 1 / 30, prm.noise.tracked
    out = _run(k, [0.0, 0.01], dt)
    p00 = sigma**2 + 0 + 2.0 * dt**3 / 3 + dt * dt * prm.init_speed_m_s**2
    gain = p00 / (p00 + sigma**2)
    assert out[1] == pytest.approx(gain * 0.01, rel=1e-12)


def test_kalman_bridges_a_gap_by_prediction_and_gives_up_after_max_coast() -> None:
    k = KalmanStage(1, KalmanParams(max_coast_s=0.5))
    dt = 1 / 30
    xs = [0.5 * i * dt for i in range(60)]  # 0.5 m/s
    _run(k, xs, dt)
    provs, vals = [], []
    for i in range(60, 80):
        res, prov = k.step(
            np.array([i * dt]),
            np.full((1, 1, 3), np.nan),
            np.array([[State.NOT_TRACKED]], dtype=np.int8),
        )
        vals.append(res[0, 0, 0])
        provs.append(int(prov[0, 0]))
    assert provs[:5] == [Provenance.PREDICTED] * 5
    assert vals[4] == pytest.approx(0.5 * 64 * dt, abs=0.005)  # still on the line
    assert math.isnan(vals[-1])  # gone after 0.5 s
    assert provs[-1] == Provenance.UNTRACKED


def test_kalman_samples_between_frames() -> None:
    k = KalmanStage(1)
    dt = 1 / 30
    _run(k, [0.5 * i * dt for i in range(60)], dt)
    a = k.sample(np.array([59 * dt]))[0, 0, 0]
    b = k.sample(np.array([59 * dt + dt / 3]))[0, 0, 0]
    c = k.sample(np.array([59 * dt + 2 * dt / 3]))[0, 0, 0]
    assert a < b < c
    assert b - a == pytest.approx(0.5 * dt / 3, rel=0.05)
