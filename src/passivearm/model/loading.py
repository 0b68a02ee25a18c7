"""``passivearm.load``: one entry point for arm files, the loader chosen by file type.

==================  ==================================================================
``.urdf``           :func:`~passivearm.model.urdf.load_urdf` (Pinocchio's dynamics)
``.xml``, ``.mjcf``  :func:`~passivearm.model.mjcf.load_mjcf` (MuJoCo's dynamics)
other / XML text    by the root element: ``<robot>`` URDF, ``<mujoco>`` MJCF
==================  ==================================================================

``engine="pinocchio"`` or ``engine="mujoco"`` forces the engine: a URDF with
``engine="mujoco"`` is imported by MuJoCo's URDF importer (:meth:`UrdfArm.to_mujoco`), so
M and b are MuJoCo's. Pinocchio reads URDF only here; an MJCF file with
``engine="pinocchio"`` is refused.
"""

from __future__ import annotations

import warnings

from passivearm.errors import ConfigError, ModelFileError
from passivearm.model.files import file_kind

ENGINES = ("pinocchio", "mujoco")


def load(source, *, passive=None, engine: str | None = None, **kwargs):
    """An :class:`~passivearm.model.base.Arm` from a URDF or MJCF file (module doc).

    Parameters
    ----------
    source : path of a ``.urdf``, ``.xml`` or ``.mjcf`` file, or the XML text.
    passive : joint names (or indices) without a motor; default the file's.
    engine : ``None`` (by file type), ``"pinocchio"`` or ``"mujoco"``.
    **kwargs : passed to the loader (``brakes``, ``torque_limit``, ``armature``,
        ``damping``, ``friction``; ``gravity`` for URDF on Pinocchio).

    Returns
    -------
    UrdfArm (Pinocchio) or MjcfArm (MuJoCo).

    Raises
    ------
    ModelFileError
        Missing or unsupported file; an MJCF file with ``engine="pinocchio"``.
    ConfigError
        An unknown engine.
    MissingDependencyError
        Pinocchio or MuJoCo is not installed (the message names the extra).
    """
    if engine is not None and engine not in ENGINES:
        raise ConfigError(f"engine must be one of {list(ENGINES)} or None, got {engine!r}")
    kind = file_kind(source)
    if engine is None:
        engine = "pinocchio" if kind == "urdf" else "mujoco"
    if engine == "pinocchio":
        if kind != "urdf":
            raise ModelFileError(f"{source}: an MJCF file runs on MuJoCo; give engine='mujoco' "
                                 "(or None), or a URDF file for Pinocchio")
        from passivearm.model.urdf import load_urdf

        return load_urdf(source, passive=passive, **kwargs)
    from passivearm.model.mjcf import URDFThroughMuJoCoWarning, load_mjcf

    with warnings.catch_warnings():
        # asked for explicitly: no warning that the URDF goes through MuJoCo's importer
        warnings.simplefilter("ignore", URDFThroughMuJoCoWarning)
        return load_mjcf(source, passive=passive, **kwargs)
