"""Velocity from measured positions: what runs on the hardware between the encoders and the
controller (docs/method.md section 12).

Each estimator has the house interface of a controller's memory: ``memory = est.reset(q0)``,
then once per control period ``qd_hat, memory = est.step(memory, q_meas, tau, locked)`` with
the measured positions q_meas (n,) rad, the motor torques tau (r,) N m commanded for the last
period and the brake states (n,) bool. The memory is a NamedTuple; ``step`` is pure.

:class:`FiniteDifference`::

    v_raw,k = (q_k - q_{k-1}) / dt,    v_k = a v_{k-1} + (1 - a) v_raw,k,   a = exp(-2 pi f_c dt)

(a = 0 without a cutoff: the plain backward difference). The low-pass trades lag for noise:
its group delay at low frequency is a dt / (1 - a).

:class:`ModelKalman`, a model-based observer: per joint the state (q_i, v_i) is predicted
with the arm model's acceleration under the commanded torque, and corrected by the measured
position with the steady-state Kalman gain of

    x_{k+1} = F x_k + B (a_model + w),   F = [[1, dt], [0, 1]],  B = [dt^2 / 2, dt],
    w ~ N(0, sigma_a^2),   z_k = q_k + v,   v ~ N(0, sigma_q^2)

with sigma_q^2 = noise^2 + resolution^2 / 12 (quantisation as uniform noise) and sigma_a the
acceleration the model gets wrong. The gain comes from the discrete algebraic Riccati
equation (:func:`scipy.linalg.solve_discrete_are`).

Both steps are the kernels :func:`passivearm.kernels.effects.difference_step` and
:func:`passivearm.kernels.effects.kalman_step`, the formulas the compiled rollout runs.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg import solve_discrete_are

from passivearm._checks import bool_mask, real_array
from passivearm.errors import ConfigError
from passivearm.kernels.dynamics import constrained_qdd
from passivearm.kernels.effects import difference_step, kalman_step


class FDMemory(NamedTuple):
    """q_prev (n,) rad: the last measured position; v (n,) rad/s: the last estimate."""

    q_prev: np.ndarray
    v: np.ndarray


class FiniteDifference:
    """Backward difference of the measured positions and a first-order low-pass (module doc).

    Parameters
    ----------
    dt : the control period, s.  cutoff : low-pass corner frequency f_c, Hz (None: none).
    """

    def __init__(self, dt: float, cutoff: float | None = None):
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"FiniteDifference dt = {dt!r}: a positive period in s")
        if cutoff is not None and not (math.isfinite(cutoff) and cutoff > 0):
            raise ConfigError(f"FiniteDifference cutoff = {cutoff!r}: a positive frequency in Hz")
        self.dt = float(dt)
        self.cutoff = cutoff
        self.a = 0.0 if cutoff is None else math.exp(-2 * math.pi * cutoff * dt)

    def reset(self, q0) -> FDMemory:
        q0 = np.array(q0, float)
        return FDMemory(q0, np.zeros_like(q0))

    def step(self, memory: FDMemory, q, tau=None, locked=None):
        """(qd_hat (n,) rad/s, new memory) from the measured positions q (n,)."""
        q_prev, v = np.array(memory.q_prev, float), np.array(memory.v, float)
        q = np.ascontiguousarray(real_array("q", q, q_prev.shape, finite=False))
        difference_step(self.a, self.dt, q_prev, v, q)
        return v.copy(), FDMemory(q_prev, v)

    def __repr__(self):
        return f"FiniteDifference(dt={self.dt:g}, cutoff={self.cutoff!r})"


class KFMemory(NamedTuple):
    """q, v (n,): the filter's estimate of the position (rad) and velocity (rad/s)."""

    q: np.ndarray
    v: np.ndarray


def kalman_gain(dt: float, position_std: float, acceleration_std: float) -> np.ndarray:
    """Steady-state gain K (2,) of one joint's filter (module doc)."""
    F = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt * dt], [dt]])
    Q = acceleration_std ** 2 * (B @ B.T)
    H = np.array([[1.0, 0.0]])
    R = np.array([[max(position_std, 1e-12) ** 2]])
    P = solve_discrete_are(F.T, H.T, Q + 1e-30 * np.eye(2), R)
    return (P @ H.T / (H @ P @ H.T + R)).reshape(2)


class ModelKalman:
    """A model-based observer of the joint velocities (module doc).

    Parameters
    ----------
    arm : the model (the controller's arm).  dt : control period, s.
    position_std : (n,) or scalar std of the position measurement, rad (include the
        quantisation, resolution / sqrt(12)).
    acceleration_std : how far the true acceleration may differ from the model's, rad/s^2.
    """

    def __init__(self, arm, dt: float, *, position_std=1e-4, acceleration_std: float = 50.0):
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"ModelKalman dt = {dt!r}: a positive period in s")
        std = np.broadcast_to(np.asarray(position_std, float), (arm.n,))
        if not (np.all(np.isfinite(std)) and np.all(std >= 0)):
            raise ConfigError(f"ModelKalman position_std = {std.tolist()}: must be >= 0")
        if not (math.isfinite(acceleration_std) and acceleration_std > 0):
            raise ConfigError(f"ModelKalman acceleration_std = {acceleration_std!r}: must be > 0")
        self.arm = arm
        self.dt = float(dt)
        self.K = np.array([kalman_gain(dt, float(s), acceleration_std) for s in std])
        self._active = np.array(arm.actuation.active, dtype=np.int64)

    def reset(self, q0) -> KFMemory:
        q0 = np.array(q0, float)
        return KFMemory(q0, np.zeros_like(q0))

    def step(self, memory: KFMemory, q, tau, locked=None):
        """(qd_hat (n,), new memory): predict with the model under ``tau`` (r,), correct with
        the measured positions q (n,)."""
        dt = self.dt
        n = self.arm.n
        tau_full = np.zeros(n)
        tau_full[self._active] = np.asarray(tau, float)
        lk = bool_mask("locked", locked, n)
        M, b = self.arm.mass_and_bias(memory.q, memory.v)
        acc = np.empty(n)
        constrained_qdd(M, b, tau_full, lk, acc, np.empty((n, n)))
        qn, vn = np.array(memory.q, float), np.array(memory.v, float)
        K = np.asarray(self.K, float)
        kalman_step(np.ascontiguousarray(K[:, 0]), np.ascontiguousarray(K[:, 1]), dt, qn, vn,
                    acc, np.ascontiguousarray(real_array("q", q, (n,), finite=False)), lk)
        return vn.copy(), KFMemory(qn, vn)

    def __repr__(self):
        return f"ModelKalman(dt={self.dt:g}, gain={self.K.tolist()})"


__all__ = ["FDMemory", "FiniteDifference", "KFMemory", "ModelKalman", "kalman_gain"]
