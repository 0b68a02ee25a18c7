"""The generated straight-line kernels (issue 11, deliverable 3) beside their references in the
same run: the readable kernels they replace on the fast paths, an independent closed-form
numba rollout and a plain-Python-float law (benchmarks/reference_closed_form.py), MuJoCo.

    python -m benchmarks --only compiled generated
"""

from __future__ import annotations

import os

import numpy as np

from benchmarks.timing import blocks, interleaved, per_call


def _load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f}"


def bench_compiled(tab, reps: int, res: dict):
    """The law given (q, qd, ydd) and the whole controller step from Python: the default
    backend (the exported C in a CPython extension, where a compiler is found) and the numba
    backend side by side with a plain-Python-float law (the floor of Python code), p50 and
    p99; and the exported C's own pa_law / pa_step measured in C (benchmarks/c_export.py)."""
    from benchmarks.c_export import run_c_bench
    from benchmarks.reference_closed_form import python_law_y
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.control import coupling_law

    print(f"single calls from Python: the C and numba backends ({_load()})")
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    law, step, fast = ctrl.compiled_law(), ctrl.compiled_step(), ctrl.fast()
    nlaw, nstep = ctrl.compiled_law(backend="numba"), ctrl.compiled_step(backend="numba")
    default = law.backend
    q = arm.inverse_kinematics(0.4, 0.0)
    qd = np.array([0.3, -0.2])
    ydd = np.array([1.5])
    q0, q1, qd0, qd1, y0 = (float(v) for v in (*q, *qd, ydd[0]))

    def readable():
        M, b = arm.mass_and_bias(q, qd)
        _, Jy, ay = ctrl.coords.evaluate(q, qd)
        return coupling_law(M, b, Jy, ay, ydd, passive=arm.actuation.passive,
                            policy=ctrl.policy)

    # the same numbers first
    tau, _, mu = law(q, qd, ydd)
    tau_p, mu_p = python_law_y(q0, q1, qd0, qd1, y0)
    ref = readable()
    agree = {"compiled_law_vs_readable": abs(tau[0] - ref.tau[0]),
             "numba_law_vs_readable": abs(nlaw(q, qd, ydd)[0][0] - ref.tau[0]),
             "python_law_vs_readable": abs(tau_p - ref.tau[0]),
             "measure": abs(mu - ref.measure) + abs(mu_p - ref.measure)}
    for s_ in (step, nstep, fast):
        s_.reset()
    f0 = fast.step(0.0, q, qd)[0]
    agree["compiled_step_vs_fast_step"] = abs(step(0.0, q, qd)[0][0] - f0)
    agree["numba_step_vs_fast_step"] = abs(nstep(0.0, q, qd)[0][0] - f0)
    assert max(agree.values()) < 1e-9, agree
    res["compiled_agreement"] = agree
    res["compiled_backend"] = default
    t = 0.01
    names = {"law": f"CompiledLaw law(q, qd, ydd), default backend ({default})",
             "nlaw": "CompiledLaw law(q, qd, ydd), numba backend",
             "py": "plain-Python-float law (floats in, floats out)",
             "step": f"CompiledStep step(t, q, qd), default backend ({default})",
             "nstep": "CompiledStep step(t, q, qd), numba backend"}
    r = {
        names["law"]: per_call(lambda: law(q, qd, ydd), reps=reps),
        names["nlaw"]: per_call(lambda: nlaw(q, qd, ydd), reps=reps),
        names["py"]: per_call(lambda: python_law_y(q0, q1, qd0, qd1, y0), reps=reps),
        "readable law (mass_and_bias + evaluate + coupling_law)":
            per_call(readable, reps=reps // 8),
        names["step"]: per_call(lambda: step(t, q, qd), reps=reps),
        names["nstep"]: per_call(lambda: nstep(t, q, qd), reps=reps),
        "FastPlanarStep.step (controller.fast())": per_call(lambda: fast.step(t, q, qd),
                                                            reps=reps),
        "empty call (lambda: None), the timing floor": per_call(lambda: None, reps=reps),
    }
    res["compiled"] = r
    res["compiled_load"] = os.getloadavg()
    for name, v in r.items():
        tab.add("compiled", f"{name} p50", v["p50_ns"] / 1e3, "us")
        tab.add("compiled", f"{name} p99", v["p99_ns"] / 1e3, "us")
    lp = r[names["law"]]["p50_ns"]
    sp = r[names["step"]]["p50_ns"]
    tab.add("compiled", f"law from Python p50 <= 0.5 us ({default})", lp / 1e3, "us",
            target="<= 0.5", met=lp <= 500)
    tab.add("compiled", f"controller step from Python p50 <= 0.5 us ({default})", sp / 1e3,
            "us", target="<= 0.5", met=sp <= 500)
    floor = r["empty call (lambda: None), the timing floor"]["p50_ns"]
    tab.add("compiled", f"law from Python p50 net of the timing floor ({default})",
            (lp - floor) / 1e3, "us")
    tab.add("compiled", f"controller step from Python p50 net of the timing floor ({default})",
            (sp - floor) / 1e3, "us")
    tab.add("compiled", "numba backend / default backend, law (p50)",
            r[names["nlaw"]]["p50_ns"] / lp, "x")
    tab.add("compiled", "numba backend / default backend, step (p50)",
            r[names["nstep"]]["p50_ns"] / sp, "x")
    tab.add("compiled", "CompiledLaw (default) / plain-Python-float law (p50)",
            lp / r[names["py"]]["p50_ns"], "x")
    tab.add("compiled", "FastPlanarStep / CompiledStep (default) (p50)",
            r["FastPlanarStep.step (controller.fast())"]["p50_ns"] / sp, "x")
    # building the objects again for an equal controller: a cache hit, keyed by the
    # controller's data (no rendering, no CasADi call)
    twin = CouplingController(arm, ["y"], reference=Step([0.05]))
    hit = per_call(lambda: twin.compiled_law(), reps=max(reps // 100, 50), warmup=5)
    res["compiled_cache_hit"] = hit
    tab.add("compiled", f"compiled_law() of an equal controller, cache hit ({default}) p50 "
            "<= 1 ms", hit["p50_ns"] / 1e6, "ms", target="<= 1", met=hit["p50_ns"] <= 1e6)
    # the same controller's C measured in C: what the Python call adds
    c = run_c_bench(100, law=True)
    res["compiled_in_c"] = c
    if c:
        for k, label in (("law", "pa_law"), ("step", "pa_step")):
            tab.add("compiled", f"{label} measured in C (torque limit 40 N m), wall p50",
                    c[k]["wall_p50"], "ns")
            tab.add("compiled", f"{label} measured in C, wall p99 (of 1000-call blocks)",
                    c[k]["wall_p99"], "ns")
    print(f"  ({_load()} at the end)")


def bench_generated(tab, quick: bool, res: dict):
    """Rollout and joint grid: the generated kernels against the readable kernels and an
    independent closed-form numba rollout, in the same run."""
    import numba

    from benchmarks.reference_closed_form import numba_rollout_y
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.analysis import measure_grid
    from passivearm.sim.rollout import rollout

    print(f"generated vs readable kernels: rollout and joint grid ({_load()})")
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    T = 3.0
    rep = 41 if quick else 151  # rounds of the three (about 2 ms a round)
    a = rollout(ctrl, q0=q0, duration=T)
    b = rollout(ctrl, q0=q0, duration=T, generated=False)
    c = numba_rollout_y(q0[0], q0[1], 0.05, 10.0, T, 1e-3)
    diff = {"generated_vs_readable_final_q": float(np.max(np.abs(a.q[-1] - b.q[-1]))),
            "generated_vs_readable_tau": float(np.max(np.abs(a.tau - b.tau))),
            "independent_vs_generated_final_q": float(np.max(np.abs(c - a.q[-1])))}
    assert diff["generated_vs_readable_final_q"] < 1e-10, diff
    assert diff["independent_vs_generated_final_q"] < 1e-9, diff
    # timed in turn, so that the VM's changes of speed move all three alike
    out = interleaved({
        "generated kernels (rollout, default)": lambda: rollout(ctrl, q0=q0, duration=T),
        "readable kernels (rollout(..., generated=False))": lambda: rollout(
            ctrl, q0=q0, duration=T, generated=False),
        "independent closed-form numba rollout": lambda: numba_rollout_y(
            q0[0], q0[1], 0.05, 10.0, T, 1e-3),
    }, repeats=rep)
    rate = {k: T / v["median_s"] for k, v in out.items()}
    res["generated_rollout"] = {"blocks": out, "rates": rate, "agreement": diff,
                                "load": os.getloadavg()}
    for k, v in rate.items():
        tab.add("generated", f"rollout: {k}", v, "sim s/s")
    g = rate["generated kernels (rollout, default)"]
    tab.add("generated", "rollout >= 8000 sim s/s (1 core)", g, "sim s/s", target=">= 8000",
            met=g >= 8000)
    tab.add("generated", "generated / readable kernels (rollout)",
            g / rate["readable kernels (rollout(..., generated=False))"], "x")
    tab.add("generated", "generated / independent closed form (rollout)",
            g / rate["independent closed-form numba rollout"], "x")
    # the joint grid, 1 core
    q1 = np.linspace(-np.pi, np.pi, 1000)
    q2 = np.linspace(-np.pi, np.pi, 1000)
    nthreads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        G = measure_grid(arm, ["y"], q1, q2, parallel=False)
        R = measure_grid(arm, ["y"], q1, q2, parallel=False, generated=False)
        err = float(np.max(np.abs(G - R)))
        assert err < 1e-12, err
        gb = {"generated (1 core)": blocks(
            lambda: measure_grid(arm, ["y"], q1, q2, parallel=False), repeats=9),
              "readable kernels (1 core)": blocks(
            lambda: measure_grid(arm, ["y"], q1, q2, parallel=False, generated=False),
            repeats=9)}
    finally:
        numba.set_num_threads(nthreads)
    res["generated_grid"] = {"blocks": gb, "max_abs_difference": err}
    for k, v in gb.items():
        tab.add("generated", f"1e6-state grid: {k} (median)", v["median_s"] * 1e3, "ms")
    gm = gb["generated (1 core)"]["median_s"] * 1e3
    tab.add("generated", "1e6-state singularity map <= 15 ms (1 core)", gm, "ms",
            target="<= 15", met=gm <= 15)
    tab.add("generated", "readable / generated (grid)",
            gb["readable kernels (1 core)"]["median_s"] * 1e3 / gm, "x")


def bench_chain(tab, quick: bool, res: dict):
    """URDF/MJCF arms: the compiled rollout on generated terms beside MuJoCo stepping the
    same arm with the controller called from Python (simulate_mujoco), in the same run; then
    the UR5 and the Panda with a failed joint against issue 28's targets
    (benchmarks/chain_speed.py)."""
    from benchmarks.chain_speed import bench_chain_speed
    from passivearm import CouplingController, Step
    from passivearm.data.models import path
    from passivearm.model.mjcf import load_mjcf
    from passivearm.sim.chain_rollout import chain_rollout
    from passivearm.sim.mujoco_engine import simulate_mujoco

    print(f"URDF/MJCF arms: compiled rollout on generated terms vs MuJoCo ({_load()})")
    cases = {"3-link planar3_rrp.xml (tip x, y)": ("planar3_rrp.xml", ["tip.x", "tip.y"],
                                                   [0.0, 0.8, 0.8], [0.0, 0.03]),
             "6-joint spatial6_failed.xml (hand x, y, z, j4, j6)": (
                 "spatial6_failed.xml", ["hand.x", "hand.y", "hand.z", "j4", "j6"],
                 [0.2, -0.6, 1.4, 0.1, 0.5, 0.0], [0.02, 0.0, -0.02, 0.1, 0.0])}
    out = {}
    T, Tm = 3.0, (0.2 if quick else 0.5)
    for name, (f, names, q0, dy) in cases.items():
        arm = load_mjcf(path(f))
        q0 = np.array(q0, float)
        ctrl = CouplingController(arm, names,
                                  reference=Step(arm.coordinates(names).value(q0) + dy))
        a = chain_rollout(ctrl, q0=q0, duration=Tm)  # compiles once per machine
        m = simulate_mujoco(arm, ctrl, q0=q0, duration=Tm)
        diff = float(np.max(np.abs(a.q - m.q)))
        c = blocks(lambda c_=ctrl, q_=q0: chain_rollout(c_, q0=q_, duration=T),
                   repeats=3 if quick else 7)
        mj = blocks(lambda a_=arm, c_=ctrl, q_=q0: simulate_mujoco(a_, c_, q0=q_, duration=Tm),
                    repeats=2)
        rc, rm = T / c["median_s"], Tm / mj["median_s"]
        out[name] = {"compiled": c, "mujoco": mj, "compiled_sim_s_per_s": rc,
                     "mujoco_sim_s_per_s": rm, "max_q_difference_vs_mujoco": diff}
        tab.add("chain", f"{name}: compiled rollout", rc, "sim s/s")
        tab.add("chain", f"{name}: MuJoCo + Python controller", rm, "sim s/s")
        tab.add("chain", f"{name}: compiled / MuJoCo", rc / rm, "x")
    res["chain"] = out
    bench_chain_speed(tab, quick, res)
