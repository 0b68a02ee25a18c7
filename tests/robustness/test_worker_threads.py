"""A Dask worker's numba threads are set in each task's thread (numba.set_num_threads), never
through NUMBA_NUM_THREADS in the worker's environment: Dask sets ``env=`` after the worker
process has started, and where numba was loaded by then its next compilation (every one with
an empty cache) raised "Cannot set NUMBA_NUM_THREADS to a different value". The cold sweep
itself runs in .ci/run (minutes: the kernels compile)."""

import numba
import pytest

pytest.importorskip("distributed")

from passivearm.robustness import run  # noqa: E402


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="numba has one thread here")
def test_a_task_runs_on_one_numba_thread_and_returns_what_it_computes():
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)  # all of them, then the task
        assert run.on_one_thread(lambda a, b: (a + b, numba.get_num_threads()), 2, 3) == (5, 1)
    finally:
        numba.set_num_threads(before)


def test_the_local_cluster_sets_no_numba_thread_count_in_the_workers_environment(monkeypatch):
    import distributed

    seen = {}

    class Stop(Exception):
        pass

    def cluster(**kwargs):
        seen.update(kwargs)
        raise Stop

    monkeypatch.setattr(distributed, "LocalCluster", cluster)
    with pytest.raises(Stop):
        run._client(2, None, 1.0)
    assert seen["n_workers"] == 2 and seen["threads_per_worker"] == 1
    assert "NUMBA_NUM_THREADS" not in seen.get("env", {})


def test_every_task_is_submitted_through_one_thread(monkeypatch):
    submitted = []

    class Client:
        def scheduler_info(self):
            return {"workers": {"w1": {}, "w2": {}}}

        def submit(self, fn, *args, **kwargs):
            submitted.append((fn, args[0] if args else None))

            class Done:
                def result(self, timeout=None):
                    return 0.0
            return Done()

    run._warm_workers(Client(), 1.0)
    assert submitted and all(fn is run.on_one_thread and a is run.warm for fn, a in submitted)
