"""Live and offline run the same math; bodies come and go; output at the display's rate."""

from __future__ import annotations

import numpy as np
import pytest

from skelfix.errors import RecordingError
from skelfix.methods import METHODS, make_method, parse_method
from skelfix.model.recording import Body, Provenance, Recording
from skelfix.model.skeleton import KINECT_V2
from skelfix.pipeline import BodyFrame, LivePipeline, clean, clean_many
from skelfix.synth.waving import waving

SPECS = [
    *(m for m, s in METHODS.items() if not s.offline),
    "kinect-holt:very-smooth",
    "one-euro:beta=5",
    "paper:outside=keep",
]


def _two_bodies() -> Recording:
    a = waving(seconds=3.0, seed=1)
    b = waving(seconds=3.0, seed=2, distance_m=3.0)
    body_b = b.bodies[0]
    body_b.id = "second"
    body_b.present[20:25] = False  # a short gap: state kept
    body_b.present[40:80] = False  # a long gap (1.3 s): state dropped
    for arr in (body_b.positions,):
        arr[~body_b.present] = np.nan
    body_b.states[~body_b.present] = 0
    return Recording(a.times, KINECT_V2, [a.bodies[0], body_b], a.meta)


@pytest.mark.parametrize("spec", SPECS)
def test_live_and_offline_agree(spec: str) -> None:
    rec = _two_bodies()
    offline = clean(rec, spec)
    live = LivePipeline(spec, KINECT_V2, drop_after_s=1.0)
    for f in range(rec.n_frames):
        frame = {b.id: BodyFrame(b.positions[f], b.states[f]) for b in rec.bodies if b.present[f]}
        out = live.process(float(rec.times[f]), frame)
        for b in offline.bodies:
            if b.present[f]:
                np.testing.assert_allclose(
                    out[b.id].positions, b.positions[f], atol=1e-9, rtol=0, equal_nan=True
                )
                got = out[b.id].provenance
                assert got is not None
                assert b.provenance is not None
                np.testing.assert_array_equal(got, b.provenance[f])
            else:
                assert b.id not in out


def test_bodies_are_started_and_dropped() -> None:
    live = LivePipeline("paper", KINECT_V2, drop_after_s=0.5)
    rec = waving(seconds=1.0)
    b = rec.bodies[0]
    live.process(0.0, {"x": BodyFrame(b.positions[0], b.states[0])})
    assert set(live.bodies) == {"x"}
    live.process(0.4, {"y": BodyFrame(b.positions[1], b.states[1])})
    assert set(live.bodies) == {"x", "y"}
    live.process(0.6, {"y": BodyFrame(b.positions[2], b.states[2])})
    assert set(live.bodies) == {"y"}  # x gone for 0.6 s > 0.5 s
    with pytest.raises(ValueError, match="backwards"):
        live.process(0.5, {})


def test_ninety_hz_from_thirty_holds_three_distinct_updates_per_frame() -> None:
    rec = waving(seconds=2.0, seed=4)
    out = clean(rec, "paper", rate=90.0)
    assert out.frame_rate == pytest.approx(90.0)
    wrist = out.bodies[0].positions[:, KINECT_V2.index("WristRight")]
    raw_n = rec.n_frames
    assert out.n_frames == 3 * (raw_n - 1) + 1
    for k in range(30, raw_n - 1):
        chunk = wrist[3 * k : 3 * k + 3]
        assert np.all(np.isfinite(chunk))
        assert len({tuple(np.round(p, 12)) for p in chunk}) == 3, k
    prov = out.bodies[0].provenance
    assert prov is not None
    assert np.all(prov[31::3] == Provenance.PREDICTED)
    # A method that cannot predict holds its last output between frames.
    held = clean(rec, "lerp", rate=90.0).bodies[0].positions[:, KINECT_V2.index("WristRight")]
    np.testing.assert_array_equal(held[31], held[30])


@pytest.mark.parametrize("spec", ["paper", "skelfix", "one-euro"])
def test_many_recordings_in_one_batch_equal_one_by_one(spec: str) -> None:
    """Takes of different lengths in one batch (``skelfix`` and ``paper``: the compiled frame
    loop, bodies past their take's end skipped; ``one-euro``: frame by frame)."""
    recs = [waving(seconds=1.0 + 0.5 * k, seed=k) for k in range(4)]
    together = clean_many(recs, spec)
    for r, t in zip(recs, together, strict=True):
        alone = clean(r, spec)
        np.testing.assert_allclose(
            t.bodies[0].positions, alone.bodies[0].positions, atol=1e-12, equal_nan=True
        )


def test_method_specs() -> None:
    m, kw = parse_method("kinect-holt:very-smooth")
    assert m.name == "kinect-holt"
    assert kw["smoothing"] == 0.7
    assert parse_method("one-euro:beta=10")[1] == {"beta": 10}
    with pytest.raises(ValueError, match="unknown method"):
        parse_method("magic")
    with pytest.raises(ValueError, match="unknown setting"):
        parse_method("lerp:beta=3")
    with pytest.raises(ValueError, match="unknown preset"):
        parse_method("kinect-holt:wobbly")
    with pytest.raises(ValueError, match="alpha"):
        make_method("lerp:alpha=2", KINECT_V2)


def test_raw_leaves_the_input_alone() -> None:
    rec = waving(seconds=1.0)
    out = clean(rec, "raw")
    np.testing.assert_array_equal(out.bodies[0].positions, rec.bodies[0].positions)
    assert isinstance(out.bodies[0], Body)


@pytest.mark.parametrize("spec", ["skelfix", "paper"])
def test_a_frame_with_the_wrong_joint_count_is_refused_and_changes_nothing(spec: str) -> None:
    rec = waving(seconds=1.0)
    b = rec.bodies[0]
    live = LivePipeline(spec, KINECT_V2)
    live.process(0.0, {"x": BodyFrame(b.positions[0], b.states[0])})
    before = live.sample(0.0)["x"].copy()
    with pytest.raises(ValueError, match=r"expected positions \(25, 3\)"):
        live.process(1 / 30, {"x": BodyFrame(b.positions[1][:20], b.states[1][:20])})
    with pytest.raises(ValueError, match="states"):
        live.process(1 / 30, {"x": BodyFrame(b.positions[1], b.states[1][:3])})
    np.testing.assert_array_equal(live.sample(0.0)["x"], before)
    out = live.process(1 / 30, {"x": BodyFrame(b.positions[1], b.states[1])})
    assert np.isfinite(out["x"].positions).all()


def test_clean_reports_progress_on_every_frame() -> None:
    rec = waving(seconds=20.0, seed=2)
    done: list[int] = []
    out = clean_many([rec], "skelfix", progress=done.append)[0]
    assert sum(done) == (rec.n_frames // 256) * 256
    np.testing.assert_array_equal(
        out.bodies[0].positions, clean(rec, "skelfix").bodies[0].positions
    )


def test_a_live_pipeline_holds_at_most_max_bodies() -> None:
    """New ids without end: the body seen longest ago is let go for each new one beyond
    max_bodies (counted), never one of the frame's own; more in one frame is an error."""
    rec = waving(seconds=1.0, seed=5)
    pos, states = rec.bodies[0].positions[0], rec.bodies[0].states[0]
    live = LivePipeline("skelfix", max_bodies=3)
    for k in range(10):
        out = live.process(
            k / 30, {"keeps": BodyFrame(pos, states), f"new{k}": BodyFrame(pos, states)}
        )
        assert set(out) == {"keeps", f"new{k}"}
        assert len(live.bodies) <= 3
        assert "keeps" in live.bodies
    assert live.evicted == 8  # new0 to new7
    assert set(live.bodies) == {"keeps", "new8", "new9"}
    with pytest.raises(RecordingError, match="4 bodies in one frame: at most 3"):
        live.process(1.0, {str(k): BodyFrame(pos, states) for k in range(4)})
