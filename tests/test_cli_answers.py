"""Every input answered, every message true: the command line tried as a new user would.

Each case: the arguments, the exit code, and the one line it must print (a regular
expression). Nothing here may end in a traceback.
"""

from __future__ import annotations

import importlib.util
import os
import re
import socket
import stat
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, HTTPServer
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.cli import main
from skelfix.model.recording import Body, Recording
from skelfix.synth.waving import waving

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu_mocap_bvh" / "02_01.bvh"


@pytest.fixture(scope="module")
def take(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("cli") / "take.csv"
    skelfix.write(waving(seconds=2.0, seed=1), p)
    return p


@pytest.fixture(scope="module")
def two_bodies(tmp_path_factory: pytest.TempPathFactory) -> Path:
    a, b = waving(seconds=2.0, seed=1), waving(seconds=2.0, seed=2)
    second = b.bodies[0]
    bodies = [a.bodies[0], Body("7", second.positions + [0.8, 0, 0], second.states, second.present)]
    p = tmp_path_factory.mktemp("cli") / "two.skeleton"
    skelfix.write(Recording(a.times, a.topology, bodies, dict(a.meta)), p)
    return p


def _one_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str]:
    code = main(argv)
    out = capsys.readouterr()
    text = (out.err or out.out).strip()
    assert "Traceback" not in out.err + out.out
    lines = [ln for ln in text.splitlines() if ln.strip()]
    return code, lines[-1] if lines else ""


CASES = [
    # (arguments, exit code, the line); {take} and {two} are filled in
    (["clean", "{take}", "-o", "{out}", "--method", "paper:noise=1"], 2,
     r"method paper: noise cannot be set from a spec"),
    (["clean", "{take}", "-o", "{out}", "--method", "skelfix:use_ik=maybe"], 2,
     r"use_ik takes true or false, got 'maybe'"),
    (["clean", "{take}", "-o", "{out}", "--method", "lerp:alpha=2"], 2,
     r"method lerp: alpha must be in \(0, 1\]"),
    (["clean", "{take}", "-o", "{out}", "--rate", "inf"], 2, r"a rate in Hz from 1 to 1000"),
    (["clean", "{take}", "-o", "{out}", "--rate", "100000"], 2, r"a rate in Hz from 1 to 1000"),
    (["clean", "{take}", "-o", "{out}", "--drop-after", "-1"], 2, r"a positive number of seconds"),
    (["clean", "{take}", "-o", "/nonexistent-folder/x.csv"], 2,
     r"cannot write /nonexistent-folder/x.csv: no such folder /nonexistent-folder"),
    (["serve", "--port", "99999"], 2, r"a port from 1 to 65535"),
    (["serve", "--room", "{take}"], 2, r"--room takes a .glb, .gltf or .ply model"),
    (["serve", "--replay", "{take}", "--simulate", "arm-raise"], 2,
     r"--simulate, --replay and --camera are each a source: give one"),
    (["serve", "--camera", "webcam:x"], 2, r"--camera webcam:N takes a device number, got"),
    (["serve", "--camera", "video:/nonexistent.avi"], 2, r"no such video file: /nonexistent.avi"),
    (["serve", "--camera", "usb"], 2, r"--camera takes webcam, webcam:N or video:FILE"),
    (["serve", "--camera", "webcam", "--fov", "5"], 2, r"a field of view in degrees from 20"),
    (["serve", "--camera", "webcam", "--tracked-visibility", "0.2"], 2,
     r"visibility thresholds need 0 <= inferred <= tracked <= 1"),
    (["capture", "video"], 2, r"capture video needs the video FILE"),
    (["capture", "webcam", "--device", "57", "--seconds", "1"], 2,
     r"no camera at device 57"),
    (["send", "--to", "udp://127.0.0.1:9"], 2, r"send needs a recording FILE, or --from"),
    (["clean", "{take}", "-o", "{out}", "--jobs", "2"], 2,
     r"--jobs, --dask and --report are for a folder or a glob of files"),
    (["clean", "/nonexistent-dir/*.skeleton", "-o", "{out}"], 2,
     r"no recordings in /nonexistent-dir/\*.skeleton"),
    (["serve", "--nats", "http://x:4222"], 2, r"--nats takes nats://HOST:PORT"),
    (["serve", "--nats", "nats://127.0.0.1:4222", "--room-name", "a.b"], 2,
     r"--room-name takes letters, digits"),
    (["relay", "--nats", "nats://127.0.0.1:4222", "--rooms", "ab"], 2,
     r"--rooms takes '\*' \(every room\)"),
    (["serve", "--nats-record"], 2, r"--nats-record records the room published with --nats"),
    (["serve", "--nats", "nats://127.0.0.1:4222", "--nats-keep", "0h"], 2,
     r"a duration such as 90s, 30m, 24h or 7d, got '0h'"),
    (["serve", "--nats", "nats://127.0.0.1:4222", "--nats-max-mb", "1.5"], 2,
     r"a whole number of MB from 1"),
    (["relay", "--nats", "nats://127.0.0.1:4222", "--replay", "yesterday"], 2,
     r"'start', a time ago \(10m, 2h\) or an ISO-8601 time"),
    (["relay", "--nats", "nats://127.0.0.1:4222", "--rooms", "*", "--replay"], 2,
     r"--replay plays one room's recording: give --room NAME"),
    (["send", "--from", "kinect2", "--to", "udp://127.0.0.1:9"], 2,
     r"the Kinect v2 bridge runs on Windows with the Kinect SDK 2.0"),
    (["send", "--from", "azure", "--to", "udp://127.0.0.1:9"], 2,
     r"the Azure Kinect bridge needs the Azure Kinect Sensor and Body Tracking SDKs"),
    (["serve", "--vr-rate", "0"], 2, r"a rate in Hz from 1 to 1000"),
    (["stream", "{take}", "--vmc", "udp://nohost.invalid:39539"], 2,
     r"cannot resolve host 'nohost.invalid'"),
    (["stream", "{take}", "--vrchat", "udp://127.0.0.1:9", "--user-height", "0"], 2,
     r"a height in metres from 0.5 to 2.5"),
    (["send", "{take}", "--to", "udp://127.0.0.1:9", "--speed", "-1"], 2, r"a speed >= 0"),
    (["bench", "--data", "/nonexistent"], 2, r"--data /nonexistent: no such folder"),
    (["calibrate", "--data", "/nonexistent"], 2, r"--data /nonexistent: no such folder"),
    (["figure", "{take}", "-o", "{png}", "--joint", "HandRight"], 2,
     r"--joint draws a joint's path in figure 3: give --overlap K too"),
    (["convert", "{two}", "{bvh}"], 2, r"bvh holds one body .* choose one \(ids: .*\) \(--body\)"),
    (["convert", "{two}", "{bvh}", "--body", "7"], 0, r"wrote .*\(bvh, \d+ frames, 1 body\)"),
    (["info", "{noext}"], 2, r"name it, one of .* \(--from; info: --format\)"),
    (["send", "{take}", "--to", "udp://127.0.0.1:{closed}", "--speed", "0"], 0,
     r"sent \d+ frames .*UDP cannot confirm that anything received them"),
    (["clean", "{take}", "-o", "{out}", "--method", "skelfix:length_prior=1,length_prior=0"], 2,
     r"method skelfix: length_prior is given twice in 'skelfix:length_prior=1,length_prior=0'"),
    (["clean", "{take}", "-o", "{out}", "--method", "skelfix:=1"], 2,
     r"method skelfix: a value without a setting's name: '=1'"),
    (["clean", "{take}", "-o", "{out}", "--method", "skelfix:noise_tracked=0.01,,"], 2,
     r"method skelfix: an empty setting in"),
    (["convert", "{one}", "{out}"], 0, r"wrote .*\(skelfix-csv, 1 frame, 1 body\)"),
    # capture's output checked before a frame is read (and before its extra is asked for)
    (["capture", "video", "{take}", "-o", "{take}"], 2, r"the output .* is the input"),
    (["capture", "video", "{take}", "-o", "{noext}.xyz"], 2, r"no writer for extension '.xyz'"),
]  # fmt: skip


def _closed_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize(("argv", "code", "line"), CASES, ids=[" ".join(c[0]) for c in CASES])
def test_answers(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    take: Path,
    two_bodies: Path,
    argv: list[str],
    code: int,
    line: str,
) -> None:
    noext = tmp_path / "mystery"
    noext.write_text("hello\n")
    one = tmp_path / "one.skeleton"
    skelfix.write(skelfix.read(take).take(slice(0, 1)), one)
    fill = {"take": str(take), "two": str(two_bodies), "out": str(tmp_path / "o.csv"),
            "png": str(tmp_path / "f.png"), "bvh": str(tmp_path / "o.bvh"),
            "noext": str(noext), "closed": str(_closed_udp_port()), "one": str(one)}  # fmt: skip
    args = [a.format(**fill) for a in argv]
    got_code, got_line = _one_line(capsys, args)
    assert got_code == code, got_line
    assert pytest.importorskip("re").search(line, got_line), got_line


@pytest.mark.parametrize(
    ("argv", "module", "extra"),
    [
        (["serve"], "aiohttp", "server"),
        (["demo"], "aiohttp", "server"),
        (["stream", "{take}", "--vmc", "udp://127.0.0.1:9"], "pythonosc", "vr"),
        (["figure", "{take}", "-o", "{png}"], "matplotlib", "figures"),
    ],
)
def test_a_missing_extra_is_named(
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    take: Path,
    argv: list[str],
    module: str,
    extra: str,
) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == module else real(name, *a)
    )
    args = [a.format(take=take, png=tmp_path / "f.png") for a in argv]
    code, line = _one_line(capsys, args)
    assert code == 2
    assert f"pip install 'skelfix[{extra}]'" in line


@pytest.fixture
def silent_tcp() -> Iterator[int]:
    """A TCP port that accepts connections and never answers."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held: list[socket.socket] = []
    stop = threading.Event()

    def accept() -> None:
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(srv.accept()[0])
            except (TimeoutError, OSError):
                continue

    t = threading.Thread(target=accept, daemon=True)
    t.start()
    yield int(srv.getsockname()[1])
    stop.set()
    t.join(2)
    for c in held:
        c.close()
    srv.close()


def test_send_to_a_websocket_that_never_answers_gives_up(
    capsys: pytest.CaptureFixture[str], take: Path, silent_tcp: int
) -> None:
    code, line = _one_line(
        capsys, ["send", str(take), "--to", f"ws://127.0.0.1:{silent_tcp}/ingest"]
    )
    assert code == 2
    assert "no WebSocket handshake within 5 s" in line


def test_send_to_a_plain_http_server_is_one_line(
    capsys: pytest.CaptureFixture[str], take: Path
) -> None:
    class Plain(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(200)
            self.end_headers()
            self.wfile.write(b"hello")

        def log_message(self, *args: object) -> None:
            pass

    srv = HTTPServer(("127.0.0.1", 0), Plain)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    try:
        port = srv.server_address[1]
        code, line = _one_line(capsys, ["send", str(take), "--to", f"ws://127.0.0.1:{port}/ingest"])
    finally:
        srv.shutdown()
        srv.server_close()
    assert code == 2
    assert "not a skelfix ingest WebSocket (HTTP 200" in line


def test_port_in_use_is_one_line_and_says_nothing_of_serving(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        code = main(["serve", "--port", str(port), "--no-source"])
        out = capsys.readouterr()
    assert code == 2
    assert "serving" not in out.err + out.out
    assert f"cannot listen on 127.0.0.1:{port}" in out.err.strip().splitlines()[-1]


def test_help_is_true(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # as argparse wraps it
    assert "clean a recording (default method: skelfix-offline, which sees the whole take)" in text
    for command in ("serve", "bench", "calibrate"):
        assert main([command, "--help"]) == 0
        assert len(capsys.readouterr().out.split("\n\n")[1]) > 40, command  # a description


def test_recordings_are_ordinary_files(tmp_path: Path, take: Path) -> None:
    old = os.umask(0o022)
    try:
        out = tmp_path / "x.csv"
        assert main(["convert", str(take), str(out)]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o644


@pytest.mark.skipif(not REAL.is_file(), reason="shared CMU BVH not present")
def test_a_bvh_converted_to_csv_reads_back(tmp_path: Path) -> None:
    out = tmp_path / "m.csv"
    assert main(["convert", str(REAL), str(out)]) == 0
    assert skelfix.read(out).topology.name == "kinect_v2"


def test_info_names_dropped_frames(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rec = waving(seconds=2.0, seed=1)
    keep = np.ones(rec.n_frames, dtype=bool)
    keep[[10, 11, 30]] = False
    p = tmp_path / "gaps.csv"
    skelfix.write(rec.take(np.flatnonzero(keep)), p)
    code, _ = _one_line(capsys, ["info", str(p)])
    assert code == 0
    assert main(["info", str(p)]) == 0
    assert "3 dropped frames (gaps up to 100 ms)" in capsys.readouterr().out


def test_a_marker_set_is_refused_by_skelfix_with_the_methods_that_take_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A recording without bones (the UI-PRMD Vicon markers) cannot be cleaned by ``skelfix``:
    the one line says so and names per-point methods, and the first of them does clean it."""
    from skelfix.model.skeleton import VICON_PLUGIN_GAIT_39

    markers = VICON_PLUGIN_GAIT_39

    rng = np.random.default_rng(3)
    n, j = 60, markers.n_joints
    pos = rng.normal(size=(1, j, 3)) * 0.3 + [0, 1, 2.5] + rng.normal(size=(n, j, 3)) * 0.002
    states = np.full((n, j), 2, dtype=np.int8)
    rec = Recording(np.arange(n) / 100.0, markers, [Body("0", pos, states, np.ones(n, bool))])
    src = tmp_path / "markers.csv"
    skelfix.write(rec, src)
    argv = ["clean", str(src), "-o", str(tmp_path / "out.csv"), "--topology", markers.name]
    code, line = _one_line(capsys, argv)
    assert code == 2
    assert "needs a skeleton with bones" in line
    assert "the paper-kalman or one-euro method" in line
    assert line.endswith("(--method)")
    code, _ = _one_line(capsys, [*argv, "--method", "paper-kalman"])
    assert code == 0
    out = skelfix.read(tmp_path / "out.csv")
    assert out.n_frames == n
    assert np.isfinite(out.bodies[0].positions).all()


def _digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["clean", "{x}", "-o", "{x}"], r"the output .*x\.csv is the input: it would be replaced"),
        (["convert", "{x}", "{x}"], r"the output .*x\.csv is the input: it would be replaced"),
        (["clean", "{d}", "-o", "{d}"], r"the output folder .* is inside the input"),
        (["clean", "{d}", "-o", "{d}/out"], r"the output folder .*out is inside the input"),
        (["clean", "{d}", "-o", "{o}", "--report", "{tmp}/nosuch/r.json"],
         r"cannot write .*r\.json: no such folder .*nosuch \(--report\)"),
        (["clean", "{d}", "-o", "{mine}"],
         r"mine.*a\.csv exists and no earlier clean of .* made it"),
    ],
)  # fmt: skip
def test_no_command_writes_over_its_input_or_a_file_it_did_not_make(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: list[str], line: str
) -> None:
    """Each is refused in one line before any work, and every file is as it was."""
    x = tmp_path / "x.csv"
    skelfix.write(waving(seconds=1.0, seed=3), x)
    d = tmp_path / "d"
    d.mkdir()
    skelfix.write(waving(seconds=1.0, seed=4), d / "a.csv")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "a.csv").write_text("a file of the user's, not skelfix's\n")
    files = [x, d / "a.csv", mine / "a.csv"]
    before = [_digest(f) for f in files]
    fill = {"x": str(x), "d": str(d), "o": str(tmp_path / "o"), "tmp": str(tmp_path),
            "mine": str(mine)}  # fmt: skip
    code, got = _one_line(capsys, [a.format(**fill) for a in argv])
    assert code == 2
    assert __import__("re").search(line, got), got
    assert [_digest(f) for f in files] == before
    assert not (tmp_path / "o").exists()
    assert not (d / "out").exists()


def test_folder_mode_takes_the_single_files_options_and_absolute_paths(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--from, --partial and --topology reach every file of a folder (a truncated file is kept
    with --partial, refused without), and the tasks name absolute paths (for Dask workers)."""
    from skelfix.dataset.batch import plan

    d = tmp_path / "in"
    d.mkdir()
    skelfix.write(waving(seconds=1.0, seed=5), d / "a.csv")
    text = (d / "a.csv").read_text().splitlines(keepends=True)
    (d / "cut.csv").write_text("".join(text[: len(text) // 2]) + text[len(text) // 2][:7])
    monkeypatch.chdir(tmp_path)
    code, got = _one_line(capsys, ["clean", "in", "-o", "out", "--from", "skelfix-csv"])
    assert code == 1
    assert "cut.csv" in got
    assert "failed" in got
    code, got = _one_line(capsys, ["clean", "in", "-o", "out2", "--from", "skelfix-csv",
                                   "--partial"])  # fmt: skip
    assert code == 0, got
    assert (tmp_path / "out2" / "cut.csv").is_file()
    tasks = plan("in", Path("out3"), "skelfix", fmt="skelfix-csv", partial=True)
    assert all(Path(t.src).is_absolute() and Path(t.dst).is_absolute() for t in tasks)
    assert {t.fmt for t in tasks} == {"skelfix-csv"}
    assert all(t.partial for t in tasks)


@pytest.mark.parametrize(
    ("blocked", "argv", "extra"),
    [
        ("aiohttp", ["serve"], "server"),
        ("aiohttp", ["demo"], "server"),
        ("aiohttp", ["relay", "--nats", "nats://127.0.0.1:4222"], "server"),
        ("pythonosc", ["stream", "{take}", "--vmc", "udp://127.0.0.1:9"], "vr"),
        ("matplotlib", ["figure", "{take}", "-o", "{png}"], "figures"),
    ],
)
def test_a_missing_extra_is_named_in_one_line(
    tmp_path: Path, take: Path, blocked: str, argv: list[str], extra: str
) -> None:
    """In a fresh process where the optional package cannot be imported (its entry in
    sys.modules is None, as Python's import system reads it), each command names the extra to
    install, with no traceback."""
    import subprocess
    import sys

    args = [a.format(take=take, png=tmp_path / "f.png") for a in argv]
    code = (f"import sys; sys.modules[{blocked!r}] = None\n"
            f"from skelfix.cli import main; sys.exit(main({args!r}))")  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert f"pip install 'skelfix[{extra}]'" in r.stderr.strip().splitlines()[-1]


def test_max_connections_of_zero_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    code, line = _one_line(capsys, ["serve", "--max-connections", "0"])
    assert code == 2
    assert "--max-connections takes a number >= 1, got 0" in line


def test_a_vr_target_of_port_zero_is_refused(
    capsys: pytest.CaptureFixture[str], take: Path
) -> None:
    code, line = _one_line(capsys, ["stream", str(take), "--vmc", "udp://127.0.0.1:0"])
    assert code == 2
    assert "a port from 1 to 65535" in line
    assert line.endswith("(--vmc)")


def _deep_bvh(depth: int) -> str:
    text = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n"
    for k in range(depth):
        text += f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
    text += "End Site\n{\nOFFSET 0 1 0\n}\n" + "}\n" * depth + "}\nMOTION\nFrames: 1\n"
    return text + "Frame Time: 0.033\n" + " ".join(["0"] * (3 + 3 * depth)) + "\n"


def test_hostile_files_get_one_line_not_a_traceback(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, take: Path
) -> None:
    """The exact inputs of the last round's tracebacks, each with the one line it now gets."""
    lines = take.read_text().splitlines()
    neg = tmp_path / "neg.csv"
    neg.write_text("\n".join([lines[0], "-1" + lines[1][1:], *lines[2:]]) + "\n")
    ut = tmp_path / "joints_s01_e01.txt"
    ut.write_text("-100000000000000000000 " + " ".join(["0.5"] * 60) + "\n")
    kin = tmp_path / "big.csv"
    kin.write_text("9" * 23 + "," + ",".join(["0.1,0.2,2.0,2"] * 25) + "\n")
    cases = [
        (["info", str(neg)], r"neg\.csv:2: a frame number is 0 or more"),
        (["info", str(ut), "--format", "utkinect"], r"image index out of range"),
        (["info", str(kin), "--format", "kinect-csv"], r"big\.csv:1: timestamp out of range"),
    ]
    for argv, line in cases:
        code, got = _one_line(capsys, argv)
        assert code == 2, got
        assert __import__("re").search(line, got), got


def test_a_bvh_nested_3000_joints_deep_is_read(tmp_path: Path) -> None:
    """Parsed with a stack of its own, not Python's (a RecursionError before)."""
    deep = tmp_path / "deep.bvh"
    deep.write_text(_deep_bvh(3000))
    rec = skelfix.read(deep)
    assert rec.topology.n_joints == 3002  # the root, 3000 joints and the End Site
    assert rec.n_frames == 1


def test_info_reads_the_npz_skelfix_writes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    p = tmp_path / "take.npz"
    skelfix.write(waving(seconds=1.0, seed=2), p)
    assert main(["info", str(p)]) == 0
    assert "format      npz" in capsys.readouterr().out


def test_figure_writes_where_it_says(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, take: Path
) -> None:
    pytest.importorskip("matplotlib")
    folder = tmp_path / "figs"
    folder.mkdir()
    code, line = _one_line(capsys, ["figure", str(take), "-o", str(folder)])
    assert code == 2
    assert "is a folder: give the figure's file name" in line
    code, line = _one_line(capsys, ["figure", str(take), "-o", str(tmp_path / "fig")])
    assert code == 0
    assert line == f"wrote {tmp_path / 'fig.png'}"
    assert (tmp_path / "fig.png").is_file()


def test_serve_record_never_replaces_an_earlier_recording(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """serve --record opened both CSVs for writing and truncated yesterday's take."""
    earlier = tmp_path / "take.raw.csv"
    earlier.write_text("yesterday's take\n")
    code, line = _one_line(capsys, ["serve", "--record", str(tmp_path / "take")])
    assert code == 2
    assert "take.raw.csv exists: --record would replace it" in line
    assert line.endswith("(--record)")
    assert earlier.read_text() == "yesterday's take\n"


def test_convert_says_the_frames_the_file_holds(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A body present in a quarter of a take, kept with --body and written as BVH: the line
    gives the frames of the file (its 'Frames:' line), not the take's (343 against 86 before)."""
    rec = waving(seconds=4.0, seed=2)
    other = rec.bodies[0].take(slice(None))
    other.id = "guest"
    other.present[rec.n_frames // 4 :] = False
    other.positions[rec.n_frames // 4 :] = np.nan
    rec.bodies.append(other)
    src = tmp_path / "two.csv"
    skelfix.write(rec, src)
    out = tmp_path / "guest.bvh"
    assert main(["convert", str(src), str(out), "--body", "guest"]) == 0
    said = capsys.readouterr().out
    frames = int(re.search(r"Frames:\s*(\d+)", out.read_text()).group(1))  # type: ignore[union-attr]
    assert frames == rec.n_frames // 4
    assert f"(bvh, {frames} frames, 1 body" in said


def test_calibrate_without_real_files_says_so(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["calibrate", "--data", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    assert f"no real Kinect v2 recordings under {tmp_path}" in err
    assert "simulated" in out


def test_the_first_run_says_it_is_compiling(tmp_path: Path, take: Path) -> None:
    """A first run (numba's cache empty: here a cache folder of its own) says in one line that
    it compiles, before the work; a run that loads the cache says nothing of it."""
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("SKELFIX_NO_JIT", None)
    said = []
    for k in range(2):
        out = tmp_path / f"out{k}.csv"
        cmd = [sys.executable, "-m", "skelfix", "clean", str(take), "-o", str(out), "--method",
               "lerp"]  # fmt: skip
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        said.append(done.stderr)
    line = "skelfix: compiling the kernels, first run only"
    assert said[0].startswith(line), said[0]
    assert "compiling" not in said[1], said[1]
