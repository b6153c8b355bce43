"""Compiled inner loops for stage 1 and stage 2 (optional extra ``skelfix[fast]``: numba).

The numpy implementations in :mod:`skelfix.correction.bones` and :mod:`skelfix.filtering.kalman`
are the definition; these loops state the same rules joint by joint and are used instead when
numba is installed (a live body-frame then costs a few µs instead of a few hundred). Tests check
that both give the same output to 1e-9. Set ``SKELFIX_NO_JIT=1`` to use numpy even when numba is
installed. Without numba these functions are never called: interpreted, they would be slow.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

__all__ = ["ACCELERATED", "correction_kernel", "kalman_kernel", "paper_kernel"]

F = TypeVar("F", bound=Callable[..., Any])

try:
    if os.environ.get("SKELFIX_NO_JIT"):
        raise ImportError("disabled by SKELFIX_NO_JIT")
    import numba

    def _jit(fn: F) -> F:
        return numba.njit(cache=True, nogil=True)(fn)  # type: ignore[return-value]

    ACCELERATED = True
except ImportError:

    def _jit(fn: F) -> F:
        return fn

    ACCELERATED = False

# Provenance codes (skelfix.recording.Provenance), repeated as plain ints for compiled code.
_TRACKED, _UNTRACKED, _FITTED, _ESTIMATED, _PREDICTED = 1, 2, 3, 4, 5
OUTSIDE_CODES = {"clamp": 0, "keep": 1, "fit": 2}


@_jit
def correction_kernel(
    positions: np.ndarray,
    states: np.ndarray,
    order: np.ndarray,
    parents: np.ndarray,
    limb: np.ndarray,
    length_sum: np.ndarray,
    length_count: np.ndarray,
    last_dir: np.ndarray,
    last_root: np.ndarray,
    band: float,
    feed_tracked: bool,
    warmup: int,
    anchor_raw: bool,
    outside: int,
    reestimate: bool,
    out: np.ndarray,
    prov: np.ndarray,
    on_est: np.ndarray,
) -> None:  # pragma: no cover - compiled; checked against the numpy version
    n_bodies, n_joints = states.shape
    for b in range(n_bodies):
        root = order[0]
        has_r = not math.isnan(positions[b, root, 0])
        for a in range(3):
            out[b, root, a] = positions[b, root, a] if has_r else last_root[b, a]
            last_root[b, a] = out[b, root, a]
        meas_r = has_r and (not reestimate or states[b, root] == 2)
        if math.isnan(out[b, root, 0]):
            prov[b, root] = _UNTRACKED
        elif not has_r:
            prov[b, root] = _ESTIMATED
        else:
            prov[b, root] = _TRACKED if meas_r else _UNTRACKED
        on_est[b, root] = False
        for k in range(1, n_joints):
            j = order[k]
            p = parents[j]
            has_j = not math.isnan(positions[b, j, 0])
            has_p = not math.isnan(positions[b, p, 0])
            tr_j = has_j and states[b, j] == 2
            tr_p = has_p and states[b, p] == 2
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
            fit = ready and meas and has_p
            target = mean
            if fit and outside != 2:
                lo = (1 - band) * mean
                hi = (1 + band) * mean
                inside = lo <= length <= hi
                if outside == 1:
                    fit = inside
                elif not inside:
                    target = min(max(length, lo), hi)
            est = False
            if fit:
                s = target / length if length > 0 else 0.0
                out[b, j, 0] = ax + s * dx
                out[b, j, 1] = ay + s * dy
                out[b, j, 2] = az + s * dz
                prov[b, j] = _FITTED
            elif meas:
                out[b, j, 0] = positions[b, j, 0]
                out[b, j, 1] = positions[b, j, 1]
                out[b, j, 2] = positions[b, j, 2]
                prov[b, j] = _TRACKED
            else:
                ux, uy, uz = math.nan, math.nan, math.nan
                if ready:
                    if limb[j]:
                        g = parents[p]
                        bx = out[b, p, 0] - out[b, g, 0]
                        by = out[b, p, 1] - out[b, g, 1]
                        bz = out[b, p, 2] - out[b, g, 2]
                        bl = math.sqrt(bx * bx + by * by + bz * bz)
                        if bl > 1e-12:
                            ux, uy, uz = bx / bl, by / bl, bz / bl
                    else:
                        ux, uy, uz = last_dir[b, j, 0], last_dir[b, j, 1], last_dir[b, j, 2]
                cx, cy, cz = ax + mean * ux, ay + mean * uy, az + mean * uz
                if ready and not (math.isnan(cx) or math.isnan(cy) or math.isnan(cz)):
                    out[b, j, 0], out[b, j, 1], out[b, j, 2] = cx, cy, cz
                    prov[b, j] = _ESTIMATED
                    est = True
                else:
                    out[b, j, 0] = positions[b, j, 0]
                    out[b, j, 1] = positions[b, j, 1]
                    out[b, j, 2] = positions[b, j, 2]
                    prov[b, j] = _UNTRACKED
            relative = (fit or est) and not raw_anchor
            on_est[b, j] = est or (relative and on_est[b, p])
            if fit or meas or est:
                nx = out[b, j, 0] - out[b, p, 0]
                ny = out[b, j, 1] - out[b, p, 1]
                nz = out[b, j, 2] - out[b, p, 2]
                nl = math.sqrt(nx * nx + ny * ny + nz * nz)
                if nl > 1e-12:
                    last_dir[b, j, 0], last_dir[b, j, 1], last_dir[b, j, 2] = (
                        nx / nl,
                        ny / nl,
                        nz / nl,
                    )


@_jit
def kalman_kernel(
    t: np.ndarray,
    z: np.ndarray,
    sigma: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    p00: np.ndarray,
    p01: np.ndarray,
    p11: np.ndarray,
    t_last: np.ndarray,
    t_meas: np.ndarray,
    alive: np.ndarray,
    q: float,
    max_coast: float,
    init_var: float,
    out: np.ndarray,
    measured: np.ndarray,
) -> None:  # pragma: no cover - compiled; checked against the numpy version
    n_bodies, n_joints = sigma.shape
    for b in range(n_bodies):
        dt = t[b] - t_last[b] if not math.isnan(t_last[b]) else 0.0
        c3, c2, c1 = q * dt**3 / 3, q * dt**2 / 2, q * dt
        for j in range(n_joints):
            s = sigma[b, j]
            has = not math.isnan(s) and not (
                math.isnan(z[b, j, 0]) or math.isnan(z[b, j, 1]) or math.isnan(z[b, j, 2])
            )
            for a in range(3):
                x[b, j, a] = x[b, j, a] + v[b, j, a] * dt
            pa, pb, pc = p00[b, j], p01[b, j], p11[b, j]
            pa = pa + dt * (2 * pb + dt * pc) + c3
            pb = pb + dt * pc + c2
            pc = pc + c1
            if t[b] - t_meas[b, j] > max_coast:
                alive[b, j] = False
            r = s * s if has else 1.0
            if has and alive[b, j]:
                sv = pa + r
                k0, k1 = pa / sv, pb / sv
                for a in range(3):
                    innov = z[b, j, a] - x[b, j, a]
                    x[b, j, a] = x[b, j, a] + k0 * innov
                    v[b, j, a] = v[b, j, a] + k1 * innov
                pc = pc - k1 * pb
                pb = (1 - k0) * pb
                pa = (1 - k0) * pa
            elif has:
                for a in range(3):
                    x[b, j, a] = z[b, j, a]
                    v[b, j, a] = 0.0
                pa, pb, pc = r, 0.0, init_var
                alive[b, j] = True
            p00[b, j], p01[b, j], p11[b, j] = pa, pb, pc
            if has:
                t_meas[b, j] = t[b]
            measured[b, j] = has
            for a in range(3):
                out[b, j, a] = x[b, j, a] if alive[b, j] else math.nan
        t_last[b] = t[b]


@_jit
def paper_kernel(
    t: np.ndarray,
    positions: np.ndarray,
    states: np.ndarray,
    order: np.ndarray,
    parents: np.ndarray,
    limb: np.ndarray,
    length_sum: np.ndarray,
    length_count: np.ndarray,
    last_dir: np.ndarray,
    last_root: np.ndarray,
    band: float,
    feed_tracked: bool,
    warmup: int,
    anchor_raw: bool,
    outside: int,
    reestimate: bool,
    sigma_by_prov: np.ndarray,
    sigma_estimated: float,
    x: np.ndarray,
    v: np.ndarray,
    p00: np.ndarray,
    p01: np.ndarray,
    p11: np.ndarray,
    t_last: np.ndarray,
    t_meas: np.ndarray,
    alive: np.ndarray,
    q: float,
    max_coast: float,
    init_var: float,
    corrected: np.ndarray,
    prov: np.ndarray,
    on_est: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled; checked against the numpy version
    """Stage 1, the noise it implies, and stage 2, in one call (the ``paper`` method)."""
    correction_kernel(
        positions,
        states,
        order,
        parents,
        limb,
        length_sum,
        length_count,
        last_dir,
        last_root,
        band,
        feed_tracked,
        warmup,
        anchor_raw,
        outside,
        reestimate,
        corrected,
        prov,
        on_est,
    )
    n_bodies, n_joints = states.shape
    sigma = np.empty((n_bodies, n_joints))
    for b in range(n_bodies):
        for j in range(n_joints):
            sigma[b, j] = sigma_estimated if on_est[b, j] else sigma_by_prov[prov[b, j]]
    measured = np.empty((n_bodies, n_joints), dtype=np.bool_)
    kalman_kernel(
        t,
        corrected,
        sigma,
        x,
        v,
        p00,
        p01,
        p11,
        t_last,
        t_meas,
        alive,
        q,
        max_coast,
        init_var,
        out,
        measured,
    )
    for b in range(n_bodies):
        for j in range(n_joints):
            if math.isnan(out[b, j, 0]):
                prov[b, j] = _UNTRACKED
            elif not measured[b, j]:
                prov[b, j] = _PREDICTED
