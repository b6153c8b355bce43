"""The viewer's wire against its golden vector (``tests/golden/wire.json``, packed and predicted
from the documented layout by ``tests/golden/make_wire.py``): the Python decoder, encoder and
prediction here; the viewer's JavaScript in ``test_viewer_browser``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from skelfix.server.feed import ViewBody, decode_frame, encode_frame, predict

GOLDEN = json.loads((Path(__file__).parent / "golden" / "wire.json").read_text())


def _expected(body: dict[str, Any]) -> np.ndarray[Any, np.dtype[np.float64]]:
    return np.array([p if p is not None else [np.nan] * 3 for p in body["predicted"]])


def test_python_prediction_matches_the_golden_vector() -> None:
    frame = decode_frame(bytes.fromhex(GOLDEN["frame_hex"]))
    assert (frame["t"], frame["seq"]) == (GOLDEN["t"], GOLDEN["seq"])
    assert len(frame["bodies"]) == len(GOLDEN["bodies"])
    for got, want in zip(frame["bodies"], GOLDEN["bodies"], strict=True):
        assert (got["number"], got["model"]) == (want["number"], want["model"])
        out = predict(got["cleaned"], got["model"], got["velocity"], GOLDEN["parents"],
                      GOLDEN["dt"])  # fmt: skip
        np.testing.assert_allclose(out, _expected(want), atol=1e-9)


def test_encoding_the_decoded_bodies_gives_the_golden_bytes() -> None:
    data = bytes.fromhex(GOLDEN["frame_hex"])
    frame = decode_frame(data)
    bodies = [ViewBody(b["number"], str(b["number"]), b["cleaned"], b["raw"],
                       b["state"].astype(np.int8), b["provenance"].astype(np.uint8), b["model"],
                       b["velocity"], True) for b in frame["bodies"]]  # fmt: skip
    assert encode_frame(frame["t"], frame["seq"], bodies) == data
