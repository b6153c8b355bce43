"""The ``skelfix`` command line.

Every command exits 0 on success, 2 with a one-line ``skelfix: error: ...`` message on bad input
or usage (never a traceback), and 130 when interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .bench.cases import cmu_ground_truth
from .errors import SkelfixError
from .formats import FORMATS, ReadOptions, detect_format, read, write
from .formats._text import read_text
from .formats.kinect_v1 import read_utkinect_labels
from .mapping import to_kinect_v2
from .methods import METHODS, parse_method
from .metrics import bone_length_cv, state_shares
from .performer import MOTIONS, TUNING_MOTIONS, Proportions, perform
from .pipeline import clean
from .recording import Recording
from .simulator import CAMERAS, Camera, observe
from .skeleton import KINECT_V2, topology_by_name
from .synthetic import waving

__all__ = ["info_dict", "main"]

log = logging.getLogger("skelfix")
_DEFAULT_DATA = Path("..") / "shared" / "data"


def _read_options(args: argparse.Namespace) -> ReadOptions:
    topo = topology_by_name(args.topology) if getattr(args, "topology", None) else None
    return ReadOptions(bvh_unit_m=getattr(args, "bvh_unit", None), topology=topo)


def info_dict(rec: Recording) -> dict[str, Any]:
    """The figures ``skelfix info`` prints, as plain JSON-able values (percentages in %)."""
    shares = state_shares(rec)
    cvs = bone_length_cv(rec)
    bodies = []
    for b in rec.bodies:
        span = b.span
        bodies.append(
            {
                "id": b.id,
                "first_frame": span[0] if span else None,
                "last_frame": span[1] if span else None,
                "frames": int(b.present.sum()),
            }
        )
    cv_block: dict[str, Any] = {
        "bones": len(cvs),
        "median_pct": None,
        "worst_pct": None,
        "worst_bone": None,
        "worst_body": None,
    }
    if cvs:
        values = np.array([c.cv for c in cvs])
        worst = cvs[int(np.argmax(values))]
        cv_block.update(
            median_pct=float(np.median(values)) * 100,
            worst_pct=worst.cv * 100,
            worst_bone=worst.bone,
            worst_body=worst.body,
        )
    rate = rec.frame_rate
    out: dict[str, Any] = {
        "file": rec.meta.get("source"),
        "format": rec.meta.get("format"),
        "topology": rec.topology.name,
        "joints": rec.topology.n_joints,
        "has_bones": rec.topology.has_bones,
        "frames": rec.n_frames,
        "duration_s": rec.duration,
        "frame_rate_hz": rate,
        "bodies": bodies,
        "has_states": bool(rec.meta.get("has_states", True)),
        "states_pct": {k: v * 100 for k, v in shares.items()},
        "bone_length_cv": cv_block,
    }
    if "truncated_at_frame" in rec.meta:
        out["truncated_at_frame"] = rec.meta["truncated_at_frame"]
    return out


def _fmt_pct(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2f} %"


def _print_info(d: dict[str, Any]) -> None:
    rate = d["frame_rate_hz"]
    print(f"file        {d['file']}")
    print(f"format      {d['format']}")
    print(f"topology    {d['topology']} ({d['joints']} joints)")
    print(f"frames      {d['frames']}")
    print(f"duration    {d['duration_s']:.3f} s")
    print(f"frame rate  {'n/a' if rate is None else f'{rate:.2f} Hz'}")
    ids = ", ".join(f"{b['id']} (frames {b['first_frame']}-{b['last_frame']})" for b in d["bodies"])
    print(f"bodies      {len(d['bodies'])}: {ids or 'none'}")
    s = d["states_pct"]
    note = "" if d["has_states"] else "  (no states in the file: present joints count as tracked)"
    print(
        f"states      tracked {s['tracked']:.2f} %, inferred {s['inferred']:.2f} %, "
        f"not tracked {s['not_tracked']:.2f} %{note}"
    )
    cv = d["bone_length_cv"]
    if not d["has_bones"]:
        print("bone CV     n/a (a marker set: no bones)")
    elif cv["bones"]:
        print(
            f"bone CV     median {_fmt_pct(cv['median_pct'])}, worst {_fmt_pct(cv['worst_pct'])} "
            f"({cv['worst_bone']}, body {cv['worst_body']}) over {cv['bones']} tracked bones"
        )
    else:
        print("bone CV     n/a (no bone tracked at both ends in enough frames)")
    if "truncated_at_frame" in d:
        print(f"truncated   at frame {d['truncated_at_frame']} (kept what was read)")


def _cmd_info(args: argparse.Namespace) -> int:
    path = Path(args.file)
    fmt = args.format
    if fmt is None:
        fmt = detect_format(path, read_text(path))
    if fmt == "utkinect-labels":
        labels = read_utkinect_labels(path, read_text(path))
        d: dict[str, Any] = {
            "file": str(path),
            "format": fmt,
            "sequences": len(labels),
            "actions": sorted({a for seq in labels.values() for a, _, _ in seq}),
        }
        if args.json:
            print(json.dumps(d, indent=2))
        else:
            print(f"file        {path}\nformat      {fmt} (action labels, no skeletons)")
            print(f"sequences   {d['sequences']}\nactions     {', '.join(d['actions'])}")
        return 0
    rec = read(path, fmt, partial=args.partial, options=_read_options(args))
    info = info_dict(rec)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print_info(info)
    return 0


def _cmd_convert(args: argparse.Namespace) -> int:
    rec = read(args.input, args.from_, partial=args.partial, options=_read_options(args))
    if args.body is not None:
        b = rec.body(args.body)
        rec = Recording(times=rec.times, topology=rec.topology, bodies=[b], meta=rec.meta)
    wants_v2 = args.to in ("kinect-csv", "ntu", "bvh") or Path(args.output).suffix.lower() in (
        ".skeleton",
        ".bvh",
    )
    if (wants_v2 or args.kinect_v2) and rec.topology is not KINECT_V2:
        rec = to_kinect_v2(rec)
    fmt = write(rec, args.output, args.to)
    print(f"wrote {args.output} ({fmt}, {rec.n_frames} frames, {len(rec.bodies)} bodies)")
    return 0


def _cmd_clean(args: argparse.Namespace) -> int:
    rec = read(args.input, args.from_, partial=args.partial, options=_read_options(args))
    out = clean(rec, args.method, rate_hz=args.rate, drop_after_s=args.drop_after)
    fmt = write(out, args.output, args.to)
    rate = f", {args.rate:g} Hz" if args.rate else ""
    print(f"wrote {args.output} ({fmt}, {args.method}{rate}, {out.n_frames} frames)")
    return 0


def _cmd_methods(args: argparse.Namespace) -> int:
    for name, spec in METHODS.items():
        print(f"{name:<18} {spec.summary}")
        for cls in spec.params:
            for f in dataclasses.fields(cls):
                default = f.default if f.default is not dataclasses.MISSING else "?"
                print(f"{'':<20}{f.name} = {default}")
        if spec.presets:
            print(f"{'':<20}presets: {', '.join(spec.presets)}")
    print("\nchoose with NAME, NAME:PRESET or NAME:key=value,key=value")
    return 0


def _cmd_figure(args: argparse.Namespace) -> int:
    from .figures import correction_figure, overlap_figure

    rec = read(args.input, args.from_, options=_read_options(args))
    out = Path(args.output)
    if args.overlap:
        overlap_figure(
            rec,
            args.frame,
            args.overlap,
            out,
            method=args.method or "paper",
            rate_hz=args.rate,
            joint=args.joint,
            body_id=args.body,
        )
    else:
        correction_figure(
            rec, args.frame, out, method=args.method or "paper-correction", body_id=args.body
        )
    print(f"wrote {out}")
    return 0


def _camera(text: str) -> Camera:
    if text in CAMERAS:
        return CAMERAS[text]
    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError:
        parts = []
    if not 2 <= len(parts) <= 4:
        raise ValueError(
            f"--camera takes a name ({', '.join(CAMERAS)}) or DISTANCE,HEIGHT[,OFFSET[,YAW_DEG]]"
            f" in metres, got {text!r}"
        )
    return Camera(*parts)


def _cmd_simulate(args: argparse.Namespace) -> int:
    if args.list:
        for name in MOTIONS:
            print(name)
        return 0
    if not args.source or not args.output:
        raise ValueError("simulate needs a MOTION (or BVH file) and -o OUT; --list shows motions")
    if args.source in MOTIONS or args.source in TUNING_MOTIONS:
        gt = perform(
            args.source,
            seconds=args.seconds,
            seed=args.seed,
            proportions=Proportions(height_m=args.height),
        )
    elif Path(args.source).is_file():
        gt = cmu_ground_truth(Path(args.source))
    else:
        raise ValueError(f"{args.source}: neither a motion ({', '.join(MOTIONS)}) nor a BVH file")
    obs, truth = observe(gt, camera=_camera(args.camera), seed=args.seed)
    out = Path(args.output)
    truth_path = out.with_name(f"{out.stem}.truth{out.suffix}")
    fmt = write(obs, out, args.to)
    write(truth, truth_path, args.to)
    print(f"wrote {out} ({fmt}, {obs.n_frames} frames) and its ground truth {truth_path}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench.run import DEFAULT_METHODS, run_bench

    methods = args.methods or list(DEFAULT_METHODS)
    for m in methods:
        parse_method(m)
    run_bench(
        Path(args.out),
        data_dir=Path(args.data) if args.data else None,
        methods=methods,
        quick=args.quick,
    )
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from .bench.cases import real_recordings, sim_cases
    from .calibration import calibration_table

    data = Path(args.data)
    real = real_recordings(data if data.is_dir() else None)
    sims = [(c.name, c.observation) for c in sim_cases(None, quick=False) if c.name.endswith("/s0")]
    print(calibration_table(real, sims))
    return 0


def _udp_address(text: str | None) -> tuple[str, int] | None:
    if text is None:
        return None
    from urllib.parse import urlparse

    u = urlparse(text)
    if u.scheme != "udp" or not u.hostname or not u.port:
        raise ValueError(f"--listen takes udp://HOST:PORT, got {text!r}")
    return u.hostname, u.port


def _serve_options(args: argparse.Namespace, simulate_default: str | None) -> Any:
    from .server.app import ServeOptions

    source = (
        args.simulate
        if args.simulate
        else (None if args.replay or args.no_source else simulate_default)
    )
    if source is not None and source not in MOTIONS:
        raise ValueError(f"--simulate takes one of {', '.join(MOTIONS)}, got {source!r}")
    parse_method(args.method)
    for path in (args.replay, args.room):
        if path is not None and not Path(path).is_file():
            raise ValueError(f"no such file: {path}")
    return ServeOptions(
        host=args.host, port=args.port, simulate=source,
        replay=Path(args.replay) if args.replay else None, loop=args.loop,
        listen_udp=_udp_address(args.listen), method=args.method,
        room=Path(args.room) if args.room else None, https=args.https,
        record=Path(args.record) if args.record else None, seed=args.seed,
        sinks=_vr_sinks(args),
    )  # fmt: skip


def _cmd_serve(args: argparse.Namespace) -> int:
    from .server.app import serve

    serve(_serve_options(args, "walk-circle"))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    import os
    import threading
    import webbrowser

    from .server.app import serve

    opts = _serve_options(args, "walk-circle")
    url = f"{'https' if opts.https else 'http'}://{opts.host}:{opts.port}/"
    if (
        os.environ.get("DISPLAY")
        or os.environ.get("WAYLAND_DISPLAY")
        or sys.platform in ("darwin", "win32")
    ):
        threading.Timer(1.0, webbrowser.open, [url]).start()
    else:
        print(
            f"no display here: open {url} in a browser (on this machine, or through a port forward)"
        )
    serve(opts)
    return 0


def _cmd_send(args: argparse.Namespace) -> int:
    from .server.send import send

    n = send(Path(args.file), args.to, speed=args.speed, loop=args.loop)
    print(f"sent {n} frames to {args.to}")
    return 0


def _add_serve_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default: local)")
    p.add_argument("--port", type=int, default=8765)
    p.add_argument(
        "--simulate",
        default=None,
        metavar="MOTION",
        help=f"built-in performer seen by a simulated Kinect ({', '.join(MOTIONS)})",
    )
    p.add_argument("--replay", default=None, metavar="FILE", help="replay a recording")
    p.add_argument("--loop", action="store_true", help="replay forever")
    p.add_argument("--listen", default=None, metavar="udp://HOST:PORT", help="UDP ingest")
    p.add_argument("--no-source", action="store_true", help="ingest only (no built-in source)")
    p.add_argument("--method", default="skelfix", help="clean-up method (see 'skelfix methods')")
    p.add_argument("--room", default=None, metavar="FILE", help="room model: .glb/.gltf/.ply")
    p.add_argument("--https", action="store_true", help="HTTPS with a self-signed certificate")
    p.add_argument(
        "--record",
        default=None,
        metavar="FILE",
        help="write FILE.raw.csv and FILE.clean.csv as frames pass",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated take")
    _add_vr_args(p)


def _vr_sinks(args: argparse.Namespace) -> list[Any]:
    from .sinks.vr import TRACKERS, VmcSender, VmtSender, VrchatSender, udp_target

    sinks: list[Any] = []
    if args.vmc:
        sinks.append(VmcSender(udp_target(args.vmc, 39539)))
    if args.vrchat:
        trackers = args.trackers.split(",") if args.trackers else list(TRACKERS)
        sinks.append(
            VrchatSender(
                udp_target(args.vrchat, 9000),
                trackers,
                user_height_m=args.user_height,
            )
        )
    if args.vmt:
        sinks.append(VmtSender(udp_target(args.vmt, 39570)))
    return sinks


def _cmd_stream(args: argparse.Namespace) -> int:
    from .sinks.stream import stream

    sinks = _vr_sinks(args)
    if not sinks:
        raise ValueError("stream needs at least one of --vmc, --vrchat, --vmt")
    n = stream(
        Path(args.file),
        sinks,
        method=args.method,
        rate_hz=args.rate,
        speed=args.speed,
        loop=args.loop,
    )
    largest = max(s.udp.largest for s in sinks)
    print(f"streamed {n} frames; largest datagram {largest} bytes")
    return 0


def _add_vr_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vmc",
        default=None,
        metavar="udp://HOST:39539",
        help="send VMC protocol (EVMC4U in Unity, VMC4B in Blender)",
    )
    p.add_argument("--vrchat", default=None, metavar="udp://HOST:9000", help="VRChat OSC trackers")
    p.add_argument(
        "--trackers", default=None, help="VRChat trackers, comma-separated (default: all eight)"
    )
    p.add_argument(
        "--user-height",
        type=float,
        default=None,
        metavar="M",
        help="your real height, to scale VRChat trackers",
    )
    p.add_argument(
        "--vmt",
        default=None,
        metavar="udp://HOST:39570",
        help="Virtual Motion Tracker (SteamVR trackers)",
    )


def _cmd_example(args: argparse.Namespace) -> int:
    rec = waving(seconds=args.seconds, seed=args.seed)
    fmt = write(rec, args.output, args.to)
    print(f"wrote {args.output} ({fmt}, {rec.n_frames} frames)")
    return 0


def _add_read_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--partial",
        action="store_true",
        help="on a truncated file keep the frames read before the break",
    )
    p.add_argument(
        "--bvh-unit",
        type=float,
        default=None,
        metavar="M",
        help="metres per BVH unit (default: CMU ASF unit, 0.05644)",
    )
    p.add_argument("--topology", default=None, help="topology of a skelfix CSV when ambiguous")


def build_parser() -> argparse.ArgumentParser:
    readers = ", ".join(n for n, f in FORMATS.items() if f.reader is not None)
    writers = ", ".join(n for n, f in FORMATS.items() if f.writer is not None)
    parser = argparse.ArgumentParser(
        prog="skelfix",
        description="Clean, steady skeletons from a single depth camera, live and offline.",
    )
    parser.add_argument("--version", action="version", version=f"skelfix {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser(
        "info",
        help="describe a recording: format, frames, bodies, states, bones",
        description=f"Describe a recording. Readers: {readers}.",
    )
    p.add_argument("file")
    p.add_argument("--format", default=None, help="the reader to use (default: detected)")
    p.add_argument("--json", action="store_true", help="print JSON")
    _add_read_args(p)
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser(
        "convert",
        help="convert a recording from any reader to any writer",
        description=f"Readers: {readers}. Writers: {writers}. '.csv' output is "
        "the skelfix CSV unless --to says otherwise.",
    )
    p.add_argument("input")
    p.add_argument("output")
    p.add_argument("--from", dest="from_", default=None, help="reader (default: detected)")
    p.add_argument("--to", default=None, help="writer (default: from the extension)")
    p.add_argument("--body", default=None, help="keep only this body id")
    p.add_argument(
        "--kinect-v2",
        action="store_true",
        help="map the skeleton onto Kinect v2 joints (automatic for kinect-csv, ntu)",
    )
    _add_read_args(p)
    p.set_defaults(func=_cmd_convert)

    p = sub.add_parser(
        "clean",
        help="clean a recording with a method (default: paper)",
        description="Run a clean-up method over a recording and write the result; "
        "the skelfix CSV keeps each joint's provenance.",
    )
    p.add_argument("input")
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--method", default="skelfix", help="method spec (see 'skelfix methods')")
    p.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="HZ",
        help="output rate (render-time prediction between frames)",
    )
    p.add_argument(
        "--drop-after",
        type=float,
        default=1.0,
        metavar="S",
        help="forget a body gone for longer than this (s)",
    )
    p.add_argument("--from", dest="from_", default=None, help="reader (default: detected)")
    p.add_argument("--to", default=None, help="writer (default: from the extension)")
    _add_read_args(p)
    p.set_defaults(func=_cmd_clean)

    p = sub.add_parser("methods", help="list the clean-up methods and their parameters")
    p.set_defaults(func=_cmd_methods)

    p = sub.add_parser(
        "figure",
        help="draw the paper's figures 1-2 (or 3 with --overlap)",
        description="Figures 1-2: raw vs corrected skeleton of one frame. "
        "With --overlap K, figure 3: K frames overlapped, raw vs smoothed.",
    )
    p.add_argument("input")
    p.add_argument("--frame", type=int, default=0)
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--overlap", type=int, default=0, metavar="K")
    p.add_argument(
        "--method", default=None, help="default: paper-correction (figures 1-2), paper (figure 3)"
    )
    p.add_argument("--rate", type=float, default=90.0, metavar="HZ", help="figure 3 output rate")
    p.add_argument("--joint", default=None, help="figure 3: the joint whose path is drawn")
    p.add_argument("--body", default=None)
    p.add_argument("--from", dest="from_", default=None, help="reader (default: detected)")
    _add_read_args(p)
    p.set_defaults(func=_cmd_figure)

    p = sub.add_parser(
        "simulate",
        help="simulate a Kinect observing a built-in motion or a BVH file (with ground truth)",
        description="Writes the simulated observation to OUT and the ground truth beside it "
        "(OUT's name + '.truth'). Motions: " + ", ".join(MOTIONS) + ".",
    )
    p.add_argument("source", nargs="?", help="a built-in motion or a CMU BVH file")
    p.add_argument("-o", "--output")
    p.add_argument("--list", action="store_true", help="list the built-in motions")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--height", type=float, default=1.75, help="the performer's height (m)")
    p.add_argument(
        "--camera",
        default="front",
        help=f"{', '.join(CAMERAS)} or DISTANCE,HEIGHT[,OFFSET[,YAW_DEG]]",
    )
    p.add_argument("--to", default=None, help="writer (default: from the extension)")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "bench",
        help="every method on simulated (ground truth) and real data: report.md/json + plots",
    )
    p.add_argument("--data", default=str(_DEFAULT_DATA), help="the shared data folder")
    p.add_argument("--methods", nargs="*", default=None)
    p.add_argument("--out", default="bench-out")
    p.add_argument("--quick", action="store_true", help="one seed, one camera, short takes")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("calibrate", help="simulated camera statistics beside the real files'")
    p.add_argument("--data", default=str(_DEFAULT_DATA))
    p.set_defaults(func=_cmd_calibrate)

    p = sub.add_parser("serve", help="the live service: sources in, viewer and feeds out")
    _add_serve_args(p)
    p.set_defaults(func=_cmd_serve)

    p = sub.add_parser("demo", help="serve a simulated performer and open the viewer")
    _add_serve_args(p)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("send", help="replay a recording into a running 'skelfix serve'")
    p.add_argument("file")
    p.add_argument("--to", required=True, metavar="udp://HOST:PORT|ws://HOST:PORT/ingest")
    p.add_argument("--speed", type=float, default=1.0, help="times real time; 0 = flat out")
    p.add_argument("--loop", action="store_true")
    p.set_defaults(func=_cmd_send)

    p = sub.add_parser("stream", help="send a recording, cleaned, to VR engines (VMC, VRChat, VMT)")
    p.add_argument("file")
    p.add_argument("--method", default="skelfix")
    p.add_argument("--rate", type=float, default=None, metavar="HZ", help="output rate")
    p.add_argument("--speed", type=float, default=1.0, help="times real time; 0 = flat out")
    p.add_argument("--loop", action="store_true")
    _add_vr_args(p)
    p.set_defaults(func=_cmd_stream)

    p = sub.add_parser(
        "example",
        help="write a small seeded synthetic recording",
        description="A person waving, Kinect v2 joints with noise.",
    )
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--to", default=None, help="writer (default: from the extension)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seconds", type=float, default=4.0)
    p.set_defaults(func=_cmd_example)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING,
        format="skelfix: %(levelname)s: %(message)s",
    )
    try:
        code: int = args.func(args)
        return code
    except (SkelfixError, OSError, KeyError, ValueError) as e:
        text = str(e).strip("'\"") if isinstance(e, KeyError) else str(e)  # KeyError quotes
        msg = text.splitlines()[0] if text else type(e).__name__
        print(f"skelfix: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
