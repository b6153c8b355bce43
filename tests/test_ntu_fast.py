"""The NTU reader's compiled fast path gives exactly what the careful reader gives, and steps
aside (to the careful reader's errors) at anything out of the ordinary."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.errors import FormatError
from skelfix.formats._scan import scan_numbers
from skelfix.formats.ntu import _read_careful, _read_fast
from skelfix.methods import COMPILED
from skelfix.synth.performer import perform
from skelfix.synth.simulator import observe

from .conftest import as_params, shared_files

pytestmark = pytest.mark.skipif(not COMPILED, reason="the fast path is compiled only")


def _same(a: skelfix.Recording, b: skelfix.Recording) -> None:
    assert [x.id for x in a.bodies] == [x.id for x in b.bodies]
    np.testing.assert_array_equal(a.times, b.times)
    for x, y in zip(a.bodies, b.bodies, strict=True):
        np.testing.assert_array_equal(x.positions, y.positions)  # bit for bit
        np.testing.assert_array_equal(x.states, y.states)
        np.testing.assert_array_equal(x.present, y.present)
        assert set(x.extras) == set(y.extras)
        for k in y.extras:
            np.testing.assert_array_equal(x.extras[k], y.extras[k])


@pytest.mark.parametrize("path", as_params(shared_files("ntu_*/*.skeleton")))
def test_real_files_read_the_same_both_ways(path: Path) -> None:
    text = path.read_text()
    fast = _read_fast(text, str(path))
    assert fast is not None
    _same(fast, _read_careful(text, str(path)))


def _written(tmp_path: Path) -> Path:
    obs, _ = observe(perform("squat", seconds=2.0, seed=3), seed=3,
                     others=[perform("arm-raise", seconds=2.0, seed=4)])  # fmt: skip
    for b in obs.bodies:  # NTU files hold 7 significant digits (repr's 17 take the slow path)
        b.positions = np.round(b.positions, 6)
    p = tmp_path / "two.skeleton"
    skelfix.write(obs, p)
    return p


def test_a_written_file_with_two_bodies_reads_the_same(tmp_path: Path) -> None:
    p = _written(tmp_path)
    text = p.read_text()
    fast = _read_fast(text, str(p))
    assert fast is not None
    assert len(fast.bodies) == 2
    _same(fast, _read_careful(text, str(p)))


@pytest.mark.parametrize(
    ("change", "error"),
    [
        (lambda t: t.replace("0.", "nan", 1), "not a number|is not"),
        (lambda t: t.replace("\n25\n", "\n24\n", 1), "wrong joint count"),
        # a field moved from one joint line to the next: the same number of tokens
        (lambda t: _move_field(t), "has 11 fields"),
        (lambda t: t + "1\n", "content after the last frame"),
        (lambda t: "\n".join(t.split("\n")[: t.count("\n") // 2]), "file ends early"),
        (lambda t: _same_body_twice(t), "appears twice in one frame"),
    ],
)
def test_out_of_the_ordinary_goes_to_the_careful_reader(
    tmp_path: Path, change: object, error: str
) -> None:
    text = _written(tmp_path).read_text()
    bad = change(text)  # type: ignore[operator]
    assert _read_fast(bad, "bad.skeleton") is None
    p = tmp_path / "bad.skeleton"
    p.write_text(bad)
    with pytest.raises(FormatError, match=error):
        skelfix.read(p)


def _same_body_twice(text: str) -> str:
    """The second body of the first two-body frame given the first one's id."""
    lines = text.split("\n")
    k = next(i for i, ln in enumerate(lines) if ln.strip() == "2")
    parts = lines[k + 28].split()
    parts[0] = lines[k + 1].split()[0]
    lines[k + 28] = " ".join(parts)
    return "\n".join(lines)


def _move_field(text: str) -> str:
    lines = text.split("\n")
    k = next(i for i, ln in enumerate(lines) if len(ln.split()) == 12)
    a, b = lines[k].split(), lines[k + 1].split()
    lines[k], lines[k + 1] = " ".join(a[:-1]), " ".join([a[-1], *b])
    return "\n".join(lines)


def test_the_scan_matches_python_floats() -> None:
    rng = np.random.default_rng(0)
    vals = rng.normal(size=2000) * 10.0 ** rng.integers(-3, 5, size=2000)  # skeleton numbers
    text = "\n".join(f"{v:.7g} {v:.15g} {int(v * 1000)}" for v in vals)
    scanned = scan_numbers(text)
    assert scanned is not None
    got, _, counts = scanned
    want = [float(tok) for tok in text.split()]
    assert got.tolist() == want  # exactly Python's own float of each token
    assert counts.tolist() == [3] * len(vals)
    assert scan_numbers("1.0 inf") is None
    assert scan_numbers("0.12345678901234567") is None  # 17 digits: the careful reader
    assert scan_numbers("5.09155387784432e-09") is None  # 10^-23: beyond the exact fast path
    ids = scan_numbers("72057594037931648 -3")
    assert ids is not None
    assert ids[1].tolist() == [72057594037931648, -3]
