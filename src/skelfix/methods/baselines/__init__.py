"""The filters people use today, for comparison: Kinect SDK Holt, One Euro, Amethyst LERP, raw."""

from .holt import HOLT_PRESETS, HoltFilter, HoltParams
from .lerp import LerpFilter, LerpParams
from .one_euro import OneEuroFilter, OneEuroParams
from .raw import RawMethod

__all__ = [
    "HOLT_PRESETS",
    "HoltFilter",
    "HoltParams",
    "LerpFilter",
    "LerpParams",
    "OneEuroFilter",
    "OneEuroParams",
    "RawMethod",
]
