"""The paper's experiments (quick mode) reproduce the physics docs/method.md section 6 describes."""

import numpy as np
import pytest

from passivearm import paper_arm
from passivearm.errors import ConfigError, UnknownNameError
from passivearm.experiments import EXPERIMENTS, ExperimentResult, get_experiment
from passivearm.experiments.metrics import settling_time
from passivearm.experiments.paper import step_response


@pytest.fixture(scope="module")
def results():
    return {}


def get(results, name):
    if name not in results:
        results[name] = EXPERIMENTS[name](quick=True)
    return results[name]


def test_registry_lists_the_paper_figures_in_order():
    names = list(EXPERIMENTS)
    for n in ("fig4a", "fig4b", "fig4_hardware", "model_error", "fig5a", "fig5b", "fig6",
              "fig7"):
        assert n in names
    assert names.index("fig4a") < names.index("fig5a") < names.index("fig6") < \
        names.index("fig7")
    with pytest.raises(UnknownNameError, match="fig4a"):
        get_experiment("fig99")


@pytest.mark.parametrize("name,ctrl,comp,target", [("fig4a", "y", "x", 0.05),
                                                   ("fig4b", "x", "y", 0.45)])
def test_fig4_steps_settle_on_both_branches(results, name, ctrl, comp, target):
    res = get(results, name)
    assert isinstance(res, ExperimentResult) and res.kind == "step"
    assert set(res.runs) == {"psi_pos", "psi_neg"}
    psi0 = {run: sim.q[0, 1] for run, sim in res.runs.items()}
    assert np.degrees(psi0["psi_pos"]) == pytest.approx(96.38, abs=0.01)
    assert np.degrees(psi0["psi_neg"]) == pytest.approx(-96.38, abs=0.01)
    for run, sim in res.runs.items():
        m = res.metrics[run]
        # starts from rest at the paper's posture
        assert sim.coord("x")[0] == pytest.approx(0.4, abs=1e-12)
        assert sim.coord("y")[0] == pytest.approx(0.0, abs=1e-12)
        assert np.all(sim.qd[0] == 0)
        # the controlled component reaches its target, the run was not cut short
        assert abs(sim.coord(ctrl)[-1] - target) < 1e-6
        assert np.isnan(m["stopped_at"])
        assert m["final_error"] < 1e-6 and m["steady_state_error"] < 1e-5
        # eq (10) with every pole at -10 rad/s: 2 % settling well under 1.5 s
        assert 0.3 < m["settling_time"] < 1.5
        assert m["settling_time"] == pytest.approx(
            settling_time(sim.t, sim.coord(ctrl), target=target), abs=1e-12)
        # the compensating coordinate was moved by the coupling alone
        assert m["compensating_travel"] > 1e-3
        assert m["compensating_path"] >= m["compensating_travel"]
        # the motor did the work within the paper motor's means
        assert 10.0 < m["peak_torque"] < 40.0
        assert res.paper[run]["steady_state_error"] in (0.14e-3, 0.08e-3)


def test_fig4a_branches_differ_and_fig4b_branches_mirror(results):
    a, b = get(results, "fig4a"), get(results, "fig4b")
    xa_pos, xa_neg = (a.runs[r].coord("x") for r in ("psi_pos", "psi_neg"))
    assert np.max(np.abs(xa_pos - xa_neg)) > 1e-2     # y step: the two elbows behave apart
    pos, neg = b.runs["psi_pos"], b.runs["psi_neg"]
    np.testing.assert_allclose(pos.coord("y"), -neg.coord("y"), atol=1e-9)
    assert any("mirror" in n for n in b.notes)


def test_hardware_variant_has_errors_of_the_papers_order(results):
    """Encoders, friction with stiction, lag and delay: steady-state errors from micrometres
    to a millimetre, far above the ideal run's; the sensitivity study covers its grid and
    names the setting closest to both paper numbers; every value marked as a choice."""
    ideal = get(results, "fig4a")
    hw = get(results, "fig4_hardware")
    for ctrl in ("y", "x"):
        m = hw.metrics[f"{ctrl}_psi_pos"]
        assert 1e-6 < m["steady_state_error"] < 1e-3
    assert hw.metrics["y_psi_pos"]["steady_state_error"] > \
        10 * ideal.metrics["psi_pos"]["steady_state_error"]
    s = hw.data["sensitivity"]
    assert s["error_y"].shape == (s["counts_psi"].size, s["coulomb_psi"].size)
    assert np.isfinite(s["error_y"]).mean() > 0.5
    # the encoder and the passive joint's friction matter: the errors span a decade
    assert np.nanmax(s["error_y"]) > 10 * np.nanmin(s["error_y"])
    assert "sensitivity_best" in hw.metrics
    assert any("project's choice" in n for n in hw.notes)
    assert "project's choice" in hw.caption


def test_robustness_to_model_error(results):
    rb = get(results, "model_error")
    d = rb.data["robustness"]
    f = d["factors"]
    assert f[0] == 0.5 and f[-1] == 1.5
    i1 = int(np.argmin(np.abs(f - 1.0)))
    # the exact model is stable and precise; the mass errors are rejected by the closed loop
    assert d["stable_y"][:, i1].all() and d["stable_x"][:, i1].all()
    k = d["parameters"].index("masses.psi")
    assert d["stable_y"][k].all()
    assert np.nanmax(d["error_y"][k]) < 1e-3


@pytest.mark.parametrize("name,ctrl", [("fig5a", "y"), ("fig5b", "x")])
def test_fig5_tracking_error_is_bounded_away_from_the_jumps(results, name, ctrl):
    res = get(results, name)
    t0, tr, te = res.params["events_s"]
    speed, rise = res.params["speed_m_s"], res.params["rise_time_s"]
    for run_name, sim in res.runs.items():
        m = res.metrics[run_name]
        y = sim.coord(ctrl)
        e = y - sim.ref[:, 0]
        # the reference goes up by speed * rise and back; the response follows it
        assert sim.ref[:, 0].max() - sim.ref[0, 0] == pytest.approx(speed * rise, rel=1e-3)
        assert y.max() - y[0] == pytest.approx(speed * rise, rel=0.05)
        # the largest errors sit just after the start and the reversal ...
        k = int(np.argmax(np.abs(e)))
        assert any(te_ <= sim.t[k] < te_ + 0.3 for te_ in (t0, tr, te))
        # ... and away from them the error is far smaller and small in absolute terms
        assert m["tracking_error_away"] < 0.3 * m["max_tracking_error"]
        assert m["tracking_error_away"] < 3e-4
        assert m["max_tracking_error"] < 2e-3
        assert abs(e[-1]) < 1e-5
        assert m["compensating_path"] > 1e-3


def test_fig6_brake_holds_then_y_moves_at_constant_velocity(results):
    res = get(results, "fig6")
    t_rel = res.params["release_time_s"]
    v = res.params["y_velocity_m_s"]
    arm = paper_arm()
    for run_name, sim in res.runs.items():
        m = res.metrics[run_name]
        locked = sim.t < t_rel - 1e-9
        assert sim.locked[locked, 1].all() and not sim.locked[~locked, 1].any()
        # the brake held psi while the motor spun the arm up
        assert np.ptp(sim.q[locked, 1]) < 1e-12
        assert sim.qd[locked][-1, 0] == pytest.approx(res.params["phi_velocity_rad_s"],
                                                      rel=0.02)
        # released: y grows at the commanded constant rate while psi swings
        assert m["velocity_after_release"] == pytest.approx(v, rel=0.01)
        assert m["tracking_error_after_release"] < 1e-3
        assert np.ptp(sim.q[~locked, 1]) > 0.02
        # stick frames are the arm's joint positions at the logged postures
        times, frames = res.data["sticks"][run_name]
        assert frames.shape[1:] == (3, 2) and len(times) >= 10
        i = int(np.searchsorted(sim.t, times[5]))
        np.testing.assert_allclose(frames[5], arm.joint_positions(sim.q[i]), atol=1e-12)
        np.testing.assert_allclose(frames[5][-1], [sim.coord("x")[i], sim.coord("y")[i]],
                                   atol=1e-12)


def test_fig7_zero_sets_agree_with_the_closed_form(results):
    res = get(results, "fig7")
    assert len(res.data["maps"]) == 4
    # the closed-form residual's range over the workspace (about 1/3 for this arm)
    scale = max(np.nanmax(np.abs(m["residual"])) for m in res.data["maps"])
    assert scale > 0.25
    assert {(m["controlled"], m["branch"]) for m in res.data["maps"]} == \
        {("y", 1), ("y", -1), ("x", 1), ("x", -1)}
    for key in ("y_psi_pos", "y_psi_neg", "x_psi_pos", "x_psi_neg"):
        m = res.metrics[key]
        assert m["zero_set_agreement"] == 1.0
        assert m["zero_points"] > 50
        # where the measure changes sign, the closed form vanishes too (to grid accuracy)
        assert m["closed_form_residual_on_zero_set"] < 0.03 * scale
        assert abs(m["measure_at_start"]) > 0.1               # the start is regular
    for br in ("psi_pos", "psi_neg"):
        assert res.metrics[f"both_{br}"]["complementarity"] > 0.05
    # the 3 s steps drawn on the maps: only y from psi_neg drifts onto the singular set
    paths = {(p["controlled"], p["branch"]): p for p in res.data["paths"]}
    assert len(paths) == 4
    bad = paths[("y", -1)]
    assert 2.0 < bad["stopped_at"] < 3.0 and abs(bad["end_measure"]) < 0.01
    for key, p in paths.items():
        if key != ("y", -1):
            assert np.isnan(p["stopped_at"]) and abs(p["end_measure"]) > 0.05


def test_experiments_reject_bad_parameters():
    with pytest.raises(ConfigError, match="controlled"):
        step_response("z")
    with pytest.raises(ConfigError, match="branches"):
        step_response("y", branches=(2,))
    with pytest.raises(ConfigError, match="release_time"):
        EXPERIMENTS["fig6"](release_time=5.0, duration=2.0)


def test_a_run_that_reaches_a_singularity_is_kept_and_reported():
    # y step from the psi < 0 posture: x drifts after y settles and meets the singularity
    res = step_response("y", branches=(-1,), duration=3.0)
    m = res.metrics["psi_neg"]
    assert 2.0 < m["stopped_at"] < 3.0
    assert res.runs["psi_neg"].t[-1] == pytest.approx(m["stopped_at"])
    assert abs(res.runs["psi_neg"].measure[-1]) < 0.01
    assert any("dynamic singularity" in n for n in res.notes)
