"""A batch split into chunks over the cores by Python threads running a compiled range
kernel that releases the GIL (``njit(nogil=True)``): the hardware-effects batch
(:func:`passivearm.kernels.hw.hw_batch_kernel`).

    for c in 0 .. nch - 1, on numba.get_num_threads() threads at once:
        call(c, lo_c, hi_c),     lo_c = c m // nch,   hi_c = (c + 1) m // nch

so that chunk c covers items lo_c .. hi_c - 1 of m, every item once; ``call`` runs the range
kernel on chunk c's own scratch, and the chunks write disjoint outputs. A numba ``prange``
loop over the chunks compiled 25 s of parfor on top of the 22 s hardware rollout kernel, on
first use, also where one thread runs (the robustness sweeps' workers); this costs nothing
to compile. It scales less well: 1,000 ideal rollouts x 3 s took 0.245 s on 2 cores under
prange and 0.317 s on these threads (interleaved, same process; both 0.48 s on one), so the
ideal batches, grids and law batches, whose throughput the benchmarks hold to targets, keep
prange (kernels.batch, kernels.rollout). The thread count is numba's
(``NUMBA_NUM_THREADS``, ``numba.set_num_threads``).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numba

#: (process id, worker count) -> pool: a process forked after a pool started has none of its
#: threads (its copy would queue the chunks forever), so it makes its own
_POOLS: dict[tuple[int, int], ThreadPoolExecutor] = {}
_LOCK = threading.Lock()


def _pool(threads: int) -> ThreadPoolExecutor:
    key = (os.getpid(), threads)
    with _LOCK:
        pool = _POOLS.get(key)
        if pool is None:
            pool = _POOLS[key] = ThreadPoolExecutor(
                max_workers=threads, thread_name_prefix="passivearm-chunk")
        return pool


def chunk_bounds(m: int, nch: int) -> list[tuple[int, int, int]]:
    """(c, lo_c, hi_c) of the nch chunks of m items (module doc)."""
    return [(c, c * m // nch, (c + 1) * m // nch) for c in range(nch)]


def run_chunks(call: Callable[[int, int, int], object], m: int, nch: int) -> None:
    """``call(c, lo, hi)`` for every chunk of m items in nch (module doc) on
    numba.get_num_threads() threads, the calling thread one of them: thread t takes chunks
    t, t + threads, ... (a fixed share, as numba's prange schedules its iterations: a queue
    of chunks handed out one by one scaled worse). Returns when every chunk is done and
    re-raises the first error."""
    bounds = chunk_bounds(m, nch)
    threads = min(nch, numba.get_num_threads())

    def share(t):
        for b in bounds[t::threads]:
            call(*b)

    if threads <= 1:
        share(0)
        return
    pool = _pool(threads - 1)
    futures = [pool.submit(share, t) for t in range(1, threads)]
    try:
        share(0)
    finally:
        for f in futures:
            f.result()


__all__ = ["chunk_bounds", "run_chunks"]
