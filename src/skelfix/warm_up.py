"""Compile (or load from numba's cache) what the live service and ``clean`` run, before a user
waits for it: ``scripts/setup`` calls :func:`warm_up`."""

from __future__ import annotations

from collections.abc import Sequence

from .methods import METHODS, parse_method
from .pipeline import BodyFrame, LivePipeline, clean_many
from .scene.avatar import bone_rotations
from .synth.waving import waving

__all__ = ["warm_up"]


def warm_up(methods: Sequence[str] | None = None) -> None:
    """Compile (or load from numba's cache) what cleaning with ``methods`` (default: every
    method of the registry) runs: live, offline and at a display rate for a live method, the
    whole take for a whole-recording one, on a 1 s synthetic take; and the avatar's bone
    frames. ``scripts/setup`` does it so that no first session or ``clean`` waits for the
    compiler (``skelfix-offline``, the default of ``clean``, was 51 s of silence)."""
    rec = waving(seconds=1.0, seed=0)
    body = rec.bodies[0]
    for m in METHODS if methods is None else methods:
        clean_many([rec], m)
        if parse_method(m)[0].offline:
            continue
        clean_many([rec], m, rate_hz=90.0)
        live = LivePipeline(m, rec.topology)
        for f in range(3):
            live.process(float(rec.times[f]), {"w": BodyFrame(body.positions[f], body.states[f])})
        live.sample(float(rec.times[2]) + 0.01)
    bone_rotations(body.positions[:1])  # the VR outputs' and BVH files' bone frames
