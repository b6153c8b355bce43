"""The one interface every clean-up stage and method implements, live and offline alike.

A stage holds state for a batch of ``B`` bodies as named arrays whose first dimension is ``B``.
:meth:`Stage.step` takes one frame for all ``B`` bodies; :meth:`Stage.sample` evaluates the
output at a later render time (methods that cannot predict return their last output). The
offline runner gives a stage with a compiled frame loop (:meth:`Stage.frames`: ``skelfix``,
``paper``) many frames at once, absent bodies skipped by a mask; any other stage it steps frame
by frame, with :meth:`snapshot`/:meth:`restore` leaving absent bodies untouched. Either way
:meth:`reset_rows` forgets bodies that were gone too long, and live and offline run the same
kernel on every frame.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..model.jit import Arr

__all__ = ["BONE_CV", "HOLD", "JOINT_CV", "FloatArray", "Stage", "finite_points"]

FloatArray = npt.NDArray[np.float64]
#: motion models for render-time prediction (:meth:`Stage.motion`)
HOLD, JOINT_CV, BONE_CV = 0, 1, 2


def finite_points(a: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """``(...,)`` bool: where a ``(..., 3)`` array has all three coordinates finite."""
    return np.asarray(np.isfinite(a).all(axis=-1), dtype=bool)


class Stage:
    """Base class: state arrays named in ``STATE``, created by :meth:`initial_state`."""

    STATE: tuple[str, ...] = ()
    #: whether :meth:`sample` predicts between frames (render-time interpolation)
    predicts: bool = False
    #: whether :meth:`frames` runs many frames in one compiled call
    has_frames: bool = False

    def __init__(self, n_joints: int, batch: int = 1) -> None:
        self.n_joints = n_joints
        self.batch = batch
        #: every body active: the mask :meth:`step` gives kernels that skip inactive bodies
        self.everyone = np.ones(batch, dtype=bool)
        self.last_out = np.full((batch, n_joints, 3), np.nan)
        self.reset()

    def initial_state(self, batch: int) -> dict[str, Arr]:
        """Fresh state arrays for ``batch`` bodies (override)."""
        return {}

    def reset(self) -> None:
        for name, arr in self.initial_state(self.batch).items():
            setattr(self, name, arr)
        self.last_out = np.full((self.batch, self.n_joints, 3), np.nan)

    def _arrays(self) -> list[str]:
        return [*self.STATE, "last_out"]

    def reset_rows(self, rows: npt.NDArray[np.bool_]) -> None:
        """Forget the bodies where ``rows`` ``(B,)`` is true."""
        if not rows.any():
            return
        fresh = self.initial_state(self.batch)
        fresh["last_out"] = np.full((self.batch, self.n_joints, 3), np.nan)
        for name in self._arrays():
            getattr(self, name)[rows] = fresh[name][rows]

    def snapshot(self) -> dict[str, Arr]:
        return {name: getattr(self, name).copy() for name in self._arrays()}

    def restore(self, snap: dict[str, Arr], rows: npt.NDArray[np.bool_]) -> None:
        """Put back the state of the bodies where ``rows`` is true."""
        for name in self._arrays():
            getattr(self, name)[rows] = snap[name][rows]

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        """One frame: ``t`` ``(B,)`` s, positions ``(B, J, 3)`` m, states ``(B, J)``.

        Returns ``(B, J, 3)`` output positions and ``(B, J)`` provenance codes.
        """
        raise NotImplementedError

    def frames(self, times: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8],
               present: npt.NDArray[np.bool_], f0: int, f1: int, out: FloatArray,
               prov: npt.NDArray[np.uint8]) -> None:  # fmt: skip
        """Frames ``f0``..``f1`` of a whole batch in one compiled call, as :meth:`step` frame by
        frame would with the absent bodies left untouched: ``times``, ``present`` ``(B, F)``,
        ``positions`` ``(F, B, J, 3)``, ``states`` ``(F, B, J)``; writes ``out``
        ``(B, F, J, 3)`` and ``prov`` ``(B, F, J)`` where a body is present. Only for a stage
        with :attr:`has_frames` (the caller steps any other frame by frame)."""
        raise NotImplementedError(f"{type(self).__name__} has no compiled frame loop")

    def sample(self, t: FloatArray) -> FloatArray:
        """Output at render time ``t`` ``(B,)`` (not before the last step); no state changes."""
        return self.last_out.copy()

    def motion(self) -> tuple[int, FloatArray]:
        """The motion model a display predicts the last output with, and its velocities
        ``(B, J, 3)`` m/s: :data:`HOLD` (none; zeros), :data:`JOINT_CV` (each joint moves at its
        velocity) or :data:`BONE_CV` (the root moves at its velocity, every bone vector at its
        own, each put back on its length and the tree rebuilt parent first)."""
        return HOLD, np.zeros((self.batch, self.n_joints, 3))
