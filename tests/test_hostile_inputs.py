"""Issue 9: the hostile trial's reproductions, each as a test of the mechanism that fixes it.

Every bad input ends in a specific PassiveArmError with one line; nothing returns NaN or reads
past the end of an array; runs that would not fit are refused before they start.
"""

import numpy as np
import pytest

import passivearm as pa
from passivearm.control.pid import PIDMemory
from passivearm.errors import (
    ActuationError,
    ConfigError,
    InputError,
    ModelError,
    ModelFileError,
    NonFiniteError,
    PassiveArmError,
    RunSizeError,
)

Q = np.array([0.3, 1.0])
QD = np.array([0.1, 0.2])


@pytest.fixture(scope="module")
def arm():
    return pa.paper_arm()


@pytest.fixture(scope="module")
def ctrl(arm):
    return pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]))


def _controllers(arm):
    """The same controller on the planar path and on the generic path (a reference that is
    a plain function, so the compiled reference is not used) and, if Pinocchio is there, on
    the URDF terms path."""
    out = [pa.CouplingController(arm, ["y"], reference=pa.Step([0.05])),
           pa.CouplingController(arm, ["y"], reference=lambda t: (np.array([0.05]),
                                                                   np.zeros(1), np.zeros(1)))]
    try:
        from passivearm.data.models import path as model_path

        u = pa.load_urdf(model_path("arai_tachi.urdf"))
        out.append(pa.CouplingController(u, ["link2.x"], reference=pa.Step([0.3])))
    except (ImportError, PassiveArmError):
        pass
    return out


# -- defect 3: every shape is checked at the boundary ---------------------------------------
@pytest.mark.parametrize("locked", [[False], [False, False, False], np.zeros(0, bool),
                                    "psi0", [0.5, 1.0]])
def test_locked_of_the_wrong_length_or_type_is_refused_on_every_path(arm, locked):
    for c in _controllers(arm):
        with pytest.raises(InputError, match="locked"):
            c.compute(0.0, Q, QD, c.reset(), locked=locked)


def test_a_lock_on_the_motor_joint_is_refused(arm):
    for c in _controllers(arm):
        with pytest.raises(ActuationError, match="no brake"):
            c.compute(0.0, Q, QD, c.reset(), locked=[True, False])
        # the brake joint may be locked
        tau, _, _ = c.compute(0.0, Q, QD, c.reset(), locked=[False, True])
        assert np.all(np.isfinite(tau))


@pytest.mark.parametrize("integral", [np.zeros(0), np.zeros(3), np.zeros((1, 1))])
def test_memory_of_the_wrong_size_is_refused(arm, integral):
    for c in _controllers(arm):
        with pytest.raises(InputError, match="memory.integral"):
            c.compute(0.0, Q, QD, PIDMemory(integral, 0.0))


@pytest.mark.parametrize("memory", [None, 3.0, "m", (np.zeros(1),)])
def test_memory_that_is_not_a_memory_is_refused(ctrl, memory):
    with pytest.raises(InputError, match="memory"):
        ctrl.compute(0.0, Q, QD, memory)


def test_reference_output_shapes_are_checked(arm):
    bad = {"empty": lambda t: (np.zeros(0), np.zeros(0), np.zeros(0)),
           "too long": lambda t: (np.zeros(2), np.zeros(2), np.zeros(2)),
           "two values": lambda t: (np.zeros(1), np.zeros(1)),
           "not a tuple": lambda t: 0.05,
           "strings": lambda t: ("a", "b", "c")}
    for f in bad.values():
        c = pa.CouplingController(arm, ["y"], reference=f)
        with pytest.raises(InputError, match="reference"):
            c.compute(0.0, Q, QD, c.reset())
    # scalars are fine for one coordinate, and give the Step's torque
    c = pa.CouplingController(arm, ["y"], reference=lambda t: (0.05, 0.0, 0.0))
    ref = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]))
    assert c.compute(0.0, Q, QD, c.reset())[0] == pytest.approx(
        ref.compute(0.0, Q, QD, ref.reset())[0], abs=1e-12)


@pytest.mark.parametrize("reference", [pa.Step([0.05, 0.1]),
                                       pa.Ramp([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 1.0)])
def test_reference_vectors_longer_than_the_motors_are_refused(arm, reference):
    with pytest.raises(ActuationError, match="controlled coordinate"):
        pa.CouplingController(arm, ["y"], reference=reference)


def test_fast_step_checks_its_inputs(ctrl):
    f = ctrl.fast()
    with pytest.raises(InputError):
        f.step(0.0, np.zeros(3), np.zeros(3))
    with pytest.raises(InputError):
        f.set_locked([True])
    with pytest.raises(ActuationError):
        f.set_locked([True, False])
    with pytest.raises(InputError):
        f.reset(PIDMemory(np.zeros(4), 0.0))
    with pytest.raises(NonFiniteError):
        f.step(np.inf, Q, QD)
    assert np.all(np.isfinite(f.step(0.0, Q.tolist(), QD.tolist())))
    # the fast path takes native float64 arrays; other forms of the same state give the same
    # torque, and a NaN or inf in any of them is refused
    f.reset()
    f.step(0.0, Q.tolist(), QD.tolist())
    ref = f.step(0.01, Q, QD).copy()
    for form in (lambda a: a.astype(">f8"), lambda a: np.asarray(a, dtype=np.longdouble),
                 lambda a: a[::-1][::-1], lambda a: a.tolist()):
        f.reset()
        f.step(0.0, Q.tolist(), QD.tolist())
        np.testing.assert_array_equal(f.step(0.01, form(Q), form(QD)), ref)
    for bad in (np.array([np.nan, Q[1]]), np.array([Q[0], np.inf]), Q.astype(">f8") * np.nan):
        with pytest.raises(NonFiniteError):
            f.step(0.02, bad, QD)
        with pytest.raises(NonFiniteError):
            f.step(0.02, Q, bad)


def test_compute_checks_every_call_after_its_fast_path(arm):
    """compute's checks pass native float64 arrays and the previous PIDMemory through a
    fast path (a finite sum); they still refuse, on a call after the same shapes were
    accepted, a NaN or inf in q, qd or the integral, an infinite t or t_prev, and give the
    same output for other forms of the same values."""
    for c in _controllers(arm):
        m = c.compute(0.0, Q, QD, c.reset())[1]
        ref = c.compute(0.01, Q, QD, m)
        for bad in (np.array([np.nan, 1.0]), np.array([0.3, np.inf])):
            with pytest.raises(NonFiniteError):
                c.compute(0.01, bad, QD, m)
            with pytest.raises(NonFiniteError):
                c.compute(0.01, Q, bad, m)
        with pytest.raises(NonFiniteError, match="integral"):
            c.compute(0.01, Q, QD, PIDMemory(np.array([np.inf]), 0.0))
        with pytest.raises(NonFiniteError):
            c.compute(0.01, Q, QD, PIDMemory(m.integral, np.inf))
        with pytest.raises(NonFiniteError):
            c.compute(np.inf, Q, QD, m)
        for form in (lambda a: a.astype(">f8"), lambda a: a.tolist(), lambda a: a[::-1][::-1]):
            out = c.compute(0.01, form(Q), form(QD), PIDMemory(form(m.integral), m.t_prev))
            np.testing.assert_array_equal(out[0], ref[0])
            assert out[2] == ref[2]
            np.testing.assert_array_equal(out[1].integral, ref[1].integral)


# -- defect 4: no NaN out -------------------------------------------------------------------
def test_nonfinite_inputs_raise_instead_of_returning_nan(arm):
    for c in _controllers(arm):
        m = c.compute(0.0, Q, QD, c.reset())[1]
        with pytest.raises(NonFiniteError, match="t = inf"):
            c.compute(np.inf, Q, QD, m)
        with pytest.raises(NonFiniteError, match="t = nan"):
            c.compute(np.nan, Q, QD, m)
        with pytest.raises(NonFiniteError, match="integral"):
            c.compute(0.1, Q, QD, PIDMemory(np.array([np.nan]), 0.0))
    c = pa.CouplingController(arm, ["y"], reference=lambda t: (np.array([np.nan]),
                                                                np.zeros(1), np.zeros(1)))
    with pytest.raises(NonFiniteError, match="reference"):
        c.compute(0.0, Q, QD, c.reset())


# -- defect 7: Python API type errors -----------------------------------------------------
def test_api_type_errors_are_passivearm_errors(arm, ctrl):
    cases = [
        lambda: ctrl.compute(0.0, "ab", QD, ctrl.reset()),
        lambda: ctrl.compute(0.0, Q + 1j, QD, ctrl.reset()),
        lambda: ctrl.compute("0", Q, QD, ctrl.reset()),
        lambda: ctrl.compute(0.0, None, QD, ctrl.reset()),
        lambda: pa.CouplingController(arm, None, reference=pa.Step([0.05])),
        lambda: pa.CouplingController(arm, [None], reference=pa.Step([0.05])),
        lambda: pa.CouplingController(arm, ["y"], reference=3.0),
        lambda: pa.simulate(arm, ctrl, q0=Q, duration="1"),
        lambda: pa.simulate(arm, ctrl, q0="ab", duration=0.01),
        lambda: pa.simulate(arm, ctrl, q0=Q, duration=0.01, dt_control="x"),
        lambda: pa.simulate(arm, lambda t, q, qd: np.zeros(2), q0=Q, duration=0.01),
        lambda: pa.simulate(arm, lambda t, q, qd: "x", q0=Q, duration=0.01),
        lambda: pa.simulate(arm, 3, q0=Q, duration=0.01),
        lambda: pa.BrakeEvent(t=np.nan, joint="psi", locked=True),
        lambda: pa.BrakeEvent(t=0.1, joint="psi", locked="yes"),
        lambda: pa.PlanarArm([1, 1], [0.3, 0.3, 0.3], passive=[1]),
        lambda: pa.PlanarArm([1, 1], "ab", passive=[1]),
        lambda: pa.paper_arm(torque_limit=[40, 40]),
        lambda: pa.PIDGains.critically_damped(1e200),
        lambda: pa.PIDGains.critically_damped("10"),
    ]
    for case in cases:
        with pytest.raises(PassiveArmError) as ei:
            case()
        assert "\n" not in str(ei.value)
    from passivearm.sim.effects import Sensor

    with pytest.raises(ConfigError):
        Sensor(noise=-1)


def test_function_controller_returning_a_scalar_for_one_motor_runs(arm):
    res = pa.simulate(arm, lambda t, q, qd: 0.0, q0=Q, duration=0.01)
    assert res.tau.shape == (11, 1)


def test_complex_state_is_refused_by_the_arm(arm):
    with pytest.raises(InputError, match="complex"):
        arm.mass_matrix(Q + 1j)


# -- defect 5: physical validation at load ---------------------------------------------------
def test_planar_arm_without_inertia_about_a_joint_is_refused():
    with pytest.raises(ModelError, match="positive definite"):
        pa.PlanarArm([1.0, 1.0], [0.3, 0.3], com=[0.15, 0.0], inertia=[0.0075, 0.0],
                     passive=[1])


# -- defect 1, 9, 10: run size, whole periods, limits ----------------------------------------
def test_a_duration_that_is_not_a_whole_number_of_periods_ends_at_it(arm, ctrl):
    res = pa.simulate(arm, ctrl, q0=Q, duration=0.0105)
    assert res.t.size == 12 and res.t[-1] == 0.0105  # the last period shortened
    res = pa.simulate(arm, ctrl, q0=Q, duration=1e-4)
    assert res.t.tolist() == [0.0, 1e-4]
    res = pa.simulate(arm, ctrl, q0=Q, duration=0.011)
    assert res.t.size == 12 and res.t[-1] == pytest.approx(0.011)


@pytest.mark.parametrize("kw", [dict(dt_control=1e-300), dict(substeps=10**9),
                                dict(dt_control=1e-3, dt=1e-13), dict(substeps=1.5),
                                dict(substeps=True)])
def test_timing_beyond_the_limits_is_refused(arm, ctrl, kw):
    with pytest.raises(ConfigError):
        pa.simulate(arm, ctrl, q0=Q, duration=0.01, **kw)


def test_a_run_beyond_the_memory_budget_is_refused_before_allocating(arm, ctrl):
    with pytest.raises(RunSizeError, match="record_every"):
        pa.simulate(arm, ctrl, q0=Q, duration=1e7)
    with pytest.raises(RunSizeError):
        pa.simulate(arm, ctrl, q0=Q, duration=1.0, memory_budget=1e3)


def test_record_every_thins_the_record_and_keeps_the_statistics(arm):
    c = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]))
    full = pa.simulate(arm, c, q0=Q, duration=0.5)
    thin = pa.simulate(arm, c, q0=Q, duration=0.5, record_every=7)
    assert thin.t.size == 500 // 7 + 2
    assert thin.t[-1] == full.t[-1]
    np.testing.assert_allclose(thin.q, full.q[np.r_[0:501:7, 500]], rtol=0, atol=1e-12)
    assert thin.meta["stats"]["peak_torque"] == pytest.approx(np.abs(full.tau).max())
    assert thin.meta["stats"]["steps"] == 501
    with pytest.raises(ConfigError):
        pa.simulate(arm, c, q0=Q, duration=0.5, record_every=0)


def test_goto_always_advances_time_and_validates_limits():
    from passivearm.motion import goto

    arm = pa.paper_arm(torque_limit=30.0)
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=1)
    # a time limit that leaves less than half a period at the end of a chunk
    run = goto(arm, (0.1, 0.05), q0=q0, time_limit=2.0004)
    assert run.result.t[-1] <= 2.0004 + 1e-12
    assert np.all(np.diff(run.result.t) > 0)
    for kw in (dict(time_limit=1e-4), dict(time_limit=np.nan), dict(time_limit=-1.0),
               dict(dt_control=10.0), dict(dt_control=1e-300), dict(time_limit=1e7)):
        with pytest.raises((ConfigError, NonFiniteError)):
            goto(arm, (0.1, 0.05), q0=q0, **kw)


def test_model_sources_that_cannot_be_read_are_model_file_errors(tmp_path):
    pytest.importorskip("pinocchio")
    bad = tmp_path / "latin1.urdf"
    bad.write_bytes(b"<robot name='\xe9'/>")
    for source in (None, str(tmp_path), "a\0b.urdf", "x" * 300 + ".urdf", bad, 3):
        with pytest.raises(PassiveArmError) as ei:
            pa.load_urdf(source)
        assert "\n" not in str(ei.value)


# -- defect 10: the smaller ones -------------------------------------------------------------
@pytest.mark.parametrize("branch", [0, 5, 0.5, True, "1"])
def test_inverse_kinematics_branch_must_be_plus_or_minus_one(arm, branch):
    with pytest.raises(PassiveArmError, match="branch"):
        arm.inverse_kinematics(0.4, 0.0, branch=branch)
    q = arm.inverse_kinematics(0.4, 0.0, branch=-1)
    np.testing.assert_allclose(arm.tip(q), [0.4, 0.0], atol=1e-12)


@pytest.mark.parametrize("coord, target", [("y", 5.0), ("x", -0.7), ("r", 0.9)])
def test_a_target_outside_the_workspace_is_unreachable_at_once(arm, coord, target):
    from passivearm.errors import UnreachableError

    with pytest.raises(UnreachableError, match="workspace"):
        pa.CouplingController(arm, [coord], reference=pa.Step([target]))


def test_svg_figures_are_byte_for_byte_reproducible(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from passivearm.report.output import save_figure

    out = []
    for k in range(2):
        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, 1], label="y")
        ax.legend()
        ax.set_clip_on(True)
        out.append([p.read_bytes() for p in save_figure(fig, tmp_path / str(k), "f")])
    assert out[0][0] == out[1][0]  # png
    assert out[0][1] == out[1][1]  # svg
    assert b"<dc:date>" not in out[0][1]


def test_urdfdom_prints_nothing_of_its_own(capfd):
    pytest.importorskip("pinocchio")
    bad = ("<robot name='r'><link name='a'/><link name='b'/>"
           "<joint name='j' type='revolute'><parent link='a'/><child link='nope'/>"
           "<limit lower='0' upper='1' effort='1' velocity='1'/></joint></robot>")
    with pytest.raises(ModelFileError) as ei:
        pa.load_urdf(bad)
    assert "\n" not in str(ei.value)
    captured = capfd.readouterr()
    assert captured.err == "" and captured.out == ""
