"""CompiledStep and CompiledLaw give the readable API's numbers to 1e-12 on random states on
both backends (the exported C in a CPython extension, and the generated straight-line numba
kernels), including the cases the straight-line law hands to the readable law kernel (below
the threshold, damped policy, locked brakes); results are fresh values, bad input raises the
specific error, objects keep separate memory, and without a C compiler "auto" falls back to
numba with a notice."""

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
from passivearm.errors import (
    ConfigError,
    DynamicSingularityError,
    InputError,
    NonFiniteError,
    UnboundedTorqueError,
)
from passivearm.model.planar import PlanarArm, paper_arm

RTOL = 1e-12


def _c_available():
    import importlib.util
    import sysconfig
    from pathlib import Path

    from passivearm.csource.build import compiler

    return (compiler() is not None and importlib.util.find_spec("casadi") is not None
            and (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file())


BACKENDS = [pytest.param("c", marks=pytest.mark.skipif(not _c_available(),
                                                       reason="no C compiler, Python.h or "
                                                              "CasADi")),
            "numba"]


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


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("make,names,ref,kw", CASES)
def test_compiled_law_equals_readable_law_on_random_states(make, names, ref, kw, backend):
    arm = make()
    ctrl = CouplingController(arm, names, reference=ref, **kw)
    law = CompiledLaw(ctrl, backend=backend)
    assert law.backend == backend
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


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("make,names,ref,kw", CASES)
def test_compiled_step_equals_readable_step_along_a_trajectory(make, names, ref, kw, backend):
    arm = make()
    ctrl = CouplingController(arm, names, reference=ref, **kw)
    step = CompiledStep(ctrl, backend=backend)
    assert step.backend == backend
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_results_are_fresh_values_and_errors_are_raised(backend):
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    law, step = ctrl.compiled_law(backend=backend), ctrl.compiled_step(backend=backend)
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
    # a finite state whose terms overflow (qd^2 beyond the float range): the readable law's
    # stop (a torque that is not finite), said as such
    big = np.array([1e300, 1e300])
    with pytest.raises(UnboundedTorqueError, match="not finite"):
        law(q1, big, np.array([1.0]))
    with pytest.raises(UnboundedTorqueError, match="too large for the model's terms"):
        ctrl.compute(0.0, q1, big, ctrl.reset())
    damped = CouplingController(arm, ["y"], reference=Step([0.05]),
                                policy=SingularityPolicy("damped"))
    with pytest.raises(NonFiniteError, match="too large for the model's terms"):
        damped.compiled_law(backend=backend)(q1, big, np.array([1.0]))  # qdd not finite
    with pytest.raises(ConfigError, match="controller.fast"):  # radius: not generated
        CompiledLaw(CouplingController(arm, ["r"], reference=Step([0.4])))
    with pytest.raises(ConfigError):
        law.set_locked([True])


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_steps_keep_separate_memory_and_reset_loads_one(backend):
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]),
                              gains=PIDGains.critically_damped(10.0, 1))
    a, b = ctrl.compiled_step(backend=backend), ctrl.compiled_step(backend=backend)
    q, qd = arm.inverse_kinematics(0.4, 0.0), np.array([0.1, -0.2])
    for k in range(5):
        a(k * 1e-3, q, qd)
    assert b.memory.t_prev != b.memory.t_prev and np.all(b.memory.integral == 0.0)
    assert a.memory.t_prev == 4e-3 and a.memory.integral[0] != 0.0
    # b loaded with a's memory continues exactly as a does
    b.reset(a.memory)
    a.saturated = b.saturated = False
    assert a(5e-3, q, qd) == b(5e-3, q, qd)
    _close(a.memory.integral, b.memory.integral)
    assert a.measure == b.measure == pytest.approx(
        ctrl.compute(5e-3, q, qd, ctrl.reset())[2], rel=RTOL)
    # the anti-windup flag of one object freezes its own integral only
    z = a.memory.integral.copy()
    a.saturated = True
    a(6e-3, q, qd)
    b(6e-3, q, qd)
    assert np.all(a.memory.integral == z) and np.any(b.memory.integral != z)
    assert a.saturated and not b.saturated
    with pytest.raises(ConfigError, match="motor"):
        a.reset(type(a.memory)(np.zeros(3), 0.0))
    # pickling keeps the backend and the brakes
    import pickle

    law = ctrl.compiled_law(backend=backend)
    law.set_locked([False, True])
    again = pickle.loads(pickle.dumps(law))
    assert again.backend == backend and list(again.locked) == [False, True]
    assert again(q, qd, np.array([1.0])) == law(q, qd, np.array([1.0]))


@pytest.mark.parametrize("backend", BACKENDS)
def test_raise_policy_at_a_singular_state_and_beyond_the_torque_bound(backend):
    arm = paper_arm(torque_limit=40.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]),
                              policy=SingularityPolicy("raise", threshold=0.05))
    step, law = ctrl.compiled_step(backend=backend), ctrl.compiled_law(backend=backend)
    qd = np.zeros(2)
    torque_state = singular_state = None
    for psi in np.linspace(-3.1, 3.1, 621):  # towards psi = +-pi/2: y singular
        q = np.array([0.3, psi])
        try:
            ctrl.compute(0.0, q, qd, ctrl.reset())
        except UnboundedTorqueError:
            torque_state = q if torque_state is None else torque_state
        except DynamicSingularityError:
            singular_state = q
            break
    assert singular_state is not None
    with pytest.raises(DynamicSingularityError) as e:
        step(0.0, singular_state, qd)
    assert not isinstance(e.value, UnboundedTorqueError)
    if backend == "c":  # the C backend also reports the measure
        assert abs(e.value.measure) < 0.05
    assert abs(step.measure) < 0.05
    with pytest.raises(DynamicSingularityError):
        law(singular_state, qd, np.array([1.0]))
    if torque_state is not None:
        step.reset()
        with pytest.raises(UnboundedTorqueError):
            step(0.0, torque_state, qd)


def test_bad_input_raises_the_specific_error_on_the_c_backend():
    if not _c_available():
        pytest.skip("no C compiler, Python.h or CasADi")
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    law, step = ctrl.compiled_law(backend="c"), ctrl.compiled_step(backend="c")
    q, qd, ydd = arm.inverse_kinematics(0.4, 0.0), np.array([0.1, 0.2]), np.array([1.0])
    want = law(q, qd, ydd)
    # tuples, lists, strided and read-only arrays give the same numbers
    ro = q.copy()
    ro.flags.writeable = False
    assert law(tuple(q), list(qd), [1.0]) == want == law(ro, np.repeat(qd, 2)[::2], ydd)
    for args, match in [((q[:1], qd, ydd), r"q must have shape \(2,\), got \(1,\)"),
                        ((q, [0.1, 0.2, 0.3], ydd), "qd must have 2 value"),
                        ((q.astype(np.float32), qd, ydd), "q must hold float64"),
                        ((q, qd, np.array([1])), "ydd must hold float64"),
                        ((q, qd, ydd.reshape(1, 1)), "2-dimensional"),
                        (("ab", qd, ydd), "q must be a float64 array"),
                        ((q, (0.1, "x"), ydd), r"qd\[1\] must be a real number"),
                        ((q, qd), "law takes")]:
        with pytest.raises(InputError, match=match):
            law(*args)
    with pytest.raises(InputError, match="t must be a real number"):
        step("now", q, qd)
    for bad in ((np.array([np.nan, 0.1]), qd, ydd), (q, qd, np.array([np.inf])),
                (q, [0.0, np.nan], ydd)):
        with pytest.raises(NonFiniteError):
            law(*bad)
    memory = step.memory
    with pytest.raises(NonFiniteError):
        step(0.0, q, np.array([np.nan, 0.0]))
    assert step.memory.t_prev != step.memory.t_prev and memory.t_prev != memory.t_prev
    with pytest.raises(NonFiniteError):
        step(float("nan"), q, qd)
    assert law(q, qd, ydd) == want  # nothing stuck after the errors


def test_auto_falls_back_to_numba_with_a_notice_without_a_compiler(monkeypatch, capsys):
    import passivearm.control.compiled as compiled
    import passivearm.csource.build as build

    monkeypatch.setattr(build, "compiler", lambda: None)
    monkeypatch.setattr(compiled, "_noticed", set())
    monkeypatch.delenv("PASSIVEARM_COMPILE_NOTICE", raising=False)
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    law = ctrl.compiled_law()
    step = ctrl.compiled_step()
    assert law.backend == step.backend == "numba"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("no C compiler" in line and "numba" in line for line in err)
    q, qd = arm.inverse_kinematics(0.4, 0.0), np.zeros(2)
    tau_r, qdd_r, mu_r = readable_law(ctrl, q, qd, np.array([1.0]))
    tau, qdd, mu = law(q, qd, np.array([1.0]))
    _close(tau, tau_r)
    _close(qdd, qdd_r)
    ctrl.compiled_law()  # the notice once per process and reason
    assert capsys.readouterr().err == ""
    with pytest.raises(ConfigError, match="no C compiler"):  # "c" insists
        ctrl.compiled_law(backend="c")
    with pytest.raises(ConfigError, match="backend 'fortran'"):
        ctrl.compiled_law(backend="fortran")


def test_auto_falls_back_when_the_build_cache_is_not_writable(tmp_path, monkeypatch, capsys):
    import passivearm.control.compiled as compiled

    if not _c_available():
        pytest.skip("no C compiler, Python.h or CasADi")
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("PASSIVEARM_C_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(compiled, "_noticed", set())
    monkeypatch.delenv("PASSIVEARM_COMPILE_NOTICE", raising=False)
    ctrl = CouplingController(paper_arm(), ["y"], reference=Step([0.05]))
    assert ctrl.compiled_step().backend == "numba"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "PASSIVEARM_C_CACHE" in err[0] and "numba" in err[0]


@pytest.mark.parametrize("backend", BACKENDS)
def test_step_with_a_locked_brake_equals_compute(backend):
    arm = paper_arm()  # joint 2 passive, with a brake
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    step = ctrl.compiled_step(locked=[False, True], backend=backend)
    q, qd, memory = arm.inverse_kinematics(0.4, 0.0), np.array([0.1, 0.2]), ctrl.reset()
    for k in range(20):
        tau_r, memory, mu_r = ctrl.compute(k * 1e-3, q, qd, memory, [False, True])
        tau, mu = step(k * 1e-3, q, qd)
        _close(tau, tau_r)
        assert mu == pytest.approx(mu_r, rel=RTOL)
        q = q + 1e-3 * qd
    step.set_locked([False, False])
    assert step(0.02, q, qd)[0] != tuple(ctrl.compute(0.02, q, qd, memory, [False, True])[0])


def test_a_cache_hit_calls_no_casadi_and_the_key_follows_the_controller(monkeypatch):
    """The C backend's cache key comes from the controller's data: a second compiled_law()
    of an equal controller renders nothing and calls no CasADi function (the renderer, the
    symbolic model and CasADi's Function raise here), with the same numbers; a controller
    that differs in a gain, a parameter, the policy or the coordinates gets another key."""
    import casadi

    import passivearm.csource.extension as native
    import passivearm.csource.render as render
    import passivearm.model.symbolic.model as symbolic
    from passivearm.control.compiled import controller_spec

    if not _c_available():
        pytest.skip("no C compiler, Python.h or CasADi")

    def make(**kw):
        arm = paper_arm(torque_limit=kw.pop("torque_limit", 40.0))
        return CouplingController(arm, kw.pop("names", ["y"]), reference=Step([0.05]), **kw)

    q, qd, ydd = paper_arm().inverse_kinematics(0.4, 0.0), np.array([0.3, -0.2]), np.ones(1)
    want = make().compiled_law(backend="c")(q, qd, ydd)

    def boom(*a, **k):
        raise AssertionError("a cache hit rendered C or called CasADi")

    for mod, name in ((render, "render"), (render, "terms_c"), (native, "extension_source"),
                      (symbolic, "symbolic_arm"), (casadi, "Function"),
                      (casadi.SX, "sym")):
        monkeypatch.setattr(mod, name, boom)
    law = make().compiled_law(backend="c")  # an equal controller: a new object
    assert law.backend == "c" and law(q, qd, ydd) == want
    assert make().compiled_step(backend="c").backend == "c"
    def key(c):
        return native.cache_key(controller_spec(c), c.arm, c.coords)

    assert key(make()) == key(make())
    others = [make(gains=PIDGains(kp=50.0, kv=14.0, ki=0.0)), make(torque_limit=30.0),
              make(policy=SingularityPolicy("damped")), make(names=["x"])]
    keys = {key(c) for c in others}
    assert key(make()) not in keys and len(keys) == len(others)
