"""MediaPipe Pose (BlazePose) on ordinary images: one body in Kinect v2 camera space.

MediaPipe gives, per image, 33 landmarks twice: in the image (``x``, ``y`` as fractions of the
width and height) and in metres (*world* landmarks: origin between the hips, +x to the image's
right, +y down, +z away from the camera, so the OpenCV camera axes), with a ``visibility`` in
[0, 1]. The world landmarks have no distance to the camera. :func:`camera_translation` recovers
it: the translation ``t`` that projects ``world + t`` onto the image landmarks through the
camera's intrinsics (:class:`Intrinsics`; by default from the frame size and a horizontal field
of view), by weighted linear least squares — for each landmark
``fx·(X + tx) − (u − cx)·(Z + tz) = 0`` and the same in y. The body is then turned into Kinect
camera space (+X to the sensor's left, +Y up: ``(−x, −y, z)``) and mapped onto Kinect v2 joints
(:mod:`skelfix.model.mapping`).

Tracking states (:func:`landmark_states`), per landmark, thresholds in :class:`PoseSettings`:
``visibility ≥ tracked_visibility`` and inside the image → ``Tracked``;
``visibility ≥ inferred_visibility``, or visible enough but outside the image → ``Inferred``;
below → ``NotTracked`` (position dropped). A Kinect joint made of several landmarks takes the
lowest of their states.

Only ``mediapipe==0.10.21`` (``pip install 'skelfix[camera]'``) still carries its pose model
inside the wheel (the legacy ``solutions.pose`` API); later releases download models at run
time, which machines without internet cannot.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import sys
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import CameraError, ConfigError
from ..model.mapping import to_kinect_v2
from ..model.recording import Body, Recording, State
from ..model.skeleton import BLAZEPOSE, blazepose_with_synthetic

log = logging.getLogger(__name__)

__all__ = [
    "CameraError",
    "Intrinsics",
    "PoseBody",
    "PoseEstimator",
    "PoseSettings",
    "camera_translation",
    "landmark_states",
    "to_kinect_body",
]

FloatArray = npt.NDArray[np.float64]
N_LANDMARKS = 33
#: MediaPipe's own camera axes (x right, y down, z forward) to Kinect camera space
TO_KINECT = np.array([-1.0, -1.0, 1.0])


@dataclass(frozen=True)
class PoseSettings:
    """How images become a body: the camera model and the visibility → state thresholds."""

    #: horizontal field of view of the camera, degrees (typical webcams: 60-78)
    fov_deg: float = 65.0
    tracked_visibility: float = 0.75
    inferred_visibility: float = 0.35
    #: MediaPipe Pose model: 0 lite, 1 full (2, heavy, is not inside the 0.10.21 wheel)
    model_complexity: int = 1
    min_detection_confidence: float = 0.5
    min_tracking_confidence: float = 0.5

    def __post_init__(self) -> None:
        if not 20.0 <= self.fov_deg <= 150.0:
            raise ConfigError(f"--fov takes degrees from 20 to 150, got {self.fov_deg}")
        if not 0.0 <= self.inferred_visibility <= self.tracked_visibility <= 1.0:
            raise ConfigError(
                "visibility thresholds need 0 <= inferred <= tracked <= 1, got "
                f"{self.inferred_visibility} and {self.tracked_visibility}"
            )
        if self.model_complexity not in (0, 1):
            raise ConfigError(f"model_complexity is 0 or 1, got {self.model_complexity}")


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera: focal lengths and principal point in pixels, image size."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float) -> Intrinsics:
        """Square pixels, principal point at the centre, ``fov_deg`` across the width."""
        f = 0.5 * width / math.tan(math.radians(fov_deg) / 2)
        return cls(f, f, 0.5 * width, 0.5 * height, width, height)


def camera_translation(
    world: FloatArray, image: FloatArray, weights: FloatArray, k: Intrinsics
) -> FloatArray | None:
    """Where the body is: ``t`` (m, OpenCV camera axes) such that ``world + t`` projects onto
    ``image``.

    Args:
        world: ``(N, 3)`` metres, body-centred, OpenCV axes (MediaPipe world landmarks).
        image: ``(N, 2)`` the same landmarks in the image, fractions of width and height.
        weights: ``(N,)`` how much each landmark counts (0 leaves it out).
        k: the camera.

    Returns:
        ``(3,)`` or ``None`` when fewer than four landmarks count or the solution is not in
        front of the camera.
    """
    w = np.sqrt(np.clip(weights, 0.0, None))
    use = (w > 0) & np.isfinite(world).all(-1) & np.isfinite(image).all(-1)
    if use.sum() < 4:
        return None
    px = image[use, 0] * k.width - k.cx
    py = image[use, 1] * k.height - k.cy
    wx, wy, wz = world[use, 0], world[use, 1], world[use, 2]
    ws = w[use]
    zeros = np.zeros_like(px)
    a = (
        np.concatenate(
            [
                np.stack([np.full_like(px, k.fx), zeros, -px], -1),
                np.stack([zeros, np.full_like(py, k.fy), -py], -1),
            ]
        )
        * np.concatenate([ws, ws])[:, None]
    )
    b = np.concatenate([px * wz - k.fx * wx, py * wz - k.fy * wy]) * np.concatenate([ws, ws])
    t, *_ = np.linalg.lstsq(a, b, rcond=None)
    if not np.isfinite(t).all() or t[2] <= 0.2:
        return None
    return np.asarray(t, dtype=np.float64)


def landmark_states(
    visibility: FloatArray, image: FloatArray, s: PoseSettings, margin: float = 0.0
) -> npt.NDArray[np.int8]:
    """``(N,)`` Kinect tracking states from MediaPipe's visibility and where the landmark lies
    (``image`` ``(N, 2)`` fractions; outside ``[−margin, 1 + margin]`` is out of the picture)."""
    inside = ((image >= -margin) & (image <= 1 + margin)).all(-1)
    out = np.full(visibility.shape, State.NOT_TRACKED, dtype=np.int8)
    out[visibility >= s.inferred_visibility] = State.INFERRED
    out[(visibility >= s.tracked_visibility) & inside] = State.TRACKED
    return out


@dataclass
class PoseBody:
    """One body found in one image."""

    #: ``(25, 3)`` Kinect v2 joints, metres, Kinect camera space (NaN where not tracked)
    positions: FloatArray
    #: ``(25,)`` Kinect tracking states
    states: npt.NDArray[np.int8]
    #: ``(33,)`` MediaPipe's visibility per landmark
    visibility: FloatArray
    #: ``(3,)`` the hip centre in Kinect camera space (m)
    translation: FloatArray


def to_kinect_body(
    world: FloatArray, image: FloatArray, visibility: FloatArray, k: Intrinsics, s: PoseSettings
) -> PoseBody | None:
    """MediaPipe's landmarks of one body (``(33, 3)`` world m, ``(33, 2)`` image fractions,
    ``(33,)`` visibility) as Kinect v2 joints in Kinect camera space; ``None`` when the body's
    place cannot be recovered."""
    if world.shape != (N_LANDMARKS, 3) or image.shape != (N_LANDMARKS, 2):
        raise ConfigError(f"expected 33 landmarks, got {world.shape} and {image.shape}")
    states = landmark_states(visibility, image, s)
    weights = np.where(states == State.TRACKED, visibility, 0.0)
    t = camera_translation(world, image, weights, k)
    if t is None:
        return None
    cam = (world + t) * TO_KINECT
    full = blazepose_with_synthetic(cam)
    st = np.concatenate([states, [min(states[23], states[24]), min(states[11], states[12])]])
    body = Body("0", full[None], st.astype(np.int8)[None], np.ones(1, dtype=bool))
    mapped = to_kinect_v2(Recording(np.zeros(1), BLAZEPOSE, [body], {})).bodies[0]
    pos, kst = mapped.positions[0], mapped.states[0]
    pos[kst == State.NOT_TRACKED] = np.nan
    return PoseBody(pos, kst, visibility.astype(np.float64), t * TO_KINECT)


#: MediaPipe's native start-up notes (TensorFlow Lite's and absl's INFO and WARNING lines,
#: written to the process's stderr by C++ on every start): not the user's business
_NATIVE_NOTE = re.compile(r"^(INFO: |WARNING: All log messages before absl|[IW]\d{4} )")
#: one sifting at a time: fd 2 is the process's, and estimators run in threads of their own
_SIFTING = threading.Lock()
#: frames whose native output is sifted (the graph writes its notes while it starts: a second)
_NOISY_FRAMES = 30


@contextlib.contextmanager
def _native_notes() -> Iterator[None]:
    """Native writes to stderr (fd 2) sifted while the body runs: MediaPipe's start-up notes
    dropped (logged at debug, so ``-v`` shows them), anything else written back as it was."""
    if not _SIFTING.acquire(blocking=False):  # another estimator sifts already: fd 2 is one
        yield
        return
    try:
        with _sifted():
            yield
    finally:
        _SIFTING.release()


@contextlib.contextmanager
def _sifted() -> Iterator[None]:
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            lines = caught.read().decode("utf-8", "replace").splitlines(keepends=True)
            notes = [ln for ln in lines if _NATIVE_NOTE.match(ln)]
            rest = "".join(ln for ln in lines if not _NATIVE_NOTE.match(ln))
            if notes:
                log.debug("MediaPipe's start-up notes:\n%s", "".join(notes).rstrip())
            if rest:
                sys.stderr.write(rest)


class PoseEstimator:
    """MediaPipe Pose in tracking mode on a stream of RGB images (one body, the most
    prominent). Its native start-up notes are kept off the terminal (:func:`_native_notes`)."""

    def __init__(self, settings: PoseSettings | None = None, *, still_images: bool = False):
        self.settings = settings or PoseSettings()
        os.environ.setdefault("GLOG_minloglevel", "2")  # TensorFlow Lite's start-up notes
        # Sifted from the import to the end of the first frames: MediaPipe's threads write
        # their notes as the graph starts, while frames already flow.
        self._sift = contextlib.ExitStack()
        self._sift.enter_context(_native_notes())
        try:
            try:
                from mediapipe.python.solutions import pose as mp_pose
            except ImportError as e:
                raise CameraError(
                    "the MediaPipe camera path needs pip install 'skelfix[camera]' "
                    f"(mediapipe 0.10.21 and OpenCV): {e}"
                ) from None
            s = self.settings
            self._pose: Any = mp_pose.Pose(
                static_image_mode=still_images,
                model_complexity=s.model_complexity,
                min_detection_confidence=s.min_detection_confidence,
                min_tracking_confidence=s.min_tracking_confidence,
            )
        except BaseException:
            self._sift.close()
            raise
        self._k: Intrinsics | None = None
        self._frames = 0

    def close(self) -> None:
        try:
            self._pose.close()
        finally:
            self._sift.close()

    def __enter__(self) -> PoseEstimator:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def intrinsics(self, width: int, height: int) -> Intrinsics:
        if self._k is None or (self._k.width, self._k.height) != (width, height):
            self._k = Intrinsics.from_fov(width, height, self.settings.fov_deg)
        return self._k

    def process(self, rgb: npt.NDArray[np.uint8]) -> PoseBody | None:
        """The body in one ``(H, W, 3)`` uint8 RGB image, or ``None`` when there is none."""
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ConfigError(f"expected an (H, W, 3) uint8 RGB image, got {rgb.shape} {rgb.dtype}")
        result = self._pose.process(rgb)
        self._frames += 1
        if self._frames == _NOISY_FRAMES:
            self._sift.close()  # started: stderr as it was
        if result.pose_landmarks is None or result.pose_world_landmarks is None:
            return None
        img = result.pose_landmarks.landmark
        wld = result.pose_world_landmarks.landmark
        image = np.array([[p.x, p.y] for p in img], dtype=np.float64)
        world = np.array([[p.x, p.y, p.z] for p in wld], dtype=np.float64)
        vis = np.array([p.visibility for p in img], dtype=np.float64)
        k = self.intrinsics(rgb.shape[1], rgb.shape[0])
        return to_kinect_body(world, image, vis, k, self.settings)
