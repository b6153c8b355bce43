"""The golden files (``tests/golden``): each method's spec, compiled and interpreted."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from skelfix.methods import COMPILED

from .golden.check import check
from .golden.make import GOLDEN

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", list(GOLDEN))
def test_method_matches_golden_file(name: str) -> None:
    assert COMPILED, "the suite runs the compiled kernels; SKELFIX_NO_JIT is checked below"
    check(name)


def test_interpreted_kernels_match_golden_files() -> None:
    """``SKELFIX_NO_JIT=1`` runs the same kernel source as Python: same results."""
    env = dict(os.environ, SKELFIX_NO_JIT="1")
    res = subprocess.run(
        [sys.executable, "-m", "tests.golden.check"], cwd=ROOT, env=env, capture_output=True,
        text=True, timeout=600,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    lines = res.stdout.splitlines()
    assert len(lines) == len(GOLDEN), lines
    assert all("(interpreted)" in line for line in lines), lines
