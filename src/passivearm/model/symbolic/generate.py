"""Generate the straight-line numba kernels of the planar family from the symbolic model.

    python -m passivearm.model.symbolic.generate           # (re)write the generated module
    python -m passivearm.model.symbolic.generate --check   # exit 1 if it is not up to date

writes ``src/passivearm/kernels/generated/planar.py`` (committed; a test regenerates it and
requires the identical text, so the kernels and the symbolic model are one formula).

What is generated, for n = 2 and 3 joints and every parameter table P (n, 8) and gravity g
(the parameters are symbols, so one compiled kernel serves every planar arm of n joints):

    _mb_n<n>(P, q.., qd..)     M (upper triangle, row-major) and b without gravity and without
                               the Coulomb term, at q_1 = 0: a planar arm's M and its
                               Coriolis/centrifugal and viscous terms do not depend on the
                               base angle (rotation about the base axis), so the code needs
                               only the sines and cosines of the relative angles
                               (the absolute angles' by the angle-addition formulas, so that
                               a control period takes one sine and cosine per joint)
    _grav_n<n>(P, g, q..)      the gravity term of b (b at qd = 0), absolute angles
    _tip_n<n>(P, q.., qd..)    tip position (2), its Jacobian (2 x n, row-major), Jdot qd (2)
    _solve_n<n>(A.., r..)      det A and A^-1 r of an n x n system, in closed form (adjugate)

    b = _mb (+ _grav where g != 0) + sum_i coulomb_friction_scalar(qd_i, F_i, v_i)

(:func:`passivearm.model.symbolic.model.planar_expressions`, the expressions of
:func:`~passivearm.model.symbolic.symbolic_arm`; the split b = b(q_1 = 0, g = 0) + b(qd = 0)
is exact and checked here at random states before anything is written). The compositions
(one control period: coordinates, eq (9), the stacked law; the RK4 step with brakes; the
singularity grid) are written for each (n, r) in scalar variables. Their formulas are the
kernels' own, unrolled from the kernels' source (:mod:`passivearm.model.symbolic.unroll`):
the grid's stacked rows and their scaling (kernels.law.build_stacked_n), the control
period's regular case of the law (kernels.law.regular_law_n: its rows solved unscaled by
the generated closed form, its torques, their bound and the "saturate" clip:
:func:`_regular_rows`), the coordinates (planar_coords_sc_n), the
brake-constrained solve (constrained_qdd_n), the RK4 step (kernels.dynamics._rk4_body_n,
with the generated dynamics bound in for its derivative: :func:`_rk4_pieces`), and the
rollout loop rollout_loop_n<n>r<r> (kernels.rollout.planar_rollout_loop: the reference,
the feed-forward switch, the engines' clip and the saturation flag, the peak torque, the
tracking error, the trajectory rows, the divergence stop, the loop's state; the per-period
loop kept a loop, its state held as scalars, its control step bound to the generated control
period and its RK4 to _rk4s_n<n>: :func:`_rollout_loop`). The glue around them (the control
period's loads and stores, the hand-over, the Python-call entries, the dynamics wrappers) is
written below as text. (Calling the
generic kernels on the generated M and b instead cost 1.29 to 2.24 times the generated
rollout's time, measured in one process.) They call the one copies of eq (9)
(:func:`passivearm.kernels.pid.pid_kernel`), the references and, for every case the
straight-line law does not take (|mu| below the threshold, a torque beyond the bound, a
non-finite result), the readable law kernel (:func:`passivearm.kernels.law.coupling_law_kernel_n`,
called, not inlined: ``coupling_law_call``; the cold path costs a call, and each generated
kernel compiles in a third of the time).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import casadi as ca
import numpy as np

from passivearm.kernels.control import planar_control_step
from passivearm.kernels.dynamics import (
    _planar_deriv_n,
    _rk4_body_n,
    constrained_qdd_n,
    planar_rk4_first,
    rk4_stage,
    rk4_update,
)
from passivearm.kernels.law import build_stacked_n, regular_law_n
from passivearm.kernels.limits import clip_value
from passivearm.kernels.linalg import solve_inplace_n
from passivearm.kernels.planar import (
    JOINT,
    LINK,
    TIP_X,
    TIP_Y,
    planar_coords_sc_n,
    planar_tip_sc_n,
)
from passivearm.kernels.reference import reference_kernel
from passivearm.kernels.rollout import loop_state_out, planar_rollout_loop
from passivearm.kernels.scratch import _P, _TAU, _TP
from passivearm.model.symbolic.emit import _lines
from passivearm.model.symbolic.model import planar_expressions, stacked_solve
from passivearm.model.symbolic.unroll import Array, Scalars, Tup, Value, expr_text, unroll

#: joint counts of the generated kernels
GENERATED_N = (2, 3)
TARGET = Path(__file__).resolve().parents[2] / "kernels" / "generated" / "planar.py"
COMMAND = "python -m passivearm.model.symbolic.generate"


_TRIG_IN = re.compile(r"^(w\d+) = (\w+)\[(\d+)\]$")
_TRIG_OP = re.compile(r"^(w\d+) = math\.(sin|cos)\((w\d+)\)$")
_WORK = re.compile(r"\bw\d+\b")


def _trig_inputs(body: list[str], trig: str) -> list[str]:
    """``body`` (lines of :func:`emit._lines`) with every sin/cos of an entry of the input
    ``trig`` read from the arguments S<k>/C<k> (:func:`_scalar_function`); ValueError if
    the entry is used otherwise."""
    held: dict[str, int] = {}  # work variable -> entry k of ``trig`` it holds
    out = []
    for ln in body:
        m = _TRIG_IN.match(ln)
        if m and m.group(2) == trig:
            held[m.group(1)] = int(m.group(3))
            continue
        m = _TRIG_OP.match(ln)
        if m and m.group(3) in held:
            k = held[m.group(3)]
            held.pop(m.group(1), None)
            out.append(f"{m.group(1)} = {'S' if m.group(2) == 'sin' else 'C'}{k}")
            continue
        lhs, _, rhs = ln.partition(" = ")
        if any(w in held for w in _WORK.findall(rhs)):
            raise ValueError(f"{trig} is used other than through sin and cos: {ln}")
        held.pop(lhs, None)
        out.append(ln)
    return out


def _scalar_function(fn: ca.Function, name: str, args: list[tuple[str, str]],
                     trig: str | None = None) -> str:
    """numba source of ``fn`` returning a flat tuple of its outputs (each row-major).

    args: per input of fn (name, mode): mode "matrix" reads ``name[row, col]``, "scalars"
    takes one argument ``<name><k>`` per entry (k row-major). ``trig``: the name of a
    "scalars" input (a column) that the expressions use only through sin and cos; the
    function takes ``S<k>``, ``C<k>`` (its entries' sines and cosines) in its place, and
    each ``sin(x_k)`` of the algorithm reads ``S<k>`` instead (the same operations
    otherwise: ``_mb_n<n>`` is ``_mbsc_n<n>`` on the sines and cosines of q)."""
    body, _ = _lines(fn, "python")
    shapes = {fn.name_in(i): (fn.size1_in(i), fn.size2_in(i)) for i in range(fn.n_in())}
    modes = dict(args)
    sig = []
    for nm, mode in args:
        if mode == "matrix":
            sig.append(nm)
        elif nm == trig:
            k = shapes[nm][0] * shapes[nm][1]
            sig += [f"S{i}" for i in range(k)] + [f"C{i}" for i in range(k)]
        else:
            sig += [f"{nm}{i}" for i in range(shapes[nm][0] * shapes[nm][1])]
    body = _trig_inputs(body, trig) if trig else body
    out_shape = [(fn.name_out(i), fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
    outs = {}
    lines = []
    pat_in = re.compile(r"^(w\d+) = (\w+)\[(\d+)\]$")
    pat_out = re.compile(r"^(\w+)\[(\d+)(?:, (\d+))?\] = (w\d+)$")
    for s in body:
        m = pat_out.match(s)
        if m and m.group(1) in {o[0] for o in out_shape}:
            o, r_, c_, w = m.group(1), int(m.group(2)), m.group(3), m.group(4)
            c_ = 0 if c_ is None else int(c_)
            cols = next(sh[2] for sh in out_shape if sh[0] == o)
            var = f"{o}_{r_ * cols + c_}"
            outs[var] = True
            lines.append(f"{var} = {w}")
            continue
        m = pat_in.match(s)
        if m and m.group(2) in modes:
            w, nm, nz = m.group(1), m.group(2), int(m.group(3))
            rows = shapes[nm][0]
            if modes[nm] == "matrix" and shapes[nm][1] == 1:
                lines.append(f"{w} = {nm}[{nz}]")
            elif modes[nm] == "matrix":
                lines.append(f"{w} = {nm}[{nz % rows}, {nz // rows}]")
            else:  # one argument per entry, row-major (CasADi's nz are column-major)
                lines.append(f"{w} = {nm}{(nz % rows) * shapes[nm][1] + nz // rows}")
            continue
        lines.append(s)
    ret = []
    for o, rows, cols in out_shape:
        ret += [f"{o}_{k}" for k in range(rows * cols)]
    missing = [v for v in ret if v not in outs]
    if missing:  # an output that is a structural zero is never written by the algorithm
        lines = [f"{v} = 0.0" for v in missing] + lines
    src = ["@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
           f"def {name}({', '.join(sig)}):"]
    src += [f"    {s}" for s in lines]
    src.append(f"    return ({', '.join(ret)},)")
    return "\n".join(src) + "\n"


def _upper(M, n):
    return ca.vertcat(*[M[i, j] for i in range(n) for j in range(i, n)])


def _symbolic_pieces(n: int):
    """casadi Functions of the module doc for n joints (and a self-check of the split)."""
    P = ca.SX.sym("P", n, 8)
    g = ca.SX.sym("g", 2)
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    M, b, tip = planar_expressions(P, g, q, qd, coulomb=False, angle_addition=True)
    zero = ca.SX.zeros(n, 1)
    M_rel = ca.substitute(M, q[0], ca.SX(0.0))
    b_rel = ca.substitute(ca.substitute(b, g, ca.SX.zeros(2, 1)), q[0], ca.SX(0.0))
    b_grav = ca.substitute(b, qd, zero)
    Jt = ca.jacobian(tip, q)
    at = ca.mtimes(ca.jacobian(ca.mtimes(Jt, qd), q), qd)
    # the split is exact: check it at random states before writing anything
    full = ca.Function("full", [P, g, q, qd], [M, b])
    split = ca.Function("split", [P, g, q, qd], [M_rel, b_rel + b_grav])
    rng = np.random.default_rng(0)
    for _ in range(20):
        Pv = rng.uniform(0.1, 2.0, (n, 8))
        x = [Pv, rng.normal(size=2), rng.uniform(-4, 4, n), rng.uniform(-5, 5, n)]
        A, B = full(*x)
        C, D = split(*x)
        assert float(ca.mmax(ca.fabs(A - C))) < 1e-12 and float(ca.mmax(ca.fabs(B - D))) < 1e-12
    cse = ca.cse
    fns = {
        "mb": ca.Function(f"mb{n}", [P, q, qd], cse([_upper(M_rel, n), b_rel]),
                          ["P", "q", "qd"], ["M", "b"]),
        "grav": ca.Function(f"grav{n}", [P, g, q], cse([b_grav]), ["P", "g", "q"], ["bg"]),
        "tip": ca.Function(f"tip{n}", [P, q, qd],
                           cse([ca.densify(tip), ca.densify(Jt), ca.densify(at)]),
                           ["P", "q", "qd"], ["p", "J", "a"]),
    }
    Jt0 = ca.substitute(Jt, q[0], ca.SX(0.0))
    fns["tipJ0"] = ca.Function(f"tipJ0{n}", [P, q], cse([ca.densify(Jt0)]), ["P", "q"], ["J"])
    fns["det"], fns["solve"] = stacked_solve(n)
    return fns


HEADER = '''"""GENERATED by `{command}` from the symbolic model
(passivearm.model.symbolic.model.planar_expressions); do not edit: edit the generator
(src/passivearm/model/symbolic/generate.py) and regenerate. tests/kernels/test_generated.py
checks that regenerating gives this file.

Straight-line kernels of planar arms with n = {ns} joints (any parameters), and the control
period and RK4 step composed from them for every number r of controlled coordinates (the
module doc of the generator says what each function is).
"""

# ruff: noqa
from __future__ import annotations

import math

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.errors import DynamicSingularityError, NonFiniteError, UnboundedTorqueError
from passivearm.kernels.friction import coulomb_friction_scalar
from passivearm.kernels.law import NONFINITE, OK, SATURATE, TORQUE, coupling_law_call
from passivearm.kernels.limits import clip_value
from passivearm.kernels.metrics import default_band, track_sample
from passivearm.kernels.planar import trig_shift
from passivearm.kernels.pid import pid_advance, pid_component, pid_kernel
from passivearm.kernels.reference import reference_kernel
from passivearm.kernels.rollout import loop_state_in, loop_state_out
from passivearm.kernels.record import (F_MU, F_SAT, F_TPREV, I_STATUS, control_views,
                                       fstart)
from passivearm.kernels.scratch import _A, _B, _P, _QDD, _RHS, _TAU, _TP, _YD, _YDD

NONFINITE_MESSAGE = ("the state is not finite, or too large for the model's terms (q or qd "
                     "holds NaN or inf, or M, b overflow at it)")
SINGULAR_MESSAGE = ("dynamic singularity: the measure is below the threshold under policy "
                    "'raise'; switch the controlled coordinate, plan around it, or choose "
                    "policy 'damped'")
TORQUE_MESSAGE = ("the coupling law demands a torque beyond the stated bound or not finite "
                  "(docs/method.md section 5) under policy 'raise'; plan around the "
                  "near-singular posture, bound the state (a velocity too large for the "
                  "model's terms), or choose policy 'damped' or 'saturate'")

'''


def _ind(lines, k=1):
    return ["    " * k + s if s else "" for s in lines]


def _sel(var, idx_expr, n, fmt):
    """lines: var = fmt(j) where j == idx_expr (a runtime index), as a conditional chain."""
    expr = fmt(n - 1)
    for j in range(n - 2, -1, -1):
        expr = f"({fmt(j)} if {idx_expr} == {j} else {expr})"
    return f"{var} = {expr}"


def _dynamics_template(n: int) -> str:
    """_dyn_n<n>: M (upper triangle) and b of the full model (gravity where g != 0, Coulomb
    where F != 0), and _cqdd_n<n>: qdd with brakes (locked rows are the identity's)."""
    qs = ", ".join(f"q{i}" for i in range(n))
    vs = ", ".join(f"qd{i}" for i in range(n))
    Ms = [f"M{i}{j}" for i in range(n) for j in range(i, n)]
    bs = [f"b{i}" for i in range(n)]
    R = range(n)
    sc = ", ".join([f"S{i}" for i in R] + [f"C{i}" for i in R])
    sins = ", ".join([f"math.sin(q{i})" for i in R] + [f"math.cos(q{i})" for i in R])
    # _mbsc_n<n>, _gravsc_n<n> on the sines and cosines of q (the generated pieces read them
    # as arguments, so that the RK4 stages may give them from the step's own: _rk4_template)
    L = ["@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
         f"def _mb_n{n}(P, {qs}, {vs}):",
         f"    \"\"\"_mbsc_n{n} at the joint angles q (q0 unused: M, b at q0 = 0).\"\"\"",
         f"    return _mbsc_n{n}(P, 0.0, "
         + ", ".join([f"math.sin(q{i})" for i in range(1, n)] + ["1.0"]
                     + [f"math.cos(q{i})" for i in range(1, n)]) + f", {vs})",
         "", "",
         "@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
         f"def _grav_n{n}(P, g, {qs}):",
         f"    \"\"\"_gravsc_n{n} at the joint angles q.\"\"\"",
         f"    return _gravsc_n{n}(P, g, {sins})",
         "", ""]
    def full_b(pre, sines):
        """b's gravity (where g != 0, after the lines ``pre``) and Coulomb terms, returned
        with M: the tail of the full model's pieces."""
        t = ["    if g[0] != 0.0 or g[1] != 0.0:"] + [f"        {ln}" for ln in pre]
        t.append(f"        {', '.join(f'g{i}' for i in R)}, = _gravsc_n{n}(P, g, {sines})")
        t += [f"        b{i} += g{i}" for i in R]
        for i in R:
            t += [f"    if P[{i}, 6] != 0.0:",
                  f"        b{i} += coulomb_friction_scalar(qd{i}, P[{i}, 6], P[{i}, 7])"]
        return t + [f"    return ({', '.join(Ms + bs)},)"]

    L += ["@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
          f"def _dynsc_n{n}(P, g, {sc}, {vs}):",
          "    \"\"\"M (upper triangle) and b of the full model; S_k, C_k = sin, cos q_k.\"\"\"",
          f"    {', '.join(Ms + bs)} = _mbsc_n{n}(P, {sc}, {vs})"]
    L += full_b([], sc)
    # the RK4 stages' (_rk4_template): at q + d from S, C = sin, cos q; the base angle's
    # shift only where gravity needs it, so that an arm's plain copy types no dead shift
    ds = ", ".join(f"d{i}" for i in R)
    rel = [f"s{i}, c{i} = trig_shift(S{i}, C{i}, d{i})" for i in range(1, n)]
    scr = ", ".join(["0.0"] + [f"s{i}" for i in range(1, n)] + ["1.0"]
                    + [f"c{i}" for i in range(1, n)])
    sca = ", ".join([f"s{i}" for i in R] + [f"c{i}" for i in R])
    L += ["", "", "@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
          f"def _dynsh_n{n}(P, g, {sc}, {ds}, {vs}):",
          f"    \"\"\"_dynsc_n{n} at q + d from S_k, C_k = sin, cos q_k (planar.trig_shift).\"\"\""]
    L += _ind(rel)
    L.append(f"    {', '.join(Ms + bs)} = _mbsc_n{n}(P, {scr}, {vs})")
    L += full_b(["s0, c0 = trig_shift(S0, C0, d0)"], sca)
    L += ["", "", "@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
          f"def _dynsh_plain_n{n}(P, g, {sc}, {ds}, {vs}):",
          f"    \"\"\"_dynsh_n{n} without gravity and Coulomb friction: M, b alone.\"\"\""]
    L += _ind(rel)
    L += [f"    return _mbsc_n{n}(P, {scr}, {vs})"]
    L += ["", "", "@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
          f"def _dyn_n{n}(P, g, {qs}, {vs}):",
          f"    \"\"\"_dynsc_n{n} at the joint angles q.\"\"\"",
          f"    return _dynsc_n{n}(P, g, {sins}, {vs})"]
    # the same on an arm without gravity and Coulomb friction (kernels/straight.py swaps it in)
    L += ["", "", "@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
          f"def _dyn_plain_n{n}(P, g, {qs}, {vs}):",
          f"    \"\"\"_dyn_n{n} of an arm without gravity and Coulomb friction (g = 0,",
          "    P[:, 6] = 0): M and b alone, the same numbers without a test in every call.\"\"\"",
          f"    return _mb_n{n}(P, {qs}, {vs})"]
    # constrained qdd: kernels.dynamics.constrained_qdd_n unrolled from its source (the
    # locked rows and columns the identity's: locked_system_n), its solve the closed form
    ls = ", ".join(f"l{i}" for i in range(n))
    ts = ", ".join(f"t{i}" for i in range(n))
    R = range(n)

    def solve(u, _n, A, x):
        args = [A.name(i, j) for i in R for j in R] + [x.name(i) for i in R]
        u.emit(f"_, {', '.join(x.name(i) for i in R)}, = _solve_n{n}({', '.join(args)})")

    lines, _ = unroll(
        constrained_qdd_n, hooks={solve_inplace_n: solve}, n=n,
        M=Scalars((n, n), lambda i, j: f"M{min(i, j)}{max(i, j)}"),
        b=Scalars((n,), lambda i: f"b{i}"), tau_full=Scalars((n,), lambda i: f"t{i}"),
        locked=Scalars((n,), lambda i: f"l{i}"), qdd=Scalars((n,), lambda i: f"x{i}"),
        A=Scalars((n, n), lambda i, j: f"a{i}{j}"))
    L += ["", "", "@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
          f"def _cqdd_n{n}({', '.join(Ms + bs)}, {ts}, {ls}):",
          "    \"\"\"M_ff qdd_f = tau_f - b_f, qdd_L = 0 (kernels.dynamics.constrained_qdd_n,"
          " unrolled).\"\"\""]
    L += _ind(lines + [f"return ({', '.join(f'x{i}' for i in R)},)"])
    return "\n".join(L) + "\n"


def _rk4_template(n: int) -> str:
    """_rk4s_n<n>: nsub RK4 steps of the state as scalars, kernels.dynamics._rk4_body_n
    unrolled from its source (:mod:`passivearm.model.symbolic.unroll`: the tableau, its
    stages' order, the first stage on the given M, b) with the generated dynamics bound in
    for its derivative and constrained solve; rk4_first_n<n>: the same with
    planar_rk4_first's interface (arrays in, q and qd updated in place).

    The bound pieces (:func:`_rk4_pieces`): a stage's state q + c kq
    (kernels.dynamics.rk4_stage, unrolled) is handed to the dynamics as the shift d = c kq of
    the step's q, whose sines and cosines are taken once per step; the dynamics at q + d take
    theirs by the angle-addition formulas (:func:`passivearm.kernels.planar.trig_shift`:
    the small-angle series of d, exact to rounding), so a step takes one sine and cosine per
    joint, not four (the stages' sines were on the period's critical path: the paper arm's
    rollout kernel 1.27 times as fast, measured in one process). M and b depend on the
    angles only through them."""
    R = range(n)
    Ms = [f"M{i}{j}" for i in R for j in range(i, n)]
    MB = ", ".join(Ms + [f"b{i}" for i in R])
    xs = ", ".join(f"x{i}" for i in R)
    vs = ", ".join(f"v{i}" for i in R)
    ts = ", ".join(f"t{i}" for i in R)
    ls = ", ".join(f"l{i}" for i in R)
    def body(nsub, have0):
        lines, _ = unroll(
            _rk4_body_n, hooks=_rk4_pieces(n), n=n, P=Array("P"), g=Array("g"),
            q=Scalars((n,), lambda i: f"x{i}"), qd=Scalars((n,), lambda i: f"v{i}"),
            tau_full=Scalars((n,), lambda i: f"t{i}"), locked=Scalars((n,), lambda i: f"l{i}"),
            h="h", nsub=nsub, ws=Scalars((2 * n + 14, n), lambda i, j: f"w{i}_{j}"),
            M0=Scalars((n, n), lambda i, j: f"M{min(i, j)}{max(i, j)}"),
            b0=Scalars((n,), lambda i: f"b{i}"), have0=have0)
        return lines

    # the first step on the given M, b (nsub = 1: straight-line, inlined), the others
    # (nsub > 1) in _rk4s_more_n<n>, called: numba types every inlined copy of M, b, and a
    # second copy of the stages here cost a third of the rollout's compile time (one loop
    # over the steps with the first stage's branch inside instead: 4 % of the nsub = 1
    # period). Both are _rk4_body_n's own steps.
    L = ["@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
         f"def _rk4s_n{n}(P, g, {xs}, {vs}, {ts}, {ls}, h, nsub, {MB}):",
         f"    \"\"\"nsub RK4 steps of h s from (q, qd) = ({xs}; {vs}) with the joint torques",
         f"    {ts} held and the brakes {ls}; {MB} = M, b at (q, qd) (the first",
         "    stage's). Returns (q, qd) at the end (kernels.dynamics._rk4_body_n, unrolled).\"\"\""]
    L += _ind(body(1, True) + [
        "if nsub > 1:",
        f"    {xs}, {vs}, = _rk4s_more_n{n}(P, g, {xs}, {vs}, {ts}, {ls}, h, nsub - 1)",
        f"return ({xs}, {vs},)"])
    L += ["", "", "@njit(cache=True, _nrt=False, error_model=\"numpy\")",
          f"def _rk4s_more_n{n}(P, g, {xs}, {vs}, {ts}, {ls}, h, nsub):",
          f"    \"\"\"_rk4s_n{n}'s steps after the first (nsub of them, each from its own M, b:",
          "    kernels.dynamics._rk4_body_n without the given M, b, unrolled).\"\"\""]
    L += _ind(body("nsub", False) + [f"return ({xs}, {vs},)"])
    L += ["", "", "@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
          f"def rk4_first_n{n}(P, g, q, qd, tau_full, locked, h, nsub, ws, Mq, bq):",
          f"    \"\"\"kernels.dynamics.planar_rk4_first for n = {n} (ws unused): nsub RK4 steps of",
          "    h s with tau_full held; Mq, bq = M, b at (q, qd) (the first stage's):",
          f"    _rk4s_n{n} on the arrays.\"\"\""]
    w = [f"{xs}, {vs}, = _rk4s_n{n}(P, g, " + ", ".join(f"q[{i}]" for i in R) + ", "
         + ", ".join(f"qd[{i}]" for i in R) + ", "
         + ", ".join(f"tau_full[{i}]" for i in R) + ", "
         + ", ".join(f"locked[{i}]" for i in R) + ", h, nsub, "
         + ", ".join([f"Mq[{i}, {j}]" for i in R for j in range(i, n)]
                     + [f"bq[{i}]" for i in R]) + ")"]
    for i in R:
        w += [f"q[{i}] = x{i}", f"qd[{i}] = v{i}"]
    L += _ind(w)
    return "\n".join(L) + "\n"


def _rk4_pieces(n: int) -> dict:
    """The hooks (:func:`passivearm.model.symbolic.unroll.unroll`) that bind the generated
    dynamics into kernels.dynamics._rk4_body_n (:func:`_rk4_template`): its derivative
    (_planar_deriv_n: M, b then the constrained qdd) and its solve on the given M, b
    (constrained_qdd_n) as the generated _dyn_n<n> / _dynsh_n<n> and _cqdd_n<n> on scalars,
    and its stages (rk4_stage, unrolled as written) recording the shift d = c kq that the
    next derivative takes with the step's sines and cosines."""
    R = range(n)
    mb = [f"m{i}{j}" for i in R for j in range(i, n)] + [f"bs{i}" for i in R]
    st: dict = {"shift": None, "sines": False}

    def cqdd(u, M, b, tau_full, locked, qdd):
        args = ([M.name(i, j) for i in R for j in range(i, n)] + [b.name(i) for i in R]
                + [tau_full.name(i) for i in R] + [locked.name(i) for i in R])
        u.emit(f"{', '.join(qdd.name(i) for i in R)}, = _cqdd_n{n}({', '.join(args)})")

    def solve(u, _n, M, b, tau_full, locked, qdd, _A):
        cqdd(u, M, b, tau_full, locked, qdd)

    def sines(u, q):
        if not st["sines"]:  # the step's sines, once, before the first stage that needs them
            u.emit(", ".join(f"S{i}, C{i}" for i in R) + " = "
                   + ", ".join(f"math.sin({q.name(i)}), math.cos({q.name(i)})" for i in R))
            st["sines"] = True

    def stage(u, c, q, qd, kq, kv, qt, vt):
        # the stage's angles q + c kq are never formed: the dynamics take the shift
        drop = Scalars(qt.shape, lambda *_: None)
        res = u.inline(rk4_stage, dict(c=c, q=q, qd=qd, kq=kq, kv=kv, qt=drop, vt=vt))
        sines(u, q)
        u.emit(f"{', '.join(f'd{i}' for i in R)}, = "
               + ", ".join(f"{expr_text(c)} * {kq.name(i)}" for i in R) + ",")
        st["shift"] = qt.name(0)
        return res

    def deriv(u, _n, P, g, q, qd, tau_full, locked, qdd, M, b, _A, _work):
        v = ", ".join(qd.name(i) for i in R)
        if st["shift"] is not None and q.name(0) == st["shift"]:  # a stage: at q + d
            u.emit(f"{', '.join(mb)}, = _dynsh_n{n}(P, g, "
                   + ", ".join([f"S{i}" for i in R] + [f"C{i}" for i in R]
                               + [f"d{i}" for i in R]) + f", {v})")
        elif u.branches:  # at the step's own q, in a branch: its own sines
            u.emit(f"{', '.join(mb)}, = _dyn_n{n}(P, g, "
                   + ", ".join(q.name(i) for i in R) + f", {v})")
        else:  # at the step's own q: the step's sines, shared with its stages (d = 0)
            sines(u, q)
            u.emit(f"{', '.join(mb)}, = _dynsh_n{n}(P, g, "
                   + ", ".join([f"S{i}" for i in R] + [f"C{i}" for i in R]
                               + ["0.0"] * n) + f", {v})")
        sym = Scalars((n, n), lambda i, j: f"m{min(i, j)}{max(i, j)}")
        cqdd(u, sym, Scalars((n,), lambda i: f"bs{i}"), tau_full, locked, qdd)

    def update(u, h, x, k1, k2, k3, k4):
        u.inline(rk4_update, dict(h=h, x=x, k1=k1, k2=k2, k3=k3, k4=k4))
        if x.name(0) == "x0":
            st["sines"] = False  # q moved: the next step takes its own

    return {constrained_qdd_n: solve, _planar_deriv_n: deriv, rk4_stage: stage,
            rk4_update: update}


def _coordinates(n: int, r: int) -> list[str]:
    """Lines of kernels.planar.planar_coords_sc_n unrolled from its source: y, J_y, Jdot_y qd
    of the r coordinates (kinds, idx read at run time; the kinds the generated kernels cover,
    kernels.straight.GENERATED_KINDS, so the others' branches are left out) into c<k>,
    J<k><i>, a<k>, the tip's
    position, Jacobian and Jdot qd being the generated tip's (tpx, tpy, tJ<a><i>, tax, tay,
    computed before: the tip kernel bound to them)."""
    def tip(u, *_):
        return None

    tp = ["tpx", "tpy"]
    ta = ["tax", "tay"]
    lines, _ = unroll(
        planar_coords_sc_n, hooks={planar_tip_sc_n: tip}, tag="k", n=n, P=Array("P"),
        kinds=Array("kinds", (r,), domain=frozenset((TIP_X, TIP_Y, JOINT, LINK))),
        idx=Array("idx"),
        s=Array("unused_sines"), c=Array("unused_cosines"),  # read by the tip kernel only
        q=Scalars((n,), lambda i: f"q{i}"), qd=Scalars((n,), lambda i: f"qd{i}"),
        p=Scalars((r,), lambda k: f"c{k}"), J=Scalars((r, n), lambda k, i: f"J{k}{i}"),
        a=Scalars((r,), lambda k: f"a{k}"), tip_p=Scalars((2,), lambda i: tp[i]),
        tip_J=Scalars((2, n), lambda a, i: f"tJ{a}{i}"), tip_a=Scalars((2,), lambda i: ta[i]))
    return lines


def _control_template(n: int, r: int, pid: bool = True, scalar: bool = False):
    """control_step_n<n>r<r>: kernels.control.planar_control_step's interface for n joints
    and r controlled coordinates of the kinds TIP_X, TIP_Y, JOINT, LINK (the tip's position,
    a joint, an absolute link angle); the outputs the rollout reads (M, b, y, tau, the tip)
    are left in ws as planar_control_step leaves them. ``pid=False``: law_n<n>r<r>,
    kernels.law.planar_law's interface (ydd given). ``scalar``: the same lines as the body of
    a loop (the rollout_loop_n<n>r<r> of :func:`_rollout_loop`) whose state is the scalars
    q<i>, qd<i>, finite: they leave mu, status, the torques tau<k> and M, b, the tip and the
    coordinates c<k> in locals (the rows the readable law needs still in ws); returns the
    list of lines."""
    R = range(n)
    qs = ", ".join(f"q{i}" for i in R)
    vs = ", ".join(f"qd{i}" for i in R)
    Ms = [f"M{i}{j}" for i in R for j in range(i, n)]
    bs = [f"b{i}" for i in R]

    def m(i, j):
        return f"M{min(i, j)}{max(i, j)}"

    if pid:
        L = ["@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
             f"def control_step_n{n}r{r}(C, t, q, qd, locked, Y, z, t_prev, saturated, ws):",
             f"    \"\"\"kernels.control.planar_control_step for n = {n}, r = {r} (coordinate"
             " kinds TIP_X, TIP_Y, JOINT, LINK).\"\"\"",
             "    (P, g, kinds, idx, active, passive, jscale, policy, threshold, damping,"
             " tau_max, kp, kv, ki, zlim, _, _, _, _, _) = C",
             "    y_d = Y[0]",
             "    yd_d = Y[1]",
             "    ydd_d = Y[2]"]
    else:
        L = ["@njit(cache=True, _nrt=False, error_model=\"numpy\", inline=\"always\")",
             f"def law_n{n}r{r}(P, g, kinds, idx, active, passive, locked, jscale, policy,"
             " threshold, damping, tau_max, q, qd, ydd, ws):",
             f"    \"\"\"kernels.law.planar_law for n = {n}, r = {r} (coordinate kinds TIP_X,"
             " TIP_Y, JOINT, LINK); ydd (r,) given.\"\"\""]
    B = [f"{qs}, = {', '.join(f'q[{i}]' for i in R)}",
         f"{vs}, = {', '.join(f'qd[{i}]' for i in R)}"]
    B.append("if not (" + " and ".join(f"math.isfinite(q{i}) and math.isfinite(qd{i})"
                                       for i in R) + "):")
    B.append("    return math.nan, NONFINITE")
    B.append(f"base = {3 * n + r + 2}")
    if scalar:
        B = []
    B.append(f"{', '.join(Ms + bs)}, = _dyn_n{n}(P, g, {qs}, {vs})")
    tipJ = [f"tJ{a}{i}" for a in range(2) for i in R]
    B.append(f"tpx, tpy, {', '.join(tipJ)}, tax, tay = _tip_n{n}(P, {qs}, {vs})")
    B += ["y = ws[base + _P]", "yd = ws[base + _YD]"]
    B += _coordinates(n, r)
    for k in range(r):
        B.append(f"y[{k}] = c{k}")
        s = f"J{k}0 * qd0"
        B.append(f"s = 0.0 + {s}")
        for i in range(1, n):
            B.append(f"s += J{k}{i} * qd{i}")
        B.append(f"yd{k} = s" if scalar else f"yd[{k}] = s")
    if scalar:  # eq (9) per component, on the scalars (kernels.pid: pid_kernel's parts)
        B.append("ydd = ws[base + _YDD]")
        B.append("dtp, adv = pid_advance(t, t_prev, saturated)")
        for k in range(r):
            B.append(f"z[{k}], ydd{k} = pid_component(kp[{k}], kv[{k}], ki[{k}], zlim[{k}], dtp,"
                     f" adv, y_d[{k}], yd_d[{k}], ydd_d[{k}], c{k}, yd{k}, z[{k}])")
    elif pid:
        B.append("ydd = ws[base + _YDD]")
        B.append("pid_kernel(kp, kv, ki, zlim, t, y_d, yd_d, ydd_d, y, yd, z, t_prev,"
                 " saturated, ydd)")
    # the regular case: kernels.law.regular_law_n unrolled from its source (the rows
    # unscaled, solved by the closed form _solve_n<n>, mu with one square root; its torques,
    # bound and "saturate" clip), after what the rollout reads from ws: M (rows 0..n-1), b,
    # the tip position
    for i in R:
        for j in R:
            B.append(f"ws[{i}, {j}] = {m(i, j)}")
    B.append("bb = ws[base + _B]")
    for i in R:
        B.append(f"bb[{i}] = b{i}")
    B.append("tp = ws[base + _TP]")
    B.append("tp[0] = tpx")
    B.append("tp[1] = tpy")
    B.append("tau = ws[base + _TAU]")
    B += _regular_rows(n, r, scalar)
    if scalar:
        B.append("if ok:")
        B.append("    status = OK")
        B.append("else:")
        C = _handover(n, r, "mu, status = ", [f"ydd[{k}] = ydd{k}" for k in range(r)])
        for k in range(r):
            C.append(f"tau{k} = tau[{k}]")
        B += _ind(C)
        return B
    B.append("if ok:")
    for k in range(r):
        B.append(f"    tau[{k}] = tau{k}")
    B.append("    qdd = ws[base + _QDD]")
    for i in R:
        B.append(f"    qdd[{i}] = x{i}")
    B.append("    return mu, OK")
    B += _handover(n, r, "return ")
    L += _ind(B)
    return "\n".join(L) + "\n"


def _regular_rows(n: int, r: int, scalar: bool) -> list[str]:
    """Lines of :func:`passivearm.kernels.law.regular_law_n` unrolled from its source
    (:mod:`passivearm.model.symbolic.unroll`) for n joints and r controlled rows: M as the
    locals M<i><j> (i <= j), b<i>, J_y as J<k><j>, Jdot_y qd as a<k>, ydd as ydd<k> (``scalar``)
    or the array ydd, the brakes l<i> (``scalar``) or the array locked; the rows into
    A<i><j>, solved in place in x<i> by the generated closed form _solve_n<n> (bound in for
    kernels.linalg.solve_inplace_n), the torques into tau<k> ("saturate": clip_value,
    called); they leave mu and ok (the case applies) in locals."""
    def m(i, j):
        return f"M{min(i, j)}{max(i, j)}"

    def solve(u, _n, A, x):
        args = [A.name(i, j) for i in range(n) for j in range(n)] + [x.name(i) for i in range(n)]
        u.emit(f"det, {', '.join(x.name(i) for i in range(n))}, = _solve_n{n}({', '.join(args)})")
        return Value("det")

    lines, res = unroll(
        regular_law_n, keep=(clip_value,), hooks={solve_inplace_n: solve}, tag="g", n=n,
        M=Scalars((n, n), m), b=Scalars((n,), lambda i: f"b{i}"),
        Jy=Scalars((r, n), lambda k, j: f"J{k}{j}"), ay=Scalars((r,), lambda k: f"a{k}"),
        ydd=Scalars((r,), lambda k: f"ydd{k}") if scalar else Array("ydd"),
        active=Array("active", (r,)), passive=Array("passive", (n - r,)),
        locked=Scalars((n,), lambda i: f"l{i}") if scalar else Array("locked"),
        jscale=Array("jscale"), policy="policy", threshold="threshold",
        tau_max=Array("tau_max"), tau=Scalars((r,), lambda k: f"tau{k}"),
        qdd=Scalars((n,), lambda i: f"x{i}"), A=Scalars((n, n), lambda i, j: f"A{i}{j}"))
    mu, ok = res.items
    return lines + [f"mu = {expr_text(mu)}", f"ok = {expr_text(ok)}"]


def _handover(n: int, r: int, lead: str, pre=()) -> list[str]:
    """Lines of every case the straight-line law does not take: the readable law kernel on
    the same M, b, J_y, Jdot_y qd (in ws; ``pre``: lines before J_y is filled), its
    (mu, status) after ``lead``."""
    L = [f"Jy = ws[{3 * n}:{3 * n + r}]", "ay = ws[base + _A]", *pre]
    for k in range(r):
        for j in range(n):
            L.append(f"Jy[{k}, {j}] = J{k}{j}")
        L.append(f"ay[{k}] = a{k}")
    L.append(f"{lead}coupling_law_call({n}, ws[0:{n}], bb, Jy, ay, ydd, active, passive,"
             " locked, jscale, policy, threshold, damping, tau_max, tau, ws[base + _QDD],"
             f" ws[{n}:{2 * n}], ws[{2 * n}:{3 * n}], ws[base + _RHS])")
    return L


def _rollout_loop(n: int, r: int) -> str:
    """rollout_loop_n<n>r<r>: kernels.rollout.planar_rollout_loop unrolled from its source
    (:mod:`passivearm.model.symbolic.unroll`; kernels.straight.fast_rollout_kernel_for gives
    it planar_rollout_kernel's entry, which unpacks the record) for n joints and r
    controlled rows, the per-period loop kept a run-time loop: the state q, qd, the brakes,
    the joint torques tau_full, the controlled coordinates and the tip held as scalars
    (q<i>, qd<i>, l<i>, j<i>, c<k>, tpx, tpy; the torques tau<k> also stored in ws), its
    control step bound to :func:`_control_template`'s lines (after the state's finiteness
    check that kernels.control.planar_control_step makes first) and its RK4 to _rk4s_n<n>
    (on the period's M, b); the reference, clip_value and loop_state_out are called."""
    R = range(n)
    base = 3 * n + r + 2
    views = ("P", "g", "kinds", "idx", "active", "passive", "jscale", "policy", "threshold",
             "damping", "tau_max", "kp", "kv", "ki", "zlim", "feedforward", "ref_kind", "R",
             "_", "_")
    shapes = {"kinds": (r,), "active": (r,), "passive": (n - r,), "tau_max": (r,)}
    traces = ("T_q", "T_qd", "T_tau", "T_mu", "T_y", "T_ref", "T_tip")
    q = Scalars((n,), lambda i: f"q{i}")
    qd = Scalars((n,), lambda i: f"qd{i}")
    MB = [f"M{i}{j}" for i in R for j in range(i, n)] + [f"b{i}" for i in R]

    def control(u, C, t, q, qd, locked, Y, z, t_prev, saturated, ws):
        u.emit(f"t = {expr_text(t)}")
        u.emit(f"t_prev = {expr_text(t_prev)}")
        u.emit(f"saturated = {expr_text(saturated)}")
        u.emit("if not (" + " and ".join(f"math.isfinite({q.name(i)}) and "
                                         f"math.isfinite({qd.name(i)})" for i in R) + "):")
        u.emit("    mu = math.nan")
        u.emit("    status = NONFINITE")
        u.emit("else:")
        for line in _ind(_control_template(n, r, scalar=True)):
            u.emit(line)
        return Tup((Value("mu"), Value("status")))

    def rk4(u, P, g, q, qd, tau_full, locked, h, nsub, _rk, _M, _b):
        state = [q.name(i) for i in R] + [qd.name(i) for i in R]
        args = ([expr_text(P), expr_text(g)] + state + [tau_full.name(i) for i in R]
                + [locked.name(i) for i in R] + [expr_text(h), expr_text(nsub)] + MB)
        u.emit(f"{', '.join(state)}, = _rk4s_n{n}({', '.join(args)})")

    body, status = unroll(
        planar_rollout_loop, keep=(reference_kernel, clip_value, loop_state_out),
        hooks={planar_control_step: control, planar_rk4_first: rk4}, tag="L",
        C=Tup(tuple(Array(v, shapes.get(v)) for v in views)),
        locked=Scalars((n,), lambda i: f"l{i}"), q=q, qd=qd, S=Array("S"),
        ws=Array("ws", rows=((base + _TAU, Scalars((r,), lambda k: f"tau{k}", mirror="tau")),
                             (base + _P, Scalars((r,), lambda k: f"c{k}")),
                             (base + _TP, Scalars((2,), lambda a: ("tpx", "tpy")[a])))),
        rk=Array("rk"), tau_full=Scalars((n,), lambda i: f"j{i}"),
        yref=Array("yref", rows=tuple((a, Array(v)) for a, v in
                                      enumerate(("y_d", "yd_d", "ydd_d")))),
        z=Array("z", (r,)), TV=Tup(tuple(Array(v) for v in traces)), dt="dt", nsub="nsub",
        N="N", band="band", bind={"keep": "keep"}, metrics=Array("metrics"), k0="k0", k1="k1")
    L = ["@njit(cache=True, _nrt=False, error_model=\"numpy\")",
         f"def rollout_loop_n{n}r{r}(C, locked, q, qd, S, ws, rk, tau_full, yref, z, TV, dt,"
         " nsub, N, band, keep, metrics, k0, k1):",
         f"    \"\"\"kernels.rollout.planar_rollout_loop for n = {n}, r = {r} (coordinate kinds"
         " TIP_X, TIP_Y, JOINT, LINK; rk unused).\"\"\""]
    B = [f"({', '.join(views)}) = C", f"{', '.join(traces)}, = TV",
         "y_d = yref[0]", "yd_d = yref[1]", "ydd_d = yref[2]", f"base = {base}",
         "tau = ws[base + _TAU]",
         f"{', '.join(f'q{i}' for i in R)}, = {', '.join(f'q[{i}]' for i in R)}",
         f"{', '.join(f'qd{i}' for i in R)}, = {', '.join(f'qd[{i}]' for i in R)}",
         f"{', '.join(f'l{i}' for i in R)}, = {', '.join(f'locked[{i}]' for i in R)}"]
    B += [f"j{i} = 0.0" for i in R]  # the torques' locals defined on every path
    B += body
    for i in R:
        B += [f"q[{i}] = q{i}", f"qd[{i}] = qd{i}"]
    B.append(f"return {expr_text(status)}")
    L += _ind(B)
    return "\n".join(L) + "\n"


def _call_template(n: int, r: int) -> str:
    """step_call_n<n>r<r>, law_call_n<n>r<r>: the kernels behind passivearm.control.compiled
    (called from Python: tuples of fresh floats out, errors raised in the kernel)."""
    R = range(n)
    tau = ", ".join(f"tau[{k}]" for k in range(r)) + ","
    qdd = ", ".join(f"qdd[{i}]" for i in R) + ","
    rows = 3 * n + r + 2 + 15
    unpack = ["C = control_views(F, I)",
              "(P, g, kinds, idx, active, passive, jscale, policy, threshold, damping,"
              " tau_max, kp, kv, ki, zlim, feedforward, ref_kind, R, yref, z) = C",
              "wo = I[I.shape[0] - 1]",
              f"ws = F[wo:wo + {rows * n}].reshape(({rows}, {n}))",
              f"locked = I[I.shape[0] - {n + 1}:I.shape[0] - 1]",
              f"base = {3 * n + r + 2}",
              "tau = ws[base + _TAU]",
              "qdd = ws[base + _QDD]"]
    L = ["@njit(cache=True, _nrt=False, error_model=\"numpy\")",
         f"def step_call_n{n}r{r}(F, I, t, q, qd):",
         f"    \"\"\"One control step (n = {n}, r = {r}) on the packed controller (F, I):"
         " the parameter record (kernels.record), then the workspace in F (at I[-1]) and the"
         " brake states in I[-1 - n:-1]; saturated (anti-windup) is the record's saturated"
         " != 0. Returns ((tau,) * r, mu).\"\"\""]
    B = unpack + [
        "y_d = yref[0]",
        "yd_d = yref[1]",
        "ydd_d = yref[2]",
        "reference_kernel(ref_kind, R, t, y_d, yd_d, ydd_d)",
        "if not feedforward:"] + [f"    ydd_d[{k}] = 0.0" for k in range(r)] + [
        f"mu, status = control_step_n{n}r{r}(C, t, q, qd, locked, yref, z,"
        " F[fstart(I, F_TPREV)], F[fstart(I, F_SAT)] != 0.0, ws)",
        "F[fstart(I, F_TPREV)] = t",
        "F[fstart(I, F_MU)] = mu",
        "I[I_STATUS] = status",
        "if status == NONFINITE:",
        "    raise NonFiniteError(NONFINITE_MESSAGE)",
        "if status == TORQUE:",
        "    raise UnboundedTorqueError(TORQUE_MESSAGE)",
        "if status != OK:",
        "    raise DynamicSingularityError(SINGULAR_MESSAGE)",
        # never hand out a non-finite value (terms that overflow at a finite state; the C
        # backend's extension makes the same test)
        "if not (" + " and ".join(f"math.isfinite(tau[{k}])" for k in range(r))
        + " and math.isfinite(mu)):",
        "    raise NonFiniteError(NONFINITE_MESSAGE)",
        f"return ({tau}), mu"]
    L += _ind(B)
    L += ["", "", "@njit(cache=True, _nrt=False, error_model=\"numpy\")",
          f"def law_call_n{n}r{r}(F, I, q, qd, ydd):",
          f"    \"\"\"The law (n = {n}, r = {r}) at (q, qd, ydd) on the packed controller (F, I):"
          " ((tau,) * r, (qdd,) * n, mu).\"\"\""]
    B = unpack + [
        f"mu, status = law_n{n}r{r}(P, g, kinds, idx, active, passive, locked, jscale,"
        " policy, threshold, damping, tau_max, q, qd, ydd, ws)",
        "if status == NONFINITE:",
        "    raise NonFiniteError(NONFINITE_MESSAGE)",
        "if status == TORQUE:",
        "    raise UnboundedTorqueError(TORQUE_MESSAGE)",
        "if status != OK:",
        "    raise DynamicSingularityError(SINGULAR_MESSAGE)",
        "if not (" + " and ".join([f"math.isfinite(tau[{k}])" for k in range(r)]
                                  + [f"math.isfinite(qdd[{i}])" for i in range(n)])
        + " and math.isfinite(mu)):",
        "    raise NonFiniteError(NONFINITE_MESSAGE)",
        f"return ({tau}), ({qdd}), mu"]
    L += _ind(B)
    return "\n".join(L) + "\n"


def _stacked_rows(n: int, npas: int, r: int, offset: int = 0, rhs: bool = False,
                  J=lambda k, j: f"J{k}_{j}", ydd=None, locked=None) -> list[str]:
    """Lines of :func:`passivearm.kernels.law.build_stacked_n` unrolled from its source
    (:mod:`passivearm.model.symbolic.unroll`) for n joints, ``npas`` passive rows (M as the
    locals M<i><j>, i <= j; the brakes ``locked``, the rows ``passive`` read at run time) and
    r controlled rows (J_y as J<k>_<j>, Jdot_y qd as a<k>, ydd as ydd<k>, the scales
    ``jscale``): the row-scaled matrix into A<row><j> (controlled rows from row ``offset``)
    and, with ``rhs``, the right-hand side into h<row>."""
    def m(i, j):
        return f"M{min(i, j)}{max(i, j)}"

    lines, _ = unroll(
        build_stacked_n, tag="s", n=n, M=Scalars((n, n), m),
        b=Scalars((n,), lambda i: f"b{i}"),
        Jy=Scalars((r, n), J), ay=Scalars((r,), lambda k: f"a{k}"),
        ydd=ydd or Scalars((r,), lambda k: f"ydd{k}"), passive=Array("passive", (npas,)),
        locked=locked or Array("locked"), jscale=Array("jscale"),
        A=Scalars((n, n), lambda i, j: f"A{i + offset}{j}"),
        rhs=Scalars((n,), lambda i: f"h{i + offset}"), with_rhs=rhs)
    return lines


def _grid_template(n: int, r: int) -> str:
    """grid_rows_n<n>r<r>: rows j0..j1 of the joint grid mu(q1[i], q2[j], *qrest) (kernels.batch
    measure_grid_kernel's rows). M and the tip Jacobian at q_1 = 0 once per row (neither M nor
    the Jacobian's length depends on the base angle; the tip Jacobian turns with it:
    J(q) = R(q_1) J(0, q_2, ..)), so per point the controlled rows are a rotation by the
    tabulated sin, cos q_1 (tip x/y) or constant (joint, link angle)."""
    R = range(n)
    npas = n - r
    rest = [f"qrest[{k}]" for k in range(n - 2)]
    Ms = [f"M{i}{j}" for i in R for j in range(i, n)]
    L = ["@njit(cache=True, _nrt=False, error_model=\"numpy\")",
         f"def grid_rows_n{n}r{r}(P, kinds, idx, passive, locked, jscale, q1, s1, c1, q2,"
         " qrest, out, j0, j1):",
         f"    \"\"\"Rows j0..j1 of the joint grid (n = {n}, r = {r}; the generator's"
         " _grid_template).\"\"\""]
    qb = ", ".join(["0.0", "q2[j]"] + rest)
    B = ["for j in range(j0, j1):",
         f"    {', '.join(Ms + [f'b{i}' for i in R])}, = _mb_n{n}(P, {qb}, "
         f"{', '.join(['0.0'] * n)})",
         f"    {', '.join(f'Jx{i}' for i in R)}, {', '.join(f'Jy{i}' for i in R)}, = "
         f"_tipJ0_n{n}(P, {qb})"]
    # the passive rows once per row of the grid, the controlled rows per point: both the
    # row scaling of kernels.law.build_stacked_n, unrolled from its source (_stacked_rows)
    B += _ind(_stacked_rows(n, npas, 0), 1)
    for k in range(r):  # the constant rows (joint, link angle) and the row kinds
        B += [f"    kind{k} = kinds[{k}]", f"    jk = idx[{k}]"]
        for jj in R:
            B.append(f"    C{k}{jj} = (1.0 if jk == {jj} else 0.0) if kind{k} == 4 else "
                     f"(1.0 if {jj} <= jk else 0.0)")
    B.append("    for i in range(q1.shape[0]):")
    B += ["        s = s1[i]", "        c = c1[i]"]
    for k in range(r):
        B.append(f"        if kind{k} == 0:")
        for jj in R:
            B.append(f"            J{k}_{jj} = c * Jx{jj} - s * Jy{jj}")
        B.append(f"        elif kind{k} == 1:")
        for jj in R:
            B.append(f"            J{k}_{jj} = s * Jx{jj} + c * Jy{jj}")
        B.append("        else:")
        for jj in R:
            B.append(f"            J{k}_{jj} = C{k}{jj}")
    B += _ind(_stacked_rows(n, 0, r, offset=npas), 2)
    B.append(f"        out[j, i] = _det_n{n}({', '.join(f'A{i}{j}' for i in R for j in R)})[0]")
    L += _ind(B)
    return "\n".join(L) + "\n"


def generate() -> str:
    """The text of the generated module (module doc)."""
    parts = [HEADER.format(command=COMMAND, ns=", ".join(map(str, GENERATED_N)))]
    for n in GENERATED_N:
        fns = _symbolic_pieces(n)
        parts.append(f"# -- n = {n}: generated from the symbolic model " + "-" * 40 + "\n")
        parts.append(_scalar_function(fns["mb"], f"_mbsc_n{n}",
                                      [("P", "matrix"), ("q", "scalars"), ("qd", "scalars")],
                                      trig="q"))
        parts.append(_scalar_function(fns["grav"], f"_gravsc_n{n}",
                                      [("P", "matrix"), ("g", "matrix"), ("q", "scalars")],
                                      trig="q"))
        parts.append(_scalar_function(fns["tip"], f"_tip_n{n}",
                                      [("P", "matrix"), ("q", "scalars"), ("qd", "scalars")]))
        parts.append(_scalar_function(fns["solve"], f"_solve_n{n}",
                                      [("A", "scalars"), ("r", "scalars")]))
        parts.append(_scalar_function(fns["tipJ0"], f"_tipJ0_n{n}",
                                      [("P", "matrix"), ("q", "scalars")]))
        parts.append(_scalar_function(fns["det"], f"_det_n{n}", [("A", "scalars")]))
        parts.append(f"# -- n = {n}: compositions (templates of the generator) " + "-" * 30
                     + "\n")
        parts.append(_dynamics_template(n))
        parts.append(_rk4_template(n))
        for r in range(1, n + 1):
            parts.append(_control_template(n, r))
            parts.append(_control_template(n, r, pid=False))
            parts.append(_rollout_loop(n, r))
            parts.append(_call_template(n, r))
            parts.append(_grid_template(n, r))
    text = "\n\n".join(p.rstrip("\n") + "\n" for p in parts)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if the committed module differs from a fresh generation")
    ap.add_argument("--out", default=str(TARGET), help="file to write")
    a = ap.parse_args(argv)
    text = generate()
    out = Path(a.out)
    if a.check:
        same = out.exists() and out.read_text() == text
        print(f"{out}: {'up to date' if same else 'OUT OF DATE: run ' + COMMAND}")
        return 0 if same else 1
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
