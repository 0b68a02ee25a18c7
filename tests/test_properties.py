"""Property tests (hypothesis): over random planar arms (n = 2-4), states (near and on the
singular sets too), gains, policies and thresholds, the controller returns a finite torque
within the stated bound (docs/control.md, "Torque bound") or raises a PassiveArmError; never
another exception, never NaN. Every CLI error exits 2 with one line.
"""

import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import passivearm as pa  # noqa: E402
from passivearm.control.law import torque_bound  # noqa: E402
from passivearm.errors import PassiveArmError  # noqa: E402

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

angles = st.one_of(
    st.floats(-math.pi, math.pi, allow_nan=False),
    st.sampled_from([0.0, 1e-300, 1e-12, -1e-9, math.pi, -math.pi, math.pi / 2, 1e-310]))
speeds = st.one_of(st.floats(-20.0, 20.0, allow_nan=False),
                   st.sampled_from([0.0, 1e-12, 100.0]))


@st.composite
def arms(draw):
    n = draw(st.integers(2, 4))
    pos = st.floats(0.05, 3.0)
    masses = [draw(pos) for _ in range(n)]
    lengths = [draw(st.floats(0.05, 1.5)) for _ in range(n)]
    npass = draw(st.integers(1, n - 1))
    passive = sorted(draw(st.permutations(range(n)))[:npass])
    gravity = draw(st.sampled_from([(0.0, 0.0), (0.0, -9.81)]))
    limit = draw(st.one_of(st.none(), st.floats(0.5, 200.0)))
    arm = pa.PlanarArm(masses, lengths, passive=passive, gravity=gravity,
                       rotor_inertia=draw(st.floats(0.0, 0.5)),
                       viscous=draw(st.floats(0.0, 3.0)), torque_limit=limit)
    r = n - npass
    pool = ["x", "y", "r", "theta"] + list(arm.joint_names) + [
        f"link{k + 1}.angle" for k in range(n)]
    controlled = draw(st.permutations(pool))[:r]
    return arm, controlled


policies = st.builds(
    pa.SingularityPolicy, mode=st.sampled_from(["raise", "damped", "saturate"]),
    threshold=st.one_of(st.floats(0.0, 0.5), st.sampled_from([0.0, 1e-3])),
    damping=st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 0.05])))


def _check(arm, ctrl, t, q, qd, memory):
    try:
        tau, _, mu = ctrl.compute(t, q, qd, memory)
    except PassiveArmError:
        return None
    assert tau.shape == (arm.actuation.r,)
    assert np.all(np.isfinite(tau)), tau
    M = arm.mass_matrix(q)
    bound = torque_bound(M, arm.actuation.torque_limit_array)
    assert np.all(np.abs(tau) <= bound * (1 + 1e-9) + 1e-12), (tau, bound)
    if ctrl.policy.mode == "saturate":
        lim = np.where(np.isfinite(arm.actuation.torque_limit_array),
                       arm.actuation.torque_limit_array, bound)
        assert np.all(np.abs(tau) <= lim * (1 + 1e-12)), (tau, lim)
    assert math.isfinite(mu) and -1.0 <= mu <= 1.0
    return tau


@SETTINGS
@given(arms(), policies, st.floats(0.1, 200.0), st.data())
def test_the_controller_returns_a_bounded_finite_torque_or_a_passivearm_error(
        arm_ctrl, policy, omega, data):
    arm, controlled = arm_ctrl
    n, r = arm.n, arm.actuation.r
    try:
        coords = arm.coordinates(controlled)
        q0 = np.array([data.draw(angles) for _ in range(n)])
        target = coords.value(q0) + np.array(
            [data.draw(st.floats(-0.2, 0.2)) for _ in range(r)])
        ctrl = pa.CouplingController(arm, controlled, reference=pa.Step(target),
                                     gains=pa.PIDGains.critically_damped(omega, r),
                                     policy=policy)
    except PassiveArmError:
        return
    memory = ctrl.reset()
    for t in (0.0, data.draw(st.sampled_from([1e-3, 1.0, 1e6, 1e300]))):
        q = np.array([data.draw(angles) for _ in range(n)])
        qd = np.array([data.draw(speeds) for _ in range(n)])
        _check(arm, ctrl, t, q, qd, memory)
        try:
            memory = ctrl.compute(t, q, qd, memory)[1]
        except PassiveArmError:
            memory = ctrl.reset()


@SETTINGS
@given(policies, st.sampled_from(["x", "y", "r"]), st.floats(1e-300, 1e-3),
       st.floats(-3.0, 3.0), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0),
       st.one_of(st.none(), st.floats(1.0, 100.0)))
def test_near_the_stretched_arm_every_policy_bounds_the_torque(policy, coord, psi, phi, w1,
                                                              w2, limit):
    """The trial's defect 2: psi -> 0 with x, y or r controlled (a vanishing Jacobian row)."""
    arm = pa.paper_arm(torque_limit=limit)
    ctrl = pa.CouplingController(arm, [coord], reference=pa.Step(
        arm.coordinates([coord]).value(np.array([phi, 0.3]))), policy=policy)
    for s in (psi, -psi):
        _check(arm, ctrl, 0.0, np.array([phi, s]), np.array([w1, w2]), ctrl.reset())


def test_the_trials_reproduction_is_bounded():
    arm = pa.paper_arm()
    c = pa.CouplingController(arm, ["r"], reference=pa.Step([0.59]),
                              policy=pa.SingularityPolicy("damped"))
    tau, _, mu = c.compute(0.0, np.array([0.7, 1e-12]), np.array([0.3, -0.2]), c.reset())
    assert abs(mu) < 1e-3
    assert np.all(np.abs(tau) <= torque_bound(arm.mass_matrix([0.7, 1e-12]),
                                              arm.actuation.torque_limit_array))
    raising = pa.CouplingController(arm, ["r"], reference=pa.Step([0.59]))
    with pytest.raises(pa.DynamicSingularityError):
        raising.compute(0.0, np.array([0.7, 1e-12]), np.array([0.3, -0.2]), c.reset())


# -- CLI: every error exits 2 with one line --------------------------------------------------
values = st.one_of(
    st.integers(-10**400, 10**400), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5), st.booleans(), st.lists(st.floats(-1e3, 1e3), max_size=3),
    st.sampled_from([0, 1, -1, 1e-324, 1e308, [0.0], [1e200], "raise", "y"]))
KEYS = [("control", "omega"), ("control", "threshold"), ("control", "damping"),
        ("control", "policy"), ("control", "controlled"), ("control", "kp"),
        ("simulation", "dt"), ("simulation", "substeps"), ("simulation", "integrator_dt"),
        ("simulation", "duration"), ("arm", "torque_limit"), ("arm", "passive"),
        ("initial", "tip"), ("initial", "qd"), ("reference", "target"), ("reference", "t0")]


def _toml_value(v):
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == math.inf else "-inf" if v == -math.inf
                                     else repr(v))
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return json.dumps(v)
    return str(v)


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.sampled_from(KEYS), values)
def test_scenario_cli_errors_exit_2_with_one_line(tmp_path, capsys, key, value):
    from passivearm.cli import main

    table = {"arm": {"model": '"paper"'}, "initial": {"tip": "[0.4, 0.0]"},
             "control": {"controlled": '["y"]', "policy": '"damped"'},
             "reference": {"type": '"step"', "target": "[0.05]"},
             "simulation": {"duration": "0.02", "dt": "0.001"}}
    table[key[0]][key[1]] = _toml_value(value)
    text = "\n".join(f"[{s}]\n" + "\n".join(f"{k} = {v}" for k, v in kv.items())
                     for s, kv in table.items())
    p = tmp_path / "h.toml"
    p.write_text(text)
    rc = main(["simulate", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc in (0, 1, 2), err
    if rc == 2:
        assert err.count("\n") == 0 and err.startswith("passivearm: error:"), err
