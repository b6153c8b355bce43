"""The rule that tells people from phantoms (skelfix.dataset.people), on bodies it was not
written from: the shared real takes, the simulator's unusual bodies (a 1.2 m child to a
1.98 m adult, its own people, not the method's), people lying down or with arms spread, and
the phantoms a Kinect makes (a skeleton fitted afresh to an object each frame, a flash of a
few frames, a person-sized shape far too small). Beside it, the common tools' spread rule, to
show what each drops and why."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

import skelfix
from skelfix.bench.cases import unusual_cases
from skelfix.dataset.people import is_person, spread_rule
from skelfix.model.recording import Body
from skelfix.model.rotations import axis_rotation
from skelfix.synth.performer import perform
from skelfix.synth.simulator import observe

from .conftest import shared_files


def _person(motion: str = "arm-raise", seed: int = 1) -> Body:
    obs, _ = observe(perform(motion, seconds=4.0, seed=seed), seed=seed)
    return obs.bodies[0]


def _moved(body: Body, positions: npt.NDArray[np.float64]) -> Body:
    return Body("x", positions, body.states.copy(), body.present.copy())


def test_real_people_are_people() -> None:
    files = shared_files("ntu_rgbd_*/*.skeleton") + shared_files("kinect2_*/*.csv")
    if not files:
        pytest.skip("the shared real takes are not here")
    for f in files:
        for b in skelfix.read(f).bodies:
            assert is_person(b) == (True, "a person"), (f.name, b.id, is_person(b))


def test_unusual_simulated_bodies_are_people() -> None:
    cases = unusual_cases(4.0, (0,))
    assert len(cases) >= 8
    for c in cases:
        for b in c.observation.bodies:
            assert is_person(b)[0], (c.name, is_person(b))


def test_what_each_rule_drops() -> None:
    person = _person()
    centre = np.nanmean(person.positions, axis=(0, 1))
    lying = _moved(person, (person.positions - centre) @ axis_rotation("Z", np.pi / 2).T + centre)
    spread = _person("shoulder-stretch", seed=2)  # arms out to the sides much of the take
    rng = np.random.default_rng(3)
    flicker = person.positions[:, :1] + rng.uniform([-0.3, -0.6, -0.2], [0.3, 0.6, 0.2],
                                                    person.positions.shape)  # fmt: skip
    flash = _moved(person, person.positions.copy())
    flash.present[8:] = False
    flash.positions[8:] = np.nan
    tiny = _moved(person, (person.positions - centre) * 0.2 + centre)
    verdicts = {
        "a person": (person, True),
        "a person lying down": (lying, True),
        "a person with arms spread": (spread, True),
        "a skeleton fitted afresh each frame": (_moved(person, flicker), False),
        "a flash of 8 frames": (flash, False),
        "a person-shaped object a fifth of a person": (tiny, False),
    }
    table = []
    for name, (body, person_or_not) in verdicts.items():
        ours, why = is_person(body)
        theirs = spread_rule(body)
        table.append(f"{name:<45} skelfix {'keeps' if ours else 'drops'} ({why}); "
                     f"the spread rule {'keeps' if theirs else 'drops'}")  # fmt: skip
        assert ours == person_or_not, table[-1]
    print("\n".join(table))
    # The spread rule's own errors, as stated in the module: it drops the person lying down and
    # keeps the skeleton fitted afresh each frame (its boxes are taller than wide).
    assert not spread_rule(lying)
    assert spread_rule(_moved(person, flicker))
