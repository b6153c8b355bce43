"""The ``skelfix`` kernel's two-bone IK: a hidden elbow or knee placed from its chain's tracked
ends."""

from __future__ import annotations

import math

from ...model.jit import (
    Arr,
    jit_noalloc,
)
from ...model.vec3 import norm, unit
from .indices import I_IK_HOLD, I_IK_RESIDUAL, I_IK_SLACK, I_NOISE_IK
from .points import is_seen_at, nan3


@jit_noalloc
def ik_circle(d: float, l1: float, l2: float) -> tuple[float, float, bool]:
    """Two-bone IK in the chain's plane: the joint's distance along the parent–child line
    (``d`` apart), its distance from that line, and whether the child is in reach."""
    h = (d * d + l1 * l1 - l2 * l2) / max(2 * d, 1e-9)
    reach = d <= l1 + l2
    h = min(max(h, -l1), l1) if reach else l1
    return h, math.sqrt(max(l1 * l1 - h * h, 0.0)), reach


@jit_noalloc
def remember_pole(j: int, z: Arr, tracked: Arr, parents: Arr, ik_child: Arr,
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
    h, radius, _ = ik_circle(d, lengths[j], lengths[c0])
    for k, seen in ((0, dot - h), (1, n - radius), (2, d), (3, dot), (4, n)):
        old = ik_res[bi, j, k]
        ik_res[bi, j, k] = seen if math.isnan(old) else old + rate * (seen - old)


@jit_noalloc
def fuse_gaussian(zk: float, w_z: float, ik_k: float, w_ik: float, total: float) -> float:
    """One coordinate of the inverse-variance blend of a measurement and an IK position."""
    zk = zk if not math.isnan(zk) else 0.0
    ik_k = ik_k if not math.isnan(ik_k) else 0.0
    return zk * (w_z / total) + ik_k * (w_ik / total)


@jit_noalloc
def ik_fuse(j: int, z: Arr, ax: float, ay: float, az: float, tracked: Arr,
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
    if not (not nan3(gx, gy, gz) and not math.isnan(l1) and not math.isnan(l2) and d > 1e-6):
        return r, zx, zy, zz
    h, radius, reach = ik_circle(d, l1, l2)
    dh = 0.5 * (1 - (l1 * l1 - l2 * l2) / max(d * d, 1e-12))
    drdd = abs(h * dh) / max(radius, 1e-9)
    spread = min(radius, drdd * prm[I_IK_SLACK] * (l1 + l2))
    if prm[I_IK_RESIDUAL] > 0 and child == ik_child[j, 0] and not math.isnan(ik_res[bi, j, 0]):
        h, radius = h + ik_res[bi, j, 0], max(radius + ik_res[bi, j, 1], 0.0)  # as last seen
        hold = prm[I_IK_HOLD]
        if hold > 0:
            # Where it was seen, in the chain's frame, against the IK's answer: the IK weighs in
            # as the reach changes (equally at a change of ik_hold_m).
            change = d - ik_res[bi, j, 2]
            w = change * change / (change * change + hold * hold)
            h = w * h + (1 - w) * ik_res[bi, j, 3] * d / max(ik_res[bi, j, 2], 1e-9)
            radius = w * radius + (1 - w) * ik_res[bi, j, 4]
    cx, cy, cz = ax + h * ux, ay + h * uy, az + h * uz  # the circle's centre
    if is_seen_at(pole, bi, j):
        sx, sy, sz = pole[bi, j, 0], pole[bi, j, 1], pole[bi, j, 2]
    else:
        sx, sy, sz = gx - cx, gy - cy, gz - cz
    dot = sx * ux + sy * uy + sz * uz
    sx, sy, sz = sx - dot * ux, sy - dot * uy, sz - dot * uz
    wn = norm(sx, sy, sz)
    dn = wn if wn > 1e-9 else 1.0
    if wn > 1e-6:
        cx, cy, cz = cx + radius * sx / dn, cy + radius * sy / dn, cz + radius * sz / dn
    sig_ik = prm[I_NOISE_IK] + (spread if reach else 0.0)
    if nan3(cx, cy, cz):
        return r, zx, zy, zz
    w_ik = 1.0 / sig_ik**2
    w_z = 1.0 / r if not math.isnan(r) else 0.0
    total = max(w_ik + w_z, 1e-300)
    return (
        float(1.0 / total),
        fuse_gaussian(zx, w_z, cx - ax, w_ik, total),
        fuse_gaussian(zy, w_z, cy - ay, w_ik, total),
        fuse_gaussian(zz, w_z, cz - az, w_ik, total),
    )
