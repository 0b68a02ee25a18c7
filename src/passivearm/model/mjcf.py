"""Arms loaded from MJCF, with dynamics and kinematics from MuJoCo.

docs/method.md eq (1) with MuJoCo's own quantities::

    M(q)     = mj_fullM                          (joint and actuator armature included)
    b(q, qd) = qfrc_bias - qfrc_passive + frictionloss tanh(qd / v)

qfrc_bias is RNE at qacc = 0 (Coriolis/centrifugal plus gravity); qfrc_passive holds joint
and actuator damping (-damping qd), joint springs (-stiffness (q - springref)), tendon
springs and dampers, fluid forces and gravity compensation, so all of these are in b.
MuJoCo simulates ``frictionloss`` as a dry-friction constraint; the model used by the
controllers writes it as frictionloss tanh(qd / v), regularised below the velocity threshold
v (``friction_velocity``, default 0.01 rad/s, :mod:`passivearm.model.friction`), so that the
controller does not compensate friction on a resting joint from velocity noise.
Everything the compiler does (``<compiler angle="degree">`` or radian, ``eulerseq``,
``<default>`` classes, ``quat``/``euler``/``axisangle``/``xyaxes``/``zaxis`` orientations,
``fullinertia``/``diaginertia``, inertia from geoms, ``<option gravity>`` and the ``gravity``
flag) is read from the compiled model, so it is MuJoCo's interpretation by construction.

Joints: ``hinge`` (q in rad, tau in N m) and ``slide`` (q in m, tau in N); free and ball
joints raise :class:`~passivearm.errors.ModelFileError`. Joint order is MuJoCo's dof order.

Actuation: ``tau`` is always the generalized force at the joint. A joint is active when an
actuator with a joint transmission (``joint=``) drives it and passive otherwise, unless
``passive=`` says other.

- A *torque motor* (``<motor>``, or ``<general>`` with fixed gain, no bias, no dynamics):
  its joint force is gear * gain * ctrl (``<motor gear="50">``: 50 N m per unit of ctrl);
  :meth:`MjcfArm.ctrl_from_torque` inverts it. Its torque limit at the joint is
  |gear| * min(gain * max|ctrlrange| if ctrllimited, max|forcerange| if forcelimited),
  further capped by the joint's ``actuatorfrcrange``; asymmetric ranges use the smaller
  bound.
- A *servo* (``<position>``, ``<velocity>``, ``<intvelocity>``, ``<damper>``, ``<general>``
  with a bias, dynamics or delay, ``<cylinder>``, ``<muscle>``...): the joint is active, but
  the controller's torque replaces the file's servo law (a :class:`UserWarning` says so at
  load). Its limit is |gear| * max|forcerange| if forcelimited (ctrlrange is not a torque).
- Actuators with another transmission (``tendon=``, ``site=``, ``body=``, ``cranksite=``)
  and two actuators on one joint raise :class:`~passivearm.errors.ModelFileError`.

These limits are ``arm.file_torque_limit`` (N m per joint, inf for none); they apply by
default (``torque_limit="file"``): a loaded arm is as strong as its file says.
``torque_limit=None`` explicitly removes them.

A passive joint has a brake when the file locks it with a one-joint equality
``<equality><joint joint1="j2" active="false"/></equality>`` or when ``brakes=`` names it.
Other equality constraints (connect, weld, a joint coupled to another, tendon) close
kinematic loops the serial-arm model does not have and raise ModelFileError.
Damping, armature and frictionloss come from the file and can be overridden; an override
changes the arm's own MuJoCo model, so simulations of this arm on MuJoCo see it too.
``<option timestep>`` and ``integrator`` are kept as ``arm.timestep`` / ``arm.integrator``;
the MuJoCo engine sets its own (see :mod:`passivearm.sim.mujoco_engine`). Contacts and
joint limits are not part of M and b (MuJoCo handles them as constraints).

The classes :class:`MjcfArm` and :class:`MjcfTerms` are defined in
:mod:`passivearm.model.mjcf_arm` and re-exported here. MuJoCo is imported when this module is.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from passivearm._optional import require
from passivearm.errors import ModelFileError
from passivearm.model.base import check_inertial, check_mass_matrix, read_model_source
from passivearm.model.files import check_named_files
from passivearm.model.files import root_tag as _root_tag
from passivearm.model.friction import friction_velocity_array
from passivearm.model.mjcf_arm import _JOINT_KIND, MjcfArm, MjcfTerms
from passivearm.model.urdf import load_urdf
from passivearm.model.urdf_actuation import per_joint, resolve_actuation
from passivearm.safetext import check_name

mujoco = require("mujoco", "models", "loading an MJCF file (MuJoCo)")

_TRN_NAME = {int(mujoco.mjtTrn.mjTRN_TENDON): "tendon", int(mujoco.mjtTrn.mjTRN_SITE): "site",
             int(mujoco.mjtTrn.mjTRN_SLIDERCRANK): "slider-crank",
             int(mujoco.mjtTrn.mjTRN_BODY): "body"}
_TRN_JOINT = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))


class URDFThroughMuJoCoWarning(UserWarning):
    """:func:`load_mjcf` was given a URDF: it is imported through MuJoCo's URDF importer."""


def _read(source) -> tuple[Any, str]:  # (mujoco.MjModel or None for a URDF, label)
    text, label, path = read_model_source(source, "MJCF")
    if path is None:
        loader, arg = mujoco.MjModel.from_xml_string, text
    else:
        # from the path, so that <include> and mesh files resolve beside it
        loader, arg = mujoco.MjModel.from_xml_path, str(path)
    check_named_files(text, path.parent if path is not None else ".", label)
    if _root_tag(text) == "robot":
        return None, label
    try:
        return loader(arg), label
    except Exception as exc:  # MuJoCo raises ValueError with the compiler's message
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise ModelFileError(f"cannot load MJCF {label}: {msg}") from None


#: the MJCF elements whose names become joint names and coordinates (``<site>`` and
#: ``<body>`` frames), checked at load
NAMED_OBJECTS = ("joint", "body", "site")


def check_model_names(m, label: str) -> None:
    """The name of every joint, body and site of the compiled model ``m`` through
    :func:`passivearm.safetext.check_name` (:class:`~passivearm.errors.UnsafeNameError`
    naming the element, the character and ``label``, the file)."""
    for kind in NAMED_OBJECTS:
        obj = getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}")
        count = {"joint": m.njnt, "body": m.nbody, "site": m.nsite}[kind]
        for i in range(count):
            nm = mujoco.mj_id2name(m, obj, i)
            if nm:
                check_name(nm, f"<{kind} name>", label)


def _name(m, obj, i) -> str:
    return mujoco.mj_id2name(m, obj, i) or f"#{i}"


def _actuators(m, names: list[str], label: str):
    """Per joint: (actuator id, name, "motor"|"servo"), gear and the file's force limit."""
    n = len(names)
    info: dict[str, tuple[int, str, str]] = {}
    gear = np.zeros(n)
    limit = np.full(n, np.inf)
    for j in range(n):
        if m.jnt_actfrclimited[j]:
            limit[j] = float(np.min(np.abs(m.jnt_actfrcrange[j])))
        if m.jnt_actgravcomp[j]:
            raise ModelFileError(
                f"{label}: joint {names[j]!r} has actuatorgravcomp=\"true\" (gravity "
                f"compensation through the actuators); unsupported: remove it")
    servo = []
    for a in range(m.nu):
        aname = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        trn = int(m.actuator_trntype[a])
        if trn not in _TRN_JOINT:
            raise ModelFileError(
                f"{label}: actuator {aname!r} acts through a {_TRN_NAME.get(trn, str(trn))} "
                f"transmission; only joint transmissions (joint=\"..\") are supported: drive "
                f"the joint directly or remove the actuator")
        j = int(m.actuator_trnid[a, 0])
        if names[j] in info:
            raise ModelFileError(
                f"{label}: joint {names[j]!r} is driven by two actuators ({info[names[j]][1]!r}"
                f" and {aname!r}); keep one (tau is one force per joint)")
        motor = (int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
                 and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
                 and int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
                 and float(getattr(m, "actuator_delay", np.zeros(m.nu))[a]) == 0.0)
        g = float(m.actuator_gear[a, 0])
        gain = float(m.actuator_gainprm[a, 0])
        if motor and g * gain == 0.0:
            raise ModelFileError(
                f"{label}: actuator {aname!r} on joint {names[j]!r} has gear * gain = 0; it "
                f"cannot apply a torque")
        bound = np.inf
        if motor and m.actuator_ctrllimited[a]:
            bound = abs(gain) * float(np.min(np.abs(m.actuator_ctrlrange[a])))
        if m.actuator_forcelimited[a]:
            bound = min(bound, float(np.min(np.abs(m.actuator_forcerange[a]))))
        limit[j] = min(limit[j], abs(g) * bound)
        gear[j] = g
        info[names[j]] = (a, aname, "motor" if motor else "servo")
        if not motor:
            servo.append(f"{aname!r} on {names[j]!r}")
    if servo:
        warnings.warn(
            f"{label}: actuators {', '.join(servo)} are not torque motors (bias, dynamics, "
            f"delay or non-constant gain); their joints are active and the controller's "
            f"torque replaces the file's servo law", UserWarning, stacklevel=3)
    return info, gear, limit


def load_mjcf(source, *, passive: Sequence | None = None, brakes: Sequence | None = None,
              torque_limit="file", armature=None, damping=None, friction=None,
              friction_velocity=None) -> MjcfArm:
    """Load an arm from MJCF (a path or the XML text) with MuJoCo.

    Parameters
    ----------
    source : str or os.PathLike
        Path of an MJCF ``.xml`` file, or the XML itself (a string starting with ``<``). A
        URDF (root ``<robot>``) is imported through MuJoCo: ``load_urdf(source,
        ...).to_mujoco()``, MuJoCo's URDF importer with the URDF loader's conventions
        (``<passivearm>`` block, efforts); a :class:`URDFThroughMuJoCoWarning` says so
        (:func:`passivearm.load` picks the loader by file type and does not warn).
    passive : sequence of joint names or indices, optional
        The joints without a motor; default the joints no actuator drives.
    brakes : sequence of joint names or indices, optional
        Passive joints with a holding brake; default the passive joints locked by a one-joint
        ``<equality><joint>`` in the file.
    torque_limit : float, (r,) array, mapping joint name -> float, ``"file"`` or None
        Motor limits at the joints, N m (N for slide joints). The default ``"file"`` takes
        ``arm.file_torque_limit`` (ctrlrange/forcerange x gear, actuatorfrcrange; module
        doc); ``None`` explicitly: no limit.
    armature, damping, friction : mapping joint name -> float, or (n,) array, optional
        Override the file's ``armature`` (kg m^2), ``damping`` (N m s/rad) and
        ``frictionloss`` (N m).
    friction_velocity : float, (n,) or mapping joint name -> float, optional
        Velocity threshold of the model's regularised friction, rad/s (m/s); default 0.01
        (:mod:`passivearm.model.friction`); 0 for the bare sgn(qd).

    Returns
    -------
    MjcfArm

    Raises
    ------
    ModelFileError
        Missing or malformed file, a free or ball joint, an unnamed joint, a massless
        moving body (MuJoCo's compiler rejects it), an actuator on a tendon/site/body or two
        on one joint, a loop-closing equality constraint.
    UnknownNameError
        A joint named in an argument that the model lacks.
    ActuationError
        Brakes on active joints, every joint passive, a wrong number of torque limits.
    """
    model, label = _read(source)
    if model is None:  # a URDF: MuJoCo's URDF importer, with the URDF loader's conventions
        warnings.warn(
            f"{label} is a URDF: load_mjcf imports it through MuJoCo's URDF importer "
            "(UrdfArm.to_mujoco; M and b are MuJoCo's); use passivearm.load or load_urdf for "
            "the Pinocchio arm", URDFThroughMuJoCoWarning, stacklevel=2)

        return load_urdf(source, passive=passive, brakes=brakes, torque_limit=torque_limit,
                         armature=armature, damping=damping, friction=friction,
                         friction_velocity=friction_velocity).to_mujoco()
    if model.njnt == 0:
        raise ModelFileError(f"{label}: the model has no joints")
    check_model_names(model, label)
    names = []
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        kind = _JOINT_KIND.get(int(model.jnt_type[j]), str(model.jnt_type[j]))
        if kind not in ("hinge", "slide"):
            raise ModelFileError(
                f"{label}: joint {name or j!r} is a {kind} joint; only hinge and slide joints "
                f"are supported")
        if not name:
            raise ModelFileError(f"{label}: joint #{j} has no name; name every joint")
        names.append(name)
    info, gear, file_limit = _actuators(model, names, label)
    locks = {}
    for e in range(model.neq):
        etype = int(model.eq_type[e])
        if etype == int(mujoco.mjtEq.mjEQ_JOINT) and int(model.eq_obj2id[e]) < 0:
            locks[names[int(model.eq_obj1id[e])]] = e
            continue
        kind = mujoco.mjtEq(etype).name.replace("mjEQ_", "").lower()
        what = "couples two joints" if kind == "joint" else "closes a loop or adds a constraint"
        raise ModelFileError(
            f"{label}: equality {_name(model, mujoco.mjtObj.mjOBJ_EQUALITY, e)!r} ({kind}) "
            f"{what}; only one-joint locks (<joint joint1=..>, the brakes) are supported")
    file_passive = [nm for nm in names if nm not in info]
    model = copy.copy(model)
    model.dof_armature[:] = per_joint("armature", armature, names, model.dof_armature, label)
    model.dof_damping[:] = per_joint("damping", damping, names, model.dof_damping, label)
    model.dof_frictionloss[:] = per_joint("friction", friction, names,
                                          model.dof_frictionloss, label)
    act = resolve_actuation(names, label, passive=passive, brakes=brakes,
                            torque_limit=torque_limit, file_passive=file_passive,
                            file_brakes=list(locks), file_limits=file_limit)
    for b in range(1, model.nbody):
        check_inertial(label, f"body {_name(model, mujoco.mjtObj.mjOBJ_BODY, b)!r}",
                       float(model.body_mass[b]), np.diag(model.body_inertia[b]))
    for j in range(model.njnt):
        ax = np.array(model.jnt_axis[j])
        if not (np.all(np.isfinite(ax)) and np.linalg.norm(ax) > 1e-12):
            raise ModelFileError(f"{label}: joint {names[j]!r} has axis {ax.tolist()}; give a "
                                 "finite non-zero axis")
    arm = MjcfArm(model, source=label, actuation=act, equality_locks=locks, actuators=info,
                  gear=gear, file_torque_limit=file_limit)
    arm.friction_velocity = friction_velocity_array(friction_velocity, arm.n, names, label)
    check_mass_matrix(arm, label)
    if isinstance(source, str) and source.lstrip("\ufeff \t\r\n").startswith("<"):
        arm.xml_text = source  # so that a run can record the arm (model/describe.py)
    return arm


__all__ = ["MjcfArm", "MjcfTerms", "load_mjcf"]
