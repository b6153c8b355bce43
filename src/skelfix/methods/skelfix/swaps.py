"""The ``skelfix`` kernel's swap repair: left and right limbs the camera exchanged, put back."""

from __future__ import annotations

import math

from ...model.jit import (
    S_TRACKED,
    Arr,
    jit_noalloc,
)
from .points import is_seen

#: a limb group is exchanged only when it misses the prediction by more than this per pair (m)
_SWAP_MIN_MISS = 0.05


#: swap repair believes the camera while it exchanged over this share of its recent frames
_SWAP_LOCKED = 0.9


@jit_noalloc
def facing_reach(z: Arr, a: int, c: int, fx: float, fz: float) -> float:
    """How far (m) the step ``fx, fz`` goes the way the left-right line from ``c`` to ``a``
    faces (that line × up; +Y up); NaN where the line is not seen."""
    if not (is_seen(z, a) and is_seen(z, c)):
        return math.nan
    lx, lz = z[a, 0] - z[c, 0], z[a, 2] - z[c, 2]
    norm = math.sqrt(lx * lx + lz * lz)
    if not norm > 0:
        return math.nan
    return float((fx * -lz + fz * lx) / norm)


@jit_noalloc
def feet_reach(z: Arr, st: Arr, feet: Arr, g: int, pair_l: Arr, pair_r: Arr,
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
        if not (st[f] == S_TRACKED and st[a] == S_TRACKED and is_seen(z, f) and is_seen(z, a)):
            return math.nan, math.nan
        r = facing_reach(z, pair_l[q], pair_r[q], z[f, 0] - z[a, 0], z[f, 2] - z[a, 2])
        if math.isnan(r):
            return math.nan, math.nan
        lo, hi = min(lo, r), max(hi, r)
    return lo, hi


@jit_noalloc
def repair_swaps(z: Arr, st: Arr, pred: Arr, pair_l: Arr,
                 pair_r: Arr, pair_group: Arr, swap_run: Arr, bi: int,
                 ratio: float, window: float, feet: Arr, feet_m: float, side_on: bool,
                 swapped: Arr, sums: Arr) -> None:  # fmt: skip
    """Exchange back, in ``z`` and ``st``, while the prediction is ``side_on``
    (:func:`facing_side_on`), the left/right limb groups that fit the prediction clearly better
    swapped (or a little better while the whole body does), unless the group was exchanged in over
    :data:`_SWAP_LOCKED` of its recent frames (``swap_run``: that share, averaged over about
    ``window`` frames): a filter that started on a swapped body repairs nearly every frame,
    interrupted only where the camera swaps too, and must then believe the camera; never a group
    whose own left-right line (its first pair) faces where each tracked foot points, by over
    ``feet_m`` (:func:`feet_reach`). When every group's line faces away from each foot by that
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
        least[g], most = feet_reach(z, st, feet, g, pair_l, pair_r, pair_group)
        mirrored = mirrored and most < -feet_m
    for q in range(pair_l.shape[0]):
        a, c, g = pair_l[q], pair_r[q], pair_group[q]
        if not (is_seen(z, a) and is_seen(z, c) and is_seen(pred, a) and is_seen(pred, c)):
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
def facing_side_on(pred: Arr, trunk: Arr, root: int, limit_deg: float) -> bool:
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
    hips = facing_reach(pred, trunk[6], trunk[7], cx, cz)
    shoulders = facing_reach(pred, trunk[4], trunk[5], cx, cz)
    if math.isnan(hips) or math.isnan(shoulders):
        reach = shoulders if math.isnan(hips) else hips
    else:
        reach = 0.5 * (hips + shoulders)
    if not (to_camera > 0 and not math.isnan(reach)):
        return True
    return bool(reach / to_camera < math.cos(math.radians(limit_deg)))
