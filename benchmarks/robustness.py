"""Robustness section of the benchmark suite: the sweep's wall time and its scaling over
Dask workers on this machine.

    python -m benchmarks --only robustness            # --quick on 2 workers, full on 1 and 2
    python -m benchmarks --only robustness --quick    # --quick on 2 workers, quick on 1 and 2

First one in-process warm-up loads (or, once per machine, compiles) the kernels, so no timed
run pays for compilation. Each sweep is then ``passivearm robustness`` in its own process
with a fresh output folder (so nothing comes from the chunk store), timed from outside
(cluster start, worker imports and kernel loading included). The runs on 1 and on 2 workers
must give the same rows (checked). Recorded beside every wall time: the load average before
and after, the CPU time of the whole process tree (the command and its Dask workers; CPU /
wall is the share of the cores the run got) and the run's own timings (summary.json: start,
chunks, report). On a shared machine the wall times measure the other users as much as the
sweep, so the section also gives the quiet-machine estimates from CPU time: the chunks' CPU
seconds (measured in the workers) scheduled on w free workers in the order the sweep submits
them (robustness.run.makespan), plus the start-up and report phases at their measured
(loaded) wall time.
"""

from __future__ import annotations

import csv
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _env():
    root = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root + "/src", root, env.get("PYTHONPATH", "")])
    return root, env


def warm_up() -> float:
    """Load (compile once per machine) the sweep's kernels in a child process; seconds."""
    root, env = _env()
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "from passivearm.robustness.chunks import warm; "
                    "warm()"], check=True, env=env, cwd=root, timeout=3600)
    return time.perf_counter() - t


def run_sweep_process(out: Path, workers: int, quick: bool, seed: int = 0) -> dict:
    """Run one sweep in a subprocess; returns wall and CPU times, load averages, the run's
    timings and its rows."""
    root, env = _env()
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
    timings = json.loads((out / "summary.json").read_text())["timings"]
    m = re.search(r"report ([0-9.]+) s\)", p.stdout)  # written after summary.json
    if m:
        timings["report"] = float(m.group(1))
    return {"wall_s": wall, "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg(),
            "timings": timings, "rows": rows, "stdout": p.stdout.strip()}


def _note(r, workers):
    tm = r["timings"]
    return (f"load {r['load_before'][0]:.1f} -> {r['load_after'][0]:.1f}; CPU {r['cpu_s']:.0f} s"
            f" (share {r['cpu_s'] / r['wall_s'] / workers:.2f} of {workers} core"
            f"{'s' if workers > 1 else ''}); start {tm.get('startup', 0):.0f} s, chunks "
            f"{tm.get('compute', 0):.0f} s, report {tm.get('report', 0):.0f} s")


def quiet_estimate(r, workers: int) -> float:
    """Quiet-machine wall estimate (s) of run r on ``workers`` free workers: the chunks'
    measured CPU seconds scheduled on them in the sweep's order (the chunk phase) plus the
    start-up and report phases as measured (wall time under this load: an upper bound)."""
    tm = r["timings"]
    return tm["makespan_cpu"][str(workers)] + tm["startup"] + tm.get("report", 0.0)


def bench_robustness(tab, quick: bool, res: dict, keep: Path | None = None):
    """The section (module doc); ``keep``: a folder that receives the 2-worker sweep's
    summary.json and results.csv (robustness_summary.json, robustness_results.csv)."""
    print("robustness sweep on Dask (subprocesses: 1 and 2 workers, fresh stores)")
    out = {"warm_up_s": warm_up(), "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory(prefix="passivearm-robust-bench-") as tmp:
        tmp = Path(tmp)
        q = run_sweep_process(tmp / "quick2", 2, True)
        out["quick_2_workers"] = {k: v for k, v in q.items() if k != "rows"}
        tab.add("robustness", f"--quick sweep ({len(q['rows'])} rollouts), 2 workers (wall, "
                "incl. cluster start)", q["wall_s"], "s", target="< 120",
                met=q["wall_s"] < 120, note=_note(q, 2))
        tab.add("robustness", "--quick sweep, 2 workers, quiet-machine estimate from CPU time",
                quiet_estimate(q, 2), "s", target="< 120", met=quiet_estimate(q, 2) < 120)
        full = not quick
        r1 = run_sweep_process(tmp / "w1", 1, not full)
        r2 = run_sweep_process(tmp / "w2", 2, not full)
        if r1["rows"] != r2["rows"]:
            raise RuntimeError("1 and 2 workers gave different numbers")
        label = "full" if full else "quick"
        for w, r in ((1, r1), (2, r2)):
            tgt = full and w == 2
            tab.add("robustness", f"{label} sweep ({len(r['rows'])} rollouts), {w} worker"
                    f"{'s' if w > 1 else ''}", r["wall_s"], "s",
                    target="<= 600" if tgt else None, met=(r["wall_s"] <= 600) if tgt else None,
                    note=_note(r, w))
        speed = r1["wall_s"] / r2["wall_s"]
        tab.add("robustness", f"{label} sweep: speed-up of 2 workers over 1 (wall)", speed, "x",
                target=">= 1.8" if full else None, met=(speed >= 1.8) if full else None,
                note="same rows on 1 and 2 workers (checked); wall times on a shared machine")
        chunks = r1["timings"]["compute"] / r2["timings"]["compute"]
        tab.add("robustness", f"{label} sweep: speed-up of the chunk phase", chunks, "x",
                note="from the first chunk submitted to the last stored")
        e1, e2 = quiet_estimate(r1, 1), quiet_estimate(r2, 2)
        tab.add("robustness", f"{label} sweep, 2 workers, quiet-machine estimate from CPU time",
                e2, "s", target="<= 600" if full else None, met=(e2 <= 600) if full else None,
                note=f"1 worker {e1:.0f} s; chunk CPU {r2['timings']['chunk_cpu']:.0f} s, "
                     f"largest chunk {r2['timings']['largest_chunk_cpu']:.1f} s")
        tab.add("robustness", f"{label} sweep: quiet-machine speed-up estimate", e1 / e2, "x",
                target=">= 1.8" if full else None, met=(e1 / e2 >= 1.8) if full else None,
                note="the chunks' measured CPU scheduled on 1 and 2 free workers")
        if keep is not None:
            import shutil

            keep.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(tmp / "w2" / "summary.json", keep / "robustness_summary.json")
            shutil.copyfile(tmp / "w2" / "results.csv", keep / "robustness_results.csv")
        out[f"{label}_1_worker"] = {k: v for k, v in r1.items() if k != "rows"}
        out[f"{label}_2_workers"] = {k: v for k, v in r2.items() if k != "rows"}
        out.update(speedup=speed, speedup_chunks=chunks, quiet_1_worker_s=e1,
                   quiet_2_workers_s=e2, rollouts=len(r1["rows"]))
    res["robustness"] = out
