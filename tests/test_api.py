"""The public API is what ``__all__`` says, and each name in it exists."""

from __future__ import annotations

import importlib

import pytest

import skelfix

MODULES = ["skelfix", "skelfix.skeleton", "skelfix.recording", "skelfix.errors",
           "skelfix.formats", "skelfix.metrics", "skelfix.mapping", "skelfix.frames",
           "skelfix.rotations"]  # fmt: skip


@pytest.mark.parametrize("name", MODULES)
def test_all_names_exist(name: str) -> None:
    mod = importlib.import_module(name)
    assert mod.__all__, name
    for attr in mod.__all__:
        assert hasattr(mod, attr), f"{name}.{attr}"


def test_top_level_api() -> None:
    assert set(skelfix.__all__) >= {
        "read",
        "write",
        "Recording",
        "Body",
        "Topology",
        "State",
        "Provenance",
        "FormatError",
        "SkelfixError",
    }
    assert sorted(skelfix.__all__) == skelfix.__all__ or len(set(skelfix.__all__)) == len(
        skelfix.__all__
    )


def test_error_hierarchy() -> None:
    assert issubclass(skelfix.TruncatedFileError, skelfix.FormatError)
    assert issubclass(skelfix.FormatError, skelfix.SkelfixError)
    assert issubclass(skelfix.FormatError, ValueError)
    e = skelfix.FormatError("bad", path="f.csv", line=3, frame=2, expected="1", found="2")
    assert str(e) == "f.csv:3: bad; frame 2; expected 1; found '2'"
