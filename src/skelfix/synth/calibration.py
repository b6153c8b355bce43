"""Statistics that tell a simulated Kinect from a real one, for calibrating the simulator.

For a recording (real or simulated) :func:`camera_stats` gives: the median and worst bone-length
CV over tracked bones, the jitter of tracked joints while they move slowly, the share of
``Inferred`` (and ``NotTracked``) joints, the mean and longest run of ``Inferred`` frames, and
how unlike its mirror twin each limb bone is (left/right asymmetry of the median lengths: a
camera places shoulders and hips differently on the side facing it), and the long limb bones'
length against the trunk's, as a share of the adult averages' (a camera's own joint definitions
set its proportions).
:func:`calibration_table` prints real and simulated figures side by side.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import RecordingError
from ..model.anthropometry import SEGMENT_BONES, TRUNK_BONES, bone_ratios
from ..model.metrics import BoneCV, bone_length_cv
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V2

__all__ = [
    "FOOT_FAR_DEG",
    "CameraStats",
    "calibration_table",
    "camera_stats",
    "foot_turns",
    "segment_shares",
]

SLOW_M_S = 0.15  # "slow motion": the joint's smoothed speed below this
#: a foot whose step turns more than this (degrees) from the way the hips face is turned far
FOOT_FAR_DEG = 40.0


@dataclass(frozen=True)
class CameraStats:
    bone_cv_median_pct: float
    bone_cv_worst_pct: float
    slow_jitter_mm: float
    inferred_pct: float
    not_tracked_pct: float
    inferred_run_mean_frames: float
    inferred_run_max_frames: int
    #: inferred share per part of the body (the calibration is per joint, not in aggregate)
    inferred_trunk_pct: float
    inferred_head_shoulders_pct: float
    inferred_arms_pct: float
    inferred_legs_pct: float
    #: |left/right − 1| of the median tracked length, median over the mirror bone pairs; and
    #: per part (shoulder and hip bones; the long limb bones)
    asymmetry_pct: float
    asymmetry_girdles_pct: float
    asymmetry_limbs_pct: float
    #: the tracked length's CV, median over bodies and the shoulder and hip bones (each from
    #: its trunk joint), and over the limb bones (elbow, wrist, knee, ankle), %: how much a
    #: camera lets a bone change length, part by part
    bone_cv_girdles_pct: float
    bone_cv_limbs_pct: float
    #: the shape of the noise: median and 99th percentile of a tracked joint's |second
    #: difference| (mm per frame²) — real Kinect v2 files are tiny most frames, with rare jumps
    accel_p50_mm: float
    accel_p99_mm: float
    #: how far off an ``Inferred`` guess is when the camera sees the joint again: the jump (mm)
    #: of the bone vector where an inferred run ends in a tracked frame, median; and an inferred
    #: bone's length over the same bone's tracked median, median over inferred frames
    inferred_exit_mm: float
    inferred_length_ratio: float
    #: the long limb bones (upper and lower arms and legs) against the trunk (SpineBase to Neck),
    #: each bone's median tracked length over the trunk's, as a share of the same in the adult
    #: averages (:func:`~skelfix.model.anthropometry.bone_ratios`); median over bodies and
    #: bones; 1: the averages' proportions. Kinect v2 only (NaN for other skeletons)
    limb_proportion: float
    #: the share of feet (each body's two) that the camera turns far: more than
    #: :data:`FOOT_FAR_DEG` (:func:`foot_turns`); NaN where no foot is tracked
    feet_turned_far_pct: float


_PARTS = {
    "trunk": ("SpineBase", "SpineMid", "SpineShoulder", "Neck", "HipLeft", "HipRight"),
    "head_shoulders": ("Head", "ShoulderLeft", "ShoulderRight"),
    "arms": ("ElbowLeft", "ElbowRight", "WristLeft", "WristRight", "HandLeft", "HandRight"),
    "legs": ("KneeLeft", "KneeRight", "AnkleLeft", "AnkleRight", "FootLeft", "FootRight"),
}


_GIRDLES = ("Shoulder", "Hip")
_LIMBS = ("Elbow", "Wrist", "Knee", "Ankle")


def _median_length(b: Body, j: int, pj: int) -> float:
    """The bone's median length over the frames both its ends are tracked (NaN: under 10)."""
    ok = b.present & (b.states[:, j] == State.TRACKED) & (b.states[:, pj] == State.TRACKED)
    if ok.sum() < 10:
        return float("nan")
    return float(np.median(np.linalg.norm(b.positions[ok, j] - b.positions[ok, pj], axis=-1)))


def _part_cv(cvs: Sequence[BoneCV], parts: Sequence[str]) -> float:
    """Median over bodies and bones (ending at joint ``part`` Left/Right) of the tracked
    length's CV, %; NaN where none is measured."""
    names = {p + side for p in parts for side in ("Left", "Right")}
    out = [c.cv * 100 for c in cvs if c.bone.split("-")[-1] in names]
    return float(np.median(out)) if out else float("nan")


def _asymmetry(rec: Recording, parts: Sequence[str]) -> float:
    """Median over bodies and bones (joint ``part`` Left/Right to its parent) of |left/right − 1|
    of the bones' median tracked length, %; NaN where none is measured."""
    topo, out = rec.topology, []
    for b in rec.bodies:
        for part in parts:
            names = (part + "Left", part + "Right")
            if not all(n in topo.joints and topo.parents[topo.index(n)] >= 0 for n in names):
                continue
            left, right = (_median_length(b, j, topo.parents[j]) for j in map(topo.index, names))
            if np.isfinite(left) and np.isfinite(right) and right > 0:
                out.append(abs(left / right - 1) * 100)
    return float(np.median(out)) if out else float("nan")


def _body_shares(b: Body) -> npt.NDArray[np.float64]:
    """``(25,)`` each Kinect v2 bone's median tracked length against the trunk's (SpineBase to
    Neck), as a share of the same in the adult averages; NaN where either is not measured."""

    prior = bone_ratios()
    trunk = [KINECT_V2.index(n) for n in TRUNK_BONES]
    lengths = np.array([_median_length(b, j, pj) if pj >= 0 else np.nan
                        for j, pj in enumerate(KINECT_V2.parents)])  # fmt: skip
    total = lengths[trunk].sum()
    if not total > 0:  # no trunk measured, or one of no length (every joint at one point)
        return np.full(KINECT_V2.n_joints, np.nan)
    return np.asarray((lengths / total) / (prior / prior[trunk].sum()))


def _limb_proportion(rec: Recording) -> float:
    """:attr:`CameraStats.limb_proportion` of ``rec`` (NaN unless Kinect v2)."""
    if rec.topology is not KINECT_V2:
        return float("nan")
    limbs = [KINECT_V2.index(part + side) for part in _LIMBS for side in ("Left", "Right")]
    shares = np.concatenate([_body_shares(b)[limbs] for b in rec.bodies] or [np.zeros(0)])
    shares = shares[np.isfinite(shares)]
    return float(np.median(shares)) if shares.size else float("nan")


def segment_shares(recs: Sequence[Recording]) -> dict[str, tuple[float, float, int]]:
    """Per segment of :data:`skelfix.model.anthropometry.SEGMENT_BONES`, people as the camera of
    ``recs`` (Kinect v2) measures them: (the median over bodies of the segment's share, as in
    :attr:`CameraStats.limb_proportion` — its bones' mean in each body —, the standard deviation
    of that share between bodies, the number of bodies that measured it). The figures behind
    :data:`skelfix.model.anthropometry.KINECT_V2_SHARES`."""

    per: dict[str, list[float]] = {k: [] for k in SEGMENT_BONES}
    for rec in recs:
        if rec.topology is not KINECT_V2:
            raise RecordingError(f"segment shares are of Kinect v2 bodies, not {rec.topology.name}")
        for b in rec.bodies:
            shares = _body_shares(b)
            for segment, names in SEGMENT_BONES.items():
                v = shares[[KINECT_V2.index(n) for n in names]]
                if np.isfinite(v).any():
                    per[segment].append(float(np.nanmean(v)))
    return {k: (float(np.median(v)), float(np.std(v)), len(v)) for k, v in per.items() if v}


def _runs(mask: npt.NDArray[Any]) -> list[int]:
    lengths: list[int] = []
    for col in mask.T:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], col.astype(int), [0]])))
        lengths.extend(int(b - a) for a, b in zip(edges[::2], edges[1::2], strict=True))
    return lengths


def _inferred_shape(rec: Recording) -> tuple[float, float]:
    """(median exit jump mm, median inferred/tracked length ratio) over every bone."""
    topo, jumps, ratios = rec.topology, [], []
    for b in rec.bodies:
        st = np.where(b.present[:, None], b.states, State.NOT_TRACKED)
        for j, pj in enumerate(topo.parents):
            if pj < 0:
                continue
            vec = b.positions[:, j] - b.positions[:, pj]
            length = np.linalg.norm(vec, axis=-1)
            both = (st[:, j] == State.TRACKED) & (st[:, pj] == State.TRACKED)
            inf = (st[:, j] == State.INFERRED) & np.isfinite(length)
            if both.sum() >= 10 and inf.any():
                ratios += list(length[inf] / np.median(length[both]))
            # a run's last inferred frame followed by a tracked frame of both ends
            ends = np.flatnonzero(inf[:-1] & both[1:])
            jumps += list(np.linalg.norm(vec[ends + 1] - vec[ends], axis=-1) * 1000)
    return (
        float(np.median(jumps)) if jumps else float("nan"),
        float(np.median(ratios)) if ratios else float("nan"),
    )


def foot_turns(rec: Recording) -> list[float]:
    """Per body and foot (Kinect v2 only): the median angle (degrees, unsigned) between the
    foot's ankle-to-foot step on the ground and the way the body's hips' left-right line faces
    (+Y up), over the frames where foot, ankle and hips are all tracked; a foot never tracked
    has none."""
    if rec.topology is not KINECT_V2:
        return []
    j = KINECT_V2.index
    out = []
    for b in rec.bodies:
        pos, st = b.positions, b.states
        hips = (st[:, j("HipLeft")] == State.TRACKED) & (st[:, j("HipRight")] == State.TRACKED)
        lat = pos[:, j("HipLeft")] - pos[:, j("HipRight")]
        face = np.stack([-lat[:, 2], lat[:, 0]], axis=-1)
        side = lat[:, [0, 2]]
        for name in ("Left", "Right"):
            foot, ankle = j("Foot" + name), j("Ankle" + name)
            ok = hips & b.present & (st[:, foot] == State.TRACKED) & (st[:, ankle] == State.TRACKED)
            step = (pos[:, foot] - pos[:, ankle])[:, [0, 2]]
            angle = np.degrees(np.arctan2((step * side).sum(-1), (step * face).sum(-1)))
            ok &= np.isfinite(angle)
            if ok.any():
                out.append(float(np.median(np.abs(angle[ok]))))
    return out


def camera_stats(rec: Recording) -> CameraStats:
    bone_cvs = bone_length_cv(rec)
    cvs = [c.cv for c in bone_cvs]
    sq, count = 0.0, 0
    accel: list[npt.NDArray[np.float64]] = []
    inferred = not_tracked = total = 0
    runs: list[int] = []
    part_inf = dict.fromkeys(_PARTS, 0)
    part_n = dict.fromkeys(_PARTS, 0)
    for b in rec.bodies:
        p = b.positions[b.present]
        s = b.states[b.present]
        t = rec.times[b.present]
        total += s.size
        inferred += int(np.sum(s == State.INFERRED))
        not_tracked += int(np.sum(s == State.NOT_TRACKED))
        runs += _runs(s == State.INFERRED)
        for part, names in _PARTS.items():
            cols = [rec.topology.index(n) for n in names if n in rec.topology.joints]
            part_inf[part] += int(np.sum(s[:, cols] == State.INFERRED))
            part_n[part] += s[:, cols].size
        if p.shape[0] < 9:
            continue
        # Speed from a 9-frame window (≈0.3 s at 30 Hz), so noise does not count as motion.
        dt = np.maximum(t[8:] - t[:-8], 1e-6)
        speed = np.linalg.norm(p[8:] - p[:-8], axis=-1) / dt[:, None]
        d2 = p[2:] - 2 * p[1:-1] + p[:-2]
        d2_sq = np.einsum("tji,tji->tj", d2, d2)
        e = d2_sq[3:-3]  # centre the 9-frame window
        tracked = (s[2:] == State.TRACKED) & (s[1:-1] == State.TRACKED) & (s[:-2] == State.TRACKED)
        ok = tracked[3:-3] & (speed < SLOW_M_S) & np.isfinite(e)
        sq += float(e[ok].sum())
        count += int(ok.sum())
        accel.append(np.sqrt(d2_sq[tracked & np.isfinite(d2_sq)]) * 1000)
    acc = np.concatenate(accel) if accel else np.zeros(0)
    exit_mm, length_ratio = _inferred_shape(rec)
    turns = np.asarray(foot_turns(rec))
    return CameraStats(
        bone_cv_median_pct=float(np.median(cvs)) * 100 if cvs else float("nan"),
        bone_cv_worst_pct=float(np.max(cvs)) * 100 if cvs else float("nan"),
        slow_jitter_mm=float(np.sqrt(sq / count)) * 1000 if count else float("nan"),
        inferred_pct=100.0 * inferred / max(total, 1),
        not_tracked_pct=100.0 * not_tracked / max(total, 1),
        inferred_run_mean_frames=float(np.mean(runs)) if runs else 0.0,
        inferred_run_max_frames=max(runs) if runs else 0,
        **{f"inferred_{k}_pct": 100.0 * part_inf[k] / max(part_n[k], 1) for k in _PARTS},
        asymmetry_pct=_asymmetry(rec, _GIRDLES + _LIMBS),
        asymmetry_girdles_pct=_asymmetry(rec, _GIRDLES),
        asymmetry_limbs_pct=_asymmetry(rec, _LIMBS),
        bone_cv_girdles_pct=_part_cv(bone_cvs, _GIRDLES),
        bone_cv_limbs_pct=_part_cv(bone_cvs, _LIMBS),
        accel_p50_mm=float(np.percentile(acc, 50)) if acc.size else float("nan"),
        accel_p99_mm=float(np.percentile(acc, 99)) if acc.size else float("nan"),
        inferred_exit_mm=exit_mm,
        inferred_length_ratio=length_ratio,
        limb_proportion=_limb_proportion(rec),
        feet_turned_far_pct=100.0 * float(np.mean(turns > FOOT_FAR_DEG)) if turns.size
        else float("nan"),
    )  # fmt: skip


def calibration_table(
    real: Sequence[tuple[str, Recording]], simulated: Sequence[tuple[str, Recording]]
) -> str:
    """A markdown table: every real and simulated recording's stats, then the ranges."""
    fields = list(asdict(camera_stats(real[0][1] if real else simulated[0][1])))
    head = "| recording | " + " | ".join(f.replace("_", " ") for f in fields) + " |"
    lines = [head, "|" + "---|" * (len(fields) + 1)]
    groups: dict[str, list[CameraStats]] = {"real": [], "simulated": []}
    for group, recs in (("real", real), ("simulated", simulated)):
        for name, rec in recs:
            st = camera_stats(rec)
            groups[group].append(st)
            vals = " | ".join(_fmt(v) for v in asdict(st).values())
            lines.append(f"| {group}: {name} | {vals} |")
    for group, stats in groups.items():
        if not stats:
            continue
        cols = []
        for f in fields:
            v = np.array([getattr(s, f) for s in stats], dtype=float)
            cols.append(f"{_fmt(np.nanmin(v))}–{_fmt(np.nanmax(v))}")
        lines.append(f"| **{group} range** | " + " | ".join(cols) + " |")
    return "\n".join(lines)


def _fmt(v: float) -> str:
    if isinstance(v, int | np.integer):
        return str(int(v))
    return "n/a" if not np.isfinite(v) else f"{v:.2f}"
