"""The viewer in a real browser (Debian's Chromium driven by playwright) shows the skeletons."""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path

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


async def _shoot(url: str, out: Path) -> tuple[dict[str, float], list[str]]:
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
        await browser.close()
    return stats, errors


def test_viewer_receives_frames_and_draws_skeletons(tmp_path: Path) -> None:
    if not (VENDOR / "build" / "three.module.js").is_file():
        pytest.fail("three.js is missing from the package: run scripts/build-viewer")
    shot = tmp_path / "viewer.png"
    with running_server("--simulate", "arm-raise") as (base, _):
        stats, errors = asyncio.run(_shoot(base + "/", shot))
    assert errors == []
    assert stats["bodies"] == 1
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
