"""C from the numba kernels' own source: the formulas the exported C shares with the compiled
Python paths, written once (in passivearm.kernels) and translated here, not mirrored by hand.

    text = translate([Kernel(pid_kernel, kp=Arr("real", "R", const=True), ...), ...])

Each kernel's Python source (``kernel.py_func``) is parsed and written as one ``static`` C
function ``k_<name>``, statement for statement, in the order of the source (so the C does
the floating-point operations the numba kernel does, in its order). The kernels are the
subset of Python that numba compiles without allocation, and the translation takes that
subset only:

    scalars and arrays given by the signature: real (``pa_real``), double, int, bool;
        1-D arrays with their length (``x.shape[0]``), 2-D arrays flat (``M[i, j]`` ->
        ``M[i * N + j]``; column-major: ``A[j * N + i]``) or as C arrays (``A[i][j]``);
        a parameter may be a constant (``n`` -> ``N``, ``with_x`` -> 1): it leaves the C
        signature
    assignments (a tuple from a kernel's tuple return: out-pointers), ``+=`` and the like,
    ``if``/``elif``/``else``, ``for`` over ``range`` (a constant step), ``break``, ``return``
        (a tuple return becomes out-pointers), arithmetic, comparisons, ``and``/``or``/
        ``not``, the conditional expression, ``abs``, ``math.sqrt``, ``math.isnan`` (as
        ``x != x``), ``math.inf``, module constants (int and float), calls of the kernels
        translated before (or bound by the caller to a C function of the template:
        ``Kernel(..., calls=(Kernel(solve_inplace_n, ..., c_name="closed_solve"),))``)

Anything else raises :class:`~passivearm.csource.build.CompilerError` naming the kernel
and the line (a generator defect: a kernel grew a construct this translator does not take).
Locals are declared at the top of the function with the type of their first assignment;
a float literal is written ``PA_K(x)`` (the export's precision), except where ``consts``
names it (e.g. the damping floor, which is below float's range).
"""

from __future__ import annotations

import ast
import inspect
import math
import textwrap
from dataclasses import dataclass, field
from typing import Any, NoReturn

from passivearm.csource.build import CompilerError

#: C spelling of the scalar types
C_TYPES = {"real": "pa_real", "double": "double", "int": "int", "bool": "int"}


@dataclass(frozen=True)
class Arr:
    """An array parameter: element type, length (C expression: ``x.shape[0]``, the number
    of rows of a 2-D array), and for a 2-D array its row length and layout (``"flat"``:
    ``x[i * cols + j]``; ``"c"``: ``x[i][j]``, a C array of rows; ``"columns"``:
    ``x[j * length + i]``, flat column-major, as the generated closed-form solve reads)."""

    elem: str
    length: str
    cols: str | None = None
    layout: str = "flat"
    const: bool = False

    def decl(self, name: str) -> str:
        base = "const unsigned char" if self.elem == "bool" else C_TYPES[self.elem]
        if self.const and self.elem != "bool":
            base = "const " + base
        if self.cols is not None and self.layout == "c":
            return f"{base} {name}[][{self.cols}]"
        return f"{base} *{name}"


@dataclass(frozen=True)
class Const:
    """A parameter fixed at translation: its C expression (``"N"``, ``"1"``)."""

    expr: str
    type: str = "int"


@dataclass
class Kernel:
    """A numba kernel and its C signature: ``params`` maps each parameter to a scalar type
    (``"real"``, ``"double"``, ``"int"``, ``"bool"``), an :class:`Arr` or a :class:`Const`;
    ``returns`` the type of its result (``None``: void; a tuple: out-pointers)."""

    fn: Any
    params: dict
    returns: str | tuple | None = None
    consts: dict = field(default_factory=dict)
    #: kernels this one's calls are bound to instead of the ones translated before
    #: (``Kernel(solve_inplace_n, ..., c_name="closed_solve")``: a call of solve_inplace_n
    #: written as one of the C function closed_solve, defined by the template)
    calls: tuple = ()
    #: the C function's name, if not ``k_<name>`` (a function the template defines)
    c_name: str | None = None

    @property
    def name(self) -> str:
        return getattr(self.fn, "py_func", self.fn).__name__

    @property
    def c_function(self) -> str:
        return self.c_name or f"k_{self.name}"


#: names a parameter or local cannot have in the C (the templates' macros and constants, C
#: keywords): written with a trailing underscore
RESERVED = frozenset("""N R NP ACTIVE PASSIVE KP KV KI ZLIM TMAX JSCALE POLICY THRESHOLD DAMPING
FEEDFORWARD BOUND_LIMIT BOUND_ACCEL INFINITY auto break case char const continue default do
double else enum extern float for goto if inline int long register restrict return short signed
sizeof static struct switch typedef union unsigned void volatile while""".split())


def cname(name: str) -> str:
    """The C name of a Python parameter or local (:data:`RESERVED` ones get a ``_``)."""
    return name + "_" if name in RESERVED else name


def _join(a: str, b: str) -> str:
    """The C type of a binary operation's result (the usual arithmetic conversions)."""
    order = ("bool", "int", "real", "double")
    return max(a, b, key=order.index)


class _Function:
    """The translation of one kernel (module doc)."""

    def __init__(self, k: Kernel, done: dict):
        self.k, self.done = k, {**done, **{c.name: c for c in k.calls}}
        py = getattr(k.fn, "py_func", k.fn)
        self.globals = py.__globals__
        src = textwrap.dedent(inspect.getsource(py))
        tree = ast.parse(src).body[0]
        assert isinstance(tree, ast.FunctionDef)
        self.tree = tree
        self.first_line = py.__code__.co_firstlineno
        self.locals: dict[str, str] = {}
        self.ret = k.returns

    # -- errors and types ------------------------------------------------------------------
    def fail(self, node, what: str) -> NoReturn:
        line = self.first_line + getattr(node, "lineno", 1) - 1
        raise CompilerError(f"cannot translate {self.k.name} (line {line}) to C: {what} (a "
                            "generator defect; please report it)")

    def param(self, name):
        return self.k.params.get(name)

    def type_of(self, node) -> str:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool):
                return "bool"
            return "int" if isinstance(node.value, int) else "real"
        if isinstance(node, ast.Name):
            p = self.param(node.id)
            if isinstance(p, Const):
                return p.type
            if isinstance(p, str):
                return p
            if node.id in self.locals:
                return self.locals[node.id]
            g = self.globals.get(node.id)
            if isinstance(g, bool):
                return "bool"
            if isinstance(g, int):
                return "int"
            if isinstance(g, float):
                return "real"
            self.fail(node, f"unknown name {node.id!r}")
        if isinstance(node, ast.Subscript):
            base = node.value
            if isinstance(base, ast.Attribute) and base.attr == "shape":
                return "int"
            p = self.param(base.id) if isinstance(base, ast.Name) else None
            if not isinstance(p, Arr):
                self.fail(node, "a subscript of something not an array parameter")
            return p.elem
        if isinstance(node, ast.BinOp):
            t = _join(self.type_of(node.left), self.type_of(node.right))
            if isinstance(node.op, ast.Div) and t in ("int", "bool"):
                return "real"
            return t
        if isinstance(node, ast.UnaryOp):
            return "bool" if isinstance(node.op, ast.Not) else self.type_of(node.operand)
        if isinstance(node, (ast.Compare, ast.BoolOp)):
            return "bool"
        if isinstance(node, ast.IfExp):
            return _join(self.type_of(node.body), self.type_of(node.orelse))
        if isinstance(node, ast.Attribute):
            return "real"  # math.inf, math.pi
        if isinstance(node, ast.Call):
            name = self.call_name(node)
            if name == "abs":
                return self.type_of(node.args[0])
            if name in ("math.sqrt",):
                return _join("real", self.type_of(node.args[0]))
            if name == "math.isnan":
                return "bool"
            callee = self.done.get(name)
            if callee is None or not isinstance(callee.returns, str):
                self.fail(node, f"a call of {name!r} as a value")
            return callee.returns
        self.fail(node, f"an expression {type(node).__name__}")

    def call_name(self, node) -> str:
        f = node.func
        if isinstance(f, ast.Name):
            return f.id
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
            return f"{f.value.id}.{f.attr}"
        self.fail(node, "a call of an expression")

    # -- expressions -----------------------------------------------------------------------
    def number(self, v) -> str:
        if isinstance(v, bool):
            return "1" if v else "0"
        if isinstance(v, int):
            return str(v)
        if v in self.k.consts:
            return self.k.consts[v]
        if math.isinf(v):
            return "INFINITY" if v > 0 else "(-INFINITY)"
        return f"PA_K({float(v)!r})"

    def expr(self, node) -> str:
        if isinstance(node, ast.Constant):
            if not isinstance(node.value, (int, float)):
                self.fail(node, f"the constant {node.value!r}")
            return self.number(node.value)
        if isinstance(node, ast.Name):
            p = self.param(node.id)
            if isinstance(p, Const):
                return p.expr
            if p is not None or node.id in self.locals:
                return cname(node.id)
            g = self.globals.get(node.id)
            if isinstance(g, (int, float)):
                return self.number(g)
            self.fail(node, f"unknown name {node.id!r}")
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id == "math":
                if node.attr == "inf":
                    return "INFINITY"
                if node.attr == "pi":
                    return self.number(math.pi)
            self.fail(node, f"the attribute {ast.unparse(node)}")
        if isinstance(node, ast.Subscript):
            return self.subscript(node)
        if isinstance(node, ast.BinOp):
            ops = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
            op = ops.get(type(node.op))
            if op is None:
                self.fail(node, f"the operator {type(node.op).__name__}")
            return f"({self.expr(node.left)} {op} {self.expr(node.right)})"
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return f"(-{self.expr(node.operand)})"
            if isinstance(node.op, ast.Not):
                return f"(!{self.expr(node.operand)})"
            if isinstance(node.op, ast.UAdd):
                return self.expr(node.operand)
            self.fail(node, f"the operator {type(node.op).__name__}")
        if isinstance(node, ast.BoolOp):
            op = " && " if isinstance(node.op, ast.And) else " || "
            return "(" + op.join(self.expr(v) for v in node.values) + ")"
        if isinstance(node, ast.Compare):
            cmps: dict[type, str] = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=",
                                     ast.Eq: "==", ast.NotEq: "!="}
            parts, left = [], node.left
            for o, right in zip(node.ops, node.comparators, strict=True):
                if type(o) not in cmps:
                    self.fail(node, f"the comparison {type(o).__name__}")
                parts.append(f"{self.expr(left)} {cmps[type(o)]} {self.expr(right)}")
                left = right
            return "(" + " && ".join(parts) + ")"
        if isinstance(node, ast.IfExp):
            return (f"({self.expr(node.test)} ? {self.expr(node.body)} : "
                    f"{self.expr(node.orelse)})")
        if isinstance(node, ast.Call):
            return self.call(node)
        self.fail(node, f"an expression {type(node).__name__}")

    def subscript(self, node) -> str:
        base = node.value
        if isinstance(base, ast.Attribute) and base.attr == "shape":
            if not (isinstance(base.value, ast.Name) and isinstance(node.slice, ast.Constant)
                    and node.slice.value == 0):
                self.fail(node, "a shape other than x.shape[0]")
            p = self.param(base.value.id)
            if not isinstance(p, Arr):
                self.fail(node, "the shape of something not an array parameter")
            return p.length
        if not isinstance(base, ast.Name) or not isinstance(self.param(base.id), Arr):
            self.fail(node, "a subscript of something not an array parameter")
        p = self.param(base.id)
        idx = node.slice
        if isinstance(idx, ast.Tuple):
            if p.cols is None or len(idx.elts) != 2:
                self.fail(node, "a 2-D subscript of a 1-D array")
            i, j = (self.expr(e) for e in idx.elts)
            if p.layout == "c":
                return f"{cname(base.id)}[{i}][{j}]"
            if p.layout == "columns":
                return f"{cname(base.id)}[{j} * {p.length} + {i}]"
            return f"{cname(base.id)}[{i} * {p.cols} + {j}]"
        if p.cols is not None and p.layout != "c":
            self.fail(node, "a row of a flat 2-D array")
        return f"{cname(base.id)}[{self.expr(idx)}]"

    def args(self, node, callee: Kernel, outs=()) -> str:
        py = getattr(callee.fn, "py_func", callee.fn)
        names = list(inspect.signature(py).parameters)
        if node.keywords or len(node.args) != len(names):
            self.fail(node, f"a call of {callee.name} with other than its positional arguments")
        out = []
        for name, a in zip(names, node.args, strict=True):
            if isinstance(callee.params[name], Const):
                continue  # fixed in the callee
            out.append(self.expr(a))
        out += [f"&{o}" for o in outs]
        return ", ".join(out)

    def call(self, node) -> str:
        name = self.call_name(node)
        if name == "abs":
            return f"PA_FABS({self.expr(node.args[0])})"
        if name == "math.sqrt":
            return f"PA_SQRT({self.expr(node.args[0])})"
        if name == "math.isnan":
            x = self.expr(node.args[0])
            return f"({x} != {x})"
        callee = self.done.get(name)
        if callee is None:
            self.fail(node, f"a call of {name!r} (not a kernel translated before)")
        return f"{callee.c_function}({self.args(node, callee)})"

    # -- statements ------------------------------------------------------------------------
    def declare(self, name: str, typ: str, node):
        if self.param(name) is not None:
            return
        self.locals.setdefault(name, typ)

    def target(self, node) -> str:
        if isinstance(node, ast.Name):
            return self.expr(node)
        if isinstance(node, ast.Subscript):
            return self.subscript(node)
        self.fail(node, "an assignment target other than a name or an element")

    def target_type(self, node) -> str:
        return self.type_of(node)

    def assign(self, tgt, value, pad) -> list[str]:
        if isinstance(tgt, ast.Tuple):
            if not isinstance(value, ast.Call) or self.call_name(value) not in self.done:
                self.fail(tgt, "a tuple assignment from other than a kernel call")
            callee = self.done[self.call_name(value)]
            if not isinstance(callee.returns, tuple) or len(callee.returns) != len(tgt.elts):
                self.fail(tgt, f"{callee.name} does not return {len(tgt.elts)} values")
            for e, t in zip(tgt.elts, callee.returns, strict=True):
                if isinstance(e, ast.Name):
                    self.declare(e.id, t, e)
            outs = [self.target(e) for e in tgt.elts]
            return [f"{pad}{callee.c_function}({self.args(value, callee, outs)});"]
        if isinstance(tgt, ast.Name):
            self.declare(tgt.id, self.type_of(value), tgt)
        lhs = self.target(tgt)
        rhs = self.expr(value)
        t_l, t_r = self.target_type(tgt), self.type_of(value)
        if t_l != t_r and t_l in ("real", "double") and t_r in ("real", "double"):
            rhs = f"({C_TYPES[t_l]}){rhs}"
        return [f"{pad}{lhs} = {rhs};"]

    def block(self, body, depth) -> list[str]:
        out: list[str] = []
        for s in body:
            out += self.stmt(s, depth)
        return out

    def stmt(self, s, depth) -> list[str]:
        pad = "    " * depth
        if isinstance(s, ast.Expr):
            if isinstance(s.value, ast.Constant) and isinstance(s.value.value, str):
                return []  # the docstring
            if isinstance(s.value, ast.Call):
                return [f"{pad}{self.call(s.value)};"]
            self.fail(s, "an expression statement")
        if isinstance(s, ast.Assign):
            if len(s.targets) != 1:
                self.fail(s, "a chained assignment")
            return self.assign(s.targets[0], s.value, pad)
        if isinstance(s, ast.AugAssign):
            ops = {ast.Add: "+=", ast.Sub: "-=", ast.Mult: "*=", ast.Div: "/="}
            if type(s.op) not in ops:
                self.fail(s, f"the operator {type(s.op).__name__}=")
            return [f"{pad}{self.target(s.target)} {ops[type(s.op)]} {self.expr(s.value)};"]
        if isinstance(s, ast.If):
            fixed = self.fixed(s.test)
            if fixed is not None:  # a constant parameter: the branch it takes, alone
                return self.block(s.body if fixed else s.orelse, depth)
            out = [f"{pad}if ({self.expr(s.test)}) {{"] + self.block(s.body, depth + 1)
            orelse = s.orelse
            while len(orelse) == 1 and isinstance(orelse[0], ast.If):
                e = orelse[0]
                out += [f"{pad}}} else if ({self.expr(e.test)}) {{"]
                out += self.block(e.body, depth + 1)
                orelse = e.orelse
            if orelse:
                out += [f"{pad}}} else {{"] + self.block(orelse, depth + 1)
            return out + [f"{pad}}}"]
        if isinstance(s, ast.For):
            return self.loop(s, depth)
        if isinstance(s, ast.Break):
            return [f"{pad}break;"]
        if isinstance(s, ast.Continue):
            return [f"{pad}continue;"]
        if isinstance(s, ast.Pass):
            return []
        if isinstance(s, ast.Return):
            return self.ret_stmt(s, pad)
        self.fail(s, f"a statement {type(s).__name__}")

    def fixed(self, test) -> bool | None:
        """The value of an ``if`` test that is a constant parameter (``with_x``), else None."""
        if isinstance(test, ast.Name):
            p = self.param(test.id)
            if isinstance(p, Const) and p.expr in ("0", "1"):
                return p.expr == "1"
        return None

    def loop(self, s, depth) -> list[str]:
        pad = "    " * depth
        it = s.iter
        if not (isinstance(it, ast.Call) and self.call_name(it) == "range"
                and isinstance(s.target, ast.Name) and not s.orelse and 1 <= len(it.args) <= 3):
            self.fail(s, "a for loop other than over range(...)")
        a = it.args
        start, stop = ("0", self.expr(a[0])) if len(a) == 1 else (self.expr(a[0]),
                                                                   self.expr(a[1]))
        step = 1
        if len(a) == 3:
            st = a[2]
            if (isinstance(st, ast.UnaryOp) and isinstance(st.op, ast.USub)
                    and isinstance(st.operand, ast.Constant) and st.operand.value == 1):
                step = -1
            elif not (isinstance(st, ast.Constant) and st.value == 1):
                self.fail(s, "a range step other than 1 or -1")
        v = s.target.id
        if v == "_":
            v = f"it_{depth}"
        self.declare(v, "int", s)
        v = cname(v)
        cmp, inc = ("<", f"++{v}") if step == 1 else (">", f"--{v}")
        head = f"{pad}for ({v} = {start}; {v} {cmp} {stop}; {inc}) {{"
        return [head] + self.block(s.body, depth + 1) + [f"{pad}}}"]

    def ret_stmt(self, s, pad) -> list[str]:
        r = self.ret
        if s.value is None:
            if r is not None:
                self.fail(s, "a bare return in a kernel with a result")
            return [f"{pad}return;"]
        if isinstance(r, tuple):
            if not isinstance(s.value, ast.Tuple) or len(s.value.elts) != len(r):
                self.fail(s, f"a return of other than {len(r)} values")
            out = []
            for i, (e, t) in enumerate(zip(s.value.elts, r, strict=True)):
                v = self.expr(e)
                if t in ("real", "double") and self.type_of(e) != t:
                    v = f"({C_TYPES[t]}){v}"
                out.append(f"{pad}*ret{i} = {v};")
            return out + [f"{pad}return;"]
        if r is None:
            self.fail(s, "a return value in a kernel declared void")
        v = self.expr(s.value)
        if r in ("real", "double") and self.type_of(s.value) != r:
            v = f"({C_TYPES[r]}){v}"
        return [f"{pad}return {v};"]

    # -- the function ----------------------------------------------------------------------
    def text(self) -> str:
        py = getattr(self.k.fn, "py_func", self.k.fn)
        names = list(inspect.signature(py).parameters)
        if set(names) != set(self.k.params):
            raise CompilerError(f"the C signature of {self.k.name} names {sorted(self.k.params)}"
                                f", its parameters are {names} (a generator defect)")
        body = self.block(self.tree.body, 1)
        decl = []
        for n in names:
            p = self.k.params[n]
            if isinstance(p, Const):
                continue
            decl.append(p.decl(cname(n)) if isinstance(p, Arr) else f"{C_TYPES[p]} {cname(n)}")
        r = self.ret
        if isinstance(r, tuple):
            decl += [f"{C_TYPES[t]} *ret{i}" for i, t in enumerate(r)]
            rtype = "void"
        else:
            rtype = "void" if r is None else C_TYPES[r]
        locs: dict[str, list[str]] = {}
        for n, t in self.locals.items():
            locs.setdefault(C_TYPES[t], []).append(cname(n))
        head = [f"    {t} {', '.join(ns)};" for t, ns in locs.items()]
        mod = py.__module__
        return "\n".join(
            [f"/* {mod}.{self.k.name}, translated from its source (passivearm.csource.pyc) */",
             f"static {rtype} k_{self.k.name}({', '.join(decl) or 'void'})", "{"]
            + head + body + ["}", ""])


def translate(kernels: list[Kernel], known: list[Kernel] | tuple = ()) -> str:
    """The C of ``kernels`` (each may call the ones before it, and the ``known`` ones,
    translated elsewhere), in order (module doc)."""
    done: dict[str, Kernel] = {k.name: k for k in known}
    out = []
    for k in kernels:
        out.append(_Function(k, done).text())
        done[k.name] = k
    return "\n".join(out)


__all__ = ["Arr", "Const", "Kernel", "translate"]
