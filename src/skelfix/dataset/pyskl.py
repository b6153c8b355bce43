"""Cleaned NTU RGB+D takes as one pyskl / mmaction2 3D skeleton annotation file.

The file (pyskl's ``tools/data/README.md``) is a pickled dict of two fields:

- ``split``: split name → the ``frame_dir`` of every take in it. NTU-60 (every action
  ``A001``-``A060``): ``xsub_train``/``xsub_val`` (the cross-subject protocol: the training
  performers are those of :data:`XSUB_TRAINING_PERFORMERS`) and ``xview_train``/``xview_val``
  (cross-view: cameras 2 and 3 train, camera 1 is the validation view). NTU-120 (any action past
  ``A060``): ``xsub`` as above and ``xset_train``/``xset_val`` (cross-setup: even setup numbers
  train). The lists are the datasets' published ones (Shahroudy et al. 2016, Liu et al. 2019),
  as pyskl's ``ntu_preproc.py`` and mmaction2's scripts use them.
- ``annotations``: one dict per take: ``frame_dir`` (the file's name without ``.skeleton``),
  ``label`` (the ``A`` number less one), ``total_frames`` (the take's frames), ``keypoint``
  ``(M, T, 25, 3)`` float32 metres (camera space, as the dataset's; a missing joint 0, as the
  tools write it) and ``keypoint_score`` ``(M, T, 25)`` float32, what the clean-up knows of
  each joint (:data:`SCORES`): 1 where the camera tracked it, less where the camera inferred it
  or the method estimated it, 0 where there is none. ``M`` is at most 2 (the datasets' most
  people in a take): of the bodies that are people (:func:`skelfix.dataset.people.is_person`:
  the phantoms a Kinect fits to furniture are dropped), those that move the most (the sum of
  their joints' variance over the take, as the tools rank them); where none is, the body that
  moves the most stands in. People are told on the take as the camera gave it (a clean-up gives
  a phantom steady bones too). :func:`dropped` says which bodies were left out, and why.

The pickle is written as a stream, one take at a time (:func:`write_pickle`): memory is that of
the largest take, not of the folder, and the file is written to a temporary name and renamed
into place, so an interrupted run leaves the earlier file or none.
"""

from __future__ import annotations

import io
import pickle
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..formats import atomic_output
from ..model.recording import Provenance, Recording, State
from ..model.skeleton import KINECT_V2
from .people import is_person

__all__ = [
    "SCORES",
    "XSUB_TRAINING_PERFORMERS",
    "annotation",
    "dropped",
    "kept_bodies",
    "ntu_name",
    "splits",
    "write_pickle",
]

#: performers (``P`` numbers) of the cross-subject training set; NTU-60 uses those up to 40
XSUB_TRAINING_PERFORMERS = frozenset({
    1, 2, 4, 5, 8, 9, 13, 14, 15, 16, 17, 18, 19, 25, 27, 28, 31, 34, 35, 38, 45, 46, 47, 49, 50,
    52, 53, 54, 55, 56, 57, 58, 59, 70, 74, 78, 80, 81, 82, 83, 84, 85, 86, 89, 91, 92, 93, 94,
    95, 97, 98, 100, 103,
})  # fmt: skip
#: cameras of the cross-view training set (NTU-60)
XVIEW_TRAINING_CAMERAS = frozenset({2, 3})
#: the most people an NTU take holds
MAX_PEOPLE = 2

#: ``keypoint_score`` per provenance of a cleaned joint: the camera's own measurement 1, a
#: tracked joint the method moved (a bone's length, a swap repaired) 0.9, the camera's inferred
#: guess kept 0.5, a joint the method estimated 0.5, one it predicted through a gap 0.3
SCORES = {
    Provenance.TRACKED: 1.0, Provenance.FITTED: 0.9, Provenance.SWAPPED: 0.9,
    Provenance.UNTRACKED: 0.5, Provenance.ESTIMATED: 0.5, Provenance.PREDICTED: 0.3,
}  # fmt: skip
#: for a recording without provenance (not cleaned): per camera state
STATE_SCORES = {State.TRACKED: 1.0, State.INFERRED: 0.5, State.NOT_TRACKED: 0.0}

_NAME = re.compile(r"S(\d{3})C(\d{3})P(\d{3})R(\d{3})A(\d{3})")


def ntu_name(path: str | Path) -> dict[str, int] | None:
    """An NTU file name's setup, camera, performer, replication and action, or ``None``."""
    m = _NAME.fullmatch(Path(path).name.split(".")[0])
    if m is None:
        return None
    return dict(zip(("setup", "camera", "performer", "replication", "action"),
                    map(int, m.groups()), strict=True))  # fmt: skip


def splits(names: Iterable[str]) -> dict[str, list[str]]:
    """The protocols' train and validation lists for ``names`` (``frame_dir``s, sorted): NTU-60's
    xsub and xview, or NTU-120's xsub and xset when any action is past 60."""
    infos = {n: ntu_name(n) for n in sorted(names)}
    bad = [n for n, i in infos.items() if i is None]
    if bad:
        raise ConfigError(f"not an NTU RGB+D name (SsssCcccPpppRrrrAaaa): {bad[0]}")
    info = {n: i for n, i in infos.items() if i is not None}
    ntu120 = any(i["action"] > 60 for i in info.values())
    rules: dict[str, Callable[[dict[str, int]], bool]] = {
        "xsub": lambda i: i["performer"] in XSUB_TRAINING_PERFORMERS
    }
    if ntu120:
        rules["xset"] = lambda i: i["setup"] % 2 == 0
    else:
        rules["xview"] = lambda i: i["camera"] in XVIEW_TRAINING_CAMERAS
    out: dict[str, list[str]] = {}
    for protocol, trains in rules.items():
        out[f"{protocol}_train"] = [n for n, i in info.items() if trains(i)]
        out[f"{protocol}_val"] = [n for n, i in info.items() if not trains(i)]
    return out


def _scores(rec: Recording, k: int) -> npt.NDArray[np.float32]:
    b = rec.bodies[k]
    if b.provenance is not None:
        table = np.zeros(256, dtype=np.float32)
        for p, s in SCORES.items():
            table[int(p)] = s
        score = table[b.provenance]
        if not np.any(b.provenance):  # no stage ran: the camera's states say it
            score = _state_scores(b.states)
    else:
        score = _state_scores(b.states)
    finite = np.isfinite(b.positions).all(axis=-1) & b.present[:, None]
    return np.where(finite, score, 0.0).astype(np.float32)


def _state_scores(states: npt.NDArray[np.int8]) -> npt.NDArray[np.float32]:
    table = np.zeros(256, dtype=np.float32)
    for st, s in STATE_SCORES.items():
        table[int(st)] = s
    return table[states.astype(np.uint8)]


def _motion(rec: Recording, k: int) -> float:
    """How much body ``k`` moves: its joints' variance over the take, summed over x, y, z."""
    b = rec.bodies[k]
    pos = b.positions[b.present].reshape(-1, 3)
    pos = pos[np.isfinite(pos).all(axis=-1)]
    return float(np.var(pos, axis=0).sum()) if len(pos) > 1 else 0.0


Judged = list[tuple[bool, str]]


def judged(rec: Recording, raw: Recording | None) -> Judged:
    """Each body of ``rec`` judged a person or not (and why) on the camera's own body of the
    same id in ``raw`` when given: a clean-up gives any body steady bones, a phantom's too.
    :func:`kept_bodies`, :func:`dropped` and :func:`annotation` take it, judged once."""
    by_id = {b.id: b for b in raw.bodies} if raw is not None else {}
    return [is_person(by_id.get(b.id, b)) for b in rec.bodies]


def kept_bodies(rec: Recording, raw: Recording | None = None,
                verdicts: Judged | None = None) -> list[int]:  # fmt: skip
    """The bodies an annotation holds (the module docstring), in the take's order; people are
    told on ``raw``, the take before cleaning, when given (or by ``verdicts``, :func:`judged`)."""
    verdicts = judged(rec, raw) if verdicts is None else verdicts
    people = [k for k in range(len(rec.bodies)) if verdicts[k][0]]
    if not people and rec.bodies:  # no one passes: the body that moves the most stands in
        people = [max(range(len(rec.bodies)), key=lambda k: _motion(rec, k))]
    return sorted(sorted(people, key=lambda k: -_motion(rec, k))[:MAX_PEOPLE])


def dropped(rec: Recording, raw: Recording | None = None,
            verdicts: Judged | None = None) -> list[tuple[str, str]]:  # fmt: skip
    """(id, reason) of each body :func:`annotation` leaves out: not a person, or a third one."""
    verdicts = judged(rec, raw) if verdicts is None else verdicts
    kept = set(kept_bodies(rec, raw, verdicts))
    out = []
    for k, b in enumerate(rec.bodies):
        if k not in kept:
            ok, why = verdicts[k]
            out.append((b.id, f"a person beyond the {MAX_PEOPLE} who move most" if ok else why))
    return out


def annotation(rec: Recording, frame_dir: str, raw: Recording | None = None,
               scores: bool = True, verdicts: Judged | None = None) -> dict[str, Any]:  # fmt: skip
    """One take's annotation (the module docstring): :func:`kept_bodies` of the cleaned ``rec``
    (people told on ``raw``, the take as the camera gave it, when given). ``scores`` false:
    no ``keypoint_score``, as mmaction2's and pyskl's stock NTU 3D pipelines need (their
    ``GenSkeFeat(dataset='nturgb+d')`` asserts that a 3D annotation has none)."""
    if rec.topology is not KINECT_V2:
        raise ConfigError(f"{frame_dir}: a pyskl NTU annotation holds Kinect v2 joints; this "
                          f"take has {rec.topology.name}")  # fmt: skip
    info = ntu_name(frame_dir)
    if info is None:
        raise ConfigError(f"not an NTU RGB+D name (SsssCcccPpppRrrrAaaa): {frame_dir}")
    kept = kept_bodies(rec, raw, verdicts)
    n = rec.n_frames
    keypoint = np.zeros((len(kept), n, KINECT_V2.n_joints, 3), dtype=np.float32)
    score = np.zeros((len(kept), n, KINECT_V2.n_joints), dtype=np.float32)
    for m, k in enumerate(kept):
        b = rec.bodies[k]
        here = b.present[:, None, None] & np.isfinite(b.positions)
        keypoint[m] = np.where(here, b.positions, 0.0)
        score[m] = _scores(rec, k)
    out = {"frame_dir": frame_dir, "label": info["action"] - 1, "total_frames": n,
           "keypoint": keypoint, "keypoint_score": score}  # fmt: skip
    if not scores:
        del out["keypoint_score"]
    return out


def _body(obj: Any) -> bytes:
    """``obj`` pickled (protocol 3, no memo: it refers to nothing outside itself) without its
    PROTO header and STOP, to stand inside a larger pickle."""
    buf = io.BytesIO()
    p = pickle.Pickler(buf, protocol=3)
    p.fast = True  # no memo: every object written out where it stands
    p.dump(obj)
    data = buf.getvalue()
    if data[:2] != pickle.PROTO + b"\x03" or data[-1:] != pickle.STOP:
        raise RuntimeError("pickle wrote a header or an end of its own")  # a changed pickle
    return data[2:-1]


def write_pickle(path: Path, split: dict[str, list[str]], annotations: Iterable[dict[str, Any]]
                 ) -> int:  # fmt: skip
    """``{"split": split, "annotations": [...]}`` to ``path`` as a standard pickle (``pickle.load``
    reads it), each annotation written as it comes; atomically (a temporary file renamed into
    place). Returns how many annotations it holds."""
    count = 0
    with atomic_output(path) as f:
        f.write(pickle.PROTO + b"\x03" + pickle.EMPTY_DICT + pickle.MARK)
        f.write(_body("split") + _body(split))
        f.write(_body("annotations") + pickle.EMPTY_LIST)
        for a in annotations:
            f.write(pickle.MARK + _body(a) + pickle.APPENDS)
            count += 1
        f.write(pickle.SETITEMS + pickle.STOP)
    return count
