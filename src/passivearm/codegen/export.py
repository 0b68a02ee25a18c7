"""``export_c``: a CouplingController as dependency-free C99 (docs/codegen.md).

The straight-line part of a control step (M, b, y, J_y, Jdot_y qd) is generated from the
symbolic model (:mod:`passivearm.model.symbolic`); the reference, eq (9), the stacked law,
the singularity policy and the saturation are the C twins of the Python kernels
(:mod:`passivearm.codegen.templates`), with the controller's gains, limits, policy and
reference as constants.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from string import Template

import numpy as np

from passivearm.codegen import templates as T
from passivearm.errors import ConfigError, UnsupportedArmError
from passivearm.kernels.law import BOUND_ACCEL, BOUND_LIMIT
from passivearm.outdir import OutputSet
from passivearm.safetext import c_comment, check_names, markdown_cell

#: C flags the tests compile the export with
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")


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


def _reference_c(kind: int, R: np.ndarray, r: int) -> tuple[str, str, str]:
    """(constants, body of reference(), note for the header) for a packed reference
    (:func:`passivearm.control.fast.pack_reference`), specialised to its kind."""
    from passivearm.control.fast import REF_CONSTVEL, REF_EXTERNAL, REF_RAMP, REF_STEP

    zero = ("    for (i = 0; i < R; ++i) {\n        Y[R + i] = 0;\n        Y[2 * R + i] = 0;\n"
            "    }\n")
    if kind == REF_EXTERNAL:
        return ("", "    (void)t;\n    (void)Y;\n    return -1;",
                "\n *           (this export has no built-in reference: ref is required,"
                "\n *           NULL gives NOREF)")
    if kind == REF_STEP:
        consts = (f"static const double REF_T0 = {float(R[0])!r};\n"
                  f"static const int REF_HAS_INITIAL = {int(R[1] != 0.0)};\n"
                  f"static const double REF_TARGET[R] = {{{_d_list(R[2:2 + r])}}};\n"
                  f"static const double REF_INITIAL[R] = {{{_d_list(R[2 + r:2 + 2 * r])}}};\n")
        body = (zero + "    {\n        int use_target = t >= REF_T0 || !REF_HAS_INITIAL;\n"
                "        for (i = 0; i < R; ++i)\n"
                "            Y[i] = (pa_real)(use_target ? REF_TARGET[i] : REF_INITIAL[i]);\n"
                "    }\n    return 1;")
        return consts, body, ""
    if kind == REF_RAMP:
        consts = (f"static const double REF_T0 = {float(R[0])!r};\n"
                  f"static const double REF_RISE = {float(R[1])!r};\n"
                  f"static const double REF_START[R] = {{{_d_list(R[2:2 + r])}}};\n"
                  f"static const double REF_SPEED[R] = {{{_d_list(R[2 + r:2 + 2 * r])}}};\n")
        body = (zero + "    {\n        double t0 = REF_T0, tr = t0 + REF_RISE, "
                "te = t0 + 2 * REF_RISE;\n"
                "        for (i = 0; i < R; ++i) {\n"
                "            double start = REF_START[i], speed = REF_SPEED[i];\n"
                "            if (t < t0) {\n                Y[i] = (pa_real)start;\n"
                "            } else if (t < tr) {\n"
                "                Y[i] = (pa_real)(start + speed * (t - t0));\n"
                "                Y[R + i] = (pa_real)speed;\n"
                "            } else if (t < te) {\n"
                "                Y[i] = (pa_real)(start + speed * (te - t));\n"
                "                Y[R + i] = (pa_real)(-speed);\n"
                "            } else {\n                Y[i] = (pa_real)start;\n            }\n"
                "        }\n    }\n    return 1;")
        return consts, body, ""
    if kind == REF_CONSTVEL:
        consts = (f"static const double REF_T0 = {float(R[0])!r};\n"
                  f"static const double REF_START[R] = {{{_d_list(R[1:1 + r])}}};\n"
                  f"static const double REF_VEL[R] = {{{_d_list(R[1 + r:1 + 2 * r])}}};\n")
        body = (zero + "    for (i = 0; i < R; ++i) {\n"
                "        if (t < REF_T0) {\n            Y[i] = (pa_real)REF_START[i];\n"
                "        } else {\n"
                "            Y[i] = (pa_real)(REF_START[i] + REF_VEL[i] * (t - REF_T0));\n"
                "            Y[R + i] = (pa_real)REF_VEL[i];\n        }\n    }\n    return 1;")
        return consts, body, ""
    raise ConfigError(f"unknown reference kind {kind}")


def _describe_reference(ref) -> str:
    if ref is None:
        return "none (given at each call)"
    name = type(ref).__name__
    fields = getattr(ref, "__dataclass_fields__", None)
    if fields:
        parts = []
        for k in fields:
            v = getattr(ref, k)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            parts.append(f"{k}={v}")
        return f"{name}({', '.join(parts)})"
    return f"{name} (not compiled: given at each call)"


def _loop_reference(kind: int, prefix: str) -> dict:
    """The reference ``example_loop.c`` passes: NULL (the built-in one) when the export has
    one, else its own, y_d = y(q0), yd_d = ydd_d = 0 (hold the controlled coordinates at
    their start values), so the shipped loop runs either way."""
    from passivearm.control.fast import REF_EXTERNAL

    if kind != REF_EXTERNAL:
        return dict(LOOPREF="NULL", LOOPREF_DECL="", LOOPREF_SETUP="")
    setup = ("\n    /* this export has no built-in reference (no --target): the loop passes its"
             "\n       own, holding y at its start value; give yours as y_d, yd_d, ydd_d */"
             "\n    read_state(q, qd);"
             "\n    ${P}_model(q, qd, M, b, y);"
             "\n    for (i = 0; i < 3 * R; ++i)"
             "\n        ref[i] = i < R ? y[i] : 0;"
             "\n    printf(\"no built-in reference: holding y at its start value\\n\");")
    return dict(LOOPREF="ref", LOOPREF_DECL=f" {prefix}_real ref[3 * R];",
                LOOPREF_SETUP=setup.replace("${P}", prefix))


def controller_spec(controller) -> dict:
    """Everything the C text needs from a CouplingController, as plain values."""
    from passivearm.control.fast import REF_EXTERNAL, integral_bounds, pack_reference

    arm = controller.arm
    r, n = controller.r, arm.n
    g = controller.gains
    if controller.reference is None:
        kind, R = REF_EXTERNAL, np.zeros(0)
    else:
        kind, R = pack_reference(controller.reference, r)
    pol = controller.policy
    return dict(n=n, r=r, active=list(arm.actuation.active),
                passive=list(arm.actuation.passive), kp=g.kp.tolist(), kv=g.kv.tolist(),
                ki=g.ki.tolist(), zlim=integral_bounds(g, r).tolist(),
                tmax=arm.actuation.torque_limit_array.tolist(),
                jscale=np.asarray(controller._jscale, float).tolist(), policy=pol.mode,
                policy_code=pol.code, threshold=float(pol.threshold),
                damping=float(pol.damping), feedforward=bool(controller.feedforward),
                ref_kind=int(kind), ref_packed=np.asarray(R, float).tolist(),
                reference=_describe_reference(controller.reference),
                joints=list(check_names(arm.joint_names, "joint name", "export_c")),
                controlled=list(check_names(controller.controlled, "controlled coordinate",
                                            "export_c")),
                arm=repr(arm))


def _terms_c(controller, prefix: str) -> tuple[str, bool]:
    """The generated C of M, b, y, J_y, Jdot_y qd, and whether it calls tanh, atan2."""
    from passivearm.model.symbolic import symbolic_arm
    from passivearm.model.symbolic.emit import emit_c

    sym = symbolic_arm(controller.arm)
    fn = sym.terms(controller.coords, name="terms")
    text = emit_c(fn, f"{prefix}_terms", prefix=prefix)
    return text, (f"{prefix}_tanh(" in text, f"{prefix}_atan2(" in text)


#: the largest number of joints whose stacked law gets a closed-form (adjugate) solve
STRAIGHT_MAX_N = 3


def _solve_c(n: int, prefix: str) -> str:
    """The generated C of the closed-form n x n solve (model.symbolic.model.stacked_solve),
    or "" for n > STRAIGHT_MAX_N (the C then solves by pivoted elimination alone)."""
    if n > STRAIGHT_MAX_N:
        return ""
    from passivearm.model.symbolic.emit import emit_c
    from passivearm.model.symbolic.model import stacked_solve

    return emit_c(stacked_solve(n)[1], f"{prefix}_solve", prefix=prefix)


def _fmt_inf(v):
    return "none" if math.isinf(v) else f"{v:g}"


def render(controller, prefix: str, real: str, spec: dict | None = None,
           terms: tuple[str, bool] | None = None) -> dict[str, str]:
    """{file name: text} of the header and source of one precision (``"double"`` or
    ``"float"``)."""
    from passivearm._version import __version__

    spec = spec or controller_spec(controller)
    terms_text, (uses_tanh, uses_atan2) = terms or _terms_c(controller, prefix)
    n, r = spec["n"], spec["r"]
    solve = _solve_c(n, prefix)  # "" where the C solves by pivoted elimination alone
    single = real == "float"
    suffix = "f" if single else ""
    funcs = ", ".join(f + suffix for f in ("sin", "cos", "sqrt", "fabs"))
    consts, body, note = _reference_c(spec["ref_kind"], np.asarray(spec["ref_packed"]), r)
    sub = dict(
        P=prefix, PU=prefix.upper(), VERSION=__version__,
        **_described(spec, c_comment, policy=(f"{spec['policy']} below |mu| = "
                                              f"{spec['threshold']:g} (damping "
                                              f"{spec['damping']:g})")),
        REAL=real, N=n, R=r, NP=n - r, REFNOTE=note, FUNCS=funcs,
        SIN="sin" + suffix, COS="cos" + suffix, SQRT="sqrt" + suffix, FABS="fabs" + suffix,
        ACTIVE=", ".join(str(i) for i in spec["active"]),
        PASSIVE_IDX=", ".join(str(i) for i in spec["passive"]) or "0",
        KP=_c_list(spec["kp"], real), KV=_c_list(spec["kv"], real),
        KI=_c_list(spec["ki"], real), ZLIM=_c_list(spec["zlim"], real),
        TMAX=_c_list(spec["tmax"], real), JSCALE=_c_list(spec["jscale"], real),
        BOUND_LIMIT=repr(float(BOUND_LIMIT)), BOUND_ACCEL=repr(float(BOUND_ACCEL)),
        POLICY_CODE=spec["policy_code"],
        THRESHOLD=repr(spec["threshold"]), DAMPING=repr(spec["damping"]),
        FEEDFORWARD=int(spec["feedforward"]), REFCONST=consts, REFCODE=body,
        TINY="1e-37" if single else "1e-300", TERMS=terms_text,
        STRAIGHT=int(bool(solve)), SOLVE=solve,
        TANH=((Template(T.TANH).substitute(P=prefix) if uses_tanh else "")
              + (Template(T.ATAN2).substitute(P=prefix) if uses_atan2 else "")))
    return {f"{prefix}.h": Template(T.HEADER).substitute(sub),
            f"{prefix}.c": Template(T.SOURCE).substitute(sub)}


def _described(spec: dict, escape, *, policy: str) -> dict[str, str]:
    """The template fields that hold names and descriptions (ARM, JOINTS, PASSIVE,
    CONTROLLED, REFERENCE, POLICY), each written through ``escape``
    (:func:`passivearm.safetext.c_comment` for the C files, ``markdown_cell`` for the
    README): a name never ends a comment or adds a line, whatever it holds."""
    names = spec["joints"]
    return dict(ARM=escape(spec["arm"]), JOINTS=escape(", ".join(names)),
                PASSIVE=escape(", ".join(names[i] for i in spec["passive"]) or "none"),
                CONTROLLED=escape(", ".join(spec["controlled"])),
                REFERENCE=escape(spec["reference"]), POLICY=escape(policy))


def _check_prefix(prefix: str):
    if not (isinstance(prefix, str) and prefix.isidentifier() and prefix.isascii()
            and prefix == prefix.lower()):
        raise ConfigError(f"C prefix {prefix!r} must be a lower-case C identifier such as "
                          "'pa' or 'arm_ctrl'")


def _as_controller(target, kwargs):
    from passivearm.control.coupling import CouplingController

    if isinstance(target, CouplingController):
        if kwargs:
            raise ConfigError(f"export_c of a controller takes no controller settings "
                              f"({', '.join(kwargs)}); set them on the controller")
        return target
    from passivearm.model.base import Arm

    if isinstance(target, Arm):
        if "controlled" not in kwargs:
            raise ConfigError("export_c(arm, ...) needs controlled=[...] (one coordinate per "
                              "motor), or pass a CouplingController")
        controlled = kwargs.pop("controlled")
        kwargs.setdefault("reference", None)
        return CouplingController(target, controlled, **kwargs)
    raise UnsupportedArmError(f"export_c takes a CouplingController or an arm, not "
                              f"{type(target).__name__}")


def export_files(controller, *, prefix: str = "pa", precision: str = "both",
                 q0=None) -> dict[str, str]:
    """{file name: text} of an export (see :func:`export_c`), nothing written."""
    if precision not in ("both", "double", "float"):
        raise ConfigError(f"precision {precision!r}: use 'double', 'float' or 'both'")
    _check_prefix(prefix)
    spec = controller_spec(controller)
    files: dict[str, str] = {}
    reals = {"double": ["double"], "float": ["float"], "both": ["double", "float"]}[precision]
    for real in reals:
        p = prefix if real == "double" else f"{prefix}_f32"
        files.update(render(controller, p, real, spec, _terms_c(controller, p)))
    main = prefix if "double" in reals else f"{prefix}_f32"
    if q0 is None:
        q0 = _default_q0(controller)
    zk = [z * k for z, k in zip(spec["zlim"], spec["ki"], strict=True) if k > 0]
    gains = (f"kp {spec['kp']}, kv {spec['kv']}, ki {spec['ki']}, |K_i z| <= "
             f"{_fmt_inf(min([math.inf] + zk))}")
    sub = dict(P=main, PU=main.upper(), R=spec["r"],
               TMAX_TEXT=", ".join(_fmt_inf(v) for v in spec["tmax"]) or "none",
               ACTIVE=", ".join(str(i) for i in spec["active"]),
               Q0=", ".join(repr(float(v)) for v in q0), VERSION=_version(),
               **_loop_reference(spec["ref_kind"], main))
    policy = f"{spec['policy']} below |mu| = {spec['threshold']:g}"
    files["example_loop.c"] = Template(T.EXAMPLE).substitute(
        sub, GAINS=c_comment(gains), **_described(spec, c_comment, policy=policy))
    files["README.md"] = Template(T.README).substitute(
        sub, GAINS=markdown_cell(gains), **_described(spec, markdown_cell, policy=policy))
    manifest = dict(spec, prefix=prefix, precision=precision, files=sorted(files) + [
        "manifest.json"], q0=[float(v) for v in q0])
    files["manifest.json"] = json.dumps(manifest, indent=1) + "\n"
    return files


def _version():
    from passivearm._version import __version__

    return __version__


#: the example loop starts where |mu| is at least this many times the policy's threshold
#: (at most START_CAP: mu lies in [-1, 1])
START_MARGIN = 10.0
START_CAP = 0.1
#: random postures tried for it (seeded: the same start on every export)
START_TRIES = 256


def _start_measure(controller, q) -> float:
    """|mu| of ``controller`` at rest at q (0 where not finite)."""
    from passivearm.control.law import measure_scales, singularity_measure

    arm = controller.arm
    zero = np.zeros(arm.n)
    try:
        M, _ = arm.mass_and_bias(q, zero)
        _, Jy, _ = controller.coords.evaluate(q, zero)
        mu = singularity_measure(M, Jy, passive=arm.actuation.passive,
                                 row_scale=measure_scales(controller.coords))
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        return 0.0
    return abs(mu) if math.isfinite(mu) else 0.0


def start_need(controller) -> float:
    """The |mu| the example loop's start posture needs (:func:`_default_q0`)."""
    return min(START_MARGIN * controller.policy.threshold, START_CAP)


def _default_q0(controller):
    """A start state for the example loop where the controller is regular (|mu| >=
    :func:`start_need`), so that the shipped loop runs: a 2-link planar arm's regular
    posture with the tip at 2/3 of its reach, else the passive joints at 0.5 rad with the
    others at 0, else the first such of START_TRIES seeded postures inside the joint limits
    (+-pi/2 where none), else the best of them."""
    arm = controller.arm
    need = start_need(controller)
    from passivearm.model.planar import PlanarArm

    cands = []
    if isinstance(arm, PlanarArm) and arm.n == 2:
        try:
            cands.append(np.asarray(arm.inverse_kinematics(
                0.4 * arm.lengths.sum() / 0.6, 0.0), float))
        except Exception:  # noqa: BLE001 - any failure: the other candidates
            pass
    q = np.zeros(arm.n)
    q[arm.actuation.passive] = 0.5
    cands.append(q)
    lim = np.array(getattr(arm, "joint_limits", np.tile([-np.inf, np.inf], (arm.n, 1))),
                   float)
    lo = np.where(np.isfinite(lim[:, 0]), lim[:, 0], -np.pi / 2)
    hi = np.where(np.isfinite(lim[:, 1]), lim[:, 1], np.pi / 2)
    rng = np.random.default_rng(0)
    best, best_mu = cands[-1], -1.0
    for k in range(len(cands) + START_TRIES):
        q = cands[k] if k < len(cands) else rng.uniform(lo, hi)
        mu = _start_measure(controller, q)
        if mu >= need:
            return q
        if mu > best_mu:
            best, best_mu = q, mu
    return best


def export_c(target, out_dir, *, prefix: str = "pa", precision: str = "both", q0=None,
             compile_check: bool = True, **controller_kwargs) -> Path:
    """Write a controller as dependency-free C99 into ``out_dir`` (docs/codegen.md).

    Parameters
    ----------
    target : a :class:`~passivearm.control.CouplingController`, or an arm with the
        controller's settings as keywords (``controlled=``, ``reference=``, ``gains=``,
        ``policy=``, ``feedforward=``).
    out_dir : a new or empty directory, or one holding only a previous export (replaced).
    prefix : the C symbol prefix (``pa_step``, ``pa.h``); the single-precision files get
        ``<prefix>_f32``.
    precision : ``"double"``, ``"float"`` or ``"both"`` (default).
    q0 : (n,) start state of the simulated arm in ``example_loop.c``.
    compile_check : compile the sources with ``cc -std=c99 -Wall -Wextra -Werror -pedantic``
        when a C compiler is installed (a one-line notice says when none is).

    Returns the directory. Raises :class:`~passivearm.errors.UnsupportedArmError` for an arm
    or coordinate the symbolic model does not support, :class:`ActuationError` for a number
    of controlled coordinates other than the motors', :class:`ConfigError` for an output
    directory holding other files (any file passivearm did not write and record by its hash
    in the folder's manifest, :mod:`passivearm.outdir`). Everything is staged inside the
    directory and moved in as one set, so a failed export leaves nothing behind.
    """
    controller = _as_controller(target, dict(controller_kwargs))
    out = Path(out_dir)
    files = export_files(controller, prefix=prefix, precision=precision, q0=q0)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"output {out} exists and is not a directory; choose a new "
                          "directory")
    # the folder is the export: every visible file in it must be one passivearm wrote and
    # recorded with its hash (passivearm.outdir); a manifest.json is read by CController,
    # never to decide what to delete
    with OutputSet(out, exclusive=True, label="output") as outs:
        for name, text in files.items():
            (outs.stage / name).write_text(text)
        if compile_check:
            from passivearm.codegen.build import check_compiles

            check_compiles(outs.stage, [n for n in files if n.endswith(".c")])
        outs.commit(summary="manifest.json")
    return out
