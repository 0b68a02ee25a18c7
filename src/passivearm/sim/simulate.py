"""``simulate``: an arm under a controller with sample and hold, on the built-in engine
(docs/design.md principle 5).

The controller is called once per control period dt_control (default 1 ms) on the sensed
state; its torque, clipped to the motors' limits, is held while the integrator (RK4 by
default) takes ``substeps`` steps of dt_control / substeps. It is never called inside RK
stages. Brakes change state only at control instants: from a schedule of
:class:`~passivearm.sim.loop.BrakeEvent`, or from the controller itself if it has a method
``brake_command(t, q, qd, memory, locked) -> locked`` (the brake sequencers do). Engaging a
brake on a moving joint applies the impact of :func:`passivearm.sim.dynamics.brake_impact`.

The plant simulated is the arm given to :func:`simulate`; the controller may hold a different
(believed) model, so model error is simulated by passing two arms.

:func:`simulate` builds the engine (:class:`~passivearm.sim.simulator.Simulator`) and runs
the loop (:func:`~passivearm.sim.loop.run_loop`); the limits on the control period, the
duration and the record are :mod:`passivearm.sim.timing`'s.
"""

from __future__ import annotations

from collections.abc import Sequence

from passivearm.sim.effects import Effects, Sensor
from passivearm.sim.loop import BrakeEvent, run_loop
from passivearm.sim.pipeline import merge_sensor
from passivearm.sim.result import SimResult
from passivearm.sim.simulator import Simulator


def simulate(arm, controller, *, q0, qd0=None, duration: float, dt_control: float = 1e-3,
             substeps: int = 1, dt: float | None = None, locked=None,
             brake_schedule: Sequence[BrakeEvent] = (),
             log: Sequence[str] | None = None, sensor: Sensor | None = None, rng=None,
             meta: dict | None = None, effects: Effects | None = None,
             until=None, record_every: int = 1,
             memory_budget: float | None = None, limits: bool = True) -> SimResult:
    """Simulate ``arm`` under ``controller`` with sample and hold (module doc).

    ``limits`` (default True): the joints' stops at the file's ranges, as
    :class:`Simulator` models them (URDF and MJCF arms; MuJoCo's ``limits`` likewise).

    Parameters
    ----------
    arm : the plant.  controller : an object with ``reset()`` and ``compute(t, q, qd, memory,
        locked, saturated) -> (tau, memory, measure)``, or a function ``f(t, q, qd) -> tau``.
    q0, qd0 : (n,) initial state (rad, rad/s; qd0 default zero).  duration : s, any
        positive finite time (the last period is shortened to end at it: module doc).
    dt_control : control period, s.  substeps : RK4 steps per period (or ``dt``, the RK4
        step in s, which must divide dt_control).
    locked : joints locked at t = 0.  brake_schedule : :class:`BrakeEvent` list.
    log : coordinate names to record (default: the tip x, y of a planar arm, else the
        controller's coordinates).  sensor : :class:`~passivearm.sim.effects.Sensor` (the
        same as ``effects=Effects(sensor=...)``).  rng : numpy Generator, the run's only
        source of random numbers (:meth:`~passivearm.sim.effects.Effects.draws`).
    meta : extra configuration stored with the result.
    effects : :class:`~passivearm.sim.effects.Effects`, the hardware effects (plant, sensor,
        computation); default none. The controller sees only the sensor's output.
    until : optional ``until(t, q, qd, memory) -> bool``, asked at every control instant
        after the controller (on the sensed state and the new memory); True ends the run
        with that sample as the last, before ``duration`` (which is then the longest run).

    Returns
    -------
    SimResult
        Its ``memory`` is the controller's memory after the last sample (so a run can be
        continued, or a supervisor's record read, without wrapping the controller).
    record_every : keep every k-th sample (and the last); the statistics over all samples are
        in ``result.meta["stats"]``.  memory_budget : bytes the record may take (default
        :data:`MEMORY_BUDGET`); a longer run is refused before it starts (RunSizeError).

    Raises whatever the controller raises (for example
    :class:`~passivearm.errors.DynamicSingularityError`), with the run so far attached as the
    exception's ``result`` attribute.
    """
    effects = merge_sensor(effects, sensor)
    sim = Simulator(arm, dt_control=dt_control, substeps=substeps, dt=dt, effects=effects,
                    limits=limits)
    return run_loop(sim, controller, q0=q0, qd0=qd0, duration=duration, locked=locked,
                    brake_schedule=brake_schedule, log=log, rng=rng, meta=meta,
                    effects=effects, until=until, record_every=record_every,
                    memory_budget=memory_budget)
