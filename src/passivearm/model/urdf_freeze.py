"""Joints removed from a URDF arm at fixed values (``load_urdf(..., freeze=...)``): which
joints (a ``<mimic>`` follows its frozen leader), the URDF text with them made fixed (for
MuJoCo's importer) and Pinocchio's reduced model (for the arm), the same reduced arm both
ways (cross-checked).
"""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping

import numpy as np

from passivearm._optional import require
from passivearm.errors import ConfigError, NonFiniteError, UnknownNameError


def _pinocchio():
    return require("pinocchio", "models", "freezing URDF joints (Pinocchio)")


def frozen_values(root: ET.Element, freeze, label: str) -> dict[str, float]:
    """{joint: value} of the joints to remove: ``freeze`` plus every ``<mimic>`` joint whose
    leader is frozen (value multiplier * leader + offset). UnknownNameError for a name that is
    not a moving joint of the file."""
    if not freeze:
        return {}
    if not isinstance(freeze, Mapping):
        raise ConfigError(f"freeze takes a mapping joint name -> value, e.g. "
                          f"{{'finger_joint1': 0.0}}, got {freeze!r} ({label})")
    moving = {j.get("name"): j for j in root.findall("joint")
              if j.get("type") in ("revolute", "continuous", "prismatic")}
    out = {}
    for jn, v in freeze.items():
        if jn not in moving:
            raise UnknownNameError(f"freeze: {jn!r} is not a moving joint of {label}; moving "
                                   f"joints are {list(moving)}")
        v = float(v)
        if not math.isfinite(v):
            raise NonFiniteError(f"freeze: the value of {jn!r} must be finite, got {v}")
        out[jn] = v
    changed = True
    while changed:  # mimic chains follow their frozen leaders
        changed = False
        for jn, j in moving.items():
            mim = j.find("mimic")
            if jn in out or mim is None or mim.get("joint") not in out:
                continue
            out[jn] = (float(mim.get("multiplier", 1.0)) * out[mim.get("joint")]
                       + float(mim.get("offset", 0.0)))
            changed = True
    return out


def _vec(text, default):
    return np.array([float(x) for x in text.split()]) if text else np.array(default, float)


def freeze_text(root: ET.Element, frozen: Mapping, label: str) -> str:
    """The URDF text with each frozen joint made ``fixed``, its ``<origin>`` composed with the
    joint's motion at the frozen value (rotation about, or translation along, ``<axis>``), and
    its ``<limit>``, ``<dynamics>``, ``<mimic>`` removed: the same reduced arm for MuJoCo's
    importer as Pinocchio's ``buildReducedModel`` gives (cross-checked)."""
    pin = _pinocchio()
    root = copy.deepcopy(root)
    for j in root.findall("joint"):
        jn = j.get("name")
        if jn not in frozen:
            continue
        v = float(frozen[jn])
        org = j.find("origin")
        xyz = _vec(None if org is None else org.get("xyz"), [0, 0, 0])
        rpy = _vec(None if org is None else org.get("rpy"), [0, 0, 0])
        ax = j.find("axis")
        axis = _vec(None if ax is None else ax.get("xyz"), [1, 0, 0])
        axis = axis / np.linalg.norm(axis)
        R0 = pin.rpy.rpyToMatrix(*rpy)
        if j.get("type") == "prismatic":
            R, p = R0, xyz + R0 @ (axis * v)
        else:
            R, p = R0 @ pin.AngleAxis(v, axis).matrix(), xyz
        for el in list(j):
            if el.tag in ("origin", "axis", "limit", "dynamics", "mimic", "safety_controller",
                          "calibration"):
                j.remove(el)
        ET.SubElement(j, "origin", xyz=" ".join(f"{x:.17g}" for x in p),
                      rpy=" ".join(f"{x:.17g}" for x in pin.rpy.matrixToRpy(R)))
        j.set("type", "fixed")
    for block in root.findall("passivearm"):
        for el in list(block):
            if el.get("name") in frozen:
                raise ConfigError(f"{label}: joint {el.get('name')!r} is frozen and also "
                                  f"named in the <passivearm> block; do one or the other")
    return ET.tostring(root, encoding="unicode")


def reduced_model(text: str, frozen: Mapping):
    """Pinocchio's ``buildReducedModel`` of the URDF ``text`` (its ``<mimic>`` tags ignored:
    every joint independent) with the ``frozen`` joints locked at their values."""
    pin = _pinocchio()
    root = ET.fromstring(text)
    for j in root.findall("joint"):
        for el in j.findall("mimic"):
            j.remove(el)
    full = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    qref = pin.neutral(full)
    ids = []
    for jn, v in frozen.items():
        jid = full.getJointId(jn)
        jm = full.joints[jid]
        if jm.nq == 2:  # continuous: (cos, sin)
            qref[jm.idx_q], qref[jm.idx_q + 1] = math.cos(v), math.sin(v)
        else:
            qref[jm.idx_q] = v
        ids.append(jid)
    return pin.buildReducedModel(full, sorted(ids), qref)
