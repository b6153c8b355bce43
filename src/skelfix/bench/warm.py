"""A body that comes back: the ``skelfix`` method started cold and from a known person.

Each simulated person is seen in two sessions by the simulated camera: a first take
(``arm-raise``, camera in front), whose lengths make the person's body file (``clean
--save-body``: :func:`~skelfix.pipeline.learn_body`), and second takes of other motions, seen
from a camera of the report's (in front, or near with the legs out of view, ``sim-upper``).
Each second take is cleaned live (``skelfix``, frame by frame as ``serve`` does) three ways:

- **cold**: the population's prior, as a new user gets;
- **warm**: started from the person's own body file;
- **stranger**: started from *another* person's file, which the method must find is not them
  (:meth:`~skelfix.model.person.KnownBody.judge`) and leave.

Printed per way, over the people and takes: the first second's MPJPE (every joint, and the
joints the camera did not track), the whole take's, and the learned-length error (median over
bones, mm) in the first second and after 2 s. No setting was tuned on these takes; the people
are drawn by the simulator (``Proportions.person``), never from the method's prior.

``python -m skelfix.bench.warm [--people N]``
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..methods.skelfix.lengths import DEFAULT_HEIGHT_M
from ..model.metrics import mpjpe_mm
from ..model.person import KnownBody
from ..model.recording import Body, Recording, State
from ..pipeline import BodyFrame, LivePipeline, learn_body
from ..synth.performer import Proportions, perform
from ..synth.simulator import CAMERAS, SimParams, observe
from .cases import FOV, SCENARIOS, UNUSUAL_BODIES, camera_seed
from .leave_out import first_second
from .score import LENGTHS_AFTER_S, length_errors_mm

__all__ = ["main"]

#: each person's first take, whose lengths make their body file (camera in front)
_FIRST = "arm-raise"
#: the second takes: (motion, camera)
_SESSIONS = (("squat", "front"), ("jab", "front"), ("reach-across", "upper"), ("march", "upper"))


@dataclass
class _Take:
    person: int
    name: str
    first: Recording  # the first session's observation
    obs: Recording  # the second session's
    truth: Recording


def _second_camera(which: str) -> tuple[object, SimParams | None]:
    if which == "upper":
        return SCENARIOS["sim-upper"]["near"]
    return CAMERAS[which], SimParams(fov_deg=FOV)


def _people(n: int) -> list[tuple[str, Proportions]]:
    """``n`` people drawn by the simulator, then the bench's unusual bodies (long legs, a
    child, broad, tall), whom the population's prior fits worst."""
    out = [(f"p{p}", Proportions.person(None, seed=9100 + p)) for p in range(n)]
    for b, (name, height, child, factors) in enumerate(UNUSUAL_BODIES):
        base = Proportions.person(height, seed=9300 + b, child=child)
        scale = {k: v * factors.get(k, 1.0) for k, v in base.scale.items()}
        out.append((name, Proportions(base.height_m, scale)))
    return out


def _takes(people: list[tuple[str, Proportions]], seconds: float) -> list[_Take]:
    out = []
    for p, (who, prop) in enumerate(people):
        gt1 = perform(_FIRST, seconds=seconds, seed=p, proportions=prop)
        first, _ = observe(gt1, camera=CAMERAS["front"], seed=camera_seed("warm1", _FIRST, p))
        for b, cam in _SESSIONS:
            gt2 = perform(b, seconds=seconds, seed=p + 50, proportions=prop)
            camera, params = _second_camera(cam)
            obs, truth = observe(gt2, camera=camera, params=params,  # type: ignore[arg-type]
                                 seed=camera_seed("warm2", f"{b}/{cam}", p))  # fmt: skip
            out.append(_Take(p, f"{who}: {_FIRST}->{b}/{cam}", first, obs, truth))
    return out


def _length_err_mm(out: Recording, truth: Recording, frames: npt.NDArray[np.bool_]) -> float:
    """Median over bones of the learned-length error over ``frames`` (mm)."""
    err = length_errors_mm(out, truth, frames=frames)
    err = err[np.isfinite(err)]
    return float(np.median(err)) if err.size else float("nan")


def _scores(out: Recording, take: _Take) -> dict[str, float]:
    o, t = out.bodies[0].positions, take.truth.bodies[0].positions
    untracked = take.obs.bodies[0].states != State.TRACKED
    early = first_second(take.obs)
    late = take.obs.times - take.obs.times[0] >= LENGTHS_AFTER_S
    return {
        "first_mm": mpjpe_mm(o[early], t[early])[0],
        "first_untracked_mm": mpjpe_mm(o[early], t[early], untracked[early])[0],
        "take_mm": mpjpe_mm(o, t)[0],
        "take_untracked_mm": mpjpe_mm(o, t, untracked)[0],
        "length_first_mm": _length_err_mm(out, take.truth, early),
        "length_2s_mm": _length_err_mm(out, take.truth, late),
    }


def _live(obs: Recording, body: KnownBody | None) -> tuple[Recording, bool]:
    """The take's performer cleaned frame by frame as ``serve`` does (the known person, if
    any, judged as the body's bones are measured), and whether the body kept that start."""
    live = LivePipeline("skelfix", obs.topology, body=body)
    b = obs.bodies[0]
    out = np.full_like(b.positions, np.nan)
    for f in np.flatnonzero(b.present):
        got = live.process(float(obs.times[f]), {"p": BodyFrame(b.positions[f], b.states[f])})
        out[f] = got["p"].positions
    stage: Any = live.bodies["p"].stage if "p" in live.bodies else None
    kept = bool(
        body is not None
        and stage is not None
        and np.allclose(stage.prior[0], body.ratios(DEFAULT_HEIGHT_M), equal_nan=True)
    )
    cleaned = Body(b.id, out, b.states, b.present)
    return Recording(obs.times, obs.topology, [cleaned], obs.meta), kept


def run(people: int = 4, seconds: float = 8.0) -> dict[str, dict[str, float]]:
    """Each way's mean scores (``cold``, ``warm``, ``stranger``, each over the drawn people and
    over the unusual bodies: ``warm/unusual``...), how often the judge kept the person's own
    file (``kept_pct``) and left a stranger's (``left_pct``)."""
    who = _people(people)
    takes = _takes(who, seconds)
    files = {}
    for take in takes:  # each person's file from their first take
        if take.person not in files:
            files[take.person] = learn_body(take.first)
    rows: dict[str, list[dict[str, float]]] = {}
    left = kept = 0
    for take in takes:
        group = "drawn" if take.person < people else "unusual"
        own = files[take.person]
        other = files[(take.person + 1) % len(who)]
        warm, kept_own = _live(take.obs, own)
        stranger, kept_other = _live(take.obs, other)
        for way, out in (("cold", _live(take.obs, None)[0]), ("warm", warm),
                         ("stranger", stranger)):  # fmt: skip
            rows.setdefault(f"{way}/{group}", []).append(_scores(out, take))
        left += not kept_other
        kept += kept_own
    res = {k: {m: float(np.nanmean([r[m] for r in v])) for m in v[0]} for k, v in rows.items()}
    res["judge"] = {"kept_pct": 100.0 * kept / len(takes), "left_pct": 100.0 * left / len(takes)}
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m skelfix.bench.warm", description=__doc__)
    ap.add_argument("--people", type=int, default=4, help="people drawn (default 4)")
    ap.add_argument("--seconds", type=float, default=8.0, help="each take's length (default 8)")
    args = ap.parse_args(argv)
    res = run(args.people, args.seconds)
    cols = ("first_mm", "first_untracked_mm", "take_mm", "take_untracked_mm",
            "length_first_mm", "length_2s_mm")  # fmt: skip
    print(
        f"{args.people} people drawn and {len(UNUSUAL_BODIES)} unusual bodies, each a first "
        f"take and {len(_SESSIONS)} second ones; skelfix live; MPJPE and length error, mm"
    )
    print(f"{'start/people':<18}" + "".join(f"{c:>19}" for c in cols))
    for way in sorted(k for k in res if k != "judge"):
        print(f"{way:<18}" + "".join(f"{res[way][c]:>19.1f}" for c in cols))
    print(
        f"the judge kept the person's own file in {res['judge']['kept_pct']:.0f} % of takes "
        f"and left a stranger's in {res['judge']['left_pct']:.0f} %"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
