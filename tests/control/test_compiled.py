"""CompiledStep and CompiledLaw (the generated straight-line kernels, called from Python) give
the readable API's numbers to 1e-12 on random states, including the cases the straight-line
law hands to the readable law kernel (below the threshold, damped policy, locked brakes)."""

import numpy as np
import pytest

from passivearm.control import (
    ConstantVelocity,
    CouplingController,
    PIDGains,
    Ramp,
    SingularityPolicy,
    Step,
    coupling_law,
    pid_acceleration,
)
from passivearm.control.compiled import CompiledLaw, CompiledStep
from passivearm.control.law import measure_scales
from passivearm.errors import ConfigError, DynamicSingularityError, NonFiniteError
from passivearm.model.planar import PlanarArm, paper_arm

RTOL = 1e-12


def three_link():
    return PlanarArm([1.0, 2.0, 0.7], [0.3, 0.4, 0.25], passive=[1], gravity=(0.0, -9.81),
                     viscous=[0.5, 0.1, 0.2], coulomb=[0.3, 0.05, 0.1],
                     coulomb_velocity=[0.01, 0.0, 0.02], rotor_inertia=[0.1, 0.0, 0.05],
                     torque_limit=[40.0, 30.0])


def one_motor_three_link():
    return PlanarArm([1.0, 0.8, 0.5], [0.3, 0.3, 0.2], passive=[1, 2], gravity=(0.0, -9.81),
                     coulomb=[0.2, 0.0, 0.05], torque_limit=[60.0])


def readable_law(ctrl, q, qd, ydd, locked=None):
    M, b = ctrl.arm.mass_and_bias(q, qd)
    _, Jy, ay = ctrl.coords.evaluate(q, qd)
    return coupling_law(M, b, Jy, ay, ydd, passive=ctrl.arm.actuation.passive, locked=locked,
                        policy=ctrl.policy, torque_limit=ctrl.arm.actuation.torque_limit_array,
                        row_scale=measure_scales(ctrl.coords))


def readable_step(ctrl, t, q, qd, memory, saturated=False):
    M, b = ctrl.arm.mass_and_bias(q, qd)
    y, Jy, ay = ctrl.coords.evaluate(q, qd)
    ref = ctrl.reference(t)
    if not ctrl.feedforward:
        ref = (ref[0], ref[1], np.zeros_like(ref[2]))
    ydd, memory = pid_acceleration(ctrl.gains, t, ref, y, Jy @ qd, memory, saturated)
    out = coupling_law(M, b, Jy, ay, ydd, passive=ctrl.arm.actuation.passive,
                       policy=ctrl.policy, torque_limit=ctrl.arm.actuation.torque_limit_array,
                       row_scale=measure_scales(ctrl.coords))
    return out.tau, memory, out.measure


CASES = [
    (paper_arm, ["y"], Step([0.05]), {}),
    (paper_arm, ["x"], Ramp([0.4], [0.1], 0.2), {"feedforward": False}),
    (paper_arm, ["psi"], ConstantVelocity([0.0], [0.3], t0=0.01),
     {"policy": SingularityPolicy("saturate", threshold=0.05)}),
    (paper_arm, ["phi"], Step([0.3]), {}),
    (three_link, ["x", "y"], Step([0.3, 0.4], initial=[0.2, 0.5], t0=0.02),
     {"gains": PIDGains.critically_damped(8.0, 2, integral_limit=0.5)}),
    (three_link, ["link3.angle", "y"], Ramp([1.0, 0.5], [0.2, -0.1], 0.03),
     {"policy": SingularityPolicy("damped", threshold=0.3)}),
    (one_motor_three_link, ["y"], Step([0.2]), {"policy": SingularityPolicy("damped")}),
]


def _close(a, b, scale=1.0):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.all(np.abs(a - b) <= RTOL * scale * np.maximum(1.0, np.abs(b))), (a, b)


@pytest.mark.parametrize("make,names,ref,kw", CASES)
def test_compiled_law_equals_readable_law_on_random_states(make, names, ref, kw):
    arm = make()
    ctrl = CouplingController(arm, names, reference=ref, **kw)
    law = CompiledLaw(ctrl)
    rng = np.random.default_rng(3)
    checked = 0
    for k in range(400):
        q = rng.uniform(-np.pi, np.pi, arm.n)
        qd = rng.normal(0, 2.0, arm.n)
        ydd = rng.normal(0, 5.0, ctrl.r)
        locked = None
        if k % 5 == 4:  # a passive brake locked: the e_p row
            locked = np.zeros(arm.n, bool)
            locked[arm.actuation.passive[0]] = True
            law.set_locked(locked)
        else:
            law.set_locked(np.zeros(arm.n, bool))
        try:
            tau_r, qdd_r, mu_r = readable_law(ctrl, q, qd, ydd, locked)
        except DynamicSingularityError:
            with pytest.raises(DynamicSingularityError):
                law(q, qd, ydd)
            continue
        tau, qdd, mu = law(q, qd, ydd)
        assert isinstance(tau, tuple) and len(tau) == ctrl.r and len(qdd) == arm.n
        # the solution's rounding grows as 1/|mu| (the condition of the stacked rows)
        scale = 1.0 / max(abs(mu_r), 1e-3)
        _close(tau, tau_r, scale)
        _close(qdd, qdd_r, scale)
        assert mu == pytest.approx(mu_r, rel=RTOL, abs=1e-14)
        checked += 1
    assert checked > 300


@pytest.mark.parametrize("make,names,ref,kw", CASES)
def test_compiled_step_equals_readable_step_along_a_trajectory(make, names, ref, kw):
    arm = make()
    ctrl = CouplingController(arm, names, reference=ref, **kw)
    step = CompiledStep(ctrl)
    rng = np.random.default_rng(1)
    q = (arm.inverse_kinematics(0.4, 0.05) if arm.n == 2 else np.array([0.3, 1.2, -0.7]))
    qd = rng.normal(0, 0.3, arm.n)
    memory = ctrl.reset()
    for k in range(80):
        t = k * 1e-3
        sat = k % 7 == 3
        step.saturated = sat
        tau_r, memory, mu_r = readable_step(ctrl, t, q, qd, memory, saturated=sat)
        tau, mu = step(t, q, qd)
        _close(tau, tau_r, 1.0 / max(abs(mu_r), 1e-3))
        _close(step.memory.integral, memory.integral)
        assert step.memory.t_prev == memory.t_prev == t
        assert mu == pytest.approx(mu_r, rel=RTOL, abs=1e-14)
        q = q + 1e-3 * qd
        qd = qd + rng.normal(0, 0.05, arm.n)
    step.reset()
    assert step.memory.t_prev != step.memory.t_prev and not step.saturated


def test_results_are_fresh_values_and_errors_are_raised():
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    law, step = ctrl.compiled_law(), ctrl.compiled_step()
    q1, q2, qd = arm.inverse_kinematics(0.4, 0.0), arm.inverse_kinematics(0.3, 0.1), np.zeros(2)
    a = law(q1, qd, np.array([1.0]))
    b = law(q2, qd, np.array([-1.0]))
    assert a != b and a == law(q1, qd, np.array([1.0]))  # the first result is untouched
    s1 = step(0.0, q1, qd)
    s2 = step(0.001, q2, qd)
    assert s1[0] != s2[0]
    singular = np.array([np.pi / 2, np.pi / 2])  # y singular (docs/method.md section 6)
    with pytest.raises(DynamicSingularityError):
        law(singular, qd, np.array([1.0]))
    with pytest.raises(DynamicSingularityError):
        step(0.002, singular, qd)
    with pytest.raises(NonFiniteError):
        law(np.array([np.nan, 0.1]), qd, np.array([1.0]))
    with pytest.raises(NonFiniteError):
        step(0.003, q1, np.array([0.0, np.inf]))
    with pytest.raises(ConfigError, match="controller.fast"):  # radius: not generated
        CompiledLaw(CouplingController(arm, ["r"], reference=Step([0.4])))
    with pytest.raises(ConfigError):
        law.set_locked([True])
