"""The ``skelfix`` kernel's measurements and filter: the root's and each bone's measurement, the
manoeuvre rule, a joint found again, and the constant-velocity filter of one point.
"""

from __future__ import annotations

import math

from ...model.jit import (
    Arr,
    jit_noalloc,
)
from ...model.vec3 import unit
from ..cv import cv_predict, cv_start, cv_update
from .indices import (
    I_ADAPT,
    I_ADAPT_RATE,
    I_FOUND_PULL,
    I_FOUND_S,
    I_INFERRED_DECAY,
    I_INFERRED_GATE,
    I_INFERRED_GATE_S,
    I_INIT_SPEED,
    I_MANEUVER,
    I_MANEUVER_GAIN,
    I_NOISE_INFERRED,
    I_NOISE_TRACKED,
    I_SPEED_GAIN,
)
from .points import is_seen, nan3

#: a manoeuvre's two innovations point the same way: within 60 degrees (cosine 0.5)
_MANEUVER_COS = 0.5


#: σ (m) of a root the camera only inferred
_SIGMA_ROOT_INFERRED = 0.03


@jit_noalloc
def filter_joint(b: Arr, v: Arr, cov: Arr, bi: int, j: int, z0: float, z1: float, z2: float,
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
    has = not math.isnan(r) and not nan3(z0, z1, z2)
    decay = 1.0 if has else coast
    vx, vy, vz = v[bi, j, 0], v[bi, j, 1], v[bi, j, 2]
    q = (q0 + prm[I_SPEED_GAIN] * (vx * vx + vy * vy + vz * vz)) * q_share
    cv_predict(b, v, cov, bi, j, dt, q, decay)
    if has and alive:
        if pull < 1:
            r = max(r, cov[bi, j, 0] * (1 - pull) / pull)
        i0, i1, i2 = z0 - b[bi, j, 0], z1 - b[bi, j, 1], z2 - b[bi, j, 2]
        if adapt:
            # Innovation spread per axis minus the prediction's share: the joint's noise.
            est = (i0 * i0 + i1 * i1 + i2 * i2) / 3 - cov[bi, j, 0]
            floor, ceil = (0.5 * prm[I_NOISE_TRACKED]) ** 2, (8 * prm[I_NOISE_TRACKED]) ** 2
            if est < ceil:
                r_var = r_var + prm[I_ADAPT_RATE] * (min(max(est, floor), ceil) - r_var)
        if prm[I_MANEUVER] > 0 and maneuver(innov, bi, j, i0, i1, i2, cov[bi, j, 0] + r,
                                            prm[I_MANEUVER]):  # fmt: skip
            # The variances only (p00, p11; p01 as it was): the matrix stays a covariance, and
            # the velocity is not pulled harder than the position (a step then overshoots less).
            cov[bi, j, 0] *= prm[I_MANEUVER_GAIN]
            cov[bi, j, 2] *= prm[I_MANEUVER_GAIN]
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
            cv_start(b, v, cov, bi, j, z0, z1, z2, r, prm[I_INIT_SPEED] ** 2)
            alive = True
    return alive, r_var


@jit_noalloc
def maneuver(innov: Arr, bi: int, j: int, i0: float, i1: float, i2: float, s: float,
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
def root_measurement(z: Arr, tracked: Arr, inferred: Arr, root: int,
                     root_kids: Arr, b: Arr, v: Arr, bi: int, dt: float,
                     alive: Arr, noise: float, trunk: Arr, pred: Arr,
                     whole: bool, fuse: bool, parents: Arr,
                     lengths: Arr) -> tuple[float, float, float, float]:  # fmt: skip
    """The root's σ (NaN: none) and measurement: as the camera gave it, else the mean of its
    tracked children minus their predicted bones (σ 2·``noise``); with ``fuse``, an inferred
    root's guess and that mean blended by inverse variance (a root the camera only guesses,
    out of its view, is where its tracked children put it more than where the guess drifts).
    With ``whole``, every tracked ``trunk``
    joint also places the root (its position minus its predicted offset from the root,
    ``pred`` the predicted tree): the body's translation from the whole trunk, not from one
    joint the camera may see poorly. A root neither measured nor yet alive (a camera that never
    shows the pelvis: an upper-body capture) starts below a tracked child, along the line from
    that child's own tracked child, at its bone's length (the paper's rule: the average length
    along the last direction), so that the joints the camera tracks come out from the first
    frame."""
    sig = noise if tracked[root] else (_SIGMA_ROOT_INFERRED if inferred[root] else math.nan)
    zx, zy, zz = z[root, 0], z[root, 1], z[root, 2]
    if whole and alive[bi, root] and is_seen(pred, root):
        w_sum = 1.0 / (sig * sig) if not math.isnan(sig) else 0.0
        ax = zx * w_sum if w_sum > 0 else 0.0
        ay = zy * w_sum if w_sum > 0 else 0.0
        az = zz * w_sum if w_sum > 0 else 0.0
        w_one = 1.0 / (2 * noise) ** 2  # a trunk joint's: its noise and its predicted bones'
        for q in range(trunk.shape[0]):
            c = trunk[q]
            if not (tracked[c] and alive[bi, c] and is_seen(pred, c)):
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
    if math.isnan(sig) and not alive[bi, root]:
        for q in range(root_kids.shape[0]):
            c = root_kids[q]
            if not tracked[c] or math.isnan(lengths[c]):
                continue
            for g in range(z.shape[0]):
                if g == c or parents[g] != c or not tracked[g]:
                    continue
                ux, uy, uz, n = unit(z[c, 0] - z[g, 0], z[c, 1] - z[g, 1], z[c, 2] - z[g, 2])
                if n > 0:
                    length = lengths[c]
                    return (2 * noise, z[c, 0] + ux * length, z[c, 1] + uy * length,
                            z[c, 2] + uz * length)  # fmt: skip
    return sig, zx, zy, zz


@jit_noalloc
def bone_measurement(j: int, z: Arr, ax: float, ay: float, az: float, tracked: Arr,
                     inferred: Arr, length: float, b: Arr, v: Arr, bi: int,
                     dt: float, r_var: Arr, prm: Arr, unseen_s: float,
                     cos_gate: float) -> tuple[float, float, float, float]:  # fmt: skip
    """Bone ``j``'s variance (NaN: none) and measurement (joint minus its parent's output,
    the anchor ``a*``): tracked as measured; inferred as a direction at the bone's length,
    refused beyond ``inferred_gate_deg`` (its cosine ``cos_gate``) of the predicted bone while the
    joint was tracked within ``inferred_gate_s`` (never tracked: a guess against guesses, not), its
    σ growing by one ``noise_inferred`` every ``inferred_decay_s`` since the joint was last tracked
    (``unseen_s``; a camera's guess grows stale); first seen inferred, as is."""
    mx, my, mz = z[j, 0] - ax, z[j, 1] - ay, z[j, 2] - az
    inf = inferred[j] and not math.isnan(length)
    if inf and prm[I_INFERRED_GATE] < 180 and unseen_s <= prm[I_INFERRED_GATE_S]:
        ux, uy, uz, _ = unit(mx, my, mz)
        wx, wy, wz, _ = unit(b[bi, j, 0] + v[bi, j, 0] * dt, b[bi, j, 1] + v[bi, j, 1] * dt,
                             b[bi, j, 2] + v[bi, j, 2] * dt)  # fmt: skip
        if wx * ux + wy * uy + wz * uz < cos_gate:
            inf = False
    if tracked[j]:
        var = r_var[bi, j] if prm[I_ADAPT] > 0 else prm[I_NOISE_TRACKED] ** 2
        return float(var), mx, my, mz
    grow = 1.0
    if prm[I_INFERRED_DECAY] > 0 and not math.isnan(unseen_s):
        grow += unseen_s / prm[I_INFERRED_DECAY]
    if inf:
        ux, uy, uz, _ = unit(mx, my, mz)
        return float((prm[I_NOISE_INFERRED] * grow) ** 2), ux * length, uy * length, uz * length
    if inferred[j] and math.isnan(length):
        return float(prm[I_NOISE_INFERRED] ** 2), mx, my, mz
    return math.nan, math.nan, math.nan, math.nan


@jit_noalloc
def found_pull(since: float, prm: Arr) -> float:
    """How far (a share) a tracked joint's update may go towards the camera ``since`` s after
    it was found again: ``found_again_pull`` that first frame, rising evenly to 1 (no limit)
    over ``found_again_s``; 1 after that, or where it was never found again (NaN)."""
    glide, pull = float(prm[I_FOUND_S]), float(prm[I_FOUND_PULL])
    if not since <= glide:
        return 1.0
    return pull + (1.0 - pull) * since / glide if glide > 0 else pull
