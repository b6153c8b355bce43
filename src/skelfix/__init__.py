"""skelfix: clean, steady skeletons from a single depth camera, live and offline, for VR.

The public API::

    import skelfix
    rec = skelfix.read("take.skeleton")        # any supported format
    skelfix.write(rec, "take.csv")             # the tidy skelfix CSV
"""

from .errors import (
    FormatError,
    RecordingError,
    SkelfixError,
    TruncatedFileError,
    UnknownFormatError,
)
from .formats import FORMATS, ReadOptions, read, write
from .mapping import to_kinect_v2
from .metrics import bone_length_cv, state_shares
from .recording import Body, Provenance, Recording, State
from .skeleton import TOPOLOGIES, Topology, topology_by_name

__version__ = "0.1.0"

__all__ = [
    "FORMATS",
    "TOPOLOGIES",
    "Body",
    "FormatError",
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
    "read",
    "state_shares",
    "to_kinect_v2",
    "topology_by_name",
    "write",
]
