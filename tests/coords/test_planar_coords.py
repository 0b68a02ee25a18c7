"""Operational coordinates: J and Jdot qd against finite differences, for every kind."""

import numpy as np
import pytest

from passivearm import PlanarArm, UnknownNameError, paper_arm

NAMES = ["x", "y", "r", "theta", "q2", "link2.angle", "link3.angle"]


@pytest.fixture
def arm():
    return PlanarArm([1.0, 2.0, 0.5], [0.4, 0.3, 0.25], passive=[2])


def test_jacobian_and_jdot_qd_match_finite_differences(arm):
    coords = arm.coordinates(NAMES)
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 3)
        qd = rng.uniform(-2, 2, 3)
        p, J, a = coords.evaluate(q, qd)
        Jfd = np.column_stack([(coords.value(q + h * e) - coords.value(q - h * e)) / (2 * h)
                               for e in np.eye(3)])
        Jfd[3] = np.column_stack([np.angle(np.exp(1j * (
            coords.value(q + h * e)[3] - coords.value(q - h * e)[3]))) / (2 * h)
            for e in np.eye(3)])
        np.testing.assert_allclose(J, Jfd, atol=1e-8)
        # Jdot qd = d/dt (J(q(t))) qd along q(t) = q + t qd
        Jp = coords.evaluate(q + h * qd, qd)[1]
        Jm = coords.evaluate(q - h * qd, qd)[1]
        np.testing.assert_allclose(a, (Jp - Jm) @ qd / (2 * h), atol=1e-7)


def test_values(arm):
    q = np.array([0.3, -0.2, 0.9])
    p = arm.coordinates(NAMES).value(q)
    tip = arm.tip(q)
    np.testing.assert_allclose(p[:2], tip, atol=1e-15)
    assert p[2] == pytest.approx(np.hypot(*tip))
    assert p[3] == pytest.approx(np.arctan2(tip[1], tip[0]))
    assert p[4] == pytest.approx(-0.2)
    assert p[5] == pytest.approx(0.1) and p[6] == pytest.approx(1.0)


def test_unknown_coordinate_names_the_choices():
    with pytest.raises(UnknownNameError, match="'z'.*'x', 'y'"):
        paper_arm().coordinates(["z"])
