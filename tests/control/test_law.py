"""The coupling law: the two forms agree, the commanded acceleration is achieved, the passive
joint gets no torque, and the singularity policies behave."""

import numpy as np
import pytest

from passivearm import PlanarArm, paper_arm
from passivearm.control import (
    SingularityPolicy,
    coupling_law,
    coupling_law_explicit,
    singularity_measure,
)
from passivearm.errors import (
    ActuationError,
    DynamicSingularityError,
    KinematicSingularityError,
    NonFiniteError,
    UnboundedTorqueError,
)
from passivearm.sim import forward_dynamics


def states(arm, rng, count):
    for _ in range(count):
        yield rng.uniform(-np.pi, np.pi, arm.n), rng.uniform(-3, 3, arm.n)


@pytest.mark.parametrize("ctrl", ["y", "x"])
def test_stacked_form_equals_eq8_on_random_states(ctrl):
    arm = paper_arm()
    coords = arm.coordinates(["x", "y"])
    c = coords.index(ctrl)
    rng = np.random.default_rng(0)
    compared = 0
    for q, qd in states(arm, rng, 2000):
        M, b = arm.mass_and_bias(q, qd)
        _, J, a = coords.evaluate(q, qd)
        ydd = rng.uniform(-5, 5, 1)
        try:
            ex = coupling_law_explicit(M, b, J, a, ydd, passive=[1], controlled=[c])
        except (DynamicSingularityError, KinematicSingularityError):
            continue
        if abs(ex.measure) < 1e-3 or abs(np.linalg.det(J)) < 1e-3:
            continue
        try:
            st = coupling_law(M, b, J[[c]], a[[c]], ydd, passive=[1])
        except UnboundedTorqueError:  # beyond the stated bound: the law is not applied
            assert np.any(np.abs(ex.tau) > 300.0)
            continue
        np.testing.assert_allclose(st.tau, ex.tau, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(st.qdd, ex.qdd, rtol=1e-9, atol=1e-9)
        compared += 1
    assert compared > 1500


def test_commanded_acceleration_is_achieved_with_zero_passive_torque():
    """Apply S_a^T tau to the plant: the passive rows get nothing and y accelerates exactly
    as commanded (3-link arm, two motors, controlled tip x and y)."""
    arm = PlanarArm([1.0, 0.8, 0.5], [0.35, 0.3, 0.25], passive=[2],
                    gravity=(0, -9.81), viscous=[0.1, 0.1, 0.02])
    coords = arm.coordinates(["x", "y"])
    rng = np.random.default_rng(5)
    for q, qd in states(arm, rng, 300):
        M, b = arm.mass_and_bias(q, qd)
        _, Jy, ay = coords.evaluate(q, qd)
        ydd = rng.uniform(-3, 3, 2)
        try:
            out = coupling_law(M, b, Jy, ay, ydd, passive=[2])
        except DynamicSingularityError:
            continue
        tau_full = np.zeros(3)
        tau_full[[0, 1]] = out.tau
        assert tau_full[2] == 0.0
        qdd = forward_dynamics(arm, q, qd, tau_full)
        np.testing.assert_allclose(Jy @ qdd + ay, ydd, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(qdd, out.qdd, rtol=1e-9, atol=1e-9)


def on_singular_set(phi):
    """psi on the y-controlled singular set (1/2) cos psi cos(phi+psi) = (1/3) cos phi."""
    from scipy.optimize import brentq

    f = lambda psi: 0.5 * np.cos(psi) * np.cos(phi + psi) - np.cos(phi) / 3  # noqa: E731
    grid = np.linspace(-np.pi, np.pi, 721)
    i = np.flatnonzero(np.sign(f(grid[:-1])) != np.sign(f(grid[1:])))[0]
    return brentq(f, grid[i], grid[i + 1], xtol=1e-15)


def test_measure_vanishes_on_the_closed_form_singular_set():
    arm = paper_arm()
    coords = arm.coordinates(["y"])
    for phi in np.linspace(-1.2, 1.2, 9):
        q = np.array([phi, on_singular_set(phi)])
        M = arm.mass_matrix(q)
        mu = singularity_measure(M, coords.jacobian(q), passive=[1])
        assert abs(mu) < 1e-12
        # and away from it the measure is of order one
        assert abs(singularity_measure(M, coords.jacobian(q + [0, 0.3]), passive=[1])) > 1e-2


def test_singularity_policies():
    arm = paper_arm(torque_limit=30.0)
    coords = arm.coordinates(["y"])
    q = np.array([0.4, on_singular_set(0.4) + 1e-6])
    qd = np.array([0.5, -0.2])
    M, b = arm.mass_and_bias(q, qd)
    _, Jy, ay = coords.evaluate(q, qd)
    with pytest.raises(DynamicSingularityError, match="dynamic singularity") as e:
        coupling_law(M, b, Jy, ay, [1.0], passive=[1])
    assert abs(e.value.measure) < 1e-3
    damped = coupling_law(M, b, Jy, ay, [1.0], passive=[1],
                          policy=SingularityPolicy("damped", threshold=1e-2, damping=0.1))
    assert np.all(np.isfinite(damped.tau)) and abs(damped.tau[0]) < 100
    sat = coupling_law(M, b, Jy, ay, [1e4], passive=[1], torque_limit=[30.0],
                       policy=SingularityPolicy("saturate", threshold=1e-2))
    assert abs(sat.tau[0]) <= 30.0
    # far from the singular set the damped policy is the exact law
    q2 = np.array([0.4, 1.0])
    M, b = arm.mass_and_bias(q2, qd)
    _, Jy, ay = coords.evaluate(q2, qd)
    exact = coupling_law(M, b, Jy, ay, [1.0], passive=[1])
    d = coupling_law(M, b, Jy, ay, [1.0], passive=[1], policy=SingularityPolicy("damped"))
    np.testing.assert_array_equal(exact.tau, d.tau)


def test_damped_torque_is_continuous_across_the_threshold():
    arm = paper_arm()
    coords = arm.coordinates(["y"])
    pol = SingularityPolicy("damped", threshold=0.05, damping=0.05)
    psi0 = on_singular_set(0.4)
    taus, mus = [], []
    for dpsi in np.linspace(1e-4, 0.2, 400):
        q = np.array([0.4, psi0 + dpsi])
        M, b = arm.mass_and_bias(q, np.zeros(2))
        _, Jy, ay = coords.evaluate(q, np.zeros(2))
        out = coupling_law(M, b, Jy, ay, [1.0], passive=[1], policy=pol)
        taus.append(out.tau[0])
        mus.append(out.measure)
    assert np.max(np.abs(np.diff(taus))) < 0.2 * np.max(np.abs(taus))
    assert min(np.abs(mus)) < 0.05 < max(np.abs(mus))


def test_wrong_number_of_controlled_rows():
    arm = paper_arm()
    M, b = arm.mass_and_bias([0.1, 1.0], [0, 0])
    with pytest.raises(ActuationError, match="choose exactly 1"):
        coupling_law(M, b, np.eye(2), np.zeros(2), np.zeros(2), passive=[1])


@pytest.mark.parametrize("policy", ["raise", "damped", "saturate"])
@pytest.mark.parametrize("term", ["M", "b", "J_y", "jdqd_y", "ydd"])
def test_a_term_that_is_not_finite_is_refused_not_passed_on(policy, term):
    """A NaN or inf in any term is a NonFiniteError naming it, under every policy (under
    "damped" it came back as NaN accelerations)."""
    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    M, b = arm.mass_and_bias(q, np.zeros(2))
    _, J, a = arm.coordinates(["y"]).evaluate(q, np.zeros(2))
    terms = {"M": M, "b": b, "J_y": J, "jdqd_y": a, "ydd": np.array([1.0])}
    good = coupling_law(*terms.values(), passive=[1], policy=SingularityPolicy(policy))
    assert np.all(np.isfinite(good.qdd)) and np.all(np.isfinite(good.tau))
    for bad in (np.nan, np.inf):
        t = dict(terms)
        t[term] = np.array(t[term], float).copy()
        t[term].flat[0] = bad
        with pytest.raises(NonFiniteError, match=f"^{term} is not finite"):
            coupling_law(*t.values(), passive=[1], policy=SingularityPolicy(policy))


def test_locked_brake_rows_make_it_computed_torque():
    """With psi locked, controlling phi: tau = M_11 phidd + b_1 (full actuation)."""
    arm = paper_arm()
    q, qd = np.array([0.2, 1.1]), np.array([0.7, 0.0])
    M, b = arm.mass_and_bias(q, qd)
    out = coupling_law(M, b, [[1.0, 0.0]], [0.0], [2.5], passive=[1],
                       locked=np.array([False, True]))
    assert out.tau[0] == pytest.approx(M[0, 0] * 2.5 + b[0], rel=1e-14)
    assert out.qdd[1] == 0.0
