"""The arm's dynamics as linear in its parameters, and its base parameters (docs/method.md
section 13).

    tau = M(q) qdd + b(q, qd) = Y(q, qd, qdd) pi

Planar family (closed form of :mod:`passivearm.model.planar`): per link k the standard
parameters are its mass m_k, first moment h_k = m_k c_k and inertia about its joint
L_k = I_k + m_k c_k^2 (M and b are linear in these), plus the rotor inertia J_k, the viscous
D_k and the Coulomb F_k friction of each joint. The column of Y for one parameter is the
inverse dynamics of the same compiled kernel (``planar_mass_bias``) with that parameter 1 and
every other 0 (h_k by the difference of (m, c, I) = (1, 1, -1) and (1, 0, 0)), so the regressor
is the model's own formula, not a second derivation.

URDF arms: Pinocchio's joint torque regressor (``pinocchio.computeJointTorqueRegressor``,
10 standard parameters per body: m, m c (3), the inertia about the body origin (6)), plus
armature, viscous and Coulomb columns per joint.

Base parameters: some columns of Y vanish on every motion (for example m_1 and h_1 of a
horizontal arm) and some are proportional (L_1, m_2 l_1^2 and J_1); only the base parameters
beta = pi_B + K pi_D are identifiable. :func:`base_parameters` keeps, in a preferred order,
each column that raises the rank of Y over random states, and expresses every other column
as a combination of the kept ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from passivearm.errors import ModelError
from passivearm.model.friction import coulomb_friction


@dataclass(frozen=True)
class Regressor:
    """The standard parameters of an arm and how to evaluate Y.

    Attributes
    ----------
    names : (p,) parameter names, e.g. ``"L[phi]"``, ``"h[psi]"``, ``"D[phi]"``.
    values : (p,) the arm's own values of them (the prior for realisation).
    kind : ``"planar"`` or ``"urdf"``.
    """

    arm: Any
    names: tuple[str, ...]
    values: np.ndarray
    kind: str
    friction: bool = True

    def evaluate(self, q, qd, qdd) -> np.ndarray:
        """Y (n, p) at one state: tau = Y pi."""
        if self.kind == "planar":
            return _planar_Y(self.arm, q, qd, qdd, self.friction)
        return _urdf_Y(self.arm, q, qd, qdd, self.friction)

    def stack(self, Q, Qd, Qdd) -> np.ndarray:
        """Y for N states, shape (N, n, p)."""
        return np.array([self.evaluate(Q[k], Qd[k], Qdd[k]) for k in range(Q.shape[0])])


def regressor(arm, *, friction: bool = True) -> Regressor:
    """The :class:`Regressor` of a planar or URDF arm (module doc)."""
    from passivearm.model.planar import PlanarArm

    if isinstance(arm, PlanarArm):
        return _planar_regressor(arm, friction)
    if hasattr(arm, "_model") and hasattr(arm, "armature"):
        return _urdf_regressor(arm, friction)
    raise ModelError(f"identification supports planar and URDF arms, not {type(arm).__name__}")


# -- planar ----------------------------------------------------------------------------------
_PLANAR_BLOCKS = ("m", "h", "L", "J", "D", "F")


def _planar_regressor(arm, friction):
    from passivearm.model.planar import COM, COULOMB, INERTIA, MASS, ROTOR, VISCOUS

    P = arm.params
    names, values = [], []
    for blk in _PLANAR_BLOCKS if friction else _PLANAR_BLOCKS[:4]:
        for k, j in enumerate(arm.joint_names):
            names.append(f"{blk}[{j}]")
            m, c, I = P[k, MASS], P[k, COM], P[k, INERTIA]
            values.append({"m": m, "h": m * c, "L": I + m * c * c, "J": P[k, ROTOR],
                           "D": P[k, VISCOUS], "F": P[k, COULOMB]}[blk])
    return Regressor(arm, tuple(names), np.array(values), "planar", friction)


def _planar_tau(P, g, q, qd, qdd, work):
    from passivearm.model.planar import planar_mass_bias

    n = q.shape[0]
    M = np.empty((n, n))
    b = np.empty(n)
    planar_mass_bias(P, g, q, qd, M, b, work)
    return M @ qdd + b


def _planar_Y(arm, q, qd, qdd, friction):
    from passivearm.model.planar import COLUMNS, N_PARAM

    n = arm.n
    q = np.asarray(q, float)
    qd = np.asarray(qd, float)
    qdd = np.asarray(qdd, float)
    base = np.zeros((n, N_PARAM))
    base[:, COLUMNS["lengths"]] = arm.lengths
    g = arm.gravity
    work = np.empty((4, n))
    cols = []

    def unit(k, **vals):
        P = base.copy()
        for key, v in vals.items():
            P[k, COLUMNS[{"m": "masses", "c": "com", "I": "inertia", "J": "rotor_inertia",
                          "D": "viscous", "F": "coulomb"}[key]]] = v
        return _planar_tau(P, g, q, qd, qdd, work)

    col_m = [unit(k, m=1.0) for k in range(n)]
    blocks = {"m": col_m,
              "h": [unit(k, m=1.0, c=1.0, I=-1.0) - col_m[k] for k in range(n)],
              "L": [unit(k, I=1.0) for k in range(n)],
              "J": [unit(k, J=1.0) for k in range(n)]}
    if friction:
        blocks["D"] = [np.eye(n)[k] * qd[k] for k in range(n)]
        # the arm's own Coulomb model (F tanh(qd / v), v = 0: F sgn(qd)), per unit F
        sgn = coulomb_friction(qd, 1.0, arm.parameters()["coulomb_velocity"])
        blocks["F"] = [np.eye(n)[k] * sgn[k] for k in range(n)]
    for blk in _PLANAR_BLOCKS if friction else _PLANAR_BLOCKS[:4]:
        cols.extend(blocks[blk])
    return np.array(cols).T


def planar_from_standard(arm, pi: np.ndarray, names):
    """A PlanarArm with the standard parameters pi (named ``names``); arm gives the kinematics,
    gravity, actuation and names. :class:`ModelError` if pi is not physical (m <= 0, I < 0)."""
    d = dict(zip(names, pi, strict=True))
    js = arm.joint_names
    m = np.array([d[f"m[{j}]"] for j in js])
    h = np.array([d[f"h[{j}]"] for j in js])
    L = np.array([d[f"L[{j}]"] for j in js])
    if np.any(m <= 0):
        raise ModelError(f"the realised masses {m.tolist()} are not all positive; give a "
                         "prior arm closer to the hardware")
    c = h / m
    inertia = L - m * c * c
    if np.any(inertia < -1e-12):
        raise ModelError(f"the realised inertias {inertia.tolist()} are negative; give a prior "
                         "arm closer to the hardware")
    inertia = np.maximum(inertia, 0.0)

    def get(blk):
        return np.array([max(d.get(f"{blk}[{j}]", 0.0), 0.0) for j in js])

    if np.any(c < 0):
        raise ModelError(f"the realised centres of mass {c.tolist()} are negative (behind the "
                         "joint); the planar family has com >= 0")
    return arm.replace(masses=m, com=c, inertia=inertia, rotor_inertia=get("J"),
                       viscous=get("D"), coulomb=get("F"), name=f"{arm.name} (identified)")


# -- URDF ------------------------------------------------------------------------------------
_URDF_INERTIAL = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def _urdf_regressor(arm, friction):
    model = arm._model
    names, values = [], []
    for j, jn in enumerate(arm.joint_names):
        jid = model.getJointId(jn)
        v = model.inertias[jid].toDynamicParameters()
        for k, nm in enumerate(_URDF_INERTIAL):
            names.append(f"{nm}[{jn}]")
            values.append(float(v[k]))
        del j
    for blk, arr in (("J", arm.armature), ("D", arm.damping), ("F", arm.friction)):
        if blk != "J" and not friction:
            continue
        for j, jn in enumerate(arm.joint_names):
            names.append(f"{blk}[{jn}]")
            values.append(float(arr[j]))
    return Regressor(arm, tuple(names), np.array(values), "urdf", friction)


def _urdf_Y(arm, q, qd, qdd, friction):
    import pinocchio as pin

    model, data = arm._model, arm._data
    n = arm.n
    Yfull = np.array(pin.computeJointTorqueRegressor(model, data, arm._pin_q(np.asarray(q)),
                                                     np.asarray(qd, float),
                                                     np.asarray(qdd, float)))
    cols = []
    for jn in arm.joint_names:
        jid = model.getJointId(jn)
        cols.append(Yfull[:, 10 * (jid - 1):10 * jid])
    extra = [np.diag(np.asarray(qdd, float))]
    if friction:
        qd = np.asarray(qd, float)
        extra += [np.diag(qd), np.diag(coulomb_friction(
            qd, 1.0, getattr(arm, "friction_velocity", 0.0)))]
    return np.hstack(cols + extra).reshape(n, -1)


# -- base parameters -------------------------------------------------------------------------
@dataclass(frozen=True)
class BaseParameters:
    """beta = pi[keep] + K pi[dep] (module doc).

    Attributes
    ----------
    keep : indices of the standard parameters kept as base parameters.
    dep : indices of the dependent ones (columns combinations of the kept ones).
    K : (len(keep), len(dep)).  zero : standard parameters with a zero column (not
    identifiable at all).  names : one description per base parameter, e.g.
    ``"L[phi] + 0.09 m[psi] + J[phi]"``.
    """

    keep: np.ndarray
    dep: np.ndarray
    K: np.ndarray
    zero: np.ndarray
    names: tuple[str, ...]

    def of(self, pi) -> np.ndarray:
        """beta (b,) of the standard parameters pi (p,)."""
        pi = np.asarray(pi, float)
        return pi[self.keep] + self.K @ pi[self.dep]

    def realise(self, beta, prior) -> np.ndarray:
        """The standard parameters closest to ``prior`` (relative to its magnitudes) whose base
        parameters are ``beta``: min sum ((pi - prior) / w)^2 subject to G pi = beta."""
        prior = np.asarray(prior, float)
        p = prior.size
        G = np.zeros((len(self.keep), p))
        G[np.arange(len(self.keep)), self.keep] = 1.0
        G[:, self.dep] = self.K
        w2 = prior ** 2 + 1e-12 * max(float(np.max(prior ** 2)), 1e-30)
        W = np.diag(w2)
        lam = np.linalg.solve(G @ W @ G.T, np.asarray(beta, float) - G @ prior)
        return prior + W @ G.T @ lam


def base_parameters(reg: Regressor, *, samples: int = 200, seed: int = 0,
                    exclude=(), tol: float = 1e-9) -> BaseParameters:
    """The base parameters of ``reg`` (module doc), from Y at ``samples`` random states.

    ``exclude``: standard parameter names known to be zero (for example the rotor inertia of
    a passive joint), dropped before the analysis. Columns are tried in the order: L, h, J,
    m (planar; body inertia, first moment, mass for URDF), then friction.
    """
    rng = np.random.default_rng(seed)
    n = reg.arm.n
    Q = rng.uniform(-np.pi, np.pi, (samples, n))
    Qd = rng.uniform(-2, 2, (samples, n))
    Qdd = rng.uniform(-5, 5, (samples, n))
    Y = reg.stack(Q, Qd, Qdd).reshape(samples * n, -1)
    p = Y.shape[1]
    excl = {reg.names.index(e) for e in exclude if e in reg.names}
    order = sorted(range(p), key=lambda i: (_rank_key(reg.names[i]), i))
    scale = np.linalg.norm(Y, axis=0)
    big = float(scale.max()) if p else 1.0
    zero = [i for i in range(p) if scale[i] <= tol * big or i in excl]
    keep: list[int] = []
    for i in order:
        if i in zero:
            continue
        cand = keep + [i]
        A = Y[:, cand] / scale[cand]
        s = np.linalg.svd(A, compute_uv=False)
        if s[-1] > 1e-7 * s[0]:
            keep = cand
    dep = [i for i in range(p) if i not in keep and i not in zero]
    keep_a = np.array(sorted(keep), dtype=np.int64)
    dep_a = np.array(dep, dtype=np.int64)
    if dep_a.size:
        K, *_ = np.linalg.lstsq(Y[:, keep_a], Y[:, dep_a], rcond=None)
        K[np.abs(K) < 1e-9 * max(1.0, float(np.abs(K).max()))] = 0.0
    else:
        K = np.zeros((keep_a.size, 0))
    names = []
    for a, i in enumerate(keep_a):
        s = reg.names[i]
        for b, d in enumerate(dep_a):
            c = K[a, b]
            if c != 0.0:
                s += f" {'+' if c > 0 else '-'} {_fmt(abs(c))}{reg.names[d]}"
        names.append(s)
    return BaseParameters(keep_a, dep_a, K, np.array(zero, dtype=np.int64), tuple(names))


def _fmt(c: float) -> str:
    return "" if abs(c - 1.0) < 1e-9 else f"{c:.6g} "


def _rank_key(name: str) -> int:
    blk = name.split("[", 1)[0]
    return {"L": 0, "Ixx": 0, "Iyy": 0, "Izz": 0, "Ixy": 1, "Ixz": 1, "Iyz": 1, "h": 2,
            "mcx": 2, "mcy": 2, "mcz": 2, "J": 3, "m": 4, "D": 5, "F": 6}.get(blk, 7)
