"""Timing helpers: per-call percentiles with ``time.perf_counter_ns``, block timings, and
block timings of several contenders interleaved (round-robin), so that a change of the
machine's speed during the run (this VM's varies by up to 1.5x within minutes) moves every
contender alike and their ratios stay meaningful."""

from __future__ import annotations

import gc
import time

import numpy as np


def per_call(fn, *, reps: int, warmup: int = 200) -> dict:
    """Time ``fn()`` call by call: p50, p99, mean and min in ns (timer overhead included;
    it is reported by :func:`timer_overhead`). Garbage collection is off while timing."""
    for _ in range(warmup):
        fn()
    ts = np.empty(reps, dtype=np.int64)
    clock = time.perf_counter_ns
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for i in range(reps):
            t0 = clock()
            fn()
            ts[i] = clock() - t0
    finally:
        if gc_was:
            gc.enable()
    return {"p50_ns": float(np.percentile(ts, 50)), "p99_ns": float(np.percentile(ts, 99)),
            "mean_ns": float(ts.mean()), "min_ns": float(ts.min()), "reps": int(reps)}


def timer_overhead(reps: int = 20000) -> float:
    """Median ns of an empty timed call."""
    return per_call(lambda: None, reps=reps)["p50_ns"]


def blocks(fn, *, repeats: int, warmup: int = 1) -> dict:
    """Time whole calls of ``fn()`` (seconds): median, min, p99 over ``repeats``."""
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        fn()
        ts.append((time.perf_counter_ns() - t0) * 1e-9)
    a = np.array(ts)
    return {"median_s": float(np.median(a)), "min_s": float(a.min()),
            "p99_s": float(np.percentile(a, 99)), "repeats": int(repeats)}


def interleaved(fns: dict, *, repeats: int, warmup: int = 1) -> dict:
    """:func:`blocks` of every ``fns[name]()``, timed in turn (one call of each per round,
    ``repeats`` rounds): name -> the same summary."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    ts = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter_ns()
            fn()
            ts[name].append((time.perf_counter_ns() - t0) * 1e-9)
    out = {}
    for name, v in ts.items():
        a = np.array(v)
        out[name] = {"median_s": float(np.median(a)), "min_s": float(a.min()),
                     "p99_s": float(np.percentile(a, 99)), "repeats": int(repeats),
                     "interleaved_with": [k for k in fns if k != name]}
    return out
