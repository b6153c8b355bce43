"""BVH export, read back by other people's readers: three.js's own ``BVHLoader`` in the real
Chromium, and ``bvhio`` (PyPI); both must put every joint where the cleaned skeleton has it.

What the file must hold: the first body, in the room frame (floor at y = 0), on a uniform grid
at the median frame interval (a dropped frame interpolated between its neighbours), position
channels on the root only.
"""

from __future__ import annotations

import asyncio
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import skelfix
from skelfix.cli import main
from skelfix.model.skeleton import KINECT_V2
from skelfix.scene.room import room_frame
from skelfix.synth.performer import perform
from skelfix.synth.simulator import observe

from .conftest import as_params, path_id, shared_files

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "viewer" / "node_modules" / "three"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: a bone whose length is this close to its median is "held": the file is exact there
HELD_M = 1e-4


def _expected(rec: skelfix.Recording) -> tuple[npt.NDArray[Any], npt.NDArray[Any]]:
    """(grid times from 0, joints (F, 25, 3)) that the file should reproduce."""
    room = room_frame(rec)
    b = room.bodies[0]
    t = room.times[b.present]
    pos = b.positions[b.present]
    dt = float(np.median(np.diff(t)))
    n = int(np.floor((t[-1] - t[0]) / dt + 0.5)) + 1
    grid = t[0] + np.arange(n) * dt
    out = np.stack(
        [np.stack([np.interp(grid, t, pos[:, j, a]) for a in range(3)], -1) for j in range(25)], 1
    )
    return grid - grid[0], out


def _held(pos: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """``(F, 25)``: joints whose every bone from the root has its median length (skelfix fixes
    each length after 30 samples; before that, or for a bone rarely tracked, it still moves,
    and a BVH, whose OFFSETs are constant, cannot follow)."""
    held = np.ones(pos.shape[:2], dtype=bool)
    for j in KINECT_V2.order():
        p = KINECT_V2.parents[j]
        if p < 0:
            continue
        length = np.linalg.norm(pos[:, j] - pos[:, p], axis=-1)
        held[:, j] = held[:, p] & (np.abs(length - np.median(length)) < HELD_M)
    return held


def _bvhio_positions(path: Path) -> npt.NDArray[Any]:
    bvhio = pytest.importorskip("bvhio", reason="bvhio not installed")
    root = bvhio.readAsHierarchy(str(path))
    joints = {j.Name: j for j, _, _ in root.layout()}
    n = len(root.Keyframes)
    out = np.zeros((n, 25, 3))
    for f in range(n):
        root.loadPose(f)
        for k, name in enumerate(KINECT_V2.joints):
            p = joints[name].PositionWorld
            out[f, k] = (p.x, p.y, p.z)
    return out


_PAGE = """<!doctype html><meta charset="utf-8">
<script type="importmap">{"imports": {"three": "/three/build/three.module.js",
  "three/addons/": "/three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from 'three';
import { BVHLoader } from 'three/addons/loaders/BVHLoader.js';
const text = await (await fetch('/take.bvh')).text();
const { skeleton, clip } = new BVHLoader().parse(text);
const names = JSON.parse(await (await fetch('/joints.json')).text());
const root = skeleton.bones[0];
const holder = new THREE.Group();
holder.add(root);
const mixer = new THREE.AnimationMixer(root);
const action = mixer.clipAction(clip);
action.setLoop(THREE.LoopOnce, 1);
action.clampWhenFinished = true;
action.play();
const byName = Object.fromEntries(skeleton.bones.map((b) => [b.name, b]));
const frameTime = clip.duration / (clip.tracks[0].times.length - 1);
const frames = [];
const v = new THREE.Vector3();
for (let f = 0; f < clip.tracks[0].times.length; f++) {
  mixer.setTime(f * frameTime);
  holder.updateMatrixWorld(true);
  frames.push(names.map((n) => byName[n].getWorldPosition(v).toArray()));
}
window.result = { frames, frameTime };
</script>"""


async def _three_positions(path: Path) -> tuple[npt.NDArray[Any], float]:
    api = pytest.importorskip("playwright.async_api", reason="playwright not installed")
    files = {
        "/": (_PAGE.encode(), "text/html"),
        "/take.bvh": (path.read_bytes(), "text/plain"),
        "/joints.json": (json.dumps(list(KINECT_V2.joints)).encode(), "application/json"),
    }
    errors: list[str] = []
    async with api.async_playwright() as p:
        browser = await p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = await browser.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))

        async def serve(route: object) -> None:
            url = route.request.url  # type: ignore[attr-defined]
            local = "/" + url.split("://", 1)[1].split("/", 1)[1]
            if local.startswith("/three/"):
                body = (THREE / local[len("/three/") :]).read_bytes()
                await route.fulfill(body=body, content_type="text/javascript")  # type: ignore[attr-defined]
            elif local in files:
                body, kind = files[local]
                await route.fulfill(body=body, content_type=kind)  # type: ignore[attr-defined]
            else:
                await route.fulfill(status=404)  # type: ignore[attr-defined]

        await page.route("http://bvh.test/**", serve)
        await page.goto("http://bvh.test/")
        await page.wait_for_function("window.result !== undefined", timeout=60_000)
        result = await page.evaluate("window.result")
        await browser.close()
    assert errors == []
    return np.asarray(result["frames"], dtype=float), float(result["frameTime"])


def _check(rec: skelfix.Recording, tmp_path: Path, label: str, browser: bool) -> None:
    out = tmp_path / "take.bvh"
    skelfix.write(rec, out)
    text = out.read_text()
    assert text.count("CHANNELS 6 Xposition Yposition Zposition") == 1  # the root's only
    after_root = text.split("MOTION")[0].split("Zposition", 1)[1]
    assert "position" not in after_root
    times, want = _expected(rec)
    held = _held(want)
    readers = {"bvhio": _bvhio_positions(out)}
    if browser:
        got, frame_time = asyncio.run(_three_positions(out))
        assert frame_time == pytest.approx(float(np.median(np.diff(rec.times))), abs=1e-6)
        readers["three.js BVHLoader"] = got
    for reader, got in readers.items():
        assert got.shape == want.shape, reader
        err = np.linalg.norm(got - want, axis=-1)
        print(f"{label}, {reader}: joints within {err[held].max() * 1000:.3f} mm where the "
              f"lengths are held ({held.mean():.0%} of joint-frames; {err.max() * 1000:.1f} mm "
              f"elsewhere), {len(times)} frames over {times[-1]:.3f} s")  # fmt: skip
        assert held.mean() > 0.2
        assert err[held].max() < 0.001, reader


@pytest.mark.parametrize("motion", ["squat", "walk-circle"])
def test_simulated_takes_in_other_readers(tmp_path: Path, motion: str) -> None:
    obs, _ = observe(perform(motion, seconds=4.0, seed=1), seed=2)
    _check(skelfix.clean(obs), tmp_path, motion, browser=CHROMIUM is not None)


@pytest.mark.parametrize(
    "path", as_params(shared_files("kinect2_msft_labanotation/*.csv")), ids=path_id
)
def test_real_recordings_in_other_readers(tmp_path: Path, path: Path) -> None:
    _check(skelfix.clean(skelfix.read(path)), tmp_path, path.name, browser=CHROMIUM is not None)


def test_dropped_frames_keep_the_takes_duration(tmp_path: Path) -> None:
    obs, _ = observe(perform("arm-raise", seconds=5.0, seed=3), seed=3)
    rec = skelfix.clean(obs)
    assert not rec.bodies[0].present.all() or len(np.unique(np.round(np.diff(rec.times), 3))) > 1
    out = tmp_path / "a.bvh"
    skelfix.write(rec, out)
    back = skelfix.read(out)
    span = rec.times[rec.bodies[0].present][[0, -1]]
    assert back.duration == pytest.approx(span[1] - span[0], abs=0.02)


def test_the_hierarchy_is_at_real_scale_with_rotations(tmp_path: Path) -> None:
    obs, _ = observe(perform("arm-raise", seconds=2.0, seed=1), seed=2)
    out = tmp_path / "a.bvh"
    assert main(["convert", "--from", "ntu", str(_ntu(obs, tmp_path)), str(out)]) == 0
    text = out.read_text()
    assert text.startswith("HIERARCHY\nROOT SpineBase")
    back = skelfix.read(out)
    head = back.bodies[0].positions[:, back.topology.index("Head")]
    foot = back.bodies[0].positions[:, back.topology.index("FootLeft")]
    assert 1.2 < np.median(head[:, 1] - foot[:, 1]) < 1.9  # metres: a person's size
    assert abs(np.median(foot[:, 1]) - 0.03) < 0.05  # the room frame: feet on the floor
    channels = back.bodies[0].extras["bvh_channels"]
    assert np.abs(channels[:, 3:6]).max() > 5  # the root turns: real rotations, not zeros


def _ntu(rec: skelfix.Recording, tmp_path: Path) -> Path:
    p = tmp_path / "in.skeleton"
    skelfix.write(rec, p)
    return p


_LEGS = [KINECT_V2.index(f"{j}{s}") for s in ("Left", "Right")
         for j in ("Hip", "Knee", "Ankle", "Foot")]  # fmt: skip


def test_an_upper_body_take_is_written_with_its_legs_at_rest(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """A partial body (no leg ever seen, as any upper-body capture) is written: its joints as
    bvhio reads them where the camera saw them, the legs never seen in the rest pose below the
    hips, and the log names them."""
    obs, _ = observe(perform("arm-raise", seconds=6.0, seed=4), seed=4)
    obs = skelfix.clean(obs)  # lengths held, as a BVH's OFFSETs are
    b = obs.bodies[0]
    b.positions[:, _LEGS] = np.nan
    b.states[:, _LEGS] = 0
    out = tmp_path / "upper.bvh"
    with caplog.at_level("WARNING"):
        skelfix.write(obs, out)
    assert "8 joints never seen keep the rest pose: HipLeft, KneeLeft" in caplog.text
    got = _bvhio_positions(out)
    _, want = _expected(obs)
    upper = [j for j in range(25) if j not in _LEGS]
    held = _held(np.where(np.isfinite(want), want, 0.0))[:, upper]
    err = np.linalg.norm(got[:, upper] - want[:, upper], axis=-1)
    assert held.mean() > 0.2
    assert err[held].max() < 0.001
    y = got[..., 1]
    for side in ("Left", "Right"):
        hip, knee, foot = (KINECT_V2.index(f"{j}{side}") for j in ("Hip", "Knee", "Foot"))
        assert (y[:, foot] < y[:, knee]).all()
        assert (y[:, knee] < y[:, hip]).all()
        assert 0.6 < np.median(y[:, hip] - y[:, foot]) < 1.1  # a leg's length, hanging


def test_bvh_in_and_out_in_every_direction(tmp_path: Path) -> None:
    """A BVH that skelfix wrote converts and cleans to BVH again (it was refused as not in the
    camera's frame), and bvhio reads the copy's joints where it reads the original's."""
    obs, _ = observe(perform("squat", seconds=3.0, seed=5), seed=5)
    first = tmp_path / "first.bvh"
    skelfix.write(skelfix.clean(obs), first)
    for args in (["convert", str(first), str(tmp_path / "again.bvh")],
                 ["clean", str(first), "-o", str(tmp_path / "cleaned.bvh")]):  # fmt: skip
        assert main(args) == 0, args
    again = _bvhio_positions(tmp_path / "again.bvh")
    original = _bvhio_positions(first)
    assert np.abs(again - original).max() < 1e-4
    cleaned = _bvhio_positions(tmp_path / "cleaned.bvh")
    assert cleaned.shape == original.shape
    assert np.median(np.linalg.norm(cleaned - original, axis=-1)) < 0.02
