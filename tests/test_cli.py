"""The command line: help, info, convert between formats, example; errors as exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.cli import build_parser, main

from .conftest import shared_files


def test_help_lists_every_command_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert isinstance(sub.choices, dict)
    names = list(sub.choices)
    assert {"info", "convert", "example"} <= set(names)
    for name in names:
        assert any(line.strip().startswith(name + " ") for line in out.splitlines()), name


def test_example_then_info_and_convert_round_trip(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ex = tmp_path / "ex.csv"
    assert main(["example", "-o", str(ex), "--seed", "5"]) == 0
    assert main(["info", str(ex), "--json"]) == 0
    capsys.readouterr()
    for target, fmt in (("a.skeleton", "ntu"), ("b.csv", "kinect-csv"), ("c.csv", None)):
        args = ["convert", str(ex), str(tmp_path / target)] + (["--to", fmt] if fmt else [])
        assert main(args) == 0
        back = skelfix.read(tmp_path / target)
        assert back.meta["format"] == (fmt or "skelfix-csv")
        orig = skelfix.read(ex)
        np.testing.assert_array_equal(back.bodies[0].positions, orig.bodies[0].positions)


def test_convert_requires_one_body_for_kinect_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    two = shared_files("ntu_rgbd_levelca/S001C003P008R002A058.skeleton")
    if not two:
        pytest.skip("shared recordings absent")
    out = tmp_path / "k.csv"
    assert main(["convert", str(two[0]), str(out), "--to", "kinect-csv"]) == 2
    assert "holds one body" in capsys.readouterr().err
    body = skelfix.read(two[0]).bodies[1].id
    assert main(["convert", str(two[0]), str(out), "--to", "kinect-csv", "--body", body]) == 0
    assert skelfix.read(out).n_frames == 70


def test_bvh_converts_to_kinect_formats(tmp_path: Path) -> None:
    files = shared_files("cmu_mocap_bvh/131_01.bvh")
    if not files:
        pytest.skip("shared recordings absent")
    out = tmp_path / "m.csv"
    assert main(["convert", str(files[0]), str(out), "--to", "kinect-csv"]) == 0
    rec = skelfix.read(out)
    assert rec.topology is skelfix.TOPOLOGIES["kinect_v2"]
    assert rec.n_frames == 994


def test_unknown_things_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    odd = tmp_path / "x.dat"
    odd.write_text("hello world\n")
    assert main(["info", str(odd)]) == 2
    assert main(["convert", str(odd), str(tmp_path / "y.zzz"), "--from", "ntu"]) == 2
    ex = tmp_path / "ex.csv"
    assert main(["example", "-o", str(ex)]) == 0
    assert main(["convert", str(ex), str(tmp_path / "y.zzz")]) == 2
    assert main(["convert", str(ex), str(tmp_path / "y.csv"), "--to", "utkinect"]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(err) == 4
    assert all(line.startswith("skelfix: error: ") for line in err)


def test_the_installed_command_runs(tmp_path: Path) -> None:
    ex = tmp_path / "ex.skeleton"
    run = subprocess.run(
        [sys.executable, "-m", "skelfix", "example", "-o", str(ex)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    run = subprocess.run(
        [sys.executable, "-m", "skelfix", "info", str(ex), "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0
    assert json.loads(run.stdout)["format"] == "ntu"
    bad = tmp_path / "bad.skeleton"
    bad.write_text("3\n1\n")
    run = subprocess.run(
        [sys.executable, "-m", "skelfix", "info", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2
    assert "Traceback" not in run.stderr
    assert run.stderr.count("\n") == 1
