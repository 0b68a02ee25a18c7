"""Example motions for the reproduce report and the docs (numbers only, no plotting).

:func:`ptp_example` moves the paper's arm from rest at the paper's posture (0.4, 0) m to
goals that need (a) a plain coupling phase, (b) a launch across the singular band
cos(psi) = -2/3 (psi folding, the tip moving inside r = 0.245 m), and (c) a start on the
singular set itself; :func:`passivearm.motion.switching.switching_example` is the
switching supervisor's example.
"""

from __future__ import annotations

import json
from pathlib import Path

from passivearm.model.planar import paper_arm
from passivearm.motion.run import goto
from passivearm.sim.result import atomic_write, json_data

#: (name, start tip (m), branch, goal (m)) of the example runs
PTP_CASES = (
    ("couple", (0.4, 0.0), +1, (0.3, 0.3)),
    ("cross_band", (0.4, 0.0), +1, (0.1, 0.05)),
    ("start_on_band", (0.2449, 0.0), +1, (0.2, 0.3)),
)


def ptp_example(out_dir=None, *, quick: bool = False, torque_limit: float = 30.0) -> dict:
    """Run the example point-to-point motions of :data:`PTP_CASES` on the paper's arm.

    Parameters
    ----------
    out_dir : if given, each run is written there as ``ptp_<name>.csv`` / ``.npz`` and the
        schedules and metrics as ``ptp_summary.json``.
    quick : only the first two cases.
    torque_limit : motor limit, N m.

    Returns
    -------
    dict name -> :class:`~passivearm.motion.run.PTPRun`
    """
    arm = paper_arm(torque_limit=torque_limit)
    runs = {}
    for name, start, branch, goal in PTP_CASES[:2] if quick else PTP_CASES:
        q0 = arm.inverse_kinematics(*start, branch=branch)
        runs[name] = goto(arm, goal, q0=q0)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for name, run in runs.items():
            run.result.to_csv(out / f"ptp_{name}.csv")
            run.result.to_npz(out / f"ptp_{name}.npz")
        atomic_write(out / "ptp_summary.json", lambda f: json.dump(
            json_data({k: r.summary() for k, r in runs.items()}), f, indent=1))
    return runs
