"""What a 90 Hz headset would show between 30 Hz camera frames: ``python -m skelfix.bench.display``.

Simulated takes whose ground truth is sampled at 90 Hz (the performer at 120 Hz, interpolated,
in camera space). For every display frame, what would be rendered from the frames received so
far, by

- (a) **per-joint extrapolation**, the viewer before: each joint continues the velocity of its
  last two frames, for at most 0.1 s;
- (b) **the method's motion model** (the chosen path): the last frame's positions and the
  method's own velocities as the wire carries them (mm, 4 cm/s steps), predicted by the
  client's equations (:func:`skelfix.server.feed.predict`, the lengths kept as the viewer
  keeps them, :func:`~skelfix.server.feed.track_lengths`) — also without quantisation, as
  :meth:`skelfix.pipeline.LivePipeline.sample` gives it;
- (c) the **offline** ``skelfix clean --rate 90`` result (whole take, never live): the floor.

Figures: MPJPE against the 90 Hz truth, bone-length CV of the rendered frames (median and worst
bone), the lag that best aligns the rendered motion with the truth's, and the bytes per second a
body costs on the wire.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from ..methods.base import FloatArray
from ..model.metrics import lag_ms
from ..model.recording import Recording
from ..model.skeleton import KINECT_V2
from ..pipeline import BodyFrame, LivePipeline, clean
from ..server.feed import (
    POSITION_UNIT_M,
    VELOCITY_UNIT_M_S,
    ViewBody,
    encode_frame,
    predict,
    track_lengths,
)
from ..synth.performer import perform
from ..synth.simulator import observe

__all__ = ["main", "render_paths"]

RATE_HZ = 90.0
MAX_PREDICT_S = 0.1
_PARENTS = list(KINECT_V2.parents)


@dataclass
class Take:
    name: str
    observation: Recording
    grid: FloatArray  # display times
    truth: FloatArray  # (G, J, 3) camera space


def _take(motion: str, seed: int, seconds: float) -> Take:
    gt = perform(motion, seconds=seconds, seed=seed, rate_hz=120.0)
    obs, _ = observe(gt, seed=seed)
    rot = np.asarray(obs.meta["camera_rotation"])
    cpos = np.asarray(obs.meta["camera_position"])
    t0 = float(obs.times[0])
    grid = t0 + np.arange(int(np.floor((obs.times[-1] - t0) * RATE_HZ)) + 1) / RATE_HZ
    world = gt.bodies[0].positions
    flat = world.reshape(len(gt.times), -1)
    at = np.stack([np.interp(grid, gt.times, flat[:, k]) for k in range(flat.shape[1])], -1)
    truth = np.einsum("ij,tkj->tki", rot, at.reshape(len(grid), -1, 3) - cpos)
    return Take(f"{motion}/s{seed}", obs, grid, truth)


def _q(a: FloatArray, unit: float, lim: int) -> FloatArray:
    return np.asarray(np.clip(np.rint(a / unit), -lim, lim) * unit)


def render_paths(take: Take, method: str = "skelfix") -> dict[str, FloatArray]:
    """Rendered joints ``(G, J, 3)`` on the display grid by each path (module docstring)."""
    obs, grid = take.observation, take.grid
    body = obs.bodies[0]
    live = LivePipeline(method)
    g = len(grid)
    out = {k: np.full((g, 25, 3), np.nan) for k in ("extrapolation", "motion", "motion-exact")}
    prev: tuple[float, FloatArray] | None = None
    lengths: FloatArray | None = None
    c = 0
    n = obs.n_frames
    for f in range(n):
        t = float(obs.times[f])
        cleaned = live.push(t, {"b": BodyFrame(body.positions[f], body.states[f])})["b"].positions
        model, vel = live.motion()["b"]
        wire_pos = _q(cleaned, POSITION_UNIT_M, 32767)
        wire_vel = _q(vel, VELOCITY_UNIT_M_S, 127)
        lengths = track_lengths(lengths, wire_pos, _PARENTS)
        end = float(obs.times[f + 1]) if f + 1 < n else np.inf
        while c < g and grid[c] < t:
            c += 1
        while c < g and grid[c] < end:
            dt = min(grid[c] - t, MAX_PREDICT_S)
            out["motion"][c] = predict(wire_pos, model, wire_vel, _PARENTS, dt, lengths)
            out["motion-exact"][c] = live.sample(t + dt)["b"]
            p = wire_pos
            if prev is not None and 0 < t - prev[0] < 0.2:
                p = wire_pos + (wire_pos - prev[1]) / (t - prev[0]) * dt
            out["extrapolation"][c] = p
            c += 1
        prev = (t, wire_pos)
    offline = clean(obs, method, rate=RATE_HZ).bodies[0].positions
    out["offline --rate 90"] = offline[:g]
    return out


def _bone_cv(pos: FloatArray) -> tuple[float, float]:
    cvs = []
    for p, c in KINECT_V2.bones:
        length = np.linalg.norm(pos[:, c] - pos[:, p], axis=-1)
        length = length[np.isfinite(length)]
        if len(length) > 10:
            cvs.append(float(np.std(length) / np.mean(length)))
    return float(np.median(cvs)) * 100, float(np.max(cvs)) * 100


def wire_rate_bytes_s(take: Take) -> float:
    """Bytes per second of one body on the wire (frame headers included)."""
    body = take.observation.bodies[0]
    total = 0
    for f in range(take.observation.n_frames):
        view = ViewBody(1, "b", np.nan_to_num(body.positions[f]), body.positions[f],
                        body.states[f], np.zeros(25, np.uint8), 2, np.zeros((25, 3)),
                        detail=f % 3 == 0)  # fmt: skip
        total += len(encode_frame(0.0, f, [view]))
    return total / float(take.observation.duration)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=12.0)
    ap.add_argument("--method", default="skelfix")
    args = ap.parse_args(argv)
    takes = [_take(m, s, args.seconds) for m in ("arm-raise", "squat", "walk-circle")
             for s in (0, 1)]  # fmt: skip
    rows: dict[str, list[tuple[float, float, float, float]]] = {}
    for take in takes:
        settle = take.grid >= take.grid[0] + 1.5  # past the lengths' warm-up
        for path, pos in render_paths(take, args.method).items():
            err = np.linalg.norm(pos - take.truth, axis=-1)[settle]
            med, worst = _bone_cv(pos[settle])
            lag = lag_ms(pos[settle], take.truth[settle], take.grid[settle])
            rows.setdefault(path, []).append((float(np.nanmean(err)) * 1000, med, worst, lag))
    print(
        f"{len(takes)} simulated takes ({args.seconds:g} s each), method {args.method}, "
        f"display at {RATE_HZ:g} Hz, from 1.5 s on"
    )
    print("| path | MPJPE mm | bone CV median % | bone CV worst % | lag ms |")
    print("|---|---:|---:|---:|---:|")
    for path, vals in rows.items():
        a = np.asarray(vals)
        print(f"| {path} | {a[:, 0].mean():.2f} | {a[:, 1].mean():.3f} | {a[:, 2].max():.3f} | "
              f"{a[:, 3].mean():.1f} |")  # fmt: skip
    print(
        f"wire: {wire_rate_bytes_s(takes[0]) / 1000:.2f} kB/s for one body (motion every frame, "
        "detail every third, headers included)"
    )


if __name__ == "__main__":
    main()
