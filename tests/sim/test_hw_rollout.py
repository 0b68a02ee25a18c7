"""The compiled rollout with effects and model error equals the readable simulator on the same
seed (bit for bit here: the kernel repeats the readable plant's operations in order), and the
batched rollout gives each rollout its own plant, effects and noise seed."""

import numpy as np
import pytest

from passivearm import CouplingController, Step, paper_arm, simulate
from passivearm.model.perturb import perturb
from passivearm.sim.effects import Actuator, Brake, Disturbance, Effects, Friction, Sensor
from passivearm.sim.hw_rollout import rollout_effects

ARM = paper_arm()
PLANT = perturb(ARM, {"masses": 1.1, "inertia[1]": 0.8, "com.psi": 1.05})

CASES = {
    "model_error_only": Effects(),
    "sensor_difference": Effects(sensor=Sensor(counts_per_rev=40000, noise=1e-5, bias=1e-5,
                                               velocity="difference", cutoff=100.0)),
    "sensor_kalman": Effects(sensor=Sensor(counts_per_rev=40000, velocity="kalman")),
    "stick_slip": Effects(friction=Friction(coulomb=[0.3, 0.005], static=[0.35, 0.008],
                                            stribeck_velocity=0.01, viscous=[0.0, 0.001])),
    "actuator_delay_jitter": Effects(
        actuator=Actuator(lag=2e-3, rate_limit=200.0, noise_std=0.01, ripple=0.01,
                          ripple_cycles=8, gear=50.0, rotor_inertia=1e-5), delay=1,
        jitter=2e-4),
    "disturbances": Effects(disturbances=(Disturbance(torque=0.05, joint="phi", t0=0.2),
                                          Disturbance(force=[0.0, 0.2], t0=0.4))),
}


@pytest.mark.parametrize("name", list(CASES))
def test_compiled_equals_readable_on_the_same_seed(name):
    eff = CASES[name]
    q0 = ARM.inverse_kinematics(0.4, 0.0)
    kw = dict(q0=q0, duration=0.6, effects=eff)
    a = simulate(PLANT, CouplingController(ARM, ["y"], reference=Step([0.05])),
                 rng=np.random.default_rng(3), **kw)
    b = rollout_effects(CouplingController(ARM, ["y"], reference=Step([0.05])), plant=PLANT,
                        rng=np.random.default_rng(3), **kw)
    assert a.t.size == b.t.size
    for key in ("q", "qd", "tau"):
        np.testing.assert_allclose(getattr(b, key), getattr(a, key), rtol=0, atol=1e-12)
    for key in ("q_meas", "qd_meas", "tau_applied"):
        np.testing.assert_allclose(b.signals[key], a.signals[key], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.coord("y"), a.coord("y"), rtol=0, atol=1e-12)
    assert np.ptp(a.coord("y")) > 0.01  # it moved


def test_compiled_brake_with_finite_holding_torque():
    """Locked throughout with a brake below the load: the compiled run slips as the readable."""
    eff = Effects(brake=Brake(holding_torque=0.05))
    q0 = ARM.inverse_kinematics(0.4, 0.0)
    c = CouplingController(ARM, ["phi"], reference=Step([0.3]))
    a = simulate(PLANT, c, q0=q0, duration=0.4, effects=eff, locked=["psi"])
    b = rollout_effects(CouplingController(ARM, ["phi"], reference=Step([0.3])), plant=PLANT,
                        q0=q0, duration=0.4, effects=eff, locked=["psi"])
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)
    assert np.ptp(a.q[:, 1]) > 1e-3  # the brake slipped


def test_batch_gives_each_rollout_its_plant_effects_and_seed():
    from passivearm.analysis.batch import rollout_batch

    q0 = ARM.inverse_kinematics(0.4, 0.0)
    M = 4
    plants = [perturb(ARM, {"masses": 0.7 + 0.2 * k}) for k in range(M)]
    effs = [Effects(sensor=Sensor(counts_per_rev=40000, noise=1e-5),
                    friction=Friction(coulomb=[0.1 * k, 0.001])) for k in range(M)]
    b = rollout_batch(ARM, ["y"], np.tile(q0, (M, 1)), target=[0.05], duration=1.0,
                      plant=plants, effects=effs, seeds=range(10, 10 + M))
    for k in range(M):
        r = rollout_effects(CouplingController(ARM, ["y"], reference=Step([0.05])),
                            plant=plants[k], effects=effs[k], q0=q0, duration=1.0,
                            rng=np.random.default_rng(10 + k))
        assert b.final_error[k] == r.meta["metrics"]["final_error"]
        assert b.peak_torque[k] == r.meta["metrics"]["peak_torque"]
    assert len(set(b.final_error.tolist())) == M


# -- issue 9 on the effects paths: thinning, run size, boundary checks, groups ---------------
def test_signals_are_thinned_like_the_other_arrays():
    eff = CASES["sensor_difference"]
    q0 = ARM.inverse_kinematics(0.4, 0.0)
    kw = dict(q0=q0, duration=0.3, effects=eff)
    full = simulate(PLANT, CouplingController(ARM, ["y"], reference=Step([0.05])),
                    rng=np.random.default_rng(3), **kw)
    thin = simulate(PLANT, CouplingController(ARM, ["y"], reference=Step([0.05])),
                    rng=np.random.default_rng(3), record_every=7, **kw)
    keep = np.r_[np.arange(0, full.t.size, 7), full.t.size - 1]
    np.testing.assert_array_equal(thin.t, full.t[keep])
    np.testing.assert_array_equal(thin.q, full.q[keep])
    for key in ("q_meas", "qd_meas", "tau_applied", "stuck"):
        assert thin.signals[key].shape[0] == thin.t.size
        np.testing.assert_array_equal(thin.signals[key], full.signals[key][keep])
    assert thin.meta["stats"]["peak_torque"] == np.abs(full.tau).max()


def test_the_pre_drawn_noise_counts_against_the_memory_budget():
    from passivearm.errors import RunSizeError

    q0 = ARM.inverse_kinematics(0.4, 0.0)
    c = CouplingController(ARM, ["y"], reference=Step([0.05]))
    with pytest.raises(RunSizeError, match="noise"):
        simulate(ARM, c, q0=q0, duration=1e5, effects=CASES["sensor_difference"],
                 rng=np.random.default_rng(0), record_every=10**6)
    with pytest.raises(RunSizeError):
        rollout_effects(c, q0=q0, duration=1e5, effects=CASES["sensor_difference"],
                        rng=np.random.default_rng(0))


def test_effects_paths_check_their_inputs_at_the_boundary():
    from passivearm.analysis.batch import rollout_batch
    from passivearm.errors import ConfigError, InputError

    q0 = ARM.inverse_kinematics(0.4, 0.0)
    Q0 = np.tile(q0, (3, 1))
    c = CouplingController(ARM, ["y"], reference=Step([0.05]))
    # not a whole number of periods: the whole periods up to it, and the result says so
    part = rollout_effects(c, q0=q0, duration=0.2004, effects=Effects())
    assert part.t[-1] == pytest.approx(0.2) and part.meta["t_end"] == pytest.approx(0.2)
    assert "0.2004" in part.meta["note"]
    with pytest.raises(InputError):
        rollout_effects(c, q0=q0, duration=0.2, effects="sensor")
    with pytest.raises(InputError):
        simulate(ARM, c, q0=q0, duration=0.2, effects=Sensor())
    kw = dict(target=[0.05], duration=0.2)
    for bad in (dict(seeds=[1, 2]), dict(seeds=[1.5, 2.0, 3.0]), dict(seeds=7),
                dict(plant=[PLANT, PLANT]), dict(effects=[Effects()] * 4),
                dict(effects=Effects(friction=Friction(coulomb=[0.1, 0.1, 0.1])))):
        with pytest.raises((ConfigError, InputError)):
            rollout_batch(ARM, ["y"], Q0, **bad, **kw)
    part = rollout_batch(ARM, ["y"], Q0, target=[0.05], duration=0.2004, seeds=[1, 2, 3])
    assert list(part.steps) == [201] * 3  # whole periods up to 0.2004 s: t = 0 .. 0.2 s


def test_effects_batch_in_groups_equals_one_call(monkeypatch):
    import passivearm.analysis.batch as batch

    q0 = ARM.inverse_kinematics(0.4, 0.0)
    Q0 = np.array([q0, q0 + [0.01, -0.02], q0 + [0.02, 0.01]])
    kw = dict(target=[0.05], duration=0.3, plant=PLANT, effects=CASES["sensor_difference"],
              seeds=[1, 2, 3])
    whole = batch.rollout_batch(ARM, ["y"], Q0, **kw)
    monkeypatch.setattr(batch, "CHUNK_WORK", 1)
    grouped = batch.rollout_batch(ARM, ["y"], Q0, **kw)
    np.testing.assert_array_equal(whole.final_error, grouped.final_error)
    np.testing.assert_array_equal(whole.peak_torque, grouped.peak_torque)
    assert len(set(whole.final_error.tolist())) == 3
