"""Running a controller on hardware: the same ``compute`` call as in simulation, on a clock.

    loop = ControlLoop(controller, read=read_encoders, write=send_torque, period=1e-3)
    stats = loop.run(duration=5.0)

``read() -> (q, qd, locked)`` returns the measured joint state (rad, rad/s) and the brake
states (n,) bool; ``write(tau, locked)`` sends the motor torques (r,) N m and, when the
controller commands brakes (``brake_command``), the brake states. The loop calls the
controller once per period through the same control period as the simulator
(:func:`passivearm.control.interface.control_period`: brake command, compute, clip,
saturation; sample and hold, as :func:`passivearm.sim.simulate` does), sleeps
to the next deadline, counts deadline misses, and on any error (a dynamic singularity, a
non-finite reading) sends zero torque before re-raising, so the motors never keep a stale
command.

A :class:`passivearm.sim.Simulator` can stand in for the hardware (:func:`simulated_io`), which
is how the tests show that the loop and the simulator make the same controller call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from passivearm.control.interface import control_period
from passivearm.errors import ConfigError
from passivearm.sim.engine import clip_torques


@dataclass
class LoopStats:
    """Timing of a run: ``steps`` control calls, ``misses`` deadlines overrun, compute times
    (s) as p50 / p99 / max, and the last torque (r,) N m sent before stopping."""

    steps: int
    misses: int
    compute_p50: float
    compute_p99: float
    compute_max: float
    last_tau: np.ndarray


class ControlLoop:
    """A fixed-period control loop around any passivearm controller (module doc).

    Parameters
    ----------
    controller : object with ``reset()`` and ``compute(t, q, qd, memory, locked, saturated)``.
    read, write : the hardware I/O callables (module doc).
    period : control period, s (default 1 ms).
    torque_limit : (r,) N m clip applied before ``write``; default the controller arm's.
    clock, sleep : time source and sleep function (injectable for tests).
    """

    def __init__(self, controller, *, read, write, period: float = 1e-3, torque_limit=None,
                 clock=time.perf_counter, sleep=time.sleep):
        if not (np.isfinite(period) and period > 0):
            raise ConfigError(f"period must be a positive time in s, got {period}")
        self.controller = controller
        self.read, self.write = read, write
        self.period = float(period)
        arm = getattr(controller, "arm", None)
        if torque_limit is None and arm is not None:
            torque_limit = arm.actuation.torque_limit_array
        self.torque_limit = None if torque_limit is None else np.asarray(torque_limit, float)
        self.clock, self.sleep = clock, sleep

    def _clip(self, tau) -> tuple[np.ndarray, bool]:
        """tau clipped to ``torque_limit`` and whether it was (no limit: unchanged)."""
        if self.torque_limit is None:
            return np.asarray(tau), False
        return clip_torques(tau, self.torque_limit)  # the engines' clip

    def run(self, duration: float, *, realtime: bool = True) -> LoopStats:
        """Run for ``duration`` s (``realtime=False``: no sleeping, as fast as possible)."""
        steps = int(round(duration / self.period))
        memory = self.controller.reset()
        saturated = False
        times = np.empty(steps)
        misses = 0
        tau = None
        t0 = self.clock()
        try:
            for k in range(steps):
                t = k * self.period
                start = self.clock()
                q, qd, locked = self.read()
                tau, memory, _, locked, saturated = control_period(
                    self.controller, t, q, qd, memory, locked, saturated, clip=self._clip)
                self.write(tau, locked)
                done = self.clock()
                times[k] = done - start
                if realtime:
                    deadline = t0 + (k + 1) * self.period
                    if done > deadline:
                        misses += 1
                    else:
                        self.sleep(deadline - done)
        except BaseException:
            if tau is not None:
                self.write(np.zeros_like(tau), None)
            raise
        return LoopStats(steps, misses, float(np.median(times)),
                         float(np.percentile(times, 99)), float(times.max()),
                         np.asarray(tau))


def simulated_io(sim):
    """(read, write) callables that make a :class:`passivearm.sim.Simulator` act as hardware:
    ``write`` holds the torque for one period (``sim.step``)."""

    def read():
        return sim.q.copy(), sim.qd.copy(), sim.locked.copy()

    def write(tau, locked):
        if locked is not None:
            sim.set_brakes(locked)
        sim.step(tau)

    return read, write
