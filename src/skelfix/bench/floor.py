"""The floor and gravity fit against a known camera pose: ``python -m skelfix.bench.floor``.

Simulated takes where the camera's pose is known (tilts 0–25°, heights 0.6–2.2 m; a person
standing, sitting on a chair, with the legs out of the field of view, walking about), cleaned
with ``skelfix`` and fed to :class:`skelfix.scene.room.FloorEstimator` as the live service feeds it.
For each: the fitted tilt's error (the angle between the fitted and the true up, degrees), the
height's error (cm), the fit's source and confidence. The real recordings have no floor truth;
``tests/test_floor.py`` checks them against the body's own axis.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from ..methods.base import FloatArray
from ..model.recording import Recording
from ..pipeline import clean
from ..scene.room import FloorEstimator
from ..synth.performer import perform
from ..synth.simulator import Camera, SimParams, observe

__all__ = ["FloorCase", "fit_floor", "floor_cases", "main"]


@dataclass
class FloorCase:
    name: str
    observation: Recording
    up: FloatArray  # true up in camera space
    height_m: float  # true camera height above the floor

    @property
    def tilt_deg(self) -> float:
        return float(np.degrees(np.arctan2(-self.up[2], self.up[1])))


def fit_floor(rec: Recording, method: str = "skelfix") -> FloorEstimator:
    """The floor fitted over a whole recording, every body, as the live service would."""
    cleaned = clean(rec, method) if method != "raw" else rec
    floor = FloorEstimator(capacity=100_000)
    for f in range(cleaned.n_frames):
        for b in cleaned.bodies:
            if b.present[f]:
                floor.add(b.positions[f], b.states[f])
    floor.fit()
    return floor


#: (scenario, motion, camera distance m, camera height m, field of view on)
_SCENARIOS = [
    ("standing", "arm-raise", 2.5, 0.9, False),
    ("standing", "arm-raise", 2.5, 0.6, False),
    ("standing", "shoulder-stretch", 3.0, 1.4, False),
    ("standing", "arm-raise", 2.5, 1.8, False),
    ("standing", "quad-stretch", 3.0, 2.2, False),
    ("sitting", "seated", 2.5, 1.0, False),
    ("sitting", "seated", 2.8, 1.8, False),
    ("legs out of view", "arm-raise", 1.2, 1.3, True),
    ("legs out of view", "shoulder-stretch", 1.0, 1.0, True),
    ("walking about", "walk-circle", 3.2, 1.6, False),
]


def floor_cases(seconds: float = 12.0, seed: int = 11) -> list[FloorCase]:
    """The simulated takes with their true camera pose."""
    out = []
    for k, (scene, motion, dist, height, fov) in enumerate(_SCENARIOS):
        gt = perform(motion, seconds=seconds, seed=seed + k)
        params = SimParams(fov_deg=(70.6, 60.0) if fov else None)
        obs, _ = observe(gt, camera=Camera(dist, height), params=params, seed=seed + k)
        rot = np.asarray(obs.meta["camera_rotation"])
        cpos = np.asarray(obs.meta["camera_position"])
        name = f"{scene}: {motion}, camera {dist:g} m away, {height:g} m high"
        out.append(FloorCase(name, obs, rot @ np.array([0.0, 1.0, 0.0]), float(cpos[1])))
    return out


def errors(case: FloorCase, floor: FloorEstimator) -> tuple[float, float]:
    """(tilt error degrees: angle between fitted and true up; height error m, signed)."""
    n = floor.floor.normal
    cos = float(np.clip(np.dot(n, case.up), -1.0, 1.0))
    return float(np.degrees(np.arccos(cos))), floor.height_m - case.height_m


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=12.0)
    args = ap.parse_args(argv)
    print("| scenario | true tilt ° | true height m | tilt error ° | height error cm | source "
          "| confidence |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---|---:|")
    for case in floor_cases(args.seconds):
        floor = fit_floor(case.observation)
        tilt_err, h_err = errors(case, floor)
        fit = floor.floor
        print(f"| {case.name} | {case.tilt_deg:.1f} | {case.height_m:.2f} | {tilt_err:.2f} | "
              f"{h_err * 100:+.1f} | {fit.source} | {fit.confidence:.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
