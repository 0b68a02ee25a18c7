"""A controller on CAN motors, failing safe: :class:`HardwareConfig`, :class:`HardwareRig`
and :func:`run_hardware`, whose result is a :class:`~passivearm.sim.SimResult`.

    config = HardwareConfig.from_specs("can0", motors=["phi=1:AK80-6-V2"],
                                       encoders=["psi=2:AK80-6-V2"], period=2e-3)
    result = run_hardware(controller, config, duration=3.0)
    result.status.summary(); result.to_npz("run.npz")

Every joint of the arm has one device: an active joint a :class:`~passivearm.hardware.ak.
AKMotor` commanded in pure torque (kp = kd = 0), a passive joint an encoder, which for a motor
is a :class:`~passivearm.hardware.devices.ZeroTorqueEncoder` (kp = kd = tau = 0 in every
frame: it is read, never driven). A run:

1. opens the bus and enables every motor, each answering with its state (none within
   ``start_timeout``: nothing else is sent, every motor is disabled, :class:`MotorLost`);
   re-zeroes only the joints listed in ``zero``; checks the first readings against the
   joint ranges;
2. runs the controller through :class:`~passivearm.hardware.loop.ControlLoop` at ``period``:
   each period waits (up to ``read_budget`` of the period) for every device's answer to the
   last frame, calls the control period on those fresh readings only, sends the torques and
   the passive joints' zero-torque frames. A period without every answer calls no
   controller: the last frames are sent again (the motor holds its torque anyway) and the
   miss is counted;
3. stops, disabling every motor, at the end and on every safety stop:

   ==================  ===========================================================
   ``motor_lost``      a device has not answered for ``timeout`` (default 3 periods)
   ``joint_range``     a reading outside the joint's range
   ``velocity_limit``  |qd| above the joint's velocity limit
   ``torque_limit``    the law needed more than the torque limit (clipped) for longer
                       than ``saturation_time``
   ``interrupted``     Ctrl-C (KeyboardInterrupt)
   ``bus_error``       the bus refused a frame
   ==================  ===========================================================

   and on a controller error (a dynamic singularity, a non-finite torque), which the status
   reports as the simulator does (``singular``, ``diverged``). Any other exception also
   disables every motor, then propagates.

The result holds the periods run with fresh readings: t, q, qd (measured), tau (sent), the
brake states, the measure, x, y (planar arms), the reference, and the signals
``tau_measured`` (n,) (each device's torque reading) and ``period`` (the time since the
previous period's start, s). ``meta["timing"]`` has the period p50/p99/max, the jitter p99,
the overruns and the compute times; ``meta["missed"]`` the missed answers per joint; the
status the stop (``motor_lost``, ``safety_stop``, ``interrupted``) with its event, and the
``overrun`` and ``answer_missed`` events.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from passivearm.errors import ConfigError, PassiveArmError
from passivearm.hardware.ak import AKMotor, ak_model
from passivearm.hardware.can import BusError, CanBus
from passivearm.hardware.devices import VirtualBrake, ZeroTorqueEncoder
from passivearm.hardware.loop import ControlLoop, as_controller
from passivearm.sim.status import Event, RunStatus, assess, default_settle_time


class SafetyStop(PassiveArmError, RuntimeError):
    """A hardware run stopped by a safety check (module doc): ``kind`` (the event),
    ``joint`` (or None) and ``detail``."""

    #: the timing of the periods run before the stop (``ControlLoop`` attaches it), or None
    loop_stats: dict | None = None

    def __init__(self, message: str, kind: str, joint=None, **detail):
        super().__init__(message)
        self.kind, self.joint, self.detail = kind, joint, detail


class MotorLost(SafetyStop):
    """A motor (or encoder) stopped answering."""


@dataclass(frozen=True)
class JointDevice:
    """The device of one joint: ``kind`` ``"motor"`` (driven) or ``"encoder"`` (a motor in
    zero-torque mode), its CAN ``motor_id``, AK ``model``, ``direction`` (+1/-1) and
    ``offset`` (rad, the joint angle at the motor's zero)."""

    joint: str
    kind: str
    motor_id: int
    model: str
    direction: int = 1
    offset: float = 0.0

    @classmethod
    def parse(cls, spec: str, kind: str) -> JointDevice:
        """``"phi=1:AK80-6-V2"`` (joint = CAN id : model); ConfigError naming the form."""
        form = f"--{kind} JOINT=ID:MODEL, for example phi=1:AK80-6-V2"
        if not isinstance(spec, str) or "=" not in spec or ":" not in spec.split("=", 1)[1]:
            raise ConfigError(f"{kind} {spec!r} must read {form}")
        joint, rest = spec.split("=", 1)
        ident, model = rest.split(":", 1)
        try:
            mid = int(ident)
        except ValueError:
            raise ConfigError(f"{kind} {spec!r}: the CAN id {ident!r} is not an integer "
                              f"({form})") from None
        if not 1 <= mid <= 127:
            raise ConfigError(f"{kind} {spec!r}: CAN id {mid} must be in 1..127")
        return cls(joint.strip(), kind, mid, ak_model(model.strip()).name)


@dataclass
class HardwareConfig:
    """Everything a hardware run needs besides the controller (module doc).

    Attributes
    ----------
    channel, interface : the CAN channel and python-can interface (``socketcan``,
        ``virtual``, ``udp_multicast``).
    devices : one :class:`JointDevice` per joint.
    period : control period, s (default 2 ms, 500 Hz).
    timeout : s without an answer before ``motor_lost`` (default 3 periods).
    read_budget : fraction of the period spent waiting for the answers (default 0.5).
    start_timeout : s each motor has to answer the enable frame (default 0.1 s).
    ranges : joint -> (lo, hi) rad, the allowed readings; default the arm's file ranges,
        else 0.95 of the motor's position range about its zero.
    velocity_limit : joint -> rad/s (or one number for all); default 0.8 of the motor's
        velocity range (its answers saturate at the range).
    torque_limit : (r,) N m; default the smaller of the arm's limit and the motor's range.
    saturation_time : s the law may need more than the limit before ``torque_limit``
        (default 0.2 s).
    zero : joints whose motors are re-zeroed at the start (default none: never unless told).
    spin : s before each deadline waited in short sleeps (default 0.3 ms).
    overrun : after an overrun, ``"catch_up"`` (default: the next period at once, every grid
        instant run) or ``"skip"`` (wait for the next grid instant still ahead)
        (:class:`~passivearm.hardware.loop.ControlLoop`).
    """

    channel: str = "can0"
    interface: str = "socketcan"
    devices: tuple = ()
    period: float = 2e-3
    timeout: float | None = None
    read_budget: float = 0.5
    start_timeout: float = 0.1
    ranges: dict = field(default_factory=dict)
    velocity_limit: dict | float | None = None
    torque_limit: tuple | None = None
    saturation_time: float = 0.2
    zero: tuple = ()
    spin: float = 3e-4
    overrun: str = "catch_up"

    def __post_init__(self):
        if self.overrun not in ("catch_up", "skip"):
            raise ConfigError(f"hardware overrun {self.overrun!r} must be 'catch_up' or "
                              "'skip'")
        if not (isinstance(self.period, (int, float)) and math.isfinite(self.period)
                and self.period > 0):
            raise ConfigError(f"hardware period {self.period!r} must be a positive time in s")
        if self.timeout is None:
            self.timeout = 3 * self.period
        for name in ("timeout", "start_timeout", "saturation_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"hardware {name} {v!r} must be a positive time in s")
        if not 0 < self.read_budget < 1:
            raise ConfigError(f"hardware read_budget {self.read_budget!r} must be a fraction "
                              "of the period in (0, 1)")
        ids = [d.motor_id for d in self.devices]
        dup = {i for i in ids if ids.count(i) > 1}
        if dup:
            raise ConfigError(f"CAN id {min(dup)} is given to two joints; each motor needs "
                              "its own id")
        joints = [d.joint for d in self.devices]
        dupj = {j for j in joints if joints.count(j) > 1}
        if dupj:
            raise ConfigError(f"joint {sorted(dupj)[0]!r} has two devices; give one "
                              "--motor or --encoder per joint")

    @classmethod
    def from_specs(cls, channel="can0", *, motors=(), encoders=(), directions=None,
                   offsets=None, **kw) -> HardwareConfig:
        """From the CLI's ``--motor phi=1:AK80-6-V2`` and ``--encoder psi=2:AK80-6-V2``
        strings, with ``directions`` and ``offsets`` as joint -> value."""
        devs = [JointDevice.parse(s, "motor") for s in motors]
        devs += [JointDevice.parse(s, "encoder") for s in encoders]
        directions, offsets = dict(directions or {}), dict(offsets or {})
        for j in list(directions) + list(offsets):
            if j not in {d.joint for d in devs}:
                raise ConfigError(f"direction/offset given for joint {j!r}, which has no "
                                  "motor or encoder")
        out = []
        for d in devs:
            di = directions.get(d.joint, 1)
            if di not in (1, -1):
                raise ConfigError(f"direction of {d.joint} = {di!r} must be 1 or -1")
            off = offsets.get(d.joint, 0.0)
            if isinstance(off, bool) or not isinstance(off, (int, float)) or not math.isfinite(
                    off):
                raise ConfigError(f"offset of {d.joint} = {off!r} must be a finite angle "
                                  "in rad")
            out.append(JointDevice(d.joint, d.kind, d.motor_id, d.model, int(di), float(off)))
        return cls(channel=channel, devices=tuple(out), **kw)

    def as_dict(self) -> dict:
        """Plain data (for a result's meta): every field, the devices as dicts, tuples as
        lists."""
        d = asdict(self)
        d["ranges"] = {k: list(v) for k, v in self.ranges.items()}
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


class HardwareRig:
    """The devices of an arm on one bus, and the fail-safe read/write of the loop (module
    doc). ``brakes`` maps a braked joint to its :class:`~passivearm.hardware.devices.Brake`
    (default a :class:`~passivearm.hardware.devices.VirtualBrake` per braked joint);
    ``encoders`` maps a joint to any other :class:`~passivearm.hardware.devices.Encoder`
    (a plug-in sensor instead of a motor in zero-torque mode)."""

    def __init__(self, arm, config: HardwareConfig, *, bus: CanBus | None = None,
                 brakes=None, encoders=None, clock=time.perf_counter):
        self.arm, self.config, self.clock = arm, config, clock
        names = list(arm.joint_names)
        extra = {}
        for j, enc in dict(encoders or {}).items():
            arm.joint_index(j)
            extra[j] = enc
        by_joint = {}
        for d in config.devices:
            if d.joint not in names:
                raise ConfigError(f"{d.kind} for joint {d.joint!r}: the arm's joints are "
                                  f"{names}")
            by_joint[d.joint] = d
        active = set(arm.actuation.active)
        for i, j in enumerate(names):
            d = by_joint.get(j)
            if d is None and j not in extra:
                what = "--motor" if i in active else "--encoder"
                raise ConfigError(f"joint {j!r} has no device; give {what} {j}=ID:MODEL")
            if j in extra and i in active:
                raise ConfigError(f"joint {j!r} is driven: a plug-in encoder reads a passive "
                                  "joint only; give the driven joint a --motor")
            if d is not None and j in extra:
                raise ConfigError(f"joint {j!r} has a CAN device and a plug-in encoder; "
                                  "give one")
            if d is not None and i in active and d.kind != "motor":
                raise ConfigError(f"joint {j!r} is driven: give it as --motor, not "
                                  f"--{d.kind}")
            if d is not None and i not in active and d.kind == "motor":
                raise ConfigError(f"joint {j!r} is passive: it is read, never driven; give "
                                  f"it as --encoder {j}={d.motor_id}:{d.model}")
        vl = config.velocity_limit if isinstance(config.velocity_limit, dict) else {}
        for what, keys in (("range", config.ranges), ("velocity_limit", vl)):
            for j in keys:
                if j not in names:
                    raise ConfigError(f"{what} given for joint {j!r}; the arm's joints are "
                                      f"{names}")
        for j in config.zero:
            if j not in by_joint:
                raise ConfigError(f"zero: joint {j!r} has no motor to re-zero")
        if bus is None and config.devices:
            bus = CanBus(config.channel, config.interface, clock=clock)
            self._own_bus = True
        else:
            self._own_bus = False
        self.bus = bus
        self.motors: dict[str, AKMotor] = {}
        self.devices: list = []     # per joint: the AKMotor (driven) or encoder (passive)
        for i, j in enumerate(names):
            if j in extra:
                self.devices.append(extra[j])
                continue
            d = by_joint[j]
            m = AKMotor(bus, d.motor_id, d.model, direction=d.direction, offset=d.offset,
                        clock=clock)
            self.motors[j] = m
            self.devices.append(m if i in active else ZeroTorqueEncoder(m))
        self.active = list(arm.actuation.active)
        self.passive = [i for i in range(arm.n) if i not in set(self.active)]
        self.brakes = dict(brakes) if brakes is not None else {
            names[i]: VirtualBrake() for i in arm.actuation.brakes}
        self.ranges = self._ranges()
        self.vmax = self._velocity_limits()
        self.torque_limit = self._torque_limit()
        n = arm.n
        self.missed = np.zeros(n, np.int64)
        #: per device, the clock time of the first frame sent since its last answer was
        #: read (NaN: none waiting); a device is lost once it has waited ``timeout``
        self.asked_at = np.full(n, np.nan)
        self._tau = np.zeros(len(self.active))
        self.enabled = False
        self.disabled_at: float | None = None
        self.started_at: float | None = None
        self.enabled_at: dict[str, float] = {}
        self.torque_frames = 0
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._taum = np.zeros(n)

    # -- limits ----------------------------------------------------------------------------
    def _model(self, i):
        dev = self.devices[i]
        m = dev if isinstance(dev, AKMotor) else getattr(dev, "motor", None)
        return m

    def _ranges(self) -> np.ndarray:
        names = list(self.arm.joint_names)
        R = np.empty((self.arm.n, 2))
        file_lim = getattr(self.arm, "joint_limits", None)
        for i, j in enumerate(names):
            if j in self.config.ranges:
                lo, hi = self.config.ranges[j]
            elif file_lim is not None and np.all(np.isfinite(file_lim[i])):
                lo, hi = file_lim[i]
            else:
                m = self._model(i)
                if m is None:
                    lo, hi = -np.inf, np.inf
                else:
                    span = 0.95 * m.model.p_max
                    lo, hi = sorted((m.offset - span, m.offset + span))
            if not (lo < hi):
                raise ConfigError(f"range of {j} = [{lo}, {hi}] must have lo < hi (rad)")
            R[i] = lo, hi
        return R

    def _velocity_limits(self) -> np.ndarray:
        vl = self.config.velocity_limit
        out = np.empty(self.arm.n)
        for i, j in enumerate(self.arm.joint_names):
            m = self._model(i)
            default = 0.8 * m.model.v_max if m is not None else np.inf
            if isinstance(vl, dict):
                v = vl.get(j, default)
            elif vl is None:
                v = default
            else:
                v = vl
            if not (isinstance(v, (int, float)) and v > 0):
                raise ConfigError(f"velocity limit of {j} = {v!r} must be > 0 rad/s")
            out[i] = v
        return out

    def _torque_limit(self) -> np.ndarray:
        arm_lim = np.asarray(self.arm.actuation.torque_limit_array, float)
        mot = np.array([self._model(i).model.t_max for i in self.active])
        lim = np.minimum(arm_lim, mot)
        if self.config.torque_limit is not None:
            user = np.broadcast_to(np.asarray(self.config.torque_limit, float), lim.shape)
            if np.any(~(user > 0)):
                raise ConfigError(f"torque_limit {list(user)} must be > 0 N m")
            lim = np.minimum(lim, user)
        return lim

    # -- start and stop ----------------------------------------------------------------------
    def start(self) -> None:
        """Enable every device and wait for each one's answer (module doc, 1)."""
        self.started_at = self.clock()
        if self.bus is not None:
            self.bus.drain()  # frames from before the run are not readings
        names = self.arm.joint_names
        for i, dev in enumerate(self.devices):
            if isinstance(dev, AKMotor):
                dev.enable()
            else:
                dev.start()
            self.enabled_at[names[i]] = self.clock()
        self.enabled = True
        self._wait_all(self.config.start_timeout, "the enable frame")
        for j in self.config.zero:
            self.motors[j].set_zero()
        if self.config.zero:
            self._wait_all(self.config.start_timeout, "the set-zero frame")
        q, qd = self._collect()
        self._check(q, qd, 0.0)

    def _wait_all(self, timeout, what):
        deadline = self.clock() + timeout
        if self.bus is not None:
            self.bus.wait_fresh(self.devices, deadline)
        else:
            while self.clock() < deadline and not all(d.fresh() for d in self.devices):
                time.sleep(1e-4)
        silent = [self.arm.joint_names[i] for i, d in enumerate(self.devices)
                  if not d.fresh()]
        if silent:
            j = silent[0]
            raise MotorLost(f"{j}'s device did not answer {what} within {timeout:g} s; check "
                            "its CAN id, power and wiring (docs/hardware.md)", "motor_lost",
                            j, t=0.0, at="start")

    def stop(self) -> None:
        """Disable every device (each at most once per run; errors sending one do not keep
        the others enabled)."""
        if not self.enabled:
            return
        self.enabled = False
        first = None
        for dev in self.devices:
            try:
                if isinstance(dev, AKMotor):
                    dev.disable()
                else:
                    dev.stop()
            except BusError as e:
                first = first or e
        self.disabled_at = self.clock()
        if first is not None:
            raise first

    def close(self) -> None:
        """Close the bus if this rig opened it."""
        if self._own_bus and self.bus is not None:
            self.bus.close()

    # -- the loop's I/O ------------------------------------------------------------------------
    def _collect(self):
        for i, dev in enumerate(self.devices):
            s = dev.read()
            self._q[i], self._qd[i], self._taum[i] = s.q, s.qd, s.tau
        self.asked_at[:] = np.nan
        return self._q.copy(), self._qd.copy()

    def _check(self, q, qd, t):
        names = self.arm.joint_names
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise SafetyStop(f"a non-finite reading at t = {t:.4f} s", "joint_range", None,
                             t=t)
        out = (q < self.ranges[:, 0]) | (q > self.ranges[:, 1])
        if out.any():
            i = int(np.argmax(out))
            raise SafetyStop(
                f"{names[i]} = {q[i]:.4g} rad at t = {t:.4f} s is outside its range "
                f"[{self.ranges[i, 0]:.4g}, {self.ranges[i, 1]:.4g}] rad", "joint_range",
                names[i], t=t, value=float(q[i]), lower=float(self.ranges[i, 0]),
                upper=float(self.ranges[i, 1]))
        fast = np.abs(qd) > self.vmax
        if fast.any():
            i = int(np.argmax(fast))
            raise SafetyStop(
                f"{names[i]} moves at {qd[i]:.4g} rad/s at t = {t:.4f} s, above its limit "
                f"{self.vmax[i]:.4g} rad/s", "velocity_limit", names[i], t=t,
                value=float(qd[i]), limit=float(self.vmax[i]))

    def read(self, t: float, period_start: float, wait: float | None = None):
        """(q, qd, locked) from every device's fresh answer, or None (no controller call)
        when one is missing and none has been silent for ``timeout`` (module doc, 2).
        ``wait``: s to wait for the answers (default ``read_budget`` of the period)."""
        if wait is None:
            wait = self.config.read_budget * self.config.period
        deadline = period_start + wait
        if self.bus is not None:
            self.bus.wait_fresh(self.devices, deadline)
        fresh = [d.fresh() for d in self.devices]
        if not all(fresh):
            now = self.clock()
            for i, f in enumerate(fresh):
                if not f:
                    self.missed[i] += 1
                    last = self.asked_at[i]
                    limit = self.config.timeout
                    assert limit is not None  # HardwareConfig.__post_init__ sets it
                    if now - last > limit:
                        j = self.arm.joint_names[i]
                        raise MotorLost(
                            f"{j}'s device stopped answering: no answer for "
                            f"{1e3 * (now - last):.1f} ms (timeout "
                            f"{1e3 * limit:.1f} ms) at t = {t:.4f} s",
                            "motor_lost", j, t=t, silent_s=float(now - last))
            return None
        q, qd = self._collect()
        self._check(q, qd, t)
        return q, qd, self.locked()

    def locked(self) -> np.ndarray:
        names = self.arm.joint_names
        return np.array([bool(self.brakes[j].locked) if j in self.brakes else False
                         for j in names])

    def write(self, tau, locked) -> None:
        """Send the driven joints' torques and the passive joints' zero-torque frames;
        set the brakes the controller commands."""
        if locked is not None:
            for i, j in enumerate(self.arm.joint_names):
                if j in self.brakes and bool(locked[i]) != bool(self.brakes[j].locked):
                    self.brakes[j].set(bool(locked[i]))
        tau = np.asarray(tau, float)
        self._tau = tau.copy()
        self._send(tau)

    def write_zero(self, tau=None, locked=None) -> None:
        """A dry run's write: zero-torque frames to every device (nothing applied)."""
        now = self.clock()
        self.asked_at[np.isnan(self.asked_at)] = now
        for dev in self.devices:
            if isinstance(dev, AKMotor):
                dev.zero_torque()
            else:
                dev.request()

    def hold(self) -> None:
        """Send the last frames again (module doc, 2)."""
        self._send(self._tau)

    def _send(self, tau) -> None:
        now = self.clock()
        self.asked_at[np.isnan(self.asked_at)] = now
        ai = 0
        for dev in self.devices:
            if isinstance(dev, AKMotor):
                dev.command(float(tau[ai]))
                ai += 1
                self.torque_frames += 1
            else:
                dev.request()


def _stop_event(e: SafetyStop, t: float) -> Event:
    detail = {k: v for k, v in e.detail.items() if k != "t"}
    detail["message"] = " ".join(str(e).split())
    if e.joint is not None:
        detail["joint"] = e.joint
    return Event(e.kind, float(e.detail.get("t", t)), detail)


def run_hardware(controller, config: HardwareConfig | None = None, *, duration: float,
                 rig: HardwareRig | None = None, arm=None, dry_run: bool = False,
                 log=None, meta: dict | None = None, realtime: bool = True,
                 clock=time.perf_counter, sleep=time.sleep, brakes=None, encoders=None,
                 bus=None):
    """Run ``controller`` on the motors for ``duration`` s and return the run as a
    :class:`~passivearm.sim.SimResult` (module doc).

    Parameters
    ----------
    controller : any passivearm controller (``compute``), a stepper (``controller.fast()``,
        ``step``) or the exported C controller.
    config : :class:`HardwareConfig` (or give ``rig``, a :class:`HardwareRig` built on one).
    duration : s.
    arm : the arm (default the controller's).
    dry_run : enable, read and run the controller, but send only zero-torque frames (the
        result's ``tau`` is what would have been sent; the status is ``ran`` unless a safety
        stop, and no ``torque_limit`` stop, since nothing is sent).
    log : coordinates to record (default x, y for a planar arm, else the controlled ones).
    realtime : False runs the periods back to back without sleeping (a digital twin in
        lockstep, a replay): each period then waits for the answers up to ``timeout``
        instead of ``read_budget`` of the period, so a slow machine drops no period and a
        device silent for ``timeout`` is still ``motor_lost``.
    brakes, encoders, bus : passed to :class:`HardwareRig`.

    A safety stop, Ctrl-C and a controller error return the result with the status saying
    so (every motor disabled first); another exception disables every motor and propagates.
    """
    from passivearm.model.describe import describe_arm
    from passivearm.model.planar import PlanarArm
    from passivearm.sim.result import SimResult

    ctrl = as_controller(controller)
    arm = arm if arm is not None else getattr(ctrl, "arm", None)
    if arm is None:
        raise ConfigError("run_hardware needs the arm: pass arm= (the controller has none)")
    if rig is not None:
        config = rig.config
    elif config is None:
        raise ConfigError("run_hardware needs a HardwareConfig (or a HardwareRig)")
    T = config.period
    if isinstance(duration, bool) or not (isinstance(duration, (int, float))
                                          and math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration {duration!r} must be a positive time in s")
    steps = int(round(duration / T))
    if steps < 1:
        raise ConfigError(f"duration {duration} s is shorter than the period {T} s")
    n, r = arm.n, arm.actuation.r
    controlled = tuple(getattr(ctrl, "controlled", ()))
    if log is None:
        log = ["x", "y"] if isinstance(arm, PlanarArm) else list(controlled)
    log = list(log)
    coords = arm.coordinates(log) if log else None
    if rig is None:  # last: it opens the bus
        rig = HardwareRig(arm, config, bus=bus, brakes=brakes, encoders=encoders,
                          clock=clock)
    rec = dict(t=np.empty(steps), q=np.empty((steps, n)), qd=np.empty((steps, n)),
               tau=np.empty((steps, r)), locked=np.empty((steps, n), bool),
               measure=np.full(steps, np.nan), taum=np.empty((steps, n)),
               period=np.full(steps, np.nan))
    count = [0]
    sat = [0.0]
    began = [0.0]   # this period's start (clock)
    wait = None if realtime else config.timeout   # realtime=False: no deadline to keep
    prev: list[float | None] = [None]   # the previous controlled period's start

    def read():
        began[0] = clock()
        return rig.read(loop.t, began[0], wait)

    def monitor(k, t, q, qd, period):
        j = count[0]
        rec["t"][j] = t
        rec["q"][j] = q
        rec["qd"][j] = qd
        rec["tau"][j] = period.tau  # sent (a dry run: what would have been)
        rec["locked"][j] = period.locked if period.locked is not None else rig.locked()
        rec["measure"][j] = period.mu
        rec["taum"][j] = rig._taum
        rec["period"][j] = began[0] - prev[0] if prev[0] is not None else np.nan
        prev[0] = began[0]
        count[0] = j + 1
        if period.saturated and not dry_run:  # a dry run sends no torque: nothing to stop
            sat[0] += T
            if sat[0] > config.saturation_time + 1e-12:
                raise SafetyStop(
                    f"the law needed more than the torque limit "
                    f"{[round(float(x), 4) for x in rig.torque_limit]} N m for {sat[0]:.3f} s "
                    f"(limit {config.saturation_time:g} s) at t = {t:.4f} s", "torque_limit",
                    None,
                    t=t, limit=rig.torque_limit.tolist(), seconds=sat[0])
        else:
            sat[0] = 0.0

    loop = ControlLoop(ctrl, read=read, write=rig.write_zero if dry_run else rig.write,
                       period=T, torque_limit=rig.torque_limit, clock=clock, sleep=sleep,
                       monitor=monitor, hold=rig.write_zero if dry_run else rig.hold,
                       stop=rig.stop, spin=config.spin, overrun=config.overrun)
    # compile before any motor is enabled, on a made-up state (the kernels do not depend on
    # it); a controller memory is reset again by the run
    loop.warm_up(np.full(arm.n, 0.5), np.zeros(arm.n), np.zeros(arm.n, bool))
    stop_exc: SafetyStop | None = None
    ctrl_error: PassiveArmError | None = None
    stats = None
    try:
        try:
            rig.start()
        except BaseException:
            rig.stop()
            raise
        stats = loop.run(duration, realtime=realtime)
    except SafetyStop as e:
        stop_exc = e
    except BusError as e:
        stop_exc = SafetyStop(str(e), "bus_error")
        stop_exc.loop_stats = getattr(e, "loop_stats", None)
    except KeyboardInterrupt as e:
        stop_exc = SafetyStop("interrupted (Ctrl-C)", "interrupted")
        stop_exc.loop_stats = getattr(e, "loop_stats", None)
    except PassiveArmError as e:
        ctrl_error = e
    finally:
        rig.close()
    err = stop_exc if stop_exc is not None else ctrl_error
    if stats is None and err is not None:
        stats = getattr(err, "loop_stats", None)
    N = count[0]
    t = rec["t"][:N]
    qs = rec["q"][:N]
    p = (np.array([coords.value(x) for x in qs]).reshape(N, len(log)) if coords is not None
         else np.empty((N, 0)))
    reference = getattr(ctrl, "reference", None)
    ref = np.full((N, len(controlled)), np.nan)
    if reference is not None and controlled:
        for i, ti in enumerate(t):
            ref[i] = reference(ti)[0]
    timing = stats.as_dict() if stats is not None else {}
    m = {"engine": "hardware", "dry_run": bool(dry_run),
         "arm": getattr(arm, "name", type(arm).__name__), "controller": repr(ctrl),
         "dt_control": T, "duration": float(duration), "hardware": config.as_dict(),
         "timing": timing, "missed": dict(zip(arm.joint_names, rig.missed.tolist(),
                                               strict=True)),
         "ignored_frames": int(rig.bus.ignored) if rig.bus is not None else 0,
         "torque_limit": rig.torque_limit.tolist(),
         "active_joints": [arm.joint_names[i] for i in arm.actuation.active],
         "ranges": rig.ranges.tolist(), "velocity_limit": rig.vmax.tolist(),
         "t_settle": default_settle_time(ctrl, duration), **(meta or {})}
    res = SimResult(t=t, q=qs, qd=rec["qd"][:N], tau=rec["tau"][:N],
                    locked=rec["locked"][:N], measure=rec["measure"][:N], p=p, ref=ref,
                    joint_names=tuple(arm.joint_names), coord_names=tuple(log),
                    controlled=controlled, joint_kinds=tuple(arm.joint_kinds),
                    active=tuple(int(i) for i in arm.actuation.active), meta=m,
                    arm_spec=describe_arm(arm),
                    signals={"tau_measured": rec["taum"][:N], "period": rec["period"][:N]})
    res.status = hardware_status(res, rig, stats, stop_exc, ctrl_error, dry_run)
    return res


def hardware_status(res, rig, stats, stop: SafetyStop | None, error, dry_run) -> RunStatus:
    """The verdict of a hardware run: :func:`passivearm.sim.status.assess` of what was
    measured (tracking, saturation, singularity), with the hardware's events (``overrun``,
    ``answer_missed``) and the stop (status ``motor_lost``, ``safety_stop``, ``interrupted``;
    never achieved)."""
    base = assess(res, torque_limit=rig.torque_limit, error=error)
    events = list(base.events)
    t_end = float(res.t[-1]) if res.t.size else 0.0
    T = rig.config.period
    if stats is not None and stats.misses:
        events.append(Event("overrun", float(stats.first_overrun), {
            "count": int(stats.misses), "period": T,
            "period_max": stats.period_max,
            "message": f"{stats.misses} period(s) overran the {1e3 * T:g} ms deadline "
                       f"(longest period {1e3 * stats.period_max:.3f} ms)"}))
    for i, j in enumerate(res.joint_names):
        if rig.missed[i]:
            events.append(Event("answer_missed", float("nan"), {
                "joint": j, "count": int(rig.missed[i]),
                "message": f"{j}: {int(rig.missed[i])} period(s) without a fresh answer"}))
    if stop is None and dry_run:
        peak = float(np.max(np.abs(res.tau))) if res.tau.size else 0.0
        events = [e for e in events if e.kind not in ("tracking_lost", "torque_saturated")]
        return RunStatus("ran", True, tuple(events), base.final_error, base.band,
                         base.t_settle,
                         f"dry run (no torque sent): every device answered for {t_end:.3g} s "
                         f"within its range and velocity limit; the controller would have "
                         f"sent up to {peak:.3g} N m")
    if stop is None:
        return RunStatus(base.status, base.achieved, tuple(events), base.final_error,
                         base.band, base.t_settle, base.message)
    events.append(_stop_event(stop, t_end))
    status = {"motor_lost": "motor_lost", "interrupted": "interrupted"}.get(
        stop.kind, "safety_stop")
    message = (f"task NOT achieved: stopped at t = {t_end:.3g} s ({stop.kind}): "
               f"{' '.join(str(stop).split())}; every motor disabled")
    return RunStatus(status, False, tuple(events), base.final_error, base.band,
                     base.t_settle, message)
