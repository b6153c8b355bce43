"""The ``skelfix`` method: a bone-constrained Kalman tracker, live and causal.

Where the paper corrects bone lengths *before* filtering and puts an unseen joint back to a rest
direction, this tracker filters the skeleton as a tree and keeps the bone lengths *inside* the
filter (``docs/method.md`` §5). Per body it holds

- the root joint's position and velocity, and for every other joint its **bone vector** (joint
  minus parent) and that vector's velocity, each a constant-velocity Kalman filter per axis with
  one isotropic 2×2 covariance, its process noise adapted to speed
  (``accel_psd + speed_gain·|v|²``: a still joint is smoothed hard, a moving one followed),
  and only ``never_tracked_q`` of it for a joint the camera has not tracked since the body
  appeared, nor any joint below it (known from guesses alone: its output keeps to what they
  agree on over time);
- a robust **length** per bone: the mean of samples taken when both ends are ``Tracked``, each
  sample the measured bone projected on the filter's predicted bone direction (so measurement
  noise across the bone does not inflate it, as ``|x_j − x_p|`` would) unless the measured bone
  lies far across that direction (a prediction made without seeing the joint, which would
  shorten the sample: then ``|x_j − x_p|``), samples more than
  ``length_gate`` from the current estimate (and at least ``length_gate_sigma`` σ of a sample,
  so that a short bone's honest samples are not refused) refused after a warm-up, left and
  right bones pooled (a body is symmetric; a camera seeing it from one side is not, and
  ``symmetric_tolerance`` > 0 pools only while the sides agree), fixed once
  ``length_samples`` samples are in (a length that keeps being refined keeps changing the
  skeleton; 30 samples cost 0.1 mm of MPJPE on the tuning takes against never fixing it), and
  learnt during the body's first ``length_learn_s`` in view: after that a bone takes samples
  only while it is short of the warm-up (a limb coming into view late), so that a bone seldom
  seen does not change length all through the take.

Each frame, joints are taken parent before child:

1. **swap repair** (``swap_repair``): the measured left/right limbs are compared with the
   filter's prediction; while the predicted body is turned more than ``swap_facing_deg`` from
   facing the camera (its hips' and shoulders' lines, averaged), a limb pair that fits the
   prediction much better exchanged (ratio ``swap_ratio``) is exchanged back, unless it was
   in over 90 % of about the last ``swap_max_frames`` frames (then the camera is believed, so
   that a filter that started on a swapped body recovers though the camera's own swaps
   interrupt the repairs). The tracked
   feet judge it too (``swap_feet_m``): ankle to foot points forward whichever foot is called
   left, so a limb group whose hips' or shoulders' line faces that way is kept as measured,
   and a body whose every line faces the other way is mirrored and exchanged back, whatever
   the prediction says and however it faces the camera;
2. the bone's measurement is the joint's measured position minus the parent's *output* of this
   frame: a ``Tracked`` joint with noise ``noise_tracked`` (scaled per joint by an online
   estimate of its innovation spread when ``adapt_noise``), an ``Inferred`` joint as a weak
   measurement of *direction only* — the camera's guess rescaled to the bone's length, noise
   ``noise_inferred`` (``use_inferred``), refused when it points more than
   ``inferred_gate_deg`` away from the predicted bone (the camera's guesses are often frozen
   or on the wrong side); a joint tracked again after a gap goes at most
   ``found_again_pull`` of the way to the camera's place that first frame, the limit rising
   evenly to none over ``found_again_s`` (a foot stepping into view glides there over a few
   frames instead of jumping);
3. a joint that is not ``Tracked`` but has a tracked child (``use_ik``) is also measured by
   two-bone IK: on the circle where its bone's sphere about the parent meets the child bone's
   sphere about the child, at the side the chain bent to when last seen (the pole), moved by
   how far the camera's joint sat from that answer while it was seen (along the parent–child
   line and away from it, averaged over ``ik_residual_s``: the camera's own lengths and joint
   placement, which the mean lengths do not have), and drawn back to where the joint was seen
   relative to the chain for as long as the parent–child reach has changed little since
   (``ik_hold_m``: a still limb's hidden knee stays, a bend moves it); with noise ``noise_ik``
   growing where the bend is ill-conditioned (near full stretch, by how far the joint moves if
   the reach is off by ``ik_slack`` of the chain), fused with the camera's guess by inverse
   variance;
4. optionally (``robust_sigmas`` > 0; off by default) a bone measurement's pull is capped
   by Huber's rule: an innovation beyond that many σ of the prediction's and the measurement's
   spread counts as one of that many σ, so that a camera's jump of a centimetre or more for a
   frame or two is not followed; the distance is the bone as the camera measured it (parent
   to joint) against the prediction, so that the whole body moving at once, the root's filter
   a frame behind, is not taken for a jump, and only on a joint tracked the frame before;
   before it, a **manoeuvre** (``maneuver_sigmas``): a joint whose innovation lay beyond that
   many σ this frame and the last, both the same way, is accelerating (a punch), not noisy
   (a pop is one frame, the camera's slow error within its noise), and its filter's position
   and velocity variances grow ``maneuver_gain`` times, so that it catches up in a frame or
   two, not five;
5. with no measurement the bone vector is predicted with its velocity decaying (time constant
   ``coast_tau_s``): an occluded limb keeps its last pose relative to its parent and moves with
   the body instead of falling back to a rest direction or drifting away;
6. **constraint** (``constrain``): the updated bone vector is projected onto its length and its
   velocity onto the plane across it (estimate projection), and the result is fed back into the
   filter; the output joint is parent + bone vector;
7. **tree fit** (``tree_fit_sweeps`` passes; 0: off): placed parent first, every joint would
   inherit its parent's miss (a shoulder the camera puts 2 cm off carries the whole arm 2 cm
   off). So the output skeleton is then moved towards where the camera puts its tracked joints,
   every length kept: the body's translation (the weighted mean miss), then each bone's direction
   parent before child (the direction that best fits the misses of the joints it carries, which
   move with it) — but for the trunk's axis (the bones carrying more than half the body), which
   turned to fit the arms and head would lean with every reach. The targets are each tracked
   joint's output plus the camera's miss of it averaged over ``tree_fit_tau_s`` (its placement of
   the joint, without the frame-to-frame noise); a miss that differs from that average by
   ``tree_fit_gate_m`` (a pop, a swap, the filter catching up) is not learnt, and a joint's pull
   follows at the same rate whether it is tracked, so that one flickering in and out of view does
   not jerk the skeleton. The fit is not fed back: the filters keep their own state.

A root without a measurement is estimated from its tracked children (child minus its predicted
bone vector), and a root the camera only guesses (``inferred``, as out of its view) from that
estimate and the guess blended by inverse variance (``fuse_inferred_root``); after
``max_root_coast_s`` with neither, the body's output is NaN until it is seen again. Output can
be sampled at any render time after the last frame (prediction of every filter, then the tree
put back together with the bone lengths and fitted as the last frame was).

Provenance: ``fitted`` (tracked, put on the bone length), ``estimated`` (inferred or unseen),
``swapped`` (a repaired left/right exchange), ``untracked`` (no output).
"""

from __future__ import annotations

from .offline import smooth_many
from .params import SkelfixParams
from .stage import SkelfixTracker

__all__ = ["SkelfixParams", "SkelfixTracker", "smooth_many"]
