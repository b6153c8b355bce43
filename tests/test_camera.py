"""The MediaPipe camera path, run for real: the real pose model on real photographs of a person
(scikit-image's ``astronaut``), and on a short video made of it (moved and scaled frame to
frame), through ``skelfix capture`` and ``skelfix serve --camera`` to a real WebSocket client."""

from __future__ import annotations

import asyncio
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mediapipe", reason="the camera path needs skelfix[camera] (mediapipe 0.10.21)")
pytest.importorskip("cv2", reason="the camera path needs OpenCV (skelfix[camera])")
pytest.importorskip("skimage", reason="the test photograph comes from scikit-image")

import skelfix
from skelfix.bench.camera import astronaut, photo_video
from skelfix.model.recording import State
from skelfix.model.skeleton import KINECT_V2
from skelfix.sources.mediapipe_pose import (
    TO_KINECT,
    Intrinsics,
    PoseEstimator,
    PoseSettings,
    camera_translation,
    landmark_states,
)

from .server_helpers import get_json, running_server

J = KINECT_V2.index


@pytest.fixture(scope="module")
def photo_result() -> Any:
    """MediaPipe's own output on the photograph (the reference the conversion must match)."""
    from mediapipe.python.solutions import pose

    with pose.Pose(static_image_mode=True, model_complexity=1) as p:
        return p.process(astronaut())


@pytest.fixture(scope="module")
def video(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any, Any]:
    path = tmp_path_factory.mktemp("camera") / "astronaut.avi"
    scale, left = photo_video(path, astronaut(), frames=45)
    return path, scale, left


def test_a_body_in_the_photograph_in_camera_space(photo_result: Any) -> None:
    assert photo_result.pose_landmarks is not None
    img = photo_result.pose_landmarks.landmark
    assert len(img) == 33
    assert len(photo_result.pose_world_landmarks.landmark) == 33
    with PoseEstimator(still_images=True) as pe:
        body = pe.process(astronaut())
    assert body is not None
    assert body.positions.shape == (25, 3)
    assert body.visibility.shape == (33,)
    # She faces the camera, shoulders and head in the picture: those are tracked.
    for name in ("Head", "Neck", "SpineShoulder", "ShoulderLeft", "ShoulderRight"):
        assert body.states[J(name)] == State.TRACKED, name
    # A half-length portrait: between 0.3 and 2 m from the camera.
    assert 0.3 < body.positions[J("SpineShoulder"), 2] < 2.0
    # Her left shoulder is on the image's right: the sensor's right, smaller Kinect x.
    assert body.positions[J("ShoulderLeft"), 0] < body.positions[J("ShoulderRight"), 0]
    assert img[11].x > img[12].x  # MediaPipe's own image landmarks say the same
    # The head is above the shoulders (Kinect +Y up).
    assert body.positions[J("Head"), 1] > body.positions[J("SpineShoulder"), 1] + 0.05
    # Reprojected through the camera model, tracked joints land on MediaPipe's image points
    # (MediaPipe's world and image landmarks come from two heads of its model and disagree by
    # about 2 % of the picture; a wrong axis or scale would be off by tens of per cent).
    k = pe.intrinsics(512, 512)
    misses = []
    for name, lm in (("ShoulderLeft", 11), ("ShoulderRight", 12), ("Head", 7)):
        cv = body.positions[J(name)] * TO_KINECT  # back to OpenCV axes
        u = (k.fx * cv[0] / cv[2] + k.cx) / k.width
        v = (k.fy * cv[1] / cv[2] + k.cy) / k.height
        target = (img[lm].x, img[lm].y) if name != "Head" else (
            (img[7].x + img[8].x) / 2, (img[7].y + img[8].y) / 2)  # fmt: skip
        misses.append(np.hypot(u - target[0], v - target[1]))
    assert max(misses) < 0.05, misses
    assert np.mean(misses) < 0.035, misses


def test_translation_recovers_a_known_placement() -> None:
    rng = np.random.default_rng(3)
    world = rng.normal(size=(33, 3)) * [0.25, 0.5, 0.1]
    k = Intrinsics.from_fov(640, 480, 65.0)
    t_true = np.array([0.3, -0.2, 2.7])
    cam = world + t_true
    image = np.stack([(k.fx * cam[:, 0] / cam[:, 2] + k.cx) / 640,
                      (k.fy * cam[:, 1] / cam[:, 2] + k.cy) / 480], -1)  # fmt: skip
    t = camera_translation(world, image, np.ones(33), k)
    assert t is not None
    np.testing.assert_allclose(t, t_true, atol=1e-6)
    assert camera_translation(world, image, np.zeros(33), k) is None  # nothing to go on


def test_visibility_to_state_thresholds() -> None:
    s = PoseSettings(tracked_visibility=0.8, inferred_visibility=0.4)
    vis = np.array([0.9, 0.8, 0.79, 0.4, 0.39, 0.95])
    img = np.array([[0.5, 0.5]] * 5 + [[1.2, 0.5]])  # the last outside the picture
    got = landmark_states(vis, img, s)
    want = [State.TRACKED, State.TRACKED, State.INFERRED, State.INFERRED, State.NOT_TRACKED,
            State.INFERRED]  # fmt: skip
    np.testing.assert_array_equal(got, want)


def test_capture_video_follows_the_photographs_motion(
    video: tuple[Path, Any, Any], tmp_path: Path
) -> None:
    path, scale, left = video
    out = tmp_path / "take.csv"
    done = subprocess.run(
        [sys.executable, "-m", "skelfix", "capture", "video", str(path), "-o", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    # MediaPipe's native start-up notes (TensorFlow Lite, absl) are kept off the terminal
    notes = re.compile(r"^(INFO: |WARNING: All log messages|[IW]\d{4} )", re.M)
    assert not notes.search(done.stderr), done.stderr
    rec = skelfix.read(out)
    assert rec.n_frames == len(scale)
    np.testing.assert_allclose(np.diff(rec.times), 1 / 30, atol=1e-3)  # the file's own clock
    b = rec.bodies[0]
    assert b.present.mean() > 0.95
    top = b.positions[:, J("SpineShoulder")]
    ok = np.isfinite(top).all(-1)
    # A photograph shown s times larger is the same person 1/s as far away: depth × scale is
    # constant (within MediaPipe's frame-to-frame wobble).
    zs = top[ok, 2] * scale[ok]
    assert np.std(zs) / np.mean(zs) < 0.06
    assert np.corrcoef(top[ok, 2], 1 / scale[ok])[0, 1] > 0.9
    # Moved right in the picture = to the sensor's right = decreasing Kinect x.
    assert np.corrcoef(top[ok, 0], left[ok])[0, 1] < -0.9


def test_serve_camera_to_a_websocket_client(video: tuple[Path, Any, Any]) -> None:
    aiohttp = pytest.importorskip("aiohttp", reason="the server needs aiohttp")
    path, _, _ = video
    with running_server("--camera", f"video:{path}", "--method", "skelfix") as (base, port):

        async def collect() -> list[dict[str, Any]]:
            got: list[dict[str, Any]] = []
            url = f"ws://127.0.0.1:{port}/ws?format=json"
            async with aiohttp.ClientSession() as session, session.ws_connect(url) as ws:
                async with asyncio.timeout(60):
                    async for msg in ws:
                        data = json.loads(msg.data)
                        if data.get("type") == "frame" and data["bodies"]:
                            got.append(data)
                            if len(got) >= 30:
                                break
            return got

        frames = asyncio.run(collect())
        metrics = get_json(base + "/metrics")
    assert len(frames) == 30
    last = frames[-1]["bodies"][0]
    cleaned = np.array(last["cleaned"], dtype=float)
    assert cleaned.shape == (25, 3)
    seen = np.array(last["state"]) == State.TRACKED
    assert seen.sum() >= 8
    assert np.isfinite(cleaned[seen]).all()
    cam = metrics["cameras"][f"video:{path}"]
    assert cam["state"] == "running"
    assert 20 < cam["rate_hz"] < 40  # the file's 30 fps, measured
    assert cam["processed"] >= 30
    assert cam["with_body"] >= 30
    assert cam["capture_to_clean_ms"]["p50"] > 0
    assert metrics["errors"] == 0


def test_a_missing_webcam_is_reported_and_the_service_keeps_serving() -> None:
    with running_server("--camera", "webcam:57") as (base, _):
        for _ in range(50):
            cams = get_json(base + "/metrics")["cameras"]
            if cams["webcam:57"]["state"].startswith("waiting"):
                break
            time.sleep(0.1)
        assert "no camera at device 57" in cams["webcam:57"]["state"]
        assert get_json(base + "/health")["status"] == "ok"
        stats = get_json(base + "/metrics")
        assert stats["errors"] == 0


def test_the_viewer_shows_the_cameras_figures(video: tuple[Path, Any, Any]) -> None:
    import shutil

    pw = pytest.importorskip("playwright.async_api", reason="playwright not installed")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Debian chromium not installed")
    path, _, _ = video
    with running_server("--camera", f"video:{path}") as (base, _):

        async def hud() -> str:
            async with pw.async_playwright() as p:
                browser = await p.chromium.launch(
                    executable_path=chromium, args=["--no-sandbox", "--use-angle=swiftshader"]
                )
                page = await browser.new_page()
                await page.goto(base + "/")
                await page.wait_for_function(
                    "document.getElementById('figures').textContent.includes('capture→clean')",
                    timeout=45_000,
                )
                text = str(await page.evaluate("document.getElementById('figures').textContent"))
                await browser.close()
                return text

        text = asyncio.run(hud())
    assert f"source video:{path} (running)" in text
    rate = float(text.split(f"source video:{path} (running)\n")[1].split(" /s")[0])
    assert 15 < rate < 45


def test_native_notes_are_dropped_and_anything_else_kept(capfd: pytest.CaptureFixture[str]) -> None:
    from skelfix.sources.mediapipe_pose import _native_notes

    with _native_notes():
        os.write(2, b"INFO: Created TensorFlow Lite XNNPACK delegate for CPU.\n")
        os.write(2, b"W0000 00:00:1.5 1 inference_feedback_manager.cc:114] Feedback\n")
        os.write(2, b"E0000 00:00:1.5 1 calculator.cc:1] a real error\n")
    err = capfd.readouterr().err
    assert "a real error" in err
    assert "XNNPACK" not in err
    assert "Feedback" not in err
