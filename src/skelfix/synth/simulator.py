"""A single Kinect v2 seeing a ground-truth body: what the camera would report.

:func:`observe` takes ground truth (Kinect v2 joints in the ``WORLD`` frame, any rate) and
returns the simulated observation in Kinect camera space at ~30 Hz, plus the ground truth at
the observed frames in the same frame, so every metric compares like with like. The faults it
adds, each seeded and set by :class:`SimParams`:

- **camera placement** (:class:`Camera`): height, distance and lateral offset from the
  performer's start, aimed at the pelvis (so tilted down);
- **noise**: shaped as the shared real Kinect v2 files show it (:mod:`skelfix.synth.calibration`,
  a tracked joint's frame-to-frame second difference: median 0.9–8.7 mm, 99th percentile
  61–235 mm): a little white noise, a slow error that changes smoothly, and rare "pops" — a
  joint put off by a centimetre or two for a couple of frames; all growing with depth, larger
  for hands and feet and larger still for hand tips and thumbs; a shoulder's or hip's shared
  in part with the trunk joint it hangs from (``girdle_share``: the real files' shoulder and
  hip bones keep their length as independent errors would not let them);
- **placement**: a constant offset per joint and take — where the camera puts a joint is not
  the joint's centre, and not the same on the left as on the right (the shared real files'
  limb bones differ left from right by 1.6–8 %, shoulder and hip bones by 2–40 %), most at
  the shoulders and hips, then elbows, wrists and knees (``placement_factor``);
- **foot placement**: the camera turns some feet's ankle-to-foot step about the vertical, for
  the whole take, and shortens it (the shared real files, per foot and take,
  :func:`~skelfix.synth.calibration.foot_turns`: 17 of 24 feet within 20 degrees of straight, four
  turned 74–100 degrees, steps 35–138 mm against the body's ~100) — a slow error too;
- **proportion drift**: a slow Ornstein–Uhlenbeck bias per joint, so bone lengths wander;
- **occlusion** (by its own body and by other people in the room): each joint's line of sight
  from the camera is tested against capsules around the torso, head and limb segments not
  attached to it; an occluded limb joint or head becomes ``Inferred`` (or, in a share of
  occlusion runs, ``NotTracked``), and its reported position is wrong but plausible: it leaves
  the last measurement smoothly and drifts off by a few centimetres (the real files: a median
  jump of 6–53 mm where an inferred run ends, inferred bones 0.78–1.19 of their tracked
  length). A leg outside the camera's view hangs straight down at its length, the foot
  forward, as the real legs-out-of-view file shows. An occluded **trunk** joint (spine, neck,
  hips) stays ``Tracked``, as the real files show (0 % inferred in every shared take with the
  body in view), but its position wanders off by a slowly varying error
  (``occluded_trunk_error_m``) while hidden;
- **flicker**: short ``Inferred`` runs on hands, hand tips and thumbs even when visible (real
  Kinect v2 files show them);
- **left/right swaps** while the body is side-on to the camera;
- **dropped frames** and **timestamp jitter**.

The calibration of these defaults against the shared real Kinect v2 recordings is in
:mod:`skelfix.synth.calibration`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError, RecordingError
from ..model.frames import CAMERA, WORLD
from ..model.recording import Body, Recording, State
from ..model.skeleton import KINECT_V2
from .occlusion import occluded, occluded_by

__all__ = ["CAMERAS", "Camera", "SimParams", "observe"]


FloatArray = npt.NDArray[np.float64]


_J = KINECT_V2.index


_N = KINECT_V2.n_joints


@dataclass(frozen=True)
class Camera:
    """Where the camera stands relative to the performer's mean pelvis (metres, degrees).

    ``distance_m`` in front of the performer (on the −Z side of ``WORLD``), ``height_m`` above
    the floor, ``offset_m`` to the side (+X), ``yaw_deg`` extra turn of the camera about Y.
    """

    distance_m: float = 2.5
    height_m: float = 1.0
    offset_m: float = 0.0
    yaw_deg: float = 0.0
    #: the height (m) of the point the camera aims at, above the performer's mean pelvis place
    aim_height_m: float = 0.9

    def __post_init__(self) -> None:
        if not 0.5 <= self.distance_m <= 6.0:
            raise ConfigError(f"camera distance must be 0.5-6 m, got {self.distance_m}")
        if not 0.1 <= self.height_m <= 3.0:
            raise ConfigError(f"camera height must be 0.1-3 m, got {self.height_m}")

    def pose(self, target: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(rotation ``(3, 3)`` world→camera, camera position ``(3,)``) aimed at ``target``."""
        pos = np.array([self.offset_m, self.height_m, target[2] - self.distance_m])
        z = target - pos
        yaw = np.radians(self.yaw_deg)
        z = np.array(
            [
                z[0] * np.cos(yaw) + z[2] * np.sin(yaw),
                z[1],
                -z[0] * np.sin(yaw) + z[2] * np.cos(yaw),
            ]
        )
        z = z / np.linalg.norm(z)
        x = np.cross([0.0, 1.0, 0.0], z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return np.stack([x, y, z]), pos


CAMERAS: dict[str, Camera] = {
    "front": Camera(2.5, 1.0, 0.0),
    "near-low": Camera(1.8, 0.8, 0.3),
    "far-high": Camera(3.3, 1.2, -0.4),
}


@dataclass(frozen=True)
class SimParams:
    """The simulated camera's faults (metres, seconds, per-frame probabilities)."""

    rate_hz: float = 30.0
    noise_m: float = 0.0004  # white noise per axis at 2 m for a torso joint
    #: "pops": a joint put off for a few frames now and then (rate per frame, mean frames, std
    #: per axis m), the rare jumps of the real files' heavy-tailed frame-to-frame changes
    pop_rate: float = 0.02
    pop_mean_frames: float = 2.0
    pop_m: float = 0.012
    corr_noise_m: float = 0.003  # slowly correlated noise per axis
    corr_tau_s: float = 0.25
    noise_per_m: float = 0.6  # relative growth of noise per metre of depth beyond 2 m
    bias_m: float = 0.004  # proportion drift: per-axis bias std
    bias_tau_s: float = 1.5
    #: a constant offset per joint and take, per-axis std (m): the camera's own placement;
    #: ``placement_factor`` scales it per joint (shoulders and hips, which the real files show
    #: most unlike left from right, most)
    placement_m: float = 0.005
    #: the share of feet, per foot and take, that the camera turns about the vertical, and how
    #: far (degrees, inwards; the step then kept to this share of its length, at random). The
    #: others keep their step: the placement and noise of ankle and foot already spread a
    #: straight foot's angle by a median 6 degrees (the real files' 20 plain feet: 7.5)
    foot_far_share: float = 0.2
    foot_far_deg: tuple[float, float] = (50.0, 100.0)
    foot_far_keep: tuple[float, float] = (0.4, 1.0)
    occlusion_margin_m: float = 0.03
    not_tracked_share: float = 0.02  # of occlusion runs (the shared real files have none)
    flicker_rate: float = 0.01  # per frame, start of a flicker run on a hand/tip/thumb
    flicker_mean_frames: float = 4.0
    swap_yaw_deg: float = 60.0  # side-on beyond this angle from facing the camera
    swap_rate: float = 0.03  # per side-on frame, start of a swap run
    swap_mean_frames: float = 12.0
    drop_rate: float = 0.01
    time_jitter_s: float = 0.002
    #: σ (m, per axis) of the error of a trunk joint that is hidden but still reported tracked
    occluded_trunk_error_m: float = 0.025
    #: the error of an ``Inferred`` guess (a joint hidden in the picture): it starts at zero
    #: where the joint was last measured and grows towards this std per axis (m) with time
    #: constant ``inferred_tau_s``; each run's scale is log-normal with log-σ ``inferred_spread``
    #: (calibrated on the shared real files: the bone's jump where a run ends)
    inferred_error_m: float = 0.02
    inferred_tau_s: float = 0.3
    inferred_spread: float = 0.7
    #: a field of view (horizontal, vertical degrees; Kinect v2's depth camera: 70.6, 60):
    #: joints outside it are inferred. Off (None) in the benchmark's takes until the simulator
    #: is recalibrated with it; the floor-fit scenarios (legs out of view) turn it on.
    fov_deg: tuple[float, float] | None = None
    extremity_factor: dict[str, float] = field(default_factory=lambda: {
        "Hand": 2.4, "Wrist": 1.5, "Foot": 1.8, "Ankle": 1.4, "HandTip": 3.8, "Thumb": 3.8,
    })  # fmt: skip
    #: how much of a shoulder's or hip's frame-to-frame error (white, correlated and pops) it
    #: shares with its trunk joint (SpineShoulder, SpineBase; a correlation): the camera fits a
    #: girdle with the trunk it hangs from, so the two move together and the short bone
    #: between them keeps its length better than two independent errors would let it.
    #: Calibrated on the shared real files' shoulder and hip bone CV, median 3.81 %: the
    #: plain takes' 7.00 with independent errors, 5.34 / 4.35 / 3.83 / 3.21 at 0.5 / 0.7 /
    #: 0.8 / 0.9; their limb bones' 3.64 -> 3.67 against the real files' 4.14
    girdle_share: float = 0.8
    placement_factor: dict[str, float] = field(default_factory=lambda: {
        "Shoulder": 4.0, "Hip": 4.0, "Elbow": 2.0, "Wrist": 2.0, "Knee": 2.0,
    })  # fmt: skip

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ConfigError(f"rate_hz must be positive, got {self.rate_hz}")
        for name in ("noise_m", "corr_noise_m", "bias_m", "placement_m", "drop_rate",
                     "flicker_rate"):  # fmt: skip
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be >= 0")
        if not 0 <= self.girdle_share < 1:
            raise ConfigError(f"girdle_share must be in [0, 1), got {self.girdle_share}")
        if not 0 <= self.foot_far_share <= 1:
            raise ConfigError(f"foot_far_share must be in [0, 1], got {self.foot_far_share}")

    def without_fast_faults(self) -> SimParams:
        """This camera with its fast faults off — white noise, pops, flicker and left/right
        swaps — and the rest kept: placement, drift, correlated noise, occlusion and its guesses.
        Every fault's random draws are made all the same, so a take seen by both cameras with
        one seed has the same slow error (the guesses for hidden joints are drawn anew: which
        joints are hidden changes with the flicker). What raw output scores on it is what a
        filter that took out every fast fault and nothing else would score."""
        return replace(self, noise_m=0.0, pop_rate=0.0, flicker_rate=0.0, swap_rate=0.0)


#: (girdle joint, the trunk joint it hangs from): their fast errors share SimParams.girdle_share
_GIRDLE_TRUNKS = [(_J(g + side), _J(t))
                  for g, t in (("Shoulder", "SpineShoulder"), ("Hip", "SpineBase"))
                  for side in ("Left", "Right")]  # fmt: skip


#: joints the real Kinect keeps reporting Tracked when something hides them
_TRUNK = [_J(n) for n in ("SpineBase", "SpineMid", "SpineShoulder", "Neck", "HipLeft", "HipRight")]


_FLICKER = [
    _J(n)
    for n in (
        "HandLeft",
        "HandRight",
        "HandTipLeft",
        "HandTipRight",
        "ThumbLeft",
        "ThumbRight",
        "WristLeft",
        "WristRight",
    )
]


def _resample(
    gt: Recording, rate_hz: float, rng: np.random.Generator, p: SimParams
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.intp]]:
    """Camera frame times (with drops and jitter) and the ground truth at them."""
    t0, t1 = gt.times[0], gt.times[-1]
    n = int(np.floor((t1 - t0) * rate_hz)) + 1
    grid = t0 + np.arange(n) / rate_hz
    keep = rng.random(n) >= p.drop_rate
    keep[0] = True
    idx = np.flatnonzero(keep)
    times = grid[idx] + rng.normal(size=idx.size) * p.time_jitter_s
    times = np.maximum.accumulate(np.maximum(times, grid[idx] - 0.5 / rate_hz))
    return times, _at(gt, grid[idx]), idx


def _at(gt: Recording, times: FloatArray) -> FloatArray:
    """The first body of ``gt`` linearly interpolated at ``times`` (held at the ends)."""
    pos = gt.bodies[0].positions
    src = np.interp(times, gt.times, np.arange(gt.n_frames))
    lo = np.floor(src).astype(int)
    hi = np.minimum(lo + 1, gt.n_frames - 1)
    w = (src - lo)[:, None, None]
    return np.asarray(pos[lo] * (1 - w) + pos[hi] * w)


def _ou(
    rng: np.random.Generator,
    n: int,
    shape: tuple[int, ...],
    sigma: float,
    tau: float,
    dt: float,
    *,
    from_zero: bool = False,
) -> FloatArray:
    """Ornstein–Uhlenbeck noise ``(n, *shape)``: stationary std ``sigma``, time constant ``tau``
    (``from_zero``: starting at 0 instead of in the stationary spread)."""
    a = np.exp(-dt / tau) if tau > 0 else 0.0
    out = np.empty((n, *shape))
    out[0] = 0.0 if from_zero else rng.normal(size=shape) * sigma
    kick = rng.normal(size=(n, *shape)) * sigma * np.sqrt(1 - a * a)
    for k in range(1, n):
        out[k] = a * out[k - 1] + kick[k]
    return out


def _smooth_ou(
    rng: np.random.Generator, n: int, shape: tuple[int, ...], sigma: float, tau: float, dt: float
) -> FloatArray:
    """:func:`_ou` through a first-order low-pass of the same time constant, scaled back to
    std ``sigma``: a slow error that changes smoothly from frame to frame (a plain OU's steps
    are a random walk's, ~0.5 σ per frame at τ = 0.25 s: ten times the real files' typical
    frame-to-frame change).

    The low-pass starts at the OU's first value shrunk to the low-passed spread,
    √(1 + a²)/(1 + a) of it: a camera that has been running, within 7 % of ``sigma`` from the
    first frame. Started at the OU's value itself, the error began at 1.41 ``sigma`` and took
    about 3 τ to settle, so that every take's first seconds, where a body's lengths are
    learnt, were seen worse than the rest (no extra draw: the other faults stay as they were)."""
    x = _ou(rng, n, shape, sigma, tau, dt)
    a = np.exp(-dt / tau) if tau > 0 else 0.0
    out = np.empty_like(x)
    out[0] = x[0] * (np.sqrt(1 + a * a) / (1 + a))
    for k in range(1, n):
        out[k] = a * out[k - 1] + (1 - a) * x[k]
    return np.asarray(out * ((1 + a) / np.sqrt(1 + a * a)))


def _pops(rng: np.random.Generator, n: int, p: SimParams) -> FloatArray:
    """``(n, J, 3)``: each joint now and then put off by a constant displacement for a few
    frames (``pop_rate`` per frame, ``pop_mean_frames`` long, ``pop_m`` per axis): the real
    files' frame-to-frame changes are tiny most of the time with rare jumps, not Gaussian."""
    on = _runs(rng, n, _N, p.pop_rate, p.pop_mean_frames)
    disp = rng.normal(size=(n, _N, 3)) * p.pop_m
    start = on & ~np.vstack([np.zeros((1, _N), dtype=bool), on[:-1]])
    first = np.maximum.accumulate(np.where(start, np.arange(n)[:, None], 0), axis=0)
    return np.asarray(disp[first, np.arange(_N)] * on[..., None])


def _runs(
    rng: np.random.Generator, n: int, m: int, start_p: FloatArray | float, mean_len: float
) -> npt.NDArray[np.bool_]:
    """``(n, m)`` bool: runs that start with probability ``start_p`` per frame."""
    starts = rng.random((n, m)) < start_p
    on = np.zeros((n, m), dtype=bool)
    remaining = np.zeros(m, dtype=int)
    lengths = rng.geometric(1.0 / max(mean_len, 1.0), size=(n, m))
    for k in range(n):
        remaining = np.where((remaining == 0) & starts[k], lengths[k], remaining)
        on[k] = remaining > 0
        remaining = np.maximum(remaining - 1, 0)
    return on


def _facing_yaw(truth: FloatArray) -> FloatArray:
    """Angle (rad) between the body's facing direction and the direction to the camera."""
    left = truth[:, _J("HipLeft")] - truth[:, _J("HipRight")]
    facing = np.cross(left, np.array([0.0, 1.0, 0.0]))  # person's front, camera frame
    to_cam = -truth[:, _J("SpineBase")]
    f2 = facing[:, [0, 2]]
    c2 = to_cam[:, [0, 2]]
    cosang = np.sum(f2 * c2, -1) / np.maximum(
        np.linalg.norm(f2, axis=-1) * np.linalg.norm(c2, axis=-1), 1e-9
    )
    return np.asarray(np.arccos(np.clip(cosang, -1, 1)))


#: joints that hang in the rest pose when the camera cannot see them at all (outside its view):
#: the bone points down (knees, ankles) or forward along the floor (feet)
_HANG = {_J(n): "down" for n in ("KneeLeft", "KneeRight", "AnkleLeft", "AnkleRight")}


_HANG.update({_J("FootLeft"): "forward", _J("FootRight"): "forward"})


def _hang(rng: np.random.Generator, seg: slice, j: int, par: int, truth: FloatArray,
          obs: FloatArray, down: FloatArray, dt: float) -> None:  # fmt: skip
    """A leg joint out of the picture, as a Kinect guesses it: its true bone length from its
    parent's reported place, straight down (or, a foot, forward along the floor) a few degrees
    off, with a slow wobble. In place."""
    length = np.linalg.norm(truth[seg, j] - truth[seg, par], axis=-1)
    if _HANG[j] == "down":
        d = np.broadcast_to(down, (length.size, 3))
    else:  # the body's front: across the hips and up
        left = truth[seg, _J("HipLeft")] - truth[seg, _J("HipRight")]
        d = np.cross(left, -down)
    tilt = rng.normal(size=3) * 0.15  # one lean per run: ~8° from the rest direction
    d = d / np.linalg.norm(d, axis=-1, keepdims=True) + tilt
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    wobble = _ou(rng, length.size, (3,), 0.004, 0.5, dt)
    obs[seg, j] = obs[seg, par] + d * length[:, None] + wobble


def _hide(rng: np.random.Generator, hidden: npt.NDArray[np.bool_], occ: npt.NDArray[np.bool_],
          outside: npt.NDArray[np.bool_], truth: FloatArray, obs: FloatArray,
          states: npt.NDArray[np.int8], p: SimParams, down: FloatArray) -> None:  # fmt: skip
    """Each run of hidden frames of a joint, parent before child: lost (NaN, ``not_tracked``;
    occluded runs only, at ``not_tracked_share``), or ``inferred``: a leg out of the picture
    hangs (:func:`_hang`); any other joint keeps its reported offset from its parent's
    reported place plus an error that starts at zero and grows towards ``inferred_error_m``
    per axis (time constant ``inferred_tau_s``; each run's scale log-normal with log-σ
    ``inferred_spread``). In place."""
    dt = 1.0 / p.rate_hz
    seen = obs.copy()  # each joint's offset from its parent as the camera would measure it
    for j in KINECT_V2.order():
        col = hidden[:, j]
        if not col.any():
            continue
        par = max(KINECT_V2.parents[j], 0)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], col.astype(int), [0]])))
        for start, end in zip(edges[::2], edges[1::2], strict=True):
            seg = slice(start, end)
            if occ[seg, j].any() and rng.random() < p.not_tracked_share:
                states[seg, j] = State.NOT_TRACKED
                obs[seg, j] = np.nan
                continue
            states[seg, j] = State.INFERRED
            if j in _HANG and outside[seg, j].all():
                _hang(rng, seg, j, par, truth, obs, down, dt)
                continue
            scale = p.inferred_error_m * np.exp(rng.normal() * p.inferred_spread)
            # From zero: the guess leaves the last measurement smoothly.
            err = _ou(rng, end - start + 1, (3,), scale, p.inferred_tau_s, dt, from_zero=True)[1:]
            base = obs[seg, par] - seen[seg, par] if par != j else 0.0
            obs[seg, j] = seen[seg, j] + base + err


def observe(
    gt: Recording,
    *,
    camera: Camera | None = None,
    params: SimParams | None = None,
    seed: int = 0,
    others: Sequence[Recording] = (),
) -> tuple[Recording, Recording]:
    """Simulate a Kinect v2 observing ``gt``; returns (observation, ground truth at its frames).

    Both are in Kinect camera space (``meta["frame"] == CAMERA``), at the observation's
    timestamps; the ground truth's joints are all tracked, the observation's carry the states the
    simulated camera gave. ``others``: more people in the room (one body each, same world, same
    clock), seen too and hiding each other's joints; the performer is always body 0.
    """
    for rec in (gt, *others):
        if rec.topology is not KINECT_V2 or len(rec.bodies) != 1:
            raise RecordingError("observe needs one body of Kinect v2 joints per recording "
                                 "(map BVH files first)")  # fmt: skip
        if rec.meta.get("frame", WORLD) != WORLD:
            raise RecordingError("observe needs ground truth in the world frame (floor at y = 0)")
    cam_p = camera or Camera()
    p = params or SimParams()
    rng = np.random.default_rng(seed)
    times, truth_w, src_idx = _resample(gt, p.rate_hz, rng, p)
    sensor_t = gt.times[0] + src_idx / p.rate_hz  # the true frame times
    target = truth_w[:, _J("SpineBase")].mean(axis=0)  # the middle of where the performer goes
    target[1] = cam_p.aim_height_m
    rot, cpos = cam_p.pose(target)
    truths = [np.einsum("ij,tkj->tki", rot, w - cpos)
              for w in (truth_w, *(_at(o, sensor_t) for o in others))]  # fmt: skip
    seen = []
    for k, truth in enumerate(truths):
        blockers = [x for i, x in enumerate(truths) if i != k]
        seen.append(_see(rng, truth, blockers, p, rot @ np.array([0.0, -1.0, 0.0])))
    return _recordings(gt, seen, src_idx, times, truths, seed, cam_p, rot, cpos, p)


def _turned_feet(
    rng: np.random.Generator, truth: FloatArray, p: SimParams, down: FloatArray
) -> FloatArray:
    """``(F, J, 3)``: the change of the feet where the camera turns a foot's step from its
    ankle about the vertical (``down``: the world's down in camera space), for the whole take,
    and shortens it (:class:`SimParams`' ``foot_far_*``)."""
    out = np.zeros_like(truth)
    up = -down / np.linalg.norm(down)
    for side, inward in (("Left", -1.0), ("Right", 1.0)):
        if not rng.random() < p.foot_far_share:
            continue
        angle = inward * rng.uniform(*p.foot_far_deg)
        keep = rng.uniform(*p.foot_far_keep)
        foot, ankle = _J("Foot" + side), _J("Ankle" + side)
        step = truth[:, foot] - truth[:, ankle]
        c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
        along = (step @ up)[:, None] * up  # Rodrigues' turn about ``up``
        turned = along + c * (step - along) + s * np.cross(up, step)
        out[:, foot] = along + keep * (turned - along) - step
    return out


def _see(
    rng: np.random.Generator,
    truth: FloatArray,
    blockers: list[FloatArray],
    p: SimParams,
    down: FloatArray,
) -> tuple[FloatArray, npt.NDArray[np.int8], npt.NDArray[np.bool_], FloatArray]:
    """One body as the camera reports it: (positions, states, swapped frames, slow error);
    ``down``: the world's down in camera space. The slow error ``(F, J, 3)`` is the part of
    every joint's error that changes over seconds or not at all (the camera's placement of the
    joint and its drift), whatever else happens to the joint."""
    n = truth.shape[0]
    dt = 1.0 / p.rate_hz
    # Noise, growing with depth, larger at the extremities.
    factor = np.ones(_N)
    for part, f in p.extremity_factor.items():
        for side in ("Left", "Right"):
            factor[_J(part + side)] = f
    depth = truth[..., 2]
    scale = factor[None, :] * (1 + p.noise_per_m * np.clip(depth - 2.0, -1.0, None))
    noise = rng.normal(size=truth.shape) * p.noise_m
    noise += _smooth_ou(rng, n, (_N, 3), p.corr_noise_m, p.corr_tau_s, dt)
    noise += _pops(rng, n, p)
    keep = np.sqrt(1.0 - p.girdle_share**2)  # the mix keeps each joint's own spread
    for girdle, trunk in _GIRDLE_TRUNKS:
        noise[:, girdle] = p.girdle_share * noise[:, trunk] + keep * noise[:, girdle]
    bias = _smooth_ou(rng, n, (_N, 3), p.bias_m, p.bias_tau_s, dt)
    place = np.full(_N, p.placement_m)
    for part, f in p.placement_factor.items():
        for side in ("Left", "Right"):
            place[_J(part + side)] *= f
    # The same all take long; from a stream of its own, so the other faults stay as they were.
    bias += rng.spawn(1)[0].normal(size=(_N, 3)) * place[:, None]
    bias += _turned_feet(rng.spawn(1)[0], truth, p, down)
    obs = truth + noise * scale[..., None] + bias
    states = np.full((n, _N), State.TRACKED, dtype=np.int8)
    # Occlusion (by its own body and by the others): inferred (or lost) runs, with wrong but
    # plausible positions.
    occ = occluded(truth, p.occlusion_margin_m)
    for other in blockers:
        occ |= occluded_by(truth, other, p.occlusion_margin_m)
    flick = np.zeros((n, _N), dtype=bool)
    flick[:, _FLICKER] = _runs(rng, n, len(_FLICKER), p.flicker_rate, p.flicker_mean_frames)
    outside = np.zeros((n, _N), dtype=bool)
    if p.fov_deg is not None:
        half = np.radians(np.asarray(p.fov_deg)) / 2
        outside |= truth[..., 2] < 0.3
        outside |= np.abs(np.arctan2(truth[..., 0], truth[..., 2])) > half[0]
        outside |= np.abs(np.arctan2(truth[..., 1], truth[..., 2])) > half[1]
    # Hidden trunk joints in the picture: still "tracked", somewhat off.
    stay = np.zeros((n, _N), dtype=bool)
    stay[:, _TRUNK] = occ[:, _TRUNK] & ~outside[:, _TRUNK]
    if stay.any():
        wander = _smooth_ou(rng, n, (_N, 3), p.occluded_trunk_error_m, 0.5, dt)
        obs[stay] += wander[stay]
    occ &= ~stay
    hidden = occ | flick | outside
    mirror = np.asarray(KINECT_V2.mirror())
    _hide(rng, hidden, occ, outside, truth, obs, states, p, down)
    # Left/right swaps while side-on.
    side_on = np.degrees(_facing_yaw(truth)) > p.swap_yaw_deg
    swap = _runs(rng, n, 1, np.where(side_on, p.swap_rate, 0.0)[:, None], p.swap_mean_frames)[:, 0]
    swap &= side_on
    if swap.any():
        obs[swap] = obs[swap][:, mirror]
        states[swap] = states[swap][:, mirror]
    return obs, states, swap, bias


#: the simulated bodies' tracking ids (Kinect v2 style), the performer's first
BODY_IDS = tuple(str(72057594037927936 + k) for k in range(6))


def _recordings(gt: Recording,
                seen: list[tuple[FloatArray, npt.NDArray[np.int8], npt.NDArray[np.bool_],
                                 FloatArray]],
                src_idx: npt.NDArray[np.intp], times: FloatArray, truths: list[FloatArray],
                seed: int, cam_p: Camera, rot: FloatArray, cpos: FloatArray,
                p: SimParams) -> tuple[Recording, Recording]:  # fmt: skip
    """The observation and the ground truth at its frames, as recordings."""
    n = len(times)
    bodies, truth_bodies = [], []
    for k, ((obs, states, swap, slow), truth) in enumerate(zip(seen, truths, strict=True)):
        body = Body(id=BODY_IDS[k], positions=obs, states=states, present=np.ones(n, dtype=bool))
        body.extras["swapped"] = swap
        body.extras["source_frame"] = src_idx
        body.extras["slow_error"] = slow
        bodies.append(body)
        tb = Body(
            id=body.id,
            positions=truth,
            states=np.full((n, _N), State.TRACKED, dtype=np.int8),
            present=np.ones(n, dtype=bool),
        )
        tb.extras["source_frame"] = src_idx
        truth_bodies.append(tb)
    meta = {
        "format": "simulated",
        "source": f"{gt.meta.get('source', 'ground truth')}",
        "frame": CAMERA,
        "units": "m",
        "frame_rate_hz": p.rate_hz,
        "has_states": True,
        "seed": seed,
        "camera": cam_p,
        # The camera's true pose in the ground truth's world (floor y = 0): for checks only.
        "camera_rotation": rot,
        "camera_position": cpos,
    }
    observation = Recording(times=times, topology=KINECT_V2, bodies=bodies, meta=meta)
    truth_rec = Recording(
        times=times, topology=KINECT_V2, bodies=truth_bodies, meta=dict(meta, format="ground-truth")
    )
    return observation, truth_rec
