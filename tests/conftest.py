"""Shared test helpers: where the shared recordings live (read in place, never copied)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def shared_files(pattern: str = "**/*") -> list[Path]:
    """Data files under ../shared/data (empty when the folder is absent)."""
    if not SHARED_DATA.is_dir():
        return []
    return sorted(p for p in SHARED_DATA.glob(pattern) if p.is_file() and p.name != "SOURCE.md")


def as_params(paths: Sequence[Any]) -> list[Any]:
    """Parameters for ``parametrize``: the paths, or one skipped case saying why there are none."""
    if paths:
        return list(paths)
    reason = f"shared recordings not present at {SHARED_DATA}"
    if SHARED_DATA.is_dir():
        reason = f"no matching files under {SHARED_DATA}"
    return [pytest.param(None, marks=pytest.mark.skip(reason=reason))]


def path_id(p: Path | None) -> str:
    """Test id for a shared file: its folder and name."""
    return "absent" if p is None else f"{p.parent.name}/{p.name}"


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not present at {SHARED_DATA}")
    return SHARED_DATA
