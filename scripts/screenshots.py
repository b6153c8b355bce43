"""Screenshots of the viewer for the docs: python scripts/screenshots.py docs/screenshots
(starts `skelfix serve` for the default room, an example PLY room scan, and, when the shared
data is there, a real Kinect v2 take of a person standing: Ges01_wavehand.csv)."""

import asyncio
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from playwright.async_api import async_playwright

ARGS = ["--no-sandbox", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


async def shoot(url: str, out: Path) -> None:
    async with async_playwright() as p:
        b = await p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        page = await b.new_page(viewport={"width": 1280, "height": 800})
        await page.goto(url)
        await page.wait_for_function("window.skelfixStats && window.skelfixStats.framesIn > 60",
                                     timeout=60000)
        await page.wait_for_timeout(2500)
        await page.screenshot(path=str(out))
        await b.close()


def main() -> None:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as d:
        room = Path(d) / "room.ply"
        subprocess.run([sys.executable, "scripts/make-room-ply.py", str(room)], check=True)
        runs = [("viewer.png", ["--simulate", "walk-circle"]),
                ("viewer_room.png", ["--simulate", "walk-circle", "--room", str(room)])]
        real = Path("../shared/data/kinect2_msft_labanotation/Ges01_wavehand.csv")
        if real.is_file():
            runs.append(("viewer_standing_real.png", ["--replay", str(real), "--loop"]))
        for name, extra in runs:
            proc = subprocess.Popen([sys.executable, "-m", "skelfix", "serve", "--port", "8791",
                                     *extra])
            try:
                for _ in range(200):
                    try:
                        urllib.request.urlopen("http://127.0.0.1:8791/health", timeout=1)
                        break
                    except OSError:
                        time.sleep(0.2)
                asyncio.run(shoot("http://127.0.0.1:8791/", out / name))
            finally:
                proc.terminate()
                proc.wait()


if __name__ == "__main__":
    main()
