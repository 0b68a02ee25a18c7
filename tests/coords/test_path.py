"""Path coordinates: values, J and Jdot qd against finite differences; d = 0 tracking."""

import numpy as np
import pytest

from passivearm import CouplingController, PlanarArm, paper_arm, simulate
from passivearm.coords.path import Circle, Line, PathCoordinates, Polyline
from passivearm.errors import ConfigError, UnknownNameError

PATHS = [Line((0.1, -0.2), (0.5, 0.3)), Circle((0.05, 0.1), 0.25, start=0.3),
         Polyline([(0.45, -0.3), (0.35, 0.0), (0.45, 0.3), (0.0, 0.5)])]


@pytest.fixture
def arm3():
    return PlanarArm([1.0, 2.0, 0.5], [0.4, 0.3, 0.25], passive=[2])


@pytest.mark.parametrize("path", PATHS, ids=["line", "circle", "polyline"])
def test_jacobian_and_jdot_qd_match_finite_differences(arm3, path):
    coords = PathCoordinates(arm3, path)
    rng = np.random.default_rng(7)
    h = 1e-6
    checked = 0
    for _ in range(30):
        q = rng.uniform(-np.pi, np.pi, 3)
        qd = rng.uniform(-2, 2, 3)
        if isinstance(path, Polyline):  # stay away from a switch of the nearest segment
            segs = {path.segment(arm3.tip(q + dq)) for dq in np.linspace(-3e-3, 3e-3, 7)[
                :, None] * np.ones(3)}
            if len(segs) > 1:
                continue
        p, J, a = coords.evaluate(q, qd)
        Jfd = np.column_stack([(coords.value(q + h * e) - coords.value(q - h * e)) / (2 * h)
                               for e in np.eye(3)])
        if np.abs(Jfd).max() > 1e3:  # s wrapped around the circle between the two points
            continue
        np.testing.assert_allclose(J, Jfd, atol=1e-7)
        Jp = coords.evaluate(q + h * qd, qd)[1]
        Jm = coords.evaluate(q - h * qd, qd)[1]
        np.testing.assert_allclose(a, (Jp - Jm) @ qd / (2 * h), atol=1e-6)
        # pdd = J qdd + Jdot qd: second difference along a curved joint path
        qdd = rng.uniform(-3, 3, 3)

        def c_of(t, q=q, qd=qd, qdd=qdd):
            return coords.value(q + qd * t + 0.5 * qdd * t * t)

        hh = 1e-4
        pdd_fd = (c_of(hh) - 2 * c_of(0.0) + c_of(-hh)) / hh**2
        np.testing.assert_allclose(J @ qdd + a, pdd_fd, atol=2e-5)
        checked += 1
    assert checked >= 15


def test_values_are_arc_length_and_signed_distance():
    arm = paper_arm()
    line = Line((0.0, 0.1), (1.0, 0.1))
    q = arm.inverse_kinematics(0.4, 0.3)
    s, d = PathCoordinates(arm, line).value(q)
    assert s == pytest.approx(0.4) and d == pytest.approx(0.2)  # left of +x travel
    circ = Circle((0.0, 0.0), 0.5, start=0.0)
    q = arm.inverse_kinematics(0.0, 0.4)
    s, d = PathCoordinates(arm, circ).value(q)
    assert s == pytest.approx(0.5 * np.pi / 2) and d == pytest.approx(0.1)  # inside
    poly = Polyline([(0.0, 0.0), (0.3, 0.0), (0.3, 0.4)])
    q = arm.inverse_kinematics(0.25, 0.2)
    s, d = PathCoordinates(arm, poly).value(q)
    assert s == pytest.approx(0.3 + 0.2) and d == pytest.approx(0.05)


def test_names_subset_and_bad_input():
    arm = paper_arm()
    pc = PathCoordinates(arm, PATHS[0], names=("d",))
    assert pc.names == ("d",) and len(pc) == 1
    assert pc.subset(["s", "d"]).names == ("s", "d")
    with pytest.raises(UnknownNameError):
        PathCoordinates(arm, PATHS[0], names=("x",))
    with pytest.raises(ConfigError):
        Line((0, 0), (0, 0))
    with pytest.raises(ConfigError):
        Polyline([(0, 0)])


def test_controlling_d_keeps_the_tip_on_a_line():
    """One motor controls d = 0 on a line through the start; the tip drifts along the line
    (s moves by the coupling) while |d| stays at the level of the sampling error."""
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=+1)
    # a line through the start tip, tilted; give the arm an initial velocity along the line
    line = Line((0.4, 0.0), (0.4 + np.cos(0.6), np.sin(0.6)))
    coords = PathCoordinates(arm, line, names=("d",))
    ctrl = CouplingController(arm, coords, reference=lambda t: (np.zeros(1), np.zeros(1),
                                                                 np.zeros(1)))
    J = PathCoordinates(arm, line).jacobian(q0)
    qd0 = np.linalg.solve(J, [0.05, 0.0])  # 5 cm/s along the line, 0 across
    res = simulate(arm, ctrl, q0=q0, qd0=qd0, duration=1.0)
    s_d = np.array([PathCoordinates(arm, line).value(q) for q in res.q])
    assert np.abs(s_d[:, 0]).max() > 0.01  # it moved along the path
    assert np.abs(s_d[:, 1]).max() < 1e-6  # and stayed on it
