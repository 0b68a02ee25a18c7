"""Benchmark of brake point-to-point motion on the paper's arm.

    python -m passivearm.motion.bench --n 1000 --seed 0 --out ptp-bench.json --workers 2

draws n (start posture, goal) pairs from ``numpy.random.default_rng(seed)``: start tip and
goal uniform over the area of the workspace disc (radius 2 L = 0.6 m: r = 0.6 sqrt(U),
bearing uniform), start branch +-1 with equal probability, the arm at rest. Each pair runs
:func:`passivearm.motion.run.goto` (motor torque limit ``--torque-limit``, default 30 N m:
about the 25 N m peak of the paper's step responses plus margin) with a simulated-time limit
``--time-limit`` (30 s). A run succeeds when, at its end, the tip is within 0.1 mm of the goal,
every joint is slower than 1e-3 rad/s, and the commanded torque never exceeded the limit.

The JSON holds the configuration, the success rate, the median and 95th percentile of the
time to goal (successful runs), the largest commanded torque, the brake cycles, how many
runs launched, escaped or aborted a phase, the wall time, and one record per pair.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from passivearm._progress import Progress
from passivearm.model.planar import paper_arm
from passivearm.motion.ptp import PTPOptions
from passivearm.motion.run import goto
from passivearm.sim.result import atomic_write


def sample_pairs(n: int, seed: int, *, reach: float = 0.6):
    """n tuples (start_xy (2,), branch, goal_xy (2,)) as documented in the module doc."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        r0, t0 = reach * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        r1, t1 = reach * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        b = int(rng.choice([-1, 1]))
        out.append(((r0 * math.cos(t0), r0 * math.sin(t0)), b,
                    (r1 * math.cos(t1), r1 * math.sin(t1))))
    return out


def run_pair(args) -> dict:
    """One benchmark run; returns its record (never raises)."""
    i, start, branch, goal, torque_limit, time_limit, released = args
    arm = paper_arm(torque_limit=torque_limit)
    q0 = arm.inverse_kinematics(*start, branch=branch)
    rec = {"i": i, "start": list(start), "branch": branch, "goal": list(goal),
           "q0": q0.tolist()}
    t = time.perf_counter()
    try:
        run = goto(arm, goal, q0=q0, time_limit=time_limit,
                   options=PTPOptions(released=released))
        rec.update(run.metrics)
        rec["phases"] = [p.kind for p in run.executed]
    except Exception as e:  # a benchmark records failures instead of stopping
        rec.update(success=False, error=f"{type(e).__name__}: {e}")
    rec["wall"] = time.perf_counter() - t
    return rec


def summarize(records, *, config) -> dict:
    """The JSON summary (module doc)."""
    ok = [r for r in records if r.get("success")]
    tg = np.array([r["time_to_goal"] for r in ok]) if ok else np.array([np.nan])
    peaks = [r["peak_torque"] for r in records if "peak_torque" in r]
    cycles = [r["brake_cycles"] for r in records if "brake_cycles" in r]
    return {
        "config": config,
        "n": len(records),
        "successes": len(ok),
        "success_rate": len(ok) / max(1, len(records)),
        "time_to_goal_median_s": float(np.median(tg)),
        "time_to_goal_p95_s": float(np.percentile(tg, 95)),
        "peak_torque_max_Nm": float(max(peaks)) if peaks else math.nan,
        "peak_torque_median_Nm": float(np.median(peaks)) if peaks else math.nan,
        "brake_cycles_median": float(np.median(cycles)) if cycles else math.nan,
        "brake_cycles_max": int(max(cycles)) if cycles else 0,
        "replans_total": int(sum(r.get("replans", 0) for r in records)),
        "runs_with_abort": int(sum("abort" in r.get("phases", ()) for r in records)),
        "runs_with_launch": int(sum("launch" in r.get("phases", ()) for r in records)),
        "runs_with_escape": int(sum("escape" in r.get("phases", ()) for r in records)),
        "failures": [r for r in records if not r.get("success")],
        "records": records,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m passivearm.motion.bench",
                                description="Benchmark brake point-to-point motion on the "
                                            "paper's arm (module doc).")
    p.add_argument("--n", type=int, default=1000, help="number of (start, goal) pairs")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="ptp-bench.json", help="JSON output path")
    p.add_argument("--workers", type=int, default=2, help="processes (1: no pool)")
    p.add_argument("--torque-limit", type=float, default=30.0, help="N m (default 30)")
    p.add_argument("--time-limit", type=float, default=30.0, help="simulated s per run")
    p.add_argument("--released", choices=("joint", "r"), default="joint",
                   help="controlled coordinate of the coupling phases")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    a = p.parse_args(argv)
    if a.n < 1 or a.workers < 1:
        print("passivearm bench: error: --n and --workers must be >= 1", file=sys.stderr)
        return 2
    pairs = sample_pairs(a.n, a.seed)
    jobs = [(i, s, b, g, a.torque_limit, a.time_limit, a.released)
            for i, (s, b, g) in enumerate(pairs)]
    t0 = time.perf_counter()
    records = []
    with Progress("ptp bench", a.n, "pairs", enabled=not a.quiet) as bar:
        def done(rec):
            records.append(rec)
            bar.step(note=f"{sum(bool(r.get('success')) for r in records)} reached")

        if a.workers == 1:
            for j in jobs:
                done(run_pair(j))
        else:
            with ProcessPoolExecutor(a.workers) as ex:
                for rec in ex.map(run_pair, jobs, chunksize=min(8, max(1, a.n // 20))):
                    done(rec)
    wall = time.perf_counter() - t0
    config = {"n": a.n, "seed": a.seed, "torque_limit_Nm": a.torque_limit,
              "time_limit_s": a.time_limit, "released": a.released, "workers": a.workers,
              "goal_tolerance_m": 1e-4, "rest_speed_rad_s": 1e-3, "dt_control_s": 1e-3}
    summary = summarize(records, config=config)
    summary["wall_time_s"] = wall
    atomic_write(a.out, lambda f: json.dump(summary, f, indent=1, default=float))
    print(f"{summary['successes']}/{summary['n']} succeeded ({100 * summary['success_rate']:.1f}"
          f" %), median time to goal {summary['time_to_goal_median_s']:.2f} s, max peak "
          f"torque {summary['peak_torque_max_Nm']:.1f} N m, wall {wall:.0f} s -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
