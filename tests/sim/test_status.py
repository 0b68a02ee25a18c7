"""Honest results: a run says whether it achieved its task and what went wrong."""

import json
import subprocess
import sys

import numpy as np
import pytest

import passivearm as pa
from passivearm.sim.result import SimResult
from passivearm.sim.rollout import rollout
from passivearm.sim.status import assess


def step_y(limit, duration=2.0):
    arm = pa.paper_arm(torque_limit=limit)
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=+1)
    # a weak motor: the step demands ~25 N m, beyond the torque bound (10 x the limit) at
    # which policy "raise" stops; "saturate" runs on at the limit
    policy = pa.SingularityPolicy("raise" if limit >= 10 else "saturate")
    ctrl = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]), policy=policy)
    return arm, ctrl, q0


def test_a_strong_motor_achieves_the_step_and_a_weak_one_reports_saturation_and_tracking():
    arm, ctrl, q0 = step_y(40.0)
    ok = pa.simulate(arm, ctrl, q0=q0, duration=2.0)
    assert ok.status.status == "achieved" and ok.achieved and not ok.events
    assert ok.status.final_error[0] < 1e-6 and ok.status.band == pytest.approx((1e-3,))
    # 0.3 N m cannot lift y by 5 cm in 2 s: the run returns, but says so
    arm, ctrl, q0 = step_y(0.3)
    weak = pa.simulate(arm, ctrl, q0=q0, duration=2.0)
    assert not weak.achieved and weak.status.status == "tracking_lost"
    sat = [e for e in weak.events if e.kind == "torque_saturated"]
    assert sat and sat[0].detail["joint"] == "phi" and sat[0].t == 0.0
    lost = next(e for e in weak.events if e.kind == "tracking_lost")
    assert lost.detail["max_error"] > lost.detail["band"] and lost.t >= weak.status.t_settle
    assert abs(weak.coord("y")[-1] - 0.05) == pytest.approx(lost.detail["final_error"])
    # the compiled rollout gives the same verdict on the same run
    fast = rollout(ctrl, q0=q0, duration=2.0)
    assert fast.status.status == weak.status.status
    assert fast.status.final_error == pytest.approx(weak.status.final_error, abs=1e-9)


def test_a_rollout_judges_its_run_when_the_status_is_first_read(tmp_path):
    """rollout defers the verdict (SimResult.defer_status) to the first read: the same
    verdict as judging at once, saved with the run, and a status set by hand wins."""
    arm, ctrl, q0 = step_y(0.3)
    fast = rollout(ctrl, q0=q0, duration=1.0)
    assert "_status_pending" in fast.__dict__  # not judged yet
    now = assess(fast, torque_limit=arm.actuation.torque_limit_array,
                 controlled_values=fast.coord("y")[:, None])

    def same(a, b):  # as_dict holds NaN (back_in_band_at), which == cannot compare
        return json.dumps(a.as_dict(), sort_keys=True) == json.dumps(b.as_dict(),
                                                                     sort_keys=True)

    assert same(fast.status, now) and not fast.achieved
    assert "_status_pending" not in fast.__dict__ and fast.status is fast.status
    back = SimResult.load(rollout(ctrl, q0=q0, duration=1.0).to_npz(tmp_path / "r.npz"))
    assert same(back.status, now)  # NaN (back_in_band_at) comes back a float
    again = rollout(ctrl, q0=q0, duration=1.0)
    again.status = None
    assert again.status is None and again.achieved is None


def test_status_survives_csv_and_npz(tmp_path):
    arm, ctrl, q0 = step_y(0.3)
    res = pa.simulate(arm, ctrl, q0=q0, duration=1.0)
    for name in ("r.csv", "r.npz"):
        back = SimResult.load(res.to_csv(tmp_path / name) if name.endswith("csv")
                              else res.to_npz(tmp_path / name))
        assert back.status.status == res.status.status
        assert [e.kind for e in back.events] == [e.kind for e in res.events]


def test_a_stopped_run_is_a_status_on_the_attached_result():
    # x stepped far from the paper's start: the run meets the singularity or blows up
    arm = pa.paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=+1)
    ctrl = pa.CouplingController(arm, ["x"], reference=pa.Step([0.1]))
    with pytest.raises((pa.DynamicSingularityError, pa.NonFiniteError)) as e:
        pa.simulate(arm, ctrl, q0=q0, duration=3.0)
    st = e.value.result.status
    assert st.status in ("singular", "diverged") and not st.achieved
    assert st.status in st.kinds()
    assert "NOT achieved" in st.message


def test_joint_range_left_is_reported_and_near_singularity_warned():
    arm, ctrl, q0 = step_y(40.0)
    res = pa.simulate(arm, ctrl, q0=q0, duration=1.0)
    lim = np.array([[-np.inf, np.inf], [q0[1] - 0.01, q0[1] + 0.01]])
    st = assess(res, joint_limits=lim, measure_warn=1.0)
    kinds = st.kinds()
    assert "joint_limit" in kinds and "singularity_near" in kinds
    ev = next(e for e in st.events if e.kind == "joint_limit")
    k = int(np.flatnonzero(res.t == ev.t)[0])
    assert ev.detail["joint"] == "psi" and abs(res.q[k, 1] - q0[1]) > 0.01
    assert np.all(np.abs(res.q[:k, 1] - q0[1]) <= 0.01 + 1e-6)  # the first time it left


def test_simulate_cli_exits_1_when_the_task_is_not_achieved(tmp_path):
    from pathlib import Path

    src = (Path(__file__).parents[2] / "examples" / "step_y.toml").read_text()
    weak = tmp_path / "weak.toml"
    # a weak motor ("saturate": under "raise" the torque bound, 10 x the limit, stops it)
    weak.write_text(src.replace("torque_limit = 40.0", "torque_limit = 0.3")
                    .replace('policy = "raise"', 'policy = "saturate"'))
    out = subprocess.run([sys.executable, "-m", "passivearm", "simulate", str(weak), "--out",
                          str(tmp_path / "o")], capture_output=True, text=True)
    assert out.returncode == 1, out.stderr
    assert "NOT achieved" in out.stdout and "torque saturated" in out.stdout


def test_meta_nan_comes_back_a_float(tmp_path):
    """A rollout's metrics hold NaN (settling_time of a run that never settled): both run
    files give it back as a float, not as the string JSON stored."""
    arm, ctrl, q0 = step_y(0.3)
    res = rollout(ctrl, q0=q0, duration=0.5)
    assert np.isnan(res.meta["metrics"]["settling_time"])
    for back in (SimResult.load(res.to_npz(tmp_path / "r.npz")),
                 SimResult.load(res.to_csv(tmp_path / "r.csv"))):
        v = back.meta["metrics"]["settling_time"]
        assert isinstance(v, float) and np.isnan(v)
        assert back.meta["metrics"]["peak_torque"] == res.meta["metrics"]["peak_torque"]


def test_a_late_settle_is_achieved_from_when_it_is_in_the_band_and_not_called_lost():
    """Judged with t_settle = 0.2 s, the strong motor's step is still outside its band at
    0.2 s and inside it from some later time on: achieved, the message gives that time (not
    0.2 s), and the event says 'settled late', not 'tracking lost'."""
    arm, ctrl, q0 = step_y(40.0)
    res = pa.simulate(arm, ctrl, q0=q0, duration=2.0)
    st = assess(res, t_settle=0.2)
    assert st.status == "achieved" and st.achieved
    ev = next(e for e in st.events if e.kind == "tracking_lost")
    back = ev.detail["back_in_band_at"]
    assert ev.detail["recovered"] and 0.2 < back < 2.0
    err = np.abs(res.coord("y") - 0.05)
    assert np.all(err[res.t >= back - 1e-12] <= 1e-3) and err[res.t < back][-1] > 1e-3
    assert f"from t = {back:.3g} s to 2 s" in st.message
    assert str(ev).startswith("settled late: y outside its band") and "lost" not in str(ev)


def test_a_stop_says_what_stopped_it():
    arm = pa.paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=+1)
    ctrl = pa.CouplingController(arm, ["x"], reference=pa.Step([0.1]))
    with pytest.raises((pa.DynamicSingularityError, pa.NonFiniteError)) as e:
        pa.simulate(arm, ctrl, q0=q0, duration=3.0)
    st = e.value.result.status
    said = {"singular": "the run stopped at a dynamic singularity at t = ",
            "diverged": "the run diverged (a state or torque not finite) at t = "}
    assert said[st.status] in st.message and "run singular" not in st.message
