"""Arm files: a planar arm as TOML (the keys of a scenario's ``[arm]`` table with
``model = "planar"``, docs/scenario.md), a URDF arm as URDF. ``save_arm`` writes one,
``load_arm`` reads one back (what ``passivearm identify`` writes, and what a scenario's
``arm.file`` and the controller load).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from passivearm.errors import ConfigError, ModelFileError


def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    x = float(v)
    return '"inf"' if math.isinf(x) else repr(x)


def planar_arm_table(arm) -> dict:
    """The ``[arm]`` table (model = "planar") that rebuilds a PlanarArm exactly."""
    from passivearm.model.planar import (
        COM,
        COULOMB,
        COULOMB_VEL,
        INERTIA,
        LENGTH,
        MASS,
        ROTOR,
        VISCOUS,
    )

    P = arm.params
    act = arm.actuation
    t = {"model": "planar", "masses": P[:, MASS].tolist(), "lengths": P[:, LENGTH].tolist(),
         "com": P[:, COM].tolist(), "inertia": P[:, INERTIA].tolist(),
         "rotor_inertia": P[:, ROTOR].tolist(), "viscous": P[:, VISCOUS].tolist(),
         "coulomb": P[:, COULOMB].tolist(), "coulomb_velocity": P[:, COULOMB_VEL].tolist(),
         "gravity": arm.gravity.tolist(), "joint_names": list(arm.joint_names),
         "passive": [arm.joint_names[i] for i in act.passive],
         "brakes": [arm.joint_names[i] for i in act.brakes]}
    if any(math.isfinite(x) for x in act.torque_limit):
        t["torque_limit"] = list(act.torque_limit)
    return t


def save_arm(arm, path) -> Path:
    """Write ``arm`` to ``path``: TOML (an ``[arm]`` table) for a planar arm, URDF for a URDF
    arm. Written atomically."""
    from passivearm.model.planar import PlanarArm
    from passivearm.sim.result import atomic_write

    path = Path(path)
    if isinstance(arm, PlanarArm):
        lines = [f"# {getattr(arm, 'name', 'arm')}: passivearm planar arm file", "[arm]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in planar_arm_table(arm).items()]
        text = "\n".join(lines) + "\n"
    elif hasattr(arm, "urdf_text"):
        text = arm.urdf_text()
    else:
        raise ConfigError(f"cannot write a {type(arm).__name__} as an arm file; planar and "
                          "URDF arms only")
    atomic_write(path, lambda f: f.write(text))
    return path


def load_arm(path, **kwargs):
    """Read an arm file: ``.toml`` (an ``[arm]`` table, model = "planar" or "paper") or a
    URDF/MJCF file (``kwargs`` go to :func:`passivearm.model.urdf.load_urdf` /
    :func:`~passivearm.model.mjcf.load_mjcf`)."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"arm file {path} does not exist")
    if path.suffix == ".toml":
        try:
            with open(path, "rb") as f:
                cfg = tomllib.load(f)
        except tomllib.TOMLDecodeError as e:
            raise ModelFileError(f"{path.name}: not valid TOML: {e}") from None
        if "arm" not in cfg:
            raise ModelFileError(f"{path.name}: no [arm] table")
        from passivearm.scenario import build_arm

        return build_arm(path.name, cfg["arm"], path.parent)
    if path.suffix == ".urdf":
        from passivearm.model.urdf import load_urdf

        return load_urdf(path, **kwargs)
    if path.suffix == ".xml":
        from passivearm.model.mjcf import load_mjcf

        return load_mjcf(path, **kwargs)
    raise ConfigError(f"arm file {path.name}: expected .toml, .urdf or .xml (MJCF)")


__all__ = ["load_arm", "planar_arm_table", "save_arm"]
