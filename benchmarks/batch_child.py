"""Child process for the batched-rollout benchmark: times ``rollout_batch`` on N rollouts and
reports wall time and the process's peak resident memory as one JSON line.

``python -m benchmarks.batch_child --n 10000 --duration 3 [--threads 2]``
"""

from __future__ import annotations

import argparse
import json
import resource
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    import numba
    import numpy as np

    from passivearm.analysis.batch import rollout_batch
    from passivearm.model.planar import paper_arm

    if a.threads:
        numba.set_num_threads(a.threads)
    arm = paper_arm()
    rng = np.random.default_rng(0)
    q0 = np.array([arm.inverse_kinematics(0.4, 0.0, branch=b)
                   for b in rng.choice([1, -1], a.n)])
    target = rng.uniform(-0.05, 0.05, (a.n, 1))
    omega = rng.uniform(6.0, 14.0, a.n)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rollout_batch(arm, ["y"], q0[:8], target=target[:8], duration=0.01)  # load the kernels
    times = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        res = rollout_batch(arm, ["y"], q0, target=target, omega=omega, duration=a.duration)
        times.append(time.perf_counter() - t0)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({
        "n": a.n, "duration_s": a.duration, "threads": numba.get_num_threads(),
        "wall_s_median": float(np.median(times)), "wall_s_min": float(min(times)),
        "peak_rss_mb": rss, "rss_before_mb": rss0,
        "success_fraction": float(res.success.mean()),
        "singular_fraction": float((res.status == 1).mean()),
        "median_settling_s": float(np.nanmedian(res.settling_time))}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
