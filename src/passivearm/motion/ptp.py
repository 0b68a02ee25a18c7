"""Point-to-point control with brakes (docs/method.md section 7): plan and execute brake cycles.

An arm with r motors and braked passive joints reaches a tip goal at rest by alternating

* **coupling phases** -- one passive joint j released, the other brakes locked; the law of
  eq (8) (stacked form) drives the controlled coordinate y = q_j (joint-space coupling, or
  ``"r"`` on a 2-link arm) to its goal from rest to rest;
* **locked phases** -- every brake locked; the same law with the locked rows e_p^T qdd = 0 is
  computed torque on the active joints, which go to the angles that put the tip on the goal
  given the passive angles actually reached (this closes the loop on the goal).

Dynamic singularity of the coupling phase. With y = q_j the stacked matrix [M_p; e_j] is
singular where M_ja = 0; on the paper's arm M_21 = m2 L^2 (1/3 + cos(psi)/2), zero where
cos(psi) = -2/3 (|psi| = 131.8 deg, r = 0.245 m), for any phi. ``"r"`` has the same set
(J_r is parallel to e_psi). There, accelerating the motor does not accelerate psi at all:
near the set the torque of eq (8) grows like 1/M_21, and the passive joint's momentum
p_j = M_ja qd_a + M_jj qd_j is nearly conserved, so a rest-to-rest coupling motion cannot
carry psi across (qd_a would have to grow like 1/M_21). The planner never drives a coupling
phase into the band |mu| < ``mu_band``. To cross it, it uses the brake as a momentum source:

1. coupling phase to a launch posture outside the band (|mu| >= ``mu_launch``);
2. **spin** (locked): the motor reaches a velocity omega with q_j held by its brake;
3. **launch** (q_j released, controlled = the active joints, which are always regular since
   det[M_p; S_a] = +-det M_pp): the motor stops within ``stop_time``; the momentum
   p_j = M_ja omega moves into q_j, qd_j ~ M_ja omega / M_jj, and with the motor held still the
   passive row reads M_jj qdd_j = -b_j = 0, so q_j **coasts** at constant speed across the band;
4. past the band the supervisor switches back to y = q_j (re-planning the reference from the
   measured position, velocity and acceleration) and brings it to rest at the goal; a goal
   inside the band is **caught**: the brake locks at the control instant nearest the goal
   (error <= |qd_j| dt / 2).

A start at rest inside the band is left by spinning the motor (the centrifugal term of b_j
unfolds q_j) and braking once outside. After the last locked phase the tip error is checked;
if it exceeds ``tol_tip`` the planner runs again from the state reached (at rest, braked).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from passivearm.control.law import (
    SingularityPolicy,
    build_stacked,
    coupling_law_kernel,
    solve_inplace,
)
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.control.reference import Step
from passivearm.coords.planar import PlanarCoordinates, planar_coords
from passivearm.errors import (
    ActuationError,
    ConfigError,
    DynamicSingularityError,
    KinematicSingularityError,
    ModelError,
    NonFiniteError,
    NotAtRestError,
    PlanningError,
    UnreachableError,
)
from passivearm.model.planar import PlanarArm, planar_mass_bias
from passivearm.motion.reference import Quintic

TWO_PI = 2.0 * math.pi


# -- options -------------------------------------------------------------------------------
@dataclass(frozen=True)
class PTPOptions:
    """Settings of the planner and executor (SI units, rad for joints).

    Attributes
    ----------
    released : ``"joint"`` (y = the released passive joint's angle, joint-space coupling,
        default) or ``"r"`` (y = distance of the tip from joint 1; 2-link arms).
    tol_tip : tip error (m) below which the goal counts as reached; default 5e-5.
    tol_joint : joint error (rad) that ends a phase; default 2e-5.
    tol_velocity : joint speed (rad/s) that counts as rest; default 2e-3.
    vmax_passive, amax_passive : reference bounds of a coupling phase (rad/s, rad/s^2),
        scaled down near the band by (|mu|_min / 0.9)^1.5.
    vmax_active, amax_active : reference bounds of a locked phase.
    mu_switch, mu_band : |mu| below which the coupling choice is abandoned for the active
        joints, and below which a posture counts as inside the singular band.
    coast_speed, coast_min, coast_time : a launched joint coasts at
        clip(distance / coast_time, coast_min, coast_speed) rad/s; catching the goal costs
        <= speed dt / 2.
    spin_max : largest motor speed of a spin, rad/s.
    mu_start : smallest |mu| a launch may start from (else the joint escapes first).
    growth_max : largest :func:`growth_index` of a direct coupling phase.
    runaway_speed : a released phase whose motor exceeds this speed (rad/s), or whose law
        asks for more than 95 % of the motor's limit, is aborted: the brakes lock, the arm
        settles, the planner runs again.
    stop_time : how fast the motor stops in a launch, s.
    max_cycles : how many times the planner may re-plan before giving up.
    catch : whether a goal inside the singular band may be caught by the brake; without,
        such a goal raises :class:`~passivearm.errors.DynamicSingularityError`.
    gains : PID gains of eq (9) (default critically damped at 10 rad/s with integral).
    dt : the control period the executor assumes for catching, s.
    """

    released: str = "joint"
    tol_tip: float = 5e-5
    tol_joint: float = 2e-5
    tol_velocity: float = 2e-3
    vmax_passive: float = 1.0
    amax_passive: float = 2.0
    vmax_active: float = 1.5
    amax_active: float = 4.0
    mu_switch: float = 0.04
    mu_band: float = 0.08
    coast_speed: float = 0.35
    coast_min: float = 0.03
    coast_time: float = 2.5
    spin_max: float = 3.0
    mu_start: float = 0.1
    growth_max: float = 0.35
    runaway_speed: float = 6.0
    stop_time: float = 0.1
    max_cycles: int = 6
    catch: bool = True
    gains: PIDGains | None = None
    dt: float = 1e-3

    def __post_init__(self):
        if self.released not in ("joint", "r"):
            raise ConfigError(f"released must be 'joint' or 'r', got {self.released!r}")
        if not (0 < self.mu_switch < self.mu_band < self.mu_start < 1):
            raise ConfigError("need 0 < mu_switch < mu_band < mu_start < 1, got "
                              f"{self.mu_switch}, {self.mu_band}, {self.mu_start}")
        for name in ("tol_tip", "tol_joint", "tol_velocity", "vmax_passive", "amax_passive",
                     "vmax_active", "amax_active", "coast_speed", "coast_min", "coast_time",
                     "spin_max", "growth_max", "runaway_speed", "stop_time", "dt"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"PTP option {name} must be positive and finite, got {v}")


# -- plans ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Segment:
    """One phase of a brake cycle (module doc).

    kind : ``"couple"``, ``"spin"``, ``"launch"``, ``"escape"``, ``"lock"``, ``"settle"``.
    joint : the released passive joint (couple, launch, escape), else -1.
    target : goal of the controlled coordinate of a couple phase (rad or m), or of q_j for a
        launch (rad).
    catch : lock the brake when q_j passes ``target`` (a goal inside the singular band).
    velocity : the motor speed a spin reaches, rad/s.
    nominal : planned duration, s.
    """

    kind: str
    joint: int = -1
    target: float = math.nan
    catch: bool = False
    velocity: float = 0.0
    nominal: float = 0.0


@dataclass(frozen=True)
class Phase:
    """A phase of the schedule: [t_start, t_end] s, the joints locked, the controlled
    coordinates and their reference: in an executed schedule the :class:`Quintic` (callable
    t -> (y, yd, ydd)) that ran, planned from the measured state at the phase's start; in a
    planned schedule a description (kind, target value, nominal duration)."""

    t_start: float
    t_end: float
    locked: tuple[str, ...]
    controlled: tuple[str, ...]
    reference: object = None
    kind: str = ""

    def as_dict(self) -> dict:
        """JSON-ready summary (the reference is described, not serialised)."""
        ref = None
        if isinstance(self.reference, Quintic):
            ref = {"type": "quintic", "t0": self.reference.t0,
                   "duration": self.reference.duration, "start": self.reference.y0.tolist(),
                   "target": self.reference.y1.tolist(), "end_velocity":
                   self.reference.v1.tolist()}
        elif isinstance(self.reference, tuple):
            ref = {"type": str(self.reference[0]), "value": float(self.reference[1]),
                   "duration": float(self.reference[2])}
        return {"kind": self.kind, "t_start": self.t_start, "t_end": self.t_end,
                "locked": list(self.locked), "controlled": list(self.controlled),
                "reference": ref}


@dataclass(frozen=True)
class PTPPlan:
    """A planned brake cycle from a posture at rest to the tip goal.

    Attributes: goal (2,) m; q_start (n,) rad; q_goal (n,) rad, the posture the plan aims at;
    segments (tuple of :class:`Segment`); schedule (tuple of :class:`Phase`, nominal times).
    """

    goal: np.ndarray
    q_start: np.ndarray
    q_goal: np.ndarray
    segments: tuple[Segment, ...]
    schedule: tuple[Phase, ...] = field(default=())

    @property
    def duration(self) -> float:
        """Nominal duration of the schedule, s."""
        return self.schedule[-1].t_end if self.schedule else 0.0

    @property
    def brake_cycles(self) -> int:
        """Number of brake releases planned."""
        return sum(s.kind in ("couple", "launch", "escape") and (
            i == 0 or self.segments[i - 1].kind not in ("couple", "launch", "escape")
            or self.segments[i - 1].joint != s.joint) for i, s in enumerate(self.segments))


# -- arm helpers ---------------------------------------------------------------------------
def _mass_bias(arm, q, qd):
    """(M, b) of a planar arm from its compiled kernel, without the state checks (the
    executor checks the state once per call)."""
    n = arm.n
    M, b = np.empty((n, n)), np.empty(n)
    planar_mass_bias(arm.params, arm.gravity, q, qd, M, b, np.empty((4, n)))
    return M, b


class _Coords:
    """Value, J and Jdot qd of named planar coordinates from the compiled kernel."""

    def __init__(self, arm, names):
        pc = PlanarCoordinates(arm, list(names))
        self.arm, self.names, self.kinds, self.idx = arm, tuple(names), pc.kinds, pc.idx
        n = arm.n
        self._scratch = (np.empty(2), np.empty((2, n)), np.empty(2))

    def evaluate(self, q, qd):
        k, n = len(self.names), self.arm.n
        p, J, a = np.empty(k), np.empty((k, n)), np.empty(k)
        planar_coords(self.arm.params, self.kinds, self.idx, q, qd, p, J, a, *self._scratch)
        return p, J, a


def _check_arm(arm):
    if not isinstance(arm, PlanarArm):
        raise ModelError(f"point-to-point planning needs a planar arm, got {arm!r}")
    act = arm.actuation
    nobrake = [arm.joint_names[i] for i in act.passive if i not in act.brakes]
    if nobrake:
        raise ActuationError(
            f"passive joints {nobrake} have no brake; point-to-point control at rest needs a "
            "brake on every passive joint")
    if not act.passive:
        raise ActuationError("the arm has no passive joint; use a computed-torque controller")
    if act.active[0] != 0:
        raise ActuationError(
            "joint 1 is passive: such an arm is not controllable to a tip goal by this "
            "planner (docs/method.md section 7); make joint 1 active")
    r = act.r
    ok = (arm.n == 2 and r == 1) or (arm.n == 3 and r in (1, 2) and act.active == tuple(
        range(r)))
    if not ok:
        raise ActuationError(
            f"point-to-point planning supports 2-link arms with a passive joint 2 and 3-link "
            f"arms with active joints first (1 or 2 motors); got active {list(act.active)} of "
            f"{arm.n}")


def _passive_measure(arm, q, j, coord_row=None):
    """mu of the coupling phase of passive joint j (others locked) with controlled row
    ``coord_row`` (default e_j) plus, for r >= 2, the active joints other than the first."""
    n = arm.n
    M, _ = _mass_bias(arm, np.asarray(q, float), np.zeros(n))
    passive = np.array(arm.actuation.passive, dtype=np.int64)
    locked = np.zeros(n, np.bool_)
    for p in passive:
        locked[p] = p != j
    rows = [np.eye(n)[j] if coord_row is None else coord_row]
    rows += [np.eye(n)[a] for a in arm.actuation.active[1:]]
    return _measure(M, np.array(rows), passive, locked)


def _measure(M, Jy, passive, locked, jscale=None):
    """mu of [M_p; J_y] (passivearm.control.law); jscale: the rows' characteristic sizes
    (default 0: unit rows, which for the joint-angle rows the planner uses is the same)."""
    n = M.shape[0]
    A, rhs = np.empty((n, n)), np.empty(n)
    z = np.zeros(Jy.shape[0])
    js = z if jscale is None else jscale
    build_stacked(M, np.zeros(n), Jy, z, z, passive, locked, js, A, rhs)
    return float(solve_inplace(A, rhs))


def _wrap_near(angle, ref):
    """angle + 2 pi k closest to ref."""
    return angle + TWO_PI * round((ref - angle) / TWO_PI)


def _scan(arm, q, j, a, b, step=0.004):
    """(values (m,), |mu| (m,)) of the coupling measure of joint j along q_j in [a -> b]."""
    m = max(2, int(abs(b - a) / step) + 1)
    vals = np.linspace(a, b, m)
    qq = np.array(q, float)
    mus = np.empty(m)
    for i, v in enumerate(vals):
        qq[j] = v
        mus[i] = abs(_passive_measure(arm, qq, j))
    return vals, mus


# -- goal postures ---------------------------------------------------------------------------
def _check_goal(arm, goal):
    g = np.asarray(goal, dtype=float).reshape(-1)
    if g.shape != (2,):
        raise ConfigError(f"goal must be a tip position (x, y) in m, got {goal!r}")
    if not np.all(np.isfinite(g)):
        raise NonFiniteError(f"goal {g.tolist()} is not finite")
    inner, outer = arm.reach()
    d = float(np.hypot(*g))
    if d > outer + 1e-12 or d < inner - 1e-12:
        raise UnreachableError(
            f"goal ({g[0]:.4g}, {g[1]:.4g}) m is {d:.4g} m from joint 1, outside the workspace "
            f"{inner:.4g}..{outer:.4g} m; choose a goal inside it")
    return g


def _two_link_angle(l1, l2, d):
    """Elbow angle (>= 0) of a 2-link chain whose end is d from its base, or None."""
    c = (d * d - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if c > 1 + 1e-12 or c < -1 - 1e-12:
        return None
    return math.acos(min(1.0, max(-1.0, c)))


def _passive_candidates(arm, q, goal):
    """Candidate goal values of the passive joints: list of dict {joint: angle}."""
    n, r = arm.n, arm.actuation.r
    L = arm.lengths
    d = float(np.hypot(*goal))
    cands = []
    if n == 2:
        e = _two_link_angle(L[0], L[1], d)
        for s in (+1, -1):
            base = s * e
            for k in (-1, 0, 1):
                cands.append({1: _wrap_near(base, q[1]) + k * TWO_PI})
        return cands
    if r == 2:  # q3 passive: reachable with the current q3?
        l23 = math.hypot(L[1] + L[2] * math.cos(q[2]), L[2] * math.sin(q[2]))
        if abs(L[0] - l23) - 1e-9 <= d <= L[0] + l23 + 1e-9:
            return [{2: float(q[2])}]
        # l23 range that reaches d, intersected with what q3 can give
        lo = max(abs(d - L[0]), abs(L[1] - L[2]))
        hi = min(d + L[0], L[1] + L[2])
        want = lo + 0.25 * (hi - lo) if l23 < lo else hi - 0.25 * (hi - lo)
        e = _two_link_angle(L[1], L[2], want)
        if e is None:
            raise UnreachableError(f"goal at {d:.4g} m cannot be reached by this arm")
        return [{2: _wrap_near(s * e, q[2])} for s in (+1, -1)]
    # n == 3, r == 1: passive q2, q3
    out = []
    # keep q3, move q2
    l23 = math.hypot(L[1] + L[2] * math.cos(q[2]), L[2] * math.sin(q[2]))
    beta = math.atan2(L[2] * math.sin(q[2]), L[1] + L[2] * math.cos(q[2]))
    e = _two_link_angle(L[0], l23, d)
    if e is not None:
        for s in (+1, -1):
            out.append({1: _wrap_near(s * e - beta, q[1]), 2: float(q[2])})
    # keep q2, move q3
    P2 = np.array([L[0] + L[1] * math.cos(q[1]), L[1] * math.sin(q[1])])
    l12 = float(np.hypot(*P2))
    alpha = math.atan2(P2[1], P2[0])
    e = _two_link_angle(l12, L[2], d)
    if e is not None:
        for s in (+1, -1):
            out.append({1: float(q[1]), 2: _wrap_near(s * e - q[1] + alpha, q[2])})
    if not out:  # move both: q3 to the middle of its useful range, then q2
        lo = max(abs(d - L[0]), abs(L[1] - L[2]))
        hi = min(d + L[0], L[1] + L[2])
        e3 = _two_link_angle(L[1], L[2], 0.5 * (lo + hi))
        for s3 in (+1, -1):
            q3 = _wrap_near(s3 * e3, q[2])
            l23 = math.hypot(L[1] + L[2] * math.cos(q3), L[2] * math.sin(q3))
            beta = math.atan2(L[2] * math.sin(q3), L[1] + L[2] * math.cos(q3))
            e = _two_link_angle(L[0], l23, d)
            for s in (+1, -1):
                out.append({1: _wrap_near(s * e - beta, q[1]), 2: q3})
    return out


def active_goal(arm, q, goal) -> tuple[np.ndarray, float]:
    """Active joint angles that put the tip nearest ``goal`` with the passive joints at q.

    r = 1: q_1 = bearing(goal) - bearing(tip at q_1 = 0) (wrapped to the nearest turn);
    r = 2 (3-link, q_3 passive): the 2-link inverse kinematics of (l_1, |l_2 + l_3 e(q_3)|).

    Returns (q with the active angles replaced (n,), remaining tip error m).
    """
    q = np.array(q, float)
    r = arm.actuation.r
    if r == 1:
        q0 = q.copy()
        q0[0] = 0.0
        tip = arm.tip(q0)
        want = math.atan2(goal[1], goal[0]) - math.atan2(tip[1], tip[0])
        q[0] = _wrap_near(want, q[0])
    else:
        L = arm.lengths
        l23 = math.hypot(L[1] + L[2] * math.cos(q[2]), L[2] * math.sin(q[2]))
        beta = math.atan2(L[2] * math.sin(q[2]), L[1] + L[2] * math.cos(q[2]))
        d = float(np.hypot(*goal))
        c = (d * d - L[0] ** 2 - l23**2) / (2 * L[0] * l23)
        e = math.acos(min(1.0, max(-1.0, c)))
        best = None
        for s in (+1, -1):
            qe = s * e
            q1 = math.atan2(goal[1], goal[0]) - math.atan2(l23 * math.sin(qe),
                                                             L[0] + l23 * math.cos(qe))
            cand = np.array([_wrap_near(q1, q[0]), _wrap_near(qe - beta, q[1])])
            cost = float(np.abs(cand - q[:2]).sum())
            if best is None or cost < best[0]:
                best = (cost, cand)
        q[:2] = best[1]
    return q, float(np.hypot(*(arm.tip(q) - goal)))


# -- the planner ---------------------------------------------------------------------------
def _couple_plan(arm, q, j, target, opt, catch_ok=True):
    """Segments that bring passive joint j from q[j] (rest) to ``target``; (segments, cost).

    A direct coupling phase is used where its path stays out of the band and the motor's
    zero dynamics stay tame (:func:`growth_index` < ``opt.growth_max``); otherwise the joint
    is launched, coasts and is caught by its brake (module doc).
    """
    a = float(q[j])
    dist = abs(target - a)
    if dist < 1e-12:
        return [], 0.0
    vals, mus = _scan(arm, q, j, a, target)
    if mus[-1] < opt.mu_band and not catch_ok:
        raise DynamicSingularityError(
            f"goal needs {arm.joint_names[j]} = {math.degrees(target):.2f} deg, inside the "
            f"dynamic singularity of its coupling phase (|mu| = {mus[-1]:.3g} < "
            f"{opt.mu_band:g}); enable catching or choose another goal", float(mus[-1]))
    G = growth_index(arm, q, j, target)
    direct = mus.min() >= opt.mu_band and G < opt.growth_max
    t_direct = _couple_time(dist, mus, opt)
    v_coast = min(opt.coast_speed, max(opt.coast_min, dist / opt.coast_time))
    t_launch = 1.0 + dist / v_coast
    if direct and (t_direct <= t_launch or mus[0] < opt.mu_start):
        # near the band the reference must be slow; split off that stretch so that the rest
        # of the move runs at the speed its own conditioning allows
        far = np.flatnonzero(mus >= 3 * max(float(mus[0]), opt.mu_band))
        if mus[0] < 0.25 and far.size and 0 < far[0] < len(vals) - 1:
            mid = float(vals[far[0]])
            return [Segment("couple", j, mid, nominal=_couple_time(abs(mid - a),
                                                                    mus[:far[0] + 1], opt)),
                    Segment("couple", j, target, nominal=_couple_time(
                        abs(target - mid), mus[far[0]:], opt))], dist
        return [Segment("couple", j, target, nominal=t_direct)], dist
    if mus[0] < opt.mu_start:
        # too near the band to launch: spin the motor (the centrifugal term of b_j moves
        # q_j) until |mu| >= mu_start, brake, and plan again from there
        return [Segment("escape", j, target, nominal=1.5)], dist + 10.0
    beta, ratio, mjj = _launch_coefficients(arm, q, j)
    sgn = math.copysign(1.0, target - a)
    segs, extra = [], 0.0
    if beta * sgn > 0 and mus[0] < 2.5 * opt.mu_start:
        # a fold launched this near the band loses its speed to the centrifugal term while
        # the motor stops (loss ~ beta omega^2 stop_time / 2 M_jj); back off first, by a
        # direct coupling phase in the stable (unfolding) direction
        away = a - sgn * 1.2
        bv, bm = _scan(arm, q, j, a, away)
        idx = np.flatnonzero(bm >= 3 * opt.mu_start)
        if idx.size:
            pre = float(bv[idx[0]])
            segs.append(Segment("couple", j, pre, nominal=_couple_time(
                abs(pre - a), bm[:idx[0] + 1], opt)))
            q = np.array(q, float)
            q[j] = pre
            extra = abs(pre - a)
            a = pre
            dist = abs(target - a)
            beta, ratio, mjj = _launch_coefficients(arm, q, j)
    v = min(opt.coast_speed, max(opt.coast_min, dist / opt.coast_time))
    # coast speed after the stop: v = |ratio| w - kappa w^2 when folding (centrifugal loss),
    # about |ratio| w otherwise
    kappa = abs(beta) / mjj * opt.stop_time / 2 if beta * sgn > 0 else 0.0
    if kappa > 0:
        vmax = 0.8 * ratio**2 / (4 * kappa)
        v = min(v, vmax)
        w = (abs(ratio) - math.sqrt(max(ratio**2 - 4 * kappa * v, 0.0))) / (2 * kappa)
    else:
        w = v / abs(ratio)
    if w > opt.spin_max:
        w = opt.spin_max
        v = abs(ratio) * w - kappa * w * w
    omega = math.copysign(w, sgn * ratio)
    t_spin = max(0.3, 2.0 * abs(omega) / opt.amax_active)
    segs += [Segment("spin", -1, velocity=omega, nominal=t_spin),
             Segment("launch", j, target, catch=True, nominal=opt.stop_time + dist / v)]
    return segs, dist / v * opt.coast_speed + 1.0 + extra


def _launch_coefficients(arm, q, j):
    """(beta, M_ja / M_jj, M_jj) at q: b_j = beta qd_a^2 for the motor's speed alone."""
    q = np.asarray(q, float)
    e = np.zeros(arm.n)
    e[arm.actuation.active[0]] = 1.0
    M, b1 = _mass_bias(arm, q, e)
    _, b0 = _mass_bias(arm, q, np.zeros(arm.n))
    return float(b1[j] - b0[j]), float(M[j, 0] / M[j, j]), float(M[j, j])


def growth_index(arm, q, j, target, step=0.004) -> float:
    """How far the motor's zero dynamics run away on a coupling phase q_j: a -> target.

    Under y = q_j the passive row gives the motor's acceleration
    qdd_a = -(M_jj qdd_j + beta qd_a^2) / M_ja with beta = d^2 b_j / d qd_a^2 / 2, and the
    momentum of q_j keeps qd_a ~ -(M_jj / M_ja) qd_j. Where beta qd_j > 0 (on the paper's arm:
    psi folding, moving towards +-pi) the Riccati term makes |qd_a| grow by the factor
    exp(G) with

        G = integral over the path of max(0, beta sgn(dq_j)) M_jj / M_ja^2 dq_j

    whatever the speed: folding by coupling is limited by distance, not by gains.
    """
    a = float(q[j])
    m = max(2, int(abs(target - a) / step) + 1)
    vals = np.linspace(a, target, m)
    qq = np.array(q, float)
    e = np.zeros(arm.n)
    e[arm.actuation.active[0]] = 1.0
    sgn = math.copysign(1.0, target - a)
    g = np.empty(m)
    for i, v in enumerate(vals):
        qq[j] = v
        M, b1 = _mass_bias(arm, qq, e)
        _, b0 = _mass_bias(arm, qq, np.zeros(arm.n))
        beta = b1[j] - b0[j]
        g[i] = max(0.0, beta * sgn) * M[j, j] / max(M[j, 0] ** 2, 1e-12)
    return float(np.trapezoid(g, vals) * sgn) if m > 1 else 0.0


def _couple_time(dist, mus, opt):
    s = _speed_scale(float(mus.min()))
    v, acc = opt.vmax_passive * s, opt.amax_passive * s
    return max(0.05, 1.875 * dist / v, math.sqrt(5.78 * dist / acc))


def _speed_scale(mu_min):
    """Reference speed factor of a coupling phase whose path has |mu| >= mu_min: near the
    band the motor speed grows like 1/mu and the torque of eq (8) like qd^2 / mu^3."""
    return min(1.0, (max(mu_min, 0.05) / 0.45) ** 1.5)


def _coupling_ratio(arm, q, j):
    """M_ja / M_jj of passive joint j and the (first) active joint at q: a launch at motor
    speed omega leaves q_j coasting at about omega M_ja / M_jj (momentum of q_j)."""
    M, _ = _mass_bias(arm, np.asarray(q, float), np.zeros(arm.n))
    return float(M[j, 0] / M[j, j])


def plan_ptp(arm, q0, goal, *, options: PTPOptions | None = None, qd0=None, t0: float = 0.0,
             cycle: int = 0) -> PTPPlan:
    """Plan the brake cycle from the posture q0 (at rest) to the tip goal (module doc).

    Parameters
    ----------
    arm : PlanarArm with brakes on its passive joints (paper arm; 3-link arms with 1 or 2
        motors first).
    q0 : (n,) start posture, rad.  goal : (x, y) tip goal, m.
    options : :class:`PTPOptions`.  qd0 : (n,) start velocity; must be zero.
    t0 : start time of the schedule, s.  cycle : re-plan count (raises the coast speed).

    Returns
    -------
    PTPPlan

    Raises
    ------
    UnreachableError : goal outside the workspace.
    NotAtRestError : qd0 not zero.
    DynamicSingularityError, KinematicSingularityError : goal on a singular set the options
        cannot handle (``released="r"`` at r = 0 or full reach).
    ActuationError : an arm this planner does not support.
    """
    opt = options or PTPOptions()
    _check_arm(arm)
    q0, qd0 = arm.check_state(q0, qd0)
    if np.abs(qd0).max() > 1e-9:
        raise NotAtRestError(
            f"point-to-point motion starts at rest, but the start velocity is "
            f"{qd0.tolist()} rad/s; stop the arm first (lock the brakes)")
    g = _check_goal(arm, goal)
    if opt.released == "r":
        if arm.n != 2:
            raise ConfigError("released='r' is for 2-link arms; use released='joint'")
        d = float(np.hypot(*g))
        if d < 2e-3 or d > arm.reach()[1] - 2e-3:
            raise KinematicSingularityError(
                f"goal {d:.4g} m from joint 1 is where r has no gradient (r = 0 or full "
                "reach); use released='joint'")
    if cycle:  # a re-plan: an earlier coast may have stalled (passive friction), go faster
        opt = replace(opt, coast_min=min(opt.coast_speed, opt.coast_min * (1 + cycle)),
                      coast_time=opt.coast_time / (1 + 0.5 * cycle))
    best = None
    for cand in _passive_candidates(arm, q0, g):
        q = q0.copy()
        segs, cost = [], 0.0
        try:
            for j in sorted(cand):
                s, c = _couple_plan(arm, q, j, cand[j], opt, catch_ok=opt.catch)
                segs += s
                cost += c
                if s and s[-1].kind == "escape":
                    break
                q[j] = cand[j]
        except DynamicSingularityError:
            continue
        if best is None or cost < best[0]:
            best = (cost, segs, q)
    if best is None:
        raise DynamicSingularityError(
            f"every posture that reaches goal ({g[0]:.4g}, {g[1]:.4g}) m is inside the "
            "singular band of its coupling phase; enable catching or choose another goal", 0.0)
    _, segs, qg = best
    if opt.released == "r":
        segs = [replace(s, target=float(np.hypot(*arm.tip(np.array(
            [0.0, s.target]))))) if s.kind == "couple" else s for s in segs]
    if not segs or segs[-1].kind != "escape":
        qg, _ = active_goal(arm, qg, g)
        da = float(np.abs(qg[list(arm.actuation.active)] - q0[list(arm.actuation.active)]).max())
        t_lock = max(0.05, 1.875 * da / opt.vmax_active, math.sqrt(5.78 * da /
                                                                   opt.amax_active))
        segs.append(Segment("lock", nominal=t_lock + 0.2))
    segs = tuple(segs)
    return PTPPlan(g, q0.copy(), qg, segs, schedule_of(arm, segs, t0, opt))


def _names(arm, idx):
    return tuple(arm.joint_names[i] for i in idx)


def segment_locks(arm, seg: Segment) -> np.ndarray:
    """The brake mask (n,) bool of a segment: every braked joint but the released one."""
    mask = np.zeros(arm.n, np.bool_)
    for p in arm.actuation.brakes:
        mask[p] = p != seg.joint
    return mask


def segment_choices(arm, seg: Segment, opt: PTPOptions) -> list[tuple[str, ...]]:
    """Controlled-coordinate choices of a segment; the last is the fallback (the motors)."""
    act = _names(arm, arm.actuation.active)
    if seg.kind != "couple":
        return [act]
    y = "r" if opt.released == "r" else arm.joint_names[seg.joint]
    if len(act) == 1:
        return [(y,), act]
    return [(y,) + tuple(a for a in act if a != b) for b in act] + [act]


def schedule_of(arm, segs, t0, opt) -> tuple[Phase, ...]:
    """Nominal :class:`Phase` list of the segments (times from their nominal durations)."""
    out, t = [], t0
    for s in segs:
        lk = _names(arm, np.flatnonzero(segment_locks(arm, s)))
        ref = None
        if s.kind == "couple":  # nominal: rest to rest over the planned duration
            ref = ("quintic to", s.target, s.nominal)
        elif s.kind == "spin":
            ref = ("quintic to speed", s.velocity, s.nominal)
        elif s.kind == "launch":
            ref = ("stop motors; coast and catch at", s.target, s.nominal)
        out.append(Phase(t, t + s.nominal, lk, segment_choices(arm, s, opt)[0], ref, s.kind))
        t += s.nominal
    return tuple(out)


# -- the executor ----------------------------------------------------------------------------
class PTPMemory(NamedTuple):
    """Explicit memory of :class:`PTPController`.

    plan : the current cycle's segments (tuple) or None before the first call.
    seg : index of the running segment.  t0 : its start time (NaN until entered), s.
    choice : index into the segment's controlled-coordinate choices.
    ref : the reference of the running choice (:class:`Quintic`).  pid : PID memory.
    t_switch : time of the last choice switch, s.  mark : when the end condition first held.
    cycle : re-plans so far.  qdd : the law's qdd at the previous call (n,), rad/s^2.
    events : ((t, kind, controlled, locked, reference), ...) what ran, for the executed
        schedule.
    done : the goal was reached; the arm is held.  peak : largest |tau| commanded, N m.
    """

    plan: tuple | None
    seg: int
    t0: float
    choice: int
    ref: object
    pid: PIDMemory
    t_switch: float
    mark: float
    cycle: int
    qdd: np.ndarray
    events: tuple
    done: bool
    peak: float


class PTPController:
    """Brake point-to-point executor: ``brake_command`` and ``compute`` for
    :func:`passivearm.sim.simulate` (and the MuJoCo engine), memory explicit.

    Parameters
    ----------
    arm : the controller's model of the arm (PlanarArm).
    goal : (x, y) tip goal, m.
    q0 : (n,) start posture at rest; with it the plan is made in :meth:`reset` (and
        :attr:`plan` is the nominal schedule); without, at the first :meth:`compute`.
    options : :class:`PTPOptions`.
    policy : singularity policy of the law (default ``"damped"`` at 1e-3: the supervisor
        switches long before; the policy only keeps a surprise finite).
    plan : a plan already made by :func:`plan_ptp` for this goal (instead of q0).
    """

    def __init__(self, arm, goal, *, q0=None, options: PTPOptions | None = None,
                 policy: SingularityPolicy | None = None, plan: PTPPlan | None = None):
        self.arm = arm
        self.options = options or PTPOptions()
        _check_arm(arm)
        self.goal = _check_goal(arm, goal)
        self.policy = policy or SingularityPolicy("damped", 1e-3)
        self.gains = (self.options.gains or PIDGains.critically_damped(10.0, 1))
        self.plan = plan if plan is not None else (
            None if q0 is None else plan_ptp(arm, q0, self.goal, options=self.options))
        self._active = np.array(arm.actuation.active, dtype=np.int64)
        self._passive = np.array(arm.actuation.passive, dtype=np.int64)
        self._tmax = arm.actuation.torque_limit_array
        n = arm.n
        self._scratch = (np.empty((n, n)), np.empty((n, n)), np.empty(n))
        self._coords = {}
        self._gain_cache = {}
        self.controlled = ()  # varies by phase; the simulator logs no single reference
        self.reference = None

    # -- helpers -------------------------------------------------------------------------
    def _coordset(self, names):
        cs = self._coords.get(names)
        if cs is None:
            cs = _Coords(self.arm, names)
            self._coords[names] = cs
        return cs

    def _gains(self, r):
        g = self._gain_cache.get(r)
        if g is None:
            g = self._gain_cache[r] = self.gains.for_size(r)
        return g

    def reset(self) -> PTPMemory:
        """Fresh memory (the plan from q0 if given)."""
        n = self.arm.n
        return PTPMemory(self.plan.segments if self.plan is not None else None, 0, math.nan,
                         0, None, PIDMemory.zeros(self.arm.actuation.r), math.nan, math.nan,
                         0, np.zeros(n), (), False, 0.0)

    def brake_command(self, t, q, qd, memory: PTPMemory, locked):
        """Brake mask (n,) bool the running segment needs; catches a passing goal."""
        if memory.plan is None:
            return None
        if memory.done or memory.seg >= len(memory.plan):
            mask = self._all_locked()
            return None if np.array_equal(mask, locked) else mask
        seg = memory.plan[memory.seg]
        mask = segment_locks(self.arm, seg)
        if seg.catch and not np.isnan(memory.t0) and memory.t0 < t:
            j = seg.joint
            e = q[j] - seg.target
            toward = e * qd[j] < 0
            started = t - memory.t0 > self.options.stop_time
            if (toward and abs(e) <= abs(e + qd[j] * self.options.dt)) or (
                    started and not toward and abs(qd[j]) > 0.2 * self.options.coast_min
                    and abs(e) < 0.02):
                mask[j] = True  # the nearest control instant to the goal: catch it
        return None if np.array_equal(mask, locked) else mask

    def _all_locked(self):
        mask = np.zeros(self.arm.n, np.bool_)
        mask[list(self.arm.actuation.brakes)] = True
        return mask

    def _hold_ydd(self, qd):
        return -self.gains.kv[0] * qd[self._active]

    def _law(self, q, qd, Jy, ay, ydd, locked):
        M, b = _mass_bias(self.arm, q, qd)
        tau, qdd = np.empty(self.arm.actuation.r), np.empty(self.arm.n)
        mu, _ = coupling_law_kernel(M, b, Jy, ay, ydd, self._active, self._passive, locked,
                                    np.zeros(Jy.shape[0]), self.policy.code,
                                    self.policy.threshold, self.policy.damping, self._tmax,
                                    tau, qdd, *self._scratch)
        return tau, qdd, float(mu)

    def _choice_measure(self, q, names, locked):
        M, _ = _mass_bias(self.arm, q, np.zeros(self.arm.n))
        _, J, _ = self._coordset(names).evaluate(q, np.zeros(self.arm.n))
        return _measure(M, J, self._passive, locked)

    def _reference(self, t, seg, names, q, qd, qdd_prev, mem):
        """Reference for choice ``names`` of ``seg`` planned from the measured state."""
        opt = self.options
        y, J, ay = self._coordset(names).evaluate(q, qd)
        v = J @ qd
        a = J @ qdd_prev + ay
        if seg.kind == "couple" and names[0] not in _names(self.arm, self.arm.actuation.active):
            target = np.array([seg.target] + [y[k] + v[k] * 0.1 for k in range(1, len(y))])
            _, mus = _scan(self.arm, q, seg.joint, q[seg.joint], self._joint_target(seg, q))
            s = _speed_scale(float(mus.min()))
            return Quintic.fit(t, y, v, a, target, vmax=opt.vmax_passive * s,
                               amax=opt.amax_passive * s)
        if seg.kind == "spin":
            w = np.full_like(y, seg.velocity)
            T = max(0.3, 2.0 * abs(seg.velocity) / opt.amax_active)
            return Quintic(t, T, y, v, 0 * a, y + 0.5 * (v + w) * T, w)
        if seg.kind == "escape":
            w = np.full_like(y, 2.0)
            return Quintic(t, 1.0, y, v, a, y + 0.5 * (v + w), w)
        if seg.kind == "lock":
            qg, _ = active_goal(self.arm, q, self.goal)
            target = qg[self._active]
            return Quintic.fit(t, y, v, a, target, vmax=opt.vmax_active, amax=opt.amax_active)
        # launch, settle, couple fallback: bring the motors to rest
        T = opt.stop_time if seg.kind == "launch" else max(0.2, float(np.abs(v).max()) / 2.0)
        return Quintic(t, T, y, v, a, y + 0.5 * v * T, 0 * v)

    def _joint_target(self, seg, q):
        if self.options.released == "r" and self.arm.n == 2:
            c = (seg.target**2 - 2 * self.arm.lengths[0] ** 2) / (2 * self.arm.lengths[0] ** 2)
            e = math.acos(min(1.0, max(-1.0, c)))
            return _wrap_near(math.copysign(e, math.sin(q[1]) or 1.0), q[1])
        return seg.target

    def _event(self, mem, t, seg, names, locked, ref=None):
        lk = _names(self.arm, np.flatnonzero(locked))
        return mem.events + ((float(t), seg.kind, tuple(names), lk, ref),)

    # -- one control step --------------------------------------------------------------------
    def compute(self, t, q, qd, memory: PTPMemory, locked=None, saturated=False):
        """(tau (r,) N m, memory, mu) for one control period (module doc)."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise NonFiniteError(f"state is not finite at t={t:g} s")
        n = self.arm.n
        lk = np.zeros(n, np.bool_) if locked is None else np.asarray(locked, np.bool_)
        mem = memory
        if mem.plan is None:
            plan = plan_ptp(self.arm, q, self.goal, options=self.options, t0=t)
            mem = mem._replace(plan=plan.segments)
        act = _names(self.arm, self.arm.actuation.active)
        if mem.done or mem.seg >= len(mem.plan):
            return self._hold(t, q, qd, mem, lk)
        seg = mem.plan[mem.seg]
        need = segment_locks(self.arm, seg)
        if seg.catch and lk[seg.joint] and not need[seg.joint] and not np.isnan(mem.t0):
            # the brake caught the goal: start the next segment now
            return self.compute(t, q, qd, self._advance(t, q, qd, mem, lk), lk, saturated)
        if not np.array_equal(need, lk):
            # brakes not yet as the segment needs (one period): damp the motors
            Jy = np.eye(n)[self._active]
            tau, qdd, mu = self._law(q, qd, Jy, np.zeros(len(act)), self._hold_ydd(qd), lk)
            return tau, mem._replace(qdd=qdd, peak=max(mem.peak, float(np.abs(tau).max()))), mu
        choices = segment_choices(self.arm, seg, self.options)
        if np.isnan(mem.t0):
            ch = self._best_choice(q, choices, lk) if seg.kind == "couple" else 0
            qdd0 = mem.qdd if seg.kind in ("couple",) and mem.seg > 0 and mem.plan[
                mem.seg - 1].kind == "launch" else np.zeros(n)
            ref = self._reference(t, seg, choices[ch], q, qd, qdd0, mem)
            mem = mem._replace(t0=t, choice=ch, ref=ref, pid=PIDMemory.zeros(len(act)),
                               t_switch=t, mark=math.nan,
                               events=self._event(mem, t, seg, choices[ch], lk, ref))
        # supervisor: switch the controlled coordinates on the singularity measure
        if seg.kind == "couple":
            mem = self._supervise(t, q, qd, mem, seg, choices, lk)
        names = choices[mem.choice] if seg.kind == "couple" else act
        y, Jy, ay = self._coordset(names).evaluate(q, qd)
        ydd, pid = pid_acceleration(self._gains(len(names)), t, mem.ref(t), y,
                                    Jy @ qd, mem.pid, saturated)
        tau, qdd, mu = self._law(q, qd, Jy, ay, ydd, lk)
        if seg.kind in ("couple", "launch", "escape") and (
                np.any(np.abs(tau) > 0.95 * self._tmax) or
                float(np.abs(qd[self._active]).max()) > self.options.runaway_speed):
            # the motor's zero dynamics run away (or the law asks for the motor's limit):
            # do not command it; brake now, come to rest and plan again from there
            tau = np.clip(tau, -0.95 * self._tmax, 0.95 * self._tmax)
            mem = mem._replace(pid=pid, qdd=qdd, peak=max(mem.peak, float(np.abs(tau).max())))
            mem = self._advance(t, q, qd, mem, lk, settle=True)
            return tau, mem._replace(events=mem.events + (
                (float(t), "abort", act, _names(self.arm, np.flatnonzero(lk)), None),)), mu
        mem = mem._replace(pid=pid, qdd=qdd, peak=max(mem.peak, float(np.abs(tau).max())))
        return tau, self._maybe_end(t, q, qd, mem, seg, names, y, Jy, lk), mu

    def _hold(self, t, q, qd, mem, lk):
        act = _names(self.arm, self.arm.actuation.active)
        if mem.ref is None or not mem.done:
            qg, _ = active_goal(self.arm, q, self.goal)
            mem = mem._replace(done=True, ref=Step(qg[self._active]), pid=PIDMemory.zeros(
                len(act)), events=mem.events + ((float(t), "hold", act, _names(
                    self.arm, np.flatnonzero(lk)), None),))
        y, Jy, ay = self._coordset(act).evaluate(q, qd)
        ydd, pid = pid_acceleration(self._gains(len(act)), t, mem.ref(t), y, Jy @ qd,
                                    mem.pid)
        tau, qdd, mu = self._law(q, qd, Jy, ay, ydd, lk)
        return tau, mem._replace(pid=pid, qdd=qdd, peak=max(mem.peak,
                                                             float(np.abs(tau).max()))), mu

    def _best_choice(self, q, choices, lk):
        mus = [abs(self._choice_measure(q, c, lk)) for c in choices[:-1]]
        k = int(np.argmax(mus))
        return k if mus[k] >= self.options.mu_switch else len(choices) - 1

    def _supervise(self, t, q, qd, mem, seg, choices, lk):
        opt = self.options
        fb = len(choices) - 1
        cur = mem.choice
        if t - mem.t_switch < 0.02:
            return mem
        new = cur
        if cur != fb:
            if abs(self._choice_measure(q, choices[cur], lk)) < opt.mu_switch:
                new = self._best_choice(q, choices, lk)
                if new != fb and abs(self._choice_measure(q, choices[new], lk)) < opt.mu_band:
                    new = fb
        else:
            k = self._best_choice(q, choices, lk)
            if k != fb and abs(self._choice_measure(q, choices[k], lk)) >= opt.mu_band:
                new = k
        if new == cur:
            return mem
        ref = self._reference(t, seg if new != fb else replace(seg, kind="settle"),
                              choices[new], q, qd, mem.qdd, mem)
        return mem._replace(choice=new, ref=ref, pid=PIDMemory.zeros(len(choices[new])),
                            t_switch=t, events=self._event(mem, t, seg, choices[new], lk,
                                                           ref))

    def _maybe_end(self, t, q, qd, mem, seg, names, y, Jy, lk):
        """Advance to the next segment when the running one has done its job."""
        opt = self.options
        rest_a = float(np.abs(qd[self._active]).max()) < opt.tol_velocity
        past_ref = t >= mem.ref.t_end if isinstance(mem.ref, Quintic) else True
        if seg.kind == "spin":
            return self._advance(t, q, qd, mem, lk) if past_ref else mem
        if seg.kind == "settle":
            return self._end_cycle(t, q, qd, mem, lk) if past_ref and rest_a else mem
        j = seg.joint
        if seg.kind == "escape":
            if abs(_passive_measure(self.arm, q, j)) >= 1.25 * opt.mu_start:
                return self._advance(t, q, qd, mem, lk, settle=True)
            return mem if t - mem.t0 < 6.0 else self._advance(t, q, qd, mem, lk, settle=True)
        if seg.kind == "launch":
            toward = (seg.target - q[j]) * qd[j] > 0
            stalled = t - mem.t0 > opt.stop_time + 0.2 and (
                abs(qd[j]) < 0.2 * opt.coast_min or not toward)
            if stalled or t - mem.t0 > 30.0:
                return self._advance(t, q, qd, mem, lk, settle=True)
            return mem
        if seg.kind == "couple":
            if mem.choice == len(segment_choices(self.arm, seg, opt)) - 1:
                # on the fallback: give up this cycle if the passive joint has stopped
                if t - mem.t_switch > 1.0 and abs(qd[j]) < opt.tol_velocity and rest_a:
                    return self._end_cycle(t, q, qd, mem, lk)
                return mem
            e = abs(y[0] - seg.target)
            tol = opt.tol_joint if opt.released == "joint" else opt.tol_joint * 0.3
            if past_ref and e < tol and abs(qd[j]) < opt.tol_velocity:
                return self._advance(t, q, qd, mem, lk)
            if t - mem.ref.t_end > 8.0:
                return self._advance(t, q, qd, mem, lk, settle=True)
            return mem
        if seg.kind == "lock":
            qg = mem.ref.y1
            e = float(np.abs(y - qg).max())
            if past_ref and e < opt.tol_joint and rest_a:
                _, err = active_goal(self.arm, q, self.goal)
                tip_err = float(np.hypot(*(self.arm.tip(q) - self.goal)))
                if tip_err <= opt.tol_tip:
                    return mem._replace(seg=len(mem.plan), ref=None)
                return self._end_cycle(t, q, qd, mem, lk)
            return mem
        return mem

    def _advance(self, t, q, qd, mem, lk, settle=False):
        if settle:
            plan = mem.plan[:mem.seg + 1] + (Segment("settle"),)
            return mem._replace(plan=plan, seg=mem.seg + 1, t0=math.nan, ref=None)
        return mem._replace(seg=mem.seg + 1, t0=math.nan, ref=None)

    def _end_cycle(self, t, q, qd, mem, lk):
        """Re-plan from the present state (at rest, braked)."""
        if mem.cycle + 1 > self.options.max_cycles:
            return mem._replace(seg=len(mem.plan), ref=None)
        q_rest = np.array(q, float)
        try:
            plan = plan_ptp(self.arm, q_rest, self.goal, options=self.options, t0=t,
                            cycle=mem.cycle + 1)
        except (PlanningError, DynamicSingularityError):
            return mem._replace(seg=len(mem.plan), ref=None)
        return mem._replace(plan=plan.segments, seg=0, t0=math.nan, ref=None,
                            cycle=mem.cycle + 1)

    def __repr__(self):
        return (f"PTPController(goal={self.goal.tolist()}, released="
                f"{self.options.released!r})")
