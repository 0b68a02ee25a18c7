"""The generated kernels are the symbolic model's: regenerating gives the committed module,
and the generated joint grid equals the readable measure."""

import math

import numpy as np
import pytest

from passivearm.kernels.scratch import TRACE, TRACE_PLANAR, block_views, block_widths
from passivearm.model.planar import PlanarArm, paper_arm

ca = pytest.importorskip("casadi")


def test_regenerating_gives_the_committed_module():
    from passivearm.model.symbolic.generate import TARGET, generate

    assert TARGET.read_text() == generate(), (
        "src/passivearm/kernels/generated/planar.py is out of date: run "
        "python -m passivearm.model.symbolic.generate")


def test_split_of_the_symbolic_model_is_exact():
    """M(q) = M(0, q_2..), b = b(q_1 = 0, g = 0) + b(qd = 0) at random parameters (the
    identity the generated kernels rest on; the generator checks it too)."""
    from passivearm.model.symbolic.generate import _symbolic_pieces
    from passivearm.model.symbolic.model import planar_expressions

    for n in (2, 3):
        f = _symbolic_pieces(n)
        P = ca.SX.sym("P", n, 8)
        g = ca.SX.sym("g", 2)
        q = ca.SX.sym("q", n)
        qd = ca.SX.sym("qd", n)
        M, b, _ = planar_expressions(P, g, q, qd, coulomb=False)
        full = ca.Function("full", [P, g, q, qd], [M, b])
        rng = np.random.default_rng(n)
        for _ in range(10):
            Pv = rng.uniform(0.1, 2.0, (n, 8))
            gv, qv, qdv = rng.normal(size=2), rng.uniform(-4, 4, n), rng.normal(0, 3, n)
            Mf, bf = (np.array(x).reshape(-1) for x in full(Pv, gv, qv, qdv))
            Mu, bm = (np.array(x).reshape(-1) for x in f["mb"](Pv, qv, qdv))
            bg = np.array(f["grav"](Pv, gv, qv)).reshape(-1)
            Mfull = np.array(full(Pv, gv, qv, qdv)[0])
            iu = np.triu_indices(n)
            np.testing.assert_allclose(Mu, Mfull[iu], rtol=1e-13, atol=1e-13)
            np.testing.assert_allclose(bm + bg, bf, rtol=1e-13, atol=1e-12)
            assert Mf.size == n * n


def test_trig_shift_is_sin_and_cos_of_the_sum():
    """kernels.planar.trig_shift (the RK4 stages' sines, kernels/generated): sin and cos of
    x + d from those of x, to within a few ulp of libm's on both sides of the series'
    bound, and exactly (s, c) at d = 0."""
    from passivearm.kernels.planar import SHIFT_SERIES, trig_shift

    rng = np.random.default_rng(11)
    worst = 0.0
    for scale in (1e-9, 1e-4, 1e-2, SHIFT_SERIES, 0.5, 4.0):
        for _ in range(400):
            x, d = rng.uniform(-7.0, 7.0), rng.uniform(-scale, scale)
            s, c = trig_shift(math.sin(x), math.cos(x), d)
            worst = max(worst, abs(s - math.sin(x + d)), abs(c - math.cos(x + d)))
    assert worst < 1e-15
    for x in rng.uniform(-7.0, 7.0, 50):
        assert trig_shift(math.sin(x), math.cos(x), 0.0) == (math.sin(x), math.cos(x))
    # the series' bound is where both branches agree
    for d in (SHIFT_SERIES, -SHIFT_SERIES):
        s, c = trig_shift(0.0, 1.0, d)
        assert abs(s - math.sin(d)) <= 2e-17 and abs(c - math.cos(d)) <= 2.3e-16


def test_generated_pieces_read_only_the_sines_of_the_angles():
    """_mbsc/_gravsc take the sines and cosines of q in place of q (_scalar_function's
    trig): the same algorithm with sin(q_k) read from S_k, and a refusal where q is used
    otherwise."""
    from passivearm.model.symbolic.generate import _trig_inputs

    body = ["w0 = q[1]", "w1 = math.sin(w0)", "w0 = math.cos(w0)", "w2 = w1 * w0",
            "w0 = qd[0]", "w2 = w2 * w0"]
    assert _trig_inputs(body, "q") == ["w1 = S1", "w0 = C1", "w2 = w1 * w0", "w0 = qd[0]",
                                       "w2 = w2 * w0"]
    with pytest.raises(ValueError, match="other than through sin and cos"):
        _trig_inputs(["w0 = q[0]", "w1 = w0 * w0"], "q")
    with pytest.raises(ValueError, match="other than through sin and cos"):
        _trig_inputs(["w0 = q[0]", "M[0] = w0"], "q")


def _grid_cases():
    three = PlanarArm([1.0, 2.0, 0.7], [0.3, 0.4, 0.25], passive=[1], gravity=(0.0, -9.81))
    return [(paper_arm(), ["y"], None), (paper_arm(), ["x"], None),
            (paper_arm(), ["psi"], None), (three, ["x", "y"], [0.4]),
            (three, ["link3.angle", "y"], [-1.1])]


@pytest.mark.parametrize("arm,names,rest", _grid_cases())
def test_generated_grid_equals_the_readable_measure(arm, names, rest):
    from passivearm.control import singularity_measure
    from passivearm.control.fast import planar_plan
    from passivearm.control.law import measure_scales
    from passivearm.kernels.straight import fast_grid_kernels_for

    q1 = np.linspace(-np.pi, np.pi, 37)
    q2 = np.linspace(-3.0, 3.1, 29)
    plan = planar_plan(arm, arm.coordinates(names))
    rows, par = fast_grid_kernels_for(plan.n, plan.r)
    qrest = np.zeros(0) if rest is None else np.array(rest, float)
    for locked in (np.zeros(arm.n, bool), np.eye(arm.n, dtype=bool)[arm.actuation.passive[0]]):
        out = np.empty((q2.size, q1.size))
        coords = arm.coordinates(names)
        js = measure_scales(coords)
        par(plan.P, plan.kinds, plan.idx, plan.passive, locked, js, q1, np.sin(q1),
            np.cos(q1), q2, qrest, out, 3)
        for j in range(0, q2.size, 4):
            for i in range(0, q1.size, 3):
                q = np.concatenate([[q1[i], q2[j]], qrest])
                M, _ = arm.mass_and_bias(q, np.zeros(arm.n))
                _, Jy, _ = coords.evaluate(q, np.zeros(arm.n))
                mu = singularity_measure(M, Jy, passive=arm.actuation.passive, locked=locked,
                                         row_scale=js)
                assert out[j, i] == pytest.approx(mu, rel=1e-12, abs=1e-13)


def _python_loop(n, r, plain, tag):
    """The readable loop (kernels.rollout._planar_rollout_loop, behind its entry
    _planar_rollout_kernel) interpreted by Python (IEEE double arithmetic, as numba's
    without fastmath) around the compiled generated control
    period and RK4 (``plain``: their copies on M, b alone): compiling the loop too cost 50 s
    of the suite, and the generated loop's template is the same for every variant."""
    from passivearm.kernels import rollout as kr
    from passivearm.kernels import straight
    from passivearm.kernels.cache import copy_with_globals

    loop = copy_with_globals(
        kr._planar_rollout_loop, f"test_loop_on_arrays_{tag}",
        _CONTROL_STEP=straight._generated(f"control_step_n{n}r{r}", n, plain),
        _RK4_FIRST=straight._generated(f"rk4_first_n{n}", n, plain))
    return copy_with_globals(kr._planar_rollout_kernel, f"test_entry_{tag}",
                             _ROLLOUT_LOOP=loop)


def _same(x):
    """A copy with the same numba type (read-only stays read-only: a writable copy of the
    packed P, g, jscale would compile a second specialisation, 18 s)."""
    if not isinstance(x, np.ndarray):
        return x
    y = x.copy()
    y.flags.writeable = x.flags.writeable
    return y


def _kernel_args(ctrl, **kw):
    """The arguments rollout(ctrl, **kw) passes its kernel first (the state before the run),
    without the chunk bounds."""
    import passivearm.sim.rollout as ro
    from passivearm.errors import DynamicSingularityError, NonFiniteError, UnboundedTorqueError

    captured = {}
    orig = ro._Pack.kernel

    def spy(self, generated):
        k = orig(self, generated)

        def call(*args):
            if "args" not in captured:
                captured["args"] = tuple(_same(x) for x in args[:-2])
            return k(*args)
        return call

    ro._Pack.kernel = spy
    try:
        ro.rollout(ctrl, **kw)
    except (DynamicSingularityError, UnboundedTorqueError, NonFiniteError):
        pass  # a stop is a run too: compare it as well
    finally:
        ro._Pack.kernel = orig
    return captured["args"]


def test_plain_kernel_equals_the_full_one_where_it_applies():
    """The plain kernels (straight.plain_dynamics) are the full ones with ``_dyn_n<n>``
    replaced by ``_dyn_plain_n<n>`` (M and b alone), taken only on arms without gravity and
    Coulomb friction, where ``_dyn_plain_n<n>`` gives ``_dyn_n<n>``'s numbers bit for bit; the
    full ``_dyn_n2`` adds gravity and Coulomb friction as the readable model does. (The plain
    rollout itself is pinned to simulate in tests/test_compiled_paths.py; compiling the
    full loop as well cost 30 s of the suite.)"""
    import passivearm.sim.rollout as ro
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.kernels import straight
    from passivearm.kernels.generated import planar as gen

    rng = np.random.default_rng(5)
    for arm in (paper_arm(), PlanarArm([1.0, 0.8, 0.5], [0.3, 0.3, 0.2], passive=[1, 2])):
        n = arm.n
        pk = ro._pack(CouplingController(arm, ["y"], reference=Step([0.05])))
        P, g = arm.params, arm.gravity  # the arm's table as the record holds it
        assert pk.plain
        full, plain = getattr(gen, f"_dyn_n{n}"), getattr(gen, f"_dyn_plain_n{n}")
        for _ in range(50):
            x = tuple(rng.uniform(-3.0, 3.0, 2 * n))
            assert full(P, g, *x) == plain(P, g, *x)
        # the RK4 stages' form, at q + d from the sines and cosines of q (d = 0: exactly)
        full_sh, plain_sh = getattr(gen, f"_dynsh_n{n}"), getattr(gen, f"_dynsh_plain_n{n}")
        for _ in range(50):
            q, v = rng.uniform(-3.0, 3.0, n), rng.uniform(-3.0, 3.0, n)
            sc = (*map(math.sin, q), *map(math.cos, q))
            d = tuple(rng.uniform(-0.05, 0.05, n))
            assert (full_sh(P, g, *sc, *d, *v)
                    == plain_sh(P, g, *sc, *d, *v))
            assert (full_sh(P, g, *sc, *(0.0,) * n, *v)
                    == full(P, g, *q, *v))
        entry = straight.fast_rollout_kernel_for(n, 1, True).py_func
        kern = entry.__globals__["_ROLLOUT_LOOP"].py_func  # the loop behind the entry
        assert kern.__globals__[f"_dyn_n{n}"] is plain
        rk4 = kern.__globals__[f"_rk4s_n{n}"].py_func.__globals__
        assert rk4[f"_dynsh_n{n}"] is plain_sh
        assert rk4[f"_rk4s_more_n{n}"].py_func.__globals__[f"_dynsh_n{n}"] is plain_sh
    heavy = PlanarArm([1.0, 0.7], [0.3, 0.25], passive=[1], gravity=(0.0, -9.81),
                      viscous=[0.5, 0.2], coulomb=[0.3, 0.1], coulomb_velocity=[0.01, 0.0])
    pk = ro._pack(CouplingController(heavy, ["y"], reference=Step([0.05])))
    P, g = heavy.params, heavy.gravity
    assert not pk.plain and not straight.plain_dynamics(P, g)
    assert not ro._pack(CouplingController(paper_arm().replace(gravity=(0.0, -9.81)), ["y"],
                                           reference=Step([0.05]))).plain
    for _ in range(50):
        q, qd = rng.uniform(-3.0, 3.0, 2), rng.uniform(-3.0, 3.0, 2)
        M00, M01, M11, b0, b1 = gen._dyn_n2(P, g, *q, *qd)
        M, bias = heavy.mass_and_bias(q, qd)
        np.testing.assert_allclose([[M00, M01], [M01, M11]], M, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose([b0, b1], bias, rtol=1e-12, atol=1e-12)
        # the RK4 stages' form: from the sines and cosines, gravity included, and at q + d
        sc = (*map(math.sin, q), *map(math.cos, q))
        assert gen._dynsh_n2(P, g, *sc, 0.0, 0.0, *qd) == (
            M00, M01, M11, b0, b1)
        d = rng.uniform(-0.05, 0.05, 2)
        M, bias = heavy.mass_and_bias(q + d, qd)
        M00, M01, M11, b0, b1 = gen._dynsh_n2(P, g, *sc, *d, *qd)
        np.testing.assert_allclose([[M00, M01], [M01, M11]], M, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose([b0, b1], bias, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("case", ["paper_saturate", "locked_substeps"])
def test_generated_loop_is_the_readable_loop_on_the_same_pieces(case):
    """rollout_loop_n<n>r<r> (the loop with its state as scalars) gives bit for bit the run of
    the readable loop (kernels.rollout._planar_rollout_kernel, run by Python) on the same
    compiled generated control period and RK4: trajectories, metrics and the state it
    leaves, through the torque limit, the readable law's hand-over, a locked brake,
    substeps and a run split into chunks. (The paper's arm: these are the kernels
    rollout() compiles for it; the n = 3 ones take minutes to compile, and the loop is
    the same kernel unrolled for every n and r. Gravity and friction are in the generated
    pieces both loops share.)"""
    import passivearm.sim.rollout as ro
    from passivearm import CouplingController, PIDGains, SingularityPolicy, Step
    from passivearm.kernels import straight

    if case == "paper_saturate":
        arm = paper_arm(torque_limit=[3.0])
        ctrl = CouplingController(arm, ["y"], reference=Step([0.3]),
                                  policy=SingularityPolicy("saturate", threshold=0.2))
        q0, locked, nsub = arm.inverse_kinematics(0.4, 0.0), None, 1
    else:
        arm = paper_arm(torque_limit=[40.0])
        ctrl = CouplingController(arm, ["y"], reference=Step([0.3]),
                                  gains=PIDGains.critically_damped(8.0, 1, integral_limit=0.5),
                                  policy=SingularityPolicy("damped"))
        q0, locked, nsub = np.array([0.3, 1.2]), ["psi"], 3
    pk = ro._pack(ctrl)
    n, r = pk.n, pk.r
    new = straight.fast_rollout_kernel_for(n, r, pk.plain)
    tag = f"n{n}r{r}" + ("_plain" if pk.plain else "")
    old = _python_loop(n, r, pk.plain, tag)
    args = _kernel_args(ctrl, q0=q0, duration=1.2, substeps=nsub, locked=locked)
    runs = []
    for kern in (old, new):
        a = [_same(x) for x in args]
        status = [kern(*a, k0, k0 + 377) for k0 in range(0, args[9], 377)]
        runs.append((status, a))
    (s_old, a_old), (s_new, a_new) = runs
    assert s_old == s_new
    done = int(a_old[13][5])
    assert done > 300
    # the record (the integral and the reference inside), q, qd, the loop's state S, the
    # metrics, and every recorded signal of the trace block up to the last sample done
    for i in (0, 3, 4, 5, 13):
        np.testing.assert_array_equal(a_old[i], a_new[i], err_msg=str(i))
    widths = block_widths(TRACE, n, r, TRACE_PLANAR)
    old_t, new_t = block_views(a_old[12], args[9], widths), block_views(a_new[12], args[9],
                                                                        widths)
    for name, _ in widths:
        np.testing.assert_array_equal(old_t[name][:done], new_t[name][:done], err_msg=name)
    met = dict(zip(ro.METRICS, a_new[13], strict=True))
    assert met["peak_torque"] > 0
    if case == "paper_saturate":
        assert met["peak_torque"] == 3.0  # the limit was reached
        assert met["min_measure"] < 0.2  # below the threshold: the readable law's hand-over
