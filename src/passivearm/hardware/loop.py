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
non-finite reading) sends zero torque (or calls ``stop``, the hardware's disable) before
re-raising, so the motors never keep a stale command; the exception then carries the timing
of the periods run as ``exc.loop_stats``. The CAN hardware of :mod:`passivearm.hardware`
(:func:`passivearm.hardware.rig.run_hardware`) runs through this loop.

A :class:`passivearm.sim.Simulator` can stand in for the hardware (:func:`simulated_io`), which
is how the tests show that the loop and the simulator make the same controller call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from passivearm.control.interface import control_period
from passivearm.errors import ConfigError, PassiveArmError
from passivearm.sim.engine import clip_torques


@dataclass
class LoopStats:
    """Timing of a run: ``steps`` periods run, ``misses`` deadlines overrun (the overruns),
    compute times (s) as p50 / p99 / max (read, control period, write), the last torque (r,)
    N m sent before stopping, and the period, the time between two period starts (s), as
    p50 / p99 / max with its jitter p99 = 99th percentile of |period - T| (s; NaN for fewer
    than two periods or ``realtime=False``). ``held`` counts periods without a fresh reading
    (``read`` returned None: no control call, ``hold`` called instead); ``first_overrun`` the
    sample time (s) of the first period that overran (NaN: none)."""

    steps: int
    misses: int
    compute_p50: float
    compute_p99: float
    compute_max: float
    last_tau: np.ndarray
    period_p50: float = float("nan")
    period_p99: float = float("nan")
    period_max: float = float("nan")
    jitter_p99: float = float("nan")
    held: int = 0
    first_overrun: float = float("nan")

    @property
    def overruns(self) -> int:
        """Deadlines overrun (``misses``)."""
        return self.misses

    def as_dict(self) -> dict:
        """Every figure as plain numbers (s), for a result's meta."""
        return {"steps": self.steps, "overruns": self.misses, "held": self.held,
                "compute_p50": self.compute_p50, "compute_p99": self.compute_p99,
                "compute_max": self.compute_max, "period_p50": self.period_p50,
                "period_p99": self.period_p99, "period_max": self.period_max,
                "jitter_p99": self.jitter_p99, "first_overrun": self.first_overrun}


class StepperController:
    """A stepper as a controller the loop runs: a
    :class:`~passivearm.control.interface.Stepper` (``controller.fast()``: ``step(t, q, qd,
    saturated) -> tau`` (r,) N m) or the compiled step (``controller.compiled_step()``:
    ``tau, mu = step(t, q, qd)``, anti-windup through its ``saturated`` attribute).
    ``compute`` calls it once; the memory lives in the stepper, so the memory passed around
    is None; mu is the stepper's measure."""

    def __init__(self, stepper, arm=None):
        self.stepper = stepper
        ctrl = getattr(stepper, "controller", None)
        self.arm = arm if arm is not None else getattr(ctrl, "arm", None)
        self.controlled = tuple(getattr(ctrl, "controlled", ()))
        self.reference = getattr(ctrl, "reference", None)
        self.gains = getattr(ctrl, "gains", None)
        self.coords = getattr(ctrl, "coords", None)
        self._call = not hasattr(stepper, "step")  # the compiled step is called directly

    def reset(self):
        self.stepper.reset()
        return None

    def compute(self, t, q, qd, memory=None, locked=None, saturated=False):
        from passivearm.control.interface import ControlOutput

        if locked is not None and hasattr(self.stepper, "set_locked"):
            self.stepper.set_locked(locked)
        if self._call:
            self.stepper.saturated = bool(saturated)
            tau, mu = self.stepper(t, q, qd)
            return ControlOutput(np.array(tau, float), None, float(mu))
        tau = self.stepper.step(t, q, qd, saturated)
        return ControlOutput(np.array(tau, float), None,
                             float(getattr(self.stepper, "measure", np.nan)))

    def __repr__(self) -> str:
        return f"StepperController({self.stepper!r})"


def as_controller(controller):
    """``controller`` if it has ``compute``; a :class:`StepperController` for a stepper
    (``step``) or the compiled step (callable, with ``saturated``); :class:`ConfigError`
    otherwise."""
    if hasattr(controller, "compute") and hasattr(controller, "reset"):
        return controller
    if hasattr(controller, "step") or (callable(controller) and hasattr(controller,
                                                                       "saturated")):
        return StepperController(controller)
    raise ConfigError(f"{type(controller).__name__} is not a controller: give an object with "
                      "reset() and compute(...), a stepper with step(t, q, qd), or "
                      "controller.compiled_step()")


class ControlLoop:
    """A fixed-period control loop around any passivearm controller (module doc).

    Parameters
    ----------
    controller : object with ``reset()`` and ``compute(t, q, qd, memory, locked, saturated)``
        (or a stepper with ``step(t, q, qd, saturated)``, :class:`StepperController`).
    read, write : the hardware I/O callables (module doc). ``read`` may return None: no
        fresh reading this period; the controller is not called on a stale state and
        ``hold()`` is called instead of ``write``.
    period : control period, s (default 1 ms).
    torque_limit : (r,) N m clip applied before ``write``; default the controller arm's.
    clock, sleep : time source and sleep function (injectable for tests).
    monitor : ``monitor(k, t, q, qd, period)`` called in every controlled period after the
        control period (:class:`~passivearm.control.interface.Period`) and before ``write``;
        it records and may raise to stop the run (a safety stop).
    hold : called in a period without a fresh reading (default: nothing).
    stop : called when the run ends, normally or not (the hardware's disable); without it
        an error sends zero torque through ``write`` before re-raising.
    spin : s before each deadline that the loop waits in short sleeps instead of one
        ``sleep`` (the OS's sleep overshoots by tens of microseconds; default 0).
    overrun : after a period that ends past its deadline, ``"catch_up"`` (default) starts
        the next at once, keeping every instant t_k = k period of the grid; ``"skip"``
        waits for the first grid instant still ahead, leaving out the instants passed (the
        controller's time stays the clock's; its integral advances by the real t - t_prev).
    """

    def __init__(self, controller, *, read, write, period: float = 1e-3, torque_limit=None,
                 clock=time.perf_counter, sleep=time.sleep, monitor=None, hold=None,
                 stop=None, spin: float = 0.0, overrun: str = "catch_up"):
        if not (np.isfinite(period) and period > 0):
            raise ConfigError(f"period must be a positive time in s, got {period}")
        self.controller = as_controller(controller)
        self.read, self.write = read, write
        self.period = float(period)
        arm = getattr(self.controller, "arm", None)
        if torque_limit is None and arm is not None:
            torque_limit = arm.actuation.torque_limit_array
        self.torque_limit = None if torque_limit is None else np.asarray(torque_limit, float)
        self.clock, self.sleep = clock, sleep
        self.monitor, self.hold, self.stop = monitor, hold, stop
        self.spin = float(spin)
        if overrun not in ("catch_up", "skip"):
            raise ConfigError(f"overrun {overrun!r} must be 'catch_up' or 'skip'")
        self.overrun = overrun
        #: the period being run: its index and sample time t_k = k period (s)
        self.k, self.t = 0, 0.0

    def _clip(self, tau) -> tuple[np.ndarray, bool]:
        """tau clipped to ``torque_limit`` and whether it was (no limit: unchanged)."""
        if self.torque_limit is None:
            return np.asarray(tau), False
        return clip_torques(tau, self.torque_limit)  # the engines' clip

    def warm_up(self, q, qd, locked=None, calls: int = 3) -> None:
        """Run the control period ``calls`` times on (q, qd) with a fresh memory and throw
        the results away: the first calls load or compile the kernels (tens of ms, minutes
        on a machine's first run), which must not fall in the first real period. An error
        is ignored (the run meets it on real readings)."""
        for _ in range(calls):
            try:
                control_period(self.controller, 0.0, np.asarray(q, float),
                               np.asarray(qd, float), self.controller.reset(), locked,
                               False, clip=self._clip)
            except (PassiveArmError, ArithmeticError, ValueError):
                return

    def _wait(self, deadline: float) -> None:
        """Sleep until ``deadline`` (clock time): one sleep to ``spin`` s before it, then
        short sleeps (each lets other threads run)."""
        now = self.clock()
        if deadline - now > self.spin:
            self.sleep(deadline - now - self.spin)
        while self.spin > 0 and self.clock() < deadline:
            self.sleep(0)

    def run(self, duration: float, *, realtime: bool = True) -> LoopStats:
        """Run for ``duration`` s (``realtime=False``: no sleeping, as fast as possible)."""
        steps = int(round(duration / self.period))
        self._first_overrun = float("nan")
        memory = self.controller.reset()
        saturated = False
        times = np.full(steps, np.nan)
        starts = np.full(steps, np.nan)
        misses = held = 0
        tau = None
        locked = None
        k = -1
        t0 = self.clock()
        try:
            k = 0
            while k < steps:
                t = k * self.period
                self.k, self.t = k, t
                start = self.clock()
                starts[k] = start
                reading = self.read()
                if reading is None:
                    held += 1
                    if self.hold is not None:
                        self.hold()
                else:
                    q, qd, locked = reading
                    period = control_period(self.controller, t, q, qd, memory, locked,
                                            saturated, clip=self._clip)
                    tau, memory, locked, saturated = (period.tau, period.memory,
                                                      period.locked, period.saturated)
                    if self.monitor is not None:
                        self.monitor(k, t, q, qd, period)
                    self.write(tau, locked)
                done = self.clock()
                times[k] = done - start
                k += 1
                if realtime:
                    deadline = t0 + k * self.period
                    if done > deadline:
                        if not misses:
                            self._first_overrun = t
                        misses += 1
                        if self.overrun == "skip":  # to the first grid instant still ahead
                            k = max(k, int(np.ceil((done - t0) / self.period)))
                            self._wait(t0 + k * self.period)
                    else:
                        self._wait(deadline)
        except BaseException as exc:
            try:
                if self.stop is not None:
                    self.stop()
                elif tau is not None:
                    self.write(np.zeros_like(tau), None)
            finally:
                # the timing of the periods run, for whoever reports the stop
                # any exception (Ctrl-C too) carries them: no type declares the attribute
                exc.loop_stats = self._stats(  # type: ignore[attr-defined]
                    times, starts, misses, held, tau, realtime)
            raise
        if self.stop is not None:
            self.stop()
        return self._stats(times, starts, misses, held, tau, realtime)

    def _stats(self, times, starts, misses, held, tau, realtime) -> LoopStats:
        ok = np.isfinite(times)
        c = times[ok] if ok.any() else np.array([np.nan])
        per = np.diff(starts[np.isfinite(starts)]) if realtime else np.array([])
        if per.size:
            pstats = (float(np.median(per)), float(np.percentile(per, 99)), float(per.max()),
                      float(np.percentile(np.abs(per - self.period), 99)))
        else:
            pstats = (float("nan"),) * 4
        return LoopStats(int(ok.sum()), misses, float(np.median(c)),
                         float(np.percentile(c, 99)), float(c.max()),
                         np.asarray(tau if tau is not None else []), *pstats, held=held,
                         first_overrun=self._first_overrun)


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
