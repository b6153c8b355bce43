"""A known person's bone lengths as a file (``--save-body``, ``--body``, the viewer's ``/body``).

JSON, UTF-8, one object::

    {"format": "skelfix-body", "version": 1, "topology": "kinect_v2",
     "source": "take.csv body 72057594037931101",
     "bones": {"SpineMid": {"length_m": 0.2631, "samples": 412}, ...}}

``bones`` names every bone of the topology by the joint it ends at (its root has none); each has
its length in metres and the frames it was measured in (0: predicted from the measured bones by
the population's proportions, see :mod:`skelfix.model.person`). Lengths go with the camera that
measured them: a Kinect places joints in its own way.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, RecordingError
from ..model.person import KnownBody
from ..model.skeleton import topology_by_name
from . import write_atomically

__all__ = ["BODY_FORMAT", "body_from_json", "body_json", "read_body", "write_body"]

BODY_FORMAT = "skelfix-body"
_VERSION = 1
#: a body file is a few KB; anything far larger is not one
_MAX_BYTES = 1 << 20


def body_json(body: KnownBody) -> dict[str, Any]:
    """The file's object for ``body``."""
    topo = body.topology
    bones = {
        topo.joints[j]: {"length_m": round(float(body.lengths[j]), 5),
                         "samples": int(body.samples[j])}
        for j in range(topo.n_joints) if topo.parents[j] >= 0
    }  # fmt: skip
    return {"format": BODY_FORMAT, "version": _VERSION, "topology": topo.name,
            "source": body.source, "bones": bones}  # fmt: skip


def write_body(body: KnownBody, path: str | os.PathLike[str]) -> None:
    """Write ``body`` to ``path`` atomically."""
    text = json.dumps(body_json(body), indent=1, ensure_ascii=False) + "\n"
    write_atomically(path, text.encode("utf-8"))


def _fail(path: str, why: str) -> FormatError:
    return FormatError(why, path=path, parameter="body")


def read_body(path: str | os.PathLike[str]) -> KnownBody:
    """The known body in a file written by :func:`write_body` (checked: every bone named once,
    lengths and counts numbers in range)."""
    where = str(path)
    p = Path(path)
    size = p.stat().st_size
    if size > _MAX_BYTES:
        raise _fail(where, f"{size} bytes is not a body file (a few KB)")
    try:
        doc = json.loads(p.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise _fail(where, f"not a skelfix body file: {e}") from None
    return body_from_json(doc, where)


def body_from_json(doc: Any, where: str = "<body>") -> KnownBody:
    """The known body of a parsed body file (see the module docstring)."""
    if not isinstance(doc, dict) or doc.get("format") != BODY_FORMAT:
        raise _fail(where, f'not a skelfix body file (no "format": "{BODY_FORMAT}")')
    if doc.get("version") != _VERSION:
        raise _fail(where, f"body file version {doc.get('version')!r}; this skelfix reads "
                    f"{_VERSION}")  # fmt: skip
    name = doc.get("topology")
    try:
        topo = topology_by_name(str(name))
    except KeyError:
        raise _fail(where, f"unknown topology {name!r}") from None
    bones = doc.get("bones")
    if not isinstance(bones, dict):
        raise _fail(where, '"bones" must be an object of bone name -> length and samples')
    expected = {topo.joints[j] for j in range(topo.n_joints) if topo.parents[j] >= 0}
    missing, extra = sorted(expected - set(bones)), sorted(set(bones) - expected)
    if missing or extra:
        what = [f"missing {', '.join(missing[:4])}"] if missing else []
        what += [f"not {topo.name} bones: {', '.join(map(str, extra[:4]))}"] if extra else []
        raise _fail(where, "bones do not match the topology: " + "; ".join(what))
    lengths = np.full(topo.n_joints, np.nan)
    samples = np.zeros(topo.n_joints, dtype=np.int64)
    for bone, entry in bones.items():
        value = entry.get("length_m") if isinstance(entry, dict) else None
        count = entry.get("samples") if isinstance(entry, dict) else None
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise _fail(where, f"bone {bone}: length_m must be a number of metres")
        if not isinstance(count, int) or isinstance(count, bool) or not 0 <= count < 10**9:
            raise _fail(where, f"bone {bone}: samples must be a whole number 0 to 10^9")
        j = topo.index(bone)
        lengths[j], samples[j] = float(value), count
    try:
        return KnownBody(topo, lengths, samples, where)
    except RecordingError as e:
        raise _fail(where, str(e)) from None
