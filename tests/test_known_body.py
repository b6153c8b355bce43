"""A body that comes back: the body file, the judge, warm starts live and offline, the commands
and the viewer's ``/body``."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import skelfix
from skelfix.bench.cases import SCENARIOS, UNUSUAL_BODIES, camera_seed
from skelfix.cli import main
from skelfix.errors import ConfigError, FormatError
from skelfix.formats.body import read_body, write_body
from skelfix.methods.skelfix.lengths import DEFAULT_HEIGHT_M
from skelfix.model.metrics import bone_lengths, mpjpe_mm
from skelfix.model.person import KnownBody, measured_lengths
from skelfix.model.recording import Recording, State
from skelfix.model.skeleton import KINECT_V2
from skelfix.pipeline import BodyFrame, LivePipeline, clean, learn_body
from skelfix.synth.performer import Proportions, perform
from skelfix.synth.simulator import CAMERAS, observe

from .server_helpers import running_server

_BONES = [KINECT_V2.joints[j] for j in range(KINECT_V2.n_joints) if KINECT_V2.parents[j] >= 0]


def _unusual(name: str) -> Proportions:
    height, child, factors = next((h, c, f) for n, h, c, f in UNUSUAL_BODIES if n == name)
    base = Proportions.person(height, seed=4242, child=child)
    return Proportions(base.height_m, {k: v * factors.get(k, 1.0) for k, v in base.scale.items()})


def _seen(prop: Proportions, motion: str, seed: int) -> tuple[Recording, Recording]:
    gt = perform(motion, seconds=6.0, seed=seed, proportions=prop)
    return observe(gt, camera=CAMERAS["front"], seed=camera_seed("test-known", motion, seed))


def _hand_written(path: Path, **change: Any) -> Path:
    """A body file as the format's docstring lays it out, written by hand (not by write_body)."""
    doc: dict[str, Any] = {
        "format": "skelfix-body", "version": 1, "topology": "kinect_v2", "source": "by hand",
        "bones": {b: {"length_m": 0.1 + 0.01 * k, "samples": 40} for k, b in enumerate(_BONES)},
    }  # fmt: skip
    doc.update(change)
    path.write_text(json.dumps(doc))
    return path


def test_a_hand_written_body_file_reads_as_laid_out(tmp_path: Path) -> None:
    body = read_body(_hand_written(tmp_path / "b.json"))
    for k, bone in enumerate(_BONES):
        assert body.lengths[KINECT_V2.index(bone)] == pytest.approx(0.1 + 0.01 * k)
    assert np.isnan(body.lengths[KINECT_V2.root])
    assert body.measured.sum() == len(_BONES)


@pytest.mark.parametrize(
    ("change", "said"),
    [
        ({"format": "bvh"}, "not a skelfix body file"),
        ({"version": 7}, "version 7"),
        ({"topology": "elephant"}, "unknown topology"),
        ({"bones": {"SpineMid": {"length_m": 0.2, "samples": 3}}}, "missing"),
        ({"bones": {**{b: {"length_m": 0.2, "samples": 1} for b in _BONES}, "Tail": {}}},
         "not kinect_v2 bones: Tail"),
        ({"bones": {b: {"length_m": "0.2", "samples": 1} for b in _BONES}}, "length_m must be"),
        ({"bones": {b: {"length_m": 0.2, "samples": -1} for b in _BONES}}, "samples must be"),
        ({"bones": {b: {"length_m": 0.2, "samples": True} for b in _BONES}}, "samples must be"),
        ({"bones": {b: {"length_m": 0.0, "samples": 1} for b in _BONES}}, "5 mm to 1.5 m"),
        ({"bones": {b: {"length_m": 1e300, "samples": 1} for b in _BONES}}, "5 mm to 1.5 m"),
    ],
)  # fmt: skip
def test_a_bad_body_file_is_one_line(tmp_path: Path, change: dict[str, Any], said: str) -> None:
    with pytest.raises(FormatError, match=said):
        read_body(_hand_written(tmp_path / "b.json", **change))


def test_not_json_and_too_large_are_refused(tmp_path: Path) -> None:
    bad = tmp_path / "x.json"
    bad.write_bytes(b"\xff{")
    with pytest.raises(FormatError, match="not a skelfix body file"):
        read_body(bad)
    bad.write_bytes(b" " * (2 << 20))
    with pytest.raises(FormatError, match="not a body file"):
        read_body(bad)


def test_learned_lengths_are_nearer_the_truth_than_the_cameras_own() -> None:
    """learn_body's lengths (skelfix-offline's) against the simulator's truth, beside the
    camera's raw joint-to-joint medians: the docstring's claim."""
    obs, truth = _seen(_unusual("long-legs"), "arm-raise", 3)
    known = learn_body(obs)
    bones = KINECT_V2.parent_array() >= 0
    want = np.nanmedian(bone_lengths(truth.bodies[0].positions, KINECT_V2), axis=0)
    raw, counts = measured_lengths(obs.bodies[0], KINECT_V2)
    ok = counts[bones] >= 10
    learned_mm = np.median(np.abs(known.lengths[bones] - want)[ok]) * 1000
    raw_mm = np.median(np.abs(raw[bones] - want)[ok]) * 1000
    print(f"learned {learned_mm:.1f} mm, raw {raw_mm:.1f} mm off the truth (median bone)")
    assert learned_mm < raw_mm
    assert learned_mm < 8.0


def test_bones_never_seen_are_predicted_and_say_so() -> None:
    obs, _ = _seen(_unusual("tall"), "jab", 1)
    body = obs.bodies[0]
    legs = [KINECT_V2.index(n) for n in ("KneeLeft", "AnkleLeft", "FootLeft")]
    body.states[:, legs] = State.NOT_TRACKED
    known = KnownBody.from_body(body, KINECT_V2)
    assert (known.samples[legs] == 0).all()
    assert not known.measured[legs].any()
    assert np.isfinite(known.lengths[legs]).all()  # from the measured ones, not NaN


def _live(obs: Recording, truth: Recording, body: KnownBody | None,
          joints: list[int]) -> tuple[float, LivePipeline]:  # fmt: skip
    """The take cleaned live, frame by frame; the error (mm) of ``joints`` wherever the camera
    did not track them."""
    live = LivePipeline("skelfix", KINECT_V2, body=body)
    b = obs.bodies[0]
    out = np.full_like(b.positions, np.nan)
    for f in np.flatnonzero(b.present):
        got = live.process(float(obs.times[f]), {"p": BodyFrame(b.positions[f], b.states[f])})
        out[f] = got["p"].positions
    hidden = np.zeros_like(b.states, dtype=bool)
    hidden[:, joints] = b.states[:, joints] != State.TRACKED
    return mpjpe_mm(out, truth.bodies[0].positions, hidden)[0], live


_LEGS = [KINECT_V2.index(f"{j}{s}") for j in ("Knee", "Ankle", "Foot") for s in ("Left", "Right")]


def test_a_child_starts_warm_from_their_own_file_and_a_strangers_is_left() -> None:
    """The child of the bench's unusual bodies: a first session (camera in front) makes their
    file; in a second, at a desk camera that never sees the legs, the legs come out nearer
    the truth from it than from the population's prior (by 4 mm at least), and the
    judge keeps it. A tall adult given the child's file is judged not to be the child: back on
    the population's prior."""
    child = _unusual("child")
    known = learn_body(_seen(child, "squat", 0)[0])
    camera, params = SCENARIOS["sim-upper"]["desk"]
    gt = perform("reach-across", seconds=6.0, seed=5, proportions=child)
    obs, truth = observe(gt, camera=camera, params=params, seed=77)
    cold, _ = _live(obs, truth, None, _LEGS)
    warm, live = _live(obs, truth, known, _LEGS)
    print(f"child at a desk, legs never seen: cold {cold:.1f}, warm {warm:.1f} mm")
    assert warm < cold - 4.0  # 74.8 -> 67.8 mm when written
    stage: Any = live.bodies["p"].stage
    assert not stage.pending[0]
    np.testing.assert_allclose(stage.prior[0], known.ratios(DEFAULT_HEIGHT_M))
    adult, adult_truth = _seen(_unusual("tall"), "reach-across", 6)
    _, other = _live(adult, adult_truth, known, _LEGS)
    stage = other.bodies["p"].stage
    assert not stage.pending[0]
    np.testing.assert_allclose(stage.prior[0], stage._population[0])


def test_offline_claims_judge_the_whole_take() -> None:
    child, adult = _unusual("child"), _unusual("tall")
    known = learn_body(_seen(child, "squat", 0)[0])
    again, tall = _seen(child, "jab", 2)[0], _seen(adult, "jab", 2)[0]
    assert known.claims([again.bodies[0], tall.bodies[0]]).tolist() == [True, False]
    # and the cleaned take differs from a cold one only for the body that is the child
    assert not np.allclose(clean(again, body=known).bodies[0].positions,
                           clean(again).bodies[0].positions, equal_nan=True)  # fmt: skip
    np.testing.assert_array_equal(clean(tall, body=known).bodies[0].positions,
                                  clean(tall).bodies[0].positions)  # fmt: skip


def test_a_method_without_lengths_refuses_a_body() -> None:
    known = learn_body(_seen(_unusual("broad"), "squat", 0)[0])
    with pytest.raises(ConfigError, match="skelfix methods"):
        LivePipeline("kinect-holt", KINECT_V2, body=known)
    with pytest.raises(ConfigError, match="skelfix methods"):
        clean(_seen(_unusual("broad"), "jab", 1)[0], "one-euro", body=known)


def test_clean_save_body_then_body(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    first, _ = _seen(_unusual("child"), "squat", 0)
    again, _ = _seen(_unusual("child"), "jab", 3)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    skelfix.write(first, a)
    skelfix.write(again, b)
    saved = tmp_path / "me.json"
    assert main(["clean", str(a), "-o", str(tmp_path / "a.clean.csv"),
                 "--save-body", str(saved)]) == 0  # fmt: skip
    said = capsys.readouterr().out
    assert f"wrote {saved}" in said
    assert "(a.csv body " in said
    assert "'s lengths" in said
    doc = json.loads(saved.read_text())
    assert doc["format"] == "skelfix-body"
    assert set(doc["bones"]) == set(_BONES)
    assert main(["clean", str(b), "-o", str(tmp_path / "b.clean.csv"), "--body", str(saved)]) == 0
    assert f"1 body started from {saved}" in capsys.readouterr().out
    # never over the input, and one person's lengths are of one recording
    before = a.read_bytes()
    assert main(["clean", str(b), "-o", str(tmp_path / "c.csv"), "--save-body", str(b)]) == 2
    assert "is the input" in capsys.readouterr().err
    assert main(["clean", str(b), "-o", str(tmp_path / "c.csv"), "--save-body", str(a)]) == 2
    assert "is not a body file" in capsys.readouterr().err
    assert a.read_bytes() == before
    # an earlier body file is the person's, updated
    assert main(["clean", str(b), "-o", str(tmp_path / "c.csv"), "--save-body", str(saved)]) == 0
    folder = tmp_path / "takes"
    folder.mkdir()
    skelfix.write(again, folder / "t.csv")
    assert main(["clean", str(folder), "-o", str(tmp_path / "out"), "--save-body",
                 str(tmp_path / "x.json")]) == 2  # fmt: skip
    assert "give one recording" in capsys.readouterr().err
    assert main(["clean", str(b), "-o", str(tmp_path / "d.csv"), "--body", str(a)]) == 2
    assert "not a skelfix body file" in capsys.readouterr().err


def test_a_folder_takes_body_and_redoes_its_files_when_the_body_changes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, out = tmp_path / "takes", tmp_path / "out"
    folder.mkdir()
    skelfix.write(_seen(_unusual("child"), "jab", 3)[0], folder / "t.csv")
    saved = tmp_path / "me.json"
    write_body(learn_body(_seen(_unusual("child"), "squat", 0)[0]), saved)
    cold = tmp_path / "cold"
    assert main(["clean", str(folder), "-o", str(cold)]) == 0
    assert main(["clean", str(folder), "-o", str(out), "--body", str(saved)]) == 0
    assert "1 cleaned" in capsys.readouterr().out
    assert (out / "t.csv").read_bytes() != (cold / "t.csv").read_bytes()
    assert main(["clean", str(folder), "-o", str(out), "--body", str(saved)]) == 0
    assert "1 already done" in capsys.readouterr().out
    write_body(learn_body(_seen(_unusual("tall"), "squat", 0)[0]), saved)
    assert main(["clean", str(folder), "-o", str(out), "--body", str(saved)]) == 0
    assert "1 cleaned" in capsys.readouterr().out


def _body_when_seen(base: str) -> tuple[bytes, str]:
    """``GET /body`` once a body has been seen long enough (404 until then), and its
    Content-Disposition."""
    t0 = time.monotonic()
    while True:
        try:
            with urllib.request.urlopen(f"{base}/body", timeout=5) as r:
                return r.read(), r.headers["Content-Disposition"]
        except urllib.error.HTTPError as e:
            if time.monotonic() - t0 > 60:
                raise AssertionError(e.read().decode()) from None
            time.sleep(0.5)


def test_serve_gives_a_live_bodys_lengths_at_body(tmp_path: Path) -> None:
    """A real serve (simulated performer) and a real HTTP client: /body is a body file that
    serve --body takes back; an unknown id is a 404 with the reason."""
    with running_server("--simulate", "squat") as (base, _):
        got, disposition = _body_when_seen(base)
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"{base}/body?id=nobody", timeout=5)
        assert err.value.code == 404
        assert "no live body 'nobody'" in err.value.read().decode()
    assert "attachment" in disposition
    saved = tmp_path / "live.json"
    saved.write_bytes(got)
    known = read_body(saved)
    assert known.measured.sum() >= 12
    with running_server("--simulate", "squat", "--body", str(saved)) as (base, _):
        again, _ = _body_when_seen(base)  # it serves from the file, and learns on
    assert json.loads(again)["format"] == "skelfix-body"
