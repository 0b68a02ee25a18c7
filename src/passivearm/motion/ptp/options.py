"""Settings of the brake point-to-point planner and executor (:class:`PTPOptions`):
every threshold and timeout either of them uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from passivearm.control.pid import PIDGains
from passivearm.errors import (
    ConfigError,
)


# -- options -------------------------------------------------------------------------------
@dataclass(frozen=True)
class PTPOptions:
    """Settings of the planner and executor (SI units, rad for joints).

    Attributes
    ----------
    released : ``"joint"`` (y = the released passive joint's angle, joint-space coupling,
        default) or ``"r"`` (y = distance of the tip from joint 1; 2-link arms).
    tol_tip : tip error (m) below which the goal counts as reached; default 5e-5.
    tol_joint : joint error (rad) that ends a phase; default 2e-5.
    tol_velocity : joint speed (rad/s) that counts as rest; default 2e-3.
    vmax_passive, amax_passive : reference bounds of a coupling phase (rad/s, rad/s^2),
        scaled down near the band by (|mu|_min / 0.9)^1.5.
    vmax_active, amax_active : reference bounds of a locked phase.
    mu_switch, mu_band : |mu| below which the coupling choice is abandoned for the active
        joints, and below which a posture counts as inside the singular band.
    coast_speed, coast_min, coast_time : a launched joint coasts at
        clip(distance / coast_time, coast_min, coast_speed) rad/s; catching the goal costs
        <= speed dt / 2.
    spin_max : largest motor speed of a spin, rad/s.
    mu_start : smallest |mu| a launch may start from (else the joint escapes first).
    growth_max : largest :func:`growth_index` of a direct coupling phase.
    runaway_speed : a released phase whose motor exceeds this speed (rad/s), or whose law
        asks for more than 95 % of the motor's limit, is aborted: the brakes lock, the arm
        settles, the planner runs again.
    stop_time : how fast the motor stops in a launch, s.
    max_cycles : how many times the planner may re-plan before giving up.
    catch : whether a goal inside the singular band may be caught by the brake; without,
        such a goal raises :class:`~passivearm.errors.DynamicSingularityError`.
    gains : PID gains of eq (9) (default critically damped at ``omega`` with integral).
    omega : natural frequency of the default gains, rad/s; default 10.
    dt : the control period the executor assumes for catching, s.

    The executor's thresholds and timeouts (no literal in the executor):

    catch_window : a joint moving away from its goal after the motor stopped is caught by
        the brake if within this distance of it, rad; default 0.02.
    stall_fraction : a launched joint slower than stall_fraction x coast_min has stalled
        (and one faster may be caught); default 0.2.
    runaway_torque : fraction of the motor limit above which a released phase is aborted
        (its torque clipped to it); default 0.95.
    lookahead : the other controlled coordinates of a coupling phase aim at y + v lookahead,
        s; default 0.1.
    spin_time_min : shortest spin, s; default 0.3.
    escape_speed, escape_time : an escape from the band drives the motor to escape_speed
        rad/s over escape_time s; defaults 2.0, 1.0.
    escape_margin, escape_timeout : an escape ends once |mu| >= escape_margin x mu_start,
        or after escape_timeout s; defaults 1.25, 6.0.
    settle_time_min, settle_deceleration : the motors are brought to rest over
        max(settle_time_min, |qd|max / settle_deceleration) s; defaults 0.2 s, 2.0 rad/s^2.
    switch_dwell : shortest time between two switches of the controlled coordinate, s;
        default 0.02.
    launch_grace, launch_timeout : a launch counts as stalled only stop_time + launch_grace
        s after it began, and ends after launch_timeout s; defaults 0.2, 30.0.
    fallback_timeout : on the fallback choice, the cycle ends once the joints have rested
        this long after the switch, s; default 1.0.
    r_tol_factor : with released = "r", the goal tolerance of r is tol_joint x this (m);
        default 0.3.
    overrun_timeout : a coupling phase still short of its goal this long after its
        reference ended settles and re-plans, s; default 8.0.
    """

    released: str = "joint"
    tol_tip: float = 5e-5
    tol_joint: float = 2e-5
    tol_velocity: float = 2e-3
    vmax_passive: float = 1.0
    amax_passive: float = 2.0
    vmax_active: float = 1.5
    amax_active: float = 4.0
    mu_switch: float = 0.04
    mu_band: float = 0.08
    coast_speed: float = 0.35
    coast_min: float = 0.03
    coast_time: float = 2.5
    spin_max: float = 3.0
    mu_start: float = 0.1
    growth_max: float = 0.35
    runaway_speed: float = 6.0
    stop_time: float = 0.1
    max_cycles: int = 6
    catch: bool = True
    gains: PIDGains | None = None
    omega: float = 10.0
    dt: float = 1e-3
    catch_window: float = 0.02
    stall_fraction: float = 0.2
    runaway_torque: float = 0.95
    lookahead: float = 0.1
    spin_time_min: float = 0.3
    escape_speed: float = 2.0
    escape_time: float = 1.0
    escape_margin: float = 1.25
    escape_timeout: float = 6.0
    settle_time_min: float = 0.2
    settle_deceleration: float = 2.0
    switch_dwell: float = 0.02
    launch_grace: float = 0.2
    launch_timeout: float = 30.0
    fallback_timeout: float = 1.0
    r_tol_factor: float = 0.3
    overrun_timeout: float = 8.0

    def __post_init__(self):
        if self.released not in ("joint", "r"):
            raise ConfigError(f"released must be 'joint' or 'r', got {self.released!r}")
        if not (0 < self.mu_switch < self.mu_band < self.mu_start < 1):
            raise ConfigError("need 0 < mu_switch < mu_band < mu_start < 1, got "
                              f"{self.mu_switch}, {self.mu_band}, {self.mu_start}")
        for name in ("tol_tip", "tol_joint", "tol_velocity", "vmax_passive", "amax_passive",
                     "vmax_active", "amax_active", "coast_speed", "coast_min", "coast_time",
                     "spin_max", "growth_max", "runaway_speed", "stop_time", "dt", "omega",
                     "catch_window", "stall_fraction", "runaway_torque", "lookahead",
                     "spin_time_min", "escape_speed", "escape_time", "escape_margin",
                     "escape_timeout", "settle_time_min", "settle_deceleration",
                     "switch_dwell", "launch_grace", "launch_timeout", "fallback_timeout",
                     "r_tol_factor", "overrun_timeout"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"PTP option {name} must be positive and finite, got {v}")


