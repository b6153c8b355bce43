"""The real room's analogue: where the floor is, seen from the camera, from the feet over time.

Kinect camera space has no floor. :class:`FloorEstimator` collects the cleaned feet's positions
and fits the plane ``y = a·x + b·z + c`` by least squares, twice, the second time without the
points more than 3 cm above the first fit (lifted feet). From the plane come the camera's tilt
and height, and :meth:`FloorEstimator.to_room` maps camera space into the room frame: metres,
floor at y = 0, +Y up, the camera at (0, height, 0) looking along +Z (tilt removed). Before
enough feet are seen it assumes a level camera 1.0 m above the floor.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import numpy.typing as npt

from .skeleton import KINECT_V2

__all__ = ["FloorEstimator"]

_FEET = [KINECT_V2.index(n) for n in ("FootLeft", "FootRight")]
_MIN_POINTS = 30


class FloorEstimator:
    def __init__(self, capacity: int = 600, refit_every: int = 15) -> None:
        self.points: deque[npt.NDArray[np.float64]] = deque(maxlen=capacity)
        self.refit_every = refit_every
        self._since = 0
        self.height_m = 1.0
        self.tilt_deg = 0.0
        self.rotation = np.eye(3)
        self.fitted = False

    def add(self, positions: npt.NDArray[np.float64], states: npt.NDArray[np.int8]) -> None:
        """Feed one body's cleaned camera-space joints ``(J, 3)`` and camera states ``(J,)``."""
        for j in _FEET:
            p = positions[j]
            if states[j] == 2 and np.all(np.isfinite(p)):
                self.points.append(p.copy())

    def frame_done(self) -> None:
        """Call once per frame: refits the plane every ``refit_every`` frames."""
        self._since += 1
        if self._since >= self.refit_every:
            self.fit()

    def fit(self) -> bool:
        """Fit the plane to the feet seen so far (once enough are in); whether it was fitted."""
        if len(self.points) < _MIN_POINTS:
            return False
        self._since = 0
        self._fit()
        return self.fitted

    def _fit(self) -> None:
        pts = np.asarray(self.points)
        a_mat = np.column_stack([pts[:, 0], pts[:, 2], np.ones(len(pts))])
        coef, *_ = np.linalg.lstsq(a_mat, pts[:, 1], rcond=None)
        keep = pts[:, 1] - a_mat @ coef < 0.03
        if keep.sum() >= _MIN_POINTS // 2:
            coef, *_ = np.linalg.lstsq(a_mat[keep], pts[keep, 1], rcond=None)
        a, b, c = coef
        normal = np.array([-a, 1.0, -b])
        normal /= np.linalg.norm(normal)
        if normal[1] < 0.7:  # more than ~45° off level: not a floor we believe in
            return
        self.height_m = float(-c * normal[1])  # distance from the camera origin to the plane
        # Rotation taking the floor's normal to +Y (about the axis normal × Y).
        axis = np.cross(normal, [0.0, 1.0, 0.0])
        s = np.linalg.norm(axis)
        cth = float(normal[1])
        if s < 1e-9:
            self.rotation = np.eye(3)
        else:
            k = axis / s
            kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
            self.rotation = np.eye(3) + s * kx + (1 - cth) * kx @ kx
        self.tilt_deg = float(np.degrees(np.arctan2(-normal[2], normal[1])))
        self.fitted = True

    def to_room(self, positions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Camera space ``(..., 3)`` → room frame (floor at y = 0)."""
        out = positions @ self.rotation.T
        out[..., 1] += self.height_m
        return np.asarray(out)
