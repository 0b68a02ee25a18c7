"""The C text of a coupling controller from its data (:data:`spec`): the header and source
of one precision, rendered from the templates (:mod:`passivearm.csource.templates`) with the
controller's gains, limits, policy and reference as constants and the straight-line terms
emitted from the symbolic model.

    files = render(spec, arm, coords, "pa", "double")    # {"pa.h": ..., "pa.c": ...}

``spec`` is the controller as plain values (the one place a CouplingController becomes it:
:func:`passivearm.control.compiled.controller_spec`): n, r, active, passive, kp, kv, ki,
zlim, tmax, jscale, policy, policy_code, threshold, damping, feedforward, ref_kind,
ref_packed, reference, joints, controlled, arm (the last four: text for comments). ``arm``
and ``coords`` are the model objects the symbolic model is built from (a planar arm, or a
URDF/MJCF chain with its frame coordinates).
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.csource import templates
from passivearm.csource.formulas import regular_c, shared_c
from passivearm.safetext import c_comment


def _c_list(values, real: str) -> str:
    out = []
    for v in np.atleast_1d(np.asarray(values, float)):
        if math.isinf(v):
            out.append("INFINITY" if v > 0 else "-INFINITY")
        else:
            out.append(f"PA_K({float(v)!r})")
    return ", ".join(out) if out else "0"


def _d_list(values) -> str:
    vals = [repr(float(v)) for v in np.atleast_1d(np.asarray(values, float))]
    return ", ".join(vals) if vals else "0.0"


def _reference_c(kind: int, R: np.ndarray) -> tuple[str, str]:
    """(constants, note for the header) of a packed reference
    (:func:`passivearm.control.fast.pack_reference`): its kind and packed values, which
    ``k_reference_kernel`` (the numba kernel's own source, :mod:`passivearm.csource.formulas`)
    evaluates; the kind is a constant, so the compiler keeps only its branch."""
    from passivearm.kernels.reference import REF_EXTERNAL

    consts = (f"static const int REF_KIND = {int(kind)};\n"
              f"#define NREF {len(R)}\n"
              f"static const double REF_PACKED[NREF > 0 ? NREF : 1] = {{{_d_list(R)}}};\n")
    if kind == REF_EXTERNAL:
        return consts, ("\n *           (this export has no built-in reference: ref is required,"
                        "\n *           NULL gives NOREF)")
    return consts, ""


def terms_c(arm, coords, prefix: str) -> tuple[str, tuple[bool, bool]]:
    """The generated C of M, b, y, J_y, Jdot_y qd, and whether it calls tanh, atan2."""
    from passivearm.model.symbolic import symbolic_arm
    from passivearm.model.symbolic.emit import emit_c

    sym = symbolic_arm(arm)
    fn = sym.terms(coords, name="terms")
    text = emit_c(fn, f"{prefix}_terms", prefix=prefix)
    return text, (f"{prefix}_tanh(" in text, f"{prefix}_atan2(" in text)


#: the largest number of joints whose stacked law gets a closed-form (adjugate) solve
STRAIGHT_MAX_N = 3


def solve_c(n: int, prefix: str) -> str:
    """The generated C of the closed-form n x n solve (model.symbolic.model.stacked_solve),
    or "" for n > STRAIGHT_MAX_N (the C then solves by pivoted elimination alone)."""
    if n > STRAIGHT_MAX_N:
        return ""
    from passivearm.model.symbolic.emit import emit_c
    from passivearm.model.symbolic.model import stacked_solve

    return emit_c(stacked_solve(n)[1], f"{prefix}_solve", prefix=prefix)


def render(spec: dict, arm, coords, prefix: str, real: str,
           terms: tuple[str, tuple[bool, bool]] | None = None) -> dict[str, str]:
    """{file name: text} of the header and source of one precision (``"double"`` or
    ``"float"``) of the controller ``spec`` on ``arm`` in ``coords`` (module doc);
    ``terms``: :func:`terms_c` of them with this prefix, if already emitted."""
    from passivearm._version import __version__

    terms_text, (uses_tanh, uses_atan2) = terms or terms_c(arm, coords, prefix)
    n, r = spec["n"], spec["r"]
    solve = solve_c(n, prefix)  # "" where the C solves by pivoted elimination alone
    single = real == "float"
    suffix = "f" if single else ""
    funcs = ", ".join(f + suffix for f in ("sin", "cos", "sqrt", "fabs"))
    consts, note = _reference_c(spec["ref_kind"], np.asarray(spec["ref_packed"], float))
    sub = dict(
        P=prefix, PU=prefix.upper(), VERSION=__version__,
        **described(spec, c_comment, policy=(f"{spec['policy']} below |mu| = "
                                              f"{spec['threshold']:g} (damping "
                                              f"{spec['damping']:g})")),
        REAL=real, N=n, R=r, NP=n - r, REFNOTE=note, FUNCS=funcs,
        SIN="sin" + suffix, COS="cos" + suffix, SQRT="sqrt" + suffix, FABS="fabs" + suffix,
        ACTIVE=", ".join(str(i) for i in spec["active"]),
        PASSIVE_IDX=", ".join(str(i) for i in spec["passive"]) or "0",
        KP=_c_list(spec["kp"], real), KV=_c_list(spec["kv"], real),
        KI=_c_list(spec["ki"], real), ZLIM=_c_list(spec["zlim"], real),
        TMAX=_c_list(spec["tmax"], real), JSCALE=_c_list(spec["jscale"], real),
        POLICY_CODE=spec["policy_code"],
        THRESHOLD=repr(spec["threshold"]), DAMPING=repr(spec["damping"]),
        FEEDFORWARD=int(spec["feedforward"]), REFCONST=consts, SHARED=shared_c(),
        TINY="1e-37" if single else "1e-300", TERMS=terms_text,
        STRAIGHT=int(bool(solve)), SOLVE=solve, REGULAR=regular_c() if solve else "",
        TANH=((templates.template("tanh.c").substitute(P=prefix) if uses_tanh else "")
              + (templates.template("atan2.c").substitute(P=prefix) if uses_atan2 else "")))
    return {f"{prefix}.h": templates.template("header.h").substitute(sub),
            f"{prefix}.c": templates.template("step.c").substitute(sub)}


def described(spec: dict, escape, *, policy: str) -> dict[str, str]:
    """The template fields that hold names and descriptions (ARM, JOINTS, PASSIVE,
    CONTROLLED, REFERENCE, POLICY), each written through ``escape``
    (:func:`passivearm.safetext.c_comment` for the C files, ``markdown_cell`` for the
    README): a name never ends a comment or adds a line, whatever it holds."""
    names = spec["joints"]
    return dict(ARM=escape(spec["arm"]), JOINTS=escape(", ".join(names)),
                PASSIVE=escape(", ".join(names[i] for i in spec["passive"]) or "none"),
                CONTROLLED=escape(", ".join(spec["controlled"])),
                REFERENCE=escape(spec["reference"]), POLICY=escape(policy))


__all__ = ["STRAIGHT_MAX_N", "described", "render", "solve_c", "terms_c"]
