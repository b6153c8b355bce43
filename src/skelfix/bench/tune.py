"""How a ``skelfix`` setting does on the tuning takes: ``python -m skelfix.bench.tune``.

``python -m skelfix.bench.tune SETTING VALUE [VALUE ...]`` runs ``skelfix:SETTING=VALUE`` for
each value (and the default) on :func:`~skelfix.bench.cases.tuning_cases` — motions, seeds and
people the report never uses — and prints, per value, the tuning takes' figures by group (MPJPE,
error on the joints the camera did not track, on those it did, median and worst bone CV) and
the real files' leave-joint-out protocol replayed on the tuning takes: a tracked limb joint
hidden for 0.3-2 s, four runs per take, scored against the truth. A setting's default is
chosen on these figures; the report then measures it on data it was never chosen on.

``--real DIR`` (the shared data folder) then checks the values against outside data: the real
Kinect v2 files' leave-joint-out (against the camera's own measurement, as the report scores
it) per value, and which value each take would get were it chosen on the other takes (the
report's cross-validation, over these values). A value the tuning takes favour may not carry
over: their motions are not the report's, and the simulator is a model of the camera.

``--record FILE`` (``docs/tuning.md``) appends the run — its command, date and every line
printed — to the settings' tuning record, written whole or not at all.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..formats import write_atomically
from ..methods.skelfix import SkelfixParams
from ..model.recording import Recording
from ..pipeline import clean_many
from .cases import SimCase, real_recordings, tuning_cases
from .crossval import cross_validated
from .leave_out import hidden_joint_errors, hide_runs, loo_copies
from .score import nanmean, sim_metrics

__all__ = ["leave_joint_out_mm", "main"]


def leave_joint_out_mm(method: str, cases: Sequence[SimCase], runs_per_take: int = 4) -> float:
    """Mean error (mm) against the truth of a tracked limb joint hidden for 0.3-2 s, over
    ``runs_per_take`` seeded hidden runs per take (the same runs for every method)."""
    rng = np.random.default_rng(5)
    runs = [(h, j, seg, c.truth.bodies[0].positions[seg, j]) for c in cases
            for h, j, seg in hide_runs(c.observation, rng, runs_per_take)]  # fmt: skip
    return nanmean([err for err, _ in hidden_joint_errors(method, runs)])


def _spec(setting: str, value: str) -> str:
    return f"skelfix:{setting}={value}"


def _number(value: str) -> float:
    """A value as the cross-validation's grid takes it (``true``/``false``: 1/0)."""
    flags = {"true": 1.0, "false": 0.0}
    return flags[value.lower()] if value.lower() in flags else float(value)


#: the record's first lines, when ``--record`` makes it
RECORD_HEADER = """# How the `skelfix` settings were chosen

Written by `python -m skelfix.bench.tune SETTING VALUE ... --record docs/tuning.md`: each run
appends its command, date and figures. Each setting's meaning, unit, range and reason are in
`skelfix.methods.skelfix.params` (one line each); this is the evidence behind them.
"""


def _say(lines: list[str], text: str) -> None:
    print(text, flush=True)
    lines.append(text)


def record(path: Path, argv: list[str], lines: list[str]) -> None:
    """Append one run to the tuning record at ``path`` (made with :data:`RECORD_HEADER` when
    absent), atomically: the file is whole before and after, never half written."""
    old = path.read_text(encoding="utf-8") if path.exists() else RECORD_HEADER
    day = datetime.date.today().isoformat()
    entry = [f"## `{' '.join(argv)}` ({day})", "", "```", *lines, "```", ""]
    write_atomically(path, (old.rstrip("\n") + "\n\n" + "\n".join(entry)).encode())


def _real_check(
    setting: str, values: list[str], real: list[tuple[str, Recording]], lines: list[str]
) -> None:
    """Each value's leave-joint-out on the ``real`` files, and the cross-validation."""
    grid = {setting: tuple(_number(v) for v in values)}
    (r,) = cross_validated(loo_copies(real), real, grid)
    for v, mm in zip(values, r["value_mm"], strict=True):
        _say(lines, f"{v:>10} {'real leave-out':<18}{mm:8.2f}  (mm against the camera, "
                    f"{len(r['takes'])} real takes)")  # fmt: skip
    chosen = ", ".join(f"{c:g}" for c in r["chosen"])
    _say(
        lines,
        f"real files, each take's value chosen on the others: {chosen}; cross-validated "
        f"{r['cross_validated_mm']:.2f} mm against the default's {r['default_mm']:.2f}",
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.tune", description=__doc__)
    ap.add_argument("setting", help="a SkelfixParams field, e.g. ik_hold_m")
    ap.add_argument("values", nargs="+", help="values to try (the default is added)")
    ap.add_argument("--seconds", type=float, default=20.0, help="length of each tuning take")
    ap.add_argument(
        "--real",
        type=Path,
        metavar="DIR",
        help="the shared data folder: check the values on its real Kinect v2 files",
    )
    ap.add_argument("--record", type=Path, metavar="FILE",
                    help="append this run to the tuning record (docs/tuning.md)")  # fmt: skip
    args = ap.parse_args(argv)
    if args.record is not None and not args.record.parent.is_dir():
        ap.error(f"--record: no folder {args.record.parent}")
    lines: list[str] = []
    real = real_recordings(args.real) if args.real is not None else []
    if args.real is not None and not real:
        ap.error(f"no real Kinect v2 files under {args.real} (the shared data folder)")
    fields = {f.name for f in dataclasses.fields(SkelfixParams)}
    if args.setting not in fields:
        ap.error(f"unknown setting {args.setting!r}; one of: {', '.join(sorted(fields))}")
    default = getattr(SkelfixParams(), args.setting)
    shown = str(default).lower() if isinstance(default, bool) else f"{default:g}"
    values = list(dict.fromkeys([shown, *args.values]))
    scenes = tuning_cases(args.seconds, scenarios=True)
    plain = [c for c in scenes if c.dataset == "tuning"]
    groups = sorted({c.dataset for c in scenes})
    _say(lines, f"{len(scenes)} tuning takes ({len(plain)} in the plain group); default {shown}")
    _say(lines, f"{'value':>10} {'group':<18}{'MPJPE':>8}{'untracked':>11}{'tracked':>9}"
                f"{'CV med %':>10}{'CV worst %':>12}{'jitter':>8}{'lag ms':>8}")  # fmt: skip
    for v in values:
        outs = clean_many([c.observation for c in scenes], _spec(args.setting, v))
        rows: dict[str, list[dict[str, float]]] = {}
        for case, out in zip(scenes, outs, strict=True):
            rows.setdefault(case.dataset, []).append(sim_metrics(out, case))
        for g in groups:
            m = {k: nanmean([r[k] for r in rows[g]]) for k in rows[g][0]}
            _say(lines, f"{v:>10} {g:<18}{m['mpjpe_mm']:8.2f}{m['mpjpe_untracked_mm']:11.2f}"
                        f"{m['mpjpe_tracked_mm']:9.2f}{m['bone_cv_median_pct']:10.2f}"
                        f"{m['bone_cv_worst_pct']:12.2f}{m['jitter_mm']:8.2f}"
                        f"{m['lag_ms']:8.2f}")  # fmt: skip
        loo = leave_joint_out_mm(_spec(args.setting, v), plain)
        _say(lines, f"{v:>10} {'leave-joint-out':<18}{loo:8.2f}  (mm against the truth)")
    if real:
        _real_check(args.setting, values, real, lines)
    if args.record is not None:
        record(args.record, ["python -m skelfix.bench.tune", *(argv or sys.argv[1:])], lines)
        print(f"appended to {args.record}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
