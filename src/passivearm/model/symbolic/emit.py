"""Straight-line code from a CasADi SX function: C (for passivearm.codegen) and Python (for
numba kernels), instruction by instruction, so both are the same formula.

A function f(x_0, ..., x_m) -> (o_0, ..., o_k) with dense vector inputs and dense outputs
becomes, per instruction of its algorithm (``f.instruction_id(i)``), one assignment to a
work variable ``w<j>``. Outputs are written row-major: a (rows, cols) output ``o`` gets
``o[r * cols + c]`` in C and ``o[r, c]`` in Python (``o[r]`` for a column), or
``o[r * cols + c]`` in Python too with ``flat=True`` (every argument a pointer or flat
buffer: numba's ``cfunc`` on ``CPointer(float64)`` arguments).

Only sin, cos, sqrt, fabs and arithmetic are emitted for C; ``sign``, ``fmin``, ``fmax``,
comparisons and ``if_else`` become conditional expressions, ``tanh`` and ``atan2`` the
helpers ``<prefix>_tanh``, ``<prefix>_atan2`` of the C template (sums and products only).
Any other operation raises :class:`~passivearm.errors.UnsupportedArmError` naming it.
"""

from __future__ import annotations

import re

import casadi as ca

from passivearm.errors import UnsupportedArmError

_OPS = {getattr(ca, k): k[3:] for k in dir(ca) if k.startswith("OP_")}
_BIN = {"ADD": "+", "SUB": "-", "MUL": "*", "DIV": "/"}
_CMP = {"LT": "<", "LE": "<=", "EQ": "==", "NE": "!="}


def _c_const(v: float) -> str:
    if v != v or v in (float("inf"), float("-inf")):
        raise UnsupportedArmError(f"non-finite constant {v} in the symbolic model")
    s = repr(float(v))
    return f"PA_K({s})"


def _lines(fn: ca.Function, lang: str, prefix: str = "pa", flat: bool = False, trig=None):
    """Statements of ``fn``'s algorithm (module doc); ``trig`` maps the index of a SIN or COS
    instruction to the expression that stands for it (:func:`_trig_lanes`)."""
    names_in = [fn.name_in(i) for i in range(fn.n_in())]
    names_out = [fn.name_out(i) for i in range(fn.n_out())]
    shapes = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
    for i in range(fn.n_out()):
        if fn.nnz_out(i) != shapes[i][0] * shapes[i][1]:
            raise ValueError(f"output {names_out[i]} is not dense; densify it")
    out = []
    used = set()
    for k in range(fn.n_instructions()):
        op = _OPS.get(fn.instruction_id(k), str(fn.instruction_id(k)))
        i_in = fn.instruction_input(k)
        i_out = fn.instruction_output(k)
        if op == "OUTPUT":
            o, nz = i_out
            rows, cols = shapes[o]
            r, c = nz % rows, nz // rows
            if lang == "c" or flat:
                tgt = f"{names_out[o]}[{r * cols + c}]"
            else:
                tgt = f"{names_out[o]}[{r}, {c}]" if cols > 1 else f"{names_out[o]}[{r}]"
            out.append(f"{tgt} = w{i_in[0]}")
            continue
        w = f"w{i_out[0]}"
        used.add(i_out[0])
        a = [f"w{j}" for j in i_in]
        if op == "INPUT":
            expr = f"{names_in[i_in[0]]}[{i_in[1]}]"
        elif op == "CONST":
            v = float(fn.instruction_constant(k))
            expr = _c_const(v) if lang == "c" else repr(v)
        elif op in _BIN:
            expr = f"{a[0]} {_BIN[op]} {a[1]}"
        elif op == "NEG":
            expr = f"-{a[0]}"
        elif op == "SQ":
            expr = f"{a[0]} * {a[0]}"
        elif op == "TWICE":
            expr = f"{a[0]} + {a[0]}"
        elif op == "INV":
            expr = f"{'PA_K(1.0)' if lang == 'c' else '1.0'} / {a[0]}"
        elif op == "ASSIGN":
            expr = a[0]
        elif trig and k in trig:
            expr = trig[k]
        elif op in ("SIN", "COS", "SQRT", "FABS"):
            if lang == "c":
                expr = f"PA_{op}({a[0]})"
            else:
                fname = {"FABS": "abs"}.get(op, "math." + op.lower())
                expr = f"{fname}({a[0]})"
        elif op == "SIGN":
            expr = (f"(({a[0]} > 0) - ({a[0]} < 0))" if lang == "c" else
                    f"(1.0 if {a[0]} > 0.0 else (-1.0 if {a[0]} < 0.0 else 0.0))")
        elif op in ("FMIN", "FMAX"):
            cmp_ = "<" if op == "FMIN" else ">"
            expr = (f"({a[0]} {cmp_} {a[1]} ? {a[0]} : {a[1]})" if lang == "c" else
                    f"({a[0]} if {a[0]} {cmp_} {a[1]} else {a[1]})")
        elif op in _CMP:
            expr = (f"(pa_real)({a[0]} {_CMP[op]} {a[1]})" if lang == "c" else
                    f"(1.0 if {a[0]} {_CMP[op]} {a[1]} else 0.0)")
        elif op == "IF_ELSE_ZERO":
            expr = (f"({a[0]} != 0 ? {a[1]} : 0)" if lang == "c" else
                    f"({a[1]} if {a[0]} != 0.0 else 0.0)")
        elif op == "TANH":
            expr = f"{prefix}_tanh({a[0]})" if lang == "c" else f"math.tanh({a[0]})"
        elif op == "ATAN2":
            expr = (f"{prefix}_atan2({a[0]}, {a[1]})" if lang == "c" else
                    f"math.atan2({a[0]}, {a[1]})")
        else:
            raise UnsupportedArmError(f"operation {op} of the symbolic model has no code "
                                      "generator")
        out.append(f"{w} = {expr}")
    return out, sorted(used)


def emit_c(fn: ca.Function, name: str, *, prefix: str = "pa") -> str:
    """A C99 function ``static void <name>(const pa_real *in0, ..., pa_real *out0, ...)``
    (argument names those of ``fn``); ``pa_real``, ``PA_K``, ``PA_SIN``, ``PA_COS``,
    ``PA_SQRT``, ``PA_FABS`` and ``<prefix>_tanh`` come from the including file."""
    body, used = _lines(fn, "c", prefix)
    args = [f"const pa_real *{fn.name_in(i)}" for i in range(fn.n_in())]
    args += [f"pa_real *{fn.name_out(i)}" for i in range(fn.n_out())]
    decl = []
    for i in range(0, len(used), 12):
        decl.append("    pa_real " + ", ".join(f"w{j}" for j in used[i:i + 12]) + ";")
    lines = [f"static void {name}({', '.join(args)})", "{"] + decl
    # an input the expressions do not need (the velocities of a one-joint arm without
    # friction) is still a parameter: cast to void, so -Wextra -Werror does not refuse it
    for i in range(fn.n_in()):
        nm = fn.name_in(i)
        if not any(f"{nm}[" in s for s in body):
            lines.append(f"    (void){nm};")
    lines += [f"    {s};" for s in body] + ["}"]
    return "\n".join(lines) + "\n"


_WREF = re.compile(r"\bw(\d+)\b")
#: the deepest expression :func:`_fold_single_use` builds (Python's parser nests about 200)
_MAX_DEPTH = 16


def _fold_single_use(body):
    """The statements with every work value used once written into the expression that uses
    it (the same operations in the same order, so the same numbers): fewer statements for
    numba to compile (its passes cost about a millisecond a statement). Values are renamed
    v<k> (one name per definition: CasADi reuses its work slots)."""
    stmts = [line.split(" = ", 1) for line in body]
    cur: dict[str, int] = {}
    refs: list[list[int]] = []
    uses: dict[int, int] = {}
    for k, (lhs, expr) in enumerate(stmts):
        ids = [cur[m.group(0)] for m in _WREF.finditer(expr)]
        refs.append(ids)
        for d in ids:
            uses[d] = uses.get(d, 0) + 1
        if _WREF.fullmatch(lhs):
            cur[lhs] = k
    text: dict[int, str] = {}
    depth: dict[int, int] = {}
    out = []
    for k, (lhs, expr) in enumerate(stmts):
        it = iter(refs[k])
        dk = 0

        def sub(_m, it=it):
            nonlocal dk
            d = next(it)
            if d in text:
                dk = max(dk, depth[d])
                return f"({text.pop(d)})"
            return f"v{d}"

        expr = _WREF.sub(sub, expr)
        if not _WREF.fullmatch(lhs):  # an output
            out.append(f"{lhs} = {expr}")
        elif uses.get(k, 0) == 1 and dk < _MAX_DEPTH:
            text[k], depth[k] = expr, dk + 1
        else:
            out.append(f"v{k} = {expr}")
    return out


_PURE = {"ADD": "+", "SUB": "-", "MUL": "*", "DIV": "/"}


def _trig_lanes(fn: ca.Function, lanes: int):
    """(prologue, trig) batching ``fn``'s sines and cosines into calls of
    ``sincos_lanes`` (passivearm.kernels.vecmath), ``lanes`` angles a call: every angle
    that is a sum, difference, product or quotient of inputs and constants (a joint's
    q_i - q_ref) is computed first, the prologue's ``_sc<c> = sincos_lanes((...))`` takes
    them (0.0 in the unused lanes), and ``trig`` maps each SIN/COS instruction on one of them
    to its lane ``_sc<c>[j]`` (cos: ``[lanes + j]``). The angle's expression is the
    instructions' own, so it is the same number. No batching (({}, [])) below two angles."""
    names_in = [fn.name_in(i) for i in range(fn.n_in())]
    pure: dict[int, str] = {}  # work slot -> its value as an expression of inputs, constants
    angles: list[str] = []
    uses: dict[int, tuple[int, bool]] = {}
    for k in range(fn.n_instructions()):
        op = _OPS.get(fn.instruction_id(k), "")
        i_in, i_out = fn.instruction_input(k), fn.instruction_output(k)
        if op == "OUTPUT":
            continue
        text = None
        if op == "INPUT":
            text = f"{names_in[i_in[0]]}[{i_in[1]}]"
        elif op == "CONST":
            text = repr(float(fn.instruction_constant(k)))
        elif op in _PURE and all(j in pure for j in i_in):
            text = f"({pure[i_in[0]]} {_PURE[op]} {pure[i_in[1]]})"
        elif op == "NEG" and i_in[0] in pure:
            text = f"(-{pure[i_in[0]]})"
        elif op in ("SIN", "COS") and i_in[0] in pure:
            a = pure[i_in[0]]
            if a not in angles:
                angles.append(a)
            uses[k] = (angles.index(a), op == "COS")
        if text is None:
            pure.pop(i_out[0], None)
        else:
            pure[i_out[0]] = text
    if len(angles) < 2 or lanes < 1:
        return [], {}
    prologue = []
    for c in range(0, len(angles), lanes):
        chunk = angles[c:c + lanes] + ["0.0"] * (lanes - len(angles[c:c + lanes]))
        prologue.append(f"_sc{c // lanes} = sincos_lanes(({', '.join(chunk)},))")
    trig = {k: f"_sc{a // lanes}[{(lanes if cos else 0) + a % lanes}]"
            for k, (a, cos) in uses.items()}
    return prologue, trig


def emit_python(fn: ca.Function, name: str, *, flat: bool = False, lanes: int = 0) -> str:
    """A Python function ``def <name>(in0, ..., out0, ...)`` filling the (numpy) outputs
    in place, for ``numba.njit`` (with ``flat``: flat row-major buffers or pointers, for
    ``numba.cfunc``); needs ``import math`` in its module. A work value used once is written
    into the expression that uses it (:func:`_fold_single_use`). With ``lanes`` > 0 the
    sines and cosines of the angles that are expressions of the inputs are taken ``lanes``
    at a time by ``sincos_lanes`` (:func:`_trig_lanes`; the module must import it from
    passivearm.kernels.vecmath, whose LANES ``lanes`` must be)."""
    prologue, trig = _trig_lanes(fn, lanes) if lanes else ([], {})
    body, _ = _lines(fn, "python", flat=flat, trig=trig)
    body = _fold_single_use(prologue + body)
    args = [fn.name_in(i) for i in range(fn.n_in())] + [fn.name_out(i)
                                                          for i in range(fn.n_out())]
    return "\n".join([f"def {name}({', '.join(args)}):"] + [f"    {s}" for s in body]) + "\n"
