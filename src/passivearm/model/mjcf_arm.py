"""The arm of an MJCF model: M, b and frame coordinates from MuJoCo (:class:`MjcfArm`) and its
per-step evaluator (:class:`MjcfTerms`).

Loading, actuation and the conventions are documented in :mod:`passivearm.model.mjcf`
(:func:`~passivearm.model.mjcf.load_mjcf`, which re-exports these classes). The class lives
apart from the loader so that the URDF arm's MuJoCo twin
(:meth:`passivearm.model.urdf.UrdfArm.to_mujoco`) can build one without importing the loader,
which itself reads URDF files through :func:`~passivearm.model.urdf.load_urdf`.

MuJoCo is imported when this module is.
"""

from __future__ import annotations

import numpy as np

from passivearm._optional import require
from passivearm.errors import ActuationError
from passivearm.model.base import Actuation
from passivearm.model.frames import EngineTerms, FrameArm, FrameCoordinates, FrameMotion
from passivearm.model.friction import DEFAULT_FRICTION_VELOCITY, coulomb_friction

mujoco = require("mujoco", "models", "loading an MJCF file (MuJoCo)")

_JOINT_KIND = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}


class MjcfArm(FrameArm):
    """A serial (or tree) arm of hinge and slide joints described by MJCF (module doc).

    Build with :func:`load_mjcf`. The joint order is MuJoCo's dof order. Frames for
    coordinates are sites (``"tip.x"`` for ``<site name="tip">``) and bodies (origin of the
    body frame); a site wins when a site and a body share a name.

    Attributes
    ----------
    model : mujoco.MjModel
        The arm's MuJoCo model (treat as read-only; overrides are already applied).
    joint_kinds : (n,) ``"hinge"`` (rad, N m) or ``"slide"`` (m, N) per joint.
    armature, damping, friction : (n,) rotor inertia (kg m^2), viscous friction
        (N m s/rad), Coulomb friction (N m, MuJoCo's frictionloss).
    gravity : (3,) m/s^2 (zero when the file disables the gravity flag).
    timestep : float, s, and integrator : str, the file's ``<option>`` (the MuJoCo engine
        sets its own unless told to use these).
    source : path or ``"<MJCF string>"``.
    equality_locks : dict joint name -> equality id of the one-joint locks in the file.
    actuators : dict joint name -> (actuator id, actuator name, kind) with kind ``"motor"``
        (a torque motor) or ``"servo"`` (module doc).
    gear : (n,) joint force per unit actuator force (0 where no actuator drives the joint).
    file_torque_limit : (n,) the file's limit on the joint force, N m (inf for none).
    xml_text : the MJCF text, for an arm loaded from text (so that a run records the arm:
        model/describe.py), else None.
    """

    xml_text: str | None = None

    def __init__(self, model, *, source: str, actuation: Actuation, equality_locks,
                 actuators=None, gear=None, file_torque_limit=None):
        self.model = model
        self._data = mujoco.MjData(model)
        self._state_key: tuple[np.ndarray, np.ndarray] | None = None
        self.source = source
        n = model.nv
        self.joint_names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
                                 for j in range(model.njnt))
        self.joint_kinds = tuple(_JOINT_KIND[int(k)] for k in model.jnt_type)
        self.actuation = actuation
        self.armature = np.array(model.dof_armature)
        self.damping = np.array(model.dof_damping)
        self.friction = np.array(model.dof_frictionloss)
        #: (n,) velocity threshold of the regularised Coulomb friction, rad/s (m/s)
        self.friction_velocity = np.full(n, DEFAULT_FRICTION_VELOCITY)
        off = bool(model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY))
        self.gravity = np.zeros(3) if off else np.array(model.opt.gravity)
        self.gear = np.zeros(n) if gear is None else np.array(gear, dtype=float)
        self.file_torque_limit = (np.full(n, np.inf) if file_torque_limit is None
                                  else np.array(file_torque_limit, dtype=float))
        for arr in (self.armature, self.damping, self.friction, self.gravity, self.gear,
                    self.file_torque_limit):
            arr.flags.writeable = False
        lim = np.where(np.asarray(model.jnt_limited, bool)[:, None], np.array(model.jnt_range),
                       np.array([-np.inf, np.inf]))
        self.joint_limits = lim  # (n, 2) the file's joint ranges, rad or m (+-inf for none)
        self.joint_limits.flags.writeable = False
        self.timestep = float(model.opt.timestep)
        self.integrator = mujoco.mjtIntegrator(int(model.opt.integrator)).name.replace(
            "mjINT_", "")
        self.equality_locks = dict(equality_locks)
        self.actuators = dict(actuators or {})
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
        frictionloss tanh(qd / v))."""
        q, qd = self.check_state(q, qd)
        d = self._forward(q, qd)
        M = np.zeros((self.n, self.n))
        mujoco.mj_fullM(self.model, d, M)
        b = (np.array(d.qfrc_bias) - np.array(d.qfrc_passive)
             + coulomb_friction(qd, self.friction, self.friction_velocity))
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

    # -- actuators -------------------------------------------------------------------------
    def ctrl_from_torque(self, tau) -> np.ndarray:
        """MuJoCo ``ctrl`` (nu,) that makes the file's torque motors apply tau at the joints:
        ctrl_a = tau_j / (gear_a gain_a) for the motor a on active joint j, 0 elsewhere.

        Parameters
        ----------
        tau : (r,) joint forces of the active joints (N m, N for slide joints).

        Raises
        ------
        ActuationError
            Wrong shape, or an active joint without a torque motor in the file (no actuator,
            or a servo: :attr:`actuators` says which).
        """
        tau = np.asarray(tau, dtype=float)
        active = self.actuation.active
        if tau.shape != (len(active),):
            raise ActuationError(f"torque has shape {tau.shape}; the arm has {len(active)} "
                                 f"motors")
        m = self.model
        ctrl = np.zeros(m.nu)
        # MuJoCo 4 gives each actuator a ctrl address; before, ctrl i was actuator i
        adr = getattr(m, "actuator_ctrladr", np.arange(m.nu))
        for t, j in zip(tau, active, strict=True):
            name = self.joint_names[j]
            info = self.actuators.get(name)
            if info is None or info[2] != "motor":
                what = "no actuator" if info is None else f"a servo ({info[1]!r})"
                raise ActuationError(
                    f"active joint {name!r} has {what} in {self.source}; ctrl_from_torque needs "
                    f"a torque motor (<motor joint={name!r} gear=..>) on every active joint")
            a = info[0]
            ctrl[int(adr[a])] = t / (m.actuator_gear[a, 0] * m.actuator_gainprm[a, 0])
        return ctrl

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

    # -- the per-step hot path ------------------------------------------------------------
    def _terms(self, coords):
        return MjcfTerms(self, coords)


class MjcfTerms(EngineTerms):
    """M, b and frame coordinates of an :class:`MjcfArm` per control step, preallocated.

    ``M, b, y, Jy, ay, yd = terms(q, qd)`` (float (n,) arrays of the arm's size; the caller
    checks shapes) runs one ``mj_forward`` on its own ``MjData``, ``mj_fullM``, and per
    needed frame ``mj_jacSite``/``mj_jacBody`` and ``mj_jacDot`` (Jdot qd at the frame
    origin), then :func:`~passivearm.kernels.frames.model_terms_kernel` with
    b = qfrc_bias - qfrc_passive + frictionloss tanh(qd / v) (armature and damping are in MuJoCo's
    M and qfrc_passive). The numbers are those of :meth:`MjcfArm.mass_and_bias` and
    :meth:`FrameCoordinates.evaluate`; the outputs are overwritten by the next call (one
    object per thread). ``engine(q, qd)`` is MuJoCo's part alone (the controller's
    one-call step takes the rest: :func:`~passivearm.kernels.control.terms_law_kernel`).
    Raises :class:`NonFiniteError` on a non-finite state.
    """

    def __init__(self, arm: MjcfArm, coords: FrameCoordinates):
        self._args = (arm, coords)
        m = self.model = arm.model
        d = self.data = mujoco.MjData(m)
        n, k = arm.n, len(coords.names)
        self._unbounded = np.zeros(n, dtype=np.bool_)
        self._idx_q = np.ascontiguousarray(m.jnt_qposadr, dtype=np.int64)
        self._qpos, self._qvel = d.qpos, d.qvel
        self._jp = np.ascontiguousarray(np.vstack([np.zeros(n), np.zeros(n), arm.friction,
                                                   arm.friction_velocity]))
        self._rows, self._S = coords.compiled_plan()
        nf = max(len(coords.frames), 1)
        self._pos = np.zeros((nf, 3))
        self._jac = np.zeros((nf, 6, n))
        self._acc = np.zeros((nf, 3))
        self._jdp = np.zeros((3, n))
        self._jdr = np.zeros((3, n))
        self._frames = []  # (is site, site or body id, body id, jac_lin, jac_ang, pos, point)
        for i, name in enumerate(coords.frames):
            site = name in arm._sites
            idx = arm._sites[name] if site else arm._bodies[name]
            body = int(m.site_bodyid[idx]) if site else idx
            self._frames.append((site, idx, body, self._jac[i, :3], self._jac[i, 3:],
                                 self._pos[i], self._pos[i].reshape(3, 1), self._acc[i]))
        self._M = np.zeros((n, n))
        self._nle = np.zeros(n)
        self._out = (np.zeros((n, n)), np.zeros(n), np.zeros(k), np.zeros((k, n)), np.zeros(k),
                     np.zeros(k))

    def engine(self, q, qd):
        """MuJoCo's pass at (q, qd): (Mraw, nle, pos, jac, acc) as
        :func:`~passivearm.kernels.frames.model_terms_kernel` takes them (views overwritten
        by the next call); :class:`NonFiniteError` on a non-finite state."""
        m, d = self.model, self.data
        self._configure(q, qd, self._qpos)
        self._qvel[:] = qd
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, self._M)
        np.subtract(d.qfrc_bias, d.qfrc_passive, out=self._nle)
        jdp, jdr = self._jdp, self._jdr
        for site, idx, body, jl, ja, pos, point, acc in self._frames:
            if site:
                mujoco.mj_jacSite(m, d, jl, ja, idx)
                pos[:] = d.site_xpos[idx]
            else:
                mujoco.mj_jacBody(m, d, jl, ja, idx)
                pos[:] = d.xpos[idx]
            mujoco.mj_jacDot(m, d, jdp, jdr, point, body)
            np.dot(jdp, qd, out=acc)
        return self._M, self._nle, self._pos, self._jac, self._acc
