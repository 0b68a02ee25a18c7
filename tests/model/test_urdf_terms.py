"""The model-file arms' per-step path (UrdfTerms/MjcfTerms + the compiled eq (9) and law).

For the paper's arm the shipped URDF describes the same machine as the closed-form
PlanarArm, so the control torque and the singularity measure of ``CouplingController.compute``
on ``load_urdf(arai_tachi.urdf)`` must equal the closed-form arm's (1e-10) at any state, time,
integral memory, brake state and reference. For a spatial arm with several frames and joint
coordinates, compute must equal the readable composition: Pinocchio's M and b
(``mass_and_bias``), the frame coordinates (``evaluate``), ``pid_acceleration`` (eq 9) and
``coupling_law`` (eq 8). The same for MJCF arms (MuJoCo's M and b).
"""

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from passivearm import load_mjcf, load_urdf, paper_arm  # noqa: E402
from passivearm.control import CouplingController, PIDGains, Ramp, Step  # noqa: E402
from passivearm.control.law import SingularityPolicy, coupling_law, measure_scales  # noqa: E402
from passivearm.control.pid import PIDMemory, pid_acceleration  # noqa: E402
from passivearm.data.models import __file__ as _models_init  # noqa: E402
from passivearm.errors import (  # noqa: E402
    DynamicSingularityError,
    InputError,
    NonFiniteError,
    UnboundedTorqueError,
)

URDF = str(__import__("pathlib").Path(_models_init).parent / "arai_tachi.urdf")
MJCF = str(__import__("pathlib").Path(_models_init).parent / "arai_tachi.xml")


def paper_pair(urdf_names, planar_names, **kw):
    u = CouplingController(load_urdf(URDF), urdf_names, **kw)
    p = CouplingController(paper_arm(), planar_names, **kw)
    return u, p


def states(k, seed):
    """States near both IK branches of x = 0.4 m and elsewhere in the workspace."""
    rng = np.random.default_rng(seed)
    arm = paper_arm()
    out = []
    for i in range(k):
        if i % 3 == 2:
            q = rng.uniform(-3.0, 3.0, 2)
        else:
            q = arm.inverse_kinematics(rng.uniform(0.3, 0.5), rng.uniform(-0.1, 0.1),
                                       branch=1 if i % 3 == 0 else -1)
        out.append((q, rng.uniform(-2.0, 2.0, 2)))
    return out


def run_both(u, p, seq, *, locked=None, saturated=False):
    """Both controllers over seq: the same torque, measure and memory, or the same stated
    torque bound error (these jumps between unrelated states can demand beyond it: issue 9,
    defect 2) with the same demand; most samples must compute."""
    mu_, mp_ = u.reset(), p.reset()
    computed = 0
    for t, q, qd in seq:
        try:
            tp, mp_new, sp = p.compute(t, q, qd, mp_, locked, saturated)
        except UnboundedTorqueError as ep:
            with pytest.raises(UnboundedTorqueError) as eu:
                u.compute(t, q, qd, mu_, locked, saturated)
            np.testing.assert_allclose(eu.value.torque, ep.torque, rtol=0, atol=1e-10)
            np.testing.assert_allclose(eu.value.bound, ep.bound, rtol=1e-12)
            continue
        tu, mu_, su = u.compute(t, q, qd, mu_, locked, saturated)
        mp_ = mp_new
        computed += 1
        np.testing.assert_allclose(tu, tp, rtol=0, atol=1e-10)
        assert abs(su - sp) <= 1e-10
        np.testing.assert_allclose(mu_.integral, mp_.integral, rtol=0, atol=1e-12)
        assert mu_.t_prev == mp_.t_prev == t
    assert computed >= len(seq) // 2


def test_urdf_tip_control_torque_is_the_closed_form_arms():
    u, p = paper_pair(["tip.y"], ["y"], reference=Step([0.05]))
    assert u._terms is not None  # the one-pass path runs (no silent fall-back)
    seq = [(0.01 * i, q, qd) for i, (q, qd) in enumerate(states(30, 1))]
    run_both(u, p, seq)
    # the torque is not trivially small: the law does work at these states
    tau = []
    for t, q, qd in seq:
        try:
            tau.append(abs(u.compute(t, q, qd, u.reset())[0][0]))
        except UnboundedTorqueError:
            pass
    assert max(tau) > 1.0


@pytest.mark.parametrize("case", ["x", "angle", "joint", "ramp-nofeedforward", "external",
                                  "windup"])
def test_other_coordinates_references_and_memory_match_the_closed_form(case):
    kw = {"reference": Step([0.05])}
    names = (["tip.y"], ["y"])
    if case == "x":
        names, kw = (["tip.x"], ["x"]), {"reference": Step([0.42], initial=[0.4], t0=0.05)}
    elif case == "angle":
        names, kw = (["link2.angle"], ["link2.angle"]), {"reference": Step([1.0])}
    elif case == "joint":
        names, kw = (["psi"], ["psi"]), {"reference": Step([0.3])}
    elif case == "ramp-nofeedforward":
        kw = {"reference": Ramp(start=[0.0], speed=[0.2], rise_time=0.1),
              "feedforward": False}
    elif case == "external":
        kw = {"reference": lambda t: (np.array([0.05 * np.sin(3 * t)]),
                                      np.array([0.15 * np.cos(3 * t)]),
                                      np.array([-0.45 * np.sin(3 * t)]))}
    else:
        kw = {"reference": Step([0.08]),
              "gains": PIDGains.critically_damped(12.0, 1, integral_limit=0.5)}
    u, p = paper_pair(*names, **kw)
    seq = [(0.02 * i, q, qd) for i, (q, qd) in enumerate(states(15, 7))]
    run_both(u, p, seq)
    if case == "windup":
        run_both(u, p, seq, saturated=True)


def test_locked_brake_gives_the_closed_form_computed_torque():
    """Brake on psi locked: psi is a constraint row, the law is computed torque of phi."""
    u, p = paper_pair(["phi"], ["phi"], reference=Step([0.7]))
    locked = np.array([False, True])
    seq = [(0.01 * i, q, qd) for i, (q, qd) in enumerate(states(12, 3))]
    run_both(u, p, seq, locked=locked)
    # with psi held, tau = M_00 phidd + b_0 where phidd is eq (9): a different torque
    t, q, qd = seq[4]
    assert abs(u.compute(t, q, qd, u.reset(), locked)[0][0]
               - u.compute(t, q, qd, u.reset())[0][0]) > 1e-6


def test_singularity_and_non_finite_state_raise_like_the_closed_form():
    pol = SingularityPolicy(threshold=0.3)  # strict: some of these states count as singular
    u, p = paper_pair(["tip.y"], ["y"], reference=Step([0.05]), policy=pol)
    raised = 0
    for q, qd in states(20, 5):
        try:
            p.compute(0.0, q, qd, p.reset())
        except DynamicSingularityError as e:
            raised += 1
            with pytest.raises(DynamicSingularityError, match="dynamic singularity") as ei:
                u.compute(0.0, q, qd, u.reset())
            assert abs(ei.value.measure - e.measure) <= 1e-10
        else:
            u.compute(0.0, q, qd, u.reset())
    assert 0 < raised < 20
    with pytest.raises(NonFiniteError, match="t=0.5"):
        u.compute(0.5, np.array([0.1, np.nan]), np.zeros(2), u.reset())
    with pytest.raises(NonFiniteError):
        u.compute(0.5, np.zeros(2), np.array([np.inf, 0.0]), u.reset())
    with pytest.raises(InputError, match="shape"):
        u.compute(0.5, np.zeros(3), np.zeros(3), u.reset())


def readable_step(ctrl, t, q, qd, memory):
    """The generic composition, written from the readable functions."""
    arm = ctrl.arm
    M, b = arm.mass_and_bias(q, qd)
    y, J, a = ctrl.coords.evaluate(q, qd)
    ydd, memory = pid_acceleration(ctrl.gains, t, ctrl.reference(t), y, J @ qd, memory)
    out = coupling_law(M, b, J, a, ydd, passive=arm.actuation.passive, policy=ctrl.policy,
                       torque_limit=arm.actuation.torque_limit_array,
                       row_scale=measure_scales(ctrl.coords))
    return out.tau, memory, out.measure


def test_mjcf_paper_arm_torque_is_the_closed_form_arms():
    pytest.importorskip("mujoco")
    u = CouplingController(load_mjcf(MJCF), ["tip.y"], reference=Step([0.05]))
    p = CouplingController(paper_arm(), ["y"], reference=Step([0.05]))
    assert u._terms is not None
    seq = [(0.01 * i, q, qd) for i, (q, qd) in enumerate(states(20, 2))]
    run_both(u, p, seq)
    with pytest.raises(NonFiniteError, match="t=0.2"):
        u.compute(0.2, np.array([np.nan, 0.0]), np.zeros(2), u.reset())


def spatial_cases():
    from test_independent_arms import LIFT_ARM, urdf_spatial

    yield "urdf", urdf_spatial, ["tool.z", "hand.x", "turret"]  # wrist passive
    yield "mjcf", lambda: load_mjcf(LIFT_ARM), ["tool.x", "tool.y", "tool.z", "roll"]


@pytest.mark.parametrize("case", ["urdf", "mjcf"])
def test_spatial_arm_with_several_frames_and_a_joint_matches_the_readable_composition(case):
    if case == "mjcf":
        pytest.importorskip("mujoco")
    _, make, names = next(c for c in spatial_cases() if c[0] == case)
    arm = make()
    ctrl = CouplingController(arm, names, reference=Step(0.1 * np.arange(1, len(names) + 1)),
                              policy=SingularityPolicy(mode="damped"))
    assert ctrl._terms is not None
    rng = np.random.default_rng(11)
    m1 = m2 = ctrl.reset()
    for i in range(20):
        q, qd = rng.uniform(-1.0, 1.0, arm.n), rng.uniform(-2.0, 2.0, arm.n)
        t = 0.01 * i
        tau, m1, mu = ctrl.compute(t, q, qd, m1)
        tau0, m2, mu0 = readable_step(ctrl, t, q, qd, m2)
        np.testing.assert_allclose(tau, tau0, rtol=1e-12, atol=1e-10)
        assert abs(mu - mu0) <= 1e-10
        np.testing.assert_allclose(m1.integral, m2.integral, rtol=0, atol=1e-14)
        # the arm's one-pass control_terms gives mass_and_bias and evaluate's numbers
        M, b, y, J, a = arm.control_terms(ctrl.coords, q, qd)
        M0, b0 = arm.mass_and_bias(q, qd)
        for got, want in zip((M, b, y, J, a), (M0, b0, *ctrl.coords.evaluate(q, qd)),
                             strict=True):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        assert np.all(M == M.T)


def test_memory_passed_in_is_not_modified():
    u = CouplingController(load_urdf(URDF), ["tip.y"], reference=Step([0.05]))
    mem = PIDMemory(np.array([0.01]), 0.0)
    q = paper_arm().inverse_kinematics(0.4, 0.0)
    _, new, _ = u.compute(0.1, q, np.zeros(2), mem)
    assert mem.integral[0] == 0.01 and new.integral[0] != 0.01


@pytest.mark.parametrize("fmt", ["urdf", "mjcf"])
def test_copied_and_pickled_controllers_compute_the_same_torques_on_their_own_data(fmt):
    import copy
    import pickle

    if fmt == "mjcf":
        pytest.importorskip("mujoco")
    arm = load_urdf(URDF) if fmt == "urdf" else load_mjcf(MJCF)
    ctrl = CouplingController(arm, ["tip.y"], reference=Step([0.05]))
    (q, qd), (q2, qd2) = states(2, 9)
    want = ctrl.compute(0.1, q, qd, ctrl.reset())[0]
    for other in (copy.deepcopy(ctrl), pickle.loads(pickle.dumps(ctrl))):
        assert other._terms.data is not ctrl._terms.data
        ctrl.compute(0.1, q2, qd2, ctrl.reset())  # the original moves its engine data on
        np.testing.assert_array_equal(other.compute(0.1, q, qd, other.reset())[0], want)
