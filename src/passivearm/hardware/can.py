"""The CAN transport, on python-can (the ``hardware`` extra): SocketCAN for real buses
(``interface="socketcan"``, channel ``can0``; a ``vcan0`` works too), python-can's
``virtual`` interface for tests (in one process, any channel name).

:class:`CanBus` sends standard 11-bit frames to a motor id and dispatches the answers: a
frame on the reply id (0 for the AK motors) whose first byte is the id of an attached motor
goes to that motor (``motor.accept(data, t)``); every other frame (other ids, extended ids,
error and remote frames, unknown motor ids, wrong lengths) is another device's and is
counted in ``ignored`` and dropped.
"""

from __future__ import annotations

import time
from typing import Protocol

from passivearm._optional import require
from passivearm.errors import ConfigError, PassiveArmError

INTERFACES = ("socketcan", "virtual", "udp_multicast")


class _Device(Protocol):
    """What the bus dispatches an answer to (an :class:`~passivearm.hardware.ak.AKMotor`)."""

    motor_id: int

    def accept(self, data: bytes, t: float) -> bool: ...


class BusError(PassiveArmError, OSError):
    """The CAN bus cannot be opened or a frame cannot be sent (interface down, no such
    channel, bus off)."""


def can_module():
    """python-can, or one line naming the ``hardware`` extra."""
    return require("can", "hardware", "the CAN hardware loop")


class CanBus:
    """A CAN bus for motors (module doc).

    Parameters
    ----------
    channel : ``can0``, ``vcan0``, or any name on the virtual interface.
    interface : one of :data:`INTERFACES`.
    bus : an open ``can.BusABC`` to use instead of opening one (not shut down by
        :meth:`close`).
    reply_id : the arbitration id of the motors' answers.
    clock : time source of the answers' time stamps (the motors' ``fresh``).
    """

    def __init__(self, channel: str = "can0", interface: str = "socketcan", *, bus=None,
                 reply_id: int = 0, clock=time.perf_counter, bitrate: int | None = None):
        can = can_module()
        self._can = can
        self.channel, self.interface = str(channel), str(interface)
        self.reply_id = int(reply_id)
        self.clock = clock
        self.motors: dict[int, _Device] = {}
        self.ignored = 0
        self.received = 0
        self._own = bus is None
        if bus is None:
            if interface not in INTERFACES:
                raise ConfigError(f"CAN interface {interface!r} is not one of "
                                  f"{', '.join(INTERFACES)}")
            kw = {"bitrate": bitrate} if bitrate else {}
            try:
                bus = can.Bus(channel=self.channel, interface=interface, **kw)
            except (OSError, can.CanError, ValueError, ImportError) as e:
                raise BusError(f"cannot open CAN channel {self.channel!r} on {interface} "
                               f"({' '.join(str(e).split())[:100]}); check that the interface"
                               f" is up (ip link set {self.channel} up type can bitrate "
                               "1000000)") from None
        self.bus = bus

    def attach(self, motor) -> None:
        """Dispatch the answers carrying ``motor.motor_id`` to ``motor``."""
        if motor.motor_id in self.motors:
            raise ConfigError(f"two motors with CAN id {motor.motor_id} on {self.channel}")
        self.motors[motor.motor_id] = motor

    def send(self, arbitration_id: int, data: bytes) -> None:
        """Send a standard frame; :class:`BusError` if the bus refuses it."""
        msg = self._can.Message(arbitration_id=arbitration_id, data=data,
                                is_extended_id=False)
        try:
            self.bus.send(msg, timeout=0.01)
        except (self._can.CanError, OSError) as e:
            raise BusError(f"cannot send to motor {arbitration_id} on {self.channel} "
                           f"({' '.join(str(e).split())[:100]})") from None

    def _recv(self, timeout: float):
        """One received frame, waiting up to ``timeout`` s (None: none); BusError if the bus
        refuses."""
        try:
            return self.bus.recv(timeout=max(timeout, 0.0))
        except (self._can.CanError, OSError) as e:
            raise BusError(f"cannot receive on {self.channel} "
                           f"({' '.join(str(e).split())[:100]})") from None

    def poll(self, timeout: float = 0.0) -> bool:
        """Receive one frame (waiting up to ``timeout`` s) and dispatch it; True if it was
        a motor's answer."""
        msg = self._recv(timeout)
        return msg is not None and self.dispatch(msg)

    def dispatch(self, msg) -> bool:
        """Hand one received frame to its motor (module doc); True if a motor took it."""
        t = self.clock()
        data = bytes(msg.data)
        if (msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame
                or msg.arbitration_id != self.reply_id or not data):
            self.ignored += 1
            return False
        motor = self.motors.get(data[0])
        if motor is None or not motor.accept(data, t):
            self.ignored += 1
            return False
        self.received += 1
        return True

    def wait_fresh(self, devices, deadline: float) -> bool:
        """Receive and dispatch until every one of ``devices`` has a fresh answer
        (``fresh()``) or the clock passes ``deadline``; whether all are fresh."""
        while True:
            if all(d.fresh() for d in devices):
                return True
            left = deadline - self.clock()
            if left <= 0:
                self.drain()  # what has already arrived, without waiting
                return all(d.fresh() for d in devices)
            self.poll(left)

    def drain(self) -> None:
        """Dispatch every frame already received (no waiting)."""
        for _ in range(10000):
            msg = self._recv(0.0)
            if msg is None:
                return
            self.dispatch(msg)

    def close(self) -> None:
        """Shut the bus down (if this object opened it)."""
        if self._own:
            self.bus.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
