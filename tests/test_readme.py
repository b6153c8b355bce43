"""The README's Python example runs as written (on a take of its own in place of the user's)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

import skelfix
from skelfix.synth.waving import waving

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_python_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Python") :]
    block = re.search(r"```python\n(.*?)```", section, re.S)
    assert block is not None, "the README's Python section has no example"
    monkeypatch.chdir(tmp_path)
    skelfix.write(waving(seconds=1.0, seed=6), tmp_path / "take.skeleton")
    names: dict[str, object] = {}
    exec(compile(block.group(1), "README.md", "exec"), names)  # our own README's example
    assert (tmp_path / "take.clean.csv").is_file()
    assert set(names["pose"]) == {"body-1"}  # type: ignore[call-overload]
    assert os.path.getsize(tmp_path / "take.clean.csv") > 0
