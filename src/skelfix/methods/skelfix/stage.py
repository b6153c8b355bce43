"""The ``skelfix`` method as a :class:`~skelfix.methods.base.Stage`: the topology's tables,
the state arrays, and :func:`~skelfix.methods.skelfix.kernel.tracker_kernel` once per frame."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from ...errors import MethodError
from ...model.anthropometry import kinect_v2_bone_ratios
from ...model.jit import INDEX
from ...model.person import KnownBody
from ...model.skeleton import KINECT_V2, Topology
from ..base import BONE_CV, FloatArray, Stage
from .kernel import (
    body_lengths,
    sample_kernel,
    traced_frames,
    tracker_frames,
    tracker_kernel,
    trees,
)
from .lengths import DEFAULT_HEIGHT_M
from .limits import LIMIT_JOINTS
from .params import SkelfixParams, pack

__all__ = ["SkelfixTracker"]


def _swap_groups(topology: Topology) -> list[npt.NDArray[np.intp]]:
    """Mirror pairs grouped by limb: ``(n_pairs, 2)`` (left, right) index arrays per group, the
    limb's head first (shoulders, hips: the line the kernel reads the group's facing from)."""
    mirror = topology.mirror()
    paired = {j for j in range(topology.n_joints) if mirror[j] != j}
    groups: dict[int, list[tuple[int, int]]] = {}
    for left, right in topology.mirror_pairs:
        a, b = topology.index(left), topology.index(right)
        head = a
        while topology.parents[head] >= 0 and topology.parents[head] in paired:
            head = topology.parents[head]
        groups.setdefault(head, []).append((a, b))
    return [np.asarray(sorted(g, key=lambda p: p[0] != h), dtype=np.intp)
            for h, g in groups.items()]  # fmt: skip


def _subtree_sizes(topology: Topology) -> npt.NDArray[np.intp]:
    """``(J,)`` how many joints each joint carries, itself included."""
    size = np.ones(topology.n_joints, dtype=np.intp)
    for j in reversed(topology.order()):
        if topology.parents[j] >= 0:
            size[topology.parents[j]] += size[j]
    return size


def _ik_children(topology: Topology) -> npt.NDArray[np.intp]:
    """``(J, C)`` children of each joint for IK, the one with most descendants first; -1 pads."""
    size = _subtree_sizes(topology)
    kids = [sorted(topology.children(j), key=lambda c: -size[c]) for j in range(topology.n_joints)]
    width = max(1, *(len(k) for k in kids))
    out = np.full((topology.n_joints, width), -1, dtype=np.intp)
    for j, k in enumerate(kids):
        out[j, : len(k)] = k
    return out


#: bones whose samples set a body's height for the prior (often tracked, little occluded)
_TRUNK = ("SpineMid", "SpineShoulder", "Neck", "Head", "ShoulderLeft", "ShoulderRight",
          "HipLeft", "HipRight")  # fmt: skip


#: the joints whose step says where the feet point: foot, ankle, foot, ankle
_FEET = ("FootLeft", "AnkleLeft", "FootRight", "AnkleRight")


def _prior(topology: Topology) -> tuple[FloatArray, npt.NDArray[np.uintp]]:
    """The population prior (each bone over body height) and the trunk bones, for Kinect v2;
    none (NaN, empty) for other topologies."""
    if topology is not KINECT_V2:
        return np.full(topology.n_joints, np.nan), np.zeros(0, dtype=INDEX)
    return kinect_v2_bone_ratios(), np.asarray([topology.index(n) for n in _TRUNK], dtype=INDEX)


def _fit_turns(topology: Topology) -> npt.NDArray[np.bool_]:
    """``(J,)`` the bones the tree fit turns: all but the root and the trunk's axis — the bones
    that carry more than half the body (Kinect v2: SpineMid, SpineShoulder), which turned to fit
    the arms and head above them would lean the trunk with every reach (and the floor fit and
    an avatar's posture read the trunk)."""
    parents = topology.parent_array()
    return np.asarray((parents >= 0) & (2 * _subtree_sizes(topology) <= topology.n_joints))


class SkelfixTracker(Stage):
    """The ``skelfix`` method for ``batch`` bodies of ``topology`` (rules: the package doc)."""

    STATE = (
        "b", "v", "cov", "alive", "t_last", "t_root", "t_seen", "t_found", "len_sum", "len_n",
        "t_learn", "r_var", "innov", "swap_run", "pole", "ik_res", "fit_res", "fit_w",
    )  # fmt: skip
    predicts = True
    has_frames = True
    b: FloatArray
    v: FloatArray
    cov: FloatArray
    alive: npt.NDArray[np.bool_]
    t_last: FloatArray
    t_root: FloatArray
    t_seen: FloatArray
    t_found: FloatArray
    len_sum: FloatArray
    len_n: FloatArray
    t_learn: FloatArray
    r_var: FloatArray
    innov: FloatArray
    pole: FloatArray
    ik_res: FloatArray
    fit_res: FloatArray
    fit_w: FloatArray
    swap_run: FloatArray

    def __init__(
        self,
        topology: Topology,
        params: SkelfixParams | None = None,
        batch: int = 1,
        prior: FloatArray | None = None,
    ) -> None:
        """``prior``: ``(J,)`` each bone's length over body height, the population prior
        (NaN: none for that bone; default: people as a Kinect v2 measures them,
        :func:`skelfix.model.anthropometry.kinect_v2_bone_ratios`, on Kinect v2 only)."""
        if not topology.has_bones:
            raise MethodError(
                f"method skelfix needs a skeleton with bones; {topology.name} has none (a "
                "marker set: the paper-kalman or one-euro method filters each point on its own)",
                parameter="method",
            )
        roots = [topology.joints[j] for j in topology.roots]
        if len(roots) > 1:  # the kernel places one tree from its root: the rest would be NaN
            named = ", ".join(roots[:4]) + (", ..." if len(roots) > 4 else "")
            raise MethodError(
                f"method skelfix needs one tree; {topology.name} has {len(roots)} joints without "
                f"a parent ({named}): the paper or paper-kalman method takes it",
                parameter="method",
            )
        self.topology = topology
        self.params = params or SkelfixParams()
        # Index tables unsigned (:data:`~skelfix.model.jit.INDEX`); the root is its own parent.
        self.parents = topology.own_parents().astype(INDEX)
        self.mirror = np.asarray(topology.mirror(), dtype=INDEX)
        self.groups = _swap_groups(topology) if self.params.swap_repair else []
        self.children_of_root = np.asarray(topology.children(topology.root), dtype=INDEX)
        self.ik_child = _ik_children(topology)
        self.fixed: FloatArray | None = None
        pairs = [(int(a), int(c), g) for g, grp in enumerate(self.groups) for a, c in grp]
        left, right, group = np.asarray(pairs, dtype=INDEX).reshape(-1, 3).T
        self._pairs = (left.copy(), right.copy(), group.copy())  # contiguous, for the kernel
        self._no_fixed = np.empty((batch, topology.n_joints))
        self._prm = pack(self.params)
        j = topology.n_joints  # the kernel's scratch, made once
        self._scratch = (np.empty((3, j, 3)), np.empty(j, dtype=np.int8), np.empty(j),
                         np.zeros((5, j), dtype=bool), np.empty((4, len(self.groups))),
                         np.empty((j, 5)))  # fmt: skip
        # :meth:`sample`'s scratch (lengths, two (J, 3) and the fit's sums), made once too
        self._sample_scratch = (np.empty(j), np.empty((j, 3)), np.empty((j, 3)), np.empty((j, 5)))
        self.order = np.asarray(topology.order(), dtype=INDEX)
        population, self.trunk = _prior(topology)
        names = _FEET if topology is KINECT_V2 else ()
        self.feet = np.asarray([topology.index(n) for n in names], dtype=INDEX)
        if prior is not None:
            if (
                topology is not KINECT_V2
                or np.shape(prior)[-1:] != (topology.n_joints,)
                or (np.ndim(prior) == 2 and np.shape(prior)[0] != batch)
                or np.ndim(prior) > 2
            ):
                raise MethodError(
                    f"method skelfix: a length prior is {KINECT_V2.n_joints} Kinect v2 bones' "
                    f"shares of a height (per body or for all); got shape {np.shape(prior)} for "
                    f"{topology.name} and {batch} bodies"
                )
            population = np.asarray(prior, dtype=np.float64)
        #: ``(B, J)`` each body's length prior, each bone over body height (NaN: none): the
        #: population's, or a known person's (:meth:`know`)
        self.prior = np.array(np.broadcast_to(population, (batch, topology.n_joints)))
        self._population = self.prior.copy()
        #: ``(B,)`` bodies given a known person's lengths that are not yet judged to be them
        self.pending = np.zeros(batch, dtype=bool)
        self._known: KnownBody | None = None
        self.fit_turns = _fit_turns(topology)
        limbs = LIMIT_JOINTS if topology is KINECT_V2 else ()
        self.limbs = np.asarray([topology.index(n) for n in limbs], dtype=INDEX)
        #: after :meth:`step`, ``(B, J)``: each bone vector's (the root position's) variance, m²
        self.last_var = np.full((batch, topology.n_joints), np.nan)
        #: the joints whose measurement the last step exchanged with its mirror twin
        self.last_swapped: npt.NDArray[np.bool_] = np.zeros((batch, topology.n_joints), dtype=bool)
        super().__init__(topology.n_joints, batch)

    def initial_state(self, batch: int) -> dict[str, npt.NDArray[np.float64 | np.bool_]]:
        j = self.n_joints
        return {
            "b": np.full((batch, j, 3), np.nan),
            "v": np.zeros((batch, j, 3)),
            "cov": np.zeros((batch, j, 3)),  # p00, p01, p11 per joint
            "alive": np.zeros((batch, j), dtype=bool),
            "t_last": np.full(batch, np.nan),
            "t_root": np.full(batch, np.nan),  # last time the root had a measurement
            "t_seen": np.full((batch, j), np.nan),  # last time each joint was tracked
            # when each joint was last tracked again after a gap (its glide's start)
            "t_found": np.full((batch, j), np.nan),
            "len_sum": np.zeros((batch, j)),
            "len_n": np.zeros((batch, j)),
            "t_learn": np.zeros(batch),  # seconds the body has been learning its lengths
            "pole": np.full((batch, j, 3), np.nan),
            # while seen: the IK's miss (along the line, away from it), the reach, the place
            "ik_res": np.full((batch, j, 5), np.nan),
            "r_var": np.full((batch, j), self.params.noise_tracked**2),
            # each joint's last innovation (NaN: none the frame before), for the manoeuvre rule
            "innov": np.full((batch, j, 3), np.nan),
            # the tree fit's averaged miss of each tracked joint, and its weights last frame
            "fit_res": np.zeros((batch, j, 3)),
            "fit_w": np.zeros((batch, j)),
            "swap_run": np.zeros((batch, len(self.groups))),
        }

    def know(self, body: KnownBody, rows: npt.NDArray[np.bool_] | None = None,
             judged: bool = False) -> None:  # fmt: skip
        """Start the bodies where ``rows`` ``(B,)`` (default: all) from a known person's
        lengths instead of the population's prior: their own measurements still refine them
        (weighed as against the prior). Unless ``judged`` (the caller has checked that they are
        that person), each such body is judged as its bones are measured
        (:meth:`KnownBody.judge`) and goes back to the population's prior if it is not them."""
        if body.topology is not self.topology:
            raise MethodError(
                f"a known body of {body.topology.name} cannot start a {self.topology.name} body"
            )
        rows = np.ones(self.batch, dtype=bool) if rows is None else np.asarray(rows, dtype=bool)
        self._known = body
        self.prior[rows] = body.ratios(DEFAULT_HEIGHT_M)
        self.pending |= rows & (not judged)

    def _judge(self) -> None:
        """Judge the bodies still pending (:meth:`know`) on what they have measured."""
        assert self._known is not None
        for i in np.flatnonzero(self.pending):
            n = self.len_n[i]
            own = np.divide(self.len_sum[i], n, out=np.full(self.n_joints, np.nan), where=n > 0)
            verdict = self._known.judge(own, n)
            if verdict is None:
                continue
            self.pending[i] = False
            if not verdict:
                self.prior[i] = self._population[i]

    def fix_lengths(self, lengths: FloatArray) -> None:
        """Use these bone lengths ``(B, J)`` m from now on instead of estimating them."""
        self.fixed = np.array(lengths, dtype=np.float64)

    def _fixed_lengths(self) -> tuple[FloatArray, bool]:
        """The lengths given to :meth:`fix_lengths` as the kernels take them (a stand-in when
        none were), and whether there are any."""
        if self.fixed is None:
            return self._no_fixed, False
        return np.ascontiguousarray(self.fixed, dtype=np.float64), True

    def _length_args(
        self,
    ) -> tuple[npt.NDArray[np.uintp], bool, FloatArray, bool, FloatArray, float,
               float, float, float, float]:  # fmt: skip
        """:func:`body_lengths`'s arguments after the body's index: its tables and settings."""
        prm = self.params
        return (self.mirror, prm.symmetric_lengths, *self._fixed_lengths(), self.prior,
                prm.length_prior, 2 * prm.noise_tracked**2, prm.length_spread,
                prm.symmetric_tolerance, prm.length_bias_m**2)  # fmt: skip

    def lengths(self) -> FloatArray:
        """Current bone-length estimate ``(B, J)`` m (NaN where no sample yet; root NaN)."""
        out = np.empty((self.batch, self.n_joints))
        for i in range(self.batch):
            body_lengths(self.len_sum, self.len_n, i, *self._length_args(), out[i])
        return out

    def tree(self, b: FloatArray, lengths: FloatArray) -> FloatArray:
        """Joint positions ``(N, J, 3)`` from root positions and bone vectors ``b`` ``(N, J, 3)``
        put on their ``lengths`` ``(N, J)`` (when the method constrains lengths)."""
        out = np.empty_like(b, dtype=np.float64)
        b = np.ascontiguousarray(b, dtype=np.float64)
        lengths = np.ascontiguousarray(lengths, dtype=np.float64)
        trees(b, lengths, self.order, self.parents, self.params.constrain,
              np.empty((self.n_joints, 3)), np.zeros_like(b), out)  # fmt: skip
        return out

    def _state_args(self) -> tuple[Any, ...]:
        """The kernel's arguments from its settings to its fixed lengths (tables and state):
        those before ``last_var``, ``last_swapped`` and the scratch."""
        return (
            self._prm, self.order, self.parents, self.mirror, self.ik_child, *self._pairs,
            self.children_of_root, self.prior, self.trunk, self.feet, self.fit_turns, self.limbs,
            self.b, self.v,
            self.cov, self.alive, self.t_last, self.t_root, self.t_seen, self.t_found,
            self.len_sum, self.len_n, self.t_learn,
            self.r_var, self.innov, self.swap_run, self.pole, self.ik_res, self.fit_res, self.fit_w,
            *self._fixed_lengths(),
        )  # fmt: skip

    def _rest(self) -> tuple[Any, ...]:
        """The kernel's arguments after the frame's own (its settings, tables and state)."""
        return (*self._state_args(), self.last_var, self.last_swapped, *self._scratch)

    def step(
        self, t: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8]
    ) -> tuple[FloatArray, npt.NDArray[np.uint8]]:
        out = np.empty((self.batch, self.n_joints, 3))
        prov = np.empty((self.batch, self.n_joints), dtype=np.uint8)
        tracker_kernel(
            np.ascontiguousarray(t, dtype=np.float64),
            np.ascontiguousarray(positions, dtype=np.float64),
            np.ascontiguousarray(states, dtype=np.int8), self.everyone, out, prov,
            *self._rest(),
        )  # fmt: skip
        self.last_out = out
        if self.pending.any():
            self._judge()
        return out, prov

    def frames(self, times: FloatArray, positions: FloatArray, states: npt.NDArray[np.int8],
               present: npt.NDArray[np.bool_], f0: int, f1: int, out: FloatArray,
               prov: npt.NDArray[np.uint8]) -> None:  # fmt: skip
        tracker_frames(times, positions, states, present, f0, f1, out, prov, self._rest())
        if self.pending.any():
            self._judge()

    def frames_traced(self, times: FloatArray, positions: FloatArray,
                      states: npt.NDArray[np.int8], out: FloatArray,
                      prov: npt.NDArray[np.uint8], var: FloatArray,
                      swapped: npt.NDArray[np.bool_]) -> None:  # fmt: skip
        """Every frame of a batch (arrays as :meth:`frames` has them; every body stepped in
        every frame, as :meth:`step` does), each frame's ``last_var`` and ``last_swapped`` kept
        in ``var`` and ``swapped`` ``(B, F, J)``: the offline smoother's passes."""
        everyone = np.ones(times.shape, dtype=bool)
        traced_frames(times, positions, states, everyone, out, prov, var, swapped,
                      self._state_args(), self._scratch)  # fmt: skip

    def motion(self) -> tuple[int, FloatArray]:
        """The root's velocity and every bone vector's (:data:`~skelfix.methods.base.BONE_CV`):
        :meth:`sample`'s own equations, for a display that predicts between frames."""
        ok = self.alive & np.isfinite(self.last_out).all(axis=-1)
        return BONE_CV, np.where(ok[..., None], self.v, 0.0)

    def sample(self, t: FloatArray) -> FloatArray:
        """Render-time output: every filter predicted to ``t``, the tree put back together."""
        dt = np.maximum(np.asarray(t, dtype=np.float64) - self.t_last, 0.0)
        dt = np.ascontiguousarray(np.where(np.isfinite(dt), dt, 0.0))
        out = np.empty((self.batch, self.n_joints, 3))
        sample_kernel(self.b, self.v, dt, self.len_sum, self.len_n, *self._length_args(),
                      self.order, self.parents, self.params.constrain, self.fit_res, self.fit_w,
                      self.fit_turns, self.params.tree_fit_sweeps, *self._sample_scratch,
                      out)  # fmt: skip
        out[~np.isfinite(self.last_out).all(axis=-1)] = np.nan
        return out
