"""A URDF file as XML, before any engine reads it: the text, the checks on the file's own
values, the ``<passivearm>`` extension block and the joints' declared ranges
(:func:`passivearm.model.urdf.load_urdf` runs them in that order; module doc there).

Nothing here needs Pinocchio: the file is refused with one line naming the element
(:class:`~passivearm.errors.ModelFileError`) before the engine parses it.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np

from passivearm.errors import ModelFileError
from passivearm.model.base import check_inertial, read_model_source

#: the joint types a URDF arm may have (floating, planar and others are refused)
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def read_source(source) -> tuple[str, str]:
    """(xml text, label for messages) from a path or an XML string (see
    :func:`passivearm.model.base.read_model_source`)."""
    text, label, _ = read_model_source(source, "URDF")
    return text, label


def parse_root(text: str, label: str) -> ET.Element:
    """The ``<robot>`` root of the URDF ``text``: ModelFileError for text that is not XML or
    a root of another kind (an MJCF ``<mujoco>`` is pointed to ``load_mjcf``)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelFileError(f"{label} is not valid XML: {exc}") from None
    if root.tag != "robot":
        hint = "; for MJCF use load_mjcf" if root.tag == "mujoco" else ""
        raise ModelFileError(f"{label}: the root element is <{root.tag}>, expected <robot>"
                             f"{hint}")
    return root


def check_joints(root: ET.Element, label: str, frozen) -> tuple[list[ET.Element],
                                                                   dict[str, float]]:
    """The ``<joint>`` elements with a type, checked (a supported type, revolute and
    prismatic with their ``<limit>``, no ``<mimic>`` unless frozen), and the motors' limits
    {joint: ``<limit effort>``} where the file gives a positive finite one (N m or N)."""
    elements = [j for j in root.findall("joint") if j.get("type") is not None]
    for j in elements:
        jn, kind = j.get("name"), j.get("type")
        if jn is None:
            raise ModelFileError(f"{label}: a <joint type={kind!r}> has no name; give every "
                                 f"joint a name=\"...\"")
        if kind not in JOINT_TYPES:
            raise ModelFileError(
                f"{label}: joint {jn!r} is {kind}; only revolute, continuous, prismatic and "
                f"fixed joints are supported")
        if kind in ("revolute", "prismatic") and j.find("limit") is None:
            raise ModelFileError(
                f"{label}: joint {jn!r} is {kind} without <limit> (URDF requires lower, upper, "
                f"effort, velocity); add one"
                + (", or make it continuous" if kind == "revolute" else ""))
        mimic = j.find("mimic")
        if mimic is not None and jn not in frozen:
            lead = mimic.get("joint")
            raise ModelFileError(
                f"{label}: joint {jn!r} is a mimic joint (<mimic joint={lead!r}>); freeze it "
                f"with its leader, e.g. freeze={{{lead!r}: 0.0}} (the mimic follows), or remove "
                f"the <mimic> tag (the joint becomes independent)")
    efforts: dict[str, float] = {}
    for j in elements:
        lim = j.find("limit")
        effort = None if lim is None else lim.get("effort")
        if effort is not None:
            try:
                e = float(effort)
            except ValueError:
                raise ModelFileError(f"{label}: joint {j.get('name')!r}: <limit effort="
                                     f"{effort!r}> is not a number") from None
            if e > 0 and np.isfinite(e):
                efforts[j.get("name", "")] = e  # every joint named (checked above)
    return elements, efforts


def file_joint_data(ext: dict[str, dict[str, str]], names, label: str
                    ) -> tuple[np.ndarray, list[str], list[str]]:
    """From the extension block ``ext`` (:func:`extension`) on the moving joints ``names``:
    (armature (n,) kg m^2, the joints declared passive, the joints declared braked)."""
    base_arm = np.zeros(len(names))
    file_passive, file_brakes = [], []
    for jn, attrs in ext.items():
        i = list(names).index(jn)
        where = f"{label}: <passivearm><joint name={jn!r}>"
        if "armature" in attrs:
            try:
                base_arm[i] = float(attrs["armature"])
            except ValueError:
                raise ModelFileError(f"{where}: armature {attrs['armature']!r} is not a number"
                                     ) from None
            if not (np.isfinite(base_arm[i]) and base_arm[i] >= 0):
                raise ModelFileError(f"{where}: armature {attrs['armature']!r} must be finite "
                                     "and >= 0 (kg m^2)")
        if parse_bool(attrs.get("passive", "false"), where):
            file_passive.append(jn)
        if parse_bool(attrs.get("brake", "false"), where):
            file_brakes.append(jn)
    return base_arm, file_passive, file_brakes


class quiet_stderr:
    """Capture what C++ code (urdfdom's console bridge) writes to file descriptor 2 while the
    block runs; the text is in ``.text`` afterwards (our one-line error quotes it)."""

    _saved: int | None

    def __enter__(self):
        import sys
        import tempfile

        self.text = ""
        try:
            sys.stderr.flush()
            self._tmp = tempfile.TemporaryFile(mode="w+b")
            self._saved = os.dup(2)
            os.dup2(self._tmp.fileno(), 2)
        except (OSError, ValueError):
            self._saved = None
        return self

    def __exit__(self, *exc):
        if self._saved is not None:
            os.dup2(self._saved, 2)
            os.close(self._saved)
            self._tmp.seek(0)
            self.text = self._tmp.read().decode("utf-8", "replace")
            self._tmp.close()
        return False


def floats(text, where: str, count: int) -> np.ndarray:
    try:
        v = np.array([float(x) for x in str(text).split()], dtype=float)
    except ValueError:
        raise ModelFileError(f"{where}: {text!r} is not {count} numbers") from None
    if v.size != count:
        raise ModelFileError(f"{where}: {text!r} must be {count} numbers")
    return v


def check_physical_xml(root, label: str) -> None:
    """Every <inertial> physical (:func:`~passivearm.model.base.check_inertial`), every
    moving joint's axis finite and non-zero, every <dynamics> damping/friction finite and
    >= 0: checked on the file's own values, before Pinocchio merges or reads them."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"link {link.get('name')!r} <inertial>"
        mass_el = inertial.find("mass")
        mass = 0.0
        if mass_el is not None:
            mass = float(floats(mass_el.get("value", "0"), f"{label}: {where} <mass>", 1)[0])
        I = np.zeros((3, 3))
        iel = inertial.find("inertia")
        if iel is not None:
            vals = {}
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                vals[k] = float(floats(iel.get(k, "0"), f"{label}: {where} <inertia {k}>",
                                        1)[0])
            I = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                          [vals["ixy"], vals["iyy"], vals["iyz"]],
                          [vals["ixz"], vals["iyz"], vals["izz"]]])
        check_inertial(label, where, mass, I)
    for j in root.findall("joint"):
        if j.get("type") in (None, "fixed"):
            continue
        where = f"{label}: joint {j.get('name')!r}"
        ax = j.find("axis")
        if ax is not None:
            a = floats(ax.get("xyz", "1 0 0"), f"{where} <axis xyz>", 3)
            if not np.all(np.isfinite(a)) or not np.linalg.norm(a) > 1e-12:
                raise ModelFileError(f"{where}: <axis xyz={ax.get('xyz')!r}> must be a finite "
                                     "non-zero direction, e.g. '0 0 1'")
        dyn = j.find("dynamics")
        if dyn is not None:
            for k in ("damping", "friction"):
                if dyn.get(k) is not None:
                    v = float(floats(dyn.get(k), f"{where} <dynamics {k}>", 1)[0])
                    if not (np.isfinite(v) and v >= 0):
                        raise ModelFileError(f"{where}: <dynamics {k}={dyn.get(k)!r}> must be "
                                             "finite and >= 0")


def parse_bool(value: str, where: str) -> bool:
    v = value.strip().lower()
    if v in _TRUE:
        return True
    if v in _FALSE:
        return False
    raise ModelFileError(f"{where}: expected true or false, got {value!r}")


def extension(root: ET.Element, label: str) -> dict[str, dict[str, str]]:
    """The ``<passivearm><joint name=.. armature=.. passive=.. brake=../></passivearm>``
    block as {joint name: attributes}."""
    out: dict[str, dict[str, str]] = {}
    for block in root.findall("passivearm"):
        for el in block:
            if el.tag != "joint" or "name" not in el.attrib:
                raise ModelFileError(
                    f"{label}: <passivearm> may hold only <joint name=...> elements, got "
                    f"<{el.tag}>")
            out[el.attrib["name"]] = dict(el.attrib)
    return out


def joint_ranges(elements, names) -> np.ndarray:
    """(n, 2) each joint's ``<limit lower upper>`` (rad or m); +-inf for continuous joints
    and absent bounds. Read-only."""
    out = np.tile([-np.inf, np.inf], (len(names), 1))
    by_name = {j.get("name"): j for j in elements}
    for i, jn in enumerate(names):
        j = by_name.get(jn)
        lim = None if j is None else j.find("limit")
        if j is None or j.get("type") == "continuous" or lim is None:
            continue
        for c, key in enumerate(("lower", "upper")):
            try:
                out[i, c] = float(lim.get(key, out[i, c]))
            except ValueError:
                raise ModelFileError(f"joint {jn!r}: <limit {key}={lim.get(key)!r}> is not a "
                                     f"number") from None
    out.flags.writeable = False
    return out
