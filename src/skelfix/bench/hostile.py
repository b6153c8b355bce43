"""Peak memory of every reader on hostile files, against the file's size.

``python -m skelfix.bench.hostile [--limit-gb 8] [--keep DIR]`` makes each case (small files
that name many bodies or joints and then many frames without them, compressed zeros, a header
that claims a shape its data lacks) beside an honest take in the same format, reads each in a
fresh process and prints its peak resident memory (``ru_maxrss`` of that process alone) and the
one line it got. The fresh interpreter's own peak (import of skelfix, nothing read) is printed
first, since every peak includes it; ``read MB`` is the peak above it.

Each child runs under an address-space limit (``--limit-gb``, default 8), so a reader that
tries to take the gigabytes a file claims fails there with ``MemoryError`` instead of taking
the machine; such a case prints ``over the limit``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import write
from ..model.skeleton import KINECT_V2
from ..synth.waving import waving

__all__ = ["CASES", "main"]

_CHILD = """
import resource, sys
limit = int(sys.argv[2])
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
import skelfix
from skelfix.errors import SkelfixError
if sys.argv[1] == "-":
    print("nothing read")
    raise SystemExit(0)
try:
    rec = skelfix.read(sys.argv[1])
    n = len(rec.bodies)
    print(f"read: {n} {'body' if n == 1 else 'bodies'}, {rec.n_frames} frames")
except MemoryError:
    print("over the limit (MemoryError)")
except SkelfixError as e:
    print(str(e).splitlines()[0])
"""


def _ntu_body_block(take: Path) -> list[str]:
    """One body of one frame of an NTU file skelfix wrote: its info line, 25, its joints."""
    lines = take.read_text().splitlines()
    return lines[2 : 2 + 2 + KINECT_V2.n_joints]


def _ntu_ids_then_empty(folder: Path, empty: int) -> Path:
    honest = folder / "honest.skeleton"
    write(waving(seconds=2.0, seed=1), honest)
    block = _ntu_body_block(honest)
    out = [str(1 + empty), "64"]
    for k in range(64):
        info = block[0].split()
        out += [" ".join([str(1000 + k), *info[1:]]), *block[1:]]
    out += ["0"] * empty
    path = folder / f"ids-then-{empty}-empty.skeleton"
    path.write_text("\n".join(out) + "\n")
    return path


def _csv_ids_then_empty(folder: Path) -> Path:
    path = folder / "ids-then-empty.csv"
    with open(path, "w", encoding="utf-8") as f:
        f.write("frame,time_s,body,joint,x,y,z,state,provenance\n")
        for k in range(256):
            f.write(f"{k},{k / 30:.4f},b{k},SpineBase,0,0,2,tracked,\n")
        for k in range(256, 1_000_000):
            f.write(f"{k},{k / 30:.4f},,,,,,,\n")
    return path


def _npz_zeros(folder: Path) -> Path:
    """A ``numpy.savez_compressed``-style archive whose positions are gigabytes of zeros."""
    b, n, j = 64, 50_000, KINECT_V2.n_joints
    path = folder / "zeros.npz"
    arrays = {"times": np.arange(n) / 30.0, "states": np.zeros((b, n, j), np.int8),
              "present": np.ones((b, n), bool), "body_ids": np.array([str(k) for k in range(b)]),
              "joints": np.array(KINECT_V2.joints), "topology": np.array(KINECT_V2.name),
              "parents": np.asarray(KINECT_V2.parent_array(), np.int64)}  # fmt: skip
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, a in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, a)  # type: ignore[no-untyped-call]
        header = {"descr": "<f8", "fortran_order": False, "shape": (b, n, j, 3)}
        with zf.open("positions.npy", "w", force_zip64=True) as fh:
            np.lib.format.write_array_header_1_0(fh, header)  # type: ignore[no-untyped-call]
            chunk = bytes(1 << 24)
            left = b * n * j * 3 * 8
            while left > 0:
                fh.write(chunk[: min(left, len(chunk))])
                left -= len(chunk)
    return path


def _npz_claims(folder: Path) -> Path:
    """An archive whose positions' header claims a terabyte and holds a few bytes."""
    honest = folder / "honest.npz"
    write(waving(seconds=2.0, seed=1), honest)
    path = folder / "claims.npz"
    with zipfile.ZipFile(honest) as src, zipfile.ZipFile(path, "w") as dst:
        for info in src.infolist():
            if info.filename != "positions.npy":
                dst.writestr(info.filename, src.read(info))
                continue
            with dst.open("positions.npy", "w") as fh:
                header = {"descr": "<f8", "fortran_order": False, "shape": (1, 10**9, 25, 3)}
                np.lib.format.write_array_header_1_0(fh, header)  # type: ignore[no-untyped-call]
                fh.write(bytes(64))
    return path


def _bvh_siblings(folder: Path) -> Path:
    lines = ["HIERARCHY", "ROOT Hips", "{", "OFFSET 0 0 0",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]  # fmt: skip
    for k in range(20_000):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "End Site", "{", "OFFSET 0 1 0", "}", "}"]
    lines += ["}", "MOTION", "Frames: 2000", "Frame Time: 0.0333333"]
    lines += ["0 0 0 0 0 0"] * 2000
    path = folder / "siblings.bvh"
    path.write_text("\n".join(lines) + "\n")
    return path


def _honest(suffix: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        path = folder / f"honest-60s{suffix}"
        write(waving(seconds=60.0, seed=2), path)
        return path

    return make


#: (name, the file's maker)
CASES: tuple[tuple[str, Callable[[Path], Path]], ...] = (
    ("NTU, honest (60 s)", _honest(".skeleton")),
    ("NTU, 64 ids then 100,000 empty frames", lambda d: _ntu_ids_then_empty(d, 100_000)),
    ("NTU, 64 ids then 1,000,000 empty frames", lambda d: _ntu_ids_then_empty(d, 1_000_000)),
    ("skelfix CSV, honest (60 s)", _honest(".csv")),
    ("skelfix CSV, 256 ids then 1M empty frames", _csv_ids_then_empty),
    ("npz, honest (60 s)", _honest(".npz")),
    ("npz, 64 bodies x 50,000 frames of zeros", _npz_zeros),
    ("npz, a header claiming 10^9 frames", _npz_claims),
    ("BVH, honest (60 s)", _honest(".bvh")),
    ("BVH, 20,000 sibling joints, 2,000 frames", _bvh_siblings),
)


def _peak(target: str, limit: int) -> tuple[float, str]:
    """Peak RSS (MB) of a fresh process reading ``target``, and the line it printed."""
    cmd = [sys.executable, "-c", _CHILD, target, str(limit)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    line = out.strip().splitlines()[-1] if out.strip() else f"exit {proc.returncode}"
    return usage.ru_maxrss / 1024, line  # kB on Linux


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.hostile", description=__doc__)
    ap.add_argument("--limit-gb", type=float, default=8.0, help="each reader's address space")
    ap.add_argument("--keep", type=Path, help="make the files in this folder and keep them")
    args = ap.parse_args(argv)
    limit = int(args.limit_gb * (1 << 30))
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        base, _ = _peak("-", limit)
        print(f"a fresh interpreter importing skelfix: {base:.0f} MB peak")
        print(f"{'case':<44} {'file MB':>9} {'peak MB':>8} {'read MB':>8}  answer")
        for name, make in CASES:
            path = make(folder)
            size = path.stat().st_size / 1e6
            peak, line = _peak(str(path), limit)
            print(f"{name:<44} {size:>9.2f} {peak:>8.0f} {peak - base:>8.0f}  {line[:120]}")


if __name__ == "__main__":
    main()
