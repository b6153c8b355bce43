"""Clean-up methods, selectable by name wherever a method is chosen.

A method spec is ``NAME`` or ``NAME:ARGS`` where ``ARGS`` is a preset name or comma-separated
``key=value`` settings, e.g. ``kinect-holt:very-smooth``, ``one-euro:beta=10,mincutoff=0.5``,
``paper:accel_psd=3``. :func:`make_method` builds a :class:`~skelfix.methods.base.Stage` for a
batch of bodies; :data:`METHODS` describes every method, its parameters and what it can do
(``skelfix methods``). Every other part of skelfix (the pipeline, the server, the bench) asks
this registry, never a method's module.

Layout: ``skelfix/`` (the default method: params, kernel, stage, offline), ``paper/`` (correction,
kalman), ``baselines/`` (holt, one_euro, lerp, raw); :mod:`.cv` is the one constant-velocity
Kalman filter they share and :mod:`._jit` compiles every kernel.

=====================  ==============================================================
``skelfix``            the default: a bone-constrained Kalman tracker (live)
``skelfix-offline``    skelfix forwards and backwards (recordings only)
``raw``                the input unchanged
``kinect-holt``        Kinect SDK Holt double-exponential filter; presets ``default``,
                       ``some-latency``, ``very-smooth``, ``v2-port``
``one-euro``           One Euro filter, MediaPipe world-landmark settings by default
``lerp``               Amethyst / KinectToVR LERP, α = 0.31
``paper``              stage 1 (bone-length correction) then stage 2 (Kalman)
``paper-correction``   stage 1 only
``paper-kalman``       stage 2 only, on the raw input
=====================  ==============================================================
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import MethodError
from ..model.jit import COMPILED
from ..model.person import KnownBody
from ..model.recording import Recording
from ..model.skeleton import Topology
from .base import Stage
from .baselines import (
    HOLT_PRESETS,
    HoltFilter,
    HoltParams,
    LerpFilter,
    LerpParams,
    OneEuroFilter,
    OneEuroParams,
    RawMethod,
)
from .paper import BoneCorrection, CorrectionParams, KalmanParams, KalmanStage, PaperMethod
from .skelfix import SkelfixParams, SkelfixTracker, smooth_many

__all__ = [
    "COMPILED",
    "METHODS",
    "MethodSpec",
    "Stage",
    "live_method_names",
    "make_method",
    "named_live_methods",
    "parse_method",
]


#: a whole-recording method: (recordings, topology, settings, spec, a known person or None) ->
#: the cleaned recordings
Smoother = Callable[
    [Sequence[Recording], Topology, dict[str, Any], str, KnownBody | None], list[Recording]
]


@dataclass(frozen=True)
class MethodSpec:
    """A method's name, one-line description, parameter dataclasses, presets and capabilities."""

    name: str
    summary: str
    params: tuple[type[Any], ...]
    build: Callable[[Topology, dict[str, Any], int], Stage]
    presets: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    #: a whole-recording method's smoother (non-causal; ``skelfix clean`` and the bench only,
    #: never live): :data:`Smoother`
    smooth: Smoother | None = None
    #: whether its output can be sampled between camera frames (render-time interpolation)
    predicts: bool = False

    @property
    def offline(self) -> bool:
        """Whether it smooths whole recordings (:attr:`smooth`) instead of running live."""
        return self.smooth is not None

    @property
    def live(self) -> bool:
        """Whether it can run frame by frame (``serve``, ``stream``, :class:`LivePipeline`)."""
        return not self.offline


def _split(cls: type[Any], kw: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    names = {f.name for f in dataclasses.fields(cls)}
    mine = {k: v for k, v in kw.items() if k in names}
    return cls(**mine), {k: v for k, v in kw.items() if k not in names}


def _paper(topology: Topology, kw: dict[str, Any], batch: int) -> Stage:
    corr, rest = _split(CorrectionParams, kw)
    kal, rest = _split(KalmanParams, rest)
    return PaperMethod(topology, corr, kal, batch)


def _offline_only(topology: Topology, kw: dict[str, Any], batch: int) -> Stage:
    raise MethodError(
        "method skelfix-offline smooths whole recordings (skelfix clean, skelfix bench); "
        "it cannot run live: use skelfix"
    )


METHODS: dict[str, MethodSpec] = {
    m.name: m
    for m in (
        MethodSpec(
            "skelfix",
            "bone-constrained Kalman tracker with swap repair (the default)",
            (SkelfixParams,),
            lambda t, kw, b: SkelfixTracker(t, SkelfixParams(**kw), b),
            predicts=True,
        ),
        MethodSpec(
            "skelfix-offline",
            "skelfix forwards and backwards, one length per bone (recordings only)",
            (SkelfixParams,),
            _offline_only,
            smooth=smooth_many,
        ),
        MethodSpec("raw", "the input unchanged", (), lambda t, kw, b: RawMethod(t.n_joints, b)),
        MethodSpec(
            "kinect-holt",
            "Kinect SDK Holt double-exponential joint filter",
            (HoltParams,),
            lambda t, kw, b: HoltFilter(t.n_joints, HoltParams(**kw), b),
            {k: dataclasses.asdict(v) for k, v in HOLT_PRESETS.items()},
        ),
        MethodSpec(
            "one-euro",
            "One Euro filter (MediaPipe world-landmark settings)",
            (OneEuroParams,),
            lambda t, kw, b: OneEuroFilter(t.n_joints, OneEuroParams(**kw), b),
        ),
        MethodSpec(
            "lerp",
            "Amethyst / KinectToVR LERP smoothing",
            (LerpParams,),
            lambda t, kw, b: LerpFilter(t.n_joints, LerpParams(**kw), b),
        ),
        MethodSpec(
            "paper",
            "the paper: bone-length correction, then a Kalman filter",
            (CorrectionParams, KalmanParams),
            _paper,
            predicts=True,
        ),
        MethodSpec(
            "paper-correction",
            "the paper's stage 1 only: bone-length correction",
            (CorrectionParams,),
            lambda t, kw, b: BoneCorrection(t, CorrectionParams(**kw), b),
        ),
        MethodSpec(
            "paper-kalman",
            "the paper's stage 2 only: a Kalman filter on the raw joints",
            (KalmanParams,),
            lambda t, kw, b: KalmanStage(t.n_joints, KalmanParams(**kw), b),
            predicts=True,
        ),
    )
}


def named_live_methods() -> list[str]:
    """Every live method by name and each of its presets (``NAME:PRESET``): what a viewer may
    switch to without settings of its own."""
    return [n for m in METHODS.values() if m.live
            for n in (m.name, *(f"{m.name}:{p}" for p in m.presets))]  # fmt: skip


def live_method_names() -> list[str]:
    """The methods that can run live, in the registry's order (the viewer's method switch)."""
    return [m.name for m in METHODS.values() if m.live]


def _value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def parse_method(spec: str) -> tuple[MethodSpec, dict[str, Any]]:
    """``NAME[:PRESET|key=value,...]`` → the method and its settings; :class:`MethodError` if
    the name, a preset or a setting is unknown."""
    name, _, args = spec.partition(":")
    m = METHODS.get(name.strip())
    if m is None:
        raise MethodError(f"unknown method {name!r}; known: {', '.join(METHODS)}")
    kw: dict[str, Any] = {}
    if m.presets:
        kw.update(m.presets.get("default", {}))
    given: set[str] = set()
    parts = [a.strip() for a in args.split(",")] if args.strip() else []
    if "" in parts:
        raise MethodError(f"method {name}: an empty setting in {spec!r} (settings are "
                          "key=value or a preset, separated by single commas)")  # fmt: skip
    for part in parts:
        if "=" in part:
            key, _, val = part.partition("=")
            key = key.strip()
            if not key:
                raise MethodError(f"method {name}: a value without a setting's name: {part!r}")
            if key in given:
                raise MethodError(f"method {name}: {key} is given twice in {spec!r}")
            given.add(key)
            kw[key] = _value(val.strip())
        elif part in m.presets:
            kw.update(m.presets[part])
        else:
            known = ", ".join(m.presets) or "none"
            raise MethodError(f"method {name}: unknown preset {part!r} (presets: {known})")
    fields = {f.name: f for cls in m.params for f in dataclasses.fields(cls) if f.init}
    unknown = set(kw) - set(fields)
    if unknown:
        raise MethodError(
            f"method {name}: unknown setting(s) {', '.join(sorted(unknown))}; "
            f"settings: {', '.join(sorted(fields)) or 'none'}"
        )
    return m, {k: _typed(m.name, fields[k], v) for k, v in kw.items()}


def _typed(method: str, field: dataclasses.Field[Any], value: Any) -> Any:
    """``value`` as the setting's type (that of its default), or a :class:`MethodError` that
    says what the setting takes."""
    default = field.default
    where = f"method {method}: {field.name}"
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise MethodError(f"{where} takes true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise MethodError(f"{where} takes a whole number, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise MethodError(f"{where} takes a number, got {value!r}")
        return float(value)
    if isinstance(default, str):
        return str(value)
    raise MethodError(f"{where} cannot be set from a spec (it is a {type(default).__name__})")


def make_method(spec: str, topology: Topology, batch: int = 1) -> Stage:
    """A ready method for ``batch`` bodies of ``topology`` from a spec string."""
    m, kw = parse_method(spec)
    try:
        return m.build(topology, kw, batch)
    except (TypeError, MethodError) as e:
        text = str(e)
        raise MethodError(
            text if text.startswith("method ") else f"method {m.name}: {text}",
            parameter=getattr(e, "parameter", None),
        ) from None
