"""`skelfix bench` and `skelfix simulate` from the command line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import skelfix
from skelfix.cli import main
from skelfix.model.skeleton import Topology
from skelfix.synth.performer import MOTIONS

from .conftest import SHARED_DATA


def test_quick_bench_reproduces_and_marks_the_best(tmp_path: Path) -> None:
    methods = ["raw", "lerp", "paper"]
    (tmp_path / "none").mkdir()  # an empty data folder: simulated takes only
    for run in ("a", "b"):
        assert (
            main(
                [
                    "bench",
                    "--quick",
                    "--data",
                    str(tmp_path / "none"),
                    "--out",
                    str(tmp_path / run),
                    "--methods",
                    *methods,
                ]
            )
            == 0
        )
    a = (tmp_path / "a" / "report.md").read_text()
    assert a == (tmp_path / "b" / "report.md").read_text()
    assert "## sim-builtin" in a
    assert "**" in a
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    assert report["schema_version"] == 1
    rows = report["datasets"]["sim-builtin"]["methods"]
    assert set(rows) == set(methods)
    assert rows["raw"]["jitter_ratio"] == 1.0
    assert rows["lerp"]["lag_ms"] > rows["raw"]["lag_ms"] + 20  # LERP lags, as published
    assert (tmp_path / "a" / "pareto_sim-builtin.png").stat().st_size > 1000
    assert set(report["machine"]["live_cost_us_per_body_frame"]) == set(methods)


@pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="shared recordings absent")
def test_quick_bench_with_the_shared_data(tmp_path: Path) -> None:
    assert (
        main(
            [
                "bench",
                "--quick",
                "--data",
                str(SHARED_DATA),
                "--out",
                str(tmp_path),
                "--methods",
                "raw",
                "paper",
            ]
        )
        == 0
    )
    report = json.loads((tmp_path / "report.json").read_text())
    assert {"sim-builtin", "sim-cmu", "real-kinect2"} <= set(report["datasets"])
    real = report["datasets"]["real-kinect2"]["methods"]
    assert real["raw"]["loo_coverage_pct"] == 0.0  # raw has nothing to offer for a hidden joint
    assert real["paper"]["loo_coverage_pct"] > 90
    assert "Calibration" in (tmp_path / "report.md").read_text()


def test_simulate_lists_and_writes_observation_and_truth(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", "--list"]) == 0
    assert capsys.readouterr().out.split() == list(MOTIONS)
    out = tmp_path / "squat.csv"
    assert (
        main(
            [
                "simulate",
                "squat",
                "-o",
                str(out),
                "--seconds",
                "3",
                "--seed",
                "4",
                "--camera",
                "2.0,0.9",
            ]
        )
        == 0
    )
    obs, truth = skelfix.read(out), skelfix.read(tmp_path / "squat.truth.csv")
    assert obs.n_frames == truth.n_frames
    assert (obs.bodies[0].states != 2).any()
    assert (truth.bodies[0].states == 2).all()
    assert main(["simulate", "squat", "-o", str(out), "--camera", "sideways"]) == 2
    assert main(["simulate", "hula", "-o", str(out)]) == 2


def test_bench_with_skelfix_has_targets_and_ablation(tmp_path: Path) -> None:
    from skelfix.bench.score import ABLATIONS

    methods = ["raw", "one-euro", "paper", "skelfix", "skelfix-offline"]
    (tmp_path / "none").mkdir()  # an empty data folder: simulated takes only
    args = ["bench", "--quick", "--data", str(tmp_path / "none"), "--out", str(tmp_path)]
    assert main([*args, "--methods", *methods]) == 0
    text = (tmp_path / "report.md").read_text()
    targets = text.split("## Targets for `skelfix`")[1].split("\n## ")[0]
    rows = [r for r in targets.splitlines() if r.startswith("| sim-builtin |")]
    assert len(rows) == 8  # the eight simulated targets, each with its figure and bar
    report = json.loads((tmp_path / "report.json").read_text())
    sim = report["datasets"]["sim-builtin"]["methods"]
    mpjpe_ratio = sim["skelfix"]["mpjpe_mm"] / min(
        sim[m]["mpjpe_mm"] for m in ("raw", "one-euro", "paper")
    )
    assert f"| {mpjpe_ratio:.2f} |" in rows[0]
    # The same targets in the JSON, each simulated one with its interval as the table gives it.
    first = report["targets"][0]
    assert first["dataset"] == "sim-builtin"
    assert first["skelfix"] == pytest.approx(mpjpe_ratio, abs=1e-4)
    lo, hi = first["interval_90"]
    assert f"| {lo:.2f}–{hi:.2f} |" in rows[0]
    assert lo < hi
    assert len([t for t in report["targets"] if t["dataset"] == "sim-builtin"]) == 8
    # The floor: the camera's slow error, as the simulator made it, against the same baseline.
    from skelfix.bench.cases import sim_cases

    builtin = [c for c in sim_cases(None, quick=True, quiet=True) if c.dataset == "sim-builtin"]
    slow = np.mean([np.linalg.norm(c.observation.bodies[0].extras["slow_error"], axis=-1).mean()
                    for c in builtin]) * 1000  # fmt: skip
    assert report["datasets"]["sim-builtin"]["slow_error_mm"] == pytest.approx(slow, abs=1e-3)
    floor = text.split("## What a filter can reach")[1].split("\n## ")[0]
    row = next(r for r in floor.splitlines() if r.startswith("| sim-builtin |"))
    best = min(sim[m]["mpjpe_mm"] for m in ("raw", "one-euro", "paper"))
    assert f"| {slow:.2f} | {slow / best:.2f} | {mpjpe_ratio:.2f} |" in row
    # The quiet camera: raw output on the takes' quiet twins, scored here from the simulator's
    # own twins (not the bench's), and its bar.
    from skelfix.model.metrics import mpjpe_mm

    quiet_raw = np.mean([mpjpe_mm(c.quiet.bodies[0].positions, c.truth.bodies[0].positions)[0]
                         for c in builtin if c.quiet is not None])  # fmt: skip
    assert all(c.quiet is not None for c in builtin)
    got = report["datasets"]["sim-builtin"]["quiet_camera"]
    assert got["raw"]["mpjpe_mm"] == pytest.approx(quiet_raw, abs=1e-3)
    assert got["raw"]["mpjpe_mm"] < sim["raw"]["mpjpe_mm"]  # the fast faults are a share of it
    quiet = text.split("## What a filter can reach: the same camera")[1].split("\n## ")[0]
    row = next(r for r in quiet.splitlines() if r.startswith("| sim-builtin |"))
    assert row.startswith(f"| sim-builtin | {0.6 * best:.2f} | {quiet_raw:.2f} | ")
    assert f"| {got['skelfix']['mpjpe_mm']:.2f} | {sim['skelfix']['mpjpe_mm']:.2f} |" in row

    # The first second: raw's error there, scored here from the takes (the output is the camera's)
    def first_second(c: Any) -> float:
        b = c.observation.bodies[0]
        t = c.observation.times - c.observation.times[np.flatnonzero(b.present)[0]]
        early = (t >= 0) & (t < 1.0)
        return mpjpe_mm(b.positions[early], c.truth.bodies[0].positions[early])[0]

    raw_first = np.mean([first_second(c) for c in builtin])
    assert sim["raw"]["first_mm"] == pytest.approx(raw_first, abs=1e-3)
    firsts = text.split("## The first second")[1].split("\n## ")[0]
    row = next(r for r in firsts.splitlines() if r.startswith("| sim-builtin |"))
    assert row.startswith(f"| sim-builtin | {raw_first:.1f} / ")
    assert f"{sim['skelfix']['first_mm']:.1f} / {sim['skelfix']['first_untracked_mm']:.1f}" in row
    assert "first second: untracked error / paper" in targets
    ablation = text.split("## Ablation")[1].split("\n## ")[0]
    for spec in ABLATIONS.values():
        assert f"`{spec}`" in ablation
        assert spec in sim  # the ablated variants are measured like any method
    assert "skelfix-offline" not in report["machine"]["live_cost_us_per_body_frame"]
    assert (tmp_path / "pareto_sim-builtin.png").stat().st_size > 1000


def test_simulate_names_what_it_could_not_find(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", "nope", "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "nope: neither a motion" in err
    assert "walk-circle" in err
    assert err.count("\n") == 1  # one line, no traceback
    # The tuning-only motions can be simulated too (to reproduce the tuning takes).
    assert main(["simulate", "march", "-o", str(tmp_path / "m.csv"), "--seconds", "1"]) == 0


def test_tune_reports_each_value_on_the_tuning_takes(capsys: pytest.CaptureFixture[str]) -> None:
    """``python -m skelfix.bench.tune``: every value (the default first) on every tuning group
    and the leave-joint-out protocol; the IK switched off misses hidden knees and elbows by more
    on that protocol than the default; an unknown setting is refused by name."""
    from skelfix.bench import tune

    assert tune.main(["use_ik", "false", "--seconds", "4"]) == 0
    out = capsys.readouterr().out
    loo = {}
    for line in out.splitlines():
        words = line.split()
        if len(words) > 2 and words[1] == "leave-joint-out":
            loo[words[0]] = float(words[2])
    assert set(loo) == {"true", "false"}
    assert loo["false"] > loo["true"]
    rows = [
        line.split()[:2] for line in out.splitlines() if line.split()[:1] in (["true"], ["false"])
    ]
    for group in ("tuning", "tuning-crossing", "tuning-side2", "tuning-upper"):
        assert sorted(v for v, g in rows if g == group) == ["false", "true"]
    with pytest.raises(SystemExit):
        tune.main(["no_such_setting", "1"])
    assert "unknown setting 'no_such_setting'" in capsys.readouterr().err


def test_tune_checks_the_values_on_the_real_files(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """``--real``: each value's leave-joint-out on the real files (read in place) and the
    leave-one-take-out choice; the IK switched off misses hidden joints by more there too."""
    from skelfix.bench import tune

    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not present at {SHARED_DATA}")
    assert tune.main(["use_ik", "false", "--seconds", "2", "--real", str(SHARED_DATA)]) == 0
    out = capsys.readouterr().out
    real = {w[0]: float(w[3]) for w in map(str.split, out.splitlines())
            if w[1:3] == ["real", "leave-out"]}  # fmt: skip
    assert set(real) == {"true", "false"}
    assert real["false"] > real["true"]
    (chosen,) = [line for line in out.splitlines() if line.startswith("real files, each take")]
    picks = chosen.split(": ")[1].split(";")[0].split(", ")
    assert len(picks) >= 3
    assert set(picks) <= {"0", "1"}
    with pytest.raises(SystemExit):
        tune.main(["use_ik", "false", "--real", str(tmp_path)])
    assert "no real Kinect v2 files under" in capsys.readouterr().err


def test_the_length_prior_measured_on_other_takes_still_steadies_the_real_bones() -> None:
    """The ``skelfix`` length prior's shares come from the real files: measured on the other
    takes only, each real take's limbs still measure short (every fold), and its bones vary
    less than with the adult averages as the prior (bone CV, the report's mean of per-take
    medians), at no real cost in leave-joint-out error against the averages it replaced: within
    1.5 % (measured 0.98 % before the thumb had a share of its own, 1.06 % with it: 34.15 and
    34.18 mm against 33.82). (The shipped prior, measured on all ten takes, flatters them: 2 %
    less leave-out error than the other takes' shares, with bone lengths learnt over 0.75 s;
    0.6 % over 2 s.)"""
    import numpy as np

    from skelfix.bench.cases import real_recordings
    from skelfix.bench.crossval import prior_cross_validated
    from skelfix.bench.leave_out import leave_out, loo_copies
    from skelfix.bench.score import bone_cv_pair
    from skelfix.methods.skelfix import SkelfixTracker
    from skelfix.model.anthropometry import bone_ratios
    from skelfix.pipeline import clean_many

    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not present at {SHARED_DATA}")
    real = real_recordings(SHARED_DATA)
    r = prior_cross_validated(loo_copies(real), real)
    assert set(r["per_take"]) == {name for name, _ in real}
    lo, hi = r["limb_shares"]
    assert 0.7 < lo <= hi < 0.95

    def averages(topo: Topology, n: int) -> SkelfixTracker:
        return SkelfixTracker(topo, batch=n, prior=bone_ratios())

    outs = clean_many([rec for _, rec in real], "skelfix", build=averages)
    cv_averages = float(np.mean([bone_cv_pair(out)[0] for out in outs]))
    loo_averages = float(np.mean(leave_out("skelfix", loo_copies(real), real, averages)[0]))
    cv = r["cross_validated"]
    print(f"bone CV median: {cv['bone_cv_median_pct']:.2f} % (other takes' shares), "
          f"{cv_averages:.2f} % (averages); leave-out {cv['loo_mm']:.2f} mm "
          f"(averages {loo_averages:.2f}, shipped {r['shipped']['loo_mm']:.2f})")  # fmt: skip
    # 0.73 against 0.80 % since the prior weighs by people's spread (0.9x before): it counts
    # for less against a bone's own samples, its shape with it
    assert cv["bone_cv_median_pct"] < 0.95 * cv_averages
    assert cv["loo_mm"] < 1.015 * loo_averages


def test_report_json_is_strict_json_with_figures_missing() -> None:
    """A figure with no data (NaN, as a take without leave-joint-out runs gives) is written as
    null, so that strict JSON readers (JavaScript's JSON.parse, jq) take report.json."""
    import math

    import numpy as np

    from skelfix.bench.report import json_ready

    raw = {"a": [1.5, float("nan")], "b": {"c": np.float64("inf"), "d": np.int64(3)},
           "e": (np.float32(2.5), "text", None, True)}  # fmt: skip
    text = json.dumps(json_ready(raw), allow_nan=False)
    back = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert back == {"a": [1.5, None], "b": {"c": None, "d": 3}, "e": [2.5, "text", None, True]}
    assert not any(isinstance(v, float) and math.isnan(v) for v in back["a"])


def test_no_two_simulated_takes_share_the_cameras_draws() -> None:
    """Every take has its own camera draws: the slow error (most of each take's error floor)
    of two motions, or of one motion through two cameras, at one seed is uncorrelated, as two
    seeds' are (by chance up to about 0.4, the OU error having few independent stretches in
    20 s), while a take's quiet twin keeps its own take's. Until this, every take of a seed
    had one simulator seed, and these pairs' slow errors correlated at 1.000."""
    from skelfix.bench.cases import camera_seed, sim_cases

    cases = {c.name: c for c in sim_cases(None, quick=False, seeds=(0, 1), quiet=True)
             if c.dataset == "sim-builtin"}  # fmt: skip

    def corr(a: str, b: str) -> float:
        x = cases[a].observation.bodies[0].extras["slow_error"]
        y = cases[b].observation.bodies[0].extras["slow_error"]
        n = min(len(x), len(y))
        x, y = x[:n].ravel(), y[:n].ravel()
        ok = np.isfinite(x) & np.isfinite(y)
        return float(np.corrcoef(x[ok], y[ok])[0, 1])

    motions = sorted({n.split("/")[0] for n in cases})
    a, b = motions[0], motions[1]
    for other in (f"{b}/front/s0", f"{a}/near-low/s0", f"{a}/front/s1"):
        assert abs(corr(f"{a}/front/s0", other)) < 0.8, other  # chance: 0.1-0.4
    take = cases[f"{a}/front/s0"]
    assert take.quiet is not None
    np.testing.assert_array_equal(take.quiet.bodies[0].extras["slow_error"],
                                  take.observation.bodies[0].extras["slow_error"])  # fmt: skip
    assert (
        camera_seed("sim-builtin", f"{a}/front/s0", 0)
        == camera_seed("sim-builtin", f"{a}/front/s0", 0)
        != camera_seed("sim-upper", f"{a}/front/s0", 0)
    )


def test_a_targets_interval_draws_motions_again_not_only_takes() -> None:
    """The targets' intervals resample motions, then takes: two motions whose ten takes each
    sit exactly at 0.4 and at 0.8 of raw leave the ratio anywhere from 0.4 to 0.8 (whichever
    motions are drawn), where resampling the twenty takes alone would keep it near 0.6; every
    take at 0.5 leaves no doubt at all."""
    from skelfix.bench.score import Table
    from skelfix.bench.targets import interval

    rng = np.random.default_rng(1)
    raw = [{"mpjpe_mm": float(v)} for v in rng.uniform(20, 40, size=20)]
    t = Table("sim-x", "two motions", 20, motions=["a"] * 10 + ["b"] * 10)
    t.takes = {
        "raw": raw,
        "skelfix": [{"mpjpe_mm": r["mpjpe_mm"] * (0.4 if k < 10 else 0.8)}
                    for k, r in enumerate(raw)],
    }  # fmt: skip
    lo, hi = interval(t, "mpjpe_mm", "raw")
    assert lo < 0.45, (lo, hi)
    assert hi > 0.75, (lo, hi)
    same = Table("sim-y", "one ratio", 20, motions=t.motions)
    same.takes = {"raw": raw, "skelfix": [{"mpjpe_mm": 0.5 * r["mpjpe_mm"]} for r in raw]}
    assert interval(same, "mpjpe_mm", "raw") == pytest.approx((0.5, 0.5))
    # Without a ratio: the mean itself; a method whose takes are not kept has none.
    lo, hi = interval(same, "mpjpe_mm")
    assert min(r["mpjpe_mm"] for r in raw) / 2 < lo < hi < max(r["mpjpe_mm"] for r in raw) / 2
    assert np.isnan(interval(same, "mpjpe_mm", "paper")[0])


def test_the_report_shows_each_motion_on_its_own() -> None:
    """A data set's figure is a mean over its takes, and one motion can carry it. Two motions
    at 0.3 and 1.1 of raw's MPJPE: the per-motion rows must give each, as the ratio of the
    means over the motion's takes (as for a data set; the mean of the takes' ratios would be
    0.275), with its tracked-joint and jitter ratios and its lag, and flag the one worse than
    the baseline."""
    from skelfix.bench.report import per_motion_lines
    from skelfix.bench.score import Table
    from skelfix.bench.targets import per_motion

    def take(mpjpe: float, jitter: float, lag: float) -> dict[str, float]:
        return {"mpjpe_mm": mpjpe, "mpjpe_tracked_mm": mpjpe / 2, "jitter_mm": jitter,
                "lag_ms": lag}  # fmt: skip

    t = Table("sim-x", "two motions", 4, motions=["wave", "wave", "jab", "jab"])
    t.takes = {
        "raw": [take(20, 10, 0), take(40, 30, 0), take(30, 20, 0), take(30, 20, 0)],
        "skelfix": [take(4, 2, 1), take(14, 6, 3), take(33, 16, 10), take(33, 16, 14)],
    }
    t.rows = {m: {"mpjpe_mm": float(np.mean([r["mpjpe_mm"] for r in t.takes[m]]))}
              for m in t.takes}  # fmt: skip
    got = {motion: (n, row) for motion, n, row in per_motion(t)}
    assert list(got) == ["wave", "jab"]
    assert got["wave"][0] == 2
    assert got["wave"][1]["mpjpe"] == pytest.approx(0.3)
    assert got["wave"][1]["tracked"] == pytest.approx(0.3)
    assert got["wave"][1]["jitter"] == pytest.approx(0.2)
    assert got["wave"][1]["lag_ms"] == pytest.approx(2.0)
    assert got["jab"][1]["mpjpe"] == pytest.approx(1.1)
    assert got["jab"][1]["lag_ms"] == pytest.approx(12.0)
    text = "\n".join(per_motion_lines([t]))
    assert "| sim-x | jab | 2 | **1.10** | **1.10** | 0.80 | 12.0 |" in text
    assert "| sim-x | wave | 2 | 0.30 | 0.30 | 0.20 | 2.0 |" in text
