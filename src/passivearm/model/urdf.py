"""Arms loaded from URDF, with dynamics and kinematics from Pinocchio.

docs/method.md eq (1) with::

    M(q)     = CRBA(q) + diag(armature)
    b(q, qd) = RNEA(q, qd, qdd=0) + diag(damping) qd + friction tanh(qd / v)

(RNEA at qdd = 0 is Coriolis/centrifugal plus gravity, Pinocchio's ``nonLinearEffects``).
Damping and Coulomb friction come from each joint's ``<dynamics damping=".." friction=".."/>``;
the Coulomb term is regularised below the velocity threshold v (``friction_velocity``,
default 0.01 rad/s, :mod:`passivearm.model.friction`), so a resting joint's velocity noise
is not compensated as if it were motion.
URDF has no tag for rotor inertia; give it with ``armature={"joint1": 0.24}`` or in the
passivearm extension block, which URDF parsers ignore::

    <robot name="...">
      <passivearm>
        <joint name="joint1" armature="0.24"/>
        <joint name="joint2" passive="true" brake="true"/>
      </passivearm>
      ...

Keyword arguments override the file. Supported joints: ``revolute``, ``continuous`` (q in
rad, tau in N m), ``prismatic`` (q in m, tau in N); ``fixed`` joints are merged into frames
(a tool link after a fixed joint is a frame). Floating and planar joints and ``<mimic>``
joints raise :class:`~passivearm.errors.ModelFileError`. Every link moved by a joint needs
an ``<inertial>`` (its own or one of a link fixed to it): a massless link between two
joints is refused with its name, since MuJoCo, the second engine, rejects massless moving
bodies.

``<limit effort>`` is the motor's limit: it is ``arm.file_torque_limit`` (inf where absent
or <= 0) and applies by default (``torque_limit="file"``); ``torque_limit=None`` removes
it. ``<limit lower upper>`` are ``arm.joint_limits``: not part of the model (MuJoCo's twin
enforces them as joint limits), but a run that leaves them is reported
(:mod:`passivearm.sim.status`). ``velocity`` is not used.

:meth:`UrdfArm.to_mujoco` gives the same arm as MuJoCo imports it (MuJoCo's own URDF
parser), for cross-checks and for :func:`~passivearm.sim.mujoco_engine.simulate_mujoco`,
which accepts a URDF arm directly. Pinocchio is needed to load a URDF (``load_urdf`` says
what to install); importing this module does not need it.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from passivearm._optional import require
from passivearm.errors import (
    ConfigError,
    ModelError,
    ModelFileError,
    UnknownNameError,
)
from passivearm.model.base import Actuation, check_mass_matrix
from passivearm.model.frames import (
    EngineTerms,
    FrameArm,
    FrameCoordinates,
    FrameMotion,
)
from passivearm.model.friction import (
    DEFAULT_FRICTION_VELOCITY,
    coulomb_friction,
    friction_velocity_array,
)
from passivearm.model.urdf_actuation import per_joint, resolve_actuation
from passivearm.model.urdf_freeze import freeze_text, frozen_values, reduced_model
from passivearm.model.urdf_xml import (
    check_joints,
    check_physical_xml,
    extension,
    file_joint_data,
    joint_ranges,
    parse_root,
    quiet_stderr,
    read_source,
)
from passivearm.safetext import check_name

#: Pinocchio, imported by the first load_urdf (the helpers here and MJCF arms need no engine)
pin: Any = None


def _import_pinocchio():
    global pin
    if pin is None:
        pin = require("pinocchio", "models", "loading a URDF file (Pinocchio)")
    return pin


#: the URDF elements whose names become joint, link and frame names (and so coordinates)
NAMED_ELEMENTS = ("robot", "link", "joint")


def check_xml_names(root, label: str) -> None:
    """Every ``name`` of a ``<robot>``, ``<link>`` and ``<joint>`` element (the
    ``<passivearm><joint>`` extension included) through :func:`passivearm.safetext.check_name`:
    :class:`~passivearm.errors.UnsafeNameError` naming the element, the character and
    ``label`` (the file)."""
    for el in root.iter():
        if el.tag in NAMED_ELEMENTS and el.get("name") is not None:
            check_name(el.get("name"), f"<{el.tag} name>", label)


class UrdfArm(FrameArm):
    """A serial arm of revolute and prismatic joints described by a URDF file (module doc).

    Build with :func:`load_urdf`. Joints are ordered as Pinocchio orders them (depth first
    from the root, which for a serial chain is base to tip); ``joint_names`` gives the order.
    Frames for coordinates are the URDF links and joints (``"tip.x"`` for a link ``tip``).

    Attributes
    ----------
    armature, damping, friction : (n,) rotor inertia (kg m^2), viscous friction (N m s/rad)
        and Coulomb friction (N m) per joint.
    gravity : (3,) gravity acceleration in world axes, m/s^2.
    source : the file path (or ``"<URDF string>"``).
    joint_kinds : (n,) ``"hinge"`` (revolute, continuous) or ``"slide"`` (prismatic).
    file_torque_limit : (n,) each joint's ``<limit effort>``, N m or N (inf for none).
    """

    def __init__(self, model, *, source: str, joint_names, nq_per_joint, armature, damping,
                 friction, actuation: Actuation):
        self._model = model
        self._data = model.createData()
        self.source = source
        self.joint_names = tuple(joint_names)
        self._unbounded = np.array([k == 2 for k in nq_per_joint])
        self._idx_q = np.cumsum([0] + list(nq_per_joint))[:-1]
        for arr in (armature, damping, friction):
            arr.flags.writeable = False
        self.armature = armature
        self.damping = damping
        self.friction = friction
        #: (n,) velocity threshold of the regularised Coulomb friction, rad/s (m/s)
        self.friction_velocity = np.full(self.n, DEFAULT_FRICTION_VELOCITY)
        g = np.array(model.gravity.linear, dtype=float)
        g.flags.writeable = False
        self.gravity = g
        self.actuation = actuation
        self.file_torque_limit = np.full(self.n, np.inf)
        #: (n, 2) the file's joint ranges [lower, upper], rad or m (+-inf for none)
        self.joint_limits = np.tile([-np.inf, np.inf], (self.n, 1))
        self.joint_kinds = ("hinge",) * self.n
        self._text: str | None = None
        self.frozen: dict[str, float] = {}
        self._mj_model = None
        #: a perturbed arm's link factors for its MuJoCo twin (model.perturb), else None
        self._mujoco_error = None
        self._frame_ids: dict[str, int] = {}
        for fid, fr in enumerate(model.frames):
            if fr.name != "universe" and fr.name not in self._frame_ids:
                self._frame_ids[fr.name] = fid

    # -- configuration --------------------------------------------------------------------
    def _pin_q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (cos, sin for continuous joints) from angles q (n,)."""
        if not self._unbounded.any():
            return np.array(q, dtype=float)
        out: list[float] = []
        for qi, ub in zip(q, self._unbounded, strict=True):
            out.extend((np.cos(qi), np.sin(qi)) if ub else (qi,))
        return np.array(out)

    # -- dynamics -------------------------------------------------------------------------
    def mass_matrix(self, q):
        """M(q) = CRBA(q) + diag(armature), shape (n, n), kg m^2."""
        q, _ = self.check_state(q)
        M = np.array(pin.crba(self._model, self._data, self._pin_q(q)))
        M = np.triu(M) + np.triu(M, 1).T
        M[np.diag_indices_from(M)] += self.armature
        return M

    def bias(self, q, qd):
        """b = RNEA(q, qd, 0) + damping qd + friction tanh(qd / v), shape (n,), N m."""
        q, qd = self.check_state(q, qd)
        b = np.array(pin.nonLinearEffects(self._model, self._data, self._pin_q(q), qd))
        return (b + self.damping * qd
                + coulomb_friction(qd, self.friction, self.friction_velocity))

    def potential_energy(self, q) -> float:
        """Gravitational potential energy, J."""
        q, _ = self.check_state(q)
        return float(pin.computePotentialEnergy(self._model, self._data, self._pin_q(q)))

    # -- frames ---------------------------------------------------------------------------
    def has_frame(self, name: str) -> bool:
        """Whether ``name`` is a URDF link or joint of this arm."""
        return name in self._frame_ids

    def frame_names(self) -> tuple[str, ...]:
        """All frame names (links, joints, fixed frames)."""
        return tuple(self._frame_ids)

    def frame_motion(self, frames, q, qd):
        """:class:`FrameMotion` of each frame: LOCAL_WORLD_ALIGNED Jacobians and classical
        acceleration at qdd = 0 (Pinocchio)."""
        model, data = self._model, self._data
        pq = self._pin_q(q)
        rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        pin.computeJointJacobians(model, data, pq)
        pin.forwardKinematics(model, data, pq, qd, np.zeros(self.n))
        pin.updateFramePlacements(model, data)
        out = []
        for name in frames:
            fid = self._frame_ids[name]
            J = pin.getFrameJacobian(model, data, fid, rf)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, rf)
            oMf = data.oMf[fid]
            out.append(FrameMotion(np.array(oMf.translation), np.array(oMf.rotation),
                                   np.array(J[:3]), np.array(J[3:]),
                                   np.array(acc.linear), np.array(acc.angular)))
        return out

    # -- the per-step hot path ------------------------------------------------------------
    def _terms(self, coords):
        return UrdfTerms(self, coords)

    # -- MuJoCo twin ----------------------------------------------------------------------
    def mujoco_xml(self) -> str:
        """The URDF text as MuJoCo's URDF importer should read it: geometry (``<visual>``,
        ``<collision>``, so no meshes and no contacts) and the ``<passivearm>`` block removed,
        a ``<mujoco><compiler fusestatic="false"/></mujoco>`` block added so that links after
        fixed joints stay bodies (frames for coordinates)."""
        if self._text is None:
            raise ConfigError("this URDF arm has no source text for MuJoCo's importer; load it "
                              "with passivearm.model.urdf.load_urdf")
        root = ET.fromstring(self._text)
        for el in list(root):
            if el.tag in ("passivearm", "mujoco"):
                root.remove(el)
        for lk in root.iter("link"):
            for el in list(lk):
                if el.tag in ("visual", "collision"):
                    lk.remove(el)
        mj = ET.Element("mujoco")
        ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="true",
                      balanceinertia="false", strippath="false")
        root.insert(0, mj)
        return ET.tostring(root, encoding="unicode")

    def to_mujoco(self):
        """The same arm on MuJoCo: an :class:`~passivearm.model.mjcf.MjcfArm` from MuJoCo's
        own URDF importer (:meth:`mujoco_xml`), with this arm's armature, damping, friction,
        gravity and actuation. Its M and b are MuJoCo's (an independent check of Pinocchio's),
        and :func:`~passivearm.sim.mujoco_engine.simulate_mujoco` runs it. Body frames are
        the links; Pinocchio's joint frames have no counterpart.

        Raises
        ------
        ModelFileError
            MuJoCo's importer rejects the file or orders the joints differently.
        """
        mujoco = require("mujoco", "models", "a URDF arm on MuJoCo (to_mujoco)")
        from passivearm.model.mjcf_arm import MjcfArm

        if getattr(self, "_mj_model", None) is None:
            try:
                m = mujoco.MjModel.from_xml_string(self.mujoco_xml())
            except Exception as exc:
                msg = " ".join(str(exc).split()) or type(exc).__name__
                raise ModelFileError(f"MuJoCo cannot import URDF {self.source}: {msg}"
                                     ) from None
            got = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
                        for j in range(m.njnt))
            if got != self.joint_names or m.nv != self.n:
                raise ModelFileError(
                    f"MuJoCo imports {self.source} with joints {list(got)}, Pinocchio with "
                    f"{list(self.joint_names)}; the twin needs the same order")
            m.dof_armature[:] = self.armature
            m.dof_damping[:] = self.damping
            m.dof_frictionloss[:] = self.friction
            m.opt.gravity[:] = self.gravity
            error = getattr(self, "_mujoco_error", None)
            if error is not None:  # a perturbed arm's link error (model.perturb)
                error(m)
            self._mj_model = m
        twin = MjcfArm(copy.copy(self._mj_model), source=self.source,
                       actuation=self.actuation, equality_locks={},
                       file_torque_limit=self.file_torque_limit)
        twin.friction_velocity = self.friction_velocity
        return twin


class UrdfTerms(EngineTerms):
    """M, b and frame coordinates of a :class:`UrdfArm` per control step, preallocated.

    ``M, b, y, Jy, ay, yd = terms(q, qd)`` (float (n,) arrays of the arm's size; the caller
    checks shapes) runs ``crba``, ``nonLinearEffects``, one ``forwardKinematics(q, qd, 0)``
    and, per needed frame, ``updateFramePlacement``, ``getFrameClassicalAcceleration``
    (LOCAL_WORLD_ALIGNED) and ``computeFrameJacobian``, then
    :func:`~passivearm.kernels.frames.model_terms_kernel`. The numbers are those of
    :meth:`UrdfArm.mass_and_bias` and :meth:`FrameCoordinates.evaluate`. The outputs are views
    overwritten by the next call; it owns its own Pinocchio data (one object per thread).
    ``engine(q, qd)`` is Pinocchio's part alone (the controller's one-call step takes the
    rest: :func:`~passivearm.kernels.control.terms_law_kernel`).
    Raises :class:`NonFiniteError` on a non-finite state.
    """

    def __init__(self, arm: UrdfArm, coords: FrameCoordinates):
        self._args = (arm, coords)
        self.model = arm._model
        self.data = self.model.createData()
        n, k = arm.n, len(coords.names)
        self._unbounded = np.ascontiguousarray(arm._unbounded, dtype=np.bool_)
        self._idx_q = np.ascontiguousarray(arm._idx_q, dtype=np.int64)
        self._pq = np.zeros(self.model.nq)
        self._jp = np.ascontiguousarray(np.vstack([arm.armature, arm.damping, arm.friction,
                                                   arm.friction_velocity]))
        self._rows, self._S = coords.compiled_plan()
        self._fids = tuple(arm._frame_ids[f] for f in coords.frames)
        nf = len(self._fids)
        self._pos = np.zeros((max(nf, 1), 3))
        # one frame: read its origin straight from Pinocchio's data.oMf (a view that
        # updateFramePlacement overwrites in place), no copy per step
        self._pos_view = None
        if nf == 1:
            view = self.data.oMf[self._fids[0]].translation.reshape(1, 3)
            if np.shares_memory(view, self.data.oMf[self._fids[0]].translation):
                self._pos_view = view
        self._jac = np.zeros((max(nf, 1), 6, n))
        self._acc = np.zeros((max(nf, 1), 3))
        self._rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._zero = np.zeros(self.model.nv)
        self._M = np.zeros((n, n))
        self._b = np.zeros(n)
        self._y = np.zeros(k)
        self._Jy = np.zeros((k, n))
        self._ay = np.zeros(k)
        self._yd = np.zeros(k)
        self._out = (self._M, self._b, self._y, self._Jy, self._ay, self._yd)

    def engine(self, q, qd):
        """Pinocchio's pass at (q, qd): (Mraw, nle, pos, jac, acc) as
        :func:`~passivearm.kernels.frames.model_terms_kernel` takes them (views overwritten
        by the next call); :class:`NonFiniteError` on a non-finite state."""
        model, data, pq = self.model, self.data, self._pq
        self._configure(q, qd, pq)
        Mraw = pin.crba(model, data, pq)
        nle = pin.nonLinearEffects(model, data, pq, qd)
        pos = self._pos
        if self._pos_view is not None:
            rf, fid, pos = self._rf, self._fids[0], self._pos_view
            pin.forwardKinematics(model, data, pq, qd, self._zero)
            pin.updateFramePlacement(model, data, fid)
            self._acc[0] = pin.getFrameClassicalAcceleration(model, data, fid, rf).linear
            self._jac[0] = pin.computeFrameJacobian(model, data, pq, fid, rf)
        elif self._fids:
            rf, jac, acc = self._rf, self._jac, self._acc
            pin.forwardKinematics(model, data, pq, qd, self._zero)
            for i, fid in enumerate(self._fids):
                pos[i] = pin.updateFramePlacement(model, data, fid).translation
                acc[i] = pin.getFrameClassicalAcceleration(model, data, fid, rf).linear
                jac[i] = pin.computeFrameJacobian(model, data, pq, fid, rf)
        return Mraw, nle, pos, self._jac, self._acc


def load_urdf(source, *, passive: Sequence | None = None, brakes: Sequence | None = None,
              torque_limit="file", armature=None, damping=None, friction=None,
              gravity=None, freeze: Mapping | None = None,
              friction_velocity=None) -> UrdfArm:
    """Load a serial arm from URDF (a path or the XML text) with Pinocchio.

    Parameters
    ----------
    source : str or os.PathLike
        Path of a ``.urdf`` file, or the XML itself (a string starting with ``<``).
    passive : sequence of joint names or indices, optional
        The joints without a motor; default those marked ``passive="true"`` in the
        ``<passivearm>`` block (none if absent).
    brakes : sequence of joint names or indices, optional
        Passive joints with a holding brake; default those marked ``brake="true"``.
    torque_limit : float, (r,) array, mapping joint name -> float, ``"file"`` or None
        Motor torque limits, N m (N for prismatic joints). The default ``"file"`` takes each
        active joint's ``<limit effort>`` (``arm.file_torque_limit``; effort <= 0 or absent
        means none): a loaded arm is as strong as its file says, no stronger. ``None``
        explicitly: no limit.
    armature, damping, friction : mapping joint name -> float, or (n,) array, optional
        Rotor inertia (kg m^2), viscous (N m s/rad) and Coulomb friction (N m); override the
        file (``<dynamics>`` and the ``<passivearm>`` block).
    gravity : (3,) array, optional
        Gravity in world axes, m/s^2; default Pinocchio's (0, 0, -9.81).
    freeze : mapping joint name -> value, optional
        Joints removed from the arm at fixed values (rad or m), e.g. a gripper's fingers:
        Pinocchio's ``buildReducedModel`` (the joint becomes part of its parent body). A
        ``<mimic>`` joint whose leader is frozen is frozen with it at multiplier * value +
        offset. ``arm.frozen`` lists every removed joint and its value.
    friction_velocity : float, (n,) or mapping joint name -> float, optional
        Velocity threshold of the regularised Coulomb friction, rad/s (m/s); default 0.01
        (:mod:`passivearm.model.friction`); 0 for the bare sgn(qd).

    Returns
    -------
    UrdfArm

    Raises
    ------
    ModelFileError
        Missing or malformed file, an unsupported joint type (floating, planar, a mimic
        joint), a moving link without inertia.
    UnknownNameError
        A joint named in an argument or the extension block that the file lacks.
    ActuationError
        Brakes on active joints, every joint passive, a wrong number of torque limits.
    """
    _import_pinocchio()
    root, text, full_text, label, frozen = _parse(source, freeze)
    elements, efforts = check_joints(root, label, frozen)
    ext = extension(root, label)
    check_physical_xml(root, label)
    model = _pinocchio_model(text, full_text, frozen, label)
    names, nqs = _moving_joints(model, label)
    for jn in ext:
        if jn not in names:
            raise UnknownNameError(
                f"{label}: <passivearm> names joint {jn!r}, which is not a moving joint of "
                f"the robot ({names})")
    base_arm, file_passive, file_brakes = file_joint_data(ext, names, label)
    effort = np.array([efforts.get(jn, np.inf) for jn in names])
    arm_v = per_joint("armature", armature, names, base_arm, label)
    damp_v = per_joint("damping", damping, names, np.array(model.damping, dtype=float), label)
    fric_v = per_joint("friction", friction, names, np.array(model.friction, dtype=float),
                       label)
    if gravity is not None:
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ModelError(f"gravity must be a finite 3-vector, got {gravity!r}")
        model.gravity.linear = g
    act = resolve_actuation(names, label, passive=passive, brakes=brakes,
                            torque_limit=torque_limit, file_passive=file_passive,
                            file_brakes=file_brakes, file_limits=effort)
    arm = UrdfArm(model, source=label, joint_names=names, nq_per_joint=nqs, armature=arm_v,
                  damping=damp_v, friction=fric_v, actuation=act)
    effort.flags.writeable = False
    arm.file_torque_limit = effort
    kinds: dict[str | None, str | None] = {}
    for j in elements:
        kinds.setdefault(j.get("name"), j.get("type"))
    arm.joint_kinds = tuple("slide" if kinds[jn] == "prismatic" else "hinge" for jn in names)
    arm.joint_limits = joint_ranges(elements, names)
    arm.frozen = dict(frozen)
    arm.friction_velocity = friction_velocity_array(friction_velocity, arm.n, names, label)
    arm._text = text
    check_mass_matrix(arm, label)
    return arm


def _parse(source, freeze) -> tuple[ET.Element, str, str, str, dict[str, float]]:
    """Read and parse the file, check its names, freeze joints: (root, text, the text
    before freezing, label, {frozen joint: value})."""
    text, label = read_source(source)
    root = parse_root(text, label)
    check_xml_names(root, label)
    frozen = frozen_values(root, freeze, label)
    full_text = text
    if frozen:
        text = freeze_text(root, frozen, label)
        root = ET.fromstring(text)
    return root, text, full_text, label, frozen


def _pinocchio_model(text: str, full_text: str, frozen, label: str):
    """Pinocchio's model of the URDF (reduced by the frozen joints), its console's words
    quoted in the one-line ModelFileError when it refuses the file."""
    said = quiet_stderr()
    try:
        with said:
            model = (reduced_model(full_text, frozen) if frozen
                     else pin.buildModelFromXML(text))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with its own text
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        why = " ".join(said.text.split())[:200]
        raise ModelFileError(f"cannot load URDF {label}: {msg}"
                             + (f" (urdfdom: {why})" if why else "")) from None
    if model.njoints <= 1:
        raise ModelFileError(f"{label}: the robot has no revolute, continuous or prismatic "
                             f"joints")
    return model


def _moving_joints(model, label: str) -> tuple[list[str], list[int]]:
    """(names, nq per joint) of the model's joints, each one revolute or prismatic dof
    (nq 2 for a continuous joint: cos, sin), every moving body with inertia."""
    names, nqs = [], []
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        short = jm.shortname()
        if not short.startswith(("JointModelR", "JointModelP")) or jm.nv != 1:
            raise ModelFileError(
                f"{label}: joint {model.names[jid]!r} ({short}) is not revolute or prismatic; "
                f"unsupported")
        names.append(model.names[jid])
        nqs.append(jm.nq)
    # Every moving body (a joint's child link with fixed children merged) must have inertia:
    # the coupling law needs M > 0 and MuJoCo, the second engine, rejects massless moving
    # bodies (a link between two joints without <inertial> is refused, not assumed massless).
    for jid in range(1, model.njoints):
        Y = model.inertias[jid]
        if Y.mass <= 0.0 and not np.any(np.abs(Y.inertia) > 0.0):
            link = next((f.name for f in model.frames
                         if f.parentJoint == jid and f.type == pin.FrameType.BODY), "?")
            raise ModelFileError(
                f"{label}: link {link!r} moved by joint {model.names[jid]!r} has no inertia; "
                f"add an <inertial> with positive mass to it (or to a link fixed to it)")
    return names, nqs
