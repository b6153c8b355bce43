from __future__ import annotations

import numpy as np
import pytest

from skelfix.model.skeleton import (
    AZURE_KINECT,
    BLAZEPOSE,
    KINECT_V1,
    KINECT_V2,
    TOPOLOGIES,
    Topology,
    blazepose_with_synthetic,
    topology_by_name,
)


def test_kinect_v2_parents_match_the_sdk_bone_list() -> None:
    sdk = [-1, 0, 20, 2, 20, 4, 5, 6, 20, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18, 1, 7, 6, 11, 10]
    assert list(KINECT_V2.parents) == sdk
    assert KINECT_V2.joints[KINECT_V2.root] == "SpineBase"
    assert KINECT_V2.parents[KINECT_V2.index("ThumbLeft")] == KINECT_V2.index("WristLeft")


def test_azure_parents_match_the_sdk() -> None:
    sdk = [-1, 0, 1, 2, 2, 4, 5, 6, 7, 8, 7, 2, 11, 12, 13, 14, 15, 14, 0, 18, 19, 20, 0, 22, 23]
    sdk += [24, 3, 26, 26, 26, 26, 26]
    assert list(AZURE_KINECT.parents) == sdk
    assert AZURE_KINECT.n_joints == 32


@pytest.mark.parametrize("topo", list(TOPOLOGIES.values()), ids=lambda t: t.name)
def test_order_puts_parents_first_and_mirror_is_an_involution(topo: Topology) -> None:
    order = topo.order()
    assert sorted(order) == list(range(topo.n_joints))
    pos = {j: k for k, j in enumerate(order)}
    for j, p in enumerate(topo.parents):
        if p >= 0:
            assert pos[p] < pos[j]
    m = topo.mirror()
    assert all(m[m[j]] == j for j in range(topo.n_joints))
    for left, right in topo.mirror_pairs:
        assert m[topo.index(left)] == topo.index(right)


def test_mirror_respects_the_tree() -> None:
    for topo in (KINECT_V2, KINECT_V1, AZURE_KINECT, BLAZEPOSE):
        m = topo.mirror()
        for j, p in enumerate(topo.parents):
            if p >= 0:
                assert topo.parents[m[j]] == m[p], (topo.name, topo.joints[j])


def test_blazepose_keeps_mediapipe_numbering_and_adds_mid_joints() -> None:
    assert BLAZEPOSE.joints[0] == "nose"
    assert BLAZEPOSE.joints[32] == "right_foot_index"
    assert BLAZEPOSE.joints[BLAZEPOSE.root] == "mid_hip"
    lm = np.random.default_rng(1).normal(size=(4, 33, 3))
    full = blazepose_with_synthetic(lm)
    assert full.shape == (4, 35, 3)
    np.testing.assert_allclose(full[:, 33], 0.5 * (lm[:, 23] + lm[:, 24]))
    np.testing.assert_allclose(full[:, 34], 0.5 * (lm[:, 11] + lm[:, 12]))
    with pytest.raises(ValueError, match="33, 3"):
        blazepose_with_synthetic(np.zeros((2, 32, 3)))


def test_bad_topologies_are_refused() -> None:
    with pytest.raises(ValueError, match="cycle"):
        Topology("loop", ("a", "b", "c"), (-1, 2, 1))
    with pytest.raises(ValueError, match="unique"):
        Topology("dup", ("a", "a"), (-1, 0))
    with pytest.raises(KeyError, match="known"):
        topology_by_name("kinect_v9")
    with pytest.raises(KeyError, match="no joint"):
        KINECT_V2.index("Tail")


def test_roots_and_the_kernels_parent_table() -> None:
    """A skeleton has one root; a marker set's every marker is one; the kernels' table has each
    root as its own parent and every other joint's parent as the topology says."""
    from skelfix.model.skeleton import KINECT_V2, VICON_PLUGIN_GAIT_39, Topology

    assert KINECT_V2.roots == (KINECT_V2.root,) == (KINECT_V2.index("SpineBase"),)
    assert VICON_PLUGIN_GAIT_39.roots == tuple(range(VICON_PLUGIN_GAIT_39.n_joints))
    forest = Topology("forest", ("r0", "a", "r1", "b", "m"), (-1, 0, -1, 2, -1))
    assert forest.roots == (0, 2, 4)
    assert forest.own_parents().tolist() == [0, 0, 2, 2, 4]
    assert KINECT_V2.own_parents()[KINECT_V2.index("ElbowLeft")] == KINECT_V2.index("ShoulderLeft")
