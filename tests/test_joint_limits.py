"""Joints a body can take: a knee the camera does not track is not put where no hip puts it.

The check is written from the anatomy, not from the kernel's rule: in the trunk's frame (up from
the pelvis to the chest, right from the left hip to the right, forward = up × right in the
right-handed internal frame) a knee is above its hip only when the thigh points forward (the hip
flexed past 90°), never behind or out to the side.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

import skelfix
from skelfix.methods.skelfix import SkelfixParams
from skelfix.methods.skelfix.stage import SkelfixTracker
from skelfix.model.recording import State
from skelfix.model.skeleton import KINECT_V2

from .conftest import SHARED_DATA
from .kernel_inputs import side_on_walk
from .reference.tracker import ReferenceTracker

J = KINECT_V2.index
LEGS_OUT_OF_VIEW = SHARED_DATA / "kinect2_msft_labanotation" / "KinectReader_joints.csv"


def impossible_knee(p: npt.NDArray[np.float64], side: str) -> npt.NDArray[np.bool_]:
    """Frames ``(T,)`` where the knee is above its hip (along the trunk's up) while the thigh
    does not point forward, or where the thigh points more than 60° out from the body's side
    plane: positions a hip cannot take."""
    up = p[:, J("SpineShoulder")] - p[:, J("SpineBase")]
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    right = p[:, J("HipRight")] - p[:, J("HipLeft")]
    right -= np.sum(right * up, axis=1, keepdims=True) * up
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    forward = np.cross(up, right)
    thigh = p[:, J(f"Knee{side}")] - p[:, J(f"Hip{side}")]
    thigh /= np.linalg.norm(thigh, axis=1, keepdims=True)
    outward = right if side == "Right" else -right
    rises = np.sum(thigh * up, axis=1) > 0.05  # above the hip by more than a few degrees
    ahead = np.sum(thigh * forward, axis=1) > 0
    sideways = np.sum(thigh * outward, axis=1) > np.sin(np.radians(60))
    return np.asarray((rises & ~ahead) | sideways)


def test_trunk_frame_of_a_person_facing_the_camera() -> None:
    """The check's own frame: a person facing the camera faces −Z in the camera frame; a knee
    lifted in front is possible, the same knee behind or straight out is not."""
    p = np.zeros((3, KINECT_V2.n_joints, 3))
    p[:, J("SpineBase")] = (0, 0, 2)
    p[:, J("SpineShoulder")] = (0, 0.5, 2)
    p[:, J("HipLeft")], p[:, J("HipRight")] = (-0.1, 0, 2), (0.1, 0, 2)  # left at smaller x
    p[0, J("KneeRight")] = (0.1, 0.1, 1.6)  # lifted, in front (towards the camera)
    p[1, J("KneeRight")] = (0.1, 0.1, 2.4)  # lifted, behind
    p[2, J("KneeRight")] = (0.5, 0.0, 2.0)  # straight out
    assert impossible_knee(p, "Right").tolist() == [False, True, True]


@pytest.mark.skipif(not LEGS_OUT_OF_VIEW.is_file(), reason=f"{LEGS_OUT_OF_VIEW} not present")
def test_untracked_knees_stay_where_a_hip_puts_them_on_a_real_take() -> None:
    """The shared legs-out-of-view take: the camera only infers the knees in most frames, and
    its guesses and a filter coasting on them put a knee behind or beside the body. The default
    method leaves at most 3 % of the untracked knees there, fewer than the camera's own guesses,
    and far fewer than with the limits off."""
    rec = skelfix.read(LEGS_OUT_OF_VIEW)
    raw = rec.bodies[0]
    counts: dict[str, int] = {}
    untracked_total = 0
    for method in ("raw", "skelfix", "skelfix:joint_limits=false,inferred_gate_s=1e9"):
        p = raw.positions if method == "raw" else skelfix.clean(rec, method).bodies[0].positions
        n = 0
        untracked_total = 0
        for side in ("Left", "Right"):
            untracked = raw.states[:, J(f"Knee{side}")] != State.TRACKED
            n += int((impossible_knee(p, side) & untracked).sum())
            untracked_total += int(untracked.sum())
        counts[method] = n
    assert untracked_total > 600
    assert counts["skelfix"] <= 0.03 * untracked_total, counts
    assert counts["skelfix"] < counts["raw"], counts
    assert counts["skelfix"] * 5 < counts["skelfix:joint_limits=false,inferred_gate_s=1e9"], counts


def _knee_up_take(seed: int, tracked_first: bool) -> tuple[
    npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.int8]
]:  # fmt: skip
    """A side-on walk whose right knee the camera guesses straight out to the side of the
    hip (a split no hip does), at the thigh's length, for 90 frames: from the start
    (``tracked_first`` false: never tracked before), or after 30 frames of tracking it where it
    is; then the knee and ankle are only inferred, where they really are."""
    times, pos, states = side_on_walk(seed)
    knee, hip, ankle = J("KneeRight"), J("HipRight"), J("AnkleRight")
    up = slice(30, 120) if tracked_first else slice(0, 90)
    out = pos[up, hip] - pos[up, J("HipLeft")]
    out /= np.linalg.norm(out, axis=-1, keepdims=True)
    pos[up, knee] = pos[up, hip] + 0.42 * out
    states[up, knee] = State.INFERRED
    states[up.start :, ankle] = State.INFERRED
    states[up.stop :, knee] = State.INFERRED
    if tracked_first:
        states[: up.start, [knee, ankle]] = State.TRACKED
    return times, pos, states


def test_limits_and_gate_window_kernel_equals_reference() -> None:
    """The compiled kernel and the plain-numpy reference agree frame by frame where the limits
    and the inferred gate's window act; and they act: off, the knee is put beside the body in
    some frames of the four takes (114 when written), on, in at most three: the first frame of
    a knee never tracked, where nothing of the body is known yet, in both takes that start so,
    and one frame of one of them (two before the simulator's walk-circle faced the way it
    walks)."""
    bad = [0, 0]
    for seed in (0, 1):
        for tracked_first in (False, True):
            times, pos, states = _knee_up_take(seed, tracked_first)
            for k, params in enumerate((SkelfixParams(), SkelfixParams(joint_limits=False))):
                a, b = SkelfixTracker(KINECT_V2, params), ReferenceTracker(KINECT_V2, params)
                got = []
                for f in range(len(times)):
                    ra, pa = a.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
                    rb, pb = b.step(times[f : f + 1], pos[f : f + 1], states[f : f + 1])
                    where = f"seed {seed}, tracked first {tracked_first}, frame {f}"
                    np.testing.assert_allclose(ra, rb, atol=1e-9, equal_nan=True, err_msg=where)
                    np.testing.assert_array_equal(pa, pb, err_msg=where)
                    got.append(ra[0])
                with np.errstate(invalid="ignore"):
                    bad[k] += int(impossible_knee(np.asarray(got), "Right").sum())
    assert bad[0] <= 3, bad
    assert bad[1] >= 6, bad
