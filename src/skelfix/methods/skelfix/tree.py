"""The ``skelfix`` kernel's tree: the body predicted parent before child, each bone put on its
length, and the tree fit to the camera's tracked joints.
"""

from __future__ import annotations

import math

from ...model.jit import (
    Arr,
    jit_noalloc,
)
from ...model.vec3 import finite3, norm, unit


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
def project_bone(b: Arr, v: Arr, bi: int, j: int, length: float) -> None:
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
def learn_residuals(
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
