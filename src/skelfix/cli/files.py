"""Subcommands on recordings: ``info``, ``convert``, ``clean``, ``methods``, ``figure``,
``example`` — each one's options beside its action."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, FormatError, UnknownFormatError
from ..formats import (
    FORMATS,
    detect_format,
    for_output,
    frames_written,
    read,
    write,
    write_atomically,
)
from ..formats._text import read_text
from ..formats.kinect_v1 import read_utkinect_labels
from ..methods import METHODS, parse_method
from ..model.metrics import bone_length_cv, state_shares
from ..model.recording import Recording
from ..pipeline import clean, clean_many
from ..synth.waving import waving
from ._common import (
    Subparsers,
    add_body_arg,
    add_read_args,
    check_output_file,
    counted,
    known_body,
    need,
    rate_hz,
    read_options,
    seconds,
)

__all__ = ["COMMANDS", "info_dict"]

_READERS = ", ".join(n for n, f in FORMATS.items() if f.readable)
_WRITERS = ", ".join(n for n, f in FORMATS.items() if f.writable)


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
    if rec.n_frames > 2:
        dt = np.diff(rec.times)
        step = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
        if step > 0:
            # A gap of k steps is k - 1 frames the camera did not deliver.
            missing = np.maximum(np.rint(dt / step) - 1, 0)
            out["dropped_frames"] = {"count": int(missing.sum()),
                                     "longest_ms": float(dt.max()) * 1000}  # fmt: skip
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
    gaps = d.get("dropped_frames")
    dropped = (f", {gaps['count']} dropped frames (gaps up to {gaps['longest_ms']:.0f} ms)"
               if gaps and gaps["count"] else "")  # fmt: skip
    print(f"frame rate  {'n/a' if rate is None else f'{rate:.2f} Hz'}{dropped}")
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
        try:  # by the name alone first: a binary format (npz) has no text to read
            fmt = detect_format(path, "")
        except (FormatError, UnknownFormatError):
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
    check_output_file(Path(args.output), [Path(args.input)])
    rec = read(args.input, args.from_, partial=args.partial, options=read_options(args))
    rec, note = for_output(rec, args.output, args.to, args.body, args.kinect_v2)
    fmt = write(rec, args.output, args.to)
    print(f"wrote {args.output} ({fmt}, {counted(frames_written(rec, fmt), 'frame')}, "
          f"{counted(len(rec.bodies), 'body')}{note})")  # fmt: skip
    return 0


def add_clean(sub: Subparsers) -> None:
    p = sub.add_parser(
        "clean",
        help="clean a recording (default method: skelfix-offline, which sees the whole take)",
        description="Run a clean-up method over a recording and write the result; "
        "the skelfix CSV keeps each joint's provenance. Given a folder or a glob, every "
        "recording in it goes to the output folder (same relative paths; --jobs N local "
        "processes, or --dask tcp://SCHEDULER:8786), skipping those already done.",
    )
    p.add_argument("input", help="a recording, a folder of them, or a glob ('data/**/*.csv')")
    p.add_argument("-o", "--output", required=True, help="the output file (a folder for many)")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="many files: N worker processes (default 1)")  # fmt: skip
    p.add_argument("--dask", default=None, metavar="tcp://HOST:8786",
                   help="many files: on this Dask scheduler (skelfix[scale])")  # fmt: skip
    p.add_argument("--report", default=None, metavar="FILE.json|FOLDER",
                   help="many files: the summary (every file, its repairs, the failures) as "
                        "JSON, or a folder: report.json, report.md and plots")  # fmt: skip
    p.add_argument("--method", default=None,
                   help="method spec (see 'skelfix methods'); default: skelfix-offline, the "
                        "best on every data set of the bench, or skelfix with --rate")  # fmt: skip
    p.add_argument(
        "--rate",
        type=rate_hz,
        default=None,
        metavar="HZ",
        help="output rate, 1-1000 Hz (render-time prediction between frames)",
    )
    p.add_argument(
        "--drop-after",
        type=seconds,
        default=1.0,
        metavar="S",
        help="forget a body gone for longer than this (s)",
    )
    p.add_argument("--from", dest="from_", default=None, help="reader (default: detected)")
    p.add_argument(
        "--to",
        default=None,
        help="writer (default: from the extension); for a folder of NTU RGB+D "
        "takes also pyskl: one pyskl/mmaction2 annotation file, -o OUT.pkl",
    )
    p.add_argument("--no-scores", action="store_true",
                   help="--to pyskl: no keypoint_score (mmaction2's and pyskl's stock NTU 3D "
                        "pipelines assert a 3D annotation has none)")  # fmt: skip
    add_body_arg(p)
    p.add_argument("--save-body", default=None, metavar="FILE",
                   help="one recording: write the bone lengths of its most tracked body, for "
                        "--body when the person comes back")  # fmt: skip
    add_read_args(p)
    p.set_defaults(func=_cmd_clean)


#: ``clean``'s method when none is given: it sees the whole take (a display rate needs a live one)
CLEAN_DEFAULT, CLEAN_DEFAULT_AT_A_RATE = "skelfix-offline", "skelfix"


def _cmd_clean(args: argparse.Namespace) -> int:
    if args.method is None:
        args.method = CLEAN_DEFAULT if args.rate is None else CLEAN_DEFAULT_AT_A_RATE
    offline = parse_method(args.method)[0].offline  # a bad spec is one line before any work
    body = known_body(args)  # a bad file is one line before any work too
    if args.no_scores and args.to != PYSKL:
        raise ConfigError("--no-scores leaves keypoint_score out of --to pyskl's file; give "
                          "--to pyskl too", parameter="to")  # fmt: skip
    if Path(args.input).is_dir() or any(c in args.input for c in "*?["):
        if args.save_body:
            raise ConfigError("--save-body keeps one person's lengths: give one recording",
                              parameter="save_body")  # fmt: skip
        return _clean_many_files(args)
    if args.jobs != 1 or args.dask or args.report:
        raise ConfigError("--jobs, --dask and --report are for a folder or a glob of files")
    if args.to == PYSKL:
        raise ConfigError("--to pyskl makes one annotation file of a folder of NTU RGB+D takes: "
                          "give the folder", parameter="to")  # fmt: skip
    check_output_file(Path(args.output), [Path(args.input)])
    if args.save_body:
        others = [Path(args.input), Path(args.output)] + (
            [Path(args.body_file)] if args.body_file else []
        )
        check_output_file(Path(args.save_body), others, "save_body")
        _check_body_target(Path(args.save_body))
    rec = read(args.input, args.from_, partial=args.partial, options=read_options(args))
    out = _clean_with_progress(rec, args, offline, body)
    saved = _save_body(rec, Path(args.save_body)) if args.save_body else ""
    out, note = for_output(out, args.output, args.to, None, False)
    fmt = write(out, args.output, args.to)
    rate = f", {args.rate:g} Hz" if args.rate else ""
    frames = frames_written(out, fmt)
    known = ""
    if body is not None:
        n = int(body.claims(rec.bodies).sum())
        known = f", {counted(n, 'body')} started from {args.body_file}"
    print(f"wrote {args.output} ({fmt}, {args.method}{rate}, {counted(frames, 'frame')}"
          f"{note}{known}){saved}")  # fmt: skip
    return 0


def _check_body_target(path: Path) -> None:
    """``--save-body FILE`` replaces an earlier body file (the person's lengths, updated), never
    any other file."""
    if not path.exists():
        return
    from ..formats.body import read_body

    try:
        read_body(path)
    except (FormatError, OSError):
        why = f"--save-body {path} exists and is not a body file: it would be replaced"
        raise ConfigError(f"{why}; choose another name", parameter="save_body") from None


def _save_body(rec: Recording, path: Path) -> str:
    """``--save-body``: the lengths of the recording's most tracked body to ``path``; what to
    print after the output's line."""
    from ..formats.body import write_body
    from ..pipeline import learn_body

    body = learn_body(rec)
    write_body(body, path)
    guessed = int((~body.measured & (rec.topology.parent_array() >= 0)).sum())
    note = (
        f"; {counted(guessed, 'bone')} never tracked, predicted from the others" if guessed else ""
    )
    return f"\nwrote {path} ({body.source}'s lengths{note})"


def _clean_many_files(args: argparse.Namespace) -> int:
    import time

    from tqdm import tqdm

    from ..dataset.batch import plan, run_tasks, summary

    if args.jobs < 1:
        raise ConfigError(f"--jobs takes a number of processes >= 1, got {args.jobs}")
    if args.dask:
        need("distributed", "scale", "--dask")
    pkl = Path(args.output) if args.to == PYSKL else None
    if pkl is not None:
        if pkl.suffix != ".pkl":
            raise ConfigError(f"--to pyskl writes one pickle: -o NAME.pkl, got {pkl}",
                              parameter="output")  # fmt: skip
        check_output_file(pkl, [], "output")
        outdir = pkl.with_name(pkl.name + ".parts")  # each take cleaned, kept for a resume
    else:
        outdir = Path(args.output)
    if outdir.exists() and not outdir.is_dir():
        raise ConfigError(f"{outdir} is a file: many recordings go to a folder")
    report = Path(args.report) if args.report else None
    if report is not None and report.suffix == ".json":
        check_output_file(report, [], "report")
    elif report is not None:  # a folder (made if missing): report.json, report.md, plots
        if report.exists() and not report.is_dir():
            raise ConfigError(f"--report {report} is a file: give NAME.json or a folder",
                              parameter="report")  # fmt: skip
        if not (report.parent if str(report.parent) else Path(".")).is_dir():
            raise ConfigError(f"cannot write {report}: no such folder {report.parent}",
                              parameter="report")  # fmt: skip
        from ..dataset.account import foreign_files

        foreign = foreign_files(report)
        if foreign:
            raise ConfigError(f"--report {report} holds {foreign[0].name}, which no earlier "
                              "report made: it would be replaced; choose another folder",
                              parameter="report")  # fmt: skip
    tasks = plan(args.input, outdir, args.method, rate=args.rate, drop_after_s=args.drop_after,
                 to="npz" if pkl else args.to, options=read_options(args), fmt=args.from_,
                 partial=args.partial, body=args.body_file)  # fmt: skip
    if pkl is not None:
        from ..dataset.pyskl import ntu_name

        odd = [t.src for t in tasks if ntu_name(t.src) is None]
        if odd:
            raise ConfigError(f"--to pyskl takes NTU RGB+D takes (SsssCcccPpppRrrrAaaa."
                              f"skeleton); {len(odd)} are not, such as {odd[0]}")  # fmt: skip
    t0 = time.perf_counter()
    counts = {"body_frames": 0, "failed": 0}
    with tqdm(total=len(tasks), unit="file", desc="clean", file=sys.stderr, leave=False,
              disable=not sys.stderr.isatty()) as bar:  # fmt: skip

        def one(r: Any) -> None:
            counts["body_frames"] += r.body_frames
            counts["failed"] += r.error is not None
            if r.error is not None and not bar.disable:
                tqdm.write(f"skelfix: {r.src}: {r.error}", file=sys.stderr)
            bar.update(1)
            rate = counts["body_frames"] / max(time.perf_counter() - t0, 1e-9)
            bar.set_postfix_str(f"{rate:,.0f} body-frames/s, {counts['failed']} failed")

        results = run_tasks(tasks, outdir, jobs=args.jobs, dask=args.dask, on_result=one)
    if pkl is not None:
        _assemble_pyskl(pkl, [r for r in results if r.error is None], not args.no_scores)
    summed = summary(results, time.perf_counter() - t0)
    if report is not None and report.suffix == ".json":
        write_atomically(report, (json.dumps(summed, indent=2) + "\n").encode())
    elif report is not None:
        from ..dataset.account import write_report

        print(f"wrote {', '.join(str(p) for p in write_report(report, summed))}")
    report_ = summed
    rate = report_["body_frames_per_s"] or 0
    print(f"{report_['files']} files: {report_['cleaned']} cleaned, {report_['skipped']} already "
          f"done, {report_['failed']} failed; {report_['body_frames']:,} body-frames in "
          f"{report_['wall_s']:.1f} s ({rate:,.0f} body-frames/s)")  # fmt: skip
    for f in report_["failures"][:20]:
        print(f"  failed: {f['file']}: {f['reason']}")
    return 1 if report_["failed"] else 0


#: ``clean DIR --to pyskl -o OUT.pkl``: one annotation file of the folder's cleaned takes
PYSKL = "pyskl"


def _assemble_pyskl(pkl: Path, done: list[Any], scores: bool = True) -> None:
    """The pyskl annotation file from the cleaned takes (their parts, read one at a time)."""
    from ..dataset.pyskl import annotation, dropped, judged, splits, write_pickle

    names = {r.dst: Path(r.src).name.split(".")[0] for r in done}
    sources = {r.dst: r.src for r in done}
    order = sorted(names, key=lambda d: names[d])
    split = splits(names.values())
    left_out: list[str] = []

    def annotations() -> Iterator[dict[str, Any]]:
        for d in order:
            rec, raw = read(d), read(sources[d])  # people are told on the camera's own take
            verdicts = judged(rec, raw)  # once per take: kept, left out and written alike
            left_out.extend(f"{names[d]} body {i}: {why}"
                            for i, why in dropped(rec, raw, verdicts))  # fmt: skip
            yield annotation(rec, names[d], raw, scores, verdicts)

    n = write_pickle(pkl, split, annotations())
    sizes = ", ".join(f"{k} {len(v)}" for k, v in split.items())
    print(f"wrote {pkl} (pyskl, {counted(n, 'take')}: {sizes}; "
          f"{counted(len(left_out), 'body')} left out)")  # fmt: skip
    for line in left_out[:20]:
        print(f"  left out: {line}")


def _clean_with_progress(rec: Recording, args: argparse.Namespace, offline: bool,
                         body: Any = None) -> Recording:  # fmt: skip
    """``clean``, with a progress bar on a terminal when the take is long (tqdm; an offline
    method runs its passes without one); ``body``: ``--body``'s known person."""
    show = sys.stderr.isatty() and rec.n_frames * max(len(rec.bodies), 1) > 20_000
    if not show or offline:
        return clean(rec, args.method, rate=args.rate, drop_after_s=args.drop_after, body=body)
    from tqdm import tqdm

    with tqdm(total=rec.n_frames, unit="frame", desc=args.method, file=sys.stderr,
              leave=False) as bar:  # fmt: skip
        out = clean_many([rec], args.method, rate_hz=args.rate, drop_after_s=args.drop_after,
                         progress=bar.update, body=body)[0]  # fmt: skip
    return out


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
    p.add_argument("--frame", type=int, default=None, metavar="N",
                   help="the frame drawn (0-based; default: the middle of the take)")  # fmt: skip
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--overlap", type=int, default=0, metavar="K",
                   help="figure 3: K frames overlapped, from --frame on")  # fmt: skip
    p.add_argument(
        "--method", default=None, help="default: paper-correction (figures 1-2), paper (figure 3)"
    )
    p.add_argument("--rate", type=rate_hz, default=90.0, metavar="HZ", help="figure 3 output rate")
    p.add_argument("--joint", default=None, help="figure 3: the joint whose path is drawn")
    p.add_argument("--body", default=None, help="the body drawn (an id; default: the first)")
    p.add_argument("--from", dest="from_", default=None, help="reader (default: detected)")
    add_read_args(p)
    p.set_defaults(func=_cmd_figure)


def _cmd_figure(args: argparse.Namespace) -> int:
    need("matplotlib", "figures", "skelfix figure")
    from ..bench.figures import correction_figure, overlap_figure

    if args.joint and not args.overlap:
        raise ConfigError("--joint draws a joint's path in figure 3: give --overlap K too")
    if args.overlap < 0:
        raise ConfigError(f"--overlap takes a number of frames >= 1, got {args.overlap}")
    rec = read(args.input, args.from_, options=read_options(args))
    if args.frame is None:
        args.frame = max(rec.n_frames // 2 - max(args.overlap, 0) // 2, 0)
    if not 0 <= args.frame < rec.n_frames:
        raise ConfigError(
            f"--frame takes 0 to {rec.n_frames - 1} for {args.input}, got {args.frame}"
        )
    out = Path(args.output)
    if out.is_dir():
        raise ConfigError(f"{out} is a folder: give the figure's file name (e.g. {out}/fig.png)",
                          parameter="output")  # fmt: skip
    if not out.suffix:  # matplotlib would add .png: say so, and write where it says
        out = out.with_suffix(".png")
    check_output_file(out, [Path(args.input)])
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
    p.add_argument("--seed", type=int, default=0, help="random seed: the same seed, the same take")
    p.add_argument("--seconds", type=seconds, default=4.0, help="length of the take (s)")
    p.set_defaults(func=_cmd_example)


def _cmd_example(args: argparse.Namespace) -> int:
    rec = waving(seconds=args.seconds, seed=args.seed)
    fmt = write(rec, args.output, args.to)
    print(f"wrote {args.output} ({fmt}, {counted(rec.n_frames, 'frame')})")
    return 0


COMMANDS = (add_info, add_convert, add_clean, add_methods, add_figure)
