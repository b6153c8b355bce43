"""Numpy reference of the ``skelfix`` tracker.

The vectorised code that was once the definition, kept in tests only to check the compiled
kernels against an independent formulation and to make the golden files
(``tests/golden/make.py``). Not part of the package.
"""

from __future__ import annotations

import warnings

import numpy as np
import numpy.typing as npt

from skelfix.methods.base import FloatArray, Stage, finite_points
from skelfix.methods.skelfix import SkelfixParams, limits
from skelfix.methods.skelfix.stage import _ik_children, _swap_groups
from skelfix.model.anthropometry import kinect_v2_bone_ratios
from skelfix.model.recording import Provenance, State
from skelfix.model.skeleton import KINECT_V2, Topology

__all__ = ["ReferenceTracker"]

_TRACKED = int(State.TRACKED)
_INFERRED = int(State.INFERRED)


def _levels(topology: Topology) -> list[npt.NDArray[np.intp]]:
    """Non-root joints grouped by depth (every parent in an earlier group)."""
    depth = np.zeros(topology.n_joints, dtype=int)
    for j in topology.order():
        p = topology.parents[j]
        depth[j] = 0 if p < 0 else depth[p] + 1
    return [np.flatnonzero(depth == d) for d in range(1, int(depth.max()) + 1)]


def _unit(v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vectors along ``v`` ``(..., 3)`` (zero stays zero) and their lengths ``(...)``."""
    n = np.sqrt(np.einsum("...i,...i->...", v, v))
    return v / np.where(n > 1e-9, n, 1.0)[..., None], n


def _circle(
    d: FloatArray, l1: FloatArray, l2: FloatArray
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
    """Two-bone IK in the chain's plane: along the parent–child line, away from it, in reach."""
    h = (d * d + l1 * l1 - l2 * l2) / np.maximum(2 * d, 1e-9)
    reach = d <= l1 + l2
    h = np.where(reach, np.clip(h, -l1, l1), l1)
    return h, np.sqrt(np.maximum(l1 * l1 - h * h, 0.0)), reach


class ReferenceTracker(Stage):
    """The ``skelfix`` method for ``batch`` bodies of ``topology`` (see the module docstring)."""

    STATE = (
        "b", "v", "p00", "p01", "p11", "alive", "t_last", "t_root", "t_seen", "t_found",
        "len_sum", "len_n", "t_learn", "r_var", "innov", "swap_run", "pole", "ik_res",
    )  # fmt: skip
    predicts = True
    b: FloatArray
    v: FloatArray
    p00: FloatArray
    p01: FloatArray
    p11: FloatArray
    alive: npt.NDArray[np.bool_]
    t_last: FloatArray
    t_root: FloatArray
    t_seen: FloatArray
    t_found: FloatArray
    len_sum: FloatArray
    len_n: FloatArray
    t_learn: FloatArray
    r_var: FloatArray
    innov: FloatArray
    pole: FloatArray
    ik_res: FloatArray
    fit_res: FloatArray
    fit_w: FloatArray
    swap_run: FloatArray

    def __init__(
        self,
        topology: Topology,
        params: SkelfixParams | None = None,
        batch: int = 1,
    ) -> None:
        if not topology.has_bones:
            raise ValueError(
                f"method skelfix needs a skeleton with bones; {topology.name} has none"
            )
        self.topology = topology
        self.params = params or SkelfixParams()
        self.parents = topology.parent_array()
        self.root = topology.root
        self.levels = _levels(topology)
        self.mirror = np.asarray(topology.mirror(), dtype=np.intp)
        # The length prior: the performer model's adult proportions, over height (Kinect v2).
        if topology is KINECT_V2:
            self.prior = kinect_v2_bone_ratios()
            names = ("SpineMid", "SpineShoulder", "Neck", "Head", "ShoulderLeft",
                     "ShoulderRight", "HipLeft", "HipRight")  # fmt: skip
            self.trunk = np.asarray([topology.index(n) for n in names], dtype=np.intp)
            feet = ("FootLeft", "AnkleLeft", "FootRight", "AnkleRight")
            self.feet = np.asarray([topology.index(n) for n in feet], dtype=np.intp)
            hips = ("SpineBase", "SpineShoulder", "HipLeft", "HipRight", "KneeLeft", "KneeRight")
            self.hips: dict[str, int] | None = {n: topology.index(n) for n in hips}
        else:
            self.hips = None
            self.feet = np.zeros(0, dtype=np.intp)
            self.prior = np.full(topology.n_joints, np.nan)
            self.trunk = np.zeros(0, dtype=np.intp)
        self.groups = _swap_groups(topology) if self.params.swap_repair else []
        self.children_of_root = np.asarray(topology.children(self.root), dtype=np.intp)
        self.ik_child = _ik_children(topology)
        self.non_root = np.flatnonzero(self.parents >= 0)
        # Each joint's subtree (itself and every joint below it), for the tree fit.
        below: list[list[int]] = [[j] for j in range(topology.n_joints)]
        for level in reversed(self.levels):
            for j in level:
                below[self.parents[j]] += below[j]
        self.subtree = [np.asarray(s, dtype=np.intp) for s in below]
        # The trunk's axis (bones carrying more than half the joints) keeps its direction.
        self.turns = [a for level in self.levels for a in level
                      if 2 * len(below[a]) <= topology.n_joints]  # fmt: skip
        self.fixed: FloatArray | None = None
        self.last_var = np.full((batch, topology.n_joints), np.nan)
        #: the joints whose measurement the last step exchanged with its mirror twin
        self.last_swapped: npt.NDArray[np.bool_] = np.zeros((batch, topology.n_joints), dtype=bool)
        super().__init__(topology.n_joints, batch)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64 | np.bool_]]:
        j = self.n_joints
        return {
            "b": np.full((batch, j, 3), np.nan),
            "v": np.zeros((batch, j, 3)),
            "p00": np.zeros((batch, j)),
            "p01": np.zeros((batch, j)),
            "p11": np.zeros((batch, j)),
            "alive": np.zeros((batch, j), dtype=bool),
            "t_last": np.full(batch, np.nan),
            "t_root": np.full(batch, np.nan),  # last time the root had a measurement
            "t_seen": np.full((batch, j), np.nan),  # last time each joint was tracked
            "t_found": np.full((batch, j), np.nan),  # last time one was tracked after a gap
            "len_sum": np.zeros((batch, j)),
            "len_n": np.zeros((batch, j)),
            "t_learn": np.zeros(batch),
            "pole": np.full((batch, j, 3), np.nan),
            "ik_res": np.full((batch, j, 5), np.nan),
            "r_var": np.full((batch, j), self.params.noise_tracked**2),
            "innov": np.full((batch, j, 3), np.nan),
            "swap_run": np.zeros((batch, len(self.groups))),
            "fit_res": np.zeros((batch, j, 3)),
            "fit_w": np.zeros((batch, j)),
        }

    # -- pieces ------------------------------------------------------------------------------

    def fix_lengths(self, lengths: FloatArray) -> None:
        """Use these bone lengths ``(B, J)`` m from now on instead of estimating them."""
        self.fixed = np.array(lengths, dtype=np.float64)

    def lengths(self) -> FloatArray:
        """Current bone-length estimate ``(B, J)`` m (NaN where no sample yet; root NaN)."""
        if self.fixed is not None:
            return self.fixed
        s, n = self.len_sum, self.len_n
        # The population prior's scale: the body's height from every measured bone's samples,
        # each counted by its samples (sum of lengths over sum of count times ratio).
        prior = self.prior
        got = (n > 0) & np.isfinite(prior)
        h_num = np.where(got, self.len_sum, 0.0).sum(axis=1)
        h_den = np.where(got, n * np.nan_to_num(prior), 0.0).sum(axis=1)
        height = np.where(h_den > 0, h_num / np.where(h_den > 0, h_den, 1.0), 1.70)
        if self.params.symmetric_lengths:
            s2, n2 = s[:, self.mirror], n[:, self.mirror]
            tol = self.params.symmetric_tolerance
            apart = np.zeros(s.shape, dtype=bool)
            if tol > 0:
                # Pooled only while the two sides agree (a camera sees one side unlike the other).
                both = (n > 0) & (n2 > 0)
                m1 = s / np.where(both, n, 1.0)
                m2 = s2 / np.where(both, n2, 1.0)
                var = 2 * self.params.noise_tracked**2
                se = np.sqrt(var * (1 / np.where(both, n, 1.0) + 1 / np.where(both, n2, 1.0)))
                apart = both & (np.abs(m1 - m2) > tol * 0.5 * (m1 + m2) + 3 * se)
            s, n = np.where(apart, s, s + s2), np.where(apart, n, n + n2)
            mid = self.mirror == np.arange(self.n_joints)
            s[:, mid] /= 2
            n[:, mid] /= 2
        w = self.params.length_prior
        if w > 0:
            spread = self.params.length_spread
            guess = prior * height[:, None]
            if spread > 0:
                # The samples' mean by its precision (the camera's fixed misplacement plus the
                # noise over the count), the prior by its spread among people.
                bias = self.params.length_bias_m**2
                var = 2 * self.params.noise_tracked**2
                with np.errstate(invalid="ignore", divide="ignore"):
                    w_data = np.where(n > 0, 1.0 / (bias + var / np.where(n > 0, n, 1.0)), 0.0)
                    w_prior = self.params.length_prior / (spread * guess) ** 2
                    mean = np.where(n > 0, s / np.where(n > 0, n, 1.0), 0.0)
                    with_prior = (mean * w_data + guess * w_prior) / (w_data + w_prior)
            else:
                with_prior = (s + w * guess) / (n + w)
            return np.where(np.isfinite(prior), with_prior,
                            np.where(n > 0, s / np.maximum(n, 1e-12), np.nan))  # fmt: skip
        return np.where(n > 0, s / np.maximum(n, 1e-12), np.nan)

    def _gliding(self, t: FloatArray, dt: FloatArray) -> npt.NDArray[np.bool_]:
        """``(B, J)``: found again this frame (last tracked over 1.5 frames ago) or within
        ``found_again_s`` of it; NaN times (never tracked, never found again) are not."""
        since_seen = t[:, None] - self.t_seen
        since_found = t[:, None] - self.t_found
        return (since_seen > 1.5 * dt[:, None]) | (since_found <= self.params.found_again_s)

    def _sample_lengths(
        self,
        z: FloatArray,
        tracked: npt.NDArray[np.bool_],
        b_pred: FloatArray,
        t: FloatArray,
        dt: FloatArray,
    ) -> None:
        """Add this frame's bone-length samples (both ends tracked) to the estimates; after
        ``length_learn_s`` of learning only to bones short of the warm-up."""
        p = self.params
        late = (
            (self.t_learn >= p.length_learn_s) if p.length_learn_s > 0 else np.zeros_like(dt, bool)
        )
        self.t_learn = self.t_learn + dt
        kids = self.non_root
        par = self.parents[kids]
        both = tracked[:, kids] & tracked[:, par]
        raw = z[:, kids] - z[:, par]
        # On the predicted direction: noise across the bone does not lengthen it.
        u_pred, _ = _unit(b_pred[:, kids])
        alive = self.alive[:, kids]
        along, full = np.sum(raw * u_pred, axis=-1), np.linalg.norm(raw, axis=-1)
        # Projected only while the measured bone lies near the predicted direction: 12 σ, 6 σ
        # where an end glides after being found again (its prediction lags).
        glide = self._gliding(t, dt)
        glide = glide[:, kids] | glide[:, par]
        across_max = np.where(glide, 6.0, 12.0) * np.sqrt(2) * p.noise_tracked
        near = full**2 - along**2 <= across_max**2
        # Not near and gliding: as measured, less the lengthening by its noise across the bone.
        measured = np.sqrt(np.maximum(full**2 - 4 * p.noise_tracked**2, 0.25 * full**2))
        sample = np.where(alive & near, along, np.where(glide, measured, full))
        n = self.len_n[:, kids]
        w = p.length_warmup
        mean = self.len_sum[:, kids] / np.maximum(n, 1)
        gate = np.maximum(p.length_gate * mean, p.length_gate_sigma * np.sqrt(2) * p.noise_tracked)
        gated = (n >= w) & (np.abs(sample - mean) > gate)
        take = both & ~gated & (sample > 0)
        if p.length_samples:
            take &= n < p.length_samples
        take &= ~late[:, None] | (n < w)
        self.len_sum[:, kids] += np.where(take, sample, 0.0)
        self.len_n[:, kids] += take

    def _predicted(self, dt: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Predicted bone vectors/root ``(B, J, 3)`` after ``dt`` ``(B,)`` s, and their tree."""
        b = self.b + self.v * dt[:, None, None]
        return b, self.tree(b, self.lengths())

    def tree(self, b: FloatArray, lengths: FloatArray) -> FloatArray:
        """Joint positions from the root and the bone vectors (put on their lengths)."""
        if self.params.constrain:
            u, _ = _unit(b)
            b = np.where(np.isfinite(lengths)[..., None], u * lengths[..., None], b)
        out = np.full_like(b, np.nan)
        out[:, self.root] = b[:, self.root]
        for idx in self.levels:
            out[:, idx] = out[:, self.parents[idx]] + b[:, idx]
        return out

    def _repair_swaps(
        self, z: FloatArray, states: npt.NDArray[np.int8], pred: FloatArray
    ) -> npt.NDArray[np.bool_]:
        """Exchange back left/right limbs that fit the prediction better swapped (in place)."""
        swapped = np.zeros(states.shape, dtype=bool)
        p = self.params
        costs = []
        for pairs in self.groups:
            lft, rgt = pairs[:, 0], pairs[:, 1]
            zl, zr, pl, pr = z[:, lft], z[:, rgt], pred[:, lft], pred[:, rgt]
            ok = finite_points(zl) & finite_points(zr) & finite_points(pl) & finite_points(pr)

            def cost(a: FloatArray, c: FloatArray, ok: npt.NDArray[np.bool_] = ok) -> FloatArray:
                d = np.where(ok[..., None], a - c, 0.0)
                return np.asarray(np.sum(d * d, axis=(1, 2)))

            costs.append((cost(zl, pl) + cost(zr, pr), cost(zl, pr) + cost(zr, pl), ok.sum(axis=1)))
        # A limb is exchanged back when it fits the prediction clearly better swapped, or a
        # little better while the whole body does (the camera tends to swap every limb at once).
        side_on = self._side_on(pred)
        # Where each tracked foot points says which way each group's own line (hips,
        # shoulders) should face: mirrored when every group's faces away from both feet,
        # believed when it faces along both.
        lo, hi = self._feet_reach(z, states)
        on = p.swap_feet_m > 0
        with np.errstate(invalid="ignore"):
            mirrored = on & np.all(hi < -p.swap_feet_m, axis=1) & (hi.shape[1] > 0)
            upright = on & (lo > p.swap_feet_m)
        keep_all = sum(c[0] for c in costs)
        swap_all = sum(c[1] for c in costs)
        body = swap_all < p.swap_ratio * keep_all
        for g, (pairs, (keep, swap, n_ok)) in enumerate(zip(self.groups, costs, strict=True)):
            lft, rgt = pairs[:, 0], pairs[:, 1]
            by_prediction = (
                (n_ok > 0)
                & ((swap < p.swap_ratio * keep) | (body & (swap < keep)))
                & (keep > n_ok * 0.05**2)
                & (self.swap_run[:, g] < 0.9)  # not locked: under 90 % of recent frames
            )
            do = mirrored | (side_on & ~upright[:, g] & by_prediction)
            # The share of recent frames exchanged, averaged over about swap_max_frames (none
            # while the body faces the camera).
            ema = self.swap_run[:, g] + (do - self.swap_run[:, g]) / p.swap_max_frames
            self.swap_run[:, g] = np.where(side_on, ema, 0.0)
            if not do.any():
                continue
            rows = np.flatnonzero(do)
            both = np.concatenate([lft, rgt])
            other = np.concatenate([rgt, lft])
            z[np.ix_(rows, both)] = z[np.ix_(rows, other)]
            states[np.ix_(rows, both)] = states[np.ix_(rows, other)]
            swapped[np.ix_(rows, both)] = True
        return swapped

    def _feet_reach(self, z: FloatArray, states: npt.NDArray[np.int8]) -> FloatArray:
        """``(2, B, groups)``: the least and the most that a tracked foot's ankle-to-foot step
        goes the way each group's first pair's left-right line faces; NaN unless both feet
        are tracked."""
        n = z.shape[0]
        if self.feet.size == 0 or not self.groups:
            return np.full((2, n, len(self.groups)), np.nan)
        foot, ankle = self.feet[0::2], self.feet[1::2]
        ok = finite_points(z[:, foot]) & finite_points(z[:, ankle])
        ok &= (states[:, foot] == State.TRACKED) & (states[:, ankle] == State.TRACKED)
        step = np.where(ok.all(axis=1)[:, None, None], z[:, foot] - z[:, ankle], np.nan)
        out = np.full((2, n, len(self.groups)), np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            for g, pairs in enumerate(self.groups):
                lat = z[:, pairs[0, 0]] - z[:, pairs[0, 1]]
                face = np.stack([-lat[:, 2], lat[:, 0]], axis=-1)
                face = face / np.sqrt((face**2).sum(-1))[:, None]
                per_foot = (step[..., [0, 2]] * face[:, None]).sum(-1)  # (B, feet)
                out[0, :, g], out[1, :, g] = per_foot.min(axis=1), per_foot.max(axis=1)
        return out

    def _side_on(self, pred: FloatArray) -> npt.NDArray[np.bool_]:
        """``(B,)``: the predicted body turned beyond ``swap_facing_deg`` from the camera (the
        cosines of its hips' and its shoulders' facing to the camera, averaged; one where only
        one line is predicted); true where that cannot be told."""
        n = pred.shape[0]
        limit = self.params.swap_facing_deg
        if self.trunk.size < 8 or limit >= 90:
            return np.ones(n, dtype=bool)
        cam = -pred[:, self.root][:, [0, 2]]
        cosines = []
        for a, c in (self.trunk[[6, 7]], self.trunk[[4, 5]]):  # hips, shoulders
            lat = pred[:, a] - pred[:, c]
            face = np.stack([-lat[:, 2], lat[:, 0]], axis=-1)  # (x, z) of left-right × up
            den = np.sqrt((face**2).sum(-1) * (cam**2).sum(-1))
            with np.errstate(invalid="ignore", divide="ignore"):
                cos = (face * cam).sum(-1) / den
            cosines.append(np.where(den > 0, cos, np.nan))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # neither line: NaN, "unknown"
            cos = np.nanmean(np.stack(cosines), axis=0)
        known = np.isfinite(cos)
        return np.asarray(~known | (cos < np.cos(np.radians(limit))), dtype=bool)

    def _kalman(
        self,
        idx: npt.NDArray[np.intp],
        dt: FloatArray,
        z: FloatArray,
        r: FloatArray,
        q: float,
        adapt: npt.NDArray[np.bool_] | None = None,
        robust: float | FloatArray = 0.0,
        offset: FloatArray | None = None,
        q_share: float | FloatArray = 1.0,
        pull: float | FloatArray = 1.0,
    ) -> None:
        """Predict joints ``idx`` by ``dt`` and update with ``z`` ``(B, k, 3)`` of variance ``r``;
        the process noise (base and speed-driven) times ``q_share``; where ``pull`` < 1 the
        measurement's variance is at least the prediction's times (1 - pull) / pull.

        ``r`` NaN = no measurement: then the velocity decays (``coast_tau_s``). Where ``adapt``
        is true the innovation updates the joint's measurement-noise estimate.
        """
        has = np.isfinite(r) & finite_points(z)
        d = dt[:, None]
        b, v = self.b[:, idx], self.v[:, idx]
        p00, p01, p11 = self.p00[:, idx], self.p01[:, idx], self.p11[:, idx]
        alive = self.alive[:, idx]
        decay = np.where(has, 1.0, np.exp(-d / self.params.coast_tau_s))
        # Process noise grows with speed: still joints are smoothed hard, moving ones followed.
        q = (q + self.params.speed_gain * np.sum(v * v, axis=-1)) * q_share
        b = b + v * d[..., None]
        v = v * decay[..., None]
        p00 = p00 + d * (2 * p01 + d * p11) + q * d**3 / 3
        p01 = (p01 + d * p11 + q * d**2 / 2) * decay
        p11 = (p11 + q * d) * decay**2
        rr = np.where(has, r, 1.0)
        upd = has & alive
        pl = np.broadcast_to(pull, has.shape)
        # Found again: the update goes at most `pull` of the way from prediction to measurement.
        rr = np.where(upd & (pl < 1), np.maximum(rr, p00 * (1 - pl) / pl), rr)
        innov = np.where(upd[..., None], z - b, 0.0)
        if adapt is not None:
            # Innovation spread per axis minus the prediction's share: the joint's noise.
            est = np.sum(innov * innov, axis=-1) / 3 - p00
            floor = (0.5 * self.params.noise_tracked) ** 2
            ceil = (8 * self.params.noise_tracked) ** 2
            rv = self.r_var[:, idx]
            use = upd & adapt & (est < ceil)
            rv = np.where(use, rv + self.params.adapt_rate * (np.clip(est, floor, ceil) - rv), rv)
            self.r_var[:, idx] = rv
        sig = self.params.maneuver_sigmas
        if sig > 0:  # accelerating: two innovations beyond sig σ, the same way
            last = self.innov[:, idx]
            now, before = np.sum(innov * innov, axis=-1), np.sum(last * last, axis=-1)
            far = sig * sig * 3 * (p00 + rr)
            with np.errstate(invalid="ignore"):
                same = np.sum(innov * last, axis=-1) > 0.5 * np.sqrt(now * before)
                fire = upd & (now > far) & (before > far) & same
            g = np.where(fire, self.params.maneuver_gain, 1.0)
            p00, p11 = p00 * g, p11 * g  # the variances; the covariance p01 as it was
        self.innov[:, idx] = np.where(upd[..., None], innov, np.nan)
        s = p00 + rr
        k = np.broadcast_to(robust, has.shape)
        if np.any(k > 0):  # Huber: an innovation beyond k σ pulls as one of k σ
            # A bone's innovation as measured (its anchor's miss of the parent's measurement
            # added back): a body moving at once, its root behind, is not a jump.
            off = innov + (0.0 if offset is None else offset)
            dist = np.sqrt(np.sum(off * off, axis=-1) / (3 * s))
            s = np.where(upd & (k > 0) & (dist > k), s * dist / np.where(k > 0, k, 1.0), s)
        k0 = np.where(upd, p00 / s, 0.0)
        k1 = np.where(upd, p01 / s, 0.0)
        b = b + k0[..., None] * innov
        v = v + k1[..., None] * innov
        p11 = p11 - k1 * p01
        p01 = (1 - k0) * p01
        p00 = (1 - k0) * p00
        start = has & ~alive
        s3 = start[..., None]
        b = np.where(s3, z, b)
        v = np.where(s3, 0.0, v)
        p00 = np.where(start, rr, p00)
        p01 = np.where(start, 0.0, p01)
        p11 = np.where(start, self.params.init_speed_m_s**2, p11)
        self.b[:, idx], self.v[:, idx] = b, v
        self.p00[:, idx], self.p01[:, idx], self.p11[:, idx] = p00, p01, p11
        self.alive[:, idx] = alive | start

    # -- the frame ---------------------------------------------------------------------------

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        p = self.params
        t = np.asarray(t, dtype=np.float64)
        z = np.array(positions, dtype=np.float64)
        z[~finite_points(z)] = np.nan  # inf or a partial point: missing, as NaN is
        st = np.array(states, dtype=np.int8)
        dt = np.where(np.isfinite(self.t_last), t - self.t_last, 0.0)
        dt = np.maximum(dt, 0.0)
        # The predicted bones (filters untouched until their joint's turn below) and tree.
        b_pred, pred = self._predicted(dt)
        swapped = self._repair_swaps(z, st, pred)
        seen = finite_points(z)
        tracked = seen & (st == _TRACKED)
        inferred = seen & (st == _INFERRED) & p.use_inferred
        # Known from guesses alone: it and every joint below it never tracked since the body
        # appeared (never_tracked_q).
        never = np.isnan(self.t_seen) & ~tracked
        guessed = np.stack([never[:, s].all(axis=1) for s in self.subtree], axis=1)
        if self.fixed is None:
            self._sample_lengths(z, tracked, b_pred, t, dt)
        lengths = self.lengths()
        out = np.full_like(z, np.nan)
        prov = np.full(st.shape, int(Provenance.UNTRACKED), dtype=np.uint8)
        # Root: measured, or from tracked children minus their predicted bones.
        r0 = self.root
        kids = self.children_of_root
        zr = z[:, r0].copy()
        sig_r = np.where(tracked[:, r0], p.noise_tracked, np.where(inferred[:, r0], 0.03, np.nan))
        whole = np.zeros(sig_r.shape, dtype=bool)
        if p.whole_body_root and self.trunk.size:
            # Every tracked trunk joint places the root too: its position minus its predicted
            # offset from the root, weighted as σ = 2 noise_tracked.
            tk = self.trunk
            ok = tracked[:, tk] & self.alive[:, tk] & finite_points(pred[:, tk])
            est = z[:, tk] - (pred[:, tk] - pred[:, r0][:, None])
            w_root = np.where(np.isfinite(sig_r), 1.0 / np.where(np.isfinite(sig_r), sig_r, 1) ** 2,
                              0.0)  # fmt: skip
            w_one = 1.0 / (2 * p.noise_tracked) ** 2
            num = w_root[:, None] * np.nan_to_num(zr) + w_one * np.where(
                ok[..., None], est, 0.0
            ).sum(axis=1)
            den = w_root + w_one * ok.sum(axis=1)
            whole = self.alive[:, r0] & finite_points(pred[:, r0]) & (den > 0)
            safe = np.where(den > 0, den, 1.0)
            zr = np.where(whole[:, None], num / safe[:, None], zr)
            sig_r = np.where(whole, np.sqrt(1.0 / safe), sig_r)
        if kids.size:
            guess = z[:, kids] - b_pred[:, kids]
            ok = tracked[:, kids] & self.alive[:, kids]
            n_ok = ok.sum(axis=1)
            mean_guess = (
                np.where(ok[..., None], guess, 0.0).sum(axis=1) / np.maximum(n_ok, 1)[:, None]
            )
            use = ~whole & ~np.isfinite(sig_r) & (n_ok > 0) & self.alive[:, r0]
            # An inferred root: its guess and the children's estimate, by inverse variance.
            fuse = (~whole & p.fuse_inferred_root & inferred[:, r0] & ~tracked[:, r0]
                    & (n_ok > 0) & self.alive[:, r0])  # fmt: skip
            w_g = 1.0 / np.where(fuse, sig_r, 1.0) ** 2
            w_k = 1.0 / (2 * p.noise_tracked) ** 2
            blend = (np.nan_to_num(zr) * w_g[:, None] + mean_guess * w_k) / (w_g + w_k)[:, None]
            zr = np.where(use[:, None], mean_guess, np.where(fuse[:, None], blend, zr))
            sig_r = np.where(use, 2 * p.noise_tracked,
                             np.where(fuse, np.sqrt(1.0 / (w_g + w_k)), sig_r))  # fmt: skip
        # A root neither measured nor alive (a camera that never shows the pelvis) starts below
        # a tracked child, along the line from that child's first tracked child, at its bone's
        # length: the first such child and grandchild in index order.
        for bi in np.flatnonzero(~np.isfinite(sig_r) & ~self.alive[:, r0]):
            found = False
            for c in kids:
                if found or not tracked[bi, c] or not np.isfinite(lengths[bi, c]):
                    continue
                for g in np.flatnonzero((self.parents == c) & tracked[bi]):
                    d = z[bi, c] - z[bi, g]
                    n = float(np.linalg.norm(d))
                    if g != c and n > 0:
                        zr[bi] = z[bi, c] + d / n * lengths[bi, c]
                        sig_r[bi] = 2 * p.noise_tracked
                        found = True
                        break
        root_idx = np.array([r0])
        var = np.asarray(sig_r**2, dtype=np.float64)[:, None]
        self._kalman(root_idx, dt, zr[:, None], var, p.accel_psd_root)
        self.t_root = np.where(np.isfinite(sig_r), t, self.t_root)
        lost = ~(t - self.t_root <= p.max_root_coast_s)
        self.alive[lost, r0] = False
        out[:, r0] = np.where(self.alive[:, r0, None], self.b[:, r0], np.nan)
        prov[:, r0] = np.where(
            np.isfinite(out[:, r0, 0]),
            np.where(tracked[:, r0], int(Provenance.TRACKED), int(Provenance.ESTIMATED)),
            int(Provenance.UNTRACKED),
        )
        if p.use_ik:
            self._remember_poles(self.non_root, z, tracked, lengths, dt)
        for idx in self.levels:
            par = self.parents[idx]
            anchor = out[:, par]
            meas = z[:, idx] - anchor
            tr = tracked[:, idx]
            length = lengths[:, idx]
            # Measurements: tracked as they are, inferred as a direction at the bone's length.
            u_meas, _ = _unit(meas)
            inf = inferred[:, idx] & np.isfinite(length)
            if p.inferred_gate_deg < 180:
                # A guess pointing far from where the filter expects the bone is not believed,
                # while the joint was tracked lately (never tracked: no track to protect).
                u_pred, _ = _unit(b_pred[:, idx])
                cos = np.sum(u_meas * u_pred, axis=-1)
                recent = t[:, None] - self.t_seen[:, idx] <= p.inferred_gate_s
                inf &= ~((cos < np.cos(np.radians(p.inferred_gate_deg))) & recent)
            guess = u_meas * length[..., None]
            # No length yet (a joint first seen as inferred): the camera's guess as it is.
            first = inferred[:, idx] & ~np.isfinite(length)
            guess = np.where(first[..., None], meas, guess)
            inf |= first
            zb = np.where(tr[..., None], meas, np.where(inf[..., None], guess, np.nan))
            r_tr = self.r_var[:, idx] if p.adapt_noise else np.full(tr.shape, p.noise_tracked**2)
            # An inferred guess grows stale: its σ grows with the time since last tracked.
            unseen = t - self.t_seen[:, idx]
            grow = 1 + (np.where(np.isfinite(unseen), unseen, 0.0) / p.inferred_decay_s
                        if p.inferred_decay_s > 0 else 0.0)  # fmt: skip
            r_inf = np.where(first, p.noise_inferred**2, (p.noise_inferred * grow) ** 2)
            # A joint tracked again after a gap: at most found_again_pull of the way (_kalman)
            # that frame, the limit rising evenly to none over found_again_s.
            again = tr & (unseen > 1.5 * dt[:, None])
            self.t_found[:, idx] = np.where(again, t[:, None], self.t_found[:, idx])
            since = t[:, None] - self.t_found[:, idx]
            gliding = tr & (since <= p.found_again_s)
            rise = since / p.found_again_s if p.found_again_s > 0 else 0.0
            pull = np.where(gliding, p.found_again_pull + (1 - p.found_again_pull) * rise, 1.0)
            r = np.where(tr, r_tr, np.where(inf, r_inf, np.nan))
            # Huber's rule only where the joint was tracked the frame before too.
            steady = tr & (unseen <= 1.5 * dt[:, None])
            self.t_seen[:, idx] = np.where(tr, t[:, None], self.t_seen[:, idx])
            if p.use_ik and not tr.all():
                # An unseen joint between its parent and a tracked child: two-bone IK.
                ik, sig_ik = self._ik(idx, anchor, z, tracked, lengths, b_pred[:, idx])
                use = ~tr & finite_points(ik)
                # Fused with the camera's guess where there is one (inverse-variance weights).
                w_ik = np.where(use, 1.0 / np.where(use, sig_ik, 1.0) ** 2, 0.0)
                w_z = np.where(np.isfinite(r), 1.0 / np.where(np.isfinite(r), r, 1.0), 0.0)
                total = np.maximum(w_ik + w_z, 1e-300)
                fused = (
                    np.nan_to_num(zb) * (w_z / total)[..., None]
                    + np.nan_to_num(ik - anchor) * (w_ik / total)[..., None]
                )
                zb = np.where(use[..., None], fused, zb)
                r = np.where(use, 1.0 / total, r)
            both = (tr & tracked[:, par])[..., None]
            offset = np.where(both, anchor - z[:, par], 0.0)
            # Known from guesses alone: its process noise cut to never_tracked_q.
            share = np.where(guessed[:, idx], p.never_tracked_q, 1.0)
            self._kalman(idx, dt, zb, r, p.accel_psd_bone, tr if p.adapt_noise else None,
                         np.where(steady, p.robust_sigmas, 0.0), offset, share,
                         pull)  # fmt: skip
            alive = self.alive[:, idx] & np.isfinite(anchor[..., 0])
            if p.constrain:
                known = np.isfinite(length) & alive
                u, _ = _unit(self.b[:, idx])
                self.b[:, idx] = np.where(known[..., None], u * length[..., None], self.b[:, idx])
                vr = np.sum(self.v[:, idx] * u, axis=-1, keepdims=True)
                self.v[:, idx] = np.where(known[..., None], self.v[:, idx] - vr * u, self.v[:, idx])
            if p.joint_limits and self.hips is not None:
                # Only a knee with its IK child (the ankle) untracked too: a guess.
                child = self.ik_child[idx, 0]
                below = (child >= 0) & tracked[:, np.maximum(child, 0)]
                self._limit_thighs(idx, alive & ~tr & ~below, pred)
            out[:, idx] = np.where(alive[..., None], anchor + self.b[:, idx], np.nan)
            code = np.where(
                tr,
                int(Provenance.FITTED) if p.constrain else int(Provenance.TRACKED),
                int(Provenance.ESTIMATED),
            )
            prov[:, idx] = np.where(alive, code, int(Provenance.UNTRACKED))
        if p.tree_fit_sweeps > 0:
            self._learn_misses(out, z, tracked, dt)
            out = self._fit(out)
        prov[swapped & finite_points(out)] = int(Provenance.SWAPPED)
        self.t_last = t.copy()
        self.last_out = out
        # The variance of each bone vector (of the root's position), for a smoother.
        self.last_var = np.where(self.alive, self.p00, np.nan)
        self.last_swapped = swapped
        return out, prov

    def _limit_thighs(
        self, idx: npt.NDArray[np.intp], use: npt.NDArray[np.bool_], pred: FloatArray
    ) -> None:
        """Each untracked knee among ``idx`` (where ``use``) turned into the hip's range: its
        thigh's angles in the predicted trunk's frame (side plane: from straight down, forward
        positive; out of it: outward positive) clamped, the velocity stopped where it moved."""
        assert self.hips is not None
        h = self.hips
        flex_max, ext_max, abd_max, add_max = np.radians(limits.HIP_RANGE_DEG)
        down, _ = _unit(pred[:, h["SpineBase"]] - pred[:, h["SpineShoulder"]])
        right = pred[:, h["HipRight"]] - pred[:, h["HipLeft"]]
        right, _ = _unit(right - np.sum(right * down, -1, keepdims=True) * down)
        forward = np.cross(-down, right)  # up × right, the frame right-handed
        for knee, side in (("KneeLeft", -1.0), ("KneeRight", 1.0)):
            col = np.flatnonzero(idx == h[knee])
            if col.size == 0:
                continue
            c = int(col[0])
            j = h[knee]
            u, size = _unit(self.b[:, j])
            out = side * right
            flex = np.arctan2(np.sum(u * forward, -1), np.sum(u * down, -1))
            abd = np.arcsin(np.clip(np.sum(u * out, -1), -1, 1))
            inside = (flex >= -ext_max) & (flex <= flex_max)
            # Outside: the nearer end of the range, measured round the circle.
            gap_lo = np.abs(np.angle(np.exp(1j * (flex + ext_max))))
            gap_hi = np.abs(np.angle(np.exp(1j * (flex - flex_max))))
            flex2 = np.where(inside, flex, np.where(gap_lo < gap_hi, -ext_max, flex_max))
            abd2 = np.clip(abd, -add_max, abd_max)
            moved = use[:, c] & ((flex2 != flex) | (abd2 != abd)) & np.isfinite(flex)
            moved &= size > 1e-9
            new = (np.cos(abd2)[:, None] * (np.cos(flex2)[:, None] * down
                                            + np.sin(flex2)[:, None] * forward)
                   + np.sin(abd2)[:, None] * out) * size[:, None]  # fmt: skip
            self.b[:, j] = np.where(moved[:, None], new, self.b[:, j])
            self.v[:, j] = np.where(moved[:, None], 0.0, self.v[:, j])

    def _remember_poles(
        self, idx: npt.NDArray[np.intp], z: FloatArray, tracked: npt.NDArray[np.bool_],
        lengths: FloatArray, dt: FloatArray,
    ) -> None:  # fmt: skip
        """For joints seen with their parent and IK child: the side the chain bends to, and
        how far the joint sat from the IK's answer (along the line, away from it)."""
        child = self.ik_child[idx, 0]
        has_child = child >= 0
        j, c, par = idx[has_child], child[has_child], self.parents[idx[has_child]]
        seen = tracked[:, j] & tracked[:, c] & tracked[:, par]
        axis, d = _unit(z[:, c] - z[:, par])
        off = z[:, j] - z[:, par]
        along = np.sum(off * axis, axis=-1)
        off = off - along[..., None] * axis
        w, wn = _unit(off)
        self.pole[:, j] = np.where((seen & (wn > 0.01))[..., None], w, self.pole[:, j])
        tau = self.params.ik_residual_s
        if tau > 0:
            h, radius, _ = _circle(d, lengths[:, j], lengths[:, c])
            # The IK's miss (along, away), and the reach and the joint's place as seen.
            miss = np.stack([along - h, wn - radius, d, along, wn], axis=-1)
            rate = (1 - np.exp(-dt / tau))[:, None, None]
            old = self.ik_res[:, j]
            new = np.where(np.isfinite(old), old + rate * (miss - old), miss)
            ok = seen & (d > 1e-6) & np.isfinite(lengths[:, j] + lengths[:, c])
            self.ik_res[:, j] = np.where(ok[..., None], new, old)

    def _ik(
        self,
        idx: npt.NDArray[np.intp],
        anchor: FloatArray,
        z: FloatArray,
        tracked: npt.NDArray[np.bool_],
        lengths: FloatArray,
        b_pred: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        """Where joints ``idx`` must be to reach a tracked child from their parent ``anchor``.

        The joint lies on the circle where the sphere of its bone length about the parent meets
        the sphere of the child's bone length about the measured child; of that circle, the
        point nearest the filter's prediction (so an elbow keeps bending the way it bent). A
        child out of reach puts the joint on the straight line towards it. NaN where no child
        of a joint is tracked or a length is unknown. Also returns the noise to give it.
        """
        kids = np.maximum(self.ik_child[idx], 0)  # (k, C); padding points at the root
        has = (self.ik_child[idx] >= 0)[None] & tracked[:, kids]  # (B, k, C)
        first = np.argmax(has, axis=-1)  # the first tracked child in preference order
        child = kids[np.arange(len(idx))[None, :], first]  # (B, k)
        ok = has.any(axis=-1)
        rows = np.arange(has.shape[0])[:, None]
        target = z[rows, child]  # (B, k, 3)
        l1 = lengths[:, idx]
        l2 = lengths[rows, child]
        guess = anchor + b_pred
        axis, d = _unit(target - anchor)
        h, radius, reach = _circle(d, l1, l2)
        # Near full stretch the bend is ill-conditioned (a length 2 % long bends a straight leg
        # by centimetres): the IK's noise grows by how far the joint moves when the reach is
        # off by ``ik_slack`` of the chain (|dr/dd|·δ, at most the bend radius itself).
        dh = 0.5 * (1 - (l1 * l1 - l2 * l2) / np.maximum(d * d, 1e-12))
        drdd = np.abs(h * dh) / np.maximum(radius, 1e-9)
        spread = np.minimum(radius, drdd * self.params.ik_slack * (l1 + l2))
        if self.params.ik_residual_s > 0:
            # Where the camera's joint sat from the IK's answer while seen (that child only).
            res = self.ik_res[:, idx]
            known = (child == self.ik_child[idx, 0][None]) & np.isfinite(res[..., 0])
            h = np.where(known, h + res[..., 0], h)
            radius = np.where(known, np.maximum(radius + res[..., 1], 0.0), radius)
            hold = self.params.ik_hold_m
            if hold > 0:
                # A reach within the camera's length noise of the one seen: the joint stays
                # where it was seen, relative to the chain.
                change = d - res[..., 2]
                w = change**2 / (change**2 + hold**2)
                seen_h = res[..., 3] * d / np.maximum(res[..., 2], 1e-9)
                h = np.where(known, w * h + (1 - w) * seen_h, h)
                radius = np.where(known, w * radius + (1 - w) * res[..., 4], radius)
        centre = anchor + h[..., None] * axis
        off = guess - centre
        # The bend keeps the side it had when last seen (the pole), else the prediction's.
        pole = self.pole[:, idx]
        off = np.where(finite_points(pole)[..., None], pole, off)
        off = off - np.sum(off * axis, axis=-1, keepdims=True) * axis
        w, wn = _unit(off)
        x = centre + np.where((wn > 1e-6)[..., None], radius[..., None] * w, 0.0)
        ok &= np.isfinite(l1) & np.isfinite(l2) & (d > 1e-6) & finite_points(guess)
        sigma = self.params.noise_ik + np.where(reach, spread, 0.0)
        return np.where(ok[..., None], x, np.nan), np.where(ok, sigma, np.nan)

    def _learn_misses(
        self, out: FloatArray, z: FloatArray, tracked: npt.NDArray[np.bool_], dt: FloatArray
    ) -> None:
        """The averaged miss of each tracked joint with an output (a jump from the average
        of the gate or more not learnt; the average kept within the gate), and the fit's
        weights: how steadily each joint has been tracked, averaged the same way."""
        p = self.params
        gate = p.tree_fit_gate_m
        tau = p.tree_fit_tau_s
        rate = 1.0 - np.exp(-dt / tau) if tau > 0 else np.ones_like(dt)
        use = tracked & finite_points(out)
        jump = np.where(use[..., None], z - out - self.fit_res, 0.0)
        learn = use & (np.linalg.norm(jump, axis=-1) < gate)
        res = self.fit_res + np.where(learn[..., None], rate[:, None, None] * jump, 0.0)
        size = np.linalg.norm(res, axis=-1, keepdims=True)
        over = use[..., None] & (size > gate)
        self.fit_res = np.where(over, res * gate / np.where(over, size, 1.0), res)
        # The weights follow whether the joint is tracked at the same rate (a joint that
        # flickers in and out of view does not jerk the fit).
        have = finite_points(out)
        w = self.fit_w + rate[:, None] * (use - self.fit_w)
        self.fit_w = np.where(have, w, 0.0)

    def _fit(self, out: FloatArray) -> FloatArray:
        """The output moved towards output + averaged miss, lengths kept: per sweep the
        weighted mean miss as a translation, then bone by bone (parents first; not the trunk's
        axis) the direction that best fits the misses of its subtree, those weighed by the
        joint's own weight, the subtree moved with it."""
        y = out.copy()
        ok = finite_points(y)
        w = np.where(ok, self.fit_w, 0.0)
        has = w > 0
        target = np.where(has[..., None], y + self.fit_res, 0.0)
        for _ in range(self.params.tree_fit_sweeps):
            miss = np.where(has[..., None], target - y, 0.0)
            total = w.sum(axis=1)
            move = (w[..., None] * miss).sum(axis=1) / np.where(total > 0, total, 1.0)[:, None]
            y = y + np.where((total > 0)[:, None], move, 0.0)[:, None, :]
            for a in self.turns:
                sub = self.subtree[a]
                miss = np.where(has[:, sub, None], target[:, sub] - y[:, sub], 0.0)
                weight = w[:, sub].sum(axis=1)
                bone = y[:, a] - y[:, self.parents[a]]
                length = np.linalg.norm(bone, axis=-1)
                pull = (w[:, sub, None] * miss).sum(axis=1) * w[:, a, None]
                v = weight[:, None] * bone + pull
                u, size = _unit(v)
                turn = (weight > 0) & (size > 1e-9) & (length > 1e-9) & ok[:, a]
                step = np.where(turn[:, None], u * length[:, None] - bone, 0.0)
                y[:, sub] += step[:, None, :]
        return np.where(ok[..., None], y, np.nan)

    def sample(self, t: FloatArray) -> FloatArray:
        """Render-time output: every filter predicted to ``t``, the tree put back together."""
        dt = np.maximum(np.asarray(t, dtype=np.float64) - self.t_last, 0.0)
        dt = np.where(np.isfinite(dt), dt, 0.0)
        _, tree = self._predicted(dt)
        if self.params.tree_fit_sweeps > 0:
            tree = self._fit(tree)
        return np.where(finite_points(self.last_out)[..., None], tree, np.nan)
