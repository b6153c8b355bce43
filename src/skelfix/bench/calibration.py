"""How the headset calibration does: ``python -m skelfix.bench.calibration``.

A simulated wearer (the performer walking about) seen by the simulator's camera, cleaned by the
live method and put in the room frame by the fitted floor, as ``skelfix serve`` does; the
headset follows the performer's true head through a transform the calibration is not told (a turn
and a shift, and a headset offset from the head joint other than the calibration's prior), with
about 1 mm and 0.1° of noise, at 72 Hz, stamped on a clock of its own that reaches the server
through a jittering network; the camera's frames reach the server a latency late. Halfway the
headset recentres (its space turns and shifts; nobody tells the calibration).

Per trial: the time to lock from the start of the motion; the error after lock at the wearer's
head (cm) and in yaw (°), against the hidden transform; the latency estimate's error (ms); the
residual; the time to lock again after the recenter. With a second person in view as well the
lock must be on the wearer; with only the second person in view (the headset still on the
wearer's path) any lock is a false one. The last line::

    calibration: lock S s, error CM cm DEG deg, latency error MS ms, relock S s, false locks N/20
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..model.recording import Recording
from ..model.skeleton import KINECT_V2
from ..pipeline import clean_many
from ..scene.calibration import HeadsetCalibration, RoomToHeadset, quat_matrix
from ..scene.room import FloorEstimator, room_frame
from ..synth.performer import perform
from ..synth.simulator import CAMERAS, observe

_HEAD = KINECT_V2.index("Head")
FloatArray = npt.NDArray[np.float64]

#: the headset's true offset from the head joint, its frame (the calibration's prior differs)
TRUE_OFFSET_M = (0.01, 0.05, -0.11)
HEADSET_HZ = 72.0
SECONDS = 24.0
RECENTER_AT_S = 12.0


@dataclass
class Trial:
    lock_s: float
    error_cm: float
    across_cm: float
    yaw_deg: float
    latency_ms: float
    rms_cm: float
    relock_s: float
    wrong_body: bool


def _yaw_quat(yaw: FloatArray, pitch: FloatArray) -> FloatArray:
    """(x, y, z, w) quaternions of a turn ``yaw`` about +Y then a nod ``pitch`` about the turned
    +X."""
    cy, sy, cp, sp = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(pitch / 2), np.sin(pitch / 2)
    return np.stack([cy * sp, sy * cp, -sy * sp, cy * cp], axis=-1)


def _facing_yaw(p: FloatArray) -> FloatArray:
    """The yaw about +Y of a body (from its shoulders) in WebXR's terms: 0 facing −Z; a turn
    ``ψ`` faces ``(−sin ψ, 0, −cos ψ)``. Forward is up × right = ``(r_z, 0, −r_x)``."""
    right = p[:, KINECT_V2.index("ShoulderRight")] - p[:, KINECT_V2.index("ShoulderLeft")]
    return np.asarray(np.unwrap(np.arctan2(-right[:, 2], right[:, 0])))


def _hidden(rng: np.random.Generator) -> RoomToHeadset:
    """A transform the calibration is not told: any turn, metres of shift, the floors within a
    few centimetres (both fitted, neither exact)."""
    t = rng.uniform(-2, 2, 3) * (1.0, 0.02, 1.0)
    return RoomToHeadset(float(rng.uniform(-math.pi, math.pi)), (t[0], t[1], t[2]))


def _shifted(rec: Recording, offset: Sequence[float]) -> Recording:
    body = rec.bodies[0].take(slice(None))
    body.positions = body.positions + np.asarray(offset)
    return Recording(rec.times.copy(), rec.topology, [body], dict(rec.meta))


def run_trial(seed: int, *, second_person: bool, wearer_in_view: bool = True,
              latency_s: float = 0.07) -> Trial:  # fmt: skip
    rng = np.random.default_rng(seed)
    wearer = perform("walk-circle", seconds=SECONDS, seed=seed)
    # Someone else walking about behind (a motion of their own: two people walking the same
    # circle at the same pace are one path turned, which no calibration can tell apart).
    other = _shifted(perform("pace-turn", seconds=SECONDS, seed=seed + 1000), (0.6, 0, 1.8))
    seen = (
        [wearer, other]
        if wearer_in_view and second_person
        else [wearer if wearer_in_view else other]
    )
    extra = seen[1:]
    obs, truth = observe(seen[0], camera=CAMERAS["front"], seed=seed, others=extra)
    cleaned = clean_many([obs], "skelfix")[0]
    floor = FloorEstimator(capacity=1 << 20)
    room = room_frame(cleaned, floor)
    # The true head path in the room frame (the wearer's, whether or not the camera sees them).
    if wearer_in_view:
        true_room = floor.to_room(truth.bodies[0].positions)
        true_t = obs.times
    else:
        lone, lone_truth = observe(wearer, camera=CAMERAS["front"], seed=seed)
        true_room = floor.to_room(lone_truth.bodies[0].positions)
        true_t = lone.times
    head = true_room[:, _HEAD]
    yaw_body = _facing_yaw(true_room)
    hidden = [_hidden(rng), _hidden(rng)]  # before and after the recenter
    # The headset at 72 Hz on the true clock, its own clock 1000 s off, 2-8 ms to the server.
    ht = np.arange(true_t[0], true_t[-1], 1 / HEADSET_HZ)
    ok = np.isfinite(head).all(axis=1)
    hp_room = np.stack([np.interp(ht, true_t[ok], head[ok, k]) for k in range(3)], axis=1)
    # The head turns on the body as a wearer looks about (±30°, every 6-7 s), and nods.
    look = np.radians(30) * np.sin(2 * np.pi * 0.15 * ht + rng.uniform(0, 2 * np.pi))
    yaw = np.interp(ht, true_t[ok], yaw_body[ok]) + look
    pitch = np.radians(8) * np.sin(2 * np.pi * 0.3 * ht)
    calib = HeadsetCalibration()
    events: list[tuple[float, int, int]] = []
    for i, t in enumerate(ht):
        events.append((t + 0.002 + abs(rng.normal(0, 0.003)), 0, i))
    for f, t in enumerate(obs.times):
        events.append((t + latency_s, 1, f))
    events.sort()
    bodies = {b.id: b for b in room.bodies}
    wearer_id = room.bodies[0].id if wearer_in_view else ""
    lock_t = math.nan
    relock_t = math.nan
    errors: list[tuple[float, float, float]] = []
    for arrive, kind, i in events:
        if kind == 0:
            part = 0 if ht[i] < ht[0] + RECENTER_AT_S else 1
            xf = hidden[part]
            q_room = _yaw_quat(np.array(yaw[i]), np.array(pitch[i]))
            rot = quat_matrix(q_room)
            p = xf.apply(hp_room[i] + rot @ np.asarray(TRUE_OFFSET_M)) + rng.normal(0, 0.001, 3)
            q = _yaw_quat(np.array(yaw[i] + xf.yaw_rad + rng.normal(0, math.radians(0.1))),
                          np.array(pitch[i] + rng.normal(0, math.radians(0.1))))  # fmt: skip
            calib.add_headset(ht[i] + 1000.0, p, q, arrive)
            continue
        heads = {bid: b.positions[i, _HEAD] for bid, b in bodies.items()
                 if b.present[i] and np.isfinite(b.positions[i, _HEAD]).all()}  # fmt: skip
        calib.add_heads(arrive, heads)
        t_true = obs.times[i]
        before = t_true < obs.times[0] + RECENTER_AT_S
        if calib.state == "locked" and calib.transform is not None:
            if before and math.isnan(lock_t):
                lock_t = t_true - obs.times[0]
            if (
                not before
                and math.isnan(relock_t)
                and calib.locked_at is not None
                and calib.locked_at > obs.times[0] + RECENTER_AT_S + latency_s
            ):
                relock_t = t_true - (obs.times[0] + RECENTER_AT_S)
            truth_xf = hidden[0 if before else 1]
            if (before or not math.isnan(relock_t)) and np.isfinite(head[i]).all():
                d = calib.transform.apply(head[i]) - truth_xf.apply(head[i])
                dyaw = math.degrees(
                    math.remainder(calib.transform.yaw_rad - truth_xf.yaw_rad, 2 * math.pi)
                )
                errors.append((float(np.linalg.norm(d)), abs(dyaw), float(np.hypot(d[0], d[2]))))
    fit = calib.fit
    wrong = calib.locks > 0 and (not wearer_in_view or (fit is not None and fit.body != wearer_id))
    # The error after lock: from 1 s after each lock on (the window filling), the median.
    err = np.asarray(errors) if errors else np.full((1, 3), np.nan)
    return Trial(
        lock_s=lock_t,
        error_cm=float(np.median(err[:, 0])) * 100,
        across_cm=float(np.median(err[:, 2])) * 100,
        yaw_deg=float(np.median(err[:, 1])),
        latency_ms=abs(fit.latency_s - latency_s) * 1000 if fit is not None else math.nan,
        rms_cm=fit.rms_m * 100 if fit is not None else math.nan,
        relock_s=relock_t,
        wrong_body=bool(wrong),
    )


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m skelfix.bench.calibration", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--trials", type=int, default=20, help="trials of each kind (20)")
    args = ap.parse_args(argv)
    print(f"{'trial':>5} {'people':>14} {'lock s':>7} {'err cm':>7} {'across':>6} {'yaw °':>6} "
          f"{'lat ms':>7} "
          f"{'rms cm':>7} {'relock s':>8} wrong")  # fmt: skip
    rows: list[Trial] = []
    false_locks = 0
    for k in range(args.trials):
        for label, second, present in (("wearer", False, True), ("wearer+other", True, True),
                                       ("other only", True, False)):  # fmt: skip
            tr = run_trial(k, second_person=second, wearer_in_view=present,
                           latency_s=0.04 + 0.01 * (k % 8))  # fmt: skip
            print(f"{k:>5} {label:>14} {tr.lock_s:7.2f} {tr.error_cm:7.2f} {tr.across_cm:6.2f} "
                  f"{tr.yaw_deg:6.2f} "
                  f"{tr.latency_ms:7.1f} {tr.rms_cm:7.2f} {tr.relock_s:8.2f} {tr.wrong_body}",
                  flush=True)  # fmt: skip
            if present:
                rows.append(tr)
            false_locks += tr.wrong_body
    n = len(rows)

    def worst(name: str) -> float:
        return float(np.nanmax([getattr(r, name) for r in rows]))

    def median(name: str) -> float:
        return float(np.nanmedian([getattr(r, name) for r in rows]))

    never = sum(math.isnan(r.lock_s) for r in rows)
    print(f"{n} trials with the wearer in view: lock median {median('lock_s'):.2f} s (worst "
          f"{worst('lock_s'):.2f}, {never} never), error median {median('error_cm'):.2f} cm "
          f"(across the floor {median('across_cm'):.2f}, worst {worst('across_cm'):.2f}) "
          f"{median('yaw_deg'):.2f}° (worst {worst('error_cm'):.2f} cm {worst('yaw_deg'):.2f}°), "
          f"latency error median {median('latency_ms'):.1f} ms (worst {worst('latency_ms'):.1f}), "
          f"relock median {median('relock_s'):.2f} s (worst {worst('relock_s'):.2f})")  # fmt: skip
    print(f"calibration: lock {worst('lock_s'):.1f} s, error {worst('error_cm'):.1f} cm "
          f"{worst('yaw_deg'):.1f} deg, latency error {worst('latency_ms'):.0f} ms, relock "
          f"{worst('relock_s'):.1f} s, false locks {false_locks}/{2 * args.trials}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
