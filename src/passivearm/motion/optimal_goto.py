"""Minimum-time brake point-to-point on a planar arm: the heuristic planner's run as the warm
start of :func:`passivearm.optimal.modes.optimise_modes`, the best of its local optima, and
the plan as a :class:`~passivearm.motion.ptp.PTPPlan` (phases and nominal times) for
:func:`passivearm.motion.run.goto` (``planner="optimal"``).

The starts tried (brake of the passive joint locked L, released R): L-R-L and R-L from the
heuristic run's states and durations (and the heuristic's own sequence when it differs, a
re-plan's second cycle included), and L-R-L from a straight line in joint space to each
of the goal's two postures (elbow up and down, the passive angle the nearest turn); phase
durations may shrink to zero, so L-R-L also covers R-L and R ending at rest. The shortest
converged optimum wins: a local optimum, an upper bound on the minimum time.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from passivearm.errors import ConfigError, OptimisationError
from passivearm.motion.ptp.plan import Phase, PTPPlan, Segment
from passivearm.optimal.modes import (
    ModeOptions,
    ModeTrajectory,
    line_warm,
    optimise_modes,
    warm_from_run,
)


def optimal_plan(arm, q0, goal, heuristic_result, *,
                 options: ModeOptions | None = None) -> tuple[ModeTrajectory, PTPPlan]:
    """(trajectory, plan) of the shortest optimum found from the heuristic run (module doc).
    :class:`OptimisationError` when no start converges."""
    if arm.n != 2 or len(arm.actuation.brakes) != 1:
        raise ConfigError("planner='optimal' is for 2-link arms with one braked passive joint "
                          "(the paper's arm); use the heuristic planner")
    opt = options or ModeOptions()
    j = arm.actuation.brakes[0]
    L = (arm.joint_names[j],)
    warm = warm_from_run(heuristic_result)
    q0 = np.asarray(q0, float)
    starts = [(warm, (L, (), L)), (warm, ((), L))]
    if warm.modes not in ((L, (), L), ((), L)) and len(warm.modes) <= 6:
        starts.append((warm, warm.modes))  # the heuristic's own sequence (re-plans included)
    for branch in (1, -1):
        qg = arm.inverse_kinematics(float(goal[0]), float(goal[1]), branch=branch)
        qg = q0 + (qg - q0 + math.pi) % (2 * math.pi) - math.pi
        starts.append((line_warm(arm, q0, qg, (L, (), L)), (L, (), L)))
    best, errors = None, []
    short = replace(opt, max_iter=min(opt.max_iter, 200))  # the lines: a cheaper try
    for i, (w, modes) in enumerate(starts):
        try:
            tr = optimise_modes(arm, q0, tip=goal, warm=w, modes=modes,
                                options=opt if i < len(starts) - 2 else short)
        except OptimisationError as e:
            errors.append(str(e))
            continue
        if best is None or tr.duration < best.duration:
            best = tr
    if best is None:
        raise OptimisationError(errors[-1])
    return best, as_plan(arm, best, q0, goal)


def as_plan(arm, tr: ModeTrajectory, q0, goal) -> PTPPlan:
    """The :class:`PTPPlan` of an optimised trajectory: one segment per phase of positive
    duration (``couple`` where the brake is released, ``lock`` where it holds)."""
    segs, sched = [], []
    starts = tr.starts
    for k, mode in enumerate(tr.modes):
        if tr.durations[k] <= 0:
            continue
        released = [i for i in arm.actuation.brakes if arm.joint_names[i] not in mode]
        kind = "couple" if released else "lock"
        j = released[0] if released else -1
        target = float(tr.x[k][-1][j]) if released else math.nan
        segs.append(Segment(kind, j, target, nominal=float(tr.durations[k])))
        ctrl = ((arm.joint_names[j],) if released else
                tuple(arm.joint_names[i] for i in arm.actuation.active))
        sched.append(Phase(float(starts[k]), float(starts[k + 1]), tuple(mode), ctrl,
                           ("optimised", target, float(tr.durations[k])), kind))
    return PTPPlan(np.asarray(goal, float), np.asarray(q0, float).copy(),
                   np.asarray(tr.x[-1][-1][:arm.n], float), tuple(segs), tuple(sched))


#: |psi| of the paper's arm's dynamic singularity (cos psi = -2/3), rad
BAND_PSI = math.acos(-2.0 / 3.0)


def benchmark_pairs(arm, n: int = 12, seed: int = 0) -> list[tuple[np.ndarray, tuple]]:
    """n (q0 (2,) rad, goal (x, y) m) start/goal pairs of a 2-link arm, seeded: starts with
    |psi| in 0.4 .. 2.2 rad (outside the singular band), goals alternately with |psi| in
    0.4 .. 2.2 rad and in 2.4 .. 2.9 rad (beyond the band, a fold across it), random signs and
    bearings."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        s0, sg = rng.choice([-1.0, 1.0], 2)
        q0 = np.array([rng.uniform(-math.pi, math.pi), s0 * rng.uniform(0.4, 2.2)])
        far = i % 2 == 1
        psi = sg * (rng.uniform(2.4, 2.9) if far else rng.uniform(0.4, 2.2))
        qg = np.array([rng.uniform(-math.pi, math.pi), psi])
        out.append((q0, tuple(float(v) for v in arm.tip(qg))))
    return out
