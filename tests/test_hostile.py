"""The live service under attack: a page from another origin, DNS rebinding, spoofing senders,
absurd values, ids made to break the recording, and more ids than any room holds."""

from __future__ import annotations

import asyncio
import json
import socket
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.server.hub import FORGET_AFTER_S, Hub

from .server_helpers import free_port, get_json, running_server, wait_for

aiohttp = pytest.importorskip("aiohttp", reason="aiohttp not installed")


def _joints(x: float = 0.0) -> list[list[float | int]]:
    return [[x + 0.01 * j, 0.05 * j - 0.5, 2.0, 2] for j in range(25)]


async def _ws(url: str, origin: str | None) -> int:
    headers = {"Origin": origin} if origin else {}
    async with aiohttp.ClientSession() as session:
        try:
            async with session.ws_connect(url, headers=headers) as ws:
                await ws.close()
                return 101
        except aiohttp.WSServerHandshakeError as e:
            return int(e.status)


def test_a_foreign_page_cannot_use_the_websockets_and_rebinding_is_refused() -> None:
    with running_server("--simulate", "arm-raise") as (base, port):
        own = f"http://127.0.0.1:{port}"
        assert asyncio.run(_ws(f"ws://127.0.0.1:{port}/ws", own)) == 101
        assert asyncio.run(_ws(f"ws://127.0.0.1:{port}/ws", None)) == 101  # not a browser
        assert asyncio.run(_ws(f"ws://127.0.0.1:{port}/ws", "http://evil.example")) == 403
        assert asyncio.run(_ws(f"ws://127.0.0.1:{port}/ingest", "http://evil.example")) == 403
        # A port out of range or not a number is a foreign origin, not an HTTP 500.
        assert asyncio.run(_ws(f"ws://127.0.0.1:{port}/ws", "http://127.0.0.1:99999")) == 403
        assert asyncio.run(_ws(f"ws://127.0.0.1:{port}/ws", "http://127.0.0.1:x")) == 403
        req = urllib.request.Request(base + "/config", headers={"Host": f"evil.example:{port}"})
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(req, timeout=5)
        assert e.value.code == 421
        e.value.close()
        drops = get_json(base + "/metrics")["drops"]
    assert drops["foreign_origin"] == 4
    assert drops["foreign_host"] == 1


async def _switch(url: str, origin: str, spec: str) -> list[str]:
    async with aiohttp.ClientSession() as s, s.ws_connect(url, headers={"Origin": origin}) as ws:
        await ws.send_str(json.dumps({"type": "method", "name": spec}))
        got = []
        for _ in range(5):
            msg = await ws.receive(timeout=5)
            if msg.type == aiohttp.WSMsgType.TEXT and '"error"' in msg.data:
                got.append(json.loads(msg.data)["message"])
                break
        return got


def test_a_bad_method_spec_changes_nothing_and_health_stays_true() -> None:
    with running_server("--simulate", "arm-raise", "--allow-method-specs") as (base, port):
        before = get_json(base + "/metrics")["frames_in"]
        errors = asyncio.run(_switch(f"ws://127.0.0.1:{port}/ws", f"http://127.0.0.1:{port}",
                                     "lerp:alpha=2"))  # fmt: skip
        wait_for(lambda: get_json(base + "/metrics")["frames_in"] > before + 30)
        metrics = get_json(base + "/metrics")
        health = get_json(base + "/health")
    assert errors
    assert "alpha must be in (0, 1]" in errors[0]
    assert metrics["method"] == "skelfix"
    assert metrics["errors"] == 0
    assert health["status"] == "ok"


@pytest.mark.parametrize(
    ("flags", "spec", "message"),
    [
        ((), "skelfix:tree_fit_sweeps=10000000", "a viewer may choose one of skelfix, "),
        (("--allow-method-specs",), "skelfix:tree_fit_sweeps=10000000",
         "tree_fit_sweeps must be in [0, 20]"),
        (("--allow-method-specs",), "kinect-holt:prediction=inf", "prediction must be in [0, 10]"),
        (("--allow-method-specs",), "skelfix:init_speed_m_s=1e308",
         "init_speed_m_s must be in (0, 100]"),
        (("--allow-method-specs",), "skelfix:noise_inferred=1e-308",
         "noise_inferred must be in [0.0001, 1]"),
    ],
)  # fmt: skip
def test_one_viewer_message_cannot_freeze_or_blank_the_service(
    flags: tuple[str, ...], spec: str, message: str
) -> None:
    """The attack of the last round: one /ws message froze the service (tree_fit_sweeps of
    ten million) or blanked every output (inf, 1e308, 1e-308). A viewer may now switch only
    to the named methods and presets, and every setting has a range that keeps the output
    finite and the work bounded; the service answers and keeps its method."""
    with running_server("--simulate", "arm-raise", *flags) as (base, port):
        errors = asyncio.run(_switch(f"ws://127.0.0.1:{port}/ws", f"http://127.0.0.1:{port}",
                                     spec))  # fmt: skip
        health = get_json(base + "/health")
        metrics = get_json(base + "/metrics")
    assert errors, "the refusal is sent back to the viewer"
    assert message in errors[0]
    assert health["status"] == "ok"
    assert metrics["method"] == "skelfix"


def test_a_viewer_may_switch_to_a_named_method_or_preset() -> None:
    with running_server("--simulate", "arm-raise") as (base, port):
        for spec in ("paper", "kinect-holt:very-smooth"):
            assert asyncio.run(_switch(f"ws://127.0.0.1:{port}/ws",
                                       f"http://127.0.0.1:{port}", spec)) == []  # fmt: skip
            wait_for(lambda spec=spec: get_json(base + "/metrics")["method"] == spec)


def test_a_spoofing_sender_blocks_no_one() -> None:
    udp = free_port(socket.SOCK_DGRAM)
    with (
        running_server("--no-source", "--listen", f"udp://127.0.0.1:{udp}") as (base, _),
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as bridge,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as spoofer,
    ):
        if True:
            bridge.bind(("127.0.0.1", 0))
            spoofer.bind(("127.0.0.1", 0))

            def spoof(msg: dict[str, object]) -> None:
                spoofer.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))

            for k in range(60):
                if k == 10:  # the spoofer, from another address: the same id, absurd times
                    for t in (1e12, 1e300, 0.001):
                        spoof({"v": 1, "t": t, "bodies": [{"id": "1", "joints": _joints()}]})
                    spoof({"v": 1, "t": 5.0, "bodies": [{"id": "2", "joints": _joints(1e300)}]})
                    spoof({"v": 1, "t": 5.0, "bodies": [{"id": "a\nb", "joints": _joints()}]})
                msg = {"v": 1, "t": k / 30, "bodies": [{"id": "1", "joints": _joints(0.1)}]}
                bridge.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
                time.sleep(1 / 60)
                if k == 20:  # the real bridge itself jumps its clock far ahead: refused
                    bad = {"v": 1, "t": 1e12, "bodies": [{"id": "1", "joints": _joints(0.1)}]}
                    bridge.sendto(json.dumps(bad).encode(), ("127.0.0.1", udp))
            metrics = wait_for(lambda: (m := get_json(base + "/metrics"))["frames_in"] >= 61 and m)
    drops = metrics["drops"]
    # every frame of the real bridge was taken; the spoofer's own source kept its first frame
    assert metrics["frames_in"] == 60 + 1
    assert drops["time_jump"] == 2  # the spoofer's 1e300 after 1e12, the bridge's own jump
    assert drops["time_backwards"] == 1  # the spoofer going back to 0.001
    assert drops["implausible"] == 1
    assert drops["bad_id"] == 1
    assert metrics["errors"] == 0


def test_ids_made_up_without_end_are_forgotten() -> None:
    hub = Hub()
    pos = np.array(_joints(0.0), dtype=float)[:, :3]
    states = np.full(25, 2, dtype=np.int8)
    for k in range(300):
        hub.submit(k / 30, {f"id{k}": (pos, states)}, source="udp 10.0.0.9:5000")
    assert hub.bodies_tracked < 40  # a body gone for 1 s is dropped by the pipeline
    hub._prune(time.monotonic() + FORGET_AFTER_S + 1)
    assert hub.numbers == {}
    assert hub.sources == {}


def test_recorded_ids_and_times_read_back(tmp_path: Path) -> None:
    from skelfix.sinks.recorder import Recorder

    rec = Recorder(tmp_path / "take")
    from skelfix.pipeline import BodyFrame

    pos = np.array(_joints(0.0), dtype=float)[:, :3]
    states = np.full(25, 2, dtype=np.int8)
    for t in (0.0, 1 / 30, 2 / 30, 0.0, 1 / 30):  # a sender that started again
        bf = BodyFrame(pos, states, np.zeros(25, np.uint8))
        rec.write(t, {"x": bf}, {"x": bf})
    rec.close()
    back = skelfix.read(tmp_path / "take.clean.csv")
    assert back.n_frames == 5
    assert np.all(np.diff(back.times) > 0)


def test_an_id_with_quotes_and_commas_keeps_both_recorded_csvs_readable(tmp_path: Path) -> None:
    """A body id starting with a quote (or holding a comma) made both ``--record`` CSVs
    unreadable; the writer quotes it as the standard csv module does, and Python's own csv
    reader, as well as skelfix's, reads every row and the id as it was."""
    import csv

    from skelfix.pipeline import BodyFrame
    from skelfix.sinks.recorder import Recorder

    rec = Recorder(tmp_path / "take")
    pos = np.array(_joints(0.0), dtype=float)[:, :3]
    bf = BodyFrame(pos, np.full(25, 2, dtype=np.int8), np.zeros(25, np.uint8))
    odd = ['"hello', "a,b", 'x"y']
    for k in range(3):
        rec.write(k / 30, {i: bf for i in odd}, {i: bf for i in odd})
    rec.close()
    for name in ("take.raw.csv", "take.clean.csv"):
        with open(tmp_path / name, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
        assert all(len(r) == len(rows[0]) for r in rows)
        assert {r[2] for r in rows[1:]} == set(odd)
        assert {b.id for b in skelfix.read(tmp_path / name).bodies} == set(odd)


def test_crafted_files_cannot_claim_memory(tmp_path: Path) -> None:
    """A file's claims (frame counts, body ids) cost nothing until the data is there."""
    import tracemalloc

    from skelfix.errors import FormatError, TruncatedFileError

    rec = skelfix.read(_ntu_take(tmp_path))
    text = (tmp_path / "take.skeleton").read_text()
    claims = tmp_path / "claims.skeleton"
    claims.write_text("9999999\n" + text.split("\n", 1)[1][:5000])
    ids = tmp_path / "ids.csv"
    rows = ["frame,time_s,body,joint,x,y,z,state,provenance"]
    rows += [f"{f},{f / 30},b{f},SpineBase,0,0,2,tracked," for f in range(3000)]
    ids.write_text("\n".join(rows) + "\n")
    for path, error in ((claims, TruncatedFileError), (ids, FormatError)):
        tracemalloc.start()
        with pytest.raises(error):
            skelfix.read(path)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < 50e6, (path.name, peak)  # not the gigabytes the file claims
    assert rec.n_frames > 0


def _ntu_take(tmp_path: Path) -> Path:
    from skelfix.synth.waving import waving

    p = tmp_path / "take.skeleton"
    skelfix.write(waving(seconds=2.0, seed=1), p)
    return p


def test_a_cut_ntu_file_is_recovered_with_partial(tmp_path: Path) -> None:
    text = _ntu_take(tmp_path).read_text()
    cut = tmp_path / "cut.skeleton"
    cut.write_text(text[: len(text) * 2 // 3].rstrip("\n")[:-7])
    back = skelfix.read(cut, partial=True)
    assert 0 < back.n_frames < skelfix.read(tmp_path / "take.skeleton").n_frames


def test_a_udp_flood_is_counted_not_hidden() -> None:
    """Under a flood most datagrams die in the kernel: /metrics says how many."""
    udp = free_port(socket.SOCK_DGRAM)
    with running_server("--no-source", "--listen", f"udp://127.0.0.1:{udp}") as (base, _):
        sent = 4000
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for k in range(sent):  # bounded: a few seconds of loopback traffic at most
                msg = {"v": 1, "t": k / 30, "bodies": [{"id": "1", "joints": _joints(0.1)}]}
                s.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
        time.sleep(2.0)
        m = get_json(base + "/metrics")
    if m["udp_kernel_drops"] is None:
        pytest.skip("no /proc/net/udp here: the kernel's drops cannot be read")
    accounted = m["frames_in"] + m["drops_total"] + m["udp_kernel_drops"]
    print(f"UDP flood: {sent} sent, {m['frames_in']} taken, {m['drops_total']} dropped by "
          f"skelfix, {m['udp_kernel_drops']} by the kernel")  # fmt: skip
    assert accounted >= 0.99 * sent


def test_half_open_connections_cannot_starve_the_service() -> None:
    """Hundreds of connections that never finish a request: the cap closes the excess at once,
    the header timeout the rest, and /health answers again within that timeout."""
    with running_server("--simulate", "arm-raise", "--max-connections", "64", "--header-timeout",
                        "1", "--peer-rate", "10000") as (base, port):  # fmt: skip
        held = []
        try:
            for _ in range(150):  # bounded: a few hundred loopback sockets at most
                s = socket.create_connection(("127.0.0.1", port), timeout=5)
                s.sendall(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # never finished
                held.append(s)
            time.sleep(1.5)  # the header timeout frees the slots the half-open ones held
            mid = wait_for(lambda: get_json(base + "/health")["status"] == "ok")
            metrics = get_json(base + "/metrics")
        finally:
            for s in held:
                s.close()
    closed = metrics["connections"]
    print(
        f"150 half-open connections, cap 64: {closed['over_cap']} refused at once, "
        f"{closed['slow_header']} closed on the header timeout; /health then answered"
    )
    assert mid
    # Every one of them closed by the service, by one rule or the other (how many by which
    # depends on how fast this machine opened them against the 1 s timeout).
    assert closed["over_cap"] + closed["slow_header"] >= 150
    assert closed["over_cap"] >= 1
    assert closed["slow_header"] >= 1


def test_the_https_key_is_private_and_the_certificate_names_the_lan_address(
    tmp_path: Path,
) -> None:
    import stat

    pytest.importorskip("cryptography", reason="cryptography not installed")
    from skelfix.server.tls import _names, ensure_certificate

    cert, key, first = ensure_certificate(tmp_path, "127.0.0.1")
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    assert "10.1.2.3" not in _names(cert)
    _, _, again = ensure_certificate(tmp_path, "127.0.0.1")
    assert again == first  # kept while it names what is served
    cert, key, lan = ensure_certificate(tmp_path, "0.0.0.0", ["10.1.2.3"])
    assert lan != first
    assert {"localhost", "127.0.0.1", "10.1.2.3"} <= _names(cert)
    assert stat.S_IMODE(key.stat().st_mode) == 0o600


def _health(base: str) -> dict[str, object]:
    try:
        return dict(get_json(base + "/health"))
    except urllib.error.HTTPError as e:  # 503 carries the same JSON
        body = json.loads(e.read())
        e.close()
        return dict(body)


def test_health_says_degraded_while_frames_arrive_and_nothing_comes_out() -> None:
    """Bodies whose every joint is untracked: frames arrive, no finite joint comes out; after
    a second /health says ``degraded`` (HTTP 503) with the reason, and ``ok`` again once real
    joints flow."""
    udp = free_port(socket.SOCK_DGRAM)
    empty = [[None, None, None, 0]] * 25
    with (
        running_server("--no-source", "--listen", f"udp://127.0.0.1:{udp}") as (base, _),
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx,
    ):
        assert _health(base)["status"] == "ok"
        t = 0.0
        deadline = time.monotonic() + 20
        health: dict[str, object] = {}
        while time.monotonic() < deadline:
            msg = {"v": 1, "t": t, "bodies": [{"id": "a", "joints": empty}]}
            tx.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
            t += 1 / 30
            time.sleep(1 / 30)
            health = _health(base) if int(t * 30) % 10 == 0 else health
            if health.get("status") == "degraded":
                break
        assert health.get("status") == "degraded", health
        assert "no finite joint in the output" in str(health["reason"])
        for _ in range(60):
            msg = {"v": 1, "t": t, "bodies": [{"id": "a", "joints": _joints()}]}
            tx.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
            t += 1 / 30
            time.sleep(1 / 30)
        assert wait_for(lambda: _health(base)["status"] == "ok")


def test_bodies_of_a_sender_that_stops_are_forgotten_on_a_timer() -> None:
    """A burst of made-up ids, then silence: the bodies are let go without another frame
    (they were held until one arrived)."""
    udp = free_port(socket.SOCK_DGRAM)
    with (
        running_server("--no-source", "--listen", f"udp://127.0.0.1:{udp}") as (base, _),
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx,
    ):
        for k in range(30):
            bodies = [{"id": f"ghost{k}-{i}", "joints": _joints(0.3 * i)} for i in range(6)]
            tx.sendto(json.dumps({"v": 1, "t": k / 30, "bodies": bodies}).encode(),
                      ("127.0.0.1", udp))  # fmt: skip
            time.sleep(1 / 30)
        assert wait_for(lambda: get_json(base + "/metrics")["bodies_tracked"] > 0, timeout=5)
        assert wait_for(lambda: get_json(base + "/metrics")["bodies_tracked"] == 0, timeout=10)


def test_a_sender_not_named_cannot_move_the_shared_floor() -> None:
    """One datagram with ``"floor": [1, 0, 0, 1.5]`` from any UDP port rolled the room 90
    degrees for every viewer and VR output; a sender's floor and up are now taken only from
    hosts named with ``--floor-from``, the others refused and counted."""
    udp = free_port(socket.SOCK_DGRAM)
    joints = _joints()
    with (
        running_server(
            "--no-source", "--listen", f"udp://127.0.0.1:{udp}", "--floor-from", "10.9.9.9"
        ) as (base, _),  # fmt: skip
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx,
    ):
        before = get_json(base + "/config")["camera"]
        for k, floor in enumerate(([1, 0, 0, 1.5], [0, 1, 0, 1e300])):
            msg = {"v": 1, "t": k / 30, "floor": floor, "bodies": [{"id": "a", "joints": joints}]}
            tx.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
        assert wait_for(lambda: get_json(base + "/metrics")["floor_hints_refused"] >= 1)
        after = get_json(base + "/config")["camera"]
    assert after.get("source") != "the camera's own"
    assert after["tilt_deg"] == pytest.approx(before["tilt_deg"], abs=5.0)


def test_one_peer_reopening_connections_fast_is_refused_and_others_are_served() -> None:
    """One client opening 200 connections at once (half-open, never finished): beyond the
    per-peer rate they are closed as they arrive, and /health answers at once."""
    with running_server("--simulate", "arm-raise", "--peer-rate", "50") as (base, port):
        held = []
        try:
            for _ in range(200):
                s = socket.create_connection(("127.0.0.1", port), timeout=5)
                s.sendall(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\n")
                held.append(s)
            time.sleep(1.2)  # the window of the rate moves on
            health = get_json(base + "/health")
            metrics = get_json(base + "/metrics")
        finally:
            for s in held:
                s.close()
    assert health["status"] == "ok"
    assert metrics["connections"]["peer_rate"] >= 100


def test_a_flood_of_new_ids_holds_a_bounded_number_and_spares_a_real_bridge() -> None:
    """The last round's attack: 278 datagrams a second, each with 6 new ids, from one sender,
    while a bridge sends one person at 30 Hz from another. A source holds at most
    LivePipeline.max_bodies (the oldest let go and counted), so the bridge keeps its rate and
    /health answers (before: the bridge fell from 29.4 to 3.3 fps, /health took 528 ms, and
    7,446 bodies stayed held). The figures are printed for the note."""
    import threading

    from skelfix.pipeline.live import MAX_LIVE_BODIES

    udp = free_port(socket.SOCK_DGRAM)
    with (
        running_server("--no-source", "--listen", f"udp://127.0.0.1:{udp}") as (base, _),
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as flood,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as bridge,
    ):
        stop = threading.Event()

        def send_flood() -> None:
            k = 0
            while not stop.is_set():
                bodies = [{"id": f"ghost{k}-{i}", "joints": _joints(0.3 * i)} for i in range(6)]
                msg = {"v": 1, "t": k / 278, "bodies": bodies}
                flood.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
                k += 1
                time.sleep(1 / 278)

        thread = threading.Thread(target=send_flood, daemon=True)
        thread.start()
        held, health_ms = [], []
        try:
            start = time.monotonic()
            for k in range(6 * 30):  # six seconds of the bridge
                msg = {"v": 1, "t": k / 30, "bodies": [{"id": "person", "joints": _joints()}]}
                bridge.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
                if k % 30 == 29:
                    t0 = time.perf_counter()
                    metrics = get_json(base + "/metrics")
                    health_ms.append((time.perf_counter() - t0) * 1000)
                    held.append(metrics["bodies_tracked"])
                time.sleep(max(0.0, start + (k + 1) / 30 - time.monotonic()))
            metrics = get_json(base + "/metrics")
            port = bridge.getsockname()[1]
        finally:
            stop.set()
            thread.join()
    rate = metrics["sources"][f"udp 127.0.0.1:{port}"]["rate_hz"]
    print(f"bridge {rate:.1f} Hz, bodies held {held}, /metrics {max(health_ms):.0f} ms at most, "
          f"evicted {metrics['bodies_evicted']}")  # fmt: skip
    # The bridge's rate and /metrics' time are printed, not asserted (a shared machine's
    # figures); what is held is bounded whatever the machine.
    assert max(held) <= MAX_LIVE_BODIES + 1
    assert metrics["bodies_evicted"] > 500
    assert rate > 0


def test_a_method_is_tried_on_the_last_frames_before_it_takes_over() -> None:
    """A spec inside every range can still blank the output for this camera: here every joint
    comes inferred and skelfix:use_inferred=false would draw nothing. The switch is tried on
    the last frames, off the event loop, and refused with the reason; the method stays."""
    udp = free_port(socket.SOCK_DGRAM)
    flags = ("--no-source", "--listen", f"udp://127.0.0.1:{udp}", "--allow-method-specs")
    inferred = [[0.01 * j, 0.05 * j - 0.5, 2.0, 1] for j in range(25)]
    with (
        running_server(*flags) as (base, port),
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx,
    ):
        for k in range(60):
            msg = {"v": 1, "t": k / 30, "bodies": [{"id": "p", "joints": inferred}]}
            tx.sendto(json.dumps(msg).encode(), ("127.0.0.1", udp))
            time.sleep(1 / 60)
        assert wait_for(lambda: get_json(base + "/metrics")["frames_in"] >= 50)
        url, origin = f"ws://127.0.0.1:{port}/ws", f"http://127.0.0.1:{port}"
        errors = asyncio.run(_switch(url, origin, "skelfix:use_inferred=false"))
        kept = get_json(base + "/metrics")["method"]
        assert asyncio.run(_switch(url, origin, "paper")) == []  # a method that draws: taken
        assert wait_for(lambda: get_json(base + "/metrics")["method"] == "paper")
    assert errors
    assert "refused: it gave no finite joint in" in errors[0]
    assert kept == "skelfix"


def test_a_method_whose_trial_overruns_its_budget_is_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import skelfix.server.hub as hub_module
    from skelfix.errors import MethodError

    hub = Hub()
    pos = np.array(_joints(0.0), dtype=float)[:, :3]
    for k in range(60):
        hub.submit(k / 30, {"p": (pos, np.full(25, 2, dtype=np.int8))}, source="udp 10.0.0.9:5")
    monkeypatch.setattr(hub_module, "TRIAL_BUDGET_S", 1e-6)
    with pytest.raises(MethodError, match=r"refused: it took more than 1e-06 s over the last 60"):
        asyncio.run(hub.switch_method("paper"))
    assert hub.method == "skelfix"
    monkeypatch.setattr(hub_module, "TRIAL_BUDGET_S", 5.0)
    asyncio.run(hub.switch_method("paper"))
    assert hub.method == "paper"
