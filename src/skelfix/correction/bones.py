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

from ..recording import Provenance, State
from ..skeleton import Topology
from ..stage import Stage, finite_points

__all__ = ["BoneCorrection", "CorrectionParams", "limb_joints"]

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


def _unit(v: FloatArray) -> FloatArray:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 1e-12, v / n, np.nan)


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
        self, topology: Topology, params: CorrectionParams | None = None, batch: int = 1
    ) -> None:
        self.topology = topology
        self.params = params or CorrectionParams()
        j = topology.n_joints
        parents = topology.parent_array()
        self._parents = parents
        self._root = topology.root
        # Levels: joints grouped by depth, parents first.
        depth = np.zeros(j, dtype=int)
        for k in topology.order():
            if parents[k] >= 0:
                depth[k] = depth[parents[k]] + 1
        self._levels = [np.flatnonzero(depth == d) for d in range(1, depth.max() + 1)]
        self._limb = limb_joints(topology)
        self._grand = np.where(parents >= 0, parents[np.maximum(parents, 0)], -1)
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
        par = self._parents
        root = self._root
        has = finite_points(positions)
        tracked = (states == State.TRACKED) & has
        meas = tracked if prm.reestimate_inferred else has
        safe_par = np.maximum(par, 0)
        # Measured bone vectors and lengths (bone k ends at joint k; the root has none).
        d = positions - positions[:, safe_par]
        length = np.sqrt(np.einsum("bji,bji->bj", d, d))
        both = (
            (tracked & tracked[:, safe_par]) if prm.feed == "tracked" else (has & has[:, safe_par])
        )
        both[:, root] = False
        # The check uses the average so far; this frame's length joins it afterwards.
        ready = self.length_count >= prm.warmup
        mean = self.mean_length
        self.length_sum += np.where(both, length, 0.0)
        self.length_count += both
        with np.errstate(invalid="ignore"):
            inside = np.abs(length - mean) <= prm.band * mean
        fit = ready & meas & has[:, safe_par]
        fit[:, root] = False
        target = mean
        if prm.outside == "keep":
            fit &= inside
        elif prm.outside == "clamp":
            target = np.clip(length, (1 - prm.band) * mean, (1 + prm.band) * mean)
            target = np.where(inside, mean, target)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = d / length[..., None]

        out = np.full_like(positions, np.nan)
        prov = np.full(states.shape, Provenance.UNTRACKED, dtype=np.uint8)
        on_estimate = np.zeros(states.shape, dtype=bool)
        # Root: as measured; when missing, its last position.
        r = positions[:, root]
        r_has = has[:, root]
        out[:, root] = np.where(r_has[:, None], r, self.last_root)
        prov[:, root] = np.where(
            meas[:, root],
            Provenance.TRACKED,
            np.where(r_has, Provenance.UNTRACKED, Provenance.ESTIMATED),
        )
        prov[:, root] = np.where(np.isfinite(out[:, root, 0]), prov[:, root], Provenance.UNTRACKED)
        self.last_root = out[:, root].copy()
        for js in self._levels:
            ps = par[js]
            anchor = out[:, ps]
            if prm.anchor == "raw":
                raw_p = positions[:, ps]
                anchor = np.where(np.isfinite(raw_p), raw_p, anchor)
            fit_j = fit[:, js]
            keep_j = meas[:, js] & ~fit_j
            m_j = mean[:, js]
            # Direction for estimates: limb joints continue the parent's corrected bone.
            limb_dir = _unit(out[:, ps] - out[:, np.maximum(self._grand[js], 0)])
            est_dir = np.where(self._limb[js][None, :, None], limb_dir, self.last_dir[:, js])
            can_est = ~meas[:, js] & ready[:, js] & finite_points(est_dir) & finite_points(anchor)
            fitted = anchor + target[:, js, None] * u[:, js]
            estimated = anchor + m_j[..., None] * est_dir
            res = np.where(fit_j[..., None], fitted, positions[:, js])
            res = np.where(can_est[..., None], estimated, res)
            out[:, js] = res
            prov[:, js] = np.select(
                [fit_j, keep_j, can_est],
                [Provenance.FITTED, Provenance.TRACKED, Provenance.ESTIMATED],
                Provenance.UNTRACKED,
            )
            on_estimate[:, js] = can_est | (fit_j & on_estimate[:, ps])
            new_dir = _unit(res - out[:, ps])
            ok = (fit_j | keep_j | can_est) & finite_points(new_dir)
            self.last_dir[:, js] = np.where(ok[..., None], new_dir, self.last_dir[:, js])
        self.last_out = out
        self.on_estimate = on_estimate
        return out, prov
