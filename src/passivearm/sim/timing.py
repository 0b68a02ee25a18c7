"""The timing of a run: the control period and its integrator steps, the periods of a
duration, and the size of a run's record (docs/design.md principle 5).

Limits, checked before anything is allocated or run (:class:`~passivearm.errors.RunSizeError`
or :class:`~passivearm.errors.ConfigError`, one line each):

* the control period is at least :data:`MIN_DT` (1e-7 s) and the integrator step at least
  :data:`MIN_STEP` (1e-9 s), with at most :data:`MAX_SUBSTEPS` (1e5) steps per period, so one
  held period never runs long enough to delay Ctrl-C;
* the duration is any positive finite time: a run of T s is ``ceil(T / dt_control)`` control
  periods (:func:`control_plan`), the controller called at t_k = k dt_control and at t = T,
  every torque held for dt_control except the last, held for what remains
  (``T - (steps - 1) dt_control``, recorded as ``result.meta["last_period"]``), so
  ``result.t[-1] == T``; a duration within 1e-9 (relative) of a whole number of periods is
  that number of whole periods; the compiled rollouts run whole periods only
  (:func:`whole_steps`, :func:`whole_period_note`);
* the recorded samples fit ``memory_budget`` bytes (default :data:`MEMORY_BUDGET`, 1 GiB);
  ``record_every=k`` keeps every k-th sample (and the last), for long runs; the run's
  statistics over every sample (peak torque, smallest |measure|, largest joint speed) are in
  ``result.meta["stats"]`` whatever is recorded (:func:`record_plan`).
"""

from __future__ import annotations

import math

import numpy as np

from passivearm._checks import real_number
from passivearm.errors import ConfigError, RunSizeError

#: smallest control period, s
MIN_DT = 1e-7
#: smallest integrator step, s
MIN_STEP = 1e-9
#: largest number of integrator steps per control period
MAX_SUBSTEPS = 100_000
#: default bound on the memory of a run's record, bytes (1 GiB)
MEMORY_BUDGET = float(2**30)


def control_timing(dt_control: float, substeps: int = 1, dt: float | None = None
                   ) -> tuple[float, int]:
    """(dt_control, substeps) checked: dt_control > 0 s and a whole number of integrator steps
    per period (given as ``substeps``, or as the step ``dt`` in s, which must divide it)."""
    dt_control = real_number("dt_control", dt_control, positive=True)
    if dt_control < MIN_DT:
        raise ConfigError(f"dt_control = {dt_control:g} s is below {MIN_DT:g} s; no controller "
                          "samples faster: choose a longer control period")
    if dt is not None:
        dt = real_number("dt", dt, positive=True)
        ratio = dt_control / dt
        if not (np.isfinite(ratio) and abs(ratio - round(ratio)) < 1e-9 and ratio >= 1):
            raise ConfigError(
                f"the control period {dt_control:g} s is not a whole number of integrator "
                f"steps of {dt:g} s; choose dt = dt_control / k for an integer k")
        substeps = int(round(ratio))
    if (isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer, float))
            or int(substeps) != substeps or substeps < 1):
        raise ConfigError(
            f"the control period must be a whole number of integrator steps; got "
            f"substeps={substeps!r}: give an integer >= 1")
    if substeps > MAX_SUBSTEPS or dt_control / substeps < MIN_STEP:
        raise RunSizeError(
            f"{int(substeps)} integrator steps per control period of {dt_control:g} s is beyond "
            f"the limits ({MAX_SUBSTEPS} steps, step >= {MIN_STEP:g} s): choose fewer substeps")
    return float(dt_control), int(substeps)


def control_plan(duration, dt_control: float, *, name: str = "duration") -> tuple[int, float]:
    """(steps, last) of a run of ``duration`` s (any positive finite time) at the control
    period ``dt_control`` s (module doc):

        steps = ceil(duration / dt_control),   last = duration - (steps - 1) dt_control,

    0 < last <= dt_control s: the controller runs at t_k = k dt_control (k < steps) and at
    t = duration; every hold lasts dt_control but the last, which lasts ``last``. A duration
    within 1e-9 (relative) of a whole number of periods is that many whole periods (last =
    dt_control). :class:`ConfigError` for a duration that is not a positive finite time."""
    duration = real_number(name, duration, positive=True)
    ratio = duration / dt_control
    steps = round(ratio)
    if steps >= 1 and abs(ratio - steps) <= 1e-9 * max(1.0, ratio):
        return int(steps), float(dt_control)
    steps = max(1, math.ceil(ratio))
    return int(steps), float(duration - (steps - 1) * dt_control)


def control_steps(duration, dt_control: float, *, name: str = "duration") -> int:
    """Number of control periods of a run of ``duration`` s (any positive finite time; the
    last may be shortened): ``control_plan(duration, dt_control)[0]``."""
    return control_plan(duration, dt_control, name=name)[0]


def whole_steps(duration, dt_control: float, *, name: str = "duration") -> int:
    """Number of whole control periods in ``duration`` s, floor(duration / dt_control) (to
    1e-9 relative), >= 0: the length of the compiled rollouts, which run whole periods
    only and end at the last control instant at or before ``duration``
    (:func:`whole_period_note`)."""
    steps, last = control_plan(duration, dt_control, name=name)
    return steps if last == dt_control else steps - 1


def whole_period_note(duration: float, dt_control: float, steps: int) -> dict:
    """What a compiled rollout of ``steps`` whole periods records in its meta when the
    ``duration`` asked is not a whole number of periods (empty when it is): ``t_end``, the
    time it ran to (s), and ``note``, one line saying so."""
    t_end = steps * dt_control
    if control_plan(duration, dt_control)[1] == dt_control:
        return {}
    return {"t_end": float(t_end),
            "note": (f"ran to t = {t_end:.12g} s, the last whole control period of "
                     f"{dt_control:g} s within duration = {float(duration):.12g} s (compiled "
                     "rollouts run whole periods; passivearm.sim.simulate runs the last "
                     "period shortened, to t = duration)")}


def record_plan(steps: int, record_every: int, bytes_per_sample: int,
                memory_budget: float | None, *, advice: str | None = None,
                bytes_per_step: int = 0) -> int:
    """Number of recorded samples of a run of ``steps`` periods keeping every
    ``record_every``-th (and the last); :class:`RunSizeError` if they, plus
    ``bytes_per_step`` held for every period whatever is recorded (the pre-drawn noise of
    the hardware effects), exceed the budget."""
    if (isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer))
            or record_every < 1):
        raise ConfigError(f"record_every = {record_every!r} must be an integer >= 1")
    budget = MEMORY_BUDGET if memory_budget is None else real_number(
        "memory_budget", memory_budget, positive=True, finite=False)
    N = steps // record_every + 1 + (1 if steps % record_every else 0)
    fixed = float(steps + 1) * bytes_per_step
    need = float(N) * bytes_per_sample + fixed
    if need > budget:
        if fixed >= budget:
            raise RunSizeError(
                f"the run's hardware effects draw {fixed / 2**30:.3g} GiB of noise ("
                f"{steps + 1} periods of {bytes_per_step} B), beyond the budget of "
                f"{budget / 2**30:.3g} GiB: shorten the run, lengthen the control period or "
                "raise memory_budget")
        every = math.ceil(float(steps) * bytes_per_sample / (budget - fixed)) + 1
        raise RunSizeError(
            f"the run's record would take {need / 2**30:.3g} GiB ({steps + 1} samples of "
            f"{bytes_per_sample + bytes_per_step} B), beyond the budget of "
            f"{budget / 2**30:.3g} GiB: "
            + (advice or f"record every k-th sample (record_every >= {every}), shorten the "
               "run or raise memory_budget"))
    return int(N)
