"""Subcommands on simulated and benchmark data: ``simulate``, ``bench``, ``calibrate``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..bench.cases import cmu_ground_truth
from ..errors import ConfigError
from ..formats import write
from ..methods import parse_method
from ..synth.performer import MOTIONS, TUNING_MOTIONS, Proportions, perform
from ..synth.simulator import CAMERAS, Camera, observe
from ._common import DEFAULT_DATA, Subparsers, counted, person_height, seconds

__all__ = ["COMMANDS"]


def _camera(text: str) -> Camera:
    if text in CAMERAS:
        return CAMERAS[text]
    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError:
        parts = []
    if not 2 <= len(parts) <= 4:
        raise ConfigError(
            f"--camera takes a name ({', '.join(CAMERAS)}) or DISTANCE,HEIGHT[,OFFSET[,YAW_DEG]]"
            f" in metres, got {text!r}"
        )
    return Camera(*parts)


def add_simulate(sub: Subparsers) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate a Kinect observing a built-in motion or a BVH file (with ground truth)",
        description="Writes the simulated observation to OUT and the ground truth beside it "
        "(OUT's name + '.truth'). Motions: " + ", ".join(MOTIONS) + ".",
    )
    p.add_argument("source", nargs="?", help="a built-in motion or a CMU BVH file")
    p.add_argument("-o", "--output")
    p.add_argument("--list", action="store_true", help="list the built-in motions")
    p.add_argument("--seed", type=int, default=0, help="random seed: the same seed, the same take")
    p.add_argument("--seconds", type=seconds, default=20.0, help="length of the take (s)")
    p.add_argument("--height", type=person_height, default=1.75, help="the performer's height (m)")
    p.add_argument(
        "--camera",
        default="front",
        help=f"{', '.join(CAMERAS)} or DISTANCE,HEIGHT[,OFFSET[,YAW_DEG]]",
    )
    p.add_argument("--to", default=None, help="writer (default: from the extension)")
    p.set_defaults(func=_cmd_simulate)


def _cmd_simulate(args: argparse.Namespace) -> int:
    if args.list:
        for name in MOTIONS:
            print(name)
        return 0
    if not args.source or not args.output:
        raise ConfigError("simulate needs a MOTION (or BVH file) and -o OUT; --list shows motions")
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
        raise ConfigError(f"{args.source}: neither a motion ({', '.join(MOTIONS)}) nor a BVH file")
    obs, truth = observe(gt, camera=_camera(args.camera), seed=args.seed)
    out = Path(args.output)
    truth_path = out.with_name(f"{out.stem}.truth{out.suffix}")
    fmt = write(obs, out, args.to)
    write(truth, truth_path, args.to)
    print(
        f"wrote {out} ({fmt}, {counted(obs.n_frames, 'frame')}) and its ground truth {truth_path}"
    )
    return 0


def add_bench(sub: Subparsers) -> None:
    p = sub.add_parser(
        "bench",
        help="every method on simulated (ground truth) and real data: report.md/json + plots",
        description="Runs every method through one harness: simulated takes with ground truth "
        "(built-in motions and CMU mocap), the real Kinect v2 recordings of --data "
        "(leave-joint-out), targets and ablation tables; writes report.md, report.json and "
        "plots (plots need the figures extra).",
    )
    p.add_argument("--data", default=None,
                   help=f"the shared data (default: {DEFAULT_DATA} when it exists)")  # fmt: skip
    p.add_argument("--methods", nargs="*", default=None)
    p.add_argument("--out", default="bench-out")
    p.add_argument("--quick", action="store_true", help="one seed, one camera, short takes")
    p.set_defaults(func=_cmd_bench)


def _cmd_bench(args: argparse.Namespace) -> int:
    from ..bench.run import run_bench
    from ..bench.score import DEFAULT_METHODS

    methods = args.methods or list(DEFAULT_METHODS)
    for m in methods:
        parse_method(m)
    run_bench(Path(args.out), data_dir=_data_dir(args.data), methods=methods, quick=args.quick)
    return 0


def _data_dir(given: str | None) -> Path | None:
    """``--data``: a folder that must exist; by default the shared data when it is there."""
    if given is None:
        return DEFAULT_DATA if DEFAULT_DATA.is_dir() else None
    if not Path(given).is_dir():
        raise FileNotFoundError(f"--data {given}: no such folder")
    return Path(given)


def add_calibrate(sub: Subparsers) -> None:
    p = sub.add_parser(
        "calibrate", help="simulated camera statistics beside the real files'",
        description="Per joint: how often the real Kinect v2 recordings of --data and the "
        "simulated camera report it tracked, inferred or not tracked, and their noise.",
    )  # fmt: skip
    p.add_argument("--data", default=None,
                   help=f"the shared data (default: {DEFAULT_DATA} when it exists)")  # fmt: skip
    p.set_defaults(func=_cmd_calibrate)


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from ..bench.cases import real_recordings, sim_cases
    from ..synth.calibration import calibration_table

    data = _data_dir(args.data)
    real = real_recordings(data)
    if not real:
        where = f"under {data}" if data is not None else f"({DEFAULT_DATA} does not exist)"
        note = (f"skelfix: note: no real Kinect v2 recordings {where}: the table shows the "
                "simulated camera alone, with nothing to compare it with; give --data")  # fmt: skip
        print(note, file=sys.stderr)
    sims = [(c.name, c.observation) for c in sim_cases(None, quick=False) if c.name.endswith("/s0")]
    print(calibration_table(real, sims))
    return 0


COMMANDS = (add_simulate, add_bench, add_calibrate)
