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
- a joint without a parent other than the first root (every marker of a marker set, which has
  no bones) has nothing to be fitted to: it passes through as the camera gave it.
- a joint that cannot be estimated yet (no ``L̄`` after the warm-up, or no direction ever seen)
  passes through as the camera gave it — its inferred guess or NaN — with provenance ``untracked``.

The limb rule. Algorithm 1 literally tests ``CurrentJointParent→ChildCount > 0``, true for every
joint with a parent, so every joint would be a limb. Its evident intent is to tell joints that
continue a chain from the others. The rule here (:func:`limb_joints`): a joint is a *limb* joint
when its parent and its grandparent each have exactly one child, i.e. it continues a chain of at
least two bones, and "take the parent's direction" straightens that chain. For Kinect v2 that
makes WristLeft/Right, AnkleLeft/Right and FootLeft/Right limb joints; every other joint is fixed.
(With the literal reading a knee would continue the hip bone, sideways out of the pelvis.)

Parameters (:class:`CorrectionParams`, defaults as in ``docs/method.md`` §2): which frames feed
the average (``feed="tracked"``: both ends ``Tracked``; ``"measured"``: both ends have a
position), the cumulative mean (paper mode), ``warmup`` samples per bone before that bone is
fitted or used for estimates, the ``anchor`` (the corrected parent, or the raw one), and
whether ``Inferred`` joints count as "no tracked data" (``reestimate_inferred``, default yes).

State per body: the running sums and counts of the bone lengths, the last output vector of every
bone (its direction when an estimate needs it) and the last root position. Arrays are batched:
``(B, J, 3)`` positions for ``B`` bodies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ...errors import MethodError
from ...model.jit import (
    INDEX,
    P_ESTIMATED,
    P_FITTED,
    P_TRACKED,
    P_UNTRACKED,
    S_TRACKED,
    Arr,
    jit_noalloc,
)
from ...model.skeleton import Topology
from ..base import FloatArray, Stage

__all__ = [
    "OUTSIDE_CODES",
    "BoneCorrection",
    "CorrectionParams",
    "correction_kernel",
    "limb_joints",
]

#: ``CorrectionParams.outside`` as the kernel's integer
OUTSIDE_CODES = {"clamp": 0, "keep": 1, "fit": 2}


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
            raise MethodError(f"band must be a fraction in (0, 1), got {self.band}")
        if self.warmup < 1:
            raise MethodError(f"warmup must be at least 1 sample, got {self.warmup}")
        if self.feed not in ("tracked", "measured"):
            raise MethodError(f"feed must be 'tracked' or 'measured', got {self.feed!r}")
        if self.anchor not in ("corrected", "raw"):
            raise MethodError(f"anchor must be 'corrected' or 'raw', got {self.anchor!r}")
        if self.outside not in ("clamp", "keep", "fit"):
            raise MethodError(f"outside must be 'clamp', 'keep' or 'fit', got {self.outside!r}")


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


@jit_noalloc
def _correct_root(b: int, root: int, positions: Arr, states: Arr,
                  last_root: Arr, reestimate: bool, hold: bool, out: Arr, prov: Arr,
                  on_est: Arr) -> None:  # fmt: skip
    """A root as measured; where it is missing, with ``hold`` (the first root) where it was
    last (provenance ``estimated``, ``last_root`` ``(B, 3)``), else as the camera gave it."""
    has_r = not math.isnan(positions[b, root, 0])
    for a in range(3):
        out[b, root, a] = positions[b, root, a] if has_r or not hold else last_root[b, a]
        if hold:
            last_root[b, a] = out[b, root, a]
    meas_r = has_r and (not reestimate or states[b, root] == S_TRACKED)
    if math.isnan(out[b, root, 0]):
        prov[b, root] = P_UNTRACKED
    elif not has_r:
        prov[b, root] = P_ESTIMATED
    else:
        prov[b, root] = P_TRACKED if meas_r else P_UNTRACKED
    on_est[b, root] = False


@jit_noalloc
def _band(length: float, mean: float, band: float, outside: int) -> tuple[bool, float]:
    """A measured bone outside ``band`` of the mean: fitted anyway (``fit``, 2), put at the
    band's nearer edge (``clamp``, 0) or left as measured (``keep``, 1). Returns whether it is
    fitted and the length to fit it to."""
    if outside == 2:
        return True, mean
    lo = (1 - band) * mean
    hi = (1 + band) * mean
    inside = lo <= length <= hi
    if outside == 1:
        return inside, mean
    return True, (mean if inside else min(max(length, lo), hi))


@jit_noalloc
def _estimate_direction(
    b: int, j: int, p: int, parents: Arr, limb: Arr, out: Arr,
    last_dir: Arr,
) -> tuple[float, float, float]:  # fmt: skip
    """Direction of an untracked joint's bone: a limb joint continues its parent's corrected
    bone; a fixed joint keeps its own bone's last direction (``last_dir``: its last output
    vector; NaN: none)."""
    if not limb[j]:
        lx, ly, lz = last_dir[b, j, 0], last_dir[b, j, 1], last_dir[b, j, 2]
        inv = 1.0 / math.sqrt(lx * lx + ly * ly + lz * lz)  # NaN: never seen
        return lx * inv, ly * inv, lz * inv
    g = parents[p]
    bx = out[b, p, 0] - out[b, g, 0]
    by = out[b, p, 1] - out[b, g, 1]
    bz = out[b, p, 2] - out[b, g, 2]
    bl = math.sqrt(bx * bx + by * by + bz * bz)
    if bl > 1e-12:
        inv = 1.0 / bl
        return bx * inv, by * inv, bz * inv
    return math.nan, math.nan, math.nan


@jit_noalloc
def _remember_direction(b: int, j: int, p: int, out: Arr, last_dir: Arr) -> None:
    """The bone's output vector (made a direction only where an estimate needs one: most
    frames need none)."""
    nx = out[b, j, 0] - out[b, p, 0]
    ny = out[b, j, 1] - out[b, p, 1]
    nz = out[b, j, 2] - out[b, p, 2]
    if nx * nx + ny * ny + nz * nz > 1e-24:
        last_dir[b, j, 0], last_dir[b, j, 1], last_dir[b, j, 2] = nx, ny, nz


@jit_noalloc
def correction_kernel(
    positions: Arr, states: Arr, active: Arr, order: Arr, parents: Arr,
    limb: Arr, length_sum: Arr, length_count: Arr, last_dir: Arr,
    last_root: Arr, band: float, feed_tracked: bool, warmup: int, anchor_raw: bool,
    outside: int, reestimate: bool, out: Arr, prov: Arr, on_est: Arr,
) -> None:  # fmt: skip
    """Stage 1 for one frame of ``(B, J)`` joints, parent before child (see the module
    docstring), for the bodies where ``active`` ``(B,)``; updates the length sums, last
    directions and root in place."""
    n_bodies, n_joints = states.shape
    for b in range(n_bodies):
        if not active[b]:
            continue
        _correct_root(b, order[0], positions, states, last_root, reestimate, True, out, prov,
                      on_est)  # fmt: skip
        for k in range(1, n_joints):
            j = order[k]
            p = parents[j]
            if p == j:  # another root (a marker set's markers): no bone, as the camera gave it
                _correct_root(b, j, positions, states, last_root, reestimate, False, out, prov,
                              on_est)  # fmt: skip
                continue
            has_j = not math.isnan(positions[b, j, 0])
            has_p = not math.isnan(positions[b, p, 0])
            tr_j = has_j and states[b, j] == S_TRACKED
            tr_p = has_p and states[b, p] == S_TRACKED
            meas = tr_j if reestimate else has_j
            dx = positions[b, j, 0] - positions[b, p, 0]
            dy = positions[b, j, 1] - positions[b, p, 1]
            dz = positions[b, j, 2] - positions[b, p, 2]
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            count = length_count[b, j]
            ready = count >= warmup
            mean = length_sum[b, j] / count if count > 0 else math.nan
            if (tr_j and tr_p) if feed_tracked else (has_j and has_p):
                length_sum[b, j] += length
                length_count[b, j] += 1.0
            raw_anchor = anchor_raw and has_p
            ax = positions[b, p, 0] if raw_anchor else out[b, p, 0]
            ay = positions[b, p, 1] if raw_anchor else out[b, p, 1]
            az = positions[b, p, 2] if raw_anchor else out[b, p, 2]
            fit, target = False, mean
            if ready and meas and has_p:
                fit, target = _band(length, mean, band, outside)
            est = False
            if fit:  # average fitting: at the target length along the measured direction
                s = target / length if length > 0 else 0.0
                out[b, j, 0], out[b, j, 1], out[b, j, 2] = ax + s * dx, ay + s * dy, az + s * dz
                prov[b, j] = P_FITTED
            elif meas:
                for a in range(3):
                    out[b, j, a] = positions[b, j, a]
                prov[b, j] = P_TRACKED
            else:  # estimation: at the mean length along the chosen direction
                ux, uy, uz = math.nan, math.nan, math.nan
                if ready:
                    ux, uy, uz = _estimate_direction(b, j, p, parents, limb, out, last_dir)
                cx, cy, cz = ax + mean * ux, ay + mean * uy, az + mean * uz
                if ready and not (math.isnan(cx) or math.isnan(cy) or math.isnan(cz)):
                    out[b, j, 0], out[b, j, 1], out[b, j, 2] = cx, cy, cz
                    prov[b, j] = P_ESTIMATED
                    est = True
                else:  # not yet estimable: the camera's guess (or NaN) passes through
                    for a in range(3):
                        out[b, j, a] = positions[b, j, a]
                    prov[b, j] = P_UNTRACKED
            relative = (fit or est) and not raw_anchor
            on_est[b, j] = est or (relative and on_est[b, p])
            if fit or meas or est:
                _remember_direction(b, j, p, out, last_dir)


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
        self.limb = limb_joints(topology)
        # Unsigned, as kernels read index tables (INDEX); a root points at itself.
        self.parents = topology.own_parents().astype(INDEX)
        self.order = np.asarray(topology.order(), dtype=INDEX)
        super().__init__(topology.n_joints, batch)
        self.on_estimate = np.zeros((batch, topology.n_joints), dtype=bool)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64]]:
        j = self.topology.n_joints
        return {
            "length_sum": np.zeros((batch, j)),  # per joint: the bone ending at it
            "length_count": np.zeros((batch, j)),
            "last_dir": np.full((batch, j, 3), np.nan),  # each bone's last output vector
            "last_root": np.full((batch, 3), np.nan),
        }

    @property
    def mean_length(self) -> FloatArray:
        """``(B, J)`` average length (m) of the bone ending at each joint; NaN before any sample."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.length_count > 0, self.length_sum / self.length_count, np.nan)

    def kernel_args(self) -> tuple[Any, ...]:
        """The topology, state and settings in the order :func:`correction_kernel` takes them
        after ``positions, states, active`` (the ``paper`` method calls the kernels in one
        go)."""
        prm = self.params
        return (
            self.order, self.parents, self.limb, self.length_sum, self.length_count,
            self.last_dir, self.last_root, prm.band, prm.feed == "tracked", prm.warmup,
            prm.anchor == "raw", OUTSIDE_CODES[prm.outside], prm.reestimate_inferred,
        )  # fmt: skip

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
        out = np.empty_like(positions, dtype=np.float64)
        prov = np.empty(states.shape, dtype=np.uint8)
        on_est = np.empty(states.shape, dtype=bool)
        correction_kernel(  # type: ignore[call-arg]
            np.ascontiguousarray(positions, dtype=np.float64), np.ascontiguousarray(states),
            self.everyone, *self.kernel_args(), out, prov, on_est,
        )  # fmt: skip
        self.on_estimate = on_est
        self.last_out = out
        return out, prov
