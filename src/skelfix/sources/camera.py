"""Live cameras through OpenCV and MediaPipe: a webcam, or a video file played as one.

``--camera webcam``, ``webcam:N`` (device N) or ``video:FILE`` (:func:`parse_camera`). Two
threads per camera: a **grabber** reads frames as the camera (or the file's own timestamps)
delivers them into a one-frame mailbox, and a **worker** runs pose estimation on the newest
frame; a frame replaced in the mailbox before the worker took it is counted as dropped, so a
slow machine falls behind by frames, never by seconds. Times are the capture clock's: for a
webcam the monotonic time the frame was grabbed, for a video the frame's own timestamp.

A camera that cannot be opened, or stops giving frames, is reported (state and one log line)
and retried every :data:`RETRY_S` seconds; the service around it keeps serving.
:class:`CameraStats` holds what ``/metrics`` and the viewer show: measured rate, dropped
frames, capture→clean latency, pose time.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import CameraError, ConfigError
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V2
from ..server.stats import p50_p99, rate_hz
from .mediapipe_pose import PoseBody, PoseEstimator, PoseSettings

__all__ = [
    "CameraFrame",
    "CameraRunner",
    "CameraSpec",
    "CameraStats",
    "capture_recording",
    "parse_camera",
    "video_frames",
    "webcam_frames",
]

log = logging.getLogger("skelfix.camera")
#: seconds between attempts to open a camera that is missing or stopped
RETRY_S = 2.0
#: the body id a MediaPipe source gives its one body
BODY_ID = "0"


@dataclass(frozen=True)
class CameraSpec:
    kind: str  # "webcam" or "video"
    device: int = 0
    path: Path | None = None

    @property
    def name(self) -> str:
        return f"webcam:{self.device}" if self.kind == "webcam" else f"video:{self.path}"


def parse_camera(text: str) -> CameraSpec:
    """``webcam``, ``webcam:N`` or ``video:FILE``; ``ValueError`` saying which otherwise."""
    kind, _, rest = text.partition(":")
    if kind == "webcam":
        if rest and not rest.isdigit():
            raise ConfigError(f"--camera webcam:N takes a device number, got {text!r}")
        return CameraSpec("webcam", int(rest or 0))
    if kind == "video" and rest:
        path = Path(rest)
        if not path.is_file():
            raise ConfigError(f"no such video file: {path}")
        return CameraSpec("video", path=path)
    raise ConfigError(f"--camera takes webcam, webcam:N or video:FILE, got {text!r}")


def _cv2() -> Any:
    # OpenCV's own warnings ("can't open camera by index") would stand beside skelfix's line
    # saying the same; OPENCV_LOG_LEVEL set by the user wins.
    os.environ.setdefault("OPENCV_LOG_LEVEL", "OFF")
    try:
        import cv2
    except ImportError as e:
        raise CameraError(f"cameras need pip install 'skelfix[camera]' (OpenCV): {e}") from None
    return cv2


@dataclass
class CameraFrame:
    """One processed camera frame."""

    t: float  # capture time, s, on the camera's clock
    captured: float  # time.monotonic() when the frame was grabbed
    body: PoseBody | None

    def bodies(self) -> dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.int8]]]:
        return {} if self.body is None else {BODY_ID: (self.body.positions, self.body.states)}


@dataclass
class CameraStats:
    """A live camera's health, as ``/metrics`` shows it."""

    name: str
    state: str = "starting"
    frames: int = 0  # frames grabbed
    processed: int = 0
    dropped: int = 0  # grabbed, then replaced before pose estimation took them
    with_body: int = 0
    times: deque[float] = field(default_factory=lambda: deque(maxlen=90))
    latency_ms: deque[float] = field(default_factory=lambda: deque(maxlen=3000))
    pose_ms: deque[float] = field(default_factory=lambda: deque(maxlen=3000))

    def as_dict(self) -> dict[str, Any]:
        return {
            "state": self.state, "rate_hz": round(rate_hz(self.times), 2), "frames": self.frames,
            "processed": self.processed, "dropped": self.dropped, "with_body": self.with_body,
            "capture_to_clean_ms": p50_p99(self.latency_ms, 2), "pose_ms": p50_p99(self.pose_ms, 2),
        }  # fmt: skip


def video_frames(path: Path) -> Iterator[tuple[float, npt.NDArray[np.uint8]]]:
    """Every frame of a video file: ``(time s from its own timestamps, BGR image)``."""
    cv2 = _cv2()
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise CameraError(f"{path}: OpenCV cannot open this video")
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    try:
        k = 0
        while True:
            ok, img = cap.read()
            if not ok:
                return
            ms = cap.get(cv2.CAP_PROP_POS_MSEC)
            yield (ms / 1000.0 if ms > 0 or k == 0 else k / fps), img
            k += 1
    finally:
        cap.release()


def webcam_frames(
    device: int, seconds: float | None = None
) -> Iterator[tuple[float, npt.NDArray[np.uint8]]]:
    """Frames of webcam ``device`` as grabbed: ``(time.monotonic() s, BGR image)``, for
    ``seconds`` or until it stops giving frames."""
    cv2 = _cv2()
    cap = cv2.VideoCapture(device)
    if not cap.isOpened():
        raise CameraError(f"no camera at device {device} (OpenCV cannot open it)")
    start = time.monotonic()
    try:
        while seconds is None or time.monotonic() - start < seconds:
            ok, img = cap.read()
            if not ok:
                log.warning("webcam %d stopped giving frames (unplugged?)", device)
                return
            yield time.monotonic(), img
    finally:
        cap.release()


def _recording(times: list[float], bodies: list[PoseBody | None], source: str) -> Recording:
    n = len(times)
    body = Body.empty(BODY_ID, n, KINECT_V2.n_joints)
    for f, b in enumerate(bodies):
        if b is not None:
            body.positions[f], body.states[f], body.present[f] = b.positions, b.states, True
    body.states[~body.present] = State.NOT_TRACKED
    meta = {"format": "mediapipe", "source": source, "frame": "kinect_camera", "units": "m",
            "has_states": True}  # fmt: skip
    return Recording(np.asarray(times, dtype=np.float64), KINECT_V2, [body], meta)


def capture_recording(
    frames: Iterator[tuple[float, npt.NDArray[np.uint8]]],
    settings: PoseSettings,
    source: str,
    *,
    on_frame: Callable[[int, PoseBody | None], None] | None = None,
) -> Recording:
    """Pose-estimate every ``(t, BGR image)`` into a Kinect v2 recording (frames without a
    body are kept, absent). Stopped by Ctrl-C, it keeps what was captured."""
    cv2 = _cv2()
    times: list[float] = []
    bodies: list[PoseBody | None] = []
    with PoseEstimator(settings) as pose:
        try:
            for t, img in frames:
                b = pose.process(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
                if times and t <= times[-1]:
                    continue  # a repeated timestamp: the frame is not new
                times.append(t)
                bodies.append(b)
                if on_frame is not None:
                    on_frame(len(times), b)
        except KeyboardInterrupt:
            log.warning("stopped: keeping the %d frames captured", len(times))
    if not times:
        raise CameraError(f"{source}: no frames")
    return _recording(times, bodies, source)


class CameraRunner:
    """A live camera: grabber and worker threads, each frame handed to ``deliver`` (from the
    worker thread). :meth:`stop` ends both."""

    def __init__(
        self,
        spec: CameraSpec,
        settings: PoseSettings,
        deliver: Callable[[CameraFrame], None],
        *,
        loop: bool = True,
    ) -> None:
        self.spec, self.settings, self.deliver, self.loop = spec, settings, deliver, loop
        self.stats = CameraStats(spec.name)
        self._stop = threading.Event()
        self._mail: tuple[float, float, Any] | None = None
        self._cond = threading.Condition()
        self._threads = [
            threading.Thread(target=self._grab, name=f"grab {spec.name}", daemon=True),
            threading.Thread(target=self._work, name=f"pose {spec.name}", daemon=True),
        ]

    def start(self) -> CameraRunner:
        _cv2()
        for th in self._threads:
            th.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        for th in self._threads:
            th.join(timeout)

    def _state(self, text: str, level: int = logging.INFO) -> None:
        if text != self.stats.state:
            self.stats.state = text
            log.log(level, "camera %s: %s", self.spec.name, text)

    def _post(self, t: float, mono: float, img: Any) -> None:
        with self._cond:
            if self._mail is not None:
                self.stats.dropped += 1
            self._mail = (t, mono, img)
            self.stats.frames += 1
            self.stats.times.append(mono)
            self._cond.notify()

    def _open(self) -> Any:
        cv2 = _cv2()
        target = self.spec.device if self.spec.kind == "webcam" else str(self.spec.path)
        cap = cv2.VideoCapture(target)
        if cap.isOpened():
            return cap
        cap.release()
        what = f"no camera at device {self.spec.device}" if self.spec.kind == "webcam" else (
            "OpenCV cannot open this video")  # fmt: skip
        self._state(f"waiting: {what}; retrying every {RETRY_S:g} s", logging.WARNING)
        return None

    def _grab(self) -> None:
        cv2 = _cv2()
        offset = 0.0  # a looped video's time goes on from pass to pass
        while not self._stop.is_set():
            cap = self._open()
            if cap is None:
                self._stop.wait(RETRY_S)
                continue
            self._state("running")
            start, first, last_t = time.monotonic(), None, offset
            while not self._stop.is_set():
                ok, img = cap.read()
                if not ok:
                    break
                now = time.monotonic()
                if self.spec.kind == "webcam":
                    self._post(now, now, img)
                    continue
                t = offset + cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
                first = t if first is None else first
                delay = start + (t - first) - time.monotonic()  # the file's own pace
                if delay > 0 and self._stop.wait(delay):
                    break
                last_t = t
                self._post(t, time.monotonic(), img)
            cap.release()
            if self._stop.is_set():
                return
            if self.spec.kind == "video":
                if not self.loop:
                    self._state("ended")
                    return
                offset = last_t + 1.0 / 30
                continue
            self._state(
                f"lost: the camera stopped giving frames (unplugged?); retrying every "
                f"{RETRY_S:g} s",
                logging.WARNING,
            )
            self._stop.wait(RETRY_S)

    def _work(self) -> None:
        cv2 = _cv2()
        try:
            pose = PoseEstimator(self.settings)
        except CameraError as e:
            self._state(f"failed: {e}", logging.ERROR)
            return
        with pose:
            while not self._stop.is_set():
                with self._cond:
                    while self._mail is None and not self._stop.is_set():
                        self._cond.wait(0.5)
                    if self._mail is None:
                        return
                    t, mono, img = self._mail
                    self._mail = None
                t0 = time.perf_counter()
                try:
                    body = pose.process(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
                except Exception as e:  # one bad frame must not end the camera
                    log.warning("camera %s: a frame failed pose estimation: %s", self.spec.name, e)
                    continue
                self.stats.pose_ms.append((time.perf_counter() - t0) * 1000)
                self.stats.processed += 1
                self.stats.with_body += body is not None
                self.deliver(CameraFrame(t, mono, body))
