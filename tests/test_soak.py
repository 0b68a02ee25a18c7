"""Soak test (outside the default suite): one hour of simulated time on both engines.

    python3 -m pytest -m soak tests/test_soak.py        # about 10-30 min of wall time

Checks, on the built-in RK4 engine and on MuJoCo:

* energy drift: the unforced, frictionless paper arm conserves T + V; after 3600 s at 1 kHz the
  relative drift stays below 1e-6 (built-in RK4) and 1e-3 (MuJoCo's semi-implicit Euler
  integrator, which does not conserve energy exactly);
* finiteness and bounded torque: a y step under the "damped" policy with no torque limit runs
  3600 s with every state finite and every torque within the stated bound;
* memory: the process's resident memory grows by less than 64 MB between the end of the first
  and of the last of six 600 s chunks (results are thinned with ``record_every``).

``PASSIVEARM_SOAK_SECONDS`` shortens the simulated time (for a quick check of the test itself).
"""

import os
import resource

import numpy as np
import pytest

import passivearm as pa
from passivearm.control.law import torque_bound

pytestmark = pytest.mark.soak

SECONDS = float(os.environ.get("PASSIVEARM_SOAK_SECONDS", "3600"))
CHUNKS = 6


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _engines():
    from passivearm.data.models import path

    out = [("builtin", pa.paper_arm(viscous=[0.0, 0.0]), pa.simulate, 1e-6)]
    try:
        from passivearm.model.mjcf import load_mjcf
        from passivearm.sim.mujoco_engine import simulate_mujoco
    except ImportError:
        return out
    arm = load_mjcf(path("arai_tachi.xml"), damping=[0.0, 0.0])
    out.append(("mujoco", arm, simulate_mujoco, 1e-3))
    return out


def _energy(arm, q, qd):
    return arm.kinetic_energy(q, qd) + arm.potential_energy(q)


@pytest.mark.parametrize("engine", [e[0] for e in _engines()])
def test_one_hour_unforced_conserves_energy_and_memory(engine):
    name, arm, sim, tol = next(e for e in _engines() if e[0] == engine)
    q, qd = np.array([0.3, 1.2]), np.array([1.5, -2.0])
    e0 = _energy(arm, q, qd)
    chunk = SECONDS / CHUNKS
    rss = []
    for _ in range(CHUNKS):
        res = sim(arm, lambda t, q, qd: np.zeros(1), q0=q, qd0=qd, duration=chunk,
                  record_every=1000)
        q, qd = res.q[-1], res.qd[-1]
        assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.qd))
        rss.append(_rss_mb())
    drift = abs(_energy(arm, q, qd) - e0) / abs(e0)
    assert drift < tol, f"{name}: relative energy drift {drift:.3g} after {SECONDS} s"
    assert rss[-1] - rss[0] < 64.0, f"{name}: resident memory grew {rss[-1] - rss[0]:.1f} MB"


@pytest.mark.parametrize("engine", [e[0] for e in _engines()])
def test_one_hour_damped_step_stays_finite_and_bounded(engine):
    name, arm, sim, _ = next(e for e in _engines() if e[0] == engine)
    coords = arm.coordinates(["y"] if name == "builtin" else ["tip.y"])
    q0 = np.array([-0.5, -1.68])
    ctrl = pa.CouplingController(arm, coords, reference=pa.Step(coords.value(q0) + 0.05),
                                 policy=pa.SingularityPolicy("damped"))
    q, qd = q0, np.zeros(2)
    peak = 0.0
    rss = []
    for _ in range(CHUNKS):
        res = sim(arm, ctrl, q0=q, qd0=qd, duration=SECONDS / CHUNKS, record_every=1000)
        assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.tau))
        peak = max(peak, res.meta["stats"]["peak_torque"])
        q, qd = res.q[-1], res.qd[-1]
        rss.append(_rss_mb())
    # the stated bound is largest where M is: at the stretched arm
    bound = torque_bound(arm.mass_matrix(np.zeros(2)), arm.actuation.torque_limit_array)
    assert peak <= float(np.max(bound)) * (1 + 1e-9), f"{name}: peak torque {peak:.3g} N m"
    assert rss[-1] - rss[0] < 64.0, f"{name}: resident memory grew {rss[-1] - rss[0]:.1f} MB"
