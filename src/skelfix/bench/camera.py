"""The MediaPipe camera path, measured: ``python -m skelfix.bench.camera``.

Needs ``skelfix[camera]`` and scikit-image (its ``astronaut`` photograph: a real photograph of
a person). Prints:

- **latency and cost** of the webcam path on a video file played at its own 30 fps:
  capture→clean p50/p99 (from the frame's grab to the cleaned body in the live service's hub),
  pose time, process CPU per frame (every thread: OpenCV, MediaPipe, the clean-up), measured
  rate and dropped frames, side by side for ``raw`` and ``skelfix``;
- **depth against a known size**: the body's recovered distance in the photograph against the
  distance implied by its shoulder width for a stated height (ratio of shoulder width to height
  measured on the CMU mocap takes when the data folder is there, else the built-in performer's);
- **landmark → tracking state**: per Kinect joint, the share of frames Tracked / Inferred /
  NotTracked on the test video.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..model.recording import State
from ..model.skeleton import KINECT_V2

__all__ = ["astronaut", "photo_video", "shoulder_ratio"]


def astronaut() -> npt.NDArray[np.uint8]:
    """scikit-image's ``astronaut``: a real photograph of a person, ``(512, 512, 3)`` RGB."""
    import skimage.data

    return np.asarray(skimage.data.astronaut(), dtype=np.uint8)  # type: ignore[no-untyped-call]


def photo_video(
    path: Path,
    photo: npt.NDArray[np.uint8],
    *,
    frames: int = 90,
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    scales: tuple[float, float] = (0.55, 0.8),
    shift_px: tuple[int, int] = (40, 160),
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Write an MJPG ``.avi`` of ``photo`` (RGB) moved right and scaled up frame by frame on a
    grey canvas; returns the scale and the left edge (px) of each frame."""
    import cv2

    w, h = size
    bgr = cv2.cvtColor(photo, cv2.COLOR_RGB2BGR)
    fourcc = cv2.VideoWriter.fourcc(*"MJPG")
    writer = cv2.VideoWriter(str(path), fourcc, fps, (w, h))
    if not writer.isOpened():
        raise OSError(f"OpenCV cannot write {path}")
    k = np.arange(frames) / max(frames - 1, 1)
    scale = scales[0] + (scales[1] - scales[0]) * k
    left = np.asarray(np.round(shift_px[0] + (shift_px[1] - shift_px[0]) * k), dtype=np.float64)
    for s, x0 in zip(scale, left.astype(int), strict=True):
        img = cv2.resize(bgr, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        canvas = np.full((h, w, 3), 90, np.uint8)
        y0 = 20
        ih, iw = min(img.shape[0], h - y0), min(img.shape[1], w - x0)
        canvas[y0 : y0 + ih, x0 : x0 + iw] = img[:ih, :iw]
        writer.write(canvas)
    writer.release()
    return scale, left


def shoulder_ratio(data_dir: Path | None) -> tuple[float, str]:
    """Shoulder width (joint centres) over body height, and where the figure comes from."""
    j = KINECT_V2.index
    bvh = sorted((data_dir / "cmu_mocap_bvh").glob("*.bvh")) if data_dir else []
    if bvh:
        from .cases import cmu_ground_truth

        ratios = []
        for p in bvh:
            pos = cmu_ground_truth(p).bodies[0].positions[0]
            width = np.linalg.norm(pos[j("ShoulderLeft")] - pos[j("ShoulderRight")])
            height = pos[j("Head"), 1] + 0.10  # the head joint is ~10 cm below the crown
            ratios.append(width / height)
        return float(np.median(ratios)), f"median of {len(bvh)} CMU mocap takes"
    from ..synth.performer import Proportions, perform

    pos = perform("arm-raise", seconds=1.0, proportions=Proportions(1.70)).bodies[0].positions[0]
    width = np.linalg.norm(pos[j("ShoulderLeft")] - pos[j("ShoulderRight")])
    return float(width / 1.70), "the built-in performer (no data folder)"


def _live(video: Path, method: str, seconds: float) -> dict[str, Any]:
    """The webcam path on ``video`` into a real hub for ``seconds``: its camera figures."""
    import asyncio

    from ..server.hub import Hub
    from ..sources.camera import CameraFrame, CameraRunner, parse_camera
    from ..sources.mediapipe_pose import PoseSettings

    async def run() -> dict[str, Any]:
        hub = Hub(method=method)
        loop = asyncio.get_running_loop()
        spec = parse_camera(f"video:{video}")

        def deliver(f: CameraFrame) -> None:
            loop.call_soon_threadsafe(
                lambda: hub.submit(f.t, f.bodies(), source=spec.name, captured=f.captured)
            )

        runner = CameraRunner(spec, PoseSettings(), deliver, loop=True)
        hub.cameras[spec.name] = runner.stats
        runner.start()
        await asyncio.sleep(3.0)  # the model loaded and warm
        c0, n0 = time.process_time(), runner.stats.processed
        runner.stats.latency_ms.clear()
        runner.stats.pose_ms.clear()
        await asyncio.sleep(seconds)
        cpu, n = time.process_time() - c0, runner.stats.processed - n0
        out = runner.stats.as_dict()
        await asyncio.to_thread(runner.stop)
        out["cpu_ms_per_frame"] = round(cpu / max(n, 1) * 1000, 1)
        return out

    return asyncio.run(run())


def _states_table(video: Path) -> list[str]:
    from ..sources.camera import capture_recording, video_frames
    from ..sources.mediapipe_pose import PoseSettings

    rec = capture_recording(video_frames(video), PoseSettings(), str(video))
    st = rec.bodies[0].states[rec.bodies[0].present]
    lines = ["| joint | tracked % | inferred % | not tracked % |", "|---|---:|---:|---:|"]
    for j, name in enumerate(KINECT_V2.joints):
        share = [100 * float(np.mean(st[:, j] == s)) for s in (2, 1, 0)]
        lines.append(f"| {name} | " + " | ".join(f"{v:.0f}" for v in share) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.camera", description=__doc__)
    ap.add_argument("--data", type=Path, default=Path("..") / "shared" / "data")
    ap.add_argument("--seconds", type=float, default=10.0, help="measured seconds per method")
    ap.add_argument("--work", type=Path, default=Path("/tmp"), help="where the test video goes")
    args = ap.parse_args(argv)
    from ..sources.mediapipe_pose import PoseEstimator, PoseSettings

    video = args.work / "skelfix-bench-camera.avi"
    photo_video(video, astronaut(), frames=150)
    print(f"test video: {video} (the astronaut photograph moved and scaled, 640x480, 30 fps)")
    print("\n## webcam path on the video at 30 fps (capture -> clean)\n")
    print("| method | rate Hz | dropped | capture->clean p50 ms | p99 ms | pose p50 ms | "
          "CPU ms/frame |\n|---|---:|---:|---:|---:|---:|---:|")  # fmt: skip
    for method in ("raw", "skelfix"):
        r = _live(video, method, args.seconds)
        lat, pose = r["capture_to_clean_ms"], r["pose_ms"]
        print(f"| {method} | {r['rate_hz']} | {r['dropped']} of {r['frames']} | {lat['p50']} | "
              f"{lat['p99']} | {pose['p50']} | {r['cpu_ms_per_frame']} |")  # fmt: skip
    ratio, where = shoulder_ratio(args.data if args.data.is_dir() else None)
    settings = PoseSettings()
    with PoseEstimator(settings, still_images=True) as pe:
        body = pe.process(astronaut())
    assert body is not None, "no body found in the astronaut photograph"
    j = KINECT_V2.index
    sh = body.positions[[j("ShoulderLeft"), j("ShoulderRight")]]
    k = pe.intrinsics(512, 512)
    px = np.abs(sh[0, 0] / sh[0, 2] - sh[1, 0] / sh[1, 2]) * k.fx  # shoulder width in pixels
    depth = float(np.mean(sh[:, 2]))
    print(f"\n## depth against a known size (shoulder width / height = {ratio:.3f}, {where})\n")
    print("| assumed height m | implied depth m | recovered depth m | recovered / implied |")
    print("|---:|---:|---:|---:|")
    for height in (1.55, 1.65, 1.75):
        implied = k.fx * ratio * height / px
        print(f"| {height:.2f} | {implied:.3f} | {depth:.3f} | {depth / implied:.2f} |")
    print("\n## landmark -> tracking state on the test video\n")
    print("\n".join(_states_table(video)))
    print(f"\nthresholds: Tracked at visibility >= {settings.tracked_visibility} inside the "
          f"image, Inferred at >= {settings.inferred_visibility}, else NotTracked "
          f"(states {State.TRACKED}/{State.INFERRED}/{State.NOT_TRACKED})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
