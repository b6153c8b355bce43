"""The viewer in a real browser (Debian's Chromium driven by playwright) shows the skeletons."""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from .server_helpers import running_server

playwright_api = pytest.importorskip("playwright.async_api", reason="playwright not installed")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian chromium not installed")
VENDOR = Path(__file__).resolve().parents[1] / "src/skelfix/server/static/vendor/three"
ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
]


async def _shoot(url: str, out: Path) -> tuple[dict[str, float], list[str], bytes]:
    """The viewer's figures once it draws, its errors, and the body file its "save the body's
    lengths" link downloads."""
    errors: list[str] = []
    async with playwright_api.async_playwright() as p:
        browser = await p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = await browser.new_page(viewport={"width": 1100, "height": 700})
        page.on("pageerror", lambda e: errors.append(str(e)))
        await page.goto(url)
        await page.wait_for_function(
            "window.skelfixStats && window.skelfixStats.framesIn > 20 "
            "&& window.skelfixStats.framesDrawn > 5",
            timeout=45_000,
        )
        await page.wait_for_timeout(800)
        stats = await page.evaluate("window.skelfixStats")
        await page.screenshot(path=str(out))
        async with page.expect_download() as info:
            await page.click("#save-body")
        saved = out.with_suffix(".body.json")
        await (await info.value).save_as(saved)
        await browser.close()
    return stats, errors, saved.read_bytes()


def test_viewer_receives_frames_and_draws_skeletons(tmp_path: Path) -> None:
    if not (VENDOR / "build" / "three.module.js").is_file():
        pytest.fail("three.js is missing from the package: run scripts/build-viewer")
    shot = tmp_path / "viewer.png"
    with running_server("--simulate", "arm-raise") as (base, _):
        stats, errors, body = asyncio.run(_shoot(base + "/", shot))
    assert errors == []
    assert stats["bodies"] == 1
    (tmp_path / "body.json").write_bytes(body)
    from skelfix.formats.body import read_body

    assert read_body(tmp_path / "body.json").measured.sum() >= 12  # a body file --body takes
    assert stats["bytes"] > 20 * 200
    import matplotlib.image as mpimg

    img = np.asarray(mpimg.imread(shot))[..., :3]
    px = img.reshape(-1, 3)
    # Not blank: the scene has structure, and provenance colours of the cleaned skeleton show.
    assert px.std() > 0.05
    blue = (px[:, 2] > 0.8) & (px[:, 0] < 0.35) & (px[:, 1] < 0.6)
    white = (px > 0.93).all(axis=1)
    assert blue.sum() > 40, "fitted joints (blue) expected"
    assert white.sum() > 40


async def _record_rendered(
    url: str, seconds: float, at_least: int = 12
) -> tuple[list[dict[str, object]], list[str]]:
    """The frames the page draws over ``seconds``, or until it has drawn ``at_least`` if that
    takes longer (WebGL renders in software here: a loaded machine draws a few frames a
    second, and a fixed window then judges too few)."""
    errors: list[str] = []
    async with playwright_api.async_playwright() as p:
        browser = await p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = await browser.new_page(viewport={"width": 640, "height": 400})
        page.on("pageerror", lambda e: errors.append(str(e)))
        await page.goto(url)
        await page.wait_for_function("window.skelfixStats && window.skelfixStats.framesIn > 60",
                                     timeout=60_000)  # fmt: skip
        await page.evaluate("window.skelfixRecord = []")
        await page.wait_for_timeout(seconds * 1000)
        await page.wait_for_function(f"window.skelfixRecord.length >= {at_least}",
                                     timeout=90_000)  # fmt: skip
        frames = await page.evaluate("window.skelfixRecord.splice(0)")
        await browser.close()
    return frames, errors


def test_rendered_frames_keep_bone_lengths_between_camera_frames() -> None:
    """Every animation frame the viewer draws is the method's own prediction: between camera
    frames the joints move, and every bone keeps its length (read back from the page)."""
    from skelfix.model.skeleton import KINECT_V2

    with running_server("--simulate", "arm-raise") as (base, _):
        frames, errors = asyncio.run(_record_rendered(base + "/", 2.0))
    assert errors == []
    assert len(frames) >= 5, "the page drew too few frames to judge"
    pos = np.array([f["positions"] for f in frames], dtype=float).reshape(len(frames), -1, 3)
    ok = np.array([f["ok"] for f in frames]) == 0
    dts = np.array([f["dt"] for f in frames], dtype=float)
    spreads = []
    for p, c in KINECT_V2.bones:
        both = ok[:, p] & ok[:, c]
        if both.sum() >= 3:
            length = np.linalg.norm(pos[both, c] - pos[both, p], axis=-1)
            spreads.append(float(length.max() - length.min()))
    predicted = int(np.sum(dts > 0.004))
    print(f"{len(frames)} rendered frames in 1 s, {predicted} between camera frames (dt up to "
          f"{dts.max() * 1000:.0f} ms); bone length spread over the second at most "
          f"{max(spreads) * 1000:.2f} mm")  # fmt: skip
    assert predicted > 0
    assert max(spreads) < 0.001


async def _golden_in_page(url: str, golden: dict[str, Any]) -> list[dict[str, Any]]:
    async with playwright_api.async_playwright() as p:
        browser = await p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = await browser.new_page(viewport={"width": 320, "height": 200})
        await page.goto(url)
        await page.wait_for_function("window.skelfixStats && window.skelfixStats.framesIn > 0",
                                     timeout=60_000)  # fmt: skip
        out: list[dict[str, Any]] = await page.evaluate(
            """([hex, dt]) => {
                const bytes = new Uint8Array(hex.match(/../g).map((h) => parseInt(h, 16)));
                const frame = window.skelfixWire.decode(bytes.buffer);
                return frame.bodies.map((body) => {
                    const cur = { ...body };
                    if (body.model === 2) window.skelfixWire.trackLengths({}, cur);
                    const out = new Float32Array(body.J * 3);
                    window.skelfixWire.predict(cur, dt, out);
                    return { number: body.number, model: body.model,
                             ok: Array.from(body.cleanOk), positions: Array.from(out),
                             t: frame.t, seq: frame.seq };
                });
            }""",
            [golden["frame_hex"], golden["dt"]],
        )
        await browser.close()
    return out


def test_the_viewers_prediction_matches_the_golden_wire_vector() -> None:
    """The page's own decoder and prediction (viewer.js, in Chromium) on the golden frame give
    the golden joints (float32 there), as pytest's check of the Python side does."""
    import json

    golden = json.loads((Path(__file__).parent / "golden" / "wire.json").read_text())
    with running_server("--simulate", "arm-raise") as (base, _):
        bodies = asyncio.run(_golden_in_page(base + "/", golden))
    assert len(bodies) == len(golden["bodies"])
    for got, want in zip(bodies, golden["bodies"], strict=True):
        assert (got["number"], got["model"]) == (want["number"], want["model"])
        assert (got["t"], got["seq"]) == (golden["t"], golden["seq"])
        pos = np.asarray(got["positions"], dtype=float).reshape(-1, 3)
        for j, expected in enumerate(want["predicted"]):
            if expected is None:
                assert got["ok"][j] != 0, f"joint {j} has no position and must not be drawn"
            else:
                assert got["ok"][j] == 0
                np.testing.assert_allclose(pos[j], expected, atol=2e-5)
