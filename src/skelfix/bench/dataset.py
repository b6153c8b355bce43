"""Cleaning a whole dataset: ``python -m skelfix.bench.dataset`` (a benchmark, not a test).

Makes a synthetic NTU-shaped tree (``--files``, default 2,000 ``.skeleton`` files of about 100
frames, one or two bodies, in ``S0xx`` folders: simulated Kinect takes written in the NTU text
format), then cleans it with ``skelfix clean``'s own function three ways in the same run —
``--jobs 1``, ``--jobs 2`` and a local Dask cluster of 2 worker processes, writing the skelfix
CSV, and ``--jobs 1`` writing ``.npz`` — and prints wall time, files/s and body-frames/s for
each, the NTU text parse alone (files/s, body-frames/s), the common reader alone
(:func:`common_reader`, the shape of the dataset's ``read_skeleton_file`` as most pipelines port
it) and each run's files/s per core over it, where one file's time goes on one core (read,
clean, write each format), and the projected time for NTU RGB+D 120 (114,480 files, about 15 M
body-frames) at each rate.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..dataset.batch import CHUNK, plan, run_tasks, summary
from ..formats import read, write
from ..model.recording import Recording
from ..pipeline import clean_many
from ..synth.performer import MOTIONS, perform
from ..synth.simulator import observe

__all__ = ["common_reader", "main", "make_tree"]

#: NTU RGB+D 120: files and body-frames (about 130 body-frames a file)
NTU120_FILES = 114_480
NTU120_BODY_FRAMES = 15_000_000


def make_tree(root: Path, n_files: int, seed: int = 0) -> int:
    """``n_files`` NTU files under ``root`` (20 simulated takes, each file one of them with its
    own noise, a third with a second person); returns the body-frames written."""
    rng = np.random.default_rng(seed)
    bases: list[Recording] = []
    for k in range(20):
        motion = list(MOTIONS)[k % len(MOTIONS)]
        gt = perform(motion, seconds=3.3, seed=k)
        others = []
        if k % 3 == 0:
            other = perform(list(MOTIONS)[(k + 1) % len(MOTIONS)], seconds=3.3, seed=k + 50)
            other.bodies[0].positions[..., 0] += 1.0
            others = [other]
        obs, _ = observe(gt, seed=k, others=others)
        bases.append(obs)
    total = 0
    for i in range(n_files):
        base = bases[i % len(bases)]
        rec = Recording(base.times.copy(), base.topology,
                        [b.take(slice(None)) for b in base.bodies], dict(base.meta))  # fmt: skip
        for b in rec.bodies:  # NTU's own precision: 7 significant digits, like "3.810989"
            noisy = b.positions + rng.normal(scale=0.002, size=b.positions.shape)
            b.positions = np.asarray(np.round(noisy, 6), dtype=np.float64)
        setup = i // 1000 + 1
        path = root / f"S{setup:03d}" / (
            f"S{setup:03d}C{i % 3 + 1:03d}P{i % 40 + 1:03d}R{i % 2 + 1:03d}A{i % 120 + 1:03d}"
            f"_{i:05d}.skeleton"
        )  # fmt: skip
        path.parent.mkdir(parents=True, exist_ok=True)
        write(rec, path, "ntu")
        total += sum(int(b.present.sum()) for b in rec.bodies)
    return total


_BODY_KEYS = ("bodyID", "clipedEdges", "handLeftConfidence", "handLeftState",
              "handRightConfidence", "handRightState", "isResticted", "leanX", "leanY",
              "trackingState")  # fmt: skip
_JOINT_KEYS = ("x", "y", "z", "depthX", "depthY", "colorX", "colorY", "orientationW",
               "orientationX", "orientationY", "orientationZ", "trackingState")  # fmt: skip


def common_reader(path: Path) -> dict[str, Any]:
    """The reader most NTU pipelines run, in the shape of the dataset's own
    ``read_skeleton_file`` as it is commonly ported to Python (written here from the format):
    the file line by line, a dict per body and per joint, every value through ``float``. The
    baseline of the bench's speed ratio, not a reader of skelfix's."""
    with open(path) as f:
        frames = []
        for _ in range(int(f.readline())):
            bodies = []
            for _ in range(int(f.readline())):
                body: dict[str, Any] = dict(zip(_BODY_KEYS, f.readline().split(), strict=True))
                joints = []
                for _ in range(int(f.readline())):
                    values = map(float, f.readline().split())
                    joints.append(dict(zip(_JOINT_KEYS, values, strict=True)))
                body["jointInfo"] = joints
                bodies.append(body)
            frames.append({"numBody": len(bodies), "bodyInfo": bodies})
    return {"numFrame": len(frames), "frameInfo": frames}


def _warm(method: str) -> None:
    """Load ``method``'s compiled kernels in a worker (from numba's cache), as the first
    seconds of a long run would, so that the timed run measures cleaning."""
    from ..synth.waving import waving

    clean_many([waving(seconds=0.5, seed=0)], method)


def _pool_start_s(files: list[Path], out: Path, method: str) -> float:
    """Seconds for ``--jobs 2`` to clean two files: mostly its worker processes starting
    (importing skelfix, loading the kernels), which every ``--jobs`` run pays once."""
    t0 = time.perf_counter()
    run_tasks(plan(str(files[0].parent), out, method)[:2], out, jobs=2)
    return time.perf_counter() - t0


def _stages(files: list[Path], method: str, scratch: Path) -> tuple[dict[str, float], int]:
    """Milliseconds per file on one core: reading (the NTU text parse), cleaning (files of a
    chunk together, as ``skelfix clean`` does) and writing each output format; and the
    body-frames read."""
    scratch.mkdir(parents=True, exist_ok=True)
    read(files[0])  # compiled (or loaded from the cache) before the clock starts
    t0 = time.perf_counter()
    recs = [read(p) for p in files]
    ms = {"read": time.perf_counter() - t0}
    body_frames = sum(int(b.present.sum()) for r in recs for b in r.bodies)
    t0 = time.perf_counter()
    outs = [o for k in range(0, len(recs), CHUNK) for o in clean_many(recs[k : k + CHUNK], method)]
    ms["clean"] = time.perf_counter() - t0
    for fmt, ext in (("skelfix-csv", ".csv"), ("npz", ".npz")):
        t0 = time.perf_counter()
        for k, out in enumerate(outs):
            write(out, scratch / f"{k}{ext}", fmt)
        ms[f"write {fmt}"] = time.perf_counter() - t0
    return {k: 1000 * v / len(files) for k, v in ms.items()}, body_frames


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.dataset", description=__doc__)
    ap.add_argument("--files", type=int, default=2000)
    ap.add_argument("--method", default="skelfix")
    ap.add_argument("--work", type=Path, default=None, help="where the tree goes (default: tmp)")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="skelfix-dataset-", dir=args.work))
    try:
        t0 = time.perf_counter()
        body_frames = make_tree(work / "in", args.files)
        print(f"tree: {args.files} NTU files, {body_frames:,} body-frames, made in "
              f"{time.perf_counter() - t0:.0f} s under {work}")  # fmt: skip
        files = sorted((work / "in").rglob("*.skeleton"))
        # The method compiled (or loaded from the cache) before any run is timed.
        run_tasks(plan(str(files[0]).replace(".skeleton", "*"), work / "warm", args.method),
                  work / "warm")  # fmt: skip
        sample = files[:300]
        stages, read_frames = _stages(sample, args.method, work / "stages")
        read_s = stages["read"] / 1000 * len(sample)
        print(f"NTU text parse alone: {len(sample) / read_s:,.0f} files/s, "
              f"{read_frames / read_s:,.0f} body-frames/s (one core)")  # fmt: skip
        print("one file on one core, ms: " + ", ".join(f"{k} {v:.2f}" for k, v in stages.items()))
        t1 = time.perf_counter()
        for p in sample:
            common_reader(p)
        common = len(sample) / (time.perf_counter() - t1)
        print(f"the common reader alone (read_skeleton_file's shape): {common:,.0f} files/s "
              "(one core)")  # fmt: skip
        start = _pool_start_s(files, work / "start", args.method)
        print(f"--jobs 2 on two files: {start:.1f} s (its workers' start-up, in its row's wall "
              f"time; NTU-120's projection would pay it once)")  # fmt: skip
        runs: list[tuple[str, dict[str, object]]] = [
            ("--jobs 1", {"jobs": 1}), ("--jobs 2", {"jobs": 2}), ("--jobs 1 --to npz", {"jobs": 1})
        ]  # fmt: skip
        cluster: Any = None
        client: Any = None
        try:
            from distributed import Client, LocalCluster

            t1 = time.perf_counter()
            # ":0": any free port for the scheduler's HTTP server, not 8787, which another
            # cluster on the machine may hold (Dask then warns, and moves anyway).
            cluster = LocalCluster(  # type: ignore[no-untyped-call]
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
            )
            cluster_s = time.perf_counter() - t1
            client = Client(cluster)  # type: ignore[no-untyped-call]
            t1 = time.perf_counter()
            client.run(_warm, args.method)
            print(f"Dask workers started and warmed (kernels loaded) in "
                  f"{time.perf_counter() - t1 + cluster_s:.1f} s, before their run")  # fmt: skip
            runs.append(("Dask, 2 local workers", {"dask": client}))
        except ImportError:
            print("(no dask.distributed: pip install 'skelfix[scale]' for the Dask row)")
        print(f"\n| run ({args.method}) | wall s | files/s | body-frames/s | NTU-120 projected "
              "| per core / the common reader |")  # fmt: skip
        print("|---|---:|---:|---:|---:|---:|")
        for label, kw in runs:
            out = work / f"out-{label.replace(' ', '_').replace(',', '').replace('-', '')}"
            tasks = plan(str(work / "in"), out, args.method,
                         to="npz" if "npz" in label else None)  # fmt: skip
            t1 = time.perf_counter()
            results = run_tasks(tasks, out, **kw)  # type: ignore[arg-type]
            rep = summary(results, time.perf_counter() - t1)
            rate = float(rep["body_frames_per_s"] or 0)
            hours = NTU120_BODY_FRAMES / rate / 3600 if rate else float("nan")
            per_core = float(rep["files_per_s"] or 0) / (2 if "2" in label else 1)
            print(f"| {label} | {rep['wall_s']:.1f} | {rep['files_per_s']} | {rate:,.0f} | "
                  f"{hours:.2f} h | {per_core / common:.2f} |")  # fmt: skip
            if rep["failed"]:
                print(f"  ({rep['failed']} failed: {rep['failures'][:1]})")
            shutil.rmtree(out, ignore_errors=True)
        if client is not None:
            client.close()
            cluster.close()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
