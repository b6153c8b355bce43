"""Metrics from ``docs/method.md`` §6 that need no ground truth.

All functions are pure; positions are ``(T, J, 3)`` metres, states ``(T, J)`` Kinect states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .recording import Body, Recording, State
from .skeleton import Topology

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "BoneCV",
    "bone_length_cv",
    "bone_lengths",
    "state_shares",
]

MIN_SAMPLES = 10


@dataclass(frozen=True)
class BoneCV:
    """Coefficient of variation (std/mean) of one bone's length over one body's frames."""

    body: str
    bone: str
    cv: float
    mean_m: float
    samples: int


def bone_lengths(positions: npt.NDArray[np.float64], topology: Topology) -> npt.NDArray[np.float64]:
    """``(T, B)`` lengths in metres of :attr:`Topology.bones` (NaN where an end is missing)."""
    bones = np.asarray(topology.bones, dtype=np.intp).reshape(-1, 2)
    d = positions[:, bones[:, 1]] - positions[:, bones[:, 0]]
    return np.asarray(np.linalg.norm(d, axis=-1), dtype=np.float64)


def _body_cvs(body: Body, topology: Topology, tracked_only: bool, min_samples: int) -> list[BoneCV]:
    """Every bone of one body at once (the frames each one counts, their mean and spread)."""
    bones = np.asarray(topology.bones, dtype=np.intp).reshape(-1, 2)
    lengths = bone_lengths(body.positions, topology)
    ok = body.present[:, None] & np.isfinite(lengths)
    if tracked_only:
        tracked = body.states == State.TRACKED
        ok &= tracked[:, bones[:, 0]] & tracked[:, bones[:, 1]]
    n = ok.sum(axis=0)
    mean = np.where(ok, lengths, 0.0).sum(axis=0) / np.maximum(n, 1)
    var = np.where(ok, (lengths - mean) ** 2, 0.0).sum(axis=0) / np.maximum(n, 1)
    names = topology.bone_names()
    return [BoneCV(body.id, names[k], float(np.sqrt(var[k]) / mean[k]), float(mean[k]), int(n[k]))
            for k in range(len(names)) if n[k] >= min_samples and mean[k] > 0]  # fmt: skip


def bone_length_cv(
    rec: Recording, *, tracked_only: bool = True, min_samples: int = MIN_SAMPLES
) -> list[BoneCV]:
    """Per body and bone, std/mean of the bone's length over the recording.

    With ``tracked_only`` a frame counts for a bone only when both its ends are ``Tracked``.
    Bones with fewer than ``min_samples`` counted frames are left out (too few to estimate).
    Population standard deviation (``ddof=0``).
    """
    out: list[BoneCV] = []
    for b in rec.bodies:
        out.extend(_body_cvs(b, rec.topology, tracked_only, min_samples))
    return out


def state_shares(rec: Recording) -> dict[str, float]:
    """Shares (0–1) of tracked / inferred / not-tracked joints over present body-frames."""
    counts = np.zeros(3)
    for b in rec.bodies:
        s = b.states[b.present]
        counts += [
            np.sum(s == State.TRACKED),
            np.sum(s == State.INFERRED),
            np.sum(s == State.NOT_TRACKED),
        ]
    total = counts.sum()
    if total == 0:
        return {"tracked": 0.0, "inferred": 0.0, "not_tracked": 0.0}
    return {
        "tracked": counts[0] / total,
        "inferred": counts[1] / total,
        "not_tracked": counts[2] / total,
    }


def jitter_mm(rec: Recording, joints: npt.NDArray[np.bool_] | None = None) -> float:
    """RMS of the second difference of position, mm per frame², over every body and joint.

    Only triples of consecutive frames where the body is present and the joint has a position
    count; ``joints`` ``(J,)`` restricts the joints. The recording should be at its camera rate
    (30 Hz for Kinect): the figure is per frame, not per second.
    """
    sq = 0.0
    n = 0
    for b in rec.bodies:
        p = b.positions if joints is None else b.positions[:, joints]
        ok = b.present[2:] & b.present[1:-1] & b.present[:-2]
        d2 = p[2:] - 2 * p[1:-1] + p[:-2]
        e = np.einsum("tji,tji->tj", d2, d2)[ok]
        e = e[np.isfinite(e)]
        sq += float(e.sum())
        n += e.size
    return float(np.sqrt(sq / n)) * 1000.0 if n else float("nan")


# --- Against ground truth (docs/method.md §6) -------------------------------------------


def mpjpe_mm(
    out: FloatArray, truth: FloatArray, mask: npt.NDArray[np.bool_] | None = None
) -> tuple[float, float]:
    """Mean per-joint position error in mm over ``mask`` ``(T, J)`` (all when ``None``).

    ``out``, ``truth``: ``(T, J, 3)`` metres in one frame. Joints the output leaves NaN are not
    averaged; the second value is the share (0–1) of masked joints that had an output.
    """
    err = np.linalg.norm(out - truth, axis=-1)
    m = np.ones(err.shape, dtype=bool) if mask is None else mask
    have = m & np.isfinite(err)
    cover = float(have.sum() / max(int(m.sum()), 1))
    return (float(err[have].mean()) * 1000 if have.any() else float("nan")), cover


def error_jitter_mm(out: FloatArray, truth: FloatArray, frame_index: npt.NDArray[np.intp]) -> float:
    """RMS of the second difference of ``out − truth``, mm/frame², over consecutive frames.

    ``frame_index`` ``(T,)`` is each row's index on the camera's regular grid; only triples of
    rows that are consecutive on that grid count (dropped frames break triples).
    """
    e = out - truth
    ok = (np.diff(frame_index[:-1]) == 1) & (np.diff(frame_index[1:]) == 1)
    d2 = e[2:] - 2 * e[1:-1] + e[:-2]
    sq = np.einsum("tji,tji->tj", d2, d2)[ok]
    sq = sq[np.isfinite(sq)]
    return float(np.sqrt(sq.mean())) * 1000 if sq.size else float("nan")


def lag_ms(
    out: FloatArray, truth: FloatArray, times: FloatArray, max_lag_frames: int = 12
) -> float:
    """The delay (ms) that best aligns the output's velocity with the truth's.

    Velocities by finite differences, joints and axes pooled; the cross-correlation's peak over
    ±``max_lag_frames`` is refined by a parabola through its neighbours. Positive = late.
    """
    dt = float(np.median(np.diff(times)))
    vo = np.diff(out, axis=0).reshape(out.shape[0] - 1, -1)
    vt = np.diff(truth, axis=0).reshape(truth.shape[0] - 1, -1)
    ok = np.isfinite(vo) & np.isfinite(vt)
    vo, vt = np.where(ok, vo, 0.0), np.where(ok, vt, 0.0)
    m = max_lag_frames
    n = vo.shape[0]
    if n <= 2 * m + 2:
        return float("nan")
    scores = np.array([np.sum(vo[m + k : n - m + k] * vt[m : n - m]) for k in range(-m, m + 1)])
    i = int(np.argmax(scores))
    shift = float(i - m)
    if 0 < i < len(scores) - 1:
        a, b, c = scores[i - 1], scores[i], scores[i + 1]
        den = a - 2 * b + c
        if den < 0:
            shift += 0.5 * (a - c) / den
    return shift * dt * 1000


def step_overshoot_pct(out_x: FloatArray, step_m: float) -> float:
    """Peak overshoot of a step response, % of the step (0 when it never passes the target)."""
    peak = float(np.nanmax(out_x))
    return max(0.0, (peak - step_m) / step_m * 100)
