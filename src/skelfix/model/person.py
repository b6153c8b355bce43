"""A known person: the bone lengths of one body, learned in an earlier session, to start from.

A VR user comes back. Their bones do not change between sessions, so what one session learned
(its camera's own measure of them) can stand in for the population prior from the first frame of
the next: hidden joints placed on the person's own bones before any is measured again. A
:class:`KnownBody` holds per bone (``(J,)``, named by the joint it ends at) its length in metres
and how many measurements it rests on; a bone the session never measured is predicted from the
measured ones by the population's proportions, and says so (``samples`` 0).

Another person in view must not take them: :meth:`KnownBody.judge` compares a body's own
measurements with the known lengths, scale and proportion, and says whether it is that person.

No I/O here (the file: :mod:`skelfix.formats.body`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import RecordingError
from .anthropometry import kinect_v2_bone_ratios
from .metrics import bone_lengths
from .recording import Body, State
from .skeleton import KINECT_V2, Topology

__all__ = ["KNOWN_MIN_SAMPLES", "KnownBody", "measured_lengths"]

FloatArray = npt.NDArray[np.float64]

#: a bone's length is taken as measured from this many frames with both its ends tracked
KNOWN_MIN_SAMPLES = 10

#: a body is the known person unless its long bones (the known body's longer half: the spine,
#: the upper arms and forearms, the thighs and shins), taken together, are off the known ones' scale
#: by more than this share, or one by one, after that scale, by a median share over
#: :data:`_SHAPE_TOLERANCE`. The simulated camera measures one person's long bones 1-2 cm apart
#: from one session to the next (its placement of the joints drifts: the scale 0.91-1.07, the
#: shape 2-10 % in the warm bench's first takes), so the judge can only tell people who differ
#: by more than that: a child from an adult, long legs from short, not two people of one build
_SCALE_TOLERANCE = 0.12
_SHAPE_TOLERANCE = 0.11
#: long bones, each measured KNOWN_MIN_SAMPLES times, before a body is judged
_JUDGE_BONES = 5
#: bones measured before a body's lengths can be known at all (the rest predicted from them)
_KNOW_BONES = 6


def measured_lengths(body: Body, topology: Topology) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Each bone's median length ``(J,)`` m (the bone named by its child joint) over the frames
    in which the camera tracked both its ends, and how many such frames ``(J,)`` (the root and
    bones never so seen: NaN, 0)."""
    bones = np.asarray(topology.bones, dtype=np.intp).reshape(-1, 2)
    length = bone_lengths(body.positions, topology)  # (T, bones)
    tracked = body.states == State.TRACKED
    both = tracked[:, bones[:, 0]] & tracked[:, bones[:, 1]] & body.present[:, None]
    both &= np.isfinite(length) & (length > 0)
    out = np.full(topology.n_joints, np.nan)
    counts = np.zeros(topology.n_joints, dtype=np.int64)
    for k, j in enumerate(bones[:, 1]):
        seen = length[both[:, k], k]
        counts[j] = seen.size
        if seen.size:
            out[j] = float(np.median(seen))
    return out, counts


@dataclass(frozen=True)
class KnownBody:
    """One person's bone lengths ``(J,)`` m (NaN: the root) of ``topology``, each from
    ``samples`` ``(J,)`` measurements (0: predicted from the measured bones)."""

    topology: Topology
    lengths: FloatArray
    samples: npt.NDArray[np.int64]
    #: where the lengths were learned (a file, a live body), for the user's messages
    source: str = ""

    def __post_init__(self) -> None:
        j = self.topology.n_joints
        if np.shape(self.lengths) != (j,) or np.shape(self.samples) != (j,):
            raise RecordingError(
                f"a known body of {self.topology.name} has {j} bones' lengths and counts; got "
                f"{np.shape(self.lengths)} and {np.shape(self.samples)}"
            )
        bones = self.topology.parent_array() >= 0
        ok = np.isfinite(self.lengths[bones]) & (self.lengths[bones] > 0.005)
        ok &= self.lengths[bones] < 1.5
        if not ok.all():
            bad = [self.topology.joints[j] for j in np.flatnonzero(bones)[~ok]]
            raise RecordingError(
                f"a known body's bones are 5 mm to 1.5 m long; {', '.join(bad[:4])} "
                f"{'is' if len(bad) == 1 else 'are'} not"
            )
        if (np.asarray(self.samples) < 0).any():
            raise RecordingError("a known body's sample counts cannot be negative")

    @property
    def measured(self) -> npt.NDArray[np.bool_]:
        """``(J,)`` the bones measured (not predicted from the others)."""
        return np.asarray(self.samples >= KNOWN_MIN_SAMPLES)

    @classmethod
    def from_measurements(
        cls, topology: Topology, lengths: FloatArray, samples: npt.ArrayLike, source: str = ""
    ) -> KnownBody:
        """From each bone's measured length and count ``(J,)``: bones with fewer than
        :data:`KNOWN_MIN_SAMPLES` are predicted from the measured ones (the population's
        proportions scaled to them; Kinect v2 only); raises when too little was measured."""
        lengths = np.array(lengths, dtype=np.float64)
        counts = np.asarray(samples, dtype=np.int64).copy()
        bones = topology.parent_array() >= 0
        measured = bones & (counts >= KNOWN_MIN_SAMPLES) & np.isfinite(lengths)
        if measured.sum() < _KNOW_BONES:
            raise RecordingError(
                f"too little of the body was seen to know it: {int(measured.sum())} bones "
                f"tracked at both ends in {KNOWN_MIN_SAMPLES}+ frames, {_KNOW_BONES} needed"
            )
        missing = bones & ~measured
        if missing.any():
            if topology is not KINECT_V2:
                named = ", ".join(topology.joints[j] for j in np.flatnonzero(missing)[:4])
                raise RecordingError(
                    f"bones never measured ({named}) are predicted from Kinect v2's proportions "
                    f"only; {topology.name} has none"
                )
            ratios = kinect_v2_bone_ratios()
            height = lengths[measured].sum() / ratios[measured].sum()
            lengths[missing] = ratios[missing] * height
            counts[missing] = 0
        lengths[~bones] = np.nan
        counts[~bones] = 0
        return cls(topology, lengths, counts, source)

    @classmethod
    def from_body(cls, body: Body, topology: Topology, source: str = "") -> KnownBody:
        """The person of one recorded body, from the camera's tracked bones
        (:func:`measured_lengths`)."""
        lengths, counts = measured_lengths(body, topology)
        return cls.from_measurements(topology, lengths, counts, source or f"body {body.id}")

    def ratios(self, height_m: float) -> FloatArray:
        """``(J,)`` each bone over ``height_m``: the lengths as a length prior whose scale,
        before anything is measured, is that height."""
        return np.asarray(self.lengths / height_m)

    def judge(self, lengths: FloatArray, counts: npt.ArrayLike) -> bool | None:
        """Whether a body whose bones measure ``lengths`` ``(J,)`` m, each from ``counts``
        ``(J,)`` samples, is this person: ``None`` until :data:`_JUDGE_BONES` long bones it
        also measured have :data:`KNOWN_MIN_SAMPLES` each; then true when their overall scale
        is within 12 % of this body's and, after that scale, their median bone within 11 %."""
        n = np.asarray(counts)
        usable = (n >= KNOWN_MIN_SAMPLES) & self.measured & np.isfinite(lengths)
        bones = self.topology.parent_array() >= 0
        usable &= self.lengths >= np.median(self.lengths[bones])
        if usable.sum() < _JUDGE_BONES:
            return None
        share = lengths[usable] / self.lengths[usable]
        scale = float(np.median(share))
        shape = float(np.median(np.abs(share / scale - 1.0)))
        return abs(scale - 1.0) <= _SCALE_TOLERANCE and shape <= _SHAPE_TOLERANCE

    def claims(self, bodies: Sequence[Body]) -> npt.NDArray[np.bool_]:
        """``(len(bodies),)`` which recorded bodies are this person, judged on each one's
        whole take (:meth:`judge` of :func:`measured_lengths`); a body too little seen to be
        judged is taken to be them (the user said who is in view)."""
        out = np.zeros(len(bodies), dtype=bool)
        for i, b in enumerate(bodies):
            verdict = self.judge(*measured_lengths(b, self.topology))
            out[i] = verdict is None or verdict
        return out
