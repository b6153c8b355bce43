"""`skelfix clean`, `methods` and `figure` from the command line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import skelfix
from skelfix.cli import main
from skelfix.methods import METHODS
from skelfix.model.recording import Provenance
from skelfix.model.skeleton import KINECT_V2
from skelfix.synth.waving import waving


@pytest.fixture
def example(tmp_path: Path) -> Path:
    p = tmp_path / "ex.skeleton"
    skelfix.write(waving(seconds=3.0, seed=9), p)
    return p


def test_clean_writes_provenance_and_rate(tmp_path: Path, example: Path) -> None:
    out = tmp_path / "clean.csv"
    assert main(["clean", str(example), "-o", str(out), "--rate", "90"]) == 0
    rec = skelfix.read(out)
    assert rec.frame_rate == pytest.approx(90.0)
    prov = rec.bodies[0].provenance
    assert prov is not None
    seen = set(np.unique(prov))
    assert {Provenance.FITTED, Provenance.PREDICTED} <= seen


@pytest.mark.parametrize("spec", ["raw", "kinect-holt:v2-port", "one-euro", "lerp:alpha=0.5"])
def test_clean_with_each_baseline(tmp_path: Path, example: Path, spec: str) -> None:
    out = tmp_path / "o.csv"
    assert main(["clean", str(example), "-o", str(out), "--method", spec]) == 0
    assert skelfix.read(out).n_frames == skelfix.read(example).n_frames


def test_bad_method_is_one_line(
    tmp_path: Path, example: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["clean", str(example), "-o", str(tmp_path / "o.csv"), "--method", "nope"]) == 2
    assert "unknown method" in capsys.readouterr().err


def test_methods_lists_every_method_and_parameter(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["methods"]) == 0
    out = capsys.readouterr().out
    for name in METHODS:
        assert any(line.startswith(name + " ") for line in out.splitlines()), name
    for word in ("paper-kalman", "kinect-holt", "very-smooth", "accel_psd", "mincutoff", "alpha"):
        assert word in out


def _colours(path: Path) -> npt.NDArray[Any]:
    import matplotlib.image as mpimg

    img = np.asarray(mpimg.imread(path))[..., :3]
    return np.asarray(img.reshape(-1, 3))


def test_figures_show_provenance_colours(tmp_path: Path, example: Path) -> None:
    pytest.importorskip("matplotlib")
    f12 = tmp_path / "f12.png"
    rec = skelfix.read(example)
    frame = int(np.flatnonzero((rec.bodies[0].states == 1).any(axis=1))[-1])
    assert main(["figure", str(example), "--frame", str(frame), "-o", str(f12)]) == 0
    px = _colours(f12)
    blue = (px[:, 2] > 0.8) & (px[:, 0] < 0.35)
    red = (px[:, 0] > 0.8) & (px[:, 1] < 0.35) & (px[:, 2] < 0.35)
    assert blue.sum() > 50
    assert red.sum() > 20
    f3 = tmp_path / "f3.png"
    assert main(["figure", str(example), "--frame", "40", "--overlap", "4", "-o", str(f3)]) == 0
    assert _colours(f3).std() > 0.05
    assert main(["figure", str(example), "--frame", "9999", "-o", str(f3)]) == 2


def test_clean_keeps_topology(tmp_path: Path, example: Path) -> None:
    out = tmp_path / "c.skeleton"
    assert main(["clean", str(example), "-o", str(out)]) == 0
    assert skelfix.read(out).topology is KINECT_V2


def test_clean_defaults_to_the_method_that_sees_the_whole_take_and_says_so(
    tmp_path: Path, example: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A whole recording is cleaned by skelfix-offline (the best on every data set of the
    bench) unless a display rate asks for a live method; the line written names it."""
    out = tmp_path / "c.csv"
    assert main(["clean", str(example), "-o", str(out)]) == 0
    assert "skelfix-offline" in capsys.readouterr().out
    assert skelfix.read(out).meta.get("method") in (None, "skelfix-offline")
    assert main(["clean", str(example), "-o", str(tmp_path / "r.csv"), "--rate", "60"]) == 0
    line = capsys.readouterr().out
    assert "(skelfix-csv, skelfix, 60 Hz" in line
