"""skelfix: clean, steady skeletons from a single depth camera, live and offline, for VR.

The public API::

    import skelfix
    rec = skelfix.read("take.skeleton")                # any supported format
    out = skelfix.clean(rec)                           # the default method, "skelfix"
    out = skelfix.clean(rec, "paper", rate=90)         # the paper's method, at 90 Hz
    skelfix.write(out, "take.clean.csv")               # the tidy skelfix CSV
    xyz = skelfix.clean(positions, topology="kinect_v2")   # a (T, J, 3) array of one body

    live = skelfix.LivePipeline("skelfix")             # live: one call per camera frame
    frame = live.push(t, {"body-1": positions})        # positions (J, 3) m, NaN = missing
    pose = live.sample(t + 1 / 90)                     # at the display's rate, between frames

Errors are :class:`SkelfixError` subclasses (:mod:`skelfix.errors`).
"""

from .errors import (
    FormatError,
    MethodError,
    RecordingError,
    SkelfixError,
    TruncatedFileError,
    UnknownFormatError,
)
from .formats import FORMATS, ReadOptions, read, write
from .methods import METHODS
from .model.mapping import to_kinect_v2
from .model.metrics import bone_length_cv, state_shares
from .model.recording import Body, Provenance, Recording, State
from .model.skeleton import TOPOLOGIES, Topology, topology_by_name
from .pipeline import BodyFrame, LivePipeline, clean

__version__ = "0.1.0"

__all__ = [
    "FORMATS",
    "METHODS",
    "TOPOLOGIES",
    "Body",
    "BodyFrame",
    "FormatError",
    "LivePipeline",
    "MethodError",
    "Provenance",
    "ReadOptions",
    "Recording",
    "RecordingError",
    "SkelfixError",
    "State",
    "Topology",
    "TruncatedFileError",
    "UnknownFormatError",
    "__version__",
    "bone_length_cv",
    "clean",
    "read",
    "state_shares",
    "to_kinect_v2",
    "topology_by_name",
    "write",
]
