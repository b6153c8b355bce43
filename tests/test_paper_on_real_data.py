"""On every shared Kinect v2 recording, `paper` against `raw`: bone-length CV and jitter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.model.metrics import bone_length_cv, jitter_mm
from skelfix.pipeline import clean

from .conftest import as_params, path_id, shared_files

FILES = shared_files("kinect2_msft_labanotation/*.csv") + shared_files("ntu_*/*.skeleton")
# The paper's estimate straightens a limb whose end is Inferred; where the Kinect flickers a
# bent wrist between Tracked and Inferred (the chicken-wing gesture) the estimate jumps by tens of
# centimetres each time and the output jitters more than the input. Expected, and strict: if this
# starts passing the list must shrink.
JITTER_WORSE = {"Ges06_chickenwing.csv"}


def _median_cv(rec: skelfix.Recording) -> float:
    return float(np.median([c.cv for c in bone_length_cv(rec)]))


@pytest.mark.parametrize("path", as_params(FILES), ids=path_id)
def test_paper_lowers_bone_length_cv(path: Path) -> None:
    raw = skelfix.read(path)
    assert _median_cv(clean(raw, "paper")) < 0.7 * _median_cv(raw)


@pytest.mark.parametrize(
    "path",
    as_params(
        [
            pytest.param(p, marks=pytest.mark.xfail(strict=True, reason="limb estimate flicker"))
            if p.name in JITTER_WORSE
            else p
            for p in FILES
        ]
    ),
    ids=path_id,
)
def test_paper_lowers_jitter(path: Path) -> None:
    raw = skelfix.read(path)
    assert jitter_mm(clean(raw, "paper")) < jitter_mm(raw)


@pytest.mark.parametrize("path", as_params(FILES), ids=path_id)
def test_keeping_inferred_guesses_lowers_both(path: Path) -> None:
    raw = skelfix.read(path)
    out = clean(raw, "paper:reestimate_inferred=false")
    assert jitter_mm(out) < jitter_mm(raw)
    assert _median_cv(out) < _median_cv(raw)
