"""``skelfix bench``: every method through the same harness, on the same inputs.

Writes ``report.md`` (a table per data set, method × metric, the best value in bold),
``report.json`` (the same numbers, with ``schema_version``) and PNG plots into ``--out``.
Everything in the report is seeded and reproduces exactly on a rerun; the live cost, which
depends on the machine, is printed on the console and stored in ``report.json`` under
``machine`` only.

The parts: :mod:`~skelfix.bench.score` (the harness and the metrics per take),
:mod:`~skelfix.bench.leave_out`, :mod:`~skelfix.bench.crossval`, :mod:`~skelfix.bench.targets`
and :mod:`~skelfix.bench.report` (the text and the plots).
"""

from __future__ import annotations

import importlib.util
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..methods import parse_method
from ..synth.calibration import calibration_table
from .cases import real_recordings, sim_cases
from .crossval import cross_validated, prior_cross_validated
from .leave_out import loo_copies
from .report import dataset_json, json_ready, markdown, target_json, write_plots
from .score import (
    ABLATIONS,
    DEFAULT_METHODS,
    Progress,
    evaluate,
    live_cost_us,
)
from .targets import per_motion, target_rows

__all__ = ["SCHEMA_VERSION", "run_bench"]


SCHEMA_VERSION = 1


def run_bench(
    out_dir: Path,
    *,
    data_dir: Path | None,
    methods: Sequence[str] = DEFAULT_METHODS,
    quick: bool = False,
    echo: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run the benchmark, write the report files into ``out_dir`` and return the JSON dict."""
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = data_dir if data_dir and data_dir.is_dir() else None
    cases = sim_cases(data, quick=quick, quiet=True)
    real = real_recordings(data)
    echo(
        f"bench: {len(cases)} simulated takes, {len(real)} real recordings, "
        f"{len(methods)} methods{' (quick)' if quick else ''}"
    )
    ablate = [a for a in ABLATIONS.values() if a not in methods] if "skelfix" in methods else []
    progress = Progress(len(methods) + len(ablate), "methods")
    tables, _ = evaluate([*methods, *ablate], cases, real, progress)
    sims = [(c.name, c.observation) for c in cases if c.name.endswith("/s0")]
    calibration = calibration_table(real, sims) if sims else "(no simulated takes)"
    settings = {
        "quick": quick,
        "seeds": "0" if quick else "0, 1, 2",
        "data": "shared recordings" if data else "none (built-in motions only)",
    }
    cv = cross_validated(loo_copies(real), real) if real and "skelfix" in methods else []
    # The shipped prior's own runs are the table's: not run again.
    shipped = {take: row["skelfix"] for t in tables for take, row in t.per_take.items()
               if "skelfix" in row}  # fmt: skip
    prior_cv = (
        prior_cross_validated(loo_copies(real), real, shipped)
        if real and "skelfix" in methods
        else None
    )
    targets = target_rows(tables)
    (out_dir / "report.md").write_text(
        markdown(tables, calibration, settings, methods, targets, cv, prior_cv)
    )
    write_plots(out_dir, tables, cases, real, methods)
    sample = cases[0].observation.bodies[0]
    cost = {m: round(live_cost_us(m, sample), 1) for m in methods if not parse_method(m)[0].offline}
    by_motion = {t.name: per_motion(t) for t in tables}
    report = {
        "schema_version": SCHEMA_VERSION,
        "generated_by": "skelfix bench",
        "settings": settings,
        "datasets": {t.name: dataset_json(t, by_motion[t.name]) for t in tables},
        "targets": [target_json(row) for row in targets],
        "cross_validated_real": cv,
        "prior_cross_validated_real": prior_cv,
        "machine": {
            "live_cost_us_per_body_frame": cost,
            "note": "measured on the machine that ran the bench; varies run to run",
        },
    }
    (out_dir / "report.json").write_text(json.dumps(json_ready(report), indent=2,
                                                    allow_nan=False) + "\n")  # fmt: skip
    echo(
        "live cost, µs per body-frame (this machine): "
        + ", ".join(f"{m} {c}" for m, c in cost.items())
    )
    plots = "plots" if importlib.util.find_spec("matplotlib") else "no plots (no matplotlib)"
    echo(f"wrote {out_dir}/report.md, report.json and {plots} in {time.perf_counter() - t0:.0f} s")
    return report
