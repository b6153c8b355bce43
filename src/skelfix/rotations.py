"""Rotation matrices (right-handed, active: ``R @ v`` rotates the vector ``v``)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["axis_rotation", "euler_matrix"]


def axis_rotation(axis: str, angle_rad: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``(..., 3, 3)`` rotations by ``angle_rad`` ``(...)`` radians about axis X, Y or Z."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    ax = axis.upper()
    if ax == "X":
        m = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif ax == "Y":
        m = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    elif ax == "Z":
        m = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    else:
        raise ValueError(f"axis must be X, Y or Z, got {axis!r}")
    return np.moveaxis(np.asarray(m, dtype=np.float64), (0, 1), (-2, -1))


def euler_matrix(angles_deg: npt.ArrayLike, order: str) -> npt.NDArray[np.float64]:
    """Compose ``R = R_order[0] · R_order[1] · R_order[2]`` from ``(..., 3)`` (x, y, z) degrees.

    ``order`` names the axes left to right, e.g. ``"ZYX"`` gives ``Rz · Ry · Rx``.
    """
    a = np.radians(np.asarray(angles_deg, dtype=np.float64))
    r = np.broadcast_to(np.eye(3), (*a.shape[:-1], 3, 3)).copy()
    for ax in order.upper():
        r = r @ axis_rotation(ax, a[..., "XYZ".index(ax)])
    return r
