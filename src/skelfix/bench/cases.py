"""The inputs of ``skelfix bench``: simulated takes with ground truth, and real recordings.

- ``sim-builtin``: every built-in motion (:mod:`skelfix.synth.performer`), several seeds, several
  camera placements, seen by the simulated Kinect (:mod:`skelfix.synth.simulator`);
- ``sim-cmu``: the CMU BVH files of the data folder, mapped onto Kinect v2 joints with their
  recorded proportions (the mapping's own joint placement puts the legs 1.19 of the averages'
  share against the trunk, the real Kinect v2 files 0.79), put on the floor facing the camera,
  seen the same way;
- ``sim-unusual``: bodies far from the middle of the simulator's people (long legs and short
  arms, a 1.2 m child, broad with long arms, 1.98 m tall), four built-in motions, seen from the
  front;
- ``sim-upper``: legs out of view, as with a seated user or a camera close to the body (the
  simulated camera's field of view on, aimed at the chest from near), every built-in motion and
  ``seated``;
- ``sim-side2``: two people facing each other, seen side-on (as in NTU's two-person takes): the
  near person hides the far one's arms, the far arm of each is behind its own body;
- ``sim-crossing``: someone crossing between the camera and the performer, back and forth;
- ``real-kinect2``: the real Kinect v2 recordings (Microsoft CSV and NTU files): no ground
  truth, so the metrics that need none plus leave-joint-out.

Seeds: take ``k`` of a source uses performer seed ``k`` and a simulator seed of its own
(:func:`camera_seed`: from ``k``, its group, motion and camera, so that no two takes share the
camera's draws); the report's seeds (``BENCH_SEEDS``) are disjoint from the seeds 500+ kept
for tuning, and the tuning takes (:func:`tuning_cases`) use other motions and body heights as
well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from zlib import crc32

import numpy as np

from ..formats import read
from ..model.frames import WORLD
from ..model.mapping import to_kinect_v2
from ..model.recording import Recording
from ..model.skeleton import KINECT_V2
from ..synth.performer import (
    MOTIONS,
    SCENARIO_MOTIONS,
    TUNING_MOTIONS,
    Proportions,
    perform,
)
from ..synth.simulator import CAMERAS, Camera, SimParams, observe

__all__ = [
    "BENCH_SEEDS",
    "SCENARIOS",
    "TUNING_SEEDS",
    "SimCase",
    "camera_seed",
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
    #: the same take seen by the camera without its fast faults
    #: (:meth:`~skelfix.synth.simulator.SimParams.without_fast_faults`), where asked for
    quiet: Recording | None = None


def camera_seed(dataset: str, name: str, seed: int) -> int:
    """The simulator's seed for the take ``name`` of ``dataset`` with performer ``seed``: its
    own, so that no two takes share the camera's draws (noise, pops, the slow error). Until
    this, every take of a seed had simulator seed ``1000 + 17·seed``: all 18 tuning takes of a
    seed, and all of a report seed, had one and the same slow error (correlation 1.000), so
    that three draws stood behind each group's figures. ``crc32``, not ``hash``: the same in
    every process."""
    entropy = [1000 + 17 * seed, crc32(f"{dataset}/{name}".encode())]
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def _case(dataset: str, name: str, gt: Recording, camera: Camera, params: SimParams | None,
          seed: int, others: Sequence[Recording] = (), quiet: bool = False) -> SimCase:  # fmt: skip
    """``gt`` (performer ``seed``) seen by ``camera``, and with ``quiet`` by the same camera
    without its fast faults too (the same draws)."""
    cam_seed = camera_seed(dataset, name, seed)
    obs, truth = observe(gt, camera=camera, params=params, seed=cam_seed, others=others)
    if not quiet:
        return SimCase(dataset, name, obs, truth)
    calm = (params or SimParams()).without_fast_faults()
    twin = observe(gt, camera=camera, params=calm, seed=cam_seed, others=others)[0]
    return SimCase(dataset, name, obs, truth, twin)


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


def _person(height_m: float | None, seed: int) -> Proportions:
    """The simulated performer of the takes of ``seed``: one person, with their own segment
    proportions and (``height_m`` None) height (the same person for every motion and camera
    of that seed)."""
    return Proportions.person(height_m, seed=7000 + seed)


#: the ``sim-unusual`` bodies: (name, height m or None to draw, child, segment factors)
UNUSUAL_BODIES: tuple[tuple[str, float | None, bool, dict[str, float]], ...] = (
    ("long-legs", None, False, {"thigh": 1.15, "shin": 1.15, "upper_arm": 0.87, "forearm": 0.87}),
    ("child", 1.2, True, {}),
    ("broad", None, False, {"shoulder_w": 1.15, "hip_w": 1.12, "upper_arm": 1.13,
                            "forearm": 1.13}),
    ("tall", 1.98, False, {}),
)  # fmt: skip
UNUSUAL_MOTIONS = ("arm-raise", "squat", "walk-circle", "jab")


def unusual_cases(seconds: float, seeds: tuple[int, ...], quiet: bool = False) -> list[SimCase]:
    """The ``sim-unusual`` takes (:data:`UNUSUAL_BODIES` doing :data:`UNUSUAL_MOTIONS`)."""
    out: list[SimCase] = []
    for b, (name, height, child, factors) in enumerate(UNUSUAL_BODIES):
        for seed in seeds:
            base = Proportions.person(height, seed=7300 + 10 * b + seed, child=child)
            scale = {k: v * factors.get(k, 1.0) for k, v in base.scale.items()}
            prop = Proportions(base.height_m, scale)
            for motion in UNUSUAL_MOTIONS:
                gt = perform(motion, seconds=seconds, seed=seed, proportions=prop)
                out.append(_case("sim-unusual", f"{motion}/{name}/s{seed}", gt, CAMERAS["front"],
                                 None, seed + 60 * b, quiet=quiet))  # fmt: skip
    return out


def _takes(seeds: tuple[int, ...], cameras: list[str]) -> list[tuple[int, str]]:
    return [(s, c) for s in seeds for c in cameras]


def placed(gt: Recording, yaw_deg: float, dx: float = 0.0, dz: float = 0.0) -> Recording:
    """``gt`` turned by ``yaw_deg`` about +Y around its first pelvis place, then moved."""
    pos = gt.bodies[0].positions.copy()
    j0 = pos[0, KINECT_V2.index("SpineBase")].copy()
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    x, z = pos[..., 0] - j0[0], pos[..., 2] - j0[2]
    pos[..., 0] = c * x + s * z + j0[0] + dx
    pos[..., 2] = -s * x + c * z + j0[2] + dz
    body = gt.bodies[0].take(slice(None))
    body.positions = pos
    return Recording(gt.times.copy(), gt.topology, [body], dict(gt.meta))


def _crossing(gt: Recording, depth_m: float, span_m: float, period_s: float) -> Recording:
    """``gt``'s body ``depth_m`` nearer the camera (−Z), sliding across ±``span_m`` and back."""
    out = placed(gt, 0.0, dz=-depth_m)
    phase = 2 * np.pi * (gt.times - gt.times[0]) / period_s
    out.bodies[0].positions[..., 0] += (span_m * np.sin(phase))[:, None]
    return out


#: the scenarios beyond the open floor: per data set, the cameras (name → camera, simulator
#: settings) and how the room is filled (the others beside the performer)
FOV = (70.6, 60.0)  # Kinect v2's depth camera, degrees
SCENARIOS: dict[str, dict[str, tuple[Camera, SimParams]]] = {
    "sim-upper": {
        "near": (Camera(1.2, 1.25, 0.0, aim_height_m=1.25), SimParams(fov_deg=FOV)),
        "desk": (Camera(1.0, 1.0, 0.2, aim_height_m=1.15), SimParams(fov_deg=FOV)),
    },
    "sim-side2": {
        "front": (Camera(3.0, 1.0), SimParams(fov_deg=FOV)),
        "diagonal": (Camera(3.0, 1.1, 1.5), SimParams(fov_deg=FOV)),
    },
    "sim-crossing": {
        "front": (Camera(2.8, 1.0), SimParams(fov_deg=FOV)),
        "near-low": (Camera(2.2, 0.8, 0.3), SimParams(fov_deg=FOV)),
    },
}


def scenario_cases(
    seconds: float,
    seeds: tuple[int, ...],
    quick: bool,
    *,
    tuning: bool = False,
    quiet: bool = False,
) -> list[SimCase]:
    """The :data:`SCENARIOS` takes: every built-in motion (and ``seated`` with the legs out of
    view), at the report's seeds; ``tuning``: the tuning motions instead (data set names
    prefixed ``tuning-``), the people around them doing built-in motions; ``quiet``: each
    with its quiet twin."""
    out: list[SimCase] = []
    names = list(MOTIONS)
    for ds, cameras in SCENARIOS.items():
        # Walking a circle leaves a near camera's view altogether: not an upper-body take.
        motions = (
            list(TUNING_MOTIONS)
            if tuning
            else [m for m in names if m != "walk-circle"] + list(SCENARIO_MOTIONS)
            if ds == "sim-upper"
            else names
        )
        for mi, motion in enumerate(motions):
            for seed in seeds:
                gt = perform(motion, seconds=seconds, seed=seed, proportions=_person(None, seed))
                others: list[Recording] = []
                if ds == "sim-side2":  # face to face, 1.1 m apart, side-on to the camera
                    partner = perform(names[(mi + 1) % len(names)], seconds=seconds,
                                      seed=seed + 40,
                                      proportions=_person(None, seed + 40))  # fmt: skip
                    gt = placed(gt, 90.0)
                    others = [placed(partner, -90.0, dx=1.1)]
                elif ds == "sim-crossing":
                    walker = perform(names[(mi + 2) % len(names)], seconds=seconds,
                                     seed=seed + 80,
                                     proportions=_person(None, seed + 80))  # fmt: skip
                    others = [_crossing(walker, 1.0, 1.6, 7.0)]
                for cam, (camera, params) in list(cameras.items())[: 1 if quick else None]:
                    label = f"tuning-{ds[4:]}" if tuning else ds
                    out.append(_case(label, f"{motion}/{cam}/s{seed}", gt, camera, params,
                                     seed, others, quiet))  # fmt: skip
    return out


def sim_cases(
    data_dir: Path | None,
    *,
    quick: bool,
    seeds: tuple[int, ...] = BENCH_SEEDS,
    quiet: bool = False,
) -> list[SimCase]:
    """The report's simulated takes; with ``quiet`` each one's quiet twin too
    (:attr:`SimCase.quiet`)."""
    cams = ["front"] if quick else list(CAMERAS)
    seeds = seeds[:1] if quick else seeds
    seconds = 8.0 if quick else 20.0
    out: list[SimCase] = []
    for motion in MOTIONS:
        for seed, cam in _takes(seeds, cams):
            gt = perform(motion, seconds=seconds, seed=seed, proportions=_person(None, seed))
            out.append(_case("sim-builtin", f"{motion}/{cam}/s{seed}", gt, CAMERAS[cam], None,
                             seed, quiet=quiet))  # fmt: skip
    out += scenario_cases(seconds, seeds, quick, quiet=quiet)
    out += unusual_cases(seconds, seeds, quiet=quiet)
    bvh_dir = data_dir / "cmu_mocap_bvh" if data_dir else None
    if bvh_dir and bvh_dir.is_dir():
        for path in sorted(bvh_dir.glob("*.bvh")):
            gt = cmu_ground_truth(path)
            for seed, cam in _takes(seeds, cams):
                out.append(_case("sim-cmu", f"{path.stem}/{cam}/s{seed}", gt, CAMERAS[cam],
                                 None, seed, quiet=quiet))  # fmt: skip
    return out


def tuning_cases(seconds: float = 20.0, *, scenarios: bool = False) -> list[SimCase]:
    """The takes settings are tuned on: :data:`~skelfix.synth.performer.TUNING_MOTIONS` (never in
    the report) at :data:`TUNING_SEEDS`, every camera, body heights 1.55–1.90 m; with
    ``scenarios`` also those motions in the :data:`SCENARIOS`."""
    out: list[SimCase] = []
    for motion in TUNING_MOTIONS:
        for k, seed in enumerate(TUNING_SEEDS):
            height = 1.55 + 0.35 * k / max(len(TUNING_SEEDS) - 1, 1)
            gt = perform(motion, seconds=seconds, seed=seed, proportions=_person(height, seed))
            for cam in CAMERAS:
                out.append(_case("tuning", f"{motion}/{cam}/s{seed}", gt, CAMERAS[cam], None,
                                 seed))  # fmt: skip
    if scenarios:
        out += scenario_cases(seconds, TUNING_SEEDS, False, tuning=True)
    return out


def real_recordings(data_dir: Path | None) -> list[tuple[str, Recording]]:
    if data_dir is None:
        return []
    files = sorted((data_dir / "kinect2_msft_labanotation").glob("*.csv"))
    files += sorted(data_dir.glob("ntu_*/*.skeleton"))
    return [(p.name, read(p)) for p in files]
