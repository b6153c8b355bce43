"""A procedural performer: ground-truth Kinect v2 joints for built-in exercises, no files needed.

The body is a kinematic stick figure with settable proportions (:class:`Proportions`, scaled
from the standing height). A motion is a function of time giving a handful of angles (torso
lean, per arm: abduction, flexion, elbow bend; per leg: hip flexion, abduction, knee bend) and
the pelvis's place and heading; forward kinematics turns them into the 25 Kinect v2 joints.
Pelvis height is set each frame so that the lower ankle stays at ankle height above the floor.

Frame (``meta["frame"] == WORLD``): metres, +Y up, the floor at y = 0, the performer at the
origin facing −Z (towards a camera on the −Z side), so their left is −X, as in Kinect camera
space. ``walk-circle`` walks a circle centred on the origin and so turns side-on to the camera.

Motions (:data:`MOTIONS`; the paper's exercises first): ``shoulder-stretch`` (shoulder
posterior stretch: one arm drawn across the chest by the other, sides alternating),
``quad-stretch`` (quadriceps stretch: standing on one leg, the other heel pulled to the
buttock, sides alternating), ``arm-raise`` (both arms raised sideways overhead and lowered),
``squat``, ``walk-circle``, then ``sit-to-stand`` and ``side-lunge`` (two more
rehabilitation exercises, UI-PRMD's m05 and m04) and ``jab`` (shadow boxing: fast straight
punches, the wrists at up to 2.9 m/s as in the real files' fastest takes). Each is
deterministic in time; ``seed`` varies tempo and amplitude by a few percent so that several
seeds are several takes. :data:`TUNING_MOTIONS`
(``turn-in-place``, ``march``, ``reach-across``, ``lunge-wave``, ``desk-swivel``, ``pace-turn``,
``throw``) are never in the benchmark: the methods' settings are tuned on them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..model.frames import WORLD
from ..model.recording import Body, Recording, State
from ..model.rotations import bend_direction
from ..model.rotations import unit_rows as _unit
from ..model.skeleton import KINECT_V2

__all__ = [
    "MOTIONS",
    "SCENARIO_MOTIONS",
    "TUNING_MOTIONS",
    "Pose",
    "Proportions",
    "perform",
    "person_scale",
]

FloatArray = npt.NDArray[np.float64]
_J = KINECT_V2.index


#: each segment's length over the standing height, adult averages
_RATIOS = {
    "spine_low": 0.155, "spine_high": 0.12, "neck": 0.04, "head": 0.075,
    "shoulder_w": 0.10, "upper_arm": 0.155, "forearm": 0.145, "hand": 0.045,
    "hand_tip": 0.035, "thumb": 0.035, "hip_w": 0.05, "thigh": 0.24, "shin": 0.23, "foot": 0.075,
    "ankle_h": 0.04,
}  # fmt: skip
#: The simulator's own people, drawn apart from any method's assumptions. The centre: each
#: segment as a Kinect v2 measures people against the adult averages above (its joints put the
#: limbs short against its trunk and the hips and shoulders narrow), the median over the 12
#: bodies of the shared real files (:func:`skelfix.synth.calibration.segment_shares`, checked
#: by ``test_simulator``); segments not listed: the averages'.
CAMERA_SHARES = {
    "spine_low": 1.02, "spine_high": 0.98, "neck": 0.97, "head": 0.96, "shoulder_w": 0.90,
    "upper_arm": 0.86, "forearm": 0.80, "hand": 0.77, "hand_tip": 0.98, "thumb": 1.25,
    "hip_w": 0.77, "thigh": 0.79, "shin": 0.85, "foot": 0.78,
}  # fmt: skip
#: each person's segments around that centre: every segment its own normal factor of this
#: spread (a standard deviation, as a fraction), clipped at ``1 ± PEOPLE_CLIP``; left and right
#: alike. Wider than people are (anthropometric tables put limb segments' shares of stature
#: within a few per cent) so that no method can lean on the centre
PEOPLE_SPREAD = 0.07
PEOPLE_CLIP = 0.15
#: standing heights (m) the simulator's adults and children are drawn from, evenly
ADULT_HEIGHTS_M = (1.5, 2.0)
CHILD_HEIGHTS_M = (1.1, 1.4)


@dataclass(frozen=True)
class Proportions:
    """Segment lengths in metres, by default scaled from ``height_m`` (adult averages)."""

    height_m: float = 1.75
    scale: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not 1.0 <= self.height_m <= 2.3:
            raise ConfigError(f"height_m must be a human height in metres, got {self.height_m}")

    @classmethod
    def person(cls, height_m: float | None, seed: int, *, child: bool = False) -> Proportions:
        """One person of ``height_m`` (None: drawn from :data:`ADULT_HEIGHTS_M`, or
        :data:`CHILD_HEIGHTS_M` for a ``child``), each segment their own
        (:func:`person_scale` of ``seed``). People differ from the averages (and from each
        other) segment by segment, so a body built from one table alone would hand any method
        that assumes it the exact answer."""
        if height_m is None:
            lo, hi = CHILD_HEIGHTS_M if child else ADULT_HEIGHTS_M
            height_m = float(np.random.default_rng(seed + 1_000_003).uniform(lo, hi))
        return cls(height_m, person_scale(seed))

    def length(self, name: str) -> float:
        return _RATIOS[name] * self.height_m * self.scale.get(name, 1.0)


def person_scale(seed: int) -> dict[str, float]:
    """One body's segments, each its share of the adult averages: its centre
    (:data:`CAMERA_SHARES`) times a normal factor of :data:`PEOPLE_SPREAD` clipped at
    :data:`PEOPLE_CLIP`, drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    scale = {}
    for name in sorted(_RATIOS):
        factor = np.clip(rng.normal(1.0, PEOPLE_SPREAD), 1 - PEOPLE_CLIP, 1 + PEOPLE_CLIP)
        scale[name] = float(CAMERA_SHARES.get(name, 1.0) * factor)
    return scale


@dataclass
class Pose:
    """Angles (radians) per frame, ``(T,)`` each; left and right limbs separately."""

    n: int
    lean: FloatArray = field(init=False)
    yaw: FloatArray = field(init=False)
    x: FloatArray = field(init=False)
    z: FloatArray = field(init=False)
    arm_abd: dict[str, FloatArray] = field(init=False)
    arm_flex: dict[str, FloatArray] = field(init=False)
    arm_cross: dict[str, FloatArray] = field(init=False)
    elbow: dict[str, FloatArray] = field(init=False)
    hip_flex: dict[str, FloatArray] = field(init=False)
    hip_abd: dict[str, FloatArray] = field(init=False)
    knee: dict[str, FloatArray] = field(init=False)

    def __post_init__(self) -> None:
        z = np.zeros(self.n)
        self.lean, self.yaw, self.x, self.z = z.copy(), z.copy(), z.copy(), z.copy()
        for name in ("arm_abd", "arm_flex", "arm_cross", "elbow", "hip_flex", "hip_abd", "knee"):
            setattr(self, name, {"Left": z.copy(), "Right": z.copy()})
        for side in ("Left", "Right"):
            self.arm_abd[side][:] = np.radians(8)
            self.elbow[side][:] = np.radians(10)


def _smooth_step(u: FloatArray) -> FloatArray:
    c: FloatArray = np.clip(u, 0.0, 1.0)
    step: FloatArray = c * c * (3 - 2 * c)
    return step


def _cycle(t: FloatArray, period: float) -> tuple[FloatArray, FloatArray]:
    """(phase 0..1 within a cycle of ``period`` s, side 0/1 alternating per cycle)."""
    return (t % period) / period, (t // period) % 2


def _hold_cycle(t: FloatArray, period: float) -> tuple[FloatArray, FloatArray]:
    """(amount 0..1 of a move-hold-release cycle, side 0/1 alternating per cycle)."""
    phase, side = _cycle(t, period)
    amount = _smooth_step(phase / 0.2) * (1 - _smooth_step((phase - 0.75) / 0.2))
    return amount, side


def _shoulder_stretch(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    amount, side = _hold_cycle(t, 6.0 / tempo)
    for s, (a, b) in enumerate((("Left", "Right"), ("Right", "Left"))):
        on = amount * (side == s)
        pose.arm_flex[a] += on * np.radians(90) * amp
        pose.arm_cross[a] += on * np.radians(45) * amp
        pose.elbow[a] += on * np.radians(5)
        pose.arm_flex[b] += on * np.radians(60) * amp
        pose.arm_cross[b] += on * np.radians(25) * amp
        pose.elbow[b] += on * np.radians(95)


def _quad_stretch(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    amount, side = _hold_cycle(t, 7.0 / tempo)
    for s, leg in enumerate(("Left", "Right")):
        on = amount * (side == s)
        pose.knee[leg] += on * np.radians(140) * amp
        pose.hip_flex[leg] -= on * np.radians(10)
        pose.arm_flex[leg] -= on * np.radians(35)
        pose.elbow[leg] += on * np.radians(60)
        other = "Right" if leg == "Left" else "Left"
        pose.arm_abd[other] += on * np.radians(35)
    pose.lean += amount * np.radians(5)


def _arm_raise(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    u = 0.5 - 0.5 * np.cos(2 * np.pi * t * tempo / 4.0)
    for side in ("Left", "Right"):
        pose.arm_abd[side] += u * np.radians(160) * amp


def _squat(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    u = 0.5 - 0.5 * np.cos(2 * np.pi * t * tempo / 4.0)
    for side in ("Left", "Right"):
        pose.hip_flex[side] += u * np.radians(95) * amp
        pose.knee[side] += u * np.radians(115) * amp
        pose.arm_flex[side] += u * np.radians(85)
        pose.hip_abd[side] += u * np.radians(8)
    pose.lean += u * np.radians(35) * amp


def _walk_circle(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    radius, speed = 1.1, 0.9 * tempo  # m, m/s
    angle = speed * t / radius
    pose.x[:] = radius * np.sin(angle)
    pose.z[:] = -radius * np.cos(angle)
    # Facing the way they walk: a yaw of -pi/2 - angle turns the body's front onto the path's
    # direction of travel, (cos angle, sin angle) in x, z (angle + pi/2, as it was, walked them
    # forwards, sideways and backwards by turns). They turn through side-on twice a lap.
    pose.yaw[:] = -np.pi / 2 - angle
    gait = 2 * np.pi * t * tempo / 1.1
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        swing = np.sin(gait + (0 if sign > 0 else np.pi))
        pose.hip_flex[side] += np.radians(25) * amp * swing
        pose.knee[side] += (
            np.radians(55) * amp * np.clip(-np.cos(gait + (0 if sign > 0 else np.pi)), 0, 1) ** 2
        )
        pose.arm_flex[side] -= np.radians(20) * amp * swing
        pose.elbow[side] += np.radians(15)


def _sit_to_stand(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    """Stands up from a chair and sits down again (a rehabilitation exercise: UI-PRMD's m05):
    seated with thighs level, leaning forward most as the weight leaves the seat, the arms
    reaching forward for balance while seated."""
    standing, _ = _hold_cycle(t, 5.0 / tempo)
    seated = 1.0 - standing
    for side in ("Left", "Right"):
        pose.hip_flex[side] += seated * np.radians(90) * amp
        pose.knee[side] += seated * np.radians(90) * amp
        pose.hip_abd[side] += np.radians(6)
        pose.arm_flex[side] += seated * np.radians(55) + np.radians(10)
        pose.elbow[side] += np.radians(15)
    pose.lean += np.radians(8) * seated + np.radians(30) * amp * np.sin(np.pi * standing)


def _side_lunge(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    """Steps out to one side into a lunge on that leg, the other straight, and back; sides in
    turn (UI-PRMD's m04), the arms held forward."""
    amount, side = _hold_cycle(t, 5.0 / tempo)
    for s, (leg, other) in enumerate((("Left", "Right"), ("Right", "Left"))):
        on = amount * (side == s)
        pose.hip_abd[leg] += on * np.radians(30) * amp
        pose.hip_flex[leg] += on * np.radians(55) * amp
        pose.knee[leg] += on * np.radians(80) * amp
        pose.hip_abd[other] += on * np.radians(22) * amp
        pose.x += on * 0.25 * amp * (-1.0 if leg == "Left" else 1.0)
    for arm in ("Left", "Right"):
        pose.arm_flex[arm] += amount * np.radians(70)
        pose.elbow[arm] += np.radians(20)
    pose.lean += amount * np.radians(20) * amp


def _jab(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    """Shadow boxing: a guard (fists before the chin), and a fast straight punch from one side,
    then the other, every 0.8 s; out in a fifth of a second and back in a third (the shared real
    files' fastest takes, NTU's punching, move the wrists at up to 2-3 m/s)."""
    phase, side = _cycle(t, 0.8 / tempo)
    out = np.where(phase < 0.25, _ease(phase / 0.25), 1.0 - _ease((phase - 0.25) / 0.4))
    for s, arm in enumerate(("Left", "Right")):
        on = out * (side == s)
        pose.arm_flex[arm] += np.radians(55) + on * np.radians(35) * amp
        pose.arm_cross[arm] += np.radians(20) - on * np.radians(10)
        pose.elbow[arm] += np.radians(115) - on * np.radians(110) * amp
        pose.yaw += on * np.radians(12) * (1 if s else -1)
    for leg in ("Left", "Right"):
        pose.knee[leg] += np.radians(15)
        pose.hip_flex[leg] += np.radians(8)
    pose.lean += np.radians(10)


def _turn_in_place(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    # Turns slowly to side-on one way, back, then the other way; the arms keep moving.
    pose.yaw[:] = np.radians(100) * amp * np.sin(2 * np.pi * t * tempo / 9.0)
    u = 0.5 - 0.5 * np.cos(2 * np.pi * t * tempo / 3.0)
    pose.arm_abd["Left"] += u * np.radians(70)
    pose.arm_flex["Right"] += u * np.radians(80)
    pose.elbow["Right"] += u * np.radians(70)
    pose.hip_flex["Left"] += 0.3 * u * np.radians(30)


def _march(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    gait = 2 * np.pi * t * tempo / 1.2
    for side, phase in (("Left", 0.0), ("Right", np.pi)):
        lift = np.clip(np.sin(gait + phase), 0, 1)
        pose.hip_flex[side] += np.radians(70) * amp * lift
        pose.knee[side] += np.radians(90) * amp * lift
        pose.arm_flex[side] += np.radians(45) * amp * np.sin(gait + phase + np.pi)
        pose.elbow[side] += np.radians(70)
    pose.yaw[:] = np.radians(25) * np.sin(2 * np.pi * t / 12.0)


def _reach_across(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    amount, side = _hold_cycle(t, 4.0 / tempo)
    for s, arm in enumerate(("Left", "Right")):
        on = amount * (side == s)
        pose.arm_flex[arm] += on * np.radians(70) * amp
        pose.arm_cross[arm] += on * np.radians(60) * amp
        pose.elbow[arm] += on * np.radians(20)
        pose.yaw += on * np.radians(20) * (1 if s else -1)
    pose.lean += amount * np.radians(25) * amp


def _lunge_wave(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    amount, side = _hold_cycle(t, 5.0 / tempo)
    for s, leg in enumerate(("Left", "Right")):
        on = amount * (side == s)
        pose.hip_abd[leg] += on * np.radians(30) * amp
        pose.knee[leg] += on * np.radians(70) * amp
        pose.hip_flex[leg] += on * np.radians(40) * amp
    wave = np.sin(2 * np.pi * t * tempo / 1.3)
    pose.arm_abd["Right"] += np.radians(140) + np.radians(15) * wave
    pose.elbow["Right"] += np.radians(50) + np.radians(30) * wave
    pose.x[:] = 0.25 * np.sin(2 * np.pi * t * tempo / 10.0)


def _ease(s: FloatArray) -> FloatArray:
    """0 → 1 over ``s`` in [0, 1], starting and ending at rest."""
    return np.asarray(0.5 - 0.5 * np.cos(np.pi * np.clip(s, 0.0, 1.0)))


def _pace_turn(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    """Paces 1.2 m towards the camera and away again, turning round at each end through
    side-on, the same way each time: the camera sees the back half the time (a VR user turning
    round). Steps on the spot while turning."""
    walk_s, turn_s = 1.2 / (0.6 * tempo), 1.6 / tempo
    lap = 2 * (walk_s + turn_s)
    n_lap, u = np.divmod(t, lap)
    ends = np.cumsum([walk_s, turn_s, walk_s, turn_s])
    leg = np.searchsorted(ends, u, side="right")  # 0 towards, 1 turn, 2 away, 3 turn
    start = np.concatenate([[0.0], ends[:-1]])[np.minimum(leg, 3)]
    s = (u - start) / np.where(leg % 2 == 0, walk_s, turn_s)
    towards = 0.6 - 1.2 * _ease(s)
    pose.z[:] = np.select([leg == 0, leg == 1, leg == 2], [towards, -0.6, -towards], 0.6)
    half_turns = np.select([leg <= 1, leg == 2], [0.0, 1.0], 1.0)
    half_turns += np.where(leg % 2 == 1, _ease(s), 0.0)
    pose.yaw[:] = np.pi * (half_turns + 2 * n_lap)
    stride = np.where(leg % 2 == 0, 0.6 + 0.4 * np.sin(np.pi * s) ** 2, 0.6)
    gait = 2 * np.pi * t * tempo / 1.1
    for side, phase in (("Left", 0.0), ("Right", np.pi)):
        swing = np.sin(gait + phase)
        pose.hip_flex[side] += np.radians(25) * amp * stride * swing
        pose.knee[side] += np.radians(50) * amp * stride * np.clip(-np.cos(gait + phase), 0, 1)
        pose.arm_flex[side] -= np.radians(20) * amp * stride * swing
        pose.elbow[side] += np.radians(20)


def _throw(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    """Overarm throws, one arm then the other every 1.5 s: the arm drawn back and up, the body
    turning with it, then whipped forward and down in a fifth of a second and brought back
    slowly; the opposite leg steps forward. The tuning motions' fast one (the wrists at up to
    about 3 m/s, as the real files' fastest takes), so that settings are not chosen on
    slow movement alone."""
    phase, side = _cycle(t, 1.5 / tempo)
    cock = _ease(phase / 0.45) * (1.0 - _ease((phase - 0.45) / 0.13))  # back, then released
    follow = _ease((phase - 0.45) / 0.13) * (1.0 - _ease((phase - 0.62) / 0.38))
    for s, (arm, leg) in enumerate((("Right", "Left"), ("Left", "Right"))):
        on_c, on_f = cock * (side == s), follow * (side == s)
        pose.arm_abd[arm] += on_c * np.radians(80) * amp + on_f * np.radians(20)
        pose.arm_flex[arm] += on_f * np.radians(70) * amp - on_c * np.radians(25)
        pose.elbow[arm] += on_c * np.radians(95) + on_f * np.radians(15)
        pose.hip_flex[leg] += (on_c + on_f) * np.radians(20) * amp
        pose.knee[leg] += (on_c + on_f) * np.radians(15)
        turn = np.radians(30) * amp * (on_c - 0.6 * on_f)
        pose.yaw += turn if arm == "Right" else -turn
    pose.lean += np.radians(12) * follow


def _seated(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    """Sitting on a chair (thighs level, shins upright), reaching forward and raising the arms
    in turn, leaning a little."""
    for side in ("Left", "Right"):
        pose.hip_flex[side][:] = np.radians(88)
        pose.knee[side][:] = np.radians(88)
        pose.hip_abd[side][:] = np.radians(6)
    amount, which = _hold_cycle(t * tempo, 5.0)
    for k, side in enumerate(("Left", "Right")):
        on = amount * (which == k)
        pose.arm_flex[side] += on * np.radians(80) * amp
        pose.elbow[side] += (amount * (which != k)) * np.radians(40)
    pose.lean += np.radians(6) + np.radians(8) * amount * amp


def _desk_swivel(t: FloatArray, pose: Pose, tempo: float, amp: float) -> None:
    """Sitting on a swivel chair at a desk (knees less bent than on a chair), the hands
    working in front, now and then swivelling to one side and leaning in."""
    for side in ("Left", "Right"):
        pose.hip_flex[side][:] = np.radians(78)
        pose.knee[side][:] = np.radians(70)
        pose.hip_abd[side][:] = np.radians(10)
    work = np.sin(2 * np.pi * t * tempo / 1.7)
    for k, side in enumerate(("Left", "Right")):
        pose.arm_flex[side] += np.radians(45) + np.radians(15) * amp * (work if k else -work)
        pose.elbow[side] += np.radians(75)
        pose.arm_cross[side] += np.radians(10)
    amount, which = _hold_cycle(t * tempo, 6.0)
    pose.yaw[:] = np.radians(35) * amp * amount * np.where(which == 0, 1.0, -1.0)
    pose.lean += np.radians(10) + np.radians(12) * amount * amp


MOTIONS: dict[str, Callable[[FloatArray, Pose, float, float], None]] = {
    "shoulder-stretch": _shoulder_stretch,
    "quad-stretch": _quad_stretch,
    "arm-raise": _arm_raise,
    "squat": _squat,
    "walk-circle": _walk_circle,
    "sit-to-stand": _sit_to_stand,
    "side-lunge": _side_lunge,
    "jab": _jab,
}
#: motions kept out of the benchmark: the methods' settings are tuned on these (with other
#: seeds and body heights), so that the report's motions are never seen while tuning
TUNING_MOTIONS: dict[str, Callable[[FloatArray, Pose, float, float], None]] = {
    "turn-in-place": _turn_in_place,
    "march": _march,
    "reach-across": _reach_across,
    "lunge-wave": _lunge_wave,
    "desk-swivel": _desk_swivel,
    "pace-turn": _pace_turn,
    "throw": _throw,
}


def _fk(pose: Pose, prop: Proportions) -> FloatArray:
    """Body-frame joints ``(T, 25, 3)``: pelvis at the origin, facing −Z, left at −X."""
    n = pose.n
    out = np.zeros((n, KINECT_V2.n_joints, 3))
    up = np.tile([0.0, 1.0, 0.0], (n, 1))
    fwd = np.tile([0.0, 0.0, -1.0], (n, 1))
    lean = pose.lean  # tilts the trunk forward, towards −Z
    trunk_up = np.stack([np.zeros(n), np.cos(lean), -np.sin(lean)], axis=-1)
    trunk_fwd = np.stack([np.zeros(n), -np.sin(lean), -np.cos(lean)], axis=-1)
    length = prop.length
    out[:, _J("SpineMid")] = trunk_up * length("spine_low")
    out[:, _J("SpineShoulder")] = trunk_up * (length("spine_low") + length("spine_high"))
    out[:, _J("Neck")] = out[:, _J("SpineShoulder")] + trunk_up * length("neck")
    out[:, _J("Head")] = out[:, _J("Neck")] + trunk_up * length("head")
    for side, sx in (("Left", -1.0), ("Right", 1.0)):
        lateral = np.tile([sx, 0.0, 0.0], (n, 1))
        sh = (
            out[:, _J("SpineShoulder")]
            + lateral * length("shoulder_w")
            - trunk_up * 0.15 * length("neck")
        )
        out[:, _J(f"Shoulder{side}")] = sh
        # Upper arm: hanging down, abducted sideways, flexed forward, crossed to the other side.
        abd, flex, cross = pose.arm_abd[side], pose.arm_flex[side], pose.arm_cross[side]
        d = (-np.cos(abd))[:, None] * trunk_up + np.sin(abd)[:, None] * lateral
        d = np.cos(flex)[:, None] * d + (np.sin(flex) * np.cos(abd))[:, None] * trunk_fwd
        d = _unit(d - np.sin(cross)[:, None] * lateral * (np.sin(flex) + 0.2)[:, None])
        elbow = sh + d * length("upper_arm")
        out[:, _J(f"Elbow{side}")] = elbow
        # Where the forearm bends to. It was the front as seen across the arm, switched to up
        # within 12° of the front: a wrist turning with the arm jumped 3.5 cm in a frame.
        ref = bend_direction(d, trunk_fwd, trunk_up)
        e = pose.elbow[side][:, None]
        fd = _unit(np.cos(e) * d + np.sin(e) * ref)
        wrist = elbow + fd * length("forearm")
        hand = wrist + fd * length("hand")
        out[:, _J(f"Wrist{side}")] = wrist
        out[:, _J(f"Hand{side}")] = hand
        out[:, _J(f"HandTip{side}")] = hand + fd * length("hand_tip")
        # The thumb keeps to its side of the arm's bend plane however far the elbow bends
        # (across the forearm, not ``fd × ref``, which turns over at 90° and flipped it).
        inward = np.cross(d, ref) * (-sx)
        out[:, _J(f"Thumb{side}")] = wrist + _unit(0.6 * fd + 0.5 * inward) * length("thumb")
        # Legs.
        hip = lateral * length("hip_w") - up * 0.02 * prop.height_m
        out[:, _J(f"Hip{side}")] = hip
        hf, ha, kn = pose.hip_flex[side], pose.hip_abd[side], pose.knee[side]
        thigh = np.stack([sx * np.sin(ha), -np.cos(ha) * np.cos(hf), -np.cos(ha) * np.sin(hf)], -1)
        knee = hip + thigh * length("thigh")
        # The shin folds backwards (+Z side of the thigh) in the leg's plane.
        back = np.stack([np.zeros(n), -np.sin(hf), np.cos(hf)], -1)
        shin = _unit(np.cos(kn)[:, None] * thigh + np.sin(kn)[:, None] * back)
        ankle = knee + shin * length("shin")
        out[:, _J(f"Knee{side}")] = knee
        out[:, _J(f"Ankle{side}")] = ankle
        out[:, _J(f"Foot{side}")] = ankle + _unit(fwd * 0.95 - up * 0.3) * length("foot")
    return out


#: motions in neither the benchmark nor the tuning set: scenarios for checks (the floor fit)
SCENARIO_MOTIONS: dict[str, Callable[[FloatArray, Pose, float, float], None]] = {
    "seated": _seated,
}


def perform(
    motion: str,
    *,
    seconds: float = 20.0,
    rate_hz: float = 120.0,
    seed: int = 0,
    proportions: Proportions | None = None,
) -> Recording:
    """Ground truth of a built-in motion: Kinect v2 joints in the ``WORLD`` frame, all tracked."""
    moves = MOTIONS.get(motion) or TUNING_MOTIONS.get(motion) or SCENARIO_MOTIONS.get(motion)
    if moves is None:
        raise ConfigError(
            f"unknown motion {motion!r}; built-in: {', '.join(MOTIONS)} "
            f"(for tuning only: {', '.join(TUNING_MOTIONS)}; scenarios: "
            f"{', '.join(SCENARIO_MOTIONS)})"
        )
    if not seconds > 0 or not rate_hz > 0:
        raise ConfigError("seconds and rate_hz must be positive")
    prop = proportions or Proportions()
    rng = np.random.default_rng(seed)
    tempo, amp = float(rng.uniform(0.92, 1.08)), float(rng.uniform(0.92, 1.05))
    n = max(2, round(seconds * rate_hz))
    t = np.arange(n) / rate_hz
    pose = Pose(n)
    moves(t, pose, tempo, amp)
    body = _fk(pose, prop)
    # Heading and place: yaw about +Y, then the pelvis where the motion puts it.
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    x = c[:, None] * body[..., 0] + s[:, None] * body[..., 2]
    z = -s[:, None] * body[..., 0] + c[:, None] * body[..., 2]
    body = np.stack([x + pose.x[:, None], body[..., 1], z + pose.z[:, None]], axis=-1)
    # Feet on the floor: the lower ankle at ankle height.
    ankles = body[:, [_J("AnkleLeft"), _J("AnkleRight")], 1].min(axis=1)
    body[..., 1] += (prop.length("ankle_h") - ankles)[:, None]
    b = Body(
        id="performer",
        positions=body,
        states=np.full((n, KINECT_V2.n_joints), State.TRACKED, dtype=np.int8),
        present=np.ones(n, dtype=bool),
    )
    return Recording(
        times=t,
        topology=KINECT_V2,
        bodies=[b],
        meta={
            "format": "performer",
            "source": f"{motion} (seed {seed})",
            "frame": WORLD,
            "units": "m",
            "frame_rate_hz": rate_hz,
            "has_states": False,
            "motion": motion,
            "height_m": prop.height_m,
        },
    )
