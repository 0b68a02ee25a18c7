"""advise verifies its best sets by a closed-loop run (the control period, MuJoCo, the torque
limits and the joints' stops) and ranks by what the runs showed: where the linearisation
calls every set fine but the failed joint slams into its stop, the advice says nothing
holds; where a set holds, an independent run of it on MuJoCo holds too."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

import passivearm as pa  # noqa: E402
from passivearm.analysis.advise import advise  # noqa: E402
from passivearm.errors import ConfigError  # noqa: E402
from passivearm.sim.mujoco_engine import simulate_mujoco  # noqa: E402

sys.path.insert(0, str(Path(__file__).parents[1] / "sim"))
from test_joint_stops import URDF  # noqa: E402

HANGING = np.array([1.2, np.pi / 2 - 1.2])  # the forearm hangs straight down: at rest


def independent(arm, names, q0, horizon):
    y0 = arm.coordinates(list(names)).value(q0)
    ctrl = pa.CouplingController(arm, list(names), reference=pa.Step(y0))
    return simulate_mujoco(arm, ctrl, q0=q0, duration=horizon, substeps=2)


def test_a_set_whose_free_joint_hits_its_stop_is_not_advised():
    arm = pa.load_urdf(URDF, passive=["elbow"])
    q0 = np.array([0.0, 0.3])
    adv = advise(arm, q0=q0, frame="tip", verify_horizon=0.6)
    ran = [c for c in adv.candidates if c.verified is not None]
    assert ran and all(c.tier < 2 for c in ran)  # the linearisation saw no problem
    assert not adv.holds and adv.why.startswith("nothing holds at this posture")
    for c in ran:
        v = c.verified
        assert v.status == "joint_limit" and not v.achieved and v.range_margin <= 0.0
        assert v.engine == "mujoco" and v.dt_control == 1e-3 and v.horizon == 0.6
        assert not independent(arm, c.controlled, q0, 0.6).achieved  # what it says
    assert "joint_limit" in adv.table()


def test_a_set_that_holds_is_verified_and_ranked_first(tmp_path):
    import csv

    from passivearm.analysis.advise import Advice

    arm = pa.load_urdf(URDF, passive=["elbow"])
    adv = advise(arm, q0=HANGING, frame="tip", verify_horizon=0.6)
    back = Advice.from_npz(adv.to_npz(tmp_path / "a.npz"))
    assert back.best.verified == adv.best.verified and back.table() == adv.table()
    rows = list(csv.DictReader(adv.to_csv(tmp_path / "a.csv").open()))
    assert rows[0]["run_status"] == "achieved"
    assert float(rows[0]["run_tool_swing [m]"]) == adv.best.verified.tool_swing
    assert adv.holds
    best = adv.best
    assert best.verified.achieved and best.verified.torque_ratio < 1.0
    assert best.verified.range_margin > 0.0
    res = independent(arm, best.controlled, HANGING, 0.6)
    assert res.achieved, res.status.summary()
    held = [c for c in adv.candidates if c.verified is not None and c.verified.achieved]
    failed = [c for c in adv.candidates if c.verified is not None and not c.verified.achieved]
    order = [c.controlled for c in adv.candidates]
    assert all(order.index(h.controlled) < order.index(f.controlled)
               for h in held for f in failed)
    if not best.task:  # r = 1: the tip's position cannot be held by one motor
        assert "only non-task sets hold" in adv.why and "the tool then swings" in adv.why


def test_torque_limits_are_given_checked_and_said_when_absent():
    arm = pa.load_urdf(URDF, passive=["elbow"])
    adv = advise(arm, q0=HANGING, frame="tip", verify=1, verify_horizon=0.2,
                 torque_limit=np.inf)
    v = adv.best.verified
    assert not v.limited and "no limit in the file; give --torque-limit" in v.torque_text()
    assert "no lim" in adv.table() and "0%" not in adv.table()
    weak = advise(arm, q0=HANGING, frame="tip", verify=1, verify_horizon=0.2,
                  torque_limit=1e-3)
    assert weak.settings["torque_limit"] == [1e-3] and not weak.holds
    with pytest.raises(ConfigError, match="one positive number"):
        advise(arm, q0=HANGING, frame="tip", torque_limit=[1.0, 2.0])
    with pytest.raises(ConfigError, match="verify"):
        advise(arm, q0=HANGING, frame="tip", verify=-1)


def test_cli_verifies_and_exits_1_when_nothing_holds(tmp_path):
    f = tmp_path / "two_stop.urdf"
    f.write_text(URDF)
    base = [sys.executable, "-m", "passivearm", "advise", "--model", str(f), "--passive",
            "elbow", "--frame", "tip", "--verify-horizon", "0.3"]
    bad = subprocess.run(base + ["--q0", "0", "0.3"], capture_output=True, text=True)
    assert bad.returncode == 1, bad.stderr
    assert "nothing holds" in bad.stdout and "reached its upper stop" in bad.stdout
    ok = subprocess.run(base + ["--q0", *map(str, HANGING), "--torque-limit", "30"],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "[30.0] N m (given)" in ok.stdout and "held for 0.3 s on mujoco" in ok.stdout
    wrong = subprocess.run(base + ["--torque-limit", "1", "2"], capture_output=True,
                           text=True)
    assert wrong.returncode == 2 and len(wrong.stderr.strip().splitlines()) == 1


def test_a_posture_outside_the_joints_ranges_is_refused():
    arm = pa.load_urdf(URDF, passive=["elbow"])
    with pytest.raises(ConfigError, match="outside its range"):
        advise(arm, q0=np.array([0.0, 0.7]), frame="tip")
