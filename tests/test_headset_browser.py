"""The viewer in an emulated Quest 3: Meta's Immersive Web Emulation Runtime (npm ``iwer``)
installs a WebXR runtime in Debian's Chromium; the viewer's own *Enter VR* starts an
``immersive-vr`` session; the test moves the emulated headset along the performer's head path as
the simulator made it, through a turn and shift (and a headset offset) the server is not told. After
the lock the wearer's head must be drawn where the headset is; both eyes render every XR frame,
between camera frames by prediction; a recenter (the reference space reset) locks again."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from .server_helpers import running_server
from .test_viewer_browser import ARGS, CHROMIUM, VENDOR, playwright_api

ROOT = Path(__file__).resolve().parents[1]
IWER = ROOT / "viewer/node_modules/iwer/build/iwer.js"
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian chromium not installed")

#: the headset's offset from the camera's Head joint in the headset's own frame (metres; 6 cm
#: up, 8 cm forward): not the calibration's prior, which it has to find its way from
OFFSET = (0.0, 0.06, -0.08)

# Installs the emulated Quest 3 before the page's scripts run (as the extension would).
INSTALL = """
window.__iwer = new IWER.XRDevice(IWER.metaQuest3);
window.__iwer.stereoEnabled = true;
window.__iwer.installRuntime({ forceInstall: true });
// The emulated headset takes its pose at the start of each device frame, after a WebGL read
// that waits for the previous frame's software rendering (tens of ms here); the last thing it
// does before it stamps the frame is to read the canvas's size. A real headset's tracking is
// fresh at that moment, so the test's driver moves the headset on that read.
const width = Object.getOwnPropertyDescriptor(HTMLCanvasElement.prototype, 'width');
Object.defineProperty(HTMLCanvasElement.prototype, 'width', { ...width, get() {
  if (window.__beforeFrame) window.__beforeFrame();
  return width.get.call(this);
} });
"""

# The performer the server's --simulate walk-circle plays (seed 0, 60 s, looped), and the
# truth the simulator made it from: the headset follows the true head, not anything the camera
# or the method gives.
SIM_SECONDS = 60.0
#: the camera's latency the test plays: the headset shows the true head this long after the
#: moment of the frame the server is taking in
LEAD_S = 0.07


class Truth:
    """The simulator's true head and shoulders (camera space) on the replay's clock, and each
    frame the server sends matched to the simulator's (by the raw joints' pairwise distances,
    which the room transform keeps) to find the camera-to-room transform it used (Kabsch)."""

    def __init__(self) -> None:
        from skelfix.model.skeleton import KINECT_V2
        from skelfix.sources.replay import GAP_S
        from skelfix.synth.performer import perform
        from skelfix.synth.simulator import observe

        obs, truth = observe(perform("walk-circle", seconds=SIM_SECONDS, seed=0), seed=0)
        self.raw = obs.bodies[0].positions
        pick = [KINECT_V2.index(n) for n in ("Head", "ShoulderLeft", "ShoulderRight")]
        self.path = truth.bodies[0].positions[:, pick]
        self.times = obs.times - obs.times[0]
        self.span = float(self.times[-1] + GAP_S)  # the replay's loop (sources.replay.schedule)
        ok = np.isfinite(self.raw).all(axis=-1)
        self.raw_d = np.linalg.norm(self.raw[:, :, None] - self.raw[:, None, :], axis=-1)
        self.raw_d[~(ok[:, :, None] & ok[:, None, :])] = np.nan
        self.cost: list[float] = []
        self.clock: list[float] = []

    def room(
        self, t: float, raw_room: npt.NDArray[np.float64]
    ) -> tuple[list[float], list[float]] | None:
        """The rotation (row-major) and shift from camera to room of a frame the server sent
        (``t`` on its clock); None for a frame with too few joints to tell."""
        ok = np.isfinite(raw_room).all(axis=-1)
        if ok.sum() < 6:
            return None
        d = np.linalg.norm(raw_room[:, None] - raw_room[None, :], axis=-1)
        d[~(ok[:, None] & ok[None, :])] = np.nan
        with np.errstate(all="ignore"):
            cost = np.nanmean(np.abs(self.raw_d - d), axis=(1, 2))
        f = int(np.nanargmin(cost))
        both = ok & np.isfinite(self.raw[f]).all(axis=-1)
        a, b = self.raw[f, both], raw_room[both]
        ca, cb = a.mean(0), b.mean(0)
        u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
        sign = np.sign(np.linalg.det(u @ vt))
        rot = (u @ np.diag([1, 1, sign]) @ vt).T
        self.cost.append(float(cost[f]))
        self.clock.append(abs(math.remainder(t - self.times[f], self.span)))
        return [float(x) for x in rot.ravel()], [float(x) for x in cb - rot @ ca]


# The driver in the page: before each frame the emulated headset is put at
# hidden(true head + R(facing) * OFFSET), facing where the true shoulders face, at the true
# path's moment LEAD_S after the stream's newest frame (its clock from the driver's own
# WebSocket: the least age seen). A recenter turns and shifts the headset's space the way
# iwer's own does at that instant (the headset to x = z = 0, facing -Z).
DRIVER = """
(d) => {
  const dev = window.__iwer;
  const D = window.__drive = { ...d, off: null, room: null, moved: 0 };
  const ws = new WebSocket(`ws://${location.host}/ws?format=json`);
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type !== 'frame') return;
    const age = m.t - performance.now() / 1000;
    if (D.off === null || age > D.off) D.off = age;
  };
  const lerp = (k, w, j) => [0, 1, 2].map((a) =>
    D.path[k][j][a] * (1 - w) + D.path[(k + 1) % D.path.length][j][a] * w);
  const at = (tau) => {
    tau = ((tau % D.span) + D.span) % D.span;
    let lo = 0, hi = D.times.length - 1;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (D.times[mid] <= tau) lo = mid; else hi = mid;
    }
    const next = lo + 1 < D.times.length ? D.times[lo + 1] : D.span;
    const w = Math.min(Math.max((tau - D.times[lo]) / (next - D.times[lo]), 0), 1);
    return [0, 1, 2].map((j) => lerp(lo, w, j));
  };
  const rotate = ([x, y, z, w], v) => {  // v + 2u x (u x v + w v)
    const c1 = [y * v[2] - z * v[1] + w * v[0], z * v[0] - x * v[2] + w * v[1],
      x * v[1] - y * v[0] + w * v[2]];
    return [v[0] + 2 * (y * c1[2] - z * c1[1]), v[1] + 2 * (z * c1[0] - x * c1[2]),
      v[2] + 2 * (x * c1[1] - y * c1[0])];
  };
  const toRoom = (p) => [0, 1, 2].map((i) =>
    D.room.rot[3 * i] * p[0] + D.room.rot[3 * i + 1] * p[1] + D.room.rot[3 * i + 2] * p[2]
    + D.room.shift[i]);
  window.__beforeFrame = () => {
    if (D.off === null || !D.room) return;
    D.last = [performance.now() / 1000, performance.now() / 1000 + D.off + D.lead];
    const [head, l, r] = at(D.last[1]).map(toRoom);
    if ([...head, ...l, ...r].some((v) => !Number.isFinite(v))) return;
    // Facing where the shoulders face (0: -Z, turning about +Y), nodding 8 degrees at 0.3 Hz
    // about the turned +X (a wearer looks about; without it the headset's height above the head
    // joint cannot be told from the floors'); the offset turns and nods with the head.
    const psi = Math.atan2(-(r[2] - l[2]), r[0] - l[0]);
    const nod = D.look ?? 0.14 * Math.sin(2 * Math.PI * 0.3 * performance.now() / 1000);
    const cp = Math.cos(nod / 2), sp = Math.sin(nod / 2);
    const quat = (yaw) => [Math.cos(yaw / 2) * sp, Math.sin(yaw / 2) * cp,
      -Math.sin(yaw / 2) * sp, Math.cos(yaw / 2) * cp];
    const o = rotate(quat(psi), D.offset);
    const h = [head[0] + o[0], head[1] + o[1], head[2] + o[2]];
    const C = Math.cos(D.yaw), S = Math.sin(D.yaw);
    dev.position.set(C * h[0] + S * h[2] + D.t[0], h[1] + D.t[1], -S * h[0] + C * h[2] + D.t[2]);
    D.heading = psi + D.yaw;
    dev.quaternion.set(...quat(D.heading));
    D.moved += 1;
  };
  D.recenter = () => {
    const P = dev.position, a = -D.heading;
    const C = Math.cos(a), S = Math.sin(a);
    const q = [D.t[0] - P.x, D.t[1], D.t[2] - P.z];
    D.t = [C * q[0] + S * q[2], q[1], -S * q[0] + C * q[2]];
    D.yaw += a;
    dev.recenter();
  };
}
"""


async def _feed_room(base: str, page: Any, truth: Truth, stop: asyncio.Event) -> None:
    """The camera-to-room transform of the server's frames (its own JSON feed) to the driver,
    as the floor fit refines it, until ``stop``."""
    import aiohttp

    url = base.replace("http", "ws") + "/ws?format=json"
    async with aiohttp.ClientSession() as s, s.ws_connect(url) as ws:
        while not stop.is_set():
            try:
                msg = await ws.receive_json(timeout=1.0)
            except TimeoutError:
                continue
            if msg.get("type") != "frame" or not msg["bodies"]:
                continue
            room = truth.room(msg["t"], np.array(msg["bodies"][0]["raw"], dtype=float))
            if room is not None:
                await page.evaluate("([rot, shift]) => { window.__drive.room = { rot, shift }; }",
                                    list(room))  # fmt: skip


def _quat_rotate(q: list[float], v: tuple[float, float, float]) -> npt.NDArray[np.float64]:
    x, y, z, w = q
    u = np.array([x, y, z])
    vv = np.asarray(v)
    return np.asarray(vv + 2 * np.cross(u, np.cross(u, vv) + w * vv))


async def _misses(page: Any, seconds: float) -> list[tuple[float, float]]:
    """Over ``seconds``, each new XR frame's drawn head against the headset less its offset:
    (across the floor, up) in metres."""
    out: list[tuple[float, float]] = []
    seen = -1
    end = asyncio.get_running_loop().time() + seconds
    while asyncio.get_running_loop().time() < end:
        x = await page.evaluate("window.skelfixXR")
        last = x["last"]
        if last and x["frames"] != seen:
            seen = x["frames"]
            expected = np.asarray(last["headset"]) - _quat_rotate(last["quat"], OFFSET)
            miss = np.asarray(last["head"]) - expected
            out.append((float(np.hypot(miss[0], miss[2])), float(miss[1])))
        await page.wait_for_timeout(60)
    return out


async def _session(url: str, shot: Path) -> dict[str, Any]:
    errors: list[str] = []
    truth = Truth()
    stop = asyncio.Event()
    async with playwright_api.async_playwright() as p:
        browser = await p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = await browser.new_page(viewport={"width": 240, "height": 160})
        page.on("pageerror", lambda e: errors.append(str(e)))
        await page.add_init_script(path=str(IWER))
        await page.add_init_script(INSTALL)
        await page.goto(url)
        await page.wait_for_function("window.skelfixStats && window.skelfixStats.framesIn > 10",
                                     timeout=60_000)  # fmt: skip
        hidden = {"yaw": math.radians(130), "t": [1.1, 0.02, -0.6]}
        await page.evaluate(DRIVER, {
            "path": truth.path.tolist(), "times": truth.times.tolist(), "span": truth.span,
            "lead": LEAD_S, "offset": OFFSET, **hidden})  # fmt: skip
        driver = asyncio.create_task(_feed_room(url.rstrip("/"), page, truth, stop))
        button = page.locator("#VRButton")
        await button.wait_for(timeout=20_000)
        label = await button.inner_text()
        await button.click()
        await page.wait_for_function("window.skelfixXR.frames > 5", timeout=60_000)
        await page.wait_for_function(
            "window.skelfixXR.last && window.skelfixXR.last.locks >= 1", timeout=90_000
        )
        at_lock = await page.evaluate("({...window.skelfixXR})")
        await page.wait_for_timeout(1000)  # the window filling after the lock
        before = await _misses(page, 4.0)
        await page.evaluate("window.__drive.recenter()")
        await page.wait_for_function("window.skelfixXR.resets >= 1", timeout=20_000)
        await page.wait_for_function(
            "window.skelfixXR.last && window.skelfixXR.last.locks >= 2", timeout=90_000
        )
        await page.wait_for_timeout(1000)
        after = await _misses(page, 3.0)
        xr = await page.evaluate("({...window.skelfixXR})")
        # The picture: the session again in a larger window, the wearer looking down at
        # their own body.
        press = "document.getElementById('VRButton').click()"
        await page.evaluate(press)  # out of the session, and in again
        await page.wait_for_function(
            "!document.getElementById('VRButton').textContent.includes('EXIT')"
        )
        await page.set_viewport_size({"width": 1000, "height": 560})
        await page.wait_for_timeout(300)
        await page.evaluate(press)
        await page.evaluate("window.__drive.look = -0.7")
        await page.wait_for_timeout(3000)
        await page.locator("canvas").first.screenshot(path=str(shot))
        config = await page.evaluate("fetch('/config').then((r) => r.json())")
        stop.set()
        await driver
        await browser.close()
    return {"errors": errors, "label": label, "before": before, "after": after, "xr": xr,
            "at_lock": at_lock, "calibration": config["calibration"],
            "matched_mm": 1000 * float(np.median(truth.cost)),
            "clock_ms": 1000 * float(np.max(truth.clock))}  # fmt: skip


def test_the_wearer_sees_their_head_where_the_headset_is(tmp_path: Path) -> None:
    if not IWER.is_file():
        pytest.fail("iwer is missing: run scripts/build-viewer (viewer/package.json)")
    if not (VENDOR / "build" / "three.module.js").is_file():
        pytest.fail("three.js is missing from the package: run scripts/build-viewer")
    shot = tmp_path / "headset.png"
    with running_server("--simulate", "walk-circle") as (base, _):
        r = asyncio.run(_session(base + "/", shot))
    xr = r["xr"]
    before, after = np.asarray(r["before"]), np.asarray(r["after"])
    across = np.concatenate([before[:, 0], after[:, 0]])
    full = np.hypot(before[:, 0], before[:, 1]), np.hypot(after[:, 0], after[:, 1])
    print(f"button {r['label']!r}; {xr['frames']} XR frames, {xr['twoEyes']} with two eyes, "
          f"{xr['predicted']} predicted, {xr['posesSent']} poses sent; the head drawn off the "
          f"headset (less its offset) across the floor by median "
          f"{np.median(before[:, 0]) * 100:.1f} cm (90th percentile "
          f"{np.percentile(before[:, 0], 90) * 100:.1f}), "
          f"{np.median(after[:, 0]) * 100:.1f} after the recenter; up by "
          f"{np.median(before[:, 1]) * 100:+.1f} cm (RMS "
          f"{np.sqrt(np.mean(before[:, 1] ** 2)) * 100:.1f}); in 3D median "
          f"{np.median(full[0]) * 100:.1f} cm and {np.median(full[1]) * 100:.1f}; over "
          f"{before.shape[0]} and {after.shape[0]} frames; {r['calibration']}")  # fmt: skip
    assert r["errors"] == []
    assert r["matched_mm"] < 1.0, "the server's frames were not the simulator's"
    assert r["clock_ms"] < 1.0, "the server's frames are not on the replay's clock"
    assert "VR" in r["label"]
    assert "NOT" not in r["label"]
    assert xr["twoEyes"] == xr["frames"]
    assert xr["frames"] > 20
    assert xr["predicted"] >= 0.5 * xr["frames"]
    assert before.shape[0] >= 5
    assert after.shape[0] >= 5
    # Where the wearer stands: within 3 cm across the floor, before and after the recenter.
    assert np.median(before[:, 0]) <= 0.03
    assert np.median(after[:, 0]) <= 0.03
    assert np.percentile(across, 90) <= 0.06
    # In height: the headset's height above the head joint cannot be seen from any motion (the
    # fit keeps its prior's 3 cm; the driver's headset sits 6 cm above), and the walk's bob,
    # drawn some 100 ms ahead of the camera's newest frame here (the emulator renders in
    # software: its frames come late), costs more.
    up = np.concatenate([before[:, 1], after[:, 1]])
    assert abs(np.median(up)) <= 0.05
    assert np.sqrt(np.mean(up**2)) <= 0.07
    assert xr["resets"] >= 1
    assert r["calibration"]["locks"] >= 2
    assert r["calibration"]["state"] == "locked"
