"""Arm files: a planar arm as TOML (the keys of a scenario's ``[arm]`` table with
``model = "planar"``, docs/scenario.md), a URDF arm as URDF. :func:`arm_text` gives a file's
text (``passivearm.ident.save_arm`` writes it), :func:`load_arm` reads one back (what
``passivearm identify`` writes, and what a scenario's ``arm.file`` and the controller load).
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from passivearm._files import read_toml
from passivearm.errors import ConfigError, ModelFileError
from passivearm.model.loading import load
from passivearm.model.planar import PlanarArm, paper_arm
from passivearm.safetext import check_names


def _toml_value(v) -> str:
    if isinstance(v, str):  # a JSON string is a TOML basic string (every escape valid)
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    x = float(v)
    return '"inf"' if math.isinf(x) else repr(x)


def planar_arm_table(arm) -> dict:
    """The ``[arm]`` table (model = "planar") that rebuilds a PlanarArm exactly."""
    act = arm.actuation
    t = {"model": "planar", **{k: v.tolist() for k, v in arm.parameters().items()},
         "gravity": arm.gravity.tolist(), "joint_names": list(arm.joint_names),
         "passive": [arm.joint_names[i] for i in act.passive],
         "brakes": [arm.joint_names[i] for i in act.brakes]}
    if any(math.isfinite(x) for x in act.torque_limit):
        t["torque_limit"] = list(act.torque_limit)
    return t


def arm_text(arm) -> tuple[str, str]:
    """(suffix, text) of the arm file of ``arm``: ``.toml`` (an ``[arm]`` table) for a planar
    arm, ``.urdf`` for a URDF arm."""
    if isinstance(arm, PlanarArm):
        lines = [f"# {getattr(arm, 'name', 'arm')}: passivearm planar arm file", "[arm]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in planar_arm_table(arm).items()]
        return ".toml", "\n".join(lines) + "\n"
    if hasattr(arm, "_model") and hasattr(arm, "armature"):
        return ".urdf", urdf_text(arm)
    raise ConfigError(f"cannot write a {type(arm).__name__} as an arm file; planar and URDF "
                      "arms only")


_PLANAR_KEYS = ("model", "masses", "lengths", "com", "inertia", "rotor_inertia", "viscous",
                "coulomb", "coulomb_velocity", "gravity", "joint_names", "passive", "brakes",
                "torque_limit", "name")


def arm_from_table(table: dict, where: str = "arm file"):
    """A PlanarArm from an ``[arm]`` table with model = "planar" (or "paper" with the paper
    arm's overrides); ModelFileError for unknown keys, ModelError for bad values."""
    if not isinstance(table, dict):
        raise ModelFileError(f"{where}: [arm] must be a table")
    unknown = [k for k in table if k not in _PLANAR_KEYS]
    if unknown:
        raise ModelFileError(f"{where}: unknown key arm.{unknown[0]}; allowed: "
                             f"{', '.join(_PLANAR_KEYS)}")
    for k in ("joint_names", "passive", "brakes", "name"):
        v = table.get(k)
        check_names([x for x in (v if isinstance(v, list) else [v]) if isinstance(x, str)],
                    f"arm.{k} entry" if k != "name" else "arm.name", where)
    kw: dict[str, Any] = {k: ([math.inf if x == "inf" else x for x in v] if isinstance(v, list)
              else (math.inf if v == "inf" else v)) for k, v in table.items()}
    model = kw.pop("model", "planar")
    if model == "paper":
        return paper_arm(**kw)
    if model != "planar":
        raise ModelFileError(f"{where}: arm.model = {model!r}: 'planar' or 'paper'")
    try:
        masses, lengths = kw.pop("masses"), kw.pop("lengths")
    except KeyError as e:
        raise ModelFileError(f"{where}: arm.{e.args[0]} is required") from None
    if "passive" not in kw:
        raise ModelFileError(f"{where}: arm.passive is required (the passive joints)")
    return PlanarArm(masses, lengths, **kw)


def load_arm(path, **kwargs):
    """Read an arm file: ``.toml`` (an ``[arm]`` table, :func:`arm_from_table`) or a URDF /
    MJCF file (:func:`passivearm.load`; ``kwargs`` go to its loader)."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"arm file {path} does not exist")
    if path.suffix == ".toml":
        cfg = read_toml(path, "arm file", "arm", error=ModelFileError)
        if "arm" not in cfg:
            raise ModelFileError(f"{path.name}: no [arm] table")
        return arm_from_table(cfg["arm"], path.name)
    if path.suffix in (".urdf", ".xml", ".mjcf"):
        return load(path, **kwargs)  # the loader by file type; engines imported on use
    raise ConfigError(f"arm file {path.name}: expected .toml, .urdf or .xml (MJCF)")


def _link_of(joint, tag: str) -> str:
    """The link a URDF joint's ``<parent>`` or ``<child>`` names; ModelFileError if none."""
    el = joint.find(tag)
    link = None if el is None else el.get("link")
    if link is None:
        raise ModelFileError(f"URDF joint {joint.get('name')!r} has no <{tag} link=...>; give "
                             "every joint its parent and child links")
    return link


def urdf_text(arm) -> str:
    """The URDF of a URDF arm with its current inertial parameters: the source file's text
    with each moving joint's child link given the body's inertia (Pinocchio's, which merges
    the links fixed to it; those links' own ``<inertial>`` are removed), and the joints'
    ``<dynamics damping friction>`` set. The armature goes into the ``<passivearm>`` block."""
    text = getattr(arm, "_text", None)
    if not text:
        raise ConfigError("this URDF arm has no source text to write back; load it with "
                          "passivearm.model.urdf.load_urdf from a file")
    root = ET.fromstring(text)
    links = {ln.get("name"): ln for ln in root.findall("link")}
    joints = root.findall("joint")
    children: dict[str, list] = {}
    for j in joints:
        children.setdefault(_link_of(j, "parent"), []).append(j)
    model = arm._model
    for k, jn in enumerate(arm.joint_names):
        j = next(x for x in joints if x.get("name") == jn)
        child = _link_of(j, "child")
        I = model.inertias[model.getJointId(jn)]
        link = links[child]
        old = link.find("inertial")
        if old is not None:
            link.remove(old)
        inert = ET.SubElement(link, "inertial")
        c = np.asarray(I.lever, float)
        ET.SubElement(inert, "origin", xyz=" ".join(f"{x:.12g}" for x in c), rpy="0 0 0")
        ET.SubElement(inert, "mass", value=f"{float(I.mass):.12g}")
        Ic = np.asarray(I.inertia, float)
        ET.SubElement(inert, "inertia", ixx=f"{Ic[0, 0]:.12g}", ixy=f"{Ic[0, 1]:.12g}",
                      ixz=f"{Ic[0, 2]:.12g}", iyy=f"{Ic[1, 1]:.12g}", iyz=f"{Ic[1, 2]:.12g}",
                      izz=f"{Ic[2, 2]:.12g}")
        stack = [child]
        while stack:  # links fixed below the child: merged into the body by Pinocchio
            for cj in children.get(stack.pop(), []):
                if cj.get("type") == "fixed":
                    name = _link_of(cj, "child")
                    sub = links[name]
                    si = sub.find("inertial")
                    if si is not None:
                        sub.remove(si)
                    stack.append(name)
        dyn = j.find("dynamics")
        if dyn is None:
            dyn = ET.SubElement(j, "dynamics")
        dyn.set("damping", f"{float(arm.damping[k]):.12g}")
        dyn.set("friction", f"{float(arm.friction[k]):.12g}")
    ext = root.find("passivearm")
    if ext is None:
        ext = ET.SubElement(root, "passivearm")
    for k, jn in enumerate(arm.joint_names):
        el = next((e for e in ext.findall("joint") if e.get("name") == jn), None)
        if el is None:
            el = ET.SubElement(ext, "joint", name=jn)
        el.set("armature", f"{float(arm.armature[k]):.12g}")
        el.set("passive", "true" if k in arm.actuation.passive else "false")
        el.set("brake", "true" if k in arm.actuation.brakes else "false")
    return ET.tostring(root, encoding="unicode")
