"""The report's text and plots: ``report.md``'s sections and the PNG figures."""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..model.recording import Recording
from ..model.skeleton import KINECT_V2
from ..pipeline import clean_many
from .cases import SimCase
from .score import ABLATIONS, Table
from .targets import COLUMNS, RESAMPLES, Target, best_baseline, best_value, per_motion, ratio


def rounded(row: dict[str, float]) -> dict[str, float | None]:
    """A row of metrics for ``report.json``: four decimals, None where not finite."""
    return {k: (None if not np.isfinite(v) else round(v, 4)) for k, v in row.items()}


def json_ready(value: Any) -> Any:
    """``value`` (dicts, lists and tuples of numbers and text) as strict JSON takes it: a
    figure that is not finite (no data for it) becomes null, a numpy number a plain one."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def _targets(rows: list[Target]) -> list[str]:
    if not rows:
        return []
    out = [
        "## Targets for `skelfix` (live, causal)",
        "",
        "Ratios are to the named method in this same run. Live cost (≤ 2 × `paper`) depends on "
        "the machine: `skelfix bench` prints it and writes it to `report.json`. The interval "
        "is where 90 % of the figures fall when a data set's takes are drawn again (its motions, "
        f"then each motion's takes, with replacement, {RESAMPLES} times): a bar inside it is "
        "met or missed by the luck of the takes, not settled by them.",
        "",
        "| data set | target | skelfix | 90 % interval | bar | met |",
        "|---|---|---:|---:|---:|---|",
    ]
    for ds, what, v, (lo, hi), bar, ok in rows:
        span = f"{lo:.2f}–{hi:.2f}" if np.isfinite(lo) else "—"
        out.append(f"| {ds} | {what} | {v:.2f} | {span} | {bar} | {'yes' if ok else '**no**'} |")
    return [*out, ""]


#: the methods the first-second table compares
_FIRST_METHODS = ("raw", "paper", "skelfix", "skelfix-offline")


def _first_second(tables: list[Table], methods: Sequence[str]) -> list[str]:
    """A row per data set: each method's error over a body's first second in view, where its
    lengths and velocities are not yet known (simulated: MPJPE and the camera's untracked
    joints; real: the leave-joint-out runs that start then)."""
    shown = [m for m in _FIRST_METHODS if m in methods]
    if not shown:
        return []
    lines = [
        "## The first second",
        "",
        "A body's first second in view, before its lengths and velocities are known. Simulated: "
        "MPJPE / untracked joints, mm; real: leave-joint-out of the runs that start in it, mm "
        "(runs).",
        "",
        "| data set | " + " | ".join(shown) + " |",
        "|---|" + "---:|" * len(shown),
    ]
    for t in tables:
        cells = []
        for m in shown:
            r = t.rows.get(m, {})
            if "first_mm" in r:
                cells.append(f"{r['first_mm']:.1f} / {r['first_untracked_mm']:.1f}")
            elif "loo_first_mm" in r and np.isfinite(r["loo_first_mm"]):
                cells.append(f"{r['loo_first_mm']:.1f} ({r['loo_first_runs']:.0f})")
            else:
                cells.append("n/a")
        lines.append(f"| {t.name} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _floor(tables: list[Table]) -> list[str]:
    """How far each simulated data set's MPJPE is from the camera's slow error, which no filter
    with a lag of milliseconds takes out."""
    rows = [t for t in tables if np.isfinite(t.slow_error_mm) and "skelfix" in t.rows]
    if not rows:
        return []
    out = [
        "## What a filter can reach: the camera's slow error",
        "",
        "The simulated camera places every joint a little off, by an amount of its own per joint "
        "and take, and that placement drifts over seconds. A filter lagging by milliseconds "
        "cannot tell it from the body, so the error it leaves is a floor for MPJPE (a model of "
        'the body, through its bone lengths, can go below it in places). "removed": the share '
        "of the best baseline's error above that floor that `skelfix` takes out.",
        "",
        "| data set | slow error mm | / best baseline | skelfix / best baseline | removed |",
        "|---|---:|---:|---:|---:|",
    ]
    for t in rows:
        best = t.rows[best_baseline(t)]["mpjpe_mm"]
        me = t.rows["skelfix"]["mpjpe_mm"]
        removed = ratio(best - me, best - t.slow_error_mm)
        out.append(f"| {t.name} | {t.slow_error_mm:.2f} | {ratio(t.slow_error_mm, best):.2f} | "
                   f"{ratio(me, best):.2f} | {100 * removed:.0f} % |")  # fmt: skip
    return [*out, ""]


def _quiet(tables: list[Table]) -> list[str]:
    """Each simulated data set's bars against what raw output and ``skelfix`` score on the same
    takes seen by the camera without its fast faults."""
    rows = [t for t in tables if "raw" in t.quiet and "raw" in t.rows]
    if not rows:
        return []
    out = [
        "## What a filter can reach: the same camera without its fast faults",
        "",
        "Every take seen again by the same simulated camera with its fast faults off (white "
        "noise, pops, flicker, left/right swaps) and the rest kept (placement, drift, "
        "correlated noise, occlusion and its guesses; the same slow error, drawn with the same "
        "seed). Raw output there scores what a filter that took out every fast fault and "
        "nothing else would score; `skelfix` there, what its model of the body adds to that. "
        "Both are scored on the full camera's tracked and untracked joints. A bar below raw's "
        "quiet figure is met only by taking out error that changes more slowly than the lag "
        "allows a filter to see.",
        "",
        "| data set | MPJPE bar (0.6 × best) | raw, quiet | skelfix, quiet | skelfix | "
        "untracked bar (0.5 × paper) | raw, quiet | skelfix, quiet | jitter / raw: raw, quiet "
        "| skelfix, quiet |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for t in rows:
        raw, me = t.rows["raw"], t.rows.get("skelfix", {})
        q_raw, q_me = t.quiet["raw"], t.quiet.get("skelfix", {})
        bar = 0.6 * t.rows[best_baseline(t)]["mpjpe_mm"]
        un_bar = 0.5 * t.rows["paper"]["mpjpe_untracked_mm"] if "paper" in t.rows else np.nan
        cells = [bar, q_raw["mpjpe_mm"], q_me.get("mpjpe_mm", np.nan), me.get("mpjpe_mm", np.nan),
                 un_bar, q_raw["mpjpe_untracked_mm"], q_me.get("mpjpe_untracked_mm", np.nan),
                 ratio(q_raw["jitter_mm"], raw["jitter_mm"]),
                 ratio(q_me.get("jitter_mm", np.nan), raw["jitter_mm"])]  # fmt: skip
        text = ["n/a" if not np.isfinite(v) else f"{v:.2f}" for v in cells]
        out.append(f"| {t.name} | " + " | ".join(text) + " |")
    return [*out, ""]


def per_motion_lines(tables: list[Table]) -> list[str]:
    """Each simulated data set motion by motion, so that the one motion carrying a data set's
    figure, or losing it, shows."""
    rows = [(t, per_motion(t)) for t in tables if t.name.startswith("sim")]
    rows = [(t, r) for t, r in rows if r]
    if not rows:
        return []
    out = [
        "## Simulated takes motion by motion",
        "",
        "`skelfix` on each motion's takes: MPJPE against the data set's best baseline (the "
        "targets' one), tracked-joint error and jitter against raw's, and its lag. A data set's "
        "figure is the mean over its takes, and one motion the camera gets badly wrong (a walk "
        "that turns side-on, where it swaps left and right) can carry it. In bold: worse than "
        "the baseline.",
        "",
        "| data set | motion | takes | MPJPE / best | tracked / raw's | jitter / raw | lag ms |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for t, motions in rows:
        for motion, n, r in motions:
            cells = [f"**{r[k]:.2f}**" if r[k] > 1 else f"{r[k]:.2f}"
                     for k in ("mpjpe", "tracked", "jitter")]  # fmt: skip
            out.append(f"| {t.name} | {motion} | {n} | " + " | ".join(cells)
                       + f" | {r['lag_ms']:.1f} |")  # fmt: skip
    return [*out, ""]


def _per_take(tables: list[Table]) -> list[str]:
    """The real takes' leave-joint-out error one by one, so that a regression on one shows."""
    t = next((t for t in tables if t.per_take), None)
    if t is None:
        return []
    methods = [m for m in ("paper", "paper-kalman", "one-euro", "skelfix", "skelfix-offline")
               if any(m in row for row in t.per_take.values())]  # fmt: skip
    out = [
        "## Real takes one by one: leave-joint-out error (mm)",
        "",
        "The hidden runs of each take (8 per take, 0.3–2 s of a tracked limb joint); no setting "
        "of any method was tuned on these files (two rules of `skelfix`, the IK's residual "
        "`ik_residual_s` and the hold of a hidden joint's place `ik_hold_m`, were designed "
        "after looking at where it lost to `paper` here; their values were set on the tuning "
        "takes, and their cross-validated effect is in the next table). `skelfix`'s length "
        "prior, people as a Kinect v2 measures them, was measured on these files, as the "
        "simulator is calibrated on them: its effect measured on the other takes only is below "
        "the next table.",
        "",
        "| take | " + " | ".join(f"`{m}`" for m in methods) + " | skelfix / paper |",
        "|---|" + "---:|" * (len(methods) + 1),
    ]
    for name, row in t.per_take.items():
        cells = [f"{row[m]:.1f}" if m in row else "n/a" for m in methods]
        r = ratio(row.get("skelfix", np.nan), row.get("paper", np.nan))
        flag = f"**{r:.2f}**" if r > 1 else f"{r:.2f}"
        out.append(f"| {name} | " + " | ".join(cells) + f" | {flag} |")
    return [*out, ""]


def _ablation(tables: list[Table]) -> list[str]:
    """``skelfix`` with each component off in turn: the change of each figure."""
    keys = {
        "sim": ["coverage_pct", "mpjpe_mm", "mpjpe_untracked_mm", "bone_cv_median_pct",
                "bone_cv_worst_pct", "jitter_ratio", "lag_ms"],
        "real": ["loo_coverage_pct", "loo_error_mm", "bone_cv_median_pct", "bone_cv_worst_pct",
                 "jitter_ratio"],
    }  # fmt: skip
    out: list[str] = []
    for t in tables:
        me = t.rows.get("skelfix")
        present = [(name, spec) for name, spec in ABLATIONS.items() if spec in t.rows]
        if me is None or not present:
            continue
        cols = keys["sim" if t.name.startswith("sim") else "real"]
        if not out:
            out += [
                "## Ablation: `skelfix` with one component switched off",
                "",
                "Each row is `skelfix` without one component; figures as in the tables above, "
                "with the change from `skelfix` in brackets (positive = the component helps, "
                "for every column but lag and coverage; an error over fewer joints covered is "
                "not a better one).",
                "",
            ]
        out += [
            f"### {t.name}",
            "",
            "| without | method | " + " | ".join(COLUMNS[k] for k in cols) + " |",
            "|---|---|" + "---:|" * len(cols),
            "| (nothing: skelfix) | `skelfix` | " + " | ".join(f"{me[k]:.2f}" for k in cols) + " |",
        ]
        for name, spec in present:
            row = t.rows[spec]
            cells = [f"{row[k]:.2f} ({row[k] - me[k]:+.2f})" for k in cols]
            out.append(f"| {name} | `{spec}` | " + " | ".join(cells) + " |")
        out.append("")
    return out


def _prior_cv_lines(prior_cv: dict[str, Any] | None) -> list[str]:
    if not prior_cv or not prior_cv["per_take"]:
        return []
    a, b = prior_cv["shipped"], prior_cv["cross_validated"]
    lo, hi = prior_cv["limb_shares"]
    return [
        "The length prior's shares (`skelfix.model.anthropometry.KINECT_V2_SHARES`, measured on "
        "all these takes), each take's measured on the other takes only instead (their long limb "
        f"bones' shares {lo:.2f}–{hi:.2f} across the folds): leave-joint-out "
        f"{b['loo_mm']:.2f} mm against {a['loo_mm']:.2f}; bone CV median "
        f"{b['bone_cv_median_pct']:.2f} % against {a['bone_cv_median_pct']:.2f}, worst "
        f"{b['bone_cv_worst_pct']:.2f} % against {a['bone_cv_worst_pct']:.2f} (means over the "
        "takes).",
        "",
    ]


def _cv_section(cv: list[dict[str, Any]], prior_cv: dict[str, Any] | None = None) -> list[str]:
    if not cv:
        return _prior_cv_lines(prior_cv)
    out = [
        "## Cross-validated over the real takes: leave one take out",
        "",
        "Each tuned setting of `skelfix` (tuned on simulated takes only), as if it had been "
        "chosen on the real takes instead: for each take, the value with the lowest mean "
        "leave-joint-out error over the *other* takes, scored on the held-out one. Equal or "
        "lower than the default's error: the default would not be bettered by tuning on real "
        "data.",
        "",
        "| setting | default | values tried | default mm | cross-validated mm | chosen per take |",
        "|---|---:|---|---:|---:|---|",
    ]
    for r in cv:
        chosen = ", ".join(f"{v:g}" for v in r["chosen"])
        values = ", ".join(f"{v:g}" for v in r["values"])
        out.append(f"| `{r['setting']}` | {r['default']:g} | {values} | {r['default_mm']:.1f} | "
                   f"{r['cross_validated_mm']:.1f} | {chosen} |")  # fmt: skip
    return [*out, "", *_prior_cv_lines(prior_cv)]


def markdown(
    tables: list[Table], calibration: str, settings: dict[str, Any], methods: Sequence[str],
    targets: list[Target], cv: list[dict[str, Any]] | None = None,
    prior_cv: dict[str, Any] | None = None,
) -> str:  # fmt: skip
    lines = [
        "# skelfix bench",
        "",
        "Generated by `skelfix bench` — do not edit by hand. Settings: "
        + ", ".join(f"{k} = {v}" for k, v in settings.items())
        + ".",
        "",
        "Best value per column in **bold** (lag: nearest zero; coverage: highest). "
        "Definitions: `skelfix.bench.score` and `docs/method.md` §6.",
        "",
    ]
    for t in tables:
        keys = [k for k in COLUMNS if any(k in r for r in t.rows.values())]
        lines += [
            f"## {t.name} — {t.description} ({t.cases} takes)",
            "",
            "| method | " + " | ".join(COLUMNS[k] for k in keys) + " |",
            "|---|" + "---:|" * len(keys),
        ]
        shown = {m: r for m, r in t.rows.items() if m in methods}
        best = {k: best_value([r.get(k, np.nan) for r in shown.values()], k) for k in keys}
        for m, row in shown.items():
            cells = []
            for k in keys:
                v = row.get(k, np.nan)
                text = "n/a" if not np.isfinite(v) else f"{v:.2f}" if abs(v) < 100 else f"{v:.0f}"
                cells.append(f"**{text}**" if best[k] is not None and v == best[k] else text)
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += _targets(targets)
    lines += _first_second(tables, methods)
    lines += _floor(tables)
    lines += _quiet(tables)
    lines += per_motion_lines(tables)
    lines += _per_take(tables)
    lines += _cv_section(cv or [], prior_cv)
    lines += _ablation(tables)
    lines += [
        "## Calibration: simulated camera against the real Kinect v2 files",
        "",
        calibration,
        "",
    ]
    if importlib.util.find_spec("matplotlib") is None:
        lines += ["## Plots", "", "(not drawn: pip install 'skelfix[figures]')", ""]
    else:
        lines += [
            "## Plots",
            "",
            "![error against lag](pareto_sim-builtin.png)",
            "",
            "![per-joint error](per_joint_sim-builtin.png)",
            "",
            "![bone length over time](bone_length.png)",
            "",
        ]
    return "\n".join(lines)


def _pareto(plt: Any, out_dir: Path, t: Table, methods: Sequence[str]) -> None:
    fig, ax = plt.subplots(figsize=(7, 5))
    for m, row in t.rows.items():
        if m not in methods:
            continue
        ours = m.startswith("skelfix")
        ax.scatter(
            row["lag_ms"], row["mpjpe_mm"], s=90 if ours else 40,
            marker="*" if ours else "o", color="crimson" if ours else None, zorder=3,
        )  # fmt: skip
        ax.annotate(
            m, (row["lag_ms"], row["mpjpe_mm"]), fontsize=8 if ours else 7,
            fontweight="bold" if ours else "normal", xytext=(4, 2), textcoords="offset points",
        )  # fmt: skip
    ax.set_xlabel("lag (ms)")
    ax.set_ylabel("MPJPE, all joints (mm)")
    ax.set_title(f"{t.name}: error against lag (lower left is better)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / f"pareto_{t.name}.png", dpi=100)
    plt.close(fig)


def _per_joint(plt: Any, out_dir: Path, sim_table: Table, builtin: list[SimCase],
               methods: Sequence[str]) -> None:  # fmt: skip
    ranked = sorted(
        (m for m in sim_table.rows if m in methods), key=lambda m: sim_table.rows[m]["mpjpe_mm"]
    )
    show = list(dict.fromkeys([*ranked[:3], "raw"]))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    width = 0.8 / len(show)
    for k, m in enumerate(show):
        outs = clean_many([c.observation for c in builtin], m)
        err = np.concatenate(
            [
                np.linalg.norm(o.bodies[0].positions - c.truth.bodies[0].positions, axis=-1)
                for o, c in zip(outs, builtin, strict=True)
            ]
        )
        per = np.nanmean(err, axis=0) * 1000
        ax.bar(np.arange(KINECT_V2.n_joints) + k * width, per, width, label=m)
    ax.set_xticks(np.arange(KINECT_V2.n_joints) + 0.4, KINECT_V2.joints, rotation=70, fontsize=7)
    ax.set_ylabel("mean error (mm)")
    ax.set_title("per-joint error, sim-builtin")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "per_joint_sim-builtin.png", dpi=100)
    plt.close(fig)


def _bone_length(plt: Any, out_dir: Path, name: str, rec: Recording,
                 methods: Sequence[str]) -> None:  # fmt: skip
    bone = KINECT_V2.bones.index((KINECT_V2.index("ElbowRight"), KINECT_V2.index("WristRight")))
    fig, ax = plt.subplots(figsize=(9, 4))
    extra = (
        "skelfix"
        if "skelfix" in methods
        else next((x for x in methods if x not in ("raw", "paper")), "raw")
    )
    for m in dict.fromkeys(("raw", "paper", extra)):
        out = clean_many([rec], m)[0].bodies[0].positions
        p, c = KINECT_V2.bones[bone]
        ax.plot(rec.times, np.linalg.norm(out[:, c] - out[:, p], axis=-1) * 100, label=m)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("ElbowRight-WristRight length (cm)")
    ax.set_title(f"bone length over time: {name}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "bone_length.png", dpi=100)
    plt.close(fig)


def write_plots(
    out_dir: Path,
    tables: list[Table],
    cases: list[SimCase],
    real: list[tuple[str, Recording]],
    methods: Sequence[str],
) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    for t in tables:
        if t.name.startswith("sim"):
            _pareto(plt, out_dir, t, methods)
    builtin = [c for c in cases if c.dataset == "sim-builtin"]
    sim_table = next((t for t in tables if t.name == "sim-builtin"), None)
    if builtin and sim_table:
        _per_joint(plt, out_dir, sim_table, builtin, methods)
    source = real[0] if real else (builtin[0].name, builtin[0].observation) if builtin else None
    if source:
        _bone_length(plt, out_dir, source[0], source[1], methods)


def dataset_json(t: Table, by_motion: list[tuple[str, int, dict[str, float]]]) -> dict[str, Any]:
    """One data set's entry of ``report.json``: its rows, and where present its slow error,
    quiet camera, ``skelfix`` per motion (``by_motion``: :func:`per_motion`) and real takes."""
    out: dict[str, Any] = {"description": t.description, "takes": t.cases}
    if np.isfinite(t.slow_error_mm):
        out["slow_error_mm"] = round(t.slow_error_mm, 3)
    if t.quiet:
        out["quiet_camera"] = {m: rounded(row) for m, row in t.quiet.items()}
    out["methods"] = {m: rounded(row) for m, row in t.rows.items()}
    if by_motion:
        out["skelfix_per_motion"] = {motion: {"takes": n, **rounded(row)}
                                     for motion, n, row in by_motion}  # fmt: skip
    if t.per_take:
        out["per_take_loo_error_mm"] = {name: {m: round(v, 3) for m, v in row.items()}
                                        for name, row in t.per_take.items()}  # fmt: skip
    return out


def target_json(row: Target) -> dict[str, Any]:
    """One target of ``report.json``."""
    ds, what, v, (lo, hi), bar, ok = row
    return {"dataset": ds, "target": what, "skelfix": round(v, 4),
            "interval_90": [round(lo, 4), round(hi, 4)] if np.isfinite(lo) else None,
            "bar": bar, "met": ok}  # fmt: skip
