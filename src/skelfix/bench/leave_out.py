"""Leave-joint-out on real data: runs of 0.3–2 s of a ``Tracked`` elbow, wrist, hand, knee or
ankle are hidden (8 per recording, seeded); the error is the distance from the method's output
to the hidden measurement, averaged over the hidden frames it gave a position for.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from ..methods.base import Stage
from ..model.recording import Recording, State
from ..model.skeleton import KINECT_V2, Topology
from ..pipeline import clean_many

_LOO_JOINTS = [
    KINECT_V2.index(f"{p}{s}")
    for p in ("Elbow", "Wrist", "Hand", "Knee", "Ankle")
    for s in ("Left", "Right")
]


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


def leave_out(
    m: str,
    loo: list[tuple[str, Recording, int, slice]],
    real: list[tuple[str, Recording]],
    build: Callable[[Topology, int], Stage] | None = None,
) -> tuple[list[float], list[float], dict[str, list[float]], list[float]]:
    """Method ``m`` on every leave-joint-out copy, against the camera's own measurement of
    the hidden joint: errors (mm), coverages, errors by take, and the errors of the runs that
    start in the body's first second in view (:data:`FIRST_S`)."""
    originals = dict(real)
    runs = [(h, j, seg, originals[name].bodies[0].positions[seg, j]) for name, h, j, seg in loo]
    errs, covers, first = [], [], []
    by_take: dict[str, list[float]] = {}
    scores = hidden_joint_errors(m, runs, build)
    for (name, rec, _, seg), (err, cover) in zip(loo, scores, strict=True):
        covers.append(cover)
        if np.isfinite(err):
            errs.append(err)
            by_take.setdefault(name, []).append(err)
            if first_second(rec)[seg.start]:
                first.append(err)
    return errs, covers, by_take, first


#: the first second a body is in view: until its lengths and velocities are known
FIRST_S = 1.0


def first_second(rec: Recording) -> npt.NDArray[np.bool_]:
    """``(T,)`` the frames within :data:`FIRST_S` of the first frame of ``rec``'s first body."""
    present = np.flatnonzero(rec.bodies[0].present)
    if not present.size:
        return np.zeros(rec.n_frames, dtype=bool)
    since = rec.times - rec.times[present[0]]
    return np.asarray((since >= 0) & (since < FIRST_S))
