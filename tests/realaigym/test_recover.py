"""trajopt_tvlqr_recover: nominally the optimised swing-up itself (both systems, bit for bit),
and it survives what defeats plain trajopt_tvlqr on the protocol's simulation: a 40 ms
measurement delay (identified from the first response, compensated by prediction) and a
link-2 model error that loses the plan (detected by the TVLQR's cost-to-go, re-planned)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")

from passivearm.errors import ConfigError  # noqa: E402
from passivearm.realaigym import build_controller  # noqa: E402
from passivearm.realaigym.plant import Parameters  # noqa: E402
from passivearm.realaigym.recover import RecoveringSwingUp  # noqa: E402
from passivearm.realaigym.robustness import final_state_success  # noqa: E402
from passivearm.realaigym.score import PUBLISHED_BEST, criteria, realai_score  # noqa: E402
from passivearm.realaigym.sim import Effects, simulate  # noqa: E402


@pytest.fixture(scope="module", params=["pendubot", "acrobot"])
def pair(request):
    p = Parameters(system=request.param)
    rec = build_controller("trajopt_tvlqr_recover", p)
    assert isinstance(rec, RecoveringSwingUp)
    return p, rec.swingup, rec


def test_nominal_run_is_trajopt_tvlqrs_and_scores_above_the_published_best(pair):
    p, plain, rec = pair
    a, b = simulate(plain, p), simulate(rec, p)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    assert rec.lost_at == [] and rec.delay_steps == 0
    c = criteria(b.t, b.x, b.u, p)
    assert realai_score(c) > PUBLISHED_BEST[p.system]["performance"][0]
    assert final_state_success(b.x_final)


def test_a_40_ms_delay_is_identified_and_compensated(pair):
    p, plain, rec = pair
    eff = Effects(delay=0.04)
    assert not final_state_success(simulate(plain, p, eff).x_final)
    run = simulate(rec, p, eff)
    assert rec.delay_steps == 20
    assert final_state_success(run.x_final)
    assert np.abs(run.u).max() <= p.torque_limit + 1e-12


def test_a_lost_plan_is_detected_and_recovered():
    p = Parameters(system="pendubot")
    rec = build_controller("trajopt_tvlqr_recover", p)
    heavy = p.with_(r2=1.25 * p.r2)  # link 2's m2 r2 25 % above the model
    assert not final_state_success(simulate(rec.swingup, heavy).x_final)
    run = simulate(rec, heavy)
    assert len(rec.lost_at) >= 1 and rec.delay_steps == 0
    assert final_state_success(run.x_final)


def test_bad_settings_are_config_errors():
    p = Parameters()

    class Stub:
        pass

    with pytest.raises(ConfigError, match="bound"):
        RecoveringSwingUp(p, bound=0.0, swingup=Stub())
    with pytest.raises(ConfigError, match="replans"):
        RecoveringSwingUp(p, replans=-1, swingup=Stub())
