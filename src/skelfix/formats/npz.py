"""NumPy ``.npz``: a whole recording as arrays, for cleaning datasets into something a script
loads in one line (``numpy.load(path)``, no pickles) instead of a text table.

Arrays (``B`` bodies, ``F`` frames, ``J`` joints; every name is plain data, so
``numpy.load(path, allow_pickle=False)`` opens it):

- ``times`` ``(F,)`` float64 s; ``positions`` ``(B, F, J, 3)`` float64 m, NaN where a body or a
  joint has none; ``states`` ``(B, F, J)`` int8 (Kinect tracking states: 0 not tracked, 1
  inferred, 2 tracked); ``present`` ``(B, F)`` bool; ``provenance`` ``(B, F, J)`` uint8, only
  in a cleaned recording (0 none, 1 tracked, 2 untracked, 3 fitted, 4 estimated, 5 predicted,
  6 swapped);
- ``body_ids`` ``(B,)`` and ``joints`` ``(J,)`` text; ``parents`` ``(J,)`` int (−1 at the
  root); ``topology`` the skeleton's name; ``meta`` the recording's metadata as JSON text
  (its values that JSON cannot hold are left out).

Reading refuses, with the file named, what it would otherwise take silently: a state outside
0-2, a provenance code skelfix does not know, an infinite position, times that go backwards.

Written uncompressed (``numpy.savez``): a cleaned Kinect v2 body-frame takes about 675 bytes,
against about 3.1 kB in the skelfix CSV (a 10 s take, measured), and writing it is a copy.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..errors import FormatError, RecordingError
from ..model.recording import Body, Provenance, Recording, State
from ..model.skeleton import TOPOLOGIES, Topology
from ._budget import check_arrays

__all__ = ["read_npz", "write_npz"]

_REQUIRED = ("times", "positions", "states", "present", "body_ids", "joints", "parents",
             "topology")  # fmt: skip


def _plain_meta(meta: dict[str, Any]) -> str:
    """The metadata JSON can hold (numbers, text, lists of them); the rest is left out."""
    kept: dict[str, Any] = {}
    for k, v in meta.items():
        if isinstance(v, np.generic):
            v = v.item()
        try:
            json.dumps(v, allow_nan=False)
        except (TypeError, ValueError):
            continue
        kept[str(k)] = v
    return json.dumps(kept, allow_nan=False)


def write_npz(rec: Recording, out: IO[bytes]) -> None:
    """``rec`` as the arrays of the module docstring."""
    n, j = rec.n_frames, rec.topology.n_joints
    nb = len(rec.bodies)

    def stacked(name: str, shape: tuple[int, ...], dtype: Any) -> Any:
        """Every body's array ``name`` along a first axis (empty with no body)."""
        if not nb:
            return np.empty((0, *shape), dtype)
        return np.stack([getattr(b, name) for b in rec.bodies])

    arrays: dict[str, Any] = {
        "times": rec.times,
        "positions": stacked("positions", (n, j, 3), np.float64),
        "states": stacked("states", (n, j), np.int8),
        "present": stacked("present", (n,), bool),
        "body_ids": np.array([b.id for b in rec.bodies], dtype=str),
        "joints": np.array(rec.topology.joints, dtype=str),
        "parents": np.asarray(rec.topology.parent_array(), dtype=np.int64),
        "topology": np.array(rec.topology.name),
        "meta": np.array(_plain_meta(rec.meta)),
    }
    provs = [b.provenance for b in rec.bodies]
    if nb and all(p is not None for p in provs):
        arrays["provenance"] = np.stack(provs)  # type: ignore[arg-type]
    np.savez(out, **arrays)


def _topology(name: str, joints: list[str], path: str) -> Topology:
    topo = TOPOLOGIES.get(name)
    if topo is None:
        raise FormatError(f"unknown skeleton {name!r}", path=path,
                          expected=f"one of {', '.join(sorted(TOPOLOGIES))}")  # fmt: skip
    if list(topo.joints) != joints:
        raise FormatError("the joints are not the skeleton's", path=path,
                          expected=f"{topo.name}'s {topo.n_joints} joints in order",
                          found=f"{len(joints)} joints")  # fmt: skip
    return topo


def _unknown(values: Any, known: list[int]) -> list[int]:
    """The codes in ``values`` that are not ``known`` (sorted)."""
    return sorted(set(np.unique(np.asarray(values)).tolist()) - set(known))


def _check_codes(data: dict[str, Any], where: str) -> None:
    """Values a reader would otherwise take silently: a state outside 0-2, a provenance code
    skelfix does not know, a position that is infinite (missing is NaN)."""
    states, provs = [int(s) for s in State], [int(p) for p in Provenance]
    for key, known, message, expected in (
        ("states", states, "tracking states outside 0-2", "0, 1 or 2"),
        ("provenance", provs, "unknown provenance codes", f"{min(provs)}-{max(provs)}"),
    ):
        bad = _unknown(data[key], known) if key in data else []
        if bad:
            raise FormatError(message, path=where, expected=expected,
                              found=", ".join(map(str, bad[:5])))  # fmt: skip
    if np.isinf(np.asarray(data["positions"], dtype=np.float64)).any():
        raise FormatError("infinite positions", path=where, expected="finite metres or NaN")


#: each array's kinds of data (numpy ``dtype.kind``) and number of axes
_KINDS = {
    "times": ("fiu", 1), "positions": ("fiu", 4), "states": ("iub", 3), "present": ("biu", 2),
    "provenance": ("iu", 3), "body_ids": ("U", 1), "joints": ("U", 1), "parents": ("iu", 1),
    "topology": ("U", 0), "meta": ("U", 0),
}  # fmt: skip


def _check_kinds(data: dict[str, Any], where: str) -> None:
    """Every array of the module docstring holds its kind of data over its number of axes."""
    for key, (kinds, ndim) in _KINDS.items():
        a = data.get(key)
        if a is not None and (a.dtype.kind not in kinds or a.ndim != ndim):
            raise FormatError(f"{key} is not what the format holds", path=where,
                              expected=f"{ndim} axes of {kinds} data (numpy kinds)",
                              found=f"{a.ndim} axes of {a.dtype}")  # fmt: skip


def _check_sizes(path: Path, where: str) -> None:
    """What the archive's arrays would take, from the zip's own headers and each array's
    ``.npy`` header, checked before anything is decompressed (:mod:`._budget`): a few MB of
    compressed zeros unpack to gigabytes, and a header may claim a shape its data lacks."""
    if not zipfile.is_zipfile(path):
        return  # not an archive at all: the reader says so
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            unpacked = sum(i.file_size for i in infos)
            check_arrays(unpacked, path.stat().st_size,
                         f"{len(infos)} arrays of {unpacked:,} bytes unpacked", where)  # fmt: skip
            for info in infos:
                if not info.filename.endswith(".npy"):
                    continue
                with zf.open(info) as fh:
                    fmt = np.lib.format
                    one = fmt.read_magic(fh) == (1, 0)  # type: ignore[no-untyped-call]
                    header = fmt.read_array_header_1_0 if one else fmt.read_array_header_2_0
                    shape, _, dtype = header(fh)  # type: ignore[no-untyped-call]
                claimed = math.prod(shape) * dtype.itemsize
                if claimed > info.file_size:
                    raise FormatError(
                        f"{info.filename[:-4]} claims more data than it holds", path=where,
                        expected=f"at most {info.file_size:,} bytes",
                        found=f"shape {shape} of {dtype}: {claimed:,} bytes",
                    )  # fmt: skip
    except FormatError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as e:
        raise FormatError(f"not a readable .npz ({e})", path=where) from e


def read_npz(path: Path) -> Recording:
    """A recording written by :func:`write_npz` (or by anyone with the same arrays)."""
    where = str(path)
    _check_sizes(path, where)
    try:
        # Opened here and closed here: numpy leaves its own file open when the zip is bad.
        with open(path, "rb") as fh:
            z = np.load(fh, allow_pickle=False)
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise FormatError("not an .npz archive", path=where, expected="numpy.savez's zip",
                                  found="a single array")  # fmt: skip
            with z:
                data = {k: z[k] for k in z.files}
    except FormatError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as e:
        raise FormatError(f"not a readable .npz ({e})", path=where) from e
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise FormatError("arrays missing", path=where, expected=", ".join(_REQUIRED),
                          found=f"no {', '.join(missing)}")  # fmt: skip
    _check_kinds(data, where)
    topo = _topology(str(data["topology"]), [str(s) for s in data["joints"]], where)
    times = np.asarray(data["times"], dtype=np.float64)
    n, j = times.shape[0] if times.ndim == 1 else -1, topo.n_joints
    ids = [str(s) for s in data["body_ids"]]
    shapes = {"positions": (len(ids), n, j, 3), "states": (len(ids), n, j),
              "present": (len(ids), n), "provenance": (len(ids), n, j)}  # fmt: skip
    for k, want in shapes.items():
        if k in data and data[k].shape != want:
            raise FormatError(f"{k} has the wrong shape", path=where, expected=str(want),
                              found=str(data[k].shape))  # fmt: skip
    _check_codes(data, where)
    prov = data.get("provenance")
    bodies = [
        Body(
            bid,
            np.asarray(data["positions"][k], dtype=np.float64),
            np.asarray(data["states"][k], dtype=np.int8),
            np.asarray(data["present"][k], dtype=bool),
            None if prov is None else np.asarray(prov[k], dtype=np.uint8),
        )
        for k, bid in enumerate(ids)
    ]
    try:
        meta = json.loads(str(data["meta"])) if "meta" in data else {}
    except json.JSONDecodeError as e:
        raise FormatError(f"meta is not JSON ({e})", path=where) from e
    meta = dict(meta if isinstance(meta, dict) else {}, format="npz", source=where)
    try:
        return Recording(times=times, topology=topo, bodies=bodies, meta=meta)
    except RecordingError as e:  # times backwards, ids twice...: said with the file
        raise FormatError(str(e), path=where) from e
