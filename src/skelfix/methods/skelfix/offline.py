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
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ...recording import Body, Recording
from ...skeleton import Topology
from ..base import FloatArray
from .params import SkelfixParams
from .stage import SkelfixTracker

__all__ = ["smooth_many"]


def _run(
    tracker: SkelfixTracker, times: FloatArray, pos: FloatArray, states: npt.NDArray[np.int8]
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.uint8], npt.NDArray[np.bool_]]:
    """Step ``tracker`` over frame-major arrays (one compiled call): outputs, bone variances,
    provenance, swaps, frame-major too."""
    n, batch, j = states.shape
    out = np.empty((batch, n, j, 3))
    var = np.full((batch, n, j), np.nan)
    prov = np.zeros((batch, n, j), dtype=np.uint8)
    swapped = np.zeros((batch, n, j), dtype=bool)
    tracker.frames_traced(np.ascontiguousarray(times.T), pos, states, out, prov, var, swapped)
    return (out.transpose(1, 0, 2, 3), var.transpose(1, 0, 2), prov.transpose(1, 0, 2),
            swapped.transpose(1, 0, 2))  # fmt: skip


def _bones(out: FloatArray, parents: npt.NDArray[np.intp], root: int) -> FloatArray:
    b = out - out[..., np.maximum(parents, 0), :]
    b[..., root, :] = out[..., root, :]
    return b


def smooth_many(
    recordings: Sequence[Recording],
    topology: Topology,
    kw: dict[str, Any],
    method: str = "skelfix-offline",
) -> list[Recording]:
    """Every body of ``recordings`` smoothed offline (see the module docstring).

    ``kw`` are :class:`~skelfix.methods.skelfix.SkelfixParams` settings; ``method`` is the spec
    recorded in each result's ``meta["method"]``.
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
    _run(first, times, pos, st)
    lengths = first.lengths()
    fwd = SkelfixTracker(topology, params, batch)
    fwd.fix_lengths(lengths)
    out_f, var_f, prov, swapped = _run(fwd, times, pos, st)
    # Backwards, on the forward pass's left/right decisions (a pass that started on a swapped
    # body would otherwise repair the wrong frames): each body's frames reversed, padding last.
    mirror = np.asarray(topology.mirror(), dtype=np.intp)
    pos = np.where(swapped[..., None], pos[:, :, mirror], pos)
    st = np.where(swapped, st[:, :, mirror], st)
    rpos, rst, rtimes = pos.copy(), st.copy(), times.copy()
    for s, idx in enumerate(frames):
        m = len(idx)
        rpos[:m, s], rst[:m, s] = pos[:m, s][::-1], st[:m, s][::-1]
        rtimes[:m, s] = -times[:m, s][::-1]
        rtimes[m:, s] = (rtimes[m - 1, s] if m else 0.0) + np.arange(1, n - m + 1) / 30.0
    bwd = SkelfixTracker(topology, dataclasses.replace(params, swap_repair=False), batch)
    bwd.fix_lengths(lengths)
    out_b, var_b, _, _ = _run(bwd, rtimes, rpos, rst)
    parents, root = np.asarray(topology.parents, dtype=np.intp), topology.root
    results: list[list[Body]] = [[] for _ in recordings]
    for s, ((k, b), idx) in enumerate(zip(slots, frames, strict=True)):
        m = len(idx)
        bf, vf = _bones(out_f[:m, s], parents, root), var_f[:m, s]
        bb, vb = _bones(out_b[:m, s][::-1], parents, root), var_b[:m, s][::-1]
        wf = np.where(np.isfinite(vf) & np.isfinite(bf).all(-1), 1 / np.maximum(vf, 1e-12), 0.0)
        wb = np.where(np.isfinite(vb) & np.isfinite(bb).all(-1), 1 / np.maximum(vb, 1e-12), 0.0)
        total = wf + wb
        fused = (np.nan_to_num(bf) * wf[..., None] + np.nan_to_num(bb) * wb[..., None]) / np.where(
            total > 0, total, 1.0
        )[..., None]
        fused[total == 0] = np.nan
        tree = fwd.tree(fused, np.broadcast_to(lengths[s], (m, j)))
        positions = np.full((recordings[k].n_frames, j, 3), np.nan)
        positions[idx] = tree
        provenance = np.zeros((recordings[k].n_frames, j), dtype=np.uint8)
        provenance[idx] = np.where(np.isfinite(tree).all(-1), prov[:m, s], 0)
        results[k].append(Body(b.id, positions, b.states.copy(), b.present.copy(), provenance))
    return [
        Recording(r.times, topology, bodies, dict(r.meta, method=method))
        for r, bodies in zip(recordings, results, strict=True)
    ]
