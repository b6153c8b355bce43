"""Rotation matrices (right-handed, active: ``R @ v`` rotates the vector ``v``)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

__all__ = ["axis_rotation", "bend_direction", "euler_matrix", "unit_rows"]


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
        raise ConfigError(f"axis must be X, Y or Z, got {axis!r}")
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


def unit_rows(v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``(..., 3)`` each vector of ``v`` over its length (a zero vector stays zero)."""
    return np.asarray(v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12))


def bend_direction(
    d: npt.ArrayLike, fwd: npt.ArrayLike, up: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """``(..., 3)`` unit direction across a limb segment ``d`` (unit, ``(..., 3)``) in a body
    whose front and up are ``fwd`` and ``up`` (unit, orthogonal, broadcast against ``d``):
    forwards with the segment hanging, up with it pointing forwards, turning smoothly with the
    segment wherever it points. It is the forward-and-up direction of a segment pointing
    forward-down, carried to ``d`` by the least rotation that takes that segment there. A
    direction field on the sphere must break somewhere: this one breaks only with the segment
    pointing backward-up, where no arm goes.

    Used where a pose has to say which way an elbow bends or a thumb sits. Taking the front as
    seen across the segment instead breaks with the segment pointing forwards *and* backwards,
    and any switch to another rule near there makes the result jump between frames."""
    d = np.asarray(d, dtype=np.float64)
    fwd, up = np.asarray(fwd, dtype=np.float64), np.asarray(up, dtype=np.float64)
    base = unit_rows(fwd - up)  # the segment pointing forward-down
    across = unit_rows(fwd + up)  # the direction across it
    c = np.sum(base * d, -1, keepdims=True)
    axis = np.cross(base, d)  # the rotation's axis times sin(angle)
    k_across = np.cross(axis, across)
    # Rodrigues' formula with 1 - cos = sin² / (1 + cos): no angle needed
    turned = across + k_across + np.cross(axis, k_across) / np.maximum(1.0 + c, 1e-9)
    return unit_rows(turned - np.sum(turned * d, -1, keepdims=True) * d)
