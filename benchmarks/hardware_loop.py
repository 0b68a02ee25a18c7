"""The hardware loop at 500 Hz on python-can's virtual bus against the digital twin (issue
29): period p50 / p99 / max, jitter p99 (|period - 2 ms|), overruns and missed answers of
:func:`passivearm.hardware.run_hardware` stepping the paper arm's y by 2 cm, beside the bare
controller step it calls each period (``CouplingController.compute``, the loop's call, and
``controller.fast().step``). The twin serves in a thread of the same process, so the figures
include its work and the GIL it shares with the loop; the machine's load average is
recorded with them (a loaded 2-core machine cannot hold a 2 ms period). The run is made
twice: at normal priority, and with the loop's and the twin's threads under SCHED_FIFO
priority 10 (where the OS permits it), which keeps other work on the machine from delaying
them: the figure of a machine that runs nothing else, approximated."""

from __future__ import annotations

import os

import numpy as np

from benchmarks.timing import per_call

PERIOD = 2e-3


def hardware_run(duration: float, channel: str = "bench-hw", *, fifo: int = 0) -> dict:
    """One realtime run on the twin: the loop's timing figures (s) and counts; ``fifo`` > 0:
    under SCHED_FIFO at that priority (the twin's thread, started in the run, inherits it),
    restored afterwards; ``{"fifo": "not permitted"}`` where the OS refuses."""
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.hardware import DigitalTwin, HardwareConfig, run_hardware

    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.02]))
    cfg = HardwareConfig.from_specs(channel, motors=["phi=1:AK70-10"],
                                    encoders=["psi=2:AK70-10"], interface="virtual",
                                    period=PERIOD, timeout=0.1)
    load0 = os.getloadavg()
    if fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo))
        except (PermissionError, AttributeError, OSError):
            return {"fifo": "not permitted"}
    try:
        with DigitalTwin(arm, {"phi": (1, "AK70-10"), "psi": (2, "AK70-10")},
                         channel=channel, q0=q0, dt=PERIOD):
            res = run_hardware(ctrl, cfg, duration=duration)
    finally:
        if fifo:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    out = dict(res.meta["timing"], fifo=fifo)
    out.update(missed=sum(res.meta["missed"].values()), status=res.status.status,
               y_final_error_m=float(abs(res.coord("y")[-1] - 0.02)),
               loadavg_before=load0, loadavg_after=os.getloadavg())
    return out


def bench_hardware(tab, quick: bool, res: dict):
    from passivearm import CouplingController, Step, paper_arm

    print("hardware loop: 500 Hz on python-can's virtual bus against the digital twin")
    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    qd = np.array([0.3, -0.2])
    ctrl = CouplingController(arm, ["y"], reference=Step([0.02]))
    fast = ctrl.fast()
    m = ctrl.reset()
    reps = 2000 if quick else 20000
    step = {"CouplingController.compute": per_call(lambda: ctrl.compute(0.01, q, qd, m),
                                                   reps=reps),
            "controller.fast().step": per_call(lambda: fast.step(0.01, q, qd), reps=reps)}
    run = hardware_run(3.0 if quick else 10.0)
    rt = hardware_run(3.0 if quick else 10.0, "bench-hw-rt", fifo=10)
    res["hardware_loop"] = {"bare_step": step, "run": run, "run_fifo": rt}
    for name, v in step.items():
        tab.add("hardware", f"bare {name} p50", v["p50_ns"] / 1e3, "us")
        tab.add("hardware", f"bare {name} p99", v["p99_ns"] / 1e3, "us")
    for label, r in (("", run), (" (SCHED_FIFO 10)", rt)):
        if "period_p50" not in r:
            tab.add("hardware", f"loop{label}", float("nan"), "", note=str(r.get("fifo")))
            continue
        tab.add("hardware", f"loop period p50{label}", r["period_p50"] * 1e3, "ms")
        tab.add("hardware", f"loop period p99{label}", r["period_p99"] * 1e3, "ms")
        tab.add("hardware", f"loop period max{label}", r["period_max"] * 1e3, "ms")
        tab.add("hardware", f"loop jitter p99 <= 0.5 ms{label}", r["jitter_p99"] * 1e3, "ms",
                target="<= 0.5", met=r["jitter_p99"] <= 5e-4,
                note=f"load {r['loadavg_before'][0]:.1f}")
        tab.add("hardware", f"loop overruns == 0{label}", r["overruns"], "", target="0",
                met=r["overruns"] == 0)
        tab.add("hardware", f"missed answers{label}", r["missed"], "")
        tab.add("hardware", f"loop compute p99 (read, period, write){label}",
                r["compute_p99"] * 1e3, "ms")
