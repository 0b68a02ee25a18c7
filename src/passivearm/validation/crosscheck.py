"""Cross-validation of the paper's arm across three engines (``passivearm crosscheck``).

The arm of docs/method.md section 6 exists three times: the closed-form planar model
(:func:`~passivearm.model.planar.paper_arm`), the URDF file on Pinocchio and the MJCF file on
MuJoCo (both shipped in ``passivearm/data/models``). This module checks that

1. **models** agree: M(q), b(q, qd), the tip Jacobian J(q) and Jdot qd at random states,
   max |difference| below ``model_tol`` (1e-10) for every pair;
2. **kinematics** are right: J and Jdot qd of the URDF and MJCF arms against central finite
   differences of the tip position and of J qd along the motion;
3. **closed loops** agree: the paper's step responses (Fig. 4 (a) y -> 0.05 m, (b) x -> 0.45 m
   from rest at x = 0.4, y = 0, both elbow branches) run by the coupling controller on the
   built-in RK4 simulator and on MuJoCo's RK4, max tip distance over ``duration`` (3 s)
   below ``trajectory_tol`` (1e-6 m).

Run ``python -m passivearm.validation.crosscheck [--out DIR]`` or ``passivearm crosscheck``; the
exit status is 0 when every check passes. Pinocchio and MuJoCo are imported when a check runs.

Any other arm: ``passivearm crosscheck --model my_arm.urdf`` (or ``.xml``) checks that file
instead (:func:`check_model`): its M and b against another engine's parse of the same file
at random states (a URDF: Pinocchio against MuJoCo's URDF importer; an MJCF: MuJoCo against
Pinocchio's MJCF reader, ``pinocchio.buildModelFromMJCF``, and MuJoCo's inverse dynamics
``mj_inverse``), and the Jacobian and Jdot qd of every frame origin against finite
differences.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from passivearm._optional import require
from passivearm.control import CouplingController, SingularityPolicy, Step
from passivearm.data.models import path as model_path
from passivearm.errors import ConfigError, ModelFileError
from passivearm.model.friction import coulomb_friction
from passivearm.model.loading import load
from passivearm.model.planar import paper_arm
from passivearm.model.urdf import load_urdf
from passivearm.outdir import check_out_file
from passivearm.sim import simulate
from passivearm.sim.result import atomic_write

#: default tolerances: model quantities (SI units of each) and tip trajectories (m)
MODEL_TOL = 1e-10
TRAJECTORY_TOL = 1e-6
#: finite-difference tolerance (relative to the quantity's scale); central differences, h=1e-6
FD_TOL = 1e-7


def _arms():
    from passivearm.model.mjcf import load_mjcf  # needs MuJoCo, imported when a check runs

    return {"planar": paper_arm(), "urdf": load_urdf(model_path("arai_tachi.urdf")),
            "mjcf": load_mjcf(model_path("arai_tachi.xml"))}


_TIP = {"planar": ["x", "y"], "urdf": ["tip.x", "tip.y"], "mjcf": ["tip.x", "tip.y"]}


def _worse(a: float, b: float) -> float:
    """max(a, b) where a NaN wins (the builtin max drops a NaN second argument): a NaN
    difference must fail the check, never pass it."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


def _check_states(states) -> int:
    if isinstance(states, bool) or not isinstance(states, (int, np.integer)) or states < 1:
        raise ConfigError(f"--states {states!r}: give a whole number of random states >= 1")
    return int(states)


def _strict(x):
    """The report with NaN/inf as None (strict JSON)."""
    if isinstance(x, dict):
        return {k: _strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_strict(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def compare_models(arms: dict, *, states: int = 100, seed: int = 0) -> dict:
    """Max |difference| of M, b, J, Jdot qd between each pair of ``arms`` at random states.

    States: q uniform in [-pi, pi]^n, qd uniform in [-5, 5]^n rad/s, from
    ``numpy.random.default_rng(seed)``. Returns {"planar-urdf": {"M": .., "b": .., "J": ..,
    "Jdqd": ..}, ...} in kg m^2, N m, m, m/s^2.
    """
    rng = np.random.default_rng(seed)
    names = list(arms)
    n = arms[names[0]].n
    coords = {k: arms[k].coordinates(_TIP[k]) for k in names}
    pairs = {f"{a}-{b}": {"M": 0.0, "b": 0.0, "J": 0.0, "Jdqd": 0.0}
             for i, a in enumerate(names) for b in names[i + 1:]}
    for _ in range(states):
        q = rng.uniform(-np.pi, np.pi, n)
        qd = rng.uniform(-5.0, 5.0, n)
        vals = {}
        for k in names:
            M, b = arms[k].mass_and_bias(q, qd)
            _, J, a = coords[k].evaluate(q, qd)
            vals[k] = {"M": M, "b": b, "J": J, "Jdqd": a}
        for i, a in enumerate(names):
            for bname in names[i + 1:]:
                d = pairs[f"{a}-{bname}"]
                for key in d:
                    d[key] = _worse(d[key], float(np.abs(vals[a][key]
                                                         - vals[bname][key]).max()))
    return pairs


def finite_difference_errors(arm, names, *, states: int = 20, seed: int = 1,
                             h: float = 1e-6) -> dict:
    """Max error of J and Jdot qd of ``arm.coordinates(names)`` against central differences.

    J_fd[:, i] = (p(q + h e_i) - p(q - h e_i)) / 2h and
    (Jdot qd)_fd = (J(q + h qd) - J(q - h qd)) qd / 2h. Errors are relative to
    max(1, |reference|). Returns {"J": .., "Jdqd": ..}.
    """
    rng = np.random.default_rng(seed)
    cs = arm.coordinates(list(names))
    n = arm.n
    err = {"J": 0.0, "Jdqd": 0.0}
    for _ in range(states):
        q = rng.uniform(-np.pi, np.pi, n)
        qd = rng.uniform(-3.0, 3.0, n)
        _, J, a = cs.evaluate(q, qd)
        Jfd = np.column_stack([(cs.value(q + h * e) - cs.value(q - h * e)) / (2 * h)
                               for e in np.eye(n)])
        afd = (cs.jacobian(q + h * qd) - cs.jacobian(q - h * qd)) @ qd / (2 * h)
        err["J"] = _worse(err["J"], float(np.abs(J - Jfd).max()
                                          / np.maximum(1.0, np.abs(Jfd).max())))
        err["Jdqd"] = _worse(err["Jdqd"],
                             float(np.abs(a - afd).max() / np.maximum(1.0, np.abs(afd).max())))
    return err


def compare_with_mujoco(arm, *, states: int = 100, seed: int = 0) -> dict:
    """Max |difference| of ``arm``'s M and b from MuJoCo's own at random states.

    URDF arms (Pinocchio) are compared with MuJoCo's import of the same file
    (:meth:`~passivearm.model.urdf.UrdfArm.to_mujoco`): M against ``mj_fullM``, b against
    ``qfrc_bias - qfrc_passive`` (+ the regularised friction). MJCF arms are compared with
    MuJoCo's inverse dynamics, a separate code path: M qdd + b against ``qfrc_inverse``
    (constraints off) for a random qdd; both their M and b are reported as that residual.
    q uniform in [-pi, pi]^n (hinge) or [-0.2, 0.2] m (slide), qd in [-3, 3]^n, qdd in
    [-5, 5]^n. Returns {"M": .., "b": ..} in kg m^2 and N m.
    """
    mujoco = require("mujoco", "models", "compare_with_mujoco")

    rng = np.random.default_rng(seed)
    kinds = getattr(arm, "joint_kinds", ("hinge",) * arm.n)
    span = np.array([0.2 if k == "slide" else np.pi for k in kinds])
    err = {"M": 0.0, "b": 0.0}
    if hasattr(arm, "to_mujoco"):
        twin = arm.to_mujoco()
        for _ in range(states):
            q, qd = rng.uniform(-span, span), rng.uniform(-3.0, 3.0, arm.n)
            (M, b), (M0, b0) = arm.mass_and_bias(q, qd), twin.mass_and_bias(q, qd)
            err["M"] = _worse(err["M"], float(np.abs(M - M0).max()))
            err["b"] = _worse(err["b"], float(np.abs(b - b0).max()))
        return err
    m = copy.copy(arm.model)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    for _ in range(states):
        q, qd = rng.uniform(-span, span), rng.uniform(-3.0, 3.0, arm.n)
        qdd = rng.uniform(-5.0, 5.0, arm.n)
        M, b = arm.mass_and_bias(q, qd)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        fr = coulomb_friction(qd, arm.friction, arm.friction_velocity)
        res = float(np.abs(M @ qdd + b - fr - d.qfrc_inverse).max())
        err["M"] = _worse(err["M"], res)
        err["b"] = _worse(err["b"], res)
    return err


def compare_with_pinocchio_mjcf(arm, path, *, states: int = 100, seed: int = 0) -> dict:
    """Max |difference| of an MJCF arm's M and b (MuJoCo) from Pinocchio's own parse of the
    same file (``pinocchio.buildModelFromMJCF``), an independent reader of MJCF: M against
    ``crba`` (+ armature if Pinocchio's model has none), b against ``nonLinearEffects`` +
    damping qd + the regularised friction. Joints are matched by name (continuous joints
    through their cos/sin). q, qd as in :func:`compare_with_mujoco`. Returns {"M": .., "b":
    ..} in kg m^2 and N m; a joint Pinocchio does not read (or reads with another kind)
    raises ModelFileError."""
    pin = require("pinocchio", "models", "the Pinocchio MJCF cross-check")
    try:
        pm = pin.buildModelFromMJCF(str(path))
    except Exception as exc:  # Pinocchio's own message
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelFileError(f"Pinocchio cannot read MJCF {path}: {msg}") from None
    pm.gravity.linear = np.asarray(arm.gravity, float)  # <option gravity> / the flag
    pd = pm.createData()
    if pm.nv != arm.n:
        raise ModelFileError(f"Pinocchio reads {path} with {pm.nv} dofs, MuJoCo with {arm.n}")
    jq, jv, two = [], [], []
    if all(pm.existJointName(name) for name in arm.joint_names):
        for name in arm.joint_names:
            jm = pm.joints[pm.getJointId(name)]
            jq.append(jm.idx_q)
            jv.append(jm.idx_v)
            two.append(jm.nq == 2)
    elif pm.nq == pm.nv:
        # several joints in one body become one composite joint in Pinocchio: its dofs keep
        # the file's order, which is MuJoCo's dof order too
        jq, jv, two = list(range(arm.n)), list(range(arm.n)), [False] * arm.n
    else:
        raise ModelFileError(f"Pinocchio's MJCF reader names the joints of {path} otherwise "
                             f"than MuJoCo and has continuous ones; cannot match them")
    jv_idx = np.array(jv)
    add_arm = bool(np.allclose(np.asarray(pm.armature), 0.0))
    rng = np.random.default_rng(seed)
    kinds = getattr(arm, "joint_kinds", ("hinge",) * arm.n)
    span = np.array([0.2 if k == "slide" else np.pi for k in kinds])
    err = {"M": 0.0, "b": 0.0}
    for _ in range(states):
        q, qd = rng.uniform(-span, span), rng.uniform(-3.0, 3.0, arm.n)
        pq = np.array(pin.neutral(pm))
        v = np.zeros(pm.nv)
        for i in range(arm.n):
            if two[i]:
                pq[jq[i]], pq[jq[i] + 1] = np.cos(q[i]), np.sin(q[i])
            else:
                pq[jq[i]] = q[i]
            v[jv_idx[i]] = qd[i]
        Mp = np.array(pin.crba(pm, pd, pq))
        Mp = (np.triu(Mp) + np.triu(Mp, 1).T)[np.ix_(jv_idx, jv_idx)]
        if add_arm:
            Mp = Mp + np.diag(arm.armature)
        bp = (np.array(pin.nonLinearEffects(pm, pd, pq, v))[jv_idx] + arm.damping * qd
              + coulomb_friction(qd, arm.friction, arm.friction_velocity))
        M, b = arm.mass_and_bias(q, qd)
        err["M"] = max(err["M"], float(np.abs(M - Mp).max()))
        err["b"] = max(err["b"], float(np.abs(b - bp).max()))
    return err


def pinocchio_mjcf_unsupported(path, arm) -> str:
    """Why Pinocchio's MJCF reader cannot be compared on this file ('' if it can): it does
    not derive inertia from geoms (a moving body without <inertial>) nor model joint springs
    or MuJoCo's included files."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return "the file is not plain XML"
    if root.find(".//include") is not None:
        return "the file uses <include>"
    for body in root.iter("body"):
        if body.find("joint") is not None and body.find("inertial") is None:
            return (f"body {body.get('name', '?')!r} takes its inertia from geoms, which "
                    f"Pinocchio's reader does not compute")
    m = getattr(arm, "model", None)
    if m is not None and np.any(np.asarray(m.jnt_stiffness) != 0):
        return "joint springs (stiffness) are not read by Pinocchio"
    return ""


def load_model(path, *, passive=None, freeze=None):
    """An arm from a .urdf (Pinocchio) or MJCF (MuJoCo) file: :func:`passivearm.load`
    (``freeze``: joints removed at fixed values, URDF only, see load_urdf)."""
    if freeze is None:
        return load(path, passive=passive)
    return load(path, passive=passive, freeze=freeze)


#: the checks check_model reports progress on: load, MuJoCo, Pinocchio's MJCF reader, FD
MODEL_CHECKS = 4


def check_model(path, *, passive=None, states: int = 100, seed: int = 0,
                model_tol: float = MODEL_TOL, progress=None) -> dict:
    """The checks of :func:`compare_with_mujoco` and :func:`finite_difference_errors` (every
    frame origin's x, y, z) for one model file; ``passed`` when within the tolerances.
    ``progress(note)`` after each of the :data:`MODEL_CHECKS` checks (a progress line)."""
    mujoco = require("mujoco", "models", "check_model")
    step = progress or (lambda note: None)

    states = _check_states(states)
    arm = load_model(path, passive=passive)
    step("model loaded")
    models = {"mujoco": compare_with_mujoco(arm, states=states, seed=seed)}
    step("M and b against MuJoCo")
    notes = []
    if not hasattr(arm, "to_mujoco"):  # MJCF: also against Pinocchio's independent reader
        why = pinocchio_mjcf_unsupported(path, arm)
        if why:
            notes.append(f"Pinocchio's MJCF reader skipped: {why}")
        else:
            models["pinocchio_mjcf"] = compare_with_pinocchio_mjcf(arm, path, states=states,
                                                                   seed=seed)
    step("against Pinocchio's MJCF reader" if "pinocchio_mjcf" in models else
         "Pinocchio's MJCF reader not applicable")
    frames = [f for f in arm.frame_names()][:20]
    names = [f"{f}.{c}" for f in frames for c in "xyz"]
    fd = finite_difference_errors(arm, names, states=min(states, 20), seed=seed + 1)
    step("finite differences of the frames")
    passed = (all(v <= model_tol for d in models.values() for v in d.values())
              and all(v <= FD_TOL for v in fd.values()))
    return {"model": str(path), "joints": list(arm.joint_names),
            "passive": [arm.joint_names[i] for i in arm.actuation.passive],
            "models": models, "finite_differences": {"frames": fd}, "notes": notes,
            "tolerances": {"model": model_tol, "finite_difference": FD_TOL},
            "versions": {"mujoco": mujoco.__version__}, "passed": bool(passed)}


def step_cases():
    """The paper's Fig. 4 step responses: (label, controlled, target (m), elbow branch)."""
    return [(f"fig4{tag}_{'up' if br > 0 else 'down'}", c, tgt, br)
            for tag, c, tgt in (("a", "y", 0.05), ("b", "x", 0.45)) for br in (+1, -1)]


def compare_step_responses(arms: dict, *, duration: float = 3.0, dt_control: float = 1e-3,
                           substeps: int = 10, progress=None) -> dict:
    """Tip trajectories of the Fig. 4 step responses on the built-in simulator and MuJoCo.

    The same :class:`~passivearm.control.CouplingController` (on the closed-form model,
    default gains, the ``"damped"`` singularity policy so that every run lasts ``duration``)
    drives the closed-form arm on :func:`passivearm.sim.simulate` and the MJCF arm on
    :func:`passivearm.sim.mujoco_engine.simulate_mujoco`, both RK4 with h = dt / substeps.
    Returns per case: max tip distance (m), final controlled value (m) of each engine.
    ``progress(note)`` is called after each case.
    """
    # MuJoCo is an optional dependency: imported where it is used, so that importing this
    # module (the crosscheck subcommand's --help) works without it
    from passivearm.sim.mujoco_engine import simulate_mujoco

    planar, mj = arms["planar"], arms["mjcf"]
    out = {}
    for label, coord, target, branch in step_cases():
        q0 = planar.inverse_kinematics(0.4, 0.0, branch=branch)

        def controller(coord=coord, target=target):
            return CouplingController(planar, [coord], reference=Step(np.array([target])),
                                      policy=SingularityPolicy("damped"))

        ra = simulate(planar, controller(), q0=q0, duration=duration, dt_control=dt_control,
                      substeps=substeps, log=["x", "y"])
        rb = simulate_mujoco(mj, controller(), q0=q0, duration=duration,
                             dt_control=dt_control, substeps=substeps, log=["tip.x", "tip.y"])
        dist = np.linalg.norm(ra.p - rb.p, axis=1)
        k = "xy".index(coord)
        out[label] = {"controlled": coord, "target_m": target, "branch": branch,
                      "q0_rad": q0.tolist(), "samples": int(len(ra.t)),
                      "max_tip_distance_m": float(dist.max()),
                      "final_builtin_m": float(ra.p[-1, k]),
                      "final_mujoco_m": float(rb.p[-1, k]),
                      "min_abs_measure": float(np.nanmin(np.abs(ra.measure)))}
        if progress is not None:
            progress(f"step response {label}")
    return out


#: the checks run_crosscheck reports progress on: load, models, 2 finite differences, 4 steps
CHECKS = 8


def run_crosscheck(out=None, *, states: int = 100, seed: int = 0, duration: float = 3.0,
                   model_tol: float = MODEL_TOL, trajectory_tol: float = TRAJECTORY_TOL,
                   progress=None) -> dict:
    """Run every check of the module doc and return the report.

    Parameters
    ----------
    out : path, optional
        Write the report as JSON: to ``out`` if it ends in ``.json``, else to
        ``out/crosscheck.json``.
    states : random states for the model comparison.  seed : their generator's seed.
    duration : length of each closed-loop run, s.
    model_tol, trajectory_tol : pass thresholds (SI units; m for trajectories).
    progress : ``progress(note)`` after each of the :data:`CHECKS` checks (a progress line).

    Returns
    -------
    dict
        ``{"models": .., "finite_differences": .., "step_responses": .., "tolerances": ..,
        "versions": .., "passed": bool}``.
    """
    mujoco = require("mujoco", "models", "run_crosscheck")
    pinocchio = require("pinocchio", "models", "run_crosscheck")

    states = _check_states(states)
    if out is not None:
        out = _out_file(out)
    step = progress or (lambda note: None)
    arms = _arms()
    step("models loaded")
    models = compare_models(arms, states=states, seed=seed)
    step(f"M, b, J on {states} states")
    fd = {}
    for k in ("urdf", "mjcf"):
        fd[k] = finite_difference_errors(arms[k], _TIP[k] + ["link2.angle"])
        step(f"finite differences {k}")
    steps = compare_step_responses(arms, duration=duration, progress=step)
    passed = (all(v <= model_tol for d in models.values() for v in d.values())
              and all(v <= FD_TOL for d in fd.values() for v in d.values())
              and all(c["max_tip_distance_m"] <= trajectory_tol for c in steps.values()))
    report = {
        "models": models, "finite_differences": fd, "step_responses": steps,
        "tolerances": {"model": model_tol, "finite_difference": FD_TOL,
                       "trajectory_m": trajectory_tol},
        "config": {"states": states, "seed": seed, "duration_s": duration,
                   "dt_control_s": 1e-3, "substeps": 10, "integrator": "RK4"},
        "versions": {"mujoco": mujoco.__version__, "pinocchio": pinocchio.__version__},
        "passed": bool(passed),
    }
    if out is not None:
        atomic_write(out, lambda f: json.dump(_strict(report), f, indent=2, allow_nan=False))
        report["written"] = str(out)
    return report


def _out_file(out) -> Path:
    """The report's path for ``--out`` (a .json file, or a folder for crosscheck.json),
    checked writable before any work (:func:`passivearm.outdir.check_out_file`)."""
    p = Path(out)
    return check_out_file(p if p.suffix == ".json" else p / "crosscheck.json", "--out")


def format_report(report: dict) -> str:
    """The report as a few human-readable lines."""
    lines = [f"model file {report['model']}: joints {report['joints']}, passive "
             f"{report['passive']}"] if "model" in report else []
    lines.append("models (max |difference| over random states):")
    for pair, d in report["models"].items():
        lines.append(f"  {pair:12s} " + "  ".join(f"{k} {v:.1e}" for k, v in d.items()))
    lines.append("finite differences (relative error):")
    for k, d in report["finite_differences"].items():
        lines.append(f"  {k:12s} " + "  ".join(f"{q} {v:.1e}" for q, v in d.items()))
    if "step_responses" in report:
        lines.append("step responses, built-in vs MuJoCo (max tip distance):")
    for label, c in report.get("step_responses", {}).items():
        lines.append(f"  {label:14s} {c['max_tip_distance_m']:.1e} m   final "
                     f"{c['controlled']} = {c['final_builtin_m']:.6f} / "
                     f"{c['final_mujoco_m']:.6f} m")
    lines += [f"note: {n}" for n in report.get("notes", ())]
    lines.append("PASSED" if report["passed"] else "FAILED")
    return "\n".join(lines)


def _run(args) -> int:
    _check_states(args.states)
    require("mujoco", "models", "passivearm crosscheck")
    if not args.model or not args.model.lower().endswith((".xml", ".mjcf")):
        require("pinocchio", "models", "passivearm crosscheck")
    from passivearm._progress import Progress

    quiet = getattr(args, "quiet", False)
    if args.model:
        p = None if args.out is None else _out_file(args.out)
        with Progress("crosscheck", MODEL_CHECKS, "checks", heartbeat=True, defer=True,
                      enabled=not quiet) as bar:
            report = check_model(args.model, passive=args.passive, states=args.states,
                                 seed=args.seed, progress=lambda note: bar.step(note=note))
        if p is not None:
            atomic_write(p, lambda f: json.dump(_strict(report), f, indent=2, allow_nan=False))
            report["written"] = str(p)
    else:
        with Progress("crosscheck", CHECKS, "checks", heartbeat=True, defer=True,
                      enabled=not quiet) as bar:
            report = run_crosscheck(args.out, states=args.states, seed=args.seed,
                                    progress=lambda note: bar.step(note=note))
    print(format_report(report))
    if "written" in report:
        print(f"report written to {report['written']}")
    return 0 if report["passed"] else 1


def _add_arguments(p, list_option=None) -> None:
    """The options of ``crosscheck``; ``list_option(p, flag, **kw)`` declares a list option
    (the CLI's one list grammar, ``passivearm.cli._args.add_list``)."""
    p.add_argument("--out", default=None, help="write the JSON report to this file or folder")
    p.add_argument("--states", type=int, default=100, help="random states")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--model", default=None,
                   help="check this URDF or MJCF file against MuJoCo instead of the paper's arm")
    (list_option or (lambda p, *f, **kw: p.add_argument(*f, nargs="+", **kw)))(
        p, "--passive", default=None, metavar="JOINT",
        help="with --model: the passive joints (default: the file's)")


def main(argv=None) -> int:
    """``python -m passivearm.validation.crosscheck``."""
    parser = argparse.ArgumentParser(prog="python -m passivearm.validation.crosscheck",
                                     description=__doc__.split("\n\n")[0])
    _add_arguments(parser)
    return _run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
