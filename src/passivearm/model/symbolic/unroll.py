"""Straight-line numba source from a kernel's own source: the kernel specialised on fixed
sizes, its loops unrolled and its small arrays held as scalars.

    lines, result = unroll(build_stacked_n, n=2, M=Scalars((2, 2), name), ...,
                           with_rhs=False)

The kernel's Python source (``kernel.py_func``, the function numba compiles) is parsed and
evaluated partly: every argument is a compile-time constant (an int, a bool: ``n``,
``with_rhs``), a small array held as scalars (:class:`Scalars`: ``M[i, j]`` at constant
indices is the local ``name(i, j)``), an array kept as an array (:class:`Array`: ``passive``,
read at run time) or a run-time scalar (:class:`Value`: its expression). Then

    for i in range(<constant>)    is unrolled, the loop variable a constant in each copy;
    for k in range(<run-time>)    stays a loop (its ``break``: the only one taken; the
                                  rollout's per-period loop);
    if <constant>:                keeps the branch taken (``with_rhs``, ``if locked[...]`` is
                                  kept as a run-time branch);
    x = e, x += e                 a float or bool local is a run-time local (renamed per
                                  inlined call: ``x_<k>``); an int one that is constant stays
                                  a constant (``npas = passive.shape[0]``);
    A[i, j] = e                   a store into the scalar ``name(i, j)``; at a run-time index
                                  (``A[r, pj]``), a store into each element it may be,
                                  ``a = e if pj == j else a``; a read at a run-time index is
                                  the chain ``(a0 if pj == 0 else a1)``; an array
                                  bound with ``mirror`` also stores into that array
                                  (``tau[k] = tau<k>``: readers outside the lines);
    ws[k], ws[k, j], ws[a:b]      a row of an :class:`Array` bound in ``rows`` is that value
                                  (a row the caller holds as scalars), a slice at constant
                                  bounds the array of that expression;
    f(...)                        a kernel of this package is inlined the same way (its
                                  ``return`` at the end, or in an ``if`` that closes the rest);
                                  ``math.*``, ``abs``, ``min``, ``max``, ``int`` are written
                                  as calls; a run-time argument the kernel reassigns in a
                                  branch or a loop is copied into its own local first.

Constants are folded with Python's float arithmetic (IEEE double, as numba's without
fastmath), so the lines do the kernel's floating-point operations in the kernel's order:
the same numbers. Anything else (a ``while``, an early ``return`` inside a loop, a slice
at run-time bounds, a ``break`` in an unrolled loop, a store at a run-time index into a
mirrored array) raises :class:`UnrollError` naming the kernel and the line: the
generator's defect, a kernel grew a construct this reader does not take.
(``passivearm.csource.pyc`` translates the same subset of kernels to C.)
"""

from __future__ import annotations

import ast
import inspect
import itertools
import math
import operator
import re
import textwrap
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NoReturn

from passivearm.errors import PassiveArmError


class UnrollError(PassiveArmError):
    """A kernel holds a construct the unroller does not take (module doc)."""


@dataclass(frozen=True)
class Value:
    """A run-time scalar: its expression (a local's name, ``q0``, ``tau_max[1]``);
    ``domain``: the values it can take, if known (a comparison with a value outside it is
    decided here)."""

    text: str
    domain: frozenset | None = None


@dataclass(frozen=True)
class Const:
    """A compile-time constant (int, bool or float)."""

    value: Any


@dataclass(frozen=True)
class Scalars:
    """A small array held as scalars: ``shape`` and ``name(*index)`` the local of each
    element (two indices may name one local: a symmetric M; None: stores into it are
    dropped, a value the caller does not need). ``whole``: the expression of the array
    itself, if a call that is not inlined must receive it."""

    shape: tuple[int, ...]
    name: Callable[..., str | None]
    whole: str | None = None
    #: the expression of an array each store is also written to (``mirror[i] = name(i)``):
    #: the array's readers outside the lines see the stores, the lines read the locals
    mirror: str | None = None


@dataclass(frozen=True)
class Array:
    """An array read (or written) at run time by its expression ``text``; ``shape``: what
    ``x.shape`` gives (None: not known here)."""

    text: str
    shape: tuple[int, ...] | None = None
    domain: frozenset | None = None  # the values its elements can take, if known
    #: rows of the array bound as other values, ((index, value), ...): ``A[k]`` at the
    #: constant index k is that value (a row the caller holds as :class:`Scalars`), and
    #: ``A[k, j]`` its element j
    rows: tuple = ()


@dataclass(frozen=True)
class Tup:
    items: tuple


_BIN = {ast.Add: ("+", operator.add), ast.Sub: ("-", operator.sub),
        ast.Mult: ("*", operator.mul), ast.Div: ("/", operator.truediv),
        ast.FloorDiv: ("//", operator.floordiv), ast.Mod: ("%", operator.mod),
        ast.Pow: ("**", operator.pow)}
_CMP = {ast.Lt: ("<", operator.lt), ast.LtE: ("<=", operator.le), ast.Gt: (">", operator.gt),
        ast.GtE: (">=", operator.ge), ast.Eq: ("==", operator.eq),
        ast.NotEq: ("!=", operator.ne)}
_BUILTINS = {"abs": abs, "min": min, "max": max, "int": int}
_WORD = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")


def expr_text(v) -> str:
    """The expression of a value (:class:`Const`, :class:`Value`, :class:`Array`, or
    :class:`Scalars` with ``whole``) in the written lines."""
    if isinstance(v, Const):
        if isinstance(v.value, bool):
            return "True" if v.value else "False"
        if isinstance(v.value, float):
            if math.isinf(v.value):
                return "math.inf" if v.value > 0 else "(-math.inf)"
            if math.isnan(v.value):
                return "math.nan"
            return repr(v.value)
        return repr(v.value)
    if isinstance(v, Value):
        return v.text
    if isinstance(v, Array):
        return v.text
    if isinstance(v, Scalars) and v.whole is not None:
        return v.whole
    raise TypeError(f"no expression for {v!r}")


@dataclass
class _Frame:
    fn: Any
    env: dict
    suffix: str
    result: str | None = None
    names: dict = field(default_factory=dict)


class _Unroller:
    def __init__(self, keep: tuple = (), hooks: dict | None = None, tag: str = ""):
        self.hooks = dict(hooks or {})
        self.tag = tag
        self.memo: dict[str, tuple[int, set]] = {}   # chain -> (depth, names it reads)
        self.memo_names: dict[str, str] = {}
        self.out: list[str] = []
        self.depth = 0       # indentation of the lines written
        self.dynamic = 0     # run-time branches and loops around the statement
        self.branches = 0    # run-time branches (ifs) around it
        self.count = itertools.count()
        self.keep = tuple(keep)
        self.loops: list[bool] = []  # the loops around the statement: kept at run time?

    # -- errors, output ------------------------------------------------------------------
    def fail(self, fr: _Frame, node, what: str) -> NoReturn:
        name = getattr(fr.fn, "__qualname__", "kernel")
        line = getattr(node, "lineno", 0) + fr.fn.__code__.co_firstlineno - 1
        raise UnrollError(f"{name} (line {line}): {what}; the unroller takes the kernels' "
                          "subset of Python (passivearm.model.symbolic.unroll)")

    def emit(self, line: str):
        # the reads at run-time indices held in locals (read) stay valid until a line
        # assigns a name they read, or the block that holds them ends
        lhs, eq, _ = line.partition(" = ")
        if line.startswith("for "):
            self.memo.clear()  # a loop body runs again after its later stores
        elif line.endswith(":") or not eq:
            pass
        else:
            names = set(_WORD.findall(lhs.split("[", 1)[0]))
            for key, (_, words) in list(self.memo.items()):
                if words & names:
                    del self.memo[key]
        for key, (d, _) in list(self.memo.items()):
            if d > self.depth:
                del self.memo[key]
        self.out.append("    " * self.depth + line)

    def local(self, fr: _Frame, name: str) -> str:
        v = fr.names.get(name)
        if v is None:
            v = fr.names[name] = f"{name}_{fr.suffix}"
        return v

    # -- inlining ------------------------------------------------------------------------
    def inline(self, fn, args: dict) -> Any:
        """Write the body of kernel ``fn`` with ``args`` (parameter -> value); returns its
        result (a value) or None."""
        py = getattr(fn, "py_func", fn)
        tree = ast.parse(textwrap.dedent(inspect.getsource(py)))
        fdef = tree.body[0]
        assert isinstance(fdef, ast.FunctionDef)
        params = [a.arg for a in fdef.args.args]
        env = {}
        for p in params:
            if p not in args:
                raise UnrollError(f"{py.__qualname__}: no value for its argument {p!r}")
            env[p] = args[p]
        fr = _Frame(py, env, f"{self.tag}{next(self.count)}")
        # a run-time argument the kernel assigns in a branch or a loop is its own local from
        # the start (copied in), so that the branch not taken leaves it the argument's value
        nested = {t.id for s in fdef.body if isinstance(s, (ast.If, ast.For))
                  for t in ast.walk(s) if isinstance(t, ast.Name)
                  and isinstance(t.ctx, ast.Store)}
        for p in params:
            if p in nested and isinstance(env[p], Value):
                name = self.local(fr, p)
                self.emit(f"{name} = {env[p].text}")
                env[p] = Value(name, env[p].domain)
        body = fdef.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            body = body[1:]  # the docstring
        ret = self.block(fr, body, top=True)
        return ret

    def block(self, fr: _Frame, body, top=False):
        """Statements ``body``; returns the function's result where ``top`` (the value of a
        return, or None)."""
        for k, s in enumerate(body):
            if isinstance(s, ast.Return):
                if k != len(body) - 1 or not top:
                    self.fail(fr, s, "a return before the end of the kernel")
                return self.ret_value(fr, s)
            if (isinstance(s, ast.If) and not s.orelse and s.body
                    and isinstance(s.body[-1], ast.Return)):
                # if c: ...; return x  -- the rest of the kernel is the else branch
                if not top:
                    self.fail(fr, s, "a return inside a loop or a nested block")
                test = self.expr(fr, s.test)
                rest = body[k + 1:]
                if isinstance(test, Const):
                    return self.block(fr, s.body if test.value else rest, top=True)
                res = fr.result = fr.result or self.local(fr, "_ret")
                self.branches += 1
                self.emit(f"if {expr_text(test)}:")
                self.branch(fr, s.body, res)
                self.emit("else:")
                self.branch(fr, rest, res)
                self.branches -= 1
                return Value(res)
            self.stmt(fr, s)
        return None

    def branch(self, fr: _Frame, body, res):
        self.depth += 1
        self.dynamic += 1
        r = self.block(fr, body, top=True)
        if r is not None:
            self.emit(f"{res} = {expr_text(r)}")
        self.depth -= 1
        self.dynamic -= 1

    def ret_value(self, fr: _Frame, s):
        if s.value is None:
            return None
        return self.expr(fr, s.value)  # an expression of the kernels' subset: pure

    # -- statements ----------------------------------------------------------------------
    def stmt(self, fr: _Frame, s):
        if isinstance(s, ast.Assign):
            if len(s.targets) != 1:
                self.fail(fr, s, "a chained assignment")
            self.assign(fr, s.targets[0], self.expr(fr, s.value), s)
        elif isinstance(s, ast.AugAssign):
            cur = self.expr(fr, s.target)
            op = _BIN.get(type(s.op))
            if op is None:
                self.fail(fr, s, "this augmented assignment")
            val = self.binop(op, cur, self.expr(fr, s.value))
            self.assign(fr, s.target, val, s)
        elif isinstance(s, ast.For):
            self.loop(fr, s)
        elif isinstance(s, ast.If):
            test = self.expr(fr, s.test)
            if isinstance(test, Const):
                for t in (s.body if test.value else s.orelse):
                    self.stmt(fr, t)
                return
            self.branches += 1
            self.emit(f"if {expr_text(test)}:")
            self.sub(fr, s.body)
            if s.orelse:
                self.emit("else:")
                self.sub(fr, s.orelse)
            self.branches -= 1
        elif isinstance(s, ast.Expr):
            if isinstance(s.value, ast.Constant):
                return
            v = self.expr(fr, s.value)
            if (isinstance(v, Value) and isinstance(s.value, ast.Call)
                    and self.expr(fr, s.value.func) in self.keep):
                self.emit(v.text)  # a call kept as a call (an inlined one's value unused)
        elif isinstance(s, ast.Pass):
            return
        elif isinstance(s, ast.Break):
            if not (self.loops and self.loops[-1]):
                self.fail(fr, s, "a break in an unrolled loop")
            self.emit("break")
        elif isinstance(s, ast.Return):
            self.fail(fr, s, "a return inside a loop or a nested block")
        else:
            self.fail(fr, s, f"the statement {type(s).__name__}")

    def sub(self, fr: _Frame, body):
        self.depth += 1
        self.dynamic += 1
        n = len(self.out)
        for t in body:
            self.stmt(fr, t)
        if len(self.out) == n:
            self.emit("pass")
        self.depth -= 1
        self.dynamic -= 1

    def loop(self, fr: _Frame, s):
        it = s.iter
        if not (isinstance(it, ast.Call) and isinstance(it.func, ast.Name)
                and it.func.id == "range" and not s.orelse
                and isinstance(s.target, ast.Name)):
            self.fail(fr, s, "a loop other than for <name> in range(...)")
        bounds = [self.expr(fr, a) for a in it.args]
        var = s.target.id
        if all(isinstance(b, Const) for b in bounds):
            self.loops.append(False)
            for i in range(*(int(b.value) for b in bounds)):
                fr.env[var] = Const(i)
                for t in s.body:
                    self.stmt(fr, t)
            self.loops.pop()
            return
        name = self.local(fr, var)
        self.emit(f"for {name} in range({', '.join(expr_text(b) for b in bounds)}):")
        fr.env[var] = Value(name)
        self.loops.append(True)
        self.sub(fr, s.body)
        self.loops.pop()

    def assign(self, fr: _Frame, tgt, val, node):
        if isinstance(tgt, ast.Name):
            if isinstance(val, (Scalars, Array, Tup)):
                if self.dynamic:
                    self.fail(fr, node, "an array bound in a run-time branch")
                fr.env[tgt.id] = val
                return
            old = fr.env.get(tgt.id)
            if (isinstance(val, Const) and type(val.value) is int
                    and not self.dynamic and not isinstance(old, Value)):
                fr.env[tgt.id] = val  # a constant int stays a constant (a bool: a flag)
                return
            if self.dynamic and isinstance(old, Const):
                self.fail(fr, node, f"{tgt.id}, a constant, assigned in a run-time branch")
            name = self.local(fr, tgt.id)
            self.emit(f"{name} = {expr_text(val)}")
            dom = val.domain if isinstance(val, Value) and not self.dynamic else None
            fr.env[tgt.id] = Value(name, dom)
        elif isinstance(tgt, ast.Tuple):
            if not isinstance(val, Tup) or len(val.items) != len(tgt.elts):
                self.fail(fr, node, "a tuple assignment from something not a tuple")
            for t, v in zip(tgt.elts, val.items, strict=True):
                self.assign(fr, t, v, node)
        elif isinstance(tgt, ast.Subscript):
            arr = self.expr(fr, tgt.value)
            idx = self.index(fr, tgt.slice)
            if isinstance(arr, Array):
                self.emit(f"{arr.text}[{', '.join(expr_text(i) for i in idx)}] = {expr_text(val)}")
            elif isinstance(arr, Scalars):
                cells = self.cells(fr, arr, idx, node)
                if len(cells) == 1:
                    if cells[0][1] is not None:  # None: a store the caller drops
                        self.emit(f"{cells[0][1]} = {expr_text(val)}")
                        if arr.mirror is not None:
                            at = ", ".join(expr_text(i) for i in idx)
                            self.emit(f"{arr.mirror}[{at}] = {cells[0][1]}")
                    return
                if arr.mirror is not None:
                    self.fail(fr, node, "a store at a run-time index into a mirrored array")
                if not (isinstance(val, Const)
                        or (isinstance(val, Value) and val.text.isidentifier())):
                    tmp = self.local(fr, f"_st{next(self.count)}")
                    self.emit(f"{tmp} = {expr_text(val)}")
                    val = Value(tmp)
                for cond, cell in cells:
                    self.emit(f"{cell} = {expr_text(val)} if {cond} else {cell}")
            else:
                self.fail(fr, node, "a store into something not an array")
        else:
            self.fail(fr, node, "this assignment target")

    # -- expressions ---------------------------------------------------------------------
    def index(self, fr: _Frame, sl) -> list:
        parts = sl.elts if isinstance(sl, ast.Tuple) else [sl]
        out = []
        for p in parts:
            if isinstance(p, ast.Slice):
                self.fail(fr, p, "a slice")
            out.append(self.expr(fr, p))
        return out

    def view(self, fr: _Frame, arr: Scalars, sl, node) -> Scalars:
        """arr[k] (a row, k constant) or arr[a:b] (constant bounds) as Scalars."""
        if isinstance(sl, ast.Slice):
            if sl.step is not None:
                self.fail(fr, node, "a slice with a step")
            lo = self.expr(fr, sl.lower) if sl.lower is not None else Const(0)
            hi = self.expr(fr, sl.upper) if sl.upper is not None else Const(arr.shape[0])
            if not (isinstance(lo, Const) and isinstance(hi, Const)):
                self.fail(fr, node, "a slice at run-time bounds")
            a, b = int(lo.value), min(int(hi.value), arr.shape[0])
            name = arr.name
            return Scalars((b - a, *arr.shape[1:]), lambda i, *r: name(i + a, *r))
        k = self.expr(fr, sl)
        if not isinstance(k, Const) or not 0 <= int(k.value) < arr.shape[0]:
            self.fail(fr, node, "a row at a run-time or out-of-range index")
        name, row = arr.name, int(k.value)
        return Scalars(arr.shape[1:], lambda *r: name(row, *r))

    def array_slice(self, fr: _Frame, arr: Array, sl, node) -> Array:
        """arr[a:b] at constant bounds: the array of that expression."""
        if sl.step is not None:
            self.fail(fr, node, "a slice with a step")
        lo = self.expr(fr, sl.lower) if sl.lower is not None else Const(0)
        hi = self.expr(fr, sl.upper) if sl.upper is not None else None
        if not isinstance(lo, Const) or not (hi is None or isinstance(hi, Const)):
            self.fail(fr, node, "a slice at run-time bounds")
        text = f"{arr.text}[{expr_text(lo)}:{'' if hi is None else expr_text(hi)}]"
        return Array(text)

    def cells(self, fr: _Frame, arr: Scalars, idx, node) -> list[tuple[str, Any]]:
        """[(condition, local)] of the elements arr[idx] may be (one, condition "True",
        at constant indices)."""
        if len(idx) != len(arr.shape):
            self.fail(fr, node, "an index of another rank than the array's")
        ranges: list[list[tuple[str | None, int]]] = []
        for i, size in zip(idx, arr.shape, strict=True):
            if isinstance(i, Const):
                k = int(i.value)
                if not 0 <= k < size:
                    self.fail(fr, node, f"the index {k} outside the array's {size}")
                ranges.append([(None, k)])
            else:
                ranges.append([(f"{expr_text(i)} == {k}", k) for k in range(size)])
        out = []
        for combo in itertools.product(*ranges):
            conds = [c for c, _ in combo if c is not None]
            out.append((" and ".join(conds) or "True", arr.name(*(k for _, k in combo))))
        return out

    def read(self, fr: _Frame, arr: Scalars, idx, node) -> Value:
        cells = self.cells(fr, arr, idx, node)
        expr = cells[-1][1]
        for cond, cell in reversed(cells[:-1]):
            expr = f"({cell} if {cond} else {expr})"
        if len(cells) == 1:
            return Value(expr)
        # a read at a run-time index: the chain once in a local, read again while valid
        # (emit), so that the lines hold each choice once
        held = self.memo.get(expr)
        if held is None:
            name = f"_r{self.tag}{next(self.count)}"
            self.emit(f"{name} = {expr}")
            held = self.memo[expr] = (self.depth, set(_WORD.findall(expr)))
            self.memo_names[expr] = name
        return Value(self.memo_names[expr])

    def binop(self, op, a, b):
        sym, f = op
        if isinstance(a, Const) and isinstance(b, Const):
            return Const(f(a.value, b.value))
        return Value(f"({expr_text(a)} {sym} {expr_text(b)})")

    def expr(self, fr: _Frame, e):
        if isinstance(e, ast.Constant):
            return Const(e.value)
        if isinstance(e, ast.Name):
            if e.id in fr.env:
                return fr.env[e.id]
            g = fr.fn.__globals__.get(e.id, _BUILTINS.get(e.id))
            if g is None:
                self.fail(fr, e, f"the name {e.id}")
            if isinstance(g, (bool, int, float)):
                return Const(g)
            return g
        if isinstance(e, ast.Attribute):
            base = self.expr(fr, e.value)
            if base is math:
                if e.attr in ("inf", "nan", "pi"):
                    return Const(getattr(math, e.attr))
                return ("math", e.attr)
            if e.attr == "shape" and isinstance(base, (Scalars, Array)):
                if base.shape is None:
                    self.fail(fr, e, "the shape of an array of unknown shape")
                return Tup(tuple(Const(s) for s in base.shape))
            g = getattr(base, e.attr, None)
            if isinstance(g, (bool, int, float)):
                return Const(g)
            self.fail(fr, e, f"the attribute {e.attr}")
        if isinstance(e, ast.Subscript):
            base = self.expr(fr, e.value)
            if isinstance(base, Array) and isinstance(e.slice, ast.Slice):
                return self.array_slice(fr, base, e.slice, e)
            if isinstance(base, Array) and base.rows:
                idx = self.index(fr, e.slice)
                row = dict(base.rows).get(idx[0].value) if isinstance(idx[0], Const) else None
                if row is not None:
                    if len(idx) == 1:
                        return row
                    if isinstance(row, Scalars):
                        return self.read(fr, row, idx[1:], e)
                    if isinstance(row, Array):
                        return Value(f"{row.text}[{', '.join(expr_text(i) for i in idx[1:])}]",
                                     row.domain)
                    self.fail(fr, e, "an element of a row bound as neither array nor scalars")
            if isinstance(base, Scalars) and (isinstance(e.slice, ast.Slice) or (
                    len(base.shape) > 1 and not isinstance(e.slice, ast.Tuple))):
                return self.view(fr, base, e.slice, e)
            idx = self.index(fr, e.slice)
            if isinstance(base, Tup):
                if len(idx) != 1 or not isinstance(idx[0], Const):
                    self.fail(fr, e, "a run-time index into a tuple")
                return base.items[int(idx[0].value)]
            if isinstance(base, Scalars):
                return self.read(fr, base, idx, e)
            if isinstance(base, Array):
                return Value(f"{base.text}[{', '.join(expr_text(i) for i in idx)}]",
                             base.domain)
            self.fail(fr, e, "an index into something not an array")
        if isinstance(e, ast.BinOp):
            op = _BIN.get(type(e.op))
            if op is None:
                self.fail(fr, e, "this operator")
            return self.binop(op, self.expr(fr, e.left), self.expr(fr, e.right))
        if isinstance(e, ast.UnaryOp):
            v = self.expr(fr, e.operand)
            if isinstance(e.op, ast.USub):
                return Const(-v.value) if isinstance(v, Const) else Value(f"(-{expr_text(v)})")
            if isinstance(e.op, ast.Not):
                return (Const(not v.value) if isinstance(v, Const)
                        else Value(f"(not {expr_text(v)})"))
            if isinstance(e.op, ast.UAdd):
                return v
            self.fail(fr, e, "this unary operator")
        if isinstance(e, ast.BoolOp):
            is_and = isinstance(e.op, ast.And)
            parts: list = []
            for x in e.values:
                v = self.expr(fr, x)
                if isinstance(v, Const):
                    if bool(v.value) != is_and:   # False in an and, True in an or
                        return Const(v.value) if not parts else self.boolop(
                            is_and, parts + [v])
                    continue                       # True in an and, False in an or
                parts.append(v)
            if not parts:
                return Const(is_and)
            return self.boolop(is_and, parts)
        if isinstance(e, ast.Compare):
            if len(e.ops) != 1:
                self.fail(fr, e, "a chained comparison")
            cmp = _CMP.get(type(e.ops[0]))
            if cmp is None:
                self.fail(fr, e, "this comparison")
            sym, f = cmp
            a, b = self.expr(fr, e.left), self.expr(fr, e.comparators[0])
            if isinstance(a, Const) and isinstance(b, Const):
                return Const(f(a.value, b.value))
            if sym in ("==", "!="):  # a value outside the other's known domain
                for x, y in ((a, b), (b, a)):
                    if (isinstance(x, Value) and x.domain is not None
                            and isinstance(y, Const) and y.value not in x.domain):
                        return Const(sym == "!=")
            return Value(f"({expr_text(a)} {sym} {expr_text(b)})")
        if isinstance(e, ast.IfExp):
            t = self.expr(fr, e.test)
            if isinstance(t, Const):
                return self.expr(fr, e.body if t.value else e.orelse)
            return Value(f"({expr_text(self.expr(fr, e.body))} if {expr_text(t)} else "
                         f"{expr_text(self.expr(fr, e.orelse))})")
        if isinstance(e, ast.Tuple):
            return Tup(tuple(self.expr(fr, x) for x in e.elts))
        if isinstance(e, ast.Call):
            return self.call(fr, e)
        self.fail(fr, e, f"the expression {type(e).__name__}")

    def boolop(self, is_and, parts):
        word = " and " if is_and else " or "
        return Value("(" + word.join(expr_text(p) for p in parts) + ")")

    def call(self, fr: _Frame, e):
        if e.keywords:
            self.fail(fr, e, "a call with keywords")
        f = self.expr(fr, e.func)
        args = [self.expr(fr, a) for a in e.args]
        if isinstance(f, tuple) and f[0] == "math":  # written out, on constants too (libm's)
            return Value(f"math.{f[1]}({', '.join(expr_text(a) for a in args)})")
        if f in (abs, min, max, int):
            if all(isinstance(a, Const) for a in args):
                return Const(f(*(a.value for a in args)))
            return Value(f"{f.__name__}({', '.join(expr_text(a) for a in args)})")
        if f in self.hooks:  # the caller writes this call (its bound pieces)
            return self.hooks[f](self, *args)
        py = getattr(f, "py_func", None)
        if py is None:
            self.fail(fr, e, "a call of something not a kernel")
        if f in self.keep:
            mod = py.__name__
            return Value(f"{mod}({', '.join(expr_text(a) for a in args)})")
        params = list(inspect.signature(py).parameters)
        if len(params) != len(args):
            self.fail(fr, e, f"a call of {py.__name__} with {len(args)} arguments")
        return self.inline(f, dict(zip(params, args, strict=True)))


def unroll(kernel, keep=(), hooks=None, tag="", bind=None, **args) -> tuple[list[str], Any]:
    """(lines, result) of ``kernel`` specialised on ``args`` (module doc): the lines (at
    indentation 0) do what the kernel does; result is its return value (a :class:`Value`,
    :class:`Const`, :class:`Tup` of them, or None). Plain ints, floats and bools in
    ``args`` are constants, strings run-time scalars. ``keep``: kernels written as calls
    rather than inlined. ``hooks``: kernel -> function(unroller, *argument values) that
    writes a call itself (``unroller.emit(line)``) and returns its value: how a caller binds
    its own pieces (the generated dynamics) in place of a kernel the source calls. ``tag``:
    the prefix of the locals' suffixes (``x_<tag><k>``), so that the lines of two calls in
    one function keep their locals apart. ``bind``: more arguments, as a dict (a kernel's
    parameter named as one of unroll's own: ``keep``)."""
    u = _Unroller(keep, hooks, tag)
    args = {**args, **(bind or {})}
    bound = {k: (Const(v) if isinstance(v, (bool, int, float))
                 else Value(v) if isinstance(v, str) else v) for k, v in args.items()}
    res = u.inline(kernel, bound)
    return u.out, res
