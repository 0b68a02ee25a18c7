"""Timing helpers: per-call percentiles with ``time.perf_counter_ns`` and block timings."""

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
