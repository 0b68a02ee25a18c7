"""CompiledStep and CompiledLaw on URDF and MJCF arms (the exported C of the chain's generated
terms in a CPython extension) give CouplingController.compute's and coupling_law's numbers to
1e-12 on random states, hold the PID memory as compute does along a sequence of calls, honour
locked brakes, and refuse the numba backend (which covers planar arms only) in one line."""

import numpy as np
import pytest

pytest.importorskip("casadi")
pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.control import (  # noqa: E402
    CouplingController,
    SingularityPolicy,
    Step,
    coupling_law,
)
from passivearm.control.compiled import CompiledLaw, CompiledStep  # noqa: E402
from passivearm.control.law import measure_scales  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import ConfigError, DynamicSingularityError  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402


def _c_available():
    import importlib.util
    import sysconfig
    from pathlib import Path

    from passivearm.csource.build import compiler

    return (compiler() is not None and importlib.util.find_spec("casadi") is not None
            and (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file())


def readable_law(ctrl, q, qd, ydd, locked=None):
    M, b = ctrl.arm.mass_and_bias(q, qd)
    _, Jy, ay = ctrl.coords.evaluate(q, qd)
    return coupling_law(M, b, Jy, ay, ydd, passive=ctrl.arm.actuation.passive, locked=locked,
                        policy=ctrl.policy, torque_limit=ctrl.arm.actuation.torque_limit_array,
                        row_scale=measure_scales(ctrl.coords))


pytestmark = pytest.mark.skipif(not _c_available(), reason="no C compiler, Python.h or CasADi")

RTOL = 1e-12
Q0 = [0.2, -0.6, 1.4, 0.1, 0.5, 0.0]
NAMES = ["hand.x", "hand.y", "hand.z", "j4", "j6"]


def _cases():
    return [(lambda: load_urdf(path("spatial6_failed.urdf")), {}),
            (lambda: load_mjcf(path("spatial6_failed.xml")),
             {"policy": SingularityPolicy("damped", threshold=0.05)})]


def _ctrl(make, kw):
    arm = make()
    y0 = arm.coordinates(NAMES).value(np.array(Q0))
    return arm, CouplingController(arm, NAMES, reference=Step(y0 + 0.02), **kw)


def _close(a, b, scale):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.all(np.abs(a - b) <= RTOL * scale * np.maximum(1.0, np.abs(b))), (a, b)


@pytest.mark.parametrize("make,kw", _cases())
def test_compiled_law_and_step_equal_the_readable_controller(make, kw):
    arm, ctrl = _ctrl(make, kw)
    law, step = ctrl.compiled_law(), ctrl.compiled_step()
    assert law.backend == step.backend == "c"
    rng = np.random.default_rng(5)
    checked = 0
    for k in range(200):
        q = np.array(Q0) + rng.normal(0, 0.3, arm.n)
        qd = rng.normal(0, 1.0, arm.n)
        ydd = rng.normal(0, 3.0, ctrl.r)
        locked = np.zeros(arm.n, bool)
        if k % 4 == 3:  # the failed joint's brake held
            locked[arm.actuation.passive[0]] = True
        law.set_locked(locked)
        try:
            tau_r, qdd_r, mu_r = readable_law(ctrl, q, qd, ydd, locked)
        except DynamicSingularityError:
            with pytest.raises(DynamicSingularityError):
                law(q, qd, ydd)
            continue
        tau, qdd, mu = law(q, qd, ydd)
        scale = 1.0 / max(abs(mu_r), 1e-3)  # the solve's rounding grows as 1/|mu|
        _close(tau, tau_r, scale * np.max(np.abs(tau_r)))
        _close(qdd, qdd_r, scale * np.max(np.abs(qdd_r)))
        assert mu == pytest.approx(mu_r, rel=RTOL, abs=1e-14)
        checked += 1
    assert checked > 150
    # the control period along a sequence of calls: the PID memory inside equals compute's
    step.reset()
    memory = ctrl.reset()
    q, qd = np.array(Q0), np.zeros(arm.n)
    for k in range(50):
        t = k * 1e-3
        tau, mu = step(t, q, qd)
        out = ctrl.compute(t, q, qd, memory)
        memory = out.memory
        _close(tau, out.tau, float(np.max(np.abs(out.tau))) / max(abs(out.mu), 1e-3))
        assert mu == pytest.approx(out.mu, rel=1e-12, abs=1e-14)
        q = q + 1e-3 * qd
        qd = qd + 1e-2 * rng.normal(0, 1.0, arm.n)
    np.testing.assert_allclose(step.memory.integral, memory.integral, rtol=1e-12, atol=1e-15)
    assert step.memory.t_prev == memory.t_prev


def test_chains_refuse_the_numba_backend_and_a_wrong_brake_mask():
    arm, ctrl = _ctrl(_cases()[0][0], {})
    with pytest.raises(ConfigError, match="C backend only"):
        CompiledStep(ctrl, backend="numba")
    with pytest.raises(ConfigError, match="shape"):
        CompiledLaw(ctrl, locked=[True])
