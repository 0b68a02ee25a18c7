"""Robustness section of the benchmark suite: the sweep's wall time and its scaling over
Dask workers on this machine.

    python -m benchmarks --only robustness            # full sweep on 1 and 2 workers + quick
    python -m benchmarks --only robustness --quick    # quick sweep on 1 and 2 workers

Each run is ``passivearm robustness`` in its own process with a fresh output folder (so
nothing comes from the chunk store), timed from outside (cluster start, worker imports and
kernel loading included). The runs on 1 and on 2 workers must give the same rows (checked);
the speed-up is wall(1 worker) / wall(2 workers). The load average of the machine before
and after each run is recorded (on a shared machine it bounds what 2 workers can gain), and
the CPU time of the whole process tree (the command, its Dask workers): CPU / wall is the
share of the cores the run actually got.
"""

from __future__ import annotations

import csv
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_sweep_process(out: Path, workers: int, quick: bool, seed: int = 0) -> dict:
    """Run one sweep in a subprocess; returns wall time, load averages and the rows."""
    root = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root + "/src", root, env.get("PYTHONPATH", "")])
    cmd = [sys.executable, "-m", "passivearm", "robustness", "--out", str(out), "--workers",
           str(workers), "--seed", str(seed), "--no-progress"] + (["--quick"] if quick else [])
    load0 = os.getloadavg()
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=root, timeout=3600)
    wall = time.perf_counter() - t
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {p.stderr.strip()[-2000:]}")
    with open(out / "results.csv") as f:
        rows = [tuple(r[k] for k in ("controller", "perturbation", "size", "sample",
                                     "success", "error", "peak_torque", "status", "time"))
                for r in csv.DictReader(f)]
    return {"wall_s": wall, "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg(),
            "rows": rows, "stdout": p.stdout.strip()}


def bench_robustness(tab, quick: bool, res: dict):
    print("robustness sweep on Dask (subprocesses: 1 and 2 workers, fresh stores)")
    out = {}
    with tempfile.TemporaryDirectory(prefix="passivearm-robust-bench-") as tmp:
        tmp = Path(tmp)
        q = run_sweep_process(tmp / "quick2", 2, True)
        out["quick_2_workers"] = {k: v for k, v in q.items() if k != "rows"}
        tab.add("robustness", "--quick sweep, 2 workers (wall, incl. cluster start)",
                q["wall_s"], "s", target="< 120", met=q["wall_s"] < 120,
                note=f"load {q['load_before'][0]:.1f} -> {q['load_after'][0]:.1f}; "
                     f"CPU {q['cpu_s']:.0f} s")
        full = not quick
        r1 = run_sweep_process(tmp / "w1", 1, not full)
        r2 = run_sweep_process(tmp / "w2", 2, not full)
        if r1["rows"] != r2["rows"]:
            raise RuntimeError("1 and 2 workers gave different numbers")
        label = "full" if full else "quick"
        for name, r in (("1 worker", r1), ("2 workers", r2)):
            tab.add("robustness", f"{label} sweep ({len(r['rows'])} rollouts), {name}",
                    r["wall_s"], "s",
                    target="<= 600" if (full and name == "2 workers") else None,
                    met=(r["wall_s"] <= 600) if (full and name == "2 workers") else None,
                    note=f"load {r['load_before'][0]:.1f} -> {r['load_after'][0]:.1f}; "
                         f"CPU {r['cpu_s']:.0f} s")
        speed = r1["wall_s"] / r2["wall_s"]
        tab.add("robustness", f"{label} sweep: speed-up of 2 workers over 1", speed, "x",
                target=">= 1.8" if full else None, met=(speed >= 1.8) if full else None,
                note="same rows on 1 and 2 workers (checked)")
        out[f"{label}_1_worker"] = {k: v for k, v in r1.items() if k != "rows"}
        out[f"{label}_2_workers"] = {k: v for k, v in r2.items() if k != "rows"}
        out["speedup"] = speed
        out["rollouts"] = len(r1["rows"])
        out["cpus"] = os.cpu_count()
    res["robustness"] = out
