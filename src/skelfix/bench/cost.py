"""Cost of the clean-up methods, side by side in one run on the same input.

``python -m skelfix.bench.cost [--quick]`` prints

- **live**: µs per body-frame, one :meth:`LivePipeline.process` call per camera frame, with one
  body and with six bodies per frame, for every method and for a straightforward filterpy
  version (one ``filterpy.kalman.KalmanFilter`` per joint, constant velocity, as people write it;
  filterpy is a development dependency, skipped with a note when absent) — and the ratio;
- **offline**: body-frames per second of :func:`clean_many` over many recordings at once;
- **VR outputs**: ms per frame each VR sender (VMC, VRChat OSC, VMT) takes to turn one body into
  its OSC datagrams and send them (to a loopback socket nobody reads), against the 11.1 ms of a
  90 Hz headset;
- **memory**: traced Python memory of a live pipeline over a simulated hour (one body, 30 Hz).

It pins BLAS to one thread (``OPENBLAS_NUM_THREADS=1`` and friends, set before numpy loads) so
that "one core" holds. The machines are shared and noisy: compare ratios within one run.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import socket  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from ..methods import METHODS, parse_method  # noqa: E402
from ..model.recording import Recording  # noqa: E402
from ..model.skeleton import KINECT_V2  # noqa: E402
from ..pipeline import BodyFrame, LivePipeline, clean_many  # noqa: E402
from ..synth.waving import waving  # noqa: E402

__all__ = ["main"]

FRAME_S = 1 / 30


def _frames(rec: Recording, n_bodies: int) -> list[tuple[float, dict[str, BodyFrame]]]:
    b = rec.bodies[0]
    return [
        (
            float(rec.times[f]),
            {f"b{k}": BodyFrame(b.positions[f], b.states[f]) for k in range(n_bodies)},
        )
        for f in range(rec.n_frames)
    ]


def _best_of(repeats: int, fn: Callable[[], float]) -> float:
    return min(fn() for _ in range(repeats))


def live_cost_us(method: str, rec: Recording, n_bodies: int, repeats: int) -> float:
    frames = _frames(rec, n_bodies)

    def once() -> float:
        live = LivePipeline(method, KINECT_V2)
        t0 = time.perf_counter()
        for t, frame in frames:
            live.process(t, frame)
        return (time.perf_counter() - t0) / (len(frames) * n_bodies) * 1e6

    return _best_of(repeats, once)


def filterpy_cost_us(rec: Recording, repeats: int) -> float | None:
    """One filterpy KalmanFilter (x, y, z and their velocities) per joint, per frame."""
    try:
        from filterpy.common import Q_discrete_white_noise
        from filterpy.kalman import KalmanFilter
    except ImportError:
        return None
    b = rec.bodies[0]

    def make() -> list[KalmanFilter]:
        filters = []
        for _ in range(KINECT_V2.n_joints):
            kf = KalmanFilter(dim_x=6, dim_z=3)
            kf.F = np.eye(6)
            for a in range(3):
                kf.F[a, a + 3] = FRAME_S
            kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
            kf.R *= 0.005**2
            kf.P *= 1.0
            q = Q_discrete_white_noise(dim=2, dt=FRAME_S, var=2.0)
            kf.Q = np.kron(q, np.eye(3))
            filters.append(kf)
        return filters

    def once() -> float:
        filters = make()
        t0 = time.perf_counter()
        for f in range(rec.n_frames):
            for j, kf in enumerate(filters):
                kf.predict()
                z = b.positions[f, j]
                if np.isfinite(z[0]):
                    kf.update(z)
        return (time.perf_counter() - t0) / rec.n_frames * 1e6

    return _best_of(repeats, once)


def offline_rate(method: str, recs: list[Recording], repeats: int) -> float:
    frames = sum(r.n_frames * len(r.bodies) for r in recs)
    clean_many(recs[:1], method)  # compiled (after a source change: ~20 s) before the clock

    def once() -> float:
        t0 = time.perf_counter()
        clean_many(recs, method)
        return time.perf_counter() - t0

    return frames / _best_of(repeats, once)


def vr_send_ms(rec: Recording, repeats: int) -> dict[str, float]:
    """ms per frame of each VR sender's :meth:`send`, best of ``repeats`` passes over ``rec``."""
    from ..sinks.vr import VmcSender, VmtSender, VrchatSender

    pos = rec.bodies[0].positions
    out = {}
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # bound, never read: the kernel
    sink.bind(("127.0.0.1", 0))  # queues what fits and drops the rest
    port = int(sink.getsockname()[1])
    for name, cls in (("VMC", VmcSender), ("VRChat OSC", VrchatSender), ("VMT", VmtSender)):
        sender = cls(("127.0.0.1", port))

        def once(sender: Any = sender) -> float:
            t0 = time.perf_counter()
            for f in range(rec.n_frames):
                sender.send(f / 90, pos[f])
            return (time.perf_counter() - t0) / rec.n_frames * 1000

        out[name] = _best_of(repeats, once)
        sender.close()
    sink.close()
    return out


def memory_over_hour(method: str, hours: float, report_every_min: float) -> list[tuple[float, int]]:
    clip = waving(seconds=20.0, seed=11)
    b = clip.bodies[0]
    live = LivePipeline(method, KINECT_V2)
    n = round(hours * 3600 * 30)
    out = []
    tracemalloc.start()
    every = round(report_every_min * 60 * 30)
    for k in range(n):
        f = k % clip.n_frames
        live.process(k * FRAME_S, {"b0": BodyFrame(b.positions[f], b.states[f])})
        if k % every == 0 or k == n - 1:
            out.append((k * FRAME_S / 60, tracemalloc.get_traced_memory()[0]))
    tracemalloc.stop()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.cost", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer frames and repeats")
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    args = ap.parse_args(argv)
    seconds, repeats = (5.0, 2) if args.quick else (20.0, 5)
    rec = waving(seconds=seconds, seed=3)
    print(f"input: synthetic Kinect v2 body, {rec.n_frames} frames at 30 Hz; best of {repeats}")
    print("\nlive cost, one process() call per frame (µs per body-frame)")
    print(f"{'method':<22}{'1 body':>10}{'6 bodies':>10}")
    one: dict[str, float] = {}
    for m in args.methods:
        if parse_method(m)[0].offline:
            print(f"{m:<22}{'(recordings only, never live)':>30}")
            continue
        one[m] = live_cost_us(m, rec, 1, repeats)
        six = live_cost_us(m, rec, 6, max(1, repeats // 2))
        print(f"{m:<22}{one[m]:>10.1f}{six:>10.1f}")
    if "skelfix" in one and "paper" in one:
        # The default method against the paper's, interleaved so both see the same load.
        pairs = [
            live_cost_us("skelfix", rec, 1, 3) / live_cost_us("paper", rec, 1, 3)
            for _ in range(repeats)
        ]
        print(
            f"skelfix costs {statistics.median(pairs):.2f}x paper per body-frame (median of "
            f"{repeats} interleaved rounds; range {min(pairs):.2f}-{max(pairs):.2f})"
        )
    fp = filterpy_cost_us(rec, 1)
    if fp is None:
        print("filterpy               not installed (pip install filterpy) - no comparison")
    else:
        print(f"{'filterpy (25 KFs)':<22}{fp:>10.1f}")
        # The ratio from interleaved rounds (paper, filterpy, paper, ...): both see the same load.
        ratios = []
        for _ in range(repeats):
            p_us = live_cost_us("paper", rec, 1, 3)
            f_us = filterpy_cost_us(rec, 1)
            assert f_us is not None
            ratios.append(f_us / p_us)
        print(
            f"paper is {statistics.median(ratios):.1f}x cheaper than the filterpy version "
            f"(median of {repeats} interleaved rounds; range {min(ratios):.1f}-"
            f"{max(ratios):.1f})"
        )
    print("\nVR outputs, one body (ms per frame sent; a 90 Hz headset allows 11.1)")
    for name, ms in vr_send_ms(rec, repeats).items():
        print(f"{name:<22}{ms:>10.2f}")
    n_recs = 40 if args.quick else 200
    recs = [waving(seconds=seconds, seed=100 + k) for k in range(n_recs)]
    print(f"\noffline throughput, clean_many over {n_recs} recordings at once (body-frames/s)")
    for m in args.methods:
        print(f"{m:<22}{offline_rate(m, recs, max(1, repeats // 2)):>12,.0f}")
    hours = 0.05 if args.quick else 1.0
    for m in ("paper", "skelfix"):
        print(f"\nmemory of a live '{m}' pipeline over {hours * 60:g} simulated minutes")
        for minute, traced in memory_over_hour(m, hours, 1 if args.quick else 10):
            print(f"  t = {minute:5.1f} min   traced {traced / 1024:8.1f} KiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
