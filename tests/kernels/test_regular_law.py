"""The stacked law's regular case (kernels.law.regular_law_n, the source of the exported
C's and the generated control period's straight lines) is held equal by the general law
(coupling_law_kernel_n): wherever it applies, the general law gives its tau, qdd and mu to
rounding, under every policy and with brakes locked; wherever the general law stops (below
the threshold, a torque beyond its bound) it does not apply."""

import math

import numpy as np
import pytest

from law_problems import random_law_problem
from passivearm.kernels.law import (
    DAMPED,
    OK,
    RAISE,
    SATURATE,
    coupling_law_kernel,
    regular_law_n,
)
from passivearm.model.planar import paper_arm


@pytest.mark.parametrize("policy", [RAISE, DAMPED, SATURATE])
def test_the_general_law_gives_the_regular_case(policy):
    rng = np.random.default_rng(policy)
    taken = stopped = 0
    for trial in range(600):
        n = 2 + trial % 2
        r = 1 + trial % n
        M, b, Jy, ay, ydd, jscale, passive, active, locked = random_law_problem(
            rng, n, r, diag=0.05, floor_row=trial % 5 == 0)  # every fifth: a row at its floor
        tau_max = rng.uniform(0.5, 20.0, r) if trial % 3 else np.full(r, math.inf)
        threshold = 0.05
        tau, qdd, A = np.zeros(r), np.zeros(n), np.zeros((n, n))
        mu, ok = regular_law_n(n, M, b, Jy, ay, ydd, active, passive, locked, jscale, policy,
                               threshold, tau_max, tau, qdd, A)
        tau_g, qdd_g = np.zeros(r), np.zeros(n)
        mu_g, status = coupling_law_kernel(M, b, Jy, ay, ydd, active, passive, locked, jscale,
                                           policy, threshold, 0.05, tau_max, tau_g, qdd_g,
                                           np.zeros((n, n)), np.zeros((n, n)), np.zeros(n))
        assert abs(mu - mu_g) <= 1e-12, (trial, mu, mu_g)
        if ok:
            taken += 1
            assert status == OK
            scale = max(1.0, float(np.max(np.abs(tau_g))))
            cond = max(1.0, 1e-2 / abs(mu))
            np.testing.assert_allclose(tau, tau_g, rtol=0, atol=1e-11 * scale * cond)
            np.testing.assert_allclose(M @ qdd, M @ qdd_g, rtol=0, atol=1e-11 * scale * cond)
        elif policy == RAISE:
            stopped += status != OK
    assert taken >= 300, taken
    if policy == RAISE:
        assert stopped >= 20, stopped


def test_the_regular_case_on_the_paper_arm():
    """On the paper arm's own M, b, J_y (the tip's y), the case gives the law: the passive
    row's equation holds, the controlled coordinate gets ydd, tau = M_a qdd + b_a; with the
    threshold above |mu| it does not apply."""
    import passivearm as pa
    from passivearm.control.law import measure_scales

    arm = paper_arm()
    ctrl = pa.CouplingController(arm, ["y"], reference=pa.Step([0.3]))
    a, p = arm.actuation.active[0], arm.actuation.passive[0]
    q, qd = np.array([0.3, 1.0]), np.array([0.2, -0.1])
    M, b = arm.mass_and_bias(q, qd)
    _, Jy, ay = ctrl.coords.evaluate(q, qd)
    out = []
    for threshold in (1e-2, None):
        tau, qdd = np.zeros(1), np.zeros(2)
        th = threshold if threshold is not None else 1.01 * abs(out[0][0])
        mu, ok = regular_law_n(2, M, b, np.ascontiguousarray(Jy), ay, np.array([1.0]),
                               np.array([a], np.int64), np.array([p], np.int64),
                               np.zeros(2, bool), measure_scales(ctrl.coords), RAISE, th,
                               np.full(1, math.inf), tau, qdd, np.zeros((2, 2)))
        out.append((mu, ok))
        if ok:
            np.testing.assert_allclose(M[p] @ qdd + b[p], 0.0, atol=1e-9)
            np.testing.assert_allclose(Jy[0] @ qdd + ay[0], 1.0, atol=1e-9)
            np.testing.assert_allclose(tau[0], M[a] @ qdd + b[a], atol=1e-12)
    assert [ok for _, ok in out] == [True, False]
    assert abs(out[0][0]) > 1e-2
