"""The symbolic model (CasADi SX) of every supported arm against the closed form, Pinocchio and
MuJoCo at random states, to 1e-12 relative: M, b (with friction), frame positions, J and
Jdot qd, and the operational coordinates the controllers use."""

import math

import numpy as np
import pytest

ca = pytest.importorskip("casadi")
pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

from passivearm.data.models import path  # noqa: E402
from passivearm.errors import UnknownNameError, UnsupportedArmError  # noqa: E402
from passivearm.model.base import Actuation, Arm  # noqa: E402
from passivearm.model.friction import coulomb_friction  # noqa: E402  (the arms' own)
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.model.planar import PlanarArm, paper_arm  # noqa: E402
from passivearm.model.symbolic import symbolic_arm  # noqa: E402
from passivearm.model.symbolic.emit import emit_c, emit_python  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402

TOL = 1e-12

# a hinge off its body origin, a slide joint, a rotated body and site, a spring, a joint ref
MJCF = """
<mujoco>
  <compiler inertiafromgeom="false" angle="radian"/>
  <option gravity="0.3 -2 -9.81"/>
  <worldbody>
    <body name="b1" pos="0.1 0 0.2" quat="0.9 0.1 0.3 0.2">
      <joint name="h1" type="hinge" axis="0.2 0.3 1" pos="0.05 0 0" damping="0.4"
             armature="0.02" ref="0.3"/>
      <inertial pos="0.1 0.02 0" quat="0.8 0.2 0.1 0.5" mass="1.2"
                diaginertia="0.004 0.003 0.002"/>
      <body name="b2" pos="0.25 0 0" euler="0.3 0.1 -0.2">
        <joint name="s2" type="slide" axis="1 0.2 0" stiffness="3" springref="0.05"
               damping="0.1"/>
        <inertial pos="0.05 0 0.01" mass="0.7" diaginertia="0.002 0.001 0.001"/>
        <body name="b3" pos="0.1 0.05 0">
          <joint name="h3" type="hinge" axis="0 1 0" frictionloss="0.2"/>
          <inertial pos="0.08 0 0" mass="0.4" fullinertia="0.001 0.002 0.0015 1e-4 0 2e-4"/>
          <site name="tip" pos="0.16 0.01 -0.02" quat="0.7 0 0.7 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="h1"/><motor joint="s2"/></actuator>
</mujoco>"""

URDF = """<robot name="rpr">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0 0.02" rpy="0.1 0.2 0.3"/><mass value="1.1"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" iyz="0.002" izz="0.015"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.05 0 0"/><mass value="0.6"/>
    <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.005"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.1 0.01 0"/><mass value="0.3"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0.2 0 0.1"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
    <dynamics damping="0.3" friction="0.1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0" rpy="0 0.3 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="5"/></joint>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="tool_fixed" type="fixed"><parent link="l3"/><child link="tool"/>
    <origin xyz="0.2 0.02 0" rpy="0 0 0.4"/></joint>
</robot>"""


def _num(f, *args):
    return [np.array(v) for v in f(*args)]


def _close(got, want, what):
    got, want = np.asarray(got, float).reshape(np.shape(want)), np.asarray(want, float)
    err = np.max(np.abs(got - want)) / max(1.0, np.max(np.abs(want)))
    assert err <= TOL, f"{what}: relative error {err:.3g}"


def _states(n, count=40, seed=5):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-math.pi, math.pi, n), rng.uniform(-4, 4, n)


PLANAR = [
    paper_arm(coulomb=[0.2, 0.05], coulomb_velocity=[0.0, 0.3]),
    PlanarArm([1.5, 1.0, 0.5], [0.3, 0.25, 0.2], passive=[1, 2], viscous=[0.5, 0.2, 0.1],
              coulomb=[0.3, 0.0, 0.1], rotor_inertia=[0.05, 0.0, 0.01], gravity=(0.5, -9.81)),
]


@pytest.mark.parametrize("arm", PLANAR, ids=["paper-friction", "planar3-gravity"])
def test_planar_equals_the_closed_form(arm):
    sym = symbolic_arm(arm)
    names = ["x", "y", "r", "theta", arm.joint_names[1], f"link{arm.n}.angle"]
    coords = arm.coordinates(names)
    f = ca.Function("f", [sym.q, sym.qd], [sym.M, sym.b, *sym.coordinates(coords)])
    for q, qd in _states(arm.n):
        q[1:] *= 0.8  # the tip away from joint 1, where r and theta lose all precision
        M, b, y, J, a = _num(f, q, qd)
        M0, b0 = arm.mass_and_bias(q, qd)
        y0, J0, a0 = coords.evaluate(q, qd)
        for got, want, what in ((M, M0, "M"), (b, b0, "b"), (y, y0, "y"), (J, J0, "J"),
                                (a, a0, "Jdot qd")):
            _close(got, want, what)


def _mjcf_reference(arm, q, qd, site):
    m, d = arm.model, mujoco.MjData(arm.model)
    d.qpos[:], d.qvel[:] = q, qd
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    b = d.qfrc_bias - d.qfrc_passive + coulomb_friction(qd, arm.friction, arm.friction_velocity)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, jr, sid)
    jdp, jdr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacDot(m, d, jdp, jdr, d.site_xpos[sid].reshape(3, 1), int(m.site_bodyid[sid]))
    return M, b, np.array(d.site_xpos[sid]), jp, jdp @ qd


@pytest.mark.parametrize("source,site", [(MJCF, "tip"),
                                         (path("spatial6_failed.xml"), "tool_tip"),
                                         (path("planar3_rpp.xml"), "tip")],
                         ids=["inline-slide", "spatial6", "planar3"])
def test_mjcf_chain_equals_mujoco(source, site):
    arm = load_mjcf(source)
    sym = symbolic_arm(arm)
    f = ca.Function("f", [sym.q, sym.qd], [sym.M, sym.b, *sym.frame(site)])
    for q, qd in _states(arm.n):
        got = _num(f, q, qd)
        for g, w, what in zip(got, _mjcf_reference(arm, q, qd, site),
                              ("M", "b", "site position", "J", "Jdot qd"), strict=True):
            _close(g, w, what)


def _pin_reference(arm, q, qd, frame):
    model, data = arm._model, arm._model.createData()
    pq = arm._pin_q(q)
    M = np.array(pin.crba(model, data, pq))
    M = np.triu(M) + np.triu(M, 1).T + np.diag(arm.armature)
    b = np.array(pin.nonLinearEffects(model, data, pq, qd)) + arm.damping * qd \
        + coulomb_friction(qd, arm.friction, arm.friction_velocity)
    fid = model.getFrameId(frame)
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    pin.forwardKinematics(model, data, pq, qd, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    J = pin.computeFrameJacobian(model, data, pq, fid, rf)[:3]
    acc = pin.getFrameClassicalAcceleration(model, data, fid, rf).linear
    return M, b, np.array(data.oMf[fid].translation), J, np.array(acc)


@pytest.mark.parametrize("source,frame", [(URDF, "tool"),
                                          (path("spatial6_failed.urdf"), "tool_tip"),
                                          (path("arai_tachi.urdf"), "tip")],
                         ids=["inline-prismatic", "spatial6", "paper"])
def test_urdf_chain_equals_pinocchio(source, frame):
    arm = load_urdf(source, armature=0.01)
    sym = symbolic_arm(arm)
    f = ca.Function("f", [sym.q, sym.qd], [sym.M, sym.b, *sym.frame(frame)])
    for q, qd in _states(arm.n):
        got = _num(f, q, qd)
        for g, w, what in zip(got, _pin_reference(arm, q, qd, frame),
                              ("M", "b", "frame position", "J", "Jdot qd"), strict=True):
            _close(g, w, what)


@pytest.mark.parametrize("load,source,names", [
    (load_urdf, path("spatial6_failed.urdf"), ["tool_tip.x", "tool_tip.z", "j2", "j3", "j6"]),
    (load_mjcf, path("planar3_rrp.xml"), ["tip.x", "link3.angle"]),
])
def test_frame_coordinates_equal_the_arm_s(load, source, names):
    arm = load(source)
    coords = arm.coordinates(names)
    f = symbolic_arm(arm).terms(coords)
    for q, qd in _states(arm.n, 20):
        M, b, y, J, a = _num(f, q, qd)
        M0, b0, y0, J0, a0 = arm.control_terms(coords, q, qd)
        for got, want, what in ((M, M0, "M"), (b, b0, "b"), (y, y0, "y"), (J, J0, "J"),
                                (a, a0, "Jdot qd")):
            _close(got, want, what)


def test_generated_python_is_the_casadi_function():
    arm = PLANAR[0]
    f = symbolic_arm(arm).terms(arm.coordinates(["y"]))
    src = emit_python(f, "terms")
    ns = {"math": math}
    exec(compile(src, "<generated>", "exec"), ns)
    for q, qd in _states(2, 10):
        want = _num(f, q, qd)
        got = [np.zeros((2, 2)), np.zeros(2), np.zeros(1), np.zeros((1, 2)), np.zeros(1)]
        ns["terms"](q, qd, *got)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g.reshape(w.shape), w)
    assert "PA_SIN(" in emit_c(f, "pa_terms") and "math." not in emit_c(f, "pa_terms")


class _OtherArm(Arm):
    joint_names = ("a", "b")
    actuation = Actuation(n=2, passive=(1,))

    def mass_matrix(self, q):
        return np.eye(2)

    def bias(self, q, qd):
        return np.zeros(2)

    def coordinates(self, names):
        # an arm the symbolic model does not know; it needs no coordinates for this test
        raise UnknownNameError(f"this test arm has no operational coordinates ({names})")


def test_unsupported_arms_and_frames_are_refused():
    with pytest.raises(UnsupportedArmError, match="PlanarArm, URDF and MJCF"):
        symbolic_arm(_OtherArm())
    tendon = MJCF.replace("</worldbody>", "</worldbody><tendon><fixed name='t'>"
                          "<joint joint='h1' coef='1'/></fixed></tendon>")
    with pytest.raises(UnsupportedArmError, match="tendons"):
        symbolic_arm(load_mjcf(tendon))
    with pytest.raises(UnknownNameError, match="nope"):
        symbolic_arm(paper_arm()).frame("nope")


@pytest.mark.parametrize("load,source", [(load_urdf, URDF),
                                         (load_urdf, path("spatial6_failed.urdf")),
                                         (load_mjcf, MJCF)],
                         ids=["urdf-prismatic", "urdf-spatial6", "mjcf-slide-spring"])
def test_forward_dynamics_solves_the_reference_m_and_b(load, source):
    """qdd = M^-1 (tau - b) of the plant (unrolled LDL^T on the symbolic M, b) satisfies the
    engine's M qdd + b = tau to 1e-12 of its terms (a backward error: M's conditioning does
    not enter), and spd_solve is the same solve on a given M."""
    from passivearm.model.symbolic.model import spd_solve

    arm = load(source)
    sym = symbolic_arm(arm)
    acc, solve = sym.forward_dynamics(), spd_solve(arm.n)
    rng = np.random.default_rng(2)
    for q, qd in _states(arm.n, 20):
        M0, b0 = arm.mass_and_bias(q, qd)
        tau = rng.normal(0.0, 3.0, arm.n)
        qdd = np.array(acc(q, qd, tau)).ravel()
        scale = np.abs(M0) @ np.abs(qdd) + np.abs(b0) + np.abs(tau)
        assert np.all(np.abs(M0 @ qdd + b0 - tau) <= TOL * scale), (q, qd)
        x = np.array(solve(M0, tau - b0)).ravel()
        assert np.all(np.abs(M0 @ x + b0 - tau) <= TOL * scale)
