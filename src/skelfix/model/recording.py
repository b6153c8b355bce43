"""The data model: a recording of bodies over time.

Shape rule, stated once: **the first dimension of every array is time**, the last of a position
array is xyz. For a recording of ``T`` frames and a topology of ``J`` joints, each body holds

- ``positions``: ``(T, J, 3)`` float64, metres, in the recording's frame
  (see :mod:`skelfix.model.frames`);
  ``NaN`` wherever the joint has no position (never ``(0, 0, 0)``);
- ``states``: ``(T, J)`` int8, the Kinect tracking state (:class:`State`); ``NOT_TRACKED`` where
  the body is absent;
- ``present``: ``(T,)`` bool, the frames in which the body exists;
- ``provenance``: ``(T, J)`` uint8 (:class:`Provenance`) or ``None`` for raw input;
- ``extras``: per-frame extra channels by name, each ``(T, ...)`` (for example NTU's
  ``orientation_wxyz`` ``(T, J, 4)``) so that writers of the same format can keep them.

``times`` is ``(T,)`` float64 seconds, non-decreasing. Every body of a recording spans all ``T``
frames; ``present`` says where it really is, so a body may leave and come back under its id.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import RecordingError
from .skeleton import Topology

__all__ = [
    "PROVENANCE_WORDS",
    "STATE_WORDS",
    "Body",
    "Provenance",
    "Recording",
    "State",
]

FloatArray = npt.NDArray[np.float64]


class State(IntEnum):
    """Kinect ``TrackingState``: how the camera obtained a joint."""

    NOT_TRACKED = 0
    INFERRED = 1
    TRACKED = 2


STATE_WORDS: dict[int, str] = {
    State.NOT_TRACKED: "not_tracked",
    State.INFERRED: "inferred",
    State.TRACKED: "tracked",
}


class Provenance(IntEnum):
    """How a clean-up stage obtained an output joint (``NONE`` = raw input, no stage ran).

    Colours of the paper's figures: tracked white, untracked black, fitted blue, estimated red.
    """

    NONE = 0
    TRACKED = 1
    UNTRACKED = 2
    FITTED = 3
    ESTIMATED = 4
    PREDICTED = 5
    SWAPPED = 6


PROVENANCE_WORDS: dict[int, str] = {
    Provenance.NONE: "",
    Provenance.TRACKED: "tracked",
    Provenance.UNTRACKED: "untracked",
    Provenance.FITTED: "fitted",
    Provenance.ESTIMATED: "estimated",
    Provenance.PREDICTED: "predicted",
    Provenance.SWAPPED: "swapped",
}


@dataclass
class Body:
    """One tracked person over the frames of a recording (shapes in the module docstring)."""

    id: str
    positions: FloatArray
    states: npt.NDArray[np.int8]
    present: npt.NDArray[np.bool_]
    provenance: npt.NDArray[np.uint8] | None = None
    extras: dict[str, npt.NDArray[Any]] = field(default_factory=dict)

    @classmethod
    def empty(cls, body_id: str, n_frames: int, n_joints: int) -> Body:
        """A body absent from every frame, ready to be filled."""
        return cls(
            id=body_id,
            positions=np.full((n_frames, n_joints, 3), np.nan),
            states=np.zeros((n_frames, n_joints), dtype=np.int8),
            present=np.zeros(n_frames, dtype=bool),
        )

    @property
    def span(self) -> tuple[int, int] | None:
        """(first, last) frame index the body is present in, inclusive; ``None`` if never."""
        idx = np.flatnonzero(self.present)
        if idx.size == 0:
            return None
        return int(idx[0]), int(idx[-1])

    def take(self, frames: npt.NDArray[np.intp] | slice) -> Body:
        """The same body restricted to some frames (arrays copied)."""
        return Body(
            id=self.id,
            positions=self.positions[frames].copy(),
            states=self.states[frames].copy(),
            present=self.present[frames].copy(),
            provenance=None if self.provenance is None else self.provenance[frames].copy(),
            extras={k: v[frames].copy() for k, v in self.extras.items()},
        )


@dataclass
class Recording:
    """Bodies of one topology over common timestamps, plus metadata.

    ``meta`` keys used by skelfix: ``format`` (reader name), ``source`` (path), ``frame``
    (coordinate frame, see :mod:`skelfix.model.frames`), ``units`` (always ``"m"`` inside),
    ``frame_rate_hz`` (nominal rate when the format states one), ``has_states`` (whether the
    source gave tracking states; when false every present joint is marked tracked).
    """

    times: FloatArray
    topology: Topology
    bodies: list[Body] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=np.float64)
        self.validate()

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame (0 for fewer than two frames)."""
        return float(self.times[-1] - self.times[0]) if self.n_frames > 1 else 0.0

    @property
    def frame_rate(self) -> float | None:
        """Frames per second: the median of 1/Δt over the frames, else the nominal rate."""
        if self.n_frames > 1:
            dt = np.diff(self.times)
            dt = dt[dt > 0]
            if dt.size:
                return float(1.0 / np.median(dt))
        rate = self.meta.get("frame_rate_hz")
        return float(rate) if rate else None

    def body(self, body_id: str) -> Body:
        for b in self.bodies:
            if b.id == body_id:
                return b
        known = ", ".join(b.id for b in self.bodies) or "none"
        raise RecordingError(f"no body {body_id!r} in the recording (bodies: {known})")

    def __iter__(self) -> Iterator[Body]:
        return iter(self.bodies)

    def validate(self) -> None:
        """Raise :class:`RecordingError` when shapes, dtypes or times break the model."""
        t = self.times
        if t.ndim != 1:
            raise RecordingError(f"times must be (T,), got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise RecordingError("times must be finite")
        if t.size > 1 and np.any(np.diff(t) < 0):
            k = int(np.flatnonzero(np.diff(t) < 0)[0]) + 1
            raise RecordingError(f"times go backwards at frame {k}: {t[k - 1]} then {t[k]}")
        n, j = t.shape[0], self.topology.n_joints
        ids = [b.id for b in self.bodies]
        if len(set(ids)) != len(ids):
            raise RecordingError(f"body ids are not unique: {ids}")
        for b in self.bodies:
            if b.positions.shape != (n, j, 3):
                raise RecordingError(
                    f"body {b.id}: positions must be {(n, j, 3)}, got {b.positions.shape}"
                )
            if b.states.shape != (n, j):
                raise RecordingError(f"body {b.id}: states must be {(n, j)}, got {b.states.shape}")
            if b.present.shape != (n,):
                raise RecordingError(f"body {b.id}: present must be {(n,)}")
            if b.provenance is not None and b.provenance.shape != (n, j):
                raise RecordingError(f"body {b.id}: provenance must be {(n, j)}")
            for name, arr in b.extras.items():
                if arr.shape[:1] != (n,):
                    raise RecordingError(f"body {b.id}: extra {name!r} must start with {n}")

    def take(self, frames: npt.NDArray[np.intp] | slice) -> Recording:
        """The recording restricted to some frames (bodies never present there are dropped)."""
        bodies = [b.take(frames) for b in self.bodies]
        return Recording(
            times=self.times[frames].copy(),
            topology=self.topology,
            bodies=[b for b in bodies if b.present.any()],
            meta=dict(self.meta),
        )
