"""``skelfix bench``: every method through the same harness, on the same inputs.

Writes ``report.md`` (a table per data set, method × metric, the best value in bold),
``report.json`` (the same numbers, with ``schema_version``) and PNG plots into ``--out``.
Everything in the report is seeded and reproduces exactly on a rerun; the live cost, which
depends on the machine, is printed on the console and stored in ``report.json`` under
``machine`` only.

Metric definitions: ``design/method.md`` §6 and :mod:`skelfix.model.metrics`. Choices made here:

- MPJPE averages the joints a method gave a position for; ``coverage`` is the share it gave.
  "tracked" / "untracked" split joints by the *camera's* state in that frame.
- bone-length CV is over every output frame (not only tracked ones): the output should keep
  its proportions everywhere.
- jitter is of ``output − truth`` on simulated data, of the output itself on real data, and
  also as a ratio to ``raw``'s.
- overshoot: a still body translated by 10 cm in one frame, noise-free.
- leave-joint-out (real data): runs of 0.3–2 s of a ``Tracked`` elbow, wrist, hand, knee or
  ankle are hidden (8 per recording, seeded); the error is the distance from the method's
  output to the hidden measurement, averaged over the hidden frames it gave a position for.
"""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..methods import parse_method
from ..methods.base import FloatArray, Stage
from ..model.anthropometry import bone_ratios
from ..model.metrics import (
    bone_length_cv,
    error_jitter_mm,
    jitter_mm,
    lag_ms,
    mpjpe_mm,
    step_overshoot_pct,
)
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V2, Topology
from ..pipeline import BodyFrame, LivePipeline, clean_many
from ..synth.calibration import calibration_table, segment_shares
from .cases import SimCase, real_recordings, sim_cases

__all__ = [
    "DEFAULT_METHODS", "SCHEMA_VERSION", "cross_validated", "hidden_joint_errors", "hide_runs",
    "loo_copies", "nanmean", "prior_cross_validated", "run_bench", "sim_metrics",
]  # fmt: skip

SCHEMA_VERSION = 1
DEFAULT_METHODS = (
    "raw", "kinect-holt", "kinect-holt:some-latency", "kinect-holt:very-smooth",
    "kinect-holt:v2-port", "one-euro", "lerp", "paper", "paper-correction", "paper-kalman",
    "skelfix", "skelfix-offline",
)  # fmt: skip
#: the reference filters people use today (the baselines of the targets, with raw and paper)
REFERENCE_FILTERS = (
    "kinect-holt", "kinect-holt:some-latency", "kinect-holt:very-smooth", "kinect-holt:v2-port",
    "one-euro", "lerp",
)  # fmt: skip
#: the methods also run on the takes seen by the camera without its fast faults
QUIET_METHODS = ("raw", "skelfix")
#: ``skelfix`` with one component switched off at a time (the ablation table)
ABLATIONS = {
    "swap repair": "skelfix:swap_repair=false",
    "bone-length constraint": "skelfix:constrain=false",
    "inferred as weak measurements": "skelfix:use_inferred=false",
    "gate on inferred guesses": "skelfix:inferred_gate_deg=180",
    "IK from a tracked child": "skelfix:use_ik=false",
    "hidden IK joint held where seen": "skelfix:ik_hold_m=0",
    "adaptive measurement noise": "skelfix:adapt_noise=false",
    "left/right length pooling": "skelfix:symmetric_lengths=false",
    "lengths fixed after 30 samples": "skelfix:length_samples=0",
    "lengths learnt in the first 2 s": "skelfix:length_learn_s=0",
    "population prior of bone lengths": "skelfix:length_prior=0",
    "prior weighted by each bone's noise": "skelfix:length_spread=0",
    "stale inferred guesses trusted less": "skelfix:inferred_decay_s=0",
    "swap repair only side-on": "skelfix:swap_facing_deg=90",
    "a guessed root placed by its tracked children too": "skelfix:fuse_inferred_root=false",
    "tree fit to the camera's joints": "skelfix:tree_fit_sweeps=0",
    "a joint found again glides to the camera's place": "skelfix:found_again_pull=1",
    "that glide lasting 0.2 s, not the first frame alone": "skelfix:found_again_s=0",
    "a joint only ever guessed followed slowly": "skelfix:never_tracked_q=1",
    "a manoeuvre caught up with (variances widened)": "skelfix:maneuver_sigmas=0",
    "speed-adapted process noise (best fixed noise instead)": (
        "skelfix:speed_gain=0,accel_psd_bone=0.5,accel_psd_root=0.5"
    ),
}
LOWER_IS_BETTER = {
    "coverage_pct": False,
    "untracked_coverage_pct": False,
    "loo_coverage_pct": False,
}
_LOO_JOINTS = [
    KINECT_V2.index(f"{p}{s}")
    for p in ("Elbow", "Wrist", "Hand", "Knee", "Ankle")
    for s in ("Left", "Right")
]


class Progress:
    """A console progress bar on stderr (a line per 10 % when stderr is not a terminal)."""

    def __init__(self, total: int, label: str) -> None:
        self.total, self.label, self.done, self.last = max(total, 1), label, 0, -1
        self.tty = sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def step(self, what: str = "") -> None:
        self.done += 1
        frac = self.done / self.total
        if self.tty:
            bar = "#" * int(30 * frac)
            sys.stderr.write(f"\r{self.label} [{bar:<30}] {self.done}/{self.total} {what[:30]:<30}")
            if self.done == self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()
        elif int(frac * 10) != self.last:
            self.last = int(frac * 10)
            sys.stderr.write(
                f"{self.label}: {self.done}/{self.total} ({time.perf_counter() - self.t0:.0f} s)\n"
            )


@dataclass
class Table:
    """Metrics per method for one data set."""

    name: str
    description: str
    cases: int
    rows: dict[str, dict[str, float]] = field(default_factory=dict)
    #: real data: per take, per method, the leave-joint-out error (mm)
    per_take: dict[str, dict[str, float]] = field(default_factory=dict)
    #: simulated data: the mean size of the camera's slow error (mm), see :func:`slow_error_mm`
    slow_error_mm: float = float("nan")
    #: simulated data: per method (raw, skelfix), its metrics on the takes' quiet twins (the
    #: camera without its fast faults), scored on the full camera's joints, see :func:`_quiet`
    quiet: dict[str, dict[str, float]] = field(default_factory=dict)
    #: simulated data: per method, each take's metrics (one take order for every method), and
    #: each take's motion, the unit :func:`interval` draws again
    takes: dict[str, list[dict[str, float]]] = field(default_factory=dict)
    motions: list[str] = field(default_factory=list)


def nanmean(values: Sequence[float]) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")


def _bone_cv(rec: Recording, first_only: bool = False) -> tuple[float, float]:
    """Median and worst bone CV (%) over every body, or the first (the simulated performer:
    the people around it leave the view and are not scored)."""
    if first_only:
        rec = Recording(rec.times, rec.topology, rec.bodies[:1], rec.meta)
    cvs = [c.cv for c in bone_length_cv(rec, tracked_only=False)]
    return (float(np.median(cvs)) * 100, float(np.max(cvs)) * 100) if cvs else (np.nan, np.nan)


def sim_metrics(out: Recording, case: SimCase) -> dict[str, float]:
    o = out.bodies[0].positions
    t = case.truth.bodies[0].positions
    cam_states = case.observation.bodies[0].states
    tracked = cam_states == State.TRACKED
    all_mm, cover = mpjpe_mm(o, t)
    tr_mm, _ = mpjpe_mm(o, t, tracked)
    un_mm, un_cover = mpjpe_mm(o, t, ~tracked)
    med, worst = _bone_cv(out, first_only=True)
    frames = case.observation.bodies[0].extras["source_frame"]
    return {
        "mpjpe_mm": all_mm, "mpjpe_tracked_mm": tr_mm, "mpjpe_untracked_mm": un_mm,
        "coverage_pct": cover * 100, "untracked_coverage_pct": un_cover * 100,
        "bone_cv_median_pct": med, "bone_cv_worst_pct": worst,
        "jitter_mm": error_jitter_mm(o, t, frames),
        "lag_ms": lag_ms(o, t, case.truth.times),
    }  # fmt: skip


def slow_error_mm(case: SimCase) -> float:
    """The mean size (mm, every joint and frame) of the simulated camera's slow error on the
    performer: where it places each joint, and how that drifts over seconds (the simulator's
    ``slow_error``). A filter that lags by milliseconds does not see it move, so it cannot take
    it out; only a model of the body (its bone lengths) removes some. NaN for a take without
    it."""
    slow = case.observation.bodies[0].extras.get("slow_error")
    if slow is None:
        return float("nan")
    return float(np.linalg.norm(slow, axis=-1).mean()) * 1000


def hide_runs(
    rec: Recording, rng: np.random.Generator, n_runs: int
) -> list[tuple[Recording, int, slice]]:
    """Copies of ``rec`` with one Tracked joint hidden for 0.3–2 s each (joint, frames)."""
    body = rec.bodies[0]
    out: list[tuple[Recording, int, slice]] = []
    for _ in range(200):
        if len(out) == n_runs:
            break
        j = int(rng.choice(_LOO_JOINTS))
        length = int(rng.integers(9, 61))
        if rec.n_frames < length + 20:
            continue
        start = int(rng.integers(10, rec.n_frames - length))
        seg = slice(start, start + length)
        if not np.all(body.states[seg, j] == State.TRACKED) or not body.present[seg].all():
            continue
        hidden = body.take(slice(None))
        hidden.positions[seg, j] = np.nan
        hidden.states[seg, j] = State.NOT_TRACKED
        copy = Recording(rec.times.copy(), rec.topology, [hidden], dict(rec.meta))
        out.append((copy, j, seg))
    return out


def loo_copies(real: list[tuple[str, Recording]]) -> list[tuple[str, Recording, int, slice]]:
    """The leave-joint-out copies of the real takes (seeded: the same every run)."""
    rng = np.random.default_rng(20261212)
    return [(name, *h) for name, rec in real for h in hide_runs(rec, rng, 8)]


def hidden_joint_errors(
    m: str,
    runs: Sequence[tuple[Recording, int, slice, npt.NDArray[np.float64]]],
    build: Callable[[Topology, int], Stage] | None = None,
) -> list[tuple[float, float]]:
    """Method ``m`` on copies with joint ``j`` hidden over frames ``seg`` (:func:`hide_runs`),
    each scored against ``reference`` ``(seg, 3)`` (the camera's own measurement, or the
    truth): per run the mean error (mm; NaN where the output has none) and the coverage.
    ``build``: as :func:`~skelfix.pipeline.clean_many`'s."""
    outs = clean_many([h for h, _, _, _ in runs], m, build=build) if runs else []
    scores = []
    for (_, j, seg, reference), out in zip(runs, outs, strict=True):
        d = np.linalg.norm(out.bodies[0].positions[seg, j] - reference, axis=-1)
        err = float(np.nanmean(d)) * 1000 if np.isfinite(d).any() else float("nan")
        scores.append((err, float(np.isfinite(d).mean())))
    return scores


def _leave_out(
    m: str,
    loo: list[tuple[str, Recording, int, slice]],
    real: list[tuple[str, Recording]],
    build: Callable[[Topology, int], Stage] | None = None,
) -> tuple[list[float], list[float], dict[str, list[float]]]:
    """Method ``m`` on every leave-joint-out copy, against the camera's own measurement of
    the hidden joint: errors (mm), coverages, errors by take."""
    originals = dict(real)
    runs = [(h, j, seg, originals[name].bodies[0].positions[seg, j]) for name, h, j, seg in loo]
    errs, covers = [], []
    by_take: dict[str, list[float]] = {}
    scores = hidden_joint_errors(m, runs, build)
    for (name, _, _, _), (err, cover) in zip(loo, scores, strict=True):
        covers.append(cover)
        if np.isfinite(err):
            errs.append(err)
            by_take.setdefault(name, []).append(err)
    return errs, covers, by_take


#: the tuned settings of ``skelfix``, each tried at these values for the cross-validation
LOTO_GRID: dict[str, tuple[float, ...]] = {
    "length_prior": (0.0, 2.0, 5.0),
    "length_spread": (0.0, 0.02, 0.05, 0.1),
    "inferred_decay_s": (0.0, 0.5, 2.0),
    "swap_facing_deg": (15.0, 30.0, 90.0),
    "swap_feet_m": (0.0, 0.04),
    "noise_inferred": (0.03, 0.06, 0.12),
    "ik_slack": (0.02, 0.05),
    "ik_residual_s": (0.0, 0.3, 1.0),
    "ik_hold_m": (0.0, 0.06, 0.32),
    "length_gate_sigma": (0.0, 3.0),
    "whole_body_root": (0.0, 1.0),
    "symmetric_lengths": (0.0, 1.0),
    "symmetric_tolerance": (0.0, 0.03),
    "coast_tau_s": (0.05, 0.15, 0.3),
    "tree_fit_tau_s": (0.05, 0.1, 0.2),
    "found_again_pull": (0.4, 0.6, 1.0),
    "found_again_s": (0.0, 0.2, 0.33),
    "never_tracked_q": (0.01, 0.1, 1.0),
    "maneuver_sigmas": (0.0, 2.0, 3.0),
    "maneuver_gain": (1.5, 2.0, 4.0),
}


def cross_validated(
    loo: list[tuple[str, Recording, int, slice]],
    real: list[tuple[str, Recording]],
    grid: Mapping[str, tuple[float, ...]] | None = None,
) -> list[dict[str, Any]]:
    """Leave one take out over the real files, per tuned setting of ``grid`` (default
    :data:`LOTO_GRID`): were it chosen on the other takes (lowest mean leave-joint-out error),
    what would the held-out take's error be, against the default's; and each value's mean over
    the takes. No default was chosen this way: this says how far that would move them."""
    from ..methods.skelfix import SkelfixParams

    out = []
    for name, values in (LOTO_GRID if grid is None else grid).items():
        per = {}  # value -> take -> error
        for v in values:
            flag = isinstance(getattr(SkelfixParams(), name), bool)
            text = ("true" if v else "false") if flag else f"{v:g}"
            _, _, by_take = _leave_out(f"skelfix:{name}={text}", loo, real)
            per[v] = {t: float(np.mean(e)) for t, e in by_take.items()}
        takes = sorted(set.intersection(*(set(d) for d in per.values())))
        if len(takes) < 3:
            continue
        default = float(getattr(SkelfixParams(), name))
        chosen, cv = [], []
        for held in takes:
            rest = [t for t in takes if t != held]
            best = min(values, key=lambda v: float(np.mean([per[v][t] for t in rest])))
            chosen.append(best)
            cv.append(per[best][held])
        base = [per[default][t] for t in takes] if default in per else [np.nan] * len(takes)
        out.append({"setting": name, "default": default, "values": list(values),
                    "default_mm": float(np.mean(base)), "cross_validated_mm": float(np.mean(cv)),
                    "chosen": chosen, "takes": takes,
                    "value_mm": [float(np.mean([per[v][t] for t in takes])) for v in values],
                    })  # fmt: skip
    return out


def prior_cross_validated(
    loo: list[tuple[str, Recording, int, slice]],
    real: list[tuple[str, Recording]],
    shipped_loo_mm: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """The ``skelfix`` length prior's shares (:data:`~skelfix.model.anthropometry.KINECT_V2_SHARES`,
    measured on every real take) as if each take's had been measured on the other takes only
    (:func:`~skelfix.synth.calibration.segment_shares`): per held-out take, its leave-joint-out
    error and bone CV (median and worst, %) with that prior, against the shipped prior's; means over
    the takes, and each fold's range of limb shares. ``shipped_loo_mm``: the shipped prior's
    mean leave-joint-out error per take where the caller has it already (else it is run)."""
    from ..methods.skelfix import SkelfixTracker

    if shipped_loo_mm is None:
        by_take = _leave_out("skelfix", loo, real)[2]
        shipped_loo_mm = {name: float(np.mean(e)) for name, e in by_take.items()}
    shipped_cv = [_bone_cv(out) for out in clean_many([r for _, r in real], "skelfix")]
    folds, per_take = [], {}
    for k, (held, rec) in enumerate(real):
        shares = segment_shares([r for i, (_, r) in enumerate(real) if i != k])
        prior = bone_ratios({seg: med for seg, (med, _, _) in shares.items()})

        def build(topo: Topology, n: int, prior: FloatArray = prior) -> Stage:
            return SkelfixTracker(topo, batch=n, prior=prior)

        mine = [c for c in loo if c[0] == held]
        errs = _leave_out("skelfix", mine, real, build)[2].get(held, [])
        med, worst = _bone_cv(clean_many([rec], "skelfix", build=build)[0])
        limbs = [shares[s][0] for s in ("upper_arm", "forearm", "thigh", "shin") if s in shares]
        folds.append((min(limbs), max(limbs)))
        per_take[held] = {
            "loo_mm": float(np.mean(errs)) if errs else float("nan"),
            "shipped_loo_mm": shipped_loo_mm.get(held, float("nan")),
            "bone_cv_median_pct": med, "bone_cv_worst_pct": worst,
            "shipped_bone_cv_median_pct": shipped_cv[k][0],
            "shipped_bone_cv_worst_pct": shipped_cv[k][1],
        }  # fmt: skip

    def mean(key: str) -> float:
        return nanmean([row[key] for row in per_take.values()])

    return {
        "shipped": {k: mean("shipped_" + k) for k in ("loo_mm", "bone_cv_median_pct",
                                                        "bone_cv_worst_pct")},
        "cross_validated": {k: mean(k) for k in ("loo_mm", "bone_cv_median_pct",
                                                 "bone_cv_worst_pct")},
        "limb_shares": [min(a for a, _ in folds), max(b for _, b in folds)] if folds else [],
        "per_take": per_take,
    }  # fmt: skip


def _rounded(row: dict[str, float]) -> dict[str, float | None]:
    """A row of metrics for ``report.json``: four decimals, None where not finite."""
    return {k: (None if not np.isfinite(v) else round(v, 4)) for k, v in row.items()}


def _json_ready(value: Any) -> Any:
    """``value`` (dicts, lists and tuples of numbers and text) as strict JSON takes it: a
    figure that is not finite (no data for it) becomes null, a numpy number a plain one."""
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def _overshoot(method: str) -> float:
    n = 60
    still = np.tile(np.linspace(0, 1, KINECT_V2.n_joints)[:, None] * [0.0, 1.0, 0.0], (n, 1, 1))
    still = still + np.array([0.0, 0.0, 2.0])
    step = still.copy()
    step[20:, :, 0] += 0.10
    body = Body(
        "step",
        step,
        np.full((n, KINECT_V2.n_joints), State.TRACKED, dtype=np.int8),
        np.ones(n, dtype=bool),
    )
    rec = Recording(np.arange(n) / 30.0, KINECT_V2, [body], {})
    out = clean_many([rec], method)[0].bodies[0].positions
    return step_overshoot_pct(out[20:, :, 0].mean(axis=1), 0.10)


def _live_cost_us(method: str, b: Body, frames: int = 300, repeats: int = 5) -> float:
    """µs per frame of a live pipeline on ``b`` after 30 frames' warm-up: the best of
    ``repeats`` runs (one run of a few milliseconds catches any hiccup of a shared machine)."""
    frames = min(frames, b.positions.shape[0])

    def once() -> float:
        live = LivePipeline(method, KINECT_V2)
        for f in range(min(30, frames)):
            live.process(f / 30, {"x": BodyFrame(b.positions[f], b.states[f])})
        t0 = time.perf_counter()
        for f in range(30, frames):
            live.process(f / 30, {"x": BodyFrame(b.positions[f], b.states[f])})
        return (time.perf_counter() - t0) / (frames - 30) * 1e6

    return min(once() for _ in range(repeats))


def _evaluate(
    methods: Sequence[str],
    cases: list[SimCase],
    real: list[tuple[str, Recording]],
    progress: Progress,
) -> tuple[list[Table], dict[str, Any]]:
    tables: dict[str, Table] = {}
    descriptions = {
        "sim-builtin": "built-in motions seen by the simulated Kinect (ground truth)",
        "sim-cmu": "CMU optical mocap mapped to Kinect v2, seen by the simulated Kinect",
        "sim-upper": "legs out of view (seated, or the camera near): built-in motions",
        "sim-side2": "two people face to face, seen side-on (arms hidden by the other person)",
        "sim-crossing": "someone crossing between the camera and the performer",
        "real-kinect2": "real Kinect v2 recordings (no ground truth): shape, jitter, "
        "leave-joint-out",
    }
    for ds in ("sim-builtin", "sim-cmu", "sim-upper", "sim-side2", "sim-crossing"):
        mine = [c for c in cases if c.dataset == ds]
        if mine:
            tables[ds] = Table(ds, descriptions[ds], len(mine),
                               slow_error_mm=nanmean([slow_error_mm(c) for c in mine]))  # fmt: skip
    if real:
        tables["real-kinect2"] = Table("real-kinect2", descriptions["real-kinect2"], len(real))
    loo = loo_copies(real)
    per_case: dict[str, dict[str, list[dict[str, float]]]] = {}
    overshoot: dict[str, float] = {}
    for m in methods:
        outs = clean_many([c.observation for c in cases], m) if cases else []
        for case, out in zip(cases, outs, strict=True):
            per_case.setdefault(case.dataset, {}).setdefault(m, []).append(sim_metrics(out, case))
        if real:
            cleaned = clean_many([r for _, r in real], m)
            rows = []
            for out in cleaned:
                med, worst = _bone_cv(out)
                rows.append(
                    {
                        "bone_cv_median_pct": med,
                        "bone_cv_worst_pct": worst,
                        "jitter_mm": jitter_mm(out),
                    }
                )
            errs, covers, by_take = _leave_out(m, loo, real)
            for name, e in by_take.items():
                tables["real-kinect2"].per_take.setdefault(name, {})[m] = float(np.mean(e))
            row = {k: nanmean([r[k] for r in rows]) for k in rows[0]}
            row["loo_error_mm"] = nanmean(errs) if errs else float("nan")
            row["loo_coverage_pct"] = 100 * nanmean(covers) if covers else float("nan")
            tables["real-kinect2"].rows[m] = row
        overshoot[m] = _overshoot(m)
        progress.step(m)
    for ds, by_method in per_case.items():
        tables[ds].takes = by_method
        tables[ds].motions = [c.name.split("/")[0] for c in cases if c.dataset == ds]
        for m, rows in by_method.items():
            tables[ds].rows[m] = {k: nanmean([r[k] for r in rows]) for k in rows[0]}
            tables[ds].rows[m]["overshoot_pct"] = overshoot[m]
    calm = [(c, c.quiet) for c in cases if c.quiet is not None]
    for m in [m for m in QUIET_METHODS if m in methods] if calm else []:
        outs = clean_many([q for _, q in calm], m)
        by_ds: dict[str, list[dict[str, float]]] = {}
        for (case, _), out in zip(calm, outs, strict=True):
            by_ds.setdefault(case.dataset, []).append(sim_metrics(out, case))
        for ds, rows in by_ds.items():
            tables[ds].quiet[m] = {k: nanmean([r[k] for r in rows]) for k in rows[0]}
    # Jitter as a ratio to raw's, per data set.
    for t in tables.values():
        raw_j = t.rows.get("raw", {}).get("jitter_mm", np.nan)
        for row in t.rows.values():
            row["jitter_ratio"] = row["jitter_mm"] / raw_j if raw_j else np.nan
    return list(tables.values()), overshoot


_COLUMNS = {
    "mpjpe_mm": "MPJPE mm", "mpjpe_tracked_mm": "tracked mm", "mpjpe_untracked_mm": "untracked mm",
    "coverage_pct": "coverage %", "untracked_coverage_pct": "untracked cov. %",
    "bone_cv_median_pct": "bone CV med %", "bone_cv_worst_pct": "bone CV worst %",
    "jitter_mm": "jitter mm/f²", "jitter_ratio": "jitter / raw", "lag_ms": "lag ms",
    "overshoot_pct": "overshoot %", "loo_error_mm": "leave-out mm", "loo_coverage_pct":
    "leave-out cov. %",
}  # fmt: skip


def _best(values: list[float], key: str) -> float | None:
    finite = [v for v in values if np.isfinite(v)]
    if not finite:
        return None
    if key == "lag_ms":
        return min(finite, key=abs)
    return max(finite) if not LOWER_IS_BETTER.get(key, True) else min(finite)


def _ratio(a: float, b: float) -> float:
    return a / b if np.isfinite(a) and np.isfinite(b) and b else float("nan")


def _motion_takes(t: Table) -> dict[str, list[int]]:
    """Each motion of a simulated data set (in the takes' order) and the indices of its takes."""
    groups: dict[str, list[int]] = {}
    for i, motion in enumerate(t.motions):
        groups.setdefault(motion, []).append(i)
    return groups


#: how many times :func:`interval` draws the takes again (seeded: the report reproduces)
RESAMPLES = 2000


def interval(t: Table, key: str, over: str | None = None, share: float = 0.9,
             method: str = "skelfix") -> tuple[float, float]:  # fmt: skip
    """The central ``share`` of ``method``'s mean ``key`` over the takes (over ``over``'s mean
    ``key``, a ratio, where given) when the data set is drawn again: its motions with
    replacement, then each drawn motion's takes with replacement (two levels: a motion's takes
    share its movement, so takes alone would understate the spread), :data:`RESAMPLES` times,
    seeded. NaN where the takes are not kept."""
    if method not in t.takes or (over is not None and over not in t.takes):
        return float("nan"), float("nan")
    num = np.array([r[key] for r in t.takes[method]])
    den = np.array([r[key] for r in t.takes[over]]) if over is not None else np.ones_like(num)
    members = [np.asarray(g) for g in _motion_takes(t).values()]
    rng = np.random.default_rng(0)
    stats = np.empty(RESAMPLES)
    with np.errstate(invalid="ignore", divide="ignore"):
        for k in range(RESAMPLES):
            drawn = rng.integers(len(members), size=len(members))
            idx = np.concatenate([rng.choice(members[g], size=members[g].size) for g in drawn])
            stats[k] = np.nanmean(num[idx]) / np.nanmean(den[idx])
    lo, hi = np.nanpercentile(stats, [50 * (1 - share), 50 * (1 + share)])
    return float(lo), float(hi)


#: one target: data set, what, ``skelfix``'s figure, its :func:`interval`, the bar, met
Target = tuple[str, str, float, tuple[float, float], str, bool]


def target_rows(tables: list[Table]) -> list[Target]:
    """The issue's targets for ``skelfix``, each as a ratio or figure against its bar, with its
    :func:`interval` on simulated data (NaN on the real takes)."""
    rows: list[Target] = []
    none = (float("nan"), float("nan"))
    for t in tables:
        me = t.rows.get("skelfix")
        if me is None:
            continue
        if t.name.startswith("sim"):
            best = _best_baseline(t)
            r = _ratio(me["mpjpe_mm"], t.rows[best]["mpjpe_mm"])
            rows.append((t.name, f"MPJPE / best baseline ({best})", r,
                         interval(t, "mpjpe_mm", best), "≤ 0.60", r <= 0.6))  # fmt: skip
            if "paper" in t.rows:
                r = _ratio(me["mpjpe_untracked_mm"], t.rows["paper"]["mpjpe_untracked_mm"])
                rows.append((t.name, "untracked error / paper", r,
                             interval(t, "mpjpe_untracked_mm", "paper"), "≤ 0.50",
                             r <= 0.5))  # fmt: skip
            if "raw" in t.rows:
                r = _ratio(me["mpjpe_tracked_mm"], t.rows["raw"]["mpjpe_tracked_mm"])
                rows.append((t.name, "tracked-joint error / raw's", r,
                             interval(t, "mpjpe_tracked_mm", "raw"), "≤ 1.00",
                             r <= 1.0))  # fmt: skip
            v = me["bone_cv_median_pct"]
            rows.append((t.name, "bone CV, median bone %", v,
                         interval(t, "bone_cv_median_pct"), "≤ 0.50", v <= 0.5))  # fmt: skip
            v = me["bone_cv_worst_pct"]
            rows.append((t.name, "bone CV, worst bone %", v,
                         interval(t, "bone_cv_worst_pct"), "≤ 2.00", v <= 2.0))  # fmt: skip
            v = me["jitter_ratio"]
            rows.append((t.name, "jitter / raw", v, interval(t, "jitter_mm", "raw"), "≤ 0.30",
                         v <= 0.3))  # fmt: skip
            v = me["lag_ms"]
            rows.append((t.name, "lag ms", v, interval(t, "lag_ms"), "≤ 10", abs(v) <= 10))
        elif "paper" in t.rows:
            r = _ratio(me["loo_error_mm"], t.rows["paper"]["loo_error_mm"])
            rows.append((t.name, "leave-joint-out error / paper", r, none, "≤ 0.70", r <= 0.7))
            worst = max(t.per_take.items(), key=lambda kv: kv[1].get("skelfix", np.nan) /
                        kv[1].get("paper", np.nan), default=None)  # fmt: skip
            if worst is not None:
                r = _ratio(worst[1].get("skelfix", np.nan), worst[1].get("paper", np.nan))
                rows.append((t.name, f"worst take / paper ({worst[0]})", r, none, "≤ 1.00",
                             r <= 1.0))  # fmt: skip
            v = me["bone_cv_median_pct"]
            rows.append((t.name, "bone CV, median bone %", v, none, "≤ 0.50", v <= 0.5))
    return rows


def _targets(rows: list[Target]) -> list[str]:
    if not rows:
        return []
    out = [
        "## Targets for `skelfix` (live, causal)",
        "",
        "Ratios are to the named method in this same run. Live cost (≤ 2 × `paper`) depends on "
        "the machine: `skelfix bench` prints it and writes it to `report.json`. The interval "
        "is where 90 % of the figures fall when a data set's takes are drawn again (its motions, "
        f"then each motion's takes, with replacement, {RESAMPLES} times): a bar inside it is "
        "met or missed by the luck of the takes, not settled by them.",
        "",
        "| data set | target | skelfix | 90 % interval | bar | met |",
        "|---|---|---:|---:|---:|---|",
    ]
    for ds, what, v, (lo, hi), bar, ok in rows:
        span = f"{lo:.2f}–{hi:.2f}" if np.isfinite(lo) else "—"
        out.append(f"| {ds} | {what} | {v:.2f} | {span} | {bar} | {'yes' if ok else '**no**'} |")
    return [*out, ""]


def _best_baseline(t: Table) -> str:
    base = [m for m in ("raw", "paper", *REFERENCE_FILTERS) if m in t.rows]
    return min(base, key=lambda m: t.rows[m]["mpjpe_mm"])


def _floor(tables: list[Table]) -> list[str]:
    """How far each simulated data set's MPJPE is from the camera's slow error, which no filter
    with a lag of milliseconds takes out."""
    rows = [t for t in tables if np.isfinite(t.slow_error_mm) and "skelfix" in t.rows]
    if not rows:
        return []
    out = [
        "## What a filter can reach: the camera's slow error",
        "",
        "The simulated camera places every joint a little off, by an amount of its own per joint "
        "and take, and that placement drifts over seconds. A filter lagging by milliseconds "
        "cannot tell it from the body, so the error it leaves is a floor for MPJPE (a model of "
        'the body, through its bone lengths, can go below it in places). "removed": the share '
        "of the best baseline's error above that floor that `skelfix` takes out.",
        "",
        "| data set | slow error mm | / best baseline | skelfix / best baseline | removed |",
        "|---|---:|---:|---:|---:|",
    ]
    for t in rows:
        best = t.rows[_best_baseline(t)]["mpjpe_mm"]
        me = t.rows["skelfix"]["mpjpe_mm"]
        removed = _ratio(best - me, best - t.slow_error_mm)
        out.append(f"| {t.name} | {t.slow_error_mm:.2f} | {_ratio(t.slow_error_mm, best):.2f} | "
                   f"{_ratio(me, best):.2f} | {100 * removed:.0f} % |")  # fmt: skip
    return [*out, ""]


def _quiet(tables: list[Table]) -> list[str]:
    """Each simulated data set's bars against what raw output and ``skelfix`` score on the same
    takes seen by the camera without its fast faults."""
    rows = [t for t in tables if "raw" in t.quiet and "raw" in t.rows]
    if not rows:
        return []
    out = [
        "## What a filter can reach: the same camera without its fast faults",
        "",
        "Every take seen again by the same simulated camera with its fast faults off (white "
        "noise, pops, flicker, left/right swaps) and the rest kept (placement, drift, "
        "correlated noise, occlusion and its guesses; the same slow error, drawn with the same "
        "seed). Raw output there scores what a filter that took out every fast fault and "
        "nothing else would score; `skelfix` there, what its model of the body adds to that. "
        "Both are scored on the full camera's tracked and untracked joints. A bar below raw's "
        "quiet figure is met only by taking out error that changes more slowly than the lag "
        "allows a filter to see.",
        "",
        "| data set | MPJPE bar (0.6 × best) | raw, quiet | skelfix, quiet | skelfix | "
        "untracked bar (0.5 × paper) | raw, quiet | skelfix, quiet | jitter / raw: raw, quiet "
        "| skelfix, quiet |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for t in rows:
        raw, me = t.rows["raw"], t.rows.get("skelfix", {})
        q_raw, q_me = t.quiet["raw"], t.quiet.get("skelfix", {})
        bar = 0.6 * t.rows[_best_baseline(t)]["mpjpe_mm"]
        un_bar = 0.5 * t.rows["paper"]["mpjpe_untracked_mm"] if "paper" in t.rows else np.nan
        cells = [bar, q_raw["mpjpe_mm"], q_me.get("mpjpe_mm", np.nan), me.get("mpjpe_mm", np.nan),
                 un_bar, q_raw["mpjpe_untracked_mm"], q_me.get("mpjpe_untracked_mm", np.nan),
                 _ratio(q_raw["jitter_mm"], raw["jitter_mm"]),
                 _ratio(q_me.get("jitter_mm", np.nan), raw["jitter_mm"])]  # fmt: skip
        text = ["n/a" if not np.isfinite(v) else f"{v:.2f}" for v in cells]
        out.append(f"| {t.name} | " + " | ".join(text) + " |")
    return [*out, ""]


def per_motion(t: Table, method: str = "skelfix") -> list[tuple[str, int, dict[str, float]]]:
    """``method`` on each motion of a simulated data set, against the data set's best baseline
    (the targets' one): per motion (in the takes' order), its number of takes and the ratios
    of the means over them (MPJPE to the baseline's, tracked-joint error and jitter to raw's)
    and the mean lag (ms). Empty where the takes are not kept."""
    if method not in t.takes or "raw" not in t.takes or not t.motions:
        return []
    best = _best_baseline(t)
    pairs = (("mpjpe", "mpjpe_mm", best), ("tracked", "mpjpe_tracked_mm", "raw"),
             ("jitter", "jitter_mm", "raw"))  # fmt: skip
    out = []
    for motion, idx in _motion_takes(t).items():

        def mean(m: str, key: str, idx: list[int] = idx) -> float:
            return nanmean([t.takes[m][i][key] for i in idx])

        row = {name: _ratio(mean(method, key), mean(base, key)) for name, key, base in pairs}
        row["lag_ms"] = mean(method, "lag_ms")
        out.append((motion, len(idx), row))
    return out


def _per_motion(tables: list[Table]) -> list[str]:
    """Each simulated data set motion by motion, so that the one motion carrying a data set's
    figure, or losing it, shows."""
    rows = [(t, per_motion(t)) for t in tables if t.name.startswith("sim")]
    rows = [(t, r) for t, r in rows if r]
    if not rows:
        return []
    out = [
        "## Simulated takes motion by motion",
        "",
        "`skelfix` on each motion's takes: MPJPE against the data set's best baseline (the "
        "targets' one), tracked-joint error and jitter against raw's, and its lag. A data set's "
        "figure is the mean over its takes, and one motion the camera gets badly wrong (a walk "
        "that turns side-on, where it swaps left and right) can carry it. In bold: worse than "
        "the baseline.",
        "",
        "| data set | motion | takes | MPJPE / best | tracked / raw's | jitter / raw | lag ms |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for t, motions in rows:
        for motion, n, r in motions:
            cells = [f"**{r[k]:.2f}**" if r[k] > 1 else f"{r[k]:.2f}"
                     for k in ("mpjpe", "tracked", "jitter")]  # fmt: skip
            out.append(f"| {t.name} | {motion} | {n} | " + " | ".join(cells)
                       + f" | {r['lag_ms']:.1f} |")  # fmt: skip
    return [*out, ""]


def _per_take(tables: list[Table]) -> list[str]:
    """The real takes' leave-joint-out error one by one, so that a regression on one shows."""
    t = next((t for t in tables if t.per_take), None)
    if t is None:
        return []
    methods = [m for m in ("paper", "paper-kalman", "one-euro", "skelfix", "skelfix-offline")
               if any(m in row for row in t.per_take.values())]  # fmt: skip
    out = [
        "## Real takes one by one: leave-joint-out error (mm)",
        "",
        "The hidden runs of each take (8 per take, 0.3–2 s of a tracked limb joint); no setting "
        "of any method was tuned on these files (two rules of `skelfix`, the IK's residual "
        "`ik_residual_s` and the hold of a hidden joint's place `ik_hold_m`, were designed "
        "after looking at where it lost to `paper` here; their values were set on the tuning "
        "takes, and their cross-validated effect is in the next table). `skelfix`'s length "
        "prior, people as a Kinect v2 measures them, was measured on these files, as the "
        "simulator is calibrated on them: its effect measured on the other takes only is below "
        "the next table.",
        "",
        "| take | " + " | ".join(f"`{m}`" for m in methods) + " | skelfix / paper |",
        "|---|" + "---:|" * (len(methods) + 1),
    ]
    for name, row in t.per_take.items():
        cells = [f"{row[m]:.1f}" if m in row else "n/a" for m in methods]
        r = _ratio(row.get("skelfix", np.nan), row.get("paper", np.nan))
        flag = f"**{r:.2f}**" if r > 1 else f"{r:.2f}"
        out.append(f"| {name} | " + " | ".join(cells) + f" | {flag} |")
    return [*out, ""]


def _ablation(tables: list[Table]) -> list[str]:
    """``skelfix`` with each component off in turn: the change of each figure."""
    keys = {
        "sim": ["coverage_pct", "mpjpe_mm", "mpjpe_untracked_mm", "bone_cv_median_pct",
                "bone_cv_worst_pct", "jitter_ratio", "lag_ms"],
        "real": ["loo_coverage_pct", "loo_error_mm", "bone_cv_median_pct", "bone_cv_worst_pct",
                 "jitter_ratio"],
    }  # fmt: skip
    out: list[str] = []
    for t in tables:
        me = t.rows.get("skelfix")
        present = [(name, spec) for name, spec in ABLATIONS.items() if spec in t.rows]
        if me is None or not present:
            continue
        cols = keys["sim" if t.name.startswith("sim") else "real"]
        if not out:
            out += [
                "## Ablation: `skelfix` with one component switched off",
                "",
                "Each row is `skelfix` without one component; figures as in the tables above, "
                "with the change from `skelfix` in brackets (positive = the component helps, "
                "for every column but lag and coverage; an error over fewer joints covered is "
                "not a better one).",
                "",
            ]
        out += [
            f"### {t.name}",
            "",
            "| without | method | " + " | ".join(_COLUMNS[k] for k in cols) + " |",
            "|---|---|" + "---:|" * len(cols),
            "| (nothing: skelfix) | `skelfix` | " + " | ".join(f"{me[k]:.2f}" for k in cols) + " |",
        ]
        for name, spec in present:
            row = t.rows[spec]
            cells = [f"{row[k]:.2f} ({row[k] - me[k]:+.2f})" for k in cols]
            out.append(f"| {name} | `{spec}` | " + " | ".join(cells) + " |")
        out.append("")
    return out


def _prior_cv_lines(prior_cv: dict[str, Any] | None) -> list[str]:
    if not prior_cv or not prior_cv["per_take"]:
        return []
    a, b = prior_cv["shipped"], prior_cv["cross_validated"]
    lo, hi = prior_cv["limb_shares"]
    return [
        "The length prior's shares (`skelfix.model.anthropometry.KINECT_V2_SHARES`, measured on "
        "all these takes), each take's measured on the other takes only instead (their long limb "
        f"bones' shares {lo:.2f}–{hi:.2f} across the folds): leave-joint-out "
        f"{b['loo_mm']:.2f} mm against {a['loo_mm']:.2f}; bone CV median "
        f"{b['bone_cv_median_pct']:.2f} % against {a['bone_cv_median_pct']:.2f}, worst "
        f"{b['bone_cv_worst_pct']:.2f} % against {a['bone_cv_worst_pct']:.2f} (means over the "
        "takes).",
        "",
    ]


def _cv_section(cv: list[dict[str, Any]], prior_cv: dict[str, Any] | None = None) -> list[str]:
    if not cv:
        return _prior_cv_lines(prior_cv)
    out = [
        "## Cross-validated over the real takes: leave one take out",
        "",
        "Each tuned setting of `skelfix` (tuned on simulated takes only), as if it had been "
        "chosen on the real takes instead: for each take, the value with the lowest mean "
        "leave-joint-out error over the *other* takes, scored on the held-out one. Equal or "
        "lower than the default's error: the default would not be bettered by tuning on real "
        "data.",
        "",
        "| setting | default | values tried | default mm | cross-validated mm | chosen per take |",
        "|---|---:|---|---:|---:|---|",
    ]
    for r in cv:
        chosen = ", ".join(f"{v:g}" for v in r["chosen"])
        values = ", ".join(f"{v:g}" for v in r["values"])
        out.append(f"| `{r['setting']}` | {r['default']:g} | {values} | {r['default_mm']:.1f} | "
                   f"{r['cross_validated_mm']:.1f} | {chosen} |")  # fmt: skip
    return [*out, "", *_prior_cv_lines(prior_cv)]


def _markdown(
    tables: list[Table], calibration: str, settings: dict[str, Any], methods: Sequence[str],
    targets: list[Target], cv: list[dict[str, Any]] | None = None,
    prior_cv: dict[str, Any] | None = None,
) -> str:  # fmt: skip
    lines = [
        "# skelfix bench",
        "",
        "Generated by `skelfix bench` — do not edit by hand. Settings: "
        + ", ".join(f"{k} = {v}" for k, v in settings.items())
        + ".",
        "",
        "Best value per column in **bold** (lag: nearest zero; coverage: highest). "
        "Definitions: `skelfix.bench.run` and `design/method.md` §6.",
        "",
    ]
    for t in tables:
        keys = [k for k in _COLUMNS if any(k in r for r in t.rows.values())]
        lines += [
            f"## {t.name} — {t.description} ({t.cases} takes)",
            "",
            "| method | " + " | ".join(_COLUMNS[k] for k in keys) + " |",
            "|---|" + "---:|" * len(keys),
        ]
        shown = {m: r for m, r in t.rows.items() if m in methods}
        best = {k: _best([r.get(k, np.nan) for r in shown.values()], k) for k in keys}
        for m, row in shown.items():
            cells = []
            for k in keys:
                v = row.get(k, np.nan)
                text = "n/a" if not np.isfinite(v) else f"{v:.2f}" if abs(v) < 100 else f"{v:.0f}"
                cells.append(f"**{text}**" if best[k] is not None and v == best[k] else text)
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += _targets(targets)
    lines += _floor(tables)
    lines += _quiet(tables)
    lines += _per_motion(tables)
    lines += _per_take(tables)
    lines += _cv_section(cv or [], prior_cv)
    lines += _ablation(tables)
    lines += [
        "## Calibration: simulated camera against the real Kinect v2 files",
        "",
        calibration,
        "",
    ]
    if importlib.util.find_spec("matplotlib") is None:
        lines += ["## Plots", "", "(not drawn: pip install 'skelfix[figures]')", ""]
    else:
        lines += [
            "## Plots",
            "",
            "![error against lag](pareto_sim-builtin.png)",
            "",
            "![per-joint error](per_joint_sim-builtin.png)",
            "",
            "![bone length over time](bone_length.png)",
            "",
        ]
    return "\n".join(lines)


def _pareto(plt: Any, out_dir: Path, t: Table, methods: Sequence[str]) -> None:
    fig, ax = plt.subplots(figsize=(7, 5))
    for m, row in t.rows.items():
        if m not in methods:
            continue
        ours = m.startswith("skelfix")
        ax.scatter(
            row["lag_ms"], row["mpjpe_mm"], s=90 if ours else 40,
            marker="*" if ours else "o", color="crimson" if ours else None, zorder=3,
        )  # fmt: skip
        ax.annotate(
            m, (row["lag_ms"], row["mpjpe_mm"]), fontsize=8 if ours else 7,
            fontweight="bold" if ours else "normal", xytext=(4, 2), textcoords="offset points",
        )  # fmt: skip
    ax.set_xlabel("lag (ms)")
    ax.set_ylabel("MPJPE, all joints (mm)")
    ax.set_title(f"{t.name}: error against lag (lower left is better)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / f"pareto_{t.name}.png", dpi=100)
    plt.close(fig)


def _per_joint(plt: Any, out_dir: Path, sim_table: Table, builtin: list[SimCase],
               methods: Sequence[str]) -> None:  # fmt: skip
    ranked = sorted(
        (m for m in sim_table.rows if m in methods), key=lambda m: sim_table.rows[m]["mpjpe_mm"]
    )
    show = list(dict.fromkeys([*ranked[:3], "raw"]))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    width = 0.8 / len(show)
    for k, m in enumerate(show):
        outs = clean_many([c.observation for c in builtin], m)
        err = np.concatenate(
            [
                np.linalg.norm(o.bodies[0].positions - c.truth.bodies[0].positions, axis=-1)
                for o, c in zip(outs, builtin, strict=True)
            ]
        )
        per = np.nanmean(err, axis=0) * 1000
        ax.bar(np.arange(KINECT_V2.n_joints) + k * width, per, width, label=m)
    ax.set_xticks(np.arange(KINECT_V2.n_joints) + 0.4, KINECT_V2.joints, rotation=70, fontsize=7)
    ax.set_ylabel("mean error (mm)")
    ax.set_title("per-joint error, sim-builtin")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "per_joint_sim-builtin.png", dpi=100)
    plt.close(fig)


def _bone_length(plt: Any, out_dir: Path, name: str, rec: Recording,
                 methods: Sequence[str]) -> None:  # fmt: skip
    bone = KINECT_V2.bones.index((KINECT_V2.index("ElbowRight"), KINECT_V2.index("WristRight")))
    fig, ax = plt.subplots(figsize=(9, 4))
    extra = (
        "skelfix"
        if "skelfix" in methods
        else next((x for x in methods if x not in ("raw", "paper")), "raw")
    )
    for m in dict.fromkeys(("raw", "paper", extra)):
        out = clean_many([rec], m)[0].bodies[0].positions
        p, c = KINECT_V2.bones[bone]
        ax.plot(rec.times, np.linalg.norm(out[:, c] - out[:, p], axis=-1) * 100, label=m)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("ElbowRight-WristRight length (cm)")
    ax.set_title(f"bone length over time: {name}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "bone_length.png", dpi=100)
    plt.close(fig)


def _plots(
    out_dir: Path,
    tables: list[Table],
    cases: list[SimCase],
    real: list[tuple[str, Recording]],
    methods: Sequence[str],
) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    for t in tables:
        if t.name.startswith("sim"):
            _pareto(plt, out_dir, t, methods)
    builtin = [c for c in cases if c.dataset == "sim-builtin"]
    sim_table = next((t for t in tables if t.name == "sim-builtin"), None)
    if builtin and sim_table:
        _per_joint(plt, out_dir, sim_table, builtin, methods)
    source = real[0] if real else (builtin[0].name, builtin[0].observation) if builtin else None
    if source:
        _bone_length(plt, out_dir, source[0], source[1], methods)


def run_bench(
    out_dir: Path,
    *,
    data_dir: Path | None,
    methods: Sequence[str] = DEFAULT_METHODS,
    quick: bool = False,
    echo: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run the benchmark, write the report files into ``out_dir`` and return the JSON dict."""
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = data_dir if data_dir and data_dir.is_dir() else None
    cases = sim_cases(data, quick=quick, quiet=True)
    real = real_recordings(data)
    echo(
        f"bench: {len(cases)} simulated takes, {len(real)} real recordings, "
        f"{len(methods)} methods{' (quick)' if quick else ''}"
    )
    ablate = [a for a in ABLATIONS.values() if a not in methods] if "skelfix" in methods else []
    progress = Progress(len(methods) + len(ablate), "methods")
    tables, _ = _evaluate([*methods, *ablate], cases, real, progress)
    sims = [(c.name, c.observation) for c in cases if c.name.endswith("/s0")]
    calibration = calibration_table(real, sims) if sims else "(no simulated takes)"
    settings = {
        "quick": quick,
        "seeds": "0" if quick else "0, 1, 2",
        "data": "shared recordings" if data else "none (built-in motions only)",
    }
    cv = cross_validated(loo_copies(real), real) if real and "skelfix" in methods else []
    # The shipped prior's own runs are the table's: not run again.
    shipped = {take: row["skelfix"] for t in tables for take, row in t.per_take.items()
               if "skelfix" in row}  # fmt: skip
    prior_cv = (
        prior_cross_validated(loo_copies(real), real, shipped)
        if real and "skelfix" in methods
        else None
    )
    targets = target_rows(tables)
    (out_dir / "report.md").write_text(
        _markdown(tables, calibration, settings, methods, targets, cv, prior_cv)
    )
    _plots(out_dir, tables, cases, real, methods)
    sample = cases[0].observation.bodies[0]
    cost = {
        m: round(_live_cost_us(m, sample), 1) for m in methods if not parse_method(m)[0].offline
    }
    by_motion = {t.name: per_motion(t) for t in tables}
    report = {
        "schema_version": SCHEMA_VERSION,
        "generated_by": "skelfix bench",
        "settings": settings,
        "datasets": {
            t.name: {
                "description": t.description,
                "takes": t.cases,
                **(
                    {"slow_error_mm": round(t.slow_error_mm, 3)}
                    if np.isfinite(t.slow_error_mm)
                    else {}
                ),
                **(
                    {"quiet_camera": {m: _rounded(row) for m, row in t.quiet.items()}}
                    if t.quiet
                    else {}
                ),
                "methods": {m: _rounded(row) for m, row in t.rows.items()},
                **(
                    {
                        "skelfix_per_motion": {
                            motion: {"takes": n, **_rounded(row)}
                            for motion, n, row in by_motion[t.name]
                        }
                    }
                    if by_motion[t.name]
                    else {}
                ),
                **(
                    {
                        "per_take_loo_error_mm": {
                            name: {m: round(v, 3) for m, v in row.items()}
                            for name, row in t.per_take.items()
                        }
                    }
                    if t.per_take
                    else {}
                ),
            }
            for t in tables
        },
        "targets": [
            {
                "dataset": ds,
                "target": what,
                "skelfix": round(v, 4),
                "interval_90": [round(lo, 4), round(hi, 4)] if np.isfinite(lo) else None,
                "bar": bar,
                "met": ok,
            }
            for ds, what, v, (lo, hi), bar, ok in targets
        ],
        "cross_validated_real": cv,
        "prior_cross_validated_real": prior_cv,
        "machine": {
            "live_cost_us_per_body_frame": cost,
            "note": "measured on the machine that ran the bench; varies run to run",
        },
    }
    (out_dir / "report.json").write_text(json.dumps(_json_ready(report), indent=2,
                                                    allow_nan=False) + "\n")  # fmt: skip
    echo(
        "live cost, µs per body-frame (this machine): "
        + ", ".join(f"{m} {c}" for m, c in cost.items())
    )
    plots = "plots" if importlib.util.find_spec("matplotlib") else "no plots (no matplotlib)"
    echo(f"wrote {out_dir}/report.md, report.json and {plots} in {time.perf_counter() - t0:.0f} s")
    return report
