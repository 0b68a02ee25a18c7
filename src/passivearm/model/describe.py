"""An arm as plain data, so that a saved run can rebuild the arm that made it.

    spec = describe_arm(arm)        # a JSON-serialisable dict
    arm2 = arm_from_spec(spec)      # the same arm: same joints, actuation, parameters

Kinds of spec (key ``"type"``):

``"planar"``  the closed-form :class:`~passivearm.model.planar.PlanarArm`: its packed
              parameter table (masses, lengths, com, inertia, rotor inertia, viscous, Coulomb,
              Coulomb velocity per joint), gravity in the plane, joint names, name.
``"urdf"``    the URDF text (a few kB) and the loader's overrides (armature, damping,
              friction, gravity) as the arm holds them; ``"engine": "mujoco"`` for the MuJoCo
              twin (:meth:`~passivearm.model.urdf.UrdfArm.to_mujoco`). Needs Pinocchio.
``"mjcf"``    the MJCF text and the overrides. Needs MuJoCo.

Every spec also holds the actuation (``passive``, ``brakes`` as joint indices,
``torque_limit`` per motor, N m; ``null`` for no limit) and ``joint_names``. A spec is saved
with every run (:attr:`passivearm.sim.SimResult.arm_spec`); :func:`describe_arm` returns
None for an arm it cannot describe (a user's own :class:`~passivearm.model.base.Arm`
subclass), and such runs are redrawn with an arm given explicitly.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from passivearm.errors import ModelFileError
from passivearm.model.base import Arm
from passivearm.safetext import check_name, check_names

SPEC_VERSION = 1


def _limits(arm):
    return [None if not math.isfinite(x) else float(x) for x in arm.actuation.torque_limit]


def _common(arm) -> dict:
    return {"version": SPEC_VERSION, "name": str(getattr(arm, "name", type(arm).__name__)),
            "joint_names": list(arm.joint_names),
            "passive": list(arm.actuation.passive), "brakes": list(arm.actuation.brakes),
            "torque_limit": _limits(arm)}


def describe_arm(arm) -> dict | None:
    """The spec of ``arm`` (module doc), or None if its class is not one of passivearm's."""
    from passivearm.model.planar import PlanarArm

    if isinstance(arm, PlanarArm):
        return {**_common(arm), "type": "planar", "params": np.asarray(arm.params).tolist(),
                "gravity": np.asarray(arm.gravity).tolist()}
    kind = type(arm).__name__
    if kind == "UrdfArm":
        text = getattr(arm, "_text", None)
        if text is None:
            return None
        return {**_common(arm), "type": "urdf", "text": text, "source": str(arm.source),
                "armature": np.asarray(arm.armature).tolist(),
                "damping": np.asarray(arm.damping).tolist(),
                "friction": np.asarray(arm.friction).tolist(),
                "gravity": np.asarray(arm.gravity).tolist()}
    if kind == "MjcfArm":
        text = getattr(arm, "xml_text", None)
        if text is None:
            from passivearm._files import read_text
            from passivearm.errors import PassiveArmError

            try:
                text = read_text(Path(str(arm.source)), "MJCF file", "model")
            except PassiveArmError:
                return None
        spec = {**_common(arm), "source": str(arm.source),
                "armature": np.asarray(arm.armature).tolist(),
                "damping": np.asarray(arm.damping).tolist(),
                "friction": np.asarray(arm.friction).tolist()}
        if text.lstrip().startswith("<robot") or "<robot" in text[:400]:
            spec.update(type="urdf", engine="mujoco", text=text,
                        gravity=np.asarray(arm.gravity).tolist())
        else:
            spec.update(type="mjcf", text=text)
        return spec
    return None


def _torque(spec):
    tl = spec.get("torque_limit") or []
    return [np.inf if x is None else float(x) for x in tl] or None


def arm_from_spec(spec: dict):
    """Rebuild the arm described by ``spec`` (:func:`describe_arm`).

    Raises :class:`~passivearm.errors.ModelFileError` for a spec of an unknown type or one
    that does not rebuild an arm with the recorded joint names.
    """
    if not isinstance(spec, dict) or "type" not in spec:
        raise ModelFileError("the run file's arm description is missing or malformed; give "
                             "the arm explicitly (--arm MODEL)")
    kind = spec["type"]
    for key in ("joint_names", "passive", "brakes"):
        v = spec.get(key)
        if isinstance(v, (list, tuple)):
            check_names([x for x in v if isinstance(x, str)], f"{key} entry",
                        "the run file's arm description")
    if isinstance(spec.get("name"), str):
        check_name(spec["name"], "arm name", "the run file's arm description")
    if kind == "planar":
        from passivearm.model.planar import PlanarArm

        arm: Arm = PlanarArm.from_table(spec["params"], gravity=spec.get("gravity", (0.0, 0.0)),
                                        passive=spec.get("passive", ()),
                                        brakes=spec.get("brakes", ()), torque_limit=_torque(spec),
                                        joint_names=spec.get("joint_names"),
                                        name=spec.get("name", "planar"))
    elif kind == "urdf":
        from passivearm.model.urdf import load_urdf

        arm = load_urdf(spec["text"], passive=spec.get("passive"), brakes=spec.get("brakes"),
                        torque_limit=_torque(spec), armature=spec.get("armature"),
                        damping=spec.get("damping"), friction=spec.get("friction"),
                        gravity=spec.get("gravity"))
        if spec.get("engine") == "mujoco":
            arm = arm.to_mujoco()
    elif kind == "mjcf":
        from passivearm.model.mjcf import load_mjcf

        arm = load_mjcf(spec["text"], passive=spec.get("passive"), brakes=spec.get("brakes"),
                        torque_limit=_torque(spec), armature=spec.get("armature"),
                        damping=spec.get("damping"), friction=spec.get("friction"))
    else:
        raise ModelFileError(f"unknown arm description type {kind!r} in the run file; give "
                             "the arm explicitly (--arm MODEL)")
    names = spec.get("joint_names")
    if names is not None and list(arm.joint_names) != list(names):
        raise ModelFileError(f"the run file's arm description rebuilds joints "
                             f"{list(arm.joint_names)}, not the recorded {list(names)}")
    return arm
