"""kernels.threads: every item of a batch in exactly one chunk, on several threads, and a
chunk's error reaches the caller."""

import threading

import numba
import pytest

from passivearm.kernels.threads import chunk_bounds, run_chunks


@pytest.mark.parametrize("m,nch", [(0, 1), (1, 1), (7, 3), (100, 16), (5, 8)])
def test_chunks_cover_every_item_once(m, nch):
    seen = []
    names = set()
    lock = threading.Lock()

    def call(c, lo, hi):
        with lock:
            seen.extend(range(lo, hi))
            names.add(threading.current_thread().name)

    run_chunks(call, m, nch)
    assert sorted(seen) == list(range(m))
    assert [b[0] for b in chunk_bounds(m, nch)] == list(range(nch))
    if nch > 1 and m >= nch and numba.get_num_threads() > 1:
        assert len(names) > 1  # not all on the calling thread


def test_an_error_in_a_chunk_is_raised_after_every_chunk_ends():
    done = []

    def call(c, lo, hi):
        if c == 3:
            raise ValueError("chunk 3")
        done.append(c)

    with pytest.raises(ValueError, match="chunk 3"):
        run_chunks(call, 40, 8)
    assert 3 not in done


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs os.fork")
def test_a_forked_process_runs_its_chunks():
    """A child forked after the pool started has none of its threads: it must make its own
    (a copy of the parent's would queue the chunks forever)."""
    import multiprocessing as mp

    run_chunks(lambda c, lo, hi: None, 8, 4)  # the parent's pool exists
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_child, args=(q,))
    p.start()
    p.join(60)
    alive = p.is_alive()
    if alive:
        p.kill()
    assert not alive, "the forked child hung in run_chunks"
    assert q.get(timeout=5) == list(range(50))


def _child(q):
    seen = []
    lock = threading.Lock()

    def call(c, lo, hi):
        with lock:
            seen.extend(range(lo, hi))

    run_chunks(call, 50, 6)
    q.put(sorted(seen))
