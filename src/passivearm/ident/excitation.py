"""Excitation for identifying an arm with passive joints (docs/method.md section 13).

A passive joint moves only through the coupling and its brake, so the excitation is planned:
the active joints follow band-limited Fourier series (the controlled coordinates of a
:class:`~passivearm.control.coupling.CouplingController` are the active joint angles, a set
that is never dynamically singular: [M_p; J_y] has the determinant +-det M_pp), while the
brakes alternate between released phases (the passive joints swing through the coupling: their
equations, with zero torque, enter the fit) and locked phases (the arm moves as a rigid arm
with fewer joints: the active joints' inertia at fixed passive angles).

    y_d,i(t) = y_0,i + c_i + sum_{l=1..L} (a_il / (l w)) sin(l w t) - (b_il / (l w)) cos(l w t)

with w = 2 pi / period, a_i1 = -sum_{l>1} a_il and b_i1 = -sum_{l>1} l b_il so that the
motion starts from rest (yd_d(0) = ydd_d(0) = 0), c_i so that y_d(0) = y_0, and the series
scaled so that max |y_d - y_0| = amplitude over one period. Coefficients are seeded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from passivearm.errors import ConfigError


@dataclass(frozen=True)
class FourierReference:
    """The Fourier-series reference of the module doc: ``ref(t) -> (y, yd, ydd)`` (r,).

    a, b : (r, L) coefficients, rad/s (after the start-from-rest adjustment); w : rad/s.
    y0 : (r,) start, c : (r,) offset.
    """

    y0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    w: float
    c: np.ndarray

    def __call__(self, t):
        L = self.a.shape[1]
        lw = self.w * np.arange(1, L + 1)
        s, co = np.sin(lw * t), np.cos(lw * t)
        y = self.y0 + self.c + (self.a / lw) @ s - (self.b / lw) @ co
        yd = self.a @ co + self.b @ s
        ydd = -(self.a * lw) @ s + (self.b * lw) @ co
        return y, yd, ydd


def fourier_reference(y0, *, period: float = 10.0, harmonics: int = 5,
                      amplitude=0.6, seed: int = 0) -> FourierReference:
    """A seeded :class:`FourierReference` starting at rest at y0 (module doc)."""
    y0 = np.atleast_1d(np.asarray(y0, float))
    if not (math.isfinite(period) and period > 0):
        raise ConfigError(f"excitation period {period!r} must be a positive time in s")
    if int(harmonics) != harmonics or harmonics < 2:
        raise ConfigError(f"excitation harmonics {harmonics!r} must be an integer >= 2")
    amp = np.broadcast_to(np.asarray(amplitude, float), y0.shape)
    if not np.all(np.isfinite(amp)) or np.any(amp <= 0):
        raise ConfigError(f"excitation amplitude {amplitude!r} must be positive, rad")
    rng = np.random.default_rng(seed)
    r, L = y0.size, int(harmonics)
    a = rng.normal(size=(r, L))
    b = rng.normal(size=(r, L))
    ell = np.arange(1, L + 1)
    a[:, 0] = -a[:, 1:].sum(axis=1)
    b[:, 0] = -(b[:, 1:] * ell[1:]).sum(axis=1)
    w = 2 * math.pi / period
    lw = w * ell
    ts = np.linspace(0.0, period, 2001)
    raw = (a / lw) @ np.sin(np.outer(lw, ts)) - (b / lw) @ np.cos(np.outer(lw, ts))
    raw = raw - raw[:, :1]
    k = amp / np.max(np.abs(raw), axis=1)
    a, b = a * k[:, None], b * k[:, None]
    c = (b / lw).sum(axis=1)
    return FourierReference(y0, a, b, w, c)


@dataclass(frozen=True)
class Excitation:
    """A planned excitation: simulate or run ``controller`` from rest at ``q0`` for
    ``duration`` s with the ``brake_schedule`` (:func:`excitation`)."""

    controller: object
    reference: FourierReference
    brake_schedule: tuple
    duration: float
    q0: np.ndarray


def excitation(arm, *, q0=None, duration: float = 40.0, period: float = 10.0,
               harmonics: int = 5, amplitude=0.6, released: float = 7.0, locked: float = 3.0,
               seed: int = 0, gains=None) -> Excitation:
    """An excitation of ``arm`` (the model the controller uses) (module doc).

    Parameters
    ----------
    q0 : (n,) start at rest, rad (default: all zero but 0.5 rad on the passive joints).
    duration : s.  period, harmonics, amplitude (rad), seed : of the Fourier series.
    released, locked : s, the lengths of the alternating brake phases (released first);
        locked = 0 keeps the brakes released (arms without brakes always do).
    gains : :class:`~passivearm.control.pid.PIDGains` (default critically damped at
        20 rad/s with integral).
    """
    from passivearm.control import CouplingController, PIDGains
    from passivearm.sim import BrakeEvent

    n = arm.n
    if q0 is None:
        q0 = np.zeros(n)
        q0[list(arm.actuation.passive)] = 0.5
    q0 = np.asarray(q0, float)
    if q0.shape != (n,):
        raise ConfigError(f"excitation q0 must have {n} joint angles")
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"excitation duration {duration!r} must be positive, s")
    if released <= 0 or locked < 0:
        raise ConfigError(f"excitation phases released = {released}, locked = {locked}: need "
                          "released > 0 and locked >= 0 (s)")
    active = list(arm.actuation.active)
    ref = fourier_reference(q0[active], period=period, harmonics=harmonics,
                            amplitude=amplitude, seed=seed)
    names = [arm.joint_names[i] for i in active]
    ctrl = CouplingController(arm, names, reference=ref,
                              gains=gains or PIDGains.critically_damped(20.0, len(active)))
    events = []
    brakes = list(arm.actuation.brakes)
    if brakes and locked > 0:
        t = released
        while t < duration:
            for j in brakes:
                events.append(BrakeEvent(t, j, True))
            t += locked
            if t < duration:
                for j in brakes:
                    events.append(BrakeEvent(t, j, False))
            t += released
    return Excitation(ctrl, ref, tuple(events), float(duration), q0)


def run_excitation(plant, exc: Excitation, *, dt_control: float = 1e-3, substeps: int = 1,
                   effects=None, rng=None, progress=None):
    """Simulate the excitation on ``plant`` (the hardware's stand-in): a
    :class:`~passivearm.sim.SimResult` to identify from. ``progress(t)``, if given, is
    called at every control instant with the simulated time t (s), e.g. a progress line."""
    from passivearm.sim import simulate

    until = None
    if progress is not None:
        def until(t, q, qd, memory):
            progress(t)
            return False

    return simulate(plant, exc.controller, q0=exc.q0, duration=exc.duration,
                    dt_control=dt_control, substeps=substeps,
                    brake_schedule=list(exc.brake_schedule), effects=effects, rng=rng,
                    log=[], meta={"excitation": {"period": 2 * math.pi / exc.reference.w}},
                    until=until)


__all__ = ["Excitation", "FourierReference", "excitation", "fourier_reference",
           "run_excitation"]
