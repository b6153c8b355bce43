"""An account of every repair: what cleaning did to each file, and to the whole folder.

Per file (:func:`account`, kept in ``clean DIR``'s results and ``--report``): the joint-frames
the method estimated, fitted, predicted and swap-repaired (from the output's provenance), the
frames with a swap repaired, the bodies and those that are not people
(:func:`skelfix.dataset.people.is_person`), and the median bone-length CV (tracked ends) and the
jitter, before and after.

Per folder (:func:`write_report`, ``clean DIR --report FOLDER``): ``report.json`` (the summary
and every file's account), ``report.md`` (the totals, the distribution of repairs, the files
with the most) and, with matplotlib, ``repairs.png`` and ``bone_cv.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..formats import write_atomically
from ..model.metrics import bone_length_cv, jitter_mm
from ..model.recording import Provenance, Recording
from .people import is_person

__all__ = ["REPORT_FILES", "account", "foreign_files", "write_report"]

_KINDS = {"estimated": Provenance.ESTIMATED, "fitted": Provenance.FITTED,
          "predicted": Provenance.PREDICTED, "swapped": Provenance.SWAPPED}  # fmt: skip


def _median_cv_pct(rec: Recording) -> float | None:
    """The median over bodies and bones of a bone's length CV over its frames with both ends
    tracked (:func:`skelfix.model.metrics.bone_length_cv`), in %."""
    cvs = [c.cv for c in bone_length_cv(rec)]
    return round(100 * float(np.median(cvs)), 3) if cvs else None


def _finite(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None


def account(raw: Recording, out: Recording) -> dict[str, Any]:
    """What cleaning ``raw`` into ``out`` repaired (the module docstring); plain values."""
    counts = dict.fromkeys(_KINDS, 0)
    joint_frames = swap_frames = 0
    for b in out.bodies:
        if b.provenance is None:
            continue
        prov = b.provenance[b.present]
        joint_frames += prov.size
        for name, code in _KINDS.items():
            counts[name] += int(np.count_nonzero(prov == code))
        swap_frames += int(np.count_nonzero((prov == Provenance.SWAPPED).any(axis=-1)))
    same_rate = out.n_frames == raw.n_frames
    return {
        "joint_frames": joint_frames, **counts, "swap_frames": swap_frames,
        "bodies": len(raw.bodies),
        "not_people": [b.id for b in raw.bodies if not is_person(b)[0]],
        "bone_cv_pct": [_median_cv_pct(raw), _median_cv_pct(out)],
        "jitter_mm": [_finite(jitter_mm(raw)), _finite(jitter_mm(out)) if same_rate else None],
    }  # fmt: skip


#: what counts as a repair of the camera: a joint it did not give (estimated, predicted) or gave
#: on the wrong side (swapped); fitted joints are the camera's, moved to the body's bone lengths
_REPAIRS = ("estimated", "predicted", "swapped")


def _share(a: dict[str, Any]) -> float:
    """The share of a file's joint-frames the method estimated, predicted or swap-repaired."""
    n = a["joint_frames"]
    return sum(a[k] for k in _REPAIRS) / n if n else 0.0


#: the files :func:`write_report` writes into its folder
REPORT_FILES = ("report.json", "report.md", "repairs.png", "bone_cv.png")


def foreign_files(folder: Path) -> list[Path]:
    """The files of :data:`REPORT_FILES` in ``folder`` that no earlier report made (its
    ``report.json`` missing or not a report's): writing the report would replace them."""
    there = [folder / n for n in REPORT_FILES if (folder / n).exists()]
    try:
        ours = {"files", "results", "failures"} <= set(
            json.loads((folder / "report.json").read_text())
        )
    except (OSError, ValueError, TypeError):
        ours = False
    return [] if ours else there


def write_report(folder: Path, summed: dict[str, Any]) -> list[Path]:
    """``report.json``, ``report.md`` and the plots into ``folder`` (made if missing); each
    written atomically. Returns the files written."""
    folder.mkdir(parents=True, exist_ok=True)
    written = [folder / "report.json"]
    write_atomically(written[0], (json.dumps(summed, indent=2) + "\n").encode())
    files = [r for r in summed["results"] if r.get("repairs")]
    keys = ("joint_frames", *_KINDS, "swap_frames", "bodies")
    totals = {k: sum(r["repairs"][k] for r in files) for k in keys}
    not_people = sum(len(r["repairs"]["not_people"]) for r in files)
    shares = np.array([_share(r["repairs"]) for r in files])
    lines = [
        "# What cleaning repaired", "",
        f"{summed['cleaned']} files cleaned, {summed['skipped']} already done, "
        f"{summed['failed']} failed; {summed['body_frames']:,} body-frames in "
        f"{summed['wall_s']:.1f} s.", "",
        "| what the clean-up did | joint-frames | share |", "|---|---:|---:|",
    ]  # fmt: skip
    n = max(totals["joint_frames"], 1)
    words = {"estimated": "estimated (the camera gave none)", "predicted": "predicted through "
             "a gap", "swapped": "swap repaired (left and right)", "fitted": "fitted (the "
             "camera's, moved to the body's bone lengths)"}  # fmt: skip
    for k in _KINDS:
        lines.append(f"| {words[k]} | {totals[k]:,} | {100 * totals[k] / n:.2f} % |")
    lines += ["", f"Frames with a swap repaired: {totals['swap_frames']:,}. Bodies: "
              f"{totals['bodies']:,}, of which not people: {not_people:,}.", ""]  # fmt: skip
    if len(shares):
        q = np.percentile(shares, [50, 90, 99]) * 100
        lines += [f"Share of a file's joint-frames repaired (estimated, predicted or swapped): "
                  f"median {q[0]:.1f} %, 90th percentile {q[1]:.1f} %, 99th {q[2]:.1f} %.",
                  ""]  # fmt: skip
        worst = sorted(files, key=lambda r: _share(r["repairs"]), reverse=True)[:10]
        lines += ["## The files with the most repaired", "",
                  "| file | repaired | bone CV before → after (%) | jitter before → after "
                  "(mm/f²) |", "|---|---:|---|---|"]  # fmt: skip
        for r in worst:
            a = r["repairs"]
            lines.append(f"| {Path(r['src']).name} | {100 * _share(a):.1f} % | "
                         f"{a['bone_cv_pct'][0]} → {a['bone_cv_pct'][1]} | "
                         f"{a['jitter_mm'][0]} → {a['jitter_mm'][1]} |")  # fmt: skip
    if summed["failures"]:
        lines += ["", "## Failed", ""] + [f"- {f['file']}: {f['reason']}"
                                          for f in summed["failures"][:50]]  # fmt: skip
    plots = _plots(folder, files, shares)
    lines += [""] + [f"![{p.stem}]({p.name})" for p in plots]
    written.append(folder / "report.md")
    write_atomically(written[1], ("\n".join(lines) + "\n").encode())
    return written + plots


def _plots(folder: Path, files: list[dict[str, Any]], shares: Any) -> list[Path]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []  # the figures extra is not installed: the tables say it all
    out = []
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.hist(100 * shares, bins=30)
    ax.set_xlabel("joint-frames repaired in a file (%)")
    ax.set_ylabel("files")
    fig.tight_layout()
    out.append(_save(fig, folder / "repairs.png"))
    before = [r["repairs"]["bone_cv_pct"][0] for r in files]
    after = [r["repairs"]["bone_cv_pct"][1] for r in files]
    pairs = [(b, a) for b, a in zip(before, after, strict=True) if b is not None and a is not None]
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    if pairs:
        xb, ya = zip(*pairs, strict=True)
        ax.scatter(xb, ya, s=6)
        top = max(max(xb), max(ya))
        ax.plot([0, top], [0, top], lw=0.8, color="grey")
    ax.set_xlabel("median bone-length CV before (%)")
    ax.set_ylabel("after (%)")
    fig.tight_layout()
    out.append(_save(fig, folder / "bone_cv.png"))
    plt.close("all")
    return out


def _save(fig: Any, path: Path) -> Path:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    write_atomically(path, buf.getvalue())
    return path
