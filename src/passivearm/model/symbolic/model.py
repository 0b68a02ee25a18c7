"""Builders of the symbolic model: the planar family and serial/tree chains (module doc of
:mod:`passivearm.model.symbolic`).

Planar arm (absolute angles theta_k = q_1 + ... + q_k, docs/method.md section 6 and
passivearm.model.planar)::

    C_k  = sum_{a<k} l_a (cos, sin)(theta_a) + c_k (cos, sin)(theta_k)
    M    = sum_k [ m_k J_k^T J_k + I_k w_k w_k^T ] + diag(J_M)   (J_k = dC_k/dq, w_k = dtheta_k/dq)
    b    = sum_k m_k J_k^T (Jdot_k qd - g) + D qd + F sgn(qd)   (F tanh(qd / v) where v > 0)

Chain of bodies (URDF through Pinocchio, MJCF through MuJoCo): each body has a parent, a
constant placement (R_0, p_0) in its parent's frame and joints applied in order, a hinge
turning the frame by q - q_ref about a unit axis a through an anchor c (Rodrigues
R = I + sin K + (1 - cos) K^2, K = [a]x), a slide moving it by (q - q_ref) a. In world
coordinates, with joint j's motion axis S_j = (a_j, c_j x a_j) (a hinge about the world axis
a_j through the point c_j; a slide (0, a_j)), body k's spatial inertia about the world origin
(m_k, h_k = m_k c_k, I_o,k = R I_k R^T + m_k (|c_k|^2 1 - c_k c_k^T)), its velocity and its
acceleration at qdd = 0 (gravity as the base's acceleration -g)::

    V_k = V_parent + sum_j S_j qd_j        A_k = A_parent + sum_j V_(before j) x S_j qd_j
    f_k = I_k A_k + V_k x* I_k V_k         F_k = f_k + sum of the children's F
    b_j = S_j . F_k(j)                     M_ij = S_i . (I^c_k(i) S_j), j on the path of i

(recursive Newton-Euler and composite-rigid-body, I^c the subtree's summed inertia), then
b += damping qd + friction tanh(qd / v) (sgn(qd) where v = 0) + stiffness (q - q_spring) and
diag(armature) on M. A frame's point p on body k: J's column j = S_j,lin + S_j,ang x p (j on
the path of k) and Jdot qd = a + alpha x p + w x (v + w x p) with (alpha, a) = A_k + (0, g).

Elsewhere (the planar arm's tip), Jdot qd is ``jacobian(J qd, q) qd``. Every expression is
CasADi SX.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from passivearm.errors import UnknownNameError, UnsupportedArmError


def _jdqd(J, q, qd):
    """Jdot qd = d(J qd)/dq qd (the acceleration term at qdd = 0)."""
    return ca.mtimes(ca.jacobian(ca.mtimes(J, qd), q), qd)


def _dense(x):
    return ca.densify(ca.SX(x))


class SymbolicArm:
    """The symbolic model of one arm: ``q``, ``qd`` (SX (n,)), ``M`` (SX (n, n)), ``b``
    (SX (n,)), :meth:`frame` and :meth:`coordinates`. Build with :func:`symbolic_arm`.

    Attributes
    ----------
    arm : the arm it was built from.  n : joints.  kind : ``"planar"`` or ``"chain"``.
    """

    def __init__(self, arm, kind, q, qd, M, b, frames, motion=None):
        self.arm = arm
        self.n = arm.n
        self.kind = kind
        self.q = q
        self.qd = qd
        self.M = M
        self.b = b
        self._frames = frames  # name -> callable returning the (3,) SX position
        # chains: name -> callable returning (p, J, Jdot qd) from the recursive pass
        self._motion = motion or {}

    def frame_names(self) -> tuple[str, ...]:
        """Frames :meth:`frame` knows."""
        return tuple(self._frames)

    def frame(self, name: str):
        """(p (3,) m, J (3, n) m/rad, Jdot qd (3,) m/s^2) of frame ``name``'s origin in
        world axes, SX. :class:`UnknownNameError` if the arm has no such frame."""
        if name not in self._frames:
            raise UnknownNameError(f"unknown frame {name!r}; frames: {list(self._frames)}")
        if name in self._motion:
            return self._motion[name]()
        p = self._frames[name]()
        J = ca.jacobian(p, self.q)
        return p, J, _jdqd(J, self.q, self.qd)

    def coordinates(self, coords):
        """(y (k,), J_y (k, n), Jdot_y qd (k,)) of a :class:`~passivearm.model.CoordinateSet`
        of this arm (or a list of names), SX."""
        from passivearm.kernels.frames import ROW_ANGLE, ROW_JOINT
        from passivearm.kernels.planar import BEARING, JOINT, LINK, RADIUS, TIP_X, TIP_Y
        from passivearm.model.frames import FrameCoordinates
        from passivearm.model.planar_coords import PlanarCoordinates

        if not hasattr(coords, "names"):
            coords = self.arm.coordinates(list(coords))
        q, qd, n = self.q, self.qd, self.n
        rows = []
        if isinstance(coords, PlanarCoordinates) and self.kind == "planar":
            tip = self._frames["tip"]()[:2]
            for kind, idx in zip(coords.kinds, coords.idx, strict=True):
                if kind in (TIP_X, TIP_Y):
                    rows.append(tip[int(kind)])
                elif kind == RADIUS:
                    rows.append(ca.sqrt(ca.dot(tip, tip)))
                elif kind == BEARING:
                    rows.append(ca.atan2(tip[1], tip[0]))
                elif kind == JOINT:
                    rows.append(q[int(idx)])
                elif kind == LINK:
                    rows.append(ca.sum1(q[:int(idx) + 1]))
        elif isinstance(coords, FrameCoordinates) and self.kind == "chain":
            plan, S = coords.compiled_plan()
            pos = [self.frame(f) for f in coords.frames]
            Jr, ar = [], []
            for r, (kind, idx, ax) in enumerate(plan):
                if kind == ROW_JOINT:
                    rows.append(q[int(idx)])
                    Jr.append(ca.DM(np.eye(n)[int(idx)]).T)
                    ar.append(0.0)
                elif kind == ROW_ANGLE:
                    rows.append(float(S[r, n]) + ca.dot(ca.DM(S[r, :n]), q))
                    Jr.append(ca.DM(S[r, :n]).T)
                    ar.append(0.0)
                else:  # a frame position: its J and Jdot qd from the recursive pass
                    p, Jp, ap = pos[int(idx)]
                    rows.append(p[int(ax)])
                    Jr.append(Jp[int(ax), :])
                    ar.append(ap[int(ax)])
            return ca.vertcat(*rows), ca.vertcat(*Jr), ca.vertcat(*ar)
        else:
            raise UnsupportedArmError(
                f"the symbolic model has no coordinates {coords!r} for this arm; use the "
                "arm's own coordinates (arm.coordinates(names))")
        y = ca.vertcat(*rows)
        J = ca.jacobian(y, q)
        return y, J, _jdqd(J, q, qd)

    def terms(self, coords, name: str = "terms", *, cse: bool = True) -> ca.Function:
        """casadi.Function (q, qd) -> (M, b, y, J_y, Jdot_y qd), every output dense,
        common subexpressions merged: the straight-line part of one control step."""
        y, J, a = self.coordinates(coords)
        outs = [_dense(x) for x in (self.M, self.b, y, J, a)]
        if cse:
            outs = ca.cse(outs)
        return ca.Function(name, [self.q, self.qd], outs, ["q", "qd"],
                           ["M", "b", "y", "Jy", "ay"])

    def dynamics(self, name: str = "dynamics", *, cse: bool = True) -> ca.Function:
        """casadi.Function (q, qd) -> (M, b), dense."""
        outs = [_dense(self.M), _dense(self.b)]
        if cse:
            outs = ca.cse(outs)
        return ca.Function(name, [self.q, self.qd], outs, ["q", "qd"], ["M", "b"])

    def __repr__(self):
        return f"SymbolicArm({self.arm!r})"


def symbolic_arm(arm) -> SymbolicArm:
    """The :class:`SymbolicArm` of a PlanarArm, a UrdfArm or an MjcfArm (module doc).

    Raises :class:`~passivearm.errors.UnsupportedArmError` for any other arm, or for model
    features the symbolic model does not carry (MuJoCo tendons, fluid forces, gravity
    compensation; joints that are not revolute/hinge or prismatic/slide).
    """
    from passivearm.model.planar import PlanarArm

    if isinstance(arm, PlanarArm):
        return _planar(arm)
    cls = type(arm).__name__
    if cls == "UrdfArm":
        return _chain(arm, *_from_pinocchio(arm))
    if cls == "MjcfArm":
        return _chain(arm, *_from_mujoco(arm))
    raise UnsupportedArmError(
        f"the symbolic model supports PlanarArm, URDF and MJCF arms, not {cls}; load the arm "
        "from a URDF or MJCF file")


# -- planar -----------------------------------------------------------------------------------
def _planar(arm) -> SymbolicArm:
    """The planar arm's model: the tip from the sines and cosines of the absolute angles
    theta_k (as the readable path computes it: the bearing near r = 0 amplifies any other
    rounding), M and b in the joint angles' sines and cosines, which the angle-subtraction
    formulas give from the same pairs (sin q_k = S_k C_(k-1) - C_k S_(k-1), ...), with M and
    its velocity terms taken at q_1 = 0 (module doc): one sine and cosine per joint and the
    cheap relative-angle M, b."""
    n = arm.n
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    P, g = np.asarray(arm.params, float), np.asarray(arm.gravity, float)
    _, _, tip = planar_expressions(P, g, q, qd)
    S, C = ca.SX.sym("S", n), ca.SX.sym("C", n)
    M, b_all, _ = planar_expressions(P, g, q, qd, trig=(S, C))
    has_g = bool(np.any(g != 0.0))
    b_free = (planar_expressions(P, np.zeros(2), q, qd, trig=(S, C))[1] if has_g
              else b_all)
    at0 = (ca.vertcat(S[0], C[0]), ca.vertcat(0.0, 1.0))
    M = ca.substitute(M, *at0)
    b = ca.substitute(b_free, *at0)
    if has_g:
        b = b + ca.substitute(b_all, qd, ca.SX.zeros(n, 1))
    sa, cc = [], []
    acc: int | ca.SX = 0
    for k in range(n):  # the absolute angles' pairs, as the tip's (CSE merges them)
        acc = acc + q[k]
        sa.append(ca.sin(acc))
        cc.append(ca.cos(acc))
    s_rel = [sa[0]] + [sa[k] * cc[k - 1] - cc[k] * sa[k - 1] for k in range(1, n)]
    c_rel = [cc[0]] + [cc[k] * cc[k - 1] + sa[k] * sa[k - 1] for k in range(1, n)]
    joint = ca.vertcat(*s_rel, *c_rel)
    M = ca.substitute(M, ca.vertcat(S, C), joint)
    b = ca.substitute(b, ca.vertcat(S, C), joint)
    frames = {"tip": lambda: ca.vertcat(tip, 0)}
    return SymbolicArm(arm, "planar", q, qd, M, b, frames)


def planar_expressions(P, g, q, qd, *, coulomb: bool = True, angle_addition: bool = False,
                       trig=None):
    """(M (n, n), b (n,), tip (2,)) of the planar arm with parameter table P (n, 8) and
    gravity g (2,) (module doc), SX in q, qd (n,).

    P and g are numbers (a loaded arm: :func:`symbolic_arm`) or CasADi symbols (the
    parametric kernels generated by :mod:`passivearm.model.symbolic.generate`, one for every
    arm of n joints). ``coulomb=False`` leaves the Coulomb term F sgn/tanh(qd / v) out of b
    (with symbolic P it cannot be decided whether F or v vanish; the generated kernels add
    :func:`passivearm.kernels.friction.coulomb_friction_scalar`, the same formula).
    ``angle_addition``: (cos, sin)(theta_k) from (cos, sin)(q_k) by the angle-addition
    formulas (one sine and cosine per joint, which the generated kernels share between the
    tip and M, b in the relative angles) instead of the sine and cosine of the sums; the same
    values to rounding. The symbolic arm's tip (the C export's) keeps the sums, the readable
    path's rounding: the bearing coordinate near r = 0 amplifies the difference to 1e-10.
    ``trig``: SX symbols (S, C) (n,) standing for (sin, cos)(q_k): the angle-addition form on
    them, every derivative by the chain rule dS_k/dq_k = C_k, dC_k/dq_k = -S_k (so that the
    caller may substitute any expressions of the same values for them).
    """
    from passivearm.model.planar import (
        COM,
        COULOMB,
        COULOMB_VEL,
        INERTIA,
        LENGTH,
        MASS,
        ROTOR,
        VISCOUS,
    )

    n = q.shape[0]
    gv = ca.DM(g) if isinstance(g, np.ndarray) else g
    if trig is None:
        def jac(x):
            return ca.jacobian(x, q)
    else:
        S, C = trig

        def jac(x):  # d/dq of x(q, S(q), C(q))
            return (ca.jacobian(x, q) + ca.mtimes(ca.jacobian(x, S), ca.diag(C))
                    - ca.mtimes(ca.jacobian(x, C), ca.diag(S)))
    if angle_addition or trig is not None:
        # from (cos, sin)(q_k): one pair per joint, shared with M's q_2 .. q_n
        def sc(k):
            return (ca.sin(q[k]), ca.cos(q[k])) if trig is None else (S[k], C[k])
        s0, c0 = sc(0)
        s, c = [s0], [c0]
        for k in range(1, n):
            sk, ck = sc(k)
            s_prev, c_prev = s[-1], c[-1]
            s.append(s_prev * ck + c_prev * sk)
            c.append(c_prev * ck - s_prev * sk)
    else:
        s, c = [], []
        acc = 0
        for k in range(n):
            acc = acc + q[k]
            s.append(ca.sin(acc))
            c.append(ca.cos(acc))
    M = ca.SX.zeros(n, n)
    b = ca.SX.zeros(n, 1)
    base = ca.SX.zeros(2, 1)
    for k in range(n):
        Ck = base + P[k, COM] * ca.vertcat(c[k], s[k])
        Jk = jac(Ck)
        wk = ca.DM([1.0 if i <= k else 0.0 for i in range(n)])
        M += P[k, MASS] * ca.mtimes(Jk.T, Jk) + P[k, INERTIA] * ca.mtimes(wk, wk.T)
        b += P[k, MASS] * ca.mtimes(Jk.T, ca.mtimes(jac(ca.mtimes(Jk, qd)), qd) - gv)
        base = base + P[k, LENGTH] * ca.vertcat(c[k], s[k])
    for i in range(n):
        M[i, i] += P[i, ROTOR]
        b[i] += P[i, VISCOUS] * qd[i]
        if coulomb:
            F, v = P[i, COULOMB], P[i, COULOMB_VEL]
            if F != 0.0:
                b[i] += F * (ca.tanh(qd[i] / v) if v > 0.0 else ca.sign(qd[i]))
    return M, b, base


# -- chains -----------------------------------------------------------------------------------
@dataclass
class _Body:
    parent: int            # index into the body list, -1 for the world
    R0: np.ndarray         # (3, 3) placement in the parent's frame at q = q_ref
    p0: np.ndarray         # (3,)
    joints: list = field(default_factory=list)  # (kind "hinge"/"slide", axis, anchor, qi, qref)
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


def _skew(a):
    return ca.DM([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _rot(axis, angle):
    K = _skew(axis)
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * ca.mtimes(K, K)


def _cross(a, b):
    """a x b of two (3,) SX vectors, element by element (CasADi folds the zeros)."""
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0])


def _inertia_apply(m, h, Io, w, v):
    """The spatial inertia (m, first moment h = m c, rotational inertia Io about the world
    origin) times the motion (w, v) (angular; linear velocity of the point at the world
    origin): (Io w + h x v, m v - h x w)."""
    return ca.mtimes(Io, w) + _cross(h, v), m * v - _cross(h, w)


def _chain(arm, bodies, frames, extras) -> SymbolicArm:
    n = arm.n
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    g = ca.DM(np.asarray(arm.gravity, float))
    zero = ca.SX.zeros(3, 1)
    poses: list[tuple[ca.SX, ca.SX]] = []   # (R (3, 3), p (3,)) per body, world
    joints: list[list] = []  # per body: [(joint, S angular (3,), S linear at the origin (3,))]
    for bd in bodies:
        if bd.parent < 0:
            R, p = ca.SX(ca.DM.eye(3)), ca.SX.zeros(3, 1)
        else:
            R, p = poses[bd.parent]
        p = p + ca.mtimes(R, ca.DM(bd.p0))
        R = ca.mtimes(R, ca.DM(bd.R0))
        js = []
        for kind, axis, anchor, qi, qref in bd.joints:
            ang = q[qi] - qref
            a = ca.mtimes(R, ca.DM(axis))
            if kind == "hinge":
                Rj = _rot(axis, ang)
                c = ca.DM(anchor)
                js.append((qi, a, _cross(p + ca.mtimes(R, c), a)))
                p = p + ca.mtimes(R, c - ca.mtimes(Rj, c))
                R = ca.mtimes(R, Rj)
            else:
                js.append((qi, zero, a))
                p = p + a * ang
        poses.append((R, p))
        joints.append(js)
    # spatial inertia of each body about the world origin, and the recursive pass in world
    # coordinates: V_k = V_parent + sum S_j qd_j, A_k = A_parent + sum V_(before j) x S_j qd_j
    # (A_world = -g: gravity as the base's acceleration), f_k = I_k A_k + V_k x* I_k V_k
    nb = len(bodies)
    inert = []
    V: list[tuple] = []
    A: list[tuple] = []
    for k, (bd, (R, p)) in enumerate(zip(bodies, poses, strict=True)):
        com = p + ca.mtimes(R, ca.DM(bd.com))
        Ic = ca.mtimes(ca.mtimes(R, ca.DM(bd.inertia)), R.T)
        m = bd.mass
        Io = Ic + m * (ca.dot(com, com) * ca.SX.eye(3) - ca.mtimes(com, com.T))
        inert.append((m, m * com, Io))
        if bd.parent < 0:
            w, v, aw, av = zero, zero, zero, -g
        else:
            w, v = V[bd.parent]
            aw, av = A[bd.parent]
        for qi, sw, sv in joints[k]:
            uw, uv = sw * qd[qi], sv * qd[qi]
            aw = aw + _cross(w, uw)
            av = av + _cross(w, uv) + _cross(v, uw)
            w, v = w + uw, v + uv
        V.append((w, v))
        A.append((aw, av))
    force = []
    for k in range(nb):
        m, h, Io = inert[k]
        w, v = V[k]
        fw, fv = _inertia_apply(m, h, Io, *A[k])
        pw, pv = _inertia_apply(m, h, Io, w, v)
        force.append([fw + _cross(w, pw) + _cross(v, pv), fv + _cross(w, pv)])
    comp = [list(x) for x in inert]  # composite (m, h, Io) of each body's subtree
    for k in range(nb - 1, -1, -1):  # children come after their parents
        par = bodies[k].parent
        if par >= 0:
            for i in range(3):
                comp[par][i] = comp[par][i] + comp[k][i]
            force[par][0] = force[par][0] + force[k][0]
            force[par][1] = force[par][1] + force[k][1]
    M = ca.SX.zeros(n, n)
    b = ca.SX.zeros(n, 1)
    for k in range(nb):
        for qi, sw, sv in joints[k]:
            b[qi] = ca.dot(sw, force[k][0]) + ca.dot(sv, force[k][1])
            # M_ij = S_i . (I^c S_j) for i on the path from body k to the root (CRBA)
            mk, hk, Ik = comp[k]
            fw, fv = _inertia_apply(mk, hk, Ik, sw, sv)
            kk = k
            while kk >= 0:
                for qj, tw, tv in joints[kk]:
                    if kk == k and qj == qi:
                        break
                    M[qi, qj] = M[qj, qi] = ca.dot(tw, fw) + ca.dot(tv, fv)
                kk = bodies[kk].parent
            M[qi, qi] = ca.dot(sw, fw) + ca.dot(sv, fv)
    armature, damping, friction, stiffness, qspring = extras
    fv = np.asarray(getattr(arm, "friction_velocity", np.zeros(n)), float)
    for i in range(n):
        M[i, i] += float(armature[i])
        b[i] += float(damping[i]) * qd[i]
        if friction[i] != 0.0:  # passivearm.model.friction.coulomb_friction
            vf = float(fv[i])
            b[i] += float(friction[i]) * (ca.tanh(qd[i] / vf) if vf > 0.0 else ca.sign(qd[i]))
        if stiffness[i] != 0.0:
            b[i] += float(stiffness[i]) * (q[i] - float(qspring[i]))

    def frame_fn(body, R0, p0):
        def pos():
            if body < 0:
                return ca.SX(ca.DM(p0))
            Rb, pb = poses[body]
            return pb + ca.mtimes(Rb, ca.DM(p0))
        return pos

    def motion_fn(body, R0, p0):
        # a point fixed to the body: J's column j = S_j,lin + S_j,ang x p on the body's path;
        # Jdot qd = a + alpha x p + w x (v + w x p), (alpha, a) the body's spatial
        # acceleration at qdd = 0 without gravity (A_k + g: the base's -g, undone)
        def motion():
            p = frame_fn(body, R0, p0)()
            J = ca.SX.zeros(3, n)
            if body < 0:
                return p, J, ca.SX.zeros(3, 1)
            kk = body
            while kk >= 0:
                for qj, tw, tv in joints[kk]:
                    J[:, qj] = tv + _cross(tw, p)
                kk = bodies[kk].parent
            w, v = V[body]
            aw, av = A[body]
            return p, J, av + g + _cross(aw, p) + _cross(w, v + _cross(w, p))
        return motion

    fr = {name: frame_fn(*spec) for name, spec in frames.items()}
    mo = {name: motion_fn(*spec) for name, spec in frames.items()}
    return SymbolicArm(arm, "chain", q, qd, M, b, fr, mo)


def _from_pinocchio(arm):
    """Bodies (one per Pinocchio joint, the joint frame), frames and extras of a UrdfArm."""
    model = arm._model
    bodies = []
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        short = jm.shortname()
        kind = "hinge" if short.startswith("JointModelR") else "slide"
        last = short[-1]
        if short in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRUBX",
                     "JointModelRUBY", "JointModelRUBZ", "JointModelPX", "JointModelPY",
                     "JointModelPZ"):
            axis = np.eye(3)["XYZ".index(last)]
        else:
            ext = jm.extract() if hasattr(jm, "extract") else jm
            axis = np.asarray(getattr(ext, "axis", None), float).reshape(-1)
            if axis.shape != (3,):
                raise UnsupportedArmError(
                    f"{arm.source}: joint {model.names[jid]!r} ({short}) has no axis the "
                    "symbolic model can read; use revolute or prismatic joints")
            axis = axis / np.linalg.norm(axis)
        pl = model.jointPlacements[jid]
        Y = model.inertias[jid]
        bodies.append(_Body(parent=int(model.parents[jid]) - 1,
                            R0=np.array(pl.rotation), p0=np.array(pl.translation),
                            joints=[(kind, axis, np.zeros(3), jid - 1, 0.0)],
                            mass=float(Y.mass), com=np.array(Y.lever),
                            inertia=np.array(Y.inertia)))
    frames = {}
    for name, fid in arm._frame_ids.items():
        f = model.frames[fid]
        frames[name] = (int(f.parentJoint) - 1, np.array(f.placement.rotation),
                        np.array(f.placement.translation))
    n = arm.n
    extras = (arm.armature, arm.damping, arm.friction, np.zeros(n), np.zeros(n))
    return bodies, frames, extras


def _quat(qw):
    w, x, y, z = (float(v) for v in qw)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _from_mujoco(arm):
    """Bodies (MuJoCo's, world excluded), frames (sites, then bodies) and extras of an
    MjcfArm; UnsupportedArmError for what the symbolic model does not carry."""
    m = arm.model
    src = arm.source
    if m.ntendon:
        raise UnsupportedArmError(f"{src}: tendons are not in the symbolic model; remove them")
    if m.opt.density > 0.0 or m.opt.viscosity > 0.0:
        raise UnsupportedArmError(f"{src}: fluid forces (option density/viscosity) are not in "
                                  "the symbolic model; set them to 0")
    if hasattr(m, "body_gravcomp") and np.any(np.asarray(m.body_gravcomp) != 0.0):
        raise UnsupportedArmError(f"{src}: gravcomp is not in the symbolic model; remove it")
    if m.nv != m.njnt or m.nq != m.nv:
        raise UnsupportedArmError(f"{src}: only hinge and slide joints are supported")
    bodies = []
    for bid in range(1, m.nbody):
        joints = []
        for j in range(int(m.body_jntadr[bid]), int(m.body_jntadr[bid]) + int(m.body_jntnum[bid])):
            t = int(m.jnt_type[j])
            if t not in (2, 3):
                raise UnsupportedArmError(f"{src}: joint {arm.joint_names[j]!r} is not a hinge "
                                          "or slide")
            joints.append(("hinge" if t == 3 else "slide", np.array(m.jnt_axis[j], float),
                           np.array(m.jnt_pos[j], float), int(m.jnt_dofadr[j]),
                           float(m.qpos0[int(m.jnt_qposadr[j])])))
        Ri = _quat(m.body_iquat[bid])
        bodies.append(_Body(parent=int(m.body_parentid[bid]) - 1, R0=_quat(m.body_quat[bid]),
                            p0=np.array(m.body_pos[bid], float), joints=joints,
                            mass=float(m.body_mass[bid]), com=np.array(m.body_ipos[bid], float),
                            inertia=Ri @ np.diag(np.asarray(m.body_inertia[bid], float)) @ Ri.T))
    frames = {}
    for name, bid in arm._bodies.items():
        frames[name] = (bid - 1, np.eye(3), np.zeros(3))
    for name, sid in arm._sites.items():  # a site wins over a body of the same name
        frames[name] = (int(m.site_bodyid[sid]) - 1, _quat(m.site_quat[sid]),
                        np.array(m.site_pos[sid], float))
    qspring = np.array([m.qpos_spring[int(m.jnt_qposadr[j])] for j in range(m.njnt)])
    stiff = np.array(m.jnt_stiffness, float)
    extras = (np.array(m.dof_armature, float), np.array(m.dof_damping, float),
              np.array(arm.friction, float), stiff, qspring)
    return bodies, frames, extras


def stacked_solve(n: int) -> tuple[ca.Function, ca.Function]:
    """det A and x = A^-1 r = adj(A) r / det A of an n x n system in closed form:

        det(A) -> det;   (A (n, n), r (n,)) -> (det, x (n,))

    (CasADi functions ``det<n>``, ``solve<n>``; A is read column-major, CasADi's order).
    The one source of the straight-line solve of the stacked law: the generated numba
    kernels (:mod:`passivearm.model.symbolic.generate`) and the exported C
    (:mod:`passivearm.codegen`) emit it. Meant for small n (the adjugate has n! terms)."""
    A = ca.SX.sym("A", n, n)
    r = ca.SX.sym("r", n)
    det = ca.det(A)
    adj = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            rows = [k for k in range(n) if k != j]
            cols = [k for k in range(n) if k != i]
            adj[i, j] = (-1) ** (i + j) * ca.det(A[rows, cols]) if n > 1 else 1
    x = ca.mtimes(adj, r) / det
    return (ca.Function(f"det{n}", [A], ca.cse([det]), ["A"], ["det"]),
            ca.Function(f"solve{n}", [A, r], ca.cse([det, x]), ["A", "r"], ["det", "x"]))
