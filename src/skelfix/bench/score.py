"""Scoring: the harness every method runs through, the metrics per take, the data sets' tables.

Metric definitions: ``docs/method.md`` §6 and :mod:`skelfix.model.metrics`. Choices made here:

- MPJPE averages the joints a method gave a position for; ``coverage`` is the share it gave.
  "tracked" / "untracked" split joints by the *camera's* state in that frame.
- bone-length CV is over every output frame (not only tracked ones): the output should keep
  its proportions everywhere.
- jitter is of ``output − truth`` on simulated data, of the output itself on real data, and
  also as a ratio to ``raw``'s.
- overshoot: a still body translated by 10 cm in one frame, noise-free.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..methods.base import FloatArray
from ..model.metrics import (
    bone_length_cv,
    bone_lengths,
    error_jitter_mm,
    jitter_mm,
    lag_ms,
    mpjpe_mm,
    step_overshoot_pct,
)
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V2
from ..pipeline import BodyFrame, LivePipeline, clean_many
from .cases import SimCase
from .leave_out import first_second, leave_out, loo_copies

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


def bone_cv_pair(rec: Recording, first_only: bool = False) -> tuple[float, float]:
    """Median and worst bone CV (%) over every body, or the first (the simulated performer:
    the people around it leave the view and are not scored)."""
    if first_only:
        rec = Recording(rec.times, rec.topology, rec.bodies[:1], rec.meta)
    cvs = [c.cv for c in bone_length_cv(rec, tracked_only=False)]
    return (float(np.median(cvs)) * 100, float(np.max(cvs)) * 100) if cvs else (np.nan, np.nan)


#: the learned lengths are scored from this many seconds into a take
LENGTHS_AFTER_S = 2.0


def length_errors_mm(out: Recording, truth: Recording, after_s: float = LENGTHS_AFTER_S,
                     frames: npt.NDArray[np.bool_] | None = None) -> FloatArray:  # fmt: skip
    """Each bone's learned-length error (mm): the median over the output's frames from
    ``after_s`` seconds on (or over ``frames`` ``(T,)``, where given) of its length, against
    the truth's median length of that bone; one value per bone with both (NaN: none)."""
    topo = out.topology
    late = out.times - out.times[0] >= after_s if frames is None else frames
    got = bone_lengths(out.bodies[0].positions[late], topo)
    want = bone_lengths(truth.bodies[0].positions, topo)
    with warnings.catch_warnings():  # a bone never placed: NaN, no warning
        warnings.simplefilter("ignore", RuntimeWarning)
        g = np.nanmedian(got, axis=0) if late.any() else np.full(got.shape[1], np.nan)
        return np.asarray(np.abs(g - np.nanmedian(want, axis=0)) * 1000)


def sim_metrics(out: Recording, case: SimCase) -> dict[str, float]:
    o = out.bodies[0].positions
    t = case.truth.bodies[0].positions
    cam_states = case.observation.bodies[0].states
    tracked = cam_states == State.TRACKED
    all_mm, cover = mpjpe_mm(o, t)
    tr_mm, _ = mpjpe_mm(o, t, tracked)
    un_mm, un_cover = mpjpe_mm(o, t, ~tracked)
    med, worst = bone_cv_pair(out, first_only=True)
    frames = case.observation.bodies[0].extras["source_frame"]
    lerr = length_errors_mm(out, case.truth)
    lerr = lerr[np.isfinite(lerr)]
    early = first_second(case.observation)  # the body's first second in view
    return {
        "first_mm": mpjpe_mm(o[early], t[early])[0],
        "first_untracked_mm": mpjpe_mm(o[early], t[early], ~tracked[early])[0],
        "length_err_median_mm": float(np.median(lerr)) if lerr.size else float("nan"),
        "length_err_p90_mm": float(np.percentile(lerr, 90)) if lerr.size else float("nan"),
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


def step_overshoot(method: str) -> float:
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


def live_cost_us(method: str, b: Body, frames: int = 300, repeats: int = 5) -> float:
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


def evaluate(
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
        "sim-unusual": "unusual bodies (long legs and short arms, a child, broad, tall), front",
        "real-kinect2": "real Kinect v2 recordings (no ground truth): shape, jitter, "
        "leave-joint-out",
    }
    for ds in ("sim-builtin", "sim-cmu", "sim-upper", "sim-side2", "sim-crossing", "sim-unusual"):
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
                med, worst = bone_cv_pair(out)
                rows.append(
                    {
                        "bone_cv_median_pct": med,
                        "bone_cv_worst_pct": worst,
                        "jitter_mm": jitter_mm(out),
                    }
                )
            errs, covers, by_take, first = leave_out(m, loo, real)
            for name, e in by_take.items():
                tables["real-kinect2"].per_take.setdefault(name, {})[m] = float(np.mean(e))
            row = {k: nanmean([r[k] for r in rows]) for k in rows[0]}
            row["loo_error_mm"] = nanmean(errs) if errs else float("nan")
            row["loo_coverage_pct"] = 100 * nanmean(covers) if covers else float("nan")
            row["loo_first_mm"] = nanmean(first) if first else float("nan")
            row["loo_first_runs"] = float(len(first))
            tables["real-kinect2"].rows[m] = row
        overshoot[m] = step_overshoot(m)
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
