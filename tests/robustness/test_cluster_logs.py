"""The local Dask cluster's workers print nothing below CRITICAL.

Closing a LocalCluster races with the workers' heartbeats: a heartbeat in flight when the
scheduler closes is logged by the worker at ERROR with a traceback, after every result has
arrived (CI saw it under `passivearm robustness`; the docs-block test fails a document whose
run prints a traceback). The race cannot be provoked on demand, so the test logs the same
record in a worker and reads the worker's stderr (inherited file descriptor 2).
"""

import logging
import time

import pytest

from passivearm._optional import close_cluster, local_cluster

pytest.importorskip("distributed")

HEARTBEAT = "Failed to communicate with scheduler during heartbeat."


def _log(level):
    logging.getLogger("distributed.worker").log(level, HEARTBEAT + " (test %d)", level)
    return level


def test_a_workers_shutdown_error_does_not_reach_stderr_but_critical_does(capfd):
    client, cluster = local_cluster(1, "the test")
    try:
        assert client.submit(_log, logging.ERROR, pure=False).result(timeout=60) == 40
        assert client.submit(_log, logging.CRITICAL, pure=False).result(timeout=60) == 50
        time.sleep(0.5)  # the worker process's stderr reaches the descriptor
    finally:
        close_cluster(client, cluster)
    err = capfd.readouterr().err
    assert f"{HEARTBEAT} (test 50)" in err  # the capture sees the worker's log
    assert f"{HEARTBEAT} (test 40)" not in err
