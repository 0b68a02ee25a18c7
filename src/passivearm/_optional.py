"""Optional dependencies: one place that imports them and says which extra to install.

    mujoco = require("mujoco", "models", "loading an MJCF file")

returns the module, or raises :class:`~passivearm.errors.MissingDependencyError` with one
line naming the extra, for example

    loading an MJCF file needs the 'models' extra: python3 -m pip install 'passivearm[models]'

The CLI prints that line and exits with status 2 (``passivearm.cli.main``), like every other
:class:`~passivearm.errors.PassiveArmError`. Heavy engines stay optional: ``import
passivearm`` and the planar arms need none of them.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from passivearm.errors import MissingDependencyError

#: import name -> (extra that installs it, package name a user would pip install)
EXTRAS: dict[str, tuple[str, str]] = {
    "mujoco": ("models", "mujoco"),
    "pinocchio": ("models", "pin"),
    "playwright": ("test", "playwright"),
    "casadi": ("codegen", "casadi"),
    "cffi": ("codegen", "cffi"),
    "imageio": ("viz", "imageio"),
    "imageio_ffmpeg": ("viz", "imageio-ffmpeg"),
    "can": ("hardware", "python-can"),
}


def install_hint(extra: str) -> str:
    """The command that installs ``extra``: ``python3 -m pip install 'passivearm[extra]'``."""
    return f"python3 -m pip install 'passivearm[{extra}]'"


def require(module: str, extra: str | None = None, what: str | None = None) -> ModuleType:
    """``importlib.import_module(module)``, or one line naming the extra to install.

    Parameters
    ----------
    module : import name (``"mujoco"``, ``"pinocchio"``, ``"casadi"``, ...).
    extra : the passivearm extra that installs it; default from :data:`EXTRAS`.
    what : what needs it, as the user called it, the subject of "... needs the extra"
        (``"passivearm crosscheck"``, ``"loading a URDF file"``); default the module name.

    Raises
    ------
    MissingDependencyError
        The module (or one of its own dependencies) cannot be imported.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if isinstance(exc, MissingDependencyError):
            raise
        extra = extra or EXTRAS.get(module.split(".")[0], ("models", module))[0]
        what = what or module
        detail = ""
        missing = getattr(exc, "name", None)
        if missing and missing.split(".")[0] != module.split(".")[0]:
            detail = f" ({module} cannot import {missing})"
        raise MissingDependencyError(
            f"{what} needs the '{extra}' extra{detail}: {install_hint(extra)}",
            module=module, extra=extra) from None


def local_cluster(workers: int, what: str, connect_timeout: float = 60.0):
    """(client, cluster): a Dask ``LocalCluster`` of ``workers`` processes, one thread each
    (numerical libraries told to use one thread), reachable only on 127.0.0.1, no dashboard.

    The workers log only at CRITICAL. Closing a cluster races with the workers' heartbeats:
    a heartbeat in flight when the scheduler's connections close is logged by the worker at
    ERROR with a traceback (``Failed to communicate with scheduler during heartbeat``, dask
    distributed issue 7105), after every result has arrived. What a user needs from a worker
    still reaches them: a task's exception is raised by ``future.result()`` in this process,
    and a lost worker ends the run with Dask's ``KilledWorker``.

    Close with :func:`close_cluster`. Raises :class:`MissingDependencyError` naming the
    ``robust`` extra without Dask.
    """
    import logging

    distributed = require("distributed", "robust", what)
    cluster = distributed.LocalCluster(
        n_workers=int(workers), threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None, silence_logs=logging.CRITICAL,
        env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
    try:
        client = distributed.Client(cluster, timeout=connect_timeout, set_as_default=False)
    except BaseException:
        cluster.close(timeout=30)
        raise
    return client, cluster


def close_cluster(client, cluster=None) -> None:
    """Close ``client``, then ``cluster`` (if one was started here), each within 30 s."""
    try:
        client.close(timeout=30)
    finally:
        if cluster is not None:
            cluster.close(timeout=30)
