"""Which tracked bodies are people: the rule that drops the "phantoms" a Kinect fits to chairs,
tables and coats before a take goes to training.

A body is a person when, over the frames where the camera gives it most of its joints
(:data:`MIN_JOINTS`), all of these hold:

1. **long enough**: at least :data:`MIN_FRAMES` such frames (a third of a second: a fit
   that flashes for a few frames is no one's motion);
2. **a person's size**: the median trunk (SpineBase to SpineShoulder) is 0.2-0.8 m and the
   median shoulder span 0.12-0.6 m, which every body from a small child (1.0 m, trunk about
   0.3 m, shoulders 0.2 m) to a very tall adult (2.1 m: 0.65 m and 0.5 m) meets with room to
   spare, as the Kinect measures them;
3. **a body's steady bones**: the median, over the trunk's and limbs' bones, of each bone's
   variation over the frames (its interquartile range over its median) is at most
   :data:`MAX_BONE_SPREAD`; a person's bones vary a few per cent in a Kinect's hands (more where
   joints are inferred), a skeleton fitted afresh to an object each frame by tens of per cent.

The common tools' rule (pyskl's and mmaction2's NTU preprocessing, from the SGN code) instead
drops a body when fewer than about 30 % of its frames are "taller than wide" (x-spread at most
0.8 times the y-spread) and, in a take with several, any body of 11 frames or fewer;
:func:`spread_rule` states it, for a side-by-side comparison only. Tried on the same bodies
(``tests/test_people.py``), it drops a person lying down, and keeps a skeleton fitted afresh to
an object each frame (its box is taller than wide) and a person-shaped object a fifth of a
person's size; both rules keep every person of the shared real takes.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..model.metrics import bone_lengths
from ..model.recording import Body
from ..model.skeleton import KINECT_V2

__all__ = ["MAX_BONE_SPREAD", "MIN_FRAMES", "MIN_JOINTS", "is_person", "spread_rule"]

#: a frame counts when the camera gives at least this many of the body's 25 joints
MIN_JOINTS = 15
#: frames a person needs (at 30 Hz, a third of a second)
MIN_FRAMES = 10
#: a person's bones' median relative spread (interquartile range over median) at most
MAX_BONE_SPREAD = 0.25
TRUNK_M = (0.2, 0.8)
SHOULDERS_M = (0.12, 0.6)

_J = KINECT_V2.index
#: the bones of the trunk and limbs (not the hands' tips and thumbs, which a Kinect
#: misplaces), as indices into :attr:`~skelfix.model.skeleton.Topology.bones`
_LIMB_BONES = np.array([k for k, (_, j) in enumerate(KINECT_V2.bones)
                        if "Tip" not in KINECT_V2.joints[j]
                        and "Thumb" not in KINECT_V2.joints[j]])  # fmt: skip


def _frames(body: Body) -> npt.NDArray[np.float64]:
    finite = np.isfinite(body.positions).all(axis=-1)
    keep = body.present & (finite.sum(axis=-1) >= MIN_JOINTS)
    return np.asarray(body.positions[keep])


def _median_length(pos: npt.NDArray[np.float64], a: int, b: int) -> float:
    d = np.linalg.norm(pos[:, a] - pos[:, b], axis=-1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if len(d) else float("nan")


def _quantiles(d: npt.NDArray[np.float64], qs: tuple[float, ...]) -> list[npt.NDArray[np.float64]]:
    """Each column's quantiles ``qs`` over its finite values (linear between order statistics,
    as numpy's default), every column in one sort: ``numpy.nanpercentile`` takes them one by one."""
    s = np.sort(d, axis=0)  # NaN sorts last
    n = np.isfinite(d).sum(axis=0)
    cols = np.arange(d.shape[1])
    out = []
    for q in qs:
        at = (n - 1) * q
        lo = np.floor(at).astype(np.intp)
        hi = np.minimum(lo + 1, n - 1)
        w = at - lo
        out.append(s[lo, cols] * (1 - w) + s[hi, cols] * w)
    return out


def is_person(body: Body) -> tuple[bool, str]:
    """Whether ``body`` (Kinect v2) is a person by the module's rule, and why not."""
    pos = _frames(body)
    if len(pos) < MIN_FRAMES:
        return False, f"{len(pos)} frames with {MIN_JOINTS}+ joints (a person needs {MIN_FRAMES})"
    trunk = _median_length(pos, _J("SpineBase"), _J("SpineShoulder"))
    shoulders = _median_length(pos, _J("ShoulderLeft"), _J("ShoulderRight"))
    for what, got, (lo, hi) in (("trunk", trunk, TRUNK_M), ("shoulder span", shoulders,
                                                             SHOULDERS_M)):  # fmt: skip
        if not lo <= got <= hi:
            return False, f"{what} {got:.2f} m (a person's: {lo}-{hi} m)"
    d = bone_lengths(pos, KINECT_V2)[:, _LIMB_BONES]  # (T, bones)
    enough = np.isfinite(d).sum(axis=0) >= MIN_FRAMES
    spread = float("inf")
    if enough.any():
        q1, med, q3 = _quantiles(d[:, enough], (0.25, 0.5, 0.75))
        ok = med > 0
        if ok.any():
            spread = float(np.median((q3[ok] - q1[ok]) / med[ok]))
    if spread > MAX_BONE_SPREAD:
        return False, f"bones vary {spread:.0%} (a person's at most {MAX_BONE_SPREAD:.0%})"
    return True, "a person"


def spread_rule(body: Body, several: bool = True) -> bool:
    """The common tools' rule (the module docstring): whether it keeps ``body`` (of a take with
    ``several`` bodies: only then does it drop the short ones)."""
    pos = body.positions[body.present]
    if several and len(pos) <= 11:
        return False
    x = np.nanmax(pos[..., 0], axis=-1) - np.nanmin(pos[..., 0], axis=-1)
    y = np.nanmax(pos[..., 1], axis=-1) - np.nanmin(pos[..., 1], axis=-1)
    tall = float(np.mean(x <= 0.8 * y))
    return 1 - tall < 0.69754
