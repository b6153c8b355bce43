"""Every file of ../shared/data loads, and `skelfix info`'s figures for the Kinect v2 files agree
with an independent computation (plain Python over the raw text, not skelfix's readers)."""

from __future__ import annotations

import itertools
import json
import math
import statistics
from pathlib import Path

import pytest

from skelfix.cli import main

from .conftest import as_params, path_id, shared_files

# Kinect v2 bone list (parent, child) by JointType index, written out here independently.
_BONES = [(0, 1), (1, 20), (20, 2), (2, 3), (20, 4), (4, 5), (5, 6), (6, 7), (7, 21), (6, 22),
          (20, 8), (8, 9), (9, 10), (10, 11), (11, 23), (10, 24), (0, 12), (12, 13), (13, 14),
          (14, 15), (0, 16), (16, 17), (17, 18), (18, 19)]  # fmt: skip


def _info(path: Path, capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    assert main(["info", str(path), "--json"]) == 0
    out: dict[str, object] = json.loads(capsys.readouterr().out)
    return out


@pytest.mark.parametrize("path", as_params(shared_files()), ids=path_id)
def test_every_shared_file_loads(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    info = _info(path, capsys)
    assert info["format"]
    if info["format"] != "utkinect-labels":
        assert isinstance(info["frames"], int)
        assert info["frames"] > 0


def _frames_kinect_csv(path: Path) -> list[list[tuple[float, float, float, int]]]:
    frames = []
    for line in path.read_text().splitlines():
        f = line.strip().rstrip(",").split(",")
        if len(f) < 101:
            continue
        frames.append(
            [
                (float(f[1 + 4 * j]), float(f[2 + 4 * j]), float(f[3 + 4 * j]), int(f[4 + 4 * j]))
                for j in range(25)
            ]
        )
    return frames


def _frames_ntu(path: Path) -> dict[str, list[list[tuple[float, float, float, int]]]]:
    tok = path.read_text().split("\n")
    lines = [t.split() for t in tok if t.strip()]
    k = 1
    bodies: dict[str, list[list[tuple[float, float, float, int]]]] = {}
    for _ in range(int(lines[0][0])):
        nb = int(lines[k][0])
        k += 1
        for _ in range(nb):
            bid = lines[k][0]
            k += 2
            joints = [
                (float(v[0]), float(v[1]), float(v[2]), int(v[11])) for v in lines[k : k + 25]
            ]
            k += 25
            bodies.setdefault(bid, []).append(joints)
    return bodies


def _expected(bodies: dict[str, list[list[tuple[float, float, float, int]]]]) -> dict[str, float]:
    counts = [0, 0, 0]
    cvs = []
    for frames in bodies.values():
        for fr in frames:
            for *_, s in fr:
                counts[2 - s] += 1
        for p, c in _BONES:
            lengths = [
                math.dist(fr[p][:3], fr[c][:3]) for fr in frames if fr[p][3] == 2 and fr[c][3] == 2
            ]
            if len(lengths) >= 10:
                cvs.append(statistics.pstdev(lengths) / statistics.fmean(lengths))
    total = sum(counts)
    return {
        "tracked": 100 * counts[0] / total,
        "inferred": 100 * counts[1] / total,
        "median": 100 * statistics.median(cvs),
        "worst": 100 * max(cvs),
        "frames": len(next(iter(bodies.values()))),
    }


_KINECT_V2_FILES = as_params(
    shared_files("kinect2_msft_labanotation/*.csv") + shared_files("ntu_*/*.skeleton")
)


@pytest.mark.parametrize("path", _KINECT_V2_FILES, ids=path_id)
def test_info_figures_match_an_independent_computation(
    path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    info = _info(path, capsys)
    bodies = {"0": _frames_kinect_csv(path)} if path.suffix == ".csv" else _frames_ntu(path)
    want = _expected(bodies)
    states = info["states_pct"]
    cv = info["bone_length_cv"]
    assert isinstance(states, dict)
    assert isinstance(cv, dict)
    assert states["tracked"] == pytest.approx(want["tracked"], abs=1e-9)
    assert states["inferred"] == pytest.approx(want["inferred"], abs=1e-9)
    assert cv["median_pct"] == pytest.approx(want["median"], rel=1e-9)
    assert cv["worst_pct"] == pytest.approx(want["worst"], rel=1e-9)
    assert info["frames"] == want["frames"]
    assert len(info["bodies"]) == len(bodies)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "path", as_params(shared_files("kinect2_msft_labanotation/*.csv")), ids=path_id
)
def test_kinect_csv_timing_comes_from_the_ticks(
    path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ticks = [int(line.split(",")[0]) for line in path.read_text().splitlines() if line.strip()]
    info = _info(path, capsys)
    assert info["duration_s"] == pytest.approx((ticks[-1] - ticks[0]) / 1e7, abs=1e-9)
    gaps = sorted(b - a for a, b in itertools.pairwise(ticks))
    assert info["frame_rate_hz"] == pytest.approx(1e7 / statistics.median(gaps), rel=1e-9)
