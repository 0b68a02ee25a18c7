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

Candidates (docs/failed-motor.md): for each frame F among the end effector (``frame``) and
the frames on or near the failed joint's axis (origin within ``near`` m of the axis, moved
by the failed joint), k = 3, 2, 1 of F.x, F.y, F.z plus r - k joint angles of the other
motors (every choice); and the joint angles of all motors (the arm held in joint space, the
failed joint swinging as it will). A point on the failed axis is moved only by the joints
before it, so it is worth controlling when those can move it (e.g. joints 1-3 of a 7-joint
arm whose elbow failed).

Ranking: tier 0 = feasible (min |mu| >= ``mu_min``, torque within the limits, the swing run
finite) with non-divergent zero dynamics; tier 1 = feasible but divergent; tier 2 =
infeasible. Within a tier, by the score

    score = log10(min |mu|) + log10(max(1 - torque_ratio, 1e-3)) - growth_rate * horizon

(larger is better: far from the singularity, with torque to spare, not growing).
"""

from __future__ import annotations

import csv
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from passivearm.analysis.zero_dynamics import ZeroDynamics, zero_dynamics
from passivearm.control.law import singularity_measure
from passivearm.errors import ConfigError, PassiveArmError
from passivearm.sim.result import _jsonable, atomic_write
from passivearm.sim.saving import SavesFields

#: |mu| below which a set is infeasible (10 x the law's default threshold)
MU_MIN = 1e-2
#: frames whose origin is within this distance (m) of the failed joint's axis are candidates
NEAR_AXIS = 0.15


def percent(ratio: float, sep: str = "") -> str:
    """A torque ratio (|tau| / limit) as a percentage; beyond 10 (1000 %) only ">1000 %": the
    run that gave it left the region where the number means anything."""
    if not ratio <= 10.0:
        return f">1000{sep}%" if ratio > 10.0 else "-"
    return f"{100 * ratio:.0f}{sep}%"


@dataclass(frozen=True)
class Candidate:
    """One ranked controlled set.

    Attributes
    ----------
    controlled : r names.  kind : ``"frame"`` or ``"joints"``.  frame : the frame (or None).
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
                "reason": self.reason}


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

    def table(self, top: int = 10) -> str:
        """The ranking as text lines."""
        lines = [f"{'#':>2} {'tier':>4} {'score':>7} {'|mu|min':>8} {'zero dyn.':>11} "
                 f"{'growth':>7} {'torque':>7}  controlled"]
        for i, c in enumerate(self.candidates[:top]):
            kind = c.zd.kind if c.zd is not None else "-"
            lines.append(f"{i + 1:>2} {c.tier:>4} {c.score:>7.2f} {c.min_measure:>8.3g} "
                         f"{kind:>11} {c.growth_rate:>7.3g} {percent(c.torque_ratio):>7}  "
                         f"{', '.join(c.controlled)}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return {"passive": list(self.passive), "q0": self.q0.tolist(),
                "postures": self.postures, "settings": self.settings, "why": self.why,
                "candidates": [c.as_dict() for c in self.candidates]}

    _SAVE_TYPES = (Candidate, ZeroDynamics)  # to_npz / from_npz (sim.saving.SavesFields)

    def to_json(self, path) -> None:
        atomic_write(path, lambda f: json.dump(_jsonable(self.as_dict()), f, indent=1))

    def to_csv(self, path) -> Path:
        """Write the ranking (atomically), one row per candidate, best first: rank, tier,
        score, controlled, kind, frame, axis_distance [m], measure [1], min_measure [1],
        zero_dynamics, growth_rate [1/s], torque_ratio [1], reason; returns the path."""
        def write(f):
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["rank", "tier", "score", "controlled", "kind", "frame",
                        "axis_distance [m]", "measure [1]", "min_measure [1]",
                        "zero_dynamics", "growth_rate [1/s]", "torque_ratio [1]", "reason"])
            for i, c in enumerate(self.candidates):
                w.writerow([i + 1, c.tier, repr(float(c.score)), " ".join(c.controlled),
                            c.kind, c.frame or "", repr(float(c.axis_distance)),
                            repr(float(c.measure)), repr(float(c.min_measure)),
                            c.zd.kind if c.zd is not None else "", repr(float(c.growth_rate)),
                            repr(float(c.torque_ratio)), c.reason])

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
    for f, d in frames:
        axes = [f"{f}.{c}" for c in "xyz"]
        for k in range(min(3, r), 0, -1):
            for sub in itertools.combinations(axes, k):
                for js in itertools.combinations(extra, r - k):
                    out.append((tuple(sub) + js, "frame", f, d))
    out.append((tuple(act), "joints", None, np.nan))
    return out


def _measure(arm, names, q):
    cs = arm.coordinates(list(names))
    M = arm.mass_matrix(q)
    J = cs.jacobian(q)
    if np.linalg.matrix_rank(J, tol=1e-9) < J.shape[0]:
        return 0.0
    return float(singularity_measure(M, J, passive=arm.actuation.passive))


def advise(arm, *, q0, frame: str | None = None, region: float = 0.0, samples: int = 0,
           seed: int = 0, near: float = NEAR_AXIS, mu_min: float = MU_MIN,
           horizon: float = 1.0, shortlist: int = 8, max_axis_frames: int = 4,
           include_passive_angle: bool = False) -> Advice:
    """Rank candidate controlled sets for ``arm`` (one passive joint) at ``q0`` (module doc).

    Parameters
    ----------
    arm : a loaded arm with one passive joint (its torque limits are the file's by default).
    q0 : (n,) the posture the task holds, rad.
    frame : the end-effector frame (default :func:`end_effector_frame`).
    region, samples : also evaluate ``samples`` postures q0 + U(-region, region) (rad); a
        set's figures are then its worst over all postures.
    near : frames within this distance of the failed joint's axis are candidates, m.
    mu_min : |mu| below which a set is infeasible.
    horizon : the swing run of the zero-dynamics analysis, s.
    shortlist : how many sets (best by mu and linearised zero dynamics) get the swing run.

    Returns
    -------
    Advice, candidates best first; ``advice.why`` explains the winner.
    """
    q0 = np.asarray(q0, float)
    q0, _ = arm.check_state(q0)
    rng = np.random.default_rng(seed)
    postures = [q0] + [q0 + rng.uniform(-region, region, arm.n) for _ in range(int(samples))]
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
                zd = zero_dynamics(arm, names, q0, horizon=0.0)
            except PassiveArmError:
                zd = None
        lin.append((names, kind, fr, dist, mu0, mumin, zd))
    order = sorted(range(len(lin)), key=lambda i: (
        lin[i][6] is None, lin[i][6] is not None and lin[i][6].kind == "divergent",
        -(lin[i][5])))
    calm = [i for i in order if lin[i][6] is not None and lin[i][6].kind != "divergent"]
    div = [i for i in order if lin[i][6] is not None and lin[i][6].kind == "divergent"]
    # the best non-divergent sets, the best few divergent ones, and the joint-space set
    ee = frame or end_effector_frame(arm)
    holds_ee = [i for i in calm if {f"{ee}.x", f"{ee}.y", f"{ee}.z"} <= set(lin[i][0])]
    # the best non-divergent sets, the best ones holding the end effector's position, the
    # best few divergent ones, and the joint-space set
    picked = (set(calm[:shortlist]) | set(holds_ee[:max(3, shortlist // 2)])
              | set(div[:max(2, shortlist // 3)]) | {len(lin) - 1})
    out = []
    for i, (names, kind, fr, dist, mu0, mumin, zd) in enumerate(lin):
        growth, ratio, ok = (zd.growth_rate if zd else np.inf), np.inf, False
        if zd is not None and i in picked:
            runs = []
            for q in postures:
                try:
                    runs.append(zero_dynamics(arm, names, q, horizon=horizon))
                except PassiveArmError:
                    runs.append(None)
            if all(z is not None for z in runs):
                zd = runs[0]
                growth = max(z.growth_rate for z in runs)
                ratio = max(z.torque_ratio for z in runs)
                mumin = min(mumin, min(z.min_measure for z in runs))
                ok = all(z.swing_ok for z in runs)
        feasible = zd is not None and ok and mumin >= mu_min and ratio <= 1.0
        if feasible:
            tier = 0 if zd.kind != "divergent" else 1
        else:
            tier = 2
        score = (np.log10(max(mumin, 1e-300)) + np.log10(max(1.0 - ratio, 1e-3))
                 - max(growth, 0.0) * horizon) if np.isfinite(ratio) else -np.inf
        out.append(Candidate(tuple(names), kind, fr, float(dist), float(mu0), float(mumin),
                             zd, float(growth), float(ratio), tier, float(score),
                             _reason(zd, mumin, ratio, ok, mu_min, i in picked)))
    idx = {c.controlled: i for i, c in enumerate(out)}
    out.sort(key=lambda c: (c.tier, -round(c.score, 6), idx[c.controlled]))
    out = _dedupe(arm, out, q0)
    return Advice(tuple(out), _why(out, mu_min), q0, len(postures),
                  tuple(arm.joint_names[i] for i in arm.actuation.passive),
                  {"frame": frame, "region_rad": region, "samples": samples, "near_m": near,
                   "mu_min": mu_min, "horizon_s": horizon, "shortlist": shortlist})


def _dedupe(arm, out, q0):
    """Drop sets equivalent to a better-ranked one: the same row space of J_y at q0 (they
    fix the same manifold, so the same zero dynamics); the kept set names how many."""
    kept, rows, merged = [], [], []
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
    elif ratio > 1.0:
        parts.append(f"needs {percent(ratio, ' ')} of a motor's limit")
    else:
        parts.append(f"needs {100 * ratio:.0f} % of the limit")
    parts.append(f"min |mu| {mumin:.3g}")
    return "; ".join(parts)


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
           + f", min |mu| {b.min_measure:.3g}, {100 * b.torque_ratio:.0f} % of the torque "
             f"limit over the swing")
    if nxt is not None:
        txt += (f"; the runner-up ({', '.join(nxt.controlled)}) scores {nxt.score:.2f} against "
                f"{b.score:.2f} (|mu| {nxt.min_measure:.3g}, {100 * nxt.torque_ratio:.0f} %)")
    txt += (f"; of {len(out)} sets, {sing} are singular or near it (|mu| < {mu_min:g}) and "
            f"{div} have divergent zero dynamics")
    return txt


__all__ = ["MU_MIN", "NEAR_AXIS", "Advice", "Candidate", "advise", "axis_frames",
           "candidate_sets", "end_effector_frame"]
