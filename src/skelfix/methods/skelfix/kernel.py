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
from ...model.vec3 import finite3
from .ik import ik_fuse, remember_pole
from .indices import (
    I_ACCEL_BONE,
    I_ACCEL_ROOT,
    I_ADAPT,
    I_COAST_TAU,
    I_CONSTRAIN,
    I_FIT_GATE,
    I_FIT_SWEEPS,
    I_FIT_TAU,
    I_FOUND_S,
    I_FUSE_ROOT,
    I_IK_RESIDUAL,
    I_INFERRED_GATE,
    I_LEN_BIAS,
    I_LIMITS,
    I_NEVER_Q,
    I_NOISE_TRACKED,
    I_PRIOR_W,
    I_ROBUST,
    I_ROOT_COAST,
    I_SPREAD,
    I_SWAP_FACING,
    I_SWAP_FEET,
    I_SWAP_MAX,
    I_SWAP_RATIO,
    I_SYM_TOL,
    I_SYMMETRIC,
    I_USE_IK,
    I_USE_INFERRED,
    I_WHOLE_BODY,
)
from .lengths import DEFAULT_HEIGHT_M, body_lengths, sample_lengths
from .limits import limit_thigh
from .measure import bone_measurement, filter_joint, found_pull, root_measurement
from .points import is_seen, is_seen_at
from .swaps import facing_side_on, repair_swaps
from .tree import fit_tree, learn_residuals, predicted_tree, project_bone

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


#: a joint last tracked more than this many frames ago comes back after a gap (else it was
#: tracked the frame before: a dropped frame or two of time jitter is no gap)
_GAP_FRAMES = 1.5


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
    feet: Arr, fit_turns: Arr, limbs: Arr, b_s: Arr, v_s: Arr, cov: Arr, alive: Arr, t_last: Arr,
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
    repair, lengths, root, every bone parent before child with its joint limits, tree fit,
    provenance), each step a named
    helper above, kept in one place so that the order reads as the package docstring states it.
    """
    n_bodies, n_joints = states.shape
    root = order[0]
    symmetric, constrain = prm[I_SYMMETRIC] > 0, prm[I_CONSTRAIN] > 0
    use_inf, use_ik, adapt = prm[I_USE_INFERRED] > 0, prm[I_USE_IK] > 0, prm[I_ADAPT] > 0
    z, pred_b, pred = pts[0], pts[1], pts[2]
    swapped, tracked, inferred, guessed, gliding = flags[0], flags[1], flags[2], flags[3], flags[4]
    cos_gate = math.cos(math.radians(prm[I_INFERRED_GATE]))
    limit = prm[I_LIMITS] > 0 and limbs.shape[0] == 6
    for bi in range(n_bodies):
        if not active[bi]:
            continue
        _load(positions, states, bi, z, st)
        for j in range(n_joints):
            swapped[j] = False
        dt = max(t[bi] - t_last[bi] if not math.isnan(t_last[bi]) else 0.0, 0.0)
        coast = math.exp(-dt / prm[I_COAST_TAU])  # per frame, not per joint
        ik_rate = 1.0 - math.exp(-dt / prm[I_IK_RESIDUAL]) if prm[I_IK_RESIDUAL] > 0 else 0.0
        body_lengths(len_sum, len_n, bi, mirror, symmetric, fixed, has_fixed, prior,
                     prm[I_PRIOR_W], 2 * prm[I_NOISE_TRACKED] ** 2, prm[I_SPREAD],
                     prm[I_SYM_TOL], prm[I_LEN_BIAS] ** 2, lengths)  # fmt: skip
        predicted_tree(b_s, v_s, bi, dt, lengths, order, parents, constrain, pred_b, pred)
        if swap_run.shape[1] > 0:
            side_on = facing_side_on(pred, trunk, root, prm[I_SWAP_FACING])
            repair_swaps(z, st, pred, pair_l, pair_r, pair_group, swap_run, bi,
                         prm[I_SWAP_RATIO], prm[I_SWAP_MAX], feet, prm[I_SWAP_FEET],
                         side_on, swapped, sums)  # fmt: skip
        for j in range(n_joints):
            seen = is_seen(z, j)
            tracked[j] = seen and st[j] == S_TRACKED
            inferred[j] = seen and st[j] == S_INFERRED and use_inf
            # Found again (tracked, last tracked before the gap) starts a glide to the camera
            # (found_again_s); while it lasts the joint's filter lags the camera on purpose.
            if tracked[j] and t[bi] - t_seen[bi, j] > _GAP_FRAMES * dt:
                t_found[bi, j] = t[bi]
            gliding[j] = tracked[j] and t[bi] - t_found[bi, j] <= prm[I_FOUND_S]
        # Known from guesses alone: never tracked since the body appeared, nor any joint below
        # (a joint that carries a tracked one is placed by it, and its lag would be theirs).
        for j in range(n_joints):
            guessed[j] = math.isnan(t_seen[bi, j]) and not tracked[j]
        for idx in range(n_joints - 1, 0, -1):
            if not guessed[order[idx]]:
                guessed[parents[order[idx]]] = False
        # New samples change the lengths; none (most frames, once learnt) leave them as they are.
        learnt = not has_fixed and sample_lengths(
            z, tracked, gliding, b_s, v_s, bi, dt, alive, parents, len_sum, len_n, t_learn, prm
        )  # fmt: skip
        if learnt:
            body_lengths(len_sum, len_n, bi, mirror, symmetric, fixed, False, prior,
                         prm[I_PRIOR_W], 2 * prm[I_NOISE_TRACKED] ** 2,
                         prm[I_SPREAD], prm[I_SYM_TOL], prm[I_LEN_BIAS] ** 2,
                         lengths)  # fmt: skip
        for j in range(n_joints):
            out[bi, j, 0], out[bi, j, 1], out[bi, j, 2] = math.nan, math.nan, math.nan
            prov[bi, j] = P_UNTRACKED
        # The root: measured, or from tracked children minus their predicted bones.
        sig, zx, zy, zz = root_measurement(z, tracked, inferred, root, root_kids, b_s, v_s, bi,
                                           dt, alive, prm[I_NOISE_TRACKED], trunk, pred,
                                           prm[I_WHOLE_BODY] > 0,
                                           prm[I_FUSE_ROOT] > 0, parents, lengths)  # fmt: skip
        alive[bi, root], _ = filter_joint(
            b_s, v_s, cov, bi, root, zx, zy, zz, sig * sig, dt, prm[I_ACCEL_ROOT], 1.0, prm,
            alive[bi, root], False, 0.0, coast, 0.0, 0.0, 0.0, 0.0, innov, 1.0,
        )  # fmt: skip
        t_root[bi] = t[bi] if not math.isnan(sig) else t_root[bi]
        if not (t[bi] - t_root[bi] <= prm[I_ROOT_COAST]):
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
            r, zx, zy, zz = bone_measurement(j, z, ax, ay, az, tracked, inferred, length, b_s,
                                             v_s, bi, dt, r_var, prm, unseen,
                                             cos_gate)  # fmt: skip
            # Huber's rule only on a joint tracked the frame before too: one the camera finds
            # again is far from the prediction by the prediction's fault, not the camera's.
            steady = tracked[j] and unseen <= _GAP_FRAMES * dt
            robust = prm[I_ROBUST] if steady else 0.0
            if tracked[j]:
                t_seen[bi, j] = t[bi]
            if use_ik:
                remember_pole(j, z, tracked, parents, ik_child, lengths, pole, ik_res, bi,
                              prm[I_IK_RESIDUAL], ik_rate)  # fmt: skip
                if not tracked[j]:
                    r, zx, zy, zz = ik_fuse(j, z, ax, ay, az, tracked, lengths, ik_child, b_s,
                                            v_s, bi, dt, pole, ik_res, prm, r, zx, zy,
                                            zz)  # fmt: skip
            # For Huber's rule, the bone as measured: the anchor's miss of the parent's own
            # measurement (none where the parent is not tracked, or the rule is off).
            both = robust > 0 and tracked[pj]
            o0 = ax - z[pj, 0] if both else 0.0
            o1 = ay - z[pj, 1] if both else 0.0
            o2 = az - z[pj, 2] if both else 0.0
            q_share = prm[I_NEVER_Q] if guessed[j] else 1.0  # its guesses, followed slowly
            # Tracked again after a gap (NaN, never tracked before: not): glides, not jumps.
            pull = found_pull(t[bi] - t_found[bi, j], prm) if gliding[j] else 1.0
            alive[bi, j], r_var[bi, j] = filter_joint(
                b_s, v_s, cov, bi, j, zx, zy, zz, r, dt, prm[I_ACCEL_BONE], q_share, prm,
                alive[bi, j], adapt and tracked[j], r_var[bi, j], coast, robust, o0, o1, o2,
                innov, pull,
            )  # fmt: skip
            if alive[bi, j] and not math.isnan(ax):
                if constrain and not math.isnan(length):
                    project_bone(b_s, v_s, bi, j, length)
                # A knee with nothing tracked below it is a guess; one the IK places from a
                # tracked ankle has the camera's geometry (the limits would overrule it).
                if (limit and not tracked[j] and (j == limbs[4] or j == limbs[5])
                        and not (ik_child[j, 0] >= 0 and tracked[ik_child[j, 0]])):  # fmt: skip
                    limit_thigh(b_s, v_s, bi, j, 1.0 if j == limbs[5] else -1.0, pred, limbs)
                out[bi, j, 0] = ax + b_s[bi, j, 0]
                out[bi, j, 1] = ay + b_s[bi, j, 1]
                out[bi, j, 2] = az + b_s[bi, j, 2]
                if tracked[j]:
                    prov[bi, j] = P_FITTED if constrain else P_TRACKED
                else:
                    prov[bi, j] = P_ESTIMATED
        if prm[I_FIT_SWEEPS] > 0:
            tau = prm[I_FIT_TAU]
            rate = 1.0 - math.exp(-dt / tau) if tau > 0 else 1.0
            learn_residuals(z, tracked, out, bi, fit_res, fit_w, rate, prm[I_FIT_GATE])
            fit_tree(out, bi, fit_res, fit_w, order, parents, fit_turns,
                     int(prm[I_FIT_SWEEPS]), pred_b, pred, acc)  # fmt: skip
        for j in range(n_joints):
            if swapped[j] and is_seen_at(out, bi, j):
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
                  sample_var: float, spread: float, sym_tol: float, bias_var: float, order: Arr,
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
                     sample_var, spread, sym_tol, bias_var, lengths)  # fmt: skip
        predicted_tree(b, v, bi, dt[bi], lengths, order, parents, constrain, pred_b, out[bi])
        fit_tree(out, bi, fit_res, fit_w, order, parents, fit_turns, sweeps, pred_b, shift, acc)
