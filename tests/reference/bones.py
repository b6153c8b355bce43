"""Numpy reference of the paper's stage 1.

The vectorised code that was once the definition, kept in tests only to check the compiled
kernels against an independent formulation and to make the golden files
(``tests/golden/make.py``). Not part of the package.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from skelfix.methods.base import Stage
from skelfix.methods.paper import CorrectionParams, limb_joints
from skelfix.model.recording import Provenance, State
from skelfix.model.skeleton import Topology

__all__ = ["ReferenceBones"]

_PROVENANCE_ESTIMATED = int(Provenance.ESTIMATED)
_PROVENANCE_FITTED = int(Provenance.FITTED)
_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)
_STATE_TRACKED = int(State.TRACKED)

FloatArray = npt.NDArray[np.float64]


class ReferenceBones(Stage):
    """Stage 1 for ``batch`` bodies of one topology; :meth:`step` once per frame."""

    STATE = ("length_sum", "length_count", "last_dir", "last_root")
    length_sum: FloatArray
    length_count: FloatArray
    last_dir: FloatArray
    last_root: FloatArray
    #: after :meth:`step`, ``(B, J)``: joints placed from an estimate (estimated, or fitted on
    #: an estimated parent) — stage 2 trusts them as little as estimates
    on_estimate: npt.NDArray[np.bool_]

    def __init__(
        self,
        topology: Topology,
        params: CorrectionParams | None = None,
        batch: int = 1,
    ) -> None:
        self.topology = topology
        self.params = params or CorrectionParams()
        j = topology.n_joints
        parents = topology.parent_array()
        self._root = topology.root
        # Levels: joints grouped by depth, parents first.
        depth = np.zeros(j, dtype=int)
        for k in topology.order():
            if parents[k] >= 0:
                depth[k] = depth[parents[k]] + 1
        self.limb = limb_joints(topology)
        self._par = np.maximum(parents, 0)  # the root points at itself
        self.safe_parents = self._par
        self._grand = self._par[self._par]
        self._root = topology.root
        self._nonroot = parents >= 0
        # anc[j, k] = 1 when k is j or an ancestor of j; anc_depth weights it by k's depth + 1.
        anc = np.zeros((j, j))
        for k in range(j):
            a = k
            while a >= 0:
                anc[k, a] = 1.0
                a = parents[a]
        self._anc = anc
        self._strict_anc = anc - np.eye(j)
        self.order = np.asarray(topology.order(), dtype=np.intp)
        # The longest run of limb joints each the parent of the next.
        run = np.zeros(j, dtype=int)
        for k in topology.order():
            if self.limb[k]:
                run[k] = 1 + (run[parents[k]] if parents[k] >= 0 else 0)
        self.limb_chain = int(run.max()) if j else 0
        self._anc_depth = anc * (depth + 1)[None, :]
        super().__init__(j, batch)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64]]:
        j = self.topology.n_joints
        return {
            "length_sum": np.zeros((batch, j)),  # per joint: the bone ending at it
            "length_count": np.zeros((batch, j)),
            "last_dir": np.full((batch, j, 3), np.nan),
            "last_root": np.full((batch, 3), np.nan),
        }

    @property
    def mean_length(self) -> FloatArray:
        """``(B, J)`` average length (m) of the bone ending at each joint; NaN before any sample."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.length_count > 0, self.length_sum / self.length_count, np.nan)

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        """Correct one frame (``t`` is not used: stage 1 has no notion of time).

        Args:
            t: ``(B,)`` seconds.
            positions: ``(B, J, 3)`` float64 metres, NaN where the camera gave nothing.
            states: ``(B, J)`` Kinect tracking states.

        Returns:
            ``(B, J, 3)`` corrected positions and ``(B, J)`` :class:`Provenance` codes.
        """
        prm = self.params
        par = self._par
        nonroot = self._nonroot
        has = ~np.isnan(positions[..., 0])
        tracked = (states == _STATE_TRACKED) & has
        meas = tracked if prm.reestimate_inferred else has
        # Measured bone vectors and lengths (bone j ends at joint j; the root has none).
        d = positions - positions[:, par]
        length = np.sqrt(np.einsum("bji,bji->bj", d, d))
        has_par = has[:, par]
        both = (tracked & tracked[:, par]) if prm.feed == "tracked" else (has & has_par)
        both &= nonroot
        # The check uses the average so far; this frame's length joins it afterwards.
        count = self.length_count
        ready = count >= prm.warmup
        mean = np.divide(self.length_sum, count, out=np.full_like(count, np.nan), where=count > 0)
        self.length_sum += np.where(both, length, 0.0)
        self.length_count += both
        fit = ready & meas & has_par & nonroot
        if prm.outside == "fit":
            target = mean
        else:
            lo, hi = (1 - prm.band) * mean, (1 + prm.band) * mean
            inside = (length >= lo) & (length <= hi)
            if prm.outside == "keep":
                fit &= inside
                target = mean
            else:
                target = np.where(inside, mean, np.clip(length, lo, hi))
        u = np.divide(d, length[..., None], out=np.zeros_like(d), where=length[..., None] > 0)
        est = ~meas & ready & nonroot
        fixed_dir_ok = ~np.isnan(self.last_dir[..., 0])
        est &= self.limb | fixed_dir_ok
        # Offsets from the anchor (relative joints) and values of absolute joints.
        offset = np.where(fit[..., None], target[..., None] * u, 0.0)
        offset = np.where((est & ~self.limb)[..., None], mean[..., None] * self.last_dir, offset)
        root = self._root
        value = positions.copy()
        r_has = has[:, root]
        value[:, root] = np.where(r_has[:, None], positions[:, root], self.last_root)
        if prm.anchor == "raw":
            raw_anchor = has_par & nonroot
            value = np.where((fit & raw_anchor)[..., None], positions[:, par] + offset, value)
            fit_rel = fit & ~raw_anchor
        else:
            raw_anchor = np.zeros_like(fit)
            fit_rel = fit
        out, est = self._solve(value, offset, fit_rel, est, mean, raw_anchor, positions)
        prov = np.full(states.shape, _PROVENANCE_UNTRACKED, dtype=np.uint8)
        prov[meas] = _PROVENANCE_TRACKED
        prov[fit] = _PROVENANCE_FITTED
        prov[est] = _PROVENANCE_ESTIMATED
        root_prov = np.where(r_has, prov[:, root], _PROVENANCE_ESTIMATED)
        prov[:, root] = np.where(np.isnan(out[:, root, 0]), _PROVENANCE_UNTRACKED, root_prov)
        self.last_root = out[:, root].copy()
        # Each placed joint's bone direction, for later estimates of fixed joints.
        nd = out - out[:, par]
        nlen = np.sqrt(np.einsum("bji,bji->bj", nd, nd))
        ok = (fit | meas | est) & (nlen > 1e-12)  # the root's own "bone" has length 0
        np.divide(nd, nlen[..., None], out=self.last_dir, where=ok[..., None])
        if est.any():
            self.on_estimate = self._downstream(est, fit_rel | (est & ~raw_anchor))
        else:
            self.on_estimate = est
        self.last_out = out
        return out, prov

    def _nearest_absolute(self, relative: npt.NDArray[np.bool_]) -> npt.NDArray[np.intp]:
        """``(B, J)`` index of each joint's nearest ancestor-or-self that is not relative."""
        weights = self._anc_depth * ~relative[:, None, :]
        return np.asarray(weights.argmax(axis=-1), dtype=np.intp)

    def _place(
        self, value: FloatArray, offset: FloatArray, relative: npt.NDArray[np.bool_]
    ) -> FloatArray:
        """Positions: absolute joints at ``value``, relative ones at their anchor plus offsets."""
        cum = np.matmul(self._anc, offset)  # (B, J, 3): offsets summed from the root
        base = np.where(relative[..., None], 0.0, value) - cum
        near = self._nearest_absolute(relative)
        rows = np.arange(base.shape[0])[:, None]
        out: FloatArray = base[rows, near] + cum
        return out

    def _solve(
        self,
        value: FloatArray,
        offset: FloatArray,
        fit_rel: npt.NDArray[np.bool_],
        est: npt.NDArray[np.bool_],
        mean: FloatArray,
        raw_anchor: npt.NDArray[np.bool_],
        positions: FloatArray,
    ) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
        """Place every joint; estimates that cannot be placed fall back to the raw input."""
        limb = self.limb
        par, grand = self._par, self._grand
        for _ in range(self.topology.n_joints):
            est_rel = est & ~raw_anchor
            est_abs = est & raw_anchor
            relative = fit_rel | est_rel
            val = np.where(est_abs[..., None], positions[:, par] + offset, value)
            out = self._place(val, offset, relative)
            limb_est = est & limb
            if limb_est.any():
                # Limb joints continue their parent's corrected bone; a chain of k of them needs
                # k + 1 rounds to pass the direction down (Kinect v2: ankle then foot).
                for _ in range(self.limb_chain + 1):
                    bone = out[:, par] - out[:, grand]
                    blen = np.sqrt(np.einsum("bji,bji->bj", bone, bone))
                    dirs = np.divide(
                        bone,
                        blen[..., None],
                        out=np.full_like(bone, np.nan),
                        where=blen[..., None] > 1e-12,
                    )
                    new_off = np.where(limb_est[..., None], mean[..., None] * dirs, offset)
                    val = np.where(est_abs[..., None], positions[:, par] + new_off, value)
                    new_out = self._place(val, np.nan_to_num(new_off), relative)
                    out, offset = new_out, np.where(np.isnan(new_off), offset, new_off)
                bad_dir = limb_est & np.isnan(dirs[..., 0])
            else:
                bad_dir = np.zeros_like(est)
            failed = est & (np.isnan(out[..., 0]) | bad_dir)
            if not failed.any():
                return out, est
            # No anchor or no direction: pass the camera's guess through. Only the highest
            # failures go now; those below may be placeable once their ancestor is raw again.
            below = np.matmul(self._strict_anc, failed[..., None].astype(np.float64))[..., 0] > 0
            failed &= ~below
            est = est & ~failed
            offset = np.where(failed[..., None], 0.0, offset)
        return out, est

    def _downstream(
        self, est: npt.NDArray[np.bool_], relative: npt.NDArray[np.bool_]
    ) -> npt.NDArray[np.bool_]:
        """Joints placed from an estimate: estimated, or placed down a chain from one."""
        flags = est.astype(np.float64)
        near = self._nearest_absolute(relative)
        cum = np.matmul(self._anc, flags[..., None])[..., 0]
        base = (cum - flags)[np.arange(cum.shape[0])[:, None], near]
        flagged: npt.NDArray[np.bool_] = est | (relative & (cum - base > 0.5))
        return flagged
