"""Run a scenario and write its outputs (:func:`run_scenario`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from passivearm._files import read_json
from passivearm.experiments.metrics import settling_time
from passivearm.experiments.registry import ExperimentResult
from passivearm.outdir import OutputSet
from passivearm.report.output import jsonable, save_figure
from passivearm.scenario.build import Scenario, load_scenario
from passivearm.sim.result import atomic_write


def scenario_metrics(scn: Scenario, res, stop) -> dict:
    """Metrics of a scenario run (SI units): final and steady-state (last 0.2 s) error of each
    controlled coordinate against its reference, settling time (2 %) for a step, peak torque,
    min |singularity measure|, and the singularity stop time (None if none)."""
    if not res.t.size:
        return {"peak_torque": None, "min_abs_measure": None,
                "stopped_at": stop[0] if stop else None, "duration": scn.duration}
    out = {"peak_torque": float(np.max(np.abs(res.tau))) if res.tau.size else 0.0,
           "min_abs_measure": float(np.nanmin(np.abs(res.measure)))
           if np.isfinite(res.measure).any() else None,
           "stopped_at": stop[0] if stop else None, "duration": scn.duration}
    coords = (scn.plant if scn.plant is not None else scn.arm).coordinates(
        list(res.controlled))
    y = np.array([coords.value(q) for q in res.q])
    tail = res.t >= res.t[-1] - 0.2
    for i, c in enumerate(res.controlled):
        e = y[:, i] - res.ref[:, i]
        out[f"{c}.final_error"] = float(abs(e[-1])) if e.size else None
        out[f"{c}.steady_state_error"] = float(np.max(np.abs(e[tail]))) if e.size else None
        if scn.reference_type == "step" and e.size:
            ref = scn.controller.reference
            out[f"{c}.settling_time"] = settling_time(res.t, y[:, i], target=float(
                ref.target[i]), t0=ref.t0)
    return out


def run_scenario(path, out_dir=None, *, progress=None) -> dict:
    """Load, simulate and write a scenario's outputs (module doc).

    Returns dict(scenario, result, stop, metrics, files, out_dir).
    """
    from passivearm.report.figures import figures_for
    scn = load_scenario(path)
    out = Path(out_dir) if out_dir is not None else Path(f"{scn.name}-out")
    with OutputSet(out, previous=_previous_files) as outs:
        res, stop = scn.run()
        metrics = scenario_metrics(scn, res, stop)
        stage = outs.stage
        files = [Path(res.to_csv(stage / f"{scn.name}.csv")),
                 Path(res.to_npz(stage / f"{scn.name}.npz"))]
        er = ExperimentResult(name=scn.name, kind="timeseries", runs={scn.name: res},
                              caption=f"Scenario {scn.name}: {', '.join(res.controlled)} "
                                      f"controlled, reference {scn.reference_type}")
        for fig_name, fig in figures_for(er):
            files += save_figure(fig, stage, fig_name)
        if res.t.size:
            from passivearm.viewer.html import write_viewer

            files.append(Path(write_viewer(res, stage / f"{scn.name}_viewer.html",
                                           title=f"scenario {scn.name}")))
        text = json.dumps(jsonable({"scenario": scn.name, "source": str(path),
                                    "config": scn.config, "metrics": metrics,
                                    "status": (res.status.as_dict() if res.status is not None
                                               else None),
                                    "files": [p.name for p in files] + ["summary.json"]}),
                          indent=2, allow_nan=False)
        atomic_write(stage / "summary.json", lambda f: f.write(text + "\n"))
        files = outs.commit(summary="summary.json")
    return {"scenario": scn, "result": res, "stop": stop, "metrics": metrics,
            "files": files, "out_dir": out}


def _previous_files(out: Path) -> list[str]:
    """Files of an earlier ``simulate`` run in ``out`` (its summary.json's list)."""
    data = read_json(out / "summary.json", "summary")
    return list(data.get("files", [])) + ["summary.json"]

