"""``passivearm simulate SCENARIO.toml``: the schema is enforced key by key, the example runs,
and the simulated physics is the scenario's."""

import json
from pathlib import Path

import numpy as np
import pytest

from passivearm.cli import main
from passivearm.errors import ConfigError
from passivearm.scenario import load_scenario, parse_scenario, run_scenario
from passivearm.sim import SimResult

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

BASE = """
[arm]
model = "paper"
[initial]
tip = [0.4, 0.0]
branch = 1
[control]
controlled = ["y"]
omega = 10.0
[reference]
type = "step"
target = [0.05]
[simulation]
duration = 1.5
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_example_step_y_runs_and_settles(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", str(EXAMPLES / "step_y.toml"), "--out", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("step_y: simulated 2.000 s")
    for f in ("step_y.csv", "step_y.npz", "step_y.png", "step_y.svg", "summary.json"):
        assert (out / f).stat().st_size > 500, f
    res = SimResult.load(out / "step_y.npz")
    assert abs(res.coord("y")[-1] - 0.05) < 1e-6
    assert abs(res.coord("x")[-1] - 0.4) > 1e-3        # x compensated
    assert np.max(np.abs(res.tau)) <= 40.0 + 1e-12       # the example's torque limit
    summary = json.loads((out / "summary.json").read_text())
    assert summary["metrics"]["y.final_error"] < 1e-6
    assert 0.3 < summary["metrics"]["y.settling_time"] < 1.5
    assert summary["config"]["reference"]["target"] == [0.05]


def test_every_shipped_example_parses():
    for path in EXAMPLES.glob("*.toml"):
        scn = load_scenario(path)
        assert scn.duration > 0 and scn.controller.controlled


@pytest.mark.parametrize("old,new,key", [
    ("omega = 10.0", "omeg = 10.0", "control.omeg"),
    ("omega = 10.0", "omega = -3.0", "control.omega = -3.0"),
    ("omega = 10.0", 'omega = "fast"', "control.omega = 'fast'"),
    ('type = "step"', 'type = "sine"', "reference.type = 'sine'"),
    ("target = [0.05]", "target = [0.05, 0.1]", "reference.target"),
    ("target = [0.05]", "speed = [0.05]", "reference.speed"),
    ("branch = 1", "branch = 2", "initial.branch = 2"),
    ("tip = [0.4, 0.0]", "tip = [0.9, 0.0]", "initial.tip"),
    ('controlled = ["y"]', 'controlled = ["x", "y"]', "control.controlled"),
    ('controlled = ["y"]', 'controlled = ["z"]', "control.controlled"),
    ('model = "paper"', 'model = "paper"\nmasses = [1.0, 1.0]', "arm.masses"),
    ('model = "paper"', 'model = "scara"', "arm.model = 'scara'"),
    ("duration = 1.5", "duration = 0", "simulation.duration = 0"),
    ("duration = 1.5", "duration = 1.5\nintegrator_dt = 0.0003", "simulation.integrator_dt"),
    ("[simulation]", "[simulaton]", "simulaton"),
    ("omega = 10.0", "omega = 10.0\nkp = 100.0", "control.omega"),
])
def test_bad_scenarios_exit_2_with_one_line_naming_the_key(tmp_path, capsys, old, new, key):
    assert old in BASE
    p = write(tmp_path, BASE.replace(old, new, 1))
    assert main(["simulate", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("passivearm: error: s.toml: "), err
    assert key in err, err
    assert not (tmp_path / "o").exists()           # nothing written for an invalid scenario


def test_invalid_toml_and_missing_file_exit_2(tmp_path, capsys):
    p = write(tmp_path, "[control\ncontrolled = 'y'")
    assert main(["simulate", str(p)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path / "missing.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_brake_schedule_locks_and_releases(tmp_path):
    text = BASE.replace("branch = 1", 'branch = 1\nlocked = ["psi"]') + """
[[brake_schedule]]
t = 0.4
joint = "psi"
locked = false
"""
    r = run_scenario(write(tmp_path, text), tmp_path / "o")
    res = r["result"]
    before = res.t < 0.4 - 1e-9
    assert res.locked[before, 1].all() and not res.locked[~before, 1].any()
    assert np.ptp(res.q[before, 1]) < 1e-12          # the brake held psi
    assert np.ptp(res.q[~before, 1]) > 1e-3          # released, psi moves by the coupling
    assert abs(res.coord("y")[-1] - 0.05) < 1e-4


def test_brake_on_a_joint_without_one_is_rejected(tmp_path):
    text = BASE + '\n[[brake_schedule]]\nt = 0.1\njoint = "phi"\nlocked = true\n'
    with pytest.raises(ConfigError, match=r"brake_schedule\[0\]\.joint = 'phi'"):
        load_scenario(write(tmp_path, text))


def test_ramp_csv_and_explicit_gains(tmp_path):
    csv = tmp_path / "ref.csv"
    t = np.linspace(0, 1.0, 51)
    np.savetxt(csv, np.column_stack([t, 0.4 + 0.03 * np.sin(np.pi * t) ** 2]),
               delimiter=",", header="t [s],x [m]", comments="")
    text = BASE.replace('controlled = ["y"]', 'controlled = ["x"]').replace(
        "omega = 10.0", "kp = 300.0\nkv = 30.0\nki = 1000.0").replace(
        'type = "step"\ntarget = [0.05]', 'type = "csv"\nfile = "ref.csv"')
    r = run_scenario(write(tmp_path, text), tmp_path / "o")
    res = r["result"]
    ref_mid = 0.4 + 0.03 * np.sin(np.pi * 0.5) ** 2
    k = int(np.searchsorted(res.t, 0.5))
    assert res.ref[k, 0] == pytest.approx(ref_mid, abs=1e-6)
    assert abs(res.coord("x")[k] - ref_mid) < 5e-4
    gains = r["scenario"].controller.gains
    assert gains.kp[0] == 300.0 and gains.ki[0] == 1000.0

    ramp = BASE.replace('type = "step"\ntarget = [0.05]',
                        'type = "ramp"\nspeed = [0.02]\nrise_time = 0.5')
    res = run_scenario(write(tmp_path, ramp, "ramp.toml"), tmp_path / "o2")["result"]
    assert res.ref[:, 0].max() == pytest.approx(0.01, abs=1e-6)   # start defaults to y(0)


def test_planar_arm_of_the_users_own(tmp_path):
    text = BASE.replace('model = "paper"', """model = "planar"
masses = [1.0, 0.5]
lengths = [0.4, 0.3]
rotor_inertia = [0.1, 0.0]
viscous = [0.5, 0.0]
joint_names = ["shoulder", "elbow"]
passive = ["elbow"]""").replace("tip = [0.4, 0.0]", "tip = [0.5, 0.1]")
    scn = load_scenario(write(tmp_path, text))
    assert scn.arm.joint_names == ("shoulder", "elbow") and scn.arm.actuation.passive == (1,)
    np.testing.assert_allclose(scn.arm.tip(scn.q0), [0.5, 0.1], atol=1e-12)
    res, stop = scn.run()
    assert stop is None and abs(res.coord("y")[-1] - 0.05) < 1e-5


def test_singularity_stop_writes_the_partial_run_and_exits_1(tmp_path, capsys):
    # y step from the psi < 0 posture: the uncontrolled x drifts into the singularity
    text = BASE.replace("branch = 1", "branch = -1").replace("duration = 1.5",
                                                              "duration = 3.0")
    out = tmp_path / "o"
    assert main(["simulate", str(write(tmp_path, text)), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "dynamic singularity" in err and "policy" in err
    summary = json.loads((out / "summary.json").read_text())
    assert 2.0 < summary["metrics"]["stopped_at"] < 3.0
    res = SimResult.load(out / "s.csv")
    assert res.t[-1] == pytest.approx(summary["metrics"]["stopped_at"])

    # the damped policy runs through: no stop, y held, but the compensating motion the
    # coupling leaves free (psi) speeds up as the arm nears the singularity: not achieved,
    # and the verdict says why (the free motion grows), not that the run stopped
    damped = text.replace("omega = 10.0", 'omega = 10.0\npolicy = "damped"')
    capsys.readouterr()
    assert main(["simulate", str(write(tmp_path, damped, "d.toml")), "--out",
                 str(tmp_path / "d")]) == 1
    shown = capsys.readouterr().out
    assert "free motion of psi grows" in shown and "dynamic singularity" not in shown
    res = SimResult.load(tmp_path / "d" / "d.csv")
    assert res.t[-1] == pytest.approx(3.0) and res.status.status == "free_motion"


def test_parse_scenario_from_a_dict():
    scn = parse_scenario({"control": {"controlled": ["x"]},
                          "reference": {"type": "step", "target": 0.45},
                          "simulation": {"duration": 1.0}})
    assert scn.name == "scenario" and scn.controller.controlled == ("x",)
    np.testing.assert_allclose(scn.arm.tip(scn.q0), [0.4, 0.0], atol=1e-12)
    with pytest.raises(ConfigError, match="unknown key extra"):
        parse_scenario({"extra": 1, "control": {}, "reference": {}})
