"""The paper's Fig. 4 on a hardware-like arm, its sensitivity to the encoder and the passive
joint's friction, and the robustness claim of the paper's section 5 measured (docs/method.md
section 12).

``fig4_hardware``: both steps of Fig. 4 with the prototype as the paper describes it (a DC servo
through a harmonic drive on joint 1, an electromagnetic brake on joint 2) and the effects the
paper does not quantify, each value this project's choice (:data:`HARDWARE`, marked in the
report): encoders, Coulomb friction with stiction in the harmonic drive and in the passive
joint, the current loop's lag, a one-sample computation delay, the velocity by a filtered
backward difference. The controller's model is the paper's arm (no Coulomb friction). Plus the
sensitivity study: the steady-state error of the y step (Fig. 4a) and of the x step (Fig. 4b)
on the psi_pos branch against the passive joint's encoder resolution and Coulomb friction.

``model_error``: the steady-state error and the stability of both steps when the plant's
parameters differ from the controller's model, one parameter at a time, by -50 % to +50 %.

All runs use the compiled rollout with effects (:func:`passivearm.sim.hw_rollout.rollout_effects`).
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.control import CouplingController, PIDGains, Step
from passivearm.errors import DynamicSingularityError, NonFiniteError
from passivearm.experiments.metrics import step_metrics
from passivearm.experiments.paper import BRANCH_NAMES, PAPER_STEADY_STATE_ERROR, initial_posture
from passivearm.experiments.registry import ExperimentResult, register_experiment
from passivearm.model.perturb import perturb
from passivearm.model.planar import paper_arm
from passivearm.sim.effects import Actuator, Effects, Friction, Sensor
from passivearm.sim.hw_rollout import rollout_effects

#: the hardware-like values; every one is this project's choice (the paper gives none)
HARDWARE = {
    "gear_phi": 100.0,            # harmonic drive ratio
    "counts_phi": 2000 * 4 * 100,  # 2000-line motor encoder, x4 decoding, through the drive
    "counts_psi": 4096,           # encoder on the passive joint
    "coulomb_phi": 0.5,           # N m, harmonic drive kinetic friction (beyond D1 = 2.2)
    "static_phi": 0.6,            # N m, its breakaway torque
    "coulomb_psi": 0.005,         # N m, passive joint bearing and brake drag
    "static_psi": 0.006,          # N m
    "stribeck_velocity": 0.02,    # rad/s
    "lag_s": 1e-3,                # current-loop time constant
    "delay_samples": 1,           # computation delay
    "velocity_cutoff_hz": 50.0,   # low-pass of the backward-difference velocity
    "seed": 1,
}

_TARGET = {"y": 0.05, "x": 0.45}
_OTHER = {"y": "x", "x": "y"}


def hardware_effects(**changes) -> Effects:
    """The :class:`Effects` of :data:`HARDWARE` (with ``changes`` to its keys)."""
    h = {**HARDWARE, **changes}
    return Effects(
        friction=Friction(coulomb=[h["coulomb_phi"], h["coulomb_psi"]],
                          static=[max(h["static_phi"], h["coulomb_phi"]),
                                  max(h["static_psi"], h["coulomb_psi"])],
                          stribeck_velocity=h["stribeck_velocity"]),
        actuator=Actuator(lag=h["lag_s"], gear=h["gear_phi"]),
        sensor=Sensor(counts_per_rev=[h["counts_phi"], h["counts_psi"]], velocity="difference",
                      cutoff=h["velocity_cutoff_hz"]),
        delay=h["delay_samples"])


def _step(model, plant, controlled, branch, effects, *, duration, seed, omega):
    """One Fig. 4 step (compiled); (SimResult, metrics, stop)."""
    q0 = initial_posture(plant, branch=branch)
    ctrl = CouplingController(model, [controlled], reference=Step([_TARGET[controlled]]),
                              gains=PIDGains.critically_damped(omega, 1))
    stop = None
    try:
        res = rollout_effects(ctrl, plant=plant, effects=effects, q0=q0, duration=duration,
                              rng=np.random.default_rng(seed))
    except (DynamicSingularityError, NonFiniteError) as e:
        res = e.result
        stop = float(res.t[-1]) if res.t.size else 0.0
    m = step_metrics(res, controlled=controlled, compensating=_OTHER[controlled],
                     target=_TARGET[controlled], window=0.2) if res.t.size > 1 else {}
    m["stopped_at"] = stop if stop is not None else float("nan")
    return res, m, stop


@register_experiment("fig4_hardware", order=12)
def fig4_hardware(*, quick: bool = False, duration: float = 2.0, omega: float = 10.0,
                  counts=None, coulomb=None) -> ExperimentResult:
    """Fig. 4 on the hardware-like arm (module doc) and the sensitivity study.

    Parameters
    ----------
    duration : s per step.  omega : rad/s, the gains (as Fig. 4).
    counts : encoder counts per revolution of the passive joint for the study (default
        1024 .. 65536; quick: 3 values).  coulomb : passive joint Coulomb friction values,
        N m (default 0 .. 0.05; quick: 3 values); the static friction is 1.2 times it.
    """
    model = paper_arm()
    eff = hardware_effects()
    res = ExperimentResult(
        name="fig4_hardware", kind="hardware",
        caption=("Fig. 4 on a hardware-like arm (this project's model of the prototype: "
                 "harmonic-drive friction with stiction, encoders, current-loop lag, a "
                 "one-sample delay, filtered-difference velocity; values in the table are this "
                 "project's choice, not the paper's): y step (a) and x step (b), and the "
                 "sensitivity of their steady-state errors to the passive joint's encoder and "
                 "friction."),
        params={"hardware_project_choice": dict(HARDWARE), "duration_s": duration,
                "omega_rad_s": omega})
    res.data["run_info"] = {}
    for controlled in ("y", "x"):
        for br in (1, -1):
            run = f"{controlled}_{BRANCH_NAMES[br]}"
            sim, m, stop = _step(model, model, controlled, br, eff, duration=duration,
                                 seed=HARDWARE["seed"], omega=omega)
            res.runs[run] = sim
            res.metrics[run] = m
            res.paper[run] = {"steady_state_error": PAPER_STEADY_STATE_ERROR[controlled]}
            res.data["run_info"][run] = {"controlled": controlled,
                                         "compensating": _OTHER[controlled],
                                         "target": _TARGET[controlled]}
            if stop is not None:
                res.notes.append(f"Run {run} stopped at t = {stop:.3f} s (dynamic singularity "
                                 "or divergence).")
    counts = np.asarray(counts if counts is not None else (
        [1024, 8192, 65536] if quick else [1024, 2048, 4096, 8192, 16384, 65536]), float)
    coulomb = np.asarray(coulomb if coulomb is not None else (
        [0.0, 0.005, 0.05] if quick else [0.0, 0.002, 0.005, 0.01, 0.02, 0.05]), float)
    err = {c: np.full((counts.size, coulomb.size), np.nan) for c in ("y", "x")}
    for i, cnt in enumerate(counts):
        for j, F in enumerate(coulomb):
            e = hardware_effects(counts_psi=float(cnt), coulomb_psi=float(F),
                                 static_psi=1.2 * float(F))
            for c in ("y", "x"):
                _, m, stop = _step(model, model, c, 1, e, duration=duration,
                                   seed=HARDWARE["seed"], omega=omega)
                if stop is None:
                    err[c][i, j] = m["steady_state_error"]
    res.data["sensitivity"] = {"counts_psi": counts, "coulomb_psi": coulomb,
                               "error_y": err["y"], "error_x": err["x"]}
    py, px = PAPER_STEADY_STATE_ERROR["y"], PAPER_STEADY_STATE_ERROR["x"]
    with np.errstate(divide="ignore", invalid="ignore"):
        miss = np.maximum(np.abs(np.log(err["y"] / py)), np.abs(np.log(err["x"] / px)))
    if np.isfinite(miss).any():
        i, j = (int(k) for k in np.unravel_index(np.nanargmin(miss), miss.shape))
        ey, ex = err["y"][i, j], err["x"][i, j]
        both = miss[i, j] <= math.log(1.25)
        res.metrics["sensitivity_best"] = {"counts_psi": float(counts[i]),
                                           "coulomb_psi": float(coulomb[j]),
                                           "steady_state_error_y": float(ey),
                                           "steady_state_error_x": float(ex)}
        res.notes.append(
            ("Both paper numbers are matched within 25 % at the same setting: "
             if both else "No setting of the grid matches both paper numbers within 25 %; "
             "the closest: ")
            + f"{counts[i]:.0f} counts/rev and F = {coulomb[j]:g} N m on the passive joint give "
            f"{ey * 1e3:.3g} mm (y step; paper 0.14 mm) and {ex * 1e3:.3g} mm (x step; paper "
            "0.08 mm).")
    res.notes.append("Every hardware value (gear, encoders, friction, lag, delay, velocity "
                     "filter) is this project's choice: the paper gives none of them.")
    return res


#: the parameters perturbed by the robustness experiment (perturb names)
ROBUST_PARAMETERS = ("masses.phi", "masses.psi", "lengths.phi", "lengths.psi", "com.phi",
                     "com.psi", "inertia.phi", "inertia.psi", "rotor_inertia.phi",
                     "viscous.phi")


@register_experiment("model_error", order=13)
def model_error(*, quick: bool = False, factors=None, parameters=ROBUST_PARAMETERS,
               duration: float = 2.0, omega: float = 10.0) -> ExperimentResult:
    """Steady-state error and stability of the Fig. 4 steps (psi_pos branch, exact sensing)
    when the plant's parameter p is (1 + d) times the controller's model, d = -50 % .. +50 %,
    one parameter at a time (module doc). A run is stable if it finishes without a
    singularity stop or divergence and within 1 mm of its target."""
    model = paper_arm()
    f = np.asarray(factors if factors is not None else (
        np.linspace(0.5, 1.5, 5) if quick else np.linspace(0.5, 1.5, 11)), float)
    res = ExperimentResult(
        name="model_error", kind="robustness",
        caption=("The paper's robustness claim (section 5: the controlled coordinates stay "
                 "precise under model errors because the loop is closed), measured: "
                 "steady-state error of the Fig. 4 steps (psi_pos) when one parameter of the "
                 "plant differs from the controller's model by -50 % .. +50 %."),
        params={"factors": f.tolist(), "parameters": list(parameters), "duration_s": duration,
                "omega_rad_s": omega})
    err = {c: np.full((len(parameters), f.size), np.nan) for c in ("y", "x")}
    ok = {c: np.zeros((len(parameters), f.size), bool) for c in ("y", "x")}
    for c in ("y", "x"):  # the exact model, for reference (the figure's centre point)
        sim, m, _ = _step(model, model, c, 1, None, duration=duration, seed=0, omega=omega)
        res.runs[f"{c}_exact_model"] = sim
        res.metrics[f"{c}_exact_model"] = m
    for i, p in enumerate(parameters):
        for j, fac in enumerate(f):
            plant = perturb(model, {p: float(fac)})
            for c in ("y", "x"):
                _, m, stop = _step(model, plant, c, 1, None, duration=duration, seed=0,
                                   omega=omega)
                if stop is None:
                    err[c][i, j] = m["steady_state_error"]
                    ok[c][i, j] = m["final_error"] < 1e-3
    res.data["robustness"] = {"parameters": list(parameters), "factors": f,
                              "error_y": err["y"], "error_x": err["x"], "stable_y": ok["y"],
                              "stable_x": ok["x"]}
    for c in ("y", "x"):
        res.metrics[f"{c}_step"] = {
            "worst_steady_state_error": float(np.nanmax(err[c])) if np.isfinite(
                err[c]).any() else float("nan"),
            "stable_fraction": float(ok[c].mean())}
    bad = [(p, float(f[j]), c) for c in ("y", "x") for i, p in enumerate(parameters)
           for j in range(f.size) if not ok[c][i, j]]
    res.notes.append(
        "Every perturbed run stayed stable and settled." if not bad else
        f"{len(bad)} of {2 * len(parameters) * f.size} runs stopped, diverged or ended more "
        "than 1 mm from the target, e.g. "
        + ", ".join(f"{p} x{fac:g} ({c} step)" for p, fac, c in bad[:4]) + ". A length error "
        "is a kinematic (calibration) error: the loop drives the model's y to the target, not "
        "the plant's, so no feedback of the controlled coordinate's model removes it; errors "
        "in the dynamic parameters (masses, centres of mass, inertias, rotor inertia, "
        "friction) are rejected by the closed loop.")
    return res


__all__ = ["HARDWARE", "ROBUST_PARAMETERS", "fig4_hardware", "hardware_effects", "model_error"]
