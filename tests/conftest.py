"""Shared test helpers: where the shared recordings live (read in place, never copied)."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def shared_files(pattern: str = "**/*") -> list[Path]:
    """Data files under ../shared/data (empty when the folder is absent)."""
    if not SHARED_DATA.is_dir():
        return []
    return sorted(p for p in SHARED_DATA.glob(pattern) if p.is_file() and p.name != "SOURCE.md")


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not present at {SHARED_DATA}")
    return SHARED_DATA
