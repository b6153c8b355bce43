"""The headset calibration: its targets on the bench's simulated wearer, the headset-pose message
as a bridge would build it from the documented layout, and the calibration kept between runs."""

from __future__ import annotations

import asyncio
import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from skelfix.bench.calibration import run_trial
from skelfix.errors import ConfigError, FormatError
from skelfix.scene.calibration import HeadsetCalibration
from skelfix.server.feed import decode_headset

from .server_helpers import get_json, running_server, wait_for

# The layout as the feed's docstring gives it byte by byte (a bridge's view, not our encoder).
HEADER = struct.Struct("<BBBBd")
POSE = struct.Struct("<B3x3f4f")


def message(poses: list[tuple[int, tuple[float, ...], tuple[float, ...]]], t: float = 5.0,
            version: int = 2, kind: int = 2, count: int | None = None) -> bytes:  # fmt: skip
    out = HEADER.pack(0x53, version, kind, len(poses) if count is None else count, t)
    return out + b"".join(POSE.pack(d, *p, *q) for d, p, q in poses)


UPRIGHT = (0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize("second", [False, True])
def test_bench_trial_meets_the_targets(second: bool) -> None:
    """One bench trial (a hidden turn and shift, a recenter halfway, 70 ms of camera latency):
    locked within 5 s on the wearer, within 2 cm and 1° after, the latency within 10 ms, locked
    again within 3 s of the recenter."""
    tr = run_trial(3, second_person=second, latency_s=0.07)
    print(tr)
    assert tr.lock_s <= 5.0
    assert tr.error_cm <= 2.0
    assert tr.yaw_deg <= 1.0
    assert tr.latency_ms <= 10.0
    assert tr.relock_s <= 3.0
    assert not tr.wrong_body


def test_no_lock_on_someone_else() -> None:
    """The headset walks the wearer's circle; the camera sees only another person: no lock."""
    tr = run_trial(4, second_person=True, wearer_in_view=False)
    assert math.isnan(tr.lock_s)
    assert not tr.wrong_body


def test_decoded_as_laid_out() -> None:
    pose = decode_headset(
        message([(0, (0.5, 1.6, -2.0), UPRIGHT), (2, (0.7, 1.1, -1.8), (0.0, 0.6, 0.0, 0.8))])
    )
    assert pose.t == 5.0
    head, right = pose.devices["headset"], pose.devices["right"]
    assert head[0] == pytest.approx((0.5, 1.6, -2.0))
    assert head[1] == UPRIGHT
    assert right[1] == pytest.approx((0.0, 0.6, 0.0, 0.8))


@pytest.mark.parametrize(
    ("data", "words"),
    [
        (b"\x53\x02", "header alone"),
        (message([(0, (0, 1, 0), UPRIGHT)], version=1), "magic/version/kind"),
        (message([(0, (0, 1, 0), UPRIGHT)], kind=0), "magic/version/kind"),
        (message([(0, (0, 1, 0), UPRIGHT)], count=0), "0 poses"),
        (message([(0, (0, 1, 0), UPRIGHT)], count=2), "bytes for 2 poses"),
        (message([(0, (0, 1, 0), UPRIGHT)])[:-1], "bytes for 1 poses"),
        (message([(0, (0, 1, 0), UPRIGHT)], t=math.nan), "time is not finite"),
        (message([(7, (0, 1, 0), UPRIGHT)]), "device 7"),
        (message([(0, (0, 1, 0), UPRIGHT), (0, (0, 1, 0), UPRIGHT)]), "given twice"),
        (message([(0, (0, math.inf, 0), UPRIGHT)]), "not all finite"),
        (message([(0, (0, 1e6, 0), UPRIGHT)]), "from the origin"),
        (message([(0, (0, 1, 0), (0.0, 0.0, 0.0, 0.5))]), "norm"),
    ],
)
def test_malformed_messages_say_why(data: bytes, words: str) -> None:
    with pytest.raises(FormatError, match=words):
        decode_headset(data)


async def _talk(base: str, sends: list[bytes | dict[str, Any]]) -> list[dict[str, Any]]:
    import aiohttp

    replies: list[dict[str, Any]] = []
    async with (
        aiohttp.ClientSession() as s,
        s.ws_connect(base.replace("http", "ws") + "/ws?format=json") as ws,
    ):
        await ws.receive_json(timeout=10)  # config
        for m in sends:
            if isinstance(m, bytes):
                await ws.send_bytes(m)
            else:
                await ws.send_str(json.dumps(m))
        deadline = asyncio.get_running_loop().time() + 3
        while asyncio.get_running_loop().time() < deadline:
            msg = await ws.receive_json(timeout=5)
            if msg.get("type") == "error":
                replies.append(msg)
    return replies


def test_hostile_headset_messages_are_counted_and_the_service_stays_up() -> None:
    """Over a real WebSocket: garbage, a truncated pose and NaN are dropped and counted; a bad
    nudge is answered with an error; good poses are taken; /health stays ok."""
    good = message([(0, (0.2, 1.6, -1.0), UPRIGHT)])
    bad = [b"\x00" * 3, good[:-4], message([(0, (math.nan, 1, 0), UPRIGHT)]), b"\x53" * 5000]
    with running_server("--simulate", "walk-circle") as (base, _):
        commands = [{"type": "calibration", "action": "nudge", "yaw_deg": "x"},
                    {"type": "calibration", "action": "explode"}]  # fmt: skip
        replies = asyncio.run(_talk(base, [*bad, good, good, *commands]))
        metrics = get_json(base + "/metrics")
        health = get_json(base + "/health")
        config = get_json(base + "/config")
    # The 5000-byte message is within the socket's limit; all four are the decoder's to refuse.
    assert metrics["drops"]["headset_malformed"] == 4
    assert health["status"] == "ok"
    assert len(replies) == 2
    assert "a nudge is yaw_deg" in replies[0]["message"]
    assert "reset, nudge or clear" in replies[1]["message"]
    assert config["calibration"]["state"] == "searching"


def _locked_calibration() -> HeadsetCalibration:
    """A calibration locked on a head moving about in the room, seen 50 ms late, through a known
    turn and shift (the headset at the head, no offset prior to beat: upright, offset zero)."""
    from skelfix.scene.calibration import RoomToHeadset

    hidden = RoomToHeadset(math.radians(35.0), (0.8, 0.01, -1.2))
    calib = HeadsetCalibration()
    rng = np.random.default_rng(1)
    for k in range(300):
        t = k / 30
        head = np.array([1.2 * math.sin(0.9 * t), 1.6 + 0.05 * math.sin(3 * t),
                         2.5 + 0.8 * math.cos(0.7 * t)])  # fmt: skip
        quat = (0.0, math.sin(math.radians(17.5)), 0.0, math.cos(math.radians(17.5)))
        offset = np.array([0.0, 0.03, -0.09])  # the prior's own: what a Quest on a head gives
        calib.add_headset(t, hidden.apply(head) + calib_rot(quat) @ offset, quat, t + 0.003)
        calib.add_heads(t + 0.05, {"1": head + rng.normal(0, 0.003, 3)})
    return calib


def calib_rot(q: tuple[float, float, float, float]) -> Any:
    from skelfix.scene.calibration import quat_matrix

    return quat_matrix(np.asarray(q))


def test_saved_and_restored(tmp_path: Path) -> None:
    calib = _locked_calibration()
    assert calib.state == "locked", calib.describe()
    path = tmp_path / "camera1.calibration.json"
    path.write_bytes(calib.saved())
    again = HeadsetCalibration()
    again.restore(path)
    d = again.describe()
    assert d["state"] == "locked"
    assert d["restored"] is True
    assert d["yaw_deg"] == pytest.approx(35.0, abs=1.0)
    assert d["translation_m"] == pytest.approx([0.8, 0.01, -1.2], abs=0.03)
    (tmp_path / "torn.json").write_text('{"yaw_rad": 0.3, "t": [1, 2')
    with pytest.raises(ConfigError, match="not a saved calibration"):
        again.restore(tmp_path / "torn.json")


def test_serve_uses_the_kept_calibration_and_refuses_a_torn_one(tmp_path: Path) -> None:
    path = tmp_path / "kinect.json"
    path.write_bytes(_locked_calibration().saved())
    with running_server("--simulate", "walk-circle", "--calibration", str(path)) as (base, _):
        c = wait_for(lambda: get_json(base + "/config")["calibration"])
    assert c["state"] == "locked"
    assert c["restored"] is True
    assert c["yaw_deg"] == pytest.approx(35.0, abs=1.0)
    torn = tmp_path / "torn.json"
    torn.write_text("{")
    with (
        pytest.raises(RuntimeError, match="not a saved calibration"),
        running_server("--simulate", "walk-circle", "--calibration", str(torn)),
    ):
        pass
    with (
        pytest.raises(RuntimeError, match="no such folder"),
        running_server("--calibration", str(tmp_path / "nosuch" / "c.json")),
    ):
        pass


def test_the_headset_path_kept_up_to_date_is_the_path() -> None:
    """The arrays the fit reads, kept up to date sample by sample, equal the path made anew,
    through trims, a reset and solves."""
    calib = HeadsetCalibration()
    rng = np.random.default_rng(0)
    checked = 0
    for k in range(3000):
        t = k / 72
        calib.add_headset(t, rng.normal(size=3), UPRIGHT, t + 0.002)
        if k % 3 == 0:
            calib.add_heads(t, {"1": rng.normal(size=3)})
        if k == 1500:
            calib.reset(t)
        if k % 7 == 0 and calib._h_t:
            kept = calib._headset_arrays()
            anew = (np.fromiter(calib._h_t, float), np.asarray(calib._h_p), np.asarray(calib._h_q))
            for a, b in zip(kept, anew, strict=True):
                np.testing.assert_array_equal(a, b)
            checked += 1
    assert checked > 400
