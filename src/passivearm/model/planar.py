"""The closed-form planar serial arm family and the paper's arm.

n revolute joints in a plane, joint i turning link i relative to link i-1. With absolute link
angles theta_k = q_1 + ... + q_k, the centre of mass of link k sits at

    C_k = sum_{a<k} l_a (cos theta_a, sin theta_a) + c_k (cos theta_k, sin theta_k)

and the equation of motion (docs/method.md eq 1) has

    M_ij = sum_{k >= max(i,j)} [ m_k dC_k/dq_i . dC_k/dq_j + I_k ] + delta_ij J_M,i
    b_i  = sum_{k >= i} m_k dC_k/dq_i . (a_k - g) + D_i qd_i + F_i sgn(qd_i)

where a_k = -sum_{a<k} l_a w_a^2 (cos, sin)(theta_a) - c_k w_k^2 (cos, sin)(theta_k) is the
centre-of-mass acceleration at qdd = 0 (w_k = d theta_k / dt) and g the gravity vector in the
plane. For the paper's arm this reproduces docs/method.md section 6 term by term (a test checks).

The numerical work is done by the numba kernels of :mod:`passivearm.kernels.planar`
(``planar_mass_bias``, ``planar_ik2``), which take a packed parameter
table so that the object API, the batched API and the compiled rollouts all run the same code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from passivearm.errors import ModelError, NonFiniteError, UnreachableError
from passivearm.kernels.planar import (
    COM,
    COULOMB,
    COULOMB_VEL,
    INERTIA,
    LENGTH,
    MASS,
    N_PARAM,
    ROTOR,
    VISCOUS,
    planar_ik2,
    planar_mass_bias,
)
from passivearm.model.base import Actuation, Arm, check_mass_matrix
from passivearm.model.planar_coords import PlanarCoordinates
from passivearm.safetext import check_name, check_names


def _as_vector(name, value, n, *, default=None, positive=False, nonneg=False):
    from passivearm._checks import real_array

    v = real_array(name, default if value is None else value, finite=False)
    if v.size not in (1, n) or v.ndim > 1:
        raise ModelError(f"{name} has {v.size} entries; the arm has {n} links: give {n} "
                         "(or one for all)")
    v = np.broadcast_to(v.reshape(-1), (n,))
    if not np.all(np.isfinite(v)):
        raise NonFiniteError(f"{name} must be finite, got {v.tolist()}")
    if positive and np.any(v <= 0):
        raise ModelError(f"{name} must be positive, got {v.tolist()}")
    if nonneg and np.any(v < 0):
        raise ModelError(f"{name} must be non-negative, got {v.tolist()}")
    return np.array(v)


#: the parameter table's columns by name (the kernels' column codes); :data:`PARAMETERS` lists
#: them in column order: masses kg, lengths m, com m, inertia kg m^2, rotor_inertia kg m^2,
#: viscous N m s/rad, coulomb N m, coulomb_velocity rad/s (all per joint).
COLUMNS = {"masses": MASS, "lengths": LENGTH, "com": COM, "inertia": INERTIA,
           "rotor_inertia": ROTOR, "viscous": VISCOUS, "coulomb": COULOMB,
           "coulomb_velocity": COULOMB_VEL}
PARAMETERS = tuple(sorted(COLUMNS, key=COLUMNS.__getitem__))
assert len(PARAMETERS) == N_PARAM and [COLUMNS[k] for k in PARAMETERS] == list(range(N_PARAM))
def _torque_limits(value, r: int) -> tuple:
    """Torque limits (r,) N m from one number or r numbers; :class:`ActuationError` else."""
    from passivearm._checks import real_array
    from passivearm.errors import ActuationError

    v = real_array("torque_limit", value, finite=False).reshape(-1)
    if v.size not in (1, r):
        raise ActuationError(f"torque_limit has {v.size} entries; the arm has {r} motor(s): "
                             f"give {r} (or one for all)")
    return tuple(np.broadcast_to(v, (r,)).tolist())


class PlanarArm(Arm):
    """A planar serial arm of n revolute joints with closed-form dynamics (module doc).

    Parameters
    ----------
    masses, lengths : (n,) link masses (kg) and lengths (m), positive.
    com : (n,) distance of each link's centre of mass from its joint, m; default l/2.
    inertia : (n,) inertia about the centre of mass (normal to the plane), kg m^2; default
        m l^2 / 12 (uniform rod).
    rotor_inertia : (n,) motor inertia reflected to each joint, kg m^2; default 0.
    viscous, coulomb : (n,) friction per joint, N m s/rad and N m; default 0.
    coulomb_velocity : (n,) if > 0, Coulomb friction is F tanh(qd / v) instead of F sgn(qd).
    gravity : (2,) gravity in the plane, m/s^2, e.g. (0, -9.81) for a vertical arm;
        default (0, 0): horizontal.
    passive : joint indices or names without motor.
    brakes : the passive joints with a holding brake; default all of them.
    torque_limit : per active joint, N m; default none.
    joint_names : default ``q1 .. qn``.
    """

    def __init__(self, masses, lengths, *, com=None, inertia=None, rotor_inertia=0.0,
                 viscous=0.0, coulomb=0.0, coulomb_velocity=0.0, gravity=(0.0, 0.0),
                 passive: Sequence = (), brakes: Sequence | None = None,
                 torque_limit=None, joint_names: Sequence[str] | None = None,
                 name: str = "planar"):
        from passivearm._checks import real_array

        m = np.atleast_1d(real_array("masses", masses, finite=False))
        n = m.shape[0]
        if m.ndim != 1 or n < 1:
            raise ModelError(f"masses must be a non-empty vector, got shape {m.shape}")
        m = _as_vector("masses", m, n, positive=True)
        lengths = _as_vector("lengths", lengths, n, positive=True)
        com = _as_vector("com", com, n, default=lengths / 2, nonneg=True)
        inertia = _as_vector("inertia", inertia, n, default=m * lengths**2 / 12, nonneg=True)
        P = np.zeros((n, N_PARAM))
        P[:, MASS] = m
        P[:, LENGTH] = lengths
        P[:, COM] = com
        P[:, INERTIA] = inertia
        P[:, ROTOR] = _as_vector("rotor_inertia", rotor_inertia, n, nonneg=True)
        P[:, VISCOUS] = _as_vector("viscous", viscous, n, nonneg=True)
        P[:, COULOMB] = _as_vector("coulomb", coulomb, n, nonneg=True)
        P[:, COULOMB_VEL] = _as_vector("coulomb_velocity", coulomb_velocity, n, nonneg=True)
        P.flags.writeable = False
        g = np.asarray(gravity, dtype=float).reshape(-1)
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise ModelError(f"gravity must be a finite 2-vector in the plane, got {gravity!r}")
        g.flags.writeable = False
        if name is not None:
            check_name(name, "arm name", "PlanarArm")
        self.name = name
        self.params = P
        self.gravity = g
        names = tuple(joint_names) if joint_names is not None else tuple(
            f"q{i + 1}" for i in range(n))
        if len(names) != n or len(set(names)) != n:
            raise ModelError(f"joint_names must be {n} distinct names, got {list(names)}")
        check_names(names, "joint name", "PlanarArm")
        self.joint_names = names
        pidx = tuple(self.joint_index(j) for j in passive)
        bidx = pidx if brakes is None else tuple(self.joint_index(j) for j in brakes)
        tl = () if torque_limit is None else _torque_limits(torque_limit, n - len(pidx))
        self.actuation = Actuation(n=n, passive=pidx, brakes=bidx, torque_limit=tl)
        self._work = np.empty((4, n))
        check_mass_matrix(self, f"PlanarArm {name!r}")

    # -- the parameter table as data ------------------------------------------------------
    @classmethod
    def from_table(cls, params, *, gravity=(0.0, 0.0), passive: Sequence = (),
                   brakes: Sequence | None = None, torque_limit=None,
                   joint_names: Sequence[str] | None = None,
                   name: str = "planar") -> PlanarArm:
        """The planar arm whose packed parameter table is ``params``.

        params : (n, 8), one row per joint, columns :data:`PARAMETERS` in order: mass kg,
            length m, centre-of-mass distance m, inertia about the centre of mass kg m^2,
            rotor inertia kg m^2, viscous N m s/rad, Coulomb N m, Coulomb velocity rad/s
            (the layout of :attr:`params`, so ``PlanarArm.from_table(arm.params, ...)``
            rebuilds ``arm``'s dynamics exactly).
        gravity : (2,) m/s^2; passive, brakes, torque_limit (N m per motor; an empty
            sequence = no limit), joint_names, name : as :class:`PlanarArm`.
        """
        P = np.asarray(params, dtype=float)
        if P.ndim != 2 or P.shape[1] != N_PARAM or P.shape[0] < 1:
            raise ModelError(f"a planar parameter table has shape (n, {N_PARAM}) with columns "
                             f"{', '.join(PARAMETERS)}; got shape {P.shape}")
        if torque_limit is not None and len(np.atleast_1d(torque_limit)) == 0:
            torque_limit = None
        cols = {k: P[:, c] for k, c in COLUMNS.items()}
        return cls(cols.pop("masses"), cols.pop("lengths"), **cols, gravity=gravity,
                   passive=passive, brakes=brakes, torque_limit=torque_limit,
                   joint_names=joint_names, name=name)

    def parameters(self) -> dict[str, np.ndarray]:
        """The parameter table by column, ``{name: (n,) array}`` for every name of
        :data:`PARAMETERS` (units there); copies, so editing them leaves the arm unchanged."""
        return {k: np.array(self.params[:, c]) for k, c in COLUMNS.items()}

    def replace(self, **changes) -> PlanarArm:
        """A new arm equal to this one except for ``changes``: any of :data:`PARAMETERS`
        ((n,) or a scalar, units there), ``gravity`` ((2,) m/s^2), ``joint_names``, ``name``.
        The actuation (passive joints, brakes, torque limits in N m) is kept; change it with
        :meth:`with_actuation`."""
        allowed = set(PARAMETERS) | {"gravity", "joint_names", "name"}
        bad = sorted(set(changes) - allowed)
        if bad:
            raise ModelError(f"PlanarArm.replace: unknown field {bad[0]!r}; allowed: "
                             f"{', '.join(PARAMETERS)}, gravity, joint_names, name (the "
                             "actuation changes with with_actuation)")
        n = self.n
        P = np.array(self.params)
        for k in set(changes) & set(PARAMETERS):
            P[:, COLUMNS[k]] = _as_vector(k, changes[k], n)
        act = self.actuation
        return type(self).from_table(
            P, gravity=changes.get("gravity", self.gravity), passive=act.passive,
            brakes=act.brakes, torque_limit=act.torque_limit,
            joint_names=changes.get("joint_names", self.joint_names),
            name=changes.get("name", self.name))

    # -- dynamics -------------------------------------------------------------------------
    def mass_and_bias(self, q, qd):
        """(M(q) (n, n) kg m^2, b(q, qd) (n,) N m); see the module docstring."""
        q, qd = self.check_state(q, qd)
        n = self.n
        M = np.empty((n, n))
        b = np.empty(n)
        planar_mass_bias(self.params, self.gravity, q, qd, M, b, self._work)
        return M, b

    def mass_matrix(self, q):
        """M(q), shape (n, n), kg m^2."""
        return self.mass_and_bias(q, np.zeros(self.n))[0]

    def bias(self, q, qd):
        """b(q, qd), shape (n,), N m: Coriolis/centrifugal + gravity + friction."""
        return self.mass_and_bias(q, qd)[1]

    def potential_energy(self, q) -> float:
        """V = -sum_k m_k g . C_k(q), J."""
        th = np.cumsum(q)
        P = self.params
        base = np.concatenate([[0.0], np.cumsum(P[:-1, LENGTH] * np.cos(th[:-1]))]), \
            np.concatenate([[0.0], np.cumsum(P[:-1, LENGTH] * np.sin(th[:-1]))])
        cx = base[0] + P[:, COM] * np.cos(th)
        cy = base[1] + P[:, COM] * np.sin(th)
        return float(-np.sum(P[:, MASS] * (self.gravity[0] * cx + self.gravity[1] * cy)))

    # -- kinematics -----------------------------------------------------------------------
    @property
    def lengths(self) -> np.ndarray:
        """Link lengths, shape (n,), m."""
        return self.params[:, LENGTH]

    def joint_positions(self, q) -> np.ndarray:
        """Positions of the base, every joint and the tip, shape (n + 1, 2), m (stick diagram)."""
        th = np.cumsum(np.asarray(q, float))
        pts = np.zeros((self.n + 1, 2))
        pts[1:, 0] = np.cumsum(self.lengths * np.cos(th))
        pts[1:, 1] = np.cumsum(self.lengths * np.sin(th))
        return pts

    def tip(self, q) -> np.ndarray:
        """Tip position (x, y), m."""
        return self.joint_positions(q)[-1]

    def reach(self) -> tuple[float, float]:
        """(inner, outer) radius of the tip's workspace about joint 1, m (no joint limits)."""
        L = self.lengths
        outer = float(L.sum())
        inner = float(max(0.0, 2 * L.max() - outer))
        return inner, outer

    def inverse_kinematics(self, x: float, y: float, *, branch: int = +1) -> np.ndarray:
        """Joint angles (q1, q2) that put a 2-link arm's tip at (x, y), m.

        ``branch`` +1 gives q2 >= 0 (elbow one way), -1 gives q2 <= 0.
        :class:`UnreachableError` outside the annulus of :meth:`reach`.
        """
        if self.n != 2:
            raise ModelError(
                f"closed-form inverse kinematics is for 2-link arms; this has {self.n}")
        from passivearm._checks import real_number

        x, y = real_number("x", x, finite=False), real_number("y", y, finite=False)
        if not (np.isfinite(x) and np.isfinite(y)):
            raise NonFiniteError(f"target ({x}, {y}) is not finite")
        if isinstance(branch, bool) or branch not in (1, -1):
            raise ModelError(f"branch = {branch!r}: give +1 (q2 >= 0) or -1 (q2 <= 0)")
        l1, l2 = self.lengths
        out = np.empty(2)
        if not planar_ik2(float(l1), float(l2), float(x), float(y), float(branch), out):
            inner, outer = self.reach()
            raise UnreachableError(
                f"target ({x:.4g}, {y:.4g}) m is {math.sqrt(x * x + y * y):.4g} m from joint 1,"
                f" outside the workspace {inner:.4g}..{outer:.4g} m; choose a closer target")
        return out

    def coordinates(self, names):
        """Operational coordinates by name: ``"x"``, ``"y"`` (tip), ``"r"``, ``"theta"``
        (polar about joint 1), a joint name (its angle), ``"linkK.angle"`` (absolute angle of
        link K, 1-based)."""
        return PlanarCoordinates(self, names)

    def __repr__(self):
        return (f"PlanarArm(name={self.name!r}, n={self.n}, joints={list(self.joint_names)}, "
                f"passive={list(self.actuation.passive)})")


# The paper's arm (docs/method.md section 6).
#: joint names of the paper's arm
PAPER_JOINTS = ("phi", "psi")
PAPER = {"m1": 2.0, "m2": 1.0, "L": 0.3, "D1": 2.2, "J_M": 0.24}


def paper_arm(*, passive: Sequence = ("psi",), brakes: Sequence | None = None,
              torque_limit=None, **overrides) -> PlanarArm:
    """The 2-DOF horizontal arm of Arai & Tachi's experiment (docs/method.md section 6).

    Joint ``phi`` (active: DC motor through a harmonic drive, J_M = 0.24 kg m^2, D1 = 2.2 N m
    s/rad) and joint ``psi`` (passive, holding brake); uniform rods m1 = 2.0 kg, m2 = 1.0 kg,
    L = 0.3 m. ``overrides`` replace any :class:`PlanarArm` argument (e.g. ``coulomb=0.1``).
    """
    p = PAPER
    kw = dict(com=[p["L"] / 2] * 2, inertia=[p["m1"] * p["L"] ** 2 / 12,
                                             p["m2"] * p["L"] ** 2 / 12],
              rotor_inertia=[p["J_M"], 0.0], viscous=[p["D1"], 0.0],
              joint_names=("phi", "psi"), passive=passive, brakes=brakes,
              torque_limit=torque_limit, name="arai-tachi-1991")
    kw.update(overrides)
    return PlanarArm([p["m1"], p["m2"]], [p["L"], p["L"]], **kw)
