"""The brake point-to-point planner (:mod:`passivearm.motion.ptp`): arm helpers, goal
postures, coupling phases, launches across the singular band, :func:`plan_ptp`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from passivearm.control.law import (
    build_stacked,
    solve_inplace,
)
from passivearm.errors import (
    ActuationError,
    ConfigError,
    DynamicSingularityError,
    KinematicSingularityError,
    ModelError,
    NonFiniteError,
    NotAtRestError,
    UnreachableError,
)
from passivearm.model.planar import PlanarArm, planar_mass_bias
from passivearm.model.planar_coords import PlanarCoordinates, planar_coords
from passivearm.motion.ptp.options import PTPOptions
from passivearm.motion.ptp.plan import Phase, PTPPlan, Segment

TWO_PI = 2.0 * math.pi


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
        assert best is not None  # set by the first of the two branches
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
    t_spin = max(opt.spin_time_min, 2.0 * abs(omega) / opt.amax_active)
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
    segments = tuple(segs)
    return PTPPlan(g, q0.copy(), qg, segments, schedule_of(arm, segments, t0, opt))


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


