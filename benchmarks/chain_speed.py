"""Chains at generated-code speed (issue 28 item 4; part of section ``chain``): the UR5 with
wrist 1 failed (6 joints, 5 motors) and the Panda with joint 4 failed (7 joints, 6 motors),
loaded as the ``goto`` benchmark loads them, under a CouplingController of the tool
position and the wrist joints (Step of 1 cm / 0.01 rad, policy damped; both runs achieve
it). In one run, per arm:

* the control period (terms M, b, y, J_y, Jdot_y qd; eq 9; the stacked law eq 8) from
  Python: ``controller.compiled_step()`` (the exported C in a CPython extension) p50 and
  ``controller.fast().step`` (the numba step on the generated terms, no C compiler needed)
  p50, beside ``controller.compute`` (the readable path, Pinocchio);
* the same period in C: ``pa_step`` of ``export_c``'s files, compiled with the extension's
  flags (-O3, no FMA contraction), timed in C on the states of a closed-loop run, in blocks
  of 1000 calls (median block, thread CPU time per call);
* the compiled chain rollout (1 kHz, RK4, 4 substeps, the joints' stops) in simulated s per
  CPU s, beside MuJoCo stepping the same arm (RK4, 4 steps per period) under the Python
  controller (``simulate_mujoco``), and their ratio.

Times are CPU seconds of this process (``time.process_time``) or of the C harness's thread:
the machine is shared, so wall times are reported beside them, and the ratios taken within
this run are the figures to compare.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.timing import per_call

#: (name, file, failed joint, frozen joints, start posture rad, controlled coordinates)
ARMS = (
    ("UR5, wrist 1 failed", "ur_description/urdf/ur5_robot.urdf", "wrist_1_joint", None,
     [0.1, -1.47, 1.67, -1.47, -1.47, 0.1],
     ["tool0.x", "tool0.y", "tool0.z", "wrist_2_joint", "wrist_3_joint"]),
    ("Panda, joint 4 failed", "panda_description/urdf/panda.urdf", "panda_joint4",
     {"panda_finger_joint1": 0.0}, [0.528, -1.158, -1.707, -1.252, 0.975, 2.184, 0.246],
     ["panda_hand_tcp.x", "panda_hand_tcp.y", "panda_hand_tcp.z", "panda_joint5",
      "panda_joint6", "panda_joint7"]),
)

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "pa.h"
#define BLOCK 1000
static double now(clockid_t c) {
    struct timespec t; clock_gettime(c, &t); return t.tv_sec * 1e9 + t.tv_nsec;
}
static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y);
}
int main(int argc, char **argv) {
    int ns = atoi(argv[1]), blocks = atoi(argv[2]), i, k, s = 0;
    pa_real *Q = malloc(sizeof(pa_real) * ns * PA_N), *QD = malloc(sizeof(pa_real) * ns * PA_N);
    double *W = malloc(sizeof(double) * blocks), *C = malloc(sizeof(double) * blocks);
    volatile pa_real sink = 0;
    pa_memory mem;
    FILE *f = fopen("states.txt", "r");
    for (i = 0; i < ns * PA_N; ++i)
        if (fscanf(f, "%lf %lf", &Q[i], &QD[i]) != 2) return 3;
    fclose(f);
    pa_reset(&mem);
    for (k = 0; k < blocks; ++k) {
        double w0 = now(CLOCK_MONOTONIC), c0 = now(CLOCK_THREAD_CPUTIME_ID);
        for (i = 0; i < BLOCK; ++i, s = (s + 1) % ns) {
            pa_real tau[PA_R], mu;
            if (s == 0)
                pa_reset(&mem);
            pa_step(s * 1e-3, Q + s * PA_N, QD + s * PA_N, NULL, NULL, &mem, tau, &mu);
            sink += tau[0];
        }
        C[k] = (now(CLOCK_THREAD_CPUTIME_ID) - c0) / BLOCK;
        W[k] = (now(CLOCK_MONOTONIC) - w0) / BLOCK;
    }
    qsort(C, blocks, sizeof(double), cmp);
    qsort(W, blocks, sizeof(double), cmp);
    printf("%.2f %.2f %.2f\n", C[blocks / 2], W[blocks / 2], C[blocks / 10]);
    return 0;
}
"""


def _arm(file, failed, freeze):
    import passivearm as pa
    from passivearm.model.robots import robot_path

    return pa.load_urdf(robot_path(file), passive=[failed], brakes=[failed], freeze=freeze)


def _controller(arm, q0, names):
    from passivearm import CouplingController, SingularityPolicy, Step

    y0 = arm.coordinates(names).value(q0)
    return CouplingController(arm, names, reference=Step(y0 + 0.01),
                              policy=SingularityPolicy("damped"))


def c_step_ns(ctrl, Q, QD, blocks: int) -> dict | None:
    """pa_step of ``ctrl``'s export timed in C on the states (Q, QD) (module doc): ns per
    call, median block (CPU and wall) and the tenth percentile of the blocks (CPU); None
    without a C compiler."""
    from passivearm.codegen import export_c
    from passivearm.csource.build import compiler
    from passivearm.csource.extension import FLAGS

    cc = compiler()
    if cc is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "export"
        export_c(ctrl, d, precision="double", compile_check=False)
        (d / "bench.c").write_text(HARNESS)
        np.savetxt(d / "states.txt", np.stack([Q.ravel(), QD.ravel()], axis=1), fmt="%.17g")
        flags = [f for f in FLAGS if f not in ("-fPIC", "-fvisibility=hidden")]
        subprocess.run([cc, *flags, "-o", "bench", "bench.c", "pa.c", "-lm"], cwd=d,
                       check=True, capture_output=True)
        out = subprocess.run(["./bench", str(len(Q)), str(blocks)], cwd=d, check=True,
                             capture_output=True, text=True).stdout.split()
    cpu, wall, p10 = (float(v) for v in out)
    return {"cpu_p50_ns": cpu, "wall_p50_ns": wall, "cpu_p10_ns": p10, "blocks": blocks}


def _rate(fn, simulated: float, repeats: int) -> dict:
    """Simulated s per CPU s (median of ``repeats`` calls) and per wall s."""
    fn()
    cpu, wall = [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return {"sim_s_per_cpu_s": simulated / float(np.median(cpu)),
            "sim_s_per_wall_s": simulated / float(np.median(wall)), "repeats": repeats}


def bench_chain_speed(tab, quick: bool, res: dict) -> None:
    """The rows of the module doc, per arm, with the targets of issue 28 item 4."""
    from passivearm.sim.chain_rollout import chain_rollout
    from passivearm.sim.mujoco_engine import simulate_mujoco

    print(f"chains at generated-code speed: UR5 and Panda ({os.getloadavg()[0]:.1f} load)")
    out = {}
    T, Tm, sub = (1.0, 0.2, 4) if quick else (3.0, 0.5, 4)
    for name, file, failed, freeze, q0, names in ARMS:
        arm = _arm(file, failed, freeze)
        q0 = np.array(q0, float)
        ctrl = _controller(arm, q0, names)
        step = ctrl.compiled_step()
        run = chain_rollout(ctrl, q0=q0, duration=T, substeps=sub)  # compiles once per machine
        # the same numbers first: the C step and compute along the run's states
        step.reset()
        memory = ctrl.reset()
        worst = 0.0
        for k in range(0, len(run.t), 50):
            step.reset(memory)
            tau, _ = step(float(run.t[k]), run.q[k], run.qd[k])
            o = ctrl.compute(float(run.t[k]), run.q[k], run.qd[k], memory)
            worst = max(worst, float(np.max(np.abs(np.array(tau) - o.tau)
                                            / np.maximum(1.0, np.abs(o.tau)))))
        assert worst < 1e-9, worst
        mj = simulate_mujoco(arm, ctrl, q0=q0, duration=Tm, substeps=sub)
        diff = float(np.max(np.abs(run.q[:len(mj.q)] - mj.q)))
        step.reset()
        qk, qdk = run.q[len(run.t) // 3], run.qd[len(run.t) // 3]
        reps = 4000 if quick else 20000
        r_step = per_call(lambda s_=step, q_=qk, v_=qdk: s_(0.2, q_, v_), reps=reps)
        m0 = ctrl.reset()
        r_compute = per_call(lambda c_=ctrl, q_=qk, v_=qdk, m_=m0: c_.compute(0.2, q_, v_, m_),
                             reps=reps // 10)
        fast = ctrl.fast()
        fast.reset(m0)
        o = ctrl.compute(0.2, qk, qdk, m0)
        fast_err = float(np.max(np.abs(fast.step(0.2, qk, qdk) - o.tau)
                                / np.maximum(1.0, np.abs(o.tau))))
        assert fast_err < 1e-9, fast_err
        r_fast = per_call(lambda f_=fast, q_=qk, v_=qdk: f_.step(0.2, q_, v_), reps=reps)
        c = c_step_ns(ctrl, run.q, run.qd, 200 if quick else 1000)
        rc = _rate(lambda c_=ctrl, q_=q0: chain_rollout(c_, q0=q_, duration=T, substeps=sub),
                   T, 3 if quick else 5)
        rm = _rate(lambda a_=arm, c_=ctrl, q_=q0: simulate_mujoco(a_, c_, q0=q_, duration=Tm,
                                                                  substeps=sub), Tm, 2)
        ratio = rc["sim_s_per_cpu_s"] / rm["sim_s_per_cpu_s"]
        out[name] = {"n": arm.n, "r": ctrl.r, "compiled_step": r_step, "compute": r_compute,
                     "fast_step": r_fast, "fast_class": type(fast).__name__,
                     "c_step": c, "rollout": rc, "mujoco": rm, "ratio_cpu": ratio,
                     "step_vs_compute_max_rel": worst,
                     "rollout_vs_mujoco_max_q_rad": diff, "rollout_status": run.status.status,
                     "load": os.getloadavg()}
        key = f"{name} ({arm.n} joints)"
        sp = r_step["p50_ns"] / 1e3
        tab.add("chain", f"{key}: compute (readable, Pinocchio) p50",
                r_compute["p50_ns"] / 1e3, "us")
        tab.add("chain", f"{key}: control step from Python (compiled_step) p50 <= 5 us", sp,
                "us", target="<= 5", met=sp <= 5.0)
        fp = r_fast["p50_ns"] / 1e3
        tab.add("chain", f"{key}: controller.fast().step ({type(fast).__name__}) p50 <= 5 us",
                fp, "us", target="<= 5", met=fp <= 5.0)
        if c is not None:
            cs = c["cpu_p50_ns"] / 1e3
            tab.add("chain", f"{key}: pa_step in C (CPU per call, median block) <= 2 us", cs,
                    "us", target="<= 2", met=cs <= 2.0)
        rr = rc["sim_s_per_cpu_s"]
        tab.add("chain", f"{key}: compiled rollout (1 kHz, RK4, {sub} substeps) >= 200", rr,
                "sim s / CPU s", target=">= 200", met=rr >= 200,
                note=f"run {run.status.status}")
        tab.add("chain", f"{key}: MuJoCo ({sub} RK4 steps per period) + Python controller",
                rm["sim_s_per_cpu_s"], "sim s / CPU s")
        tab.add("chain", f"{key}: compiled rollout / MuJoCo + Python controller >= 10", ratio,
                "x", target=">= 10", met=ratio >= 10)
        tab.add("chain", f"{key}: compiled rollout, wall", rc["sim_s_per_wall_s"], "sim s/s")
    res["chain_speed"] = out
