"""The built-in source: a simulated performer in front of a simulated Kinect v2."""

from __future__ import annotations

from ..model.recording import Recording
from ..synth.performer import perform
from ..synth.simulator import observe

__all__ = ["simulated"]


def simulated(motion: str, seed: int = 0, seconds: float = 60.0) -> Recording:
    """``seconds`` of ``motion`` as the camera sees it (looped by the server)."""
    obs, _ = observe(perform(motion, seconds=seconds, seed=seed), seed=seed)
    return obs
