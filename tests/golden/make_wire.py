"""Writes ``wire.json``: one viewer frame as bytes, and where each body's joints are ``dt`` later.

``python -m tests.golden.make_wire`` (from the project root). The bytes are packed here field by
field from the layout in :mod:`skelfix.server.feed`'s docstring, and the predicted joints
computed here from the motion models as that docstring states them, not by the module's own
encoder or :func:`~skelfix.server.feed.predict`. pytest (``test_golden_wire``) and the viewer's
JavaScript in Chromium (``test_viewer_browser``) both check their decoding and prediction
against it, as OneEuroFilter's implementations share one ground-truth CSV.
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np

from skelfix.model.skeleton import KINECT_V2

HERE = Path(__file__).parent
DT = 0.025
J = KINECT_V2.n_joints
PARENTS = [int(p) for p in KINECT_V2.parent_array()]
MISSING = -32768


def _bodies() -> list[dict[str, Any]]:
    """Three bodies, one per motion model, on whole millimetres and 4 cm/s velocity units."""
    rng = np.random.default_rng(11)
    out = []
    for number, model in ((3, 0), (7, 1), (12, 2)):
        pos_mm = rng.integers(-900, 900, size=(J, 3)) + np.array([0, 1000, 2500])
        vel = rng.integers(-40, 41, size=(J, 3))
        if model != 2:  # a joint without a position: the sentinel
            pos_mm[5] = MISSING
        else:  # a leaf without a position (HandTipLeft): nothing below it to place
            pos_mm[KINECT_V2.index("HandTipLeft")] = MISSING
        raw = rng.integers(-100, 101, size=(J, 3))
        state, prov = rng.integers(0, 3, size=J), rng.integers(0, 7, size=J)
        out.append({"number": number, "model": model, "pos_mm": pos_mm, "vel": vel, "raw": raw,
                    "state": state, "prov": prov})  # fmt: skip
    return out


def _pack(t: float, seq: int, bodies: list[dict[str, Any]]) -> bytes:
    data = struct.pack("<BBBBdI", 0x53, 2, 1, len(bodies), t, seq)
    for b in bodies:
        motion = b["model"] != 0
        data += struct.pack("<IBBBB", b["number"], J, 1 | (2 if motion else 0), b["model"], 0)
        data += np.asarray(b["pos_mm"], dtype="<i2").tobytes()
        if motion:
            data += np.asarray(b["vel"], dtype=np.int8).tobytes()
        # a joint without a cleaned position has no raw offset either: -128, and bit 5 set
        missing = np.asarray(b["pos_mm"])[:, 0] == MISSING
        raw = np.where(missing[:, None], -128, np.asarray(b["raw"]))
        data += raw.astype(np.int8).tobytes()
        packed = [
            int(s) | (int(p) << 2) | (int(m) << 5)
            for s, p, m in zip(b["state"], b["prov"], missing, strict=True)
        ]
        data += bytes(packed)
    return data


def _predicted(b: dict[str, Any]) -> list[list[float] | None]:
    """The docstring's models, joint by joint: 0 hold, 1 ``p + v·dt``, 2 the root at
    ``p + v·dt`` and each bone ``p_joint − p_parent`` moved by ``v·dt`` put back on its length,
    from the predicted parent."""
    pos: list[Any] = [
        [c / 1000 for c in row] if row[0] != MISSING else None for row in b["pos_mm"].tolist()
    ]
    vel = [[c * 0.04 for c in row] for row in b["vel"].tolist()]
    out: list[Any] = [None] * J
    if b["model"] in (0, 1):
        for j in range(J):
            p = pos[j]
            if p is not None:
                out[j] = [p[a] + (vel[j][a] * DT if b["model"] == 1 else 0.0) for a in range(3)]
        return out
    done: set[int] = set()
    while len(done) < J:
        for j in range(J):
            parent = PARENTS[j]
            if j in done or (parent >= 0 and parent not in done):
                continue
            done.add(j)
            if pos[j] is None or (parent >= 0 and out[parent] is None):
                continue
            if parent < 0:
                out[j] = [pos[j][a] + vel[j][a] * DT for a in range(3)]
                continue
            bone = [pos[j][a] - pos[parent][a] for a in range(3)]
            moved = [bone[a] + vel[j][a] * DT for a in range(3)]
            scale = math.sqrt(sum(x * x for x in bone)) / math.sqrt(sum(x * x for x in moved))
            out[j] = [out[parent][a] + moved[a] * scale for a in range(3)]
    return out


def main() -> None:
    bodies = _bodies()
    golden = {
        "doc": "one viewer frame (skelfix.server.feed) and each body's joints dt s later",
        "frame_hex": _pack(12.5, 42, bodies).hex(),
        "t": 12.5,
        "seq": 42,
        "dt": DT,
        "parents": PARENTS,
        "bodies": [
            {"number": b["number"], "model": b["model"], "predicted": _predicted(b)} for b in bodies
        ],
    }
    (HERE / "wire.json").write_text(json.dumps(golden, indent=1) + "\n")


if __name__ == "__main__":
    main()
