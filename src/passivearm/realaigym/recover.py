"""The optimised swing-up that notices a lost plan and recovers (controller
``trajopt_tvlqr_recover``).

Three parts around :class:`~passivearm.realaigym.swingup.SwingUpController` (plan x_i, u_i,
TVLQR gains K_i and cost-to-go matrices P_i, i < N; top LQR after):

- **delay compensation**: the arm starts at rest and moves only once a torque acts, so the
  first measured position that differs from the first measurement (step j, the first nonzero
  command at step i0) gives the measurement delay n = j - 1 - i0 steps (capped at
  ``max_delay_steps``). The controller then acts on the prediction

      x_hat = Phi_u(i-1) o ... o Phi_u(i-n) (x_meas)        (Phi: one 2 ms RK4 step of the
                                                            nominal model, u its own commands)

  and, until the delay is known, on the prediction from the first measurement through every
  command so far. Only what the controller measured and commanded enters; n = 0 (the
  position moved after one step) leaves x_hat = x_meas.
- **lost-plan detection**: while i < N the TVLQR's cost-to-go of the tracking error,
  J_i = e^T P_i e (e = wrap(x_hat - x_i)), is compared with ``bound``; above it the plan is
  abandoned for the rest of the run;
- **re-planning**: a lost plan is replaced by a new one from x_hat (the same optimisation,
  :func:`~passivearm.realaigym.swingup.optimise_swingup` with ``x0 = x_hat``, coarse
  intervals of ``replan_steps``, horizon the lost plan's remaining time but at least
  ``min_horizon``, warm-started from the lost plan's remainder) with its own TVLQR (the
  same weights and terminal cost), at most ``replans`` times;
- **recovery**: when the re-plans are used up (or one does not converge), and after the
  last plan's end, the hybrid of
  :class:`~passivearm.realaigym.energy.EnergyPumpingController` runs: the top LQR where its
  cost-to-go e^T P e is below ``enter``, energy pumping through the coupling law above
  ``leave`` (hysteresis), until the top LQR's basin is reached again.

Nominally x_hat = x_meas = x_i, J_i = 0 and the top LQR catches the plan's end inside its
basin: the run is trajopt_tvlqr's, to the bit.
"""

from __future__ import annotations

import numpy as np

from passivearm.errors import ConfigError, PlanningError
from passivearm.realaigym.energy import EnergyPumpingController
from passivearm.realaigym.lqr import wrap_error
from passivearm.realaigym.plant import DT, Parameters, rk4_step
from passivearm.realaigym.swingup import (
    SwingUpController,
    optimise_swingup,
    tvlqr_gains,
    tvlqr_torque,
)

#: defaults (module doc): J_i bound of the lost plan (e^T P_i e, dimensionless), the longest
#: delay the identification believes (steps of 2 ms)
BOUND = 2.0e3
MAX_DELAY_STEPS = 30
#: re-plans per run, their shortest horizon (s) and interval (2 ms steps)
REPLANS = 4
MIN_HORIZON = 1.0
REPLAN_STEPS = 25


class RecoveringSwingUp:
    """trajopt_tvlqr with delay compensation, lost-plan detection and recovery by energy
    pumping (module doc). ``__call__(x (4,) rad, rad/s, t s) -> u (2,) N m``; ``reset()``
    before each run. ``pump`` overrides the pumping gains (names of
    :data:`~passivearm.realaigym.energy.DEFAULTS`)."""

    def __init__(self, params: Parameters | None = None, *, bound: float = BOUND,
                 max_delay_steps: int = MAX_DELAY_STEPS, compensate_delay: bool = True,
                 replans: int = REPLANS, min_horizon: float = MIN_HORIZON,
                 replan_steps: int = REPLAN_STEPS, pump: dict | None = None,
                 swingup: SwingUpController | None = None):
        p = self.params = params or Parameters()
        if not bound > 0:
            raise ConfigError(f"bound must be > 0, got {bound}")
        if int(max_delay_steps) != max_delay_steps or max_delay_steps < 0:
            raise ConfigError(f"max_delay_steps must be a whole number >= 0, got "
                              f"{max_delay_steps}")
        if int(replans) != replans or replans < 0:
            raise ConfigError(f"replans must be a whole number >= 0, got {replans}")
        self.bound = float(bound)
        self.replans = int(replans)
        self.min_horizon = float(min_horizon)
        self.replan_steps = int(replan_steps)
        self.max_delay_steps = int(max_delay_steps)
        self.compensate_delay = bool(compensate_delay)
        self.swingup = swingup if swingup is not None else SwingUpController(p)
        self.pump = EnergyPumpingController(p, **(pump or {}))
        self.reset()

    def reset(self) -> None:
        """Forget the run: delay unknown, plan followed, the hybrid balancing."""
        self.x_first = None
        self.i_first_torque: int | None = None
        self.delay_steps = None if self.compensate_delay else 0
        self.commands: list = []
        self.x_open = None
        self.lost_at: list = []
        su = self.swingup
        self.plan = {"x": su.plan["x"], "u": su.plan["u"], "K": su.K, "P": su.P, "i0": 0}
        self.pump.reset()
        self.pump.balancing = True

    def _replan(self, xh, i):
        """A new plan from x_hat at step i (module doc), or None (re-plans used up, IPOPT
        failed)."""
        if len(self.lost_at) > self.replans:
            return None
        old, su, p = self.plan, self.swingup, self.params
        j = i - old["i0"]
        rest = max(0, len(old["u"]) - j)
        h = self.replan_steps * DT
        horizon = h * max(1, round(max(rest * DT, self.min_horizon) / h))
        warm = None
        if rest > 1:
            warm = {"horizon": rest * DT, "x_nodes": old["x"][j:j + rest + 1],
                    "u_nodes": np.append(old["u"][j:], old["u"][-1])}
        try:
            plan = optimise_swingup(p, horizon=horizon, interval_steps=self.replan_steps,
                                    warm=warm, x0=xh, max_iter=200)
        except PlanningError:
            return None
        K, P = tvlqr_gains(p, plan["x"], plan["u"], su.top.P, su.Q_track, su.R_track,
                           with_cost=True)
        return {"x": plan["x"], "u": plan["u"], "K": K, "P": P, "i0": i}

    def _estimate(self, xm, i) -> np.ndarray:
        """x_hat of the module doc from the measurement xm (4,) at step i."""
        p = self.params
        if self.x_first is None:
            self.x_first = xm.copy()
            self.x_open = xm.copy()
            return xm
        if self.delay_steps is None:
            moved = np.any(xm[:2] != self.x_first[:2])
            waited = 0 if self.i_first_torque is None else i - 1 - self.i_first_torque
            if moved or waited >= self.max_delay_steps:
                self.delay_steps = max(0, min(waited, self.max_delay_steps))
            else:  # still the first measurement: predict through every command so far
                self.x_open = rk4_step(p, self.x_open, self.commands[-1])
                return self.x_open
        n = min(self.delay_steps, len(self.commands))
        x = xm
        for u in self.commands[len(self.commands) - n:]:
            x = rk4_step(p, x, u)
        return x

    def __call__(self, x, t) -> np.ndarray:
        xm = np.asarray(x, dtype=float)
        i = int(round(t / DT))
        xh = self._estimate(xm, i)
        plan = self.plan
        j = -1 if plan is None else i - plan["i0"]
        if plan is not None and j < len(plan["u"]):
            e = wrap_error(xh, plan["x"][j])
            if float(e @ plan["P"][j] @ e) > self.bound:
                self.lost_at.append(i)
                plan = self.plan = self._replan(xh, i)
                j = 0
                if plan is None:
                    self.pump.balancing = False
        if plan is not None and j < len(plan["u"]):
            u = tvlqr_torque(self.params, plan["x"][j], plan["u"][j], plan["K"][j], xh)
        else:
            u = self.pump(xh, t)
        u = np.asarray(u, dtype=float)
        if self.i_first_torque is None and np.any(u != 0):
            self.i_first_torque = i
        self.commands.append(u)
        return u
