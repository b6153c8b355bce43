"""``skelfix clean FOLDER|GLOB -o OUTDIR``: many files, in processes or on a real Dask cluster,
resumable, one bad file never stopping the run."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.cli import main
from skelfix.dataset.batch import MANIFEST, plan, run_tasks
from skelfix.synth.performer import perform
from skelfix.synth.simulator import observe


def _tree(root: Path, n: int = 6) -> list[Path]:
    """NTU-shaped files in two sub-folders, and a bad one."""
    paths = []
    for k in range(n):
        obs, _ = observe(perform("arm-raise", seconds=1.5, seed=k), seed=k)
        p = root / f"S00{k % 2 + 1}" / f"S00{k % 2 + 1}C001P00{k}R001A001.skeleton"
        p.parent.mkdir(parents=True, exist_ok=True)
        skelfix.write(obs, p)
        paths.append(p)
    (root / "S001" / "broken.skeleton").write_text("12\n1\n72057594037927936 0 1\n")
    (root / "README.md").write_text("not a recording")
    return paths


def test_a_folder_in_two_processes_then_resumed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = _tree(tmp_path / "in")
    out = tmp_path / "out"
    report = tmp_path / "report.json"
    code = main(["clean", str(tmp_path / "in"), "-o", str(out), "--jobs", "2", "--method",
                 "paper", "--report", str(report)])  # fmt: skip
    assert code == 1  # one file failed: said, and the run went on
    text = capsys.readouterr().out
    assert "7 files: 6 cleaned, 0 already done, 1 failed" in text
    assert "broken.skeleton" in text
    rep = json.loads(report.read_text())
    assert rep["cleaned"] == 6
    assert rep["failed"] == 1
    assert rep["failures"][0]["file"].endswith("broken.skeleton")
    assert rep["body_frames"] == sum(skelfix.read(p).bodies[0].present.sum() for p in src)
    # The outputs mirror the inputs and are what `clean` makes of each file alone.
    for p in src:
        got = out / p.parent.name / (p.stem + ".csv")
        one = tmp_path / "one.csv"
        assert main(["clean", str(p), "-o", str(one), "--method", "paper"]) == 0
        a, b = skelfix.read(got), skelfix.read(one)
        np.testing.assert_allclose(a.bodies[0].positions, b.bodies[0].positions, equal_nan=True)
    capsys.readouterr()
    # Again: nothing to do but the bad file; a changed input is made again.
    os.utime(src[0], ns=(1, 1))
    assert main(["clean", str(tmp_path / "in"), "-o", str(out), "--method", "paper"]) == 1
    assert "7 files: 1 cleaned, 5 already done, 1 failed" in capsys.readouterr().out
    assert (out / MANIFEST).is_file()


def test_a_glob_and_a_changed_method_are_redone(tmp_path: Path) -> None:
    _tree(tmp_path / "in", n=3)
    pattern = str(tmp_path / "in" / "S001" / "*C001*.skeleton")
    tasks = plan(pattern, tmp_path / "out", "raw")
    assert [Path(t.dst).name for t in tasks] == [Path(t.src).stem + ".csv" for t in tasks]
    first = run_tasks(tasks, tmp_path / "out")
    assert all(r.error is None and not r.skipped for r in first)
    again = run_tasks(plan(pattern, tmp_path / "out", "raw"), tmp_path / "out")
    assert all(r.skipped for r in again)
    other = run_tasks(plan(pattern, tmp_path / "out", "paper"), tmp_path / "out")
    assert not any(r.skipped for r in other)


def _hold_port(port: int) -> socket.socket | None:
    """A listening socket on ``port`` (None when something else holds it already)."""
    s = socket.socket()
    try:
        s.bind(("0.0.0.0", port))
    except OSError:
        s.close()
        return None
    s.listen()
    return s


def test_on_a_real_dask_cluster(tmp_path: Path) -> None:
    """With Dask's default HTTP port (8787) taken, as by another cluster on the machine: the
    cluster takes a free port (``dashboard_address=":0"``), with no warning."""
    distributed = pytest.importorskip("distributed", reason="dask.distributed not installed")
    src = _tree(tmp_path / "in", n=4)
    held = _hold_port(8787)
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=":0") as cluster:  # fmt: skip
            code = main(["clean", str(tmp_path / "in"), "-o", str(tmp_path / "out"), "--dask",
                         cluster.scheduler_address])  # fmt: skip
    finally:
        if held is not None:
            held.close()
    assert code == 1  # the broken file
    for p in src:
        assert (tmp_path / "out" / p.parent.name / (p.stem + ".csv")).is_file()


def test_bad_batch_options_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no recordings in"):
        plan(str(tmp_path / "*.skeleton"), tmp_path / "out", "raw")
    with pytest.raises(ValueError, match="no such folder"):
        plan(str(tmp_path / "missing"), tmp_path / "out", "raw")


def test_a_record_cut_short_by_a_crash_redoes_only_that_file(tmp_path: Path) -> None:
    """The record is appended one line per finished file; a crash that cuts its last line
    costs that file only, and the record stays readable after the next run."""
    _tree(tmp_path / "in", n=3)
    pattern = str(tmp_path / "in" / "S001" / "*C001*.skeleton")
    out = tmp_path / "out"
    first = run_tasks(plan(pattern, out, "raw"), out)
    assert len(first) == 2
    assert all(r.error is None for r in first)
    record = out / MANIFEST
    lines = record.read_bytes().splitlines(keepends=True)
    assert len(lines) == 2
    record.write_bytes(lines[0] + lines[1][: len(lines[1]) // 2])  # torn
    again = run_tasks(plan(pattern, out, "raw"), out)
    assert sorted(r.skipped for r in again) == [False, True]
    entries = [json.loads(x) for x in record.read_bytes().splitlines() if x.strip()[-1:] == b"}"]
    assert len(entries) == 2  # the kept line and the file made again
    assert all(r.skipped for r in run_tasks(plan(pattern, out, "raw"), out))


def test_the_dataset_benchmark_prints_every_run_and_where_a_file_goes(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from skelfix.bench.dataset import main as bench

    assert bench(["--files", "24"]) == 0
    out = capsys.readouterr().out
    stages = next(line for line in out.splitlines() if line.startswith("one file on one core"))
    for stage in ("read", "clean", "write skelfix-csv", "write npz"):
        assert f"{stage} " in stages
    rows = [line for line in out.splitlines() if line.startswith(("| --jobs", "| Dask"))]
    assert [r.split(" | ")[0] for r in rows][:3] == [
        "| --jobs 1",
        "| --jobs 2",
        "| --jobs 1 --to npz",
    ]
    assert all("failed" not in line for line in out.splitlines())
    assert "--jobs 2 on two files: " in out  # its workers' start-up, said apart
    if "Dask" in rows[-1]:
        assert "Dask workers started and warmed" in out


def test_a_report_folder_accounts_for_every_repair(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--report FOLDER: report.json with each file's repairs, report.md with the totals and the
    files with the most, and the plots. The totals are checked against the cleaned files'
    own provenance, counted here; bone CV and jitter fall from before to after."""
    from skelfix.model.recording import Provenance

    src = tmp_path / "in"
    src.mkdir()
    for k, motion in enumerate(("squat", "walk-circle", "arm-raise")):
        obs, _ = observe(perform(motion, seconds=4.0, seed=k), seed=k)
        skelfix.write(obs, src / f"{motion}.csv")
    out, report = tmp_path / "out", tmp_path / "report"
    assert main(["clean", str(src), "-o", str(out), "--to", "npz", "--report", str(report)]) == 0
    assert "report.md" in capsys.readouterr().out
    summed = json.loads((report / "report.json").read_text())
    md = (report / "report.md").read_text()
    counted = dict.fromkeys(("estimated", "fitted", "predicted", "swapped"), 0)
    for r in summed["results"]:
        cleaned = skelfix.read(r["dst"])
        for b in cleaned.bodies:
            assert b.provenance is not None
            prov = b.provenance[b.present]
            for name in counted:
                counted[name] += int(np.count_nonzero(prov == Provenance[name.upper()]))
        a = r["repairs"]
        assert a["bone_cv_pct"][1] < a["bone_cv_pct"][0]  # the lengths held
        assert a["jitter_mm"][1] < a["jitter_mm"][0]
        assert a["not_people"] == []
    assert counted["estimated"] > 0
    assert f"| estimated (the camera gave none) | {counted['estimated']:,} |" in md
    assert f"| swap repaired (left and right) | {counted['swapped']:,} |" in md
    assert "## The files with the most repaired" in md
    for png in ("repairs.png", "bone_cv.png"):
        assert (report / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Its own report is written again; a user's report.md in another folder is never replaced.
    assert main(["clean", str(src), "-o", str(out), "--to", "npz", "--report", str(report)]) == 0
    theirs = tmp_path / "notes"
    theirs.mkdir()
    (theirs / "report.md").write_text("my own notes\n")
    capsys.readouterr()
    assert main(["clean", str(src), "-o", str(out), "--to", "npz", "--report", str(theirs)]) == 2
    assert "holds report.md, which no earlier report made" in capsys.readouterr().err
    assert (theirs / "report.md").read_text() == "my own notes\n"
    assert not (theirs / "report.json").exists()
