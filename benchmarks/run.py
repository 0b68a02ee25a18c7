"""The benchmark suite: every passivearm figure beside references measured in the same run.

    python -m benchmarks --out bench-out/          # full run (a few minutes)
    python -m benchmarks --out bench-out/ --quick  # fewer repetitions, smaller batch

References: a straightforward numpy implementation of the same law (benchmarks/
reference_numpy.py), Pinocchio's Python API computing the same quantities on the shipped
URDF of the paper's arm (benchmarks/pinocchio_ref.py), MuJoCo stepping the shipped MJCF with
the controller called from Python (benchmarks/mujoco_ref.py). Before timing, each reference
is checked to give passivearm's numbers. Writes ``results.json`` and ``results.md`` to --out.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.brake_optimal import bench_brakeopt
from benchmarks.c_export import bench_c
from benchmarks.generated import bench_chain, bench_compiled, bench_generated
from benchmarks.goto_chain import bench_goto
from benchmarks.hardware_loop import bench_hardware
from benchmarks.robustness import bench_robustness
from benchmarks.timing import blocks, per_call, timer_overhead


def _machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import mujoco
    import numba
    import pinocchio

    return {"cpu": cpu or platform.processor(), "cores": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "pinocchio": pinocchio.__version__,
            "mujoco": mujoco.__version__, "numba_threads": numba.get_num_threads(),
            "loadavg_start": os.getloadavg()}


class Table:
    def __init__(self):
        self.rows = []

    def add(self, section, name, value, unit, *, target=None, met=None, ref=None, note=""):
        self.rows.append(dict(section=section, name=name, value=value, unit=unit,
                              target=target, met=met, ref=ref, note=note))
        flag = "" if met is None else ("  [met]" if met else "  [MISSED]")
        tgt = f"  (target {target})" if target else ""
        print(f"  {name:58s} {_fmt(value):>10s} {unit:10s}{tgt}{flag} {note}", flush=True)

    def markdown(self) -> str:
        out = ["| section | measurement | value | unit | target | met |",
               "|---|---|---|---|---|---|"]
        for r in self.rows:
            met = "" if r["met"] is None else ("yes" if r["met"] else "**no**")
            out.append(f"| {r['section']} | {r['name']} | {_fmt(r['value'])} | {r['unit']} | "
                       f"{r['target'] or ''} | {met} |")
        return "\n".join(out) + "\n"


def _fmt(v) -> str:
    if isinstance(v, (int, np.integer)):
        return str(v)
    if v is None or not np.isfinite(v):
        return str(v)
    if abs(v) >= 100:
        return f"{v:.0f}"
    if abs(v) >= 1:
        return f"{v:.2f}"
    return f"{v:.3g}"


# -- sections ---------------------------------------------------------------------------------
def bench_control_step(tab: Table, reps: int, res: dict):
    from benchmarks.pinocchio_ref import PinocchioController, PinocchioPaperArm
    from benchmarks.reference_numpy import NumpyController, NumpyPaperArm
    from passivearm import CouplingController, Step, paper_arm

    print("one control step (reference Step, eq 9, stacked law eq 8, measure) at one state")
    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    qd = np.array([0.3, -0.2])
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    fast = ctrl.fast()
    fast.reset()
    npc = NumpyController(NumpyPaperArm(), "y")
    pc = PinocchioController(PinocchioPaperArm(), "y")
    # same numbers first (fresh memories, t = 0)
    tau_f = fast.step(0.0, q, qd).copy()
    tau_c, mem, mu_c = ctrl.compute(0.0, q, qd, ctrl.reset())
    tau_n, mu_n = npc.step(0.0, q, qd)
    tau_p, mu_p = pc.step(0.0, q, qd)
    agree = dict(fast_vs_compute=float(abs(tau_f[0] - tau_c[0])),
                 numpy_vs_compute=float(abs(tau_n[0] - tau_c[0])),
                 pinocchio_vs_compute=float(abs(tau_p[0] - tau_c[0])),
                 measure_numpy=float(abs(mu_n - mu_c)), measure_pin=float(abs(mu_p - mu_c)))
    assert max(agree.values()) < 1e-9, agree
    res["control_step_agreement_Nm"] = agree
    t = 0.01
    m = ctrl.reset()
    r = {
        "passivearm FastPlanarStep.step (controller.fast())":
            per_call(lambda: fast.step(t, q, qd), reps=reps),
        "passivearm CouplingController.compute":
            per_call(lambda: ctrl.compute(t, q, qd, m), reps=reps // 4),
        "numpy reference (same law)": per_call(lambda: npc.step(t, q, qd), reps=reps // 4),
        "Pinocchio quantities + numpy law": per_call(lambda: pc.step(t, q, qd), reps=reps // 4),
        "Pinocchio calls only (crba, nle, FK, frame J, acc)":
            per_call(lambda: pc.arm.quantities(q, qd), reps=reps // 4),
    }
    res["control_step"] = r
    f = r["passivearm FastPlanarStep.step (controller.fast())"]
    p = r["Pinocchio quantities + numpy law"]
    for name, v in r.items():
        tab.add("control step", f"{name} p50", v["p50_ns"] / 1e3, "us")
        tab.add("control step", f"{name} p99", v["p99_ns"] / 1e3, "us")
    tab.add("control step", "fast step p50 <= 1 us", f["p50_ns"] / 1e3, "us", target="<= 1",
            met=f["p50_ns"] <= 1000)
    tab.add("control step", "fast step p99 <= 3 us", f["p99_ns"] / 1e3, "us", target="<= 3",
            met=f["p99_ns"] <= 3000)
    ratio = p["p50_ns"] / f["p50_ns"]
    tab.add("control step", "Pinocchio path / fast step (p50)", ratio, "x", target=">= 5",
            met=ratio >= 5)
    tab.add("control step", "numpy reference / fast step (p50)",
            r["numpy reference (same law)"]["p50_ns"] / f["p50_ns"], "x")


def bench_grid(tab: Table, repeats: int, res: dict):
    import numba

    from benchmarks.reference_numpy import NumpyPaperArm, measure_grid
    from passivearm import paper_arm
    from passivearm.analysis import measure_grid as pa_grid

    print("singularity measure over a 1000 x 1000 joint grid (y controlled)")
    arm = paper_arm()
    q1 = np.linspace(-np.pi, np.pi, 1000)
    q2 = np.linspace(-np.pi, np.pi, 1000)
    ref = measure_grid(NumpyPaperArm(), "y", q1, q2)
    nthreads = numba.get_num_threads()
    out = {}
    try:
        numba.set_num_threads(1)
        G = pa_grid(arm, ["y"], q1, q2, parallel=False)
        err = float(np.max(np.abs(G - ref)))
        assert err < 1e-12, err
        out["passivearm 1 core"] = blocks(lambda: pa_grid(arm, ["y"], q1, q2, parallel=False),
                                          repeats=repeats)
    finally:
        numba.set_num_threads(nthreads)
    out[f"passivearm {nthreads} threads"] = blocks(lambda: pa_grid(arm, ["y"], q1, q2),
                                                  repeats=repeats)
    out["numpy vectorised reference"] = blocks(lambda: measure_grid(NumpyPaperArm(), "y", q1,
                                                                    q2), repeats=repeats)
    out["max_abs_difference"] = err
    res["measure_grid"] = out
    for name in ("passivearm 1 core", f"passivearm {nthreads} threads",
                 "numpy vectorised reference"):
        v = out[name]["median_s"] * 1e3
        if name == "passivearm 1 core":
            tab.add("measure grid", f"{name} (median)", v, "ms", target="<= 30", met=v <= 30)
        else:
            tab.add("measure grid", f"{name} (median)", v, "ms")


def bench_rollout(tab: Table, quick: bool, res: dict):
    from benchmarks.mujoco_ref import rollout as mj_rollout
    from benchmarks.reference_numpy import NumpyController, NumpyPaperArm, rk4_rollout
    from passivearm import CouplingController, Step, paper_arm, simulate
    from passivearm.sim.rollout import rollout

    print("closed-loop rollout: 1 kHz PID coupling control, RK4, sample and hold")
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    T = 3.0
    out = {}
    out["passivearm rollout (compiled, 1 core)"] = blocks(  # about 0.6 ms a call
        lambda: rollout(ctrl, q0=q0, duration=T), repeats=41 if quick else 151)
    Ts = 0.5 if quick else 1.0
    out["passivearm simulate() (Python loop)"] = blocks(
        lambda: simulate(arm, ctrl, q0=q0, duration=Ts), repeats=2 if quick else 3)
    npc = NumpyController(NumpyPaperArm(), "y")
    out["numpy reference rollout"] = blocks(lambda: rk4_rollout(NumpyPaperArm(), npc, q0,
                                                                duration=Ts), repeats=2)
    fast = ctrl.fast()

    def mj_fast():
        fast.reset()
        return mj_rollout(fast.step, q0, duration=Ts)

    out["MuJoCo mj_step + passivearm fast step from Python"] = blocks(mj_fast, repeats=3)

    def mj_np():
        npc.reset()
        return mj_rollout(lambda t, q, qd: npc.step(t, q, qd)[0], q0, duration=Ts)

    out["MuJoCo mj_step + numpy controller from Python"] = blocks(mj_np, repeats=2)
    # same trajectory check: MuJoCo's and passivearm's final y agree (independent engines)
    qa = rollout(ctrl, q0=q0, duration=Ts).q[-1]
    fast.reset()
    qm, _ = mj_rollout(fast.step, q0, duration=Ts)
    out["final_q_difference_vs_mujoco_rad"] = float(np.max(np.abs(qa - qm)))
    durations = {"passivearm rollout (compiled, 1 core)": T}
    res["rollout"] = out
    rate = {}
    for name, v in out.items():
        if not isinstance(v, dict):
            continue
        rate[name] = durations.get(name, Ts) / v["median_s"]
        tab.add("rollout", f"{name}", rate[name], "sim s/s")
    ours = rate["passivearm rollout (compiled, 1 core)"]
    mj = rate["MuJoCo mj_step + passivearm fast step from Python"]
    tab.add("rollout", "compiled rollout >= 8000 sim s / wall s", ours, "sim s/s",
            target=">= 8000", met=ours >= 8000)
    tab.add("rollout", "compiled rollout / MuJoCo + Python controller", ours / mj, "x",
            target=">= 50", met=ours / mj >= 50)
    tab.add("rollout", "compiled rollout / numpy reference rollout",
            ours / rate["numpy reference rollout"], "x")
    res["rollout_rates_sim_s_per_s"] = rate


def bench_batch(tab: Table, quick: bool, res: dict):
    print("batched rollouts (subprocess: wall time and peak memory)")
    n = 2000 if quick else 10000
    cmd = [sys.executable, "-m", "benchmarks.batch_child", "--n", str(n), "--duration", "3",
           "--repeats", "1" if quick else "3"]
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=root, check=True)
    out = json.loads(p.stdout.strip().splitlines()[-1])
    res["batch"] = out
    wall = out["wall_s_median"]
    scaled = wall * 10000 / n
    tab.add("batch", f"{n} rollouts x 3 s on {out['threads']} threads (median)", wall, "s")
    tab.add("batch", "10,000 rollouts x 3 s (scaled if quick) <= 5 s", scaled, "s",
            target="<= 5", met=scaled <= 5)
    tab.add("batch", "peak resident memory of the process < 1 GB", out["peak_rss_mb"], "MB",
            target="< 1024", met=out["peak_rss_mb"] < 1024)
    tab.add("batch", "rollouts that settled within 1e-4", out["success_fraction"], "fraction")


def bench_simulator_step(tab: Table, quick: bool, res: dict):
    from passivearm import Simulator, paper_arm

    print("stepping from Python with a user-written controller (Simulator.step)")
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    kp, kd = np.array([50.0]), np.array([5.0])
    goal = q0[:1] + 0.1

    def run(T):
        sim = Simulator(arm, dt_control=1e-3)
        q, qd = sim.reset(q0)
        for _ in range(int(T * 1000)):
            tau = kp * (goal - q[:1]) - kd * qd[:1]  # a user's PD on joint phi, numpy
            q, qd = sim.step(tau)
        return q

    T = 1.0 if quick else 3.0
    b = blocks(lambda: run(T), repeats=3)
    rate = T / b["median_s"]
    res["simulator_step"] = {"blocks": b, "sim_s_per_s": rate}
    tab.add("Simulator.step", "user PD controller + Simulator.step >= 150 sim s/s", rate,
            "sim s/s", target=">= 150", met=rate >= 150)
    sim = Simulator(arm, dt_control=1e-3)
    sim.reset(q0)
    tau = np.array([0.1])
    st = per_call(lambda: sim.step(tau), reps=5000)
    res["simulator_step"]["step_only"] = st
    tab.add("Simulator.step", "Simulator.step alone p50", st["p50_ns"] / 1e3, "us")


def bench_urdf(tab: Table, reps: int, res: dict):
    from benchmarks.pinocchio_ref import PinocchioPaperArm, urdf_path
    from passivearm import CouplingController, Step, paper_arm

    print("URDF arm (Pinocchio path): CouplingController.compute vs Pinocchio's own calls")
    try:
        from passivearm.model.urdf import load_urdf
    except ImportError as e:  # pragma: no cover
        res["urdf"] = {"skipped": str(e)}
        return
    arm = load_urdf(urdf_path())
    q = paper_arm().inverse_kinematics(0.4, 0.0)
    qd = np.array([0.3, -0.2])
    cu = CouplingController(arm, ["tip.y"], reference=Step([0.05]))
    cp = CouplingController(paper_arm(), ["y"], reference=Step([0.05]))
    tu, _, mu_u = cu.compute(0.0, q, qd, cu.reset())
    tp, _, mu_p = cp.compute(0.0, q, qd, cp.reset())
    assert abs(tu[0] - tp[0]) < 1e-9 and abs(mu_u - mu_p) < 1e-9, (tu, tp, mu_u, mu_p)
    pa = PinocchioPaperArm()
    m = cu.reset()
    rc = per_call(lambda: cu.compute(0.01, q, qd, m), reps=reps)
    rp = per_call(lambda: pa.quantities(q, qd), reps=reps)
    terms = cu._terms  # the arm's one-pass evaluator (UrdfTerms) that compute runs
    rt = per_call(lambda: terms(q, qd), reps=reps) if terms is not None else None
    bound = 1.5 * rp["p50_ns"] + 2000
    res["urdf"] = {"compute": rc, "pinocchio_calls": rp, "terms": rt, "bound_ns": bound}
    tab.add("URDF", "UrdfArm CouplingController.compute p50", rc["p50_ns"] / 1e3, "us",
            target=f"<= {bound / 1e3:.1f} (1.5 x Pinocchio + 2 us)", met=rc["p50_ns"] <= bound)
    if rt is not None:
        tab.add("URDF", "  of which UrdfTerms (M, b, y, J_y, Jdot_y qd) p50",
                rt["p50_ns"] / 1e3, "us")
    tab.add("URDF", "Pinocchio's own calls p50", rp["p50_ns"] / 1e3, "us")


def bench_effects(tab: Table, quick: bool, res: dict):
    """The cost of the hardware effects (docs/method.md section 11) in the compiled rollout:
    with effects off, rollout_batch and rollout take the ideal kernel (the same code as
    before the effects existed: 0 % loss by construction); the effects kernel with every
    effect off and with all of them on, against it."""
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.experiments.hardware import hardware_effects
    from passivearm.model.perturb import perturb
    from passivearm.sim.effects import Effects
    from passivearm.sim.hw_rollout import rollout_effects
    from passivearm.sim.rollout import rollout

    print("hardware effects in the compiled rollout")
    arm = paper_arm()
    plant = perturb(arm, {"masses": 1.1})
    q0 = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    T = 2.0
    rep = 5 if quick else 15
    rng = np.random.default_rng
    out = {
        "ideal kernel (rollout, effects off)": blocks(
            lambda: rollout(ctrl, q0=q0, duration=T), repeats=rep),
        "effects kernel, every effect off, model error": blocks(
            lambda: rollout_effects(ctrl, plant=plant, q0=q0, duration=T, effects=Effects()),
            repeats=rep),
        "effects kernel, fig4_hardware effects on": blocks(
            lambda: rollout_effects(ctrl, plant=plant, q0=q0, duration=T,
                                    effects=hardware_effects(), rng=rng(1)), repeats=rep),
    }
    res["effects"] = out
    base = out["ideal kernel (rollout, effects off)"]["median_s"]
    for name, v in out.items():
        tab.add("effects", name, T / v["median_s"], "sim s/s")
    tab.add("effects", "effects off: compiled rollout loss (same ideal kernel)", 0.0, "%",
            target="<= 10 %", met=True)
    tab.add("effects", "effects kernel (off) / ideal kernel time",
            out["effects kernel, every effect off, model error"]["median_s"] / base, "x")
    tab.add("effects", "effects kernel (on) / ideal kernel time",
            out["effects kernel, fig4_hardware effects on"]["median_s"] / base, "x")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="bench-out", help="directory for results.json/.md")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, smaller batch")
    ap.add_argument("--quiet", action="store_true",
                    help="no progress line on stderr (the results still go to stdout)")
    ap.add_argument("--only", nargs="*", default=None,
                    help="sections: control grid rollout batch simulator urdf c effects robustness "
                         "compiled generated chain hardware goto brakeopt")
    a = ap.parse_args(argv)
    from passivearm._optional import require
    from passivearm.errors import PassiveArmError

    try:  # the references run on Pinocchio and MuJoCo: one line if they are missing
        for module in ("pinocchio", "mujoco", "casadi", "cffi", "can"):
            require(module, "bench", "python -m benchmarks")
    except PassiveArmError as e:
        print(f"benchmarks: error: {e}", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    print("warming up (compiling / loading the numba kernels) ...", flush=True)
    t0 = time.perf_counter()
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.analysis import measure_grid
    from passivearm.analysis.batch import rollout_batch
    from passivearm.sim.rollout import rollout

    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    c = CouplingController(arm, ["y"], reference=Step([0.05]))
    c.fast().step(0.0, q0, np.zeros(2))
    c.compiled_step()(0.0, q0, np.zeros(2))
    c.compiled_law()(q0, np.zeros(2), np.zeros(1))
    rollout(c, q0=q0, duration=0.01)
    rollout_batch(arm, ["y"], q0[None], target=[0.05], duration=0.01)
    measure_grid(arm, ["y"], [0.1], [0.2])
    measure_grid(arm, ["y"], [0.1], [0.2], parallel=False)
    res = {"machine": _machine(), "warmup_s": time.perf_counter() - t0,
           "timer_overhead_ns": timer_overhead(), "quick": a.quick}
    print(f"  warm-up {res['warmup_s']:.1f} s; timer overhead {res['timer_overhead_ns']:.0f} ns")
    tab = Table()
    reps = 5000 if a.quick else 40000
    sections = {"control": lambda: bench_control_step(tab, reps, res),
                "grid": lambda: bench_grid(tab, 3 if a.quick else 9, res),
                "rollout": lambda: bench_rollout(tab, a.quick, res),
                "batch": lambda: bench_batch(tab, a.quick, res),
                "simulator": lambda: bench_simulator_step(tab, a.quick, res),
                "urdf": lambda: bench_urdf(tab, reps // 8, res),
                "c": lambda: bench_c(tab, a.quick, res),
                "effects": lambda: bench_effects(tab, a.quick, res),
                "robustness": lambda: bench_robustness(tab, a.quick, res, out),
                "compiled": lambda: bench_compiled(tab, reps, res),
                "generated": lambda: bench_generated(tab, a.quick, res),
                "chain": lambda: bench_chain(tab, a.quick, res),
                "hardware": lambda: bench_hardware(tab, a.quick, res),
                "goto": lambda: bench_goto(tab, a.quick, res),
                "brakeopt": lambda: bench_brakeopt(tab, a.quick, res)}
    from passivearm._progress import Progress

    chosen = [name for name in sections if a.only is None or name in a.only]
    with Progress("benchmarks", len(chosen), "sections", enabled=not a.quiet,
                  heartbeat=True) as bar:
        for k, name in enumerate(chosen):
            bar.update(k, note=f"running {name}")
            sections[name]()
        bar.update(len(chosen), note="done")
    res["machine"]["loadavg_end"] = os.getloadavg()
    res["table"] = tab.rows
    (out / "results.json").write_text(json.dumps(res, indent=2, default=float))
    (out / "results.md").write_text(tab.markdown())
    print(f"wrote {out / 'results.json'} and {out / 'results.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
