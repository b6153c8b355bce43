"""The real room's analogue: where the floor is and which way is up, seen from the camera.

Kinect camera space has no floor. :class:`FloorEstimator` collects what the cleaned bodies say
about it and fits the floor as a plane in camera space, ``n·p + h = height of p above the
floor`` (``n`` the unit up vector, ``h`` the camera's height). From it :meth:`to_room` maps
camera space into the room frame (:data:`skelfix.model.frames.ROOM`: floor at y = 0, +Y up, the
camera at ``(0, h, 0)`` looking along +Z with its tilt removed).

Where each part comes from, best first:

1. **set by hand** (``--floor A,B,C,D`` in Kinect's FloorClipPlane form, ``--camera-height``,
   ``--tilt``), or **the source's own floor plane** (a recording's ``meta["floor_plane"]``);
2. **up**: the body's vertical axis while standing — mid-ankles to SpineShoulder, in frames
   where both knees are straight — averaged over time with outliers dropped; seated (knees
   bent near a right angle), the shins' axis together with the normal of the seat the hip line
   and the thighs span; with neither, the trunk's axis (SpineBase to SpineShoulder), which an
   upper-body-only person keeps near vertical; a wide spread of feet over the floor (someone
   walking about) gives the plane through them, which then wins;
3. **height**: the feet's lower envelope over time (their 10th percentile along up, less the
   foot joint's own height above the sole, :data:`FOOT_JOINT_HEIGHT_M`), else the ankles'
   (:data:`ANKLE_JOINT_HEIGHT_M`); with neither in view, SpineBase's height from the body's own
   proportions (:data:`HIP_OVER_TRUNK`, a standing adult's: a guess, shown by its confidence).

Each fit has a ``source`` and a ``confidence`` (0–1) that the viewer shows. Points that are not
finite or further than :data:`MAX_RANGE_M` from the camera are ignored (a room is metres).
Before anything is known, a level camera 1.0 m above the floor is assumed (confidence 0).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import TypedDict

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..model.frames import CAMERA, ROOM
from ..model.recording import Recording, State
from ..model.skeleton import KINECT_V2

__all__ = [
    "ANKLE_JOINT_HEIGHT_M",
    "FOOT_JOINT_HEIGHT_M",
    "HIP_OVER_TRUNK",
    "MAX_RANGE_M",
    "FloorEstimator",
    "FloorFit",
    "body_up",
    "plane_from_tilt",
    "room_frame",
]

FloatArray = npt.NDArray[np.float64]
_J = KINECT_V2.index
_FEET = [_J("FootLeft"), _J("FootRight")]
_ANKLES = [_J("AnkleLeft"), _J("AnkleRight")]
#: Kinect v2's foot joints sit on the forefoot, this far above the sole (m)
FOOT_JOINT_HEIGHT_M = 0.03
#: the ankle joint's height above the sole (m; about 0.04 of an adult's stature)
ANKLE_JOINT_HEIGHT_M = 0.07
#: SpineBase's height above the floor over the SpineBase−SpineShoulder distance, a standing
#: adult's proportions (hip height ≈ 0.53, hip to the base of the neck ≈ 0.275 of the stature)
HIP_OVER_TRUNK = 0.53 / 0.275
#: points further than this from the camera are not a room's (m)
MAX_RANGE_M = 20.0
_MIN_FEET = 30
_MIN_UP = 8
_STRAIGHT_KNEE_DEG = 160.0
_SPREAD_FOR_PLANE_M = 0.5
_MIN_SEEN_SHARE = 0.25
_TRACKED = int(State.TRACKED)
#: the body's axis is sampled every this-many bodies added
UP_EVERY = 2


@dataclass(frozen=True)
class FloorFit:
    """A floor in camera space: unit ``normal`` (up) and the camera's ``height_m`` above it."""

    normal: FloatArray
    height_m: float
    source: str
    confidence: float

    @property
    def tilt_deg(self) -> float:
        """The camera's pitch: positive when it looks down."""
        return float(np.degrees(np.arctan2(-self.normal[2], self.normal[1])))

    @property
    def roll_deg(self) -> float:
        return float(np.degrees(np.arctan2(self.normal[0], self.normal[1])))


def plane_from_tilt(tilt_deg: float) -> FloatArray:
    """The up vector in camera space of a camera pitched ``tilt_deg`` down (no roll)."""
    a = np.radians(tilt_deg)
    return np.array([0.0, np.cos(a), -np.sin(a)])


def _unit(v: FloatArray) -> FloatArray:
    return np.asarray(v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12))


def _angle_deg(a: FloatArray, b: FloatArray) -> FloatArray:
    cos = np.sum(_unit(a) * _unit(b), axis=-1)
    return np.asarray(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def body_up(positions: FloatArray, states: npt.NDArray[np.int8]) -> tuple[FloatArray | None, str]:
    """One frame's estimate of up in camera space from a body ``(J, 3)``: its standing axis
    (mid-ankles to SpineShoulder, both knees straight), else its trunk's; and which it is."""
    tracked = (states == _TRACKED) & np.isfinite(positions).all(axis=-1)

    def ok(*names: str) -> bool:
        return all(tracked[_J(n)] for n in names)

    top = positions[_J("SpineShoulder")]
    legs = ("HipLeft", "HipRight", "KneeLeft", "KneeRight", "AnkleLeft", "AnkleRight")
    if ok(*legs):
        bend = []
        for side in ("Left", "Right"):
            hip, knee, ankle = (positions[_J(f"{n}{side}")] for n in ("Hip", "Knee", "Ankle"))
            bend.append(float(_angle_deg(knee - hip, ankle - knee)))
        if ok("SpineShoulder") and max(bend) < 180.0 - _STRAIGHT_KNEE_DEG:
            mid = 0.5 * (positions[_J("AnkleLeft")] + positions[_J("AnkleRight")])
            return _unit(top - mid), "standing"
        if all(60.0 < b < 120.0 for b in bend):
            knees = positions[[_J("KneeLeft"), _J("KneeRight")]]
            shins = _unit(knees - positions[[_J("AnkleLeft"), _J("AnkleRight")]]).sum(axis=0)
            thighs = _unit(knees - positions[[_J("HipLeft"), _J("HipRight")]]).sum(axis=0)
            right = positions[_J("HipRight")] - positions[_J("HipLeft")]
            seat = _unit(np.cross(right, thighs))
            if float(np.dot(seat, shins)) > 0:
                return _unit(_unit(shins) + seat), "seated"
    if ok("SpineShoulder", "SpineBase", "SpineMid"):
        return _unit(top - positions[_J("SpineBase")]), "trunk"
    return None, ""


def _robust_mean_dir(samples: FloatArray, within_deg: float = 8.0) -> tuple[FloatArray, float]:
    """The mean direction of unit vectors with those beyond ``within_deg`` of the median
    dropped, and the spread (degrees, RMS) of the rest."""
    med = _unit(np.median(samples, axis=0))
    keep = _angle_deg(samples, med[None]) <= within_deg
    kept = samples[keep] if keep.sum() >= max(3, len(samples) // 3) else samples
    mean = _unit(kept.mean(axis=0))
    spread = float(np.sqrt(np.mean(_angle_deg(kept, mean[None]) ** 2)))
    return mean, spread


class FloorOptions(TypedDict, total=False):
    """The floor set by hand, as :class:`FloorEstimator`'s keywords."""

    plane: tuple[float, float, float, float]
    height_m: float
    tilt_deg: float


#: bodies whose own floors lie within this (m) agree on one floor
AGREE_M = 0.15


def _agreeing(points: FloatArray, keys: list[str], n: FloatArray) -> npt.NDArray[np.bool_]:
    """The samples of the bodies that agree on the floor: each body's floor (its lowest tenth
    along ``n``) against the others', and the group within :data:`AGREE_M` of one another that
    holds the most samples kept. One body (or none named): every sample."""
    names = np.asarray(keys)
    bodies = np.unique(names)
    if len(bodies) < 2:
        return np.ones(len(points), dtype=bool)
    along = points @ n
    own = np.array([np.percentile(along[names == b], 10) for b in bodies])
    count = np.array([np.count_nonzero(names == b) for b in bodies])
    near = np.abs(own[:, None] - own[None, :]) <= AGREE_M
    best = int(np.argmax(near @ count))
    return np.isin(names, bodies[near[best]])


class FloorEstimator:
    """Collects bodies frame by frame (:meth:`add`, :meth:`frame_done`) and fits the floor.

    ``plane`` (Kinect FloorClipPlane ``A, B, C, D``: up normal and camera height), ``height_m``
    and ``tilt_deg`` fix those parts of the fit by hand (a source's plane counts as ``plane``).
    """

    def __init__(
        self,
        capacity: int = 600,
        refit_every: int = 15,
        *,
        plane: tuple[float, float, float, float] | None = None,
        height_m: float | None = None,
        tilt_deg: float | None = None,
        plane_source: str = "manual",
    ) -> None:
        self.feet: deque[FloatArray] = deque(maxlen=capacity)
        self.up: dict[str, deque[FloatArray]] = {
            k: deque(maxlen=capacity) for k in ("standing", "seated", "trunk")
        }
        self.ankles: deque[FloatArray] = deque(maxlen=capacity)
        #: the body each foot and ankle sample came from (:meth:`add`'s ``body``)
        self.keys: dict[str, deque[str]] = {k: deque(maxlen=capacity) for k in ("feet", "ankles")}
        #: per body-frame added: whether its feet / ankles were tracked (what share of the time
        #: the legs are really in view: a few stray "tracked" ankles of legs out of view are not)
        self.seen: dict[str, deque[bool]] = {k: deque(maxlen=capacity) for k in ("feet", "ankles")}
        self.hips: deque[tuple[FloatArray, float]] = deque(maxlen=capacity)
        self.refit_every = refit_every
        self._since = 0
        self._adds = 0
        self.fixed_normal: FloatArray | None = None
        self.fixed_height: float | None = height_m
        self.fixed_source = plane_source
        if plane is not None:
            a, b, c, d = (float(v) for v in plane)
            n = np.array([a, b, c])
            norm = float(np.linalg.norm(n))
            if not (np.isfinite(norm) and norm > 0 and np.isfinite(d)):
                raise ConfigError(f"a floor plane needs a non-zero normal, got {plane}")
            self.fixed_normal = n / norm
            if self.fixed_height is None:
                self.fixed_height = d / norm
        elif tilt_deg is not None:
            if not (np.isfinite(tilt_deg) and abs(tilt_deg) < 90):
                raise ConfigError(
                    f"tilt_deg must be in (-90, 90) degrees, got {tilt_deg}", parameter="tilt_deg"
                )
            self.fixed_normal = plane_from_tilt(tilt_deg)
        if self.fixed_height is not None and not (0 < self.fixed_height < MAX_RANGE_M):
            raise ConfigError(f"the camera height must be in (0, {MAX_RANGE_M:g}) m, got "
                             f"{self.fixed_height}")  # fmt: skip
        self.floor = FloorFit(np.array([0.0, 1.0, 0.0]), 1.0, "default", 0.0)
        self.rotation = np.eye(3)
        self._apply(self._fit() if self._fixed_complete() else self.floor)

    # -- what the bodies say ---------------------------------------------------------------
    def add(self, positions: FloatArray, states: npt.NDArray[np.int8], body: str = "") -> None:
        """Feed one body's cleaned camera-space joints ``(J, 3)`` and camera states ``(J,)``;
        ``body`` names it (the fit takes the floor the most samples agree on, body by body, so a
        ghost far from the people does not move it).

        Feet, ankles and hips every time; the body's axis every :data:`UP_EVERY`-th call (it
        changes slowly, and costs the most)."""
        pos = np.asarray(positions, dtype=np.float64)
        sane = np.isfinite(pos).all(axis=-1) & (np.abs(pos) < MAX_RANGE_M).all(axis=-1)
        if not sane.any():
            return
        tracked = sane & (np.asarray(states) == _TRACKED)
        for name, joints, store in (("feet", _FEET, self.feet), ("ankles", _ANKLES, self.ankles)):
            here = [j for j in joints if tracked[j]]
            store.extend(pos[j].copy() for j in here)
            self.keys[name].extend(body for _ in here)
            self.seen[name].append(bool(here))
        base, top = _J("SpineBase"), _J("SpineShoulder")
        if tracked[base] and tracked[top]:
            self.hips.append((pos[base].copy(), float(np.linalg.norm(pos[top] - pos[base]))))
        self._adds += 1
        if self._adds % UP_EVERY == 0:
            st = np.where(sane, states, State.NOT_TRACKED).astype(np.int8)
            up, kind = body_up(pos, st)
            if up is not None:
                self.up[kind].append(up)

    def frame_done(self) -> None:
        """Call once per frame: refits every ``refit_every`` frames."""
        self._since += 1
        if self._since >= self.refit_every:
            self.fit()

    # -- the fit -------------------------------------------------------------------------------
    @property
    def height_m(self) -> float:
        return self.floor.height_m

    @property
    def tilt_deg(self) -> float:
        return self.floor.tilt_deg

    @property
    def fitted(self) -> bool:
        return self.floor.source != "default"

    def set_plane(self, plane: tuple[float, float, float, float], source: str) -> None:
        """Use a source's floor plane (``A, B, C, D``) from now on, unless set by hand."""
        if self.fixed_source == "manual" and self.fixed_normal is not None:
            return
        n = np.asarray(plane[:3], dtype=np.float64)
        norm = float(np.linalg.norm(n))
        self.fixed_normal, self.fixed_height = n / norm, float(plane[3]) / norm
        self.fixed_source = source
        self._apply(self._fit())

    def set_up(self, up: tuple[float, float, float], source: str) -> None:
        """Use a source's gravity (its up direction in camera space) from now on, unless the
        floor was set by hand; the camera's height is still fitted from the feet."""
        if self.fixed_source == "manual" and self.fixed_normal is not None:
            return
        n = np.asarray(up, dtype=np.float64)
        norm = float(np.linalg.norm(n))
        if not (np.isfinite(norm) and norm > 0):
            raise ConfigError(f"an up direction needs a non-zero vector, got {up}")
        old = self.fixed_normal if self.fixed_source == source else None
        if old is not None and float(np.dot(old, n / norm)) > np.cos(np.radians(0.5)):
            return  # the same within half a degree: no refit
        self.fixed_normal, self.fixed_source = n / norm, source
        self._apply(self._fit())

    def _fixed_complete(self) -> bool:
        return self.fixed_normal is not None and self.fixed_height is not None

    def fit(self) -> bool:
        """Refit from everything collected; whether a floor is now known (not the default)."""
        self._since = 0
        self._apply(self._fit())
        return self.fitted

    def _normal(self) -> tuple[FloatArray, str, float] | None:
        if self.fixed_normal is not None:
            return self.fixed_normal, self.fixed_source, 1.0
        feet = np.asarray(self.feet)
        if len(feet):
            feet = feet[_agreeing(feet, list(self.keys["feet"]), self.floor.normal)]
        if len(feet) >= _MIN_FEET:
            centred = feet - feet.mean(axis=0)
            extent = np.sqrt(np.linalg.eigvalsh(centred.T @ centred / len(feet)))
            if extent[1] > _SPREAD_FOR_PLANE_M:  # feet over an area: the plane through them
                _, _, vt = np.linalg.svd(centred, full_matrices=False)
                n = vt[2] if vt[2, 1] > 0 else -vt[2]
                if n[1] > 0.7:
                    return _unit(n), "feet plane", 0.9
        for kind, base_conf in (("standing", 0.9), ("seated", 0.7), ("trunk", 0.6)):
            samples = np.asarray(self.up[kind])
            if len(samples) >= _MIN_UP:
                up, spread = _robust_mean_dir(samples)
                conf = (
                    base_conf * min(1.0, len(samples) / 90.0) * max(0.2, 1.0 - float(spread) / 15)
                )
                if up[1] > 0.5:  # more than 60° off level: not a camera pose we believe in
                    return up, f"body axis ({kind})", float(conf)
        return None

    def _height(self, n: FloatArray) -> tuple[float, str, float] | None:
        if self.fixed_height is not None:
            return self.fixed_height, self.fixed_source, 1.0
        for points, above, name in ((self.feet, FOOT_JOINT_HEIGHT_M, "feet"),
                                    (self.ankles, ANKLE_JOINT_HEIGHT_M, "ankles")):  # fmt: skip
            if len(points) >= _MIN_FEET and np.mean(self.seen[name]) >= _MIN_SEEN_SHARE:
                along = np.asarray(points) @ n
                along = along[_agreeing(np.asarray(points), list(self.keys[name]), n)]
                return float(-np.percentile(along, 10)) + above, name, 0.9
        if len(self.hips) >= _MIN_UP:
            base = np.array([h for h, _ in self.hips]) @ n
            trunk = np.array([t for _, t in self.hips])
            return float(np.median(HIP_OVER_TRUNK * trunk - base)), "body proportions", 0.4
        return None

    def _fit(self) -> FloorFit:
        normal = self._normal()
        if normal is None:
            return self.floor
        n, n_source, n_conf = normal
        height = self._height(n)
        if height is None:
            return self.floor
        h, h_source, h_conf = height
        if not (0 < h < MAX_RANGE_M):
            return self.floor
        source = n_source if n_source == h_source else f"{n_source}, height from {h_source}"
        return FloorFit(n, h, source, round(min(n_conf, h_conf), 2))

    def _apply(self, floor: FloorFit) -> None:
        self.floor = floor
        n = floor.normal
        # The rotation taking the floor's normal to +Y (about the axis normal × Y).
        axis = np.cross(n, [0.0, 1.0, 0.0])
        s = float(np.linalg.norm(axis))
        if s < 1e-9:
            self.rotation = np.eye(3)
            return
        k = axis / s
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        self.rotation = np.eye(3) + s * kx + (1 - float(n[1])) * kx @ kx

    def to_room(self, positions: FloatArray) -> FloatArray:
        """Camera space ``(..., 3)`` → room frame (floor at y = 0)."""
        out = np.asarray(positions, dtype=np.float64) @ self.rotation.T
        out[..., 1] += self.floor.height_m
        return np.asarray(out)

    def describe(self) -> dict[str, object]:
        """The fit as plain values (``/config``, the viewer's figures)."""
        f = self.floor
        return {"height_m": round(f.height_m, 3), "tilt_deg": round(f.tilt_deg, 2),
                "roll_deg": round(f.roll_deg, 2), "source": f.source,
                "confidence": f.confidence, "floor_fitted": self.fitted}  # fmt: skip


def room_frame(rec: Recording, floor: FloorEstimator | None = None) -> Recording:
    """The recording in the room frame (:data:`skelfix.model.frames.ROOM`), every body, the floor
    fitted over all its frames: into ``floor`` when given (parts set by hand stay as set),
    from the recording's own ``meta["floor_plane"]`` when it has one. A recording already in
    the room frame is returned as it is; one in another frame is refused."""
    frame = rec.meta.get("frame", CAMERA)
    if frame == ROOM:
        return rec
    if frame != CAMERA:
        raise ConfigError(f"the room frame is fitted in camera space; this recording is in {frame}")
    if floor is None:
        plane = rec.meta.get("floor_plane")
        floor = FloorEstimator(capacity=1 << 20, plane=plane, plane_source="the camera's own")
    for f in range(rec.n_frames):
        for b in rec.bodies:
            if b.present[f]:
                floor.add(b.positions[f], b.states[f])
    floor.fit()
    bodies = []
    for b in rec.bodies:
        moved = b.take(slice(None))
        moved.positions = floor.to_room(b.positions)
        bodies.append(moved)
    meta = dict(rec.meta, frame=ROOM, floor=floor.describe())
    return Recording(rec.times, rec.topology, bodies, meta)
