"""Subcommands on recordings: ``info``, ``convert``, ``clean``, ``methods``, ``figure``,
``example`` — each one's options beside its action."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..formats import FORMATS, detect_format, read, write
from ..formats._text import read_text
from ..formats.kinect_v1 import read_utkinect_labels
from ..mapping import to_kinect_v2
from ..methods import METHODS
from ..metrics import bone_length_cv, state_shares
from ..pipeline import clean
from ..recording import Recording
from ..skeleton import KINECT_V2
from ..synthetic import waving
from ._common import Subparsers, add_read_args, read_options

__all__ = ["COMMANDS", "info_dict"]

_READERS = ", ".join(n for n, f in FORMATS.items() if f.reader is not None)
_WRITERS = ", ".join(n for n, f in FORMATS.items() if f.writer is not None)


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


def add_info(sub: Subparsers) -> None:
    p = sub.add_parser(
        "info",
        help="describe a recording: format, frames, bodies, states, bones",
        description=f"Describe a recording. Readers: {_READERS}.",
    )
    p.add_argument("file")
    p.add_argument("--format", default=None, help="the reader to use (default: detected)")
    p.add_argument("--json", action="store_true", help="print JSON")
    add_read_args(p)
    p.set_defaults(func=_cmd_info)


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
    rec = read(path, fmt, partial=args.partial, options=read_options(args))
    info = info_dict(rec)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print_info(info)
    return 0


def add_convert(sub: Subparsers) -> None:
    p = sub.add_parser(
        "convert",
        help="convert a recording from any reader to any writer",
        description=f"Readers: {_READERS}. Writers: {_WRITERS}. '.csv' output is "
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
    add_read_args(p)
    p.set_defaults(func=_cmd_convert)


def _cmd_convert(args: argparse.Namespace) -> int:
    rec = read(args.input, args.from_, partial=args.partial, options=read_options(args))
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


def add_clean(sub: Subparsers) -> None:
    p = sub.add_parser(
        "clean",
        help="clean a recording with a method (default: skelfix)",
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
    add_read_args(p)
    p.set_defaults(func=_cmd_clean)


def _cmd_clean(args: argparse.Namespace) -> int:
    rec = read(args.input, args.from_, partial=args.partial, options=read_options(args))
    out = clean(rec, args.method, rate=args.rate, drop_after_s=args.drop_after)
    fmt = write(out, args.output, args.to)
    rate = f", {args.rate:g} Hz" if args.rate else ""
    print(f"wrote {args.output} ({fmt}, {args.method}{rate}, {out.n_frames} frames)")
    return 0


def add_methods(sub: Subparsers) -> None:
    p = sub.add_parser("methods", help="list the clean-up methods and their parameters")
    p.set_defaults(func=_cmd_methods)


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


def add_figure(sub: Subparsers) -> None:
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
    add_read_args(p)
    p.set_defaults(func=_cmd_figure)


def _cmd_figure(args: argparse.Namespace) -> int:
    from ..figures import correction_figure, overlap_figure

    rec = read(args.input, args.from_, options=read_options(args))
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


def add_example(sub: Subparsers) -> None:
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


def _cmd_example(args: argparse.Namespace) -> int:
    rec = waving(seconds=args.seconds, seed=args.seed)
    fmt = write(rec, args.output, args.to)
    print(f"wrote {args.output} ({fmt}, {rec.n_frames} frames)")
    return 0


COMMANDS = (add_info, add_convert, add_clean, add_methods, add_figure)
