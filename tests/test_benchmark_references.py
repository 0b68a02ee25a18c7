"""The benchmark suite's independent numpy references (benchmarks/reference_numpy.py) give
passivearm's numbers: the benchmark asserts this before it times them, so a reference that
drifts from the documented definitions (docs/method.md section 3: the measure's row scale
max(|J_y|, c)) would stop `python -m benchmarks` rather than be timed. The grid covers the
folded arm (psi near +-pi), where |J_y| falls below c."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.reference_numpy import (  # noqa: E402
    NumpyController,
    NumpyPaperArm,
    measure_grid,
)

from passivearm import CouplingController, Step, paper_arm  # noqa: E402
from passivearm.analysis import measure_grid as pa_grid  # noqa: E402
from passivearm.control import PIDMemory  # noqa: E402
from passivearm.errors import DynamicSingularityError, UnboundedTorqueError  # noqa: E402


def test_numpy_measure_grid_equals_passivearm_including_the_folded_arm():
    q1 = np.linspace(-np.pi, np.pi, 201)
    q2 = np.linspace(-np.pi, np.pi, 201)
    ref = measure_grid(NumpyPaperArm(), "y", q1, q2)
    got = pa_grid(paper_arm(), ["y"], q1, q2, parallel=False)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    # the folded arm is in the grid, and there the row scale is c, not |J_y|
    folded = np.abs(np.abs(q2) - np.pi) < 0.05
    assert np.abs(ref[folded]).max() < 0.9 * np.abs(ref).max()


def test_numpy_controller_step_equals_passivearm():
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    npc = NumpyController(NumpyPaperArm(), "y")
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(300):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-2.0, 2.0, 2)
        npc.reset()
        tau_n, mu_n = npc.step(0.0, q, qd)
        try:
            tau, _, mu = ctrl.compute(0.0, q, qd, PIDMemory(np.zeros(1), np.nan))
        except (DynamicSingularityError, UnboundedTorqueError):
            continue  # passivearm refuses (the reference has no threshold and no bound)
        assert abs(mu - mu_n) <= 1e-12
        np.testing.assert_allclose(tau, tau_n, rtol=1e-9, atol=1e-9)
        compared += 1
    assert compared > 150
