"""Clean-up methods, selectable by name wherever a method is chosen.

A method spec is ``NAME`` or ``NAME:ARGS`` where ``ARGS`` is a preset name or comma-separated
``key=value`` settings, e.g. ``kinect-holt:very-smooth``, ``one-euro:beta=10,mincutoff=0.5``,
``paper:accel_psd=3``. :func:`make_method` builds a :class:`~skelfix.stage.Stage` for a batch of
bodies; :data:`METHODS` describes every method and its parameters (``skelfix methods``).

=====================  ==============================================================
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
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ._kernels import OUTSIDE_CODES, paper_kernel
from .correction import BoneCorrection, CorrectionParams
from .filtering import (
    HOLT_PRESETS,
    HoltFilter,
    HoltParams,
    KalmanParams,
    KalmanStage,
    LerpFilter,
    LerpParams,
    OneEuroFilter,
    OneEuroParams,
)
from .recording import Provenance
from .skeleton import Topology
from .stage import Backend, FloatArray, Stage, finite_points
from .tracker import SkelfixParams, SkelfixTracker

__all__ = ["METHODS", "MethodSpec", "PaperMethod", "RawMethod", "make_method", "parse_method"]

_PROVENANCE_PREDICTED = int(Provenance.PREDICTED)
_PROVENANCE_UNTRACKED = int(Provenance.UNTRACKED)


class RawMethod(Stage):
    """The input, unchanged (provenance left empty: nothing was done)."""

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        self.last_out = positions.copy()
        return self.last_out, np.zeros(states.shape, dtype=np.uint8)


class PaperMethod(Stage):
    """Stage 1 then stage 2; stage 2's measurement noise comes from stage 1's provenance."""

    predicts = True

    def __init__(
        self,
        topology: Topology,
        correction: CorrectionParams | None = None,
        kalman: KalmanParams | None = None,
        batch: int = 1,
        backend: Backend = "auto",
    ) -> None:
        self.correction = BoneCorrection(topology, correction, batch, backend)
        self.kalman = KalmanStage(topology.n_joints, kalman, batch, backend)
        super().__init__(topology.n_joints, batch)

    def reset(self) -> None:
        if hasattr(self, "kalman"):
            self.correction.reset()
            self.kalman.reset()
        self.last_out = np.full((self.batch, self.n_joints, 3), np.nan)

    def reset_rows(self, rows: npt.NDArray[np.bool_]) -> None:
        self.correction.reset_rows(rows)
        self.kalman.reset_rows(rows)

    def snapshot(self) -> dict[str, Any]:
        return {"c": self.correction.snapshot(), "k": self.kalman.snapshot()}

    def restore(self, snap: dict[str, Any], rows: npt.NDArray[np.bool_]) -> None:
        self.correction.restore(snap["c"], rows)
        self.kalman.restore(snap["k"], rows)

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        if self.correction.compiled and self.kalman.compiled:
            return self._step_compiled(t, positions, states)
        corrected, prov = self.correction.step(t, positions, states)
        noise = self.kalman.params.noise
        sigma = np.where(self.correction.on_estimate, noise.estimated, noise.by_provenance(prov))
        out, measured = self.kalman.update(t, corrected, sigma)
        prov = np.where(measured, prov, _PROVENANCE_PREDICTED).astype(np.uint8)
        prov[~finite_points(out)] = _PROVENANCE_UNTRACKED
        self.last_out = out
        return out, prov

    def _step_compiled(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        c, k = self.correction, self.kalman
        prm, kp = c.params, k.params
        corrected = np.empty_like(positions)
        prov = np.empty(states.shape, dtype=np.uint8)
        on_est = np.empty(states.shape, dtype=bool)
        out = np.empty_like(positions)
        paper_kernel(
            np.ascontiguousarray(t, dtype=np.float64),
            np.ascontiguousarray(positions),
            np.ascontiguousarray(states),
            c.order,
            c.safe_parents,
            c.limb,
            c.length_sum,
            c.length_count,
            c.last_dir,
            c.last_root,
            prm.band,
            prm.feed == "tracked",
            prm.warmup,
            prm.anchor == "raw",
            OUTSIDE_CODES[prm.outside],
            prm.reestimate_inferred,
            kp.noise.prov_table,
            kp.noise.estimated,
            k.x,
            k.v,
            k.p00,
            k.p01,
            k.p11,
            k.t_last,
            k.t_meas,
            k.alive,
            kp.accel_psd,
            kp.max_coast_s,
            kp.init_speed_m_s**2,
            corrected,
            prov,
            on_est,
            out,
        )
        c.last_out, c.on_estimate = corrected, on_est
        k.last_out = self.last_out = out
        return out, prov

    def sample(self, t: FloatArray) -> FloatArray:
        return self.kalman.sample(t)


@dataclass(frozen=True)
class MethodSpec:
    """A method's name, one-line description, parameter dataclasses and presets."""

    name: str
    summary: str
    params: tuple[type[Any], ...]
    build: Callable[[Topology, dict[str, Any], int], Stage]
    presets: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    #: a whole-recording method (non-causal): ``skelfix clean`` and the bench only, never live
    offline: bool = False


def _split(cls: type[Any], kw: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    names = {f.name for f in dataclasses.fields(cls)}
    mine = {k: v for k, v in kw.items() if k in names}
    return cls(**mine), {k: v for k, v in kw.items() if k not in names}


def _paper(topology: Topology, kw: dict[str, Any], batch: int) -> Stage:
    corr, rest = _split(CorrectionParams, kw)
    kal, rest = _split(KalmanParams, rest)
    return PaperMethod(topology, corr, kal, batch)


def _correction(topology: Topology, kw: dict[str, Any], batch: int) -> Stage:
    return BoneCorrection(topology, CorrectionParams(**kw), batch)


def _offline_only(topology: Topology, kw: dict[str, Any], batch: int) -> Stage:
    raise ValueError(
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
        ),
        MethodSpec(
            "skelfix-offline",
            "skelfix forwards and backwards, one length per bone (recordings only)",
            (SkelfixParams,),
            _offline_only,
            offline=True,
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
        ),
        MethodSpec(
            "paper-correction",
            "the paper's stage 1 only: bone-length correction",
            (CorrectionParams,),
            _correction,
        ),
        MethodSpec(
            "paper-kalman",
            "the paper's stage 2 only: a Kalman filter on the raw joints",
            (KalmanParams,),
            lambda t, kw, b: KalmanStage(t.n_joints, KalmanParams(**kw), b),
        ),
    )
}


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
    """``NAME[:PRESET|key=value,...]`` → the method and its settings; ``ValueError`` if unknown."""
    name, _, args = spec.partition(":")
    m = METHODS.get(name.strip())
    if m is None:
        raise ValueError(f"unknown method {name!r}; known: {', '.join(METHODS)}")
    kw: dict[str, Any] = {}
    if m.presets:
        kw.update(m.presets.get("default", {}))
    for part in filter(None, (a.strip() for a in args.split(","))):
        if "=" in part:
            key, _, val = part.partition("=")
            kw[key.strip()] = _value(val.strip())
        elif part in m.presets:
            kw.update(m.presets[part])
        else:
            known = ", ".join(m.presets) or "none"
            raise ValueError(f"method {name}: unknown preset {part!r} (presets: {known})")
    allowed = {f.name for cls in m.params for f in dataclasses.fields(cls)}
    unknown = set(kw) - allowed
    if unknown:
        raise ValueError(
            f"method {name}: unknown setting(s) {', '.join(sorted(unknown))}; "
            f"settings: {', '.join(sorted(allowed)) or 'none'}"
        )
    return m, kw


def make_method(spec: str, topology: Topology, batch: int = 1) -> Stage:
    """A ready method for ``batch`` bodies of ``topology`` from a spec string."""
    m, kw = parse_method(spec)
    try:
        return m.build(topology, kw, batch)
    except TypeError as e:
        raise ValueError(f"method {m.name}: {e}") from None
