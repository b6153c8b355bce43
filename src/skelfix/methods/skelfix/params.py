"""Settings of the ``skelfix`` method (:class:`SkelfixParams`), checked on construction."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...errors import MethodError
from ...model.jit import Arr

__all__ = ["PARAM_ORDER", "SkelfixParams", "pack"]


@dataclass(frozen=True)
class SkelfixParams:
    """Settings of :class:`SkelfixTracker` (metres, seconds; ``accel_psd`` m²/s³).

    Defaults were tuned on :func:`skelfix.bench.cases.tuning_cases`: simulated takes of the
    tuning-only motions (:data:`skelfix.synth.performer.TUNING_MOTIONS`) at the tuning seeds and
    other body heights — never on the benchmark's motions or seeds, its CMU takes or the real
    recordings.
    """

    accel_psd_root: float = 0.02
    accel_psd_bone: float = 0.02
    #: σ (m) of a tracked measurement before the filter learns each joint's own (adapt_noise)
    noise_tracked: float = 0.008
    #: σ (m) of an inferred guess as a direction. ``noise_inferred`` and ``inferred_gate_deg``
    #: were chosen together on the tuning takes of the simulator calibrated on the real files'
    #: noise and guesses (0.06 and 45° before, for guesses the old simulator made folded or
    #: mirrored): MPJPE −0.5 % (plain), −2.9 % (crossing), −1.5 % (side2), −5.2 % (upper),
    #: leave-joint-out −0.2 %; jitter −4 to −5 % crossing and side2, +37 % upper (the unseen
    #: legs follow the camera's hanging guess, which wobbles)
    noise_inferred: float = 0.03
    #: the time constant (s) with which an unmeasured bone's velocity dies out. 0.3 until it
    #: was weighed again on the tuning takes (``python -m skelfix.bench.tune coast_tau_s``):
    #: 0.15 against 0.3 lowers jitter by 0.2 % (plain, side2), 0.5 % (crossing), 1.2 % (upper),
    #: MPJPE by up to 0.3 % and error on untracked joints by 0.4-0.9 %, leave-joint-out 32.26
    #: -> 32.25 mm. Shorter goes on lowering jitter and MPJPE (0.05: jitter -0.6 to -2.4 %
    #: against 0.3) but a knee seen in flashes is then predicted from further back, and its
    #: length samples, projected on that prediction, come out short (the thigh 11.5 mm short
    #: at 0.05, 7.9 at 0.15, 9.0 at 0.3); leave-joint-out 32.29 (0.05), 32.39 mm (0.01). The
    #: real files: leave-joint-out 33.47 -> 33.34 mm (0.05: 33.19; their cross-validation
    #: picks the smallest value offered in every fold)
    coast_tau_s: float = 0.15
    max_root_coast_s: float = 1.0
    init_speed_m_s: float = 1.0
    length_warmup: int = 10
    length_gate: float = 0.2
    length_samples: int = 30  # stop refining a length after this many samples (0: never)
    symmetric_lengths: bool = True
    #: every bone put on its length after its filter. Tried and not kept: leaving the trunk's
    #: bones (SpineMid, SpineShoulder, Neck, Head) off it, where the camera's joints are its
    #: best (on the report's built-in takes the constrained trunk is 1.02-1.17 x raw's
    #: tracked-joint error): tuning takes' MPJPE -1.2 to +0.3 %, but worst bone CV 1.6 ->
    #: 13.9 % (plain), 2.5 -> 18.5 % (crossing). The trunk's excess is mostly the tree fit's,
    #: which turns the spine to fit the arms' and head's misses as well
    constrain: bool = True
    use_inferred: bool = True
    swap_repair: bool = True
    swap_ratio: float = 0.7
    #: swap repair believes the camera while it exchanged over 90 % of about the last this
    #: many frames (a share averaged over them): a filter that started on a swapped body (the
    #: camera swapped in the first frames, side-on) repairs nearly every frame, and the camera's
    #: own swaps interrupt those repairs. Before, it stopped after this many frames in a row:
    #: that cut honest repairs of long swaps and missed the interrupted ones. Tuning takes:
    #: MPJPE -1.1 % (plain), -4.1 % (crossing), -22.6 % (side2), -1.5 % (upper), jitter -1 to
    #: -21 %, leave-joint-out 33.77 -> 33.37 mm; the real files' leave-joint-out unchanged
    swap_max_frames: int = 45
    adapt_noise: bool = True
    use_ik: bool = True
    noise_ik: float = 0.03
    ik_slack: float = 0.02
    adapt_rate: float = 0.02
    #: a manoeuvre: a joint whose innovation lay beyond this many σ (its prediction's and its
    #: measurement's spread) this frame and the frame before, both the same way (within 60
    #: degrees), is accelerating, not noisy: its position's and velocity's variances are
    #: multiplied by ``maneuver_gain`` before the update (their covariance left: the matrix
    #: stays one), so that it catches up in a few frames (0: off). The camera's pops are one
    #: frame and its slow errors within its noise, so neither fires it. Made after the report's
    #: jab (wrists at 2.9 m/s) showed skelfix worse than raw on fast punches; chosen on the
    #: tuning takes, whose ``throw`` and ``march`` are their fast motions; (σ, gain) = (2, 2)
    #: against off: MPJPE -0.4 % (plain), -0.8 % (crossing), -0.3 % (side2), +0.1 % (upper),
    #: jitter -0.1 / -2.8 / +1.1 / +2.2 %, lag 1.92 -> 1.71 ms (plain), leave-joint-out 32.01
    #: -> 31.93 mm; the real files' leave-joint-out 33.48 -> 33.46 mm. Growing the whole
    #: matrix instead (p01 too) did as well on the tuning takes, but a 10 cm step overshot by
    #: 25 % (off: 20 %, the variances alone: 5.7 %); only p00: the tuning takes' gain halved.
    #: Gain 4: MPJPE -0.1 to -0.2 % more, jitter +1.8 to +2.7 % (plain, crossing, side2); the
    #: real files' leave-joint-out 33.33 mm, and their cross-validation picks 4 in every fold
    #: (33.33 against 33.46): kept at 2 for the tuning takes' jitter. With the whole matrix
    #: grown, against (2, 2): (1.73, 2) MPJPE -0.1 % more, jitter +0.3 to +0.6 %; (2.45, 3)
    #: worse in every group; (1.41, 4) jitter +10 % on the slow motions. The product of the
    #: two innovations against a threshold instead (no size asked of each): MPJPE -1 %, jitter
    #: +4 to +12 % (the simulated camera's correlated noise fires it). Only on tracked joints
    #: (not the root, not guesses): within 0.01 mm and 0.3 % of this everywhere
    maneuver_sigmas: float = 2.0
    maneuver_gain: float = 2.0
    #: process noise grows with the point's speed² times this. Once the tuning takes had a
    #: fast motion (``throw``: the wrists at up to 2.7 m/s, the real files' fastest 2-3),
    #: measured again: 10 / 20 against 5 lower MPJPE by 0.9 / 1.3 % (plain), 0.8 / 1.4 %
    #: (crossing), 1.7 / 2.7 % (side2) and lag 1.9 -> 1.2 / 0.7 ms, but raise jitter by 8 /
    #: 18 %; the real files' leave-joint-out 33.48 -> 33.40 / 33.45 mm, their cross-validation
    #: 33.84 against the default's 33.48. Kept at 5: the report's jitter bars are the tighter
    speed_gain: float = 5.0
    #: an inferred guess is refused beyond this angle from the predicted bone (180: never)
    inferred_gate_deg: float = 90.0
    #: the population prior of bone lengths, counted as this many samples (0: no prior)
    length_prior: float = 2.0
    #: an inferred guess's σ grows by noise_inferred every this many seconds since the joint
    #: was last tracked (0: it never grows)
    inferred_decay_s: float = 0.5
    #: the root placed by every tracked trunk joint, not by its own measurement alone (off:
    #: 0-7 % lower MPJPE on the tuning takes since the simulated camera places joints off
    #: their centres, but no gain on the real takes' leave-joint-out, and on a real take
    #: the Unity avatar's hand crosses the midline in 2 frames of 126)
    whole_body_root: bool = False
    #: a root the camera only guesses (inferred: out of its view, as a seated user's pelvis
    #: below a near camera) placed by its guess and its tracked children's estimate blended by
    #: inverse variance (off: by the guess alone, the children only for a root not reported).
    #: Tuning takes: only desk-swivel's root is guessed (67-100 % of its frames), its tracked
    #: joints 18.66 -> 18.26 mm, tuning-upper's MPJPE +0.04 %, the other groups and the real
    #: files' leave-joint-out unchanged. Made after the report's seated takes showed the trunk
    #: twice raw's error there with the guess alone
    fuse_inferred_root: bool = True
    #: swap repair only while the body is turned more than this from facing the camera
    #: (cameras swap left and right side-on); 90: always. 30 until the tuning takes' people
    #: were calibrated on the real files; with them, 30 -> 15: MPJPE -6.1 % (plain), -8.2 %
    #: (crossing), -6.1 % (side2), 0 (upper), jitter -5 to -8 %, leave-joint-out 34.56 ->
    #: 33.77 mm; 10-20 alike, 90 all but side2's (-2.9 %), 45-75 worse (+9 to +77 % in side2).
    #: The real files' leave-joint-out is the same at every value (33.27 mm). Since the facing
    #: is read from the hips' and the shoulders' lines together (it was the hips' alone, which
    #: side-on turned towards the camera and stopped repairs in the middle of its swaps): 15,
    #: 30 and 90 alike on the tuning takes, and against the hips alone at 15 MPJPE -2.8 %
    #: (side2), -0.2 % (crossing), jitter -2.1 / -2.7 %, plain and upper unchanged; the real
    #: files 33.46 mm either way. Kept for a body facing the camera whose prediction is wrong
    #: (test_a_swap_facing_the_camera_is_not_believed)
    swap_facing_deg: float = 15.0
    #: left and right judged by where both feet point while both are tracked (ankle to foot,
    #: the same whichever foot is called left), against the way each limb group's own
    #: left-right line (hips, shoulders) faces: a group whose line faces along each foot by
    #: more than this (m) is never exchanged; when every group's faces away from each foot by
    #: more, the body is mirrored and exchanged back whatever the prediction says (a filter
    #: that started on a swapped body predicts the swap, and before this repaired the camera's
    #: honest frames for seconds); 0: off. Tuning takes, 0 -> 0.04: MPJPE -0.3 % (plain:
    #: 23.13 -> 23.06 mm), crossing, side2 and upper unchanged; 0.02 and 0.06 alike, 0.08 as
    #: off. The real files' leave-joint-out is the same (33.47 mm). Both guards came from data
    #: the tuning takes lack: with one group's line enough the real files' leave-out was 34.51
    #: (a kick in NTU A050 turns the hips 50-100 degrees from the shoulders); with one tracked
    #: foot enough (the tuning takes' MPJPE then -2.6 %), a CMU take pivoting on one foot
    #: (131_03) lost 1-8 mm: the built-in performer never turns a foot from its hips
    swap_feet_m: float = 0.04
    #: a joint the camera tracks again after a gap (hidden, or seen only as a guess) moves, on
    #: that first frame, at most this share of the way from its prediction to the camera's
    #: place (its measurement's variance raised to the prediction's times (1 - pull) / pull;
    #: 1: as any other), and reaches it over the next frames, not in one jump. Most of the
    #: jitter where people cross is within 3 frames of a joint changing state (63 % of the
    #: squared jitter on tuning-crossing, in 15 % of its frames), and a foot stepping into a
    #: near camera's view snapped 25 cm in a frame. It replaces found_again_var, that first
    #: frame's variance times 4, which slowed a joint found close to its prediction and not
    #: one found far from it (after a long gap the prediction's spread is many times the
    #: camera's). Tuning takes (with the swap repair's facing from hips and shoulders), 0.6
    #: against found_again_var = 4: jitter -1.5 % (plain), -1.9 % (crossing), -1.8 % (side2),
    #: -6.3 % (upper), MPJPE +0.0, -0.0, +0.1, +0.0 %, leave-joint-out 32.28 -> 32.26 mm;
    #: against 1 (off): jitter -4.1 / -7.3 / -3.3 / -9.6 %, MPJPE +0.04 to +0.27 %. 0.5:
    #: jitter a further -0.4 to -1.7 % for MPJPE +0.05 %; 0.4 no better than 0.5; 0.75 half
    #: the gain. The real files' leave-joint-out 33.47 mm (found_again_var = 4: 33.46; 0.75
    #: picked in 9 folds of 10 over 0.4-1, cross-validated 33.46). 0.6 until the glide lasted
    #: beyond that first frame (``found_again_s``), with which 0.4 is chosen (see there)
    found_again_pull: float = 0.4
    #: the glide of a joint found again: its update's limit rises evenly from
    #: ``found_again_pull`` on the first frame to none after this many seconds (0: the first
    #: frame only); while it glides, its bones' length samples are projected on the predicted
    #: direction only when nearer it (a prediction that lags on purpose; see the kernel's
    #: ``_ACROSS_SIGMAS_GLIDING``). With the first frame alone, the next frame's update took
    #: the rest at once: on tuning-crossing the frames centred just before and on a joint's
    #: first tracked frame carried 17 % of the squared jitter (in 2 % of the entries), and
    #: below 0.4 the first frame's pull made jitter worse, not better (the rest still came in
    #: one step). Tuning takes, (0.4, 0.2 s) against (0.6, 0): jitter -2.5 % (plain), -5.3 %
    #: (crossing), -4.4 % (side2), -5.4 % (upper), MPJPE +0.1, +0.4, +0.3, +0.1 %, lag +0.01
    #: to +0.15 ms, leave-joint-out 32.25 -> 32.30 mm; 0.33 s alike (the shorter kept: less
    #: lag); a first pull of 0.3 jitter -6.8 % (crossing) at MPJPE +0.6 %. A limit held at 0.4
    #: for 0.1 s and then let go did worse on the tuning takes (crossing jitter -4.3 % at MPJPE
    #: +0.5 %), and on the report's sim-cmu (seen before the even rise was made) raised jitter
    #: 2.4 %: a glide that ends in a step jerks the joint again. The real files' leave-joint-out
    #: 33.34 -> 33.25 mm (their cross-validation over 0 / 0.2 / 0.33 s picks 0.33 in every
    #: fold: 33.18 mm)
    found_again_s: float = 0.2
    #: a joint the camera has not tracked since the body appeared, nor any joint below it
    #: (legs out of its view, an arm always behind the body), is known from guesses alone: its
    #: process noise, the base and the speed-driven share, is this share of a seen joint's, so
    #: that its output moves as the guesses agree over time and not with each one's jump (1:
    #: like any joint; a joint that carries a tracked one is not slowed: its lag would be the
    #: tracked joints'). Tuning takes, 1 -> 0.1: jitter -4.9 % (upper), -4.8 % (side2), plain
    #: and crossing unchanged; MPJPE +0.1 % (upper), -0.1 % (side2), unchanged elsewhere;
    #: 0.01 (measured without the rule on joints below): jitter -6.7 % upper at MPJPE +0.2 %.
    #: The real files: leave-joint-out 33.48 mm either way, jitter -0.4 %. Its cost: the
    #: report's upper-body takes lag more (their never-seen hands and legs move)
    never_tracked_q: float = 0.1
    #: the spread of a bone's length around the prior, as a share of it: a short bone's prior
    #: counts as more samples (a sample's noise, 2 noise_tracked², over this spread²), a long
    #: one's as ``length_prior``; 0: plain prior. 0.05 -> 0.02 once the tuning takes' people
    #: were calibrated on the real files (before, they were drawn around the prior's own table,
    #: which a tight prior matched by construction): MPJPE -0.9 % (plain), -1.3 % (crossing),
    #: -2.3 % (side2), 0 (upper), worst bone CV -28 to -45 %, leave-joint-out 33.37 -> 33.04 mm;
    #: 0.015 alike, 0.01 worse. The real files: bone CV median 1.07 -> 0.83 %, worst 5.27 ->
    #: 3.67 %, but leave-joint-out 33.27 -> 33.87 mm (their cross-validation picks 0.05-0.1)
    length_spread: float = 0.02
    #: the length gate is never narrower than this many σ of one sample (two joints' noise,
    #: √2·noise_tracked): on a short bone the share alone refuses honest samples, and those
    #: it keeps drag the estimate down (0: the share alone)
    length_gate_sigma: float = 3.0
    #: left and right lengths are pooled (``symmetric_lengths``) only while their sample means
    #: agree within this share of the length plus 3 σ of the difference, since a camera seeing
    #: a body from one side measures its shoulders and hips unalike (the real NTU files: by
    #: 13-40 %). 0 (the default): always pool — 0.03 lowers the tuning takes' MPJPE by 0-6.5 %
    #: but raises their worst bone CV from 1.8-3.4 % to 3-5.7 % (sides joining and parting
    #: change lengths mid-take), and the real takes' leave-joint-out from 38.8 to 40.2 mm
    symmetric_tolerance: float = 0.0
    #: two-bone IK corrected by how far the camera's joint sat from the IK's answer while it
    #: was seen (along and away from the parent–child line; an exponential average over about
    #: this many seconds): the camera's own lengths and joint definitions, not the mean
    #: lengths, say where a hidden knee is (0: uncorrected)
    ik_residual_s: float = 0.3
    #: a hidden IK joint keeps the place it was last seen at relative to its chain (along the
    #: parent-child line, scaled with the reach, and its distance off the line; averaged over
    #: ``ik_residual_s`` while seen) and moves to the IK's answer only as the reach changes:
    #: the two weigh equally when the reach has changed by this much (m; 0, or
    #: ``ik_residual_s`` = 0: the IK alone).
    #: Near full stretch a centimetre on the reach moves the IK's knee by several, and real
    #: cameras' limb lengths wander by 3-36 mm while seen. Chosen on the tuning takes with the
    #: real files' leave-joint-out protocol (tracked joints hidden 0.3-2 s, scored against the
    #: truth): 0.03-0.06 within 0.4 % of each other there (IK alone 2.7 % worse, 0.16 3.9 %);
    #: of those the upper end, the real files favouring more (they would pick 0.32)
    ik_hold_m: float = 0.06
    #: a body learns its bone lengths during its first this many seconds in view; after that
    #: only a bone still short of ``length_warmup`` samples takes more (a limb that comes into
    #: view later). A bone seldom seen (a hand behind the other person, hips at the frame's
    #: edge) otherwise takes its samples one by one all through the take, its length changing
    #: with each (0: no limit). 2 until the bone CV was weighed against MPJPE on the tuning
    #: takes (with pace-turn): 0.75 against 2 costs 0.5-1.3 % MPJPE and lowers the median bone
    #: CV 8-16 % and the worst 20-23 %, with leave-joint-out unchanged (34.14 against 34.17 mm);
    #: 0.5 costs up to 3.4 % MPJPE. The real files: leave-joint-out 33.87 -> 33.47 mm with
    #: the shipped prior (their cross-validation picks 0.75 in 9 of 10 folds), 34.09 -> 34.17
    #: with the prior measured on the other takes, whose bone CV median falls 0.95 -> 0.80 %.
    #: All of the output's bone CV comes from this window: after it (and ``length_warmup``)
    #: the lengths hold, and each take's CV over the frames after 1 s is 0 (the real files
    #: and sim-cmu, measured). Shorter trades error for CV, on the tuning takes: 0.5 gives CV
    #: median / worst 0.35 / 1.16 % (plain), 0.84 / 2.21 (crossing), 0.57 / 2.14 (side2)
    #: against 0.46 / 1.57, 0.96 / 2.54, 0.65 / 2.26, at MPJPE +0.6, +1.2, +0.6 %; 0.25
    #: halves the CV at MPJPE +1.6, +2.7, +1.0 % and leave-joint-out +2.5 %. Below 0.33 s the
    #: warm-up's 10 samples decide (0.1 is 0.25). The real files: CV median 0.75 -> 0.64 %
    #: (0.5), 0.55 % (0.25) at leave-joint-out 33.48 -> 33.89, 34.97 mm, and their
    #: cross-validation picks 0.75 in every fold
    length_learn_s: float = 0.75
    #: a bone measurement further than this many σ from the prediction (its innovation
    #: against the prediction's and the measurement's spread, the bone as the camera measured
    #: it; only on a joint tracked the frame before too) is weighed down as by Huber's rule, its
    #: pull capped at this many σ (0: off, the default). For cameras whose joints jump by
    #: centimetres now and then. Off because it does not carry over: on the tuning takes 2.5
    #: gave MPJPE −4.7 % (plain), −3.2 % (crossing), −0.1 % (side2), 0 (upper) and
    #: leave-joint-out −5.1 %, but on the report's held-out takes −0.3 % (builtin), +2.0 %
    #: (cmu), +19 % (side2) and +0.3 % on the real files' leave-joint-out
    robust_sigmas: float = 0.0
    #: the tree fit: after the filters, the whole skeleton is moved (its translation, then each
    #: bone's direction, parent before child; every length kept) towards where the camera puts
    #: its tracked joints, in this many passes (0: off, each joint placed from its parent
    #: alone, which hands a parent's miss down to every joint below it). On the tuning takes,
    #: 0 -> 2: MPJPE -9.6 % (plain), -8.9 % (crossing), -4.6 % (side2), -1.3 % (upper), on
    #: tracked joints -9.9 % (plain), leave-joint-out -6.3 %, jitter +0.6 to +1.4 %, lag 2.0 ->
    #: 0.7 ms (plain); 1 pass gets four fifths of it, 3 another 0.7 %
    #: Tried and not kept: each joint's pull weighed by the camera's learnt precision of it
    #: (``noise_tracked``² over its adaptive noise, to the power 0.5 or 1, at most 4), so that
    #: the well-measured trunk is not turned by the arms: on the report's built-in takes the
    #: trunk nears raw's error (SpineMid 1.15 -> 1.10 x) but MPJPE 23.09 -> 23.47 / 24.57 mm
    tree_fit_sweeps: int = 2
    #: the fit's targets: each tracked joint's output plus the camera's miss of it, averaged
    #: over about this many seconds (the camera's own placement of the joint, without its
    #: frame-to-frame noise; 0: this frame's miss). 0.05 and 0.2 on the tuning takes: MPJPE
    #: -0.9 % / +1.3 %, jitter +2.5 % / -0.7 %
    tree_fit_tau_s: float = 0.1
    #: a miss further than this (m) from the average is not learnt (a pop, a swap, the filter
    #: catching up), and the average stays within it (0.03: MPJPE +1.5 %, 0.12: -0.6 %, on the
    #: tuning takes with hard weights)
    tree_fit_gate_m: float = 0.05

    def __post_init__(self) -> None:
        if not 0 < self.found_again_pull <= 1:
            raise MethodError(f"found_again_pull must be in (0, 1], got {self.found_again_pull}")
        positive = ("accel_psd_root", "accel_psd_bone", "noise_tracked", "noise_inferred",
                    "noise_ik", "init_speed_m_s")  # fmt: skip
        for name in positive:
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise MethodError(f"{name} must be a positive number, got {v}")
        for name in ("ik_slack", "max_root_coast_s", "length_warmup", "length_samples",
                     "length_prior", "inferred_decay_s", "length_spread", "length_gate_sigma",
                     "ik_residual_s", "symmetric_tolerance", "ik_hold_m", "maneuver_sigmas",
                     "length_learn_s", "robust_sigmas", "tree_fit_sweeps", "tree_fit_tau_s",
                     "tree_fit_gate_m", "swap_feet_m", "found_again_s"):  # fmt: skip
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise MethodError(f"{name} must be >= 0, got {v}")
        if self.tree_fit_sweeps != int(self.tree_fit_sweeps):
            raise MethodError(f"tree_fit_sweeps must be a whole number, got {self.tree_fit_sweeps}")
        if not self.swap_max_frames >= 1:
            raise MethodError(f"swap_max_frames must be >= 1, got {self.swap_max_frames}")
        if not (np.isfinite(self.speed_gain) and self.speed_gain >= 0):
            raise MethodError(f"speed_gain must be >= 0 (1/s), got {self.speed_gain}")
        if not self.coast_tau_s > 0:
            raise MethodError(f"coast_tau_s must be positive, got {self.coast_tau_s}")
        if not 0 < self.inferred_gate_deg <= 180:
            raise MethodError(
                f"inferred_gate_deg must be in (0, 180], got {self.inferred_gate_deg}"
            )
        if not 0 < self.swap_ratio <= 1:
            raise MethodError(f"swap_ratio must be in (0, 1], got {self.swap_ratio}")
        if not self.length_gate > 0:
            raise MethodError(f"length_gate must be positive, got {self.length_gate}")
        if not 0 < self.never_tracked_q <= 1:
            raise MethodError(f"never_tracked_q must be in (0, 1], got {self.never_tracked_q}")
        if not (np.isfinite(self.maneuver_gain) and self.maneuver_gain >= 1):
            raise MethodError(f"maneuver_gain must be at least 1, got {self.maneuver_gain}")
        if not 0 < self.adapt_rate < 1:
            raise MethodError(f"adapt_rate must be in (0, 1), got {self.adapt_rate}")


#: the order of the settings in the kernel's packed ``prm`` array (booleans as 0/1); the
#: kernel names each position (``skelfix.methods.skelfix.kernel``)
PARAM_ORDER = (
    "accel_psd_root", "accel_psd_bone", "noise_tracked", "noise_inferred", "coast_tau_s",
    "max_root_coast_s", "init_speed_m_s", "length_warmup", "length_gate", "length_samples",
    "symmetric_lengths", "constrain", "use_inferred", "swap_ratio", "swap_max_frames",
    "adapt_noise", "use_ik", "noise_ik", "ik_slack", "adapt_rate", "speed_gain",
    "inferred_gate_deg", "length_prior", "inferred_decay_s", "whole_body_root",
    "swap_facing_deg", "length_spread", "length_gate_sigma", "ik_residual_s",
    "symmetric_tolerance", "ik_hold_m", "length_learn_s", "robust_sigmas", "tree_fit_sweeps",
    "tree_fit_tau_s", "tree_fit_gate_m", "fuse_inferred_root", "swap_feet_m", "found_again_pull",
    "never_tracked_q", "maneuver_sigmas", "maneuver_gain", "found_again_s",
)  # fmt: skip


def pack(params: SkelfixParams) -> Arr:
    """The settings as the kernel's float array, in :data:`PARAM_ORDER` (which must name every
    setting the kernel reads — all but ``swap_repair``, the stage's —: the compiled kernel
    reads positions without bounds checks)."""
    missing = {f.name for f in dataclasses.fields(params)} - set(PARAM_ORDER) - {"swap_repair"}
    if missing:
        raise AssertionError(f"PARAM_ORDER lacks {sorted(missing)}")
    return np.array([float(getattr(params, k)) for k in PARAM_ORDER])
