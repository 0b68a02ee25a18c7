"""Dask orchestration of a sweep: plan the chunks, run the missing ones, store each at once.

    plan_chunks(spec) -> [ChunkSpec]          every chunk of the sweep, in a fixed order
    run_sweep(spec, out=DIR, workers=N | scheduler="tcp://HOST:PORT") -> SweepResult

Chunks already in the store (``DIR/chunks``) are read back, not recomputed; the others are
submitted to a Dask cluster (by default a LocalCluster of N worker processes, one thread
each, started and closed here; or an existing cluster at ``scheduler``), the most expensive
first. The client writes each chunk to the store the moment it arrives, so an interrupted
run loses only the chunks in flight, and a killed worker's chunks are recomputed by Dask
elsewhere: the numbers do not change, since each rollout's random streams come from the seed
and its identity (:func:`passivearm.robustness.chunks.rollout_rngs`). Every wait has a
timeout; the cluster is closed in a ``finally`` block.

Each task on a worker runs on one numba thread (:func:`on_one_thread`: ``numba.set_num_threads(1)``
in the task's own thread, whatever the worker's environment): a worker is one process per core,
so the chunks' thread pool (kernels.threads) must not spread further. ``NUMBA_NUM_THREADS`` is
never set in a worker's environment: Dask applies ``env=`` after the worker process has started,
and when numba was already loaded there (a worker spawned from a script or a console entry
point that imports passivearm) numba's next compilation, which re-reads its environment,
refuses a thread count that differs from the pool it launched (``RuntimeError: Cannot set
NUMBA_NUM_THREADS ...``): a sweep with empty compile caches crashed in every worker.
"""

from __future__ import annotations

import math
import os
import queue
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from passivearm._optional import close_cluster, local_cluster, require
from passivearm.errors import ConfigError
from passivearm.robustness.chunks import ChunkSpec, package_version, run_chunk, warm
from passivearm.robustness.spec import CONTROLLERS, PERTURBATIONS, SweepSpec, workspace_goals
from passivearm.robustness.store import ChunkStore

#: rough cost of one rollout (s on one core, quiet machine) by kind and path, for the
#: submission order only; plant-side effects (torque lag, brakes) run the slower plant
_COST = {"ptp": 1.6, "switching": 1.6, "readable": 0.25, "compiled": 0.006,
         "plant_side": 2.0}
_PLANT_SIDE = ("torque_lag", "brake_delay", "brake_holding")


def _chunks_of(spec, controller, pert, size, samples, version, goals=()):
    step = spec.chunk_of(controller)
    return [ChunkSpec(controller, pert, float(size), lo, min(lo + step, samples), spec.seed,
                      spec.criteria, goals, version) for lo in range(0, samples, step)]


def plan_chunks(spec: SweepSpec) -> list[ChunkSpec]:
    """Every chunk of the sweep: per controller the nominal cell, each applicable
    perturbation at each size, and for ``ptp`` the workspace map (one rollout per goal)."""
    v = package_version()
    out = []
    for c in spec.controllers:
        m = spec.samples_of(c)
        out += _chunks_of(spec, c, "nominal", 0.0, m, v)
        for p in spec.perturbations:
            if not PERTURBATIONS[p].applies(c):
                continue
            for s in spec.sizes_of(p, c):
                out += _chunks_of(spec, c, p, s, m, v)
        if c == "ptp" and spec.workspace:
            goals = tuple(tuple(map(float, g)) for g in workspace_goals(spec.workspace))
            out += _chunks_of(spec, c, "workspace", 0.0, len(goals), v, goals)
    return out


def chunk_cost(c: ChunkSpec) -> float:
    """Estimated seconds of a chunk on one core (for the submission order)."""
    cs = CONTROLLERS[c.controller]
    if cs.compiled:
        return _COST["compiled"] * len(c)
    f = _COST["plant_side"] if c.perturbation in _PLANT_SIDE else 1.0
    return _COST[cs.kind] * f * len(c)


@dataclass
class SweepResult:
    """Results of a sweep: ``rows`` (one dict per rollout), ``chunks`` counts, the output
    folder, ``scores`` {controller: fraction of its perturbed rollouts that passed}, the wall
    time and ``timings`` (s): ``startup`` (cluster start and each worker's kernel loading,
    :func:`~passivearm.robustness.chunks.warm`), ``warm`` (the slowest worker's loading),
    ``compute`` (from the first submitted chunk to the last stored), ``report``."""

    spec: SweepSpec
    rows: list
    out: Path
    computed: int = 0
    stored: int = 0
    wall: float = 0.0
    scores: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)


def _rows(chunk: ChunkSpec, data: dict) -> list[dict]:
    rows = []
    for i in range(len(data["sample"])):
        k = int(data["sample"][i])
        r = {"controller": chunk.controller, "perturbation": chunk.perturbation,
             "size": chunk.size, "sample": k, "success": bool(data["success"][i]),
             "error": float(data["error"][i]), "peak_torque": float(data["peak_torque"][i]),
             "status": int(data["status"][i]), "time": float(data["time"][i]),
             "compiled": bool(data["compiled"][i]), "chunk": chunk.key}
        if chunk.perturbation == "workspace":
            r["goal_x"], r["goal_y"] = chunk.goals[k]
        rows.append(r)
    return rows


class Progress:
    """A progress line over chunks on stderr (rewritten in place on a terminal, one line
    per 10 % otherwise)."""

    def __init__(self, total: int, stored: int, enabled: bool = True):
        self.total, self.done, self.enabled = total, stored, enabled
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self.last = -1

    def start(self):
        self.t0 = time.perf_counter()
        self.show(force=True)

    def step(self):
        self.done += 1
        self.show()

    def show(self, force=False):
        if not self.enabled:
            return
        frac = self.done / max(1, self.total)
        tenth = int(frac * 10)
        if not (self.tty or force or tenth != self.last or self.done == self.total):
            return
        self.last = tenth
        bar = "#" * int(frac * 30)
        el = time.perf_counter() - self.t0
        line = (f"robustness [{bar:<30}] {self.done}/{self.total} chunks "
                f"{el:6.1f} s")
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n",
              file=sys.stderr, flush=True)
        if self.tty and self.done == self.total:
            print(file=sys.stderr)


def _import_dask():
    """The ``distributed`` module, or one line naming the ``robust`` extra."""
    return require("distributed", "robust", "passivearm robustness (Dask)")


def _client(workers, scheduler, connect_timeout):
    """(client, cluster or None). ConfigError if the scheduler cannot be reached."""
    distributed = _import_dask()
    if scheduler is not None:
        try:
            return distributed.Client(scheduler, timeout=connect_timeout,
                                      set_as_default=False), None
        except (OSError, TimeoutError, ValueError) as e:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler} within "
                              f"{connect_timeout:g} s ({type(e).__name__}); start one with "
                              "'dask scheduler' and 'dask worker ADDRESS', or use --workers N"
                              ) from None
    return local_cluster(workers, "passivearm robustness (Dask)", connect_timeout)


def run_sweep(spec: SweepSpec, *, out, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, report: bool = True, connect_timeout: float = 20.0,
              stall_timeout: float = 1800.0, on_chunk=None) -> SweepResult:
    """Run (or resume) a sweep and write its results to ``out`` (module doc).

    Parameters
    ----------
    spec : :class:`~passivearm.robustness.spec.SweepSpec`.  out : output folder.
    workers : worker processes of the local cluster (default: one per CPU; 0: run in this
        process, no Dask).
    scheduler : address of an existing Dask scheduler (``tcp://HOST:PORT``) instead.
    progress : print the progress line.  report : write CSV/JSON/HTML when done.
    connect_timeout : s to reach the scheduler.  stall_timeout : s without any chunk
        finishing before the run stops with an error (chunks finished so far are kept).
    on_chunk : called as on_chunk(done, total) after each stored chunk (tests).

    Returns
    -------
    :class:`SweepResult`.
    """
    if workers is None:
        workers = os.cpu_count() or 1
    if scheduler is None and (int(workers) != workers or workers < 0):
        raise ConfigError(f"workers must be a whole number >= 0, got {workers}")
    if scheduler is not None and not str(scheduler).startswith(("tcp://", "tls://",
                                                                "inproc://")):
        raise ConfigError(f"scheduler address {scheduler!r} must look like tcp://HOST:PORT")
    if scheduler is not None or workers:
        _import_dask()
    t0 = time.perf_counter()
    out = Path(out)
    if report:  # a file of the user's under a report's name: refused before the sweep
        from passivearm.outdir import check_outputs
        from passivearm.robustness.report import REPORT_FILES

        check_outputs(out, REPORT_FILES)
    chunks = plan_chunks(spec)
    store = ChunkStore(out)
    results = {}
    for c in chunks:
        d = store.load(c.key, c)
        if d is not None:
            results[c.key] = d
    todo = sorted((c for c in chunks if c.key not in results), key=chunk_cost, reverse=True)
    stored = len(chunks) - len(todo)
    bar = Progress(len(chunks), stored, progress)
    timings: dict = {}

    def finish(c, data):
        store.save(c.key, data, c.config())
        results[c.key] = data
        bar.step()
        if on_chunk is not None:
            on_chunk(bar.done, bar.total)

    if todo and scheduler is None and workers == 0:
        timings["warm"] = warm()
        timings["startup"] = time.perf_counter() - t0
        bar.start()
        for c in todo:
            finish(c, run_chunk(c))
        timings["compute"] = time.perf_counter() - t0 - timings["startup"]
    elif todo:
        _run_dask(todo, finish, bar, workers, scheduler, connect_timeout, stall_timeout,
                  timings, t0)
    else:
        bar.start()
    if todo:
        costs = [float(results[c.key]["cpu_s"]) for c in todo]
        timings["chunk_cpu"] = float(np.sum(costs))
        timings["largest_chunk_cpu"] = float(np.max(costs))
        timings["makespan_cpu"] = {w: makespan(costs, w) for w in (1, 2, 4)}
    res = SweepResult(spec, [r for c in chunks for r in _rows(c, results[c.key])], out,
                      computed=len(todo), stored=stored)
    res.scores = scores(res.rows)
    res.wall = time.perf_counter() - t0
    res.timings = timings
    if report:
        from passivearm.robustness.report import write_report

        t1 = time.perf_counter()
        timings["report"] = 0.0
        res.files = write_report(res)
        timings["report"] = time.perf_counter() - t1
        res.wall = time.perf_counter() - t0
    return res


def on_one_thread(fn, *args):
    """``fn(*args)`` with numba's thread count 1 in the calling thread (module doc): what a
    Dask worker runs for each task. ``numba.set_num_threads`` works whenever it is called (it
    masks the launched pool, it does not resize it), unlike ``NUMBA_NUM_THREADS``."""
    import numba

    numba.set_num_threads(1)
    return fn(*args)


def _warm_workers(client, timeout):
    """Load the compiled kernels on every worker (:func:`warm`): on one worker first (which
    compiles them into the shared cache if it is empty), then on the others at once. Returns
    the longest loading time, s."""
    ws = sorted(client.scheduler_info()["workers"])
    out = [0.0]
    for group in (ws[:1], ws[1:]):
        futs = [client.submit(on_one_thread, warm, key=f"robustness-warm-{w}", workers=[w],
                              pure=False, allow_other_workers=False) for w in group]
        try:
            out += [f.result(timeout=timeout) for f in futs]
        except TimeoutError:
            raise ConfigError(f"the workers did not load the compiled kernels within "
                              f"{timeout:g} s; check the workers' logs") from None
    return max(out)


def _run_dask(todo, finish, bar, workers, scheduler, connect_timeout, stall_timeout, timings,
              t0):
    client, cluster = _client(workers, scheduler, connect_timeout)
    try:
        timings["warm"] = _warm_workers(client, stall_timeout)
        timings["startup"] = time.perf_counter() - t0
        bar.start()
        by_key = {}
        futures = []
        for c in todo:
            f = client.submit(on_one_thread, run_chunk, c, key=f"robustness-chunk-{c.key}",
                              pure=False, priority=int(chunk_cost(c) * 1000), retries=2)
            by_key[f.key] = c
            futures.append(f)
        pending = set(futures)
        arrived: queue.Queue = queue.Queue()
        for f in futures:  # woken when a chunk finishes (no polling)
            f.add_done_callback(arrived.put)
        while pending:
            try:
                f = arrived.get(timeout=stall_timeout)
            except queue.Empty:
                raise ConfigError(f"no chunk finished in {stall_timeout:g} s; the chunks "
                                  "finished so far are stored: rerun to resume") from None
            if f in pending:
                pending.discard(f)
                finish(by_key[f.key], f.result(timeout=60))
        timings["compute"] = time.perf_counter() - t0 - timings["startup"]
        del futures
    finally:
        close_cluster(client, cluster)


def makespan(costs, workers: int) -> float:
    """The time w identical workers take to run tasks of these costs handed out in this order
    to whichever worker is free first (the scheduling of :func:`run_sweep`, which submits the
    most expensive first): the quiet-machine compute time estimated from measured CPU
    times."""
    import heapq

    free = [0.0] * max(1, int(workers))
    for c in costs:
        heapq.heapreplace(free, free[0] + c)
    return max(free)


def scores(rows) -> dict:
    """{controller: fraction of its perturbed rollouts (not nominal, not the workspace map)
    that passed}."""
    out = {}
    for c in dict.fromkeys(r["controller"] for r in rows):
        rs = [r for r in rows if r["controller"] == c
              and r["perturbation"] not in ("nominal", "workspace")]
        out[c] = float(np.mean([r["success"] for r in rs])) if rs else math.nan
    return out


__all__ = ["Progress", "SweepResult", "chunk_cost", "makespan", "plan_chunks", "run_sweep",
           "scores"]

