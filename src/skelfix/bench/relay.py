"""Viewers through relays over NATS: ``python -m skelfix.bench.relay`` (needs a NATS server).

One room (``serve --nats``, frames sent over UDP at 30 Hz), its viewers split over 1 and 2
``skelfix relay`` processes, 20 and 200 WebSocket clients in this process, same run: frames/s
per client, ingest→viewer latency p50/p99 (one clock: the sender's time travels in the
frame), bytes per room per second on NATS. Everything on this machine (2 cores shared by the
camera service, the relays, NATS and the clients).
"""

from __future__ import annotations

import argparse

from .live import measure

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.relay", description=__doc__)
    ap.add_argument("--bodies", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--nats", default="nats://127.0.0.1:4222")
    args = ap.parse_args(argv)
    print(f"{args.bodies} bodies at 30 Hz, {args.seconds:g} s per run\n")
    print("| clients | relays | frames/s per client | p50 ms | p99 ms | room B/s on NATS |")
    print("|---:|---:|---:|---:|---:|---:|")
    for clients in (20, 200):
        for relays in (1, 2):
            r = measure(args.bodies, 30.0, args.seconds, clients, "skelfix", relays, args.nats)
            print(f"| {clients} | {relays} | {r['fps_per_client']:.1f} | {r['p50_ms']:.1f} | "
                  f"{r['p99_ms']:.1f} | {r['room_bytes_per_s']:.0f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
