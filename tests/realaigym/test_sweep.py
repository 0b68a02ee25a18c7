"""The robustness sweep on Dask (``workers`` > 1) gives the serial sweep's results, run for
run, for the same seed (a tiny board)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")
pytest.importorskip("distributed")

from passivearm.realaigym.plant import Parameters  # noqa: E402
from passivearm.realaigym.robustness import run_robustness  # noqa: E402
from passivearm.realaigym.swingup import SwingUpController  # noqa: E402


def test_dask_sweep_equals_the_serial_sweep():
    p = Parameters(system="acrobot")
    ctrl = SwingUpController(p)
    kw = {"values": 2, "repetitions": 2, "n_perturbations": 2}
    serial = run_robustness(ctrl, p, np.random.default_rng(11), **kw)
    dask = run_robustness(ctrl, p, np.random.default_rng(11), workers=2, **kw)
    assert len(serial[1]) == 10 * 2 + 2 * 2 + 2 * 2 + 2 + 2 + 2
    # runs that pass and runs that fail, each in the same place
    oks = [ok for _, _, ok in serial[1]]
    assert any(oks) and not all(oks)
    assert dask == serial
