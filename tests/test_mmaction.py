"""The pyskl annotation file loaded by mmaction2 itself: its ``PoseDataset`` and pipelines, in
their own environment (``scripts/mmaction-env``: mmaction2 1.2.0 on the CPU build of PyTorch),
run by ``tests/reference/mmaction_pose.py``."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
from pathlib import Path
from typing import Any

import pytest

from skelfix.cli import main

from .test_pyskl import NAMES, _folder

ROOT = Path(__file__).resolve().parents[1]
LOADER = ROOT / "tests" / "reference" / "mmaction_pose.py"


def _python() -> Path:
    given = os.environ.get("SKELFIX_MMACTION_PYTHON")
    path = Path(given) if given else ROOT / ".venv-mmaction" / "bin" / "python"
    if not path.is_file():
        pytest.skip(f"no mmaction2 environment at {path}: run scripts/mmaction-env")
    return path


def _load(pkl: Path, pipeline: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(_python()), str(LOADER), str(pkl), pipeline],
                          capture_output=True, text=True, timeout=600)  # fmt: skip


def _result(done: subprocess.CompletedProcess[str]) -> dict[str, list[dict[str, Any]]]:
    assert done.returncode == 0, done.stderr[-2000:]
    line = next(x for x in done.stdout.splitlines() if x.startswith("RESULT "))
    out: dict[str, list[dict[str, Any]]] = json.loads(line[len("RESULT ") :])
    return out


def test_mmaction2_trains_on_the_file(tmp_path: Path) -> None:
    _python()
    src = _folder(tmp_path)
    scored, plain = tmp_path / "ntu.pkl", tmp_path / "ntu-plain.pkl"
    assert main(["clean", str(src), "--to", "pyskl", "-o", str(scored)]) == 0
    assert main(["clean", str(src), "--to", "pyskl", "-o", str(plain), "--no-scores"]) == 0
    splits = pickle.loads(plain.read_bytes())["split"]
    labels = {n: int(n[-3:]) - 1 for n in NAMES}  # the A-number, from the name itself
    # The stock NTU 3D pipeline, on the file without scores.
    stock = _result(_load(plain, "stock"))
    for split, items in stock.items():
        assert sorted(i["frame_dir"] for i in items) == sorted(splits[split])
        for i in items:
            assert i["label"] == labels[i["frame_dir"]]
            assert i["shape"] == [1, 2, 48, 25, 3]  # clips, people, frames, joints, xyz
            assert i["finite"]
    # With the scores: a fourth channel, the provenance's scores and nothing else.
    with_scores = _result(_load(scored, "scored"))
    values: set[float] = set()
    for split, items in with_scores.items():
        assert sorted(i["frame_dir"] for i in items) == sorted(splits[split])
        for i in items:
            assert i["shape"] == [1, 2, 48, 25, 4]
            values |= set(i["last_channel"])
    assert 1.0 in values
    assert values <= {0.0, 0.3, 0.5, 0.9, 1.0}
    # Why --no-scores: the stock pipeline refuses a 3D annotation with scores.
    refused = _load(scored, "stock")
    assert refused.returncode != 0
    assert "AssertionError" in refused.stderr
