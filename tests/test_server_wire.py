"""The viewer wire format and the ingest validation, without a server."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skelfix.server.feed import ViewBody, decode_frame, encode_frame
from skelfix.sources.ingest_schema import MAX_INGEST_BYTES, IngestError, parse_ingest


def _body(rng: np.random.Generator) -> ViewBody:
    cleaned = rng.normal(size=(25, 3)) + np.array([0, 1, 2.5])
    raw = cleaned + rng.normal(size=(25, 3)) * 0.05
    raw[3] = np.nan
    cleaned[4] = np.nan
    raw[5] = cleaned[5] + [0.9, 0, 0]  # further than the int8 range: saturates
    return ViewBody(
        7,
        "abc",
        cleaned,
        raw,
        rng.integers(0, 3, 25).astype(np.int8),
        rng.integers(0, 6, 25).astype(np.uint8),
    )


def test_binary_round_trip_within_quantisation_and_size() -> None:
    b = _body(np.random.default_rng(1))
    data = encode_frame(12.5, 42, [b, b])
    assert len(data) == 16 + 2 * 258  # 7.7 kB/s per body at 30 Hz
    back = decode_frame(data)
    assert back["t"] == 12.5
    assert back["seq"] == 42
    got = back["bodies"][0]
    assert got["number"] == 7
    ok = np.isfinite(b.cleaned).all(-1)
    np.testing.assert_allclose(got["cleaned"][ok], b.cleaned[ok], atol=0.0005)
    assert np.isnan(got["cleaned"][4]).all()
    assert b.raw is not None
    fine = ok & np.isfinite(b.raw).all(-1) & ~got["raw_saturated"]
    np.testing.assert_allclose(got["raw"][fine], b.raw[fine], atol=0.0025)
    assert got["raw_saturated"][5]
    assert np.isnan(got["raw"][3]).all()
    np.testing.assert_array_equal(got["state"], b.states)
    np.testing.assert_array_equal(got["provenance"], b.provenance)


def _msg(**over: object) -> dict[str, object]:
    msg: dict[str, object] = {
        "v": 1,
        "t": 1.0,
        "bodies": [{"id": 5, "joints": [[0.1, 0.2, 2.0, 2]] * 25}],
    }
    msg.update(over)
    return msg


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"\xff\xfe garbage", "not_json"),
        (json.dumps([1, 2]), "bad_schema"),
        (json.dumps(_msg(v=2)), "bad_version"),
        (json.dumps(_msg(t="soon")), "bad_schema"),
        (json.dumps(_msg(bodies=[{"id": 1, "joints": [[0, 0, 1, 2]] * 24}])), "wrong_joint_count"),
        (json.dumps(_msg(bodies=[{"id": 1, "joints": [[0, 0, 1, 7]] * 25}])), "bad_state"),
        (
            '{"v": 1, "t": 1, "bodies": [{"id": 1, "joints": '
            + json.dumps([[0, 0, 1, 2]] * 24)[:-1]
            + ", [NaN, 0, 1, 2]]}]}",
            "not_finite",
        ),
        (
            json.dumps(_msg(bodies=[{"id": k, "joints": [[0, 0, 1, 2]] * 25} for k in range(7)])),
            "too_many_bodies",
        ),
        (b" " * (MAX_INGEST_BYTES + 1), "too_large"),
    ],
)
def test_bad_ingest_is_refused_with_its_reason(payload: bytes | str, reason: str) -> None:
    with pytest.raises(IngestError) as e:
        parse_ingest(payload)
    assert e.value.reason == reason


def test_good_ingest() -> None:
    joints = [[0.1, 0.2, 2.0, 2]] * 24 + [[None, None, None, 0]]
    frame = parse_ingest(json.dumps({"v": 1, "t": 3.5, "bodies": [{"id": 9, "joints": joints}]}))
    pos, states = frame.bodies["9"]
    assert frame.t == 3.5
    assert np.isnan(pos[24]).all()
    assert states[24] == 0
    np.testing.assert_array_equal(pos[0], [0.1, 0.2, 2.0])


def test_fast_joint_parsing_agrees_with_the_checked_path() -> None:
    """The array fast path of ``parse_ingest`` gives what the joint-by-joint path gives, and
    leaves every doubtful message (NaN, booleans, strings, partial nulls) to it."""
    from skelfix.sources.ingest_schema import _joints_checked, _joints_fast

    rng = np.random.default_rng(8)
    for _ in range(300):
        joints: list[list[object]] = []
        for _ in range(25):
            state = int(rng.integers(0, 3))
            xyz: list[object] = [float(v) for v in rng.normal(size=3)]
            if state == 0 and rng.random() < 0.5:
                xyz = [None, None, None]
            joints.append([*xyz, state])
        k = int(rng.integers(0, 25))
        bad = rng.random()
        if bad < 0.1:
            joints[k][0] = float("nan")
        elif bad < 0.2:
            joints[k][1] = True
        elif bad < 0.3:
            joints[k][2] = None
        elif bad < 0.4:
            joints[k][3] = 3
        elif bad < 0.5:
            joints[k][0] = 10**400
        fast = _joints_fast(joints)
        try:
            checked = _joints_checked(joints)
        except ValueError:
            assert fast is None  # a bad message never takes the fast path
            continue
        if fast is not None:
            np.testing.assert_array_equal(fast[0], checked[0])
            np.testing.assert_array_equal(fast[1], checked[1])


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ('{"v": 1, "t": ' + "9" * 400 + ', "bodies": []}', "not_finite"),  # 10**400
        ('{"v": 1, "t": ' + "1" * 5000 + ', "bodies": []}', "not_finite"),  # over 4,300 digits
        ('{"v": 1, "t": 1.0, "bodies": [{"id": 1, "joints": [[' + "7" * 30
         + ', 0, 2, 2]]}]}', "not_finite"),
        ('{"v": 1, "t": Infinity, "bodies": []}', "not_finite"),
    ],
)  # fmt: skip
def test_numbers_no_frame_can_hold_are_refused_as_they_are_read(text: str, reason: str) -> None:
    """Before Python's own int and float conversions (which raise ValueError, OverflowError
    or take seconds on such input): one reason, counted."""
    with pytest.raises(IngestError) as e:
        parse_ingest(text)
    assert e.value.reason == reason


def test_an_unforeseen_parse_error_is_counted_and_logged_once_a_second(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """Whatever a message raises in the parser, ingest drops it by reason and logs one line a
    second, not a traceback per datagram."""
    import skelfix.sources.ingest as ingest_module

    class Hub:
        def __init__(self) -> None:
            self.drops: list[str] = []

        def drop(self, reason: str, detail: str = "", source: str | None = None) -> None:
            self.drops.append(reason)

    def broken(data: bytes | str) -> None:
        raise KeyError("a case nobody foresaw")

    monkeypatch.setattr(ingest_module, "parse_ingest", broken)
    hub = Hub()
    with caplog.at_level("WARNING"):
        for _ in range(500):
            assert ingest_module.ingest(hub, b"{}", "udp 1.2.3.4:5") is False  # type: ignore[arg-type]
    assert hub.drops == ["bad_schema"] * 500
    assert 1 <= len(caplog.records) <= 2
    assert all("Traceback" not in r.getMessage() for r in caplog.records)
