"""Kinect v2 CSV and NTU files as their own readers take them (modelled from receivers.md):
Microsoft's loader reads the first column as sensor ticks, or as milliseconds below 1e8; the
NTU reader counts frames, a frame with no body keeping its 1/30 s slot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import skelfix
from skelfix.synth.performer import perform
from skelfix.synth.simulator import observe


def _microsoft_seconds(path: Path) -> npt.NDArray[Any]:
    """Frame times as Microsoft's ``kinect.py`` reads them, from 0."""
    first = np.array([float(line.split(",", 1)[0]) for line in path.read_text().splitlines()])
    scale = 1e-3 if first[0] < 1e8 else 1e-7  # milliseconds, else 100 ns ticks
    out: npt.NDArray[Any] = (first - first[0]) * scale
    return out


def _ntu_frames(path: Path) -> list[int]:
    """Bodies per frame, read as the NTU reader does: a frame count, then per frame a body
    count and per body an info line, a joint count and that many joint lines."""
    lines = iter(path.read_text().split("\n"))
    counts = []
    for _ in range(int(next(lines))):
        n = int(next(lines))
        counts.append(n)
        for _ in range(n):
            next(lines)
            for _ in range(int(next(lines))):
                next(lines)
    return counts


def _take() -> skelfix.Recording:
    obs, _ = observe(perform("arm-raise", seconds=6.0, seed=4), seed=4)
    assert "time_origin_ticks" not in obs.meta  # a take with no sensor clock of its own
    return obs


def test_kinect_csv_without_a_sensor_clock_plays_at_its_length(tmp_path: Path) -> None:
    rec = _take()
    out = tmp_path / "take.csv"
    skelfix.write(rec, out, "kinect-csv")
    times = _microsoft_seconds(out)
    span = rec.times[rec.bodies[0].present]
    assert times[-1] == pytest.approx(span[-1] - span[0], abs=1e-6)
    assert np.median(np.diff(times)) == pytest.approx(1 / 30, abs=0.002)


def test_ntu_keeps_a_dropped_frames_slot(tmp_path: Path) -> None:
    rec = _take()
    gaps = np.rint(np.diff(rec.times) * 30).astype(int)
    assert (gaps >= 2).any(), "the simulated take should drop a frame"
    out = tmp_path / "take.skeleton"
    skelfix.write(rec, out)
    counts = _ntu_frames(out)
    slots = int(np.rint((rec.times[-1] - rec.times[0]) * 30)) + 1
    assert len(counts) == slots
    assert counts.count(0) == int(np.sum(gaps - 1))  # each dropped frame: a slot, no body
    back = skelfix.read(out)
    assert back.duration == pytest.approx(rec.duration, abs=1 / 60)


def test_skelfix_csv_as_the_standard_csv_module_reads_it(tmp_path: Path) -> None:
    """The skelfix CSV read by Python's own ``csv.DictReader`` (what a spreadsheet or pandas
    sees), not by our reader: one row per body, frame and joint in frame order, an empty row for
    a frame with no body, every coordinate the recording's exact double (empty where NaN)."""
    import csv

    from skelfix.model.recording import STATE_WORDS, Body

    rec = skelfix.clean(_take(), "skelfix")
    first = rec.bodies[0]
    second = first.take(slice(None))
    second.id = "guest,2"  # a comma in the id: the writer must not split the row on it
    second.present[:40] = False
    first.present[60:70] = False
    second.present[60:65] = False  # frames 60-64: nobody
    first.positions[80, 3] = np.nan
    rec.bodies.append(second)
    out = tmp_path / "take.csv"
    skelfix.write(rec, out)
    with out.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    joints = rec.topology.joints
    expected: list[tuple[int, Body | None, int]] = []
    for f in range(rec.n_frames):
        here = [b for b in rec.bodies if b.present[f]]
        expected += [(f, b, j) for b in here for j in range(len(joints))] or [(f, None, -1)]
    assert len(rows) == len(expected)
    for row, (f, b, j) in zip(rows, expected, strict=True):
        assert int(row["frame"]) == f
        assert float(row["time_s"]) == rec.times[f]
        if b is None:
            assert row["body"] == row["joint"] == row["x"] == ""
            continue
        assert row["body"] == b.id  # quoted as the csv module quotes it, read back whole
        assert row["joint"] == joints[j]
        for axis, key in enumerate("xyz"):
            v = b.positions[f, j, axis]
            assert (row[key] == "") if np.isnan(v) else (float(row[key]) == v)
        assert row["state"] == STATE_WORDS[int(b.states[f, j])]
