"""A small seeded synthetic Kinect v2 recording: a person waving, seen from the front.

Used by ``skelfix example`` and by tests that need a recording without files. It is *not* the
ground-truth simulator (that models occlusion, bias and swaps); it only gives plausible joints
with per-joint noise and a few inferred and missing joints.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from ..model.frames import CAMERA
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V2

__all__ = ["REST_OFFSETS_M", "waving"]

# Joint offsets from the parent in a relaxed standing pose, metres, person facing -Z (the camera).
# Left is -X in camera space for a person facing the camera.
REST_OFFSETS_M: dict[str, tuple[float, float, float]] = {
    "SpineBase": (0.0, 0.0, 0.0),
    "SpineMid": (0.0, 0.27, 0.0),
    "SpineShoulder": (0.0, 0.21, 0.0),
    "Neck": (0.0, 0.07, 0.0),
    "Head": (0.0, 0.13, 0.0),
    "ShoulderLeft": (-0.17, -0.03, 0.0),
    "ElbowLeft": (-0.04, -0.26, 0.0),
    "WristLeft": (0.0, -0.25, 0.0),
    "HandLeft": (0.0, -0.08, 0.0),
    "HandTipLeft": (0.0, -0.06, 0.0),
    "ThumbLeft": (0.03, -0.05, -0.02),
    "HipLeft": (-0.08, -0.02, 0.0),
    "KneeLeft": (0.0, -0.42, 0.0),
    "AnkleLeft": (0.0, -0.40, 0.0),
    "FootLeft": (0.0, -0.05, -0.10),
}
for _name, (_x, _y, _z) in list(REST_OFFSETS_M.items()):
    if _name.endswith("Left"):
        REST_OFFSETS_M[_name.replace("Left", "Right")] = (-_x, _y, _z)


def _rot_z(angle: npt.NDArray[Any]) -> npt.NDArray[Any]:
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros((*angle.shape, 3, 3))
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1], r[..., 2, 2] = c, -s, s, c, 1.0
    return r


def waving(
    seconds: float = 4.0, rate_hz: float = 30.0, seed: int = 0, distance_m: float = 2.5
) -> Recording:
    """A standing person raising the right arm and waving, with noise, Kinect v2 topology."""
    rng = np.random.default_rng(seed)
    n = max(2, round(seconds * rate_hz))
    t = np.arange(n) / rate_hz
    topo = KINECT_V2
    local = np.zeros((n, topo.n_joints, 3))
    for name, off in REST_OFFSETS_M.items():
        local[:, topo.index(name)] = off
    # Right upper arm raised sideways, forearm waving about the elbow.
    raise_angle = np.clip(t / 1.5, 0, 1) * 1.3
    wave = raise_angle / 1.3 * 0.5 * np.sin(2 * np.pi * 1.2 * t)
    arm = _rot_z(raise_angle)
    fore = _rot_z(raise_angle + 1.0 * raise_angle / 1.3 + wave)
    for name in ("ElbowRight",):
        local[:, topo.index(name)] = np.einsum("tij,j->ti", arm, REST_OFFSETS_M[name])
    for name in ("WristRight", "HandRight", "HandTipRight", "ThumbRight"):
        local[:, topo.index(name)] = np.einsum("tij,j->ti", fore, REST_OFFSETS_M[name])
    pos = np.zeros_like(local)
    root = np.array([0.0, -0.2, distance_m])
    sway = 0.01 * np.sin(2 * np.pi * 0.3 * t)
    for j in topo.order():
        p = topo.parents[j]
        pos[:, j] = (
            (root + np.stack([sway, 0 * t, 0 * t], -1)) if p < 0 else pos[:, p] + local[:, j]
        )
    noise_m = np.full(topo.n_joints, 0.004)
    for name in (
        "HandLeft",
        "HandRight",
        "HandTipLeft",
        "HandTipRight",
        "ThumbLeft",
        "ThumbRight",
        "FootLeft",
        "FootRight",
    ):
        noise_m[topo.index(name)] = 0.010
    pos = pos + rng.normal(size=pos.shape) * noise_m[None, :, None]
    states = np.full((n, topo.n_joints), State.TRACKED, dtype=np.int8)
    flicker = rng.random((n, topo.n_joints)) < 0.03
    states[flicker] = State.INFERRED
    gone = rng.random((n, topo.n_joints)) < 0.005
    states[gone] = State.NOT_TRACKED
    pos[gone] = np.nan
    body = Body(
        id="72057594037931101", positions=pos, states=states, present=np.ones(n, dtype=bool)
    )
    return Recording(
        times=t,
        topology=topo,
        bodies=[body],
        meta={
            "format": "synthetic",
            "source": f"waving(seed={seed})",
            "frame": CAMERA,
            "units": "m",
            "frame_rate_hz": rate_hz,
            "has_states": True,
        },
    )
