"""MuJoCo as a second physics engine: sample-and-hold control of an MJCF arm.

The plant is an :class:`~passivearm.model.mjcf.MjcfArm` integrated by MuJoCo's own integrator
(RK4 by default). Once per control period dt the controller is called with MuJoCo's state,

    tau_k, memory = controller.compute(t_k, q(t_k), qd(t_k), memory, locked_k)

and tau_k is held over the ``substeps`` MuJoCo steps of h = dt / substeps that make up the
period (docs/design.md principle 5). tau is the force at the joints. How it reaches them
(``drive``):

``"applied"`` (default)
    written to ``qfrc_applied`` on the active joints; MuJoCo's actuators are disabled, so
    the controller's torque is exactly what acts, passive joints receive none, and the file's
    actuators (gear, gains, servos) play no part.
``"actuators"``
    through the file's own torque motors: ``ctrl = tau / (gear gain)``
    (:meth:`~passivearm.model.mjcf.MjcfArm.ctrl_from_torque`), so MuJoCo's actuator model
    (gear, ctrlrange/forcerange clamping) applies the torque. Every actuator must be a torque
    motor on an active joint.

The plant may be an MJCF arm or a URDF arm (then MuJoCo's import of the URDF,
:meth:`~passivearm.model.urdf.UrdfArm.to_mujoco`). The engine's copy of the model has
contacts disabled (the arm model has none; ``contacts=True`` keeps them), MuJoCo's
integrator set by ``integrator`` (RK4 by default, ``"file"`` for the file's) and its timestep
set to dt_control / substeps. Joint limits (``limits=False`` disables them; the result's meta
lists the joints whose limit engaged), ``frictionloss`` and tendon constraints stay MuJoCo's.

Brakes (docs/design.md principle 6). When a brake engages on a moving joint the velocity jumps as
the constraint impulse dictates (the free rows of M qd are conserved, qd_L+ = 0; MuJoCo's M).
While locked, the joint is held by one of two models (``brake_model``):

``"inertia"`` (default)
    the locked dof's armature is raised to A = ``lock_inertia`` x max diag M. Its
    acceleration is then f_L / A and the free joints see M_ff + O(|M_fL|^2 / A): with the
    default 1e12 the lock is exact to double precision (drift below 1e-10 rad over
    seconds), uses no constraint solver, and keeps RK4 usable.
``"equality"``
    MuJoCo's one-joint ``<equality><joint>`` from the file, toggled with ``d.eq_active``
    and its target set to the lock angle. A soft constraint (solref/solimp), as MuJoCo
    would simulate it; it drifts by the constraint's compliance.

Results are a :class:`~passivearm.sim.result.SimResult` sampled at the control instants.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np

from passivearm._optional import require
from passivearm.errors import ConfigError, NonFiniteError
from passivearm.sim.dynamics import brake_impact
from passivearm.sim.effects import Sensor
from passivearm.sim.engine import EngineBase, checked_delay, checked_hold, new_stops, stop_hits
from passivearm.sim.loop import BrakeEvent, run_loop
from passivearm.sim.result import SimResult
from passivearm.sim.timing import control_timing

mujoco = require("mujoco", "models", "the MuJoCo engine (simulate_mujoco)")

_INTEGRATORS = {"RK4": "mjINT_RK4", "Euler": "mjINT_EULER",
                "implicit": "mjINT_IMPLICIT", "implicitfast": "mjINT_IMPLICITFAST"}


#: MuJoCo warnings that mean the state blew up (MuJoCo then resets it)
_BAD = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                              mujoco.mjtWarning.mjWARN_BADQACC))


class MujocoSimulator(EngineBase):
    """Step an MJCF arm on MuJoCo one control period at a time with a held torque.

    The same interface as :class:`passivearm.sim.Simulator` (``reset``, ``set_brakes``,
    ``clip``, ``step``, attributes ``t``, ``q``, ``qd``, ``locked``), on MuJoCo's physics.

    >>> sim = MujocoSimulator(arm, dt_control=1e-3, substeps=10)
    >>> sim.reset(q0)
    >>> q, qd = sim.step(tau)      # tau (r,) N m held for dt_control

    Parameters
    ----------
    arm : MjcfArm or UrdfArm
        The plant; its MuJoCo model (for a URDF arm, :meth:`UrdfArm.to_mujoco`) is copied
        (actuators and contacts disabled, integrator and timestep set), the arm itself is
        untouched.
    dt_control : float
        Control period, s.
    substeps : int
        MuJoCo steps per period; MuJoCo's timestep is h = dt_control / substeps.
    dt : float, optional
        MuJoCo's timestep h in s instead of ``substeps``; must divide dt_control.
    integrator : {"RK4", "Euler", "implicit", "implicitfast"}
    brake_model : {"inertia", "equality"}
        How a locked brake holds its joint (module doc).
    lock_inertia : float
        For ``"inertia"``: the locked joint's added armature relative to max diag M.
    drive : {"applied", "actuators"}
        How the torque reaches the joints (module doc).
    contacts : bool
        Keep MuJoCo's contacts (default False: disabled, as in the arm model).
    limits : bool
        Keep MuJoCo's joint limits (default True; the arm model has none, so a run that
        reaches a limit leaves the model: :attr:`limits_engaged` lists those joints).
    """

    def __init__(self, arm, *, dt_control: float = 1e-3, substeps: int = 1,
                 dt: float | None = None, integrator: str = "RK4",
                 brake_model: str = "inertia", lock_inertia: float = 1e12,
                 drive: str = "applied", contacts: bool = False, limits: bool = True):
        if hasattr(arm, "to_mujoco") and not hasattr(arm, "model"):
            arm = arm.to_mujoco()
        if not hasattr(arm, "model") or not hasattr(arm, "equality_locks"):
            raise ConfigError(f"the MuJoCo engine needs an MJCF or URDF arm (load_mjcf, "
                              f"load_urdf), got {arm!r}")
        dt_control, substeps = control_timing(dt_control, substeps, dt)
        if integrator not in _INTEGRATORS and integrator != "file":
            raise ConfigError(f"integrator must be one of {list(_INTEGRATORS) + ['file']}, "
                              f"got {integrator!r}")
        if drive not in ("applied", "actuators"):
            raise ConfigError(f"drive must be 'applied' or 'actuators', got {drive!r}")
        if drive == "actuators":
            m0 = arm.model
            active = {arm.joint_names[i] for i in arm.actuation.active}
            for a in range(m0.nu):
                j = arm.joint_names[int(m0.actuator_trnid[a, 0])]
                if j not in active:
                    raise ConfigError(
                        f"drive='actuators': actuator {a} drives joint {j!r}, which is passive; "
                        f"use drive='applied' (passive joints must get no motor torque)")
            arm.ctrl_from_torque(np.zeros(len(active)))  # ActuationError without motors
        if brake_model not in ("inertia", "equality"):
            raise ConfigError(f"brake_model must be 'inertia' or 'equality', got "
                              f"{brake_model!r}")
        if not (lock_inertia > 0 and np.isfinite(lock_inertia)):
            raise ConfigError(f"lock_inertia must be positive and finite, got {lock_inertia}")
        self.arm = arm
        m = copy.copy(arm.model)
        m.opt.timestep = dt_control / int(substeps)
        if integrator != "file":
            m.opt.integrator = getattr(mujoco.mjtIntegrator, _INTEGRATORS[integrator])
        if drive == "applied":
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
        else:
            m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
        if not contacts:
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        if not limits:
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        self.drive = drive
        self.contacts = bool(contacts)
        self.limits = bool(limits)
        #: joints whose MuJoCo joint limit was active at some step (indices, sorted)
        self.limits_engaged: set[int] = set()
        #: joint index -> first time (s) its MuJoCo limit was active
        self.limits_first: dict[int, float] = {}
        self._check_limits = bool(limits and np.any(m.jnt_limited))
        #: (4, n) the stop hits as :attr:`passivearm.sim.Simulator.stops`: a hit is a limit
        #: constraint that becomes active, its speed |qvel| before that MuJoCo step
        self.stops = new_stops(arm.n)
        self._on_limit: set[int] = set()
        self.model = m
        self.data = mujoco.MjData(m)
        self.dt_control = float(dt_control)
        self.substeps = int(substeps)
        self.integrator = integrator
        self.brake_model = brake_model
        self.lock_inertia = float(lock_inertia)
        self._armature0 = np.array(m.dof_armature)
        self._active = np.array(arm.actuation.active, dtype=int)
        self._passive = np.array(arm.actuation.passive, dtype=int)
        #: max |qfrc_applied + qfrc_actuator| on the passive dofs over every MuJoCo step so
        #: far (N m): the motor force MuJoCo applied to passive joints, 0.0 by construction
        self.passive_force_max = 0.0
        self._tmax = arm.actuation.torque_limit_array
        self.locked = np.zeros(arm.n, dtype=bool)
        if brake_model == "equality":
            missing = [arm.joint_names[i] for i in arm.actuation.brakes
                       if arm.joint_names[i] not in arm.equality_locks]
            if missing:
                raise ConfigError(
                    f"brake_model 'equality' needs a one-joint <equality><joint> in the MJCF "
                    f"for the braked joints {missing}")
        for e in arm.equality_locks.values():
            self.data.eq_active[e] = 0

    # -- state ------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    @t.setter
    def t(self, value: float):
        self.data.time = float(value)

    @property
    def q(self) -> np.ndarray:
        """Joint angles (n,), rad (a copy)."""
        return np.array(self.data.qpos)

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities (n,), rad/s (a copy)."""
        return np.array(self.data.qvel)

    def reset(self, q0, qd0=None, locked=None, t0: float = 0.0):
        """Set time, state (q0 rad, qd0 rad/s) and brakes; locking at reset is an impact."""
        q, qd = self.arm.check_state(q0, qd0)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        for e in self.arm.equality_locks.values():
            d.eq_active[e] = 0
        m.dof_armature[:] = self._armature0
        d.qpos[:] = q
        d.qvel[:] = qd
        d.time = float(t0)
        self.locked = np.zeros(self.arm.n, dtype=bool)
        self.passive_force_max = 0.0
        self.limits_engaged = set()
        self.limits_first = {}
        self.stops = new_stops(self.arm.n)
        self._on_limit = set()
        self.set_brakes(locked)
        mujoco.mj_forward(m, d)
        return self.q, self.qd

    def _true_mass_matrix(self) -> np.ndarray:
        """M(q) (n, n) with the brakes' added armature removed, kg m^2."""
        m, d = self.model, self.data
        saved = np.array(m.dof_armature)
        m.dof_armature[:] = self._armature0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        m.dof_armature[:] = saved
        return M

    def set_brakes(self, locked):
        """Change brake states ((n,) bool, or joint names/indices to lock); newly engaged
        brakes apply the impact M_ff qd_f+ = (M qd-)_f, qd_L+ = 0 on MuJoCo's M."""
        new = self._brake_mask(locked)
        if np.array_equal(new, self.locked):
            return
        m, d = self.model, self.data
        if np.any(new & ~self.locked):
            M = self._true_mass_matrix()
            d.qvel[:] = brake_impact(self.arm, None, np.array(d.qvel), new, M)
        self.locked = new
        if self.brake_model == "inertia":
            m.dof_armature[:] = self._armature0
            if new.any():
                big = self.lock_inertia * float(self._true_mass_matrix().diagonal().max())
                m.dof_armature[new] = self._armature0[new] + big
        else:
            for i, name in enumerate(self.arm.joint_names):
                e = self.arm.equality_locks.get(name)
                if e is None:
                    continue
                d.eq_active[e] = int(new[i])
                if new[i]:
                    # one-joint equality: q_i = polycoef[0]; lock where the joint is
                    m.eq_data[e, :5] = (d.qpos[i], 0.0, 0.0, 0.0, 0.0)

    def step(self, tau, *, hold: float | None = None, delay: float = 0.0):
        """Hold motor torques tau (r,) N m (clipped) for one control period on MuJoCo;
        (q, qd) after. ``hold`` (s, 0 < hold <= dt_control; default dt_control): a shorter
        period (a run's last, :func:`~passivearm.sim.timing.control_plan`), taken in
        k = ceil(hold / h) MuJoCo steps of hold / k (h = dt_control / substeps).
        ``delay`` (sampling jitter) must be 0: jitter is a plant-side effect, which only the
        built-in engine integrates (ConfigError otherwise)."""
        if checked_delay(delay, self.dt_control):
            raise ConfigError("sampling jitter is a plant-side effect the MuJoCo engine does not "
                              "integrate; use the built-in simulator with "
                              "effects=Effects(jitter=...)")
        tau = np.asarray(tau, dtype=float)
        tau = self.checked_torque(tau)
        if hold is None or hold == self.dt_control:
            return self._held(tau, self.substeps)
        hold = checked_hold(hold, self.dt_control)
        h = self.model.opt.timestep
        k = max(1, math.ceil(hold / h - 1e-9))
        try:
            self.model.opt.timestep = hold / k
            return self._held(tau, k)
        finally:
            self.model.opt.timestep = h

    def _held(self, tau, steps: int):
        """tau (r,) N m, checked and clipped, held over ``steps`` MuJoCo steps."""
        d = self.data
        d.qfrc_applied[:] = 0.0
        if self.drive == "applied":
            d.qfrc_applied[self._active] = tau
        else:
            d.ctrl[:] = self.arm.ctrl_from_torque(tau)
        t0 = self.t
        before = [d.warning[w].number for w in _BAD]
        p = self._passive
        for _ in range(steps):
            v_before = np.array(d.qvel) if self._check_limits else None
            mujoco.mj_step(self.model, d)
            if p.size:
                f = float(np.abs(d.qfrc_applied[p] + d.qfrc_actuator[p]).max())
                self.passive_force_max = max(self.passive_force_max, f)
            if self._check_limits:
                on = set()
                if d.nefc:
                    lim = d.efc_type[:d.nefc] == int(mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)
                    on = {int(i) for i in d.efc_id[:d.nefc][lim]}
                assert v_before is not None  # taken above when limits are checked
                for i in on - self._on_limit:
                    self._record_hit(i, float(d.time), abs(float(v_before[i])))
                self._on_limit = on
            # MuJoCo resets the state (and only warns) when it meets a bad value
            if any(d.warning[w].number != c for w, c in zip(_BAD, before, strict=True)):
                raise NonFiniteError(
                    f"MuJoCo simulation diverged in the period from t={t0:g} s (bad qpos, "
                    "qvel or qacc): "
                    "reduce the time step or the gains, or keep away from singularities")
        return self.q, self.qd

    def _record_hit(self, i: int, t: float, speed: float):
        """Joint i's limit constraint became active at t (s) at |qvel| = speed."""
        if i not in self.limits_engaged:
            self.limits_engaged.add(i)
            self.limits_first[i] = t
        st = self.stops
        if not np.isfinite(st[0, i]):
            lo, hi = self.model.jnt_range[i]
            q = float(self.data.qpos[i])
            st[0, i], st[1, i] = t, speed
            st[3, i] = -1.0 if abs(q - lo) <= abs(q - hi) else 1.0
        st[2, i] = max(st[2, i], speed)

    def meta(self) -> dict:
        """What the result records about this engine (see :func:`simulate_mujoco`)."""
        return {"engine": "mujoco", "mujoco_version": mujoco.__version__,
                "arm": self.arm.source, "integrator": self.integrator,
                "brake_model": self.brake_model, "drive": self.drive,
                "contacts": self.contacts, "max_passive_motor_force": self.passive_force_max,
                "joint_limits_engaged": [self.arm.joint_names[i]
                                         for i in sorted(self.limits_engaged)],
                "joint_stops": stop_hits(self.arm, self.stops, self.model.jnt_range[:, 0],
                                         self.model.jnt_range[:, 1],
                                         "MuJoCo's limit constraint engaged")}


def simulate_mujoco(arm, controller, *, q0, qd0=None, duration: float,
                    dt_control: float = 1e-3, substeps: int = 1, dt: float | None = None,
                    locked=None,
                    brake_schedule: Sequence[BrakeEvent] = (), log: Sequence[str] | None = None,
                    sensor: Sensor | None = None, rng=None, meta: dict | None = None,
                    integrator: str = "RK4", brake_model: str = "inertia",
                    lock_inertia: float = 1e12, drive: str = "applied",
                    contacts: bool = False, limits: bool = True, until=None,
                    effects=None, record_every: int = 1,
                    memory_budget: float | None = None) -> SimResult:
    """Simulate the MJCF ``arm`` on MuJoCo under ``controller``, sample and hold.

    The loop of :func:`passivearm.sim.simulate` with :class:`MujocoSimulator` as the plant:
    at each control instant t_k = k dt_control, brake events and the controller's
    ``brake_command`` apply, the controller is called once on the sensed state, its torque is
    clipped and held over ``substeps`` MuJoCo steps.

    Parameters
    ----------
    arm : MjcfArm or UrdfArm
        The plant (the "true robot"; a URDF arm runs as MuJoCo imports it, coordinates are
        logged on the URDF arm's frames); the controller may hold another model of it (for
        example the closed-form :func:`~passivearm.model.planar.paper_arm`) with the same
        joint order and active joints.
    controller : ``reset()`` and ``compute(t, q, qd, memory, locked, saturated) -> (tau,
        memory, measure)``, or a function ``f(t, q, qd) -> tau``.
    q0, qd0 : (n,) initial state, rad, rad/s.  duration : s, any positive finite time (the
        last period is shortened to end at it, as in :func:`~passivearm.sim.simulate`).
    dt_control : s.
    substeps : MuJoCo steps per control period (or ``dt``, MuJoCo's timestep in s, which
        must divide dt_control).
    locked : joints locked at t = 0.  brake_schedule : :class:`~passivearm.sim.BrakeEvent`.
    log : coordinate names of ``arm`` to record (default: the controller's coordinates).
    sensor, rng, meta, until, record_every, memory_budget : as for
        :func:`~passivearm.sim.simulate`.
    effects : :class:`~passivearm.sim.effects.Effects` acting outside the plant (sensor,
        velocity estimator, computation delay, actuator torque limit, rate limit and noise);
        the plant-side ones (stick-slip friction, finite or delayed brakes, lag, ripple,
        reflected rotor inertia, disturbances, jitter) raise ConfigError here (docs/models.md).
    integrator, brake_model, lock_inertia, drive, contacts, limits : see
        :class:`MujocoSimulator`.

    Returns
    -------
    SimResult
        Samples at the control instants; ``meta["engine"] == "mujoco"``, and
        ``meta["max_passive_motor_force"]``: the largest |qfrc_applied + qfrc_actuator| MuJoCo
        applied to a passive joint at any step (N m; 0.0), and
        ``meta["joint_limits_engaged"]``: the joints whose MuJoCo limit was active (empty when
        the run stayed within the model).

    Raises whatever the controller raises, with the run so far as the exception's
    ``result`` attribute.
    """
    sim = MujocoSimulator(arm, dt_control=dt_control, substeps=substeps, dt=dt,
                          integrator=integrator, brake_model=brake_model,
                          lock_inertia=lock_inertia, drive=drive, contacts=contacts,
                          limits=limits)
    return run_loop(sim, controller, q0=q0, qd0=qd0, duration=duration, locked=locked,
                    brake_schedule=brake_schedule, log=log, sensor=sensor, rng=rng, meta=meta,
                    until=until, effects=effects, record_every=record_every,
                    memory_budget=memory_budget)
