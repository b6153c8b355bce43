"""``skelfix clean DIR --to pyskl -o OUT.pkl``: the pyskl / mmaction2 3D skeleton annotation file
as pyskl's ``tools/data/README.md`` documents it, read back by the standard library's own
pickle machine (``pickletools`` walks every opcode; ``pickle.load`` builds it)."""

from __future__ import annotations

import io
import pickle
import pickletools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import skelfix
from skelfix.cli import main
from skelfix.model.recording import Body, Provenance, Recording
from skelfix.synth.waving import waving

from .conftest import shared_files

#: documented keys of a 3D annotation (img_shape and original_shape are for 2D only)
KEYS = {"frame_dir", "label", "total_frames", "keypoint", "keypoint_score"}
NAMES = ("S001C001P001R001A001", "S001C002P003R002A013", "S002C003P008R001A050",
         "S003C001P002R002A060")  # fmt: skip


def _folder(tmp_path: Path) -> Path:
    """Takes named as NTU's: one person, and two in the A050 take (a two-person action)."""
    src = tmp_path / "nturgb+d_skeletons"
    src.mkdir()
    for k, name in enumerate(NAMES):
        rec = waving(seconds=2.0, seed=k)
        if name.endswith("A050"):
            other = waving(seconds=2.0, seed=10 + k).bodies[0]
            b2 = Body("72057594037931199", other.positions + [0.9, 0, 0.3], other.states,
                      other.present)  # fmt: skip
            rec = Recording(rec.times, rec.topology, [rec.bodies[0], b2], dict(rec.meta))
        skelfix.write(rec, src / f"{name}.skeleton")
    return src


def _load(path: Path) -> dict[str, Any]:
    data = path.read_bytes()
    pickletools.dis(data, out=io.StringIO())  # every opcode well formed, the stack empty at STOP
    out = pickle.loads(data)
    assert isinstance(out, dict)
    return out


def test_the_annotation_file_as_pyskl_documents_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = _folder(tmp_path)
    pkl = tmp_path / "ntu60_3danno.pkl"
    assert main(["clean", str(src), "--to", "pyskl", "-o", str(pkl)]) == 0
    assert f"wrote {pkl} (pyskl, 4 takes" in capsys.readouterr().out
    data = _load(pkl)
    assert set(data) == {"split", "annotations"}
    # NTU-60 (no action past 60): cross-subject and cross-view. P001, P002 and P008 are
    # training performers, P003 is not; cameras 2 and 3 train, camera 1 is the validation view.
    assert data["split"] == {
        "xsub_train": ["S001C001P001R001A001", "S002C003P008R001A050", "S003C001P002R002A060"],
        "xsub_val": ["S001C002P003R002A013"],
        "xview_train": ["S001C002P003R002A013", "S002C003P008R001A050"],
        "xview_val": ["S001C001P001R001A001", "S003C001P002R002A060"],
    }
    annos = {a["frame_dir"]: a for a in data["annotations"]}
    assert sorted(annos) == sorted(NAMES)
    for name, a in annos.items():
        assert set(a) == KEYS
        assert a["label"] == int(name[-3:]) - 1
        kp, score = a["keypoint"], a["keypoint_score"]
        assert kp.dtype == np.float32
        assert score.dtype == np.float32
        assert kp.ndim == 4
        assert kp.shape[1:] == (a["total_frames"], 25, 3)
        assert score.shape == kp.shape[:3]
        assert kp.shape[0] == (2 if name.endswith("A050") else 1)  # both people kept
        assert np.isfinite(kp).all()
        assert ((score >= 0) & (score <= 1)).all()
        part = skelfix.read(pkl.with_name(pkl.name + ".parts") / f"{name}.npz")
        b = part.bodies[0]
        here = b.present[:, None] & np.isfinite(b.positions).all(axis=-1)
        assert np.allclose(kp[0][here], b.positions[here], atol=1e-6)  # float32 of the cleaned
        assert (kp[0][~here] == 0).all()
        assert b.provenance is not None
        tracked = b.provenance == Provenance.TRACKED
        assert (score[0][tracked & here] == 1).all()  # the camera's own measurement
        assert (score[0][~here] == 0).all()
        assert (score[0][(b.provenance == Provenance.ESTIMATED) & here] < 1).all()


def test_ntu120_takes_get_the_cross_setup_protocol(tmp_path: Path) -> None:
    src = tmp_path / "in"
    src.mkdir()
    for name in ("S001C001P001R001A061", "S002C001P003R001A001", "S018C002P045R001A120"):
        skelfix.write(waving(seconds=1.0, seed=1), src / f"{name}.skeleton")
    pkl = tmp_path / "ntu120.pkl"
    assert main(["clean", str(src), "--to", "pyskl", "-o", str(pkl)]) == 0
    split = _load(pkl)["split"]
    assert split["xset_train"] == ["S002C001P003R001A001", "S018C002P045R001A120"]  # even setups
    assert split["xset_val"] == ["S001C001P001R001A061"]
    assert split["xsub_train"] == ["S001C001P001R001A061", "S018C002P045R001A120"]
    assert "xview_train" not in split


def test_a_second_run_resumes_and_an_interrupted_one_leaves_the_file_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    src = _folder(tmp_path)
    pkl = tmp_path / "out.pkl"
    args = ["clean", str(src), "--to", "pyskl", "-o", str(pkl)]
    assert main(args) == 0
    first = pkl.read_bytes()
    capsys.readouterr()
    assert main(args) == 0
    assert "4 already done" in capsys.readouterr().out  # nothing cleaned again
    assert pkl.read_bytes() == first
    import skelfix.dataset.pyskl as pyskl

    real, calls = pyskl.annotation, []

    def dies_on_the_third(rec: Recording, name: str, *args: Any) -> dict[str, Any]:
        calls.append(name)
        if len(calls) == 3:
            raise KeyboardInterrupt  # as a user's Ctrl-C in the middle of the file
        return real(rec, name, *args)

    monkeypatch.setattr(pyskl, "annotation", dies_on_the_third)
    assert main(args) == 130
    assert pkl.read_bytes() == first  # the earlier file, whole
    assert not list(tmp_path.glob(".out.pkl.*"))  # and no torn temporary one


def test_names_that_are_not_ntu_are_refused_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "in"
    src.mkdir()
    skelfix.write(waving(seconds=1.0, seed=1), src / "take.skeleton")
    assert main(["clean", str(src), "--to", "pyskl", "-o", str(tmp_path / "o.pkl")]) == 2
    assert "--to pyskl takes NTU RGB+D takes" in capsys.readouterr().err
    assert not (tmp_path / "o.pkl.parts").exists()
    assert main(["clean", str(src), "--to", "pyskl", "-o", str(tmp_path / "o.json")]) == 2
    assert "-o NAME.pkl" in capsys.readouterr().err


@pytest.mark.parametrize("pattern", ["ntu_rgbd_*/*.skeleton"])
def test_the_shared_ntu_takes(tmp_path: Path, pattern: str) -> None:
    files = shared_files(pattern)
    if not files:
        pytest.skip("the shared NTU RGB+D takes are not here")
    src = tmp_path / "in"
    src.mkdir()
    for f in files:  # linked, not copied: the data stays where it is
        (src / f.name).symlink_to(f)
    pkl = tmp_path / "shared.pkl"
    assert main(["clean", str(src), "--to", "pyskl", "-o", str(pkl)]) == 0
    annos = _load(pkl)["annotations"]
    assert len(annos) == len(files)
    for a in annos:
        raw = skelfix.read(src / f"{a['frame_dir']}.skeleton")
        assert a["total_frames"] == raw.n_frames
        people = 2 if int(a["frame_dir"][-3:]) >= 50 else 1  # NTU-60's two-person actions
        assert a["keypoint"].shape[0] == min(people, len(raw.bodies)), a["frame_dir"]


def test_a_phantom_is_left_out_and_both_people_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A two-person take where the camera also fitted a skeleton to an object (a new fit each
    frame, moving more than either person): the two people are the annotation's, the phantom
    is left out and the line says why (the motion rank alone would have kept it)."""
    src = tmp_path / "in"
    src.mkdir()
    a, b = waving(seconds=3.0, seed=1).bodies[0], waving(seconds=3.0, seed=2).bodies[0]
    rng = np.random.default_rng(4)
    anchor = a.positions[:, :1] + [1.5, 0.0, 1.0]
    fit = anchor + rng.uniform([-0.3, -0.6, -0.2], [0.3, 0.6, 0.2], a.positions.shape)
    bodies = [a, Body("72057594037931199", b.positions + [0.9, 0, 0.3], b.states, b.present),
              Body("72057594037931300", fit, a.states.copy(), a.present.copy())]  # fmt: skip
    rec = waving(seconds=3.0, seed=1)
    skelfix.write(Recording(rec.times, rec.topology, bodies, dict(rec.meta)),
                  src / "S001C002P001R001A055.skeleton")  # fmt: skip
    pkl = tmp_path / "out.pkl"
    assert main(["clean", str(src), "--to", "pyskl", "-o", str(pkl)]) == 0
    out = capsys.readouterr().out
    assert "1 body left out" in out
    assert "left out: S001C002P001R001A055 body 72057594037931300: bones vary" in out
    (anno,) = _load(pkl)["annotations"]
    assert anno["keypoint"].shape[0] == 2
    part = skelfix.read(tmp_path / "out.pkl.parts" / "S001C002P001R001A055.npz")
    first = part.bodies[0]
    here = first.present[:, None] & np.isfinite(first.positions).all(axis=-1)
    assert np.allclose(anno["keypoint"][0][here], first.positions[here], atol=1e-6)
