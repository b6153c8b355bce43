"""The inputs of ``skelfix bench``: simulated takes with ground truth, and real recordings.

- ``sim-builtin``: every built-in motion (:mod:`skelfix.performer`), several seeds, several
  camera placements, seen by the simulated Kinect (:mod:`skelfix.simulator`);
- ``sim-cmu``: the CMU BVH files of the data folder, mapped onto Kinect v2 joints, put on the
  floor facing the camera, seen the same way;
- ``real-kinect2``: the real Kinect v2 recordings (Microsoft CSV and NTU files): no ground
  truth, so the metrics that need none plus leave-joint-out.

Seeds: take ``k`` of a source uses performer seed ``k`` and simulator seed ``1000 + 17·k``;
the report's seeds (``BENCH_SEEDS``) are disjoint from the seeds 500+ kept for tuning, and the
tuning takes (:func:`tuning_cases`) use other motions and body heights as well.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..formats import read
from ..frames import WORLD
from ..mapping import to_kinect_v2
from ..performer import MOTIONS, TUNING_MOTIONS, Proportions, perform
from ..recording import Recording
from ..simulator import CAMERAS, observe
from ..skeleton import KINECT_V2

__all__ = [
    "BENCH_SEEDS",
    "TUNING_SEEDS",
    "SimCase",
    "cmu_ground_truth",
    "real_recordings",
    "sim_cases",
    "tuning_cases",
]

BENCH_SEEDS = (0, 1, 2)
TUNING_SEEDS = (500, 501, 502)


@dataclass
class SimCase:
    dataset: str
    name: str
    observation: Recording
    truth: Recording


def cmu_ground_truth(path: Path) -> Recording:
    """A CMU BVH file as Kinect v2 ground truth on the floor, first facing −Z, at the origin."""
    rec = to_kinect_v2(read(path))
    pos = rec.bodies[0].positions.copy()
    j = KINECT_V2.index
    left = pos[0, j("HipLeft")] - pos[0, j("HipRight")]
    facing = np.cross(left, [0.0, 1.0, 0.0])
    yaw = np.arctan2(facing[0], facing[2])  # heading of the first frame, about +Y
    turn = np.pi - yaw  # to face −Z
    c, s = np.cos(turn), np.sin(turn)
    x = c * pos[..., 0] + s * pos[..., 2]
    z = -s * pos[..., 0] + c * pos[..., 2]
    pos = np.stack([x, pos[..., 1], z], axis=-1)
    feet = pos[:, [j("AnkleLeft"), j("AnkleRight")], 1].min()
    pos[..., 1] += 0.07 - feet
    pos[..., 0] -= pos[0, j("SpineBase"), 0]
    pos[..., 2] -= pos[0, j("SpineBase"), 2]
    rec.bodies[0].positions = pos
    rec.meta = dict(rec.meta, frame=WORLD)
    return rec


def _takes(seeds: tuple[int, ...], cameras: list[str]) -> list[tuple[int, str]]:
    return [(s, c) for s in seeds for c in cameras]


def sim_cases(
    data_dir: Path | None, *, quick: bool, seeds: tuple[int, ...] = BENCH_SEEDS
) -> list[SimCase]:
    cams = ["front"] if quick else list(CAMERAS)
    seeds = seeds[:1] if quick else seeds
    seconds = 8.0 if quick else 20.0
    out: list[SimCase] = []
    for motion in MOTIONS:
        for seed, cam in _takes(seeds, cams):
            gt = perform(motion, seconds=seconds, seed=seed)
            obs, truth = observe(gt, camera=CAMERAS[cam], seed=1000 + 17 * seed)
            out.append(SimCase("sim-builtin", f"{motion}/{cam}/s{seed}", obs, truth))
    bvh_dir = data_dir / "cmu_mocap_bvh" if data_dir else None
    if bvh_dir and bvh_dir.is_dir():
        for path in sorted(bvh_dir.glob("*.bvh")):
            gt = cmu_ground_truth(path)
            for seed, cam in _takes(seeds, cams):
                obs, truth = observe(gt, camera=CAMERAS[cam], seed=1000 + 17 * seed)
                out.append(SimCase("sim-cmu", f"{path.stem}/{cam}/s{seed}", obs, truth))
    return out


def tuning_cases(seconds: float = 20.0) -> list[SimCase]:
    """The takes settings are tuned on: :data:`~skelfix.performer.TUNING_MOTIONS` (never in
    the report) at :data:`TUNING_SEEDS`, every camera, body heights 1.55–1.90 m."""
    out: list[SimCase] = []
    for motion in TUNING_MOTIONS:
        for k, seed in enumerate(TUNING_SEEDS):
            height = 1.55 + 0.35 * k / max(len(TUNING_SEEDS) - 1, 1)
            gt = perform(motion, seconds=seconds, seed=seed, proportions=Proportions(height))
            for cam in CAMERAS:
                obs, truth = observe(gt, camera=CAMERAS[cam], seed=1000 + 17 * seed)
                out.append(SimCase("tuning", f"{motion}/{cam}/s{seed}", obs, truth))
    return out


def real_recordings(data_dir: Path | None) -> list[tuple[str, Recording]]:
    if data_dir is None:
        return []
    files = sorted((data_dir / "kinect2_msft_labanotation").glob("*.csv"))
    files += sorted(data_dir.glob("ntu_*/*.skeleton"))
    return [(p.name, read(p)) for p in files]
