"""``export_c``: a CouplingController as dependency-free C99 (docs/codegen.md).

The controller becomes plain data once (:func:`passivearm.control.compiled.controller_spec`),
and its C is rendered from that data by :mod:`passivearm.csource` (the same text the C
backend of CompiledLaw/CompiledStep compiles); this module adds the example loop, the
README and the manifest, the start posture of the loop, and writes the set.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from passivearm._version import __version__
from passivearm.control.compiled import controller_spec
from passivearm.csource import templates
from passivearm.csource.render import described, render, terms_c
from passivearm.errors import ConfigError, UnsupportedArmError
from passivearm.kernels.reference import REF_EXTERNAL
from passivearm.outdir import OutputSet
from passivearm.safetext import c_comment, markdown_cell


def _loop_reference(kind: int, prefix: str) -> dict:
    """The reference ``example_loop.c`` passes: NULL (the built-in one) when the export has
    one, else its own, y_d = y(q0), yd_d = ydd_d = 0 (hold the controlled coordinates at
    their start values), so the shipped loop runs either way."""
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


def _fmt_inf(v):
    return "none" if math.isinf(v) else f"{v:g}"


def _check_prefix(prefix: object):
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
        files.update(render(spec, controller.arm, controller.coords, p, real,
                            terms_c(controller.arm, controller.coords, p)))
    main = prefix if "double" in reals else f"{prefix}_f32"
    if q0 is None:
        q0 = _default_q0(controller)
    zk = [z * k for z, k in zip(spec["zlim"], spec["ki"], strict=True) if k > 0]
    gains = (f"kp {spec['kp']}, kv {spec['kv']}, ki {spec['ki']}, |K_i z| <= "
             f"{_fmt_inf(min([math.inf] + zk))}")
    sub = dict(P=main, PU=main.upper(), R=spec["r"],
               TMAX_TEXT=", ".join(_fmt_inf(v) for v in spec["tmax"]) or "none",
               ACTIVE=", ".join(str(i) for i in spec["active"]),
               Q0=", ".join(repr(float(v)) for v in q0), VERSION=__version__,
               **_loop_reference(spec["ref_kind"], main))
    policy = f"{spec['policy']} below |mu| = {spec['threshold']:g}"
    files["example_loop.c"] = templates.template("example_loop.c").substitute(
        sub, GAINS=c_comment(gains), **described(spec, c_comment, policy=policy))
    files["README.md"] = templates.template("README.md").substitute(
        sub, GAINS=markdown_cell(gains), **described(spec, markdown_cell, policy=policy))
    manifest = dict(spec, prefix=prefix, precision=precision, files=sorted(files) + [
        "manifest.json"], q0=[float(v) for v in q0])
    files["manifest.json"] = json.dumps(manifest, indent=1) + "\n"
    return files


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
            from passivearm.csource.build import check_compiles

            check_compiles(outs.stage, [n for n in files if n.endswith(".c")])
        outs.commit(summary="manifest.json")
    return out
