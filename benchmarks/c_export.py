"""The exported C controller timed in C (section ``c`` of ``python -m benchmarks``).

The paper's arm, y controlled, Step reference, eq (9) with the integral, the stacked law
(policy raise), torque limit 40 N m: ``passivearm.codegen.export_c`` writes it, a small C
harness (written here) calls ``pa_step`` on the states of a closed-loop run of the same
controller (``rollout``, 2.048 s at 1 kHz: the step to 0.05 m and its settling), in order,
with the run's times and the memory reset at the start of each pass, as a 1 kHz loop would
call it, in blocks of 1000 calls, and reports ns per step (median and p99 over blocks, wall
clock and thread CPU time), and the same for ``pa_model`` alone (M, b, y: the generated straight-line part with
its two sine/cosine pairs), for a bare sin + cos pair (the libm floor) and, on request, for
``pa_law`` (the stacked law given ydd; section ``compiled``). Beside it, in the
same run: the compiled Python step (``FastPlanarStep.step``, numba) on the same state.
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
#define BLOCK 1000
static pa_real Q[NS][PA_N], QD[NS][PA_N];

static double now(clockid_t c) {
    struct timespec t; clock_gettime(c, &t); return t.tv_sec * 1e9 + t.tv_nsec;
}
static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y);
}
int main(int argc, char **argv) {
    int blocks = argc > 1 ? atoi(argv[1]) : 2000, modes = argc > 2 && atoi(argv[2]) ? 4 : 3;
    int mode, i, k, s = 0;
    double *w = malloc(sizeof(double) * blocks), *c = malloc(sizeof(double) * blocks);
    volatile pa_real sink = 0;
    pa_memory mem;
    FILE *f = fopen("states.txt", "r");
    for (i = 0; i < NS; ++i) for (k = 0; k < PA_N; ++k)
        if (fscanf(f, "%lf %lf", &Q[i][k], &QD[i][k]) != 2) return 3;
    fclose(f);
    for (mode = 0; mode < modes; ++mode) {
        s = 0;
        for (k = 0; k < blocks; ++k) {
            double w0 = now(CLOCK_MONOTONIC), c0 = now(CLOCK_THREAD_CPUTIME_ID);
            for (i = 0; i < BLOCK; ++i, s = (s + 1) & (NS - 1)) {
                pa_real tau[PA_R], mu, M[PA_N * PA_N], b[PA_N], y[PA_R];
                if (s == 0)
                    pa_reset(&mem);
                if (mode == 0) {
                    pa_step(s * 1e-3, Q[s], QD[s], NULL, NULL, &mem, tau, &mu);
                    sink += tau[0];
                } else if (mode == 1) {
                    pa_model(Q[s], QD[s], M, b, y);
                    sink += M[1] + b[0] + y[0];
                } else if (mode == 2) {
                    sink += sin(Q[s][0]) * cos(Q[s][0]);
                } else {
                    pa_real ydd[PA_R] = {1.5}, qdd[PA_N];
                    pa_law(Q[s], QD[s], NULL, ydd, tau, qdd, &mu);
                    sink += tau[0] + qdd[0];
                }
            }
            w[k] = (now(CLOCK_MONOTONIC) - w0) / BLOCK;
            c[k] = (now(CLOCK_THREAD_CPUTIME_ID) - c0) / BLOCK;
        }
        qsort(w, blocks, sizeof(double), cmp);
        qsort(c, blocks, sizeof(double), cmp);
        printf("%d %.3f %.3f %.3f %.3f\n", mode, w[blocks / 2], w[blocks * 99 / 100],
               c[blocks / 2], c[blocks * 99 / 100]);
    }
    return sink == 12345.0;
}
"""


def run_c_bench(blocks: int = 2000, law: bool = False) -> dict:
    """{"step"|"model"|"sincos"|"law": {wall_p50, wall_p99, cpu_p50, cpu_p99} ns per call}
    (``pa_law``: the stacked law given ydd = 1.5 m/s^2; its block only when ``law``)."""
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.codegen import export_c
    from passivearm.codegen.build import compiler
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
            res[("step", "model", "sincos", "law")[int(mode)]] = dict(
                wall_p50=float(wp50), wall_p99=float(wp99), cpu_p50=float(cp50),
                cpu_p99=float(cp99))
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
    tab.add("C export", "FastPlanarStep.step from Python p50 / pa_step p50",
            f["p50_ns"] / step["wall_p50"], "x")
