"""The declared interfaces: Controller/BrakeCommander/Stepper/Engine, ControlOutput, the one
control period, simulate(until=), and a stepper for every arm type."""

import numpy as np
import pytest

from passivearm import (
    Controller,
    ControlOutput,
    CouplingController,
    Engine,
    Simulator,
    Step,
    paper_arm,
    simulate,
)
from passivearm.control import BrakeCommander, Stepper, control_period
from passivearm.hardware import ControlLoop, simulated_io
from passivearm.motion.ptp import PTPController


def _step_y(arm=None, **kw):
    arm = arm or paper_arm(**kw)
    q0 = arm.inverse_kinematics(0.4, 0.0)
    return arm, q0, CouplingController(arm, ["y"], reference=Step([0.05]))


def test_controllers_and_engines_satisfy_the_protocols():
    arm, q0, ctrl = _step_y()
    assert isinstance(ctrl, Controller) and not isinstance(ctrl, BrakeCommander)
    ptp = PTPController(arm, (0.3, 0.3), q0=q0)
    assert isinstance(ptp, Controller) and isinstance(ptp, BrakeCommander)
    assert isinstance(Simulator(arm), Engine)
    assert isinstance(ctrl.fast(), Stepper)
    out = ctrl.compute(0.0, q0, np.zeros(2), ctrl.reset())
    assert isinstance(out, ControlOutput)
    tau, memory, mu = out  # still a 3-tuple
    assert out.tau is tau and out.mu == mu and out.memory is memory


class _Sequencer:
    """Wraps a controller; locks the brake of joint 1 from t >= 0.1 s (a brake command)."""

    def __init__(self, inner):
        self.inner, self.arm = inner, inner.arm
        self.calls = []

    def reset(self):
        return self.inner.reset()

    def brake_command(self, t, q, qd, memory, locked):
        return np.array([False, t >= 0.1 - 1e-12])

    def compute(self, t, q, qd, memory, locked=None, saturated=False):
        self.calls.append((t, locked.copy(), saturated))
        return self.inner.compute(t, q, qd, memory, locked, saturated)


def test_simulator_and_hardware_loop_run_the_same_control_period():
    """Brake command, compute, clip and saturation flag: identical call sequences and
    torques in simulate and in ControlLoop on simulated hardware."""
    arm, q0, ctrl = _step_y(torque_limit=15.0)
    a = _Sequencer(ctrl)
    ref = simulate(arm, a, q0=q0, duration=0.3)
    b = _Sequencer(ctrl)
    sim = Simulator(arm)
    sim.reset(q0)
    read, write = simulated_io(sim)
    sent = []
    ControlLoop(b, read=read, write=lambda tau, lk: (sent.append(tau.copy()), write(tau, lk))
                ).run(0.3, realtime=False)
    assert len(a.calls) == 301 and len(b.calls) == 300
    for (ta, la, sa), (tb, lb, sb) in zip(a.calls, b.calls, strict=False):
        assert ta == tb and np.array_equal(la, lb) and sa == sb
    assert any(s for _, _, s in a.calls)          # the clip saturated at some period
    assert a.calls[150][1].tolist() == [False, True]  # the commanded lock reached compute
    np.testing.assert_array_equal(np.array(sent), ref.tau[:300])
    assert np.abs(ref.tau).max() == 15.0


def test_control_period_without_a_limit_never_saturates():
    arm, q0, ctrl = _step_y()
    p = control_period(ctrl, 0.0, q0, np.zeros(2), ctrl.reset(), np.zeros(2, bool), True)
    assert p.saturated is False and p.tau.shape == (1,) and p.locked.tolist() == [False, False]
    tau, memory, mu = ctrl.compute(0.0, q0, np.zeros(2), ctrl.reset(), np.zeros(2, bool), True)
    np.testing.assert_array_equal(p.tau, tau)


def test_until_stops_the_run_and_returns_the_final_memory():
    arm, q0, ctrl = _step_y()
    full = simulate(arm, ctrl, q0=q0, duration=1.0)
    y = full.coord("y")
    k = int(np.argmax(y > 0.04))  # first sample above 4 cm
    part = simulate(arm, ctrl, q0=q0, duration=1.0,
                    until=lambda t, q, qd, m: arm.tip(q)[1] > 0.04)
    assert len(part.t) == k + 1
    for name in ("t", "q", "qd", "tau", "measure", "p"):
        np.testing.assert_array_equal(getattr(part, name), getattr(full, name)[:k + 1])
    # the memory after the last sample: the integral of y_d - y up to t_k
    z = part.memory.integral
    assert part.memory.t_prev == part.t[-1]
    expect = np.sum(0.05 - y[1:k + 1]) * 1e-3  # z_k = sum_i e(t_i) dt (docs/method.md s. 10)
    assert z[0] == pytest.approx(expect, rel=1e-12)


def test_goto_runs_once_and_reports_the_executor_memory():
    from passivearm.motion import goto

    arm = paper_arm(torque_limit=30.0)
    q0 = arm.inverse_kinematics(0.4, 0.0)
    run = goto(arm, (0.3, 0.3), q0=q0)
    assert run.metrics["success"] and run.metrics["executor_done"]
    assert run.result.memory.done
    # stopped at the first instant after the nominal time at which the goal is held
    nominal = min(30.0, 1.5 * run.plan.duration + 4.0)
    assert nominal - 1e-9 <= run.result.t[-1] <= nominal + 1e-3 + 1e-9
    np.testing.assert_allclose(np.diff(run.result.t), 1e-3, atol=1e-12)  # one run, no joins


def test_stepper_for_a_urdf_arm_equals_compute():
    pytest.importorskip("pinocchio")
    from passivearm import load
    from passivearm.data.models import path

    arm = load(path("spatial6_failed.urdf"))
    names = ["hand.x", "hand.y", "hand.z", "j4", "j6"]
    q = np.array([0.2, -0.6, 1.4, 0.1, 0.5, 0.0])
    ctrl = CouplingController(arm, names, reference=Step(arm.coordinates(names).value(q) +
                                                         0.01))
    fast = ctrl.fast()  # the generated terms' FastChainStep (with CasADi), or ControllerStep
    assert isinstance(fast, Stepper)
    memory = ctrl.reset()
    rng = np.random.default_rng(0)
    for k in range(5):
        t, qd = 1e-3 * k, rng.uniform(-0.5, 0.5, 6)
        tau_ref, memory, mu = ctrl.compute(t, q, qd, memory)
        np.testing.assert_allclose(fast.step(t, q, qd), tau_ref, rtol=1e-12,
                                   atol=1e-12 * float(np.max(np.abs(tau_ref))))
        assert fast.measure == pytest.approx(mu, rel=1e-12)
        np.testing.assert_allclose(fast.memory.integral, memory.integral, rtol=1e-12,
                                   atol=1e-15)
        q = q + 1e-3 * qd
    fast.reset()
    assert np.all(fast.memory.integral == 0)


def test_one_clip_for_engines_hardware_and_compiled_rollouts():
    """clip_torques (engines, hardware loop) is the compiled rollouts' clip_torque and equals
    numpy's clip with the saturation flag the control period used to compute."""
    from passivearm.kernels.limits import clip_torque
    from passivearm.sim.engine import clip_torques

    rng = np.random.default_rng(3)
    for _ in range(2000):
        r = int(rng.integers(1, 5))
        tau, lim = rng.normal(0, 3, r), np.abs(rng.normal(0, 3, r))
        lim[rng.random(r) < 0.3] = np.inf
        want = np.clip(tau, -lim, lim)
        got, sat = clip_torques(tau, lim)
        np.testing.assert_array_equal(got, want)
        assert sat == bool(np.any(want != tau))
        full = np.full(r + 2, 7.0)
        active = rng.permutation(r + 2)[:r]
        assert clip_torque(tau, lim, active, full) == sat
        np.testing.assert_array_equal(full[active], want)
        assert np.count_nonzero(full) <= r  # zero on the joints without a motor
    tau, sat = clip_torques([5.0, -1.0], [2.0, 2.0])
    assert tau.tolist() == [2.0, -1.0] and sat
    with pytest.raises(Exception, match="torque has shape"):
        clip_torques([1.0, 2.0, 3.0], [1.0, 1.0])


def _declared_engine_members() -> set[str]:
    """The members the Engine protocol declares: its annotations, methods and properties."""
    own = {k for k in vars(Engine) if not k.startswith("_")}
    return own | set(getattr(Engine, "__annotations__", {}))


def _loop_engine_uses() -> set[str]:
    """Every attribute the loop module reads or writes on its engine (the name ``sim``)."""
    import ast
    import inspect

    import passivearm.sim.loop as loop

    tree = ast.parse(inspect.getsource(loop))
    return {node.attr for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
            and node.value.id == "sim"}


def test_the_engine_protocol_declares_everything_the_loop_uses():
    """run_loop touches its engine only through declared members (no probe, no private
    attribute), and both engines implement every declared member."""
    declared = _declared_engine_members()
    used = _loop_engine_uses()
    assert used, "the loop's engine is no longer called sim: update this test"
    assert used <= declared, f"the loop uses undeclared engine members {used - declared}"
    assert not any(u.startswith("_") for u in used)
    arm, q0, _ = _step_y()
    engines = [Simulator(arm)]
    try:
        import mujoco  # noqa: F401

        from passivearm.data.models import path
        from passivearm.model.mjcf import load_mjcf
        from passivearm.sim.mujoco_engine import MujocoSimulator

        engines.append(MujocoSimulator(load_mjcf(path("arai_tachi.xml"))))
    except ImportError:
        pass
    for sim in engines:
        assert isinstance(sim, Engine), type(sim).__name__
        missing = [m for m in declared if not hasattr(sim, m)]
        assert not missing, (type(sim).__name__, missing)
        sim.reset(q0)
        sim.advance_brakes(0.0)
        assert sim.commanded.shape == sim.stuck.shape == (arm.n,)
        assert not sim.stuck.any() and sim.plant_effects is None and sim.holds_shorter
        assert np.array_equal(sim.torque_limit, arm.actuation.torque_limit_array)
        assert isinstance(sim.meta(), dict)


def test_an_engine_without_the_declared_members_is_not_an_engine():
    class Bare:
        arm = dt_control = substeps = t = q = qd = locked = None

        def reset(self, q0, qd0=None, locked=None, t0=0.0):
            return q0, qd0

        def set_brakes(self, locked):
            pass

        def clip(self, tau):
            return tau, False

        def step(self, tau, *, hold=None, delay=0.0):
            return None, None

    assert not isinstance(Bare(), Engine)  # no commanded, stuck, meta, ...
