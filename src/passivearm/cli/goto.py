"""``passivearm goto X Y``: move the paper's arm's tip to (X, Y) m with the brake and stop;
``passivearm goto --model FILE --passive J --goal ...``: the same for a URDF or MJCF arm.

    passivearm goto 0.1 0.05 --start-x 0.4 --start-y 0 --branch 1 --out runs/goto
    passivearm goto --model ur5.urdf --passive wrist_1_joint --q0 0 -1.57 1.57 -1.57 -1.57 0 \
        --goal tool0 0.4 0.25 0.35 3.14159 0 0 --out runs/ur5

A model-file goal is ``FRAME X Y Z`` (m), ``FRAME X Y Z ROLL PITCH YAW`` (m, rad) or
``joints Q1 ... Qn`` (:mod:`passivearm.motion.chain_ik`); the arm runs on MuJoCo
(:func:`passivearm.motion.chain_run.goto_chain`); a goal without a plan within the limits is
refused before anything moves (exit 2, the reason on stderr).

writes into ``--out``: ``goto.csv`` (:meth:`~passivearm.sim.SimResult.to_csv`), ``goto.npz``,
``summary.json`` (goal, start, metrics, the planned and the executed phase schedules),
``goto_timeseries.png/.svg`` and ``goto_stick.png/.svg`` (unless ``--no-plot``) and
``goto_viewer.html`` (the interactive viewer, :mod:`passivearm.viewer.html`; model-file
arms: the CSV, NPZ with the plan, summary and viewer, no figures). Exit status
0 when the goal is reached (tip within 0.1 mm, at rest, torque limit respected), 1 when the
run ends without it, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import json

import numpy as np

from passivearm.control.pid import PIDGains
from passivearm.errors import ConfigError
from passivearm.model.planar import paper_arm
from passivearm.motion.ptp import PTPOptions
from passivearm.motion.run import goto
from passivearm.outdir import OutputSet
from passivearm.sim.result import atomic_write, json_data


def register(subparsers) -> None:
    from passivearm.cli._args import add_list

    p = subparsers.add_parser(
        "goto", help="move the tip to (X, Y) with brake point-to-point control",
        description="Move the paper's arm's tip from rest to (X, Y) m and stop there, "
                    "alternating brake-released coupling phases and brake-locked phases.")
    p.add_argument("x", type=float, nargs="?", help="goal x, m (the paper's arm)")
    p.add_argument("y", type=float, nargs="?", help="goal y, m (the paper's arm)")
    p.add_argument("--model", default=None, help="URDF or MJCF file of the arm (instead of "
                   "the paper's arm); needs the 'models' extra")
    add_list(p, "--passive", default=None, metavar="JOINT",
             help="with --model: the failed (passive, braked) joints")
    add_list(p, "--goal", default=None, metavar="WORD", what="word",
             help="with --model: FRAME X Y Z [ROLL PITCH YAW] (m, rad) or joints Q1 ... "
                  "Qn (rad)")
    p.add_argument("--freeze", nargs="*", default=None, metavar="JOINT=VALUE",
                   help="with --model: remove joints at fixed values (e.g. fingers)")
    p.add_argument("--vmax", type=float, default=1.0,
                   help="with --model: velocity limit of every joint, rad/s")
    p.add_argument("--engine", choices=("mujoco", "builtin"), default="mujoco",
                   help="with --model: the simulating engine")
    p.add_argument("--start-x", type=float, default=0.4, help="start tip x, m")
    p.add_argument("--start-y", type=float, default=0.0, help="start tip y, m")
    p.add_argument("--branch", type=int, choices=(-1, 1), default=1,
                   help="inverse-kinematics branch of the start (sign of psi)")
    add_list(p, "--q0", convert=float, metavar="Q",
             help="start joint angles in rad (instead of --start-x/-y/--branch; with "
                  "--model one per joint, default zeros)")
    p.add_argument("--torque-limit", type=float, default=None,
                   help="motor limit, N m (default 30; with --model the file's)")
    p.add_argument("--omega", type=float, default=10.0,
                   help="PID natural frequency, rad/s (triple pole)")
    p.add_argument("--released", choices=("joint", "r"), default="joint",
                   help="controlled coordinate while the brake is released: the passive "
                        "joint angle psi (joint-space coupling) or r")
    p.add_argument("--planner", choices=("auto", "heuristic", "optimal"), default="auto",
                   help="the paper's arm: the heuristic brake planner, or the minimum-time "
                        "optimiser warm-started by it (passivearm.optimal; docs/optimal.md; "
                        "needs the codegen extra); auto: the optimiser when CasADi is "
                        "installed, else the heuristic (with --model: the heuristic)")
    p.add_argument("--holding-torque", type=float, default=None,
                   help="with --planner optimal: the brake's holding torque, N m (default "
                        "unbounded)")
    p.add_argument("--time-limit", type=float, default=None,
                   help="simulated time limit, s (default 30; with --model 60)")
    p.add_argument("--dt", type=float, default=1e-3, help="control period, s")
    p.add_argument("--out", default="goto-out", help="output directory")
    p.add_argument("--no-plot", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=run)


def _commit(outs, result, summary: dict, *, title: str, arm=None) -> None:
    """The set's last files, the viewer and ``summary.json`` (naming it), then the commit."""
    from passivearm.viewer.html import write_viewer

    viewer = write_viewer(result.result, outs.stage / "goto_viewer.html", arm=arm, title=title)
    summary["viewer"] = viewer.name
    atomic_write(outs.stage / "summary.json",
                 lambda f: json.dump(json_data(summary), f, indent=1))
    outs.commit(summary="summary.json")


def auto_planner(*, quiet: bool = False) -> str:
    """``--planner auto`` on the paper's arm: "optimal" (minimum-time brake schedules, 1.1 times
    the optimum at the median where the heuristic takes 8.6 times: docs/optimal.md) when CasADi
    is installed, else "heuristic", said in one line on stderr."""
    import importlib.util
    import sys

    if importlib.util.find_spec("casadi") is not None:
        return "optimal"
    if not quiet:
        print("goto: the heuristic brake planner (the minimum-time optimiser needs the codegen "
              "extra: python3 -m pip install 'passivearm[codegen]')", file=sys.stderr)
    return "heuristic"


def run(args) -> int:
    """Handler of ``passivearm goto``."""
    if args.torque_limit is not None and not (args.torque_limit > 0):
        raise ConfigError(f"--torque-limit must be positive, got {args.torque_limit}")
    if args.time_limit is not None and not args.time_limit > 0 or not args.dt > 0:
        raise ConfigError("--time-limit and --dt must be positive")
    if args.model is not None:
        if args.planner == "optimal" or args.holding_torque is not None:
            raise ConfigError("--planner optimal and --holding-torque are for the paper's arm, "
                              "not --model")
        return _run_model(args)
    if args.x is None or args.y is None:
        raise ConfigError("give the goal X Y (the paper's arm), or --model FILE --passive J "
                          "--goal ...")
    if args.holding_torque is not None and not (args.holding_torque > 0):
        raise ConfigError(f"--holding-torque must be positive, got {args.holding_torque}")
    if args.holding_torque is not None and args.planner == "heuristic":
        raise ConfigError("--holding-torque needs --planner optimal (or auto)")
    if args.planner == "auto":
        args.planner = auto_planner(quiet=args.quiet)
    for flag in ("passive", "goal", "freeze"):
        if getattr(args, flag) is not None:
            raise ConfigError(f"--{flag} needs --model FILE")
    args.torque_limit = 30.0 if args.torque_limit is None else args.torque_limit
    args.time_limit = 30.0 if args.time_limit is None else args.time_limit
    arm = paper_arm(torque_limit=args.torque_limit)
    if args.q0 is not None and len(args.q0) != 2:
        raise ConfigError(f"--q0 takes PHI PSI for the paper's arm, got {len(args.q0)} values")
    q0 = (np.array(args.q0, float) if args.q0 is not None else
          arm.inverse_kinematics(args.start_x, args.start_y, branch=args.branch))
    opt = PTPOptions(released=args.released, dt=args.dt,
                     gains=PIDGains.critically_damped(args.omega, 1))
    from passivearm._progress import Progress

    with OutputSet(args.out, expect=["goto.csv", "goto.npz", "summary.json",
                                     "goto_viewer.html"]) as outs:
        with Progress("goto: simulated", None, "s", enabled=not args.quiet,
                      defer=True) as bar:
            mode_options = None
            if args.holding_torque is not None:
                from passivearm.optimal.modes import ModeOptions

                mode_options = ModeOptions(holding_torque=args.holding_torque)
            result = goto(arm, (args.x, args.y), q0=q0, options=opt,
                          time_limit=args.time_limit, dt_control=args.dt,
                          progress=bar.update, planner=args.planner,
                          mode_options=mode_options)
        stage = outs.stage
        result.result.to_csv(stage / "goto.csv")
        result.result.to_npz(stage / "goto.npz")
        summary = result.summary()
        summary["arm"] = arm.name
        summary["torque_limit_Nm"] = args.torque_limit
        summary["command"] = {k: v for k, v in vars(args).items() if k != "func"}
        if not args.no_plot:
            from passivearm.report.motion import plot_stick, plot_timeseries, save

            figs = save(plot_timeseries(result), stage / "goto_timeseries")
            figs += save(plot_stick(arm, result), stage / "goto_stick")
            summary["figures"] = [p.name for p in figs]
        _commit(outs, result, summary, title=f"goto ({args.x:g}, {args.y:g}) m")
    out = outs.out
    m = result.metrics
    status = "reached" if m["success"] else "NOT reached"
    print(f"goal ({args.x:g}, {args.y:g}) m {status}: tip error {m['tip_error'] * 1e3:.4f} mm,"
          f" time to goal {m['time_to_goal']:.2f} s, peak torque {m['peak_torque']:.1f} N m, "
          f"{m['brake_cycles']} brake release(s) -> {out}")
    st = result.result.status
    if st is not None and st.events:
        print("\n".join(f"  - {e}" for e in st.events))
    return 0 if m["success"] else 1


def _run_model(args) -> int:
    """``goto --model``: a URDF or MJCF arm with braked failed joints (module doc)."""
    from passivearm.cli.advise import parse_freeze
    from passivearm.model.loading import load
    from passivearm.motion.chain_goto import ChainOptions, plan_chain_goto
    from passivearm.motion.chain_run import goto_chain

    if args.x is not None:
        raise ConfigError("with --model give the goal as --goal FRAME X Y Z [ROLL PITCH YAW] "
                          "or --goal joints Q1 ... Qn, not as X Y")
    if not args.passive or not args.goal:
        raise ConfigError("--model needs --passive JOINT and --goal FRAME X Y Z [ROLL PITCH "
                          "YAW] (or --goal joints Q1 ... Qn)")
    if not args.vmax > 0:
        raise ConfigError(f"--vmax must be positive, got {args.vmax}")
    kw = {"brakes": args.passive}
    if args.torque_limit is not None:
        kw["torque_limit"] = args.torque_limit
    freeze = parse_freeze(args.freeze)
    if freeze:
        kw["freeze"] = freeze
    arm = load(args.model, passive=args.passive, **kw)
    q0 = np.zeros(arm.n) if args.q0 is None else np.array(args.q0, float)
    if q0.shape != (arm.n,):
        raise ConfigError(f"--q0 needs {arm.n} values (joints {list(arm.joint_names)}), got "
                          f"{q0.size}")
    opt = ChainOptions(vmax=args.vmax, omega=args.omega)
    time_limit = 60.0 if args.time_limit is None else args.time_limit
    # plan (and refuse) before the output directory is touched
    plan = plan_chain_goto(arm, q0, args.goal, options=opt, dt_control=args.dt,
                           engine=args.engine)
    with OutputSet(args.out, expect=["goto.csv", "goto.npz", "summary.json",
                                     "goto_viewer.html"]) as outs:
        result = goto_chain(arm, args.goal, q0=q0, options=opt, dt_control=args.dt,
                            engine=args.engine, time_limit=time_limit, plan=plan)
        stage = outs.stage
        result.to_csv(stage / "goto.csv")
        result.to_npz(stage / "goto.npz")
        summary = result.summary()
        summary["arm"] = str(args.model)
        summary["passive"] = list(args.passive)
        summary["torque_limit_Nm"] = list(arm.actuation.torque_limit)
        summary["command"] = {k: v for k, v in vars(args).items() if k != "func"}
        _commit(outs, result, summary, title=f"goto {plan.goal.describe()}", arm=arm)
    m = result.metrics
    status = "reached" if m["success"] else "NOT reached"
    unit = "rad" if plan.goal.kind == "joints" else "mm"
    err = m["tool_error"] * (1.0 if unit == "rad" else 1e3)
    print(f"goal {plan.goal.describe()} {status}: error {err:.4f} {unit}, time to goal "
          f"{m['time_to_goal']:.2f} s, peak torque {100 * m['peak_torque_ratio']:.0f} % of "
          f"the limit, {m['brake_cycles']} brake release(s), plan {plan.planning_time:.2f} s "
          f"-> {outs.out}")
    st = result.result.status
    if st is not None and st.events:
        print("\n".join(f"  - {e}" for e in st.events))
    return 0 if m["success"] else 1
