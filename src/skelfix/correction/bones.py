"""Stage 1 (paper §3, Algorithm 1): fit joints to average bone lengths, estimate the untracked.

Per body and frame, joints are visited parent before child (level by level from the root):

- **average fitting** ("blue"): for each bone (parent p → joint j) a cumulative mean ``L̄`` of the
  measured length ``|x_j − x_p|`` is kept. When ``j`` has tracked data and the new length is within
  ``band`` (5 %) of ``L̄``, ``j`` is put at exactly ``L̄`` from the anchor along the measured
  direction: ``x_j' = x_p' + L̄ · (x_j − x_p) / |x_j − x_p|`` (provenance ``fitted``).
- a tracked joint **outside the band** — the paper does not say. Default ``outside="clamp"``:
  it is put at the nearer edge of the band, ``L̄ · (1 ± band)`` along its measured direction
  (provenance ``fitted``), so a bone crossing the band's edge moves continuously. Paper mode
  ``outside="keep"`` leaves it as measured (provenance ``tracked``); measured on the shared
  Kinect v2 files, the jump between "snapped to L̄" and "as measured" makes the output jitter
  *more* than the raw input. ``outside="fit"`` fits it to ``L̄`` like the others.
- **estimation** ("red", Algorithm 1): a joint without tracked data is put at ``L̄`` from its
  corrected parent along a chosen direction (provenance ``estimated``): a *limb* joint takes its
  parent's corrected bone direction (straightening the chain, the paper's "rest position"); a
  *fixed* joint takes the last output direction of its own bone.
- a joint that cannot be estimated yet (no ``L̄`` after the warm-up, or no direction ever seen)
  passes through as the camera gave it — its inferred guess or NaN — with provenance ``untracked``.

The limb rule. Algorithm 1 literally tests ``CurrentJointParent→ChildCount > 0``, true for every
joint with a parent, so every joint would be a limb. Its evident intent is to tell joints that
continue a chain from the others. The rule here (:func:`limb_joints`): a joint is a *limb* joint
when its parent and its grandparent each have exactly one child, i.e. it continues a chain of at
least two bones, and "take the parent's direction" straightens that chain. For Kinect v2 that
makes WristLeft/Right, AnkleLeft/Right and FootLeft/Right limb joints; every other joint is fixed.
(With the literal reading a knee would continue the hip bone, sideways out of the pelvis.)

Parameters (:class:`CorrectionParams`, defaults as in ``design/method.md`` §2): which frames feed
the average (``feed="tracked"``: both ends ``Tracked``; ``"measured"``: both ends have a
position), the cumulative mean (paper mode), ``warmup`` samples per bone before that bone is
fitted or used for estimates, the ``anchor`` (the corrected parent, or the raw one), and
whether ``Inferred`` joints count as "no tracked data" (``reestimate_inferred``, default yes).

State per body: the running sums and counts of the bone lengths, the last direction of every bone
and the last root position. Arrays are batched: ``(B, J, 3)`` positions for ``B`` bodies.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from .._kernels import OUTSIDE_CODES, correction_kernel
from ..recording import Provenance, State
from ..skeleton import Topology
from ..stage import Backend, Stage, use_compiled

__all__ = ["BoneCorrection", "CorrectionParams", "limb_joints"]

_PROVENANCE_ESTIMATED = int(Provenance.ESTIMATED)
_PROVENANCE_FITTED = int(Provenance.FITTED)
_PROVENANCE_TRACKED = int(Provenance.TRACKED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)
_STATE_TRACKED = int(State.TRACKED)

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class CorrectionParams:
    """Stage-1 settings; see the module docstring. ``band`` is a fraction (0.05 = 5 %)."""

    band: float = 0.05
    feed: Literal["tracked", "measured"] = "tracked"
    warmup: int = 10
    anchor: Literal["corrected", "raw"] = "corrected"
    outside: Literal["clamp", "keep", "fit"] = "clamp"
    reestimate_inferred: bool = True

    def __post_init__(self) -> None:
        if not 0 < self.band < 1:
            raise ValueError(f"band must be a fraction in (0, 1), got {self.band}")
        if self.warmup < 1:
            raise ValueError(f"warmup must be at least 1 sample, got {self.warmup}")
        if self.feed not in ("tracked", "measured"):
            raise ValueError(f"feed must be 'tracked' or 'measured', got {self.feed!r}")
        if self.anchor not in ("corrected", "raw"):
            raise ValueError(f"anchor must be 'corrected' or 'raw', got {self.anchor!r}")
        if self.outside not in ("clamp", "keep", "fit"):
            raise ValueError(f"outside must be 'clamp', 'keep' or 'fit', got {self.outside!r}")


def limb_joints(topology: Topology) -> npt.NDArray[np.bool_]:
    """``(J,)`` bool: joints whose parent and grandparent each have exactly one child."""
    n_children = np.zeros(topology.n_joints, dtype=int)
    for p in topology.parents:
        if p >= 0:
            n_children[p] += 1
    out = np.zeros(topology.n_joints, dtype=bool)
    for j, p in enumerate(topology.parents):
        if p >= 0:
            g = topology.parents[p]
            out[j] = g >= 0 and n_children[p] == 1 and n_children[g] == 1
    return out


class BoneCorrection(Stage):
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
        backend: Backend = "auto",
    ) -> None:
        self.topology = topology
        self.compiled = use_compiled(backend)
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
        if self.compiled:
            return self._step_compiled(positions, states)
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

    def _step_compiled(
        self, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        prm = self.params
        out = np.empty_like(positions)
        prov = np.empty(states.shape, dtype=np.uint8)
        on_est = np.empty(states.shape, dtype=bool)
        correction_kernel(
            np.ascontiguousarray(positions, dtype=np.float64),
            np.ascontiguousarray(states),
            self.order,
            self._par,
            self.limb,
            self.length_sum,
            self.length_count,
            self.last_dir,
            self.last_root,
            prm.band,
            prm.feed == "tracked",
            prm.warmup,
            prm.anchor == "raw",
            OUTSIDE_CODES[prm.outside],
            prm.reestimate_inferred,
            out,
            prov,
            on_est,
        )
        self.on_estimate = on_est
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
