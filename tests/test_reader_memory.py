"""Readers take memory by the data a file holds, not by what it names: each hostile case of
``python -m skelfix.bench.hostile`` (the attacks of the last round) is refused in one line
before its arrays are made, and the honest take beside it in the same format reads."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import pytest

import skelfix
from skelfix.bench.hostile import CASES
from skelfix.errors import FormatError

#: the line each hostile case must get (a part of it)
_ANSWERS = {
    "NTU, 64 ids then 100,000 empty frames": "bodies over 100,001 frames would take",
    "NTU, 64 ids then 1,000,000 empty frames": "bodies over 1,000,001 frames would take",
    "skelfix CSV, 256 ids then 1M empty frames": "256 bodies over 1,000,000 frames would take",
    "npz, 64 bodies x 50,000 frames of zeros": "2,003,603,072 bytes unpacked would take",
    "npz, a header claiming 10^9 frames": "positions claims more data than it holds",
    "BVH, 20,000 sibling joints, 2,000 frames": "40,001 joints over 2,000 frames would take",
}


@pytest.mark.parametrize(("name", "make"), CASES, ids=[c[0] for c in CASES])
def test_a_file_costs_the_memory_of_its_data(name: str, make: object, tmp_path: Path) -> None:
    path = make(tmp_path)  # type: ignore[operator]
    if name not in _ANSWERS:
        assert skelfix.read(path).n_frames == 1800, name  # the honest take, 60 s at 30 Hz
        return
    tracemalloc.start()
    with pytest.raises(FormatError) as caught:
        skelfix.read(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    line = str(caught.value)
    assert _ANSWERS[name] in line, line
    assert path.name in line
    assert "\n" not in line
    assert peak < 150 * path.stat().st_size + 50e6, (name, peak)  # never the gigabytes claimed
