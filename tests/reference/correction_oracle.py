"""A plain, joint-by-joint statement of stage 1, used as the oracle for the vectorised one.

Deliberately simple: one body, one joint at a time, parents before children, Python floats
through numpy's small-vector functions. Same rules as :mod:`skelfix.methods.paper.correction`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from skelfix.methods.paper import CorrectionParams, limb_joints
from skelfix.model.recording import Provenance, State
from skelfix.model.skeleton import Topology


class ReferenceCorrection:
    def __init__(self, topology: Topology, params: CorrectionParams) -> None:
        self.t = topology
        self.p = params
        j = topology.n_joints
        self.sum = np.zeros(j)
        self.count = np.zeros(j)
        self.last_dir = np.full((j, 3), np.nan)
        self.last_root = np.full(3, np.nan)
        self.limb = limb_joints(topology)

    def step(
        self, x: npt.NDArray[Any], states: npt.NDArray[Any]
    ) -> tuple[npt.NDArray[Any], npt.NDArray[Any]]:
        t, p = self.t, self.p
        has = ~np.isnan(x[:, 0])
        tracked = (states == State.TRACKED) & has
        meas = tracked if p.reestimate_inferred else has
        out = np.full_like(x, np.nan)
        prov = np.full(t.n_joints, Provenance.UNTRACKED, dtype=np.uint8)
        r = t.root
        out[r] = x[r] if has[r] else self.last_root
        prov[r] = Provenance.TRACKED if meas[r] else Provenance.UNTRACKED
        if not has[r] and not np.isnan(out[r, 0]):
            prov[r] = Provenance.ESTIMATED
        self.last_root = out[r].copy()
        new_sum, new_count = self.sum.copy(), self.count.copy()
        for j in t.order():
            par = t.parents[j]
            if par < 0:
                continue
            length = float(np.linalg.norm(x[j] - x[par])) if has[j] and has[par] else np.nan
            feed = (tracked[j] and tracked[par]) if p.feed == "tracked" else (has[j] and has[par])
            if feed:
                new_sum[j] += length
                new_count[j] += 1
            ready = self.count[j] >= p.warmup
            mean = self.sum[j] / self.count[j] if self.count[j] > 0 else np.nan
            anchor = out[par]
            if p.anchor == "raw" and has[par]:
                anchor = x[par]
            if meas[j] and has[par] and ready:
                lo, hi = (1 - p.band) * mean, (1 + p.band) * mean
                inside = lo <= length <= hi
                if p.outside == "keep" and not inside:
                    out[j], prov[j] = x[j], Provenance.TRACKED
                else:
                    target = mean if (inside or p.outside == "fit") else min(max(length, lo), hi)
                    u = (x[j] - x[par]) / length if length > 0 else np.zeros(3)
                    out[j], prov[j] = anchor + target * u, Provenance.FITTED
            elif meas[j]:
                out[j], prov[j] = x[j], Provenance.TRACKED
            else:
                if self.limb[j]:
                    g = t.parents[par]
                    bone = out[par] - out[g]
                    n = np.linalg.norm(bone)
                    direction = bone / n if n > 1e-12 else np.full(3, np.nan)
                else:
                    direction = self.last_dir[j]
                cand = anchor + mean * direction
                if ready and not np.isnan(cand).any():
                    out[j], prov[j] = cand, Provenance.ESTIMATED
                else:
                    out[j] = x[j]
            placed = prov[j] != Provenance.UNTRACKED or meas[j]
            bone = out[j] - out[par]
            n = np.linalg.norm(bone)
            if placed and n > 1e-12:
                self.last_dir[j] = bone / n
        self.sum, self.count = new_sum, new_count
        return out, prov
