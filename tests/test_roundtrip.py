"""Write → read round trips are exact (every float is written as its shortest exact text)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skelfix
from skelfix.model.recording import Recording
from skelfix.model.skeleton import AZURE_KINECT, BLAZEPOSE, KINECT_V1, KINECT_V2

from .conftest import as_params, path_id, shared_files
from .strategies import recordings

_settings = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def assert_same(a: Recording, b: Recording, *, times_atol: float = 0.0) -> None:
    assert a.topology is b.topology
    np.testing.assert_allclose(a.times, b.times, rtol=0, atol=times_atol)
    kept = {x.id: x for x in a.bodies if x.present.any()}
    assert sorted(kept) == sorted(y.id for y in b.bodies)
    for y in b.bodies:
        x = kept[y.id]
        np.testing.assert_array_equal(x.present, y.present)
        m = x.present
        np.testing.assert_array_equal(x.positions[m], y.positions[m])  # NaN == NaN here
        np.testing.assert_array_equal(x.states[m], y.states[m])
        px = x.provenance if x.provenance is not None else np.zeros_like(x.states, np.uint8)
        py = y.provenance if y.provenance is not None else np.zeros_like(y.states, np.uint8)
        np.testing.assert_array_equal(px[m], py[m])


@_settings
@given(rec=recordings(with_provenance=True))
def test_skelfix_csv_round_trip_is_exact(tmp_path: Path, rec: Recording) -> None:
    out = tmp_path / "r.csv"
    skelfix.write(rec, out)
    back = skelfix.read(out)
    assert back.n_frames == rec.n_frames
    assert_same(rec, back)


@_settings
@given(
    rec=st.sampled_from([KINECT_V1, AZURE_KINECT, BLAZEPOSE]).flatmap(
        lambda t: recordings(topology=t, min_bodies=1)
    )
)
def test_skelfix_csv_keeps_other_topologies(tmp_path: Path, rec: Recording) -> None:
    skelfix.write(rec, tmp_path / "t.csv")
    assert_same(rec, skelfix.read(tmp_path / "t.csv"))


@_settings
@given(rec=recordings(max_bodies=1, min_bodies=1))
def test_kinect_csv_round_trip_is_exact(tmp_path: Path, rec: Recording) -> None:
    body = rec.bodies[0]
    keep = np.flatnonzero(body.present)
    rec = rec.take(keep)
    rec.times -= rec.times[0]
    out = tmp_path / "k.csv"
    skelfix.write(rec, out, "kinect-csv")
    back = skelfix.read(out)
    assert back.meta["format"] == "kinect-csv"
    b = rec.bodies[0]
    y = back.bodies[0]
    np.testing.assert_allclose(back.times, rec.times, atol=1e-7)  # 100 ns ticks
    np.testing.assert_array_equal(b.positions, y.positions)
    np.testing.assert_array_equal(b.states, y.states)


@_settings
@given(rec=recordings(numeric_ids=True))
def test_ntu_round_trip_is_exact(tmp_path: Path, rec: Recording) -> None:
    rec = Recording(np.arange(rec.n_frames) / 30.0, rec.topology, rec.bodies, rec.meta)
    out = tmp_path / "n.skeleton"
    skelfix.write(rec, out)
    assert_same(rec, skelfix.read(out))


@pytest.mark.parametrize(
    "path", as_params(shared_files("kinect2_msft_labanotation/*.csv")), ids=path_id
)
def test_real_kinect_csv_rewrites_to_the_same_numbers(tmp_path: Path, path: Path) -> None:
    rec = skelfix.read(path)
    skelfix.write(rec, tmp_path / "k.csv", "kinect-csv")
    orig = [line.rstrip(",\r\n").split(",") for line in path.read_text().splitlines() if line]
    new = [line.rstrip(",\n").split(",") for line in (tmp_path / "k.csv").read_text().splitlines()]
    assert len(orig) == len(new)
    for a, b in zip(orig, new, strict=True):
        assert a[0] == b[0]  # timestamps to the tick
        assert [float(v) for v in a[1:]] == [float(v) for v in b[1:]]


@pytest.mark.parametrize("path", as_params(shared_files("ntu_*/*.skeleton")), ids=path_id)
def test_real_ntu_rewrites_to_the_same_numbers(tmp_path: Path, path: Path) -> None:
    rec = skelfix.read(path)
    skelfix.write(rec, tmp_path / "n.skeleton")
    orig = path.read_text().split()
    new = (tmp_path / "n.skeleton").read_text().split()
    assert len(orig) == len(new)
    assert [float(v) for v in orig] == [float(v) for v in new]
    assert_same(rec, skelfix.read(tmp_path / "n.skeleton"))


@pytest.mark.parametrize("path", as_params(shared_files("cmu_mocap_bvh/*.bvh")[:1]), ids=path_id)
def test_bvh_maps_to_kinect_v2_and_writes_as_ntu(tmp_path: Path, path: Path) -> None:
    rec = skelfix.to_kinect_v2(skelfix.read(path))
    assert rec.topology is KINECT_V2
    assert np.all(np.isfinite(rec.bodies[0].positions))
    skelfix.write(rec, tmp_path / "m.skeleton")
    back = skelfix.read(tmp_path / "m.skeleton")
    # NTU is 30 Hz without timestamps: a 120 Hz take keeps the first frame of each 1/30 s slot.
    slot = np.rint((rec.times - rec.times[0]) * 30).astype(int)
    first = np.flatnonzero(np.diff(np.concatenate([[-1], slot])) > 0)
    assert back.n_frames == slot[-1] + 1
    np.testing.assert_array_equal(back.bodies[0].positions, rec.bodies[0].positions[first])


@settings(max_examples=200, deadline=None)
@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=50))
def test_written_numbers_read_back_exactly_with_pythons_own_parser(values: list[float]) -> None:
    """The fast number text (orjson's) against Python's ``float()``: every finite double comes
    back bit for bit (``-0.0`` included), NaN is the empty field, ±inf its ``repr``; rows of
    points say the same numbers."""
    from skelfix.formats._text import fmt_float, fmt_floats, fmt_points

    tokens = fmt_floats(np.asarray(values, dtype=np.float64))
    assert len(tokens) == len(values)
    for v, tok in zip(values, tokens, strict=True):
        assert "," not in tok
        assert "\n" not in tok
        if np.isnan(v):
            assert tok == ""
        else:
            back = float(tok)
            assert back == v, (v, tok)
            assert np.signbit(back) == np.signbit(v), (v, tok)
        assert fmt_float(v) == tok
    usable = len(values) - len(values) % 3
    points = fmt_points(np.asarray(values[:usable], dtype=np.float64).reshape(-1, 3))
    assert ",".join(points).split(",") == (tokens[:usable] if usable else [""])
