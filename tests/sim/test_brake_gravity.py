"""A finite brake against gravity (docs/method.md section 12, passivearm.sim.effects.Brake):
on a vertical arm whose motor holds its joint, the locked passive joint carries the weight
of its link, m2 g c2 |cos(q1 + q2)|. A brake that holds less slips and the link falls; one
that holds more keeps it exactly still. The readable simulator and the compiled rollout give
the same motion (1e-12)."""

import math

import numpy as np
import pytest

from passivearm import CouplingController, Step, simulate
from passivearm.model.planar import PlanarArm
from passivearm.sim.effects import Brake, Effects
from passivearm.sim.hw_rollout import rollout_effects

G = 9.81
ARM = PlanarArm([1.0, 0.8], [0.4, 0.3], gravity=(0.0, -G), passive=["p"],
                joint_names=("a", "p"), torque_limit=50.0)
Q0 = np.array([0.3, 0.4])
LOAD = 0.8 * G * 0.15 * abs(math.cos(Q0.sum()))  # m2 g c2 |cos(q1 + q2)|, N m


def _runs(H):
    eff = Effects(brake=Brake(holding_torque=H))

    def ctrl():
        return CouplingController(ARM, ["a"], reference=Step([Q0[0]]))

    kw = dict(q0=Q0, duration=0.3, effects=eff, locked=["p"])
    return simulate(ARM, ctrl(), **kw), rollout_effects(ctrl(), **kw)


def test_the_load_is_the_weight_of_the_link():
    """At rest with joint a held, the torque the ideal brake supplies is the gravity load."""
    M, b = ARM.mass_and_bias(Q0, np.zeros(2))
    assert abs(abs(b[1]) - LOAD) < 1e-12  # b = gravity torque at rest (qdd_a = 0 held)
    assert LOAD > 0.5


@pytest.mark.parametrize("factor, holds", [(0.8, False), (1.2, True)])
def test_brake_below_the_gravity_load_slips_above_it_holds(factor, holds):
    a, c = _runs(factor * LOAD)
    for key in ("q", "qd", "tau"):
        np.testing.assert_allclose(getattr(c, key), getattr(a, key), rtol=0, atol=1e-12)
    drop = a.q[-1, 1] - Q0[1]
    if holds:
        assert np.all(a.q[:, 1] == Q0[1]) and np.all(a.qd[:, 1] == 0.0)
    else:
        # the link falls (q2 decreases towards the downward vertical) against the kinetic
        # torque: slower than with no brake at all
        assert drop < -1e-3
        free = simulate(ARM, CouplingController(ARM, ["a"], reference=Step([Q0[0]])), q0=Q0,
                        duration=0.3)
        assert drop > free.q[-1, 1] - Q0[1]
