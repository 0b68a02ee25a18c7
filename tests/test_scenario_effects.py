"""Scenario TOML keys of the hardware effects and model error (docs/scenario.md): parsed into
the same objects as the Python API, run, and bad values rejected with one line, exit 2."""

import numpy as np
import pytest

from passivearm import ConfigError
from passivearm.cli import main
from passivearm.scenario import load_scenario, parse_scenario
from passivearm.sim.effects import Actuator, Brake, Friction, Sensor

BASE = {"control": {"controlled": ["y"]}, "reference": {"type": "step", "target": [0.05]},
        "simulation": {"duration": 0.3}}


def same(a, b):
    """Two effect dataclasses with equal fields (arrays compared by value)."""
    from dataclasses import fields

    return type(a) is type(b) and all(
        np.array_equal(np.asarray(getattr(a, f.name)), np.asarray(getattr(b, f.name)))
        if not isinstance(getattr(a, f.name), str) else getattr(a, f.name) == getattr(b, f.name)
        for f in fields(a))


def scn(**extra):
    return parse_scenario({**BASE, **extra})


def test_effect_tables_build_the_python_objects():
    s = scn(seed=2, friction={"coulomb": [0.3, 0.005], "static": [0.35, 0.008]},
            actuator={"lag": 0.002, "torque_limit": "inf"},
            brake={"holding_torque": 5.0, "engage_delay": 0.02},
            sensor={"counts_per_rev": 4096, "velocity": "difference", "cutoff": 50.0},
            computation={"delay": 2, "jitter": 1e-4},
            disturbance=[{"joint": "phi", "torque": 0.1, "t0": 0.1}],
            model_error={"masses": 1.1, "lengths[1]": 0.9})
    e = s.effects
    assert same(e.friction, Friction(coulomb=[0.3, 0.005], static=[0.35, 0.008]))
    assert same(e.actuator, Actuator(lag=0.002))
    assert same(e.brake, Brake(holding_torque=5.0, engage_delay=0.02))
    assert same(e.sensor, Sensor(counts_per_rev=4096, velocity="difference", cutoff=50.0))
    assert (e.delay, e.jitter) == (2, 1e-4)
    assert np.allclose(s.plant.params[:, 0], 1.1 * s.arm.params[:, 0])
    assert s.plant.params[1, 1] == pytest.approx(0.9 * s.arm.params[1, 1])
    res, stop = s.run()
    assert stop is None and set(res.signals) >= {"q_meas", "tau_applied"}
    res_rad = 2 * np.pi / 4096
    assert np.allclose(res.signals["q_meas"] / res_rad, np.round(res.signals["q_meas"] / res_rad))
    assert np.all(res.signals["tau_applied"][:2] == 0.0)  # two-sample delay


def test_seeded_model_error_is_reproducible():
    me = {"inertia.psi": {"distribution": "uniform", "low": 0.8, "high": 1.2}}
    a, b = scn(seed=4, model_error=me), scn(seed=4, model_error=me)
    assert np.array_equal(a.plant.params, b.plant.params)
    assert a.plant.params[1, 3] != a.arm.params[1, 3]


@pytest.mark.parametrize("extra, match", [
    ({"actuator": {"lag": -1e-3}}, "lag must be >= 0"),
    ({"brake": {"holding_torque": -2.0}}, "holding_torque must be >= 0"),
    ({"model_error": {"mass": 1.2}}, "unknown parameter 'mass'"),
    ({"model_error": {"com": {"distribution": "uniform", "low": 0.9, "high": 1.1}}}, "seed"),
    ({"sensor": {"noise": 1e-4}}, "seed"),
    ({"friction": {"coulomb": 0.3, "static": 0.1}}, "static"),
    ({"computation": {"jitter": 0.01}}, "shorter"),
    ({"sensor": {"velocity": "tacho"}}, "velocity"),
])
def test_bad_effect_keys(extra, match):
    with pytest.raises(ConfigError, match=match) as e:
        scn(**extra)
    assert "\n" not in str(e.value)


def test_cli_runs_the_example_and_rejects_bad_files(tmp_path, capsys):
    from pathlib import Path

    ex = Path(__file__).resolve().parents[1] / "examples" / "hardware_step.toml"
    s = load_scenario(ex)
    assert s.effects.delay == 1 and s.plant is not s.arm
    bad = tmp_path / "bad.toml"
    bad.write_text('[control]\ncontrolled = ["y"]\n[reference]\ntype = "step"\ntarget = [0.05]'
                   '\n[simulation]\nduration = 0.1\n[actuator]\nlag = -1.0\n')
    assert main(["simulate", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "lag" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
