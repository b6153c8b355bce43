"""The ``skelfix`` tracker's frame, joint by joint, for numba (optional extra ``skelfix[fast]``).

:class:`skelfix.tracker.SkelfixTracker` is the definition, in numpy; this states the same rules
one body and one joint at a time so that numba can compile them (a live body-frame then costs
microseconds instead of milliseconds). Tests check both give the same output to 1e-9. Settings
arrive packed in a float array, in the order of :data:`PARAM_ORDER`.
"""

from __future__ import annotations

import math

import numpy as np

from ._kernels import _ESTIMATED, _FITTED, _TRACKED, _UNTRACKED, _jit

__all__ = ["PARAM_ORDER", "tracker_kernel"]

#: the order of the settings in the kernel's ``prm`` array (booleans as 0/1)
PARAM_ORDER = (
    "accel_psd_root", "accel_psd_bone", "noise_tracked", "noise_inferred", "coast_tau_s",
    "max_root_coast_s", "init_speed_m_s", "length_warmup", "length_gate", "length_samples",
    "symmetric_lengths", "constrain", "use_inferred", "swap_ratio", "swap_max_frames",
    "adapt_noise", "use_ik", "noise_ik", "ik_slack", "adapt_rate", "speed_gain",
    "inferred_gate_deg",
)  # fmt: skip
# Provenance ``swapped`` and the Kinect states, as plain ints (the other codes: _kernels).
_SWAPPED = 6
_STATE_INFERRED, _STATE_TRACKED = 1, 2


@_jit
def _finite3(a: np.ndarray) -> bool:  # pragma: no cover - compiled
    return not (math.isnan(a[0]) or math.isnan(a[1]) or math.isnan(a[2]))


@_jit
def _norm3(a: np.ndarray) -> float:  # pragma: no cover - compiled
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@_jit
def _unit3(a: np.ndarray, out: np.ndarray) -> float:  # pragma: no cover - compiled
    n = _norm3(a)
    d = n if n > 1e-9 else 1.0
    for k in range(3):
        out[k] = a[k] / d
    return n


@_jit
def _lengths(
    len_sum: np.ndarray,
    len_n: np.ndarray,
    mirror: np.ndarray,
    symmetric: bool,
    fixed: np.ndarray,
    has_fixed: bool,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    for j in range(out.shape[0]):
        if has_fixed:
            out[j] = fixed[j]
            continue
        s, n = len_sum[j], len_n[j]
        if symmetric and mirror[j] != j:
            s, n = s + len_sum[mirror[j]], n + len_n[mirror[j]]
        out[j] = s / max(n, 1e-12) if n > 0 else math.nan


@_jit
def _kalman(
    b: np.ndarray,
    v: np.ndarray,
    cov: np.ndarray,
    z: np.ndarray,
    r: float,
    dt: float,
    q0: float,
    prm: np.ndarray,
    alive: bool,
    adapt: bool,
    r_var: np.ndarray,
    j: int,
) -> bool:  # pragma: no cover - compiled
    """One joint's filter (``cov`` = p00, p01, p11); returns whether it is alive after."""
    has = not math.isnan(r) and _finite3(z)
    decay = 1.0 if has else math.exp(-dt / prm[4])
    q = q0 + prm[20] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    for k in range(3):
        b[k] = b[k] + v[k] * dt
        v[k] = v[k] * decay
    p00 = cov[0] + dt * (2 * cov[1] + dt * cov[2]) + q * dt**3 / 3
    p01 = (cov[1] + dt * cov[2] + q * dt**2 / 2) * decay
    p11 = (cov[2] + q * dt) * decay**2
    rr = r if has else 1.0
    if has and alive:
        s = p00 + rr
        k0, k1 = p00 / s, p01 / s
        i0, i1, i2 = z[0] - b[0], z[1] - b[1], z[2] - b[2]
        if adapt:
            est = (i0 * i0 + i1 * i1 + i2 * i2) / 3 - p00
            floor, ceil = (0.5 * prm[2]) ** 2, (8 * prm[2]) ** 2
            if est < ceil:
                r_var[j] = r_var[j] + prm[19] * (min(max(est, floor), ceil) - r_var[j])
        b[0], b[1], b[2] = b[0] + k0 * i0, b[1] + k0 * i1, b[2] + k0 * i2
        v[0], v[1], v[2] = v[0] + k1 * i0, v[1] + k1 * i1, v[2] + k1 * i2
        p11 = p11 - k1 * p01
        p01 = (1 - k0) * p01
        p00 = (1 - k0) * p00
    elif has:
        for k in range(3):
            b[k] = z[k]
            v[k] = 0.0
        p00, p01, p11 = rr, 0.0, prm[6] ** 2
        alive = True
    cov[0], cov[1], cov[2] = p00, p01, p11
    return alive


@_jit
def tracker_kernel(
    t: np.ndarray,
    positions: np.ndarray,
    states: np.ndarray,
    prm: np.ndarray,
    order: np.ndarray,
    parents: np.ndarray,
    mirror: np.ndarray,
    ik_child: np.ndarray,
    pair_l: np.ndarray,
    pair_r: np.ndarray,
    pair_group: np.ndarray,
    root_kids: np.ndarray,
    b_s: np.ndarray,
    v_s: np.ndarray,
    p00: np.ndarray,
    p01: np.ndarray,
    p11: np.ndarray,
    alive: np.ndarray,
    t_last: np.ndarray,
    t_root: np.ndarray,
    len_sum: np.ndarray,
    len_n: np.ndarray,
    r_var: np.ndarray,
    swap_run: np.ndarray,
    pole: np.ndarray,
    fixed: np.ndarray,
    has_fixed: bool,
    out: np.ndarray,
    prov: np.ndarray,
    last_var: np.ndarray,
    last_swapped: np.ndarray,
) -> None:  # pragma: no cover - compiled; checked against the numpy version
    n_bodies, n_joints = states.shape
    n_groups = swap_run.shape[1]
    root = order[0]
    symmetric, constrain, use_inf = prm[10] > 0, prm[11] > 0, prm[12] > 0
    adapt_noise, use_ik = prm[15] > 0, prm[16] > 0
    z = np.empty((n_joints, 3))
    st = np.empty(n_joints, dtype=np.int8)
    lengths = np.empty(n_joints)
    pred_b = np.empty((n_joints, 3))
    pred = np.empty((n_joints, 3))
    swapped = np.zeros(n_joints, dtype=np.bool_)
    tracked = np.zeros(n_joints, dtype=np.bool_)
    inferred = np.zeros(n_joints, dtype=np.bool_)
    u = np.empty(3)
    w3 = np.empty(3)
    tmp = np.empty(3)
    zb = np.empty(3)
    cov = np.empty(3)
    keep = np.zeros(max(n_groups, 1))
    swap = np.zeros(max(n_groups, 1))
    n_ok = np.zeros(max(n_groups, 1))
    for bi in range(n_bodies):
        for j in range(n_joints):
            fin = True
            for k in range(3):
                x = positions[bi, j, k]
                if not math.isfinite(x):
                    fin = False
            for k in range(3):
                z[j, k] = positions[bi, j, k] if fin else math.nan
            st[j] = states[bi, j]
            swapped[j] = False
        dt = t[bi] - t_last[bi] if not math.isnan(t_last[bi]) else 0.0
        dt = max(dt, 0.0)
        _lengths(len_sum[bi], len_n[bi], mirror, symmetric, fixed[bi], has_fixed, lengths)
        # The predicted tree (for swap costs).
        for j in range(n_joints):
            for k in range(3):
                pred_b[j, k] = b_s[bi, j, k] + v_s[bi, j, k] * dt
        for idx in range(n_joints):
            j = order[idx]
            if constrain and not math.isnan(lengths[j]):
                _unit3(pred_b[j], u)
                for k in range(3):
                    pred_b[j, k] = u[k] * lengths[j]
            for k in range(3):
                pred[j, k] = pred_b[j, k] if j == root else pred[parents[j], k] + pred_b[j, k]
        # Swap repair.
        if n_groups > 0:
            for g in range(n_groups):
                keep[g], swap[g], n_ok[g] = 0.0, 0.0, 0.0
            for q in range(pair_l.shape[0]):
                a, c, g = pair_l[q], pair_r[q], pair_group[q]
                if not (
                    _finite3(z[a]) and _finite3(z[c]) and _finite3(pred[a]) and _finite3(pred[c])
                ):
                    continue
                n_ok[g] += 1
                for k in range(3):
                    keep[g] += (z[a, k] - pred[a, k]) ** 2 + (z[c, k] - pred[c, k]) ** 2
                    swap[g] += (z[a, k] - pred[c, k]) ** 2 + (z[c, k] - pred[a, k]) ** 2
            keep_all, swap_all = 0.0, 0.0
            for g in range(n_groups):
                keep_all += keep[g]
                swap_all += swap[g]
            body = swap_all < prm[13] * keep_all
            for g in range(n_groups):
                do = (
                    n_ok[g] > 0
                    and (swap[g] < prm[13] * keep[g] or (body and swap[g] < keep[g]))
                    and keep[g] > n_ok[g] * 0.05**2
                    and swap_run[bi, g] < prm[14]
                )
                swap_run[bi, g] = swap_run[bi, g] + 1 if do else 0.0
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
        for j in range(n_joints):
            seen = _finite3(z[j])
            tracked[j] = seen and st[j] == _STATE_TRACKED
            inferred[j] = seen and st[j] == _STATE_INFERRED and use_inf
        # Length samples.
        if not has_fixed:
            for j in range(n_joints):
                pj = parents[j]
                if pj < 0 or not (tracked[j] and tracked[pj]):
                    continue
                for k in range(3):
                    tmp[k] = z[j, k] - z[pj, k]
                    w3[k] = b_s[bi, j, k] + v_s[bi, j, k] * dt
                if alive[bi, j]:
                    _unit3(w3, u)
                    sample = tmp[0] * u[0] + tmp[1] * u[1] + tmp[2] * u[2]
                else:
                    sample = _norm3(tmp)
                n = len_n[bi, j]
                mean = len_sum[bi, j] / max(n, 1.0)
                if n >= prm[7] and abs(sample - mean) > prm[8] * mean:
                    continue
                if not sample > 0:
                    continue
                if prm[9] > 0 and not n < prm[9]:
                    continue
                len_sum[bi, j] += sample
                len_n[bi, j] += 1.0
            _lengths(len_sum[bi], len_n[bi], mirror, symmetric, fixed[bi], has_fixed, lengths)
        for j in range(n_joints):
            for k in range(3):
                out[bi, j, k] = math.nan
            prov[bi, j] = _UNTRACKED
        # The root: measured, or from tracked children minus their predicted bones.
        sig = math.nan
        if tracked[root]:
            sig = prm[2]
        elif inferred[root]:
            sig = 0.03
        for k in range(3):
            zb[k] = z[root, k]
        if math.isnan(sig) and alive[bi, root]:
            cnt = 0
            for k in range(3):
                tmp[k] = 0.0
            for q in range(root_kids.shape[0]):
                c = root_kids[q]
                if tracked[c] and alive[bi, c]:
                    cnt += 1
                    for k in range(3):
                        tmp[k] += z[c, k] - (b_s[bi, c, k] + v_s[bi, c, k] * dt)
            if cnt > 0:
                for k in range(3):
                    zb[k] = tmp[k] / cnt
                sig = 2 * prm[2]
        cov[0], cov[1], cov[2] = p00[bi, root], p01[bi, root], p11[bi, root]
        alive[bi, root] = _kalman(
            b_s[bi, root], v_s[bi, root], cov, zb, sig * sig, dt, prm[0], prm,
            alive[bi, root], False, r_var[bi], root,
        )  # fmt: skip
        p00[bi, root], p01[bi, root], p11[bi, root] = cov[0], cov[1], cov[2]
        if not math.isnan(sig):
            t_root[bi] = t[bi]
        if not (t[bi] - t_root[bi] <= prm[5]):
            alive[bi, root] = False
        if alive[bi, root]:
            for k in range(3):
                out[bi, root, k] = b_s[bi, root, k]
            if not math.isnan(out[bi, root, 0]):
                prov[bi, root] = _TRACKED if tracked[root] else _ESTIMATED
        # The other joints, parent before child.
        for idx in range(1, n_joints):
            j = order[idx]
            pj = parents[j]
            length = lengths[j]
            tr = tracked[j]
            for k in range(3):
                tmp[k] = z[j, k] - out[bi, pj, k]  # the measured bone
            inf = inferred[j] and not math.isnan(length)
            if inf and prm[21] < 180:
                _unit3(tmp, u)
                for k in range(3):
                    w3[k] = b_s[bi, j, k] + v_s[bi, j, k] * dt
                _unit3(w3, w3)
                if w3[0] * u[0] + w3[1] * u[1] + w3[2] * u[2] < math.cos(math.radians(prm[21])):
                    inf = False
            if tr:
                for k in range(3):
                    zb[k] = tmp[k]
            elif inf:
                _unit3(tmp, u)
                for k in range(3):
                    zb[k] = u[k] * length
            elif inferred[j] and math.isnan(length):  # no length yet: the guess as it is
                inf = True
                for k in range(3):
                    zb[k] = tmp[k]
            else:
                for k in range(3):
                    zb[k] = math.nan
            if tr:
                r = r_var[bi, j] if adapt_noise else prm[2] ** 2
            elif inf:
                r = prm[3] ** 2
            else:
                r = math.nan
            if use_ik:
                c0 = ik_child[j, 0]
                if c0 >= 0 and tracked[j] and tracked[c0] and tracked[pj]:
                    for k in range(3):
                        tmp[k] = z[c0, k] - z[pj, k]
                    _unit3(tmp, u)
                    for k in range(3):
                        w3[k] = z[j, k] - z[pj, k]
                    dot = w3[0] * u[0] + w3[1] * u[1] + w3[2] * u[2]
                    for k in range(3):
                        w3[k] -= dot * u[k]
                    wn = _unit3(w3, tmp)
                    if wn > 0.01:
                        for k in range(3):
                            pole[bi, j, k] = tmp[k]
                if not tr:
                    child = -1
                    for q in range(ik_child.shape[1]):
                        c = ik_child[j, q]
                        if c >= 0 and tracked[c]:
                            child = c
                            break
                    if child >= 0:
                        l1, l2 = length, lengths[child]
                        for k in range(3):
                            tmp[k] = z[child, k] - out[bi, pj, k]
                        d = _unit3(tmp, u)  # u: the axis parent → child
                        guess_ok = True
                        for k in range(3):
                            g3 = out[bi, pj, k] + b_s[bi, j, k] + v_s[bi, j, k] * dt
                            if math.isnan(g3):
                                guess_ok = False
                            w3[k] = g3
                        if guess_ok and not math.isnan(l1) and not math.isnan(l2) and d > 1e-6:
                            h = (d * d + l1 * l1 - l2 * l2) / max(2 * d, 1e-9)
                            reach = d <= l1 + l2
                            h = min(max(h, -l1), l1) if reach else l1
                            radius = math.sqrt(max(l1 * l1 - h * h, 0.0))
                            for k in range(3):
                                tmp[k] = out[bi, pj, k] + h * u[k]  # the circle's centre
                            if _finite3(pole[bi, j]):
                                for k in range(3):
                                    w3[k] = pole[bi, j, k]
                            else:
                                for k in range(3):
                                    w3[k] = w3[k] - tmp[k]
                            dot = w3[0] * u[0] + w3[1] * u[1] + w3[2] * u[2]
                            for k in range(3):
                                w3[k] -= dot * u[k]
                            wn = _norm3(w3)
                            dn = wn if wn > 1e-9 else 1.0
                            for k in range(3):
                                tmp[k] = tmp[k] + (radius * w3[k] / dn if wn > 1e-6 else 0.0)
                            dh = 0.5 * (1 - (l1 * l1 - l2 * l2) / max(d * d, 1e-12))
                            drdd = abs(h * dh) / max(radius, 1e-9)
                            spread = min(radius, drdd * prm[18] * (l1 + l2))
                            sig_ik = prm[17] + (spread if reach else 0.0)
                            if _finite3(tmp):
                                w_ik = 1.0 / sig_ik**2
                                w_z = 1.0 / r if not math.isnan(r) else 0.0
                                total = max(w_ik + w_z, 1e-300)
                                for k in range(3):
                                    zk = zb[k] if not math.isnan(zb[k]) else 0.0
                                    ik_k = tmp[k] - out[bi, pj, k]
                                    if math.isnan(ik_k):
                                        ik_k = 0.0
                                    zb[k] = zk * (w_z / total) + ik_k * (w_ik / total)
                                r = 1.0 / total
            cov[0], cov[1], cov[2] = p00[bi, j], p01[bi, j], p11[bi, j]
            alive[bi, j] = _kalman(
                b_s[bi, j], v_s[bi, j], cov, zb, r, dt, prm[1], prm, alive[bi, j],
                adapt_noise and tr, r_var[bi], j,
            )  # fmt: skip
            p00[bi, j], p01[bi, j], p11[bi, j] = cov[0], cov[1], cov[2]
            ok = alive[bi, j] and not math.isnan(out[bi, pj, 0])
            if constrain and ok and not math.isnan(length):
                _unit3(b_s[bi, j], u)
                vr = v_s[bi, j, 0] * u[0] + v_s[bi, j, 1] * u[1] + v_s[bi, j, 2] * u[2]
                for k in range(3):
                    b_s[bi, j, k] = u[k] * length
                    v_s[bi, j, k] = v_s[bi, j, k] - vr * u[k]
            if ok:
                for k in range(3):
                    out[bi, j, k] = out[bi, pj, k] + b_s[bi, j, k]
                if tr:
                    prov[bi, j] = _FITTED if constrain else _TRACKED
                else:
                    prov[bi, j] = _ESTIMATED
        for j in range(n_joints):
            if swapped[j] and _finite3(out[bi, j]):
                prov[bi, j] = _SWAPPED
            last_var[bi, j] = p00[bi, j] if alive[bi, j] else math.nan
            last_swapped[bi, j] = swapped[j]
        t_last[bi] = t[bi]
