"""Goals of a point-to-point move of a URDF or MJCF arm and the inverse kinematics that turns a
frame goal into joint angles within the joints' ranges.

A goal (:class:`ChainGoal`) is one of

=============================  =================================================================
``"tool0 0.4 0.1 0.5"``        the origin of frame ``tool0`` at (x, y, z) m, world axes
``"tool0 0.4 0.1 0.5 R P Y"``  that origin and the frame's orientation, roll-pitch-yaw in rad
                               (fixed axes: R = Rz(Y) Ry(P) Rx(R))
``"joints q1 q2 ... qn"``      a joint configuration, rad (m on slides)
=============================  =================================================================

(values separated by spaces; the same words are the CLI's ``--goal``). In Python a goal may
also be a :class:`ChainGoal`, an (n,) array (joints), ``(frame, xyz)`` or ``(frame, xyz,
rpy)``.

Inverse kinematics (:func:`solve_ik`) is damped least squares on the engine's frame
Jacobian (Pinocchio for URDF arms, MuJoCo for MJCF arms, world-aligned axes)::

    e = [p* - p(q);  w log(R* R(q)^T)]           (3,) or (6,)  m, rad
    dq_F = J_F^T (J_F J_F^T + lambda^2 I)^-1 e    J_F: the columns of the joints F that move

projected into the ranges [lower + margin, upper - margin] after every step; the joints not
in F keep their values (a braked passive joint). Several starts (the given posture first,
then seeded draws inside the ranges) are tried; the solution nearest the start wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from passivearm.errors import ConfigError, InputError, UnknownNameError, UnreachableError

#: position tolerance of an IK solution, m
IK_TOL_POS = 1e-7
#: orientation tolerance of an IK solution, rad
IK_TOL_ROT = 1e-6


def rpy_matrix(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), (3, 3), from (roll, pitch, yaw) rad (URDF's rpy)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rotation_log(R) -> np.ndarray:
    """The rotation vector w (3,) rad with exp([w]x) = R (3, 3), |w| <= pi."""
    R = np.asarray(R, float)
    c = max(-1.0, min(1.0, 0.5 * (np.trace(R) - 1.0)))
    angle = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-9:
        return 0.5 * v
    if math.pi - angle < 1e-6:
        # near pi: the axis from the symmetric part
        B = 0.5 * (R + np.eye(3))
        axis = np.sqrt(np.clip(np.diag(B), 0.0, None))
        k = int(np.argmax(axis))
        axis[k] = math.sqrt(max(B[k, k], 0.0))
        for i in range(3):
            if i != k:
                axis[i] = B[k, i] / axis[k]
        axis /= np.linalg.norm(axis)
        if axis @ v < 0:
            axis = -axis
        return angle * axis
    return angle / (2.0 * math.sin(angle)) * v


@dataclass(frozen=True)
class ChainGoal:
    """Where a move ends (module doc).

    kind : ``"position"``, ``"pose"`` or ``"joints"``.  frame : the frame (position, pose).
    position : (3,) m.  rotation : (3, 3) (pose).  q : (n,) rad (joints).
    """

    kind: str
    frame: str = ""
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    q: np.ndarray | None = None

    def __post_init__(self):
        need = {"joints": ("q",), "position": ("position",), "pose": ("position", "rotation")}
        missing = [k for k in need.get(self.kind, ()) if getattr(self, k) is None]
        if missing:
            raise InputError(f"a {self.kind!r} ChainGoal needs {' and '.join(missing)} (q (n,) "
                             "rad, position (3,) m, rotation (3, 3)); give them")

    def as_dict(self) -> dict:
        """Plain data that :meth:`from_dict` rebuilds the goal from."""
        d: dict = {"kind": self.kind}
        if self.frame:
            d["frame"] = self.frame
        for k in ("position", "rotation", "q"):
            v = getattr(self, k)
            if v is not None:
                d[k] = np.asarray(v).tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ChainGoal:
        def arr(k):
            return None if d.get(k) is None else np.asarray(d[k], float)
        return cls(str(d["kind"]), str(d.get("frame", "")), arr("position"), arr("rotation"),
                   arr("q"))

    def describe(self) -> str:
        """One line: what the goal is."""
        if self.kind == "joints":
            assert self.q is not None  # __post_init__
            return "joints " + " ".join(f"{v:.4g}" for v in self.q)
        assert self.position is not None  # __post_init__ (position or pose)
        p = " ".join(f"{v:.4g}" for v in self.position)
        return f"{self.frame} at {p} m" + (" with an orientation" if self.kind == "pose"
                                           else "")


def _numbers(words, what: str) -> np.ndarray:
    try:
        v = np.array([float(w) for w in words])
    except (TypeError, ValueError):
        raise InputError(f"goal {what}: {list(words)} are not all numbers; give "
                         "'FRAME X Y Z [ROLL PITCH YAW]' or 'joints Q1 ... Qn'") from None
    if not np.all(np.isfinite(v)):
        raise InputError(f"goal {what}: values {v.tolist()} are not finite")
    return v


def parse_goal(arm, goal) -> ChainGoal:
    """The :class:`ChainGoal` of ``goal`` (module doc) for ``arm``: InputError for a malformed
    goal, UnknownNameError for a frame the arm lacks, ConfigError for joint values outside
    the ranges."""
    if isinstance(goal, ChainGoal):
        g = goal
    elif isinstance(goal, str):
        return parse_goal(arm, goal.split())
    elif isinstance(goal, np.ndarray) and goal.dtype.kind in "fiu":
        g = ChainGoal("joints", q=_numbers(goal.ravel(), "joints"))
    elif isinstance(goal, (list, tuple)) and goal and isinstance(goal[0], str):
        words = list(goal)
        if words[0] == "joints":
            g = ChainGoal("joints", q=_numbers(words[1:], "joints"))
        elif len(words) in (2, 3) and not isinstance(words[1], str):
            vals = _numbers(np.ravel(words[1]), "position")
            rpy = None if len(words) == 2 else _numbers(np.ravel(words[2]), "orientation")
            if vals.size != 3 or (rpy is not None and rpy.size != 3):
                raise InputError(f"goal {goal!r}: give (frame, (x, y, z)) or (frame, (x, y, "
                                 "z), (roll, pitch, yaw))")
            g = ChainGoal("position" if rpy is None else "pose", words[0], vals,
                          None if rpy is None else rpy_matrix(rpy))
        else:
            vals = _numbers(words[1:], f"of frame {words[0]!r}")
            if vals.size not in (3, 6):
                raise InputError(f"goal {' '.join(map(str, words))!r}: a frame goal takes 3 "
                                 "values (X Y Z, m) or 6 (X Y Z ROLL PITCH YAW, m and rad), got "
                                 f"{vals.size}")
            g = ChainGoal("position" if vals.size == 3 else "pose", words[0], vals[:3],
                          None if vals.size == 3 else rpy_matrix(vals[3:]))
    elif isinstance(goal, (list, tuple)) and goal:
        g = ChainGoal("joints", q=_numbers(goal, "joints"))
    else:
        raise InputError(f"goal {goal!r}: give 'FRAME X Y Z [ROLL PITCH YAW]', 'joints Q1 ... "
                         "Qn', an (n,) array of joint values or (frame, xyz[, rpy])")
    if g.kind == "joints":
        assert g.q is not None  # ChainGoal.__post_init__
        if g.q.shape != (arm.n,):
            raise InputError(f"joint goal has {g.q.size} values; the arm has {arm.n} joints "
                             f"{list(arm.joint_names)}")
        lo, hi = np.asarray(arm.joint_limits, float).T
        bad = [arm.joint_names[i] for i in range(arm.n) if not lo[i] <= g.q[i] <= hi[i]]
        if bad:
            raise ConfigError(f"joint goal is outside the range of {bad}; choose values "
                              "inside [lower, upper] of the file")
        return g
    if g.kind not in ("position", "pose"):
        raise InputError(f"goal kind {g.kind!r}: one of position, pose, joints")
    if not arm.has_frame(g.frame):
        names = list(arm.frame_names())
        shown = names if len(names) <= 12 else names[-12:]
        raise UnknownNameError(f"unknown frame {g.frame!r} in the goal; frames: {shown}")
    return g


def goal_error(arm, goal: ChainGoal, q, *, weight: float = 1.0) -> np.ndarray:
    """e (3,), (6,) or (n,): the goal minus the arm's value at q (position m, orientation
    rad times ``weight``, or joints)."""
    q = np.asarray(q, float)
    if goal.kind == "joints":
        return goal.q - q
    fm = arm.frame_motion([goal.frame], q, np.zeros(arm.n))[0]
    e = goal.position - fm.position
    if goal.kind == "pose":
        e = np.r_[e, weight * rotation_log(goal.rotation @ fm.rotation.T)]
    return e


def goal_distance(arm, goal: ChainGoal, q) -> tuple[float, float]:
    """(position error m or joint error rad (max), orientation error rad or 0)."""
    e = goal_error(arm, goal, q)
    if goal.kind == "joints":
        return float(np.abs(e).max()), 0.0
    return float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:])) if e.size > 3 else 0.0


def _dls(arm, goal: ChainGoal, q, free, lo, hi, *, iters: int, damping: float,
         weight: float):
    """One damped least-squares descent from q; (q, |e_pos|, |e_rot|)."""
    q = np.clip(np.array(q, float), lo, hi)
    n = arm.n
    zero = np.zeros(n)
    rows = 3 if goal.kind == "position" else 6
    ep = er = math.inf
    for _ in range(iters):
        fm = arm.frame_motion([goal.frame], q, zero)[0]
        e = goal.position - fm.position
        ep = float(np.linalg.norm(e))
        if rows == 6:
            w = rotation_log(goal.rotation @ fm.rotation.T)
            er = float(np.linalg.norm(w))
            e = np.r_[e, weight * w]
            J = np.vstack([fm.jac_lin, weight * fm.jac_ang])[:, free]
        else:
            er = 0.0
            J = fm.jac_lin[:, free]
        if ep < IK_TOL_POS and er < IK_TOL_ROT:
            break
        step = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(rows), e)
        norm = float(np.abs(step).max())
        if norm > 0.5:
            step *= 0.5 / norm
        q[free] = np.clip(q[free] + step, lo[free], hi[free])
    return q, ep, er


def solve_ik(arm, goal: ChainGoal, q_start, *, free=None, margin: float = 0.02,
             seeds: int = 8, rng=None, iters: int = 150, damping: float = 1e-3,
             weight: float = 0.3, tol_pos: float = 1e-6, tol_rot: float = 1e-5,
             every: bool = False) -> np.ndarray:
    """Joint angles (n,) that put ``goal.frame`` at the goal with every joint in F
    (``free``, default all) inside [lower + margin, upper - margin] and the others at their
    values in ``q_start`` (module doc); a solution is one within ``tol_pos`` m and
    ``tol_rot`` rad of the goal (a least-squares fit when F has fewer joints than the goal
    has components). ``every=True``: all the distinct solutions found (k, n), nearest first
    (every start is descended).

    Raises
    ------
    UnreachableError
        No start converged within the ranges (the message gives the closest miss).
    """
    q_start = np.asarray(q_start, float)
    n = arm.n
    free = np.arange(n) if free is None else np.asarray(sorted(free), dtype=int)
    lims = np.asarray(arm.joint_limits, float)
    lo = np.where(np.isfinite(lims[:, 0]), lims[:, 0] + margin, -4 * math.pi)
    hi = np.where(np.isfinite(lims[:, 1]), lims[:, 1] - margin, 4 * math.pi)
    fixed = np.setdiff1d(np.arange(n), free)
    lo[fixed] = hi[fixed] = q_start[fixed]
    if goal.kind == "joints":
        raise ConfigError("solve_ik takes a frame goal; a joint goal needs no IK")
    rng = np.random.default_rng(0) if rng is None else rng
    starts = [q_start]
    span_lo = np.maximum(lo, -math.pi)
    span_hi = np.minimum(hi, math.pi)
    for _ in range(seeds):
        s = q_start.copy()
        s[free] = rng.uniform(span_lo[free], span_hi[free])
        starts.append(s)
    best, best_cost, closest = None, math.inf, (math.inf, math.inf)
    found: list[tuple[float, np.ndarray]] = []
    wdist = np.ones(n)
    for s in starts:
        q, ep, er = _dls(arm, goal, s, free, lo, hi, iters=iters, damping=damping,
                         weight=weight)
        if ep < IK_TOL_POS * 10 and er < IK_TOL_ROT * 10:
            q, ep, er = _dls(arm, goal, q, free, lo, hi, iters=20, damping=1e-6,
                             weight=weight)
        if ep <= tol_pos and er <= tol_rot:
            cost = float(np.sum(wdist * (q - q_start) ** 2))
            if cost < best_cost:
                best, best_cost = q, cost
            if all(np.abs(q - f).max() > 1e-3 for _, f in found):
                found.append((cost, q))
            if not every and s is starts[0]:
                break  # the local solution from the start itself: nearest in practice
        elif ep + er < sum(closest):
            closest = (ep, er)
    if best is None:
        moving = [arm.joint_names[i] for i in free]
        rot = f", {closest[1]:.3g} rad" if goal.kind == "pose" else ""
        raise UnreachableError(
            f"goal {goal.describe()} is not reachable by moving {moving} within their ranges "
            f"(closest {closest[0]:.3g} m{rot} from {len(starts)} starts); choose a goal "
            "inside the workspace")
    if every:
        return np.array([q for _, q in sorted(found, key=lambda c: c[0])])
    return best
