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

from contextlib import contextmanager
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

    def forward_dynamics(self, name: str = "acc", *, cse: bool = True) -> ca.Function:
        """casadi.Function (q, qd, tau) -> qdd = M(q)^-1 (tau - b(q, qd)) (n,) rad/s^2, every
        joint free, tau (n,) N m the generalised forces: the plant's acceleration, solved by
        the unrolled LDL^T of M (:func:`ldl_solve`) on the same M, b."""
        tau = ca.SX.sym("tau", self.n)
        qdd = ldl_solve(self.M, tau - self.b)
        outs = [_dense(qdd)]
        if cse:
            with _as_written():  # keeps ldl_solve's products by the reciprocals
                outs = ca.cse(outs)
        return ca.Function(name, [self.q, self.qd, tau], outs, ["q", "qd", "tau"], ["qdd"])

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


def _snap(x):
    """Constants of a placement with the rounding of exact right angles removed (cos(pi/2) =
    6e-17 -> 0, 1 - 1e-16 -> 1), so that the generated code folds them: a change below
    1e-15 of any entry."""
    x = np.array(x, float)
    r = np.round(x)
    near = np.abs(x - r) <= _SNAP
    x[near] = r[near]
    return x


_SNAP = 1e-15


def _snap_small(x):
    """x with the entries below 1e-15 of its largest set to 0 (the rounding left where a sum
    of inertias cancels), so that they fold."""
    x = np.array(x, float)
    x[np.abs(x) <= _SNAP * max(float(np.max(np.abs(x))), 1e-300)] = 0.0
    return x


def _frame_of_axis(a):
    """(3, 3) rotation whose third column is the unit axis ``a``: the joint frame's axes in the
    body frame (a signed permutation when ``a`` is a coordinate axis, so that every product
    with it folds)."""
    a = _snap(np.asarray(a, float) / np.linalg.norm(a))
    k = int(np.argmax(np.abs(a)))
    if abs(abs(a[k]) - 1.0) == 0.0:  # a = +-e_k: the cyclic permutation (x, y, z) -> e_k
        z = np.eye(3)[k] * np.sign(a[k])
        x = np.eye(3)[(k + 1) % 3]
        return np.column_stack([x, np.cross(z, x), z])
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(a, x), a])


@dataclass
class _Link:
    """One joint of the chain in the frame of the joint (its axis is z, its origin on the
    axis): ``R``, ``p`` the frame's placement at q = q_ref in the parent link's frame (after
    the parent's joint), ``kind`` "hinge" or "slide", ``qi`` the coordinate, ``qref`` its zero,
    and the spatial inertia (``mass``, first moment ``h`` = m c, rotational inertia ``Io``
    about the frame's origin) of every body it carries, in its frame."""

    parent: int
    R: np.ndarray
    p: np.ndarray
    kind: str
    qi: int
    qref: float
    mass: float = 0.0
    h: np.ndarray = field(default_factory=lambda: np.zeros(3))
    Io: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


def _compose(A, B):
    """(R, p) of the placement B expressed in A's parent: A B."""
    return A[0] @ B[0], A[0] @ B[1] + A[1]


def _inverse(A):
    return A[0].T, -A[0].T @ A[1]


def _links(bodies, frames):
    """The chain's links (one per joint, :class:`_Link`) and the frames as (link, R, p) from
    the bodies (parents first, each with its joints in order): a body's placement is
    T_parent (R0, p0) C_1 Z_1 C_1^-1 C_2 Z_2 C_2^-1 ..., C_k the k-th joint's frame (axis,
    anchor) in the body, Z_k its motion about / along z; a body without joints is welded to
    the link before it (its inertia added there, nothing when that is the world)."""
    eye = (np.eye(3), np.zeros(3))
    links: list[_Link] = []
    where: list = []  # per body: (link, body frame in the link's frame)
    for bd in bodies:
        lk, T = (-1, eye) if bd.parent < 0 else where[bd.parent]
        T = _compose(T, (np.asarray(bd.R0, float), np.asarray(bd.p0, float)))
        for kind, axis, anchor, qi, qref in bd.joints:
            C = (_frame_of_axis(axis), np.asarray(anchor, float))
            pre = _compose(T, C)
            links.append(_Link(lk, _snap(pre[0]), _snap(pre[1]), kind, int(qi), float(qref)))
            lk, T = len(links) - 1, _inverse(C)
        where.append((lk, T))
        if lk >= 0 and (bd.mass > 0.0 or np.any(bd.inertia)):
            Rb, pb = T  # the body's inertia about its centre, moved into the link's frame
            c = Rb @ np.asarray(bd.com, float) + pb
            Ic = Rb @ np.asarray(bd.inertia, float) @ Rb.T
            L = links[lk]
            L.mass += bd.mass
            L.h = L.h + bd.mass * c
            L.Io = L.Io + Ic + bd.mass * (c @ c * np.eye(3) - np.outer(c, c))
    placed = {}
    for name, (body, R0, p0) in frames.items():
        lk, T = (-1, eye) if body < 0 else where[body]
        placed[name] = (lk, *_compose(T, (np.asarray(R0, float), np.asarray(p0, float))))
    return links, placed



def _crs(a, b):
    """a x b of two (3,) SX vectors, element by element (CasADi folds the zeros)."""
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0])


def _cz(a):
    """a x z = (a_y, -a_x, 0) of a (3,) SX vector."""
    return ca.vertcat(a[1], -a[0], 0)


class _Joint:
    """Link i's placement in its parent's frame, x_parent = R J(q) x_i + p (R, p constant,
    :class:`_Link`; J = Rz(q - q_ref) for a hinge, a translation by d = q - q_ref along z
    for a slide), and motion vectors, force vectors and spatial inertias carried across it
    (Featherstone's X, X^T and X^T I X, written on 3-vectors so that the zeros of R, p and z
    fold)."""

    def __init__(self, L: _Link, q):
        self.hinge = L.kind == "hinge"
        self.R, self.RT, self.p = ca.DM(L.R), ca.DM(L.R.T), ca.DM(L.p)
        ang = q[L.qi] - L.qref if L.qref != 0.0 else q[L.qi]
        if self.hinge:
            self.c, self.s = ca.cos(ang), ca.sin(ang)
        else:
            self.d = ang

    def _rz(self, x, sign: float = 1.0):
        """Rz x (sign 1) or Rz^T x (sign -1) of a (3,) vector."""
        c, s = self.c, sign * self.s
        return ca.vertcat(c * x[0] - s * x[1], s * x[0] + c * x[1], x[2])

    def rotate_in(self, x):
        """A (3,) vector in the parent's axes -> in this link's: J^T R^T x."""
        x1 = ca.mtimes(self.RT, x)
        return self._rz(x1, -1.0) if self.hinge else x1

    def force_out(self, n, f):
        """(n about this link's origin, f) in its axes -> about the parent's origin, in the
        parent's axes: f' = R J f, n' = R J n + p x f' (+ R (d z x f) for a slide)."""
        if self.hinge:
            n1, f1 = self._rz(n), self._rz(f)
        else:
            n1, f1 = n - self.d * _cz(f), f
        fp = ca.mtimes(self.R, f1)
        return ca.mtimes(self.R, n1) + _crs(self.p, fp), fp

    def inertia_out(self, m, h, Io):
        """The spatial inertia (m, h = m c, Io about this link's origin, its axes) in the
        parent's: h' = R J h + m p, Io' = R (J Io J^T) R^T + m (|p|^2 1 - p p^T)
        + 2 (p . R h) 1 - R h p^T - p (R h)^T, J moving the origin by d z for a slide."""
        if self.hinge:
            c, s = self.c, self.s
            h1 = self._rz(h)
            # Rz Io Rz^T in the double angle: the symmetric 3 x 3 in 12 products
            c2, s2 = c * c - s * s, 2.0 * c * s
            mean, half = 0.5 * (Io[0, 0] + Io[1, 1]), 0.5 * (Io[0, 0] - Io[1, 1])
            xx = mean + half * c2 - Io[0, 1] * s2
            xy = half * s2 + Io[0, 1] * c2
            xz, yz = c * Io[0, 2] - s * Io[1, 2], s * Io[0, 2] + c * Io[1, 2]
            I1 = ca.SX(3, 3)
            I1[0, 0], I1[1, 1], I1[2, 2] = xx, 2.0 * mean - xx, Io[2, 2]
            I1[0, 1] = I1[1, 0] = xy
            I1[0, 2] = I1[2, 0] = xz
            I1[1, 2] = I1[2, 1] = yz
        else:
            d = self.d
            h1 = h + m * d * _Z
            I1 = ca.SX(Io)
            I1[0, 0] = Io[0, 0] + (m * d + 2.0 * h[2]) * d
            I1[1, 1] = Io[1, 1] + (m * d + 2.0 * h[2]) * d
            I1[0, 2] = I1[2, 0] = Io[0, 2] - d * h[0]
            I1[1, 2] = I1[2, 1] = Io[1, 2] - d * h[1]
        hr = ca.mtimes(self.R, h1)
        p = self.p
        Ip = ca.mtimes(ca.mtimes(self.R, I1), self.RT)
        pp = float(ca.dot(p, p))
        Ip = (Ip + m * (pp * ca.DM.eye(3) - ca.mtimes(p, p.T)) + 2.0 * ca.dot(p, hr) * ca.SX.eye(3)
              - ca.mtimes(hr, p.T) - ca.mtimes(p, hr.T))
        return m, hr + m * p, Ip

    def rotation(self):
        """The link's axes in the parent's: R J (3, 3) SX."""
        if not self.hinge:
            return ca.SX(self.R)
        Rz = ca.SX.eye(3)
        Rz[0, 0], Rz[0, 1], Rz[1, 0], Rz[1, 1] = self.c, -self.s, self.s, self.c
        return ca.mtimes(self.R, Rz)

    def origin(self):
        """The link's origin in the parent's frame (3,) SX."""
        return ca.SX(self.p) if self.hinge else self.p + self.R[:, 2] * self.d


_Z = ca.DM([0.0, 0.0, 1.0])


def _chain(arm, bodies, frames, extras) -> SymbolicArm:
    """The chain's model in the links' own frames (module doc): the recursive Newton-Euler
    pass at qdd = 0 for b, the composite-rigid-body algorithm for M, the frames' p, J and
    Jdot qd from the same pass."""
    n = arm.n
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    g = ca.DM(np.asarray(arm.gravity, float))
    links, placed = _links(bodies, frames)
    X = [_Joint(L, q) for L in links]
    zero = ca.SX.zeros(3, 1)
    K: list[tuple] = []  # per link: (w, dw, a) in its axes, a at its origin
    F: list[list] = []
    for i, L in enumerate(links):
        w0, dw0, a0 = (zero, zero, -g) if L.parent < 0 else K[L.parent]
        p = X[i].p
        a = X[i].rotate_in(a0 + _crs(dw0, p) + _crs(w0, _crs(w0, p)))
        w, dw = X[i].rotate_in(w0), X[i].rotate_in(dw0)
        u = qd[L.qi]
        if L.kind == "hinge":
            dw = dw + u * _cz(w)
            w = w + u * _Z
        else:  # the origin at d z, moving at qd z in the rotating frame
            r = X[i].d * _Z
            a = a + _crs(dw, r) + _crs(w, _crs(w, r)) + 2.0 * u * _cz(w)
        K.append((w, dw, a))
        # Newton-Euler about the centre c of the link's bodies: f = m (a + dw x c + w x (w x c)),
        # n = I_c dw + w x (I_c w) + c x f (about the link's origin)
        m = L.mass
        c = L.h / m if m > 0.0 else np.zeros(3)
        Ic = ca.DM(_snap_small(L.Io - m * (c @ c * np.eye(3) - np.outer(c, c))))
        c = ca.DM(c)
        f = m * (a + _crs(dw, c) + _crs(w, _crs(w, c)))
        F.append([ca.mtimes(Ic, dw) + _crs(w, ca.mtimes(Ic, w)) + _crs(c, f), f])
    comp: list[tuple] = [(L.mass, ca.SX(ca.DM(L.h)), ca.SX(ca.DM(L.Io))) for L in links]
    b = ca.SX.zeros(n, 1)
    for i in range(len(links) - 1, -1, -1):  # children come after their parents
        L = links[i]
        b[L.qi] = F[i][0][2] if L.kind == "hinge" else F[i][1][2]
        if L.parent >= 0:
            fn, ff = X[i].force_out(*F[i])
            F[L.parent] = [F[L.parent][0] + fn, F[L.parent][1] + ff]
            m, h, Io = X[i].inertia_out(*comp[i])
            mp, hp, Ip = comp[L.parent]
            comp[L.parent] = (mp + m, hp + h, Ip + Io)
    M = ca.SX.zeros(n, n)
    for i, L in enumerate(links):
        m, h, Io = comp[i]
        # I^c S_i, then carried to each ancestor j: M_ij = S_j . (X^T I^c S_i)
        if L.kind == "hinge":
            fn, ff = Io[:, 2], -_cz(h)
            M[L.qi, L.qi] = Io[2, 2]
        else:
            fn, ff = _cz(h), m * _Z
            M[L.qi, L.qi] = m
        j = i
        while links[j].parent >= 0:
            fn, ff = X[j].force_out(fn, ff)
            j = links[j].parent
            qj = links[j].qi
            M[L.qi, qj] = M[qj, L.qi] = fn[2] if links[j].kind == "hinge" else ff[2]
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
    # the links' poses in the world, for the frames
    Rw: list = []
    pw: list = []
    for i, L in enumerate(links):
        Rp, pp = (ca.SX(ca.DM.eye(3)), ca.SX.zeros(3, 1)) if L.parent < 0 else (Rw[L.parent],
                                                                              pw[L.parent])
        pw.append(pp + ca.mtimes(Rp, X[i].origin()))
        Rw.append(ca.mtimes(Rp, X[i].rotation()))

    def frame_fn(lk, R0, p0):
        def pos():
            if lk < 0:
                return ca.SX(ca.DM(p0))
            return pw[lk] + ca.mtimes(Rw[lk], ca.DM(p0))
        return pos

    def motion_fn(lk, R0, p0):
        # a point fixed to link lk: J's column j = z_j x (p - o_j) (a hinge on the path; z_j
        # for a slide); Jdot qd = R (a + dw x p0 + w x (w x p0)) + g in the link's axes, a its
        # origin's acceleration at qdd = 0 (with the base's -g: undone by + g)
        def motion():
            p = frame_fn(lk, R0, p0)()
            J = ca.SX.zeros(3, n)
            if lk < 0:
                return p, J, ca.SX.zeros(3, 1)
            j = lk
            while j >= 0:
                z = Rw[j][:, 2]
                J[:, links[j].qi] = _crs(z, p - pw[j]) if links[j].kind == "hinge" else z
                j = links[j].parent
            w, dw, a = K[lk]
            r = ca.DM(p0)
            acc = a + _crs(dw, r) + _crs(w, _crs(w, r))
            return p, J, ca.mtimes(Rw[lk], acc) + g
        return motion

    fr = {name: frame_fn(*spec) for name, spec in placed.items()}
    mo = {name: motion_fn(*spec) for name, spec in placed.items()}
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


@contextmanager
def _as_written():
    """CasADi's on-the-fly simplification off (restored after): expressions built or merged
    (``ca.cse``) inside keep the operations as written. :func:`ldl_solve` needs it for its
    reciprocals: CasADi rewrites x * (1 / d) into x / d."""
    on = ca.GlobalOptions.getSimplificationOnTheFly()
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        yield
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(on)


def ldl_solve(A, r):
    """x = A^-1 r (n,) for a symmetric positive definite A (n, n) by P A P = L D L^T without
    pivoting, unrolled (SX; P the reversal of the order, L unit lower triangular, D
    diagonal), on B = P A P and s = P r:

        D_j = B_jj - sum_(k<j) L_jk^2 D_k,   L_ij = (B_ij - sum_(k<j) L_ik L_jk D_k) / D_j,
        z = L^-1 s,  x = P L^-T (D^-1 z)

    (about n^3/3 + 2 n^2 operations; reads only A's upper triangle). The last index is
    factored first, A = U D U^T (U unit upper triangular): on a chain M's last rows and b's
    last entries, the tip's, are the first to be computed (the composite inertias and the
    forces are summed from the tip inward), so the factorisation and the first solve can run
    while the rest of M and b are computed (the same operation count: about 5 % less time
    for the Panda's dependent RK4 stages, 13 % for the UR5's). Each pivot is inverted
    once, 1 / D_j, and the divisions by D_j are products with that value: n divisions instead
    of n (n + 3) / 2 (a division costs several products; the results differ by rounding).
    The reciprocal is built under :func:`_as_written`, and the result is to be merged by
    ``ca.cse`` under it too, so that those products stay."""
    n = r.shape[0]
    rev = list(range(n - 1, -1, -1))
    A, r = A[rev, rev], r[rev]
    zero = ca.SX(0.0)
    L = [[zero] * n for _ in range(n)]
    E = [[zero] * n for _ in range(n)]  # E_ik = L_ik D_k
    inv = [zero] * n
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d = d - L[j][k] * E[j][k]
        with _as_written():
            inv[j] = 1.0 / d
        for i in range(j + 1, n):
            e = A[i, j]
            for k in range(j):
                e = e - L[i][k] * E[j][k]
            E[i][j] = e
            L[i][j] = e * inv[j]
    z = [r[i] for i in range(n)]
    for i in range(n):
        for k in range(i):
            z[i] = z[i] - L[i][k] * z[k]
    x = [z[i] * inv[i] for i in range(n)]
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            x[i] = x[i] - L[k][i] * x[k]
    return ca.vertcat(*x[::-1])


def spd_solve(n: int) -> ca.Function:
    """casadi.Function ``solve`` (M (n, n) symmetric positive definite, r (n,)) -> x =
    M^-1 r by :func:`ldl_solve` (the plant's solve of
    :meth:`SymbolicArm.forward_dynamics`, on a given M)."""
    A = ca.SX.sym("M", n, n)
    r = ca.SX.sym("r", n)
    x = ldl_solve(A, r)
    with _as_written():  # keeps ldl_solve's products by the reciprocals
        return ca.Function("solve", [A, r], ca.cse([x]), ["M", "r"], ["x"])
