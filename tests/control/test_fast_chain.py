"""controller.fast() on URDF and MJCF arms: a FastChainStep on the generated terms (one
compiled call: terms, eq 9, the stacked law) that gives compute's torques, measure and PID
memory to 1e-12 on random states along a sequence of calls (brakes, anti-windup, a callable
reference), raises what compute raises, and falls back to a ControllerStep where the
generated terms do not cover the controller."""

import numpy as np
import pytest

pytest.importorskip("casadi")
pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.control import CouplingController, Ramp, SingularityPolicy, Step  # noqa: E402
from passivearm.control.fast import FastChainStep  # noqa: E402
from passivearm.control.interface import ControllerStep  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import NonFiniteError  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402

RTOL = 1e-12
Q0 = np.array([0.2, -0.6, 1.4, 0.1, 0.5, 0.0])
NAMES = ["hand.x", "hand.y", "hand.z", "j4", "j6"]


def _cases():
    # the failed joint j5 with a brake; the MJCF arm with friction (tanh) and damping
    return [(lambda: load_urdf(path("spatial6_failed.urdf"), brakes=["j5"]),
             lambda y0: Step(y0 + 0.02), {}),
            (lambda: load_mjcf(path("spatial6_failed.xml"), brakes=["j5"], friction=0.05,
                               damping=0.1),
             lambda y0: Ramp(y0, np.full(5, 0.1), 0.05),
             {"policy": SingularityPolicy("damped", threshold=0.05)})]


def _close(a, b, scale):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.all(np.abs(a - b) <= RTOL * scale * np.maximum(1.0, np.abs(b))), (a, b)


@pytest.mark.parametrize("make,ref,kw", _cases(), ids=["urdf-step", "mjcf-ramp-damped"])
def test_fast_on_a_chain_is_the_generated_step_with_compute_s_numbers(make, ref, kw):
    arm = make()
    ctrl = CouplingController(arm, NAMES, reference=ref(arm.coordinates(NAMES).value(Q0)),
                              **kw)
    fast = ctrl.fast()
    assert isinstance(fast, FastChainStep)
    rng = np.random.default_rng(3)
    memory = ctrl.reset()
    q, qd = Q0.copy(), np.zeros(arm.n)
    brake = arm.actuation.passive[0]
    for k in range(120):
        t = k * 1e-3
        locked = np.zeros(arm.n, bool)
        locked[brake] = 40 <= k < 60  # the failed joint's brake held for a while
        fast.set_locked(locked)
        saturated = k % 7 == 6  # anti-windup: the integral frozen on these steps
        tau = fast.step(t, q, qd, saturated).copy()
        out = ctrl.compute(t, q, qd, memory, locked, saturated)
        memory = out.memory
        _close(tau, out.tau, float(np.max(np.abs(out.tau))) / max(abs(out.mu), 1e-3))
        assert fast.measure == pytest.approx(out.mu, rel=RTOL, abs=1e-14)
        np.testing.assert_allclose(fast.memory.integral, memory.integral, rtol=RTOL,
                                   atol=1e-15)
        assert fast.memory.t_prev == memory.t_prev
        q = q + 1e-3 * qd + rng.normal(0, 0.01, arm.n)
        qd = qd + rng.normal(0, 0.3, arm.n)
    assert np.any(memory.integral != 0.0)
    # reset, and a memory loaded from compute's
    fast.reset(memory)
    out = ctrl.compute(0.2, Q0, np.ones(arm.n) * 0.1, memory)
    _close(fast.step(0.2, Q0, np.ones(arm.n) * 0.1), out.tau,
           float(np.max(np.abs(out.tau))) / max(abs(out.mu), 1e-3))


def test_fast_chain_takes_a_callable_reference_and_lists_and_refuses_nan():
    arm = load_urdf(path("spatial6_failed.urdf"))
    y0 = arm.coordinates(NAMES).value(Q0)

    def ref(t):
        return y0 + 0.01 * np.sin(t), np.full(5, 0.01 * np.cos(t)), np.full(5, -0.01 * np.sin(t))

    ctrl = CouplingController(arm, NAMES, reference=ref)
    fast = ctrl.fast()
    assert isinstance(fast, FastChainStep)
    memory = ctrl.reset()
    for k in range(20):
        t = 0.05 * k
        q = Q0 + 0.01 * k
        out = ctrl.compute(t, q, np.full(arm.n, 0.2), memory)
        memory = out.memory
        tau = fast.step(t, q.tolist(), [0.2] * arm.n)  # lists: checked and converted
        _close(tau, out.tau, float(np.max(np.abs(out.tau))) / max(abs(out.mu), 1e-3))
    bad = Q0.copy()
    bad[2] = np.nan
    with pytest.raises(NonFiniteError, match="not finite"):
        fast.step(1.0, bad, np.zeros(arm.n))


def test_fast_chain_falls_back_where_the_generated_terms_do_not_reach():
    arm = load_urdf(path("spatial6_failed.urdf"))
    names = ["hand.x", "hand.y", "hand.z", "hand.rx", "j6"]  # an orientation component
    y0 = arm.coordinates(names).value(Q0)
    ctrl = CouplingController(arm, names, reference=Step(y0 + 0.01))
    fast = ctrl.fast()
    assert isinstance(fast, ControllerStep)
    out = ctrl.compute(0.0, Q0, np.zeros(arm.n), ctrl.reset())
    np.testing.assert_array_equal(fast.step(0.0, Q0, np.zeros(arm.n)), out.tau)


def test_fast_chain_without_casadi_steps_compute(monkeypatch, capsys):
    from passivearm.errors import MissingDependencyError
    from passivearm.model.symbolic import chain as gen

    def missing(arm, coords):
        raise MissingDependencyError("casadi is not installed: pip install 'passivearm[codegen]'")

    monkeypatch.setattr(gen, "chain_terms", missing)
    monkeypatch.setenv("PASSIVEARM_COMPILE_NOTICE", "1")
    arm = load_urdf(path("spatial6_failed.urdf"))
    ctrl = CouplingController(arm, NAMES, reference=Step(arm.coordinates(NAMES).value(Q0)))
    fast = ctrl.fast()
    assert isinstance(fast, ControllerStep)
    assert "no compiled chain step (casadi is not installed" in capsys.readouterr().err
