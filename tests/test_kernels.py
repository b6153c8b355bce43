"""Every method's compiled kernel against the numpy reference in ``tests/reference``.

The kernels are the methods' only definition in the package; the references are an independent,
vectorised statement of the same rules (the code they replaced). Same output to 1e-9, frame by
frame, on inputs that exercise each branch: noise, inferred and untracked joints, a gap longer
than the coasting limit, left/right swaps, a body lost for over a second.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from skelfix.methods.base import Stage
from skelfix.methods.baselines import HOLT_PRESETS, HoltFilter, LerpFilter, OneEuroFilter
from skelfix.methods.paper import KalmanStage, PaperMethod
from skelfix.methods.skelfix import SkelfixParams, SkelfixTracker
from skelfix.model.recording import Provenance, State
from skelfix.model.skeleton import KINECT_V2

from .kernel_inputs import noisy_waving, side_on_swap_hips_turned, side_on_walk
from .reference.filters import ReferenceHolt, ReferenceLerp, ReferenceOneEuro
from .reference.kalman import ReferenceKalman, ReferencePaper
from .reference.tracker import ReferenceTracker


def _agree(
    a: Stage, b: Stage, times: npt.NDArray[Any], pos: npt.NDArray[Any], states: npt.NDArray[Any]
) -> None:
    for f in range(len(times)):
        ra, pa = a.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        rb, pb = b.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        np.testing.assert_allclose(ra, rb, atol=1e-9, rtol=0, equal_nan=True, err_msg=str(f))
        np.testing.assert_array_equal(pa, pb, err_msg=str(f))
    t = np.array([times[-1] + 0.01])
    np.testing.assert_allclose(a.sample(t), b.sample(t), atol=1e-9, equal_nan=True)


PAIRS: dict[str, Callable[[], tuple[Stage, Stage]]] = {
    "paper-kalman": lambda: (KalmanStage(25), ReferenceKalman(25)),
    "paper": lambda: (PaperMethod(KINECT_V2), ReferencePaper(KINECT_V2)),
    "holt": lambda: (HoltFilter(25), ReferenceHolt(25)),
    "holt-very-smooth": lambda: (
        HoltFilter(25, HOLT_PRESETS["very-smooth"]),
        ReferenceHolt(25, HOLT_PRESETS["very-smooth"]),
    ),
    "one-euro": lambda: (OneEuroFilter(25), ReferenceOneEuro(25)),
    "lerp": lambda: (LerpFilter(25), ReferenceLerp(25)),
}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", list(PAIRS))
def test_kernel_equals_reference(name: str, seed: int) -> None:
    kernel, reference = PAIRS[name]()
    _agree(kernel, reference, *noisy_waving(seed))


@pytest.mark.parametrize(
    "spec",
    [
        {},
        {"constrain": False, "adapt_noise": False, "tree_fit_sweeps": 3, "tree_fit_tau_s": 0.0},
        {"use_ik": False, "use_inferred": False, "symmetric_lengths": False},
        {"swap_repair": False, "length_samples": 0, "robust_sigmas": 2.5},
        {
            "whole_body_root": True,
            "length_prior": 0.0,
            "inferred_decay_s": 0.0,
            "tree_fit_sweeps": 0,
        },
        {
            "symmetric_tolerance": 0.03,
            "ik_residual_s": 0.0,
            "length_gate_sigma": 0.0,
            "tree_fit_gate_m": 0.01,
        },
        {"fuse_inferred_root": False},
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_skelfix_kernel_equals_reference(seed: int, spec: dict[str, bool | int | float]) -> None:
    times, pos, states = side_on_walk(seed)
    states[20:45, KINECT_V2.root] = State.INFERRED  # a guessed root (fuse_inferred_root)
    assert (states == State.INFERRED).any()
    params = SkelfixParams(**spec)  # type: ignore[arg-type]
    a, b = SkelfixTracker(KINECT_V2, params), ReferenceTracker(KINECT_V2, params)
    swaps = 0
    for f in range(len(times)):
        ra, pa = a.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        rb, pb = b.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
        np.testing.assert_allclose(ra, rb, atol=1e-9, rtol=0, equal_nan=True, err_msg=str(f))
        np.testing.assert_array_equal(pa, pb, err_msg=str(f))
        np.testing.assert_allclose(a.last_var, b.last_var, atol=1e-12, equal_nan=True)
        np.testing.assert_array_equal(a.last_swapped, b.last_swapped)
        swaps += int((pa == Provenance.SWAPPED).any())
    if spec.get("swap_repair", True):
        assert swaps > 0  # the repair was exercised
    t = np.array([times[-1] + 0.01])
    np.testing.assert_allclose(a.sample(t), b.sample(t), atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(a.lengths(), b.lengths(), atol=1e-12, equal_nan=True)


def test_skelfix_kernel_equals_reference_where_hips_and_shoulders_disagree() -> None:
    """Side-on, the camera's hips turned towards it and a swap in the middle: the facing check
    reads both lines, and the kernel and the reference must agree frame by frame."""
    obs, _, _ = side_on_swap_hips_turned()
    b = obs.bodies[0]
    a, r = SkelfixTracker(KINECT_V2), ReferenceTracker(KINECT_V2)
    swaps = 0
    for f in range(len(obs.times)):
        args = (obs.times[f : f + 1], b.positions[f : f + 1], b.states[f : f + 1])
        ra, pa = a.step(*args)
        rb, pb = r.step(*args)
        np.testing.assert_allclose(ra, rb, atol=1e-9, rtol=0, equal_nan=True, err_msg=str(f))
        np.testing.assert_array_equal(pa, pb, err_msg=str(f))
        swaps += int((pa == Provenance.SWAPPED).any())
    assert swaps > 60  # repaired through the swap's 80 frames


def test_numba_caches_go_when_any_source_changes(tmp_path: Path) -> None:
    """numba would keep a caller's cache after an edit to a helper in another file; the
    package drops every cache when any source compiled code can depend on differs from the
    one they were made from."""
    from skelfix.model.jit import drop_stale_caches

    (tmp_path / "methods" / "__pycache__").mkdir(parents=True)
    (tmp_path / "methods" / "cv.py").write_text("x = 1\n")
    (tmp_path / "methods" / "kernel.py").write_text("y = 2\n")
    cached = tmp_path / "methods" / "__pycache__" / "kernel.tracker_kernel-1.py311.nbi"
    pyc = tmp_path / "methods" / "__pycache__" / "kernel.cpython-311.pyc"
    cached.write_bytes(b"old"), pyc.write_bytes(b"pyc")
    assert drop_stale_caches(tmp_path)  # no record yet: made by unknown sources
    assert not cached.exists()
    assert pyc.exists()
    cached.write_bytes(b"new")
    assert not drop_stale_caches(tmp_path)
    assert cached.exists()
    (tmp_path / "methods" / "cv.py").write_text("x = 3\n")  # the helper's file, not the caller's
    assert drop_stale_caches(tmp_path)
    assert not cached.exists()
    # A file outside the core counts only when it defines compiled code itself.
    cached.write_bytes(b"new")
    (tmp_path / "server").mkdir()
    (tmp_path / "server" / "hub.py").write_text("z = 1\n")
    assert not drop_stale_caches(tmp_path)
    (tmp_path / "server" / "hub.py").write_text("z = 2\n")  # the service edited: caches kept
    assert not drop_stale_caches(tmp_path)
    assert cached.exists()
    (tmp_path / "server" / "hub.py").write_text("@jit_noalloc\ndef f(): pass\n")
    assert drop_stale_caches(tmp_path)
    assert not cached.exists()
