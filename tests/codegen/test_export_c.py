"""The exported C controller (passivearm.codegen): it compiles under the strictest flags,
calls nothing but sin, cos, sqrt and fabs, equals the Python CouplingController on 10,000
random states (1e-12 relative in double; float to 1e-3), runs a closed loop through cffi
equal to the Python controller's to 1e-9 over 3 s (on the built-in simulator and on MuJoCo's
physics), and refuses bad input with one line, exit 2 and nothing left behind."""

import json
import math
import subprocess

import numpy as np
import pytest

pytest.importorskip("casadi")
pytest.importorskip("cffi")

import passivearm as pa  # noqa: E402
from passivearm.cli import main  # noqa: E402
from passivearm.codegen import CController, CMemory, export_c  # noqa: E402
from passivearm.control import (  # noqa: E402
    ConstantVelocity,
    PIDGains,
    PIDMemory,
    Ramp,
    SingularityPolicy,
)
from passivearm.csource.build import STRICT_FLAGS, compiler  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import (  # noqa: E402
    ActuationError,
    ConfigError,
    DynamicSingularityError,
    UnboundedTorqueError,
    UnsupportedArmError,
)

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")

PLANAR3 = pa.PlanarArm([1.5, 1.0, 0.5], [0.3, 0.25, 0.2], passive=[2],
                       viscous=[0.5, 0.2, 0.0], coulomb=[0.3, 0.1, 0.05],
                       coulomb_velocity=[0.1, 0.0, 0.2], gravity=(0.0, -9.81),
                       torque_limit=[30.0, 20.0])


def paper(policy="raise", **kw):
    return pa.CouplingController(
        pa.paper_arm(torque_limit=40.0), ["y"], reference=pa.Step([0.05]),
        policy=SingularityPolicy(policy, threshold=0.05),
        gains=PIDGains.critically_damped(10.0, 1, integral_limit=5.0), **kw)


def _urdf6():
    from passivearm.model.urdf import load_urdf

    arm = load_urdf(path("spatial6_failed.urdf"), torque_limit=50.0)
    return pa.CouplingController(arm, ["tool_tip.x", "tool_tip.y", "tool_tip.z", "j1", "j2"],
                                 reference=pa.Step([0.4, 0.1, 0.5, 0.2, 0.3]),
                                 policy=SingularityPolicy("damped"))


def _mjcf3():
    from passivearm.model.mjcf import load_mjcf

    arm = load_mjcf(path("planar3_rrp.xml"))
    return pa.CouplingController(arm, ["tip.x", "tip.y"], reference=ConstantVelocity(
        [0.4, 0.1], [0.05, -0.02], t0=0.5), policy=SingularityPolicy("saturate"))


CASES = {
    "paper-raise": lambda: paper("raise"),
    "paper-damped": lambda: paper("damped"),
    "paper-saturate-noff": lambda: paper("saturate", feedforward=False),
    "planar3-tanh-ramp": lambda: pa.CouplingController(
        PLANAR3, ["x", "link3.angle"], reference=Ramp([0.3, 0.2], [0.1, 0.2], 0.5),
        policy=SingularityPolicy("damped")),
    "paper-theta": lambda: pa.CouplingController(
        pa.paper_arm(), ["theta"], reference=pa.Step([0.3]), policy=SingularityPolicy("damped")),
    "planar3-r-external": lambda: pa.CouplingController(
        PLANAR3, ["r", "q1"], reference=lambda t: (np.array([0.5, 0.1 * t]),
                                                   np.array([0.0, 0.1]), np.zeros(2)),
        policy=SingularityPolicy("damped")),
    "urdf6": _urdf6,
    "mjcf3": _mjcf3,
}


def _states(ctrl, count, seed):
    """Random states, memories, brake states and saturation flags."""
    rng = np.random.default_rng(seed)
    n, r = ctrl.arm.n, ctrl.r
    for k in range(count):
        q, qd = rng.uniform(-math.pi, math.pi, n), rng.uniform(-3, 3, n)
        t = rng.uniform(0, 3)
        t_prev = math.nan if k % 10 == 0 else t - rng.uniform(-1e-3, 2e-3)
        lk = None
        if k % 3 == 0:
            lk = rng.integers(2, size=n).astype(bool)
            # only a braked joint can be locked (ActuationError otherwise)
            lk[[i for i in range(n) if i not in set(ctrl.arm.actuation.brakes)]] = False
        yield t, q, qd, rng.uniform(-0.1, 0.1, r), t_prev, bool(rng.integers(2)), lk


def _torque_scale(ctrl, q, qd, tau):
    """The size of the terms that sum to tau: |b_a| + |M_a| |qdd| (qdd of the free arm under
    tau), the scale of the rounding in the law."""
    arm = ctrl.arm
    M, b = arm.mass_and_bias(q, qd)
    f = -b.copy()
    f[list(arm.actuation.active)] += tau
    qdd = np.linalg.solve(M, f)
    return max(1.0, np.max(np.abs(tau)), np.max(np.abs(b) + np.abs(M) @ np.abs(qdd)))


def compare(ctrl, count, seed=0, precision="double"):
    """Largest relative difference C - Python over random states; status must agree."""
    cc = CController(ctrl, precision)
    tmax = ctrl.arm.actuation.torque_limit_array
    worst = 0.0
    for t, q, qd, z, t_prev, sat, lk in _states(ctrl, count, seed):
        try:
            tau, mem, mu = ctrl.compute(t, q, qd, PIDMemory(z, t_prev), lk, sat)
            status = 0
        except UnboundedTorqueError as e:  # the torque bound (status TORQUE)
            status, mu = 3, e.measure
        except DynamicSingularityError as e:
            status, mu = 1, e.measure
        got, tau_c, mem_c, mu_c = cc.step_raw(t, q, qd, CMemory(z, t_prev, sat), lk)
        assert got == status, (t, q, qd, mu, mu_c)
        assert abs(mu_c - mu) <= (1e-12 if precision == "double" else 1e-4)
        if status:
            assert np.all(tau_c == 0.0)
            continue
        want = np.clip(tau, -tmax, tmax)
        scale = _torque_scale(ctrl, q, qd, tau)
        worst = max(worst, np.max(np.abs(tau_c - want)) / scale,
                    np.max(np.abs(mem_c.integral - mem.integral)))
        assert mem_c.t_prev == t and mem_c.saturated == bool(np.any(want != tau))
    return worst


def compare_law(ctrl, count, seed=0):
    """Largest relative difference of ``pa_law`` (the law given ydd) from the Python
    coupling_law over random states, brakes and commanded accelerations; status must
    agree, and tau, qdd are zero where it is not OK."""
    from passivearm.control import coupling_law
    from passivearm.control.law import measure_scales

    cc = CController(ctrl)
    arm = ctrl.arm
    worst = 0.0
    rng = np.random.default_rng(seed + 100)
    for _, q, qd, _, _, _, lk in _states(ctrl, count, seed):
        ydd = rng.normal(0.0, 5.0, ctrl.r)
        M, b = arm.mass_and_bias(q, qd)
        _, Jy, ay = ctrl.coords.evaluate(q, qd)
        try:
            out = coupling_law(M, b, Jy, ay, ydd, passive=arm.actuation.passive, locked=lk,
                               policy=ctrl.policy,
                               torque_limit=arm.actuation.torque_limit_array,
                               row_scale=measure_scales(ctrl.coords))
            status, mu = 0, out.measure
        except UnboundedTorqueError as e:
            status, mu = 3, e.measure
        except DynamicSingularityError as e:
            status, mu = 1, e.measure
        got, tau_c, qdd_c, mu_c = cc.law_raw(q, qd, ydd, lk)
        assert got == status, (q, qd, ydd, mu, mu_c)
        assert abs(mu_c - mu) <= 1e-12
        if status:
            assert np.all(tau_c == 0.0) and np.all(qdd_c == 0.0)
            continue
        scale = _torque_scale(ctrl, q, qd, out.tau)
        # qdd compared as the generalized force M (qdd_c - qdd) against the size of the
        # torque terms (as tau): its rounding follows the terms' cancellations (b, Jdot qd)
        # and the condition of the stacked rows, not |qdd|
        worst = max(worst, np.max(np.abs(tau_c - out.tau)) / scale,
                    np.max(np.abs(M @ (qdd_c - out.qdd))) / scale * max(abs(mu), 1e-3))
    return worst


@needs_cc
def test_law_entry_point_equals_python_on_ten_thousand_states():
    for policy in ("raise", "damped", "saturate"):
        assert compare_law(paper(policy), 10000 if policy == "raise" else 2000,
                           seed=4) <= 1e-12


@needs_cc
@pytest.mark.parametrize("case", ["planar3-tanh-ramp", "paper-theta", "planar3-r-external",
                                  "mjcf3"])
def test_law_entry_point_equals_python_on_other_arms(case):
    assert compare_law(CASES[case](), 400, seed=5) <= 1e-12


@needs_cc
def test_law_entry_point_refuses_non_finite_input():
    cc = CController(paper("damped"))
    q = np.array([0.3, 1.0])
    for args in ((q, [0.0, np.nan], [1.0]), (q, [0.0, 0.0], [np.inf]),
                 ([np.nan, 0.0], [0.0, 0.0], [1.0])):
        st, tau, qdd, mu = cc.law_raw(*args)
        assert st == 2 and np.all(tau == 0) and np.all(qdd == 0) and mu == 0.0
    st, tau, qdd, mu = cc.law_raw(q, [0.0, 0.0], [1e300])  # overflow: damped, still finite
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(qdd)) and math.isfinite(mu)


@needs_cc
def test_paper_arm_equals_python_on_ten_thousand_states():
    for policy in ("raise", "damped"):
        assert compare(paper(policy), 5000, seed=1) <= 1e-12


@needs_cc
@pytest.mark.parametrize("case", sorted(CASES))
def test_every_arm_kind_equals_python(case):
    ctrl = CASES[case]()
    assert compare(ctrl, 400, seed=2) <= 1e-12


@needs_cc
@pytest.mark.parametrize("case", ["paper-damped", "planar3-tanh-ramp", "mjcf3"])
def test_single_precision_within_float_rounding(case):
    assert compare(CASES[case](), 300, seed=3, precision="float") <= 1e-3


@needs_cc
@pytest.mark.parametrize("case", sorted(CASES))
def test_compiles_strictly_and_calls_only_sin_cos_sqrt_fabs(case, tmp_path):
    out = export_c(CASES[case](), tmp_path / "c", compile_check=False)
    cc = compiler()
    # every case in double; single precision and the example loop on the small arms (the
    # 6-joint arm's straight-line terms take gcc half a minute per file)
    sources = ["pa.c"] if case in ("urdf6", "mjcf3") else ["pa.c", "pa_f32.c", "example_loop.c"]
    for src in sources:
        subprocess.run([cc, *STRICT_FLAGS, "-c", src, "-o", str(tmp_path / (src + ".o"))],
                       cwd=out, check=True)
    for obj in sources[:2]:
        nm = subprocess.run(["nm", "-u", str(tmp_path / (obj + ".o"))], capture_output=True,
                            text=True, check=True).stdout.split()
        undefined = {s for s in nm if s != "U"}
        # gcc may fuse sin and cos of one angle into one sincos call
        allowed = {"sin", "cos", "sqrt", "fabs", "sincos", "sinf", "cosf", "sqrtf", "fabsf",
                   "sincosf"}
        assert undefined <= allowed, undefined
    # no global state but constants: every file-scope declaration is const or a function
    for line in (out / "pa.c").read_text().splitlines():
        if line.startswith(("static", "int ", "double ", "float ", "pa_real")):
            assert "(" in line or line.startswith("static const"), line


@needs_cc
def test_example_loop_runs_and_tracks_the_step(tmp_path):
    out = export_c(paper("damped"), tmp_path / "c")
    exe = tmp_path / "example_loop"
    subprocess.run([compiler(), "-std=c99", "-O2", "-o", str(exe), "example_loop.c", "pa.c",
                    "-lm"], cwd=out, check=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True,
                           timeout=60).stdout.splitlines()
    assert lines[-1].startswith("t = 3.000 s")
    assert abs(float(lines[-1].split("y =")[1].split()[0]) - 0.05) < 1e-4


@needs_cc
def test_export_without_reference_holds_in_its_loop_and_null_gives_noref(tmp_path):
    """No built-in reference (the CLI without --target): example_loop.c passes its own
    reference, y held at its start value, so it runs its 3 s instead of stopping at t = 0;
    pa_step with ref NULL returns PA_NOREF (4), not PA_NONFINITE, and CController says what
    to pass."""
    ctrl = pa.CouplingController(pa.paper_arm(torque_limit=40.0), ["y"], reference=None,
                                 policy=SingularityPolicy("damped"))
    out = export_c(ctrl, tmp_path / "c", precision="double")
    assert "#define PA_NOREF 4" in (out / "pa.h").read_text()
    exe = tmp_path / "example_loop"
    subprocess.run([compiler(), *STRICT_FLAGS, "-o", str(exe), "example_loop.c", "pa.c",
                    "-lm"], cwd=out, check=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True,
                           timeout=60).stdout.splitlines()
    assert lines[0] == "no built-in reference: holding y at its start value"
    y = [float(ln.split("y =")[1].split()[0]) for ln in lines[1:]]
    assert lines[-1].startswith("t = 3.000 s") and np.ptp(y) < 1e-4
    cc = CController(out, reference=lambda t: (np.zeros(1), np.zeros(1), np.zeros(1)))
    B = cc._bufs
    cc._np["q"][:] = [0.3, -1.2]
    cc._np["qd"][:] = 0.0
    st = cc._step(0.0, B["q"], B["qd"], cc.ffi.NULL, cc.ffi.NULL, cc._mem, B["tau"], B["mu"])
    assert st == 4 and np.all(cc._np["tau"] == 0)
    with pytest.raises(ConfigError, match="no built-in reference"):
        CController(out)


def test_example_loop_starts_where_the_controller_is_regular():
    """The shipped example loop's simulated arm starts at a regular posture (|mu| >=
    start_need: 10 x the threshold, at most 0.1), also on the 6-joint arms whose zero
    posture is singular for the tool's position (the loop stopped at t = 0 there), and a
    given q0 is written as it is."""
    import json

    from passivearm.codegen.export import (
        _default_q0,
        _start_measure,
        export_files,
        start_need,
    )

    for case in ("urdf6", "mjcf3", "paper-raise", "planar3-tanh-ramp"):
        ctrl = CASES[case]()
        q = _default_q0(ctrl)
        assert _start_measure(ctrl, q) >= start_need(ctrl), case
        lim = getattr(ctrl.arm, "joint_limits", None)
        if lim is not None:
            assert np.all(q >= np.asarray(lim)[:, 0]) and np.all(q <= np.asarray(lim)[:, 1])
    ctrl = CASES["urdf6"]()
    zero = np.zeros(ctrl.arm.n)
    zero[ctrl.arm.actuation.passive] = 0.5
    # the old default, singular here
    assert _start_measure(ctrl, zero) < start_need(ctrl)
    paper_q = _default_q0(CASES["paper-raise"]())
    np.testing.assert_allclose(paper_q, pa.paper_arm().inverse_kinematics(0.4, 0.0))
    files = export_files(CASES["paper-raise"](), precision="double", q0=[0.1, 1.2])
    assert json.loads(files["manifest.json"])["q0"] == [0.1, 1.2]
    assert "sim_q[N] = {0.1, 1.2}" in files["example_loop.c"]


@needs_cc
def test_closed_loop_through_cffi_equals_python():
    ctrl = paper("damped")
    arm = ctrl.arm
    q0 = arm.inverse_kinematics(0.4, 0.0)
    want = pa.simulate(arm, ctrl, q0=q0, duration=3.0, dt_control=1e-3)
    got = pa.simulate(arm, CController(ctrl), q0=q0, duration=3.0, dt_control=1e-3)
    assert np.max(np.abs(got.q - want.q)) <= 1e-9
    assert np.max(np.abs(got.tau - want.tau)) <= 1e-9
    assert abs(got.p[-1, 1] - 0.05) < 1e-4  # the step is reached


@needs_cc
def test_closed_loop_with_saturation_and_antiwindup_equals_python():
    arm = pa.paper_arm(torque_limit=8.0)
    ctrl = pa.CouplingController(arm, ["y"], reference=pa.Step([0.08]),
                                 gains=PIDGains.critically_damped(12.0, 1))
    q0 = arm.inverse_kinematics(0.4, 0.0)
    want = pa.simulate(arm, ctrl, q0=q0, duration=3.0)
    assert np.any(np.abs(want.tau) >= 8.0)  # the limit is reached: anti-windup acts
    got = pa.simulate(arm, CController(ctrl), q0=q0, duration=3.0)
    assert np.max(np.abs(got.q - want.q)) <= 1e-9


@needs_cc
def test_exported_controller_runs_on_mujoco_physics():
    pytest.importorskip("mujoco")
    from passivearm.model.mjcf import load_mjcf
    from passivearm.sim.mujoco_engine import simulate_mujoco

    arm = load_mjcf(path("arai_tachi.xml"))
    q0 = pa.paper_arm().inverse_kinematics(0.4, 0.0)
    ctrl = pa.CouplingController(arm, ["tip.y"], reference=pa.Step([0.05]))
    want = simulate_mujoco(arm, ctrl, q0=q0, duration=3.0)
    got = simulate_mujoco(arm, CController(ctrl), q0=q0, duration=3.0)
    assert np.max(np.abs(got.q - want.q)) <= 1e-9
    assert abs(got.p[-1, 0] - 0.05) < 1e-4


@needs_cc
def test_c_status_codes_and_finite_outputs():
    ctrl = paper("raise")
    cc = CController(ctrl)
    from passivearm import Controller

    assert isinstance(cc, Controller)
    st, tau, mem, mu = cc.step_raw(0.0, [0.3, np.nan], [0.0, 0.0], cc.reset())
    assert st == 2 and np.all(tau == 0) and mu == 0.0 and math.isnan(mem.t_prev)
    # a state where the Python controller stops at a dynamic singularity (and, nearer to
    # it, where it stops because the torque would exceed the stated bound)
    q_torque = None
    for psi in np.linspace(-3.1, 3.1, 621):
        q = np.array([0.3, psi])
        try:
            ctrl.compute(0.0, q, np.zeros(2), ctrl.reset())
        except UnboundedTorqueError:
            q_torque = q if q_torque is None else q_torque
        except DynamicSingularityError:
            break
    else:
        pytest.fail("no singular state found")
    if q_torque is not None:
        st, tau, _, mu = cc.step_raw(0.0, q_torque, [0.0, 0.0], cc.reset())
        assert st == 3 and np.all(tau == 0) and abs(mu) >= 0.05
        with pytest.raises(UnboundedTorqueError):
            cc.compute(0.0, q_torque, np.zeros(2), cc.reset())
    st, tau, _, mu = cc.step_raw(0.0, q, [0.0, 0.0], cc.reset())
    assert st == 1 and np.all(tau == 0) and abs(mu) < 0.05
    with pytest.raises(DynamicSingularityError):
        cc.compute(0.0, q, np.zeros(2), cc.reset())


TENDON = """<mujoco><worldbody><body name="l1"><joint name="a" axis="0 0 1"/>
  <inertial pos="0.1 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/>
  <body name="l2" pos="0.2 0 0"><joint name="b" axis="0 0 1"/><site name="tip" pos="0.2 0 0"/>
  <inertial pos="0.1 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/></body></body></worldbody>
  <tendon><fixed name="t"><joint joint="a" coef="1"/></fixed></tendon>
  <actuator><motor joint="a"/></actuator></mujoco>"""


def test_bad_input_is_refused_and_leaves_nothing(tmp_path, capsys):
    pytest.importorskip("mujoco")
    from passivearm.model.mjcf import load_mjcf

    arm = pa.paper_arm()
    with pytest.raises(UnsupportedArmError, match="tendons"):
        export_c(pa.CouplingController(load_mjcf(TENDON), ["tip.y"], reference=None),
                 tmp_path / "a")
    with pytest.raises(ActuationError, match="choose exactly 1"):
        export_c(arm, tmp_path / "b", controlled=["x", "y"])
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="holds other files"):
        export_c(paper(), busy)
    assert sorted(p.name for p in busy.iterdir()) == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]  # no temp dirs left
    # the CLI: one line, exit 2
    model = tmp_path / "tendon.xml"
    model.write_text(TENDON)
    assert main(["export-c", "--arm", str(model), "--controlled", "tip.y", "--out",
                 str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tendons" in err[0]
    model.unlink()
    assert main(["export-c", "--arm", "paper", "--controlled", "x,y", "--out",
                 str(tmp_path / "c")]) == 2
    assert main(["export-c", str(path("arai_tachi.urdf")), "--out", str(tmp_path / "c")]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]


def test_cli_exports_a_scenario_and_replaces_a_previous_export(tmp_path, capsys):
    scen = path("arai_tachi.urdf").parents[3].parent / "examples" / "step_y.toml"
    if not scen.is_file():
        pytest.skip("examples/ not next to the package")
    out = tmp_path / "out"
    assert main(["export-c", str(scen), "--out", str(out)]) == 0
    man = json.loads((out / "manifest.json").read_text())
    assert man["controlled"] == ["y"] and man["tmax"] == [40.0] and man["n"] == 2
    assert "pa_step" in (out / "pa.h").read_text()
    assert main(["export-c", str(scen), "--out", str(out), "--precision", "double"]) == 0
    assert not (out / "pa_f32.c").exists()


def test_cli_lists_are_space_separated_and_the_folder_is_0755(tmp_path, capsys):
    """--controlled, --target, --torque-limit, --q0 take space-separated values; the old
    commas still work with one deprecation line; the folder gets mkdir's mode."""
    import os
    import stat

    old = os.umask(0o022)
    try:
        out = tmp_path / "a"
        assert main(["export-c", "--arm", "paper", "--controlled", "y", "--target", "0.05",
                     "--torque-limit", "40", "--q0", "0.3", "-1.2", "--precision", "double",
                     "--out", str(out)]) == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o755
        man = json.loads((out / "manifest.json").read_text())
        assert man["q0"] == [0.3, -1.2] and man["tmax"] == [40.0]
        assert "cannot" not in capsys.readouterr().err
        assert main(["export-c", "--arm", "paper", "--controlled", "y", "--target", "0.05",
                     "--q0", "0.3,-1.2", "--precision", "double", "--out",
                     str(tmp_path / "b")]) == 0
        err = capsys.readouterr().err.strip().splitlines()
        assert err == ["passivearm: --q0 0.3,-1.2: commas between values are deprecated; "
                       "separate them by spaces: --q0 0.3 -1.2"]
        assert json.loads((tmp_path / "b" / "manifest.json").read_text())["q0"] == [0.3, -1.2]
    finally:
        os.umask(old)


def test_no_compiler_gives_a_notice_and_still_exports(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    monkeypatch.delenv("CC", raising=False)
    assert compiler() is None
    out = export_c(paper(), tmp_path / "c")
    assert (out / "pa.c").is_file()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no C compiler" in err[0]


@needs_cc
def test_fully_actuated_and_one_joint_arms_and_wrong_shapes():
    from passivearm.errors import NonFiniteError

    arm = pa.PlanarArm([1.0, 1.0], [0.3, 0.3])  # no passive joint: computed torque
    c = pa.CouplingController(arm, ["x", "y"], reference=pa.Step([0.3, 0.2]))
    cc = CController(c)
    q, qd = np.array([0.3, 1.0]), np.array([0.1, -0.2])
    np.testing.assert_allclose(cc.compute(0.1, q, qd, cc.reset())[0],
                               c.compute(0.1, q, qd, c.reset())[0], rtol=1e-13)
    one = pa.CouplingController(pa.PlanarArm([1.0], [0.3]), ["q1"], reference=pa.Step([0.3]))
    assert CController(one).compute(0.1, [0.2], [0.1], one.reset())[0][0] == pytest.approx(
        one.compute(0.1, [0.2], [0.1], one.reset())[0][0], rel=1e-13)
    with pytest.raises(NonFiniteError, match="2 joint positions"):
        cc.compute(0.1, [0.1, 0.2, 0.3], qd, cc.reset())
    with pytest.raises(ActuationError, match="2 entries"):
        cc.compute(0.1, q, qd, cc.reset(), locked=[True])
    with pytest.raises(ConfigError, match="reset"):
        cc.compute(0.1, q, qd, CMemory(np.zeros(3), 0.0))


REGULAR_HARNESS = r"""
#include <stdio.h>
#include "pa.c"
/* the regular case alone (k_regular_law_n, static in pa.c, reached by including it): reads
   q, qd, ydd per line, prints whether it took the state and its tau, qdd, mu */
int main(void)
{
    static const unsigned char released[N] = {0};
    pa_real q[N], qd[N], ydd[R], M[N * N], b[N], y[R], Jy[R * N], ay[R], tau[R], qdd[N], mu;
    pa_real A[N * N];
    int i, ok;
    for (;;) {
        for (i = 0; i < N; ++i)
            if (scanf("%lf %lf", &q[i], &qd[i]) != 2)
                return 0;
        for (i = 0; i < R; ++i)
            if (scanf("%lf", &ydd[i]) != 1)
                return 1;
        pa_terms(q, qd, M, b, y, Jy, ay);
        mu = 0;
        k_regular_law_n(M, b, Jy, ay, ydd, ACTIVE, PASSIVE, released, JSCALE, POLICY,
                        THRESHOLD, TMAX, tau, qdd, A, &mu, &ok);
        printf("%d", ok);
        for (i = 0; i < R; ++i)
            printf(" %.17g", tau[i]);
        for (i = 0; i < N; ++i)
            printf(" %.17g", qdd[i]);
        printf(" %.17g\n", mu);
    }
}
"""


@needs_cc
@pytest.mark.parametrize("case", ["paper", "planar3"])
def test_straight_line_regular_case_is_taken_and_equals_the_python_law(case, tmp_path):
    """The law's regular case in straight lines (the generated closed-form solve on the rows
    before their scaling) takes every state the Python law solves within the bound above the
    threshold, with its torque, qdd and measure to 1e-12, and no other state; larger arms
    have no such path (pivoted elimination throughout)."""
    from passivearm.control import coupling_law
    from passivearm.control.law import measure_scales

    ctrl = paper("raise") if case == "paper" else pa.CouplingController(
        PLANAR3, ["x", "y"], reference=pa.Step([0.4, 0.2]))
    out = export_c(ctrl, tmp_path / "c", precision="double", compile_check=False)
    assert "#define PA_STRAIGHT 1" in (out / "pa.c").read_text()
    (out / "regular.c").write_text(REGULAR_HARNESS)
    subprocess.run([compiler(), "-std=c99", "-O2", "-o", "regular", "regular.c", "-lm"],
                   cwd=out, check=True)
    arm, rng = ctrl.arm, np.random.default_rng(7)
    states, want = [], []
    for _ in range(2000):
        q, qd = rng.uniform(-math.pi, math.pi, arm.n), rng.uniform(-3, 3, arm.n)
        ydd = rng.normal(0.0, 5.0, ctrl.r)
        M, b = arm.mass_and_bias(q, qd)
        _, Jy, ay = ctrl.coords.evaluate(q, qd)
        try:
            o = coupling_law(M, b, Jy, ay, ydd, passive=arm.actuation.passive,
                             policy=ctrl.policy, torque_limit=arm.actuation.torque_limit_array,
                             row_scale=measure_scales(ctrl.coords))
            want.append((o.tau, o.qdd, o.measure, M))
        except (DynamicSingularityError, UnboundedTorqueError):
            want.append(None)
        states.append(" ".join(f"{float(a)!r} {float(c)!r}" for a, c in zip(q, qd, strict=True))
                      + " " + " ".join(repr(float(v)) for v in ydd))
    text = subprocess.run(["./regular"], cwd=out, input="\n".join(states) + "\n",
                          capture_output=True, text=True, check=True).stdout.split("\n")
    taken = 0
    for line, w in zip(text, want, strict=False):
        v = [float(x) for x in line.split()]
        took, tau, qdd, mu = v[0], np.array(v[1:1 + ctrl.r]), np.array(v[1 + ctrl.r:-1]), v[-1]
        if w is None:
            assert took == 0
            continue
        assert took == 1  # the regular case takes every state the law solves
        taken += 1
        scale = max(1.0, np.max(np.abs(w[0])))
        assert np.max(np.abs(tau - w[0])) <= 1e-12 * scale * max(1.0, 1e-3 / abs(mu))
        assert np.max(np.abs(w[3] @ (qdd - w[1]))) <= 1e-12 * scale * max(1.0, 1e-3 / abs(mu))
        assert abs(mu - w[2]) <= 1e-12
    assert taken >= 1000, taken
    big = export_c(CASES["urdf6"](), tmp_path / "c6", compile_check=False)
    assert "#define PA_STRAIGHT 0" in (big / "pa.c").read_text()
