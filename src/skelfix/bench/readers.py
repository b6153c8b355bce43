"""Reading long takes, each format: ``python -m skelfix.bench.readers [--minutes 60]``.

Writes a seeded synthetic take of ``--minutes`` at 30 Hz in every format that can hold it, then
reads each back in a fresh process (so that the peak resident memory is that read's alone) and
prints the time, the peak memory and its ratio to the decoded arrays.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["main"]

#: (format, file name)
FILES = [("skelfix-csv", "take.csv"), ("kinect-csv", "take.kinect.csv"), ("ntu", "take.skeleton"),
         ("bvh", "take.bvh")]  # fmt: skip


def _read_one(path: str, fmt: str) -> None:
    """In the child: read, and report time, peak RSS and the decoded arrays' size."""
    from ..formats import read

    t0 = time.perf_counter()
    rec = read(path, fmt)
    seconds = time.perf_counter() - t0
    arrays = sum(b.positions.nbytes + b.states.nbytes + b.present.nbytes for b in rec.bodies)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"seconds": seconds, "peak": peak, "arrays": arrays, "frames": rec.n_frames}))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _read_one(*args.child)
        return
    from ..formats import write
    from ..synth.waving import waving

    rec = waving(seconds=60.0 * args.minutes, seed=3)
    idle = subprocess.run(
        [sys.executable, "-c", "import resource, skelfix.formats; "
         "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    print(
        f"{args.minutes:g} min at 30 Hz ({rec.n_frames} frames, 1 body); a process that has "
        f"imported skelfix: {int(idle.stdout) / 1e6:.0f} MB"
    )
    print("| format | file MB | read s | peak MB | peak − import / decoded arrays |")
    print("|---|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as d:
        for fmt, name in FILES:
            path = Path(d) / name
            write(rec, path, fmt)
            res = subprocess.run(
                [sys.executable, "-m", "skelfix.bench.readers", "--child", str(path), fmt],
                capture_output=True, text=True, check=True,
            )  # fmt: skip
            r = json.loads(res.stdout.splitlines()[-1])
            extra = (r["peak"] - int(idle.stdout)) / max(r["arrays"], 1)
            print(f"| {fmt} | {path.stat().st_size / 1e6:.0f} | {r['seconds']:.1f} | "
                  f"{r['peak'] / 1e6:.0f} | {extra:.1f}× |")  # fmt: skip


if __name__ == "__main__":
    main()
