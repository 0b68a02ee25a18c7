"""What the hardware loop talks to: motors, encoders and brakes, as protocols.

A :class:`Motor` (the AK actuator :class:`~passivearm.hardware.ak.AKMotor` is the first)
drives a joint; its ``read()`` is a :class:`MotorState` in joint units (q rad, qd rad/s, tau
N m) with the time it arrived, and ``fresh()`` says whether it came after the last frame
sent. A passive joint is never driven: it is read by an :class:`Encoder`, for example a motor
kept in zero-torque mode (:class:`ZeroTorqueEncoder`: kp = kd = tau = 0 in every frame, as the
double-pendulum testbed reads its passive joint). A :class:`Brake` holds a joint:
:class:`VirtualBrake` for tests and the twin, :class:`DigitalOutputBrake` the plug-in point for
a digital output (any ``set_output(bool)`` of a GPIO or I/O-module driver).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple, Protocol, runtime_checkable


class MotorState(NamedTuple):
    """One answer: q rad, qd rad/s, tau N m (joint units), t s (clock time it arrived),
    temperature (deg C, -1 if the motor does not report it), error code (-1 likewise)."""

    q: float
    qd: float
    tau: float
    t: float
    temperature: int = -1
    error: int = -1


@runtime_checkable
class Motor(Protocol):
    """A motor on a bus: ``enable()``, ``disable()``, ``set_zero()`` (only when a user asks),
    ``command(tau, q=, qd=, kp=, kd=)`` in joint units, ``zero_torque()`` (a frame that
    applies nothing), ``read() -> MotorState | None``, ``fresh() -> bool``."""

    def enable(self) -> None: ...

    def disable(self) -> None: ...

    def set_zero(self) -> None: ...

    def command(self, tau: float, *, q: float = 0.0, qd: float = 0.0, kp: float = 0.0,
                kd: float = 0.0) -> None: ...

    def zero_torque(self) -> None: ...

    def read(self) -> MotorState | None: ...

    def fresh(self) -> bool: ...


@runtime_checkable
class Encoder(Protocol):
    """A joint sensor: ``request()`` asks for a reading (a frame, or nothing for a sensor
    that streams), ``read() -> MotorState | None`` the last one, ``fresh()`` whether it came
    after the last request; ``start()`` and ``stop()`` around a run."""

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def request(self) -> None: ...

    def read(self) -> MotorState | None: ...

    def fresh(self) -> bool: ...


class ZeroTorqueEncoder:
    """A motor used as the encoder of a passive joint: enabled at ``start``, then only ever
    sent zero-torque frames (kp = kd = tau = 0, :meth:`Motor.zero_torque`), disabled at
    ``stop``. It has no ``command``: nothing can ask it for a torque."""

    def __init__(self, motor: Motor):
        self.motor = motor

    def start(self) -> None:
        self.motor.enable()

    def stop(self) -> None:
        self.motor.disable()

    def request(self) -> None:
        self.motor.zero_torque()

    def read(self) -> MotorState | None:
        return self.motor.read()

    def fresh(self) -> bool:
        return self.motor.fresh()

    def __repr__(self) -> str:
        return f"ZeroTorqueEncoder({self.motor!r})"


@runtime_checkable
class Brake(Protocol):
    """A brake output: ``set(locked)`` engages (True) or releases it, ``locked`` the state
    last set."""

    locked: bool

    def set(self, locked: bool) -> None: ...


class VirtualBrake:
    """A brake that only records what it was told (tests, the twin, a dry run): ``history``
    is the list of states set."""

    def __init__(self, locked: bool = False):
        self.locked = bool(locked)
        self.history: list[bool] = []

    def set(self, locked: bool) -> None:
        self.locked = bool(locked)
        self.history.append(self.locked)


class DigitalOutputBrake:
    """A brake on a digital output, the plug-in point for I/O drivers: ``set_output(level)``
    is the driver's write (a GPIO line, an EtherCAT or Modbus output), called with
    ``engaged_level`` to engage the brake and its negation to release it. A fail-safe brake,
    held by a spring and released by energizing its coil, is ``engaged_level=False``.
    ``locked`` is the state assumed at the start."""

    def __init__(self, set_output: Callable[[bool], None], *, engaged_level: bool = True,
                 locked: bool = True):
        self.set_output = set_output
        self.engaged_level = bool(engaged_level)
        self.locked = bool(locked)

    def set(self, locked: bool) -> None:
        self.set_output(bool(locked) == self.engaged_level)
        self.locked = bool(locked)
