"""The readable effect plant and the compiled rollout's plant step are one formula: on a run
with every plant-side effect on (stick-slip with a Stribeck dip, a finite brake engaged and
slipping, actuator lag and ripple, reflected rotor inertia, joint and tip disturbances) the
readable :class:`EffectPlant` and :func:`passivearm.kernels.hw._plant_steps` give the same bits,
period by period; and the RK4 of non-planar arms is the kernels' tableau."""

import numpy as np
import pytest

from passivearm import paper_arm
from passivearm.kernels.dynamics import rk4_stage, rk4_update
from passivearm.kernels.hw import _plant_steps, plant_scratch
from passivearm.sim.dynamics import rk4
from passivearm.sim.effects import Actuator, Brake, Disturbance, Effects, Friction
from passivearm.sim.hw_rollout import disturbance_tables, pack_effects
from passivearm.sim.plant import EffectPlant

ARM = paper_arm(brakes=["psi"])
EFFECTS = Effects(
    friction=Friction(coulomb=[0.05, 0.02], static=[0.08, 0.04], stribeck_velocity=0.05,
                      viscous=[0.01, 0.002]),
    brake=Brake(holding_torque=0.03, kinetic_torque=0.02),
    actuator=Actuator(lag=2e-3, ripple=0.02, ripple_cycles=8, gear=50.0,
                      rotor_inertia=1e-5),
    disturbances=(Disturbance(torque=0.01, joint="psi", t0=0.05),
                  Disturbance(force=[0.05, -0.03], t0=0.1)))
DT, NSUB, N = 1e-3, 4, 300


def _runs(engaged):
    """(readable, compiled): per period the state (q, qd, a, stuck, sdir) of both plants
    under the same oscillating motor torque (it reverses, so joints stop and stick)."""
    n = ARM.n
    ep = EffectPlant(ARM, EFFECTS)
    ep.reset_state(np.array([0.3, -0.4]), np.array([0.0, 0.5]), engaged)
    pk = pack_effects(ARM, EFFECTS, DT)
    DTQ, DF, has_force = disturbance_tables(ARM, EFFECTS, N, DT)
    q, qd, a = ep.q.copy(), ep.qd.copy(), ep.a.copy()
    stuck, sdir = ep.stuck.copy(), ep.sdir.copy()
    S, SB = plant_scratch(n, ARM.actuation.r), np.zeros((3, n), np.bool_)
    active = np.array(ARM.actuation.active, np.int64)
    readable, compiled = [], []
    for k in range(N):
        u = np.array([0.4 * np.sin(2 * np.pi * 4 * k * DT)])
        ep.integrate(u, DT / NSUB, NSUB, k * DT)
        readable.append(np.concatenate([ep.q, ep.qd, ep.a, ep.stuck, ep.sdir]))
        assert _plant_steps(pk["PP"], pk["gp"], pk["EJ"], pk["EA"], active, ep.engaged, q,
                            qd, a, stuck, sdir, u, DT / NSUB, NSUB, DTQ[k], DF[k],
                            has_force, S, SB)
        compiled.append(np.concatenate([q, qd, a, stuck, sdir]))
    return np.array(readable), np.array(compiled)


@pytest.mark.parametrize("engaged", [[False, False], [False, True]], ids=["free", "brake"])
def test_the_readable_plant_step_is_the_compiled_one_bit_for_bit(engaged):
    readable, compiled = _runs(np.array(engaged))
    n = ARM.n
    stuck = readable[:, 2 * n + 1:3 * n + 1]
    assert stuck.any() and not stuck.all()  # joints stuck and broke away during the run
    assert np.ptp(readable[:, 1]) > 1e-3  # the passive joint moved (the brake slipped)
    np.testing.assert_array_equal(readable, compiled)


def test_rk4_is_the_kernels_tableau():
    """sim.dynamics.rk4 on a linear oscillator: the textbook RK4 step (the amplification
    polynomial 1 + z + z^2/2 + z^3/6 + z^4/24 of z = h A) to rounding."""
    A = np.array([[0.0, 1.0], [-4.0, -0.3]])
    x0 = np.array([0.7, -0.2])
    h = 0.05

    def f(q, qd, s):
        x = A @ np.array([q[0], qd[0]])
        return np.array([x[0]]), np.array([x[1]])

    q1, qd1 = rk4(f, x0[:1], x0[1:], h)
    Z = h * A
    P = np.eye(2) + Z + Z @ Z / 2 + Z @ Z @ Z / 6 + Z @ Z @ Z @ Z / 24
    np.testing.assert_allclose([q1[0], qd1[0]], P @ x0, rtol=0, atol=1e-15)
    # the stage kernel returns the stage's time offset, the update is in place
    qt, vt = np.empty(1), np.empty(1)
    assert rk4_stage(0.5 * h, x0[:1], x0[1:], np.ones(1), np.ones(1), qt, vt) == 0.5 * h
    x = np.zeros(1)
    rk4_update(6.0, x, np.ones(1), np.ones(1), np.ones(1), np.ones(1))
    assert x[0] == 6.0
