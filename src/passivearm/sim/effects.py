"""Hardware effects of the plant, the sensors and the computer, as data (docs/method.md
section 12).

Each effect is a frozen dataclass whose default changes nothing; fields are a scalar
(broadcast) or one value per joint (:class:`Friction`, :class:`Sensor`), per motor
(:class:`Actuator`) or per brake (:class:`Brake`). :class:`Effects` bundles them for
:func:`passivearm.sim.simulate`::

    simulate(plant, controller, q0=q0, duration=2.0, rng=np.random.default_rng(1),
             effects=Effects(friction=Friction(coulomb=[0.3, 0.005], static=[0.35, 0.006],
                                               stribeck_velocity=0.01),
                             actuator=Actuator(lag=2e-3, gear=100, rotor_inertia=2.4e-5),
                             brake=Brake(engage_delay=0.02, holding_torque=5.0),
                             sensor=Sensor(counts_per_rev=40000, velocity="difference",
                                           cutoff=50.0),
                             delay=1))

The models (one formula each, shared by the readable simulator and the compiled rollout):

friction (per joint, on top of the arm's own viscous and Coulomb terms, which are the
    controller's model)::

        slipping:  tau_f = D qd + s K(|qd|),   K(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2)
        sticking:  qd = 0 while the torque needed to hold the joint |tau_c| <= F_s

    where s is the slip direction (sgn qd). A sticking joint is a constraint of the plant
    (like a locked brake, docs/method.md section 8); it breaks away when |tau_c| > F_s and sticks
    again when its velocity reaches zero. With v_s = 0 (or F_s = F_c) it is Coulomb friction
    with stiction.
brake (per passive joint with a brake): a command takes effect ``engage_delay`` /
    ``release_delay`` s later; an engaged brake with finite ``holding_torque`` H adds H to the
    joint's static limit and ``kinetic_torque`` to its kinetic friction (so it slips under a
    larger load and sticks again); H = inf is the ideal brake (impact on engagement).
actuator (per motor, joint-side torques)::

        u_k = rate_limit(clip(tau_k, torque_limit), u_{k-1}, rate_limit dt) + noise_std w_k
        T da/dt = u - a              (first-order current-loop lag, a = u when T = 0)
        tau_joint = a + ripple sin(ripple_cycles gear q + ripple_phase)

    and the plant's mass matrix gets gear^2 rotor_inertia on the motor's joint (reflected
    rotor inertia; rotor_inertia on the motor side).
disturbance: a torque at a joint, or a force at a frame mapped by the frame's Jacobian,
    tau = J^T F; sampled at the control instants and held.
sensor (per joint)::

        q_meas  = res round((q + bias + noise w) / res)          (res = 0: no quantisation)
        qd_meas = qd + velocity_bias + velocity_noise w           ("measured": a tachometer)

    or the velocity estimated from q_meas (``"difference"``: backward difference and an
    optional first-order low-pass; ``"kalman"``: a model-based Kalman filter), see
    :mod:`passivearm.control.estimation`.
computation: the torque computed at t_k is applied at t_{k + delay}; with ``jitter`` J > 0
    it takes effect at t_k + U(0, J) (the previous torque is held until then).

Random numbers are drawn once per run by :meth:`Effects.draws` from the Generator passed to
``simulate`` (no global state), in a fixed order, as standard normals and uniforms that the
effects then scale; the compiled rollout takes the same arrays, so both paths give the same
numbers on the same seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from passivearm._checks import real_array
from passivearm.errors import ConfigError, InputError
from passivearm.kernels.effects import sense, stribeck_into

VELOCITY_MODES = ("measured", "difference", "kalman")


def _vec(owner: str, name: str, value, *, nonneg=True, positive=False, allow_inf=False):
    """value as a read-only float array (scalar or 1-D), checked."""
    if isinstance(value, (str, bytes)) or value is None or np.iscomplexobj(value):
        raise InputError(f"{owner}.{name} = {value!r} must be a real number or a list of "
                         "real numbers")
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{owner}.{name} = {value!r} must be a real number or a list of "
                         "real numbers") from None
    if a.ndim > 1:
        raise ConfigError(f"{owner}.{name} must be a number or a list of numbers, got shape "
                          f"{a.shape}")
    bad = np.isnan(a) | (np.isinf(a) & (not allow_inf))
    if np.any(bad):
        raise ConfigError(f"{owner}.{name} must be finite{' or inf' if allow_inf else ''}, got "
                          f"{a.tolist()}")
    if positive and np.any(a <= 0):
        raise ConfigError(f"{owner}.{name} must be > 0, got {a.tolist()}")
    if nonneg and np.any(a < 0):
        raise ConfigError(f"{owner}.{name} must be >= 0, got {a.tolist()}")
    a.flags.writeable = False
    return a


def _per(owner: str, name: str, a: np.ndarray, size: int, what: str) -> np.ndarray:
    """a broadcast to (size,): one value, or exactly one per ``what``."""
    if a.ndim == 1 and a.size not in (1, size):
        raise ConfigError(f"{owner}.{name} has {a.size} entries; give one or {size} (one per "
                          f"{what})")
    return np.array(np.broadcast_to(a.reshape(-1) if a.ndim else a, (size,)), dtype=float)


def _check_fields(obj, spec: dict):
    for f in fields(obj):
        if f.name in spec:
            object.__setattr__(obj, f.name, _vec(type(obj).__name__, f.name,
                                                 getattr(obj, f.name), **spec[f.name]))


# -- friction --------------------------------------------------------------------------------
def stribeck(v, coulomb, static, stribeck_velocity):
    """K(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2), N m, for speeds v = |qd| >= 0 (rad/s);
    F_c where v_s = 0. Arrays broadcast."""
    args = np.broadcast_arrays(*(np.asarray(a, float) for a in (v, coulomb, static,
                                                                  stribeck_velocity)))
    flat = [np.ascontiguousarray(a).reshape(-1) for a in args]
    out = np.empty(flat[0].size)
    stribeck_into(*flat, out)  # the kernels' formula (kernels.effects.stribeck_value)
    return out.reshape(args[0].shape) if args[0].ndim else float(out[0])


def friction_torque(qd, viscous, coulomb, static, stribeck_velocity, smoothing=0.0,
                    direction=None):
    """The friction torque in b (it opposes the motion), N m, shape of qd:

        tau_f = D qd + sgn(qd) K(|qd|)                          (smoothing = 0)
        tau_f = D qd + tanh(qd / smoothing) K(|qd|)             (smoothing > 0, rad/s)

    with K of :func:`stribeck`. ``direction`` (+-1 per joint) replaces sgn(qd) (the slip
    direction of the stick-slip model, fixed over an integrator step). The regularised form
    (smoothing > 0) is what a controller's friction compensation should use: it gives no
    torque to a joint at rest, however noisy its velocity reading below ``smoothing``.
    """
    qd = np.asarray(qd, float)
    k = stribeck(np.abs(qd), coulomb, static, stribeck_velocity)
    if direction is not None:
        s = np.asarray(direction, float)
    elif np.any(np.asarray(smoothing) > 0):
        sm = np.broadcast_to(np.asarray(smoothing, float), qd.shape)
        s = np.where(sm > 0, np.tanh(qd / np.where(sm > 0, sm, 1.0)), np.sign(qd))
    else:
        s = np.sign(qd)
    return viscous * qd + s * k


@dataclass(frozen=True)
class Friction:
    """Plant friction per joint, beyond the arm model's (module doc).

    Parameters
    ----------
    viscous : D, N m s/rad.  coulomb : F_c (kinetic), N m.
    static : F_s >= F_c, N m: the largest torque a sticking joint resists; default F_c.
    stribeck_velocity : v_s, rad/s (0: no Stribeck dip, kinetic friction F_c at any speed).
    """

    viscous: Any = 0.0
    coulomb: Any = 0.0
    static: Any = None
    stribeck_velocity: Any = 0.0

    def __post_init__(self):
        if self.static is None:
            object.__setattr__(self, "static", self.coulomb)
        _check_fields(self, {k: {} for k in ("viscous", "coulomb", "static",
                                             "stribeck_velocity")})
        fc, fs = np.broadcast_arrays(self.coulomb, self.static)
        if np.any(fs < fc):
            raise ConfigError(f"Friction.static {np.asarray(self.static).tolist()} must be >= "
                              f"coulomb {np.asarray(self.coulomb).tolist()} (stiction is at "
                              "least the kinetic friction)")

    def arrays(self, n: int) -> dict[str, np.ndarray]:
        """viscous, coulomb, static, stribeck_velocity as (n,) arrays."""
        return {k: _per("Friction", k, getattr(self, k), n, "joint")
                for k in ("viscous", "coulomb", "static", "stribeck_velocity")}

    def kinetic(self, v, n: int | None = None):
        """K(v) (module doc), N m, for speeds v >= 0 (rad/s), per joint."""
        v = np.asarray(v, float)
        a = self.arrays(v.shape[-1] if n is None else n)
        return stribeck(v, a["coulomb"], a["static"], a["stribeck_velocity"])

    def torque(self, qd, *, smoothing=0.0):
        """The friction torque in b, N m (n,) (:func:`friction_torque`)."""
        qd = np.asarray(qd, float)
        a = self.arrays(qd.shape[-1])
        return friction_torque(qd, a["viscous"], a["coulomb"], a["static"],
                               a["stribeck_velocity"], smoothing)

    @property
    def active(self) -> bool:
        return any(np.any(np.asarray(getattr(self, k)) != 0) for k in ("viscous", "coulomb",
                                                                       "static"))


# -- actuator --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Actuator:
    """The motors, per motor in the order of ``arm.actuation.active`` (module doc).

    Parameters
    ----------
    torque_limit : largest |tau| at the joint, N m (inf: none; the arm's own limit applies too).
    rate_limit : largest |d tau / dt|, N m/s (inf: none).
    lag : first-order time constant of the torque (current) loop, s (0: none).
    gear : reduction ratio N (joint turns once per N motor turns), >= 1 typically.
    rotor_inertia : motor-side rotor inertia, kg m^2; the plant gets N^2 of it on the joint.
    noise_std : additive Gaussian torque noise, N m, drawn per control period.
    ripple, ripple_cycles, ripple_phase : torque ripple amplitude (N m), cycles per motor
        revolution and phase (rad): + ripple sin(ripple_cycles gear q + ripple_phase).
    """

    torque_limit: Any = math.inf
    rate_limit: Any = math.inf
    lag: Any = 0.0
    gear: Any = 1.0
    rotor_inertia: Any = 0.0
    noise_std: Any = 0.0
    ripple: Any = 0.0
    ripple_cycles: Any = 0.0
    ripple_phase: Any = 0.0

    def __post_init__(self):
        _check_fields(self, {
            "torque_limit": {"positive": True, "allow_inf": True},
            "rate_limit": {"positive": True, "allow_inf": True},
            "lag": {}, "gear": {"positive": True}, "rotor_inertia": {}, "noise_std": {},
            "ripple": {}, "ripple_cycles": {}, "ripple_phase": {"nonneg": False}})

    def arrays(self, r: int) -> dict[str, np.ndarray]:
        return {f.name: _per("Actuator", f.name, getattr(self, f.name), r, "motor")
                for f in fields(self)}


# -- brake -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Brake:
    """The holding brakes, per brake in the order of ``arm.actuation.brakes`` (module doc).

    Parameters
    ----------
    engage_delay, release_delay : s from the command to the brake's effect.
    holding_torque : the largest torque the engaged brake holds, N m (inf: ideal, rigid).
    kinetic_torque : the torque of the engaged brake while the joint slips, N m; default
        ``holding_torque``; must not exceed it.
    """

    engage_delay: Any = 0.0
    release_delay: Any = 0.0
    holding_torque: Any = math.inf
    kinetic_torque: Any = None

    def __post_init__(self):
        if self.kinetic_torque is None:
            object.__setattr__(self, "kinetic_torque", self.holding_torque)
        _check_fields(self, {"engage_delay": {}, "release_delay": {},
                             "holding_torque": {"allow_inf": True},
                             "kinetic_torque": {"allow_inf": True}})
        h, k = np.broadcast_arrays(self.holding_torque, self.kinetic_torque)
        if np.any(k > h):
            raise ConfigError(f"Brake.kinetic_torque {np.asarray(self.kinetic_torque).tolist()}"
                              f" must not exceed holding_torque "
                              f"{np.asarray(self.holding_torque).tolist()}")
        if np.any(np.isinf(k) & ~np.isinf(h)):
            raise ConfigError("Brake.kinetic_torque may be inf only where holding_torque is")

    def arrays(self, nb: int) -> dict[str, np.ndarray]:
        return {f.name: _per("Brake", f.name, getattr(self, f.name), nb, "brake")
                for f in fields(self)}


# -- disturbance -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Disturbance:
    """An external torque at ``joint`` or force at ``frame``, on t0 <= t < t1.

    Parameters
    ----------
    torque : N m, a number or a callable t -> number (at ``joint``).
    force : N, (fx, fy) on a planar arm or (fx, fy, fz), or a callable t -> that (at
        ``frame``: ``"tip"`` on a planar arm, a frame name of a URDF/MJCF arm).
    joint : name or index (with ``torque``).  frame : (with ``force``).
    t0, t1 : s, the window in which it acts.
    """

    torque: Any = None
    force: Any = None
    joint: Any = None
    frame: str = "tip"
    t0: float = 0.0
    t1: float = math.inf

    def __post_init__(self):
        if (self.torque is None) == (self.force is None):
            raise ConfigError("a Disturbance needs exactly one of torque (at a joint) or force "
                              "(at a frame)")
        if self.torque is not None and self.joint is None:
            raise ConfigError("a Disturbance torque needs joint = the joint it acts on")
        if not (math.isfinite(self.t0) and self.t1 > self.t0):
            raise ConfigError(f"Disturbance window t0 = {self.t0}, t1 = {self.t1}: need a "
                              "finite t0 < t1")
        for k in ("torque", "force"):
            v = getattr(self, k)
            if v is not None and not callable(v):
                a = np.asarray(v, float)
                if not np.all(np.isfinite(a)):
                    raise ConfigError(f"Disturbance.{k} must be finite, got {a.tolist()}")

    def value(self, t: float):
        """The torque (float) or force (array) at time t, zero outside the window."""
        on = self.t0 <= t < self.t1
        if self.torque is not None:
            v = self.torque(t) if callable(self.torque) else self.torque
            return float(v) if on else 0.0
        v = np.asarray(self.force(t) if callable(self.force) else self.force, float)
        return v if on else np.zeros_like(v)


def disturbance_map(arm, disturbances: Sequence[Disturbance]):
    """A function (t, q) -> joint torques (n,) of the disturbances on ``arm`` (tau = J^T F
    for forces), or None if there are none."""
    if not disturbances:
        return None
    parts = []
    for d in disturbances:
        if d.torque is not None:
            parts.append(("torque", arm.joint_index(d.joint), d))
        else:
            f0 = np.asarray(d.value(d.t0), float)
            names = _frame_coords(arm, d.frame, f0.size)
            parts.append(("force", arm.coordinates(names), d))

    def tau_ext(t, q):
        out = np.zeros(arm.n)
        for kind, where, d in parts:
            if kind == "torque":
                out[where] += d.value(t)
            else:
                F = d.value(t)
                if np.any(F):
                    out += where.jacobian(q).T @ F
        return out

    return tau_ext


def _frame_coords(arm, frame: str, dim: int) -> list[str]:
    from passivearm.model.planar import PlanarArm

    if isinstance(arm, PlanarArm):
        if frame != "tip":
            raise ConfigError(f"a force on a planar arm acts at frame 'tip', not {frame!r}")
        if dim != 2:
            raise ConfigError(f"a force on a planar arm is (fx, fy) in N; got {dim} components")
        return ["x", "y"]
    if dim != 3:
        raise ConfigError(f"a force at frame {frame!r} is (fx, fy, fz) in N; got {dim}")
    return [f"{frame}.x", f"{frame}.y", f"{frame}.z"]


# -- sensor ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sensor:
    """What the controller sees, per joint (module doc).

    Parameters
    ----------
    resolution : encoder quantisation, rad per count (0: none); or ``counts_per_rev``.
    noise, bias : Gaussian noise std and constant offset of the position, rad.
    velocity : ``"measured"`` (tachometer), ``"difference"`` or ``"kalman"`` (estimated
        from the measured positions, :mod:`passivearm.control.estimation`).
    velocity_noise, velocity_bias : of the measured velocity, rad/s.
    cutoff : low-pass corner of the ``"difference"`` estimate, Hz (None: no filter).
    acceleration_std : ``"kalman"``: the process noise, rad/s^2 (how far the true
        acceleration may differ from the model's).
    """

    resolution: Any = 0.0
    noise: Any = 0.0
    velocity_noise: Any = 0.0
    bias: Any = 0.0
    velocity_bias: Any = 0.0
    velocity: str = "measured"
    cutoff: float | None = None
    counts_per_rev: Any = None
    acceleration_std: float = 50.0

    def __post_init__(self):
        if self.counts_per_rev is not None:
            c = _vec("Sensor", "counts_per_rev", self.counts_per_rev, positive=True)
            if np.any(np.asarray(self.resolution) != 0):
                raise ConfigError("give Sensor.resolution or counts_per_rev, not both")
            object.__setattr__(self, "resolution", 2 * math.pi / c)
        _check_fields(self, {"resolution": {}, "noise": {}, "velocity_noise": {},
                             "bias": {"nonneg": False}, "velocity_bias": {"nonneg": False}})
        if self.velocity not in VELOCITY_MODES:
            raise ConfigError(f"Sensor.velocity = {self.velocity!r}: must be one of "
                              f"{', '.join(map(repr, VELOCITY_MODES))}")
        if self.cutoff is not None and not (math.isfinite(self.cutoff) and self.cutoff > 0):
            raise ConfigError(f"Sensor.cutoff = {self.cutoff}: a positive frequency in Hz")
        if self.cutoff is not None and self.velocity != "difference":
            raise ConfigError("Sensor.cutoff applies to velocity = 'difference' only")
        if not (math.isfinite(self.acceleration_std) and self.acceleration_std > 0):
            raise ConfigError(f"Sensor.acceleration_std = {self.acceleration_std}: must be > 0")

    def arrays(self, n: int) -> dict[str, np.ndarray]:
        return {k: _per("Sensor", k, getattr(self, k), n, "joint")
                for k in ("resolution", "noise", "velocity_noise", "bias", "velocity_bias")}

    def measure(self, q, qd, zq=None, zqd=None):
        """(q_meas, qd_meas) from the true state and standard normals zq, zqd (n,) (module
        doc; :func:`passivearm.kernels.effects.sense`); qd_meas is the tachometer reading
        (estimators replace it)."""
        q = np.ascontiguousarray(real_array("q", q, finite=False))
        n = q.shape[0] if q.ndim == 1 else -1
        if n < 0:
            raise InputError(f"q has shape {q.shape}; it must be one angle per joint")
        a = self.arrays(n)
        z = np.zeros(n)

        def vec(name, x):
            return z if x is None else np.ascontiguousarray(real_array(name, x, (n,),
                                                                       finite=False))

        qm, qdm = np.empty(n), np.empty(n)
        sense(a["resolution"], a["noise"], a["bias"], a["velocity_noise"], a["velocity_bias"],
              q, vec("qd", qd), vec("zq", zq), vec("zqd", zqd), qm, qdm)
        return qm, qdm

    def read(self, q, qd, rng=None):
        """(q_meas, qd_meas) drawing the noise from ``rng`` (a numpy Generator)."""
        noisy = np.any(np.asarray(self.noise)) or np.any(np.asarray(self.velocity_noise))
        if noisy and rng is None:
            raise ConfigError("a noisy sensor needs rng=numpy.random.default_rng(seed)")
        n = np.shape(q)[0]
        zq = rng.standard_normal(n) if noisy else None
        zqd = rng.standard_normal(n) if noisy else None
        return self.measure(q, qd, zq, zqd)

    @property
    def noisy(self) -> bool:
        return bool(np.any(np.asarray(self.noise)) or np.any(np.asarray(self.velocity_noise)))


# -- the bundle ------------------------------------------------------------------------------
class EffectDraws(NamedTuple):
    """Every random number of one run of N control samples (standard normals unless noted):
    zq, zqd (N, n) sensor noise; ztau (N, r) torque noise; ujit (N,) uniforms in [0, 1)."""

    zq: np.ndarray
    zqd: np.ndarray
    ztau: np.ndarray
    ujit: np.ndarray


@dataclass(frozen=True)
class Effects:
    """All hardware effects of one run (module doc); every part off by default.

    Parameters
    ----------
    friction : :class:`Friction`.  actuator : :class:`Actuator`.  brake : :class:`Brake`.
    disturbances : :class:`Disturbance` sequence.  sensor : :class:`Sensor`.
    estimator : an explicit velocity estimator (:mod:`passivearm.control.estimation`),
        overriding ``sensor.velocity``.
    delay : computation delay, whole control periods (int >= 0).
    jitter : s, 0 <= jitter < dt_control: the torque takes effect U(0, jitter) after t_k.
    """

    friction: Friction | None = None
    actuator: Actuator | None = None
    brake: Brake | None = None
    disturbances: Sequence[Disturbance] = field(default=())
    sensor: Sensor | None = None
    estimator: Any = None
    delay: int = 0
    jitter: float = 0.0

    def __post_init__(self):
        for name, cls in (("friction", Friction), ("actuator", Actuator), ("brake", Brake),
                          ("sensor", Sensor)):
            v = getattr(self, name)
            if v is not None and not isinstance(v, cls):
                raise ConfigError(f"Effects.{name} must be a passivearm.sim.effects."
                                  f"{cls.__name__}, got {type(v).__name__}")
        d = self.disturbances
        if isinstance(d, Disturbance):
            d = (d,)
        d = tuple(d)
        if any(not isinstance(x, Disturbance) for x in d):
            raise ConfigError("Effects.disturbances must be Disturbance objects")
        object.__setattr__(self, "disturbances", d)
        if isinstance(self.delay, bool) or int(self.delay) != self.delay or self.delay < 0:
            raise ConfigError(f"Effects.delay = {self.delay!r}: a whole number of control "
                              "periods >= 0")
        object.__setattr__(self, "delay", int(self.delay))
        if not (math.isfinite(self.jitter) and self.jitter >= 0):
            raise ConfigError(f"Effects.jitter = {self.jitter!r}: a time >= 0 in s")

    @property
    def plant_side(self) -> bool:
        """Whether any effect acts inside the plant's integration (friction, actuator lag,
        ripple or rotor inertia, finite or delayed brakes, disturbances, jitter)."""
        a = self.actuator
        act = a is not None and (np.any(a.lag > 0) or np.any(a.ripple != 0)
                                 or np.any(a.rotor_inertia > 0))
        b = self.brake
        brk = b is not None and (np.any(np.isfinite(b.holding_torque))
                                 or np.any(b.engage_delay > 0) or np.any(b.release_delay > 0))
        return bool((self.friction is not None and self.friction.active) or act or brk
                    or self.disturbances or self.jitter > 0)

    @property
    def random(self) -> bool:
        """Whether the run draws random numbers (noise or jitter)."""
        return bool((self.sensor is not None and self.sensor.noisy)
                    or (self.actuator is not None and np.any(self.actuator.noise_std > 0))
                    or self.jitter > 0)

    def draws(self, rng, N: int, n: int, r: int) -> EffectDraws:
        """The run's random numbers from ``rng``, always in the order zq, zqd, ztau, ujit (so
        a seed gives the same sequences whichever effects are on); zeros without rng."""
        if rng is None:
            if self.random:
                raise ConfigError("these effects draw noise or jitter: pass "
                                  "rng=numpy.random.default_rng(seed)")
            return EffectDraws(np.zeros((N, n)), np.zeros((N, n)), np.zeros((N, r)),
                               np.zeros(N))
        return EffectDraws(rng.standard_normal((N, n)), rng.standard_normal((N, n)),
                           rng.standard_normal((N, r)), rng.random(N))

    def check(self, arm, dt_control: float):
        """Sizes against the arm and timing against the control period; ConfigError."""
        n, r, nb = arm.n, arm.actuation.r, len(arm.actuation.brakes)
        if self.friction is not None:
            self.friction.arrays(n)
        if self.actuator is not None:
            self.actuator.arrays(r)
        if self.brake is not None:
            if nb == 0:
                raise ConfigError("Effects.brake given but the arm has no brakes")
            self.brake.arrays(nb)
        if self.sensor is not None:
            self.sensor.arrays(n)
        if self.jitter >= dt_control:
            raise ConfigError(f"Effects.jitter = {self.jitter:g} s must be shorter than the "
                              f"control period {dt_control:g} s")
        for d in self.disturbances:
            if d.torque is not None:
                arm.joint_index(d.joint)

__all__ = ["Actuator", "Brake", "Disturbance", "EffectDraws", "Effects", "Friction", "Sensor",
           "VELOCITY_MODES", "disturbance_map", "friction_torque", "stribeck"]
