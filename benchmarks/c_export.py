"""The exported C controller timed in C (section ``c`` of ``python -m benchmarks``).

The paper's arm, y controlled, Step reference, eq (9) with the integral, the stacked law
(policy raise), torque limit 40 N m: ``passivearm.codegen.export_c`` writes it, a small C
harness (written here) calls ``pa_step`` on the states of a closed-loop run of the same
controller (``rollout``, 2.048 s at 1 kHz: the step to 0.05 m and its settling), in order,
with the run's times and the memory reset at the start of each pass, as a 1 kHz loop would
call it, in blocks of 1000 calls (the contenders' blocks in turn, so that the VM's changes
of speed move them alike), and reports ns per step (median and p99 over blocks, wall clock
and thread CPU time), and the same for ``pa_model`` alone (M, b, y: the generated
straight-line part with its two sine/cosine pairs), for a bare sin + cos pair (the libm
floor), for the same controller written by hand in closed form in the harness (the floor
of this controller in C; checked against ``pa_step`` along the run to 1e-9 N m first) and,
on request, for ``pa_law`` (the stacked law given ydd; section ``compiled``). Beside it, in
the same run: the compiled Python step (``FastPlanarStep.step``, numba) on the same state.
Compiled with ``cc -std=c99 -O2``; the figures depend on the machine's load (reported).
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <math.h>
#include "pa.h"

#define NS 2048  /* the run's samples; a power of two */

/* The same controller written by hand in closed form, without passivearm (the C twin of
   benchmarks/reference_closed_form.py: the paper's arm, y, Step(0.05), kp, kv, ki of the
   triple pole at 10 rad/s, the stacked law as a scaled 2 x 2, the 40 N m clip freezing the
   integral): the floor of this controller in C. The harness checks it against pa_step. */
typedef struct { double z, t_prev; int started, saturated; } cf_memory;
static double cf_step(double t, const double *q, const double *qd, cf_memory *m)
{
    const double M1 = 2.0, M2 = 1.0, L = 0.3, D1 = 2.2, JM = 0.24;
    const double KP = 300.0, KV = 30.0, KI = 1000.0, TMAX = 40.0, TARGET = 0.05;
    double c2 = cos(q[1]), s2 = sin(q[1]), c1 = cos(q[0]), s1 = sin(q[0]);
    double c12 = cos(q[0] + q[1]), s12 = sin(q[0] + q[1]);
    double m11 = M1 * L * L / 3 + 4.0 / 3 * M2 * L * L + M2 * L * L * c2 + JM;
    double m12 = M2 * L * L / 3 + 0.5 * M2 * L * L * c2, m22 = M2 * L * L / 3;
    double b1 = -M2 * L * L * s2 * qd[0] * qd[1] - 0.5 * M2 * L * L * s2 * qd[1] * qd[1]
                + D1 * qd[0];
    double b2 = 0.5 * M2 * L * L * s2 * qd[0] * qd[0];
    double y = L * (s1 + s12), j0 = L * (c1 + c12), j1 = L * c12;
    double yd = j0 * qd[0] + j1 * qd[1], w12 = qd[0] + qd[1];
    double ay = -L * (s1 * qd[0] * qd[0] + s12 * w12 * w12);
    double e = TARGET - y, dt = m->started ? t - m->t_prev : 0.0, ydd;
    double nm, nj, a00, a01, a10, a11, r0, r1, det, x0, x1, tau, c;
    if (dt > 0 && !m->saturated)
        m->z += e * dt;
    ydd = KV * (0.0 - yd) + KP * e + KI * m->z;
    nm = sqrt(m12 * m12 + m22 * m22);
    nj = sqrt(j0 * j0 + j1 * j1);
    a00 = m12 / nm; a01 = m22 / nm; a10 = j0 / nj; a11 = j1 / nj;
    r0 = -b2 / nm; r1 = (ydd - ay) / nj;
    det = a00 * a11 - a01 * a10;
    x0 = (a11 * r0 - a01 * r1) / det;
    x1 = (a00 * r1 - a10 * r0) / det;
    tau = m11 * x0 + m12 * x1 + b1;
    c = tau > TMAX ? TMAX : (tau < -TMAX ? -TMAX : tau);
    m->t_prev = t;
    m->started = 1;
    m->saturated = c != tau;
    return c;
}
#define BLOCK 1000
static pa_real Q[NS][PA_N], QD[NS][PA_N];

static double now(clockid_t c) {
    struct timespec t; clock_gettime(c, &t); return t.tv_sec * 1e9 + t.tv_nsec;
}
static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y);
}
int main(int argc, char **argv) {
    int blocks = argc > 1 ? atoi(argv[1]) : 2000, modes = argc > 2 && atoi(argv[2]) ? 5 : 4;
    int mode, i, k, s = 0, S[5];
    double *W[5], *C[5];
    double worst = 0;
    volatile pa_real sink = 0;
    pa_memory mem;
    cf_memory cm;
    FILE *f = fopen("states.txt", "r");
    for (i = 0; i < NS; ++i) for (k = 0; k < PA_N; ++k)
        if (fscanf(f, "%lf %lf", &Q[i][k], &QD[i][k]) != 2) return 3;
    fclose(f);
    for (mode = 0; mode < 5; ++mode) {
        W[mode] = malloc(sizeof(double) * blocks);
        C[mode] = malloc(sizeof(double) * blocks);
    }
    pa_reset(&mem);
    cm.z = cm.t_prev = 0; cm.started = cm.saturated = 0;
    for (s = 0; s < NS; ++s) {  /* the closed form is the same controller */
        pa_real tau[PA_R], mu;
        double d;
        pa_step(s * 1e-3, Q[s], QD[s], NULL, NULL, &mem, tau, &mu);
        d = fabs(cf_step(s * 1e-3, Q[s], QD[s], &cm) - tau[0]);
        worst = d > worst ? d : worst;
    }
    printf("9 %.3e 0 0 0\n", worst);
    /* the modes in turn, block by block, so that a change of the machine's speed during
       the run moves them alike (their ratios stay meaningful) */
    for (mode = 0; mode < modes; ++mode)
        S[mode] = 0;
    for (k = 0; k < blocks; ++k) {
        for (mode = 0; mode < modes; ++mode) {
            double w0 = now(CLOCK_MONOTONIC), c0 = now(CLOCK_THREAD_CPUTIME_ID);
            s = S[mode];
            for (i = 0; i < BLOCK; ++i, s = (s + 1) & (NS - 1)) {
                pa_real tau[PA_R], mu, M[PA_N * PA_N], b[PA_N], y[PA_R];
                if (s == 0) {
                    if (mode == 0)
                        pa_reset(&mem);
                    else
                        cm.z = cm.t_prev = 0, cm.started = cm.saturated = 0;
                }
                if (mode == 0) {
                    pa_step(s * 1e-3, Q[s], QD[s], NULL, NULL, &mem, tau, &mu);
                    sink += tau[0];
                } else if (mode == 1) {
                    pa_model(Q[s], QD[s], M, b, y);
                    sink += M[1] + b[0] + y[0];
                } else if (mode == 2) {
                    sink += sin(Q[s][0]) * cos(Q[s][0]);
                } else if (mode == 3) {
                    sink += cf_step(s * 1e-3, Q[s], QD[s], &cm);
                } else {
                    pa_real ydd[PA_R] = {1.5}, qdd[PA_N];
                    pa_law(Q[s], QD[s], NULL, ydd, tau, qdd, &mu);
                    sink += tau[0] + qdd[0];
                }
            }
            S[mode] = s;
            W[mode][k] = (now(CLOCK_MONOTONIC) - w0) / BLOCK;
            C[mode][k] = (now(CLOCK_THREAD_CPUTIME_ID) - c0) / BLOCK;
        }
    }
    for (mode = 0; mode < modes; ++mode) {
        double *w = W[mode], *c = C[mode];
        qsort(w, blocks, sizeof(double), cmp);
        qsort(c, blocks, sizeof(double), cmp);
        printf("%d %.3f %.3f %.3f %.3f\n", mode, w[blocks / 2], w[blocks * 99 / 100],
               c[blocks / 2], c[blocks * 99 / 100]);
    }
    return sink == 12345.0;
}
"""


def run_c_bench(blocks: int = 2000, law: bool = False) -> dict:
    """{"step"|"model"|"sincos"|"closed"|"law": {wall_p50, wall_p99, cpu_p50, cpu_p99} ns
    per call} ("closed": the hand-written closed-form step of the harness; ``pa_law``: the
    stacked law given ydd = 1.5 m/s^2, its block only when ``law``), and
    "closed_form_diff": max |tau| difference of the closed form from pa_step along the run
    (N m; the benchmark refuses to report if it exceeds 1e-9)."""
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.codegen import export_c
    from passivearm.csource.build import compiler
    from passivearm.sim.rollout import rollout

    cc = compiler()
    if cc is None:
        return {}
    arm = paper_arm(torque_limit=40.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    with tempfile.TemporaryDirectory(prefix="pa-cbench-") as d:
        out = export_c(ctrl, Path(d) / "c", precision="double", compile_check=False)
        run = rollout(ctrl, q0=arm.inverse_kinematics(0.4, 0.0), duration=2.047)
        lines = [f"{float(a)!r} {float(b)!r}" for q, qd in zip(run.q, run.qd, strict=True)
                 for a, b in zip(q, qd, strict=True)]
        (out / "states.txt").write_text("\n".join(lines) + "\n")
        (out / "bench.c").write_text(HARNESS)
        subprocess.run([cc, "-std=c99", "-O2", "-o", "bench", "bench.c", "pa.c", "-lm"],
                       cwd=out, check=True)
        text = subprocess.run(["./bench", str(blocks), "1" if law else "0"], cwd=out,
                              capture_output=True,
                              text=True, check=True, timeout=600).stdout
    res = {}
    for line in text.split("\n"):
        if line.strip():
            mode, wp50, wp99, cp50, cp99 = line.split()
            if mode == "9":  # the closed form against pa_step along the run, N m
                res["closed_form_diff"] = float(wp50)
                continue
            res[("step", "model", "sincos", "closed", "law")[int(mode)]] = dict(
                wall_p50=float(wp50), wall_p99=float(wp99), cpu_p50=float(cp50),
                cpu_p99=float(cp99))
    if not res.get("closed_form_diff", 1.0) <= 1e-9:
        raise RuntimeError("the closed-form C step differs from pa_step by "
                           f"{res.get('closed_form_diff')} N m: the reference is wrong")
    return res


def bench_c(tab, quick: bool, res: dict):
    """Section ``c``: the exported C step beside the compiled Python step."""
    from benchmarks.timing import per_call
    from passivearm import CouplingController, Step, paper_arm

    print("exported C controller (paper's arm, y, Step, PID + law), cc -std=c99 -O2")
    r = run_c_bench(300 if quick else 2000)
    if not r:
        tab.add("C export", "no C compiler: skipped", float("nan"), "")
        return
    res["c_export"] = r
    arm = paper_arm(torque_limit=40.0)
    fast = CouplingController(arm, ["y"], reference=Step([0.05])).fast()
    fast.reset()
    q, qd = arm.inverse_kinematics(0.4, 0.0), np.array([0.3, -0.2])
    f = per_call(lambda: fast.step(0.01, q, qd), reps=5000 if quick else 40000)
    step = r["step"]
    tab.add("C export", "pa_step per step, wall p50 (<= 60 ns)", step["wall_p50"], "ns",
            target="<= 60", met=step["wall_p50"] <= 60)
    tab.add("C export", "pa_step per step, wall p99 (of 1000-call blocks)", step["wall_p99"],
            "ns")
    tab.add("C export", "pa_step per step, thread CPU time p50", step["cpu_p50"], "ns")
    tab.add("C export", "pa_model (M, b, y) alone, wall p50", r["model"]["wall_p50"], "ns")
    tab.add("C export", "one sin + cos pair (libm floor), wall p50", r["sincos"]["wall_p50"],
            "ns")
    tab.add("C export", "closed-form C step written by hand (the floor), wall p50",
            r["closed"]["wall_p50"], "ns")
    tab.add("C export", "pa_step p50 / closed-form C step p50",
            step["wall_p50"] / r["closed"]["wall_p50"], "x")
    tab.add("C export", "FastPlanarStep.step from Python p50 / pa_step p50",
            f["p50_ns"] / step["wall_p50"], "x")
