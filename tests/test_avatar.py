"""Joint rotations: T-pose identities, rigid-motion invariance, bones pointing right, no flips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skelfix.model.rotations import euler_matrix
from skelfix.model.skeleton import KINECT_V2
from skelfix.scene.avatar import (
    BONES,
    bone_rotations,
    matrix_to_quat,
    quat_to_matrix,
    t_pose,
    unity_euler_deg,
    unity_positions,
    unity_rotations,
)
from skelfix.synth.performer import MOTIONS, perform


def test_t_pose_gives_identities() -> None:
    glob, local = bone_rotations(t_pose(1.6)[None])
    np.testing.assert_allclose(local, np.broadcast_to(np.eye(3), local.shape), atol=1e-12)
    np.testing.assert_allclose(glob, np.broadcast_to(np.eye(3), glob.shape), atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(
    angles=st.tuples(*[st.floats(-180, 180)] * 3),
    motion=st.sampled_from(list(MOTIONS)),
    frame=st.integers(0, 200),
)
def test_a_rigid_turn_changes_only_the_root(
    angles: tuple[float, float, float], motion: str, frame: int
) -> None:
    pos = perform(motion, seconds=8.0, rate_hz=30.0).bodies[0].positions[frame : frame + 1]
    rot = euler_matrix(np.array(angles), "ZYX")
    turned = pos @ rot.T + np.array([0.3, -0.2, 1.5])
    g0, l0 = bone_rotations(pos)
    g1, l1 = bone_rotations(turned)
    np.testing.assert_allclose(l1[:, 1:], l0[:, 1:], atol=1e-9)
    np.testing.assert_allclose(g1[:, 0], rot @ g0[:, 0], atol=1e-9)


@pytest.mark.parametrize("motion", list(MOTIONS))
def test_rotations_turn_rest_bones_onto_observed_bones_without_flips(motion: str) -> None:
    pos = perform(motion, seconds=10.0, rate_hz=30.0).bodies[0].positions
    glob, _ = bone_rotations(pos)
    rest = t_pose()
    j = KINECT_V2.index
    for k, b in enumerate(BONES):
        if b.tip == b.joint:
            continue
        d0 = rest[j(b.tip)] - rest[j(b.joint)]
        d = pos[:, j(b.tip)] - pos[:, j(b.joint)]
        mapped = glob[:, k] @ (d0 / np.linalg.norm(d0))
        np.testing.assert_allclose(
            mapped, d / np.linalg.norm(d, axis=-1, keepdims=True), atol=1e-9, err_msg=b.name
        )
        # Stable: between frames 1/30 s apart no bone turns by more than 45°. (The hands follow
        # the thumb, which the procedural performer swings crudely; they are left out here.)
        if b.name.endswith("Hand"):
            continue
        rel = np.einsum("tji,tjk->tik", glob[1:, k], glob[:-1, k])
        angle = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
        assert angle.max() < 45, (b.name, angle.max())


def test_quaternions_and_unity_frame() -> None:
    rng = np.random.default_rng(4)
    m = euler_matrix(rng.uniform(-180, 180, size=(50, 3)), "ZXY")
    q = matrix_to_quat(m)
    np.testing.assert_allclose(quat_to_matrix(q), m, atol=1e-12)
    mu = unity_rotations(m)
    np.testing.assert_allclose(np.linalg.det(mu), 1.0)  # still proper rotations
    e = unity_euler_deg(mu)
    back = euler_matrix(e, "YXZ")
    np.testing.assert_allclose(back, mu, atol=1e-9)
    # A person's left hand (−X) half a metre towards the camera (−Z) in the room frame: in Unity
    # the humanoid faces +Z with its left at −X, so the hand stays at −X and goes to +Z.
    p = unity_positions(np.array([[-0.2, 1.0, -0.5]]))
    np.testing.assert_allclose(p, [[-0.2, 1.0, 0.5]])
