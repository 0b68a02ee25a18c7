"""The motion layer's experiments for ``passivearm reproduce`` (registered on import; listed
in :data:`passivearm.experiments.EXPERIMENT_MODULES`; this module was
``passivearm.motion.experiments``).

* ``ptp_brake`` -- brake point-to-point motions of the paper's arm (stick diagrams);
* ``switching`` -- y tracking that fails with y fixed and succeeds with y/x switching.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from passivearm.experiments.registry import ExperimentResult, register_experiment
from passivearm.model.planar import paper_arm
from passivearm.motion.examples import PTP_CASES, ptp_example
from passivearm.motion.run import stick_frames
from passivearm.motion.switching import switching_example


@register_experiment("ptp_brake", order=60)
def ptp_brake(*, quick: bool = False, torque_limit: float = 30.0) -> ExperimentResult:
    """Point-to-point with the brake (docs/method.md section 7) from the paper's posture."""
    runs = ptp_example(quick=quick, torque_limit=torque_limit)
    arm = paper_arm(torque_limit=torque_limit)
    res = ExperimentResult(
        name="ptp_brake",
        caption=("Point-to-point motion with the brake (Arai & Tachi, IEEE TRA 1991): the "
                 "tip goes from rest to the goal and stops, by brake-released coupling "
                 "phases (psi driven through the coupling) and brake-locked phases (phi by "
                 "computed torque); crossing cos(psi) = -2/3, where y = psi is dynamically "
                 "singular, psi is launched and coasts with the motor held, and the brake "
                 "catches it."),
        kind="stick",
        params={"torque_limit_Nm": torque_limit, "cases": [
            {"name": n, "start": s, "branch": b, "goal": g} for n, s, b, g in PTP_CASES
            if n in runs]})
    res.data["sticks"] = {}
    for name, run in runs.items():
        # the report's stick figure draws y(t) against a reference column: use the goal's y
        sim = run.result
        res.runs[name] = replace(sim, controlled=("y",),
                                 ref=np.full((len(sim.t), 1), float(run.plan.goal[1])))
        m = run.metrics
        res.metrics[name] = {"final_error": m["tip_error"], "time_to_goal": m["time_to_goal"],
                             "peak_torque": m["peak_torque"],
                             "brake_cycles": float(m["brake_cycles"]),
                             "phases": " > ".join(p.kind for p in run.executed)}
        res.data["sticks"][name] = stick_frames(arm, run.result, count=20)
        res.data[f"schedule_{name}"] = [p.as_dict() for p in run.executed]
    res.notes.append("The dashed line under each stick diagram is the goal's y.")
    res.notes.append("Success means the tip within 0.1 mm of the goal with every joint "
                     "slower than 1e-3 rad/s and the commanded torque within the limit.")
    return res


@register_experiment("switching", order=61)
def switching(*, quick: bool = False) -> ExperimentResult:
    """y tracking through y's dynamic singularity, fixed choice vs switching (section 5)."""
    ex = switching_example(duration=4.0)
    res = ExperimentResult(
        name="switching",
        caption=("Switching the controlled component (docs/method.md section 5): y follows a "
                 "constant-velocity reference from rest at (0.3, 0.2) m (psi < 0); with y "
                 "fixed the law meets y's dynamic singularity and stops; the supervisor "
                 "controls x there (hysteresis 0.08/0.2 on |mu|) and rejoins the y "
                 "reference past it."),
        kind="timeseries", params={"start": ex["start"], "branch": ex["branch"],
                                   "velocity": ex["velocity"]})
    sw = ex["switching"]
    # the switching run's reference column: the task reference y_d(t) (x is controlled, on a
    # blend, inside the shaded intervals)
    y_d = np.array([ex["reference"](t)[0][0] for t in sw.t])[:, None]
    res.runs = {"fixed_y": ex["fixed"], "switching": replace(sw, controlled=("y",), ref=y_d)}
    switches = [(float(t), tuple(c)) for t, c in ex["switches"]]
    res.data["animate_run"] = "switching"
    res.data["events"] = [(t, f"{c[0]} controlled") for t, c in switches if t > 0]
    ends = [t for t, _ in switches[1:]] + [float(sw.t[-1])]
    res.data["intervals"] = [(t, t1, f"{c[0]} controlled") for (t, c), t1 in
                             zip(switches, ends, strict=True) if c != ("y",)]
    res.metrics = {"fixed_y": {"stopped_at": float(ex["fixed"].t[-1])},
                   "switching": {"final_error": ex["tracking_error"],
                                 "peak_torque": ex["peak_torque"],
                                 "min_abs_measure": float(np.abs(
                                     ex["switching"].measure).min())}}
    res.notes.append("switches: " + ", ".join(f"{t:.3f} s -> {c[0]}"
                                               for t, c in ex["switches"]))
    return res
