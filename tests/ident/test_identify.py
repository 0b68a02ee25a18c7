"""Identification (docs/method.md section 13): the regressor is the model's inverse dynamics,
the base parameters group what the data cannot separate, and the round trip: the paper's arm
with hidden parameters up to 30 % off, measured through an encoder with noise, identified to
2 % on its base parameters, and a controller built on the identified arm as accurate as one
built on the true arm (at most twice its steady-state error)."""

import numpy as np
import pytest

from passivearm import ConfigError, CouplingController, PlanarArm, Step, paper_arm, simulate
from passivearm.cli import main
from passivearm.ident import (
    base_parameters,
    excitation,
    identify,
    regressor,
    run_excitation,
    save_arm,
)
from passivearm.model.armfile import load_arm
from passivearm.model.perturb import Uniform, perturb
from passivearm.sim.effects import Effects, Sensor

SENSOR = Sensor(counts_per_rev=40000, noise=2e-5)


def test_planar_regressor_is_the_inverse_dynamics():
    arm = PlanarArm([2.3, 1.2, 0.7], [0.3, 0.3, 0.2], com=[0.1, 0.12, 0.05],
                    inertia=[0.01, 0.02, 0.003], rotor_inertia=[0.3, 0, 0.01],
                    viscous=[2.0, 0.01, 0.1], coulomb=[0.1, 0.02, 0.0], passive=[1],
                    gravity=(0, -9.81))
    reg = regressor(arm)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd, qdd = rng.normal(size=(3, 3))
        M, b = arm.mass_and_bias(q, qd)
        assert np.allclose(reg.evaluate(q, qd, qdd) @ reg.values, M @ qdd + b, atol=1e-12)


def test_urdf_regressor_is_the_inverse_dynamics():
    pytest.importorskip("pinocchio")
    from passivearm.data.models import path
    from passivearm.model.urdf import load_urdf

    arm = load_urdf(path("arai_tachi.urdf"), damping=[0.3, 0.02], friction=[0.1, 0.0])
    reg = regressor(arm)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd, qdd = rng.normal(size=(3, 2))
        M, b = arm.mass_and_bias(q, qd)
        assert np.allclose(reg.evaluate(q, qd, qdd) @ reg.values, M @ qdd + b, atol=1e-10)
    bp = base_parameters(reg, exclude=["J[psi]"])
    assert len(bp.names) < len(reg.names)
    Y = reg.evaluate(q, qd, qdd)
    assert np.allclose(Y[:, bp.keep] @ bp.of(reg.values), M @ qdd + b, atol=1e-10)
    # the written URDF loads back with the same dynamics
    q = np.array([0.3, -0.7])
    from passivearm.model.armfile import urdf_text

    again = load_urdf(urdf_text(arm))
    assert np.allclose(again.mass_matrix(q), arm.mass_matrix(q), atol=1e-12)


def test_base_parameters_of_the_paper_arm():
    """Horizontal 2-link arm: m_1, h_1 have zero columns, L_1, m_2 l_1^2 and J_1 one column."""
    bp = base_parameters(regressor(paper_arm()), exclude=["J[psi]"])
    assert "L[phi] + 0.09 m[psi] + J[phi]" in bp.names
    assert {"h[psi]", "L[psi]", "D[phi]", "F[phi]", "D[psi]", "F[psi]"} <= set(bp.names)
    assert len(bp.names) == 7


def hidden_plant(seed):
    nominal = paper_arm()
    spec = {k: Uniform(0.7, 1.3) for k in ("masses", "com", "inertia", "rotor_inertia",
                                           "viscous")}
    p = perturb(nominal, spec, rng=np.random.default_rng(seed)).params
    return PlanarArm(p[:, 0], p[:, 1], com=p[:, 2], inertia=p[:, 3], rotor_inertia=p[:, 4],
                     viscous=[p[0, 5], 0.01], coulomb=[0.15, 0.0], joint_names=("phi", "psi"),
                     passive=["psi"], name="hidden")


def fig4_errors(model, plant):
    """Steady-state error (max |e| over the last 0.2 s of 2 s) of the Fig. 4 steps (y to
    0.05 m, x to 0.45 m) of a controller on ``model`` driving ``plant`` through the encoder,
    each the mean over four noise seeds (the error at this level is set by the encoder)."""
    out = []
    for c, target in (("y", 0.05), ("x", 0.45)):
        errs = []
        for seed in (5, 6, 7, 8):
            ctrl = CouplingController(model, [c], reference=Step([target]))
            res = simulate(plant, ctrl, q0=plant.inverse_kinematics(0.4, 0.0), duration=2.0,
                           effects=Effects(sensor=SENSOR), rng=np.random.default_rng(seed))
            e = res.coord(c) - target
            errs.append(float(np.max(np.abs(e[res.t >= 1.8]))))
        out.append(np.mean(errs))
    return np.array(out)


def test_identification_round_trip(tmp_path):
    nominal = paper_arm()
    plant = hidden_plant(7)
    exc = excitation(nominal, duration=30.0)
    data = run_excitation(plant, exc, effects=Effects(sensor=SENSOR),
                          rng=np.random.default_rng(1))
    assert np.ptp(data.q[:, 1]) > 0.5  # the passive joint was excited
    idn = identify(data, nominal)
    true = idn.base.of(regressor(plant).values)
    for name, est, se, tr in zip(idn.names, idn.estimates, idn.std_errors, true,
                                 strict=True):
        if name == "F[psi]":  # zero in the plant: compare with the torque scale
            assert abs(est) < 1e-3
            continue
        assert abs(est - tr) < 0.02 * abs(tr), (name, est, tr)
        assert se < 0.02 * abs(tr)
    assert idn.condition_number < 100 and idn.residual < 0.02
    # the identified arm, through its file, controls as well as the true model
    save_arm(idn.arm, tmp_path / "arm.toml")
    loaded = load_arm(tmp_path / "arm.toml")
    assert np.allclose(loaded.params, idn.arm.params)
    e_true = fig4_errors(plant, plant)
    e_id = fig4_errors(loaded, plant)
    assert np.all(e_id <= 2 * e_true), (e_id, e_true)
    e_nominal = fig4_errors(nominal, plant)
    assert np.all(e_id < e_nominal)  # and better than the unidentified nominal model
    # the save vocabulary: the same estimates, map and arm back; the table with the numbers
    from passivearm.ident.estimate import Identification

    back = Identification.from_npz(idn.to_npz(tmp_path / "ident.npz"))
    assert back.names == idn.names and back.rows == idn.rows
    np.testing.assert_array_equal(back.estimates, idn.estimates)
    np.testing.assert_array_equal(back.std_errors, idn.std_errors)
    np.testing.assert_array_equal(back.base.K, idn.base.K)
    np.testing.assert_array_equal(back.arm.params, idn.arm.params)
    q, qd = np.array([0.3, 1.1]), np.array([0.5, -0.2])
    for a, b in zip(back.arm.mass_and_bias(q, qd), idn.arm.mass_and_bias(q, qd), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(back.base.of(back.regressor.values),
                                  idn.base.of(idn.regressor.values))
    rows = (idn.to_csv(tmp_path / "ident.csv")).read_text().splitlines()
    assert rows[0] == "parameter,estimate,std_error,relative_std_error"
    assert float(rows[1].rsplit(",", 3)[1]) == idn.estimates[0]


def test_identify_cli_and_bad_data(tmp_path, capsys):
    rec = tmp_path / "rec.csv"
    assert main(["excite", "--arm", "paper", "--duration", "12", "--released", "5",
                 "--locked", "2", "--out", str(rec), "--reference",
                 str(tmp_path / "plan.csv")]) == 0
    out = tmp_path / "idout"
    assert main(["identify", str(rec), "--arm", "paper", "--out", str(out)]) == 0
    arm = load_arm(out / "arm.toml")
    ref = paper_arm()
    q = np.array([0.2, 1.1])
    assert np.allclose(arm.mass_matrix(q), ref.mass_matrix(q), rtol=5e-3)
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s],phi [rad],psi [rad]\n0,0,0\n0.001,0,0\n")
    capsys.readouterr()
    assert main(["identify", str(bad), "--arm", "paper", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "no torque column" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()
    with pytest.raises(ConfigError, match="does not exist"):
        identify(tmp_path / "missing.csv", paper_arm())
