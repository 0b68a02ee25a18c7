"""Advice on what to control when a motor has failed (``passivearm advise``).

With p passive joints an arm has r = n - p motors and the coupling law controls exactly r
coordinates. Which r? :func:`advise` ranks candidate sets at a posture (or over a region of
postures around it) by what decides whether a run can succeed (docs/failed-motor.md):

1. the singularity measure mu of the law (docs/method.md section 5): |mu| small means large
   torques for small accelerations, |mu| < 1e-3 stops the run;
2. the zero dynamics (:mod:`passivearm.analysis.zero_dynamics`): the motion the motors do
   not control. Divergent zero dynamics (the passive joint falls away while y is held) fail
   however far mu is from 0;
3. the torque the motors need, against the file's limits: over a short run of the ideal
   closed loop from rest at the posture (``ZeroDynamics.torque_ratio``).

Candidates (docs/failed-motor.md): first the end effector's pose where the motors allow it,
its position E.x, E.y, E.z plus r - 3 of its orientation components E.rx, E.ry, E.rz (roll,
pitch, yaw, :mod:`passivearm.model.frames`; with r - 3 > 3, all three plus r - 6 joint
angles); then for each frame F among the end effector (``frame``) and
the frames on or near the failed joint's axis (origin within ``near`` m of the axis, moved
by the failed joint), k = 3, 2, 1 of F.x, F.y, F.z plus r - k joint angles of the other
motors (every choice); and the joint angles of all motors (the arm held in joint space, the
failed joint swinging as it will). A point on the failed axis is moved only by the joints
before it, so it is worth controlling when those can move it (e.g. joints 1-3 of a 7-joint
arm whose elbow failed).

A posture near the orientation's singularity (pitch within ``RPY_NEAR_DEG`` of +-90 deg) makes
the pose sets singular (mu taken as 0): roll and yaw are undefined there.

Linear ranking: tier 0 = feasible (min |mu| >= ``mu_min``, torque within the limits, the
swing run finite) with non-divergent zero dynamics; tier 1 = feasible but divergent; tier 2 =
infeasible. Within a tier, by the score

    score = log10(min |mu|) + log10(max(1 - torque_ratio, 1e-3)) - growth_rate * horizon

(larger is better: far from the singularity, with torque to spare, not growing).

Verification (what the advice finally ranks by). The linearisation and the ideal swing miss
what a real loop meets: sample and hold, slow growth, the joints' stops. So the best
``verify`` sets of the linear ranking, the best ``verify`` pose sets (the tool's position
and orientation) and the best ``verify`` task sets (those holding the tool's position,
``frame``.x, .y, .z), are each run in closed loop (:func:`verify_set`): the
coupling controller holding y = y(q0) from rest at every posture, at the real control period
``dt_control``, on the chosen engine (MuJoCo where the arm has it), for ``verify_horizon`` s
(default 10 s), with the file's or the given torque limits (``torque_limit``) and every
joint's range (its stops). The run's verdict (:mod:`passivearm.sim.status`: a stop reached,
the free motion growing, tracking lost, a singularity) decides. Final order:

    group 0  verified, held, a pose set        group 3  verified, failed
    group 1  verified, held, another task set  group 4  not verified (linear ranking)
    group 2  verified, held, another set

and within groups 0 to 2 by the run's score (larger is better)

    run_score = log10(max(1 - torque_ratio, 1e-3)) + log10(max(min(range_margin / 0.1, 1),
                1e-3)) - max(growth_rate, 0) * horizon / ln 10

with torque_ratio the peak |tau_i| / limit_i of the run (0 without limits), range_margin the
smallest distance of any joint from its range's bounds over the run (rad or m) and
growth_rate that of the free joint's motion (:func:`passivearm.sim.status.free_motion_growth`).
The advice says which kind of set it chose: the tool's pose, its position with joint angles
(and why no pose set held), or only joint-angle (or other non-task) sets, and how far the tool
then swings; when nothing verified holds, it says so (``Advice.holds`` False).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from passivearm.analysis.zero_dynamics import ZeroDynamics, zero_dynamics
from passivearm.control.law import singularity_measure
from passivearm.errors import ConfigError, PassiveArmError
from passivearm.safetext import csv_row
from passivearm.sim.result import atomic_write, json_data
from passivearm.sim.saving import SavesFields

#: |mu| below which a set is infeasible (10 x the law's default threshold)
MU_MIN = 1e-2
#: frames whose origin is within this distance (m) of the failed joint's axis are candidates
NEAR_AXIS = 0.15
#: default horizon of the verification runs, s
VERIFY_HORIZON = 10.0
#: default number of sets verified (the best of the linear ranking, and as many task sets)
VERIFY_TOP = 3
#: range margin (rad or m) at which the run score stops rewarding distance from the stops
RANGE_REF = 0.1
#: pose sets are singular when the tool's pitch is within this of +-90 deg, deg
RPY_NEAR_DEG = 10.0
_ROT = ("rx", "ry", "rz")


@dataclass(frozen=True)
class Verification:
    """What the closed-loop verification run of a set showed (module doc), worst over the
    postures.

    Attributes
    ----------
    engine : ``"mujoco"`` or ``"builtin"``.  horizon, dt_control : s.
    status : the run's :class:`~passivearm.sim.status.RunStatus` status.  achieved : bool.
    message : the run's one-line verdict.  peak_torque : (r,) max |tau_i|, N m.
    torque_ratio : max_i peak_torque_i / limit_i (0 without limits).  limited : whether any
    motor has a finite limit.  range_margin : min over joints and samples of the distance to
    the range's bounds, rad or m (inf without bounds).  growth_rate : of the free joint's
    peak speed, 1/s.  excursion : max |q_p - q_p(0)| of the failed joint, rad.
    tool_swing : max |o(t) - o(0)| of the tool frame's origin (every 10 ms and at the end),
    m.  score : run_score.
    """

    engine: str
    horizon: float
    dt_control: float
    status: str
    achieved: bool
    message: str
    peak_torque: tuple
    torque_ratio: float
    limited: bool
    range_margin: float
    growth_rate: float
    excursion: float
    tool_swing: float
    score: float

    def torque_text(self) -> str:
        """The torque against the limits, as a percentage, or what to give without limits."""
        if not self.limited:
            return (f"peak {max(self.peak_torque, default=0.0):.3g} N m; no limit in the "
                    "file; give --torque-limit")
        return f"{100 * self.torque_ratio:.0f} % of the torque limit"

    def as_dict(self) -> dict:
        return dict(self.__dict__, peak_torque=list(self.peak_torque))


@dataclass(frozen=True)
class Candidate:
    """One ranked controlled set.

    Attributes
    ----------
    controlled : r names.  kind : ``"pose"`` (the frame's position and orientation),
    ``"frame"`` (position components and joint angles) or ``"joints"``.  frame : the frame
    (or None).
    axis_distance : the frame origin's distance from the failed joint's axis at q0, m.
    measure : mu at q0.  min_measure : min |mu| over the postures and swing runs.
    zd : :class:`ZeroDynamics` at q0 (None if not evaluated: singular or dependent).
    growth_rate, torque_ratio : worst over the postures (1/s, fraction of the limit).
    tier, score : ranking (module doc).  reason : why it is where it is (one line).
    """

    controlled: tuple
    kind: str
    frame: str | None
    axis_distance: float
    measure: float
    min_measure: float
    zd: ZeroDynamics | None
    growth_rate: float
    torque_ratio: float
    tier: int
    score: float
    reason: str
    verified: Verification | None = None
    task: bool = False

    def as_dict(self) -> dict:
        zd = self.zd
        return {"controlled": list(self.controlled), "kind": self.kind, "frame": self.frame,
                "axis_distance_m": self.axis_distance, "measure": self.measure,
                "min_measure": self.min_measure, "growth_rate": self.growth_rate,
                "torque_ratio": self.torque_ratio, "tier": self.tier, "score": self.score,
                "zero_dynamics": None if zd is None else {
                    "kind": zd.kind, "eigenvalues": [[float(v.real), float(v.imag)]
                                                     for v in zd.eigenvalues],
                    "frequencies_hz": zd.frequencies.tolist(),
                    "hold_torque": zd.hold_torque.tolist(), "excursion_rad": zd.excursion},
                "reason": self.reason, "task": self.task,
                "verified": None if self.verified is None else self.verified.as_dict()}


@dataclass(frozen=True)
class Advice(SavesFields):
    """The ranking of :func:`advise`: ``candidates`` best first, ``why`` (why the top set
    wins), the posture(s) used and the settings."""

    candidates: tuple
    why: str
    q0: np.ndarray
    postures: int
    passive: tuple
    settings: dict = field(default_factory=dict)

    @property
    def best(self) -> Candidate:
        return self.candidates[0]

    @property
    def holds(self) -> bool:
        """Whether a verified set held (the best one then did)."""
        v = self.candidates[0].verified if self.candidates else None
        return bool(v is not None and v.achieved)

    def table(self, top: int = 10) -> str:
        """The ranking as text lines: the linear figures, and the verification run's verdict
        (``held`` or the failure), torque (``no lim``: the file gives none), range margin
        (rad or m) and the tool's swing (mm)."""
        lim = self.settings.get("torque_limit")
        limited = bool(lim is not None and np.isfinite(np.asarray(lim, float)).any())
        lines = [f"{'#':>2} {'tier':>4} {'score':>7} {'|mu|min':>8} {'zero dyn.':>11} "
                 f"{'growth':>7} {'torque':>7} {'run':>12} {'margin':>7} {'swing':>8}  "
                 "controlled"]
        for i, c in enumerate(self.candidates[:top]):
            kind = c.zd.kind if c.zd is not None else "-"
            v = c.verified
            if v is None:
                trq = _pct(c.torque_ratio) if limited else "no lim"
                run, margin, swing = "-", "-", "-"
            else:
                trq = _pct(v.torque_ratio) if v.limited else "no lim"
                run = "held" if v.achieved else v.status
                margin = f"{v.range_margin:.2g}" if np.isfinite(v.range_margin) else "inf"
                swing = f"{1e3 * v.tool_swing:.3g}mm"
            lines.append(f"{i + 1:>2} {c.tier:>4} {c.score:>7.2f} {c.min_measure:>8.3g} "
                         f"{kind:>11} {c.growth_rate:>7.3g} {trq:>7} {run:>12} {margin:>7} "
                         f"{swing:>8}  {', '.join(c.controlled)}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return {"passive": list(self.passive), "q0": self.q0.tolist(),
                "postures": self.postures, "settings": self.settings, "why": self.why,
                "candidates": [c.as_dict() for c in self.candidates]}

    #: to_npz / from_npz (sim.saving.SavesFields)
    _SAVE_TYPES = (Candidate, ZeroDynamics, Verification)

    def to_json(self, path) -> None:
        atomic_write(path, lambda f: json.dump(json_data(self.as_dict()), f, indent=1))

    def to_csv(self, path) -> Path:
        """Write the ranking (atomically), one row per candidate, best first: rank, tier,
        score, controlled, kind, frame, axis_distance [m], measure [1], min_measure [1],
        zero_dynamics, growth_rate [1/s], torque_ratio [1], reason, then the verification
        run's (empty where not run): run_status, run_torque_ratio [1], run_range_margin
        [rad], run_growth_rate [1/s], run_tool_swing [m]; returns the path."""
        def write(f):
            f.write(csv_row(["rank", "tier", "score", "controlled", "kind", "frame",
                        "axis_distance [m]", "measure [1]", "min_measure [1]",
                        "zero_dynamics", "growth_rate [1/s]", "torque_ratio [1]", "reason",
                        "run_status", "run_torque_ratio [1]", "run_range_margin [rad]",
                        "run_growth_rate [1/s]", "run_tool_swing [m]"]))
            for i, c in enumerate(self.candidates):
                f.write(csv_row([i + 1, c.tier, repr(float(c.score)), " ".join(c.controlled),
                            c.kind, c.frame or "", repr(float(c.axis_distance)),
                            repr(float(c.measure)), repr(float(c.min_measure)),
                            c.zd.kind if c.zd is not None else "", repr(float(c.growth_rate)),
                            repr(float(c.torque_ratio)), c.reason] + (
                    ["", "", "", "", ""] if c.verified is None else [
                        c.verified.status, repr(float(c.verified.torque_ratio)),
                        repr(float(c.verified.range_margin)),
                        repr(float(c.verified.growth_rate)),
                        repr(float(c.verified.tool_swing))])))

        atomic_write(path, write)
        return Path(path)


def end_effector_frame(arm) -> str:
    """The frame moved by the most joints (the last such, preferring sites/links listed
    first by the arm): the default end effector."""
    q = np.zeros(arm.n)
    best, depth = None, -1
    for f in arm.frame_names():
        fm = arm.frame_motion([f], q, np.zeros(arm.n))[0]
        d = int(np.sum(np.linalg.norm(fm.jac_ang, axis=0) + np.linalg.norm(fm.jac_lin, axis=0)
                       > 1e-12))
        if d >= depth:  # the last of the deepest: a tool frame after the last joint
            best, depth = f, d
    if best is None:
        raise ConfigError("the arm has no frames to control; give --frame")
    return best


def axis_frames(arm, q0, passive: int, near: float = NEAR_AXIS) -> list[tuple[str, float]]:
    """(frame, distance of its origin from the failed joint's axis, m) for the frames the
    failed joint moves whose origin is within ``near`` m of its axis at q0, nearest first.

    For a revolute joint with unit axis w through c, a point o moves at
    J_lin[:, j] = w x (o - c), so |J_lin[:, j]| is o's distance from the axis."""
    out = []
    names = arm.frame_names()
    motions = arm.frame_motion(names, np.asarray(q0, float), np.zeros(arm.n))
    for f, fm in zip(names, motions, strict=True):
        w = np.linalg.norm(fm.jac_ang[:, passive])
        if w < 1e-9:  # not moved by the failed joint (or a slide joint)
            continue
        dist = float(np.linalg.norm(fm.jac_lin[:, passive]) / w)
        if dist <= near:
            out.append((f, dist))
    out.sort(key=lambda x: x[1])
    seen, uniq = set(), []
    for f, d in out:  # one frame per distinct point
        key = round(d, 9)
        pos = tuple(np.round(arm.frame_motion([f], q0, np.zeros(arm.n))[0].position, 9))
        if (key, pos) in seen:
            continue
        seen.add((key, pos))
        uniq.append((f, d))
    return uniq


def candidate_sets(arm, q0, *, frame=None, near: float = NEAR_AXIS, max_axis_frames: int = 4,
                   include_passive_angle: bool = False):
    """Candidate controlled sets (module doc): list of (names, kind, frame, axis distance)."""
    act = [arm.joint_names[i] for i in arm.actuation.active]
    r = len(act)
    if len(arm.actuation.passive) != 1:
        raise ConfigError("advise handles one failed joint at a time; declare one passive "
                          f"joint (got {[arm.joint_names[i] for i in arm.actuation.passive]})")
    pj = arm.actuation.passive[0]
    ee = frame or end_effector_frame(arm)
    if not arm.has_frame(ee):
        raise ConfigError(f"unknown frame {ee!r}; frames: {list(arm.frame_names())[:12]}")
    frames = [(ee, np.nan)]
    for f, d in axis_frames(arm, q0, pj, near)[:max_axis_frames]:
        if f != ee:
            frames.append((f, d))
    extra = act + ([arm.joint_names[pj]] if include_passive_angle else [])
    out = []
    if r > 3:  # the end effector's pose: position + the orientation the other motors allow
        pos, rot = [f"{ee}.{c}" for c in "xyz"], [f"{ee}.{c}" for c in _ROT]
        for sub in itertools.combinations(rot, min(3, r - 3)):
            for js in itertools.combinations(extra, max(r - 6, 0)):
                out.append((tuple(pos) + sub + js, "pose", ee, np.nan))
    for f, d in frames:
        axes = [f"{f}.{c}" for c in "xyz"]
        for k in range(min(3, r), 0, -1):
            for sub in itertools.combinations(axes, k):
                for js in itertools.combinations(extra, r - k):
                    out.append((tuple(sub) + js, "frame", f, d))
    out.append((tuple(act), "joints", None, np.nan))
    return out


def _coords(arm, names, q):
    """The set ``names`` for an analysis at q: orientation components with their branch
    about q (:class:`~passivearm.model.frames.FrameCoordinates`), else the names."""
    if any(nm.rpartition(".")[2] in _ROT for nm in names):
        return arm.coordinates(list(names), about=q)
    return list(names)


def _near_rpy(arm, names, postures) -> bool:
    """Whether a set's orientation components are near their singularity at a posture."""
    cs = arm.coordinates(list(names))
    return any(cs.orientation_margin(q) < np.sin(np.radians(RPY_NEAR_DEG)) for q in postures)


def _measure(arm, names, q):
    cs = arm.coordinates(list(names))
    if (getattr(cs, "orientation_margin", None) is not None
            and cs.orientation_margin(q) < np.sin(np.radians(RPY_NEAR_DEG))):
        return 0.0  # near the roll-pitch-yaw singularity: roll and yaw undefined
    M = arm.mass_matrix(q)
    J = cs.jacobian(q)
    if np.linalg.matrix_rank(J, tol=1e-9) < J.shape[0]:
        return 0.0
    return float(singularity_measure(M, J, passive=arm.actuation.passive))


def advise(arm, *, q0, frame: str | None = None, region: float = 0.0, samples: int = 0,
           seed: int = 0, near: float = NEAR_AXIS, mu_min: float = MU_MIN,
           horizon: float = 1.0, shortlist: int = 8, max_axis_frames: int = 4,
           include_passive_angle: bool = False, verify: int = VERIFY_TOP,
           verify_horizon: float = VERIFY_HORIZON, dt_control: float = 1e-3,
           substeps: int = 2, engine: str = "auto", torque_limit=None) -> Advice:
    """Rank candidate controlled sets for ``arm`` (one passive joint) at ``q0`` (module doc).

    Parameters
    ----------
    arm : a loaded arm with one passive joint (its torque limits are the file's by default).
    q0 : (n,) the posture the task holds, rad.
    frame : the end-effector frame (default :func:`end_effector_frame`).
    region, samples : also evaluate ``samples`` postures q0 + U(-region, region) (rad),
        kept 1 mm or 1 mrad inside the joints' ranges; a set's figures are then its worst
        over all postures.
    near : frames within this distance of the failed joint's axis are candidates, m.
    mu_min : |mu| below which a set is infeasible.
    horizon : the swing run of the zero-dynamics analysis, s.
    shortlist : how many sets (best by mu and linearised zero dynamics) get the swing run.
    verify : how many of the best sets (and as many task sets) the closed-loop run verifies
        (module doc); 0: none (the linear ranking alone, said so in ``why``).
    verify_horizon : s, the verification run's length (default 10 s).
    dt_control : s, the control period of the verification run.  substeps : the engine's
        steps per period.  engine : ``"auto"`` (MuJoCo where the arm has it), ``"mujoco"``,
        ``"builtin"``.
    torque_limit : the motors' limits for the swing and the verification, N m: one number
        or one per motor (default the arm's, from its file).

    Returns
    -------
    Advice, candidates best first; ``advice.why`` explains the winner; ``advice.holds``
    whether a verified set held.
    """
    q0 = np.asarray(q0, float)
    q0, _ = arm.check_state(q0)
    lim = check_torque_limit(arm, torque_limit)
    if torque_limit is not None:
        arm = arm.with_actuation(torque_limit=lim)
    if (isinstance(verify, bool) or not isinstance(verify, (int, np.integer))
            or verify < 0):
        raise ConfigError(f"verify = {verify!r} must be a whole number >= 0 (sets to run)")
    rng = np.random.default_rng(seed)
    L = np.asarray(getattr(arm, "joint_limits", np.tile([-np.inf, np.inf], (arm.n, 1))),
                   float)
    out_of_range = np.flatnonzero((q0 < L[:, 0]) | (q0 > L[:, 1]))
    if out_of_range.size:
        j = int(out_of_range[0])
        raise ConfigError(
            f"q0 puts {arm.joint_names[j]} at {q0[j]:.4g}, outside its range "
            f"[{L[j, 0]:.4g}, {L[j, 1]:.4g}]: give a posture inside the joints' ranges (--q0)")
    inner = np.minimum(1e-3, 0.25 * (L[:, 1] - L[:, 0]))  # sampled postures stay off the stops
    postures = [q0] + [np.clip(q0 + rng.uniform(-region, region, arm.n), L[:, 0] + inner,
                               L[:, 1] - inner) for _ in range(int(samples))]
    cands = candidate_sets(arm, q0, frame=frame, near=near, max_axis_frames=max_axis_frames,
                           include_passive_angle=include_passive_angle)
    pre = []
    for names, kind, fr, dist in cands:
        mus = [_measure(arm, names, q) for q in postures]
        pre.append((names, kind, fr, dist, mus[0], min(abs(m) for m in mus)))
    # linearised zero dynamics (no swing) for every set clear of the singularity
    lin = []
    for names, kind, fr, dist, mu0, mumin in pre:
        zd = None
        if mumin >= mu_min:
            try:
                zd = zero_dynamics(arm, _coords(arm, names, q0), q0, horizon=0.0)
            except PassiveArmError:
                zd = None
        lin.append((names, kind, fr, dist, mu0, mumin, zd))
    def zd_kind(i: int) -> str | None:
        zd = lin[i][6]
        return None if zd is None else zd.kind

    order = sorted(range(len(lin)), key=lambda i: (
        zd_kind(i) is None, zd_kind(i) == "divergent", -(lin[i][5])))
    calm = [i for i in order if zd_kind(i) not in (None, "divergent")]
    div = [i for i in order if zd_kind(i) == "divergent"]
    # the best non-divergent sets, the best few divergent ones, and the joint-space set
    ee = frame or end_effector_frame(arm)
    holds_ee = [i for i in calm if {f"{ee}.x", f"{ee}.y", f"{ee}.z"} <= set(lin[i][0])]
    poses = [i for i in calm if lin[i][1] == "pose"]
    # the best non-divergent sets, the best ones holding the end effector's pose and its
    # position, the best few divergent ones, and the joint-space set
    picked = (set(calm[:shortlist]) | set(poses[:max(3, shortlist // 2)])
              | set(holds_ee[:max(3, shortlist // 2)])
              | set(div[:max(2, shortlist // 3)]) | {len(lin) - 1})
    out = []
    for i, (names, kind, fr, dist, mu0, mumin, zd) in enumerate(lin):
        growth, ratio, ok = (zd.growth_rate if zd else np.inf), np.inf, False
        if zd is not None and i in picked:
            runs = _zero_dynamics_at(arm, names, postures, horizon)
            if runs is not None:
                zd = runs[0]
                growth = max(z.growth_rate for z in runs)
                ratio = max(z.torque_ratio for z in runs)
                mumin = min(mumin, min(z.min_measure for z in runs))
                ok = all(z.swing_ok for z in runs)
        feasible = zd is not None and ok and mumin >= mu_min and ratio <= 1.0
        if feasible and zd is not None:
            tier = 0 if zd.kind != "divergent" else 1
        else:
            tier = 2
        score = (np.log10(max(mumin, 1e-300)) + np.log10(max(1.0 - ratio, 1e-3))
                 - max(growth, 0.0) * horizon) if np.isfinite(ratio) else -np.inf
        out.append(Candidate(tuple(names), kind, fr, float(dist), float(mu0), float(mumin),
                             zd, float(growth), float(ratio), tier, float(score),
                             _reason(zd, mumin, ratio, ok, mu_min, i in picked)
                             if not (kind == "pose" and _near_rpy(arm, names, postures))
                             else f"the tool's pitch is within {RPY_NEAR_DEG:g} deg of +-90 "
                             "deg (the roll-pitch-yaw singularity): roll and yaw undefined"))
    idx = {c.controlled: i for i, c in enumerate(out)}
    out.sort(key=lambda c: (c.tier, -round(c.score, 6), idx[c.controlled]))
    out = _dedupe(arm, out, q0)
    if verify:
        out = _verify(arm, out, postures, ee=ee, verify=int(verify), horizon=verify_horizon,
                      dt_control=dt_control, substeps=substeps, engine=engine,
                      torque_limit=lim)
        why = _why_verified(out, ee, verify_horizon, len(postures))
        if out and out[0].verified is not None and out[0].verified.achieved:
            why += "; linear ranking: " + _why(out, mu_min)
    else:
        why = ("not verified (verify=0): the linear ranking alone; " + _why(out, mu_min))
    return Advice(tuple(out), why, q0, len(postures),
                  tuple(arm.joint_names[i] for i in arm.actuation.passive),
                  {"frame": frame, "region_rad": region, "samples": samples, "near_m": near,
                   "mu_min": mu_min, "horizon_s": horizon, "shortlist": shortlist,
                   "verify": int(verify), "verify_horizon_s": float(verify_horizon),
                   "dt_control_s": float(dt_control), "engine": _engine(arm, engine),
                   "torque_limit": [float(x) for x in lim]})


def _pct(ratio: float) -> str:
    """A torque ratio as a sane percentage: '-' when unknown, '>999%' beyond 10x."""
    if not np.isfinite(ratio):
        return "-"
    return ">999%" if ratio > 9.99 else f"{100 * ratio:.0f}%"


def check_torque_limit(arm, torque_limit):
    """The motors' limits (r,) N m: the file's (``None``) or ``torque_limit``, one number or
    one per motor, each > 0 (inf for none); ConfigError otherwise."""
    r = arm.actuation.r
    if torque_limit is None:
        return arm.actuation.torque_limit_array
    try:
        lim = np.asarray(torque_limit, float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"torque limit {torque_limit!r} is not a number; give one number "
                          f"(N m) or one per motor ({r})") from None
    if lim.size == 1:
        lim = np.full(r, float(lim[0]))
    if lim.size != r or not np.all(lim > 0) or np.isnan(lim).any():
        motors = [arm.joint_names[i] for i in arm.actuation.active]
        raise ConfigError(f"torque limit {list(np.atleast_1d(torque_limit))} must be one "
                          f"positive number (N m) or one per motor ({r}: {motors})")
    return lim


def _engine(arm, engine: str) -> str:
    """``"mujoco"`` or ``"builtin"``: ``"auto"`` is MuJoCo where the arm has it."""
    if engine not in ("auto", "mujoco", "builtin"):
        raise ConfigError(f"engine must be 'auto', 'mujoco' or 'builtin', got {engine!r}")
    if engine != "auto":
        return engine
    if not (hasattr(arm, "to_mujoco") or hasattr(arm, "equality_locks")):
        return "builtin"
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return "builtin"
    return "mujoco"


def verify_set(arm, names, postures, *, tool: str, horizon: float = VERIFY_HORIZON,
               dt_control: float = 1e-3, substeps: int = 2, engine: str = "auto",
               torque_limit=None) -> Verification:
    """The closed-loop verification of the controlled set ``names`` (module doc): at each
    posture q (n,) rad of ``postures``, from rest, the coupling controller holding
    y = y(q) (a Step to it) for ``horizon`` s at ``dt_control`` s on ``engine`` with the
    limits ``torque_limit`` (default the file's) and the joints' stops; the worst run (a
    failed one first, else the lowest score) over the postures, as a :class:`Verification`.
    ``tool`` is the frame whose swing is reported."""
    from passivearm.control import CouplingController, Step
    from passivearm.sim.simulate import simulate
    from passivearm.sim.status import free_motion_growth
    from passivearm.sim.timing import control_steps

    eng = _engine(arm, engine)
    lim = check_torque_limit(arm, torque_limit)
    varm = arm.with_actuation(torque_limit=lim)
    control_steps(horizon, dt_control, name="verification horizon")
    tool_xyz = varm.coordinates([f"{tool}.{c}" for c in "xyz"])
    L = np.asarray(getattr(arm, "joint_limits", np.tile([-np.inf, np.inf], (arm.n, 1))),
                   float)
    pj = arm.actuation.passive[0]
    worst = None
    for q in postures:
        q = np.asarray(q, float)
        cs = _coords(varm, names, q)
        cs = cs if not isinstance(cs, list) else varm.coordinates(cs)
        y0 = cs.value(q)
        ctrl = CouplingController(varm, cs, reference=Step(y0))
        try:
            if eng == "mujoco":
                from passivearm.sim.mujoco_engine import simulate_mujoco

                res = simulate_mujoco(varm, ctrl, q0=q, duration=horizon,
                                      dt_control=dt_control, substeps=substeps)
            else:
                res = simulate(varm, ctrl, q0=q, duration=horizon, dt_control=dt_control,
                               substeps=substeps)
        except PassiveArmError as e:
            res = e.result
            if res is None:
                raise
        st = res.status
        assert st is not None  # simulate sets every run's status
        peak = np.max(np.abs(res.tau), axis=0) if res.tau.size else np.zeros(varm.actuation.r)
        finite = np.isfinite(lim)
        ratio = float(np.max(peak[finite] / lim[finite])) if finite.any() else 0.0
        with np.errstate(invalid="ignore"):
            gap = np.minimum(res.q - L[:, 0], L[:, 1] - res.q)
        margin = float(np.min(gap)) if res.q.size else np.inf
        rate = free_motion_growth(res.t, res.qd[:, pj])[2]
        rate = 0.0 if not np.isfinite(rate) else float(rate)
        # the tool's origin every 10 ms and at the end (on the arm's own frames)
        ks = np.unique(np.r_[np.arange(0, res.t.size, max(1, int(round(0.01 / dt_control)))),
                             res.t.size - 1]) if res.t.size else np.zeros(0, int)
        P = np.array([tool_xyz.value(res.q[k]) for k in ks])
        swing = float(np.max(np.linalg.norm(P - P[0], axis=1))) if P.size else 0.0
        exc = float(np.max(np.abs(res.q[:, pj] - res.q[0, pj]))) if res.q.size else 0.0
        score = (np.log10(max(1.0 - ratio, 1e-3))
                 + np.log10(max(min(max(margin, 0.0) / RANGE_REF, 1.0), 1e-3))
                 - max(rate, 0.0) * horizon / np.log(10.0))
        v = Verification(eng, float(horizon), float(dt_control), st.status, bool(st.achieved),
                         st.message, tuple(float(x) for x in peak), ratio,
                         bool(finite.any()), margin, rate, exc, swing, float(score))
        if worst is None or (worst.achieved and not v.achieved) or (
                worst.achieved == v.achieved and v.score < worst.score):
            worst = v
    if worst is None:
        raise ConfigError("verification needs at least one posture")
    return worst


def _verify(arm, out, postures, *, ee, verify, horizon, dt_control, substeps, engine,
            torque_limit):
    """Verify the best ``verify`` pose sets, sets and task sets (module doc) and reorder
    ``out`` by the groups and the run score."""
    task = {f"{ee}.{c}" for c in "xyz"}
    out = [Candidate(**{**c.__dict__, "task": task <= set(c.controlled)}) for c in out]
    ok = [i for i, c in enumerate(out) if c.tier < 2]
    pick = ([i for i in ok if out[i].kind == "pose"][:verify] + ok[:verify]
            + [i for i in ok if out[i].task][:verify])
    seen = []
    for i in pick:
        if i in seen:
            continue
        seen.append(i)
        v = verify_set(arm, out[i].controlled, postures, tool=ee, horizon=horizon,
                       dt_control=dt_control, substeps=substeps, engine=engine,
                       torque_limit=torque_limit)
        out[i] = Candidate(**{**out[i].__dict__, "verified": v})

    def key(ic):
        i, c = ic
        v = c.verified
        if v is None:
            return (4, i)
        if not v.achieved:
            return (3, i)
        return (0 if c.kind == "pose" else 1 if c.task else 2, -round(v.score, 6), i)

    return [c for _, c in sorted(enumerate(out), key=key)]


def _zero_dynamics_at(arm, names, postures, horizon) -> list[ZeroDynamics] | None:
    """The zero dynamics of the set ``names`` at each posture; None if one has none (a
    singular or dependent set there)."""
    runs = []
    for q in postures:
        try:
            runs.append(zero_dynamics(arm, _coords(arm, names, q), q, horizon=horizon))
        except PassiveArmError:
            return None
    return runs


def _dedupe(arm, out, q0):
    """Drop sets equivalent to a better-ranked one: the same row space of J_y at q0 (they
    fix the same manifold, so the same zero dynamics); the kept set names how many."""
    kept: list = []
    rows: list[np.ndarray | None] = []
    merged: list[int] = []
    for c in out:
        J = None if c.zd is None else arm.coordinates(list(c.controlled)).jacobian(q0)
        dup = None
        if J is not None:
            for i, R in enumerate(rows):
                if R is not None and np.linalg.matrix_rank(np.vstack([R, J]),
                                                           tol=1e-8) == len(J):
                    dup = i
                    break
        if dup is None:
            kept.append(c)
            rows.append(J)
            merged.append(0)
        else:
            merged[dup] += 1
            if c.kind == "joints":  # name the class by its plainest member
                kept[dup] = Candidate(**{**c.__dict__, "tier": kept[dup].tier,
                                         "score": kept[dup].score})
    return [c if not m else Candidate(**{**c.__dict__, "reason": c.reason + (
        f"; {m} equivalent set(s) fix the same manifold")}) for c, m in zip(kept, merged,
                                                                          strict=True)]


def _reason(zd, mumin, ratio, ok, mu_min, swung) -> str:
    if zd is None:
        return (f"singular or dependent (|mu| {mumin:.2g} < {mu_min:g})" if mumin < mu_min
                else "the zero dynamics could not be evaluated (dependent coordinates)")
    parts = [zd.describe().split(": ", 1)[1].split(";")[0]]
    if not swung:
        parts.append("not run (outside the shortlist)")
    elif not ok:
        parts.append("the ideal closed loop left the workspace or met a singularity")
    elif not np.isfinite(zd.torque_limit).any():
        parts.append(f"needs {np.max(np.abs(zd.hold_torque), initial=0.0):.3g} N m to hold; "
                     "no limit in the file; give --torque-limit")
    elif ratio > 1.0:
        parts.append(f"needs {_pct(ratio)} of a motor's limit")
    else:
        parts.append(f"needs {100 * ratio:.0f} % of the limit")
    parts.append(f"min |mu| {mumin:.3g}")
    return "; ".join(parts)


def _why_verified(out, ee, horizon, postures) -> str:
    """What the verification runs showed, in plain words (module doc)."""
    ran = [c for c in out if c.verified is not None]
    where = "at this posture" if postures == 1 else f"over the {postures} postures"
    if not ran:
        return (f"nothing holds {where}: no set is feasible enough to verify (singular, "
                "divergent swing or beyond the torque limits)")
    v0 = ran[0].verified
    eng = f"{horizon:g} s on {v0.engine} at {1e3 * v0.dt_control:g} ms"
    held = [c for c in ran if c.verified.achieved]
    if not held:
        fails = "; ".join(f"{', '.join(c.controlled)}: {c.verified.message}"
                          for c in ran[:3])
        return (f"nothing holds {where}: every verified set failed its {eng} run ({fails})")
    b = out[0]
    bv = b.verified
    txt = (f"{', '.join(b.controlled)} held for {eng} ({bv.torque_text()}, range margin "
           f"{bv.range_margin:.3g}, failed joint swung {bv.excursion:.3g} rad")
    rot = [nm.rpartition(".")[2] for nm in b.controlled if nm.rpartition(".")[2] in _ROT]
    if b.kind == "pose":
        return (f"chose the tool's position and orientation ({', '.join(rot)}): " + txt
                + f", tool still within {1e3 * bv.tool_swing:.3g} mm)")
    poses = [c for c in ran if c.kind == "pose"]
    no_pose = ("no position + orientation set was feasible enough to verify" if not poses
               else "no position + orientation set held: " + "; ".join(
                   f"{', '.join(c.controlled)}: {c.verified.message}" for c in poses[:2]))
    if b.task:
        return (f"chose the tool's position with joint angles ({no_pose}): " + txt
                + f", tool still within {1e3 * bv.tool_swing:.3g} mm)")
    tasks = [c for c in ran if c.task]
    why_not = ("no task set was feasible enough to verify" if not tasks else
               "the task sets failed: " + "; ".join(c.verified.message for c in tasks[:2]))
    return (f"only non-task sets hold (no set holding {ee}'s position does: {why_not}; "
            f"{no_pose}); " + txt + f"): the tool then swings up to {100 * bv.tool_swing:.3g} cm")


def _why(out, mu_min) -> str:
    if not out:
        return "no candidate sets"
    b = out[0]
    if b.tier == 2:
        return ("no candidate is feasible at this posture: every set is singular, needs more "
                "torque than the file's limits, or leaves the workspace; try another posture "
                "or a region (--region) and read the reasons")
    others = out[1:]
    div = sum(1 for c in out if c.zd is not None and c.zd.kind == "divergent")
    sing = sum(1 for c in out if c.min_measure < mu_min)
    nxt = next((c for c in others if c.tier <= b.tier), None)
    txt = (f"{', '.join(b.controlled)} wins: its zero dynamics are {b.zd.kind}"
           + (f" ({', '.join(f'{f:.3g}' for f in b.zd.frequencies)} Hz)"
              if b.zd.kind == "oscillatory" else "")
           + f", min |mu| {b.min_measure:.3g}, "
           + (f"{100 * b.torque_ratio:.0f} % of the torque limit over the swing"
              if np.isfinite(b.zd.torque_limit).any()
              else "no torque limit in the file (give --torque-limit)"))
    if nxt is not None:
        txt += (f"; the runner-up ({', '.join(nxt.controlled)}) scores {nxt.score:.2f} against "
                f"{b.score:.2f} (|mu| {nxt.min_measure:.3g})")
    txt += (f"; of {len(out)} sets, {sing} are singular or near it (|mu| < {mu_min:g}) and "
            f"{div} have divergent zero dynamics")
    return txt


__all__ = ["MU_MIN", "NEAR_AXIS", "RANGE_REF", "RPY_NEAR_DEG", "VERIFY_HORIZON", "VERIFY_TOP",
           "Advice", "Candidate", "Verification", "advise", "axis_frames", "candidate_sets",
           "check_torque_limit", "end_effector_frame", "verify_set"]
