"""The v2 robustness board: six tests, each a success rate, and their mean.

    S_rob = (c_model + c_vel_noise + c_tau_noise + c_tau_response + c_delay + c_pert) / 6

Success of one run: the final true state, angles wrapped (q1 mod 2 pi, q2 to [-pi, pi)), in
the box |q1 - pi| < 0.35, |q2| < 0.35, |qd1| < 1, |qd2| < 1. Tests (21 values each):

- model: 10 parameters x 21 values, one run each (Ir 0..1e-4; m1 r1, I1, m2 r2, m2, I2 over
  0.75..1.25 of nominal; b1, b2 -0.1..0.1; cf1, cf2 -0.2..0.2); rate of successes.
- velocity noise sigma 0..0.5 rad/s, torque noise sigma 0..1.1 N m: ``repetitions`` runs per
  level (10 on the board); a level passes with more than half successes; rate of levels.
- torque response k 0.1..2.0 and delay 0..0.04 s: one run each; rate of successes.
- perturbations: ``n_perturbations`` (50) profiles from :func:`random_perturbation`.

Randomness comes from the numpy Generator passed in (the board's own runs are unseeded).
``values`` thins every grid to that many values (evenly spread, ends kept) for a reduced
sweep; ``None`` runs the board's full 722 runs.

With ``workers`` > 1 the runs go to a Dask LocalCluster of that many worker processes, one
thread each (the ``robust`` extra): the controller is scattered to every worker once, each
run is one task on one numba thread, and the results come back in the runs' order. Every
run's noise comes from its own seed (drawn up front), so the results equal the serial ones
for the same seed, on any number of workers. Every wait has a timeout; the cluster is closed
in a ``finally`` block.
"""

from __future__ import annotations

import math
import time

import numpy as np

from passivearm._optional import close_cluster, local_cluster
from passivearm.errors import ConfigError
from passivearm.realaigym.plant import DT, T_FINAL, Parameters
from passivearm.realaigym.sim import Effects, simulate

TESTS = ("model", "velocity_noise", "torque_noise", "torque_response", "delay",
         "perturbation")
N_VAR = 21
MODEL_PARAMETERS = ("Ir", "m1r1", "I1", "b1", "cf1", "m2r2", "m2", "I2", "b2", "cf2")


def final_state_success(x) -> bool:
    """The board's epsilon box on the final state x (4,) (module doc)."""
    q1 = x[0] % (2 * math.pi)
    q2 = (x[1] + math.pi) % (2 * math.pi) - math.pi
    return bool(abs(q1 - math.pi) < 0.35 and abs(q2) < 0.35 and abs(x[2]) < 1.0
                and abs(x[3]) < 1.0)


def model_grid(p: Parameters, name: str) -> list[Parameters]:
    """The 21 plants of one model parameter (module doc)."""
    rel = np.linspace(0.75, 1.25, N_VAR)
    if name == "Ir":
        return [p.with_(Ir=float(v)) for v in np.linspace(0.0, 1e-4, N_VAR)]
    if name in ("b1", "b2"):
        return [p.with_(**{name: float(v)}) for v in np.linspace(-0.1, 0.1, N_VAR)]
    if name in ("cf1", "cf2"):
        return [p.with_(**{name: float(v)}) for v in np.linspace(-0.2, 0.2, N_VAR)]
    if name == "m1r1":
        return [p.with_(r1=float(v * p.m1 * p.r1 / p.m1)) for v in rel]
    if name == "m2r2":
        return [p.with_(r2=float(v * p.m2 * p.r2 / p.m2)) for v in rel]
    return [p.with_(**{name: float(v * getattr(p, name))}) for v in rel]


def random_perturbation(rng: np.random.Generator) -> np.ndarray:
    """One profile (2, 5000) N m: 6 Gaussian pulses, centres mu_1 = 1 + 0.5 U,
    mu_k = mu_(k-1) + 1 + 0.5 U (shuffled; 3 per joint), widths 0.05 + 0.05 U s, amplitudes
    A = U(-4.5, 4.5) + 0.5 sign(A); p_j(t) = sum A exp(-(t - mu)^2 / (2 sigma^2)) on
    t = arange(0, 10, 0.002)."""
    n = 6
    w = (T_FINAL - (n + 1) * 1.0) / n
    mu = np.empty(n)
    prev = 0.0
    for k in range(n):
        prev = prev + 1.0 + w * rng.random()
        mu[k] = prev
    rng.shuffle(mu)
    sigma = 0.05 + 0.05 * rng.random(n)
    amp = rng.uniform(-4.5, 4.5, n)
    amp = amp + 0.5 * np.sign(amp)
    t = np.arange(0.0, T_FINAL, DT)
    prof = np.zeros((2, t.size))
    for k in range(n):
        prof[k // 3] += amp[k] * np.exp(-(t - mu[k]) ** 2 / (2 * sigma[k] ** 2))
    return prof


def _thin(values, k):
    values = list(values)
    if k is None or k >= len(values):
        return values
    idx = np.unique(np.round(np.linspace(0, len(values) - 1, k)).astype(int))
    return [values[i] for i in idx]


def robustness_runs(params: Parameters, rng: np.random.Generator, *, values=None,
                    repetitions: int = 10, n_perturbations: int = 50) -> list[tuple]:
    """Every run of the board as (test, level, params, Effects, seed) (module doc); seeds are
    drawn from ``rng``, so a sweep is reproducible from one seed on any number of workers."""
    runs: list[tuple] = []
    seed = lambda: int(rng.integers(2 ** 63))  # noqa: E731
    for name in MODEL_PARAMETERS:
        for j, pp in enumerate(_thin(model_grid(params, name), values)):
            runs.append(("model", f"{name}:{j}", pp, Effects(), 0))
    for s in _thin(np.linspace(0.0, 0.5, N_VAR), values):
        for _ in range(repetitions):
            runs.append(("velocity_noise", float(s), params,
                         Effects(sigma_meas=(0.0, 0.0, float(s), float(s))), seed()))
    for s in _thin(np.linspace(0.0, 1.1, N_VAR), values):
        for _ in range(repetitions):
            runs.append(("torque_noise", float(s), params, Effects(sigma_u=float(s)), seed()))
    for k in _thin(np.linspace(0.1, 2.0, N_VAR), values):
        runs.append(("torque_response", float(k), params, Effects(responsiveness=float(k)), 0))
    for d in _thin(np.linspace(0.0, 0.04, N_VAR), values):
        runs.append(("delay", float(d), params, Effects(delay=float(d)), 0))
    for j in range(n_perturbations):
        runs.append(("perturbation", j, params,
                     Effects(perturbation=random_perturbation(rng)), 0))
    return runs


def _one(controller, run):
    test, level, p, eff, seed = run
    traj = simulate(controller, p, eff, np.random.default_rng(seed))
    return test, level, final_state_success(traj.x_final)


def _one_on_one_thread(controller, run):
    """:func:`_one` with numba's thread count 1 in the task's thread (a Dask worker is one
    process per core)."""
    import numba

    numba.set_num_threads(1)
    return _one(controller, run)


def _run_dask(controller, runs, workers: int, timeout: float) -> list:
    client, cluster = local_cluster(workers, "passivearm benchmark --workers (Dask)")
    try:
        ctrl = client.scatter(controller, broadcast=True)
        futures = [client.submit(_one_on_one_thread, ctrl, r, pure=False, retries=1)
                   for r in runs]
        end = time.monotonic() + timeout
        out = []
        for k, f in enumerate(futures):
            try:
                out.append(f.result(timeout=max(1.0, end - time.monotonic())))
            except TimeoutError:
                raise ConfigError(f"{len(runs) - k} of {len(runs)} robustness runs did "
                                  f"not finish within {timeout:g} s; rerun with fewer "
                                  "--values or more --workers") from None
        return out
    finally:
        close_cluster(client, cluster)


def scores(results) -> dict:
    """Per test its score (module doc's pass rules) and ``overall``, from (test, level,
    success) triples."""
    out = {}
    for test in TESTS:
        rows = [(lv, ok) for t, lv, ok in results if t == test]
        if not rows:
            continue
        if test in ("velocity_noise", "torque_noise"):
            levels: dict[float, list[bool]] = {}
            for lv, ok in rows:
                levels.setdefault(lv, []).append(ok)
            out[test] = sum(sum(v) > len(v) / 2 for v in levels.values()) / len(levels)
        else:
            out[test] = sum(ok for _, ok in rows) / len(rows)
    if len(out) == len(TESTS):
        out["overall"] = sum(out[t] for t in TESTS) / len(TESTS)
    return out


def run_robustness(controller, params: Parameters, rng: np.random.Generator, *,
                   values=None, repetitions: int = 10, n_perturbations: int = 50,
                   workers: int = 1, timeout: float = 24 * 3600.0) -> tuple[dict, list]:
    """Run the board (module doc), in this process (``workers`` 1) or on a Dask cluster of
    ``workers`` processes (``timeout`` s for the whole sweep): (scores, [(test, level,
    success)] in the runs' order)."""
    runs = robustness_runs(params, rng, values=values, repetitions=repetitions,
                           n_perturbations=n_perturbations)
    if workers > 1:
        results = _run_dask(controller, runs, workers, timeout)
    else:
        results = [_one(controller, r) for r in runs]
    return scores(results), results
