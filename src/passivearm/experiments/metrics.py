"""Response metrics of the experiments (definitions used in the report's table).

For a controlled component y with reference y_d and error e(t) = y(t) - y_d(t):

- settling time (2 % band): t_s = the last time t >= t0 at which |y(t) - y_f| > 0.02 |y_f - y_0|
  (y_0 the value at the step time t0, y_f the target), measured from t0; 0 if it never leaves
  the band, NaN if it is still outside at the end;
- steady-state error: max |e| over the last ``window`` seconds of the run (the experiments use
  0.2 s);
- final error: |e(T)| at the last sample;
- overshoot: max over t of (y - y_f) sgn(y_f - y_0), relative to |y_f - y_0| (0 if none);
- peak torque: max |tau| over the run and the motors, N m;
- compensating travel: net displacement |x(T) - x(0)| and path length sum |x_{k+1} - x_k|
  of a compensating (uncontrolled) coordinate, m;
- tracking error away from events: max |e| over the samples more than ``guard`` seconds after
  every velocity jump of the reference (start, reversal, end) and not in the ``guard``
  seconds after them.
"""

from __future__ import annotations

import numpy as np

from passivearm.sim.result import SimResult

#: unit of each metric name used by the experiments (for the report's table)
METRIC_UNITS = {
    "settling_time": "s", "steady_state_error": "m", "final_error": "m", "overshoot": "1",
    "peak_torque": "N m", "compensating_travel": "m", "compensating_path": "m",
    "max_tracking_error": "m", "tracking_error_away": "m", "rms_tracking_error_away": "m",
    "stopped_at": "s", "velocity_after_release": "m/s", "velocity_error_after_release": "m/s",
    "tracking_error_after_release": "m", "passive_joint_travel": "rad",
    "zero_set_agreement": "1", "min_abs_measure": "1", "complementarity": "1",
    "closed_form_residual_on_zero_set": "1", "zero_points": "1", "measure_at_start": "1",
    "step_path_end_measure": "1",
    # fig4_hardware, model_error, ptp_brake
    "counts_psi": "1/rev", "coulomb_psi": "N m", "steady_state_error_y": "m",
    "steady_state_error_x": "m", "worst_steady_state_error": "m", "stable_fraction": "1",
    "time_to_goal": "s", "brake_cycles": "1", "phases": "",
}


def settling_time(t, y, *, target: float, t0: float = 0.0, band: float = 0.02) -> float:
    """t_s (s, from t0) for the 2 % band about ``target`` (module doc).

    Parameters
    ----------
    t : (N,) s.  y : (N,) the controlled component.  target : y_f.  t0 : step time, s.
    band : relative half-width of the band; default 0.02.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    after = t >= t0
    if not after.any():
        return float("nan")
    y0 = y[after][0]
    tol = band * abs(target - y0) if target != y0 else band * max(abs(target), 1e-12)
    outside = np.flatnonzero(after & (np.abs(y - target) > tol))
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == t.size - 1:
        return float("nan")
    return float(t[last + 1] - t0)


def step_metrics(res: SimResult, *, controlled: str, compensating: str, target: float,
                 t0: float = 0.0, window: float = 0.5) -> dict[str, float]:
    """Settling time, steady-state and final error, overshoot, peak torque and compensating
    travel of a step response (module doc); SI units."""
    t, y = res.t, res.coord(controlled)
    x = res.coord(compensating)
    e = y - target
    tail = t >= t[-1] - window
    y0 = y[t >= t0][0]
    span = abs(target - y0)
    sgn = np.sign(target - y0) if span > 0 else 1.0
    over = float(max(0.0, np.max((y - target) * sgn)) / span) if span > 0 else 0.0
    return {
        "settling_time": settling_time(t, y, target=target, t0=t0),
        "steady_state_error": float(np.max(np.abs(e[tail]))),
        "final_error": float(abs(e[-1])),
        "overshoot": over,
        "peak_torque": float(np.max(np.abs(res.tau))) if res.tau.size else 0.0,
        "compensating_travel": float(abs(x[-1] - x[0])),
        "compensating_path": float(np.sum(np.abs(np.diff(x)))),
    }


def tracking_metrics(res: SimResult, *, controlled: str, compensating: str, events,
                     guard: float = 0.5) -> dict[str, float]:
    """Tracking errors overall and away from the reference's velocity jumps ``events`` (s),
    peak torque and compensating travel (module doc); SI units."""
    t, y = res.t, res.coord(controlled)
    x = res.coord(compensating)
    e = y - res.ref[:, res.controlled.index(controlled)]
    away = np.ones(t.size, bool)
    for te in events:
        away &= ~((t >= te) & (t < te + guard))
    away &= t >= min(events) + guard
    ea = np.abs(e[away])
    return {
        "max_tracking_error": float(np.max(np.abs(e))),
        "tracking_error_away": float(ea.max()) if ea.size else float("nan"),
        "rms_tracking_error_away": float(np.sqrt(np.mean(ea**2))) if ea.size else float("nan"),
        "peak_torque": float(np.max(np.abs(res.tau))) if res.tau.size else 0.0,
        "compensating_travel": float(abs(x[-1] - x[0])),
        "compensating_path": float(np.sum(np.abs(np.diff(x)))),
    }
