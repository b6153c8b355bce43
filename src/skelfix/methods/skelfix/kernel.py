"""The ``skelfix`` tracker's frame, one body and one joint at a time: the method's only definition.

The rules are stated in :mod:`skelfix.methods.skelfix` (the package docstring); each piece here
is one of them. Compiled by numba (``SKELFIX_NO_JIT=1``: run as written). Per body the state is
``b`` ``(J, 3)`` (the root's position, every other joint's bone vector), its velocity ``v``, the
shared covariance ``cov`` ``(J, 3)`` = p00, p01, p11 (:mod:`skelfix.methods.cv`), ``alive``,
the length sums ``len_sum``/``len_n`` and the seconds spent learning them ``t_learn``, the
adaptive noise ``r_var``, the swap run per limb group
and the last bend direction ``pole`` of every IK joint. Settings arrive packed in a float array
in the order of :data:`~skelfix.methods.skelfix.params.PARAM_ORDER`; the ``_I*`` constants name
each position, looked up in :data:`~skelfix.methods.skelfix.params.INDEX_OF`.

Inside the per-joint loop points are read by index and vectors pass as three numbers (see
:mod:`skelfix.model.vec3`): no array view is made per joint.
"""

from __future__ import annotations

import math
from typing import Any

from ...model.jit import (
    P_ESTIMATED,
    P_FITTED,
    P_SWAPPED,
    P_TRACKED,
    P_UNTRACKED,
    S_INFERRED,
    S_TRACKED,
    Arr,
    jit_kernel,
    jit_noalloc,
)
from ...model.vec3 import finite3, norm, unit
from ..cv import cv_predict, cv_start, cv_update
from .params import INDEX_OF

__all__ = [
    "DEFAULT_HEIGHT_M",
    "body_lengths",
    "fit_tree",
    "predicted_tree",
    "traced_frames",
    "tracker_frames",
    "tracker_kernel",
    "trees",
]

# Positions in the packed settings, derived from the settings' one table (numba freezes them).
_I_ACCEL_ROOT = INDEX_OF["accel_psd_root"]
_I_ACCEL_BONE = INDEX_OF["accel_psd_bone"]
_I_NOISE_TRACKED = INDEX_OF["noise_tracked"]
_I_NOISE_INFERRED = INDEX_OF["noise_inferred"]
_I_COAST_TAU = INDEX_OF["coast_tau_s"]
_I_ROOT_COAST = INDEX_OF["max_root_coast_s"]
_I_INIT_SPEED = INDEX_OF["init_speed_m_s"]
_I_LEN_WARMUP = INDEX_OF["length_warmup"]
_I_LEN_GATE = INDEX_OF["length_gate"]
_I_LEN_SAMPLES = INDEX_OF["length_samples"]
_I_SYMMETRIC = INDEX_OF["symmetric_lengths"]
_I_CONSTRAIN = INDEX_OF["constrain"]
_I_USE_INFERRED = INDEX_OF["use_inferred"]
_I_SWAP_RATIO = INDEX_OF["swap_ratio"]
_I_SWAP_MAX = INDEX_OF["swap_max_frames"]
_I_ADAPT = INDEX_OF["adapt_noise"]
_I_USE_IK = INDEX_OF["use_ik"]
_I_NOISE_IK = INDEX_OF["noise_ik"]
_I_IK_SLACK = INDEX_OF["ik_slack"]
_I_ADAPT_RATE = INDEX_OF["adapt_rate"]
_I_SPEED_GAIN = INDEX_OF["speed_gain"]
_I_INFERRED_GATE = INDEX_OF["inferred_gate_deg"]
_I_PRIOR_W = INDEX_OF["length_prior"]
_I_INFERRED_DECAY = INDEX_OF["inferred_decay_s"]
_I_WHOLE_BODY = INDEX_OF["whole_body_root"]
_I_SWAP_FACING = INDEX_OF["swap_facing_deg"]
_I_SPREAD = INDEX_OF["length_spread"]
_I_GATE_SIGMA = INDEX_OF["length_gate_sigma"]
_I_IK_RESIDUAL = INDEX_OF["ik_residual_s"]
_I_SYM_TOL = INDEX_OF["symmetric_tolerance"]
_I_IK_HOLD = INDEX_OF["ik_hold_m"]
_I_LEARN = INDEX_OF["length_learn_s"]
_I_ROBUST = INDEX_OF["robust_sigmas"]
_I_FIT_SWEEPS = INDEX_OF["tree_fit_sweeps"]
_I_FIT_TAU = INDEX_OF["tree_fit_tau_s"]
_I_FIT_GATE = INDEX_OF["tree_fit_gate_m"]
_I_FUSE_ROOT = INDEX_OF["fuse_inferred_root"]
_I_SWAP_FEET = INDEX_OF["swap_feet_m"]
_I_FOUND_PULL = INDEX_OF["found_again_pull"]
_I_NEVER_Q = INDEX_OF["never_tracked_q"]
_I_MANEUVER = INDEX_OF["maneuver_sigmas"]
_I_MANEUVER_GAIN = INDEX_OF["maneuver_gain"]
_I_FOUND_S = INDEX_OF["found_again_s"]
#: a manoeuvre's two innovations point the same way: within 60 degrees (cosine 0.5)
_MANEUVER_COS = 0.5
#: a joint last tracked more than this many frames ago comes back after a gap (else it was
#: tracked the frame before: a dropped frame or two of time jitter is no gap)
_GAP_FRAMES = 1.5
#: a body's height (m) before any of its trunk bones was measured (the prior's scale)
DEFAULT_HEIGHT_M = 1.70
#: σ (m) of a root the camera only inferred
_SIGMA_ROOT_INFERRED = 0.03
_SQRT2 = math.sqrt(2.0)
#: a length sample is the measured bone projected on the predicted direction unless the bone
#: lies further across that direction than this many σ of one sample (the prediction is then
#: not the bone's direction: a knee the camera had not seen for seconds, predicted straight
#: down, seen bent forward; the projection would be the cosine of the miss short). 12 σ: on
#: the tuning takes 3 and 6 σ raised the plain group's MPJPE 0.5 and 0.2 %, 12 σ left it
_ACROSS_SIGMAS = 12.0
#: the same for a bone with an end found again and gliding (found_again_s), whose prediction
#: lags the camera on purpose; beyond it, the length as measured less its noise's lengthening.
#: A knee seen 3 frames in 20 came out 10.5 mm short at 12 σ, 5.2 at 6, 4.8 at 3; the tuning
#: takes alike (MPJPE within 0.1 %), the real files' bone CV median 0.75 % at 12, 0.78 at 6,
#: 0.81 at 3 (as measured throughout the glide: 0.82)
_ACROSS_SIGMAS_GLIDING = 6.0
#: a limb group is exchanged only when it misses the prediction by more than this per pair (m)
_SWAP_MIN_MISS = 0.05
#: swap repair believes the camera while it exchanged over this share of its recent frames
_SWAP_LOCKED = 0.9


@jit_noalloc
def _nan3(x: float, y: float, z: float) -> bool:
    """Whether a point is missing (any coordinate NaN: missing points are NaN by then)."""
    return math.isnan(x) or math.isnan(y) or math.isnan(z)


@jit_noalloc
def _seen(a: Arr, j: int) -> bool:
    """Whether point ``j`` of ``a`` ``(J, 3)`` is present."""
    return not _nan3(a[j, 0], a[j, 1], a[j, 2])


@jit_noalloc
def _seen_at(a: Arr, bi: int, j: int) -> bool:
    """:func:`_seen` for point ``j`` of body ``bi`` of ``a`` ``(B, J, 3)``."""
    return not _nan3(a[bi, j, 0], a[bi, j, 1], a[bi, j, 2])


@jit_noalloc
def body_lengths(len_sum: Arr, len_n: Arr, bi: int, mirror: Arr, symmetric: bool,
                 fixed: Arr, has_fixed: bool, prior: Arr, prior_w: float,
                 trunk: Arr, sample_var: float, spread: float, sym_tol: float,
                 out: Arr) -> None:  # fmt: skip
    """Body ``bi``'s bone lengths ``(J,)`` m from its row of ``len_sum``/``len_n``/``fixed``
    ``(B, J)``: fixed ones, else the mean of the samples (left and right pooled when
    ``symmetric``, while the two sides' means agree within ``sym_tol`` of the length and 3 σ
    of their difference) with the population prior counted as ``prior_w`` samples (``prior``
    ``(J,)``: each bone over body height, NaN: none; the height from the ``trunk`` bones'
    samples, else :data:`DEFAULT_HEIGHT_M`); NaN where there is neither."""
    hs, hr = 0.0, 0.0
    for q in range(trunk.shape[0]):
        j = trunk[q]
        if len_n[bi, j] > 0 and not math.isnan(prior[j]):
            hs += len_sum[bi, j] / len_n[bi, j]
            hr += prior[j]
    height = hs / hr if hr > 0 else DEFAULT_HEIGHT_M
    for j in range(out.shape[0]):
        if has_fixed:
            out[j] = fixed[bi, j]
            continue
        s, n = len_sum[bi, j], len_n[bi, j]
        if symmetric and mirror[j] != j:
            s2, n2 = len_sum[bi, mirror[j]], len_n[bi, mirror[j]]
            apart = False
            if sym_tol > 0 and n > 0 and n2 > 0:
                m1, m2 = s / n, s2 / n2
                allowed = sym_tol * 0.5 * (m1 + m2) + 3 * math.sqrt(sample_var * (1 / n + 1 / n2))
                apart = abs(m1 - m2) > allowed
            if not apart:
                s, n = s + s2, n + n2
        if prior_w > 0 and not math.isnan(prior[j]):
            w = prior_w
            if spread > 0:  # as many samples as a sample's noise over the population's spread
                w = max(prior_w, sample_var / (spread * prior[j] * height) ** 2)
            out[j] = (s + w * prior[j] * height) / (n + w)
        else:
            out[j] = s / max(n, 1e-12) if n > 0 else math.nan


@jit_noalloc
def predicted_tree(b: Arr, v: Arr, bi: int, dt: float, lengths: Arr,
                   order: Arr, parents: Arr, constrain: bool, pred_b: Arr,
                   pred: Arr) -> None:  # fmt: skip
    """Body ``bi`` of ``b``, ``v`` ``(B, J, 3)`` predicted by ``dt`` s: bone vectors ``pred_b``
    (on their ``lengths`` when ``constrain``) and joint positions ``pred`` ``(J, 3)``, parent
    before child."""
    for j in range(pred_b.shape[0]):
        for k in range(3):
            pred_b[j, k] = b[bi, j, k] + v[bi, j, k] * dt
    for idx in range(order.shape[0]):
        j = order[idx]
        if constrain and not math.isnan(lengths[j]):
            ux, uy, uz, _ = unit(pred_b[j, 0], pred_b[j, 1], pred_b[j, 2])
            pred_b[j, 0], pred_b[j, 1], pred_b[j, 2] = (
                ux * lengths[j],
                uy * lengths[j],
                uz * lengths[j],
            )
        pj = parents[j]
        for k in range(3):
            pred[j, k] = pred_b[j, k] if pj == j else pred[pj, k] + pred_b[j, k]


@jit_noalloc
def _facing_reach(z: Arr, a: int, c: int, fx: float, fz: float) -> float:
    """How far (m) the step ``fx, fz`` goes the way the left-right line from ``c`` to ``a``
    faces (that line × up; +Y up); NaN where the line is not seen."""
    if not (_seen(z, a) and _seen(z, c)):
        return math.nan
    lx, lz = z[a, 0] - z[c, 0], z[a, 2] - z[c, 2]
    norm = math.sqrt(lx * lx + lz * lz)
    if not norm > 0:
        return math.nan
    return float((fx * -lz + fz * lx) / norm)


@jit_noalloc
def _feet_reach(z: Arr, st: Arr, feet: Arr, g: int, pair_l: Arr, pair_r: Arr,
                pair_group: Arr) -> tuple[float, float]:  # fmt: skip
    """The least and the most that a tracked foot's step (ankle to foot: the same whichever
    foot is called left) goes the way limb group ``g``'s own left-right line (its first pair)
    faces, over the feet ``feet`` (foot, ankle, foot, ankle); NaN unless every one is tracked
    (an inferred foot is often far off) and the line is seen."""
    q = 0
    while q < pair_l.shape[0] and pair_group[q] != g:
        q += 1
    if q == pair_l.shape[0] or feet.shape[0] < 2:
        return math.nan, math.nan
    lo, hi = math.inf, -math.inf
    for k in range(0, feet.shape[0] - 1, 2):
        f, a = feet[k], feet[k + 1]
        if not (st[f] == S_TRACKED and st[a] == S_TRACKED and _seen(z, f) and _seen(z, a)):
            return math.nan, math.nan
        r = _facing_reach(z, pair_l[q], pair_r[q], z[f, 0] - z[a, 0], z[f, 2] - z[a, 2])
        if math.isnan(r):
            return math.nan, math.nan
        lo, hi = min(lo, r), max(hi, r)
    return lo, hi


@jit_noalloc
def _repair_swaps(z: Arr, st: Arr, pred: Arr, pair_l: Arr,
                  pair_r: Arr, pair_group: Arr, swap_run: Arr, bi: int,
                  ratio: float, window: float, feet: Arr, feet_m: float, side_on: bool,
                  swapped: Arr, sums: Arr) -> None:  # fmt: skip
    """Exchange back, in ``z`` and ``st``, while the prediction is ``side_on`` (:func:`_side_on`),
    the left/right limb groups that fit the prediction clearly better swapped (or a little
    better while the whole body does), unless the group was exchanged in over
    :data:`_SWAP_LOCKED` of its recent frames (``swap_run``: that share, averaged over about
    ``window`` frames): a filter that started on a swapped body repairs nearly every frame,
    interrupted only where the camera swaps too, and must then believe the camera; never a group
    whose own left-right line (its first pair) faces where each tracked foot points, by over
    ``feet_m`` (:func:`_feet_reach`). When every group's line faces away from each foot by that
    much, the camera has the body mirrored, whatever the prediction says and however the body
    is turned, and every group is exchanged back (a filter that started on a swapped body
    predicts the swap; a mirrored body facing the camera looks turned away, and its prediction
    turns with it). A group exchanged changes no other group's line, nor the feet's steps as a
    pair. ``sums`` ``(4, groups)``: scratch."""
    n_groups = swap_run.shape[1]
    sums[:, :] = 0.0
    keep, swap, n_ok, least = sums[0], sums[1], sums[2], sums[3]
    # Mirrored: every group's line faces away from each foot (one line alone may be the hips'
    # turned far from the shoulders', as real cameras place them in a kick; one foot alone may
    # be turned out, or pivoting).
    mirrored = feet_m > 0 and n_groups > 0
    for g in range(n_groups):
        least[g], most = _feet_reach(z, st, feet, g, pair_l, pair_r, pair_group)
        mirrored = mirrored and most < -feet_m
    for q in range(pair_l.shape[0]):
        a, c, g = pair_l[q], pair_r[q], pair_group[q]
        if not (_seen(z, a) and _seen(z, c) and _seen(pred, a) and _seen(pred, c)):
            continue
        n_ok[g] += 1
        for k in range(3):
            keep[g] += (z[a, k] - pred[a, k]) ** 2 + (z[c, k] - pred[c, k]) ** 2
            swap[g] += (z[a, k] - pred[c, k]) ** 2 + (z[c, k] - pred[a, k]) ** 2
    keep_all, swap_all = 0.0, 0.0
    for g in range(n_groups):
        keep_all += keep[g]
        swap_all += swap[g]
    body = swap_all < ratio * keep_all
    for g in range(n_groups):
        upright = feet_m > 0 and least[g] > feet_m
        do = mirrored or (
            side_on
            and not upright
            and n_ok[g] > 0
            and (swap[g] < ratio * keep[g] or (body and swap[g] < keep[g]))
            and keep[g] > n_ok[g] * _SWAP_MIN_MISS**2
            and swap_run[bi, g] < _SWAP_LOCKED
        )
        # The share of recent frames exchanged (none while the body faces the camera).
        run = swap_run[bi, g]
        swap_run[bi, g] = run + ((1.0 if do else 0.0) - run) / window if side_on else 0.0
        if not do:
            continue
        for q in range(pair_l.shape[0]):
            if pair_group[q] != g:
                continue
            a, c = pair_l[q], pair_r[q]
            for k in range(3):
                z[a, k], z[c, k] = z[c, k], z[a, k]
            st[a], st[c] = st[c], st[a]
            swapped[a] = True
            swapped[c] = True


@jit_noalloc
def _side_on(pred: Arr, trunk: Arr, root: int, limit_deg: float) -> bool:
    """Whether the predicted body is turned more than ``limit_deg`` from facing the camera
    (the way its hips' and its shoulders' left–right lines face, the two averaged, against
    the line of sight; +Y up; one line alone where the other is not predicted). A camera
    swaps left and right side-on and with the back to it (then most of all); facing it, a
    swap is not believed. Unknown (another skeleton, nothing predicted): true.

    The hips' line alone (before) is short, and side-on it lies along the line of sight,
    where the camera's depth is worst: on a tuning take seen side-on it turned from 53° to
    12° in a second while the body stayed at 70° (the shoulders' line: 71-74°); the repair
    then stopped in the middle of a camera's swap and took the swapped body for the right
    one."""
    if trunk.shape[0] < 8 or limit_deg >= 90:
        return True
    cx, cz = -pred[root, 0], -pred[root, 2]  # towards the camera
    to_camera = math.sqrt(cx * cx + cz * cz)
    hips = _facing_reach(pred, trunk[6], trunk[7], cx, cz)
    shoulders = _facing_reach(pred, trunk[4], trunk[5], cx, cz)
    if math.isnan(hips) or math.isnan(shoulders):
        reach = shoulders if math.isnan(hips) else hips
    else:
        reach = 0.5 * (hips + shoulders)
    if not (to_camera > 0 and not math.isnan(reach)):
        return True
    return bool(reach / to_camera < math.cos(math.radians(limit_deg)))


@jit_noalloc
def _sample_lengths(z: Arr, tracked: Arr, gliding: Arr, b: Arr, v: Arr, bi: int, dt: float,
                    alive: Arr, parents: Arr, len_sum: Arr,
                    len_n: Arr, t_learn: Arr, prm: Arr) -> bool:  # fmt: skip
    """Add this frame's length samples (both ends tracked), each the measured bone projected on
    the predicted direction where it lies near it (else as measured; where either end glides,
    ``gliding``, found again and its prediction lagging on purpose, nearer, and its noise's
    lengthening taken off);
    gated after the warm-up (beyond ``length_gate`` of the mean, and at least
    ``length_gate_sigma`` σ of a sample), none after ``length_samples``, and once the body
    has been learning for ``length_learn_s`` (``t_learn``) only for bones short of the
    warm-up. Returns whether any was added (else the lengths stand as they were)."""
    late = prm[_I_LEARN] > 0 and t_learn[bi] >= prm[_I_LEARN]
    sigma = _SQRT2 * prm[_I_NOISE_TRACKED]  # one sample's, two joints' noise
    t_learn[bi] += dt
    added = False
    for j in range(z.shape[0]):
        pj = parents[j]
        if pj == j or not (tracked[j] and tracked[pj]):
            continue
        n = len_n[bi, j]
        if (prm[_I_LEN_SAMPLES] > 0 and not n < prm[_I_LEN_SAMPLES]) or (
            late and n >= prm[_I_LEN_WARMUP]
        ):
            continue
        rx, ry, rz = z[j, 0] - z[pj, 0], z[j, 1] - z[pj, 1], z[j, 2] - z[pj, 2]
        sample = norm(rx, ry, rz)
        glide = gliding[j] or gliding[pj]
        limit = (_ACROSS_SIGMAS_GLIDING if glide else _ACROSS_SIGMAS) * sigma
        projected = False
        if alive[bi, j]:
            ux, uy, uz, _ = unit(b[bi, j, 0] + v[bi, j, 0] * dt, b[bi, j, 1] + v[bi, j, 1] * dt,
                                 b[bi, j, 2] + v[bi, j, 2] * dt)  # fmt: skip
            along = rx * ux + ry * uy + rz * uz
            # On the predicted direction only while the measured bone lies near it
            # (_ACROSS_SIGMAS*): a bone predicted without seeing it can point elsewhere.
            if sample * sample - along * along <= limit * limit:
                sample = along
                projected = True
        if glide and not projected:
            # As measured, less the lengthening of its noise across the bone (two axes, each of
            # two joints' noise): a norm of a noisy bone is long by about that over the length.
            across = 4 * prm[_I_NOISE_TRACKED] ** 2
            sample = math.sqrt(max(sample * sample - across, 0.25 * sample * sample))
        mean = len_sum[bi, j] / max(n, 1.0)
        gate = max(prm[_I_LEN_GATE] * mean, prm[_I_GATE_SIGMA] * sigma)
        if n >= prm[_I_LEN_WARMUP] and abs(sample - mean) > gate:
            continue
        if not sample > 0:
            continue
        len_sum[bi, j] += sample
        len_n[bi, j] += 1.0
        added = True
    return added


@jit_noalloc
def _filter(b: Arr, v: Arr, cov: Arr, bi: int, j: int, z0: float, z1: float, z2: float,
            r: float, dt: float, q0: float, q_share: float, prm: Arr, alive: bool,
            adapt: bool, r_var: float, coast: float, robust: float, o0: float, o1: float,
            o2: float, innov: Arr, pull: float) -> tuple[bool, float]:  # fmt: skip
    """Point ``j``'s filter, its process noise grown with speed (all of it times ``q_share``)
    and, unmeasured (``r`` NaN), its velocity decaying by ``coast`` (e^(−dt/coast_tau_s)); where
    ``adapt``, the innovation updates the noise estimate ``r_var``; on a manoeuvre (this
    innovation and the last, kept in ``innov``, both beyond ``maneuver_sigmas`` the same way)
    the position's and velocity's variances grow by ``maneuver_gain`` before the update; with
    ``robust`` > 0, Huber's rule at that many σ on the innovation plus ``o*`` (a bone's: its
    anchor's miss of the parent's measurement, so that a body that moves at once, its root's
    filter behind, is not taken for a jump). With ``pull`` < 1 (a joint found again) the
    measurement's variance is at least the prediction's times (1 − pull) / pull, so that the
    update goes at most ``pull`` of the way to it.
    Returns whether the point is alive after, and ``r_var``."""
    has = not math.isnan(r) and not _nan3(z0, z1, z2)
    decay = 1.0 if has else coast
    vx, vy, vz = v[bi, j, 0], v[bi, j, 1], v[bi, j, 2]
    q = (q0 + prm[_I_SPEED_GAIN] * (vx * vx + vy * vy + vz * vz)) * q_share
    cv_predict(b, v, cov, bi, j, dt, q, decay)
    if has and alive:
        if pull < 1:
            r = max(r, cov[bi, j, 0] * (1 - pull) / pull)
        i0, i1, i2 = z0 - b[bi, j, 0], z1 - b[bi, j, 1], z2 - b[bi, j, 2]
        if adapt:
            # Innovation spread per axis minus the prediction's share: the joint's noise.
            est = (i0 * i0 + i1 * i1 + i2 * i2) / 3 - cov[bi, j, 0]
            floor, ceil = (0.5 * prm[_I_NOISE_TRACKED]) ** 2, (8 * prm[_I_NOISE_TRACKED]) ** 2
            if est < ceil:
                r_var = r_var + prm[_I_ADAPT_RATE] * (min(max(est, floor), ceil) - r_var)
        if prm[_I_MANEUVER] > 0 and _maneuver(innov, bi, j, i0, i1, i2, cov[bi, j, 0] + r,
                                               prm[_I_MANEUVER]):  # fmt: skip
            # The variances only (p00, p11; p01 as it was): the matrix stays a covariance, and
            # the velocity is not pulled harder than the position (a step then overshoots less).
            cov[bi, j, 0] *= prm[_I_MANEUVER_GAIN]
            cov[bi, j, 2] *= prm[_I_MANEUVER_GAIN]
        innov[bi, j, 0], innov[bi, j, 1], innov[bi, j, 2] = i0, i1, i2
        if robust > 0:  # Huber: beyond that many σ, the measurement's pull is capped there
            i0, i1, i2 = z0 - b[bi, j, 0] + o0, z1 - b[bi, j, 1] + o1, z2 - b[bi, j, 2] + o2
            s = cov[bi, j, 0] + r
            d = math.sqrt((i0 * i0 + i1 * i1 + i2 * i2) / (3 * s))
            if d > robust:
                r = s * d / robust - cov[bi, j, 0]
        cv_update(b, v, cov, bi, j, z0, z1, z2, r)
    else:
        innov[bi, j, 0] = math.nan  # no innovation this frame: the next one has none before it
        if has:
            cv_start(b, v, cov, bi, j, z0, z1, z2, r, prm[_I_INIT_SPEED] ** 2)
            alive = True
    return alive, r_var


@jit_noalloc
def _maneuver(innov: Arr, bi: int, j: int, i0: float, i1: float, i2: float, s: float,
              sigmas: float) -> bool:  # fmt: skip
    """Whether innovation ``i*`` (of variance ``s`` per axis) and the last one kept in
    ``innov`` both lie beyond ``sigmas`` σ and point the same way (within
    :data:`_MANEUVER_COS`): the joint accelerating, which one noisy frame or a pop is not."""
    p0, p1, p2 = innov[bi, j, 0], innov[bi, j, 1], innov[bi, j, 2]
    if math.isnan(p0):
        return False
    now, before = i0 * i0 + i1 * i1 + i2 * i2, p0 * p0 + p1 * p1 + p2 * p2
    far = sigmas * sigmas * 3 * s
    along = i0 * p0 + i1 * p1 + i2 * p2
    return now > far and before > far and along > _MANEUVER_COS * math.sqrt(now * before)


@jit_noalloc
def _root_measurement(z: Arr, tracked: Arr, inferred: Arr, root: int,
                      root_kids: Arr, b: Arr, v: Arr, bi: int, dt: float,
                      alive: Arr, noise: float, trunk: Arr, pred: Arr,
                      whole: bool, fuse: bool) -> tuple[float, float, float, float]:  # fmt: skip
    """The root's σ (NaN: none) and measurement: as the camera gave it, else the mean of its
    tracked children minus their predicted bones (σ 2·``noise``); with ``fuse``, an inferred
    root's guess and that mean blended by inverse variance (a root the camera only guesses,
    out of its view, is where its tracked children put it more than where the guess drifts).
    With ``whole``, every tracked ``trunk``
    joint also places the root (its position minus its predicted offset from the root,
    ``pred`` the predicted tree): the body's translation from the whole trunk, not from one
    joint the camera may see poorly."""
    sig = noise if tracked[root] else (_SIGMA_ROOT_INFERRED if inferred[root] else math.nan)
    zx, zy, zz = z[root, 0], z[root, 1], z[root, 2]
    if whole and alive[bi, root] and _seen(pred, root):
        w_sum = 1.0 / (sig * sig) if not math.isnan(sig) else 0.0
        ax = zx * w_sum if w_sum > 0 else 0.0
        ay = zy * w_sum if w_sum > 0 else 0.0
        az = zz * w_sum if w_sum > 0 else 0.0
        w_one = 1.0 / (2 * noise) ** 2  # a trunk joint's: its noise and its predicted bones'
        for q in range(trunk.shape[0]):
            c = trunk[q]
            if not (tracked[c] and alive[bi, c] and _seen(pred, c)):
                continue
            w_sum += w_one
            ax += w_one * (z[c, 0] - (pred[c, 0] - pred[root, 0]))
            ay += w_one * (z[c, 1] - (pred[c, 1] - pred[root, 1]))
            az += w_one * (z[c, 2] - (pred[c, 2] - pred[root, 2]))
        if w_sum > 0:
            return math.sqrt(1.0 / w_sum), ax / w_sum, ay / w_sum, az / w_sum
    if not tracked[root] and (math.isnan(sig) or fuse) and alive[bi, root]:
        cnt = 0
        ax, ay, az = 0.0, 0.0, 0.0
        for q in range(root_kids.shape[0]):
            c = root_kids[q]
            if tracked[c] and alive[bi, c]:
                cnt += 1
                ax += z[c, 0] - (b[bi, c, 0] + v[bi, c, 0] * dt)
                ay += z[c, 1] - (b[bi, c, 1] + v[bi, c, 1] * dt)
                az += z[c, 2] - (b[bi, c, 2] + v[bi, c, 2] * dt)
        if cnt > 0:
            if math.isnan(sig):
                return 2 * noise, ax / cnt, ay / cnt, az / cnt
            wg, wk = 1.0 / (sig * sig), 1.0 / (2 * noise) ** 2
            w = wg + wk
            return (math.sqrt(1.0 / w), (zx * wg + ax / cnt * wk) / w,
                    (zy * wg + ay / cnt * wk) / w, (zz * wg + az / cnt * wk) / w)  # fmt: skip
    return sig, zx, zy, zz


@jit_noalloc
def _bone_measurement(j: int, z: Arr, ax: float, ay: float, az: float, tracked: Arr,
                      inferred: Arr, length: float, b: Arr, v: Arr, bi: int,
                      dt: float, r_var: Arr, prm: Arr, unseen_s: float,
                      cos_gate: float) -> tuple[float, float, float, float]:  # fmt: skip
    """Bone ``j``'s variance (NaN: none) and measurement (joint minus its parent's output,
    the anchor ``a*``): tracked as measured; inferred as a direction at the bone's length,
    refused beyond ``inferred_gate_deg`` (its cosine ``cos_gate``) of the predicted bone, its
    σ growing by one ``noise_inferred`` every ``inferred_decay_s`` since the joint was last tracked
    (``unseen_s``; a camera's guess grows stale); first seen inferred, as is."""
    mx, my, mz = z[j, 0] - ax, z[j, 1] - ay, z[j, 2] - az
    inf = inferred[j] and not math.isnan(length)
    if inf and prm[_I_INFERRED_GATE] < 180:
        ux, uy, uz, _ = unit(mx, my, mz)
        wx, wy, wz, _ = unit(b[bi, j, 0] + v[bi, j, 0] * dt, b[bi, j, 1] + v[bi, j, 1] * dt,
                             b[bi, j, 2] + v[bi, j, 2] * dt)  # fmt: skip
        if wx * ux + wy * uy + wz * uz < cos_gate:
            inf = False
    if tracked[j]:
        var = r_var[bi, j] if prm[_I_ADAPT] > 0 else prm[_I_NOISE_TRACKED] ** 2
        return float(var), mx, my, mz
    grow = 1.0
    if prm[_I_INFERRED_DECAY] > 0 and not math.isnan(unseen_s):
        grow += unseen_s / prm[_I_INFERRED_DECAY]
    if inf:
        ux, uy, uz, _ = unit(mx, my, mz)
        return float((prm[_I_NOISE_INFERRED] * grow) ** 2), ux * length, uy * length, uz * length
    if inferred[j] and math.isnan(length):
        return float(prm[_I_NOISE_INFERRED] ** 2), mx, my, mz
    return math.nan, math.nan, math.nan, math.nan


@jit_noalloc
def _ik_circle(d: float, l1: float, l2: float) -> tuple[float, float, bool]:
    """Two-bone IK in the chain's plane: the joint's distance along the parent–child line
    (``d`` apart), its distance from that line, and whether the child is in reach."""
    h = (d * d + l1 * l1 - l2 * l2) / max(2 * d, 1e-9)
    reach = d <= l1 + l2
    h = min(max(h, -l1), l1) if reach else l1
    return h, math.sqrt(max(l1 * l1 - h * h, 0.0)), reach


@jit_noalloc
def _remember_pole(j: int, z: Arr, tracked: Arr, parents: Arr, ik_child: Arr,
                   lengths: Arr, pole: Arr, ik_res: Arr, bi: int, tau: float,
                   rate: float) -> None:  # fmt: skip
    """Joint ``j`` seen with its parent and IK child: remember the side the chain bends to and
    (``tau`` > 0: an exponential average over about ``tau`` s, ``rate`` = 1 − e^(−dt/tau) this
    frame) how far the joint sits from the IK's answer, along the line and away from it, and
    the reach and the joint's own place (along, away) as seen."""
    c0, pj = ik_child[j, 0], parents[j]
    if not (c0 >= 0 and tracked[j] and tracked[c0] and tracked[pj]):
        return
    ax, ay, az, d = unit(z[c0, 0] - z[pj, 0], z[c0, 1] - z[pj, 1], z[c0, 2] - z[pj, 2])
    ox, oy, oz = z[j, 0] - z[pj, 0], z[j, 1] - z[pj, 1], z[j, 2] - z[pj, 2]
    dot = ox * ax + oy * ay + oz * az
    wx, wy, wz, n = unit(ox - dot * ax, oy - dot * ay, oz - dot * az)
    if n > 0.01:
        pole[bi, j, 0], pole[bi, j, 1], pole[bi, j, 2] = wx, wy, wz
    if not (tau > 0 and d > 1e-6 and not math.isnan(lengths[j] + lengths[c0])):
        return
    h, radius, _ = _ik_circle(d, lengths[j], lengths[c0])
    for k, seen in ((0, dot - h), (1, n - radius), (2, d), (3, dot), (4, n)):
        old = ik_res[bi, j, k]
        ik_res[bi, j, k] = seen if math.isnan(old) else old + rate * (seen - old)


@jit_noalloc
def _fuse(zk: float, w_z: float, ik_k: float, w_ik: float, total: float) -> float:
    """One coordinate of the inverse-variance blend of a measurement and an IK position."""
    zk = zk if not math.isnan(zk) else 0.0
    ik_k = ik_k if not math.isnan(ik_k) else 0.0
    return zk * (w_z / total) + ik_k * (w_ik / total)


@jit_noalloc
def _ik_fuse(j: int, z: Arr, ax: float, ay: float, az: float, tracked: Arr,
             lengths: Arr, ik_child: Arr, b: Arr, v: Arr, bi: int, dt: float,
             pole: Arr, ik_res: Arr, prm: Arr, r: float, zx: float, zy: float,
             zz: float) -> tuple[float, float, float, float]:  # fmt: skip
    """Two-bone IK for an untracked joint ``j`` with a tracked child, fused with the
    measurement ``z*`` (of variance ``r``) by inverse variance; returns the fused variance and
    measurement (``r`` and ``z*`` if no IK). The anchor is ``a*``.

    The joint lies on the circle where its bone's sphere about the parent meets the child bone's
    sphere about the child, at the side the chain bent to when last seen (else the prediction's);
    a child out of reach puts it on the line. Near full stretch the bend is ill-conditioned: the
    noise grows by how far the joint moves if the reach is off by ``ik_slack`` of the chain.
    With ``ik_hold_m``, the joint's place as seen weighs against that answer while the reach
    has changed little since (see :class:`~skelfix.methods.skelfix.params.SkelfixParams`).
    """
    child = -1
    for q in range(ik_child.shape[1]):
        c = ik_child[j, q]
        if c >= 0 and tracked[c]:
            child = c
            break
    if child < 0:
        return r, zx, zy, zz
    l1, l2 = lengths[j], lengths[child]
    ux, uy, uz, d = unit(z[child, 0] - ax, z[child, 1] - ay, z[child, 2] - az)
    gx = ax + b[bi, j, 0] + v[bi, j, 0] * dt
    gy = ay + b[bi, j, 1] + v[bi, j, 1] * dt
    gz = az + b[bi, j, 2] + v[bi, j, 2] * dt
    if not (not _nan3(gx, gy, gz) and not math.isnan(l1) and not math.isnan(l2) and d > 1e-6):
        return r, zx, zy, zz
    h, radius, reach = _ik_circle(d, l1, l2)
    dh = 0.5 * (1 - (l1 * l1 - l2 * l2) / max(d * d, 1e-12))
    drdd = abs(h * dh) / max(radius, 1e-9)
    spread = min(radius, drdd * prm[_I_IK_SLACK] * (l1 + l2))
    if prm[_I_IK_RESIDUAL] > 0 and child == ik_child[j, 0] and not math.isnan(ik_res[bi, j, 0]):
        h, radius = h + ik_res[bi, j, 0], max(radius + ik_res[bi, j, 1], 0.0)  # as last seen
        hold = prm[_I_IK_HOLD]
        if hold > 0:
            # Where it was seen, in the chain's frame, against the IK's answer: the IK weighs in
            # as the reach changes (equally at a change of ik_hold_m).
            change = d - ik_res[bi, j, 2]
            w = change * change / (change * change + hold * hold)
            h = w * h + (1 - w) * ik_res[bi, j, 3] * d / max(ik_res[bi, j, 2], 1e-9)
            radius = w * radius + (1 - w) * ik_res[bi, j, 4]
    cx, cy, cz = ax + h * ux, ay + h * uy, az + h * uz  # the circle's centre
    if _seen_at(pole, bi, j):
        sx, sy, sz = pole[bi, j, 0], pole[bi, j, 1], pole[bi, j, 2]
    else:
        sx, sy, sz = gx - cx, gy - cy, gz - cz
    dot = sx * ux + sy * uy + sz * uz
    sx, sy, sz = sx - dot * ux, sy - dot * uy, sz - dot * uz
    wn = norm(sx, sy, sz)
    dn = wn if wn > 1e-9 else 1.0
    if wn > 1e-6:
        cx, cy, cz = cx + radius * sx / dn, cy + radius * sy / dn, cz + radius * sz / dn
    sig_ik = prm[_I_NOISE_IK] + (spread if reach else 0.0)
    if _nan3(cx, cy, cz):
        return r, zx, zy, zz
    w_ik = 1.0 / sig_ik**2
    w_z = 1.0 / r if not math.isnan(r) else 0.0
    total = max(w_ik + w_z, 1e-300)
    return (
        float(1.0 / total),
        _fuse(zx, w_z, cx - ax, w_ik, total),
        _fuse(zy, w_z, cy - ay, w_ik, total),
        _fuse(zz, w_z, cz - az, w_ik, total),
    )


@jit_noalloc
def _found_pull(since: float, prm: Arr) -> float:
    """How far (a share) a tracked joint's update may go towards the camera ``since`` s after
    it was found again: ``found_again_pull`` that first frame, rising evenly to 1 (no limit)
    over ``found_again_s``; 1 after that, or where it was never found again (NaN)."""
    glide, pull = float(prm[_I_FOUND_S]), float(prm[_I_FOUND_PULL])
    if not since <= glide:
        return 1.0
    return pull + (1.0 - pull) * since / glide if glide > 0 else pull


@jit_noalloc
def _project(b: Arr, v: Arr, bi: int, j: int, length: float) -> None:
    """Estimate projection: the bone vector onto its length, its velocity across the bone."""
    ux, uy, uz, _ = unit(b[bi, j, 0], b[bi, j, 1], b[bi, j, 2])
    vr = v[bi, j, 0] * ux + v[bi, j, 1] * uy + v[bi, j, 2] * uz
    b[bi, j, 0], b[bi, j, 1], b[bi, j, 2] = ux * length, uy * length, uz * length
    v[bi, j, 0], v[bi, j, 1], v[bi, j, 2] = (
        v[bi, j, 0] - vr * ux,
        v[bi, j, 1] - vr * uy,
        v[bi, j, 2] - vr * uz,
    )


@jit_noalloc
def _learn_residuals(
    z: Arr, tracked: Arr, out: Arr, bi: int, res: Arr, fit_w: Arr, rate: float, gate: float
) -> None:
    """The camera's own placement of each tracked joint, as the tree fit takes it: ``res``
    ``(B, J, 3)`` moves by ``rate`` towards the measurement's miss of the output (a miss that
    differs from ``res`` by ``gate`` or more — a pop, a swap, the filter catching up — is not
    learnt) and stays within ``gate`` of zero; ``fit_w`` ``(B, J)``, how hard the fit pulls on
    each joint, follows at the same rate whether the joint is tracked (1) or not (0), so that
    a joint flickering in and out of view does not jerk the skeleton (0 without an output)."""
    for j in range(z.shape[0]):
        if not finite3(out, bi, j):
            fit_w[bi, j] = 0.0
            continue
        fit_w[bi, j] += rate * ((1.0 if tracked[j] else 0.0) - fit_w[bi, j])
        if not tracked[j]:
            continue
        dx = z[j, 0] - out[bi, j, 0] - res[bi, j, 0]
        dy = z[j, 1] - out[bi, j, 1] - res[bi, j, 1]
        dz = z[j, 2] - out[bi, j, 2] - res[bi, j, 2]
        if norm(dx, dy, dz) < gate:
            res[bi, j, 0] += rate * dx
            res[bi, j, 1] += rate * dy
            res[bi, j, 2] += rate * dz
        r = norm(res[bi, j, 0], res[bi, j, 1], res[bi, j, 2])
        if r > gate:
            for k in range(3):
                res[bi, j, k] *= gate / r


@jit_noalloc
def fit_tree(out: Arr, bi: int, res: Arr, fit_w: Arr, order: Arr, parents: Arr, turns: Arr,
             sweeps: int, left: Arr, shift: Arr, acc: Arr) -> None:  # fmt: skip
    """Body ``bi``'s output ``out`` ``(B, J, 3)`` moved towards ``out + res`` at the joints
    where ``fit_w`` ``(B, J)`` > 0, every bone keeping its length: ``sweeps`` passes of
    coordinate descent on the weighted squared misses, the body's translation first (the
    weighted mean miss), then each bone's direction parent before child (the direction that
    best fits the misses of the joints it carries, its subtree moving with it; by as much less
    as the joint's own weight is below 1) where ``turns`` ``(J,)`` says so. ``left``,
    ``shift`` ``(J, 3)`` and ``acc`` ``(J, 5)`` are scratch (its last column: whether the joint
    has an output, worked out once)."""
    n = order.shape[0]
    root = order[0]
    if sweeps <= 0 or not finite3(out, bi, root):
        return
    for j in range(n):
        acc[j, 4] = 1.0 if finite3(out, bi, j) else 0.0
        w = fit_w[bi, j] * acc[j, 4]
        for k in range(3):
            left[j, k] = res[bi, j, k] if w > 0 else 0.0
    for _ in range(sweeps):
        # Each joint's weighted miss and weight, summed over the joints it carries.
        for j in range(n):
            w = fit_w[bi, j] * acc[j, 4]
            acc[j, 0], acc[j, 1], acc[j, 2] = w * left[j, 0], w * left[j, 1], w * left[j, 2]
            acc[j, 3] = w
        for idx in range(n - 1, 0, -1):
            j = order[idx]
            for k in range(4):
                acc[parents[j], k] += acc[j, k]
        w = acc[root, 3]
        for k in range(3):
            shift[root, k] = acc[root, k] / w if w > 0 else 0.0
        for idx in range(1, n):
            j = order[idx]
            pj = parents[j]
            sx, sy, sz = shift[pj, 0], shift[pj, 1], shift[pj, 2]
            w = acc[j, 3]
            if w > 0 and turns[j] and acc[j, 4] > 0:
                bx = out[bi, j, 0] - out[bi, pj, 0]
                by = out[bi, j, 1] - out[bi, pj, 1]
                bz = out[bi, j, 2] - out[bi, pj, 2]
                length = norm(bx, by, bz)
                # The best direction: the bone weighted by the subtree's weight plus its misses
                # once the ancestors' moves are taken off; the misses weighed by the joint's own
                # weight (a joint the camera does not see now is the IK's and the filters').
                own = fit_w[bi, j]
                vx = w * bx + own * (acc[j, 0] - w * sx)
                vy = w * by + own * (acc[j, 1] - w * sy)
                vz = w * bz + own * (acc[j, 2] - w * sz)
                ux, uy, uz, vn = unit(vx, vy, vz)
                if vn > 1e-9 and length > 1e-9:
                    sx += ux * length - bx
                    sy += uy * length - by
                    sz += uz * length - bz
            shift[j, 0], shift[j, 1], shift[j, 2] = sx, sy, sz
        for j in range(n):
            if acc[j, 4] > 0:
                for k in range(3):
                    out[bi, j, k] += shift[j, k]
                    left[j, k] -= shift[j, k]


@jit_noalloc
def _load(positions: Arr, states: Arr, bi: int, z: Arr, st: Arr) -> None:
    """Body ``bi``'s frame: a point with any coordinate not finite is missing (NaN)."""
    for j in range(z.shape[0]):
        fin = finite3(positions, bi, j)
        for k in range(3):
            z[j, k] = positions[bi, j, k] if fin else math.nan
        st[j] = states[bi, j]


@jit_kernel
def tracker_kernel(
    t: Arr, positions: Arr, states: Arr, active: Arr, out: Arr, prov: Arr, prm: Arr,
    order: Arr, parents: Arr, mirror: Arr, ik_child: Arr,
    pair_l: Arr, pair_r: Arr, pair_group: Arr, root_kids: Arr, prior: Arr, trunk: Arr,
    feet: Arr, fit_turns: Arr, b_s: Arr, v_s: Arr, cov: Arr, alive: Arr, t_last: Arr,
    t_root: Arr, t_seen: Arr, t_found: Arr, len_sum: Arr, len_n: Arr, t_learn: Arr,
    r_var: Arr, innov: Arr, swap_run: Arr, pole: Arr, ik_res: Arr, fit_res: Arr, fit_w: Arr,
    fixed: Arr, has_fixed: bool, last_var: Arr, last_swapped: Arr,
    pts: Arr, st: Arr, lengths: Arr, flags: Arr, sums: Arr, acc: Arr,
) -> None:  # fmt: skip
    """One frame for ``B`` bodies: ``t`` ``(B,)`` s, ``positions`` ``(B, J, 3)`` m, ``states``
    ``(B, J)``; for the bodies where ``active`` ``(B,)`` (the others are left as they are) the
    state arrays are updated in place, ``out``/``prov`` written, and per joint the filter
    variance ``last_var`` and whether its measurement was exchanged. ``pts``
    ``(3, J, 3)``, ``st``, ``lengths``, ``flags`` ``(5, J)``, ``sums`` ``(4, groups)`` and
    ``acc`` ``(J, 5)`` are the caller's scratch: compiled without reference counting, the kernel
    makes no array.

    Longer than the house's ~80 lines on purpose: it is the frame's order of steps (load, swap
    repair, lengths, root, every bone parent before child, tree fit, provenance), each step a named
    helper above, kept in one place so that the order reads as the package docstring states it.
    """
    n_bodies, n_joints = states.shape
    root = order[0]
    symmetric, constrain = prm[_I_SYMMETRIC] > 0, prm[_I_CONSTRAIN] > 0
    use_inf, use_ik, adapt = prm[_I_USE_INFERRED] > 0, prm[_I_USE_IK] > 0, prm[_I_ADAPT] > 0
    z, pred_b, pred = pts[0], pts[1], pts[2]
    swapped, tracked, inferred, guessed, gliding = flags[0], flags[1], flags[2], flags[3], flags[4]
    cos_gate = math.cos(math.radians(prm[_I_INFERRED_GATE]))
    for bi in range(n_bodies):
        if not active[bi]:
            continue
        _load(positions, states, bi, z, st)
        for j in range(n_joints):
            swapped[j] = False
        dt = max(t[bi] - t_last[bi] if not math.isnan(t_last[bi]) else 0.0, 0.0)
        coast = math.exp(-dt / prm[_I_COAST_TAU])  # per frame, not per joint
        ik_rate = 1.0 - math.exp(-dt / prm[_I_IK_RESIDUAL]) if prm[_I_IK_RESIDUAL] > 0 else 0.0
        body_lengths(len_sum, len_n, bi, mirror, symmetric, fixed, has_fixed, prior,
                     prm[_I_PRIOR_W], trunk, 2 * prm[_I_NOISE_TRACKED] ** 2, prm[_I_SPREAD],
                     prm[_I_SYM_TOL], lengths)  # fmt: skip
        predicted_tree(b_s, v_s, bi, dt, lengths, order, parents, constrain, pred_b, pred)
        if swap_run.shape[1] > 0:
            side_on = _side_on(pred, trunk, root, prm[_I_SWAP_FACING])
            _repair_swaps(z, st, pred, pair_l, pair_r, pair_group, swap_run, bi,
                          prm[_I_SWAP_RATIO], prm[_I_SWAP_MAX], feet, prm[_I_SWAP_FEET],
                          side_on, swapped, sums)  # fmt: skip
        for j in range(n_joints):
            seen = _seen(z, j)
            tracked[j] = seen and st[j] == S_TRACKED
            inferred[j] = seen and st[j] == S_INFERRED and use_inf
            # Found again (tracked, last tracked before the gap) starts a glide to the camera
            # (found_again_s); while it lasts the joint's filter lags the camera on purpose.
            if tracked[j] and t[bi] - t_seen[bi, j] > _GAP_FRAMES * dt:
                t_found[bi, j] = t[bi]
            gliding[j] = tracked[j] and t[bi] - t_found[bi, j] <= prm[_I_FOUND_S]
        # Known from guesses alone: never tracked since the body appeared, nor any joint below
        # (a joint that carries a tracked one is placed by it, and its lag would be theirs).
        for j in range(n_joints):
            guessed[j] = math.isnan(t_seen[bi, j]) and not tracked[j]
        for idx in range(n_joints - 1, 0, -1):
            if not guessed[order[idx]]:
                guessed[parents[order[idx]]] = False
        # New samples change the lengths; none (most frames, once learnt) leave them as they are.
        learnt = not has_fixed and _sample_lengths(
            z, tracked, gliding, b_s, v_s, bi, dt, alive, parents, len_sum, len_n, t_learn, prm
        )  # fmt: skip
        if learnt:
            body_lengths(len_sum, len_n, bi, mirror, symmetric, fixed, False, prior,
                         prm[_I_PRIOR_W], trunk, 2 * prm[_I_NOISE_TRACKED] ** 2,
                         prm[_I_SPREAD], prm[_I_SYM_TOL], lengths)  # fmt: skip
        for j in range(n_joints):
            out[bi, j, 0], out[bi, j, 1], out[bi, j, 2] = math.nan, math.nan, math.nan
            prov[bi, j] = P_UNTRACKED
        # The root: measured, or from tracked children minus their predicted bones.
        sig, zx, zy, zz = _root_measurement(z, tracked, inferred, root, root_kids, b_s, v_s, bi,
                                            dt, alive, prm[_I_NOISE_TRACKED], trunk, pred,
                                            prm[_I_WHOLE_BODY] > 0,
                                            prm[_I_FUSE_ROOT] > 0)  # fmt: skip
        alive[bi, root], _ = _filter(
            b_s, v_s, cov, bi, root, zx, zy, zz, sig * sig, dt, prm[_I_ACCEL_ROOT], 1.0, prm,
            alive[bi, root], False, 0.0, coast, 0.0, 0.0, 0.0, 0.0, innov, 1.0,
        )  # fmt: skip
        t_root[bi] = t[bi] if not math.isnan(sig) else t_root[bi]
        if not (t[bi] - t_root[bi] <= prm[_I_ROOT_COAST]):
            alive[bi, root] = False  # unseen too long: the body's output is NaN until seen
        if alive[bi, root] and not math.isnan(b_s[bi, root, 0]):
            for k in range(3):
                out[bi, root, k] = b_s[bi, root, k]
            prov[bi, root] = P_TRACKED if tracked[root] else P_ESTIMATED
        # The other joints, parent before child.
        for idx in range(1, n_joints):
            j = order[idx]
            pj = parents[j]
            length = lengths[j]
            ax, ay, az = out[bi, pj, 0], out[bi, pj, 1], out[bi, pj, 2]  # the anchor
            unseen = t[bi] - t_seen[bi, j]
            r, zx, zy, zz = _bone_measurement(j, z, ax, ay, az, tracked, inferred, length, b_s,
                                              v_s, bi, dt, r_var, prm, unseen,
                                              cos_gate)  # fmt: skip
            # Huber's rule only on a joint tracked the frame before too: one the camera finds
            # again is far from the prediction by the prediction's fault, not the camera's.
            steady = tracked[j] and unseen <= _GAP_FRAMES * dt
            robust = prm[_I_ROBUST] if steady else 0.0
            if tracked[j]:
                t_seen[bi, j] = t[bi]
            if use_ik:
                _remember_pole(j, z, tracked, parents, ik_child, lengths, pole, ik_res, bi,
                               prm[_I_IK_RESIDUAL], ik_rate)  # fmt: skip
                if not tracked[j]:
                    r, zx, zy, zz = _ik_fuse(j, z, ax, ay, az, tracked, lengths, ik_child, b_s,
                                             v_s, bi, dt, pole, ik_res, prm, r, zx, zy,
                                             zz)  # fmt: skip
            # For Huber's rule, the bone as measured: the anchor's miss of the parent's own
            # measurement (none where the parent is not tracked, or the rule is off).
            both = robust > 0 and tracked[pj]
            o0 = ax - z[pj, 0] if both else 0.0
            o1 = ay - z[pj, 1] if both else 0.0
            o2 = az - z[pj, 2] if both else 0.0
            q_share = prm[_I_NEVER_Q] if guessed[j] else 1.0  # its guesses, followed slowly
            # Tracked again after a gap (NaN, never tracked before: not): glides, not jumps.
            pull = _found_pull(t[bi] - t_found[bi, j], prm) if gliding[j] else 1.0
            alive[bi, j], r_var[bi, j] = _filter(
                b_s, v_s, cov, bi, j, zx, zy, zz, r, dt, prm[_I_ACCEL_BONE], q_share, prm,
                alive[bi, j], adapt and tracked[j], r_var[bi, j], coast, robust, o0, o1, o2,
                innov, pull,
            )  # fmt: skip
            if alive[bi, j] and not math.isnan(ax):
                if constrain and not math.isnan(length):
                    _project(b_s, v_s, bi, j, length)
                out[bi, j, 0] = ax + b_s[bi, j, 0]
                out[bi, j, 1] = ay + b_s[bi, j, 1]
                out[bi, j, 2] = az + b_s[bi, j, 2]
                if tracked[j]:
                    prov[bi, j] = P_FITTED if constrain else P_TRACKED
                else:
                    prov[bi, j] = P_ESTIMATED
        if prm[_I_FIT_SWEEPS] > 0:
            tau = prm[_I_FIT_TAU]
            rate = 1.0 - math.exp(-dt / tau) if tau > 0 else 1.0
            _learn_residuals(z, tracked, out, bi, fit_res, fit_w, rate, prm[_I_FIT_GATE])
            fit_tree(out, bi, fit_res, fit_w, order, parents, fit_turns,
                     int(prm[_I_FIT_SWEEPS]), pred_b, pred, acc)  # fmt: skip
        for j in range(n_joints):
            if swapped[j] and _seen_at(out, bi, j):
                prov[bi, j] = P_SWAPPED
            last_var[bi, j] = cov[bi, j, 0] if alive[bi, j] else math.nan
            last_swapped[bi, j] = swapped[j]
        t_last[bi] = t[bi]


@jit_noalloc
def tracker_frames(times: Arr, positions: Arr, states: Arr, present: Arr, f0: int, f1: int,
                   out: Arr, prov: Arr, rest: tuple[Any, ...]) -> None:  # fmt: skip
    """:func:`tracker_kernel` over frames ``f0``..``f1`` of a batch in one compiled call:
    ``times`` and ``present`` ``(B, F)``, ``positions`` ``(F, B, J, 3)``, ``states``
    ``(F, B, J)``; ``out`` ``(B, F, J, 3)`` and ``prov`` ``(B, F, J)`` written where a body is
    present (elsewhere untouched); ``rest``: the kernel's arguments after ``prov``."""
    for f in range(f0, f1):
        tracker_kernel(times[:, f], positions[f], states[f], present[:, f], out[:, f],
                       prov[:, f], *rest)  # fmt: skip


@jit_noalloc
def traced_frames(times: Arr, positions: Arr, states: Arr, present: Arr, out: Arr, prov: Arr,
                  var: Arr, swapped: Arr, head: tuple[Any, ...],
                  scratch: tuple[Any, ...]) -> None:  # fmt: skip
    """:func:`tracker_kernel` over every frame as :func:`tracker_frames`, each frame's filter
    variances and exchanged joints kept too (``var``, ``swapped`` ``(B, F, J)``; the offline
    smoother fuses by them): ``head``, the kernel's arguments from ``prm`` to its fixed lengths;
    ``scratch``, those after its ``last_swapped`` (mypy cannot count through ``*head``)."""
    for f in range(times.shape[1]):
        tracker_kernel(  # type: ignore[call-arg]
            times[:, f], positions[f], states[f], present[:, f], out[:, f], prov[:, f], *head,
            var[:, f], swapped[:, f], *scratch,
        )  # fmt: skip


@jit_noalloc
def trees(b: Arr, lengths: Arr, order: Arr, parents: Arr, constrain: bool, pred_b: Arr,
          still: Arr, out: Arr) -> None:  # fmt: skip
    """:func:`predicted_tree` of each of ``N`` rows of ``b`` ``(N, J, 3)`` on its ``lengths``
    ``(N, J)``, unmoved (``still``: zeros like ``b``), into ``out`` ``(N, J, 3)``."""
    for i in range(b.shape[0]):
        predicted_tree(b, still, i, 0.0, lengths[i], order, parents, constrain, pred_b, out[i])


@jit_noalloc
def sample_kernel(b: Arr, v: Arr, dt: Arr, len_sum: Arr, len_n: Arr, mirror: Arr,
                  symmetric: bool, fixed: Arr, has_fixed: bool, prior: Arr, prior_w: float,
                  trunk: Arr, sample_var: float, spread: float, sym_tol: float, order: Arr,
                  parents: Arr, constrain: bool, fit_res: Arr, fit_w: Arr, fit_turns: Arr,
                  sweeps: int,
                  lengths: Arr, pred_b: Arr, shift: Arr, acc: Arr,
                  out: Arr) -> None:  # fmt: skip
    """Every body's render-time output ``out`` ``(B, J, 3)``: its lengths
    (:func:`body_lengths`), its tree predicted by ``dt`` ``(B,)`` s (:func:`predicted_tree`)
    and fitted as the last frame was (:func:`fit_tree`: ``fit_res``, ``fit_w``, ``fit_turns``
    and ``sweeps``); ``lengths`` ``(J,)``, ``pred_b``, ``shift`` ``(J, 3)``
    and ``acc`` ``(J, 5)``: scratch."""
    for bi in range(b.shape[0]):
        body_lengths(len_sum, len_n, bi, mirror, symmetric, fixed, has_fixed, prior, prior_w,
                     trunk, sample_var, spread, sym_tol, lengths)  # fmt: skip
        predicted_tree(b, v, bi, dt[bi], lengths, order, parents, constrain, pred_b, out[bi])
        fit_tree(out, bi, fit_res, fit_w, order, parents, fit_turns, sweeps, pred_b, shift, acc)
