"""The paper's figures, drawn from a recording (needs the ``figures`` extra: matplotlib).

- :func:`correction_figure` — Figures 1–2: one frame, the raw skeleton on the left (tracked
  joints white, inferred grey, not tracked black) and the corrected one on the right (fitted
  blue, estimated red,
  tracked white, untracked black), seen from the camera.
- :func:`overlap_figure` — Figure 3: ``K`` consecutive frames overlapped, the raw skeleton at the
  camera's rate beside the smoothed one at the output rate (three updates per raw update at 90 Hz
  from 30 Hz), with one joint's path drawn point by point.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import SkelfixError
from ..model.recording import Body, Provenance, Recording, State
from ..pipeline import clean

__all__ = ["correction_figure", "overlap_figure"]

_BG = "#6b6f76"
_PROV_COLOURS = {
    Provenance.TRACKED: "white",
    Provenance.UNTRACKED: "black",
    Provenance.FITTED: "#2f6cff",
    Provenance.ESTIMATED: "#ff2a2a",
    Provenance.PREDICTED: "#f0c000",
    Provenance.NONE: "white",
}


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SkelfixError("figures need matplotlib: pip install 'skelfix[figures]'") from None
    return plt


#: raw joints by the camera's state: tracked, inferred (its guess), not tracked
_STATE_COLOURS = {int(State.TRACKED): "white", int(State.INFERRED): "#8a8a8a",
                  int(State.NOT_TRACKED): "black"}  # fmt: skip


def _pick_body(rec: Recording, body_id: str | None, frame: int) -> Body:
    if body_id is not None:
        return rec.body(body_id)
    for b in rec.bodies:
        if 0 <= frame < rec.n_frames and b.present[frame]:
            return b
    raise SkelfixError(f"no body is present in frame {frame} (frames 0-{rec.n_frames - 1})")


def _view(p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Camera view: x to the viewer's right is −x in camera space (the person faces us)."""
    return np.stack([-p[..., 0], p[..., 1]], axis=-1)


def _draw(
    ax: Any,
    rec: Recording,
    pos: npt.NDArray[np.float64],
    colours: list[str],
    alpha: float = 1.0,
    size: float = 36.0,
) -> None:
    xy = _view(pos)
    for p, j in rec.topology.bones:
        if np.all(np.isfinite(xy[[p, j]])):
            ax.plot(xy[[p, j], 0], xy[[p, j], 1], color="#d8d8d8", lw=2, alpha=alpha, zorder=1)
    ok = np.all(np.isfinite(xy), axis=-1)
    ax.scatter(
        xy[ok, 0],
        xy[ok, 1],
        c=[colours[k] for k in np.flatnonzero(ok)],
        s=size,
        edgecolors="#202020",
        linewidths=0.6,
        alpha=alpha,
        zorder=2,
    )


def _axes(plt: Any, n: int, title: str) -> tuple[Any, list[Any]]:
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 5.4), facecolor=_BG)
    for ax in axes:
        ax.set_facecolor(_BG)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        for side in ax.spines.values():
            side.set_visible(False)
    fig.suptitle(title, color="white")
    return fig, list(axes)


def _limits(axes: list[Any], *arrays: npt.NDArray[np.float64]) -> None:
    pts = np.concatenate([_view(a).reshape(-1, 2) for a in arrays])
    pts = pts[np.all(np.isfinite(pts), axis=-1)]
    if pts.size == 0:
        return
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.3) * 1.1
    for ax in axes:
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)


def correction_figure(
    rec: Recording,
    frame: int,
    out: Path,
    *,
    method: str = "paper-correction",
    body_id: str | None = None,
) -> Path:
    """Figures 1–2 for one frame: raw (left) and corrected by ``method`` (right); every body
    present in the frame, or the one ``body_id`` names."""
    plt = _pyplot()
    first = _pick_body(rec, body_id, frame)
    if not 0 <= frame < rec.n_frames or not first.present[frame]:
        raise SkelfixError(f"body {first.id} is not present in frame {frame}")
    bodies = [first] if body_id is not None else [b for b in rec.bodies if b.present[frame]]
    cleaned_all = clean(rec.take(slice(0, frame + 1)), method)
    fig, (a, b) = _axes(plt, 2, f"{Path(str(rec.meta.get('source', ''))).name} — frame {frame}")
    raws, outs = [], []
    for body in bodies:
        cleaned = cleaned_all.body(body.id)
        raw = body.positions[frame]
        raw_col = [_STATE_COLOURS[int(s)] for s in body.states[frame]]
        prov = cleaned.provenance[frame] if cleaned.provenance is not None else None
        cor_col = (
            ["white"] * len(raw_col)
            if prov is None
            else [_PROV_COLOURS[Provenance(int(p))] for p in prov]
        )
        _draw(a, rec, raw, raw_col)
        _draw(b, rec, cleaned.positions[frame], cor_col)
        raws.append(raw)
        outs.append(cleaned.positions[frame])
    a.set_title("raw (white tracked, grey inferred, black not tracked)", color="white",
                fontsize=9)  # fmt: skip
    b.set_title(f"{method} (blue fitted, red estimated)", color="white", fontsize=9)
    _limits([a, b], *raws, *outs)
    fig.savefig(out, dpi=110, facecolor=_BG)
    plt.close(fig)
    return out


def overlap_figure(
    rec: Recording,
    frame: int,
    overlap: int,
    out: Path,
    *,
    method: str = "paper",
    rate_hz: float = 90.0,
    joint: str | None = None,
    body_id: str | None = None,
) -> Path:
    """Figure 3: ``overlap`` raw frames from ``frame``, overlapped, against ``method``."""
    plt = _pyplot()
    if overlap < 2:
        raise SkelfixError(f"--overlap needs at least 2 frames, got {overlap}")
    body = _pick_body(rec, body_id, frame)
    last = min(frame + overlap, rec.n_frames) - 1
    result = clean(rec.take(slice(0, last + 1)), method, rate=rate_hz)
    smooth = result.body(body.id)
    t0, t1 = rec.times[frame], rec.times[last]
    grid = result.times
    sel = np.flatnonzero((grid >= t0 - 1e-9) & (grid <= t1 + 1e-9) & smooth.present)
    topo = rec.topology
    jname = joint or next(
        (n for n in ("WristRight", "HandRight", "right_wrist") if n in topo.joints), topo.joints[-1]
    )
    j = topo.index(jname)
    fig, (a, b) = _axes(plt, 2, f"{overlap} frames overlapped — {jname}")
    raw_frames = [f for f in range(frame, last + 1) if body.present[f]]
    for k, f in enumerate(raw_frames):
        _draw(
            a,
            rec,
            body.positions[f],
            ["white"] * topo.n_joints,
            alpha=0.25 + 0.75 * k / max(len(raw_frames) - 1, 1),
            size=14,
        )
    for k, g in enumerate(sel):
        _draw(
            b,
            rec,
            smooth.positions[g],
            ["#f0c000"] * topo.n_joints,
            alpha=0.25 + 0.75 * k / max(len(sel) - 1, 1),
            size=10,
        )
    rp = _view(body.positions[raw_frames, j])
    sp = _view(smooth.positions[sel, j])
    a.plot(rp[:, 0], rp[:, 1], "o-", color="#ff2a2a", ms=5, lw=1, zorder=3)
    b.plot(sp[:, 0], sp[:, 1], "o-", color="#ff2a2a", ms=4, lw=1, zorder=3)
    a.set_title(f"raw, {len(raw_frames)} updates", color="white", fontsize=9)
    b.set_title(f"{method} at {rate_hz:g} Hz, {len(sel)} updates", color="white", fontsize=9)
    _limits([a, b], body.positions[raw_frames], smooth.positions[sel])
    fig.savefig(out, dpi=110, facecolor=_BG)
    plt.close(fig)
    return out
