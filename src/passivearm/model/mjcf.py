"""Arms loaded from MJCF, with dynamics and kinematics from MuJoCo.

METHOD.md eq (1) with MuJoCo's own quantities::

    M(q)     = mj_fullM                          (armature included)
    b(q, qd) = qfrc_bias - qfrc_passive + frictionloss sgn(qd)

qfrc_bias is RNE at qacc = 0 (Coriolis/centrifugal plus gravity); qfrc_passive holds joint
damping (-damping qd), springs and gravity compensation. MuJoCo simulates ``frictionloss``
as a dry-friction constraint; the model used by the controllers writes it as
frictionloss sgn(qd), which differs from MuJoCo's at rest.

Actuation: a joint is active when an actuator drives it (``<motor joint=..>`` or any
actuator with a joint transmission) and passive otherwise, unless ``passive=`` says other.
A passive joint has a brake when the file locks it with a one-joint equality
``<equality><joint joint1="j2" active="false"/></equality>`` or when ``brakes=`` names it.
Damping, armature and frictionloss come from the file and can be overridden; an override
changes the arm's own MuJoCo model, so simulations of this arm on MuJoCo see it too.

Only hinge joints are supported; MuJoCo is imported when this module is.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from passivearm.coords.frames import FrameCoordinates, FrameMotion
from passivearm.errors import ModelFileError
from passivearm.model.base import Actuation, Arm
from passivearm.model.urdf import per_joint, resolve_actuation

try:
    import mujoco
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError("MJCF arms need MuJoCo: pip install 'passivearm[models]'") from exc

_JOINT_KIND = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}


class MjcfArm(Arm):
    """A serial (or tree) arm of hinge joints described by MJCF (module doc).

    Build with :func:`load_mjcf`. The joint order is MuJoCo's dof order. Frames for
    coordinates are sites (``"tip.x"`` for ``<site name="tip">``) and bodies (origin of the
    body frame); a site wins when a site and a body share a name.

    Attributes
    ----------
    model : mujoco.MjModel
        The arm's MuJoCo model (treat as read-only; overrides are already applied).
    armature, damping, friction : (n,) rotor inertia (kg m^2), viscous friction
        (N m s/rad), Coulomb friction (N m, MuJoCo's frictionloss).
    gravity : (3,) m/s^2.
    source : path or ``"<MJCF string>"``.
    equality_locks : dict joint name -> equality id of the one-joint locks in the file.
    """

    def __init__(self, model, *, source: str, actuation: Actuation, equality_locks):
        self.model = model
        self._data = mujoco.MjData(model)
        self._state_key = None
        self.source = source
        n = model.nv
        self.joint_names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                                 for j in range(model.njnt))
        self.actuation = actuation
        self.armature = np.array(model.dof_armature)
        self.damping = np.array(model.dof_damping)
        self.friction = np.array(model.dof_frictionloss)
        self.gravity = np.array(model.opt.gravity)
        for arr in (self.armature, self.damping, self.friction, self.gravity):
            arr.flags.writeable = False
        self.equality_locks = dict(equality_locks)
        self._M = np.zeros((n, n))
        self._sites = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i): i
                       for i in range(model.nsite)}
        self._bodies = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i): i
                        for i in range(1, model.nbody)}
        self._sites.pop(None, None)
        self._bodies.pop(None, None)

    def __copy__(self):
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._data = mujoco.MjData(self.model)  # a private workspace per copy
        new._state_key = None
        return new

    # -- evaluation -----------------------------------------------------------------------
    def _forward(self, q, qd):
        """mj_forward at (q, qd) on the private workspace; skipped when the workspace already
        holds that state (a controller asks for M, b and J at the same state)."""
        d = self._data
        key = self._state_key
        if key is not None and np.array_equal(key[0], q) and np.array_equal(key[1], qd):
            return d
        d.qpos[:] = q
        d.qvel[:] = qd
        d.qacc[:] = 0.0
        d.ctrl[:] = 0.0
        d.qfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, d)
        self._state_key = (np.array(q, dtype=float), np.array(qd, dtype=float))
        return d

    def mass_and_bias(self, q, qd):
        """(M (n, n) kg m^2 from mj_fullM, b (n,) N m = qfrc_bias - qfrc_passive +
        frictionloss sgn(qd))."""
        q, qd = self.check_state(q, qd)
        d = self._forward(q, qd)
        M = np.zeros((self.n, self.n))
        mujoco.mj_fullM(self.model, d, M)
        b = np.array(d.qfrc_bias) - np.array(d.qfrc_passive) + self.friction * np.sign(qd)
        return M, b

    def mass_matrix(self, q):
        """M(q), shape (n, n), kg m^2 (MuJoCo mj_fullM, armature included)."""
        return self.mass_and_bias(q, np.zeros(self.n))[0]

    def bias(self, q, qd):
        """b(q, qd), shape (n,), N m (module doc)."""
        return self.mass_and_bias(q, qd)[1]

    def potential_energy(self, q) -> float:
        """Gravitational (and spring) potential energy from MuJoCo, J."""
        q, _ = self.check_state(q)
        d = self._data
        self._state_key = None
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_energyPos(self.model, d)
        return float(d.energy[0])

    # -- frames ---------------------------------------------------------------------------
    def has_frame(self, name: str) -> bool:
        """Whether ``name`` is a site or body (not the world) of the model."""
        return name in self._sites or name in self._bodies

    def frame_names(self) -> tuple[str, ...]:
        """Site names, then body names."""
        return tuple(self._sites) + tuple(b for b in self._bodies if b not in self._sites)

    def frame_motion(self, frames, q, qd):
        """:class:`FrameMotion` of each site/body: mj_jacSite/mj_jacBody, and Jdot qd from
        mj_jacDot at the frame origin."""
        m = self.model
        d = self._forward(q, qd)
        n = self.n
        out = []
        for name in frames:
            jp = np.zeros((3, n))
            jr = np.zeros((3, n))
            jdp = np.zeros((3, n))
            jdr = np.zeros((3, n))
            if name in self._sites:
                sid = self._sites[name]
                mujoco.mj_jacSite(m, d, jp, jr, sid)
                pos = np.array(d.site_xpos[sid])
                R = np.array(d.site_xmat[sid]).reshape(3, 3)
                body = int(m.site_bodyid[sid])
            else:
                body = self._bodies[name]
                mujoco.mj_jacBody(m, d, jp, jr, body)
                pos = np.array(d.xpos[body])
                R = np.array(d.xmat[body]).reshape(3, 3)
            mujoco.mj_jacDot(m, d, jdp, jdr, pos.reshape(3, 1), body)
            out.append(FrameMotion(pos, R, jp, jr, jdp @ qd, jdr @ qd))
        return out

    def coordinates(self, names):
        """Coordinates by name: ``"<site or body>.x|y|z"``, ``"<frame>.angle"`` (planar), or
        a joint name; see :mod:`passivearm.coords.frames`."""
        return FrameCoordinates(self, names)

    def __repr__(self):
        return (f"MjcfArm(source={self.source!r}, joints={list(self.joint_names)}, "
                f"passive={[self.joint_names[i] for i in self.actuation.passive]})")


def _read(source) -> tuple[object, str]:
    if isinstance(source, str) and source.lstrip().startswith("<"):
        label = "<MJCF string>"
        loader = mujoco.MjModel.from_xml_string
        arg = source
    else:
        path = Path(os.fspath(source))
        if not path.is_file():
            raise ModelFileError(f"MJCF file '{path}' not found")
        label = str(path)
        loader = mujoco.MjModel.from_xml_path
        arg = str(path)
    try:
        return loader(arg), label
    except Exception as exc:  # MuJoCo raises ValueError with the compiler's message
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise ModelFileError(f"cannot load MJCF {label}: {msg}") from None


def load_mjcf(source, *, passive: Sequence | None = None, brakes: Sequence | None = None,
              torque_limit=None, armature=None, damping=None, friction=None) -> MjcfArm:
    """Load an arm from MJCF (a path or the XML text) with MuJoCo.

    Parameters
    ----------
    source : str or os.PathLike
        Path of an MJCF ``.xml`` file, or the XML itself (a string starting with ``<``).
    passive : sequence of joint names or indices, optional
        The joints without a motor; default the joints no actuator drives.
    brakes : sequence of joint names or indices, optional
        Passive joints with a holding brake; default the passive joints locked by a one-joint
        ``<equality><joint>`` in the file.
    torque_limit : float or (r,) array, optional
        Motor torque limits, N m; default none.
    armature, damping, friction : mapping joint name -> float, or (n,) array, optional
        Override the file's ``armature`` (kg m^2), ``damping`` (N m s/rad) and
        ``frictionloss`` (N m).

    Returns
    -------
    MjcfArm

    Raises
    ------
    ModelFileError
        Missing or malformed file, a non-hinge joint, an unnamed joint, a massless moving body
        (MuJoCo's compiler rejects it).
    UnknownNameError
        A joint named in an argument that the model lacks.
    ActuationError
        Brakes on active joints, every joint passive.
    """
    model, label = _read(source)
    if model.njnt == 0:
        raise ModelFileError(f"{label}: the model has no joints")
    names = []
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        kind = _JOINT_KIND.get(int(model.jnt_type[j]), str(model.jnt_type[j]))
        if kind != "hinge":
            raise ModelFileError(
                f"{label}: joint {name or j!r} is a {kind} joint; only hinge joints are "
                f"supported")
        if not name:
            raise ModelFileError(f"{label}: joint #{j} has no name; name every joint")
        names.append(name)
    driven = set()
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) in (int(mujoco.mjtTrn.mjTRN_JOINT),
                                              int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)):
            driven.add(int(model.actuator_trnid[a, 0]))
    locks = {}
    for e in range(model.neq):
        if (int(model.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT)
                and int(model.eq_obj2id[e]) < 0):
            locks[names[int(model.eq_obj1id[e])]] = e
    file_passive = [names[j] for j in range(model.njnt) if j not in driven]
    model = copy.copy(model)
    model.dof_armature[:] = per_joint("armature", armature, names, model.dof_armature, label)
    model.dof_damping[:] = per_joint("damping", damping, names, model.dof_damping, label)
    model.dof_frictionloss[:] = per_joint("friction", friction, names,
                                          model.dof_frictionloss, label)
    act = resolve_actuation(names, label, passive=passive, brakes=brakes,
                            torque_limit=torque_limit, file_passive=file_passive,
                            file_brakes=list(locks))
    return MjcfArm(model, source=label, actuation=act, equality_locks=locks)
