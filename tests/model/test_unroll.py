"""The unroller (passivearm.model.symbolic.unroll) writes a kernel's own operations: its lines,
run by Python, give the kernel's numbers bit for bit (the kernel's Python source run by
Python on arrays), at random inputs and in every branch; constructs it does not take are
refused with the kernel and the line."""

import math

import numpy as np
import pytest

from law_problems import random_law_problem
from passivearm.kernels.law import active_torques_n, build_stacked_n, torque_bound_n
from passivearm.kernels.linalg import eliminate_n
from passivearm.model.symbolic.unroll import Array, Scalars, UnrollError, unroll


def _m(i, j):
    return f"M{min(i, j)}{max(i, j)}"


def _run(lines, env):
    """Execute the unrolled lines in ``env`` (a dict of the locals they read)."""
    code = "\n".join(lines)
    exec(compile(code, "<unrolled>", "exec"), {"math": math}, env)  # noqa: S102  (our lines)
    return env


def _scalars(env, prefix, a):
    for idx in np.ndindex(a.shape):
        env[prefix(*idx)] = float(a[idx])


def _terms(env, M, b, Jy=None, ay=None, jname="J{k}{j}"):
    """The generated pieces' scalars in ``env``: M's upper triangle M<i><j>, b<i>, and the
    coordinates' rows (``jname`` formatted with k, j) and a<k> when given."""
    for i in range(M.shape[0]):
        for j in range(i, M.shape[0]):
            env[_m(i, j)] = float(M[i, j])
    _scalars(env, lambda i: f"b{i}", b)
    if Jy is not None:
        _scalars(env, lambda k, j: jname.format(k=k, j=j), Jy)
        _scalars(env, lambda k: f"a{k}", ay)


@pytest.mark.parametrize("n,r", [(2, 1), (3, 1), (3, 2)])
@pytest.mark.parametrize("with_rhs", [True, False])
def test_unrolled_stacked_rows_are_the_kernels(n, r, with_rhs):
    rng = np.random.default_rng(10 * n + r)
    npas = n - r
    lines, res = unroll(
        build_stacked_n, n=n, M=Scalars((n, n), _m), b=Scalars((n,), lambda i: f"b{i}"),
        Jy=Scalars((r, n), lambda k, j: f"J{k}_{j}"), ay=Scalars((r,), lambda k: f"a{k}"),
        ydd=Scalars((r,), lambda k: f"ydd{k}"), passive=Array("passive", (npas,)),
        locked=Array("locked"), jscale=Array("jscale"),
        A=Scalars((n, n), lambda i, j: f"A{i}{j}"), rhs=Scalars((n,), lambda i: f"h{i}"),
        with_rhs=with_rhs)
    assert res is None
    assert not any("for " in ln for ln in lines)  # every loop unrolled
    for trial in range(40):
        M = rng.normal(size=(n, n))
        M = M + M.T
        b, ay, ydd = rng.normal(size=n), rng.normal(size=r), rng.normal(size=r)
        Jy = rng.normal(size=(r, n))
        if trial % 5 == 0:
            Jy[0] = 0.0  # a zero row under a zero scale: the nrm == 0 branch
        jscale = rng.uniform(0.0, 2.0, r) * (trial % 5 != 0)
        passive = rng.permutation(n)[:npas].astype(np.int64)
        locked = rng.random(n) < 0.4
        A = np.full((n, n), np.nan)
        rhs = np.full(n, np.nan)
        build_stacked_n.py_func(n, M, b, Jy, ay, ydd, passive, locked, jscale, A, rhs,
                                with_rhs)
        env = {"passive": passive, "locked": locked, "jscale": jscale}
        _terms(env, M, b, Jy, ay, jname="J{k}_{j}")
        _scalars(env, lambda k: f"ydd{k}", ydd)
        _run(lines, env)
        got = np.array([[env[f"A{i}{j}"] for j in range(n)] for i in range(n)])
        assert np.array_equal(got, A)  # bit for bit
        if with_rhs:
            assert np.array_equal(np.array([env[f"h{i}"] for i in range(n)]), rhs)
        else:
            assert not any(k.startswith("h") and k[1:].isdigit() for k in env)


@pytest.mark.parametrize("n,r", [(2, 1), (3, 2)])
def test_unrolled_torques_and_bound_are_the_kernels(n, r):
    rng = np.random.default_rng(n + r)
    lines, over = unroll(
        active_torques_n, n=n, M=Scalars((n, n), _m), b=Scalars((n,), lambda i: f"b{i}"),
        active=Array("active", (r,)), tau_max=Array("tau_max"),
        qdd=Scalars((n,), lambda i: f"x{i}"), tau=Scalars((r,), lambda k: f"tau{k}"))
    seen = set()
    for trial in range(60):
        X = rng.normal(size=(n, n))
        M = X @ X.T + 0.1 * np.eye(n)  # an inertia: the bound from its diagonal is > 0
        b, qdd = rng.normal(size=n), rng.normal(0.0, 30.0, n)
        tau_max = rng.uniform(0.5, 5.0, r)
        if trial % 2:
            tau_max[0] = math.inf  # the bound from the inertia (torque_bound_n's else)
        active = rng.permutation(n)[:r].astype(np.int64)
        tau = np.full(r, np.nan)
        want = active_torques_n.py_func(n, M, b, active, tau_max, qdd, tau)
        env = {"active": active, "tau_max": tau_max}
        _terms(env, M, b)
        _scalars(env, lambda i: f"x{i}", qdd)
        _run(lines, env)
        assert env[over.text] == want
        seen.add(want)
        assert np.array_equal(np.array([env[f"tau{k}"] for k in range(r)]), tau)
        assert torque_bound_n.py_func(n, M, tau_max, 0) > 0
    assert seen == {True, False}  # both outcomes were exercised


def test_constructs_it_does_not_take_are_refused():
    # eliminate_n picks its pivot at run time (and returns early inside its loop)
    with pytest.raises(UnrollError,
                       match=r"eliminate_n \(line \d+\): p, a constant, assigned in a run-time"):
        unroll(eliminate_n, n=2, A=Scalars((2, 2), lambda i, j: f"A{i}{j}"),
               x=Scalars((2,), lambda i: f"x{i}"), with_x=True)
    with pytest.raises(UnrollError, match="build_stacked_n: no value for its argument 'M'"):
        unroll(build_stacked_n, n=2)
    with pytest.raises(UnrollError, match="the index 1 outside the array's 1"):
        unroll(active_torques_n, n=2, M=Scalars((1, 1), _m),
               b=Scalars((2,), lambda i: f"b{i}"), active=Array("active", (1,)),
               tau_max=Array("tau_max"), qdd=Scalars((2,), lambda i: f"x{i}"),
               tau=Scalars((1,), lambda k: f"tau{k}"))


def test_unrolled_rk4_with_bound_pieces_is_the_kernels():
    """kernels.dynamics._rk4_body_n (rows and slices of its workspace held as scalars, its
    step loop kept at run time) with its derivative bound by hooks: the lines give the
    kernel's numbers bit for bit, on a test system qdd = tau - k q - c qd."""
    from passivearm.kernels import dynamics as kd
    from passivearm.kernels.cache import copy_with_globals

    n, k, c = 2, np.array([4.0, 9.0]), np.array([0.3, 0.1])

    def deriv_py(_n, P, g, q, qd, tau_full, locked, qdd, M, b, A, work):
        for i in range(_n):
            qdd[i] = tau_full[i] - k[i] * q[i] - c[i] * qd[i]

    def solve_py(_n, M, b, tau_full, locked, qdd, A):
        for i in range(_n):
            qdd[i] = tau_full[i] - b[i]

    def deriv_hook(u, _n, P, g, q, qd, tau_full, locked, qdd, M, b, _A, _w):
        for i in range(n):
            u.emit(f"{qdd.name(i)} = {tau_full.name(i)} - {float(k[i])!r} * {q.name(i)} - "
                   f"{float(c[i])!r} * {qd.name(i)}")

    def solve_hook(u, _n, M, b, tau_full, locked, qdd, _A):
        for i in range(n):
            u.emit(f"{qdd.name(i)} = {tau_full.name(i)} - {b.name(i)}")

    body = copy_with_globals(kd._rk4_body_n.py_func, "rk4_body_test",
                             _planar_deriv_n=deriv_py, constrained_qdd_n=solve_py,
                             rk4_stage=kd.rk4_stage.py_func, rk4_update=kd.rk4_update.py_func)
    for have0 in (True, False):
        lines, _ = unroll(
            kd._rk4_body_n, hooks={kd._planar_deriv_n: deriv_hook,
                                   kd.constrained_qdd_n: solve_hook},
            n=n, P=Array("P"), g=Array("g"), q=Scalars((n,), lambda i: f"x{i}"),
            qd=Scalars((n,), lambda i: f"v{i}"), tau_full=Scalars((n,), lambda i: f"t{i}"),
            locked=Scalars((n,), lambda i: f"l{i}"), h="h", nsub="nsub",
            ws=Scalars((2 * n + 14, n), lambda i, j: f"w{i}_{j}"),
            M0=Scalars((n, n), lambda i, j: f"M{i}{j}"), b0=Scalars((n,), lambda i: f"b{i}"),
            have0=have0)
        assert any(ln.startswith("for ") for ln in lines)  # nsub stays a run-time loop
        q, qd, tau, b0 = (np.array(v) for v in ([0.3, -1.2], [0.5, 2.0], [1.0, -0.5],
                                                 [0.25, -0.75]))
        ws = np.zeros((2 * n + 14, n))
        qa, qda = q.copy(), qd.copy()
        body(n, None, None, qa, qda, tau, np.zeros(n, bool), 1e-2, 3, ws, np.eye(n), b0,
             have0)
        env = {"h": 1e-2, "nsub": 3, "x0": q[0], "x1": q[1], "v0": qd[0], "v1": qd[1],
               "t0": tau[0], "t1": tau[1], "b0": b0[0], "b1": b0[1]}
        _run(lines, env)
        assert [env["x0"], env["x1"]] == list(qa) and [env["v0"], env["v1"]] == list(qda)


def test_unrolled_coordinates_with_known_kinds_are_the_kernels():
    """kernels.planar.planar_coords_sc_n with the tip bound by a hook and the coordinate
    kinds known to be tip x/y, joint or link angle: the other kinds' branches are left out
    (a value's domain decides the comparison), and the lines give the kernel's y, J_y,
    Jdot_y qd bit for bit for every kind and joint."""
    from passivearm.kernels import planar as kp
    from passivearm.kernels.cache import copy_with_globals

    n, r = 3, 2
    kinds_known = frozenset((kp.TIP_X, kp.TIP_Y, kp.JOINT, kp.LINK))
    tp, ta = ["tpx", "tpy"], ["tax", "tay"]
    lines, _ = unroll(
        kp.planar_coords_sc_n, hooks={kp.planar_tip_sc_n: lambda u, *_: None}, n=n,
        P=Array("P"), kinds=Array("kinds", (r,), domain=kinds_known), idx=Array("idx"),
        s=Array("s"), c=Array("c"), q=Scalars((n,), lambda i: f"q{i}"),
        qd=Scalars((n,), lambda i: f"qd{i}"), p=Scalars((r,), lambda k: f"c{k}"),
        J=Scalars((r, n), lambda k, i: f"J{k}{i}"), a=Scalars((r,), lambda k: f"a{k}"),
        tip_p=Scalars((2,), lambda i: tp[i]), tip_J=Scalars((2, n), lambda a, i: f"tJ{a}{i}"),
        tip_a=Scalars((2,), lambda i: ta[i]))
    text = "\n".join(lines)
    assert "atan2" not in text and "sqrt" not in text  # the radius and angle left out
    kernel = copy_with_globals(kp.planar_coords_sc_n.py_func, "coords_test",
                               planar_tip_sc_n=kp.planar_tip_sc_n.py_func)
    rng = np.random.default_rng(3)
    P = rng.uniform(0.2, 1.5, (n, 8))
    for kinds in ([kp.TIP_X, kp.TIP_Y], [kp.JOINT, kp.LINK], [kp.LINK, kp.TIP_X]):
        for j in range(n):
            q, qd = rng.uniform(-3, 3, n), rng.uniform(-2, 2, n)
            th = np.cumsum(q)
            s, c = np.sin(th), np.cos(th)
            p, J, a = np.empty(r), np.empty((r, n)), np.empty(r)
            tip_p, tip_J, tip_a = np.empty(2), np.empty((2, n)), np.empty(2)
            kinds_a, idx = np.array(kinds, np.int64), np.array([j, (j + 1) % n], np.int64)
            kernel(n, P, kinds_a, idx, s, c, q, qd, p, J, a, tip_p, tip_J, tip_a)
            env = {"kinds": kinds_a, "idx": idx, "tpx": tip_p[0], "tpy": tip_p[1],
                   "tax": tip_a[0], "tay": tip_a[1]}
            _scalars(env, lambda a_, i: f"tJ{a_}{i}", tip_J)
            _scalars(env, lambda i: f"q{i}", q)
            _scalars(env, lambda i: f"qd{i}", qd)
            _run(lines, env)
            assert [env[f"c{k}"] for k in range(r)] == list(p)
            assert [env[f"a{k}"] for k in range(r)] == list(a)
            assert np.array_equal([[env[f"J{k}{i}"] for i in range(n)] for k in range(r)], J)


@pytest.mark.parametrize("n,r", [(2, 1), (3, 1), (3, 2), (3, 3)])
@pytest.mark.parametrize("scalar", [False, True])
def test_generated_regular_case_is_the_kernels(n, r, scalar, monkeypatch):
    """The generated control period's regular case (the generator's _regular_rows:
    kernels.law.regular_law_n unrolled, the closed-form solve bound in) gives the kernel's
    numbers bit for bit on the same solve, in every branch: brakes locked or not, a row at
    its floor, below the threshold, a torque beyond its bound, policy "saturate"."""
    import passivearm.kernels.law as law
    from passivearm.kernels.generated import planar as gen
    from passivearm.model.symbolic.generate import _regular_rows

    closed = getattr(gen, f"_solve_n{n}").py_func

    def solve(_n, A, x):  # the kernel's solve as the generated closed form, in place
        det, *sol = closed(*A.ravel(), *x)
        x[:] = sol
        return det

    lines = _regular_rows(n, r, scalar)
    monkeypatch.setitem(law.regular_law_n.py_func.__globals__, "solve_inplace_n", solve)
    rng = np.random.default_rng(100 * n + 10 * r + scalar)
    npas = n - r
    seen = set()
    for trial in range(80):
        M, b, Jy, ay, ydd, jscale, passive, active, locked = random_law_problem(
            rng, n, r, diag=0.1, floor_row=trial % 4 == 0)  # every fourth: a row below its floor
        tau_max = rng.uniform(0.5, 20.0, r)
        policy = int(rng.integers(0, 3))
        threshold = [1e-3, 0.3, 0.9][trial % 3]
        tau, qdd, A = np.full(r, np.nan), np.full(n, np.nan), np.full((n, n), np.nan)
        mu, ok = law.regular_law_n.py_func(n, M, b, Jy, ay, ydd, active, passive, locked,
                                           jscale, policy, threshold, tau_max, tau, qdd, A)
        env = {"active": active, "passive": passive, "jscale": jscale, "policy": policy,
               "threshold": threshold, "tau_max": tau_max, f"_solve_n{n}": closed,
               "clip_value": law.clip_value.py_func}
        _terms(env, M, b, Jy, ay)
        if scalar:
            _scalars(env, lambda k: f"ydd{k}", ydd)
            for i in range(n):
                env[f"l{i}"] = bool(locked[i])
        else:
            env["ydd"], env["locked"] = ydd, locked
        _run(lines, env)
        assert env["ok"] == ok
        assert env["mu"] == mu or (math.isnan(mu) and math.isnan(env["mu"]))
        if ok:
            assert np.array_equal([env[f"tau{k}"] for k in range(r)], tau)
            assert np.array_equal([env[f"x{i}"] for i in range(n)], qdd)
        seen.add((ok, bool(locked[passive].any()) if npas else False))
    assert (True, False) in seen and (False, False) in seen
    if npas:
        assert (True, True) in seen  # a locked passive row in the regular case


def test_unrolled_loop_state_and_track_sample_are_the_kernels():
    """kernels.rollout.loop_state_in (its state read back through int(); a fresh start in a
    run-time branch) and kernels.metrics.track_sample (its arguments reassigned in run-time
    branches: each copied into its own local first, so that a branch not taken leaves the
    argument's value): the lines give the kernels' numbers in every branch."""
    from passivearm.kernels.metrics import track_sample
    from passivearm.kernels.rollout import N_STATE, loop_state_in

    for k0 in (0, 7):
        lines, res = unroll(loop_state_in, S=Array("S"), z=Array("z", (2,)), k0="k0",
                            band="band")
        S = np.arange(N_STATE + 8, dtype=float) + 0.5
        z = np.array([3.0, -4.0])
        want = loop_state_in.py_func(S.copy(), z.copy(), k0, 0.25)
        env = _run(lines + ["res = (" + ", ".join(v.text for v in res.items) + ")"],
                   {"S": S, "z": z, "k0": k0, "band": 0.25})
        assert np.array_equal(np.array(env["res"], float), np.array(want, float),
                              equal_nan=True)
        assert [type(v) for v in env["res"]] == [type(v) for v in want]
        assert np.array_equal(z, [0.0, 0.0] if k0 == 0 else [3.0, -4.0])
    names = ("k", "mu", "err", "band", "max_err", "last_bad", "mu0", "min_mu")
    lines, res = unroll(track_sample, **{a: a for a in names})
    seen = set()
    for case in [(0, -0.3, 0.2, 0.1, 0.0, -1, math.nan, math.inf),
                 (5, 0.7, 0.05, 0.1, 0.2, 3, 0.4, 0.5),
                 (9, 0.2, 0.3, 0.5, 0.1, 2, 0.6, 0.1)]:
        want = track_sample.py_func(*case)
        env = _run(lines + ["res = (" + ", ".join(v.text for v in res.items) + ")"],
                   dict(zip(names, case, strict=True)))
        assert np.array_equal(np.array(env["res"]), np.array(want), equal_nan=True)
        seen |= {w == c for w, c in zip(want, (case[4], case[5], case[6], case[7]),
                                        strict=True)}
    assert seen == {True, False}  # arguments returned unchanged and reassigned


def _rows_kernel(ws, n, m):
    t = ws[3]
    y = ws[4]
    for i in range(n):
        t[i] = 2.0 * y[i] + ws[5, i]
    u = ws[1:3]
    acc = u[1, 0]
    for k in range(m):  # a run-time loop, left at its first negative entry
        if ws[0, k] < 0.0:
            break
        acc += ws[0, k]
    return acc + int(ws[1, 1])


def test_rows_bound_mirrors_slices_and_runtime_loops_are_the_kernels():
    """Rows of an array bound as scalars (ws[4] read as y<i>, the element ws[5, i] as w<i>),
    a row held as scalars whose stores are also written to the array (mirror), a slice at
    constant bounds, a loop over a run-time range kept as a loop with its break, int():
    the lines give the kernel's numbers and its stores."""
    lines, res = unroll(
        _rows_kernel, n=2, m="m",
        ws=Array("ws", rows=((3, Scalars((2,), lambda i: f"t{i}", mirror="T")),
                             (4, Scalars((2,), lambda i: f"y{i}")),
                             (5, Scalars((2,), lambda i: f"w{i}")))))
    assert any(ln.startswith("for ") for ln in lines) and any("break" in ln for ln in lines)
    rng = np.random.default_rng(3)
    for m in (0, 3, 6):
        ws = rng.normal(size=(6, 6))
        ws[0, 4] = -1.0  # the break at k = 4 (m = 6)
        want = ws.copy()
        out = _rows_kernel(want, 2, m)
        got = ws.copy()
        env = {"ws": got, "m": m, "T": got[3]}
        _scalars(env, lambda i: f"y{i}", ws[4, :2])
        _scalars(env, lambda i: f"w{i}", ws[5, :2])
        _run(lines + [f"res = {res.text}"], env)
        assert env["res"] == out
        assert np.array_equal(got, want)  # the mirror's stores, and no other
        assert [env["t0"], env["t1"]] == list(want[3, :2])


def _mirror_at_runtime_index(t, j):
    t[j] = 1.0


def _break_in_unrolled_loop(x):
    for i in range(2):
        if x[i] > 0.0:
            break


def _slice_at_runtime_bound(ws, k):
    return ws[0:k]


def test_rollout_constructs_it_does_not_take_are_refused():
    with pytest.raises(UnrollError, match=r"_mirror_at_runtime_index \(line \d+\): a store at "
                                          "a run-time index into a mirrored array"):
        unroll(_mirror_at_runtime_index, t=Scalars((2,), lambda i: f"t{i}", mirror="T"),
               j="j")
    with pytest.raises(UnrollError, match=r"_break_in_unrolled_loop \(line \d+\): a break in "
                                          "an unrolled loop"):
        unroll(_break_in_unrolled_loop, x=Array("x"))
    with pytest.raises(UnrollError, match=r"_slice_at_runtime_bound \(line \d+\): a slice at "
                                          "run-time bounds"):
        unroll(_slice_at_runtime_bound, ws=Array("ws"), k="k")
