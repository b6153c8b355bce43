"""Compile (or load from numba's cache) what the live service and ``clean`` run, before a user
waits for it: ``scripts/setup`` calls :func:`warm_up`."""

from __future__ import annotations

from collections.abc import Sequence

from .pipeline import BodyFrame, LivePipeline, clean_many
from .scene.avatar import bone_rotations
from .synth.waving import waving

__all__ = ["warm_up"]


def warm_up(methods: Sequence[str] = ("skelfix", "paper")) -> None:
    """Compile (or load from numba's cache) what cleaning with ``methods`` runs, live and
    offline and at a display rate, on a 1 s synthetic take, and the avatar's bone frames:
    ``scripts/setup`` does it so that the first live session does not wait ~20 s for the
    compiler."""
    rec = waving(seconds=1.0, seed=0)
    body = rec.bodies[0]
    for m in methods:
        clean_many([rec], m)
        clean_many([rec], m, rate_hz=90.0)
        live = LivePipeline(m, rec.topology)
        for f in range(3):
            live.process(float(rec.times[f]), {"w": BodyFrame(body.positions[f], body.states[f])})
        live.sample(float(rec.times[2]) + 0.01)
    bone_rotations(body.positions[:1])  # the VR outputs' and BVH files' bone frames
