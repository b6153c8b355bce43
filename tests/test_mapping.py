"""Other topologies onto Kinect v2 joints (and so onto avatar bones)."""

from __future__ import annotations

import numpy as np
import pytest

import skelfix
from skelfix.model.mapping import to_kinect_v2
from skelfix.model.recording import Body, Recording, State
from skelfix.model.skeleton import AZURE_KINECT, BLAZEPOSE, KINECT_V1, KINECT_V2, Topology
from skelfix.scene.avatar import bone_rotations

from .conftest import as_params, path_id, shared_files


def _random(topo: Topology, n: int = 5) -> Recording:
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(n, topo.n_joints, 3)) + [0, 1, 2.5]
    st = np.full((n, topo.n_joints), State.TRACKED, dtype=np.int8)
    return Recording(np.arange(n) / 30, topo, [Body("b", pos, st, np.ones(n, dtype=bool))])


@pytest.mark.parametrize("topo", [KINECT_V1, AZURE_KINECT, BLAZEPOSE], ids=lambda t: t.name)
def test_every_joint_is_filled_from_named_joints(topo: Topology) -> None:
    rec = _random(topo)
    k = to_kinect_v2(rec)
    assert k.topology is KINECT_V2
    assert np.all(np.isfinite(k.bodies[0].positions))
    src, dst = rec.bodies[0].positions, k.bodies[0].positions
    shoulder = {
        "kinect_v1": "ShoulderLeft",
        "azure_kinect": "SHOULDER_LEFT",
        "blazepose": "left_shoulder",
    }[topo.name]
    np.testing.assert_array_equal(
        dst[:, KINECT_V2.index("ShoulderLeft")], src[:, topo.index(shoulder)]
    )
    if topo is KINECT_V1:  # derived joints are marked inferred
        assert np.all(k.bodies[0].states[:, KINECT_V2.index("ThumbLeft")] == State.INFERRED)
    bone_rotations(dst)  # and the avatar bones can be computed


@pytest.mark.parametrize(
    "path",
    as_params(shared_files("kinect1_*/*skeleton3D.txt") + shared_files("kinect1_*/joints_*.txt")),
    ids=path_id,
)
def test_kinect_v1_files_map(path: object) -> None:
    k = to_kinect_v2(skelfix.read(path))  # type: ignore[arg-type]
    p = k.bodies[0].positions
    assert np.all(np.isfinite(p[:, KINECT_V2.index("HandTipLeft")]))
