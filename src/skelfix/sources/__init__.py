"""Where live frames come from: a replayed recording (:mod:`.replay`, the one pacer every
replay uses), the simulated performer (:mod:`.simulate`) and network ingest from capture
bridges (:mod:`.ingest`, UDP datagrams and the ``/ingest`` WebSocket)."""

from .replay import apaced, frames, paced, schedule
from .simulate import simulated

__all__ = ["apaced", "frames", "paced", "schedule", "simulated"]
