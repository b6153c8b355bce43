"""The ``skelfix`` kernel's bone lengths: each body's from its samples and the population prior,
and the samples a frame adds.
"""

from __future__ import annotations

import math

from ...model.jit import (
    Arr,
    jit_noalloc,
)
from ...model.vec3 import norm, unit
from .indices import I_GATE_SIGMA, I_LEARN, I_LEN_GATE, I_LEN_SAMPLES, I_LEN_WARMUP, I_NOISE_TRACKED

#: a body's height (m) before any of its trunk bones was measured (the prior's scale)
DEFAULT_HEIGHT_M = 1.70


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


@jit_noalloc
def body_lengths(len_sum: Arr, len_n: Arr, bi: int, mirror: Arr, symmetric: bool,
                 fixed: Arr, has_fixed: bool, prior: Arr, prior_w: float,
                 sample_var: float, spread: float, sym_tol: float, bias_var: float,
                 out: Arr) -> None:  # fmt: skip
    """Body ``bi``'s bone lengths ``(J,)`` m from its row of ``len_sum``/``len_n``/``fixed``
    ``(B, J)``: fixed ones, else the posterior mean of the samples (left and right pooled when
    ``symmetric``, while the two sides' means agree within ``sym_tol`` of the length and 3 σ
    of their difference) and the length prior (``prior`` ``(B, J)``: each bone over body
    height, NaN: none; the population's, or a known person's) scaled to the body, each
    weighed by its precision: the samples' mean by ``1 / (bias_var + sample_var / n)``
    (``bias_var``: the camera's own misplacement of a bone, which no number of samples
    averages away), the prior by ``prior_w / (spread · prior ·
    height)²`` (people's spread around it; ``spread`` 0: the prior as ``prior_w`` samples), so
    that the prior's weight falls as the bone's own evidence grows. The
    height: every measured bone's samples against its prior (the longer and the better measured
    a bone, the more it says), else :data:`DEFAULT_HEIGHT_M`; a bone never measured is its
    prior at that height. NaN where there is neither."""
    hs, hr = 0.0, 0.0
    for j in range(out.shape[0]):
        if len_n[bi, j] > 0 and not math.isnan(prior[bi, j]):
            hs += len_sum[bi, j]
            hr += len_n[bi, j] * prior[bi, j]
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
        if prior_w > 0 and not math.isnan(prior[bi, j]):
            guess = prior[bi, j] * height
            if spread > 0 and n > 0:
                w_data = 1.0 / (bias_var + sample_var / n)
                w_prior = prior_w / (spread * guess) ** 2
                out[j] = (s / n * w_data + guess * w_prior) / (w_data + w_prior)
            elif spread > 0:
                out[j] = guess
            else:
                out[j] = (s + prior_w * guess) / (n + prior_w)
        else:
            out[j] = s / max(n, 1e-12) if n > 0 else math.nan


@jit_noalloc
def sample_lengths(z: Arr, tracked: Arr, gliding: Arr, b: Arr, v: Arr, bi: int, dt: float,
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
    late = prm[I_LEARN] > 0 and t_learn[bi] >= prm[I_LEARN]
    sigma = _SQRT2 * prm[I_NOISE_TRACKED]  # one sample's, two joints' noise
    t_learn[bi] += dt
    added = False
    for j in range(z.shape[0]):
        pj = parents[j]
        if pj == j or not (tracked[j] and tracked[pj]):
            continue
        n = len_n[bi, j]
        if (prm[I_LEN_SAMPLES] > 0 and not n < prm[I_LEN_SAMPLES]) or (
            late and n >= prm[I_LEN_WARMUP]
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
            across = 4 * prm[I_NOISE_TRACKED] ** 2
            sample = math.sqrt(max(sample * sample - across, 0.25 * sample * sample))
        mean = len_sum[bi, j] / max(n, 1.0)
        gate = max(prm[I_LEN_GATE] * mean, prm[I_GATE_SIGMA] * sigma)
        if n >= prm[I_LEN_WARMUP] and abs(sample - mean) > gate:
            continue
        if not sample > 0:
            continue
        len_sum[bi, j] += sample
        len_n[bi, j] += 1.0
        added = True
    return added
