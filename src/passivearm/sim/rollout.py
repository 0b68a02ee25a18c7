"""Compiled closed-loop rollouts of the coupling controller on a planar arm.

One kernel runs what :func:`passivearm.sim.simulate.simulate` runs for a
:class:`~passivearm.control.coupling.CouplingController` on a planar arm, sample by sample:

    t_k = k dt_control,  k = 0 .. N - 1  (N = floor(duration / dt_control) + 1 samples)
    (y_d, yd_d, ydd_d) = reference(t_k)                    (reference_kernel)
    ydd* = eq (9),  tau = eq (8) stacked                   (planar_control_step)
    tau clipped to the torque limits; saturated -> integral frozen next period
    (q, qd) <- RK4 over dt_control with tau held          (planar_rk4_core)

(the kernels: :mod:`passivearm.kernels.rollout`), so :func:`rollout` returns the same
:class:`~passivearm.sim.result.SimResult` as ``simulate`` (a test checks the trajectories
agree to 1e-12) at compiled speed, and
:func:`passivearm.batch.rollout_batch` runs many of them over the cores. The first RK4 stage
reuses the controller's M and b (the same kernel at the same state gives the same numbers).

Metrics of a run (:data:`METRICS` order):

    final_error    max_i |y_d,i - y_i| at the last sample (units of y)
    settling_time  first time after which max_i |y_d,i - y_i| <= band stays true (s; NaN if
                   the last sample is outside the band). Default band (band < 0): 2 % of
                   max_i |y_d,i(t_end) - y_i(0)|, at least 1e-9.
    peak_torque    max |tau| over the run, after clipping (N m)
    min_measure    min |mu| over the run;  measure0 = |mu| at t = 0
    steps          samples computed;  status 0 ok, 1 dynamic singularity, 3 torque beyond
                   the bound (both policy "raise"), 2 non-finite state
    max_error      max over the run of max_i |y_d,i - y_i|
    last_measure   mu of the last control step computed (the offending one if status 1)
    band           the settling band used
"""

from __future__ import annotations

import marshal
import math
import weakref

import numpy as np

from passivearm.control.fast import controller_record
from passivearm.control.law import OK, SINGULAR, TORQUE, law_error
from passivearm.errors import ConfigError, NonFiniteError
from passivearm.kernels.law import NONFINITE
from passivearm.kernels.record import I_REF
from passivearm.kernels.reference import REF_EXTERNAL
from passivearm.kernels.rollout import (  # noqa: F401  (the kernels, re-exported)
    METRICS,
    N_METRICS,
    N_STATE,
    planar_rollout_kernel,
    state_size,
)
from passivearm.kernels.scratch import (
    TRACE,
    TRACE_PLANAR,
    block_views,
    block_widths,
    rollout_workspace,
    row,
    ws_rows,
)
from passivearm.kernels.straight import fast_rollout_kernel_for, plain_dynamics, use_generated
from passivearm.sim.result import SimResult
from passivearm.sim.simulator import Simulator
from passivearm.sim.status import assess, default_settle_time
from passivearm.sim.timing import control_timing, record_plan, whole_period_note, whole_steps

#: control periods per compiled call of :func:`rollout` (Ctrl-C acts between calls)
CHUNK = 20_000
#: the longest t (samples) a pack keeps for the next runs (8 MB)
T_MEMO = 1_000_000


def kernel_for(n: int, r: int, kinds, generated: bool | None = None, plain: bool = False):
    """The rollout kernel for (n joints, r coordinates of these kinds): the generated one
    (:func:`passivearm.kernels.straight.fast_rollout_kernel_for`) where it covers them unless
    ``generated`` is False, else the readable :func:`planar_rollout_kernel`. ConfigError if
    ``generated`` is True and it does not cover them. ``plain``: the arm has no gravity and
    no Coulomb friction (:func:`passivearm.kernels.straight.plain_dynamics`)."""
    if use_generated(n, kinds, generated):
        return fast_rollout_kernel_for(n, r, plain)
    return planar_rollout_kernel


def rollout_record(controller, effects=None, planar: bool = True):
    """The parameter record (kernels.record, :func:`passivearm.control.fast.controller_record`)
    of a CouplingController for a compiled rollout; ``effects``: the effect tables
    (:func:`passivearm.sim.hw_rollout.pack_effects`); ``planar`` False: of a URDF or MJCF
    arm (the chain rollout). :class:`ConfigError` if it cannot be compiled (not a planar arm
    and coordinates where ``planar``, no reference, or one other than Step, Ramp and
    ConstantVelocity)."""
    if controller.reference is None:
        raise ConfigError("compiled rollouts need a reference (e.g. Step([0.05])); the "
                          "controller has none")
    rec = controller_record(controller, effects=effects, planar=planar,
                            what="compiled rollouts")
    if rec.I[I_REF] == REF_EXTERNAL:
        raise ConfigError(f"compiled rollouts support Step, Ramp and ConstantVelocity "
                          f"references, not {type(controller.reference).__name__}; use "
                          "passivearm.sim.simulate")
    return rec


class _Pack:
    """What :func:`rollout` derives from a controller alone, computed once: its parameter
    record (:func:`rollout_record`), kernels, the result's names and meta."""

    def __init__(self, controller):
        arm = controller.arm
        self.record = rollout_record(controller)
        self.n, self.r = n, r = arm.n, controller.r
        self.kinds = self.record["kinds"]
        self.tmax = arm.actuation.torque_limit_array
        self.plain = plain_dynamics(self.record["P"].reshape(n, 8), self.record["g"])
        self.widths = block_widths(TRACE, n, r, TRACE_PLANAR)
        self.width = sum(w for _, w in self.widths)  # floats per sample
        from passivearm.model.describe import describe_arm

        self.arm_spec = describe_arm(arm)
        try:  # JSON data: marshal copies it in a third of the time of a Python walk
            self._spec_bytes: bytes | None = marshal.dumps(self.arm_spec)
        except ValueError:
            self._spec_bytes = None
        self.joint_names = tuple(arm.joint_names)
        self.controlled = tuple(controller.controlled)
        self.arm_name = getattr(arm, "name", type(arm).__name__)
        self.controller_repr = repr(controller)
        self.active_joints = tuple(arm.joint_names[i] for i in arm.actuation.active)
        self._controller = weakref.ref(controller)
        self._kernels: dict = {}
        self._settle: dict = {}
        self._timing: dict = {}
        self._tmemo = (math.nan, np.empty(0))  # (dt, k dt for k < len): one object, read once

    def kernel(self, generated):
        k = self._kernels.get(generated)
        if k is None:
            k = self._kernels[generated] = kernel_for(self.n, self.r, self.kinds, generated,
                                                      self.plain)
        return k

    def fresh_spec(self):
        """A copy of the arm's spec (no two results share their arm_spec)."""
        if self._spec_bytes is None:
            return _fresh(self.arm_spec)
        return marshal.loads(self._spec_bytes)

    def timing(self, dt_control, substeps, duration):
        """(dt_control, substeps, N samples), checked (control_timing, whole_steps,
        record_plan) once per distinct float/int triple."""
        exact = type(dt_control) is float and type(substeps) is int and type(duration) is float
        key = (dt_control, substeps, duration)
        if exact and key in self._timing:
            return self._timing[key]
        dt_control, substeps = control_timing(dt_control, substeps)
        N = whole_steps(duration, dt_control) + 1
        n, r = self.n, self.r
        record_plan(N - 1, 1, 8 * (3 * n + 4 * r + 3) + n, None,
                    advice="shorten the run, or use passivearm.sim.simulate with record_every")
        if exact:
            if len(self._timing) >= 64:  # a sweep of durations: keep the memo small
                self._timing.clear()
            self._timing[key] = (dt_control, substeps, N)
        return dt_control, substeps, N

    def times(self, done, dt):
        """t = k dt for k < done (np.arange(done) * dt, a fresh array), from a memo of the
        longest run of this dt up to T_MEMO samples: the copy costs a third of making it."""
        if done > T_MEMO:
            t = np.arange(done, dtype=np.float64)  # k dt, as np.arange(done) * dt (no cast)
            t *= dt
            return t
        mdt, t = self._tmemo  # one read: another thread may replace the memo meanwhile
        if dt != mdt or t.shape[0] < done:
            t = np.arange(max(done, t.shape[0] if dt == mdt else 0), dtype=np.float64)
            t *= dt
            self._tmemo = (dt, t)
        return t[:done].copy()

    def settle_time(self, duration):
        t = self._settle.get(duration)
        if t is None:
            t = self._settle[duration] = default_settle_time(self._controller(), duration)
        return t


def stop_error(status: int, t: float, controller, mu: float, tau, M):
    """The exception of a compiled rollout the kernel stopped at t (s): NonFiniteError for
    NONFINITE, else :func:`~passivearm.control.law.law_error` of the step's measure mu, its
    torques tau (r,) and mass matrix M (n, n) (status SINGULAR or TORQUE)."""
    if status == NONFINITE:
        return NonFiniteError(f"simulation diverged at t={t:g} s (the state is no longer "
                              "finite): check that the reference is reachable, then reduce "
                              "the gains or the time step")
    return law_error(status, mu, tau, controller.arm.actuation.torque_limit_array, M,
                     threshold=controller.policy.threshold,
                     where=f" at t={t:.4g} s controlling {list(controller.controlled)}")


def _record(N, widths, total):
    """The trace block of N samples (one allocation per run instead of one per signal, which
    the allocator reuses run after run: the kernel's time inside rollout() for a 3 s run went
    from 481 to 446-457 us, the kernel's own) and name -> its (N, w) view (TRACE's order,
    kernels.scratch)."""
    block = np.empty(N * total)
    return block, block_views(block, N, widths)


def _rows(v, m):
    """(m, len(v)) array whose every row is v (np.tile: a broadcast copy of bools costs
    20 us for 3000 rows)."""
    return np.tile(v, (m, 1))


def _fresh(spec):
    """A copy of the JSON data ``spec`` (dicts and lists of scalars), so that no two results
    share their arm_spec."""
    if type(spec) is dict:
        return {k: _fresh(v) for k, v in spec.items()}
    if type(spec) is list:
        return [_fresh(v) for v in spec]
    return spec


#: controller -> (the objects its pack was made from, the pack)
_PACKS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _pack(controller) -> _Pack:
    """The :class:`_Pack` of ``controller``, made again if its arm, coordinates, reference,
    gains, policy or feedforward have been replaced since (they are frozen objects)."""
    key = (controller.arm, controller.coords, controller.reference, controller.gains,
           controller.policy, controller.feedforward)
    try:
        old = _PACKS.get(controller)
    except TypeError:  # not weak-referenceable: no cache
        return _Pack(controller)
    if old is not None:
        k = old[0]
        if (k[0] is key[0] and k[1] is key[1] and k[2] is key[2] and k[3] is key[3]
                and k[4] is key[4] and k[5] is key[5]):
            return old[1]
    pk = _Pack(controller)
    _PACKS[controller] = (key, pk)
    return pk


def rollout(controller, *, q0, qd0=None, duration: float, dt_control: float = 1e-3,
            substeps: int = 1, locked=None, band: float | None = None, meta=None,
            generated: bool | None = None):
    """Compiled :func:`~passivearm.sim.simulate.simulate` of a CouplingController on its own
    (planar) arm: the same :class:`~passivearm.sim.result.SimResult` (module doc).

    Parameters
    ----------
    controller : CouplingController of a PlanarArm with a Step, Ramp or ConstantVelocity
        reference.  q0, qd0 : (n,) initial state (rad, rad/s).  duration : s, any positive
        finite time: the run ends at the last control instant at or before it (whole
        periods; when that is before ``duration``, ``meta["t_end"]`` and ``meta["note"]`` say
        so, where :func:`~passivearm.sim.simulate.simulate` shortens the last period).
    dt_control : control period, s.  substeps : RK4 steps per period.
    locked : joints locked throughout (their brakes engage at t = 0 with the impact).
    band : settling band for the metrics, units of y (default: 2 % of the step, see the
        module doc).
    generated : run the straight-line kernels generated from the symbolic model
        (:mod:`passivearm.kernels.straight`; n = 2, 3 and tip x/y, joint or link-angle
        coordinates) - the default where they cover the controller; False: the readable
        kernels (the reference, the same numbers to rounding).

    Returns
    -------
    SimResult, with ``meta["metrics"]`` the run's metrics (dict, module doc).
    Raises DynamicSingularityError / NonFiniteError like simulate, with ``result`` attached.
    """
    ok = (duration > 0 and math.isfinite(duration) if type(duration) is float
          else np.isfinite(duration) and duration > 0)
    if not ok:
        raise ConfigError(f"duration must be a positive time in s, got {duration}")
    arm = controller.arm
    pk = _pack(controller)
    dt_control, substeps, N = pk.timing(dt_control, substeps, duration)
    n, r = pk.n, pk.r
    if locked is None:  # no brake engages: no impact, the state as given
        q, qd = arm.check_state(q0, qd0)
        q, qd = q.copy(), qd.copy()
        lk = np.zeros(n, np.bool_)
    else:
        sim = Simulator(arm, dt_control=dt_control, substeps=substeps)
        q, qd = sim.reset(q0, qd0, locked)
        q, qd = q.copy(), qd.copy()
        lk = sim.locked.copy()
    block, T = _record(N, pk.widths, pk.width)
    metrics = np.empty(N_METRICS)
    band = -1.0 if band is None else float(band)
    rec = pk.record.F  # read only: the loop's memory is in its state S
    W = rollout_workspace(n, r)
    ws = W[:ws_rows(n, r)]  # the control step's rows (the error's numbers)
    kernel = pk.kernel(generated)
    args = (rec, pk.record.I, lk, q, qd, np.zeros(state_size(r)), W, dt_control, substeps, N,
            band, True, block, metrics)
    # in chunks of CHUNK periods (fewer when the RK4 substeps are many): Python runs
    # between them, so Ctrl-C stops a long run promptly
    step = max(1, CHUNK // max(1, int(substeps)))
    k0 = 0
    while True:
        status = kernel(*args, k0, k0 + step)
        k0 += step
        if status != OK or k0 >= N:
            break
    done = int(metrics[5])
    mdict = dict(zip(METRICS, metrics.tolist(), strict=True))
    t_run = pk.times(done, dt_control)
    res = SimResult(t=t_run, q=T["q"][:done], qd=T["qd"][:done],
                    tau=T["tau"][:done],
                    locked=np.zeros((done, n), np.bool_) if locked is None else _rows(lk, done),
                    measure=T["measure"][:done], p=T["tip"][:done], ref=T["ref"][:done],
                    joint_names=pk.joint_names, coord_names=("x", "y"),
                    controlled=pk.controlled, arm_spec=pk.fresh_spec(),
                    meta={"arm": pk.arm_name, "controller": pk.controller_repr,
                          "dt_control": dt_control, "substeps": substeps,
                          "duration": duration, "q0": np.asarray(q0).tolist(),
                          "engine": "compiled rollout", "metrics": mdict,
                          "t_settle": pk.settle_time(duration),
                          "torque_limit": pk.tmax.tolist(),
                          "active_joints": list(pk.active_joints),
                          **whole_period_note(duration, dt_control, N - 1), **(meta or {})})

    y_run = T["y"][:done]
    tmax = pk.tmax  # the arm's (the pack is made again if the arm is replaced)

    def judge(result, error=None):  # of the result given, which it does not hold (no cycle)
        return assess(result, torque_limit=tmax, error=error, controlled_values=y_run)

    if status in (SINGULAR, TORQUE, NONFINITE):
        e = stop_error(status, done * dt_control, controller, mdict["last_measure"],
                       ws[row(n, r, "tau"), :r], ws[0:n])
        e.result = res
        res.status = judge(res, e)
        raise e
    res.defer_status(judge)  # judged when first read
    return res


__all__ = ["CHUNK", "METRICS", "N_METRICS", "N_STATE", "kernel_for", "planar_rollout_kernel",
           "rollout", "rollout_record", "stop_error"]
