"""The AK-series MIT-mode protocol (CubeMars / T-motor AK actuators, the mini-cheetah
protocol) and :class:`AKMotor`, its :class:`~passivearm.hardware.devices.Motor`.

Frames are standard 11-bit CAN frames addressed to the motor id. A command is 8 bytes:

    p_des 16 bit | v_des 12 | kp 12 | kd 12 | tau_ff 12       (big-endian, in that order)

each field u = int((x - min) (2^bits - 1) / (max - min)) of x clipped to [min, max]
(:func:`float_to_uint`); the motor applies tau = kp (p_des - p) + kd (v_des - v) + tau_ff.
Three special frames: ``FF FF FF FF FF FF FF FC`` enables the motor, ``... FD`` disables it,
``... FE`` makes the present angle its zero. The motor answers every frame with 6 bytes on
id 0 (:data:`REPLY_ID`):

    motor id 8 bit | p 16 | v 12 | tau 12       each x = u (max - min) / (2^bits - 1) + min

and the AK10-9 with 8 bytes, the same 6 then its temperature byte (reported as read, deg C)
and an error code. Ranges per model and firmware (:data:`AK_MODELS`): P +-12.5 rad on all,
kp 0-500 N m/rad, kd 0-5 N m s/rad, and V (rad/s), T (N m):

============== ======= ====
model          V       T
============== ======= ====
AK80-6-V1.1    22.5    12
AK80-6-V2      76      12
AK80-9-V1.1    22.5    18
AK80-9-V2      25.64   18
AK70-10-V1.1   50      24
AK10-9-V1.1    50      65
============== ======= ====

Positions are of the output shaft. A joint sees q = direction p + offset, qd = direction v,
and the motor gets tau_motor = direction tau_joint (``direction`` +1 or -1, the gear or
mounting sense; ``offset`` rad, the joint angle at the motor's zero); both are configuration.
Nothing here re-zeroes a motor: only :meth:`AKMotor.set_zero`, called when a user asks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from passivearm.errors import ConfigError
from passivearm.hardware.devices import MotorState

#: the arbitration id of the motors' answers
REPLY_ID = 0
ENABLE = bytes.fromhex("FFFFFFFFFFFFFFFC")
DISABLE = bytes.fromhex("FFFFFFFFFFFFFFFD")
SET_ZERO = bytes.fromhex("FFFFFFFFFFFFFFFE")
SPECIAL = {ENABLE: "enable", DISABLE: "disable", SET_ZERO: "zero"}
KP_MAX = 500.0
KD_MAX = 5.0


@dataclass(frozen=True)
class AKModel:
    """One model and firmware's ranges: ``p_max`` rad, ``v_max`` rad/s, ``t_max`` N m (each
    field's range is [-max, max]; kp [0, 500], kd [0, 5]) and ``reply_bytes`` (6, or 8 with
    temperature and error code)."""

    name: str
    p_max: float
    v_max: float
    t_max: float
    reply_bytes: int = 6


AK_MODELS: dict[str, AKModel] = {m.name: m for m in (
    AKModel("AK80-6-V1.1", 12.5, 22.5, 12.0),
    AKModel("AK80-6-V2", 12.5, 76.0, 12.0),
    AKModel("AK80-9-V1.1", 12.5, 22.5, 18.0),
    AKModel("AK80-9-V2", 12.5, 25.64, 18.0),
    AKModel("AK70-10-V1.1", 12.5, 50.0, 24.0),
    AKModel("AK10-9-V1.1", 12.5, 50.0, 65.0, reply_bytes=8),
)}


def ak_model(name) -> AKModel:
    """The :class:`AKModel` named ``name`` (case-insensitive; a model listed with one
    firmware may omit it: ``AK70-10``); :class:`ConfigError` listing the known ones."""
    if isinstance(name, AKModel):
        return name
    key = str(name).strip().upper().replace("_", "-")
    for m in AK_MODELS.values():
        if m.name.upper() == key:
            return m
    same = [m for m in AK_MODELS.values() if m.name.upper().rsplit("-V", 1)[0] == key]
    if len(same) == 1:
        return same[0]
    known = ", ".join(AK_MODELS)
    hint = (f"; {name} exists in several firmware versions, name one" if same else "")
    raise ConfigError(f"unknown AK motor model {name!r}{hint}; known: {known}")


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    """u = int((clip(x, lo, hi) - lo) (2^bits - 1) / (hi - lo)), the protocol's field."""
    x = min(max(float(x), lo), hi)
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


def uint_to_float(u: int, lo: float, hi: float, bits: int) -> float:
    """x = u (hi - lo) / (2^bits - 1) + lo, the inverse of :func:`float_to_uint`."""
    return u * (hi - lo) / ((1 << bits) - 1) + lo


def pack_command(model: AKModel, p: float, v: float, kp: float, kd: float,
                 tau: float) -> bytes:
    """The 8-byte MIT command (module doc): p rad, v rad/s, kp N m/rad, kd N m s/rad, tau N m
    of the motor, each clipped to the model's range."""
    if not all(np.isfinite((p, v, kp, kd, tau))):
        raise ConfigError(f"a motor command must be finite, got p={p}, v={v}, kp={kp}, "
                          f"kd={kd}, tau={tau}")
    pu = float_to_uint(p, -model.p_max, model.p_max, 16)
    vu = float_to_uint(v, -model.v_max, model.v_max, 12)
    kpu = float_to_uint(kp, 0.0, KP_MAX, 12)
    kdu = float_to_uint(kd, 0.0, KD_MAX, 12)
    tu = float_to_uint(tau, -model.t_max, model.t_max, 12)
    return bytes((pu >> 8, pu & 0xFF, vu >> 4, ((vu & 0xF) << 4) | (kpu >> 8), kpu & 0xFF,
                  kdu >> 4, ((kdu & 0xF) << 4) | (tu >> 8), tu & 0xFF))


def unpack_command(model: AKModel, data: bytes) -> tuple[float, float, float, float, float]:
    """(p, v, kp, kd, tau) of an 8-byte command (what a motor, or the twin, decodes)."""
    d = bytes(data)
    pu = (d[0] << 8) | d[1]
    vu = (d[2] << 4) | (d[3] >> 4)
    kpu = ((d[3] & 0xF) << 8) | d[4]
    kdu = (d[5] << 4) | (d[6] >> 4)
    tu = ((d[6] & 0xF) << 8) | d[7]
    return (uint_to_float(pu, -model.p_max, model.p_max, 16),
            uint_to_float(vu, -model.v_max, model.v_max, 12),
            uint_to_float(kpu, 0.0, KP_MAX, 12), uint_to_float(kdu, 0.0, KD_MAX, 12),
            uint_to_float(tu, -model.t_max, model.t_max, 12))


def pack_reply(model: AKModel, motor_id: int, p: float, v: float, tau: float,
               temperature: int = 25, error: int = 0) -> bytes:
    """A motor's answer (module doc): 6 bytes, or 8 for a model with ``reply_bytes = 8``."""
    pu = float_to_uint(p, -model.p_max, model.p_max, 16)
    vu = float_to_uint(v, -model.v_max, model.v_max, 12)
    tu = float_to_uint(tau, -model.t_max, model.t_max, 12)
    out = bytes((motor_id & 0xFF, pu >> 8, pu & 0xFF, vu >> 4, ((vu & 0xF) << 4) | (tu >> 8),
                 tu & 0xFF))
    if model.reply_bytes == 8:
        out += bytes((int(temperature) & 0xFF, int(error) & 0xFF))
    return out


def unpack_reply(model: AKModel, data: bytes) -> tuple[int, float, float, float, int, int]:
    """(motor id, p rad, v rad/s, tau N m, temperature, error code) of an answer; the last
    two are -1 in a 6-byte answer."""
    d = bytes(data)
    pu = (d[1] << 8) | d[2]
    vu = (d[3] << 4) | (d[4] >> 4)
    tu = ((d[4] & 0xF) << 8) | d[5]
    temp, err = (d[6], d[7]) if len(d) >= 8 else (-1, -1)
    return (d[0], uint_to_float(pu, -model.p_max, model.p_max, 16),
            uint_to_float(vu, -model.v_max, model.v_max, 12),
            uint_to_float(tu, -model.t_max, model.t_max, 12), temp, err)


class AKMotor:
    """One AK actuator in MIT mode on a :class:`~passivearm.hardware.can.CanBus` (module
    doc), in joint units: ``read()`` gives q rad, qd rad/s, tau N m of the joint.

    Parameters
    ----------
    bus : the :class:`~passivearm.hardware.can.CanBus` (shared by every motor on it).
    motor_id : 1..127, the CAN id the motor listens on.
    model : an :data:`AK_MODELS` name or :class:`AKModel`.
    direction : +1 or -1 (joint = direction x motor).  offset : rad, the joint angle at the
    motor's zero.
    clock : time source of the reading's time stamp.
    """

    def __init__(self, bus, motor_id: int, model="AK80-6-V2", *, direction: int = 1,
                 offset: float = 0.0, clock=time.perf_counter):
        if isinstance(motor_id, bool) or not isinstance(motor_id, int) or not (
                1 <= motor_id <= 127):
            raise ConfigError(f"motor id {motor_id!r} must be an integer in 1..127 (the "
                              "motor's CAN id)")
        if direction not in (1, -1):
            raise ConfigError(f"motor {motor_id}: direction {direction!r} must be +1 or -1")
        if not np.isfinite(offset):
            raise ConfigError(f"motor {motor_id}: offset {offset!r} must be a finite angle")
        self.bus, self.motor_id = bus, motor_id
        self.model = ak_model(model)
        self.direction, self.offset = int(direction), float(offset)
        self.clock = clock
        self.state: MotorState | None = None
        #: time of the last frame sent (s, clock); a reply after it is fresh
        self.sent_at = -np.inf
        self.enabled = False
        self.frames_sent = 0
        bus.attach(self)

    # -- the Motor protocol --------------------------------------------------------------
    def enable(self) -> None:
        """Send the enable frame (the motor answers with its state)."""
        self._send(ENABLE)
        self.enabled = True

    def disable(self) -> None:
        """Send the disable frame (the motor stops applying torque)."""
        self._send(DISABLE)
        self.enabled = False

    def set_zero(self) -> None:
        """Make the present angle the motor's zero (only when asked: never in a run)."""
        self._send(SET_ZERO)

    def command(self, tau: float, *, q: float = 0.0, qd: float = 0.0, kp: float = 0.0,
                kd: float = 0.0) -> None:
        """MIT command in joint units: tau N m feed-forward, and the stiffness kp, damping kd
        about q, qd (default 0: pure torque, kp = kd = 0)."""
        d = self.direction
        self._send(pack_command(self.model, d * (q - self.offset), d * qd, kp, kd, d * tau))

    def zero_torque(self) -> None:
        """A frame with kp = kd = tau = 0 (and p = v = 0): the motor applies nothing and
        answers with its state (a passive joint's reading)."""
        self._send(pack_command(self.model, 0.0, 0.0, 0.0, 0.0, 0.0))

    def read(self) -> MotorState | None:
        """The last answer in joint units (None before the first)."""
        return self.state

    def fresh(self) -> bool:
        """Whether an answer came after the last frame sent."""
        return self.state is not None and self.state.t >= self.sent_at

    # -- the bus side ----------------------------------------------------------------------
    def _send(self, data: bytes) -> None:
        self.sent_at = self.clock()
        self.bus.send(self.motor_id, data)
        self.frames_sent += 1

    def accept(self, data: bytes, t: float) -> bool:
        """Take an answer addressed to this motor (the bus dispatches on its first byte);
        False (ignored) for a frame of the wrong length."""
        if len(data) != self.model.reply_bytes:
            return False
        _, p, v, tau, temp, err = unpack_reply(self.model, data)
        d = self.direction
        self.state = MotorState(d * p + self.offset, d * v, d * tau, t, temp, err)
        return True

    def __repr__(self) -> str:
        return (f"AKMotor(id={self.motor_id}, model={self.model.name!r}, "
                f"direction={self.direction}, offset={self.offset})")
