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
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence

import numpy as np

from passivearm._checks import real_array, real_number
from passivearm._optional import require
from passivearm.errors import (
    ActuationError,
    ConfigError,
    InputError,
    ModelError,
    ModelFileError,
    NonFiniteError,
    UnknownNameError,
)
from passivearm.kernels.frames import pin_configuration
from passivearm.model.base import (
    Actuation,
    check_inertial,
    check_mass_matrix,
    read_model_source,
)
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
from passivearm.safetext import check_name

#: Pinocchio, imported by the first load_urdf (the helpers here and MJCF arms need no engine)
pin = None


def _import_pinocchio():
    global pin
    if pin is None:
        pin = require("pinocchio", "models", "loading a URDF file (Pinocchio)")
    return pin

_KINDS = ("revolute", "continuous", "prismatic", "fixed")
_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def _read_source(source) -> tuple[str, str]:
    """(xml text, label for messages) from a path or an XML string (see
    :func:`passivearm.model.base.read_model_source`)."""
    text, label, _ = read_model_source(source, "URDF")
    return text, label


class quiet_stderr:
    """Capture what C++ code (urdfdom's console bridge) writes to file descriptor 2 while the
    block runs; the text is in ``.text`` afterwards (our one-line error quotes it)."""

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


def _floats(text, where: str, count: int) -> np.ndarray:
    try:
        v = np.array([float(x) for x in str(text).split()], dtype=float)
    except ValueError:
        raise ModelFileError(f"{where}: {text!r} is not {count} numbers") from None
    if v.size != count:
        raise ModelFileError(f"{where}: {text!r} must be {count} numbers")
    return v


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


def _check_physical_xml(root, label: str) -> None:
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
            mass = float(_floats(mass_el.get("value", "0"), f"{label}: {where} <mass>", 1)[0])
        I = np.zeros((3, 3))
        iel = inertial.find("inertia")
        if iel is not None:
            vals = {}
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                vals[k] = float(_floats(iel.get(k, "0"), f"{label}: {where} <inertia {k}>",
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
            a = _floats(ax.get("xyz", "1 0 0"), f"{where} <axis xyz>", 3)
            if not np.all(np.isfinite(a)) or not np.linalg.norm(a) > 1e-12:
                raise ModelFileError(f"{where}: <axis xyz={ax.get('xyz')!r}> must be a finite "
                                     "non-zero direction, e.g. '0 0 1'")
        dyn = j.find("dynamics")
        if dyn is not None:
            for k in ("damping", "friction"):
                if dyn.get(k) is not None:
                    v = float(_floats(dyn.get(k), f"{where} <dynamics {k}>", 1)[0])
                    if not (np.isfinite(v) and v >= 0):
                        raise ModelFileError(f"{where}: <dynamics {k}={dyn.get(k)!r}> must be "
                                             "finite and >= 0")


def _bool(value: str, where: str) -> bool:
    v = value.strip().lower()
    if v in _TRUE:
        return True
    if v in _FALSE:
        return False
    raise ModelFileError(f"{where}: expected true or false, got {value!r}")


def per_joint(name: str, value, joint_names: Sequence[str], base: np.ndarray,
              label: str) -> np.ndarray:
    """Apply an override (mapping joint name -> value, or a sequence of n values) to ``base``.

    Returns a new (n,) array; :class:`UnknownNameError` for a name not in ``joint_names``,
    :class:`ModelError` for a negative or non-finite value.
    """
    out = np.array(base, dtype=float)
    if value is None:
        pass
    elif isinstance(value, Mapping):
        for jn, v in value.items():
            if jn not in joint_names:
                raise UnknownNameError(
                    f"{name}: unknown joint {jn!r} in {label}; joints are {list(joint_names)}")
            out[list(joint_names).index(jn)] = real_number(f"{name}[{jn!r}]", v, finite=False)
    else:
        v = real_array(name, value, finite=False)
        if v.size not in (1, out.size):
            raise InputError(f"{name} has {v.size} entries; give one per joint "
                             f"({list(joint_names)}) or a mapping name -> value")
        out = np.array(np.broadcast_to(v.reshape(-1) if v.ndim else v, out.shape))
    if not np.all(np.isfinite(out)):
        raise NonFiniteError(f"{name} must be finite, got {out.tolist()} ({label})")
    if np.any(out < 0):
        raise ModelError(f"{name} must be non-negative, got {out.tolist()} ({label})")
    return out


def resolve_actuation(joint_names: Sequence[str], label: str, *, passive, brakes,
                      torque_limit, file_passive=(), file_brakes=(),
                      file_limits=None) -> Actuation:
    """Actuation from joint names: arguments override what the file declares.

    ``passive``/``brakes``: sequences of joint names or indices, or None for the file's
    declaration. Brakes default to the file's brakes that are on passive joints.
    ``torque_limit``: None (no limits), ``"file"`` (``file_limits``, an (n,) array with inf
    where the file sets none, taken at the active joints), a scalar, one value per motor, or
    a mapping joint name -> limit (the other motors unlimited).
    """
    names = list(joint_names)

    def idx(j):
        if isinstance(j, (int, np.integer)):
            if 0 <= int(j) < len(names):
                return int(j)
            raise UnknownNameError(f"joint index {j} out of range 0..{len(names) - 1} ({label})")
        if j not in names:
            raise UnknownNameError(f"unknown joint {j!r} in {label}; joints are {names}")
        return names.index(j)

    if isinstance(passive, str) or isinstance(brakes, str):
        raise ConfigError(f"passive= and brakes= take a list of joint names, e.g. "
                          f"passive=[{(passive or brakes)!r}] ({label})")
    pas = tuple(idx(j) for j in (file_passive if passive is None else passive))
    if brakes is None:
        brk = tuple(idx(j) for j in file_brakes if idx(j) in pas)
    else:
        brk = tuple(idx(j) for j in brakes)
    n = len(names)
    active = [i for i in range(n) if i not in set(pas)]
    if isinstance(torque_limit, str):
        if torque_limit != "file":
            raise ConfigError(f"torque_limit must be a number, one per motor, None or 'file', "
                              f"got {torque_limit!r} ({label})")
        fl = np.full(n, np.inf) if file_limits is None else np.asarray(file_limits, float)
        tl = tuple(float(fl[i]) for i in active)
    elif torque_limit is None:
        tl = ()
    elif isinstance(torque_limit, Mapping):
        lim = np.full(n, np.inf)
        for jn, v in torque_limit.items():
            i = idx(jn)
            if i not in active:
                raise ActuationError(f"torque_limit for {names[i]!r}, a passive joint; limits "
                                     f"are for motors ({label})")
            lim[i] = float(v)
        tl = tuple(float(lim[i]) for i in active)
    else:
        try:
            tl = tuple(np.broadcast_to(np.asarray(torque_limit, float), (len(active),)))
        except ValueError:
            raise ActuationError(
                f"torque_limit has {np.size(torque_limit)} entries; the arm has {len(active)} "
                f"motors ({label})") from None
    return Actuation(n=n, passive=pas, brakes=brk, torque_limit=tl)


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
        self._text = None
        self.frozen = {}
        self._mj_model = None
        #: a perturbed arm's link factors for its MuJoCo twin (model.perturb), else None
        self._mujoco_error = None
        self._frame_ids = {}
        for fid, fr in enumerate(model.frames):
            if fr.name != "universe" and fr.name not in self._frame_ids:
                self._frame_ids[fr.name] = fid

    # -- configuration --------------------------------------------------------------------
    def _pin_q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (cos, sin for continuous joints) from angles q (n,)."""
        if not self._unbounded.any():
            return np.array(q, dtype=float)
        out = []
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

    def __repr__(self):
        return (f"UrdfArm(source={self.source!r}, joints={list(self.joint_names)}, "
                f"passive={[self.joint_names[i] for i in self.actuation.passive]})")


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

    def __reduce__(self):
        # rebuilt on copy and unpickling: the buffers alias the engine's data, which a copy
        # would not preserve
        return (type(self), self._args)

    def engine(self, q, qd):
        """Pinocchio's pass at (q, qd): (Mraw, nle, pos, jac, acc) as
        :func:`~passivearm.kernels.frames.model_terms_kernel` takes them (views overwritten
        by the next call); :class:`NonFiniteError` on a non-finite state."""
        model, data, pq = self.model, self.data, self._pq
        if not pin_configuration(q, qd, self._unbounded, self._idx_q, pq):
            raise NonFiniteError(f"state is not finite: q={np.asarray(q).tolist()}, "
                                 f"qd={np.asarray(qd).tolist()}")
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


def _extension(root: ET.Element, label: str) -> dict[str, dict[str, str]]:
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
    text, label = _read_source(source)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelFileError(f"{label} is not valid XML: {exc}") from None
    if root.tag != "robot":
        hint = "; for MJCF use load_mjcf" if root.tag == "mujoco" else ""
        raise ModelFileError(f"{label}: the root element is <{root.tag}>, expected <robot>"
                             f"{hint}")
    check_xml_names(root, label)
    frozen = frozen_values(root, freeze, label)
    full_text = text
    if frozen:
        text = freeze_text(root, frozen, label)
        root = ET.fromstring(text)
    elements = [j for j in root.findall("joint") if j.get("type") is not None]
    for j in elements:
        jn, kind = j.get("name"), j.get("type")
        if kind not in _KINDS:
            raise ModelFileError(
                f"{label}: joint {jn!r} is {kind}; only revolute, continuous, prismatic and "
                f"fixed joints are supported")
        if kind in ("revolute", "prismatic") and j.find("limit") is None:
            raise ModelFileError(
                f"{label}: joint {jn!r} is {kind} without <limit> (URDF requires lower, upper, "
                f"effort, velocity); add one"
                + (", or make it continuous" if kind == "revolute" else ""))
        if j.find("mimic") is not None and jn not in frozen:
            lead = j.find("mimic").get("joint")
            raise ModelFileError(
                f"{label}: joint {jn!r} is a mimic joint (<mimic joint={lead!r}>); freeze it "
                f"with its leader, e.g. freeze={{{lead!r}: 0.0}} (the mimic follows), or remove "
                f"the <mimic> tag (the joint becomes independent)")
    efforts = {}
    for j in elements:
        lim = j.find("limit")
        if lim is not None and lim.get("effort") is not None:
            try:
                e = float(lim.get("effort"))
            except ValueError:
                raise ModelFileError(f"{label}: joint {j.get('name')!r}: <limit effort="
                                     f"{lim.get('effort')!r}> is not a number") from None
            if e > 0 and np.isfinite(e):
                efforts[j.get("name")] = e
    ext = _extension(root, label)
    _check_physical_xml(root, label)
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
    for jn in ext:
        if jn not in names:
            raise UnknownNameError(
                f"{label}: <passivearm> names joint {jn!r}, which is not a moving joint of "
                f"the robot ({names})")
    n = len(names)
    base_arm = np.zeros(n)
    file_passive, file_brakes = [], []
    for jn, attrs in ext.items():
        i = names.index(jn)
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
        if _bool(attrs.get("passive", "false"), where):
            file_passive.append(jn)
        if _bool(attrs.get("brake", "false"), where):
            file_brakes.append(jn)
    effort = np.array([efforts.get(jn, np.inf) for jn in names])
    kinds = [next(j.get("type") for j in elements if j.get("name") == jn) for jn in names]
    base_damp = np.array(model.damping, dtype=float)
    base_fric = np.array(model.friction, dtype=float)
    arm_v = per_joint("armature", armature, names, base_arm, label)
    damp_v = per_joint("damping", damping, names, base_damp, label)
    fric_v = per_joint("friction", friction, names, base_fric, label)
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
    arm.joint_kinds = tuple("slide" if k == "prismatic" else "hinge" for k in kinds)
    arm.joint_limits = _joint_ranges(elements, names)
    arm.frozen = dict(frozen)
    arm.friction_velocity = friction_velocity_array(friction_velocity, arm.n, names, label)
    arm._text = text
    check_mass_matrix(arm, label)
    return arm


# -- freezing joints (removing them at fixed values) ------------------------------------------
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
    _import_pinocchio()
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


def _joint_ranges(elements, names) -> np.ndarray:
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
