"""``skelfix-offline``: the ``skelfix`` tracker run forwards and backwards over a recording.

For recordings only (non-causal; never in the live path). Three passes over each body's frames:

1. the causal tracker forwards, its bone lengths refined over the whole recording (no cut-off
   after the first samples), to get one length per bone for the take;
2. the tracker forwards again with those lengths fixed from the first frame;
3. the same backwards in time (the recording reversed, times negated), on the left/right
   assignment the forward pass settled (its swap repairs applied to the input, no repair of
   its own: a backward pass that began on a swapped body would "repair" the good frames).

Each frame's two estimates are fused per bone vector (and root position) by inverse-variance
weights from the two filters — a two-filter smoother, approximate in that both passes used the
frame's own measurement — and the tree is rebuilt on the fixed lengths, so every bone keeps one
length over the take. Bodies are cleaned in one batch, each over the frames it is present in;
absent frames stay absent.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ...model.jit import Arr, jit_noalloc
from ...model.person import KnownBody
from ...model.recording import Body, Recording
from ...model.skeleton import Topology
from ..base import FloatArray
from .params import SkelfixParams
from .stage import SkelfixTracker

__all__ = ["smooth_many"]


def _run(
    tracker: SkelfixTracker, times: FloatArray, pos: FloatArray, states: npt.NDArray[np.int8]
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.uint8], npt.NDArray[np.bool_]]:
    """Step ``tracker`` over frame-major arrays (one compiled call): outputs, bone variances,
    provenance, swaps, body-major ``(B, F, ...)``."""
    n, batch, j = states.shape
    out = np.empty((batch, n, j, 3))
    var = np.full((batch, n, j), np.nan)
    prov = np.zeros((batch, n, j), dtype=np.uint8)
    swapped = np.zeros((batch, n, j), dtype=bool)
    tracker.frames_traced(np.ascontiguousarray(times.T), pos, states, out, prov, var, swapped)
    return out, var, prov, swapped


@jit_noalloc
def _bone(x: Arr, i: int, k: int, p: int) -> tuple[float, float, float]:
    """Bone ``k`` of frame ``i`` of ``x`` ``(F, J, 3)`` (its parent ``p``; the root: its place)."""
    if p < 0:
        return x[i, k, 0], x[i, k, 1], x[i, k, 2]
    return x[i, k, 0] - x[i, p, 0], x[i, k, 1] - x[i, p, 1], x[i, k, 2] - x[i, p, 2]


@jit_noalloc
def _weight(var: float, x: float, y: float, z: float) -> float:
    """Inverse-variance weight of a pass's bone (0 where it has none)."""
    ok = math.isfinite(var) and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
    return 1.0 / max(var, 1e-12) if ok else 0.0


@jit_noalloc
def _fuse(out_f: Arr, var_f: Arr, out_b: Arr, var_b: Arr, parents: Arr, fused: Arr) -> None:
    """One body's bone vectors (and root) per frame ``(F, J, 3)`` from the forward pass and the
    backward one (whose frames run the other way), weighted by their inverse variances; NaN
    where neither has the bone."""
    n, n_joints = var_f.shape
    for i in range(n):
        r = n - 1 - i
        for k in range(n_joints):
            p = parents[k]
            fx, fy, fz = _bone(out_f, i, k, p)
            bx, by, bz = _bone(out_b, r, k, p)
            wf, wb = _weight(var_f[i, k], fx, fy, fz), _weight(var_b[r, k], bx, by, bz)
            total = wf + wb
            if total > 0:
                fx, fy, fz = (fx, fy, fz) if wf > 0 else (0.0, 0.0, 0.0)
                bx, by, bz = (bx, by, bz) if wb > 0 else (0.0, 0.0, 0.0)
                fused[i, k, 0] = (fx * wf + bx * wb) / total
                fused[i, k, 1] = (fy * wf + by * wb) / total
                fused[i, k, 2] = (fz * wf + bz * wb) / total
            else:
                fused[i, k, 0], fused[i, k, 1], fused[i, k, 2] = math.nan, math.nan, math.nan


def smooth_many(
    recordings: Sequence[Recording],
    topology: Topology,
    kw: dict[str, Any],
    method: str = "skelfix-offline",
    body: KnownBody | None = None,
) -> list[Recording]:
    """Every body of ``recordings`` smoothed offline (see the module docstring).

    ``kw`` are :class:`~skelfix.methods.skelfix.SkelfixParams` settings; ``method`` is the spec
    recorded in each result's ``meta["method"]``; ``body`` a person known from an earlier
    session, whose bodies (:meth:`~skelfix.model.person.KnownBody.claims`) start from their
    lengths instead of the population's.
    """
    params = SkelfixParams(**kw)
    slots = [(k, b) for k, r in enumerate(recordings) for b in r.bodies]
    if not slots:
        return [Recording(r.times, topology, [], dict(r.meta, method=method)) for r in recordings]
    frames = [np.flatnonzero(b.present) for _, b in slots]
    n = max(max((len(f) for f in frames), default=0), 1)
    batch, j = len(slots), topology.n_joints
    pos = np.full((n, batch, j, 3), np.nan)
    st = np.zeros((n, batch, j), dtype=np.int8)
    times = np.zeros((n, batch))
    for s, ((k, b), idx) in enumerate(zip(slots, frames, strict=True)):
        m = len(idx)
        t = recordings[k].times[idx]
        pos[:m, s], st[:m, s], times[:m, s] = b.positions[idx], b.states[idx], t
        # Past a body's last frame: time goes on, nothing is seen (pads the batch).
        times[m:, s] = (t[-1] if m else 0.0) + np.arange(1, n - m + 1) / 30.0
    whole = dataclasses.replace(params, length_samples=0)
    first = SkelfixTracker(topology, whole, batch)
    if body is not None:
        first.know(body, body.claims([b for _, b in slots]), judged=True)
    _run(first, times, pos, st)
    lengths = first.lengths()
    fwd = SkelfixTracker(topology, params, batch)
    fwd.fix_lengths(lengths)
    out_f, var_f, prov, swapped = _run(fwd, times, pos, st)
    # Backwards, on the forward pass's left/right decisions (a pass that started on a swapped
    # body would otherwise repair the wrong frames): each body's frames reversed, padding last.
    mirror = np.asarray(topology.mirror(), dtype=np.intp)
    sw = swapped.transpose(1, 0, 2)  # frame-major, as the input
    rows = np.flatnonzero(sw.any(axis=(0, 2)))  # the bodies with an exchange
    if rows.size:
        pos[:, rows] = np.where(sw[:, rows, :, None], pos[:, rows][:, :, mirror], pos[:, rows])
        st[:, rows] = np.where(sw[:, rows], st[:, rows][:, :, mirror], st[:, rows])
    rpos, rst, rtimes = pos.copy(), st.copy(), times.copy()
    for s, idx in enumerate(frames):
        m = len(idx)
        rpos[:m, s], rst[:m, s] = pos[:m, s][::-1], st[:m, s][::-1]
        rtimes[:m, s] = -times[:m, s][::-1]
        rtimes[m:, s] = (rtimes[m - 1, s] if m else 0.0) + np.arange(1, n - m + 1) / 30.0
    bwd = SkelfixTracker(topology, dataclasses.replace(params, swap_repair=False), batch)
    bwd.fix_lengths(lengths)
    out_b, var_b, _, _ = _run(bwd, rtimes, rpos, rst)
    parents = np.asarray(topology.parents, dtype=np.intp)
    results: list[list[Body]] = [[] for _ in recordings]
    for s, ((k, b), idx) in enumerate(zip(slots, frames, strict=True)):
        m = len(idx)
        fused = np.empty((m, j, 3))
        _fuse(out_f[s, :m], var_f[s, :m], out_b[s, :m], var_b[s, :m], parents, fused)
        tree = fwd.tree(fused, np.broadcast_to(lengths[s], (m, j)))
        positions = np.full((recordings[k].n_frames, j, 3), np.nan)
        positions[idx] = tree
        provenance = np.zeros((recordings[k].n_frames, j), dtype=np.uint8)
        provenance[idx] = np.where(np.isfinite(tree).all(-1), prov[s, :m], 0)
        results[k].append(Body(b.id, positions, b.states.copy(), b.present.copy(), provenance))
    return [
        Recording(r.times, topology, bodies, dict(r.meta, method=method))
        for r, bodies in zip(recordings, results, strict=True)
    ]
