"""The metrics of a compiled closed-loop rollout, once (the plain rollout of
:mod:`passivearm.kernels.rollout` and the one under hardware effects of
:mod:`passivearm.kernels.hw` both call these; the metrics' meaning in
:mod:`passivearm.sim.rollout`).

    band     = max(0.02 max_i |y_d,i(t_end) - y_i(0)|, 1e-9)   unless given (default_band)
    per sample k with error e_k = max_i |y_d,i - y_i| and measure mu_k   (track_sample):
        max_error = max e_k,  last_bad = last k with e_k > band,
        measure0 = |mu_0|,  min_measure = min |mu_k|
    settling_time = (last_bad + 1) dt, NaN if the run failed or ended outside the band
                                                                          (store_metrics)
"""

from __future__ import annotations

import math

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.law import OK


@njit(cache=True, _nrt=False, inline="always")
def default_band(y_end, y0, r):
    """The default settling band (module doc): y_end (r,) the reference at the end, y0 (r,)
    the controlled coordinates at t = 0 (units of y)."""
    band = 0.0
    for i in range(r):
        d = 0.02 * abs(y_end[i] - y0[i])
        if d > band:
            band = d
    if band < 1e-9:
        band = 1e-9
    return band


@njit(cache=True, _nrt=False, inline="always")
def track_sample(k, mu, err, band, max_err, last_bad, mu0, min_mu):
    """(max_err, last_bad, mu0, min_mu) after sample k with error err and measure mu."""
    if err > max_err:
        max_err = err
    if err > band:
        last_bad = k
    a = abs(mu)
    if k == 0:
        mu0 = a
    if a < min_mu:
        min_mu = a
    return max_err, last_bad, mu0, min_mu


@njit(cache=True, _nrt=False, inline="always")
def store_metrics(metrics, err, status, last_bad, done, dt, peak, min_mu, mu0, max_err,
                  last_mu, band):
    """Write the METRICS row (passivearm.kernels.rollout.METRICS) of a run that ended with
    ``status`` (kernels.law: OK, SINGULAR, ...) after ``done`` samples."""
    metrics[0] = err
    if status != OK or last_bad == done - 1:
        metrics[1] = math.nan
    else:
        metrics[1] = (last_bad + 1) * dt
    metrics[2] = peak
    metrics[3] = min_mu
    metrics[4] = mu0
    metrics[5] = done
    metrics[6] = status
    metrics[7] = max_err
    metrics[8] = last_mu
    metrics[9] = band
