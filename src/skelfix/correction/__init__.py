"""Stage 1 of the paper: bone-length correction and estimation of untracked joints."""

from .bones import BoneCorrection, CorrectionParams, limb_joints

__all__ = ["BoneCorrection", "CorrectionParams", "limb_joints"]
