"""The report's targets: each figure against its bar, with a bootstrap interval over takes."""

from __future__ import annotations

import numpy as np

from .score import LOWER_IS_BETTER, REFERENCE_FILTERS, Table, nanmean

COLUMNS = {
    "mpjpe_mm": "MPJPE mm", "mpjpe_tracked_mm": "tracked mm", "mpjpe_untracked_mm": "untracked mm",
    "coverage_pct": "coverage %", "untracked_coverage_pct": "untracked cov. %",
    "bone_cv_median_pct": "bone CV med %", "bone_cv_worst_pct": "bone CV worst %",
    "length_err_median_mm": "length err med mm", "length_err_p90_mm": "length err p90 mm",
    "jitter_mm": "jitter mm/f²", "jitter_ratio": "jitter / raw", "lag_ms": "lag ms",
    "overshoot_pct": "overshoot %", "loo_error_mm": "leave-out mm", "loo_coverage_pct":
    "leave-out cov. %",
}  # fmt: skip


def best_value(values: list[float], key: str) -> float | None:
    finite = [v for v in values if np.isfinite(v)]
    if not finite:
        return None
    if key == "lag_ms":
        return min(finite, key=abs)
    return max(finite) if not LOWER_IS_BETTER.get(key, True) else min(finite)


def ratio(a: float, b: float) -> float:
    return a / b if np.isfinite(a) and np.isfinite(b) and b else float("nan")


def motion_takes(t: Table) -> dict[str, list[int]]:
    """Each motion of a simulated data set (in the takes' order) and the indices of its takes."""
    groups: dict[str, list[int]] = {}
    for i, motion in enumerate(t.motions):
        groups.setdefault(motion, []).append(i)
    return groups


#: how many times :func:`interval` draws the takes again (seeded: the report reproduces)
RESAMPLES = 2000


def interval(t: Table, key: str, over: str | None = None, share: float = 0.9,
             method: str = "skelfix") -> tuple[float, float]:  # fmt: skip
    """The central ``share`` of ``method``'s mean ``key`` over the takes (over ``over``'s mean
    ``key``, a ratio, where given) when the data set is drawn again: its motions with
    replacement, then each drawn motion's takes with replacement (two levels: a motion's takes
    share its movement, so takes alone would understate the spread), :data:`RESAMPLES` times,
    seeded. NaN where the takes are not kept."""
    if method not in t.takes or (over is not None and over not in t.takes):
        return float("nan"), float("nan")
    num = np.array([r[key] for r in t.takes[method]])
    den = np.array([r[key] for r in t.takes[over]]) if over is not None else np.ones_like(num)
    members = [np.asarray(g) for g in motion_takes(t).values()]
    rng = np.random.default_rng(0)
    stats = np.empty(RESAMPLES)
    with np.errstate(invalid="ignore", divide="ignore"):
        for k in range(RESAMPLES):
            drawn = rng.integers(len(members), size=len(members))
            idx = np.concatenate([rng.choice(members[g], size=members[g].size) for g in drawn])
            stats[k] = np.nanmean(num[idx]) / np.nanmean(den[idx])
    lo, hi = np.nanpercentile(stats, [50 * (1 - share), 50 * (1 + share)])
    return float(lo), float(hi)


#: one target: data set, what, ``skelfix``'s figure, its :func:`interval`, the bar, met
Target = tuple[str, str, float, tuple[float, float], str, bool]


def target_rows(tables: list[Table]) -> list[Target]:
    """The issue's targets for ``skelfix``, each as a ratio or figure against its bar, with its
    :func:`interval` on simulated data (NaN on the real takes)."""
    rows: list[Target] = []
    none = (float("nan"), float("nan"))
    for t in tables:
        me = t.rows.get("skelfix")
        if me is None:
            continue
        if t.name.startswith("sim"):
            best = best_baseline(t)
            r = ratio(me["mpjpe_mm"], t.rows[best]["mpjpe_mm"])
            rows.append((t.name, f"MPJPE / best baseline ({best})", r,
                         interval(t, "mpjpe_mm", best), "≤ 0.60", r <= 0.6))  # fmt: skip
            if "paper" in t.rows:
                r = ratio(me["mpjpe_untracked_mm"], t.rows["paper"]["mpjpe_untracked_mm"])
                rows.append((t.name, "untracked error / paper", r,
                             interval(t, "mpjpe_untracked_mm", "paper"), "≤ 0.50",
                             r <= 0.5))  # fmt: skip
            if "raw" in t.rows:
                r = ratio(me["mpjpe_tracked_mm"], t.rows["raw"]["mpjpe_tracked_mm"])
                rows.append((t.name, "tracked-joint error / raw's", r,
                             interval(t, "mpjpe_tracked_mm", "raw"), "≤ 1.00",
                             r <= 1.0))  # fmt: skip
            if "paper" in t.rows:
                r = ratio(me["first_untracked_mm"], t.rows["paper"]["first_untracked_mm"])
                rows.append((t.name, "first second: untracked error / paper", r,
                             interval(t, "first_untracked_mm", "paper"), "≤ 1.00",
                             r <= 1.0))  # fmt: skip
            v = me["bone_cv_median_pct"]
            rows.append((t.name, "bone CV, median bone %", v,
                         interval(t, "bone_cv_median_pct"), "≤ 0.50", v <= 0.5))  # fmt: skip
            v = me["bone_cv_worst_pct"]
            rows.append((t.name, "bone CV, worst bone %", v,
                         interval(t, "bone_cv_worst_pct"), "≤ 2.00", v <= 2.0))  # fmt: skip
            v = me["jitter_ratio"]
            rows.append((t.name, "jitter / raw", v, interval(t, "jitter_mm", "raw"), "≤ 0.30",
                         v <= 0.3))  # fmt: skip
            v = me["lag_ms"]
            rows.append((t.name, "lag ms", v, interval(t, "lag_ms"), "≤ 10", abs(v) <= 10))
        elif "paper" in t.rows:
            r = ratio(me["loo_error_mm"], t.rows["paper"]["loo_error_mm"])
            rows.append((t.name, "leave-joint-out error / paper", r, none, "≤ 0.70", r <= 0.7))
            r = ratio(me["loo_first_mm"], t.rows["paper"]["loo_first_mm"])
            rows.append((t.name, "first second: leave-joint-out / paper", r, none, "≤ 1.00",
                         r <= 1.0))  # fmt: skip
            worst = max(t.per_take.items(), key=lambda kv: kv[1].get("skelfix", np.nan) /
                        kv[1].get("paper", np.nan), default=None)  # fmt: skip
            if worst is not None:
                r = ratio(worst[1].get("skelfix", np.nan), worst[1].get("paper", np.nan))
                rows.append((t.name, f"worst take / paper ({worst[0]})", r, none, "≤ 1.00",
                             r <= 1.0))  # fmt: skip
            v = me["bone_cv_median_pct"]
            rows.append((t.name, "bone CV, median bone %", v, none, "≤ 0.50", v <= 0.5))
    return rows


def best_baseline(t: Table) -> str:
    base = [m for m in ("raw", "paper", *REFERENCE_FILTERS) if m in t.rows]
    return min(base, key=lambda m: t.rows[m]["mpjpe_mm"])


def per_motion(t: Table, method: str = "skelfix") -> list[tuple[str, int, dict[str, float]]]:
    """``method`` on each motion of a simulated data set, against the data set's best baseline
    (the targets' one): per motion (in the takes' order), its number of takes and the ratios
    of the means over them (MPJPE to the baseline's, tracked-joint error and jitter to raw's)
    and the mean lag (ms). Empty where the takes are not kept."""
    if method not in t.takes or "raw" not in t.takes or not t.motions:
        return []
    best = best_baseline(t)
    pairs = (("mpjpe", "mpjpe_mm", best), ("tracked", "mpjpe_tracked_mm", "raw"),
             ("jitter", "jitter_mm", "raw"))  # fmt: skip
    out = []
    for motion, idx in motion_takes(t).items():

        def mean(m: str, key: str, idx: list[int] = idx) -> float:
            return nanmean([t.takes[m][i][key] for i in idx])

        row = {name: ratio(mean(method, key), mean(base, key)) for name, key, base in pairs}
        row["lag_ms"] = mean(method, "lag_ms")
        out.append((motion, len(idx), row))
    return out
