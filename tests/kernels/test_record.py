"""The parameter record (kernels/record.py): its layout is generated from the field table,
controller_record fills every field from the controller, and the kernels' accessors read
the same views as Python's Record."""

from __future__ import annotations

import numpy as np
import pytest

from passivearm import CouplingController, PIDGains, Ramp, SingularityPolicy, Step, paper_arm
from passivearm.control.fast import controller_record
from passivearm.errors import ConfigError
from passivearm.kernels import record as rc
from passivearm.model.planar import PlanarArm


def _three():
    return PlanarArm([1.0, 2.0, 0.7], [0.3, 0.4, 0.25], passive=[1], gravity=(0.0, -9.81))


@pytest.mark.parametrize("n,r,m,effects", [(2, 1, 4, False), (3, 2, 6, True), (7, 3, 0, True)])
def test_layout_is_the_field_table_laid_end_to_end(n, r, m, effects):
    lay = rc.layout(n, r, m, effects)
    assert lay.fstart[0] == 0 and np.all(np.diff(lay.fstart) >= 0)
    for k, (name, (a, b, c, d), eff) in enumerate(rc.FLOAT_FIELDS):
        want = 0 if (eff and not effects) else a * n + b * r + c + d * m
        assert lay.fstart[k + 1] - lay.fstart[k] == want, name
        assert lay.fslice(name) == slice(int(lay.fstart[k]), int(lay.fstart[k + 1]))
    assert lay.istart[0] == rc.I_AOFF + rc.NA + 1  # the int arrays follow I's head
    for k, (name, (a, b)) in enumerate(rc.INT_ARRAYS):
        assert lay.istart[k + 1] - lay.istart[k] == a * n + b * r, name
    rec = rc.Record(lay)
    assert rec.F.shape == (lay.fstart[-1],) and rec.I.shape == (lay.istart[-1],)
    np.testing.assert_array_equal(rec.I[rc.I_FOFF:rc.I_FOFF + rc.NF + 1], lay.fstart)
    np.testing.assert_array_equal(rec.I[rc.I_AOFF:rc.I_AOFF + rc.NA + 1], lay.istart)
    assert (rec.I[rc.I_N], rec.I[rc.I_R]) == (n, r)
    # slots are the declaration order: no two fields share one
    names = [f[0] for f in rc.FLOAT_FIELDS]
    assert len(set(names)) == len(names) == rc.NF
    assert [rc.FLOAT_SLOT[x] for x in names] == list(range(rc.NF))


def test_controller_record_holds_the_controller():
    arm = paper_arm(torque_limit=[7.5])
    gains = PIDGains.critically_damped(6.0, 1, integral_limit=0.4)
    ctrl = CouplingController(arm, ["y"], reference=Ramp([0.1], [0.2], 0.05), gains=gains,
                              policy=SingularityPolicy("damped", threshold=0.05),
                              feedforward=False)
    rec = controller_record(ctrl)
    np.testing.assert_array_equal(rec["P"].reshape(2, 8), arm.params)
    np.testing.assert_array_equal(rec["g"], arm.gravity)
    for name in ("kp", "kv", "ki"):
        np.testing.assert_array_equal(rec[name], getattr(gains, name))
    np.testing.assert_array_equal(rec["zlim"], 0.4 / gains.ki)
    assert rec["tau_max"].tolist() == [7.5]
    assert rec["threshold"][0] == 0.05 and rec["damping"][0] == ctrl.policy.damping
    assert rec.I[rc.I_POLICY] == ctrl.policy.code and rec.I[rc.I_FF] == 0
    assert rec["active"].tolist() == list(arm.actuation.active)
    assert rec["passive"].tolist() == list(arm.actuation.passive)
    assert rec["R"].tolist() == [0.0, 0.05, 0.1, 0.2]  # t0, rise time, start, speed
    assert np.isnan(rec["t_prev"][0]) and rec["z"].tolist() == [0.0]
    # no effects: their fields are empty
    assert all(rec[name].size == 0 for name in ("PP", "gp", "EJ", "EA", "valpha", "jitter"))
    # the fast step's record is this one (then its workspace)
    fast = ctrl.fast()
    np.testing.assert_array_equal(fast.F, rec.F)
    np.testing.assert_array_equal(fast.I, rec.I)


def test_controller_record_refuses_what_the_planar_kernels_do_not_run():
    """Coordinates other than the planar ones (a path's): ConfigError naming the use, unless
    planar=False (the model-file arms' paths: no planar table, the rest packed)."""
    from passivearm.coords.path import Line, PathCoordinates

    arm = paper_arm()
    coords = PathCoordinates(arm, Line([0.3, -0.2], [0.3, 0.4]), names=("d",))
    ctrl = CouplingController(arm, coords, reference=Step([0.0]))
    with pytest.raises(ConfigError, match="rollout_x needs a planar arm"):
        controller_record(ctrl, what="rollout_x")
    loose = controller_record(ctrl, planar=False)
    assert not loose["P"].any() and not loose["kinds"].any()
    assert loose["kp"].tolist() == ctrl.gains.kp.tolist()
    assert loose["active"].tolist() == list(arm.actuation.active)


def test_kernel_accessors_read_the_python_views():
    ctrl = CouplingController(_three(), ["x", "y"], reference=Step([0.5, 0.3]),
                              gains=PIDGains.critically_damped(5.0, 2))
    rec = controller_record(ctrl)
    views = rc.control_views(rec.F, rec.I)
    (P, g, kinds, idx, active, passive, jscale, policy, threshold, damping, tau_max, kp, kv,
     ki, zlim, feedforward, ref_kind, R, yref, z) = views
    np.testing.assert_array_equal(P, rec["P"].reshape(3, 8))
    for name, v in (("g", g), ("kinds", kinds), ("idx", idx), ("active", active),
                    ("passive", passive), ("jscale", jscale), ("tau_max", tau_max),
                    ("kp", kp), ("kv", kv), ("ki", ki), ("zlim", zlim), ("R", R), ("z", z)):
        np.testing.assert_array_equal(v, rec[name], err_msg=name)
    assert (policy, threshold, damping, feedforward, ref_kind) == (
        rec.I[rc.I_POLICY], rec["threshold"][0], rec["damping"][0], True, rec.I[rc.I_REF])
    yref[1, 0] = 3.5  # a view: the kernels write the reference into the record
    assert rec["yd_d"][0] == 3.5


def test_rollout_entry_runs_its_loop_on_the_record_fields():
    """The rollout entry (kernels.rollout._planar_rollout_kernel, here the generated one
    rollout() runs) unpacks the record once and hands its views to the loop: the loop run
    on fresh copies of the fields, in arrays of their own, gives bit for bit the same run
    (the state, the loop's state S, the metrics and the trace)."""
    from passivearm.kernels import straight
    from passivearm.kernels.rollout import N_METRICS, N_STATE, state_size
    from passivearm.kernels.scratch import (
        TRACE,
        TRACE_PLANAR,
        block_widths,
        rollout_workspace,
        rollout_ws,
        trace_views,
    )
    from passivearm.sim.rollout import _pack

    arm = paper_arm(torque_limit=[4.0])
    ctrl = CouplingController(arm, ["y"], reference=Step([0.2]),
                              policy=SingularityPolicy("saturate", threshold=0.05))
    pk = _pack(ctrl)
    n, r, N = 2, 1, 400
    entry = straight.fast_rollout_kernel_for(n, r, pk.plain)
    loop = entry.py_func.__globals__["_ROLLOUT_LOOP"]
    width = sum(w for _, w in block_widths(TRACE, n, r, TRACE_PLANAR))
    q0 = arm.inverse_kinematics(0.4, 0.0)
    lk = np.zeros(n, np.bool_)
    runs = []
    for split in (False, True):
        q, qd, S = q0.copy(), np.zeros(n), np.zeros(state_size(r))
        W, T, met = rollout_workspace(n, r), np.full(N * width, np.nan), np.zeros(N_METRICS)
        if split:
            C = tuple(np.array(v) if isinstance(v, np.ndarray) else v
                      for v in rc.control_views(pk.record.F, pk.record.I))
            ws, rk, tf, _, _ = rollout_ws(W, n, r)
            Y = np.zeros((3, r))
            z = np.zeros(r)
            status = loop(C, lk, q, qd, S, ws, rk, tf, Y, z, trace_views(T, N, n, r), 1e-3,
                          1, N, -1.0, True, met, 0, N)
            S[N_STATE:] = np.concatenate([Y.ravel(), z])  # the PID memory where S holds it
        else:
            status = entry(pk.record.F, pk.record.I, lk, q, qd, S, W, 1e-3, 1, N, -1.0, True,
                           T, met, 0, N)
        runs.append((status, q, qd, S, met, T))
    (s0, *a), (s1, *b) = runs
    assert s0 == s1 == 0
    assert b[3][5] == N  # every sample run
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
