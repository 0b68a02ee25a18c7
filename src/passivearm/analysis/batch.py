"""Batched evaluation: the singularity measure, the law and closed-loop rollouts over arrays.

The same compiled kernels as the single-state API (:mod:`passivearm.kernels.law`, which
composes ``planar_mass_bias``, ``planar_coords_sc`` and ``coupling_law_kernel``) are run over
N states, split into chunks over the cores with numba ``prange``
(:mod:`passivearm.kernels.batch`, :mod:`passivearm.kernels.rollout`). For a planar arm:

    measure_batch(arm, ["y"], Q)        mu_k = det of the row-normalised [M_p; J_y](q_k)
    law_batch(arm, ["y"], Q, Qd, Ydd)   tau_k, qdd_k, mu_k of the stacked law (eq 8)
    rollout_batch(arm, ["y"], q0=..., target=...)   closed-loop rollouts and their metrics

Any other :class:`~passivearm.model.Arm` (URDF, MJCF) runs the same functions through its
``mass_and_bias`` and coordinates, one state at a time (correct, not fast).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np

from passivearm.control.fast import (
    PlanarPlan,
    _coords,
    controller_record,
    integral_bounds,
    pack_reference,
    planar_plan,
)
from passivearm.control.law import (
    SingularityPolicy,
    coupling_law_kernel,
    measure_scales,
    singularity_measure,
)
from passivearm.control.pid import PIDGains
from passivearm.control.reference import Step
from passivearm.errors import ConfigError, InputError, NonFiniteError
from passivearm.kernels.batch import (
    _grid_rows,
    _law_range,
    _measure_range,
    law_points_kernel,
    measure_grid_kernel,
    measure_points_kernel,
)
from passivearm.kernels.hw import hw_batch_kernel, plant_scratch
from passivearm.kernels.law import OK
from passivearm.kernels.reference import REF_EXTERNAL
from passivearm.kernels.rollout import (
    N_METRICS,
    _rollout_range,
    rollout_batch_kernel,
    state_size,
)
from passivearm.kernels.scratch import (
    TRACE,
    TRACE_PLANAR,
    block_views,
    block_widths,
    rollout_rows,
    ws_rows,
)
from passivearm.kernels.straight import (
    fast_batch_kernel_for,
    fast_grid_kernels_for,
    fast_range_kernel_for,
    plain_dynamics,
    use_generated,
)
from passivearm.safetext import csv_row
from passivearm.sim.dynamics import brake_impact
from passivearm.sim.hw_rollout import batch_effects
from passivearm.sim.plant import EffectPlant
from passivearm.sim.result import atomic_write, coordinate_unit, read_npz
from passivearm.sim.timing import control_timing, record_plan, whole_steps

#: control periods per call of the batch kernel (rollout_batch runs groups of rollouts so
#: that Ctrl-C acts between calls)
CHUNK_WORK = 5_000_000


def _n_chunks(N: int) -> int:
    return max(1, min(N, 8 * numba.get_num_threads()))


def _scales(arm, controlled) -> np.ndarray:
    """The measure's row scales of ``controlled`` on ``arm`` (measure_scales)."""
    return measure_scales(_coords(arm, controlled))


def _locked_mask(arm, locked) -> np.ndarray:
    if locked is None:
        return np.zeros(arm.n, np.bool_)
    arr = np.asarray(locked)
    if arr.dtype == np.bool_ and arr.shape == (arm.n,):
        return arr.copy()
    mask = np.zeros(arm.n, np.bool_)
    for j in locked:
        mask[arm.joint_index(j)] = True
    return mask


def _states(arm, name, X, N=None) -> np.ndarray:
    X = np.ascontiguousarray(np.asarray(X, dtype=float))
    if X.ndim == 1 and X.shape[0] == arm.n:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != arm.n or (N is not None and X.shape[0] != N):
        want = f"({N if N is not None else 'N'}, {arm.n})"
        raise NonFiniteError(f"{name} must have shape {want}, got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise NonFiniteError(f"{name} has non-finite entries; give finite joint states")
    return X




def _chunk_ws(plan: PlanarPlan, N: int, parallel: bool) -> np.ndarray:
    nch = _n_chunks(N) if parallel else 1
    return np.zeros((nch, ws_rows(plan.n, plan.r), plan.n))


def measure_batch(arm, controlled, q, qd=None, *, locked=None, parallel: bool = True
                  ) -> np.ndarray:
    """mu_k = det of the row-normalised [M_p; J_y](q_k) for every state (dimensionless).

    Parameters
    ----------
    arm : the arm.  controlled : r coordinate names (or a CoordinateSet).
    q : (N, n) joint positions, rad.  qd : (N, n) or None; accepted for symmetry with
        :func:`law_batch` and checked, but the measure depends on q only.
    locked : joints held by locked brakes (their rows become unit constraint rows).
    parallel : use every core (numba threads); False runs one thread.

    Returns
    -------
    mu : (N,) in [-1, 1]; equal to :func:`passivearm.control.law.singularity_measure` of
    each state (to rounding).
    """
    Q = _states(arm, "q", q)
    if qd is not None:
        _states(arm, "qd", qd, Q.shape[0])
    lk = _locked_mask(arm, locked)
    plan = planar_plan(arm, controlled)
    out = np.empty(Q.shape[0])
    if plan is None:
        coords = _coords(arm, controlled)
        passive = arm.actuation.passive
        for k in range(Q.shape[0]):
            out[k] = singularity_measure(arm.mass_matrix(Q[k]), coords.jacobian(Q[k]),
                                         passive=passive, locked=lk,
                                         row_scale=_scales(arm, controlled))
        return out
    if Q.shape[0] == 0:
        return out
    wss = _chunk_ws(plan, Q.shape[0], parallel)
    args = (plan.P, plan.g, plan.kinds, plan.idx, plan.passive, lk, _scales(arm, controlled), Q,
            out)
    if parallel:
        measure_points_kernel(*args, wss)
    else:
        _measure_range(*args, 0, Q.shape[0], wss[0])
    return out


def measure_grid_planar(arm, controlled, q1, q2, *, q_rest=None, locked=None,
                        parallel: bool = True, generated: bool | None = None) -> np.ndarray:
    """mu over the joint grid: out[j, i] = mu(q1[i], q2[j], *q_rest), shape (len(q2), len(q1)).

    The planar compiled path; see :func:`passivearm.analysis.singularity.measure_grid`.
    ``generated``: the generated grid kernel (:func:`passivearm.kernels.straight.
    fast_grid_kernels_for`) where it covers the arm (default), False for the readable one.
    """
    q1 = np.ascontiguousarray(np.asarray(q1, float).reshape(-1))
    q2 = np.ascontiguousarray(np.asarray(q2, float).reshape(-1))
    rest = np.zeros(max(arm.n - 2, 0)) if q_rest is None else np.ascontiguousarray(
        np.asarray(q_rest, float).reshape(-1))
    if rest.shape != (arm.n - 2,):
        raise ConfigError(f"q_rest must give the other {arm.n - 2} joint angles, got "
                          f"{rest.size}")
    if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(q2)) and np.all(np.isfinite(rest))):
        raise NonFiniteError("grid angles must be finite")
    lk = _locked_mask(arm, locked)
    out = np.empty((q2.size, q1.size))
    if out.size == 0:
        return out
    plan = planar_plan(arm, controlled)
    if plan is None:
        Q = np.empty((q2.size, q1.size, arm.n))
        Q[..., 0] = q1[None, :]
        Q[..., 1] = q2[:, None]
        Q[..., 2:] = rest
        return measure_batch(arm, controlled, Q.reshape(-1, arm.n), locked=lk,
                             parallel=parallel).reshape(out.shape)
    nch = max(1, min(q2.size, 8 * numba.get_num_threads())) if parallel else 1
    if use_generated(plan.n, plan.kinds, generated):
        rows, par = fast_grid_kernels_for(plan.n, plan.r)
        args = (plan.P, plan.kinds, plan.idx, plan.passive, lk, _scales(arm, controlled), q1,
                np.sin(q1), np.cos(q1), q2, rest, out)
        if parallel:
            par(*args, nch)
        else:
            rows(*args, 0, q2.size)
        return out
    wss = np.zeros((nch, ws_rows(plan.n, plan.r), plan.n))
    qs = np.zeros((nch, plan.n))
    wargs = (plan.P, plan.g, plan.kinds, plan.idx, plan.passive, lk, _scales(arm, controlled),
             q1, np.sin(q1), np.cos(q1), q2, rest, out)
    if parallel:
        measure_grid_kernel(*wargs, wss, qs)
    else:
        _grid_rows(*wargs, 0, q2.size, wss[0], qs[0])
    return out




class LawBatch(NamedTuple):
    """tau (N, r) N m; qdd (N, n) rad/s^2; measure (N,); singular (N,) bool (only under the
    ``"raise"`` policy: there tau and qdd are 0 instead of an exception)."""

    tau: np.ndarray
    qdd: np.ndarray
    measure: np.ndarray
    singular: np.ndarray


def law_batch(arm, controlled, q, qd, ydd, *, locked=None,
              policy: SingularityPolicy | None = None, parallel: bool = True) -> LawBatch:
    """The stacked coupling law (docs/method.md eq 8) for N states at once.

        [M_p; J_y] qdd = [-b_p; ydd - Jdot_y qd],   tau = M_a qdd + b_a

    Parameters
    ----------
    arm, controlled : as :class:`~passivearm.control.coupling.CouplingController`.
    q, qd : (N, n) states, rad and rad/s.  ydd : (N, r) (or (r,), broadcast) commanded
        accelerations of the controlled coordinates.
    locked : joints held by locked brakes.  policy : :class:`SingularityPolicy`.

    Returns
    -------
    :class:`LawBatch`; row k equals :func:`passivearm.control.law.coupling_law` of state k
    (states that would raise are flagged in ``singular``).
    """
    Q = _states(arm, "q", q)
    N = Q.shape[0]
    Qd = _states(arm, "qd", qd, N)
    r = arm.actuation.r
    # a writable copy whatever ydd is: np.ascontiguousarray would return an (N, r) ydd's
    # read-only broadcast view as it is, another numba type and another compilation
    Y = np.array(np.broadcast_to(np.asarray(ydd, float).reshape(
        (-1, r) if np.ndim(ydd) > 1 else (r,)), (N, r)))
    if not np.all(np.isfinite(Y)):
        raise NonFiniteError("ydd has non-finite entries")
    policy = policy or SingularityPolicy()
    lk = _locked_mask(arm, locked)
    tmax = arm.actuation.torque_limit_array
    plan = planar_plan(arm, controlled)
    tau, qdd = np.zeros((N, r)), np.zeros((N, arm.n))
    mu, status = np.empty(N), np.zeros(N, np.int64)
    if plan is None:
        coords = _coords(arm, controlled)
        js = _scales(arm, controlled)
        act = np.array(arm.actuation.active, np.int64)
        pas = np.array(arm.actuation.passive, np.int64)
        n = arm.n
        A, A2, rhs = np.empty((n, n)), np.empty((n, n)), np.empty(n)
        for k in range(N):
            M, b = arm.mass_and_bias(Q[k], Qd[k])
            _, Jy, ay = coords.evaluate(Q[k], Qd[k])
            mu[k], status[k] = coupling_law_kernel(
                M, b, Jy, ay, Y[k], act, pas, lk, js, policy.code, policy.threshold,
                policy.damping, tmax, tau[k], qdd[k], A, A2, rhs)
        return LawBatch(tau, qdd, mu, status != OK)
    if N:
        wss = _chunk_ws(plan, N, parallel)
        args = (plan.P, plan.g, plan.kinds, plan.idx, plan.active, plan.passive, lk,
                _scales(arm, controlled),
                policy.code, policy.threshold, policy.damping, tmax, Q, Qd, Y, tau, qdd, mu,
                status)
        if parallel:
            law_points_kernel(*args, wss)
        else:
            _law_range(*args, 0, N, wss[0])
    return LawBatch(tau, qdd, mu, status != OK)


@dataclass
class RolloutBatch:
    """Results of :func:`rollout_batch`, one entry per rollout (N of them).

    Metrics (see :mod:`passivearm.sim.rollout`): final_error (N,) (units of y),
    settling_time (N,) s (NaN: not settled), peak_torque (N,) N m, min_measure (N,) min |mu|,
    measure0 (N,) |mu(0)|, measure_drop (N,) = measure0 - min_measure, status (N,) (0 ok,
    1 dynamic singularity, 2 diverged), success (N,) bool (status 0, settled, final error
    <= tol), steps (N,), max_error (N,), band (N,).
    With keep="trajectories" also t (T,) s and q, qd (N, T, n), tau, y, ref (N, T, r),
    measure (N, T), tip (N, T, 2); rows past a failure are NaN.
    """

    final_error: np.ndarray
    settling_time: np.ndarray
    peak_torque: np.ndarray
    min_measure: np.ndarray
    measure0: np.ndarray
    measure_drop: np.ndarray
    status: np.ndarray
    success: np.ndarray
    steps: np.ndarray
    max_error: np.ndarray
    band: np.ndarray
    trajectories: dict | None = None
    #: the controlled coordinates' names (their units label the errors in :meth:`to_csv`)
    controlled: tuple[str, ...] = ()

    def __len__(self):
        return self.final_error.shape[0]

    # -- the save vocabulary (docs/design.md, "Saving") -----------------------------------
    def to_npz(self, path) -> Path:
        """Write every metric array and the trajectories (if kept) to an NPZ (atomically);
        returns the path. :meth:`from_npz` reads it back bit for bit."""
        arrays = dict(self.as_dict())
        for k, v in (self.trajectories or {}).items():
            arrays[f"traj__{k}"] = v
        arrays["controlled"] = np.array(self.controlled, dtype=str)
        atomic_write(path, lambda f: np.savez(f, **arrays), mode="wb")
        return Path(path)

    @classmethod
    def from_npz(cls, path) -> RolloutBatch:
        """Read a batch written by :meth:`to_npz`; ConfigError (one line) otherwise."""
        d = read_npz(path, "RolloutBatch.to_npz", "rollout batch")
        try:
            traj = {k[len("traj__"):]: v for k, v in d.items() if k.startswith("traj__")}
            metrics = [f.name for f in fields(cls) if f.name not in ("trajectories",
                                                                      "controlled")]
            return cls(**{k: d[k] for k in metrics}, trajectories=traj or None,
                       controlled=tuple(d["controlled"].tolist()))
        except KeyError as e:
            raise ConfigError(f"{path} is not a passivearm rollout batch (no {e.args[0]!r}); "
                              "write it with RolloutBatch.to_npz") from None

    def to_csv(self, path) -> Path:
        """Write the metrics, one row per rollout, with units in the header (the errors in
        the controlled coordinates' unit: m or rad); returns the path."""
        units = {coordinate_unit(c) for c in self.controlled}
        ey = units.pop() if len(units) == 1 else "units of y"
        unit = {"final_error": ey, "max_error": ey, "band": ey, "settling_time": "s",
                "peak_torque": "N m", "status": "0 ok 1 singular 2 diverged",
                "success": "bool"}
        cols = self.as_dict()
        head = ["rollout"] + [f"{k} [{unit.get(k, '1')}]" for k in cols]
        table = np.column_stack([np.arange(len(self))] + [np.asarray(v, float)
                                                          for v in cols.values()])

        def write(f):
            f.write(csv_row([f"# controlled: {', '.join(self.controlled)}"]) + csv_row(head))
            np.savetxt(f, table, delimiter=",", fmt="%.17g")

        atomic_write(path, write)
        return Path(path)

    def as_dict(self) -> dict:
        """The metrics as a dict of arrays (for JSON, CSV or pandas)."""
        return {k: getattr(self, k) for k in (
            "final_error", "settling_time", "peak_torque", "min_measure", "measure0",
            "measure_drop", "status", "success", "steps", "max_error", "band")}


def _seeds(seeds, M: int):
    """seeds as M Python ints (None stays None); InputError naming the shape otherwise."""
    if seeds is None:
        return None
    a = np.asarray(seeds)
    if a.ndim != 1 or a.shape[0] != M or a.dtype.kind not in "iu":
        raise InputError(f"seeds must be {M} integers (one per rollout), got "
                         f"{a.dtype} array of shape {a.shape}")
    return [int(v) for v in a]


def _records(arm, controlled, policy, feedforward, kind, RR, KP, KV, KI, ZL, packs=None):
    """(FS (M, len F), I): the parameter records of the batch's M rollouts, one per row, on
    one layout I: the record of the batch's controller (control.fast.controller_record)
    with each rollout's gains, anti-windup bound, reference and (``packs``: the effect
    tables of sim.hw_rollout.pack_effects) plant and effects."""
    from passivearm.control.coupling import CouplingController

    ctrl = CouplingController(arm, controlled, reference=None, policy=policy,
                              feedforward=feedforward)
    rec = controller_record(ctrl, reference=(kind, RR[0]),
                            effects=None if packs is None else packs[0],
                            what="rollout_batch")
    M = RR.shape[0]
    FS = np.tile(rec.F, (M, 1))
    lay = rec.lay
    per = [("kp", KP), ("kv", KV), ("ki", KI), ("zlim", ZL), ("R", RR)]
    if packs is not None:
        per += [(name, np.array([p[name] for p in packs]).reshape(M, -1))
                for name in ("PP", "EJ", "EA")]
    for name, V in per:
        FS[:, lay.fslice(name)] = V
    return FS, rec.I


def _effects_batch(arm, controlled, lk, policy, KP, KV, KI, ZL, feedforward, kind, RR, Q0,
                   QD0, dt_control, substeps, N, BAND, plant, effects, seeds, parallel, MET):
    """rollout_batch on per-rollout plants, effects and seeds (hw_batch_kernel), in groups of
    rollouts (Ctrl-C acts between them) after the run-size check of the pre-drawn noise."""
    M = Q0.shape[0]
    n, r = arm.n, arm.actuation.r
    # every rollout's noise is drawn before the run (zq, zqd, ztau, ujit per period)
    record_plan(M * (N - 1), 1, 0, None, bytes_per_step=8 * (2 * n + r + 1))
    be = batch_effects(arm, plant, effects, _seeds(seeds, M), M, N, float(dt_control))
    FS, I = _records(arm, controlled, policy, feedforward, kind, RR, KP, KV, KI, ZL,
                     be["packs"])
    Q0 = Q0.copy()
    QD0 = QD0.copy()
    if lk.any():  # the engagement impact on each plant (with its reflected inertia)
        for k in range(M):
            ep = EffectPlant(be["plants"][k], be["effects"][k])
            ep.reset_state(Q0[k], QD0[k], lk)
            QD0[k] = ep.qd
    nch = _n_chunks(M) if parallel else 1
    WS = np.zeros((nch, ws_rows(n, r), n))
    SS = np.zeros((nch,) + plant_scratch(n, r).shape)
    group = max(nch, int(CHUNK_WORK // max(1, N * int(substeps))))
    for g0 in range(0, M, group):
        sl = slice(g0, min(M, g0 + group))
        hw_batch_kernel(FS[sl], I, lk, Q0[sl], QD0[sl], be["X"], be["ZS"][sl],
                        float(dt_control), int(substeps), N, BAND[sl], WS, SS, MET[sl])


def _per_rollout(name, value, N, r):
    """value as (N, r): from (r,), (N, r), a scalar, or (N,) when r = 1."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 1 and r == 1 and a.shape[0] == N:
        a = a[:, None]
    try:  # a writable copy (as BAND below)
        return np.array(np.broadcast_to(a, (N, r)))
    except ValueError:
        raise ConfigError(f"{name} has shape {a.shape}; give ({r},) or ({N}, {r})") from None


def rollout_batch(arm, controlled, q0, *, qd0=None, target=None, reference=None, gains=None,
                  omega=None, duration: float = 3.0, dt_control: float = 1e-3,
                  substeps: int = 1, policy: SingularityPolicy | None = None, locked=None,
                  feedforward: bool = True, keep: str = "metrics", tol: float = 1e-4,
                  band=None, parallel: bool = True, plant=None, effects=None,
                  seeds=None, generated: bool | None = None) -> RolloutBatch:
    """N closed-loop rollouts of the coupling controller (eq 9 + eq 8) at compiled speed.

    Each rollout k is what ``simulate(arm, CouplingController(arm, controlled,
    reference=Step(target[k]), gains=...), q0=q0[k], qd0=qd0[k], duration=...)`` computes
    (1 kHz sample and hold, RK4, torque limits, anti-windup), run by
    :func:`passivearm.sim.rollout.planar_rollout_kernel` on every core.

    Parameters
    ----------
    arm : a PlanarArm (n >= 2).  controlled : r coordinate names.
    q0 : (N, n) initial joint angles, rad.  qd0 : (N, n) rad/s (default rest).
    target : (N, r) or (r,) step targets (units of y); or ``reference``: one Step, Ramp or
        ConstantVelocity shared by all rollouts.
    gains : one :class:`~passivearm.control.pid.PIDGains` for all, or a sequence of N of
        them (one per rollout); or ``omega``: (N,) or scalar natural frequencies (rad/s) of
        critically damped gains with integral (default 10 rad/s).
    duration : s (any positive time; each rollout runs the whole control periods up to it,
        as :func:`~passivearm.sim.rollout.rollout`).  dt_control : s.  substeps : RK4 steps
        per period.
    policy : :class:`SingularityPolicy` (default raise below 1e-3: the run stops, status 1).
    locked : joints locked throughout.  feedforward : add ydd_d (eq 9).
    keep : ``"metrics"`` (no trajectory is stored) or ``"trajectories"``.
    tol : final error (units of y) below which a settled run counts as a success.
    band : settling band (N,) or scalar; default 2 % of each run's step.
    parallel : split the rollouts over the cores.
    plant : the simulated arm(s): None (``arm``, a perfect model), one PlanarArm, or a
        sequence of N (per-rollout model error, e.g. ``[perturb(arm, spec, rng=...) ...]``);
        the controllers always run on ``arm``.
    effects : one :class:`~passivearm.sim.effects.Effects` or a sequence of N (per-rollout
        effect parameters; delay, jitter, estimator and disturbances shared).
    seeds : (N,) ints: rollout k draws its noise from ``default_rng(seeds[k])`` exactly as
        ``simulate(..., rng=default_rng(seeds[k]))`` does.
    With any of these three the batch runs :func:`passivearm.kernels.hw.hw_batch_kernel`
    (metrics only; :func:`passivearm.sim.hw_rollout.rollout_effects` gives one trajectory).
    generated : the straight-line kernels generated from the symbolic model where they cover
        the arm and coordinates (default; :func:`passivearm.sim.rollout.kernel_for`), False
        for the readable kernels.

    Returns
    -------
    :class:`RolloutBatch`.
    """
    if keep not in ("metrics", "trajectories"):
        raise ConfigError(f"keep must be 'metrics' or 'trajectories', got {keep!r}")
    dt_control, substeps = control_timing(dt_control, substeps)
    steps = whole_steps(duration, dt_control)  # whole periods, as sim.rollout.rollout
    plan = planar_plan(arm, controlled)
    if plan is None:
        raise ConfigError("rollout_batch needs a PlanarArm (n >= 2) and planar coordinates; "
                          "loop over passivearm.sim.simulate for other arms")
    n, r = plan.n, plan.r
    Q0 = _states(arm, "q0", q0)
    M = Q0.shape[0]
    if keep == "trajectories":
        record_plan(steps * max(M, 1), 1, 8 * (3 * n + 4 * r + 3), None,
                    advice="keep='metrics', fewer rollouts or a shorter duration")
    QD0 = np.zeros_like(Q0) if qd0 is None else _states(arm, "qd0", qd0, M)
    lk = _locked_mask(arm, locked)
    if lk.any():
        QD0 = np.array([brake_impact(arm, Q0[k], QD0[k], lk) for k in range(M)])
    if (target is None) == (reference is None):
        raise ConfigError("give either target (step targets) or reference (shared), not both"
                          " or neither")
    if target is not None:
        T = _per_rollout("target", target, M, r)
        if not np.all(np.isfinite(T)):
            raise NonFiniteError("target has non-finite entries")
        packs = [pack_reference(Step(T[k]), r) for k in range(M)]
    else:
        packs = [pack_reference(reference, r)] * M
    kind = packs[0][0] if M else 1
    if kind == REF_EXTERNAL:
        raise ConfigError(f"rollout_batch supports Step, Ramp and ConstantVelocity references, "
                          f"not {type(reference).__name__}")
    RR = np.ascontiguousarray(np.array([p[1] for p in packs]).reshape(M, -1))
    if gains is not None and omega is not None:
        raise ConfigError("give gains or omega, not both")
    if gains is not None and not isinstance(gains, PIDGains):
        gl = [g.for_size(r) for g in gains]
        if len(gl) != M:
            raise ConfigError(f"{len(gl)} gains given for {M} rollouts; give one or {M}")
        KP, KV, KI = (np.ascontiguousarray(np.array([getattr(g, f) for g in gl]))
                      for f in ("kp", "kv", "ki"))
        ZL = np.ascontiguousarray(np.array([integral_bounds(g, r) for g in gl]))
    elif gains is not None:
        gg = gains.for_size(r)
        KP, KV, KI = (np.array(np.broadcast_to(v, (M, r))) for v in (gg.kp, gg.kv, gg.ki))
        ZL = np.array(np.broadcast_to(integral_bounds(gg, r), (M, r)))
    else:
        w = np.broadcast_to(np.asarray(10.0 if omega is None else omega, float), (M,))
        if not (np.all(np.isfinite(w)) and np.all(w > 0)):
            raise ConfigError("omega must be positive finite frequencies in rad/s")
        one = np.ones((1, r))
        KP = np.ascontiguousarray(3 * w[:, None] ** 2 * one)
        KV = np.ascontiguousarray(3 * w[:, None] * one)
        KI = np.ascontiguousarray(w[:, None] ** 3 * one)
        ZL = np.full((M, r), np.inf)
    policy = policy or SingularityPolicy()
    # a writable copy: a read-only (broadcast) array is another numba type, another compilation
    BAND = np.array(np.broadcast_to(
        np.asarray(-1.0 if band is None else band, float), (M,)))
    N = steps + 1
    keep_t = keep == "trajectories"
    widths = block_widths(TRACE, n, r, TRACE_PLANAR)
    # the trace blocks (kernels.scratch.TRACE), one row per rollout; rows past a failure NaN
    TS = (np.full((M, N * sum(w for _, w in widths)), np.nan) if keep_t
          else np.zeros((1, 0)))
    MET = np.zeros((M, N_METRICS))
    if M and (plant is not None or effects is not None or seeds is not None):
        if keep_t:
            raise ConfigError("rollout_batch with plant/effects/seeds keeps metrics only; use "
                              "passivearm.sim.hw_rollout.rollout_effects for a trajectory")
        _effects_batch(arm, controlled, lk, policy, KP, KV, KI, ZL, feedforward, kind, RR, Q0,
                       QD0, dt_control, substeps, N, BAND, plant, effects, seeds, parallel,
                       MET)
    elif M:
        FS, I = _records(arm, controlled, policy, feedforward, kind, RR, KP, KV, KI, ZL)
        nch = _n_chunks(M) if parallel else 1
        SS = np.zeros((nch, state_size(r)))
        WS = np.zeros((nch, rollout_rows(n, r), n))
        # groups of rollouts of at most ~CHUNK_WORK control periods in all (at least one
        # rollout, at least one per chunk of the cores): Python runs between the groups, so
        # Ctrl-C stops a long batch promptly
        group = max(nch, int(CHUNK_WORK // max(1, N * int(substeps))))
        gen = use_generated(n, plan.kinds, generated)
        plain = plain_dynamics(plan.P, plan.g)
        for g0 in range(0, M, group):
            sl = slice(g0, min(M, g0 + group))
            args = (FS[sl], I, lk, Q0[sl], QD0[sl])
            run = (float(dt_control), int(substeps), N, BAND[sl], keep_t,
                   TS[sl] if keep_t else TS, MET[sl])
            if parallel:
                (fast_batch_kernel_for(n, r, plain) if gen else rollout_batch_kernel)(
                    *args, SS, WS, *run)
            else:
                (fast_range_kernel_for(n, r, plain) if gen else _rollout_range)(
                    *args, SS[0], WS[0], *run, 0, sl.stop - sl.start)
    fin, settle, peak, mmin, mu0, nsteps, status, emax, _, bnd = MET.T
    status = status.astype(np.int64)
    traj = None
    if keep_t:
        views = {k: np.stack([block_views(TS[m], N, widths)[k] for m in range(M)])
                 for k, _ in widths}
        traj = dict(t=np.arange(N) * dt_control, q=views["q"], qd=views["qd"],
                    tau=views["tau"], measure=views["measure"], y=views["y"],
                    ref=views["ref"], tip=views["tip"])
    return RolloutBatch(
        final_error=fin.copy(), settling_time=settle.copy(), peak_torque=peak.copy(),
        min_measure=mmin.copy(), measure0=mu0.copy(), measure_drop=mu0 - mmin,
        status=status, success=(status == 0) & np.isfinite(settle) & (fin <= tol),
        steps=nsteps.astype(np.int64), max_error=emax.copy(), band=bnd.copy(),
        trajectories=traj, controlled=tuple(controlled))


__all__ = ["LawBatch", "RolloutBatch", "law_batch", "measure_batch", "measure_grid_planar",
           "rollout_batch"]
