"""A digital twin on the bus: simulated AK motors (MIT mode, :mod:`passivearm.hardware.ak`)
that move an arm on passivearm's engine (or MuJoCo) in lockstep with the commands.

    with DigitalTwin(arm, {"phi": (1, "AK70-10"), "psi": (2, "AK70-10")}, channel="demo",
                     interface="virtual", q0=q0, dt=2e-3) as twin:
        result = run_hardware(controller, config, duration=3.0)

Each simulated motor answers the enable, disable and set-zero frames at once with its
state. A command (p_des, v_des, kp, kd, tau_ff) is held; once every motor of the twin has
received a command since the last step, the engine advances one period ``dt`` with each
driven joint's motor torque

    tau = clip(kp (p_des - p) + kd (v_des - v) + tau_ff, -T, T)      (0 while disabled)

and then every commanded motor answers with its new state (6 bytes, 8 for the AK10-9, on id
0). A passive joint gets no torque from the engine whatever its motor is sent; a command
to a passive joint's motor other than the zero-torque frame (kp = kd = tau = 0) is counted
in ``passive_commands``. Frames of other ids are ignored. :meth:`silence` makes a motor stop
answering (a fault for tests and demos). The motors are zeroed at q = 0 (``offsets``: the
joint angle at each motor's zero) and turn with their joints.
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING

import numpy as np

from passivearm.errors import ConfigError
from passivearm.hardware.ak import (
    AK_MODELS,
    REPLY_ID,
    SPECIAL,
    ak_model,
    pack_command,
    pack_reply,
    unpack_command,
)
from passivearm.hardware.can import BusError, can_module

if TYPE_CHECKING:
    from passivearm.sim.mujoco_engine import MujocoSimulator
    from passivearm.sim.simulate import Simulator

#: model -> the frame of kp = kd = tau = 0 (p = v = 0), what a passive joint's motor is sent
ZERO_TORQUE = {name: pack_command(m, 0.0, 0.0, 0.0, 0.0, 0.0) for name, m in AK_MODELS.items()}


class _SimMotor:
    def __init__(self, joint: int, motor_id: int, model, offset: float):
        self.joint, self.motor_id, self.model = joint, motor_id, ak_model(model)
        self.offset = float(offset)
        self.enabled = False
        self.cmd = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.pending = False
        self.silent = False
        self.commands = 0


class DigitalTwin:
    """Simulated AK motors serving an arm on a CAN channel (module doc).

    Parameters
    ----------
    arm : the simulated arm (the plant).
    motors : joint name -> (CAN id, AK model name), one per joint that has a motor.
    channel, interface : the python-can channel and interface (``virtual`` for tests, in
        one process; ``socketcan`` on ``vcan0`` or a real bus; ``udp_multicast`` across
        processes).
    q0, qd0 : (n,) rad, rad/s, the arm's initial state.
    dt : s, one step per command round (the loop's period).
    engine : ``"builtin"`` (:class:`passivearm.sim.Simulator`, RK4) or ``"mujoco"``
        (:class:`passivearm.sim.mujoco_engine.MujocoSimulator` on ``mjcf_arm``, default the
        shipped MJCF of the paper's arm).
    substeps : integrator steps per period.  offsets : joint -> rad at each motor's zero.
    bus : an open python-can bus to serve on instead of opening one.
    """

    def __init__(self, arm, motors: dict, *, channel: str = "twin", interface: str = "virtual",
                 q0, qd0=None, dt: float = 2e-3, engine: str = "builtin", substeps: int = 1,
                 offsets=None, bus=None, mjcf_arm=None):
        can = can_module()
        self._can = can
        self.arm = arm
        names = list(arm.joint_names)
        offsets = dict(offsets or {})
        self.motors: dict[int, _SimMotor] = {}
        for j, spec in dict(motors).items():
            if j not in names:
                raise ConfigError(f"twin motor for joint {j!r}: the arm's joints are {names}")
            mid, model = spec
            if mid in self.motors:
                raise ConfigError(f"twin: two motors with CAN id {mid}")
            self.motors[int(mid)] = _SimMotor(names.index(j), int(mid), model,
                                              offsets.get(j, 0.0))
        if not self.motors:
            raise ConfigError("the twin needs at least one motor (joint -> (id, model))")
        if engine == "builtin":
            from passivearm.sim import Simulator

            self.sim: Simulator | MujocoSimulator = Simulator(arm, dt_control=dt,
                                                              substeps=substeps)
        elif engine == "mujoco":
            from passivearm.sim.mujoco_engine import MujocoSimulator

            plant = mjcf_arm
            if plant is None:
                from passivearm.data.models import path
                from passivearm.model.mjcf import load_mjcf

                if tuple(arm.joint_names) != ("phi", "psi"):
                    raise ConfigError("twin on MuJoCo: give mjcf_arm= (the arm's MJCF); the "
                                      "shipped one is the paper's arm")
                plant = load_mjcf(path("arai_tachi.xml"))
            self.sim = MujocoSimulator(plant, dt_control=dt, substeps=max(substeps, 4))
        else:
            raise ConfigError(f"twin engine {engine!r} must be 'builtin' or 'mujoco'")
        self.engine = engine
        q0 = np.asarray(q0, float)
        qd0 = None if qd0 is None else np.asarray(qd0, float)
        self.sim.reset(q0, qd0)
        self.sim.step(np.zeros(arm.actuation.r))  # compile before serving, then start over
        self.sim.reset(q0, qd0)
        self.dt = float(dt)
        self.active = list(arm.actuation.active)
        self.steps = 0
        self.passive_commands = 0
        self.ignored = 0
        self.frames = 0
        self.log: list[tuple[float, int, str, tuple]] = []   # (t wall, id, kind, command)
        self.keep_log = True
        self._own = bus is None
        if bus is None:
            try:
                bus = can.Bus(channel=channel, interface=interface)
            except (OSError, can.CanError, ValueError) as e:
                raise BusError(f"twin: cannot open CAN channel {channel!r} on {interface} "
                               f"({' '.join(str(e).split())[:100]})") from None
        self.bus = bus
        self.channel, self.interface = channel, interface
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    # -- state -------------------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """(n,) rad, the simulated arm's joint angles."""
        return np.array(self.sim.q)

    @property
    def qd(self) -> np.ndarray:
        return np.array(self.sim.qd)

    @property
    def t(self) -> float:
        """s simulated (steps x dt)."""
        return self.steps * self.dt

    def state(self) -> tuple[np.ndarray, np.ndarray, int]:
        """(q rad, qd rad/s, steps) of the simulated arm, consistent (not in mid-step): what
        a plug-in encoder on the twin's arm reads."""
        with self._lock:
            return np.array(self.sim.q), np.array(self.sim.qd), self.steps

    def silence(self, joint: str, silent: bool = True) -> None:
        """Make the motor of ``joint`` stop answering (or answer again)."""
        j = self.arm.joint_index(joint)
        for m in self.motors.values():
            if m.joint == j:
                m.silent = bool(silent)
                return
        raise ConfigError(f"the twin has no motor on joint {joint!r}")

    # -- serving -------------------------------------------------------------------------------
    def start(self) -> DigitalTwin:
        """Serve in a background thread (until :meth:`stop`)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self.serve, name="passivearm-twin",
                                            daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the bus (if the twin opened it)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._own:
            self.bus.shutdown()
            self._own = False

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def serve(self, duration: float | None = None) -> None:
        """Answer frames until :meth:`stop` (or ``duration`` s of wall time)."""
        end = None if duration is None else time.monotonic() + duration
        while end is None or time.monotonic() < end:
            msg = self.bus.recv(timeout=0.02)
            if msg is not None:
                self.handle(msg)
            elif self._stop.is_set():
                return  # stopped, and every frame sent so far answered

    def handle(self, msg) -> None:
        """Answer one received frame (module doc)."""
        data = bytes(msg.data)
        m = self.motors.get(msg.arbitration_id)
        if (m is None or msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame
                or len(data) != 8):
            self.ignored += 1
            return
        self.frames += 1
        kind = SPECIAL.get(data, "command")
        cmd: tuple[float, ...] = ()  # the decoded command, logged (none for a special frame)
        with self._lock:
            if kind == "enable":
                m.enabled = True
            elif kind == "disable":
                m.enabled = False
                m.cmd = (0.0, 0.0, 0.0, 0.0, 0.0)
            elif kind == "zero":
                m.offset = float(self.sim.q[m.joint])
            else:
                m.cmd = unpack_command(m.model, data)
                cmd = m.cmd
                m.commands += 1
                if m.joint not in self.active and data != ZERO_TORQUE[m.model.name]:
                    self.passive_commands += 1
                m.pending = True
            if self.keep_log:
                self.log.append((time.perf_counter(), m.motor_id, kind, cmd))
            if kind != "command":
                self._answer(m)
            elif all(x.pending for x in self.motors.values()):
                self._step()

    def motor_torque(self, m: _SimMotor) -> float:
        """tau = clip(kp (p_des - p) + kd (v_des - v) + tau_ff, -T, T) (0 while disabled)."""
        if not m.enabled:
            return 0.0
        p_des, v_des, kp, kd, tff = m.cmd
        p = float(self.sim.q[m.joint]) - m.offset
        v = float(self.sim.qd[m.joint])
        tau = kp * (p_des - p) + kd * (v_des - v) + tff
        return float(np.clip(tau, -m.model.t_max, m.model.t_max))

    def _step(self) -> None:
        tau = np.zeros(len(self.active))
        by_joint = {m.joint: m for m in self.motors.values()}
        for k, j in enumerate(self.active):
            if j in by_joint:
                tau[k] = self.motor_torque(by_joint[j])
        self.sim.step(tau)
        self.steps += 1
        for m in self.motors.values():
            m.pending = False
            self._answer(m, tau_joint=dict(zip(self.active, tau, strict=True)).get(m.joint,
                                                                                     0.0))

    def _answer(self, m: _SimMotor, tau_joint: float | None = None) -> None:
        if m.silent:
            return
        if tau_joint is None:
            tau_joint = self.motor_torque(m) if m.joint in self.active else 0.0
        data = pack_reply(m.model, m.motor_id, float(self.sim.q[m.joint]) - m.offset,
                          float(self.sim.qd[m.joint]), tau_joint)
        msg = self._can.Message(arbitration_id=REPLY_ID, data=data, is_extended_id=False)
        try:
            self.bus.send(msg)
        except (self._can.CanError, OSError):
            pass  # a real motor's answer can be lost too; the loop counts it
