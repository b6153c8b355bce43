"""Settings of the ``skelfix`` method (:class:`SkelfixParams`): one table, from which the checks,
the kernel's packed array (:func:`pack`) and its indices (:data:`INDEX_OF`) are all derived.

Each setting states its meaning, unit, range and why it has its value, in one line; how each
value was measured against the alternatives is in ``docs/tuning.md``
(``python -m skelfix.bench.tune SETTING VALUES --record docs/tuning.md`` adds to it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import MethodError
from ...model.jit import Arr

__all__ = ["INDEX_OF", "PARAM_ORDER", "Range", "SkelfixParams", "pack", "setting_doc"]

_INF = math.inf


@dataclass(frozen=True)
class Range:
    """The values a setting accepts: ``lo``..``hi``, each end open or closed; ``finite``: inf is
    refused too; ``whole``: a whole number."""

    lo: float = -_INF
    hi: float = _INF
    lo_open: bool = False
    hi_open: bool = False
    finite: bool = False
    whole: bool = False

    def accepts(self, v: float) -> bool:
        if math.isnan(v) or (self.finite and not math.isfinite(v)):
            return False
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below and (not self.whole or v == int(v))

    def words(self) -> str:
        if self.lo == 0 and self.lo_open and self.hi == _INF:
            text = "a positive number"
        elif self.hi == _INF:
            text = f">= {self.lo:g}"
        else:
            text = (f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}"
                    f"{')' if self.hi_open else ']'}")  # fmt: skip
        return text + (" and a whole number" if self.whole else "")


_POSITIVE = Range(0, lo_open=True, finite=True)
_POSITIVE_OR_INF = Range(0, lo_open=True)
_NON_NEGATIVE = Range(0, finite=True)
_SHARE = Range(0, 1, lo_open=True)  # (0, 1]
_ANY = Range()
#: a noise σ (m) a filter can divide by and square without over- or underflow
_NOISE = Range(1e-4, 1.0)
_BOUNDED_POSITIVE = Range(0, 1e3, lo_open=True)


def _s(default: Any, rng: Range, unit: str, doc: str) -> Any:
    """One setting: its default, the values it accepts, its unit and its one-line doc."""
    return dataclasses.field(default=default, metadata={"range": rng, "unit": unit, "doc": doc})


@dataclass(frozen=True)
class SkelfixParams:
    """Settings of :class:`SkelfixTracker` (metres, seconds, degrees; each field's metadata
    holds its range, unit and doc: :func:`setting_doc`).

    Defaults were tuned on :func:`skelfix.bench.cases.tuning_cases`: simulated takes of the
    tuning-only motions (:data:`skelfix.synth.performer.TUNING_MOTIONS`) at the tuning seeds and
    other body heights — never on the benchmark's motions or seeds, its CMU takes or the real
    recordings.
    """

    # One line a setting (the table is the statement; E501 waived for it in pyproject.toml).
    # fmt: off
    accel_psd_root: float = _s(0.02, _BOUNDED_POSITIVE, "m²/s³", "white-acceleration noise density of the root's constant-velocity model; tuning takes")
    accel_psd_bone: float = _s(0.02, _BOUNDED_POSITIVE, "m²/s³", "the same for each bone vector; tuning takes")
    noise_tracked: float = _s(0.008, _NOISE, "m", "σ of a tracked measurement until the filter has learnt each joint's own (adapt_noise); Kinect v2's frame-to-frame noise")
    noise_inferred: float = _s(0.03, _NOISE, "m", "σ of an inferred guess as a direction; chosen with inferred_gate_deg on the tuning takes")
    coast_tau_s: float = _s(0.15, _POSITIVE_OR_INF, "s", "time constant with which an unmeasured bone's velocity dies out; shorter lowers jitter but shortens a knee seen in flashes")
    max_root_coast_s: float = _s(1.0, _NON_NEGATIVE, "s", "how long the root may coast on its velocity unmeasured; about a walking step")
    init_speed_m_s: float = _s(1.0, Range(0, 100, lo_open=True), "m/s", "σ of a new joint's unknown velocity; a brisk limb")
    length_warmup: int = _s(10, _NON_NEGATIVE, "samples", "a bone's length is learnt from at least this many samples before it is held")
    length_gate: float = _s(0.2, _POSITIVE_OR_INF, "share", "a length sample further than this share from the estimate is refused (pops, swaps)")
    length_samples: int = _s(60, _NON_NEGATIVE, "samples", "stop refining a length after this many samples (0: never); two seconds at 30 Hz")
    symmetric_lengths: bool = _s(True, _ANY, "flag", "left and right bones share one length; a person is near symmetric and the camera's sides are not")
    constrain: bool = _s(True, _ANY, "flag", "every bone put on its length after its filter; off, the trunk's CV rises tenfold")
    use_inferred: bool = _s(True, _ANY, "flag", "inferred joints measured as directions (off: as untracked)")
    swap_repair: bool = _s(True, _ANY, "flag", "left-right swaps of the camera repaired (the stage's, not the kernel's)")
    swap_ratio: float = _s(0.7, _SHARE, "share", "a swap is repaired when the exchanged limbs' error is below this share of the kept ones'")
    swap_max_frames: int = _s(45, Range(1), "frames", "the camera is believed once it exchanged over 90 % of about this many recent frames (a filter that started swapped)")
    adapt_noise: bool = _s(True, _ANY, "flag", "each joint learns its own measurement noise from its innovations")
    use_ik: bool = _s(True, _ANY, "flag", "a hidden elbow or knee placed by two-bone IK from its chain's tracked ends")
    noise_ik: float = _s(0.03, _NOISE, "m", "σ of an IK placement as a measurement")
    ik_slack: float = _s(0.02, _NON_NEGATIVE, "m", "reach kept short of full stretch so the IK's bend stays defined")
    adapt_rate: float = _s(0.02, Range(0, 1, lo_open=True, hi_open=True), "per frame", "how fast a joint's learnt noise follows its innovations (about 50 frames)")
    maneuver_sigmas: float = _s(2.0, _NON_NEGATIVE, "σ", "innovations beyond this, two frames running and the same way, are a manoeuvre (0: off); a pop is one frame")
    maneuver_gain: float = _s(2.0, Range(1, 100, finite=True), "factor", "a manoeuvre multiplies the position's and velocity's variances by this; 4 lowers error, raises jitter")
    speed_gain: float = _s(5.0, Range(0, 1000, finite=True), "1/s", "process noise grows with the point's speed² times this; higher lowers lag, raises jitter")
    inferred_gate_deg: float = _s(90.0, Range(0, 180, lo_open=True), "°", "an inferred guess further than this from the predicted bone is refused (180: never)")
    length_prior: float = _s(1.0, _NON_NEGATIVE, "factor", "weight of the population prior of bone lengths against its spread among people (1: as that spread says; 0: no prior)")
    inferred_decay_s: float = _s(0.5, _NON_NEGATIVE, "s", "an inferred guess's σ grows by noise_inferred every this long since the joint was tracked (0: never)")
    whole_body_root: bool = _s(False, _ANY, "flag", "the root placed by every tracked trunk joint; no gain on the real takes")
    fuse_inferred_root: bool = _s(True, _ANY, "flag", "a root the camera only guesses blended with its tracked children's estimate (a seated user's pelvis)")
    swap_facing_deg: float = _s(15.0, _ANY, "°", "swap repair only while the body is turned more than this from the camera (90: always)")
    swap_feet_m: float = _s(0.04, _NON_NEGATIVE, "m", "feet pointing against a limb group's left-right line by more than this decide a mirrored body (0: off)")
    found_again_pull: float = _s(0.4, _SHARE, "share", "a joint tracked again after a gap moves at most this share of the way on its first frame (1: no limit)")
    found_again_s: float = _s(0.2, _NON_NEGATIVE, "s", "that limit rises evenly to none over this long (0: the first frame only)")
    never_tracked_q: float = _s(0.1, _SHARE, "share", "process noise of a joint known only from guesses, as a share of a seen joint's (1: like any)")
    length_spread: float = _s(0.05, _NON_NEGATIVE, "share", "people's spread of a bone's length around the prior (segments' shares of stature vary by a few per cent)")
    length_bias_m: float = _s(0.008, _NON_NEGATIVE, "m", "the camera's own misplacement of a bone's length, which no number of samples averages away (so the prior keeps a share)")
    length_gate_sigma: float = _s(3.0, _NON_NEGATIVE, "σ", "the length gate is never narrower than this many σ of one sample (short bones)")
    symmetric_tolerance: float = _s(0.0, _NON_NEGATIVE, "share", "left and right pooled only while they agree within this share (0: always); pooling is better on the real takes")
    ik_residual_s: float = _s(0.3, _NON_NEGATIVE, "s", "the IK corrected by the camera's own miss of it, averaged over this long (0: uncorrected)")
    ik_hold_m: float = _s(0.06, _NON_NEGATIVE, "m", "a hidden IK joint keeps its last seen place until the reach changes by about this")
    length_learn_s: float = _s(2.0, _NON_NEGATIVE, "s", "a body learns its lengths over its first this long in view, then only bones short of the warm-up (0: no limit); longer raises bone CV")
    robust_sigmas: float = _s(0.0, _NON_NEGATIVE, "σ", "bone innovations beyond this are weighed down by Huber's rule (0: off; it did not carry over to held-out takes)")
    tree_fit_sweeps: int = _s(2, Range(0, 20, finite=True, whole=True), "passes", "passes of the tree fit that moves the skeleton, lengths kept, to the camera's tracked joints (0: off)")
    tree_fit_tau_s: float = _s(0.1, _NON_NEGATIVE, "s", "the fit's targets: the camera's miss averaged over about this long (0: this frame's)")
    tree_fit_gate_m: float = _s(0.05, _NON_NEGATIVE, "m", "a miss further than this from that average is not learnt (pops, swaps)")
    inferred_gate_s: float = _s(1.0, _NON_NEGATIVE, "s", "inferred_gate_deg holds only this long after the joint was last tracked; later the prediction is a guess too, and the camera's is taken (legs out of view)")
    joint_limits: bool = _s(True, _ANY, "flag", "a thigh whose knee and ankle are not tracked is turned into the hip's range (limits.HIP_RANGE_DEG); Kinect v2 only")
    # fmt: on

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            rng: Range = f.metadata["range"]
            v = getattr(self, f.name)
            if not rng.accepts(float(v)):
                raise MethodError(f"{f.name} must be {rng.words()}, got {v}", parameter=f.name)


def setting_doc(name: str) -> str:
    """One setting's line: ``name (unit, range, default): doc``."""
    f = next((f for f in dataclasses.fields(SkelfixParams) if f.name == name), None)
    if f is None:
        raise MethodError(f"skelfix has no setting {name!r}")
    return (f"{name} ({f.metadata['unit']}, {f.metadata['range'].words()}, default "
            f"{f.default}): {f.metadata['doc']}")  # fmt: skip


#: the order of the settings in the kernel's packed ``prm`` array (booleans as 0/1): every
#: setting but ``swap_repair`` (the stage's), in the table's order
PARAM_ORDER: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(SkelfixParams) if f.name != "swap_repair"
)
#: each setting's position in the packed array, for the kernel's indices
INDEX_OF: dict[str, int] = {name: i for i, name in enumerate(PARAM_ORDER)}


def pack(params: SkelfixParams) -> Arr:
    """The settings as the kernel's float array, in :data:`PARAM_ORDER`."""
    return np.array([float(getattr(params, k)) for k in PARAM_ORDER])
