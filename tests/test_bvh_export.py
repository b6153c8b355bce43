"""BVH export: rotations plus exact offsets; our reader gets the same joint positions back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.cli import main
from skelfix.performer import perform
from skelfix.pipeline import clean
from skelfix.simulator import observe
from skelfix.skeleton import KINECT_V2

from .conftest import as_params, path_id, shared_files


def _round_trip(rec: skelfix.Recording, tmp_path: Path) -> float:
    out = tmp_path / "x.bvh"
    skelfix.write(rec, out)
    back = skelfix.read(out)  # metres: a Kinect v2 hierarchy
    names = back.topology.joints
    got = back.bodies[0].positions[:, [names.index(n) for n in KINECT_V2.joints]]
    want = rec.bodies[0].positions[rec.bodies[0].present]
    return float(np.nanmax(np.linalg.norm(got - want, axis=-1)))


@pytest.mark.parametrize("method", ["paper", "skelfix"])
@pytest.mark.parametrize("motion", ["squat", "walk-circle"])
def test_simulated_takes_round_trip_within_a_millimetre(
    tmp_path: Path, motion: str, method: str
) -> None:
    obs, _ = observe(perform(motion, seconds=4.0, seed=1), seed=2)
    err = _round_trip(clean(obs, method), tmp_path)
    print(f"{motion}, {method}: BVH round trip within {err * 1000:.4f} mm")
    assert err < 0.001


@pytest.mark.parametrize(
    "path", as_params(shared_files("kinect2_msft_labanotation/*.csv")), ids=path_id
)
@pytest.mark.parametrize("method", ["paper", "skelfix"])
def test_real_recordings_round_trip_within_a_millimetre(
    tmp_path: Path, path: Path, method: str
) -> None:
    err = _round_trip(clean(skelfix.read(path), method), tmp_path)
    print(f"{path.name}, {method}: BVH round trip within {err * 1000:.4f} mm")
    assert err < 0.001


def test_the_hierarchy_is_at_real_scale_with_rotations(tmp_path: Path) -> None:
    obs, _ = observe(perform("arm-raise", seconds=2.0, seed=1), seed=2)
    out = tmp_path / "a.bvh"
    assert main(["convert", "--from", "ntu", str(_ntu(obs, tmp_path)), str(out)]) == 0
    text = out.read_text()
    assert text.startswith("HIERARCHY\nROOT SpineBase")
    back = skelfix.read(out)
    head = back.bodies[0].positions[:, back.topology.index("Head")]
    foot = back.bodies[0].positions[:, back.topology.index("FootLeft")]
    assert 1.2 < np.median(head[:, 1] - foot[:, 1]) < 1.9  # metres: a person's size
    channels = back.bodies[0].extras["bvh_channels"]
    assert np.abs(channels[:, 3:6]).max() > 5  # the root turns: real rotations, not zeros


def _ntu(rec: skelfix.Recording, tmp_path: Path) -> Path:
    p = tmp_path / "in.skeleton"
    skelfix.write(rec, p)
    return p
