"""The public API is what ``__all__`` says, and each name in it exists."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import skelfix

MODULES = ["skelfix", "skelfix.model.skeleton", "skelfix.model.recording", "skelfix.errors",
           "skelfix.formats", "skelfix.model.metrics", "skelfix.model.mapping",
           "skelfix.model.frames", "skelfix.model.rotations", "skelfix.methods",
           "skelfix.pipeline", "skelfix.sources", "skelfix.methods.skelfix",
           "skelfix.methods.paper", "skelfix.methods.baselines"]  # fmt: skip


@pytest.mark.parametrize("name", MODULES)
def test_all_names_exist(name: str) -> None:
    mod = importlib.import_module(name)
    assert mod.__all__, name
    for attr in mod.__all__:
        assert hasattr(mod, attr), f"{name}.{attr}"


def test_top_level_api_is_exactly_this() -> None:
    """Pinned: a name added to or removed from the public API is a decision, made here too."""
    assert skelfix.__all__ == [
        "FORMATS", "METHODS", "TOPOLOGIES", "Body", "BodyFrame", "FormatError", "LivePipeline",
        "MethodError", "Provenance", "ReadOptions", "Recording", "RecordingError",
        "SkelfixError", "State", "Topology", "TruncatedFileError", "UnknownFormatError",
        "__version__", "bone_length_cv", "clean", "read", "state_shares", "to_kinect_v2",
        "topology_by_name", "write",
    ]  # fmt: skip


def test_clean_an_array_and_a_recording_alike() -> None:
    """``skelfix.clean`` of one body's array gives that body of ``clean`` of the recording."""
    from skelfix.synth.waving import waving

    rec = waving(seconds=2.0, seed=3)
    body = rec.bodies[0]
    whole = skelfix.clean(rec)
    assert isinstance(whole, skelfix.Recording)
    arr = skelfix.clean(body.positions, times=rec.times, states=body.states, topology="kinect_v2")
    np.testing.assert_allclose(arr, whole.bodies[0].positions, atol=1e-12, equal_nan=True)
    grid = skelfix.clean(body.positions, "paper", times=rec.times, states=body.states, rate=90)
    assert grid.shape[0] == int(np.floor((rec.times[-1] - rec.times[0]) * 90 + 1e-9)) + 1
    with pytest.raises(skelfix.RecordingError, match="topology="):
        skelfix.clean(np.zeros((5, 7, 3)))
    with pytest.raises(skelfix.RecordingError, match=r"\(T, J, 3\)"):
        skelfix.clean(np.zeros((5, 25)))


def test_live_pipeline_push_and_sample() -> None:
    """``push`` takes bare positions (tracked where finite); ``sample`` keeps bone lengths."""
    from skelfix.synth.waving import waving

    rec = waving(seconds=2.0, seed=4)
    b = rec.bodies[0]
    live = skelfix.LivePipeline()
    assert live.method == "skelfix"
    for f in range(rec.n_frames):
        out = live.push(float(rec.times[f]), {"p": b.positions[f]})
    assert set(out) == {"p"}
    assert np.isfinite(out["p"].positions).all()
    topo = skelfix.topology_by_name("kinect_v2")
    pose = live.sample(float(rec.times[-1]) + 1 / 90)["p"]
    for parent, child in ((topo.index("ShoulderLeft"), topo.index("ElbowLeft")),):
        a = np.linalg.norm(pose[child] - pose[parent])
        c = np.linalg.norm(out["p"].positions[child] - out["p"].positions[parent])
        assert abs(a - c) < 1e-9
    with pytest.raises(skelfix.MethodError, match="unknown method"):
        skelfix.LivePipeline("nope")


def test_error_hierarchy() -> None:
    assert issubclass(skelfix.TruncatedFileError, skelfix.FormatError)
    assert issubclass(skelfix.FormatError, skelfix.SkelfixError)
    assert issubclass(skelfix.FormatError, ValueError)
    e = skelfix.FormatError("bad", path="f.csv", line=3, frame=2, expected="1", found="2")
    assert str(e) == "f.csv:3: bad; frame 2; expected 1; found '2'"
