"""The experiments of Arai & Tachi (1991), section 4, on the built-in arm (docs/method.md
section 6).

Every experiment starts from rest at the tip position x = 0.4 m, y = 0 m and, unless told
otherwise, runs both inverse-kinematics branches of that posture (psi = +96.38 deg, "psi_pos",
and psi = -96.38 deg, "psi_neg"). The controller is :class:`~passivearm.CouplingController`:
the stacked coupling law (docs/method.md eq 8) fed by the PID outer loop (eq 9) with every pole of
eq (10) at -omega (default omega = 10 rad/s, i.e. K_v = 30 1/s, K_p = 300 1/s^2,
K_i = 1000 1/s^3). The simulation is sample and hold at 1 ms with RK4.

Registered experiments (``passivearm.experiments.EXPERIMENTS``):

==================  =========================================================================
``fig4a``           step of y to 0.05 m (y controlled, x compensating)
``fig4b``           step of x to 0.45 m (x controlled, y compensating)
``fig5a``           y up at constant velocity and back (Ramp), x compensating
``fig5b``           x up at constant velocity and back, y compensating
``fig6``            brake locked while the motor spins the arm up, then released while y
                    follows a constant-velocity trajectory; stick diagram
``fig7``            dynamic-singularity maps, both controlled components, both branches
==================  =========================================================================

These functions simulate and compute; they never plot (:mod:`passivearm.report` draws them).
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.analysis.singularity import closed_form_paper, workspace_map
from passivearm.control import (
    ConstantVelocity,
    CouplingController,
    PIDGains,
    Ramp,
    SingularityPolicy,
    Step,
    locked_controller,
    singularity_measure,
)
from passivearm.control.interface import ControlOutput
from passivearm.errors import ConfigError, DynamicSingularityError
from passivearm.experiments.metrics import step_metrics, tracking_metrics
from passivearm.experiments.registry import ExperimentResult, register_experiment
from passivearm.model.planar import paper_arm
from passivearm.sim import BrakeEvent, Sensor, simulate

#: the posture every experiment starts from (tip x, y), m
START = (0.4, 0.0)
#: branch -> run-name suffix
BRANCH_NAMES = {+1: "psi_pos", -1: "psi_neg"}
#: steady-state errors the paper measured on its hardware (docs/method.md section 6), m
PAPER_STEADY_STATE_ERROR = {"y": 0.14e-3, "x": 0.08e-3}

_OTHER = {"x": "y", "y": "x"}


# -- helpers ---------------------------------------------------------------------------------
def _check_branches(branches) -> tuple[int, ...]:
    if isinstance(branches, (int, np.integer)):
        branches = (int(branches),)
    out = tuple(int(b) for b in branches)
    if not out or any(b not in (1, -1) for b in out):
        raise ConfigError(f"branches must be +1 and/or -1, got {branches!r}")
    return out


def _check_controlled(controlled: str) -> str:
    if controlled not in ("x", "y"):
        raise ConfigError(f"controlled must be 'x' or 'y' for the paper's arm, got "
                          f"{controlled!r}")
    return controlled


def _gains(gains, omega) -> PIDGains:
    if gains is not None:
        return gains
    return PIDGains.critically_damped(omega, 1)


def initial_posture(arm, *, start=START, branch: int = +1) -> np.ndarray:
    """Joint angles (phi, psi), rad, that put the tip at ``start`` = (x, y) m on ``branch``.

    Raises :class:`UnreachableError` if ``start`` is outside the workspace.
    """
    return arm.inverse_kinematics(float(start[0]), float(start[1]), branch=int(branch))


def _run(plant, controller, **kw):
    """simulate(...) -> (result, stop) where stop describes a dynamic-singularity stop."""
    try:
        return simulate(plant, controller, **kw), None
    except DynamicSingularityError as e:
        res = e.result
        t_stop = float(res.t[-1]) if res.t.size else 0.0
        return res, (t_stop, float(e.measure))


def _stop_note(run, stop):
    return (f"Run {run} stopped at t = {stop[0]:.3f} s: the arm drifted into a dynamic "
            f"singularity (measure {stop[1]:.2g}); the controller raises there rather than "
            "command an unbounded torque (docs/method.md section 5).")


def _mirror_note(res):
    """A note if the psi_pos and psi_neg runs are mirror images (y -> -y) of each other."""
    a, b = res.runs.get("psi_pos"), res.runs.get("psi_neg")
    if a is None or b is None or a.t.size != b.t.size:
        return
    if (np.allclose(a.coord("x"), b.coord("x"), atol=1e-9)
            and np.allclose(a.coord("y"), -b.coord("y"), atol=1e-9)):
        res.notes.append("The psi_pos and psi_neg runs are mirror images (y -> -y) of each "
                         "other: the start lies on the x axis and x is controlled, so the two "
                         "branches give the same metrics.")


def _branch_runs(res, arm, plant, start, branches, controller, metrics, info, **run):
    """res with one run of ``plant`` per branch (BRANCH_NAMES) from ``start``: a fresh
    ``controller()``, simulate(**run), ``metrics(result)`` with the stop time and the smallest
    |mu|, the note of a singular stop, ``info`` and psi(0) in ``run_info``; then the mirror
    note."""
    res.data["run_info"] = {}
    for br in branches:
        name = BRANCH_NAMES[br]
        q0 = initial_posture(arm, start=start, branch=br)
        sim, stop = _run(plant, controller(), q0=q0, **run,
                         meta={"experiment": res.name, "branch": br})
        m = metrics(sim)
        m["stopped_at"] = stop[0] if stop else float("nan")
        m["min_abs_measure"] = float(np.nanmin(np.abs(sim.measure)))
        if stop:
            res.notes.append(_stop_note(name, stop))
        res.runs[name] = sim
        res.metrics[name] = m
        res.data["run_info"][name] = {**info, "psi0_deg": math.degrees(q0[1])}
    _mirror_note(res)
    return res


def _params_common(arm, start, branches, gains, duration, dt_control):
    return {"arm": getattr(arm, "name", type(arm).__name__), "start_m": list(map(float, start)),
            "branches": list(branches), "kp": gains.kp.tolist(), "kv": gains.kv.tolist(),
            "ki": gains.ki.tolist(), "duration_s": float(duration),
            "dt_control_s": float(dt_control)}


# -- Fig. 4: step responses ------------------------------------------------------------------
def step_response(controlled: str = "y", *, target: float | None = None, start=START,
                  branches=(1, -1), omega: float = 10.0, gains: PIDGains | None = None,
                  duration: float = 2.0, dt_control: float = 1e-3,
                  integrator_dt: float | None = None, arm=None, plant=None,
                  sensor: Sensor | None = None, policy: SingularityPolicy | None = None,
                  name: str | None = None, quick: bool = False) -> ExperimentResult:
    """Step response of one controlled component (paper Fig. 4).

        y_d(t) = target for t >= 0,  ydd* = K_v (0 - yd) + K_p (y_d - y) + K_i int(y_d - y)

    Parameters
    ----------
    controlled : ``"y"`` (Fig. 4a, x compensating) or ``"x"`` (Fig. 4b, y compensating).
    target : the step target, m; default 0.05 for y and 0.45 for x (the paper's).
    start : initial tip position (x, y), m, at rest.  branches : IK branches to run (+1, -1).
    omega : natural frequency of the critically damped gains, rad/s (ignored if ``gains``).
    gains : :class:`PIDGains`, overrides ``omega``.
    duration : s; the default 2 s ends after the y-controlled psi_neg run has settled and
        before its uncontrolled drift of x reaches a dynamic singularity (at about 2.5 s).
    dt_control : control period, s.  integrator_dt : RK4 step, s (default dt_control).
    arm : the controller's model (default the paper's arm).
    plant : the simulated arm (default ``arm``: a perfect model).  sensor : encoder model.
    policy : :class:`SingularityPolicy` (default raise below 1e-3: the run stops there).
    name : registry name for the result.  quick : unused (steps are already fast).

    Returns
    -------
    ExperimentResult of kind ``"step"``; runs ``psi_pos``/``psi_neg``; metrics of
    :func:`passivearm.experiments.metrics.step_metrics`.
    """
    controlled = _check_controlled(controlled)
    comp = _OTHER[controlled]
    target = {"y": 0.05, "x": 0.45}[controlled] if target is None else float(target)
    branches = _check_branches(branches)
    arm = arm or paper_arm()
    plant = plant or arm
    gains = _gains(gains, omega)
    label = "a" if controlled == "y" else "b"
    name = name or f"fig4{label}"
    res = ExperimentResult(
        name=name, kind="step",
        caption=(f"Fig. 4({label}) step response: {controlled} controlled to {target:g} m, "
                 f"{comp} compensating, from rest at x = {start[0]:g} m, y = {start[1]:g} m."),
        params={**_params_common(arm, start, branches, gains, duration, dt_control),
                "controlled": controlled, "target_m": target})
    _branch_runs(res, arm, plant, start, branches,
                 lambda: CouplingController(arm, [controlled], reference=Step([target]),
                                            gains=gains, policy=policy),
                 lambda sim: step_metrics(sim, controlled=controlled, compensating=comp,
                                          target=target, window=0.2),
                 {"controlled": controlled, "compensating": comp, "target": target},
                 duration=duration, dt_control=dt_control, dt=integrator_dt, sensor=sensor)
    for run in res.runs:
        res.paper[run] = {"steady_state_error": PAPER_STEADY_STATE_ERROR[controlled]}
    return res


@register_experiment("fig4a", order=10)
def fig4a(*, quick: bool = False, **params) -> ExperimentResult:
    """Paper Fig. 4(a): y controlled from 0 to 0.05 m, x compensating
    (:func:`step_response` with ``controlled="y"``; ``params`` are its keywords)."""
    return step_response("y", quick=quick, **params)


@register_experiment("fig4b", order=11)
def fig4b(*, quick: bool = False, **params) -> ExperimentResult:
    """Paper Fig. 4(b): x controlled from 0.4 to 0.45 m, y compensating
    (:func:`step_response` with ``controlled="x"``)."""
    return step_response("x", quick=quick, **params)


# -- Fig. 5: trajectory tracking --------------------------------------------------------------
def tracking(controlled: str = "y", *, speed: float = 0.02, rise_time: float = 1.0,
             t_start: float = 0.0, hold: float = 1.0, start=START, branches=(1, -1),
             omega: float = 10.0, gains: PIDGains | None = None, dt_control: float = 1e-3,
             guard: float = 0.5, arm=None, name: str | None = None,
             quick: bool = False) -> ExperimentResult:
    """Trajectory tracking up at constant velocity and back down (paper Fig. 5).

        y_d(t) = y_0 + v (t - t_s)           for t_s <= t < t_s + T
        y_d(t) = y_0 + v (t_s + 2T - t)      for t_s + T <= t < t_s + 2T,  then y_0

    (:class:`~passivearm.control.Ramp`); the commanded velocity jumps at the start t_s, the
    reversal t_s + T and the end t_s + 2T, and the error decays by eq (10) after each jump.

    Parameters
    ----------
    controlled : ``"y"`` (Fig. 5a) or ``"x"`` (Fig. 5b).  speed : v, m/s.  rise_time : T, s.
    t_start : t_s, s.  hold : time after the end of the ramp, s (duration t_s + 2T + hold).
    start, branches, omega, gains, dt_control, arm : as in :func:`step_response`.
    guard : the window after each velocity jump excluded from ``tracking_error_away``, s.

    Returns
    -------
    ExperimentResult of kind ``"tracking"``; ``params["events_s"]`` = (start, reversal, end).
    """
    controlled = _check_controlled(controlled)
    comp = _OTHER[controlled]
    branches = _check_branches(branches)
    arm = arm or paper_arm()
    gains = _gains(gains, omega)
    y0 = float(start[0] if controlled == "x" else start[1])
    ref = Ramp([y0], [speed], rise_time, t0=t_start)
    duration = t_start + 2 * rise_time + hold
    label = "a" if controlled == "y" else "b"
    name = name or f"fig5{label}"
    res = ExperimentResult(
        name=name, kind="tracking",
        caption=(f"Fig. 5({label}) trajectory tracking: {controlled} driven from rest up at "
                 f"{speed:g} m/s for {rise_time:g} s and back down at the same speed, {comp} "
                 "compensating. Dotted lines mark the start and the reversal."),
        params={**_params_common(arm, start, branches, gains, duration, dt_control),
                "controlled": controlled, "speed_m_s": speed, "rise_time_s": rise_time,
                "events_s": list(ref.events), "guard_s": guard})
    return _branch_runs(res, arm, arm, start, branches,
                        lambda: CouplingController(arm, [controlled], reference=ref,
                                                   gains=gains),
                        lambda sim: tracking_metrics(sim, controlled=controlled,
                                                     compensating=comp, events=ref.events,
                                                     guard=guard),
                        {"controlled": controlled, "compensating": comp},
                        duration=duration, dt_control=dt_control)


@register_experiment("fig5a", order=20)
def fig5a(*, quick: bool = False, **params) -> ExperimentResult:
    """Paper Fig. 5(a): y up at 0.02 m/s for 1 s and back, x compensating
    (:func:`tracking` with ``controlled="y"``)."""
    return tracking("y", quick=quick, **params)


@register_experiment("fig5b", order=21)
def fig5b(*, quick: bool = False, **params) -> ExperimentResult:
    """Paper Fig. 5(b): x up at 0.02 m/s for 1 s and back, y compensating
    (:func:`tracking` with ``controlled="x"``)."""
    return tracking("x", quick=quick, **params)


# -- Fig. 6: brake release and constant-velocity tracking; stick diagram ----------------------
class ReleaseThenTrack:
    """Two-phase controller of Fig. 6.

    While the passive joint's brake is locked, the locked-phase computed-torque controller
    drives the active joint phi along phi_d(t) = phi_0 + w t (so the arm is spun up to a
    joint velocity w); once the brake is released (by the simulator's brake schedule), the
    coupling controller makes y follow y_d(t) = y_r + v_y (t - t_r). ``reference(t)`` gives the
    y reference, NaN before the release (for the log). Memory: (locked-phase, released-phase).
    """

    def __init__(self, arm, *, q0, phi_velocity, release_time, y_velocity, gains):
        self.arm = arm
        self.release_time = float(release_time)
        q_rel = np.array([q0[0] + phi_velocity * release_time, q0[1]])
        y_rel = float(arm.tip(q_rel)[1])
        if y_velocity is None:
            # continue at the y velocity the spin-up reaches: J_y(q_rel) (w, 0)
            y_velocity = float(arm.coordinates(["y"]).jacobian(q_rel)[0, 0] * phi_velocity)
        self.y_velocity = float(y_velocity)
        self.locked_phase = locked_controller(
            arm, ["phi"], reference=ConstantVelocity([q0[0]], [phi_velocity]), gains=gains)
        self._track = ConstantVelocity([y_rel], [self.y_velocity], t0=self.release_time)
        self.released_phase = CouplingController(arm, ["y"], reference=self._track,
                                                 gains=gains)
        self.controlled = ("y",)
        self._passive = arm.actuation.passive

    def reference(self, t):
        """(y_d, yd_d, ydd_d), each (1,); y_d is NaN before the release."""
        if t < self.release_time - 1e-12:
            nan = np.array([np.nan])
            return nan, nan, nan
        return self._track(t)

    def reset(self):
        return (self.locked_phase.reset(), self.released_phase.reset())

    def compute(self, t, q, qd, memory, locked=None, saturated=False):
        is_locked = locked is not None and bool(np.any(np.asarray(locked)[list(self._passive)]))
        if is_locked:
            tau, m, mu = self.locked_phase.compute(t, q, qd, memory[0], locked, saturated)
            return ControlOutput(tau, (m, memory[1]), mu)
        tau, m, mu = self.released_phase.compute(t, q, qd, memory[1], locked, saturated)
        return ControlOutput(tau, (memory[0], m), mu)

    def __repr__(self):
        return (f"ReleaseThenTrack(release_time={self.release_time}, "
                f"y_velocity={self.y_velocity:.4g})")


@register_experiment("fig6", order=30)
def fig6(*, phi_velocity: float = 0.3, release_time: float = 0.8, y_velocity: float = 0.1,
         duration: float = 2.0, stick_interval: float = 0.1, start=START, branches=(1, -1),
         omega: float = 10.0, gains: PIDGains | None = None, dt_control: float = 1e-3,
         guard: float = 0.3, quick: bool = False) -> ExperimentResult:
    """Paper Fig. 6: spin-up with the brake locked, release, constant-velocity y; stick diagram.

        t < t_r (psi locked):  phi_d = phi_0 + w t            (computed torque, psi braked)
        t >= t_r (released):   y_d = y(t_r) + v_y (t - t_r)     (coupling control of y)

    Parameters
    ----------
    phi_velocity : w, rad/s, the joint velocity the motor gives the arm while psi is locked.
    release_time : t_r, s, when the brake releases.  y_velocity : v_y, m/s (None: the y
        velocity of the spin-up at t_r, so the reference velocity does not jump).
    duration : s.  stick_interval : time between the drawn arm postures, s.
    start, branches, omega, gains, dt_control : as in :func:`step_response`.
    guard : the window after the release excluded from the after-release metrics, s.

    Returns
    -------
    ExperimentResult of kind ``"stick"``; ``data["sticks"][run]`` = (times (K,),
    joint positions (K, 3, 2) m) from ``arm.joint_positions``.
    """
    branches = _check_branches(branches)
    if not (0 < release_time < duration):
        raise ConfigError(f"release_time must be in (0, duration={duration}), got "
                          f"{release_time}")
    if not stick_interval > 0:
        raise ConfigError(f"stick_interval must be > 0 s, got {stick_interval}")
    arm = paper_arm()
    gains = _gains(gains, omega)
    res = ExperimentResult(
        name="fig6", kind="stick",
        caption=(f"Fig. 6 stick diagram: with the passive joint locked the motor spins the arm "
                 f"up to phi velocity {phi_velocity:g} rad/s; at t = {release_time:g} s the "
                 f"brake releases and y follows a constant-velocity trajectory "
                 f"({y_velocity:g} m/s) while x compensates. Postures every "
                 f"{stick_interval:g} s."),
        params={**_params_common(arm, start, branches, gains, duration, dt_control),
                "phi_velocity_rad_s": phi_velocity, "release_time_s": release_time,
                "y_velocity_m_s": y_velocity, "stick_interval_s": stick_interval})
    res.data["sticks"] = {}
    res.data["run_info"] = {}
    for br in branches:
        run = BRANCH_NAMES[br]
        q0 = initial_posture(arm, start=start, branch=br)
        ctrl = ReleaseThenTrack(arm, q0=q0, phi_velocity=phi_velocity,
                                release_time=release_time, y_velocity=y_velocity, gains=gains)
        sim, stop = _run(arm, ctrl, q0=q0, duration=duration, dt_control=dt_control, locked=["psi"],
                         brake_schedule=[BrakeEvent(release_time, "psi", False)],
                         meta={"experiment": "fig6", "branch": br})
        t = sim.t
        y = sim.coord("y")
        after = t >= release_time + guard
        slope = float(np.polyfit(t[after], y[after], 1)[0]) if after.sum() > 2 else np.nan
        err = np.abs(y - sim.ref[:, 0])[after]
        psi = sim.q[:, 1]
        m = {"velocity_after_release": slope,
             "velocity_error_after_release": abs(slope - ctrl.y_velocity),
             "tracking_error_after_release": float(err.max()) if err.size else np.nan,
             "passive_joint_travel": float(abs(psi[-1] - psi[0])),
             "peak_torque": float(np.max(np.abs(sim.tau))),
             "compensating_travel": float(abs(sim.coord("x")[-1] - sim.coord("x")[0])),
             "stopped_at": stop[0] if stop else float("nan")}
        if stop:
            res.notes.append(_stop_note(run, stop))
        k = max(1, int(round(stick_interval / dt_control)))
        idx = np.arange(0, t.size, k)
        res.data["sticks"][run] = (t[idx], np.array([arm.joint_positions(q) for q in
                                                     sim.q[idx]]))
        res.runs[run] = sim
        res.metrics[run] = m
        res.data["run_info"][run] = {"controlled": "y", "compensating": "x",
                                     "psi0_deg": math.degrees(q0[1])}
    return res


# -- Fig. 7: dynamic-singularity maps ---------------------------------------------------------
def singularity_map(arm, controlled: str, xs, ys, *, branch: int = +1) -> dict:
    """The singularity measure and the paper's closed-form residual over a grid of tips.

        measure[j, i]  = mu(q(xs[i], ys[j]; branch))   (det of row-normalised [M_p; J_y])
        residual[j, i] = c(phi, psi) of docs/method.md section 5 at the same posture

    from :func:`passivearm.analysis.singularity.workspace_map` and
    :func:`~passivearm.analysis.singularity.closed_form_paper`.

    Returns dict(xs (nx,) m, ys (ny,) m, measure (ny, nx), residual (ny, nx), phi, psi
    (ny, nx) rad, source str); NaN outside the workspace.
    """
    smap = workspace_map(arm, [controlled], xs, ys, branch=branch)
    return {"xs": np.asarray(smap.xs), "ys": np.asarray(smap.ys),
            "measure": np.asarray(smap.measure), "phi": smap.q1, "psi": smap.q2,
            "residual": np.asarray(closed_form_paper(controlled, smap.q1, smap.q2)),
            "source": "passivearm.analysis.singularity.workspace_map"}


def zero_set_residual(smap, *, exclude_radius: float = 0.05) -> tuple[float, int]:
    """How well the measure's zero set lies on the closed-form curve.

    Along every grid row and column, where the measure changes sign between neighbours, the
    zero is placed by linear interpolation and the closed-form residual evaluated there (by
    the same interpolation of the residual). Cells within ``exclude_radius`` (m) of joint 1
    are skipped: at the origin (psi = pi) the Jacobian row of the tip vanishes and the
    measure flips sign discontinuously (docs/method.md section 5: "apart from the origin").
    Returns (max |residual| at those zeros, number of zeros); the residual is O(1) over the
    workspace (|residual| <= 5/6), so a value << 1 means the sets coincide.
    """
    mu, res = smap["measure"], smap["residual"]
    X, Y = np.meshgrid(smap["xs"], smap["ys"])
    far = np.hypot(X, Y) > exclude_radius
    # also skip the rim of the workspace, where |J_y| -> 0 at (0, +-reach) and the measure's
    # normalisation, not the residual, changes sign
    reach = np.nanmax(np.where(np.isfinite(mu), np.hypot(X, Y), np.nan))
    far &= np.hypot(X, Y) < reach - exclude_radius / 5
    worst, count = 0.0, 0
    for axis in (0, 1):
        a, b = (mu[:, :-1], mu[:, 1:]) if axis == 1 else (mu[:-1, :], mu[1:, :])
        ra, rb = (res[:, :-1], res[:, 1:]) if axis == 1 else (res[:-1, :], res[1:, :])
        fa, fb = (far[:, :-1], far[:, 1:]) if axis == 1 else (far[:-1, :], far[1:, :])
        ok = (np.isfinite(a) & np.isfinite(b) & (np.sign(a) != np.sign(b)) & (a != b)
              & fa & fb)
        w = a[ok] / (a[ok] - b[ok])
        r = ra[ok] + w * (rb[ok] - ra[ok])
        if r.size:
            worst = max(worst, float(np.max(np.abs(r))))
            count += int(r.size)
    return worst, count


def sign_agreement(smap) -> float:
    """Fraction of grid points (inside the workspace, |residual| > 1e-3) where
    sgn(measure) = s sgn(residual) for the one constant s = +-1 that fits best (on a branch
    det J has one sign, so the two functions have the same zero set iff this is 1)."""
    mu, res = smap["measure"], smap["residual"]
    ok = np.isfinite(mu) & np.isfinite(res) & (np.abs(res) > 1e-3)
    if not ok.any():
        return float("nan")
    same = np.mean(np.sign(mu[ok]) == np.sign(res[ok]))
    return float(max(same, 1 - same))


@register_experiment("fig7", order=40)
def fig7(*, n_grid: int | None = None, extent: float = 0.62, start=START, branches=(1, -1),
         step_paths: float | None = 3.0, quick: bool = False) -> ExperimentResult:
    """Paper Fig. 7: dynamic-singularity maps over the workspace.

        mu(x, y) = det of the row-scaled [M_p; J_y] at q = IK(x, y; branch)

    for y controlled and for x controlled, on both IK branches, beside the closed-form sets
    (1/2) cos psi cos(phi + psi) = (1/3) cos phi (y) and (1/2) cos psi sin(phi + psi) =
    (1/3) sin phi (x) of docs/method.md section 5.

    Parameters
    ----------
    n_grid : grid points per axis (default 161, quick 61).  extent : half-width of the square
    grid about joint 1, m.  start : the initial posture to mark.  branches : IK branches.
    step_paths : if not None, also simulate the Fig. 4 steps for this long (s) and keep the
    tip paths (``data["paths"]``) to draw on the maps: where a step's uncontrolled drift
    meets the singular set, that run stops there.

    Returns
    -------
    ExperimentResult of kind ``"singularity_map"``, no runs; ``data["maps"]`` is a list of
    dicts (controlled, branch, and the arrays of :func:`singularity_map`); metrics per map:
    ``zero_set_agreement`` (:func:`sign_agreement`), ``closed_form_residual_on_zero_set``
    and ``zero_points`` (:func:`zero_set_residual`), ``measure_at_start``; per branch
    (``both_psi_pos``, ...) ``complementarity`` = min over |p| > 5 cm of max(|mu_y|, |mu_x|).
    """
    branches = _check_branches(branches)
    n = n_grid or (61 if quick else 161)
    if n < 5:
        raise ConfigError(f"n_grid must be >= 5, got {n}")
    arm = paper_arm()
    xs = np.linspace(-extent, extent, n)
    ys = np.linspace(-extent, extent, n)
    res = ExperimentResult(
        name="fig7", kind="singularity_map",
        caption=("Fig. 7 dynamic-singularity maps: the measure mu = det of the row-scaled "
                 "[M_p; J_y] over the workspace (colour), its zero set (black) and the "
                 "closed-form sets of the paper (dashed white), for y controlled (x "
                 "compensating) and x controlled (y compensating), on both inverse-kinematics "
                 "branches; the star marks the initial posture x = 0.4 m, y = 0, and the green "
                 "lines the tip paths of the Fig. 4 steps (a cross where a run stopped at the "
                 "singularity)."),
        params={"n_grid": n, "extent_m": extent, "start_m": list(map(float, start)),
                "branches": list(branches), "step_paths_s": step_paths})
    res.data["maps"] = []
    res.data["start"] = tuple(map(float, start))
    for controlled in ("y", "x"):
        for br in branches:
            smap = singularity_map(arm, controlled, xs, ys, branch=br)
            smap.update(controlled=controlled, branch=br)
            res.data["maps"].append(smap)
            q0 = initial_posture(arm, start=start, branch=br)
            worst, count = zero_set_residual(smap)
            key = f"{controlled}_{BRANCH_NAMES[br]}"
            res.metrics[key] = {
                "zero_set_agreement": sign_agreement(smap),
                "closed_form_residual_on_zero_set": worst,
                "zero_points": count,
                "measure_at_start": singularity_measure(
                    arm.mass_matrix(q0), arm.coordinates([controlled]).jacobian(q0),
                    passive=arm.actuation.passive),
            }
    # the paper's observation: apart from the origin, the two singular sets never meet
    for br in branches:
        my, mx = (next(m["measure"] for m in res.data["maps"]
                       if m["controlled"] == c and m["branch"] == br) for c in ("y", "x"))
        X, Y = np.meshgrid(xs, ys)
        ok = np.isfinite(my) & np.isfinite(mx) & (np.hypot(X, Y) > 0.05)
        res.metrics[f"both_{BRANCH_NAMES[br]}"] = {
            "complementarity": float(np.min(np.maximum(np.abs(my), np.abs(mx))[ok]))}
    res.notes.append(
        "Complementarity (paper, section 4.3): min over the workspace (|r| > 5 cm) of "
        "max(|mu_y|, |mu_x|); a positive value means that wherever y cannot be controlled, "
        "x can, and vice versa.")
    if step_paths is not None:
        res.data["paths"] = []
        for controlled in ("y", "x"):
            sub = step_response(controlled, branches=branches, duration=step_paths)
            for run, sim in sub.runs.items():
                stop = sub.metrics[run]["stopped_at"]
                res.data["paths"].append({
                    "controlled": controlled, "branch": 1 if run == "psi_pos" else -1,
                    "x": sim.coord("x"), "y": sim.coord("y"), "stopped_at": stop,
                    "end_measure": float(sim.measure[-1])})
                res.metrics[f"{controlled}_{run}"]["step_path_end_measure"] = float(
                    sim.measure[-1])
                if np.isfinite(stop):
                    res.notes.append(
                        f"The Fig. 4 step with {controlled} controlled from the {run} posture, "
                        f"run for {step_paths:g} s, drifts into the singular set and stops "
                        f"there at t = {stop:.2f} s (its path is drawn on the map).")
    res.notes.append(f"Maps computed with {res.data['maps'][0]['source']}.")
    return res
