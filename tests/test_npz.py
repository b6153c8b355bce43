"""The ``.npz`` format: a cleaned recording as arrays that plain ``numpy.load`` opens (no
pickles), arrays written by hand read back, and a damaged file refused by name."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.cli import main
from skelfix.errors import FormatError
from skelfix.model.recording import Provenance, State
from skelfix.model.skeleton import KINECT_V2
from skelfix.synth.performer import perform
from skelfix.synth.simulator import observe


@pytest.fixture(scope="module")
def cleaned() -> skelfix.Recording:
    obs, _ = observe(perform("arm-raise", seconds=2.0, seed=1), seed=4)
    return skelfix.clean(obs, "skelfix")


def test_numpy_alone_opens_a_cleaned_recording(cleaned: skelfix.Recording, tmp_path: Path) -> None:
    path = tmp_path / "take.npz"
    assert skelfix.write(cleaned, path) == "npz"
    body = cleaned.bodies[0]
    with np.load(path, allow_pickle=False) as z:  # numpy's reader, not ours
        assert z["positions"].shape == (1, cleaned.n_frames, 25, 3)
        np.testing.assert_array_equal(z["positions"][0], body.positions)
        np.testing.assert_array_equal(z["times"], cleaned.times)
        np.testing.assert_array_equal(z["states"][0], body.states)
        np.testing.assert_array_equal(z["present"][0], body.present)
        assert body.provenance is not None
        np.testing.assert_array_equal(z["provenance"][0], body.provenance)
        assert list(z["joints"]) == list(KINECT_V2.joints)
        assert z["parents"][KINECT_V2.index("ElbowLeft")] == KINECT_V2.index("ShoulderLeft")
        assert z["parents"][KINECT_V2.index("SpineBase")] == -1
        assert str(z["topology"]) == "kinect_v2"
        assert list(z["body_ids"]) == [body.id]
        assert json.loads(str(z["meta"]))["method"] == "skelfix"
        # The codes are the documented ones.
        assert set(np.unique(z["states"])) <= {State.NOT_TRACKED, State.INFERRED, State.TRACKED}
        assert Provenance.FITTED in set(np.unique(z["provenance"]))
    back = skelfix.read(path)
    np.testing.assert_array_equal(back.bodies[0].positions, body.positions)
    assert back.meta["format"] == "npz"


def test_arrays_written_by_hand_are_read(tmp_path: Path) -> None:
    n, j = 4, KINECT_V2.n_joints
    pos = np.random.default_rng(0).normal(size=(2, n, j, 3))
    path = tmp_path / "hand.npz"
    np.savez(path, times=np.arange(n) / 30.0, positions=pos,
             states=np.full((2, n, j), 2, np.int8), present=np.ones((2, n), bool),
             body_ids=np.array(["a", "b"]), joints=np.array(KINECT_V2.joints),
             parents=np.asarray(KINECT_V2.parent_array()),
             topology=np.array("kinect_v2"))  # fmt: skip
    rec = skelfix.read(path)
    assert [b.id for b in rec.bodies] == ["a", "b"]
    np.testing.assert_array_equal(rec.bodies[1].positions, pos[1])
    assert rec.bodies[0].provenance is None  # raw input: no provenance array


def test_a_damaged_npz_is_refused_by_name(cleaned: skelfix.Recording, tmp_path: Path) -> None:
    good = tmp_path / "good.npz"
    skelfix.write(cleaned, good)
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(FormatError, match=r"cut\.npz"):
        skelfix.read(cut)
    few = tmp_path / "few.npz"
    np.savez(few, times=np.zeros(3))
    with pytest.raises(FormatError, match="no positions"):
        skelfix.read(few)
    with zipfile.ZipFile(good) as z:
        intact = {n[:-4]: np.load(z.open(n)) for n in z.namelist()}
    arrays = dict(intact, states=intact["states"][:, :-1])
    short = tmp_path / "short.npz"
    np.savez(short, **arrays)
    with pytest.raises(FormatError, match="states has the wrong shape"):
        skelfix.read(short)
    one = tmp_path / "one.npz"
    with open(one, "wb") as fh:
        np.save(fh, np.zeros(3))  # a lone .npy under the .npz name
    with pytest.raises(FormatError, match=r"not an \.npz archive"):
        skelfix.read(one)
    for name, value, message in (
        ("states", np.full_like(intact["states"], 7), "tracking states outside 0-2"),
        ("provenance", np.full_like(intact["provenance"], 99), "unknown provenance codes"),
        ("positions", np.full_like(intact["positions"], np.inf), "infinite positions"),
        ("times", intact["times"][::-1].copy(), "times go backwards"),
    ):
        odd = tmp_path / f"odd-{name}.npz"
        np.savez(odd, **dict(intact, **{name: value}))
        with pytest.raises(FormatError, match=message) as err:
            skelfix.read(odd)
        assert odd.name in str(err.value)
    pickled = tmp_path / "pickled.npz"
    arrays = {n: v for n, v in arrays.items() if n != "states"}
    np.savez(pickled, states=np.array([object()]), **arrays)
    with pytest.raises(FormatError, match=r"pickled\.npz"):  # numpy refuses to unpickle
        skelfix.read(pickled)


def test_clean_a_folder_into_npz(tmp_path: Path) -> None:
    src = tmp_path / "in"
    src.mkdir()
    for k in range(2):
        obs, _ = observe(perform("squat", seconds=1.0, seed=k), seed=k)
        skelfix.write(obs, src / f"S001C001P00{k}R001A001.skeleton")
    out = tmp_path / "out"
    assert main(["clean", str(src), "-o", str(out), "--to", "npz"]) == 0
    made = sorted(out.glob("*.npz"))
    assert [p.stem for p in made] == ["S001C001P000R001A001", "S001C001P001R001A001"]
    with np.load(made[0], allow_pickle=False) as z:
        assert np.isfinite(z["positions"]).all(axis=-1).mean() > 0.9
        assert (
            json.loads(str(z["meta"]))["method"] == "skelfix-offline"
        )  # the default for whole recordings
