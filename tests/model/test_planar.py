"""The closed-form planar family: paper formulas term by term, SPD inertia, Lagrangian
consistency of b with M and V, and bad input."""

import numpy as np
import pytest

from passivearm import ModelError, NonFiniteError, PlanarArm, UnknownNameError, paper_arm
from passivearm.errors import ActuationError, InputError, UnreachableError

PAPER = dict(m1=2.0, m2=1.0, L=0.3, D1=2.2, J_M=0.24)


def paper_formulas(q, qd):
    """docs/method.md section 6, written out."""
    m1, m2, L, D1, JM = (PAPER[k] for k in ("m1", "m2", "L", "D1", "J_M"))
    _, psi = q
    phid, psid = qd
    M11 = m1 * L**2 / 3 + 4 / 3 * m2 * L**2 + m2 * L**2 * np.cos(psi) + JM
    M12 = m2 * L**2 / 3 + 0.5 * m2 * L**2 * np.cos(psi)
    M22 = m2 * L**2 / 3
    b1 = (-m2 * L**2 * np.sin(psi) * phid * psid - 0.5 * m2 * L**2 * np.sin(psi) * psid**2
          + D1 * phid)
    b2 = 0.5 * m2 * L**2 * np.sin(psi) * phid**2
    return np.array([[M11, M12], [M12, M22]]), np.array([b1, b2])


def random_arm(rng, n, gravity=True):
    return PlanarArm(rng.uniform(0.5, 3, n), rng.uniform(0.2, 0.6, n),
                     com=rng.uniform(0.05, 0.2, n), inertia=rng.uniform(0.001, 0.05, n),
                     rotor_inertia=rng.uniform(0, 0.1, n),
                     gravity=(0.0, -9.81) if gravity else (0.0, 0.0),
                     passive=[n - 1])


def test_paper_arm_equals_paper_formulas_term_by_term():
    arm = paper_arm()
    rng = np.random.default_rng(1)
    for _ in range(500):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-5, 5, 2)
        M, b = arm.mass_and_bias(q, qd)
        Mp, bp = paper_formulas(q, qd)
        np.testing.assert_allclose(M, Mp, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(b, bp, rtol=1e-12, atol=1e-14)
    assert arm.joint_names == ("phi", "psi")
    assert arm.actuation.active == (0,) and arm.actuation.passive == (1,)
    assert arm.actuation.brakes == (1,)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_mass_matrix_symmetric_positive_definite(n):
    rng = np.random.default_rng(n)
    arm = random_arm(rng, n) if n > 1 else PlanarArm([1.0], [0.5])
    for _ in range(50):
        M = arm.mass_matrix(rng.uniform(-np.pi, np.pi, n))
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0


def test_bias_is_lagrangian_of_mass_matrix_and_potential():
    """b(q, qd) - friction = C(q, qd) qd + dV/dq with Christoffel symbols of M (finite
    differences): an independent derivation of the Coriolis and gravity terms."""
    rng = np.random.default_rng(7)
    arm = random_arm(rng, 4)
    n, h = arm.n, 1e-6
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, n)
        qd = rng.uniform(-3, 3, n)
        dM = np.empty((n, n, n))  # dM[:, :, k] = dM/dq_k
        dV = np.empty(n)
        for k in range(n):
            e = np.zeros(n)
            e[k] = h
            dM[:, :, k] = (arm.mass_matrix(q + e) - arm.mass_matrix(q - e)) / (2 * h)
            dV[k] = (arm.potential_energy(q + e) - arm.potential_energy(q - e)) / (2 * h)
        c = np.einsum("ijk,j,k->i", dM, qd, qd) - 0.5 * np.einsum("jki,j,k->i", dM, qd, qd)
        np.testing.assert_allclose(arm.bias(q, qd), c + dV, rtol=1e-7, atol=1e-7)


def test_friction_terms():
    arm = PlanarArm([1, 1], [0.3, 0.3], viscous=[0.5, 0.1], coulomb=[0.2, 0.3])
    q, qd = np.array([0.1, 0.2]), np.array([2.0, -1.0])
    frictionless = PlanarArm([1, 1], [0.3, 0.3])
    d = arm.bias(q, qd) - frictionless.bias(q, qd)
    np.testing.assert_allclose(d, [0.5 * 2 + 0.2, 0.1 * -1 - 0.3], rtol=1e-14)


def test_inverse_kinematics_both_branches_reach_the_target():
    arm = paper_arm()
    for branch in (+1, -1):
        q = arm.inverse_kinematics(0.4, 0.0, branch=branch)
        np.testing.assert_allclose(arm.tip(q), [0.4, 0.0], atol=1e-15)
        assert np.degrees(q[1]) == pytest.approx(branch * 96.37937, abs=1e-4)
    with pytest.raises(UnreachableError, match="outside the workspace"):
        arm.inverse_kinematics(0.7, 0.0)


@pytest.mark.parametrize("kwargs, err, match", [
    (dict(masses=[1, -1], lengths=[1, 1]), ModelError, "masses must be positive"),
    (dict(masses=[1, 1], lengths=[1, 0]), ModelError, "lengths must be positive"),
    (dict(masses=[1, np.nan], lengths=[1, 1]), NonFiniteError, "finite"),
    (dict(masses=[1, 1], lengths=[1, 1], passive=["elbow"]), UnknownNameError, "elbow"),
    (dict(masses=[1, 1], lengths=[1, 1], passive=[0, 1]), ActuationError, "active joint"),
    (dict(masses=[1, 1], lengths=[1, 1], gravity=(0, 0, -9.8)), ModelError, "2-vector"),
])
def test_bad_parameters_raise_specific_errors(kwargs, err, match):
    masses = kwargs.pop("masses")
    lengths = kwargs.pop("lengths")
    with pytest.raises(err, match=match):
        PlanarArm(masses, lengths, **kwargs)


def test_non_finite_state_is_rejected():
    with pytest.raises(NonFiniteError, match="not finite"):
        paper_arm().mass_and_bias([0.0, np.nan], [0.0, 0.0])
    with pytest.raises(InputError, match=r"shape \(3,\); it must have shape \(2,\)"):
        paper_arm().mass_matrix([0.0, 0.0, 0.0])


def test_brake_on_active_joint_rejected():
    with pytest.raises(ActuationError, match="brakes"):
        paper_arm(brakes=["phi"])
