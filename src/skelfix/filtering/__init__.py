"""Stage 2 of the paper (Kalman filtering) and the reference filters people use today."""

from .holt import HOLT_PRESETS, HoltFilter, HoltParams
from .kalman import KalmanParams, KalmanStage, Noise
from .lerp import LerpFilter, LerpParams
from .one_euro import OneEuroFilter, OneEuroParams

__all__ = [
    "HOLT_PRESETS",
    "HoltFilter",
    "HoltParams",
    "KalmanParams",
    "KalmanStage",
    "LerpFilter",
    "LerpParams",
    "Noise",
    "OneEuroFilter",
    "OneEuroParams",
]
