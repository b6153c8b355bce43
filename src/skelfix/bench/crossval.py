"""Leave-one-take-out cross-validation on the real files: of settings over a grid, and of the
``skelfix`` length prior's shares.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..methods.base import FloatArray, Stage
from ..model.anthropometry import bone_ratios
from ..model.recording import Recording
from ..model.skeleton import Topology
from ..pipeline import clean_many
from ..synth.calibration import segment_shares
from .leave_out import leave_out
from .score import bone_cv_pair, nanmean

#: the tuned settings of ``skelfix``, each tried at these values for the cross-validation
LOTO_GRID: dict[str, tuple[float, ...]] = {
    "length_prior": (0.0, 2.0, 5.0),
    "length_spread": (0.0, 0.02, 0.05, 0.1),
    "inferred_decay_s": (0.0, 0.5, 2.0),
    "swap_facing_deg": (15.0, 30.0, 90.0),
    "swap_feet_m": (0.0, 0.04),
    "noise_inferred": (0.03, 0.06, 0.12),
    "ik_slack": (0.02, 0.05),
    "ik_residual_s": (0.0, 0.3, 1.0),
    "ik_hold_m": (0.0, 0.06, 0.32),
    "length_gate_sigma": (0.0, 3.0),
    "whole_body_root": (0.0, 1.0),
    "symmetric_lengths": (0.0, 1.0),
    "symmetric_tolerance": (0.0, 0.03),
    "coast_tau_s": (0.05, 0.15, 0.3),
    "tree_fit_tau_s": (0.05, 0.1, 0.2),
    "found_again_pull": (0.4, 0.6, 1.0),
    "found_again_s": (0.0, 0.2, 0.33),
    "never_tracked_q": (0.01, 0.1, 1.0),
    "maneuver_sigmas": (0.0, 2.0, 3.0),
    "maneuver_gain": (1.5, 2.0, 4.0),
}


def cross_validated(
    loo: list[tuple[str, Recording, int, slice]],
    real: list[tuple[str, Recording]],
    grid: Mapping[str, tuple[float, ...]] | None = None,
) -> list[dict[str, Any]]:
    """Leave one take out over the real files, per tuned setting of ``grid`` (default
    :data:`LOTO_GRID`): were it chosen on the other takes (lowest mean leave-joint-out error),
    what would the held-out take's error be, against the default's; and each value's mean over
    the takes. No default was chosen this way: this says how far that would move them."""
    from ..methods.skelfix import SkelfixParams

    out = []
    for name, values in (LOTO_GRID if grid is None else grid).items():
        per = {}  # value -> take -> error
        for v in values:
            flag = isinstance(getattr(SkelfixParams(), name), bool)
            text = ("true" if v else "false") if flag else f"{v:g}"
            by_take = leave_out(f"skelfix:{name}={text}", loo, real)[2]
            per[v] = {t: float(np.mean(e)) for t, e in by_take.items()}
        takes = sorted(set.intersection(*(set(d) for d in per.values())))
        if len(takes) < 3:
            continue
        default = float(getattr(SkelfixParams(), name))
        chosen, cv = [], []
        for held in takes:
            rest = [t for t in takes if t != held]
            best = min(values, key=lambda v: float(np.mean([per[v][t] for t in rest])))
            chosen.append(best)
            cv.append(per[best][held])
        base = [per[default][t] for t in takes] if default in per else [np.nan] * len(takes)
        out.append({"setting": name, "default": default, "values": list(values),
                    "default_mm": float(np.mean(base)), "cross_validated_mm": float(np.mean(cv)),
                    "chosen": chosen, "takes": takes,
                    "value_mm": [float(np.mean([per[v][t] for t in takes])) for v in values],
                    })  # fmt: skip
    return out


def prior_cross_validated(
    loo: list[tuple[str, Recording, int, slice]],
    real: list[tuple[str, Recording]],
    shipped_loo_mm: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """The ``skelfix`` length prior's shares (:data:`~skelfix.model.anthropometry.KINECT_V2_SHARES`,
    measured on every real take) as if each take's had been measured on the other takes only
    (:func:`~skelfix.synth.calibration.segment_shares`): per held-out take, its leave-joint-out
    error and bone CV (median and worst, %) with that prior, against the shipped prior's; means over
    the takes, and each fold's range of limb shares. ``shipped_loo_mm``: the shipped prior's
    mean leave-joint-out error per take where the caller has it already (else it is run)."""
    from ..methods.skelfix import SkelfixTracker

    if shipped_loo_mm is None:
        by_take = leave_out("skelfix", loo, real)[2]
        shipped_loo_mm = {name: float(np.mean(e)) for name, e in by_take.items()}
    shipped_cv = [bone_cv_pair(out) for out in clean_many([r for _, r in real], "skelfix")]
    folds, per_take = [], {}
    for k, (held, rec) in enumerate(real):
        shares = segment_shares([r for i, (_, r) in enumerate(real) if i != k])
        prior = bone_ratios({seg: med for seg, (med, _, _) in shares.items()})

        def build(topo: Topology, n: int, prior: FloatArray = prior) -> Stage:
            return SkelfixTracker(topo, batch=n, prior=prior)

        mine = [c for c in loo if c[0] == held]
        errs = leave_out("skelfix", mine, real, build)[2].get(held, [])
        med, worst = bone_cv_pair(clean_many([rec], "skelfix", build=build)[0])
        limbs = [shares[s][0] for s in ("upper_arm", "forearm", "thigh", "shin") if s in shares]
        folds.append((min(limbs), max(limbs)))
        per_take[held] = {
            "loo_mm": float(np.mean(errs)) if errs else float("nan"),
            "shipped_loo_mm": shipped_loo_mm.get(held, float("nan")),
            "bone_cv_median_pct": med, "bone_cv_worst_pct": worst,
            "shipped_bone_cv_median_pct": shipped_cv[k][0],
            "shipped_bone_cv_worst_pct": shipped_cv[k][1],
        }  # fmt: skip

    def mean(key: str) -> float:
        return nanmean([row[key] for row in per_take.values()])

    return {
        "shipped": {k: mean("shipped_" + k) for k in ("loo_mm", "bone_cv_median_pct",
                                                      "bone_cv_worst_pct")},
        "cross_validated": {k: mean(k) for k in ("loo_mm", "bone_cv_median_pct",
                                                 "bone_cv_worst_pct")},
        "limb_shares": [min(a for a, _ in folds), max(b for _, b in folds)] if folds else [],
        "per_take": per_take,
    }  # fmt: skip
