"""The ``skelfix`` kernel's joint limits: a thigh the camera does not track points where a hip
can put it.

The camera's guesses at a knee it cannot see (legs out of view, the other leg in front) and the
filter's coasting on them can leave a knee above its hip, out to the side or behind the body,
where no hip puts it. A knee that is not tracked has its thigh turned, length kept, into the
hip's range in the trunk's frame (``down`` from the chest to the pelvis, ``out`` from the
pelvis's middle to the hip's side, ``forward`` from the two, the internal frame being
right-handed, :mod:`skelfix.model.frames`): its angle in the body's side plane from straight down
(flexion forward, extension back) and its angle out of that plane (abduction out, adduction
across). A tracked knee is the camera's, as measured; so is one the two-bone IK places from a
tracked ankle (the chain's geometry is measured: on the shared seated take the camera tracks
knees beyond these ranges in the trunk's frame, and limiting them there cost 3.6 mm of
leave-joint-out). The limits are for a knee with nothing tracked below it: a guess.
"""

from __future__ import annotations

import math

from ...model.jit import (
    Arr,
    jit_noalloc,
)
from ...model.vec3 import unit

#: the hip's range (degrees): flexion, extension, abduction, adduction. The usual normal ranges
#: of the hip (the American Academy of Orthopaedic Surgeons' table: flexion 120°, extension 30°,
#: abduction 45°, adduction 30°), the flexion and abduction given 10° and 5° more for the
#: trunk frame's own noise and for people more supple than the table's.
HIP_RANGE_DEG = (130.0, 30.0, 50.0, 30.0)

_HIP_RANGE = tuple(math.radians(x) for x in HIP_RANGE_DEG)

#: the joints the limits read (Kinect v2 names): the pelvis, the chest, the two hips and the
#: two knees, in that order
LIMIT_JOINTS = ("SpineBase", "SpineShoulder", "HipLeft", "HipRight", "KneeLeft", "KneeRight")


@jit_noalloc
def _clamp_circular(a: float, lo: float, hi: float) -> float:
    """``a`` (radians) if within ``lo``..``hi``, else whichever end is nearer round the circle."""
    if lo <= a <= hi:
        return a
    d_lo = abs(math.atan2(math.sin(a - lo), math.cos(a - lo)))  # the angle between, round
    d_hi = abs(math.atan2(math.sin(a - hi), math.cos(a - hi)))
    return lo if d_lo < d_hi else hi


@jit_noalloc
def limit_thigh(b: Arr, v: Arr, bi: int, j: int, side: float, pred: Arr, limbs: Arr) -> bool:
    """Bone ``j`` of body ``bi`` (a hip to its knee; ``side`` +1 right, −1 left) in ``b``
    ``(B, J, 3)`` turned, its length kept, into :data:`HIP_RANGE_DEG` in the trunk's frame of
    the predicted tree ``pred`` ``(J, 3)`` (``limbs``: :data:`LIMIT_JOINTS`' indices); where it
    was turned its velocity ``v`` is stopped. Returns whether it was turned (not: within range,
    or no frame)."""
    pelvis, chest, hip_l, hip_r = limbs[0], limbs[1], limbs[2], limbs[3]
    for q in (pelvis, chest, hip_l, hip_r):
        if not (math.isfinite(pred[q, 0]) and math.isfinite(pred[q, 1])
                and math.isfinite(pred[q, 2])):  # fmt: skip
            return False
    dx, dy, dz, n_d = unit(pred[pelvis, 0] - pred[chest, 0], pred[pelvis, 1] - pred[chest, 1],
                           pred[pelvis, 2] - pred[chest, 2])  # fmt: skip
    rx, ry, rz = (pred[hip_r, 0] - pred[hip_l, 0], pred[hip_r, 1] - pred[hip_l, 1],
                  pred[hip_r, 2] - pred[hip_l, 2])  # fmt: skip
    along = rx * dx + ry * dy + rz * dz
    ox, oy, oz, n_o = unit(side * (rx - along * dx), side * (ry - along * dy),
                           side * (rz - along * dz))  # fmt: skip
    ux, uy, uz, length = unit(b[bi, j, 0], b[bi, j, 1], b[bi, j, 2])
    if n_d < 1e-6 or n_o < 1e-6 or length < 1e-9:
        return False
    # Forward = up × right; with down = −up and out = side · right: forward = side · (out × down).
    fx = side * (oy * dz - oz * dy)
    fy = side * (oz * dx - ox * dz)
    fz = side * (ox * dy - oy * dx)
    c_down = ux * dx + uy * dy + uz * dz
    c_fwd = ux * fx + uy * fy + uz * fz
    c_out = ux * ox + uy * oy + uz * oz
    flex = math.atan2(c_fwd, c_down)  # in the side plane, from straight down; forward > 0
    abd = math.asin(min(max(c_out, -1.0), 1.0))  # out of it; outward > 0
    f_max, e_max, ab_max, ad_max = _HIP_RANGE
    flex2 = _clamp_circular(flex, -e_max, f_max)
    abd2 = min(max(abd, -ad_max), ab_max)
    if flex2 == flex and abd2 == abd:
        return False
    cf, sf, ca, sa = math.cos(flex2), math.sin(flex2), math.cos(abd2), math.sin(abd2)
    b[bi, j, 0] = length * (ca * (cf * dx + sf * fx) + sa * ox)
    b[bi, j, 1] = length * (ca * (cf * dy + sf * fy) + sa * oy)
    b[bi, j, 2] = length * (ca * (cf * dz + sf * fz) + sa * oz)
    v[bi, j, 0], v[bi, j, 1], v[bi, j, 2] = 0.0, 0.0, 0.0
    return True
